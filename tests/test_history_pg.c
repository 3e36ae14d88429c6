/* The condition history on a PostgreSQL server (src/history/pg.c,
 * --history postgresql://...), against a real server that this test
 * starts in its scratch folder (tests/support/pgscratch.sh: initdb and
 * pg_ctl, a unix socket there, run as nobody when the test runs as root)
 * and stops at the end.  Without PostgreSQL's server binaries every case
 * is skipped with one line.
 *
 * Shows: four scans of 250 recordings each writing to one database at once
 * store exactly 1,000 entries, each machine's apart, and diagnose trend
 * prints byte for byte what it prints for the same scans into an SQLite
 * history; concurrent scans of the same recordings replace, never
 * duplicate; td_history_previous_levels answers as on SQLite; the stored
 * spectra (schema version 2) read back field for field and line for line
 * as SQLite's, and trend --at/--at-hz and --report print what they print
 * on SQLite; a version-1 history is read as it is (no spectra) and
 * migrated by a writer with its entries kept; a stored spectrum shorter
 * than it declares is refused; GNU
 * parallel --sshlogin : (the fleet form of docs/fleet.md) writes to the
 * server as well; and the error paths: a malformed URI, a server that is
 * down, a role the server refuses, another program's database (and the
 * history beside it in a schema of its own) and another schema version,
 * each with its exit status, the password never shown, and no output
 * written. */
#define _XOPEN_SOURCE 700
#include "tdtest.h"

#include <fcntl.h>
#include <libpq-fe.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "turbodiag/history.h"
#include "turbodiag/io.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static char dir[4096];
static char uri[4600];   /* the server's "postgres" database */
static char sockenc[4600]; /* the socket folder, percent-encoded */
static char diag[4096];    /* bin/diagnose, absolute: commands run in dir */

/* The recordings' options: a turbine with an 80-tooth coupling, 8 Hz
 * resolution on 0.25 s recordings at 16384 Hz (4 segments each). */
#define OPTS "--speed-rpm 3000 --packets 80 --resolution 8"
#define PER_MACHINE 250
#define MACHINES 4

/* A recording: the 4 kHz mesh tone and a damage tone of amplitude dmg at
 * 6.25 kHz; its modification time t_s (the time the history stores). */
static void write_rec(const char *path, double dmg, double t_s)
{
    size_t n = 4096;
    double *x = malloc(n * sizeof *x);
    assert_non_null(x);
    for (size_t i = 0; i < n; i++) {
        double t = (double)i / 16384.0;
        x[i] = 0.3 * sin(2 * M_PI * 4000.0 * t) + dmg * sin(2 * M_PI * 6250.0 * t) +
               1e-3 * sin(2 * M_PI * 1234.5 * t);
    }
    td_error err;
    assert_int_equal(td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, 16384.0, 1, x, n,
                                            &err),
                     TD_OK);
    free(x);
    struct timespec ts[2] = {{.tv_sec = (time_t)t_s}, {.tv_sec = (time_t)t_s}};
    assert_int_equal(utimensat(AT_FDCWD, path, ts, 0), 0);
}

/* The URI of database db on the test's server (user extra before '@'). */
static void db_uri(char *buf, size_t n, const char *user, const char *db)
{
    snprintf(buf, n, "postgresql://%s@%s/%s", user, sockenc, db);
}

/* Run SQL on database db of the test's server (test set-up only). */
static void sql_on(const char *db, const char *sql)
{
    char u[4700];
    db_uri(u, sizeof u, "td", db);
    PGconn *c = PQconnectdb(u);
    assert_int_equal(PQstatus(c), CONNECTION_OK);
    PGresult *r = PQexec(c, sql);
    if (PQresultStatus(r) != PGRES_COMMAND_OK && PQresultStatus(r) != PGRES_TUPLES_OK)
        fail_msg("%s: %s", sql, PQerrorMessage(c));
    PQclear(r);
    PQfinish(c);
}

static void make_db(const char *name)
{
    char sql[128];
    snprintf(sql, sizeof sql, "CREATE DATABASE %s", name);
    sql_on("postgres", sql);
}

