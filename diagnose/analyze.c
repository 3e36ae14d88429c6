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

#include "alarms.h"
#include "common.h"
#include "outputs.h" /* --report, --text, --history (issue 6) */
#include "turbodiag/analysis.h"
#include "turbodiag/baseline.h"
#include "turbodiag/error.h"
#include "turbodiag/pipeline.h"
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
    "  --delimiter ,|;|tab  CSV field delimiter (default: detected); ';' or tab\n"
    "                       makes ',' the decimal mark, also of a one-column file\n"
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
    "  --speed-rpm R        shaft speed of the reference shaft (no default: without\n"
    "                       a speed, a tach or a machine speed there are no orders\n"
    "                       and the shaft rules are not evaluated)\n"
    "  --tach CH            measure the speed from channel CH of the same file, a\n"
    "                       tachometer or keyphasor (its pulses' edges)\n"
    "  --pulses-per-rev N   pulses per revolution of the reference shaft (default 1)\n"
    "  --packets N          toothed-coupling plate packets, the mesh order: the\n"
    "                       coupling bands (hf, mesh, damage) and the fretting rule\n"
    "                       apply only with a coupling (no default)\n"
    "  --band NAME:LO:HI    add or replace a band in Hz, or in shaft orders with\n"
    "                       an X (mesh:79X:81X); with a coupling, defaults hf\n"
    "                       3000:7000 Hz, damage 6000:6500 Hz, mesh NZ +-11.5 %\n"
    "                       in orders (70.8X:89.2X)\n"
    "  --peaks N            number of peaks to list (default 10)\n"
    "  --machine FILE.ini   speed, packets, bands, thresholds, shafts, bearings,\n"
    "                       meshes, class and ISO part of the machine description\n"
    "                       (full or light: docs/machine.md); options given on\n"
    "                       the command line override it\n"
    "diagnosis:\n"
    "  --baseline REC       the same sensor in a known-good state: every band and\n"
    "                       order gets its change in dB, and the rules compare\n"
    "  --baseline-variable NAME  --baseline-rate HZ  the baseline's MAT variable\n"
    "                       and sample rate when they differ from the recording's\n"
    "  --baseline-speed-tol PCT  refuse a baseline whose shaft speed differs by\n"
    "                       more than PCT % (default 5)\n"
    "  --baseline-stats FILE.json  statistical baseline from diagnose baseline:\n"
    "                       the rules against its mean, and every feature alarmed\n"
    "                       at mean + k sigma (watch; alert also 12 dB up)\n"
    "  --k-sigma K          k of --baseline-stats (default 3, Shewhart 3-sigma)\n"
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

/* The machine-knowledge options (a second string: ISO C's limit on one
 * literal's length). */
static const char usage_machine_text[] =
    "machine knowledge (docs/detectors.md):\n"
    "  --shaft NAME=RATIO,...  shaft train, speeds over the reference shaft's\n"
    "  --bearing [NAME[@SHAFT]:]BPFO=..,BPFI=..,BSF=..,FTF=..  or  n=..,d_mm=..,D_mm=..\n"
    "                       a rolling-element bearing (repeatable)\n"
    "  --mesh NAME=ORDER,...   gear meshes as orders of the reference shaft\n"
    "  --machine-class C    turbine_train, motor, pump, fan, gearbox, compressor,\n"
    "                       generic: its default ISO part\n"
    "  --iso PART           the ISO zones, e.g. 10816-3:group2:rigid\n"
    "  --envelope-band LO:HI  bearings' demodulation band, Hz (default: kurtogram)\n";

enum {
    OPT_JSON = 256,
    OPT_SPECTRUM,
    OPT_BASELINE,
    OPT_RULE,
    OPT_VZONES,
    OPT_MACHINE,
    OPT_BASELINE_TOL,
    OPT_BASELINE_STATS,
    OPT_K_SIGMA
};

