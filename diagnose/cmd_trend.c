/*
 * diagnose trend --history FILE.db [--sensor NAME]: each band's (and
 * order's) level over time from a condition history, with its change and
 * least-squares drift (src/history); with --at/--at-hz the level at
 * chosen orders and frequencies taken from the stored spectra; as a table,
 * JSON or an HTML report (with a waterfall of the stored spectra).
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "common.h"
#include "turbodiag/history.h"
#include "turbodiag/report.h"

static const char usage_text[] =
    "usage: diagnose trend --history FILE.db [options]\n"
    "Prints each band's level over time (dB re 1 m/s2, r.m.s.) for the recordings\n"
    "in a condition history, with its change first to last and its drift\n"
    "(least-squares slope, dB/month).\n"
    "\n"
    "  --history FILE.db    the history written by diagnose --history (an SQLite\n"
    "                       file or postgresql://USER@HOST/DB)\n"
    "  --sensor NAME        only this sensor (default: every sensor)\n"
    "  --machine-name NAME  only this machine\n"
    "  --orders             also list the order lines (1X.., mesh)\n"
    "  --at 1X,2X,80X       spectrum trend at these orders of each recording's stored\n"
    "                       shaft speed (from the stored spectra; not available for a\n"
    "                       recording without a speed)\n"
    "  --at-hz 4000,6250    spectrum trend at these frequencies (Hz)\n"
    "  --json FILE|-        the trend as JSON\n"
    "  --report FILE.html   HTML report with the level plots\n"
    "  --text FILE|-        the table (default: standard output)\n";

enum { OPT_HISTORY = 900, OPT_SENSOR, OPT_MACHINE, OPT_ORDERS, OPT_JSON, OPT_REPORT, OPT_TEXT,
       OPT_AT, OPT_AT_HZ };

/* Points of --at and --at-hz together. */
#define MAX_AT 32

static double db20(double v)
{
    return (isfinite(v) && v > 0.0) ? 20.0 * log10(v) : NAN;
}

static void iso_time(double t_s, char *buf, size_t n)
{
    time_t t = (time_t)floor(t_s);
    struct tm tm;
    if (gmtime_r(&t, &tm) == NULL || strftime(buf, n, "%Y-%m-%dT%H:%M:%SZ", &tm) == 0)
        snprintf(buf, n, "%.0f", t_s);
}

static void write_table(FILE *f, const td_history_trend *t, int orders)
{
    fprintf(f, "%zu recordings\n", t->nrecords);
    for (size_t i = 0; i < t->nseries; i++) {
        const td_history_series *s = &t->series[i];
        if (s->is_order && !orders && !s->from_spectrum)
            continue;
        /* Names come from the command lines that filled the history. */
        char em[1024], es[1024];
        td_report_escape_text(em, sizeof em, s->machine);
        td_report_escape_text(es, sizeof es, s->sensor[0] ? s->sensor : "(no sensor)");
        fprintf(f, "\n%s%s%s %s (%s): %zu points, change ", em, s->machine[0] ? "/" : "", es,
                s->name,
                s->from_spectrum ? (s->is_order ? "order, from the spectra" : "frequency, from the spectra")
                                 : (s->is_order ? "order" : "band"),
                s->n);
        if (isfinite(s->change_db))
            fprintf(f, "%+.2f dB", s->change_db);
        else
            fputs("-", f);
        if (s->have_drift)
            fprintf(f, ", drift %+.3f dB/month\n", s->drift_db_per_month);
        else
            fputs(", drift -\n", f);
        for (size_t j = 0; j < s->n; j++) {
            char when[32];
            iso_time(s->t_s[j], when, sizeof when);
            if (s->from_spectrum && s->freq_hz != NULL && !isfinite(s->freq_hz[j])) {
                fprintf(f, "  %s  not available (no shaft speed stored)\n", when);
                continue;
            }
            fprintf(f, "  %s  %12.5g m/s2  ", when, s->rms_m_s2[j]);
            double d = db20(s->rms_m_s2[j]);
            if (isfinite(d))
                fprintf(f, "%8.2f dB", d);
            else
                fputs("       - dB", f);
            /* Which recording, and where its time came from. */
            if (s->record != NULL && s->record[j] < t->nrecords) {
                const td_history_record *r = &t->records[s->record[j]];
                const char *base = strrchr(r->path, '/');
                char en[1024];
                td_report_escape_text(en, sizeof en, base != NULL ? base + 1 : r->path);
                fprintf(f, "  %s (time from the %s)", en,
                        td_report_time_source_name(r->time_source));
            }
            if (s->from_spectrum && s->freq_hz != NULL)
                fprintf(f, "  at %.2f Hz", s->freq_hz[j]);
            fputc('\n', f);
        }
    }
}