static size_t count_rows(const char *history)
{
    td_error err;
    td_history *h = td_history_open_readonly(history, &err);
    if (h == NULL)
        fail_msg("%s", err.msg);
    size_t n = 0;
    if (td_history_count(h, &n, &err) != TD_OK || td_history_check(h, &err) != TD_OK)
        fail_msg("%s", err.msg);
    td_history_close(h);
    return n;
}

/* diagnose trend's output (table or --json) for history, filtered by
 * extra options; malloc'ed. */
static char *trend(const char *history, const char *extra)
{
    char cmd[12000], *out = NULL, *errs = NULL;
    snprintf(cmd, sizeof cmd, "%s trend --history '%s' %s", diag, history,
             extra);
    int rc = td_test_run(cmd, &out, &errs);
    if (rc != 0)
        fail_msg("trend exit %d: %s", rc, errs != NULL ? errs : "");
    free(errs);
    return out;
}

/* MACHINES scans at once, each of its machine's folder, into history. */
static void scan_all_at_once(const char *history, const char *tag)
{
    char cmd[16000];
    snprintf(cmd, sizeof cmd,
             "cd '%s' && for k in 1 2 3 4; do (%s scan " OPTS " -j 2 --history '%s' "
             "--machine-name M$k --sensor B1 m$k >%s$k.jsonl 2>%s$k.err; echo $? >%s$k.rc) & "
             "done; wait",
             dir, diag, history, tag, tag, tag);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    for (int k = 1; k <= MACHINES; k++) {
        char p[4300];
        snprintf(p, sizeof p, "%s/%s%d.rc", dir, tag, k);
        char *rc = td_test_slurp(p, NULL);
        assert_non_null(rc);
        if (atoi(rc) != 0) {
            snprintf(p, sizeof p, "%s/%s%d.err", dir, tag, k);
            char *e = td_test_slurp(p, NULL);
            fail_msg("scan %d exit %s: %.2000s", k, rc, e != NULL ? e : "");
        }
        free(rc);
    }
}

/* 4 x 250 recordings at once: 1,000 entries, 250 per machine, and the
 * trend (table, per machine, JSON) identical to the SQLite history's. */
static void four_scans_at_once_store_1000_as_sqlite(void **state)
{
    (void)state;
    char hist[4700];
    make_db("fleet");
    db_uri(hist, sizeof hist, "td", "fleet");
    scan_all_at_once(hist, "pg");
    assert_int_equal(count_rows(hist), MACHINES * PER_MACHINE);

    char lite[4300];
    snprintf(lite, sizeof lite, "%s/fleet.db", dir);
    scan_all_at_once(lite, "lite");
    assert_int_equal(count_rows(lite), MACHINES * PER_MACHINE);

    static const char *const views[] = {"", "--orders", "--machine-name M3", "--json -"};
    for (size_t v = 0; v < sizeof views / sizeof views[0]; v++) {
        char *a = trend(hist, views[v]), *b = trend(lite, views[v]);
        assert_non_null(a);
        assert_non_null(b);
        assert_true(strlen(a) > 1000);
        if (strcmp(a, b) != 0)
            fail_msg("trend %s differs between PostgreSQL and SQLite", views[v]);
        if (v == 2) {
            /* Only M3's recordings, all of them. */
            char want[64];
            snprintf(want, sizeof want, "%d recordings", PER_MACHINE);
            assert_non_null(strstr(a, want));
            assert_null(strstr(a, "M1/"));
        }
        free(a);
        free(b);
    }
}

/* The verdict before a recording's (the alarms' question) is the same
 * entry in both backends: for a recording of M2, M2's latest other entry
 * stored (td_history_previous_levels), its last recording. */
