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
#include "turbodiag/error.h"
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
    bool features_only;              /* stop after the features (compare):
                                        no rules, no velocity zone           */
} td_pipeline_config;

/* Defaults of every stage: td_analysis_config_init, values in m/s2 with
 * scale 1, td_rules_config_default, td_severity_config_default. */
void td_pipeline_config_init(td_pipeline_config *cfg);

/* Settings from a machine description file (the [machine] speed, the
 * [coupling] packet count, the [diagnose] bands and thresholds) onto cfg.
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

typedef struct td_pipeline_result {
    td_analysis_result current;
    td_analysis_result baseline_own;   /* when the run analysed the baseline */
    const td_analysis_result *baseline; /* NULL, &baseline_own or the caller's */
    td_rules_result rules;             /* unset with features_only           */
    bool have_rules;
    td_severity_result velocity_zone;
    bool have_velocity_zone;           /* the 10-1000 Hz velocity measured   */
    td_rules_level overall;            /* td_rules_overall(&rules)           */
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

#ifdef __cplusplus
}
#endif
#endif
