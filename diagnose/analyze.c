/*
 * diagnose RECORDING (the default subcommand): arguments, messages and exit codes around the library's
 * pipeline (read -> condition -> spectrum -> features -> rules -> report).
 * Exit statuses are those of the status table in include/turbodiag/error.h,
 * listed in README.md.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "common.h"
#include "outputs.h" /* --report, --text, --history (issue 6) */
#include "turbodiag/analysis.h"
#include "turbodiag/error.h"
#include "turbodiag/machine.h"
#include "turbodiag/parse.h"
#include "turbodiag/report.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"
#include "turbodiag/units.h"

static const char usage_text[] =
    "usage: diagnose [options] RECORDING\n"
    "Reads one recording (WAV, FLAC, RF64, W64 or anything libsndfile reads, CSV,\n"
    "or a MATLAB .mat file; \"-\" reads WAV or CSV from standard input) and\n"
    "prints its calibrated spectrum analysis as JSON.\n"
    "\n"
    "input:\n"
    "  --channel N          channel to analyse, 1-based (default 1)\n"
    "  --column C           CSV data column by header name or 1-based index\n"
    "  --rate HZ            sample rate (CSV without a time column, MAT)\n"
    "  --variable NAME      MAT: the variable holding the samples\n"
    "  --rate-variable NAME MAT: the scalar holding the sample rate (default:\n"
    "                       one named fs, Fs, rate, sample_rate, sr...)\n"
    "calibration:\n"
    "  --scale X            multiply samples by X (integer WAV arrives as +-1)\n"
    "  --sensitivity MV_PER_G --full-scale-v V\n"
    "                       sensor sensitivity and recorder full scale: values in g\n"
    "  --units U            unit of the values after scaling, overriding a CSV\n"
    "                       header: m/s2, g (acceleration); m/s, mm/s, in/s\n"
    "                       (velocity); m, mm, um, mil (displacement).  Default:\n"
    "                       the CSV header's unit, else m/s2\n"
    "spectrum:\n"
    "  --window hann|flattop|rect   (default hann)\n"
    "  --overlap F          segment overlap, 0 <= F < 1 (default 0.5)\n"
    "  --resolution HZ      frequency resolution, sets the segment (default 1)\n"
    "features:\n"
    "  --speed-rpm R        shaft speed (default 3000)\n"
    "  --packets N          coupling plate packets, mesh order (default 80)\n"
    "  --band NAME:LO:HI    add or replace a band in Hz, or in shaft orders with\n"
    "                       an X (mesh:79X:81X); defaults hf 3000:7000 Hz, damage\n"
    "                       6000:6500 Hz, mesh NZ +-11.5 % in orders (70.8X:89.2X)\n"
    "  --peaks N            number of peaks to list (default 10)\n"
    "  --machine FILE.ini   speed, packets, bands and thresholds of the machine\n"
    "                       description ([machine], [coupling], [diagnose]);\n"
    "                       options given on the command line override it\n"
    "diagnosis:\n"
    "  --baseline REC       the same sensor in a known-good state: every band and\n"
    "                       order gets its change in dB, and the rules compare\n"
    "  --baseline-speed-tol PCT  refuse a baseline whose shaft speed differs by\n"
    "                       more than PCT % (default 5)\n"
    "  --rule KEY=VALUE     rule threshold: watch_db, alert_db, ratio_steady_db,\n"
    "                       looseness_min_lines, significance_db,\n"
    "                       fretting_ratio_watch_db, fretting_ratio_alert_db\n"
    "  --velocity-zones AB,BC,CD  housing velocity zone limits, mm/s\n"
    "                       (default 3.8,7.5,11.8: ISO 10816-2, steam turbines\n"
    "                       above 40 MW at 3000 r/min)\n"
    "output:\n"
    "  --json FILE          write the JSON there instead of standard output\n"
    "  --spectrum FILE.csv  write freq_hz, psd, rms per line\n"
    "  -h, --help           this text\n";