static void previous_levels_as_sqlite(void **state)
{
    (void)state;
    char hist[4700], lite[4300], rec[4300], id[TD_HISTORY_ID_MAX];
    db_uri(hist, sizeof hist, "td", "fleet");
    snprintf(lite, sizeof lite, "%s/fleet.db", dir);
    snprintf(rec, sizeof rec, "%s/m2/r0100.wav", dir);
    td_error err;
    assert_int_equal(td_history_content_id(rec, id, &err), TD_OK);
    td_history_levels self[2], prev[2];
    const char *names[2] = {hist, lite};
    for (int b = 0; b < 2; b++) {
        td_history *h = td_history_open_readonly(names[b], &err);
        if (h == NULL)
            fail_msg("%s", err.msg);
        long long last = 0;
        assert_int_equal(td_history_last_id(h, &last, &err), TD_OK);
        assert_true(last >= MACHINES * PER_MACHINE);
        if (td_history_previous_levels(h, "M2", "B1", rec, id, last, &self[b], &prev[b], &err) !=
            TD_OK)
            fail_msg("%s", err.msg);
        td_history_close(h);
        assert_true(self[b].found);
        assert_true(prev[b].found);
        assert_non_null(strstr(prev[b].path, "/m2/r0249.wav"));
        td_assert_near(prev[b].recorded_t_s - self[b].recorded_t_s, 149 * 3600.0, 0.0);
        assert_true(prev[b].nfaults >= 1);
    }
    assert_string_equal(prev[0].path, prev[1].path);
    assert_string_equal(prev[0].content_id, prev[1].content_id);
    assert_string_equal(prev[0].verdict, prev[1].verdict);
    assert_string_equal(prev[0].time_source, prev[1].time_source);
    assert_int_equal(prev[0].nfaults, prev[1].nfaults);
    for (size_t f = 0; f < prev[0].nfaults; f++) {
        assert_string_equal(prev[0].fault[f], prev[1].fault[f]);
        assert_string_equal(prev[0].level[f], prev[1].level[f]);
    }
}

/* The same 30 recordings scanned by three scans at once, then once more:
 * each recording is one entry (replaced, never duplicated). */
static void concurrent_rescans_replace(void **state)
{
    (void)state;
    char hist[4700], cmd[16000];
    make_db("again");
    db_uri(hist, sizeof hist, "td", "again");
    snprintf(cmd, sizeof cmd,
             "cd '%s' && mkdir -p again && cp m1/r00[0-2]?.wav again/ && "
             "for k in 1 2 3; do %s scan " OPTS " -j 2 --history '%s' --machine-name M1 "
             "--sensor B1 again >/dev/null 2>&1 & done; wait; "
             "%s scan " OPTS " --history '%s' --machine-name M1 --sensor B1 again",
             dir, diag, hist, diag, hist);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    assert_int_equal(count_rows(hist), 30);
}

/* GNU parallel with --sshlogin ':' (the local machine through parallel's
 * remote-execution path), one job per machine folder, all writing to one
 * server: every recording stored, each machine's trend its own. */
static void gnu_parallel_sshlogin_writes_to_one_server(void **state)
{
    (void)state;
    char cmd[16000];
    if (td_test_run("command -v parallel", NULL, NULL) != 0) {
        printf("  (GNU parallel not installed: the fleet case is skipped)\n");
        return;
    }
    char hist[4700];
    make_db("parallel");
    db_uri(hist, sizeof hist, "td", "parallel");
    snprintf(cmd, sizeof cmd,
             "cd '%s' && mkdir -p fleet/M1 fleet/M2 fleet/M3 && cp m1/r00[0-1]?.wav fleet/M1/ && "
             "cp m2/r00[0-1]?.wav fleet/M2/ && cp m3/r00[0-1]?.wav fleet/M3/ && "
             "parallel --will-cite --sshlogin : --jobs 2 %s scan " OPTS " -j 1 --history '%s' "
             "--machine-name {/} --sensor B1 --jsonl {}.jsonl {} ::: \"$PWD\"/fleet/M*",
             dir, diag, hist);
    char *errs = NULL;
    int rc = td_test_run(cmd, NULL, &errs);
    if (rc != 0)
        fail_msg("parallel exit %d: %s", rc, errs != NULL ? errs : "");
    free(errs);
    assert_int_equal(count_rows(hist), 60);
    char *t = trend(hist, "--machine-name M2");
    assert_non_null(strstr(t, "20 recordings"));
    assert_null(strstr(t, "M1/"));
    assert_non_null(strstr(t, "M2/B1 mesh (band): 20 points"));
    free(t);
}

