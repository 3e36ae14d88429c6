/*
 * The diagnose pipeline of one recording as one library stage:
 *   read -> condition -> spectrum -> features (src/analysis)
 *   -> rules (src/rules) -> severity (src/severity) -> report (td_report)
 * Every diagnose subcommand that diagnoses recordings (the default
 * analyse, scan, compare, machine) calls td_pipeline_run(); the programs
 * only parse arguments, print and choose exit codes.
 *
 * Ownership: the caller owns the td_pipeline_config (plain struct, nothing
 * to free) and the td_pipeline_result; td_pipeline_run() fills the result
 * and allocates its spectrum arrays, td_pipeline_result_free() releases
 * them (safe on a zeroed struct).  result->report points into the result
 * itself and into the config: neither may move or be freed while the
 * report is used (do not copy a td_pipeline_result by value).
 */
#ifndef TURBODIAG_PIPELINE_H
#define TURBODIAG_PIPELINE_H

#include <stdbool.h>
#include "turbodiag/analysis.h"
#include "turbodiag/baseline.h"
#include "turbodiag/detect.h"
#include "turbodiag/error.h"
#include "turbodiag/kinematics.h"
#include "turbodiag/ofile.h"
#include "turbodiag/report.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct td_pipeline_config {
    td_analysis_config analysis;     /* read, spectrum and features          */
    td_report_calibration calibration; /* units and scale (report and SI)    */
    td_rules_config rules;
    td_severity_config severity;
    /* The machine knowledge (shafts, rolling bearings, meshes, coupling
     * packets, class, ISO part): from the machine description
     * (td_pipeline_config_apply_machine) and the command line (--shaft,
     * --bearing, --mesh, --packets, --machine-class, --iso), for the fault
     * detectors.  td_pipeline_config_init leaves it empty. */
    td_kinematics kin;
    bool features_only;              /* stop after the features (compare):
                                        no rules, no velocity zone           */
    /* A statistical baseline (diagnose baseline) in place of a baseline
     * recording: the rules against its mean and the mean + k sigma alarms
     * (td_baseline_apply).  NULL: none.  stats_name names it in messages. */
    const td_baseline_stats *stats;
    td_baseline_config stats_cfg;
    const char *stats_name;
    /* The detectors' settings and the analysis hooks that stream every
     * recording through them: td_pipeline_config_finish() points them at
     * this struct's own members, so that a finished config must not move
     * (pass it by pointer), or is rebound where it now lies
     * (td_pipeline_config_rebind) after a copy or a move. */
    td_detect_config detect;
    td_analysis_hooks hooks;
} td_pipeline_config;

/* Defaults of every stage: td_analysis_config_init, values in m/s2 with
 * scale 1, td_rules_config_default, td_severity_config_default,
 * td_baseline_config_init (no statistical baseline), and no machine
 * knowledge: no speed (analysis.speed_hz 0, so the shaft-order rules are
 * not evaluated until a speed is given or measured), no toothed coupling
 * (analysis.packets 0: no mesh band, no fretting rule), nothing described
 * for the detectors. */
void td_pipeline_config_init(td_pipeline_config *cfg);

/* Settings from a machine description file, full or light (the [machine]
 * speed, the machine knowledge into cfg->kin, the velocity zones of its ISO
 * part or its class's default into cfg->severity, the [coupling] packet
 * count, the [diagnose] bands and thresholds, which override the ISO
 * zones) onto cfg.
 * Errors of the file come back as the machine loader gives them, a bad
 * band as "FILE:LINE: ...". */
td_status td_pipeline_config_apply_machine(td_pipeline_config *cfg, const char *ini_path,
                                           td_error *err);

/* A rule threshold from "KEY=VALUE" (watch_db, alert_db, ratio_steady_db,
 * looseness_min_lines, significance_db, fretting_ratio_watch_db,
 * fretting_ratio_alert_db).  TD_EINVAL naming the key or the value. */
td_status td_pipeline_config_set_rule(td_pipeline_config *cfg, const char *key_value,
                                      td_error *err);

/* The calibration into SI: calibration.scale_to_si from scale and units
 * ("g" or "m/s2"), copied to analysis.scale and analysis.units; then the
 * rules and severity configs are checked.  Call once all settings are in.
 * TD_EINVAL for an unknown unit or a bad threshold. */
td_status td_pipeline_config_finish(td_pipeline_config *cfg, td_error *err);

/* Point a finished config's detector settings and analysis hooks at its
 * own members again, after the struct was copied or moved (an array of
 * configs that grew by realloc): td_pipeline_config_finish() does it for
 * the struct where it lies then. */
void td_pipeline_config_rebind(td_pipeline_config *cfg);

typedef struct td_pipeline_result {
    td_analysis_result current;
    td_analysis_result baseline_own;   /* when the run analysed the baseline */
    const td_analysis_result *baseline; /* NULL, &baseline_own or the caller's */
    td_rules_result rules;             /* unset with features_only           */
    bool have_rules;
    td_severity_result velocity_zone;
    bool have_velocity_zone;           /* the 10-1000 Hz velocity measured   */
    td_rules_level overall;            /* td_rules_overall(&rules)           */
    td_baseline_result stats;          /* with cfg.stats: the statistical
                                          alarms (report.baseline_stats)     */
    td_report_calibration calibration; /* as used: the unit the reader took  */
    td_report report;                  /* ready for the td_report writers    */
} td_pipeline_result;