int diag_cmd_trend(int argc, char **argv)
{
    static const struct option opts[] = {{"history", required_argument, NULL, OPT_HISTORY},
                                         {"sensor", required_argument, NULL, OPT_SENSOR},
                                         {"machine-name", required_argument, NULL, OPT_MACHINE},
                                         {"orders", no_argument, NULL, OPT_ORDERS},
                                         {"json", required_argument, NULL, OPT_JSON},
                                         {"report", required_argument, NULL, OPT_REPORT},
                                         {"text", required_argument, NULL, OPT_TEXT},
                                         {"at", required_argument, NULL, OPT_AT},
                                         {"at-hz", required_argument, NULL, OPT_AT_HZ},
                                         {"help", no_argument, NULL, 'h'},
                                         {NULL, 0, NULL, 0}};
    const char *db = NULL, *sensor = NULL, *machine = NULL, *json = NULL, *report = NULL,
               *text = NULL;
    int orders = 0, c;
    td_history_at at[MAX_AT];
    size_t nat = 0;
    td_error perr;
    td_error_clear(&perr);
    optind = 0;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", opts, NULL)) != -1) {
        switch (c) {
        case OPT_HISTORY: db = optarg; break;
        case OPT_SENSOR: sensor = optarg; break;
        case OPT_MACHINE: machine = optarg; break;
        case OPT_ORDERS: orders = 1; break;
        case OPT_JSON: json = optarg; break;
        case OPT_REPORT: report = optarg; break;
        case OPT_TEXT: text = optarg; break;
        case OPT_AT:
        case OPT_AT_HZ:
            if (td_history_at_parse(optarg, c == OPT_AT, at, MAX_AT, &nat, &perr) != TD_OK)
                return diag_usage_error("%s", perr.msg);
            break;
        case 'h':
            fputs(usage_text, stdout);
            return 0;
        case ':':
            return diag_usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return diag_usage_error("trend: unknown option %s", argv[optind - 1]);
        }
    }
    if (db == NULL)
        return diag_usage_error("trend needs --history FILE.db");
    if (optind != argc)
        return diag_usage_error("trend takes no recordings (got \"%s\")", argv[optind]);
    {
        const td_ofile_role outputs[] = {{json, "--json"}, {report, "--report"}, {text, "--text"}};
        const td_ofile_role inputs[] = {{db, "--history"}};
        int rc = diag_check_paths(outputs, 3, inputs, 1);
        if (rc != 0)
            return rc;
    }
    td_error err;
    td_error_clear(&err);
    /* A reader: read-only, never creating a file or tables. */
    td_history *h = td_history_open_readonly(db, &err);
    if (h == NULL)
        return diag_fail(&err);
    td_history_trend *t = NULL;
    td_history_spectra *sp = NULL;
    td_status st = td_history_trend_query(h, machine, sensor, &t, &err);
    /* The stored spectra, for the waterfall and the --at points. */
    if (st == TD_OK && (report != NULL || nat > 0))
        st = td_history_spectra_query(h, machine, sensor, &sp, &err);
    td_history_close(h);
    if (st == TD_OK && nat > 0)
        st = td_history_spectrum_trend(sp, at, nat, t, &err);
    /* Say why --at gave nothing, rather than print an empty answer. */
    if (st == TD_OK && nat > 0 && sp->n == 0)
        fprintf(stderr,
                "diagnose: warning: %s: no recording%s has a stored spectrum (entries written "
                "before the history kept spectra have none), so --at and --at-hz have nothing "
                "to show\n",
                db, sensor != NULL || machine != NULL ? " of this machine and sensor" : "");
    if (st != TD_OK) {
        td_history_trend_free(t);
        td_history_spectra_free(sp);
        return diag_fail(&err);
    }

    sigset_t old;
    diag_hold_signals(&old);
    if (json != NULL)
        st = td_report_write_trend_json(t, json, &err);
    if (st == TD_OK && report != NULL) {
        td_report rep = {.machine_name = machine, .sensor_name = sensor, .trend = t,
                         .spectra = sp};
        st = td_report_write_html(&rep, report, &err);
    }
    if (st == TD_OK && (text != NULL || (json == NULL && report == NULL))) {
        if (text == NULL || strcmp(text, "-") == 0) {
            write_table(stdout, t, orders);
            fflush(stdout);
        } else {
            td_ofile *of = td_ofile_open(text, &err);
            if (of == NULL) {
                st = err.code;
            } else {
                write_table(td_ofile_stream(of), t, orders);
                st = td_ofile_commit(of, &err);
            }
        }
    }
    sigprocmask(SIG_SETMASK, &old, NULL);
    td_history_trend_free(t);
    td_history_spectra_free(sp);
    return st == TD_OK ? 0 : diag_fail(&err);
}
