/*
 * Strict numbers everywhere (issue 11): one test per value case.
 *
 *   - the parser takes decimal numbers only: hex floats, inf/nan spellings
 *     and a NUL byte inside a field are refused, each with its own code;
 *   - a NUL byte in a CSV value or header, and a hex float in a CSV value
 *     or a machine description, are refused naming FILE:LINE (and the
 *     column), exit 4, no output;
 *   - --recorded-at beyond the year 9999 is refused naming the option;
 *   - a shaft position of 1e300 um (or any beyond 0.1 m) and a time of
 *     1e300 s are refused naming FILE:LINE and the range;
 *   - machine keys beyond the physics of their unit are refused;
 *   - position thresholds are inclusive: exactly 20 % of the clearance
 *     reads watch, exactly 40 % alert, just below 20 % ok;
 *   - options: decimal only and one message per mistake (a missing value
 *     named as such).
 *
 * Every file is written inside td_test_tmpdir(); outputs go to a folder of
 * their own, which must stay empty when a run is refused.
 */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/error.h"
#include "turbodiag/io.h"
#include "turbodiag/machine.h"
#include "turbodiag/parse.h"
#include "turbodiag/positions.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define EXIT_USAGE td_error_exit_code(TD_EUSAGE)
#define EXIT_DATA td_error_exit_code(TD_EFORMAT)

static char in_dir[4096], out_dir[4096];

static const char *in_path(const char *name)
{
    static char p[4][4400];
    static int k;
    k = (k + 1) % 4;
    snprintf(p[k], sizeof p[k], "%s/%s", in_dir, name);
    return p[k];
}

