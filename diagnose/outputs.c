/* The report outputs and analysis input options shared by several
 * subcommands (see outputs.h). */
#define _POSIX_C_SOURCE 200809L
#include "outputs.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "common.h"
#include "turbodiag/history.h"
#include "turbodiag/io.h"
#include "turbodiag/parse.h"
#include "turbodiag/positions.h"
#include "turbodiag/units.h"

const char diag_output_usage[] =
    "report:\n"
    "  --report FILE.html   self-contained HTML report (opens offline)\n"
    "  --text FILE|-        plain-text summary (\"-\": standard output, then no\n"
    "                       JSON there unless --json FILE)\n"
    "  --history FILE.db    append the recording to a condition history (SQLite),\n"
    "                       or postgresql://USER@HOST/DB for a PostgreSQL server\n"
    "  --machine-name NAME  machine name for the report and history\n"
    "  --sensor NAME        sensor name for the report and history\n"
    "  --recorded-at TIME   recording time, ISO 8601 (UTC unless an offset is\n"
    "                       given) or Unix seconds (default: the file's own date:\n"
    "                       WAV/RF64 BEXT or LIST date, a CSV ISO 8601 time\n"
    "                       column; else its mtime)\n"
    "  --time-from-name PATTERN  the recording time in the file name, a strptime\n"
    "                       pattern, e.g. '%Y%m%d_%H%M%S' for B2_20260104_101500.wav\n";

const char diag_input_usage[] =
    "input and analysis (as for diagnose RECORDING):\n"
    "  --channel N  --column C  --rate HZ  --scale X  --units U (m/s2, g, m/s, mm/s, in/s, m, um, mil)\n"
    "  --sensitivity MV_PER_G --full-scale-v V\n"
    "  --window hann|flattop|rect  --overlap F  --resolution HZ\n"
    "  --speed-rpm R  --tach CH --pulses-per-rev N  --packets N  --band NAME:LO:HI  --peaks N\n"
    "  --variable NAME  --rate-variable NAME   (MATLAB .mat files)\n"
    "  --delimiter ,|;|tab   (CSV; ';' or tab makes ',' the decimal mark)\n"
    "machine knowledge (docs/diagnose.md):\n"
    "  --shaft NAME=RATIO,...   shaft train, ratios to the reference shaft (1/3 allowed)\n"
    "  --bearing [NAME@SHAFT:]BPFO=..,BPFI=..,BSF=..,FTF=..  or  ..:n=..,d_mm=..,D_mm=..\n"
    "                           a rolling-element bearing (repeatable)\n"
    "  --mesh NAME=ORDER,...    gear mesh orders of the reference shaft\n"
    "  --machine-class C        turbine_train, motor, pump, fan, gearbox, compressor,\n"
    "                           generic (sets the default ISO part)\n"
    "  --iso PART               ISO zones, e.g. 10816-3:group2:rigid\n"
    "  --envelope-band LO:HI    bearings' demodulation band in Hz (default: the\n"
    "                           fast kurtogram chooses it)\n";

int diag_outputs_option(diag_outputs *o, int c, const char *arg)
{
    switch (c) {
    case DIAG_OPT_REPORT:
        o->report_path = arg;
        return 1;
    case DIAG_OPT_TEXT:
        o->text_path = arg;
        return 1;
    case DIAG_OPT_HISTORY:
        o->history_path = arg;
        return 1;
    case DIAG_OPT_MACHINE_NAME:
        o->machine_name = arg;
        return 1;
    case DIAG_OPT_SENSOR:
        o->sensor = arg;
        return 1;
    case DIAG_OPT_TIME_FROM_NAME:
        if (strstr(arg, "%Y") == NULL) {
            diag_usage_error("--time-from-name takes a strptime pattern with at least %%Y, "
                             "e.g. '%%Y%%m%%d_%%H%%M%%S' (got \"%s\")",
                             arg);
            return -1;
        }
        o->time_from_name = arg;
        return 1;
    case DIAG_OPT_RECORDED_AT: {
        bool is_date;
        int rc = td_positions_parse_time(arg, strlen(arg), &o->recorded_t_s, &is_date);
        if (rc == -2) {
            diag_usage_error("--recorded-at: \"%s\" Unix seconds is not finite or beyond "
                             "+-%.0f s (the year 9999)",
                             arg, TD_POSITIONS_MAX_TIME_S);
            return -1;
        }
        if (rc != 0) {
            diag_usage_error("--recorded-at takes an ISO 8601 date/time or Unix seconds "
                             "(got \"%s\")",
                             arg);
            return -1;
        }
        o->have_recorded_at = true;
        return 1;
    }
    default:
        return 0;
    }
}

