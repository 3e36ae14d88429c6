/* Spectra in the history (issue 25 item 4; src/history/spectra.c and the
 * spectra table of history.c): the decimation keeps each line's peak in
 * the right stored line at the right level (max-hold) and the total power
 * (power sum, Parseval); what the history gives back equals the decimation
 * within the 16-bit quantisation step; a version-1 history is read as it
 * is and migrated by its next writer; `diagnose trend --at/--at-hz`
 * recovers the growth of a line per recording as its drift, and an order
 * of a recording without a speed is "not available". */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <jansson.h>
#include <math.h>
#include <sqlite3.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/analysis.h"
#include "turbodiag/history.h"
#include "turbodiag/io.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static char dir[4096];

#define FS_HZ 25600.0
/* Largest error of one quantised level, in dB: half a step, and a margin
 * for the round-off of log10 and pow. */
#define HALF_STEP_DB (0.5 * TD_HISTORY_SPECTRUM_DB_STEP + 1e-9)

/* Deterministic Gaussian noise (a 64-bit LCG through Box-Muller), so that
 * every run analyses the same samples. */
static uint64_t lcg_state;
static double uniform01(void)
{
    lcg_state = lcg_state * 6364136223846793005ull + 1442695040888963407ull;
    return ((double)(lcg_state >> 11) + 0.5) / 9007199254740992.0;
}
static double gauss(void)
{
    double u = uniform01(), v = uniform01();
    return sqrt(-2.0 * log(u)) * cos(2.0 * M_PI * v);
}

/* A WAV of seconds at FS_HZ: a tone of r.m.s. a1 at f1 Hz, one of r.m.s.
 * a2 at f2 Hz, white noise of r.m.s. noise (m/s^2). */
static void write_wav(const char *path, double seconds, double a1, double f1, double a2,
                      double f2, double noise, uint64_t seed)
{
    size_t n = (size_t)(seconds * FS_HZ);
    double *x = malloc(n * sizeof *x);
    assert_non_null(x);
    lcg_state = seed;
    for (size_t i = 0; i < n; i++) {
        double t = (double)i / FS_HZ;
        x[i] = a1 * sqrt(2.0) * sin(2 * M_PI * f1 * t) + a2 * sqrt(2.0) * sin(2 * M_PI * f2 * t) +
               noise * gauss();
    }
    td_error err;
    assert_int_equal(
        td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, FS_HZ, 1, x, n, &err), TD_OK);
    free(x);
}

static void analyse(const char *path, double speed_hz, td_analysis_result *r)
{
    td_analysis_config cfg;
    td_analysis_config_init(&cfg);
    cfg.speed_hz = speed_hz;
    td_error err;
    td_status st = td_analysis_run(path, &cfg, r, &err);
    if (st != TD_OK)
        fail_msg("%s", err.msg);
}

static double db(double v)
{
    return 20.0 * log10(v);
}

/* A 4 kHz line of 0.2 m/s^2 r.m.s. on a bin (1 Hz analysis lines, so the
 * Hann window reads it exactly) and a 6250.5 Hz one of 0.05 m/s^2 between
 * bins, over noise 40 dB below: 12801 analysis lines become 3201 stored
 * lines of 4 Hz.  The line holding 4000 Hz reads 0.2 m/s^2 (max-hold keeps
 * the level whatever the decimation), every stored line is the largest of
 * its analysis lines, and the power sum keeps the recording's power. */
