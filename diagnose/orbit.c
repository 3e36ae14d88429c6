/*
 * diagnose orbit FILE: the orbit of one bearing from two displacement
 * channels (arguments, messages, exit codes).
 */
#define _POSIX_C_SOURCE 200809L
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common.h"
#include "outputs.h"
#include "turbodiag/io.h"
#include "turbodiag/orbit.h"
#include "turbodiag/parse.h"
#include "turbodiag/report.h"
#include "turbodiag/severity.h"
#include "turbodiag/units.h"

static const char usage_text[] =
    "usage: diagnose orbit [options] FILE\n"
    "Orbit of one bearing from its two proximity probes: channels 1 and 2 of an\n"
    "audio file, or two CSV columns.\n"
    "  --x C --y C          the probes: a channel number (audio, or the n-th data\n"
    "                       column of a CSV) or a CSV column name; default 1 and 2\n"
    "  --scale X            multiply samples by X (integer WAV arrives as +-1)\n"
    "  --units um|mm|m      unit of the values after scaling (default um)\n"
    "  --rate HZ            sample rate (CSV without a time column)\n"
    "  --probe-angles A,B   x and y probe angles from vertical, degrees, positive to\n"
    "                       the right (default 45,-45)\n"
    "  --ccw                the shaft turns counter-clockwise as seen (default cw)\n"
    "  --speed-rpm R        shaft speed, for the 1X ellipse and the S_p-p zone\n"
    "  --seconds S          use at most the first S seconds (default 20)\n"
    "  --zones AB,BC,CD     S_p-p zone constants, um x sqrt(rpm) (default\n"
    "                       4800,9000,13200: ISO 7919-2)\n"
    "  --json FILE          write the JSON there (default stdout)\n"
    "  --report FILE.html   self-contained HTML report with the orbit plot\n"
    "  --clearance-um C     radial bearing clearance, drawn as a circle about the\n"
    "                       mean position in the report's orbit plot\n"
    "  --text FILE|-        the same as plain text (\"-\": stdout instead of JSON)\n";

enum { OPT_X = 256, OPT_Y, OPT_SCALE, OPT_UNITS, OPT_RATE, OPT_ANGLES, OPT_CCW, OPT_SPEED,
       OPT_SECONDS, OPT_ZONES, OPT_JSON, OPT_REPORT, OPT_TEXT, OPT_CLEARANCE };