/* Runs diagnose on one recording with --history h and --json; the exit
 * status, stderr in *errs, and no JSON written. */
static int diagnose_refused(const char *h, char **errs)
{
    char cmd[12000], json[4300];
    snprintf(json, sizeof json, "%s/refused.json", dir);
    unlink(json);
    snprintf(cmd, sizeof cmd, "%s " OPTS " --history '%s' --json '%s' '%s/m1/r0001.wav'",
             diag, h, json, dir);
    int rc = td_test_run(cmd, NULL, errs);
    assert_int_equal(access(json, F_OK), -1);
    return rc;
}

static void malformed_uri_is_a_usage_value_error(void **state)
{
    (void)state;
    char h[4700], *errs = NULL;
    snprintf(h, sizeof h, "postgresql://td:s3cret@%s/postgres?nosuchoption=1", sockenc);
    int rc = diagnose_refused(h, &errs);
    if (rc != 2)
        fail_msg("exit %d: %s", rc, errs);
    assert_non_null(strstr(errs, "not a valid PostgreSQL connection string"));
    assert_non_null(strstr(errs, "td:***@"));
    assert_null(strstr(errs, "s3cret"));
    free(errs);
    /* key=value strings too, the password redacted there as well. */
    snprintf(h, sizeof h, "host=/nonexistent password=s3cret-kv nosuchoption=x");
    assert_int_equal(diagnose_refused(h, &errs), 2);
    assert_non_null(strstr(errs, "password=***"));
    assert_null(strstr(errs, "s3cret-kv"));
    free(errs);
}

/* A server that is down (no socket in the folder) and a role the server
 * does not know: exit 3, before any analysis (scan writes no line). */
static void server_down_or_refusing_exits_3_before_analysing(void **state)
{
    (void)state;
    char h[4700], *errs = NULL, *out = NULL, cmd[12000];
    snprintf(h, sizeof h, "postgresql://td:s3cret@%%2Fnonexistent%%2Fsocket/postgres");
    assert_int_equal(diagnose_refused(h, &errs), 3);
    assert_non_null(strstr(errs, "cannot connect to the history"));
    assert_non_null(strstr(errs, "postgresql://td:***@%2Fnonexistent%2Fsocket/postgres"));
    assert_null(strstr(errs, "s3cret"));
    free(errs);
    snprintf(cmd, sizeof cmd, "%s scan " OPTS " --history '%s' '%s/m1'", diag,
             h, dir);
    assert_int_equal(td_test_run(cmd, &out, &errs), 3);
    assert_string_equal(out, "");
    assert_non_null(strstr(errs, "cannot connect to the history"));
    free(out);
    free(errs);
    snprintf(cmd, sizeof cmd, "%s trend --history '%s'", diag, h);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 3);

    db_uri(h, sizeof h, "intruder", "postgres");
    assert_int_equal(diagnose_refused(h, &errs), 3);
    assert_non_null(strstr(errs, "role \"intruder\" does not exist"));
    free(errs);
}

/* Another program's tables: refused (exit 4) with the tables named and left
 * as they were; another schema version too; an empty database is no
 * history for trend. */