static void decimation_keeps_peaks_and_power(void **state)
{
    (void)state;
    char wav[4200];
    snprintf(wav, sizeof wav, "%s/peaks.wav", dir);
    write_wav(wav, 4.0, 0.2, 4000.0, 0.05, 6250.5, 0.002, 1);
    td_analysis_result r;
    analyse(wav, 50.0, &r);
    assert_int_equal(r.bins, 12801);
    td_history_spectrum s;
    td_error err;
    assert_int_equal(td_history_spectrum_decimate(&r, &s, &err), TD_OK);
    assert_int_equal(s.decimation, 4);
    assert_int_equal(s.lines, 3201);
    assert_true(s.lines <= TD_HISTORY_SPECTRUM_LINES + 1);
    td_assert_near(td_history_spectrum_line_hz(&s, 1000), 4001.5, 1e-9);
    /* The 4 kHz line is in stored line 1000 (analysis lines 4000-4003). */
    size_t jmax = 0;
    for (size_t j = 0; j < s.lines; j++)
        if (s.peak_rms_m_s2[j] > s.peak_rms_m_s2[jmax])
            jmax = j;
    assert_int_equal(jmax, 1000);
    td_assert_rel(s.peak_rms_m_s2[1000], 0.2, 1e-3);
    /* The off-bin line: in stored line 1562 (6248-6251 Hz), read at most
     * the Hann window's scalloping loss (1.42 dB) low, never high. */
    double off = s.peak_rms_m_s2[6250 / 4];
    assert_true(db(off) <= db(0.05) + 0.01 && db(off) >= db(0.05) - 1.43);
    /* Max-hold: each stored line is exactly the largest analysis line. */
    double power = 0.0, stored = 0.0;
    for (size_t j = 0; j < s.lines; j++) {
        double m = 0.0;
        for (size_t k = 4 * j; k < 4 * j + 4 && k < r.bins; k++)
            m = fmax(m, r.rms[k]);
        assert_true(s.peak_rms_m_s2[j] == m);
        stored += s.band_rms_m_s2[j] * s.band_rms_m_s2[j];
    }
    for (size_t k = 0; k < r.bins; k++)
        power += r.psd[k] * r.resolution_hz;
    /* Parseval: the power sum keeps the power to round-off, and that is the
     * signal's: 0.2^2 + 0.05^2 + 0.002^2 within the estimate's scatter. */
    td_assert_rel(stored, power, 1e-12);
    td_assert_rel(sqrt(power), sqrt(0.04 + 0.0025 + 4e-6), 0.01);
    /* A band around the 4 kHz line holds the line's power: its r.m.s. */
    td_assert_rel(td_history_spectrum_band_rms(&s, 4000.0, 2.0), 0.2, 0.01);
    assert_true(isnan(td_history_spectrum_band_rms(&s, 20000.0, 2.0)));
    td_history_spectrum_clear(&s);
    td_history_spectrum_clear(NULL);
    td_analysis_result_free(&r);
    unlink(wav);
}

/* The 16-bit encoding: little-endian, code 1 the range's bottom, zero and
 * below the range code 0, the top saturates, and any level in the range
 * comes back within half a step. */
static void encoding_round_trip(void **state)
{
    (void)state;
    double bottom = TD_HISTORY_SPECTRUM_REF_M_S2 * pow(10.0, TD_HISTORY_SPECTRUM_DB_MIN / 20.0);
    double v[6] = {0.0, bottom, bottom * 0.5, 1.0, 1e9, NAN};
    unsigned char b[12];
    td_history_spectrum_pack(v, 6, b);
    assert_int_equal(b[0], 0);
    assert_int_equal(b[1], 0);
    assert_int_equal(b[2], 1); /* code 1, low byte first */
    assert_int_equal(b[3], 0);
    assert_int_equal(b[4] | b[5] << 8, 0);
    /* 1 m/s^2 is 120 dB re 1 um/s^2: code 1 + 240 / 0.005 = 48001. */
    assert_int_equal(b[6] | b[7] << 8, 48001);
    assert_int_equal(b[8] | b[9] << 8, 65535);
    assert_int_equal(b[10] | b[11] << 8, 0);
    double back[6];
    td_history_spectrum_unpack(b, 6, back);
    assert_true(back[0] == 0.0);
    td_assert_rel(back[1], bottom, 1e-12);
    assert_true(back[2] == 0.0);
    td_assert_rel(back[3], 1.0, 1e-12);
    td_assert_near(db(back[4] / TD_HISTORY_SPECTRUM_REF_M_S2),
                   TD_HISTORY_SPECTRUM_DB_MIN + 65534 * TD_HISTORY_SPECTRUM_DB_STEP, 1e-9);
    /* Levels spread over the range, between the codes. */
    for (int i = 0; i < 1000; i++) {
        double x = 1e-11 * pow(10.0, 14.0 * (i + 0.37) / 1000.0);
        unsigned char c[2];
        double y;
        td_history_spectrum_pack(&x, 1, c);
        td_history_spectrum_unpack(c, 1, &y);
        assert_true(fabs(db(y / x)) <= HALF_STEP_DB);
    }
}

