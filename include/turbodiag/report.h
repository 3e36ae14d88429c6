/*
 * Report stage of the diagnosis wing: the diagnose results as JSON
 * (jansson, in src/report/json.c), CSV, text and HTML.  The documents of
 * a simulate run are written by the simulation wing (turbodiag/simout.h),
 * so that the simulator includes nothing of the diagnosis side
 * (docs/architecture.md).
 *
 * The caller assembles a td_report from pointers to results it owns; parts
 * that are NULL are left out of the output.  Files are written to a
 * temporary and renamed when complete (path NULL or "-": standard output).
 */
#ifndef TURBODIAG_REPORT_H
#define TURBODIAG_REPORT_H

#include <stdbool.h>
#include <stdio.h>

#include "turbodiag/analysis.h"
#include "turbodiag/baseline.h"
#include "turbodiag/compare.h"
#include "turbodiag/history.h"
#include "turbodiag/orbit.h"
#include "turbodiag/phase.h"
#include "turbodiag/order.h"
#include "turbodiag/unbalance.h"
#include "turbodiag/positions.h"
#include "turbodiag/error.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"

#ifdef __cplusplus
extern "C" {
#endif

/* How the recording's values were turned into SI, for the record. */
typedef struct td_report_calibration {
    const char *units;             /* unit after scaling: "m/s2" or "g"     */
    double scale;                  /* user's --scale, or derived            */
    double sensitivity_mv_per_g;   /* 0 when not given                      */
    double full_scale_v;           /* 0 when not given                      */
    double scale_to_si;            /* factor applied to samples -> m/s^2    */
} td_report_calibration;

/* diagnose bode: the order tracking of one or more probes against one
 * keyphasor or tachometer channel (turbodiag/order.h). */
typedef struct td_report_bode_probe {
    const char *name;               /* FILE[:CH] as given                   */
    const char *unit;               /* of the amplitudes, e.g. "as recorded" */
    const td_order_point *points;   size_t npoints;
    const td_order_peak *peaks;     size_t npeaks;  /* of the 1X            */
} td_report_bode_probe;

typedef struct td_report_bode {
    const char *keyphasor;          /* FILE[:CH] as given                   */
    int pulses_per_rev;
    int samples_per_rev;
    double sample_rate_hz;
    size_t npulses;
    size_t nprobes;
    const td_report_bode_probe *probes;
    /* The speeds the run covered and whether it swept them
     * (td_order_swept); 0: "steady speed: no run-up", no criticals. */
    double speed_lo_rad_s, speed_hi_rad_s;
    int swept;
    /* Optional: the steady unbalance response of the machine over the
     * record's speeds (diagnose bode --machine), its peaks beside the
     * measured ones.  NULL: none. */
    const td_unbalance_result *predicted;
} td_report_bode;

/* The Bode document as JSON (path NULL or "-": standard output). */
td_status td_report_write_bode_json(const td_report_bode *b, const char *path, td_error *err);

/* diagnose phase: the order phases of channels names[c] (size
 * r->nchannels) against the first and against the keyphasor (its name, or
 * NULL) as JSON, keys phase_deg (lag behind the reference channel),
 * keyphasor_phase_deg (lag after the pulse), coherence, amplitude_rms, ...
 * (docs/diagnose.md "diagnose phase").  path NULL or "-": standard output. */
td_status td_report_write_phase_json(const td_phase_result *r, const char *const *names,
                                     const char *keyphasor, const char *path, td_error *err);

typedef struct td_report {
    const td_analysis_result *current;          /* required               */
    const td_report_calibration *calibration;   /* optional               */
    const td_analysis_result *baseline;         /* optional               */
    const td_rules_result *rules;               /* optional               */
    const td_severity_result *velocity_zone;    /* optional               */
    /* Parts of the HTML and text reports (src/report/html.c, text.c); all
     * optional, NULL / 0 leaves them out.  These writers also accept
     * current == NULL (a positions, orbit or trend report on its own). */
    const char *machine_name;                   /* shown as given         */
    const char *sensor_name;
    const td_positions *positions;              /* readings: trend plots  */
    const td_positions_config *positions_cfg;   /* clearance circle       */
    const td_positions_result *positions_result;
    size_t norbits;
    const struct td_report_orbit *orbits;       /* size norbits           */
    const td_compare_result *compare;           /* a = baseline (reference,
                                                   e.g. simulated), b = current */
    const td_history_trend *trend;
    const td_report_bode *bode;                 /* Bode and polar plots    */
    /* The alarms against a statistical baseline (--baseline-stats): the
     * JSON gains "statistical_baseline".  NULL: none. */
    const td_baseline_result *baseline_stats;
    /* The header of the HTML report: the recording's time (Unix seconds,
     * UTC) when have_recorded_t, and the version of the writing tool
     * (NULL: TD_VERSION of turbodiag/version.h). */
    bool have_recorded_t;
    double recorded_t_s;
    /* Where recorded_t_s came from (td_history_entry.time_source: "option",
     * "name", "bext", "list", "csv", "mtime"); NULL: not said. */
    const char *recorded_source;
    const char *tool_version;
    /* Alarm levels drawn on the trend plots (watch_db, alert_db above each
     * line's first level); NULL: td_rules_config_default(). */
    const td_rules_config *rules_cfg;
} td_report;

/* Whether the report's current recording has no stated unit (unit_source
 * "default": no --units, no header unit), so that no ISO zone is judged
 * and the writers say so.  0 when rep->current is NULL. */
int td_report_unit_unknown(const td_report *rep);

/* A recording time's source as a reader says it: "option" -> "--recorded-at",
 * "name" -> "file name", "bext" -> "BEXT chunk", "list" -> "LIST/INFO date",
 * "csv" -> "CSV time column", "mtime" -> "file modification time"; NULL or ""
 * -> "not recorded"; anything else as it is.  Static text. */
const char *td_report_time_source_name(const char *source);

/* Unix seconds as the reports print a time, "2026-03-04 05:06:07 UTC",
 * into buf[n] (the number of seconds if out of gmtime's range). */
void td_report_utc_text(double t_s, char *buf, size_t n);


/* diagnose machine: every sensor of a machine and the machine verdict
 * (src/pipeline fills it; turbodiag/pipeline.h). */
typedef struct td_report_machine_sensor {
    const char *name, *kind, *bearing, *direction; /* "" when unknown       */
    const char *path;
    int channel;
    const char *baseline_path;                     /* NULL: no baseline     */
    int baseline_channel;
    bool analysed;
    const char *reason;                            /* why not analysed      */
    const td_report *report;                       /* analysed: its report  */
} td_report_machine_sensor;

typedef struct td_report_machine_phase {
    const char *a, *b;          /* sensor names: phase of a minus phase of b */
    int order;                  /* 1 or 2                                    */
    bool measured;
    double phase_deg;           /* (-180, 180]                               */
    double sigma_deg;           /* standard error (Bendat & Piersol)          */
    double coherence;           /* magnitude-squared, 0..1                   */
    double baseline_phase_deg;  /* NAN when not measured on the baseline     */
    const char *reason;         /* not measured: why                         */
} td_report_machine_phase;

typedef struct td_report_machine {
    const char *machine_path;   /* NULL: channels of one recording           */
    const char *coupling_bearings[2]; /* NULL when unknown                   */
    size_t nsensors;
    const td_report_machine_sensor *sensors;
    size_t nphases;
    const td_report_machine_phase *phases;
    const td_rules_result *verdict; /* flags of the machine; overall by
                                       td_rules_overall                      */
    /* Per fault, the sensors the flag rests on (names, NULL-terminated). */
    const char *const *flag_sensors[TD_RULES_FAULT_COUNT];
} td_report_machine;

/* The machine document as JSON: "sensors" [...] (each with its per-sensor
 * diagnosis document, or the reason it was not analysed), "phases" and
 * "machine_verdict" {level, flags [...]}.  path NULL or "-": stdout. */
td_status td_report_write_machine_json(const td_report_machine *m, const char *path,
                                       td_error *err);
/* The same as one self-contained HTML page: the machine verdict first
 * (each fault with the sensors it rests on), then every sensor's verdicts
 * and velocity zone, the phases across the coupling, and each sensor's
 * flags with their explanations.  Written to a temporary and renamed. */
td_status td_report_write_machine_html(const td_report_machine *m, const char *path,
                                       td_error *err);
/* The same as plain text for a terminal. */
td_status td_report_write_machine_text(const td_report_machine *m, const char *path,
                                       td_error *err);
/* The statistical baseline file (docs/diagnose.md "Statistical baselines"):
 * {"format": "turbodiag-baseline-stats", "version": 1, "runs", "units",
 *  "sample_rate_hz", "shaft_hz_mean", "shaft_hz_std", "recordings": [...],
 *  "features": [{"name", "kind", "index", "lo_hz", "hi_hz", "n",
 *  "n_at_floor", "mean_db_re_1_m_s2", "std_db", "min_db_re_1_m_s2",
 *  "max_db_re_1_m_s2", "floor_mean_db_re_1_m_s2", "margin_db"}, ...]}.
 * names (size nnames, may be NULL) are the healthy recordings, for the
 * record.  Written to a temporary and renamed (path "-": standard output). */
td_status td_report_write_baseline_stats(const td_baseline_stats *s, const char *const *names,
                                         size_t nnames, const char *path, td_error *err);
/* Read it back into *s.  TD_EIO (unreadable), TD_EFORMAT naming the file,
 * the line for JSON syntax, and the key for a missing or wrong value. */
td_status td_report_read_baseline_stats(const char *path, td_baseline_stats *s,
                                        td_error *err);

/* Write the JSON document (UTF-8, keys with units) to path. */
td_status td_report_write_json(const td_report *rep, const char *path, td_error *err);

/* Write freq_hz, psd_m2_s4_hz, rms_m_s2 per line of the current spectrum. */
td_status td_report_write_spectrum_csv(const td_analysis_result *r, const char *path,
                                       td_error *err);

/* One self-contained HTML page (src/report/html.c): every script, style and
 * datum inlined, nothing fetched, so it opens offline in any browser.  It
 * shows the recording, the verdicts with their evidence, the spectrum on a
 * log scale (0 to Nyquist, and 3-7 kHz) with bands and mesh orders marked
 * and the baseline overlaid, the band table, the severity zones, and the
 * optional parts of rep.  The plots are drawn by uPlot (MIT), inlined.
 * When the page has drawn, <body> carries data-td-plots (plots made),
 * data-td-painted (plot canvases with pixels drawn) and data-td-errors
 * (script errors), which the browser test reads. */
td_status td_report_write_html(const td_report *rep, const char *path, td_error *err);

/* The same verdicts and numbers as plain text for e-mail and logs
 * (src/report/text.c); path NULL or "-": standard output. */
td_status td_report_write_text(const td_report *rep, const char *path, td_error *err);

/* Text from outside (file, machine and sensor names, messages that quote
 * them) made safe to print on a terminal or in a table (src/report/text.c):
 * a backslash becomes \\, newline, carriage return and tab become \n \r
 * \t, every other C0 control, DEL, an encoded C1 control (U+0080-U+009F)
 * and any byte that is not part of valid UTF-8 become \xHH; valid UTF-8
 * is kept.  Like snprintf: writes at most cap bytes into dst, always
 * NUL-terminated when cap > 0, never cutting an escape or a character, and
 * returns the length the whole escaped text needs (without the NUL), so a
 * result >= cap means it was cut; td_report_escape_text(NULL, 0, s) + 1
 * is the size to allocate. */
size_t td_report_escape_text(char *dst, size_t cap, const char *src);

/* JSON Lines for diagnose scan (src/report/json.c): one compact line per
 * recording to out.  An analysed recording gives the document of
 * td_report_write_json() with "status": "ok" and "verdict" (the worst
 * fault level); a failed one {"recording": {"path"}, "status": "error",
 * "error_code", "exit_status", "error"}. */
td_status td_report_write_json_line(const td_report *rep, const char *verdict, FILE *out,
                                    td_error *err);
td_status td_report_write_json_error_line(const char *recording_path, const td_error *failure,
                                          FILE *out, td_error *err);

/* diagnose compare as JSON: grid, log-spectral distance, bands, lines. */
td_status td_report_write_compare_json(const td_compare_result *c, const char *path_a,
                                       const char *path_b, const char *path, td_error *err);

/* diagnose trend as JSON: recordings in time order, and per band / order
 * line its points, change and drift. */
td_status td_report_write_trend_json(const td_history_trend *t, const char *path, td_error *err);

/* ---- diagnose positions / orbit ------------------------------------------ */

/* Shaft-position trends as JSON: per bearing the change since the baseline
 * reading, the drift in um/month, the eccentricity against the clearance,
 * the common-mode movement, the coupling differential and the flags. */
td_status td_report_write_positions_json(const char *source_path, const td_positions *data,
                                         const td_positions_config *cfg,
                                         const td_positions_result *res, const char *path,
                                         td_error *err);

/* An orbit as JSON: S_max, S_p-p with its severity zone, the 1X ellipse and
 * the plot points (um).  zone may be NULL (no speed given). */
typedef struct td_report_orbit {
    const char *source_path;
    const char *channels;          /* e.g. "1,2" or "x_um,y_um"            */
    double sample_rate_hz;
    size_t samples;
    double shaft_hz;               /* 0 when not given                     */
    const td_orbit_config *cfg;
    const td_orbit_result *res;
    const td_severity_result *zone;
    double clearance_m;            /* radial clearance drawn as a circle about
                                      the mean position; 0: not known      */
} td_report_orbit;

td_status td_report_write_orbit_json(const td_report_orbit *o, const char *path, td_error *err);

/* ---- alarms (turbodiag/alarm.h) ---------------------------------------- */

/* What an alarm needs of one recording, read back from its JSON line (the
 * line td_report_write_json_line wrote, status "ok"): names as the line
 * has them ("" when absent), the overall verdict (diagnosis.verdict, the
 * rules' td_rules_overall as the history stores it) and every rule that
 * applied with its level ("not_evaluated" when it could not be judged). */
#define TD_REPORT_ALARM_TEXT_MAX 256
typedef struct td_report_alarm_facts {
    char machine[TD_REPORT_ALARM_TEXT_MAX];
    char sensor[TD_REPORT_ALARM_TEXT_MAX];
    char path[4096];
    char verdict[16];
    bool have_start_time;                   /* the file states its start   */
    char start_time_utc[64];
    char start_time_source[16];
    size_t nflags;
    char fault[TD_RULES_FAULT_COUNT][TD_RULES_NAME_MAX];
    char level[TD_RULES_FAULT_COUNT][16];
} td_report_alarm_facts;

/* Read the facts of a JSON line; TD_EFORMAT (naming what is missing) for a
 * line that is not the JSON of an analysed recording. */
td_status td_report_alarm_facts_read(const char *json_line, td_report_alarm_facts *f,
                                     td_error *err);

/* The alarm message of that recording (docs/diagnose.md "Alarms"): the
 * line's own machine, sensor, flags (level, evidence, explanation) and
 * recording path, with what the line cannot know.  Every pointer may be
 * NULL (JSON null), recorded_t_s NAN for unknown. */
typedef struct td_report_alarm_context {
    const char *sensor;            /* the name the alarm gives the sensor  */
    const char *path;              /* the recording's absolute path; NULL:
                                      the line's                           */
    const char *topic;             /* MQTT topic, NULL without --mqtt      */
    const char *previous_level;    /* NULL: no earlier verdict known       */
    const char *previous_from;     /* "history", "memory" or "none"        */
    const char *content_id;
    double recorded_t_s;
    const char *time_source;
} td_report_alarm_context;

/* The message as one compact JSON text (no newline), malloc'ed into *msg
 * (the caller frees it with free()). */
td_status td_report_alarm_message(const char *json_line, const td_report_alarm_context *c,
                                  char **msg, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