td_status diag_outputs_recording_time(const diag_outputs *o, const td_analysis_result *r,
                                     double *t_s, const char **source, td_error *err)
{
    /* What the user states first, then what the file says of itself, and
     * the modification time (which a copy resets) only as the last resort. */
    if (o->have_recorded_at) {
        *t_s = o->recorded_t_s;
        *source = "option";
        return TD_OK;
    }
    if (o->time_from_name != NULL) {
        *source = "name";
        return td_io_time_from_name(r->path, o->time_from_name, t_s, err);
    }
    if (r->have_start_time && r->start_time_source[0] != '\0') {
        *t_s = r->start_unix_s;
        *source = r->start_time_source;
        return TD_OK;
    }
    struct stat sb;
    if (stat(r->path, &sb) != 0)
        return td_error_set(err, TD_EIO, "%s: cannot stat for its time", r->path);
    *t_s = (double)sb.st_mtime;
    *source = "mtime";
    return TD_OK;
}

td_status diag_outputs_history_append(const diag_outputs *o, td_history *h,
                                      const td_report *rep, td_error *err)
{
    double t = 0.0;
    const char *source = NULL;
    td_status st = diag_outputs_recording_time(o, rep->current, &t, &source, err);
    if (st != TD_OK)
        return st;
    td_history_entry e = {.path = rep->current->path,
                          .machine = o->machine_name != NULL ? o->machine_name : "",
                          .sensor = o->sensor != NULL ? o->sensor : "",
                          .recorded_t_s = t,
                          .time_source = source,
                          .result = rep->current,
                          .rules = rep->rules,
                          .velocity_zone = rep->velocity_zone};
    return td_history_append(h, &e, NULL, err);
}

int diag_text_replaces_json(const char *text_path)
{
    return text_path != NULL && strcmp(text_path, "-") == 0;
}

td_status diag_outputs_write(const diag_outputs *o, td_report *rep, td_error *err)
{
    rep->machine_name = o->machine_name;
    rep->sensor_name = o->sensor;
    /* The report's header names the recording time as the history stores
     * it, and where it came from (diag_outputs_recording_time). */
    if (o->have_recorded_at) {
        rep->have_recorded_t = true;
        rep->recorded_t_s = o->recorded_t_s;
        rep->recorded_source = "option";
    } else if (rep->current != NULL &&
               (o->report_path != NULL || o->text_path != NULL || o->history_path != NULL)) {
        td_error terr;
        td_error_clear(&terr);
        if (diag_outputs_recording_time(o, rep->current, &rep->recorded_t_s,
                                        &rep->recorded_source, &terr) == TD_OK)
            rep->have_recorded_t = true;
        else if (o->time_from_name != NULL)
            return td_error_set(err, terr.code, "%s", terr.msg); /* the name was promised */
    }
    td_status st = TD_OK;
    if (o->report_path != NULL)
        st = td_report_write_html(rep, o->report_path, err);
    if (st == TD_OK && o->text_path != NULL)
        st = td_report_write_text(rep, o->text_path, err);
    if (st == TD_OK && o->history_path != NULL && rep->current != NULL) {
        td_history *h = td_history_open(o->history_path, err);
        if (h == NULL)
            return err->code;
        st = diag_outputs_history_append(o, h, rep, err);
        td_history_close(h);
    }
    return st;
}

int diag_baseline_input_option(diag_baseline_input *b, int c, const char *arg)
{
    if (c == DIAG_OPT_BASELINE_VARIABLE) {
        b->variable = arg;
        return 1;
    }
    if (c == DIAG_OPT_BASELINE_RATE)
        return diag_opt_number("baseline-rate", arg, 1e-6, 1e9, &b->rate_hz) != 0 ? -1 : 1;
    return 0;
}

bool diag_baseline_input_given(const diag_baseline_input *b)
{
    return b->variable != NULL || b->rate_hz > 0.0;
}

td_analysis_config diag_baseline_config(const td_analysis_config *cfg,
                                        const diag_baseline_input *b)
{
    td_analysis_config out = *cfg;
    if (b->variable != NULL)
        out.variable = b->variable;
    if (b->rate_hz > 0.0)
        out.rate_hz = b->rate_hz;
    return out;
}

void diag_input_init(diag_input *in)
{
    memset(in, 0, sizeof *in);
    /* The pipeline's defaults (td_pipeline_config_init): no speed, no
     * coupling, no coupling bands until they are given. */
    td_pipeline_config pdef;
    td_pipeline_config_init(&pdef);
    in->cfg = pdef.analysis;
    in->cal.units = "m/s2";
    in->cal.scale = 1.0;
}