/* A real recording appended to a new history: what td_history_spectra_query
 * gives back is the decimation within the quantisation, with the axis,
 * window and speed stored beside it; the stored bytes are 4 per line. */
static void stored_spectrum_reads_back(void **state)
{
    (void)state;
    char wav[4200], dbp[4200];
    snprintf(wav, sizeof wav, "%s/back.wav", dir);
    snprintf(dbp, sizeof dbp, "%s/back.db", dir);
    write_wav(wav, 2.0, 0.1, 4000.0, 0.3, 50.0, 0.001, 2);
    td_analysis_result r;
    analyse(wav, 50.0, &r);
    td_error err;
    td_history *h = td_history_open(dbp, &err);
    assert_non_null(h);
    td_history_entry e = {.path = wav, .machine = "K-60", .sensor = "B2", .recorded_t_s = 1e9,
                          .result = &r};
    assert_int_equal(td_history_append(h, &e, NULL, &err), TD_OK);
    assert_int_equal(td_history_check(h, &err), TD_OK);
    td_history_spectra *sp = NULL;
    assert_int_equal(td_history_spectra_query(h, "K-60", "B2", &sp, &err), TD_OK);
    assert_int_equal(sp->n, 1);
    td_history_spectra *none = NULL;
    assert_int_equal(td_history_spectra_query(h, "K-60", "B9", &none, &err), TD_OK);
    assert_int_equal(none->n, 0);
    td_history_spectra_free(none);
    td_history_spectra_free(NULL);
    td_history_close(h);
    td_history_spectrum d;
    assert_int_equal(td_history_spectrum_decimate(&r, &d, &err), TD_OK);
    const td_history_spectrum *s = &sp->s[0];
    assert_string_equal(s->machine, "K-60");
    assert_string_equal(s->sensor, "B2");
    td_assert_near(s->recorded_t_s, 1e9, 1e-6);
    assert_int_equal(s->lines, d.lines);
    assert_int_equal(s->decimation, d.decimation);
    assert_int_equal(s->analysis_bins, r.bins);
    assert_true(s->df_hz == r.resolution_hz);
    assert_string_equal(s->window, "hann");
    td_assert_near(s->enbw_bins, 1.5, 1e-12);
    assert_int_equal(s->averages, r.averages);
    td_assert_near(s->shaft_hz, r.shaft_hz, 1e-9);
    for (size_t j = 0; j < s->lines; j++) {
        const double a[2] = {d.peak_rms_m_s2[j], d.band_rms_m_s2[j]};
        const double b[2] = {s->peak_rms_m_s2[j], s->band_rms_m_s2[j]};
        for (int k = 0; k < 2; k++) {
            if (a[k] == 0.0) {
                assert_true(b[k] == 0.0);
                continue;
            }
            if (fabs(db(b[k] / a[k])) > HALF_STEP_DB)
                fail_msg("line %zu array %d: stored %.9g, decimated %.9g", j, k, b[k], a[k]);
        }
    }
    /* The size per recording: 2 bytes per line in each of the two arrays. */
    sqlite3 *q = NULL;
    assert_int_equal(sqlite3_open_v2(dbp, &q, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *st = NULL;
    assert_int_equal(sqlite3_prepare_v2(q,
                                        "SELECT length(peak_rms_db) + length(band_rms_db) FROM "
                                        "spectra",
                                        -1, &st, NULL),
                     SQLITE_OK);
    assert_int_equal(sqlite3_step(st), SQLITE_ROW);
    assert_int_equal(sqlite3_column_int64(st, 0), 4 * (sqlite3_int64)d.lines);
    sqlite3_finalize(st);
    sqlite3_close(q);
    td_history_spectrum_clear(&d);
    td_history_spectra_free(sp);
    td_analysis_result_free(&r);
    /* A stored spectrum that is not what it declares is refused, naming
     * the file and the recording: an array shorter than its lines, lines
     * that do not fit the decimation, another encoding. */
    static const char *const bad[3][2] = {
        {"UPDATE spectra SET band_rms_db = X'0100'", "holds 2 bytes, expected 6402"},
        {"UPDATE spectra SET lines = lines - 1", "decimation 4, 3200 lines of 12801 bins"},
        {"UPDATE spectra SET spectrum_format = 'f32le'", "spectrum format \"f32le\""}};
    for (int k = 0; k < 3; k++) {
        char copy[4300];
        snprintf(copy, sizeof copy, "%s/bad%d.db", dir, k);
        char cmd[9000];
        snprintf(cmd, sizeof cmd, "cp '%s' '%s'", dbp, copy);
        assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
        assert_int_equal(sqlite3_open(copy, &q), SQLITE_OK);
        assert_int_equal(sqlite3_exec(q, bad[k][0], NULL, NULL, NULL), SQLITE_OK);
        sqlite3_close(q);
        h = td_history_open_readonly(copy, &err);
        assert_non_null(h);
        sp = NULL;
        assert_int_equal(td_history_spectra_query(h, NULL, NULL, &sp, &err), TD_EFORMAT);
        assert_null(sp);
        assert_non_null(strstr(err.msg, copy));
        assert_non_null(strstr(err.msg, "recording 1"));
        if (strstr(err.msg, bad[k][1]) == NULL)
            fail_msg("%s: got \"%s\"", bad[k][0], err.msg);
        td_history_close(h);
        unlink(copy);
    }
    unlink(dbp);
    unlink(wav);
}

/* fixtures/history/v1.db: a version-1 history written by turbodiag at
 * 1e74197 (before spectra were kept): two Brito rig recordings, machine
 * "rig", sensor "s1", a band "low" (10-1000 Hz), 1X..10X and the
 * verdicts (fixtures/README.md says how it was made). */
static const double v1_low_m_s2[2] = {0.0245448827189781, 0.0258114185393596};

static void copy_file(const char *from, const char *to)
{
    FILE *a = fopen(from, "rb"), *b = fopen(to, "wb");
    assert_non_null(a);
    assert_non_null(b);
    char buf[65536];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, a)) > 0)
        assert_int_equal(fwrite(buf, 1, n, b), n);
    fclose(a);
    assert_int_equal(fclose(b), 0);
}