/* Run every stage on the recording at path.  The baseline is either
 * analysed here from baseline_path (same settings) or given already
 * analysed as baseline (one baseline for many recordings, as scan does);
 * both NULL: no baseline.  A baseline that is not comparable is refused
 * with "PATH against baseline BASE: ...".  On error nothing is left to
 * free in out. */
td_status td_pipeline_run(const td_pipeline_config *cfg, const char *path,
                          const char *baseline_path, const td_analysis_result *baseline,
                          td_pipeline_result *out, td_error *err);

void td_pipeline_result_free(td_pipeline_result *r);

/* ---- a whole machine (diagnose machine) ----------------------------------
 *
 * A machine run maps recordings to sensors, runs the pipeline on each and
 * weighs them together (docs/diagnose.md "diagnose machine"):
 *   - with a machine description (td_machine_load), every [sensor] of kind
 *     acceleration is a sensor; its recording is, given RECORDINGS: one
 *     folder -> FOLDER/<file or NAME.wav>; one file -> that file, channel
 *     <channel> (or the sensor's position among the sensors); one file per
 *     sensor -> in the order of the sensors.  The baseline takes the same
 *     form, or each sensor's baseline key.  Sensors of other kinds are
 *     listed as not analysed, with the reason.
 *   - without one, each channel of the one recording is a sensor ch1..chN,
 *     and the baseline is the same channel of the baseline recording.
 * Ownership: td_pipeline_machine_plan() allocates, td_pipeline_machine_free()
 * frees (NULL-safe); the report from td_pipeline_machine_report() points
 * into the machine run and is valid until it is freed. */
#define TD_PIPELINE_MAX_SENSORS 64
#define TD_PIPELINE_MAX_PHASES 8

/* Relative phase across the coupling counts as the misalignment pattern
 * when within this many degrees of 180 (and as "consistent" for unbalance
 * when within this many of the baseline's): half of the 90 degrees that
 * separate the in-phase, quadrature and anti-phase patterns (README). */
#define TD_PIPELINE_PHASE_TOL_DEG 45.0
/* A phase is used as evidence only when its standard error is below this
 * (a quarter of the tolerance, so that noise cannot move a phase across
 * the tolerance band). */
#define TD_PIPELINE_PHASE_SIGMA_MAX_DEG 11.25

typedef struct td_pipeline_machine td_pipeline_machine;

/* Plan a machine run.  machine_ini may be NULL (channels of one recording).
 * baseline may be NULL, a folder or a file.  TD_EINVAL / TD_EIO naming the
 * recording or sensor that cannot be mapped. */
td_pipeline_machine *td_pipeline_machine_plan(const char *machine_ini,
                                              const char *const recordings[], size_t nrec,
                                              const char *baseline, td_error *err);

/* A sensor given by its recording alone (diagnose machine --sensor
 * NAME=FILE[:CHANNEL], or a description of [sensor] sections only): no
 * rotor model, so no coupling phases and no bearing geometry. */
typedef struct td_pipeline_machine_sensor {
    const char *name;
    const char *path;
    int channel;                 /* 1-based; 0: 1                           */
    const char *units;           /* NULL or "": the shared calibration's    */
    double scale;                /* 0: the shared calibration's             */
    const char *bearing;         /* NULL or "": unknown                     */
    const char *baseline;        /* its own baseline; NULL: from baseline   */
} td_pipeline_machine_sensor;

/* Plan a machine run of these sensors (1..TD_PIPELINE_MAX_SENSORS, names
 * distinct).  baseline (may be NULL): a folder, where each sensor's
 * baseline is the file of its recording's name, else NAME.wav; or one
 * recording, read at each sensor's channel.  Errors name the sensor. */
td_pipeline_machine *td_pipeline_machine_plan_sensors(const td_pipeline_machine_sensor sensors[],
                                                      size_t n, const char *baseline,
                                                      td_error *err);
/* Refuse an output that is one of the recordings the plan will read:
 * every sensor's recording and baseline, including those found in a
 * folder, through --baseline DIR or a machine file's file=/baseline= keys
 * (td_ofile_check_roles; TD_EINVAL naming both).  Call it after planning,
 * before running. */
td_status td_pipeline_machine_check_roles(const td_pipeline_machine *mr,
                                          const td_ofile_role outputs[], size_t n_out,
                                          td_error *err);

/* Run the pipeline on every sensor (cfg: the settings shared by all; each
 * sensor's units and scale replace the calibration), the phases across the
 * coupling, and the machine verdict. */
td_status td_pipeline_machine_run(td_pipeline_machine *mr, const td_pipeline_config *cfg,
                                  td_error *err);

/* The document for the writers (td_report_write_machine_json/text). */
const td_report_machine *td_pipeline_machine_report(const td_pipeline_machine *mr);

/* The sensors' pipeline runs (for warnings): i < n, NULL when not analysed. */
size_t td_pipeline_machine_nsensors(const td_pipeline_machine *mr);
const td_pipeline_result *td_pipeline_machine_sensor_run(const td_pipeline_machine *mr,
                                                         size_t i);

void td_pipeline_machine_free(td_pipeline_machine *mr);

#ifdef __cplusplus
}
#endif
#endif