static void foreign_or_other_version_refused_unchanged(void **state)
{
    (void)state;
    char h[4700], *errs = NULL, cmd[12000];
    make_db("otherapp");
    sql_on("otherapp", "CREATE TABLE users(name text); INSERT INTO users VALUES ('ann')");
    db_uri(h, sizeof h, "td", "otherapp");
    assert_int_equal(diagnose_refused(h, &errs), 4);
    assert_non_null(strstr(errs, "is a PostgreSQL database of another program (tables: users)"));
    free(errs);
    snprintf(cmd, sizeof cmd, "%s trend --history '%s'", diag, h);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "another program"));
    free(errs);
    /* Untouched: no history table was added. */
    sql_on("otherapp", "DO $$ BEGIN IF (SELECT count(*) FROM pg_tables WHERE schemaname = "
                      "'public') <> 1 THEN RAISE EXCEPTION 'tables added'; END IF; END $$");

    /* The same database with the history in a schema of its own
     * (search_path through libpq's options): accepted, users untouched. */
    sql_on("otherapp", "CREATE SCHEMA td");
    char own[4800];
    snprintf(own, sizeof own, "%s?options=-csearch_path%%3Dtd", h);
    snprintf(cmd, sizeof cmd, "%s " OPTS " --history '%s' '%s/m1/r0001.wav' >/dev/null", diag,
             own, dir);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    assert_int_equal(count_rows(own), 1);
    sql_on("otherapp", "DO $$ BEGIN IF (SELECT count(*) FROM public.users) <> 1 OR "
                       "(SELECT count(*) FROM pg_tables WHERE schemaname = 'td') <> 6 "
                       "THEN RAISE EXCEPTION 'not apart'; END IF; END $$");

    make_db("future");
    db_uri(h, sizeof h, "td", "future");
    td_error err;
    td_history *hh = td_history_open(h, &err);
    assert_non_null(hh);
    td_history_close(hh);
    sql_on("future", "UPDATE meta SET value = '3' WHERE key = 'schema_version'");
    assert_int_equal(diagnose_refused(h, &errs), 4);
    assert_non_null(strstr(errs, "history schema version 3, this turbodiag reads versions 1 to 2"));
    free(errs);

    make_db("empty");
    db_uri(h, sizeof h, "td", "empty");
    snprintf(cmd, sizeof cmd, "%s trend --history '%s'", diag, h);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "is an empty database, not a history"));
    free(errs);
}

/* has_content: a stored recording's content id is known, another is not;
 * a key=value connection string reaches the same history. */
static void has_content_knows_stored_recordings(void **state)
{
    (void)state;
    char h[4700], rec[4300], id[TD_HISTORY_ID_MAX];
    db_uri(h, sizeof h, "td", "again");
    snprintf(rec, sizeof rec, "%s/again/r0001.wav", dir);
    td_error err;
    assert_int_equal(td_history_content_id(rec, id, &err), TD_OK);
    td_history *hh = td_history_open_readonly(h, &err);
    assert_non_null(hh);
    bool known = false;
    assert_int_equal(td_history_has_content(hh, id, &known, &err), TD_OK);
    assert_true(known);
    assert_int_equal(td_history_has_content(hh, "fnv1a64:0000000000000000:1", &known, &err),
                     TD_OK);
    assert_false(known);
    td_history_close(hh);
    /* The same history through a libpq key=value string. */
    char kv[4700];
    snprintf(kv, sizeof kv, "host=%s/pg user=td dbname=again", dir);
    assert_int_equal(count_rows(kv), 30);
}

/* Five recordings scanned one at a time (so that the ids agree) into a new
 * PostgreSQL history and a new SQLite one; hist and lite get their names. */
static void scan_five_into_both(char *hist, size_t nh, char *lite, size_t nl)
{
    char cmd[16000];
    make_db("spectra");
    db_uri(hist, nh, "td", "spectra");
    snprintf(lite, nl, "%s/spectra.db", dir);
    snprintf(cmd, sizeof cmd,
             "cd '%s' && mkdir -p five && cp m1/r000[0-4].wav five/ && "
             "%s scan " OPTS " -j 1 --history '%s' --machine-name M1 --sensor B1 five "
             ">/dev/null && "
             "%s scan " OPTS " -j 1 --history '%s' --machine-name M1 --sensor B1 five "
             ">/dev/null",
             dir, diag, hist, diag, lite);
    char *errs = NULL;
    int rc = td_test_run(cmd, NULL, &errs);
    if (rc != 0)
        fail_msg("scan exit %d: %s", rc, errs != NULL ? errs : "");
    free(errs);
}