/* diagnose trend --history dbp ARGS exits rc, its standard output holding
 * in_out and its standard error in_err. */
static void trend_says(const char *dbp, const char *args, int rc, const char *in_out,
                       const char *in_err)
{
    char cmd[9000], *out = NULL, *errs = NULL;
    snprintf(cmd, sizeof cmd, "%s trend --history %s %s", td_test_bin("diagnose"), dbp, args);
    assert_int_equal(td_test_run(cmd, &out, &errs), rc);
    if (strstr(out != NULL ? out : "", in_out) == NULL)
        fail_msg("%s: standard output lacks \"%s\"", cmd, in_out);
    if (strstr(errs != NULL ? errs : "", in_err) == NULL)
        fail_msg("%s: standard error lacks \"%s\"", cmd, in_err);
    free(out);
    free(errs);
}

static char *file_bytes(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *n = (size_t)ftell(f);
    rewind(f);
    char *b = malloc(*n ? *n : 1);
    assert_non_null(b);
    assert_int_equal(fread(b, 1, *n, f), *n);
    fclose(f);
    return b;
}

static void text_query(const char *dbp, const char *sql, char *out, size_t n)
{
    sqlite3 *q = NULL;
    assert_int_equal(sqlite3_open_v2(dbp, &q, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *st = NULL;
    assert_int_equal(sqlite3_prepare_v2(q, sql, -1, &st, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(st), SQLITE_ROW);
    snprintf(out, n, "%s", (const char *)sqlite3_column_text(st, 0));
    sqlite3_finalize(st);
    sqlite3_close(q);
}

/* A version-1 history made by the previous turbodiag (a copy of the
 * fixture): the reader reads its trend, with the levels it stored, and
 * finds no spectra, changing no byte; trend --at warns that there are none;
 * the next writer migrates it (the spectra table, version 2) with its old
 * entries whole and spectrum-less; new entries get spectra; a version from
 * the future is refused by reader and writer. */
static void version_1_history_migrates(void **state)
{
    (void)state;
    char dbp[4200], wav[4200], v[64];
    snprintf(dbp, sizeof dbp, "%s/v1.db", dir);
    snprintf(wav, sizeof wav, "%s/v1.wav", dir);
    char fixture[4200];
    snprintf(fixture, sizeof fixture, "%s/../history/v1.db", td_test_brito_dir());
    copy_file(fixture, dbp);
    sqlite3 *q = NULL;
    size_t n0 = 0, n1 = 0;
    char *before = file_bytes(dbp, &n0);
    td_error err;
    td_history *h = td_history_open_readonly(dbp, &err);
    if (h == NULL)
        fail_msg("%s", err.msg);
    td_history_trend *t = NULL;
    assert_int_equal(td_history_trend_query(h, NULL, NULL, &t, &err), TD_OK);
    assert_int_equal(t->nrecords, 2);
    /* The band, then 1X..10X, with the levels the old version stored. */
    assert_int_equal(t->nseries, 11);
    assert_string_equal(t->series[0].name, "low");
    assert_false(t->series[0].from_spectrum);
    for (size_t k = 0; k < 2; k++)
        td_assert_near(t->series[0].rms_m_s2[k], v1_low_m_s2[k], 1e-15);
    td_history_spectra *sp = NULL;
    assert_int_equal(td_history_spectra_query(h, NULL, NULL, &sp, &err), TD_OK);
    assert_int_equal(sp->n, 0);
    /* A spectrum trend over no spectra: a series per sensor, here none. */
    td_history_at at[1] = {{.is_order = false, .value = 4000.0, .name = "4000 Hz"}};
    assert_int_equal(td_history_spectrum_trend(sp, at, 1, t, &err), TD_OK);
    assert_int_equal(t->nseries, 11);
    td_history_spectra_free(sp);
    td_history_trend_free(t);
    td_history_close(h);
    /* trend --at on it: its levels, and a warning that no spectrum is
     * stored rather than an empty answer. */
    trend_says(dbp, "--at 80X", 0, "rig/s1 low (band): 2 points",
               "no recording has a stored spectrum");
    char *after = file_bytes(dbp, &n1);
    assert_int_equal(n0, n1);
    assert_memory_equal(before, after, n0);
    free(before);
    free(after);
    text_query(dbp, "SELECT value FROM meta WHERE key='schema_version'", v, sizeof v);
    assert_string_equal(v, "1");

    h = td_history_open(dbp, &err);
    if (h == NULL)
        fail_msg("%s", err.msg);
    text_query(dbp, "SELECT value FROM meta WHERE key='schema_version'", v, sizeof v);
    assert_string_equal(v, "2");
    text_query(dbp, "SELECT count(*) FROM spectra", v, sizeof v);
    assert_string_equal(v, "0");
    write_wav(wav, 1.0, 0.1, 4000.0, 0.0, 50.0, 0.001, 3);
    td_analysis_result r;
    analyse(wav, 50.0, &r);
    /* The old entries, their verdicts included, are whole after it. */
    assert_int_equal(td_history_check(h, &err), TD_OK);
    td_history_entry e = {.path = wav, .machine = "rig", .sensor = "s1", .recorded_t_s = 1.8e9,
                          .result = &r};
    assert_int_equal(td_history_append(h, &e, NULL, &err), TD_OK);
    assert_int_equal(td_history_check(h, &err), TD_OK);
    assert_int_equal(td_history_spectra_query(h, "rig", "s1", &sp, &err), TD_OK);
    assert_int_equal(sp->n, 1);
    td_history_spectra_free(sp);
    size_t count = 0;
    assert_int_equal(td_history_count(h, &count, &err), TD_OK);
    assert_int_equal(count, 3);
    assert_int_equal(td_history_trend_query(h, "rig", "s1", &t, &err), TD_OK);
    assert_int_equal(t->nrecords, 3);
    size_t low = 0;
    while (low < t->nseries && strcmp(t->series[low].name, "low") != 0)
        low++;
    assert_true(low < t->nseries);
    assert_int_equal(t->series[low].n, 2);
    td_assert_near(t->series[low].rms_m_s2[1], v1_low_m_s2[1], 1e-15);
    td_history_trend_free(t);
    td_history_close(h);
    td_analysis_result_free(&r);
    /* Version 3 is not one this turbodiag reads: refused, by both. */
    assert_int_equal(sqlite3_open(dbp, &q), SQLITE_OK);
    assert_int_equal(sqlite3_exec(q, "UPDATE meta SET value='3'", NULL, NULL, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_close(q), SQLITE_OK);
    assert_null(td_history_open_readonly(dbp, &err));
    assert_non_null(strstr(err.msg, "schema version 3"));
    assert_null(td_history_open(dbp, &err));
    assert_non_null(strstr(err.msg, "schema version 3"));
    unlink(dbp);
    unlink(wav);
}

static void at_lists_parse(void **state)
{
    (void)state;
    td_history_at at[4];
    size_t n = 0;
    td_error err;
    assert_int_equal(td_history_at_parse("1X,2x,80X", true, at, 4, &n, &err), TD_OK);
    assert_int_equal(n, 3);
    assert_true(at[2].is_order);
    td_assert_near(at[2].value, 80.0, 0);
    assert_string_equal(at[2].name, "80X");
    assert_int_equal(td_history_at_parse("4000", false, at, 4, &n, &err), TD_OK);
    assert_int_equal(n, 4);
    assert_false(at[3].is_order);
    assert_string_equal(at[3].name, "4000 Hz");
    assert_int_equal(td_history_at_parse("5", false, at, 4, &n, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "more than 4"));
    n = 0;
    assert_int_equal(td_history_at_parse("80", true, at, 4, &n, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "item 1 \"80\""));
    assert_int_equal(td_history_at_parse("1X,,2X", true, at, 4, &n, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "item 2 is empty"));
    assert_int_equal(td_history_at_parse("4000,-3", false, at, 4, &n, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "\"-3\""));
    assert_int_equal(td_history_at_parse("4kHz", false, at, 4, &n, &err), TD_EINVAL);
}

#define NREC 6
#define GROWTH_DB 1.5 /* per recording, one a month */

/* Six recordings a month apart (the month of TD_HISTORY_MONTH_S) whose
 * 80X line (4 kHz at 3000 r/min) grows by 1.5 dB each while 1X stays, and
 * a seventh without a speed: trend --at 1X,80X --at-hz 4000 --json gives a
 * drift of 1.5 dB/month at 80X and at 4000 Hz and none at 1X, the 80X of
 * the seventh "not available"; the text says so; a bad list is a usage
 * error naming the item. */
static void trend_at_orders_and_frequencies(void **state)
{
    (void)state;
    char dbp[4200], wav[4200], cmd[16000], *out = NULL, *errs = NULL;
    snprintf(dbp, sizeof dbp, "%s/at.db", dir);
    const double t0 = 1.7e9;
    for (int k = 0; k <= NREC; k++) {
        snprintf(wav, sizeof wav, "%s/at%d.wav", dir, k);
        double a = 0.05 * pow(10.0, GROWTH_DB * (k < NREC ? k : NREC - 1) / 20.0);
        write_wav(wav, 2.0, a, 4000.0, 0.3, 50.0, 0.003, 10 + (uint64_t)k);
        double when = t0 + k * TD_HISTORY_MONTH_S;
        char iso[64];
        time_t tt = (time_t)when;
        struct tm tm;
        gmtime_r(&tt, &tm);
        strftime(iso, sizeof iso, "%Y-%m-%dT%H:%M:%SZ", &tm);
        snprintf(cmd, sizeof cmd, "%s %s --history %s --sensor B2 --recorded-at %s --json - %s",
                 td_test_bin("diagnose"), k < NREC ? "--speed-rpm 3000" : "", dbp, iso, wav);
        assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
        unlink(wav);
    }
    snprintf(cmd, sizeof cmd, "%s trend --history %s --at 1X,80X --at-hz 4000 --json -",
             td_test_bin("diagnose"), dbp);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    json_error_t je;
    json_t *doc = json_loads(out, 0, &je);
    assert_non_null(doc);
    size_t i;
    json_t *s;
    int seen = 0;
    json_array_foreach(json_object_get(doc, "series"), i, s)
    {
        const char *kind = json_string_value(json_object_get(s, "kind"));
        const char *name = json_string_value(json_object_get(s, "name"));
        if (strncmp(kind, "spectrum_", 9) != 0)
            continue;
        json_t *pts = json_object_get(s, "points");
        assert_int_equal(json_array_size(pts), NREC + 1);
        double drift = json_real_value(json_object_get(s, "drift_db_per_month"));
        json_t *last = json_array_get(pts, NREC);
        if (strcmp(name, "80X") == 0) {
            seen |= 1;
            assert_string_equal(kind, "spectrum_order");
            td_assert_near(json_real_value(json_object_get(s, "at_order")), 80.0, 0);
            td_assert_near(drift, GROWTH_DB, 0.05);
            /* The seventh recording has no speed: its 80X is not available. */
            assert_true(json_is_false(json_object_get(last, "available")));
            assert_true(json_is_null(json_object_get(last, "rms_m_s2")));
            assert_true(json_is_null(json_object_get(last, "freq_hz")));
            assert_string_equal(json_string_value(json_object_get(last, "reason")),
                                "no shaft speed stored");
            json_t *p0 = json_array_get(pts, 0);
            td_assert_near(json_real_value(json_object_get(p0, "freq_hz")), 4000.0, 0.5);
            td_assert_rel(json_real_value(json_object_get(p0, "rms_m_s2")), 0.05, 0.02);
        } else if (strcmp(name, "4000 Hz") == 0) {
            seen |= 2;
            assert_string_equal(kind, "spectrum_frequency");
            /* All seven: the seventh repeats the sixth's level, which pulls
             * the least-squares slope below 1.5: fit on six. */
            assert_true(json_is_true(json_object_get(last, "available")));
            double y[NREC], st = 0, sy = 0, stt = 0, sty = 0;
            for (int k = 0; k < NREC; k++) {
                y[k] = db(json_real_value(json_object_get(json_array_get(pts, (size_t)k),
                                                          "rms_m_s2")));
                st += k;
                sy += y[k];
                stt += k * k;
                sty += k * y[k];
            }
            double slope = (NREC * sty - st * sy) / (NREC * stt - st * st);
            td_assert_near(slope, GROWTH_DB, 0.05);
            td_assert_near(json_real_value(json_object_get(s, "change_db")),
                           GROWTH_DB * (NREC - 1), 0.1);
        } else if (strcmp(name, "1X") == 0) {
            seen |= 4;
            td_assert_near(drift, 0.0, 0.05);
        }
    }
    assert_int_equal(seen, 7);
    json_decref(doc);
    free(out);
    free(errs);
    trend_says(dbp, "--at 80X", 0, "B2 80X (order, from the spectra): 7 points", "");
    trend_says(dbp, "--at 80X", 0, "not available (no shaft speed stored)", "");
    /* A usage error: exit 1 (docs/diagnose.md "Exit status"). */
    trend_says(dbp, "--at 80", 1, "", "--at: item 1 \"80\"");
    unlink(dbp);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(decimation_keeps_peaks_and_power),
        cmocka_unit_test(encoding_round_trip),
        cmocka_unit_test(stored_spectrum_reads_back),
        cmocka_unit_test(version_1_history_migrates),
        cmocka_unit_test(at_lists_parse),
        cmocka_unit_test(trend_at_orders_and_frequencies),
    };
    snprintf(dir, sizeof dir, "%s", td_test_tmpdir());
    int rc = td_test_main("history_spectra", tests, sizeof tests / sizeof tests[0]);
    rmdir(dir);
    return rc;
}