static const struct option long_opts[] = {
    DIAG_INPUT_LONG_OPTIONS, /* the input options shared with scan and compare */
    {"json", required_argument, NULL, OPT_JSON},
    {"spectrum", required_argument, NULL, OPT_SPECTRUM},
    {"baseline", required_argument, NULL, OPT_BASELINE},
    {"rule", required_argument, NULL, OPT_RULE},
    {"velocity-zones", required_argument, NULL, OPT_VZONES},
    {"machine", required_argument, NULL, OPT_MACHINE},
    {"baseline-speed-tol", required_argument, NULL, OPT_BASELINE_TOL},
    {"baseline-stats", required_argument, NULL, OPT_BASELINE_STATS},
    {"k-sigma", required_argument, NULL, OPT_K_SIGMA},
    DIAG_BASELINE_LONG_OPTIONS,
    DIAG_OUTPUT_LONG_OPTIONS,
    DIAG_ALARM_LONG_OPTIONS,
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

int diag_cmd_analyze(int argc, char **argv)
{
    td_pipeline_config pcfg;
    td_pipeline_config_init(&pcfg);
    const char *json_path = NULL, *spectrum_path = NULL;
    const char *baseline_path = NULL, *stats_path = NULL;
    diag_baseline_input bin = {0};
    double v;
    int c;

    /* The machine description first, so that every command-line value
     * given overrides it whatever the order of the options. */
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        if (c == OPT_MACHINE) {
            td_error err;
            if (td_pipeline_config_apply_machine(&pcfg, optarg, &err) != TD_OK)
                return diag_fail(&err);
        }
    }
    optind = 0; /* GNU getopt: 0 re-initialises the scan */
    diag_outputs outs = {0};
    td_alarm_config acfg;
    td_alarm_config_init(&acfg);
    diag_input in;
    diag_input_init(&in);
    in.cfg = pcfg.analysis; /* with the machine's settings */
    in.pcfg = &pcfg;        /* the machine-knowledge options go there */
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        int in_opt = diag_input_option(&in, c, optarg);
        if (in_opt < 0)
            return td_error_exit_code(TD_EUSAGE);
        if (in_opt > 0)
            continue;
        /* Report outputs (issue 6), handled in outputs.c. */
        int out_opt = diag_outputs_option(&outs, c, optarg);
        if (out_opt < 0)
            return td_error_exit_code(TD_EUSAGE);
        if (out_opt > 0)
            continue;
        int a_opt = diag_alarm_option(&acfg, c, optarg);
        if (a_opt < 0)
            return td_error_exit_code(TD_EUSAGE);
        if (a_opt > 0)
            continue;
        int b_opt = diag_baseline_input_option(&bin, c, optarg);
        if (b_opt < 0)
            return td_error_exit_code(TD_EUSAGE);
        if (b_opt > 0)
            continue;
        switch (c) {
        case OPT_MACHINE:
            break; /* applied above */
        case OPT_JSON:
            json_path = optarg;
            break;
        case OPT_SPECTRUM:
            spectrum_path = optarg;
            break;
        case OPT_BASELINE_STATS:
            stats_path = optarg;
            break;
        case OPT_K_SIGMA:
            if (diag_opt_number("k-sigma", optarg, 0.1, 100, &pcfg.stats_cfg.k_sigma) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_BASELINE:
            baseline_path = optarg;
            break;
        case OPT_BASELINE_TOL:
            if (diag_opt_number("baseline-speed-tol", optarg, 0.01, 99, &v) != 0)
                return td_error_exit_code(TD_EUSAGE);
            pcfg.rules.baseline_speed_tolerance = v / 100.0;
            break;
        case OPT_RULE: {
            td_error err;
            if (td_pipeline_config_set_rule(&pcfg, optarg, &err) != TD_OK)
                return diag_usage_error("%s", err.msg);
            break;
        }
        case OPT_VZONES: {
            double z[3];
            if (diag_opt_numbers("velocity-zones", optarg, ',', 3, "AB,BC,CD in mm/s", z) != 0)
                return td_error_exit_code(TD_EUSAGE);
            pcfg.severity.velocity_ab_m_s = 1e-3 * z[0];
            pcfg.severity.velocity_bc_m_s = 1e-3 * z[1];
            pcfg.severity.velocity_cd_m_s = 1e-3 * z[2];
            pcfg.detect.zone_known = true;
            break;
        }
        case 'h':
            fputs(usage_text, stdout);
            fputs(usage_machine_text, stdout);
            fputs(diag_output_usage, stdout);
            fputs(diag_alarm_usage, stdout);
            diag_print_subcommands(stdout);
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

    if (diag_input_finish(&in) != 0)
        return td_error_exit_code(TD_EUSAGE);
    pcfg.analysis = in.cfg;
    pcfg.calibration = in.cal;

    {
        const td_ofile_role outputs[] = {{json_path, "--json"},
                                         {spectrum_path, "--spectrum"},
                                         {outs.report_path, "--report"},
                                         {outs.text_path, "--text"},
                                         {outs.history_path, "--history"}};
        const td_ofile_role inputs[] = {{path, "recording"}, {baseline_path, "--baseline"},
                                        {stats_path, "--baseline-stats"}};
        int rc = diag_check_paths(outputs, 5, inputs, 3);
        if (rc != 0)
            return rc;
    }

    td_error err;
    td_error_clear(&err);
    if (baseline_path != NULL && stats_path != NULL)
        return diag_usage_error("give either --baseline or --baseline-stats, not both");
    if (td_pipeline_config_finish(&pcfg, &err) != TD_OK)
        return diag_usage_error("%s", err.msg);
    /* Another program's database given as --history is refused before any
     * output is written. */
    if (outs.history_path != NULL && td_history_probe(outs.history_path, &err) != TD_OK)
        return diag_fail(&err);
    /* A statistical baseline (diagnose baseline) read before anything else. */
    static td_baseline_stats stats;
    if (stats_path != NULL) {
        if (td_report_read_baseline_stats(stats_path, &stats, &err) != TD_OK)
            return diag_fail(&err);
        pcfg.stats = &stats;
        pcfg.stats_name = stats_path;
    }
    /* A baseline of its own MAT variable or rate is analysed here with
     * those, then compared as the pipeline compares any baseline. */
    td_analysis_result bres;
    memset(&bres, 0, sizeof bres);
    int own_base = baseline_path != NULL && diag_baseline_input_given(&bin);
    if (diag_baseline_input_given(&bin) && baseline_path == NULL)
        return diag_usage_error("--baseline-variable and --baseline-rate go with --baseline");
    if (own_base) {
        td_analysis_config bcfg = diag_baseline_config(&pcfg.analysis, &bin);
        if (td_analysis_run(baseline_path, &bcfg, &bres, &err) != TD_OK)
            return td_error_prefix(&err, "--baseline: "), diag_fail(&err);
    }
    /* read -> condition -> spectrum -> features -> rules -> severity */
    td_pipeline_result run;
    td_status prc = td_pipeline_run(&pcfg, path, own_base ? NULL : baseline_path,
                                    own_base ? &bres : NULL, &run, &err);
    if (prc != TD_OK) {
        td_analysis_result_free(&bres);
        return diag_fail(&err);
    }
    diag_print_warnings(&run);
    /* The alarms (docs/diagnose.md "Alarms"), set up before the history is
     * appended to, so that only earlier entries are previous verdicts. */
    td_alarm *alarm = NULL;
    int arc = diag_alarm_open(&acfg, outs.history_path, &alarm);
    if (arc != 0) {
        td_pipeline_result_free(&run);
        td_analysis_result_free(&bres);
        return arc;
    }
    td_report rep = run.report;
    sigset_t old;
    diag_hold_signals(&old);
    td_status st = TD_OK;
    if (spectrum_path != NULL)
        st = td_report_write_spectrum_csv(&run.current, spectrum_path, &err);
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
    /* Alarms only for a recording whose outputs are all written. */
    if (alarm != NULL && st == TD_OK)
        diag_alarm_post_report(alarm, &rep, td_rules_level_name(run.overall), NULL);
    td_alarm_free(alarm);
    td_pipeline_result_free(&run);
    td_analysis_result_free(&bres);
    return st == TD_OK ? 0 : diag_fail(&err);
}