enum {
    OPT_CHANNEL = 256,
    OPT_COLUMN,
    OPT_RATE,
    OPT_SCALE,
    OPT_SENSITIVITY,
    OPT_FULL_SCALE,
    OPT_UNITS,
    OPT_WINDOW,
    OPT_OVERLAP,
    OPT_RESOLUTION,
    OPT_SPEED,
    OPT_PACKETS,
    OPT_BAND,
    OPT_PEAKS,
    OPT_JSON,
    OPT_SPECTRUM,
    OPT_BASELINE,
    OPT_RULE,
    OPT_VZONES,
    OPT_MACHINE,
    OPT_BASELINE_TOL,
    OPT_VARIABLE,
    OPT_RATE_VARIABLE
};

static const struct option long_opts[] = {
    {"channel", required_argument, NULL, OPT_CHANNEL},
    {"column", required_argument, NULL, OPT_COLUMN},
    {"rate", required_argument, NULL, OPT_RATE},
    {"scale", required_argument, NULL, OPT_SCALE},
    {"sensitivity", required_argument, NULL, OPT_SENSITIVITY},
    {"full-scale-v", required_argument, NULL, OPT_FULL_SCALE},
    {"units", required_argument, NULL, OPT_UNITS},
    {"window", required_argument, NULL, OPT_WINDOW},
    {"overlap", required_argument, NULL, OPT_OVERLAP},
    {"resolution", required_argument, NULL, OPT_RESOLUTION},
    {"speed-rpm", required_argument, NULL, OPT_SPEED},
    {"packets", required_argument, NULL, OPT_PACKETS},
    {"band", required_argument, NULL, OPT_BAND},
    {"peaks", required_argument, NULL, OPT_PEAKS},
    {"json", required_argument, NULL, OPT_JSON},
    {"spectrum", required_argument, NULL, OPT_SPECTRUM},
    {"baseline", required_argument, NULL, OPT_BASELINE},
    {"rule", required_argument, NULL, OPT_RULE},
    {"velocity-zones", required_argument, NULL, OPT_VZONES},
    {"machine", required_argument, NULL, OPT_MACHINE},
    {"baseline-speed-tol", required_argument, NULL, OPT_BASELINE_TOL},
    {"variable", required_argument, NULL, OPT_VARIABLE},
    {"rate-variable", required_argument, NULL, OPT_RATE_VARIABLE},
    DIAG_OUTPUT_LONG_OPTIONS,
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

/* --rule KEY=VALUE onto the rules configuration. */
static int set_rule(td_rules_config *rc, const char *text)
{
    static const struct {
        const char *key;
        size_t offset;
    } keys[] = {
        {"watch_db", offsetof(td_rules_config, watch_db)},
        {"alert_db", offsetof(td_rules_config, alert_db)},
        {"ratio_steady_db", offsetof(td_rules_config, ratio_steady_db)},
        {"significance_db", offsetof(td_rules_config, significance_db)},
        {"fretting_ratio_watch_db", offsetof(td_rules_config, fretting_ratio_watch_db)},
        {"fretting_ratio_alert_db", offsetof(td_rules_config, fretting_ratio_alert_db)},
    };
    const char *eq = strchr(text, '=');
    double v;
    if (eq == NULL || td_parse_double(eq + 1, strlen(eq + 1), &v) != 0)
        return diag_usage_error("--rule takes KEY=VALUE with a number (got \"%s\")", text);
    size_t klen = (size_t)(eq - text);
    if (klen == strlen("looseness_min_lines") && strncmp(text, "looseness_min_lines", klen) == 0) {
        if (v < 2 || v != floor(v) || v > 100)
            return diag_usage_error("--rule looseness_min_lines needs a whole number >= 2 (got %g)", v);
        rc->looseness_min_lines = (size_t)v;
        return 0;
    }
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
        if (strlen(keys[i].key) == klen && strncmp(text, keys[i].key, klen) == 0) {
            memcpy((char *)rc + keys[i].offset, &v, sizeof v);
            return 0;
        }
    }
    return diag_usage_error("--rule: unknown key \"%.*s\"", (int)klen, text);
}

/* Settings from a machine description: the running speed, the coupling's
 * packet count, the [diagnose] bands and thresholds. */