/* The velocity zones of the ISO part that now applies (the --iso given,
 * else the class's default). */
static int apply_iso(td_pipeline_config *pcfg, const char *opt)
{
    td_error err;
    const char *iso = td_kinematics_iso_part(&pcfg->kin);
    if (iso != NULL && td_severity_config_from_iso(&pcfg->severity, iso, &err) != TD_OK)
        return diag_usage_error("%s: %s", opt, err.msg), -1;
    return 1;
}

/* The machine-knowledge options, onto in->pcfg as they come. */
static int kinematics_option(diag_input *in, int c, const char *arg)
{
    static const char *const names[] = {"--shaft", "--bearing", "--mesh", "--iso",
                                        "--machine-class"};
    const char *opt = names[c - DIAG_OPT_IN_SHAFT];
    if (in->pcfg == NULL)
        return diag_usage_error("%s: this subcommand does not diagnose, so it takes no machine "
                                "knowledge",
                                opt),
               -1;
    td_kinematics *k = &in->pcfg->kin;
    td_error err;
    td_status st = TD_OK;
    switch (c) {
    case DIAG_OPT_IN_SHAFT:
        st = td_kinematics_parse_shafts(k, arg, opt, &err);
        break;
    case DIAG_OPT_IN_BEARING:
        st = td_kinematics_parse_bearing(k, arg, opt, &err);
        break;
    case DIAG_OPT_IN_MESH:
        st = td_kinematics_parse_meshes(k, arg, opt, &err);
        break;
    case DIAG_OPT_IN_ISO:
        st = td_kinematics_set_iso(k, arg, opt, &err);
        if (st == TD_OK)
            return apply_iso(in->pcfg, opt);
        break;
    default:
        st = td_kinematics_set_class(k, arg, opt, &err);
        if (st == TD_OK)
            return apply_iso(in->pcfg, opt);
        break;
    }
    if (st != TD_OK)
        return diag_usage_error("%s", err.msg), -1;
    return 1;
}