static void write_bytes(const char *path, const void *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(b, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

static void write_text(const char *path, const char *s) { write_bytes(path, s, strlen(s)); }

/* How many times needle occurs in hay. */
static int count_of(const char *hay, const char *needle)
{
    int n = 0;
    for (const char *p = hay; (p = strstr(p, needle)) != NULL; p += strlen(needle))
        n++;
    return n;
}

/* Run prog with args: exit want_rc, stderr holding w1 and w2 (NULL: any),
 * one message only (the program's name once), and out_dir empty. */
static void expect_refused(const char *prog, const char *args, int want_rc, const char *w1,
                           const char *w2)
{
    char cmd[16000], *err = NULL;
    snprintf(cmd, sizeof cmd, "%s %s", td_test_bin(prog), args);
    int rc = td_test_run(cmd, NULL, &err);
    if (rc != want_rc || err == NULL || (w1 != NULL && strstr(err, w1) == NULL) ||
        (w2 != NULL && strstr(err, w2) == NULL))
        fprintf(stderr, "%s\n  exit %d (want %d)\n  stderr: %s  want \"%s\" and \"%s\"\n", cmd,
                rc, want_rc, err ? err : "(none)", w1 ? w1 : "", w2 ? w2 : "");
    assert_int_equal(rc, want_rc);
    assert_non_null(err);
    if (w1 != NULL)
        assert_non_null(strstr(err, w1));
    if (w2 != NULL)
        assert_non_null(strstr(err, w2));
    char name[64];
    snprintf(name, sizeof name, "%s: ", prog);
    assert_int_equal(count_of(err, name), 1);
    assert_true(count_of(err, "(see ") <= 1); /* the hint once, if at all */
    free(err);
    assert_int_equal(td_test_count_files(out_dir), 0);
}

/* diagnose INPUT with --json and --spectrum into out_dir: refused. */
static void diag_refused(const char *input, const char *opts, int want_rc, const char *w1,
                         const char *w2)
{
    char args[12000];
    snprintf(args, sizeof args, "--json '%s/out.json' --spectrum '%s/spec.csv' %s '%s'", out_dir,
             out_dir, opts, input);
    expect_refused("diagnose", args, want_rc, w1, w2);
}

/* A CSV recording "a" at 25.6 kHz (give --rate 25600): a header, 60000
 * rows of a 4 kHz tone; row bad (0-based) is replaced by the bytes
 * bad_field of length bad_len.  Data row i is on line i + 2. */
static void write_csv_with(const char *path, const char *header, size_t header_len, size_t bad,
                           const char *bad_field, size_t bad_len)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fwrite(header, 1, header_len, f);
    fputc('\n', f);
    for (size_t i = 0; i < 60000; i++) {
        if (i == bad && bad_field != NULL)
            fwrite(bad_field, 1, bad_len, f);
        else
            fprintf(f, "%.6f", 0.1 * sin(2 * M_PI * 4000.0 * (double)i / 25600.0));
        fputc('\n', f);
    }
    assert_int_equal(fclose(f), 0);
}

/* ------------------------------------------------------------------ */
/* The parser                                                         */

static void parser_takes_decimal_numbers_only(void **state)
{
    (void)state;
    double v = -1;
    static const struct {
        const char *text;
        size_t len;
        int rc;
        double v;
    } cases[] = {
        {"1.5e3", 5, TD_PARSE_OK, 1500.0},
        {" -.5 ", 5, TD_PARSE_OK, -0.5},
        {"+5.", 3, TD_PARSE_OK, 5.0},
        {"7E-2", 4, TD_PARSE_OK, 0.07},
        {"0x1p3", 5, TD_PARSE_HEX, 0},
        {"-0X10", 5, TD_PARSE_HEX, 0},
        {"0x", 2, TD_PARSE_HEX, 0},
        {"inf", 3, TD_PARSE_RANGE, 0},
        {"-Infinity", 9, TD_PARSE_RANGE, 0},
        {"nan", 3, TD_PARSE_RANGE, 0},
        {"NAN(123)", 8, TD_PARSE_RANGE, 0},
        {"1e999", 5, TD_PARSE_RANGE, 0},
        {"1.5\0junk", 8, TD_PARSE_NUL, 0},
        {"\0", 1, TD_PARSE_NUL, 0},
        {"1e", 2, TD_PARSE_NOT_NUMBER, 0},
        {"e5", 2, TD_PARSE_NOT_NUMBER, 0},
        {".", 1, TD_PARSE_NOT_NUMBER, 0},
        {"+-1", 3, TD_PARSE_NOT_NUMBER, 0},
        {"1,5", 3, TD_PARSE_NOT_NUMBER, 0},
        {"1 000", 5, TD_PARSE_NOT_NUMBER, 0},
        {"infinite", 8, TD_PARSE_NOT_NUMBER, 0},
        {"", 0, TD_PARSE_NOT_NUMBER, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        v = -1;
        int rc = td_parse_double(cases[i].text, cases[i].len, &v);
        if (rc != cases[i].rc)
            fail_msg("\"%.*s\": got %d, want %d", (int)cases[i].len, cases[i].text, rc,
                     cases[i].rc);
        if (rc == TD_PARSE_OK)
            td_assert_rel(v, cases[i].v, 1e-15);
        else
            assert_true(v == -1); /* untouched */
    }
    long l = -1;
    assert_int_equal(td_parse_long("0x10", 4, 0, 100, &l), TD_PARSE_HEX);
    assert_int_equal(td_parse_long("12\0" "3", 4, 0, 10000, &l), TD_PARSE_NUL);
    assert_int_equal(td_parse_long("99999999999999999999", 20, 0, 100, &l), TD_PARSE_RANGE);
    assert_int_equal(td_parse_long("-3", 2, -5, 5, &l), TD_PARSE_OK);
    assert_int_equal(l, -3);
    /* Each refusal has its own words. */
    assert_non_null(strstr(td_parse_problem(TD_PARSE_HEX), "hexadecimal"));
    assert_non_null(strstr(td_parse_problem(TD_PARSE_NUL), "NUL byte"));
    assert_non_null(strstr(td_parse_problem(TD_PARSE_RANGE), "not finite"));
    assert_non_null(strstr(td_parse_problem(TD_PARSE_NOT_NUMBER), "not a number"));
}

/* ------------------------------------------------------------------ */
/* CSV recordings                                                     */

/* Before the fix "0.05<NUL>99" read as 0.05: the value was cut. */
static void csv_nul_in_a_value(void **state)
{
    (void)state;
    const char *p = in_path("nulval.csv");
    write_csv_with(p, "a", 1, 1000, "0.05\0" "99", 7);
    diag_refused(p, "--rate 25600", EXIT_DATA, "nulval.csv:1002: column 1 contains a NUL byte",
                 "at byte 5");
}

static void csv_nul_in_the_header(void **state)
{
    (void)state;
    const char *p = in_path("nulhdr.csv");
    write_csv_with(p, "time_s,a\0b", 10, (size_t)-1, NULL, 0);
    diag_refused(p, "--rate 25600", EXIT_DATA, "nulhdr.csv:1: column 2 contains a NUL byte",
                 NULL);
    /* The same through the shaft-position reader. */
    const char *q = in_path("nulpos.csv");
    write_bytes(q, "time,bearing,x_um\0,y_um\n2026-01-01,B2,1,2\n", 42);
    char args[12000];
    snprintf(args, sizeof args, "positions --json '%s/p.json' '%s'", out_dir, q);
    expect_refused("diagnose", args, EXIT_DATA, "nulpos.csv:1: column 3 contains a NUL byte",
                   NULL);
}

static void csv_hex_float_in_a_value(void **state)
{
    (void)state;
    const char *p = in_path("hex.csv");
    write_csv_with(p, "a", 1, 1000, "0x1p-3", 6);
    diag_refused(p, "--rate 25600", EXIT_DATA, "hex.csv:1002: column 1 (a): \"0x1p-3\"",
                 "is a hexadecimal number (only decimal numbers are accepted)");
    /* In the first row of a file without a header it is no header: the
     * row is refused rather than skipped as column names. */
    const char *q = in_path("hexfirst.csv");
    write_csv_with(q, "0x1p-3", 6, (size_t)-1, NULL, 0);
    diag_refused(q, "--rate 25600", EXIT_DATA, "hexfirst.csv:1: column 1", "hexadecimal");
}

static void csv_inf_and_nan_spellings(void **state)
{
    (void)state;
    const char *p = in_path("infinity.csv");
    write_csv_with(p, "a", 1, 1000, "-Infinity", 9);
    diag_refused(p, "--rate 25600", EXIT_DATA, "infinity.csv:1002: column 1 (a)",
                 "NaN or infinite");
    p = in_path("nanpay.csv");
    write_csv_with(p, "a", 1, 1000, "nan(0x7)", 8);
    diag_refused(p, "--rate 25600", EXIT_DATA, "nanpay.csv:1002: column 1 (a)",
                 "NaN or infinite");
}

/* ------------------------------------------------------------------ */
/* Machine descriptions                                               */

/* fixtures/k60.ini with the first line starting with key replaced by
 * "key = value"; *line receives its number. */
static const char *machine_with(const char *name, const char *key, const char *value, int *line)
{
    size_t n = 0;
    char *src = td_test_slurp("fixtures/k60.ini", &n);
    assert_non_null(src);
    const char *p = in_path(name);
    FILE *f = fopen(p, "wb");
    assert_non_null(f);
    int ln = 0, done = 0;
    for (char *s = src; *s != '\0';) {
        char *e = strchr(s, '\n');
        size_t len = e != NULL ? (size_t)(e - s) + 1 : strlen(s);
        ln++;
        if (!done && strncmp(s, key, strlen(key)) == 0 && (s[strlen(key)] == ' ' ||
                                                           s[strlen(key)] == '=')) {
            fprintf(f, "%s = %s\n", key, value);
            *line = ln;
            done = 1;
        } else {
            fwrite(s, 1, len, f);
        }
        s += len;
    }
    assert_true(done);
    assert_int_equal(fclose(f), 0);
    free(src);
    return p;
}

static void ini_hex_float(void **state)
{
    (void)state;
    int line = 0;
    const char *p = machine_with("hex.ini", "density_kg_m3", "0x1.eaap12", &line);
    char want[128], args[12000];
    snprintf(want, sizeof want, "hex.ini:%d: material density_kg_m3", line);
    snprintf(args, sizeof args, "--modal --json '%s/m.json' '%s'", out_dir, p);
    expect_refused("simulate", args, EXIT_DATA, want, "'0x1.eaap12' is hexadecimal");
    /* And as an override on the command line. */
    snprintf(args, sizeof args, "--modal --json '%s/m.json' --set 'machine.speed_rpm=0xBB8' %s",
             out_dir, "fixtures/k60.ini");
    expect_refused("simulate", args, EXIT_DATA, "machine.speed_rpm=0xBB8", "hexadecimal");
}

/* Values no machine has: refused naming the line, the bound and why. */
static void ini_values_beyond_their_quantity(void **state)
{
    (void)state;
    static const struct {
        const char *key, *value, *bound;
    } cases[] = {
        {"speed_rpm", "1e300", "beyond 1e+06 rpm"},
        {"density_kg_m3", "78500", "beyond 23000 kg/m3"},
        {"youngs_modulus_pa", "2.1e15", "beyond 1.2e+12 Pa"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int line = 0;
        const char *p = machine_with("big.ini", cases[i].key, cases[i].value, &line);
        char want[128], args[12000];
        snprintf(want, sizeof want, "big.ini:%d:", line);
        snprintf(args, sizeof args, "--modal --json '%s/m.json' '%s'", out_dir, p);
        expect_refused("simulate", args, EXIT_DATA, want, cases[i].bound);
    }
    /* A field of a list entry, bounded by its name: a diameter in mm
     * written as m. */
    int line = 0;
    const char *p = machine_with("mm.ini", "section", "0.15 250 0 1", &line);
    char want[128], args[12000];
    snprintf(want, sizeof want, "mm.ini:%d: rotor outer_diameter_m = 250 is beyond 100 m", line);
    snprintf(args, sizeof args, "--modal --json '%s/m.json' '%s'", out_dir, p);
    expect_refused("simulate", args, EXIT_DATA, want, NULL);
    /* Lengths: the bound is on the value in metres. */
    td_error err;
    td_machine_override o = {.assignment = "bearing B1.diameter_m=1e300"};
    td_machine *m = td_machine_load("fixtures/k60.ini", &o, 1, &err);
    if (m != NULL) {
        /* k60's bearings may be given by coefficients, without a film
         * geometry: then the length bound is shown on a position. */
        td_machine_free(m);
        o.assignment = "bearing B1.position_m=1e300";
        m = td_machine_load("fixtures/k60.ini", &o, 1, &err);
    }
    assert_null(m);
    assert_int_equal(err.code, TD_ERANGE);
    assert_non_null(strstr(err.msg, "beyond 100 m"));
}

/* ------------------------------------------------------------------ */
/* Times and positions                                                */

static void recorded_at_overflow(void **state)
{
    (void)state;
    const char *rec = in_path("tone.wav");
    td_test_write_mesh_case(rec, 0, 7);
    char args[12000];
    snprintf(args, sizeof args, "--recorded-at 99999999999999999999 --history '%s/h.db'",
             out_dir);
    diag_refused(rec, args, EXIT_USAGE, "--recorded-at", "beyond +-253402300799 s");
    snprintf(args, sizeof args, "--recorded-at 1e999 --history '%s/h.db'", out_dir);
    diag_refused(rec, args, EXIT_USAGE, "--recorded-at", "not finite");
    /* The last second of the year 9999 is a time; the next is not. */
    double t;
    bool is_date;
    assert_int_equal(td_positions_parse_time("253402300799", 12, &t, &is_date), 0);
    assert_int_equal(td_positions_parse_time("253402300800", 12, &t, &is_date), -2);
    assert_int_equal(td_positions_parse_time("9999-12-31T23:59:59Z", 20, &t, &is_date), 0);
    td_assert_near(t, TD_POSITIONS_MAX_TIME_S, 0.0);
}

static void position_of_1e300_um(void **state)
{
    (void)state;
    const char *p = in_path("far.csv");
    write_text(p, "time,bearing,x_um,y_um\n"
                  "2026-01-01,B2,10,20\n"
                  "2026-02-01,B2,1e300,20\n");
    char args[12000];
    snprintf(args, sizeof args, "positions --json '%s/p.json' '%s'", out_dir, p);
    expect_refused("diagnose", args, EXIT_DATA, "far.csv:3: column x_um: position 1e+300 um",
                   "beyond +-100000 um (0.1 m)");
    /* Wide layout, just beyond the bound. */
    p = in_path("farwide.csv");
    write_text(p, "time,B2_x_um,B2_y_um\n2026-01-01,0,0\n2026-02-01,0,-100001\n");
    snprintf(args, sizeof args, "positions --json '%s/p.json' '%s'", out_dir, p);
    expect_refused("diagnose", args, EXIT_DATA, "farwide.csv:3: column B2_y_um", "0.1 m");
    /* A time of 1e300 s. */
    p = in_path("late.csv");
    write_text(p, "time_s,bearing,x_um,y_um\n0,B2,1,1\n1e300,B2,1,1\n");
    snprintf(args, sizeof args, "positions --json '%s/p.json' '%s'", out_dir, p);
    expect_refused("diagnose", args, EXIT_DATA, "late.csv:3: column time", "year 9999");
    /* The library refuses it too. */
    td_error err;
    td_positions *ps = td_positions_alloc(&err);
    assert_non_null(ps);
    assert_int_equal(td_positions_add(ps, 0.0, "B2", 2, 0.2, 0.0, 7, &err), TD_ERANGE);
    assert_non_null(strstr(err.msg, "beyond"));
    assert_int_equal(td_positions_add(ps, 0.0, "B2", 2, 0.1, -0.1, 7, &err), TD_OK);
    td_positions_free(ps);
}

/* Bearings B1..B3 at 0, then B2 moved by dx_um: the differential B2-B3
 * after removing the common motion is exactly dx_um. */
static td_rules_level coupling_level_cfg(double dx_um, int fractions)
{
    const char *p = in_path("thr.csv");
    char text[512];
    snprintf(text, sizeof text,
             "time,bearing,x_um,y_um\n2026-01-01,B1,0,0\n2026-01-01,B2,0,0\n2026-01-01,B3,0,0\n"
             "2026-02-01,B1,0,0\n2026-02-01,B2,%.17g,0\n2026-02-01,B3,0,0\n",
             dx_um);
    write_text(p, text);
    td_error err;
    td_positions *ps = td_positions_read_csv(p, &err);
    assert_non_null(ps);
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    if (fractions) {
        /* Levels as fractions of the clearance (--watch, --alert). */
        cfg.coupling_watch_m = 0.0;
        cfg.coupling_alert_m = 0.0;
    }
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, ps, &r, &err), TD_OK);
    td_positions_free(ps);
    assert_true(r.have_coupling);
    td_assert_rel(r.coupling_m, dx_um * 1e-6, 1e-12);
    assert_string_equal(r.flags[0].what, "misalignment");
    return r.flags[0].level;
}

/* "Watch from 20 %" of the 350 um clearance: 70 um is 0.19999999999999998
 * in double arithmetic, and must read watch; 140 um alert.  The default
 * levels in micrometres (watch from 30, alert from 60 um) are inclusive
 * too. */
static void position_exactly_at_the_threshold(void **state)
{
    (void)state;
    assert_true(70e-6 / 350e-6 < 0.2); /* the round-off the rule absorbs */
    assert_int_equal(coupling_level_cfg(70.0, 1), TD_RULES_WATCH);
    assert_int_equal(coupling_level_cfg(140.0, 1), TD_RULES_ALERT);
    assert_int_equal(coupling_level_cfg(69.99, 1), TD_RULES_OK);
    assert_int_equal(coupling_level_cfg(139.99, 1), TD_RULES_WATCH);
    assert_int_equal(coupling_level_cfg(30.0, 0), TD_RULES_WATCH);
    assert_int_equal(coupling_level_cfg(60.0, 0), TD_RULES_ALERT);
    assert_int_equal(coupling_level_cfg(29.99, 0), TD_RULES_OK);
    assert_int_equal(coupling_level_cfg(59.99, 0), TD_RULES_WATCH);
    /* Through the program, with the levels as fractions: the JSON says
     * watch. */
    const char *p = in_path("thr.csv");
    char cmd[12000], *out = NULL;
    coupling_level_cfg(70.0, 1);
    snprintf(cmd, sizeof cmd, "%s positions --watch 0.2 --alert 0.4 --json - '%s'",
             td_test_bin("diagnose"), p);
    assert_int_equal(td_test_run(cmd, &out, NULL), 0);
    json_error_t je;
    json_t *doc = json_loads(out, 0, &je);
    assert_non_null(doc);
    json_t *f0 = json_array_get(json_object_get(doc, "flags"), 0);
    assert_string_equal(json_string_value(json_object_get(f0, "level")), "watch");
    json_decref(doc);
    free(out);
}

/* ------------------------------------------------------------------ */
/* Options                                                            */

static void options_decimal_and_one_message(void **state)
{
    (void)state;
    const char *rec = in_path("opt.wav");
    td_test_write_mesh_case(rec, 0, 3);
    /* Each was two messages for one mistake, or accepted. */
    diag_refused(rec, "--packets abc", EXIT_USAGE, "--packets needs a whole number from 2",
                 "\"abc\" is not a whole number");
    diag_refused(rec, "--channel 0x1", EXIT_USAGE, "--channel", "hexadecimal");
    diag_refused(rec, "--peaks 2.5", EXIT_USAGE, "--peaks", "not a whole number");
    diag_refused(rec, "--speed-rpm 0x1p11", EXIT_USAGE, "--speed-rpm", "hexadecimal");
    diag_refused(rec, "--velocity-zones 0x1p1,4,8", EXIT_USAGE, "--velocity-zones",
                 "number 1 of \"0x1p1,4,8\" is a hexadecimal number");
    diag_refused(rec, "--velocity-zones 1,2,3,4", EXIT_USAGE, "--velocity-zones",
                 "3 numbers separated by ','");
    char args[12000];
    snprintf(args, sizeof args, "orbit --json '%s/o.json' --probe-angles nan,45 '%s'", out_dir,
             rec);
    expect_refused("diagnose", args, EXIT_USAGE, "--probe-angles", "not finite");
    diag_refused(rec, "--rule nosuch_db=3", EXIT_USAGE, "--rule: unknown key \"nosuch_db\"",
                 NULL);
    /* A missing value is named as such, not as an unknown option. */
    expect_refused("diagnose", "trend --history", EXIT_USAGE, "option --history needs a value",
                   NULL);
    expect_refused("simulate", "fixtures/k60.ini -o", EXIT_USAGE, "option -o needs a value", NULL);
    snprintf(args, sizeof args, "--campbell 0:inf:5 --csv '%s/c.csv' fixtures/k60.ini", out_dir);
    expect_refused("simulate", args, EXIT_USAGE, "--campbell takes RPM_LO:RPM_HI:STEPS", NULL);
    snprintf(args, sizeof args, "--campbell 0:3000:2.5 --csv '%s/c.csv' fixtures/k60.ini",
             out_dir);
    expect_refused("simulate", args, EXIT_USAGE, "--campbell", "whole number of STEPS");
    snprintf(args, sizeof args, "--campbell 0:3000:0x10 --csv '%s/c.csv' fixtures/k60.ini",
             out_dir);
    expect_refused("simulate", args, EXIT_USAGE, "--campbell", "hexadecimal");
}

static int setup(void **state)
{
    (void)state;
    snprintf(in_dir, sizeof in_dir, "%s", td_test_tmpdir());
    snprintf(out_dir, sizeof out_dir, "%s", td_test_tmpdir());
    return 0;
}

static void remove_all(const char *dir)
{
    DIR *d = opendir(dir);
    if (d == NULL)
        return;
    struct dirent *e;
    char p[8400];
    while ((e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

static int teardown(void **state)
{
    (void)state;
    remove_all(in_dir);
    remove_all(out_dir);
    return 0;
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(parser_takes_decimal_numbers_only),
    cmocka_unit_test_setup_teardown(csv_nul_in_a_value, setup, teardown),
    cmocka_unit_test_setup_teardown(csv_nul_in_the_header, setup, teardown),
    cmocka_unit_test_setup_teardown(csv_hex_float_in_a_value, setup, teardown),
    cmocka_unit_test_setup_teardown(csv_inf_and_nan_spellings, setup, teardown),
    cmocka_unit_test_setup_teardown(ini_hex_float, setup, teardown),
    cmocka_unit_test_setup_teardown(ini_values_beyond_their_quantity, setup, teardown),
    cmocka_unit_test_setup_teardown(recorded_at_overflow, setup, teardown),
    cmocka_unit_test_setup_teardown(position_of_1e300_um, setup, teardown),
    cmocka_unit_test_setup_teardown(position_exactly_at_the_threshold, setup, teardown),
    cmocka_unit_test_setup_teardown(options_decimal_and_one_message, setup, teardown),
};

TD_TEST_MAIN("strict", tests)