static int apply_machine(const char *ini, td_analysis_config *cfg, td_rules_config *rc,
                         td_severity_config *sc)
{
    td_error err;
    td_machine *m = td_machine_load(ini, NULL, 0, &err);
    if (m == NULL)
        return diag_fail(&err);
    if (m->speed_rad_s > 0.0)
        cfg->speed_hz = m->speed_rad_s / TD_TWO_PI;
    if (m->coupling.kind == TD_COUPLING_TOOTHED && m->coupling.packets >= 2)
        cfg->packets = (unsigned)m->coupling.packets;
    const td_diagnose_settings *d = &m->diagnose;
    for (size_t i = 0; i < d->nbands; i++) {
        if (td_analysis_config_set_band(cfg, d->bands[i].name, d->bands[i].lo_hz,
                                        d->bands[i].hi_hz, &err) != TD_OK) {
            td_error_prefix(&err, "%s:%d: ", ini, d->bands[i].line);
            td_machine_free(m);
            return diag_fail(&err);
        }
    }
    if (isfinite(d->watch_db))
        rc->watch_db = d->watch_db;
    if (isfinite(d->alert_db))
        rc->alert_db = d->alert_db;
    if (isfinite(d->fretting_ratio_watch_db))
        rc->fretting_ratio_watch_db = d->fretting_ratio_watch_db;
    if (isfinite(d->fretting_ratio_alert_db))
        rc->fretting_ratio_alert_db = d->fretting_ratio_alert_db;
    if (isfinite(d->velocity_ab_m_s))
        sc->velocity_ab_m_s = d->velocity_ab_m_s;
    if (isfinite(d->velocity_bc_m_s))
        sc->velocity_bc_m_s = d->velocity_bc_m_s;
    if (isfinite(d->velocity_cd_m_s))
        sc->velocity_cd_m_s = d->velocity_cd_m_s;
    td_machine_free(m);
    return 0;
}

