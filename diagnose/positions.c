/*
 * diagnose positions FILE.csv: shaft-position trends per bearing and
 * misalignment across the coupling (arguments, messages, exit codes).
 */
#define _POSIX_C_SOURCE 200809L
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common.h"
#include "outputs.h"
#include "turbodiag/machine.h"
#include "turbodiag/positions.h"
#include "turbodiag/report.h"
#include "turbodiag/units.h"

static const char usage_text[] =
    "usage: diagnose positions [options] FILE.csv\n"
    "Shaft-position trends from proximity-probe average positions: one row per\n"
    "reading (time,bearing,x_um,y_um; time as ISO 8601 date/datetime or seconds),\n"
    "or one row per time with a column pair per bearing (B1_x_um,B1_y_um,...).\n"
    "  --since DATE         baseline: the first reading at or after DATE\n"
    "                       (default: the first reading)\n"
    "  --clearance-um C     bearing radial clearance (default 350)\n"
    "  --coupling A,B       the bearings either side of the coupling (default 2,3)\n"
    "  --watch-um W --alert-um A  misalignment levels: differential movement\n"
    "                       of the coupling bearings in um (default 30 and 60,\n"
    "                       alignment tolerances at 3000 r/min)\n"
    "  --watch F --alert F  the same as fractions of the clearance instead\n"
    "  --absolute           judge eccentricity too (probes zeroed at the centre)\n"
    "  --machine FILE.ini   clearance and coupling bearings from the machine\n"
    "  --json FILE          write the JSON there (default stdout)\n"
    "  --report FILE.html   self-contained HTML report: trend plots per bearing\n"
    "                       with the clearance circle, and the verdicts\n"
    "  --text FILE|-        the same as plain text (\"-\": stdout instead of JSON)\n";

enum { OPT_SINCE = 256, OPT_CLEARANCE, OPT_COUPLING, OPT_WATCH, OPT_ALERT, OPT_WATCH_UM, OPT_ALERT_UM, OPT_ABSOLUTE,
       OPT_MACHINE, OPT_JSON, OPT_REPORT, OPT_TEXT };