static td_history_spectra *spectra_of(const char *history)
{
    td_error err;
    td_history *h = td_history_open_readonly(history, &err);
    if (h == NULL)
        fail_msg("%s", err.msg);
    td_history_spectra *sp = NULL;
    if (td_history_spectra_query(h, NULL, NULL, &sp, &err) != TD_OK)
        fail_msg("%s", err.msg);
    td_history_close(h);
    return sp;
}

/* Bit for bit, NAN equal to NAN (a missing speed). */
static bool same_double(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

/* The same recordings give the same spectra back from both backends:
 * every field, and every stored line exactly (the stored codes are
 * integers, so the decoded levels are equal to the bit). */
static void spectra_read_back_as_sqlite(void **state)
{
    (void)state;
    char hist[4700], lite[4300];
    scan_five_into_both(hist, sizeof hist, lite, sizeof lite);
    td_history_spectra *a = spectra_of(hist), *b = spectra_of(lite);
    assert_int_equal(a->n, 5);
    assert_int_equal(b->n, 5);
    for (size_t i = 0; i < a->n; i++) {
        const td_history_spectrum *x = &a->s[i], *y = &b->s[i];
        assert_int_equal(x->recording_id, y->recording_id);
        assert_string_equal(x->path, y->path);
        assert_string_equal(x->machine, "M1");
        assert_string_equal(x->machine, y->machine);
        assert_string_equal(x->sensor, y->sensor);
        assert_true(same_double(x->recorded_t_s, y->recorded_t_s));
        assert_true(same_double(x->df_hz, y->df_hz));
        assert_int_equal(x->decimation, y->decimation);
        assert_int_equal(x->analysis_bins, y->analysis_bins);
        assert_string_equal(x->window, y->window);
        assert_true(same_double(x->enbw_bins, y->enbw_bins));
        assert_int_equal(x->averages, y->averages);
        /* --speed-rpm 3000: the speed the orders were taken at, 50 Hz. */
        assert_true(isfinite(x->shaft_hz));
        assert_true(same_double(x->shaft_hz, y->shaft_hz));
        /* 16384 Hz at 8 Hz resolution: 1025 lines, stored line for line. */
        assert_int_equal(x->lines, 1025);
        assert_int_equal(x->lines, y->lines);
        for (size_t j = 0; j < x->lines; j++) {
            if (!same_double(x->peak_rms_m_s2[j], y->peak_rms_m_s2[j]) ||
                !same_double(x->band_rms_m_s2[j], y->band_rms_m_s2[j]))
                fail_msg("recording %lld line %zu: PostgreSQL %.17g %.17g, SQLite %.17g %.17g",
                         x->recording_id, j, x->peak_rms_m_s2[j], x->band_rms_m_s2[j],
                         y->peak_rms_m_s2[j], y->band_rms_m_s2[j]);
        }
        /* The 4 kHz mesh tone (0.3 amplitude, 0.212 r.m.s.) is there. */
        td_assert_rel(td_history_spectrum_band_rms(x, 4000.0, 16.0), 0.3 / sqrt(2.0), 0.01);
    }
    td_history_spectra_free(a);
    td_history_spectra_free(b);
}

/* trend --at/--at-hz prints the same JSON on both backends, and --report
 * writes the same page, waterfall data included. */
static void spectrum_trend_and_report_as_sqlite(void **state)
{
    (void)state;
    char hist[4700], lite[4300];
    db_uri(hist, sizeof hist, "td", "spectra");
    snprintf(lite, sizeof lite, "%s/spectra.db", dir);
    static const char at[] = "--at 1X,80X --at-hz 4000,6250 --json -";
    char *a = trend(hist, at), *b = trend(lite, at);
    assert_non_null(strstr(a, "\"kind\": \"spectrum_order\""));
    assert_non_null(strstr(a, "\"kind\": \"spectrum_frequency\""));
    if (strcmp(a, b) != 0)
        fail_msg("trend %s differs between PostgreSQL and SQLite", at);
    free(a);
    free(b);

    char ra[4300], rb[4300], opt[4400];
    snprintf(ra, sizeof ra, "%s/pg_report.html", dir);
    snprintf(rb, sizeof rb, "%s/lite_report.html", dir);
    snprintf(opt, sizeof opt, "--at 80X --report '%s'", ra);
    free(trend(hist, opt));
    snprintf(opt, sizeof opt, "--at 80X --report '%s'", rb);
    free(trend(lite, opt));
    size_t na = 0, nb = 0;
    char *pa = td_test_slurp(ra, &na), *pb = td_test_slurp(rb, &nb);
    assert_non_null(pa);
    assert_non_null(pb);
    assert_non_null(strstr(pa, "5 of the 5 recordings have a stored spectrum"));
    assert_non_null(strstr(pa, "wf:[{machine:\"M1\",sensor:\"B1\",rows:[{t:"));
    assert_true(na == nb && memcmp(pa, pb, na) == 0);
    free(pa);
    free(pb);
}

/* A history at schema version 1 (its spectra table dropped and meta set
 * back, as a turbodiag before spectra left it): a reader takes it as it
 * is, with no spectra and no change; the next writer migrates it to
 * version 2 (the spectra table added, meta's version set) keeping the old
 * entries, which have no spectrum, and stores the new entry's. */
static void version_1_read_then_migrated_by_a_writer(void **state)
{
    (void)state;
    char h[4700], cmd[12000], *errs = NULL;
    make_db("old");
    db_uri(h, sizeof h, "td", "old");
    snprintf(cmd, sizeof cmd, "cd '%s' && %s scan " OPTS " -j 1 --history '%s' "
             "--machine-name M1 --sensor B1 five/r0000.wav five/r0001.wav >/dev/null",
             dir, diag, h);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    sql_on("old", "DROP TABLE spectra; UPDATE meta SET value = '1' WHERE key = "
                  "'schema_version'");

    td_history_spectra *sp = spectra_of(h);
    assert_int_equal(sp->n, 0);
    td_history_spectra_free(sp);
    assert_int_equal(count_rows(h), 2);
    snprintf(cmd, sizeof cmd, "%s trend --history '%s' --at 1X --json -", diag, h);
    char *out = NULL;
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_non_null(strstr(errs, "no recording has a stored spectrum"));
    free(out);
    free(errs);
    /* The reader changed nothing: still version 1, no spectra table. */
    sql_on("old", "DO $$ BEGIN IF (SELECT value FROM meta WHERE key = 'schema_version') <> '1' "
                  "OR to_regclass('spectra') IS NOT NULL THEN RAISE EXCEPTION 'changed'; "
                  "END IF; END $$");

    snprintf(cmd, sizeof cmd, "%s " OPTS " --history '%s' --machine-name M1 --sensor B1 "
             "'%s/five/r0002.wav' >/dev/null", diag, h, dir);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    sql_on("old", "DO $$ BEGIN IF (SELECT value FROM meta WHERE key = 'schema_version') <> '2' "
                  "OR (SELECT count(*) FROM spectra) <> 1 THEN RAISE EXCEPTION 'not migrated'; "
                  "END IF; END $$");
    assert_int_equal(count_rows(h), 3);
    sp = spectra_of(h);
    assert_int_equal(sp->n, 1);
    assert_non_null(strstr(sp->s[0].path, "/five/r0002.wav"));
    td_history_spectra_free(sp);
    /* The old entries' levels are whole: three points in each band. */
    char *t = trend(h, "");
    assert_non_null(strstr(t, "M1/B1 mesh (band): 3 points"));
    free(t);
}

/* A stored spectrum whose bytes are not what its line count declares, and
 * a version-1 history that holds a spectra table: refused, naming the
 * history and the recording (or the version). */
static void bad_spectrum_row_refused(void **state)
{
    (void)state;
    char h[4700], *errs = NULL, cmd[12000];
    db_uri(h, sizeof h, "td", "old");
    sql_on("old", "UPDATE spectra SET band_rms_db = '\\x0100'::bytea");
    td_error err;
    td_history *hh = td_history_open_readonly(h, &err);
    assert_non_null(hh);
    td_history_spectra *sp = NULL;
    assert_int_equal(td_history_spectra_query(hh, NULL, NULL, &sp, &err), TD_EFORMAT);
    assert_null(sp);
    assert_non_null(strstr(err.msg, "postgresql://td@"));
    assert_non_null(strstr(err.msg, ": recording 3: spectrum of 1025 lines holds 2 bytes, "
                                    "expected 2050"));
    td_history_close(hh);
    snprintf(cmd, sizeof cmd, "%s trend --history '%s' --at 1X", diag, h);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "holds 2 bytes"));
    free(errs);

    sql_on("old", "UPDATE meta SET value = '1' WHERE key = 'schema_version'");
    assert_int_equal(diagnose_refused(h, &errs), 4);
    assert_non_null(strstr(errs, "history schema version 1 with a spectra table"));
    free(errs);
}