int diag_cmd_analyze(int argc, char **argv)
{
    td_analysis_config cfg;
    td_analysis_config_init(&cfg);
    td_report_calibration cal = {.units = "m/s2", .scale = 1.0};
    const char *json_path = NULL, *spectrum_path = NULL;
    double sensitivity = 0.0, full_scale = 0.0;
    int have_scale = 0, units_given = 0;
    const char *baseline_path = NULL;
    td_rules_config rules_cfg;
    td_rules_config_default(&rules_cfg);
    td_severity_config sev_cfg;
    td_severity_config_default(&sev_cfg);
    double v;
    long whole;
    int c;

    /* The machine description first, so that every command-line value
     * given overrides it whatever the order of the options. */
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        if (c == OPT_MACHINE) {
            int rc = apply_machine(optarg, &cfg, &rules_cfg, &sev_cfg);
            if (rc != 0)
                return rc;
        }
    }
    optind = 0; /* GNU getopt: 0 re-initialises the scan */
    diag_outputs outs = {0};
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        /* Report outputs (issue 6), handled in outputs.c. */
        int out_opt = diag_outputs_option(&outs, c, optarg);
        if (out_opt < 0)
            return td_status_exit_code(TD_EUSAGE);
        if (out_opt > 0)
            continue;
        switch (c) {
        case OPT_MACHINE:
            break; /* applied above */
        case OPT_CHANNEL:
            if (diag_opt_whole("channel", optarg, 1, 1024, &whole) != 0)
                return td_status_exit_code(TD_EUSAGE);
            cfg.channel = (int)whole;
            break;
        case OPT_COLUMN:
            cfg.column = optarg;
            break;
        case OPT_RATE:
            if (diag_opt_number("rate", optarg, 1e-9, 1e9, &cfg.rate_hz) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_SCALE:
            if (diag_opt_number("scale", optarg, 1e-300, 1e300, &cal.scale) != 0)
                return td_status_exit_code(TD_EUSAGE);
            have_scale = 1;
            break;
        case OPT_SENSITIVITY:
            if (diag_opt_number("sensitivity", optarg, 1e-9, 1e9, &sensitivity) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_FULL_SCALE:
            if (diag_opt_number("full-scale-v", optarg, 1e-9, 1e9, &full_scale) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_UNITS: {
            td_error uerr;
            td_quantity q;
            double f;
            if (td_unit_parse(optarg, &q, &f, &uerr) != TD_OK)
                return diag_usage_error("--units: %s", uerr.msg);
            cal.units = optarg;
            units_given = 1;
            break;
        }
        case OPT_VARIABLE:
            cfg.variable = optarg;
            break;
        case OPT_RATE_VARIABLE:
            cfg.rate_variable = optarg;
            break;
        case OPT_WINDOW: {
            td_error err;
            if (td_spectrum_window_from_name(optarg, &cfg.window, &err) != TD_OK)
                return diag_usage_error("--window: %s", err.msg);
            break;
        }
        case OPT_OVERLAP:
            if (diag_opt_number("overlap", optarg, 0.0, 0.99, &cfg.overlap) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_RESOLUTION:
            if (diag_opt_number("resolution", optarg, 1e-6, 1e6, &cfg.resolution_hz) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_SPEED:
            if (diag_opt_number("speed-rpm", optarg, 1e-3, 1e6, &v) != 0)
                return td_status_exit_code(TD_EUSAGE);
            cfg.speed_hz = td_rpm_to_hz(v);
            break;
        case OPT_PACKETS:
            if (diag_opt_whole("packets", optarg, 2, 10000, &whole) != 0)
                return td_status_exit_code(TD_EUSAGE);
            cfg.packets = (unsigned)whole;
            break;
        case OPT_BAND: {
            td_error err;
            if (td_analysis_config_parse_band(&cfg, optarg, &err) != TD_OK)
                return diag_usage_error("%s", err.msg);
            break;
        }
        case OPT_PEAKS:
            if (diag_opt_whole("peaks", optarg, 0, TD_ANALYSIS_MAX_PEAKS, &whole) != 0)
                return td_status_exit_code(TD_EUSAGE);
            cfg.max_peaks = (size_t)whole;
            break;
        case OPT_JSON:
            json_path = optarg;
            break;
        case OPT_SPECTRUM:
            spectrum_path = optarg;
            break;
        case OPT_BASELINE:
            baseline_path = optarg;
            break;
        case OPT_BASELINE_TOL:
            if (diag_opt_number("baseline-speed-tol", optarg, 0.01, 99, &v) != 0)
                return td_status_exit_code(TD_EUSAGE);
            rules_cfg.baseline_speed_tolerance = v / 100.0;
            break;
        case OPT_RULE:
            if (set_rule(&rules_cfg, optarg) != 0)
                return td_status_exit_code(TD_EUSAGE);
            break;
        case OPT_VZONES: {
            double z[3];
            if (diag_opt_numbers("velocity-zones", optarg, ',', 3, "AB,BC,CD in mm/s", z) != 0)
                return td_status_exit_code(TD_EUSAGE);
            sev_cfg.velocity_ab_m_s = 1e-3 * z[0];
            sev_cfg.velocity_bc_m_s = 1e-3 * z[1];
            sev_cfg.velocity_cd_m_s = 1e-3 * z[2];
            break;
        }
        case 'h':
            fputs(usage_text, stdout);
            fputs(diag_output_usage, stdout);
            return 0;
        case ':':
            return diag_usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return diag_usage_error("unknown option %s", argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return diag_usage_error(optind >= argc ? "give one RECORDING" : "give exactly one RECORDING");
    const char *path = argv[optind];

    if ((sensitivity > 0.0) != (full_scale > 0.0))
        return diag_usage_error("--sensitivity and --full-scale-v go together");
    if (sensitivity > 0.0) {
        if (have_scale)
            return diag_usage_error("give either --scale or --sensitivity, not both");
        if (units_given && strcmp(cal.units, "g") != 0)
            return diag_usage_error("--sensitivity gives values in g; drop --units m/s2");
        /* A normalised sample of 1 is full_scale volts, which is
         * full_scale / (sensitivity / 1000) g. */
        cal.scale = full_scale / (sensitivity * 1e-3);
        cal.units = "g";
        cal.sensitivity_mv_per_g = sensitivity;
        cal.full_scale_v = full_scale;
    }
    /* The unit goes to the reader, which also reads it from a CSV header
     * when none is given; the calibration shown is the one used. */
    cfg.scale = cal.scale;
    cfg.unit = units_given || sensitivity > 0.0 ? cal.units : NULL;
    snprintf(cfg.units, sizeof cfg.units, "%s", cal.units);

    {
        const td_ofile_role outputs[] = {{json_path, "--json"},
                                         {spectrum_path, "--spectrum"},
                                         {outs.report_path, "--report"},
                                         {outs.text_path, "--text"},
                                         {outs.history_path, "--history"}};
        const td_ofile_role inputs[] = {{path, "recording"}, {baseline_path, "--baseline"}};
        int rc = diag_check_paths(outputs, 5, inputs, 2);
        if (rc != 0)
            return rc;
    }

    td_error err;
    td_error_clear(&err);
    if (td_rules_config_check(&rules_cfg, &err) != TD_OK ||
        td_severity_config_check(&sev_cfg, &err) != TD_OK)
        return diag_usage_error("%s", err.msg);

    /* read -> condition -> spectrum -> features, for the recording and for
     * its baseline with the same settings. */
    td_analysis_result res, base;
    memset(&base, 0, sizeof base);
    /* Another program's database given as --history is refused before any
     * output is written. */
    if (outs.history_path != NULL && td_history_probe(outs.history_path, &err) != TD_OK)
        return diag_fail(&err);
    if (td_analysis_run(path, &cfg, &res, &err) != TD_OK)
        return diag_fail(&err);
    for (size_t i = 0; i < res.nwarnings; i++)
        fprintf(stderr, "diagnose: warning: %s: %s\n", path, res.warnings[i]);
    cal.units = res.unit;
    cal.scale_to_si = cal.scale * res.unit_to_si;
    if (baseline_path != NULL) {
        if (td_analysis_run(baseline_path, &cfg, &base, &err) != TD_OK) {
            td_analysis_result_free(&res);
            return diag_fail(&err);
        }
        for (size_t i = 0; i < base.nwarnings; i++)
            fprintf(stderr, "diagnose: warning: %s: %s\n", baseline_path, base.warnings[i]);
    }

    /* rules */
    td_rules_result rules;
    if (td_rules_evaluate(&rules_cfg, &res.features, baseline_path ? &base.features : NULL,
                          &rules, &err) != TD_OK) {
        /* A baseline that is not comparable names both recordings. */
        if (baseline_path != NULL)
            td_error_prefix(&err, "%s against baseline %s: ", path, baseline_path);
        td_analysis_result_free(&res);
        td_analysis_result_free(&base);
        return diag_fail(&err);
    }
    td_severity_result vzone;
    int have_vzone = isfinite(res.velocity_rms_m_s) &&
                     td_severity_velocity(&sev_cfg, res.velocity_rms_m_s, &vzone, NULL) == TD_OK;

    td_report rep = {.current = &res,
                     .calibration = &cal,
                     .baseline = baseline_path ? &base : NULL,
                     .rules = &rules,
                     .velocity_zone = have_vzone ? &vzone : NULL};
    sigset_t old;
    diag_hold_signals(&old);
    td_status st = TD_OK;
    if (spectrum_path != NULL)
        st = td_report_write_spectrum_csv(&res, spectrum_path, &err);
    /* A text summary on standard output replaces the JSON there. */
    int text_on_stdout = diag_text_replaces_json(outs.text_path);
    if (st == TD_OK && !(text_on_stdout && json_path == NULL))
        st = td_report_write_json(&rep, json_path, &err);
    if (st == TD_OK) /* --report, --text, --history (issue 6) */
        st = diag_outputs_write(&outs, &rep, &err);
    if (st != TD_OK && spectrum_path != NULL && json_path != NULL) {
        /* No partial set of outputs either; but only a regular file is
         * removed: a device or FIFO was written in place and is not ours. */
        struct stat sp;
        if (lstat(spectrum_path, &sp) == 0 && S_ISREG(sp.st_mode))
            remove(spectrum_path);
    }
    sigprocmask(SIG_SETMASK, &old, NULL);
    td_analysis_result_free(&res);
    td_analysis_result_free(&base);
    return st == TD_OK ? 0 : diag_fail(&err);
}