int diag_input_option(diag_input *in, int c, const char *arg)
{
    double v;
    long whole;
    td_error err;
    if (c >= DIAG_OPT_IN_SHAFT && c <= DIAG_OPT_IN_MACHINE_CLASS)
        return kinematics_option(in, c, arg);
    if (c == DIAG_OPT_IN_ENVELOPE_BAND) {
        double b[2];
        if (diag_opt_numbers("envelope-band", arg, ':', 2, "LO:HI in Hz", b) != 0)
            return -1;
        if (!(b[0] >= 0.0 && b[1] > b[0]))
            return diag_usage_error("--envelope-band: need 0 <= LO < HI (got %g:%g)", b[0], b[1]),
                   -1;
        if (in->pcfg == NULL)
            return diag_usage_error("--envelope-band is not an option of this command"), -1;
        in->pcfg->detect.envelope_lo_hz = b[0];
        in->pcfg->detect.envelope_hi_hz = b[1];
        return 1;
    }
    switch (c) {
    case DIAG_OPT_IN_CHANNEL:
        if (diag_opt_whole("channel", arg, 1, 1024, &whole) != 0)
            return -1;
        in->cfg.channel = (int)whole;
        return 1;
    case DIAG_OPT_IN_COLUMN:
        in->cfg.column = arg;
        return 1;
    case DIAG_OPT_IN_RATE:
        return diag_opt_number("rate", arg, 1e-9, 1e9, &in->cfg.rate_hz) != 0 ? -1 : 1;
    case DIAG_OPT_IN_SCALE:
        in->have_scale = true;
        return diag_opt_number("scale", arg, 1e-300, 1e300, &in->cal.scale) != 0 ? -1 : 1;
    case DIAG_OPT_IN_SENSITIVITY:
        return diag_opt_number("sensitivity", arg, 1e-9, 1e9, &in->sensitivity) != 0 ? -1 : 1;
    case DIAG_OPT_IN_FULL_SCALE:
        return diag_opt_number("full-scale-v", arg, 1e-9, 1e9, &in->full_scale) != 0 ? -1 : 1;
    case DIAG_OPT_IN_UNITS: {
        td_io_quantity q;
        double f;
        if (td_io_unit_parse(arg, &q, &f, &err) != TD_OK)
            return diag_usage_error("--units: %s", err.msg), -1;
        in->cal.units = arg;
        in->units_given = true;
        return 1;
    }
    case DIAG_OPT_IN_WINDOW:
        if (td_spectrum_window_from_name(arg, &in->cfg.window, &err) != TD_OK)
            return diag_usage_error("--window: %s", err.msg), -1;
        return 1;
    case DIAG_OPT_IN_OVERLAP:
        return diag_opt_number("overlap", arg, 0.0, 0.99, &in->cfg.overlap) != 0 ? -1 : 1;
    case DIAG_OPT_IN_RESOLUTION:
        return diag_opt_number("resolution", arg, 1e-6, 1e6, &in->cfg.resolution_hz) != 0 ? -1
                                                                                          : 1;
    case DIAG_OPT_IN_SPEED:
        if (diag_opt_number("speed-rpm", arg, 1e-3, 1e6, &v) != 0)
            return -1;
        in->cfg.speed_hz = td_rpm_to_hz(v);
        in->cfg.speed_source = "option";
        return 1;
    case DIAG_OPT_IN_TACH:
        if (diag_opt_whole("tach", arg, 1, 4096, &whole) != 0)
            return -1;
        in->cfg.tach_channel = (int)whole;
        if (!(in->cfg.pulses_per_rev >= 1.0))
            in->cfg.pulses_per_rev = 1.0;
        return 1;
    case DIAG_OPT_IN_PULSES_PER_REV:
        if (diag_opt_whole("pulses-per-rev", arg, 1, 100000, &whole) != 0)
            return -1;
        in->cfg.pulses_per_rev = (double)whole;
        return 1;
    case DIAG_OPT_IN_PACKETS:
        if (diag_opt_whole("packets", arg, 2, 10000, &whole) != 0)
            return -1;
        in->cfg.packets = (unsigned)whole;
        /* The coupling's packets are machine knowledge too: with them the
         * coupling rules apply. */
        if (in->pcfg != NULL)
            in->pcfg->kin.coupling_packets = (unsigned)whole;
        return 1;
    case DIAG_OPT_IN_BAND:
        if (td_analysis_config_parse_band(&in->cfg, arg, &err) != TD_OK)
            return diag_usage_error("%s", err.msg), -1;
        return 1;
    case DIAG_OPT_IN_VARIABLE:
        in->cfg.variable = arg;
        return 1;
    case DIAG_OPT_IN_RATE_VARIABLE:
        in->cfg.rate_variable = arg;
        return 1;
    case DIAG_OPT_IN_DELIMITER:
        /* The CSV field delimiter instead of the detected one: ';' (or tab)
         * also reads a one-column file of decimal-comma numbers. */
        if (strcmp(arg, ",") == 0 || strcmp(arg, ";") == 0)
            in->cfg.delimiter = arg[0];
        else if (strcmp(arg, "tab") == 0 || strcmp(arg, "\t") == 0)
            in->cfg.delimiter = '\t';
        else {
            diag_usage_error("--delimiter takes ',', ';' or tab (got \"%s\")", arg);
            return -1;
        }
        return 1;
    case DIAG_OPT_IN_PEAKS:
        if (diag_opt_whole("peaks", arg, 0, TD_ANALYSIS_MAX_PEAKS, &whole) != 0)
            return -1;
        in->cfg.max_peaks = (size_t)whole;
        return 1;
    default:
        return 0;
    }
}

int diag_input_finish(diag_input *in)
{
    if ((in->sensitivity > 0.0) != (in->full_scale > 0.0))
        return diag_usage_error("--sensitivity and --full-scale-v go together"), -1;
    if (in->sensitivity > 0.0) {
        if (in->have_scale)
            return diag_usage_error("give either --scale or --sensitivity, not both"), -1;
        if (in->units_given && strcmp(in->cal.units, "g") != 0)
            return diag_usage_error("--sensitivity gives values in g; drop --units m/s2"), -1;
        /* A normalised sample of 1 is full_scale volts = full_scale /
         * (sensitivity / 1000) g. */
        in->cal.scale = in->full_scale / (in->sensitivity * 1e-3);
        in->cal.units = "g";
        in->cal.sensitivity_mv_per_g = in->sensitivity;
        in->cal.full_scale_v = in->full_scale;
    }
    /* The unit goes to the reader (which reads a CSV header's unit when
     * none is given); the caller takes the unit used from the result. */
    td_io_quantity q = TD_QUANTITY_ACCELERATION;
    double to_si = 1.0;
    (void)td_io_unit_parse(in->cal.units, &q, &to_si, NULL);
    in->cal.scale_to_si = in->cal.scale * to_si;
    in->cfg.scale = in->cal.scale;
    in->cfg.unit = in->units_given || in->sensitivity > 0.0 ? in->cal.units : NULL;
    snprintf(in->cfg.units, sizeof in->cfg.units, "%s", in->cal.units);
    return 0;
}