static void stop_server(void)
{
    char cmd[8400];
    snprintf(cmd, sizeof cmd, "sh tests/support/pgscratch.sh stop '%s'; rm -rf '%s'", dir, dir);
    if (system(cmd) != 0)
        fprintf(stderr, "test_history_pg: could not stop the server in %s\n", dir);
}

int main(void)
{
    snprintf(dir, sizeof dir, "%s", td_test_tmpdir());
    if (realpath(td_test_bin("diagnose"), diag) == NULL) {
        printf("test_history_pg: %s not built\ntd-summary: 0 1\n", td_test_bin("diagnose"));
        return 1;
    }
    char cmd[8400], *out = NULL, *errs = NULL;
    snprintf(cmd, sizeof cmd, "sh tests/support/pgscratch.sh start '%s'", dir);
    int rc = td_test_run(cmd, &out, &errs);
    if (rc == 77) {
        printf("test_history_pg: %s", errs != NULL ? errs : "skipped\n");
        printf("td-summary: 0 0\n");
        free(out);
        free(errs);
        rmdir(dir);
        return 0;
    }
    if (rc != 0) {
        printf("test_history_pg: the scratch PostgreSQL server did not start: %s\n",
               errs != NULL ? errs : "");
        printf("td-summary: 0 1\n");
        stop_server();
        return 1;
    }
    snprintf(uri, sizeof uri, "%s", out);
    uri[strcspn(uri, "\n")] = '\0';
    /* postgresql://td@HOST/postgres: HOST is the encoded socket folder. */
    const char *host = strchr(uri, '@') + 1;
    snprintf(sockenc, sizeof sockenc, "%.*s", (int)strcspn(host, "/"), host);
    free(out);
    free(errs);

    /* The recordings: machine k's at distinct times, levels growing. */
    for (int k = 1; k <= MACHINES; k++) {
        char sub[4300];
        snprintf(sub, sizeof sub, "%s/m%d", dir, k);
        mkdir(sub, 0755);
        for (int i = 0; i < PER_MACHINE; i++) {
            char p[4400];
            snprintf(p, sizeof p, "%s/r%04d.wav", sub, i);
            write_rec(p, 0.001 * (1 + i + 7 * k), 1.7e9 + 3600.0 * i + 60.0 * k);
        }
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(four_scans_at_once_store_1000_as_sqlite),
        cmocka_unit_test(previous_levels_as_sqlite),
        cmocka_unit_test(concurrent_rescans_replace),
        cmocka_unit_test(has_content_knows_stored_recordings),
        cmocka_unit_test(gnu_parallel_sshlogin_writes_to_one_server),
        cmocka_unit_test(spectra_read_back_as_sqlite),
        cmocka_unit_test(spectrum_trend_and_report_as_sqlite),
        cmocka_unit_test(version_1_read_then_migrated_by_a_writer),
        cmocka_unit_test(bad_spectrum_row_refused),
        cmocka_unit_test(malformed_uri_is_a_usage_value_error),
        cmocka_unit_test(server_down_or_refusing_exits_3_before_analysing),
        cmocka_unit_test(foreign_or_other_version_refused_unchanged),
    };
    rc = td_test_main("history_pg", tests, sizeof tests / sizeof tests[0]);
    stop_server();
    return rc;
}