static const struct option long_opts[] = {
    {"since", required_argument, NULL, OPT_SINCE},
    {"clearance-um", required_argument, NULL, OPT_CLEARANCE},
    {"coupling", required_argument, NULL, OPT_COUPLING},
    {"watch", required_argument, NULL, OPT_WATCH},
    {"alert", required_argument, NULL, OPT_ALERT},
    {"watch-um", required_argument, NULL, OPT_WATCH_UM},
    {"alert-um", required_argument, NULL, OPT_ALERT_UM},
    {"absolute", no_argument, NULL, OPT_ABSOLUTE},
    {"machine", required_argument, NULL, OPT_MACHINE},
    {"json", required_argument, NULL, OPT_JSON},
    {"report", required_argument, NULL, OPT_REPORT},
    {"text", required_argument, NULL, OPT_TEXT},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

/* The coupling's bearings and clearance from a machine description: the
 * last bearing (largest position) on the driver rotor and the first on the
 * driven one. */
static int from_machine(const char *ini, td_positions_config *cfg)
{
    td_error err;
    td_machine *m = td_machine_load(ini, NULL, 0, &err);
    if (m == NULL)
        return diag_fail(&err);
    if (m->coupling.kind == TD_COUPLING_NONE) {
        td_machine_free(m);
        return diag_usage_error("%s: no [coupling] section: give --coupling A,B", ini);
    }
    long a = -1, b = -1;
    for (size_t i = 0; i < m->nbearings; i++) {
        const td_bearing *br = &m->bearings[i];
        if (br->rotor == m->coupling.driver &&
            (a < 0 || br->position_m > m->bearings[a].position_m))
            a = (long)i;
        if (br->rotor == m->coupling.driven &&
            (b < 0 || br->position_m < m->bearings[b].position_m))
            b = (long)i;
    }
    if (a < 0 || b < 0) {
        td_machine_free(m);
        return diag_usage_error("%s: the coupled rotors need a bearing each", ini);
    }
    snprintf(cfg->coupling_a, sizeof cfg->coupling_a, "%s", m->bearings[a].name);
    snprintf(cfg->coupling_b, sizeof cfg->coupling_b, "%s", m->bearings[b].name);
    cfg->clearance_m = m->bearings[a].radial_clearance_m;
    td_machine_free(m);
    return 0;
}

int diag_cmd_positions(int argc, char **argv)
{
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    const char *json_path = NULL, *machine = NULL, *coupling = NULL;
    const char *report_path = NULL, *text_path = NULL;
    double clearance_um = -1.0, watch = -1.0, alert = -1.0, watch_um = -1.0, alert_um = -1.0;
    int c;
    opterr = 0;
    optind = 1;
    while ((c = getopt_long(argc, argv, ":h", long_opts, NULL)) != -1) {
        switch (c) {
        case OPT_SINCE: {
            bool is_date;
            if (td_positions_parse_time(optarg, strlen(optarg), &cfg.since_t_s, &is_date) != 0)
                return diag_usage_error("--since takes an ISO 8601 date or datetime, or seconds "
                                        "(got \"%s\")",
                                        optarg);
            cfg.use_since = true;
            break;
        }
        case OPT_CLEARANCE:
            if (diag_opt_number("clearance-um", optarg, 1e-3, 1e6, &clearance_um) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_COUPLING:
            coupling = optarg;
            break;
        case OPT_WATCH:
            if (diag_opt_number("watch", optarg, 1e-6, 100, &watch) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_ALERT:
            if (diag_opt_number("alert", optarg, 1e-6, 100, &alert) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_WATCH_UM:
            if (diag_opt_number("watch-um", optarg, 1e-3, 1e6, &watch_um) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_ALERT_UM:
            if (diag_opt_number("alert-um", optarg, 1e-3, 1e6, &alert_um) != 0)
                return td_error_exit_code(TD_EUSAGE);
            break;
        case OPT_ABSOLUTE:
            cfg.absolute_eccentricity = true;
            break;
        case OPT_MACHINE:
            machine = optarg;
            break;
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
            return diag_usage_error("positions: unknown option %s", argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return diag_usage_error("positions: give exactly one FILE.csv");
    {
        const td_ofile_role outputs[] = {
            {json_path, "--json"}, {report_path, "--report"}, {text_path, "--text"}};
        const td_ofile_role inputs[] = {{argv[optind], "positions file"},
                                        {machine, "--machine"}};
        int rc = diag_check_paths(outputs, 3, inputs, 2);
        if (rc != 0)
            return rc;
    }
    /* The machine description first; command-line values override it. */
    if (machine != NULL) {
        int rc = from_machine(machine, &cfg);
        if (rc != 0)
            return rc;
    }
    if (coupling != NULL) {
        const char *comma = strchr(coupling, ',');
        if (comma == NULL || comma == coupling || comma[1] == '\0' ||
            (size_t)(comma - coupling) >= sizeof cfg.coupling_a ||
            strlen(comma + 1) >= sizeof cfg.coupling_b)
            return diag_usage_error("--coupling takes two bearing names A,B (got \"%s\")",
                                    coupling);
        memcpy(cfg.coupling_a, coupling, (size_t)(comma - coupling));
        cfg.coupling_a[comma - coupling] = '\0';
        snprintf(cfg.coupling_b, sizeof cfg.coupling_b, "%s", comma + 1);
    }
    if (clearance_um > 0.0)
        cfg.clearance_m = clearance_um / TD_UM_PER_M;
    if ((watch > 0.0 || alert > 0.0) && (watch_um > 0.0 || alert_um > 0.0))
        return diag_usage_error("positions: give the misalignment levels either in um "
                                "(--watch-um, --alert-um) or as fractions of the clearance "
                                "(--watch, --alert), not both");
    if (watch > 0.0 || alert > 0.0) {
        /* Fractions replace the tolerance defaults in um. */
        cfg.coupling_watch_m = 0.0;
        cfg.coupling_alert_m = 0.0;
    }
    if (watch > 0.0)
        cfg.coupling_watch_fraction = watch;
    if (alert > 0.0)
        cfg.coupling_alert_fraction = alert;
    if (watch_um > 0.0)
        cfg.coupling_watch_m = watch_um / TD_UM_PER_M;
    if (alert_um > 0.0)
        cfg.coupling_alert_m = alert_um / TD_UM_PER_M;

    td_error err;
    td_error_clear(&err);
    if (td_positions_config_check(&cfg, &err) != TD_OK)
        return diag_usage_error("%s", err.msg);
    const char *path = argv[optind];
    td_positions *data = td_positions_read_csv(path, &err);
    if (data == NULL)
        return diag_fail(&err);
    td_positions_result res;
    td_status st = td_positions_analyze(&cfg, data, &res, &err);
    if (st == TD_OK) {
        sigset_t old;
        diag_hold_signals(&old);
        td_report rep = {.positions = data, .positions_cfg = &cfg, .positions_result = &res};
        diag_outputs out = {.report_path = report_path, .text_path = text_path};
        if (!diag_text_replaces_json(text_path) || json_path != NULL)
            st = td_report_write_positions_json(path, data, &cfg, &res, json_path, &err);
        if (st == TD_OK)
            st = diag_outputs_write(&out, &rep, &err);
        sigprocmask(SIG_SETMASK, &old, NULL);
    }
    td_positions_free(data);
    return st == TD_OK ? 0 : diag_fail(&err);
}