static const struct option long_opts[] = {
    {"x", required_argument, NULL, OPT_X},
    {"y", required_argument, NULL, OPT_Y},
    {"scale", required_argument, NULL, OPT_SCALE},
    {"units", required_argument, NULL, OPT_UNITS},
    {"rate", required_argument, NULL, OPT_RATE},
    {"probe-angles", required_argument, NULL, OPT_ANGLES},
    {"ccw", no_argument, NULL, OPT_CCW},
    {"speed-rpm", required_argument, NULL, OPT_SPEED},
    {"seconds", required_argument, NULL, OPT_SECONDS},
    {"clearance-um", required_argument, NULL, OPT_CLEARANCE},
    {"zones", required_argument, NULL, OPT_ZONES},
    {"json", required_argument, NULL, OPT_JSON},
    {"report", required_argument, NULL, OPT_REPORT},
    {"text", required_argument, NULL, OPT_TEXT},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

/* Default longest stretch analysed: 20 s is a thousand revolutions at
 * 3000 rpm, far more than an orbit needs, and keeps memory bounded
 * whatever the file's length. */
#define ORBIT_DEFAULT_SECONDS 20.0

/* Read one probe channel into x (capacity cap), in m. */
static td_status read_probe(const char *path, const char *sel, int channel, double rate_hz,
                            double scale_to_m, double *x, size_t cap, size_t *n,
                            double *fs_hz, td_error *err)
{
    /* scale_to_m already gives metres: the unit is fixed, not read from
     * the header. */
    td_io_recording_opts opts = {
        .channel = channel, .rate_hz = rate_hz, .scale = scale_to_m, .unit = "m"};
    /* A selector that is a whole number is a channel (of an audio file, or
     * the n-th data column of a CSV); anything else a CSV column name. */
    if (sel != NULL) {
        long ch;
        if (td_parse_long(sel, strlen(sel), 1, 1024, &ch) == 0)
            opts.channel = (int)ch;
        else {
            opts.column = sel;
            opts.channel = 0;
        }
    }
    td_io_recording *r = td_io_recording_open(path, &opts, err);
    if (r == NULL)
        return err != NULL ? err->code : TD_EIO;
    *fs_hz = td_io_recording_get_info(r)->sample_rate_hz;
    size_t got = 0;
    td_error_clear(err);
    while (got < cap) {
        size_t k = td_io_recording_read(r, x + got, cap - got, err);
        if (k == 0)
            break;
        got += k;
    }
    td_io_recording_close(r);
    if (err != NULL && err->code != TD_OK)
        return err->code;
    *n = got;
    return TD_OK;
}

int diag_cmd_orbit(int argc, char **argv)
{
    td_orbit_config cfg;
    td_orbit_config_default(&cfg);
    td_severity_config sev;
    td_severity_config_default(&sev);
    const char *xsel = NULL, *ysel = NULL, *json_path = NULL;
    const char *report_path = NULL, *text_path = NULL;
    double scale = 1.0, unit_to_m = 1.0 / TD_UM_PER_M, rate = 0.0, rpm = 0.0;
    double seconds = ORBIT_DEFAULT_SECONDS, clearance_um = 0.0;
    int c;
    opterr = 0;
    optind = 1;
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        switch (c) {
        case OPT_X:
            xsel = optarg;
            break;
        case OPT_Y:
            ysel = optarg;
            break;
        case OPT_SCALE:
            if (diag_opt_number("scale", optarg, 1e-300, 1e300, &scale) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_UNITS:
            if (strcmp(optarg, "um") == 0)
                unit_to_m = 1e-6;
            else if (strcmp(optarg, "mm") == 0)
                unit_to_m = 1e-3;
            else if (strcmp(optarg, "m") == 0)
                unit_to_m = 1.0;
            else
                return diag_usage_error("--units takes um, mm or m (got \"%s\")", optarg);
            break;
        case OPT_RATE:
            if (diag_opt_number("rate", optarg, 1e-9, 1e9, &rate) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_ANGLES: {
            double ab[2];
            if (diag_opt_numbers("probe-angles", optarg, ',', 2, "A,B in degrees", ab) != 0)
                return td_error_exit_code(TD_EUSAGE);
            if (!(fabs(ab[0]) <= 360.0 && fabs(ab[1]) <= 360.0))
                return diag_usage_error("--probe-angles: a probe's angle is within +-360 "
                                        "degrees (got \"%s\")",
                                        optarg);
            cfg.probe_x_angle_rad = ab[0] / TD_DEG_PER_RAD;
            cfg.probe_y_angle_rad = ab[1] / TD_DEG_PER_RAD;
            break;
        }
        case OPT_CCW:
            cfg.rotation_ccw = true;
            break;
        case OPT_SPEED:
            if (diag_opt_number("speed-rpm", optarg, 1e-3, 1e6, &rpm) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_CLEARANCE:
            if (diag_opt_number("clearance-um", optarg, 1e-3, 1e6, &clearance_um) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_SECONDS:
            if (diag_opt_number("seconds", optarg, 1e-3, 3600, &seconds) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_ZONES: {
            double z[3];
            if (diag_opt_numbers("zones", optarg, ',', 3, "AB,BC,CD", z) != 0)
                return td_error_exit_code(TD_EUSAGE);
            sev.shaft_ab_m_sqrt_rpm = z[0] / TD_UM_PER_M;
            sev.shaft_bc_m_sqrt_rpm = z[1] / TD_UM_PER_M;
            sev.shaft_cd_m_sqrt_rpm = z[2] / TD_UM_PER_M;
            break;
        }
        case OPT_JSON:
            json_path = optarg;
            break;
        case OPT_REPORT:
            report_path = optarg;
            break;
        case OPT_TEXT:
            text_path = optarg;
            break;
        case 'h':
            fputs(usage_text, stdout);
            return 0;
        case ':':
            return diag_usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return diag_usage_error("orbit: unknown option %s", argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return diag_usage_error("orbit: give exactly one FILE");
    {
        const td_ofile_role outputs[] = {
            {json_path, "--json"}, {report_path, "--report"}, {text_path, "--text"}};
        const td_ofile_role inputs[] = {{argv[optind], "recording"}};
        int rc = diag_check_paths(outputs, 3, inputs, 1);
        if (rc != 0)
            return rc;
    }
    td_error err;
    td_error_clear(&err);
    if (td_severity_config_check(&sev, &err) != TD_OK)
        return diag_usage_error("%s", err.msg);
    const char *path = argv[optind];

    /* The rate is known only once the file is open: read the first probe
     * into a buffer sized from --seconds at the highest rate accepted, then
     * trim.  A first open tells the rate. */
    td_io_recording_opts probe = {.channel = 1, .rate_hz = rate};
    td_io_recording *r0 = td_io_recording_open(path, &probe, &err);
    if (r0 == NULL)
        return diag_fail(&err);
    double fs = td_io_recording_get_info(r0)->sample_rate_hz;
    td_io_recording_close(r0);
    size_t cap = (size_t)ceil(seconds * fs);
    double *x = malloc(cap * sizeof *x), *y = malloc(cap * sizeof *y);
    if (x == NULL || y == NULL) {
        free(x);
        free(y);
        td_error_set(&err, TD_ENOMEM, "%s: %zu samples do not fit in memory; give --seconds",
                     path, cap);
        return diag_fail(&err);
    }
    size_t nx = 0, ny = 0;
    double fsx = 0, fsy = 0;
    double s_m = scale * unit_to_m;
    td_status st = read_probe(path, xsel, 1, rate, s_m, x, cap, &nx, &fsx, &err);
    if (st == TD_OK)
        st = read_probe(path, ysel, 2, rate, s_m, y, cap, &ny, &fsy, &err);
    td_orbit *o = NULL;
    td_orbit_result res;
    td_severity_result zone;
    int have_zone = 0;
    if (st == TD_OK) {
        size_t n = nx < ny ? nx : ny;
        o = td_orbit_alloc(&cfg, n, &err);
        if (o == NULL)
            st = err.code;
        else
            st = td_orbit_measure(o, x, y, n, 1.0 / fsx, td_rpm_to_hz(rpm), &res, &err);
        if (st == TD_OK && rpm > 0.0)
            have_zone = td_severity_shaft(&sev, res.s_pp_m, td_rpm_to_hz(rpm), &zone, NULL) ==
                        TD_OK;
        if (st == TD_OK) {
            char chans[256];
            snprintf(chans, sizeof chans, "%s,%s", xsel ? xsel : "1", ysel ? ysel : "2");
            td_report_orbit rep = {.source_path = path,
                                   .channels = chans,
                                   .sample_rate_hz = fsx,
                                   .samples = n,
                                   .shaft_hz = td_rpm_to_hz(rpm),
                                   .cfg = &cfg,
                                   .res = &res,
                                   .zone = have_zone ? &zone : NULL,
                                   .clearance_m = clearance_um / TD_UM_PER_M};
            sigset_t old;
            diag_hold_signals(&old);
            td_report full = {.norbits = 1, .orbits = &rep};
            diag_outputs out = {.report_path = report_path, .text_path = text_path};
            if (!diag_text_replaces_json(text_path) || json_path != NULL)
                st = td_report_write_orbit_json(&rep, json_path, &err);
            if (st == TD_OK)
                st = diag_outputs_write(&out, &full, &err);
            sigprocmask(SIG_SETMASK, &old, NULL);
        }
    }
    td_orbit_free(o);
    free(x);
    free(y);
    return st == TD_OK ? 0 : diag_fail(&err);
}
