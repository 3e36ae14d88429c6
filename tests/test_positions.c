/* Shaft-position trends: the paper's Table 1 (fixtures/table1_positions.csv)
 * flags misalignment across the HPR-MLPR coupling (bearings 2 and 3), the
 * after-overhaul reading alone and a common movement of all bearings flag
 * nothing; drift rates, ISO 8601 times, the wide layout and the reader's
 * error messages. */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/positions.h"

#define TABLE1 "fixtures/table1_positions.csv"
/* Table 1 values are whole micrometres; sums of a few of them in double are
 * exact to far below 1e-12 m. */
#define TOL_M 1e-12

static td_positions *load_table1(void)
{
    td_error err;
    td_positions *p = td_positions_read_csv(TABLE1, &err);
    if (p == NULL)
        fail_msg("%s", err.msg);
    return p;
}

static const td_rules_evidence *find_evidence(const td_positions_flag *f, const char *name)
{
    for (size_t i = 0; i < f->nevidence; i++)
        if (strcmp(f->evidence[i].name, name) == 0)
            return &f->evidence[i];
    fail_msg("no evidence '%s'", name);
    return NULL;
}

static void table1_flags_coupling_misalignment(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    assert_int_equal(p->nbearings, 4);
    assert_int_equal(p->nreadings, 8);
    assert_true(p->time_is_date);
    /* um -> m at the edge: bearing 1 after overhaul is (-135, +268) um. */
    td_assert_near(p->readings[0].x_m, -135e-6, TOL_M);
    td_assert_near(p->readings[0].y_m, 268e-6, TOL_M);
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result r;
    td_error err;
    assert_int_equal(td_positions_analyze(&cfg, p, &r, &err), TD_OK);
    /* Changes: B1 (-60, 97), B2 (-16, 24), B3 (-73, -68), B4 (-13, 16) um;
     * common mode (-40.5, 17.25) um; B2 - B3 = (57, 92) um, 108.2 um. */
    td_assert_near(r.common_dx_m, -40.5e-6, TOL_M);
    td_assert_near(r.common_dy_m, 17.25e-6, TOL_M);
    td_assert_near(r.coupling_dx_m, 57e-6, TOL_M);
    td_assert_near(r.coupling_dy_m, 92e-6, TOL_M);
    td_assert_near(r.coupling_m, hypot(57e-6, 92e-6), TOL_M);
    td_assert_near(r.coupling_fraction, hypot(57.0, 92.0) / 350.0, 1e-12);
    td_assert_near(r.bearings[2].res_m, hypot(-73 + 40.5, -68 - 17.25) * 1e-6, TOL_M);
    td_assert_near(r.bearings[1].res_m, hypot(-16 + 40.5, 24 - 17.25) * 1e-6, TOL_M);
    /* Drift over 304 days: bearing 3 x moves -73 um. */
    double dt = 304.0 * 86400.0;
    assert_true(r.bearings[2].have_drift);
    td_assert_rel(r.bearings[2].drift_x_m_s, -73e-6 / dt, 1e-12);
    td_assert_rel(r.bearings[2].drift_y_m_s * TD_POSITIONS_MONTH_S, -68.0 / 304.0 * 30.44 * 1e-6,
                  1e-12);

    const td_positions_flag *f = &r.flags[0];
    assert_string_equal(f->what, "misalignment");
    assert_true(f->level == TD_RULES_WATCH || f->level == TD_RULES_ALERT);
    /* 108 um: past the 60 um acceptable alignment offset at 3000 r/min. */
    assert_int_equal(f->level, TD_RULES_ALERT);
    td_assert_near(find_evidence(f, "2-3 differential")->value, r.coupling_m, 0.0);
    td_assert_near(find_evidence(f, "3 residual")->value, r.bearings[2].res_m, 0.0);
    td_assert_near(find_evidence(f, "2 residual")->value, r.bearings[1].res_m, 0.0);
    assert_non_null(strstr(f->explanation, "Bearings 2 and 3"));
    assert_non_null(strstr(f->explanation, "mostly bearing 3"));
    print_message("Table 1: %s %s: %s\n", f->what, td_rules_level_name(f->level), f->explanation);
    /* Nothing else: the common movement is 44 um, 13 % of the clearance. */
    assert_int_equal(r.nflags, 1);
    /* Absolute eccentricity is not judged by default, but reported:
     * bearing 4 reads 446 um from the probes' zero, above the clearance. */
    td_assert_near(r.bearings[3].eccentricity, hypot(143.0, 423.0) / 350.0, 1e-12);
    td_positions_free(p);
}

/* A copy of the readings with t_s <= t_max, shifted by (sx, sy) when later
 * than t_shift. */
static td_positions *copy(const td_positions *p, double t_max, double t_shift, double sx,
                          double sy, double t_add)
{
    td_positions *q = td_positions_alloc(NULL);
    assert_non_null(q);
    for (size_t i = 0; i < p->nreadings; i++) {
        const td_positions_reading *a = &p->readings[i];
        if (a->t_s > t_max)
            continue;
        const char *nm = p->names[a->bearing];
        assert_int_equal(td_positions_add(q, a->t_s, nm, strlen(nm), a->x_m, a->y_m, 0, NULL),
                         TD_OK);
        if (a->t_s <= t_shift)
            assert_int_equal(td_positions_add(q, a->t_s + t_add, nm, strlen(nm), a->x_m + sx,
                                              a->y_m + sy, 0, NULL),
                             TD_OK);
    }
    return q;
}

static void after_overhaul_alone_flags_nothing(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    double t0 = p->readings[0].t_s;
    td_positions *q = copy(p, t0, -INFINITY, 0, 0, 0);
    assert_int_equal(q->nreadings, 4);
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, q, &r, NULL), TD_OK);
    assert_int_equal(r.nflags, 1);
    assert_int_equal(r.flags[0].level, TD_RULES_OK);
    td_assert_near(r.coupling_m, 0.0, 0.0);
    assert_false(r.bearings[0].have_drift);
    assert_non_null(strstr(r.flags[0].explanation, "no sign"));
    td_positions_free(q);
    td_positions_free(p);
}

static void common_movement_flags_nothing(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    double t0 = p->readings[0].t_s;
    /* All four bearings move by one and the same 80 um vector in 300 days. */
    double s = 80e-6 / sqrt(2.0);
    td_positions *q = copy(p, t0, t0, s, -s, 300 * 86400.0);
    assert_int_equal(q->nreadings, 8);
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, q, &r, NULL), TD_OK);
    td_assert_near(r.common_m, 80e-6, TOL_M);
    td_assert_near(r.coupling_m, 0.0, TOL_M);
    for (size_t b = 0; b < 4; b++) {
        td_assert_near(r.bearings[b].moved_m, 80e-6, TOL_M);
        td_assert_near(r.bearings[b].res_m, 0.0, TOL_M);
    }
    assert_int_equal(r.nflags, 1);
    assert_int_equal(r.flags[0].level, TD_RULES_OK);
    /* 200 um together (57 % of the clearance) is a common-movement watch,
     * still no misalignment. */
    td_positions_free(q);
    s = 200e-6 / sqrt(2.0);
    q = copy(p, t0, t0, s, s, 300 * 86400.0);
    assert_int_equal(td_positions_analyze(&cfg, q, &r, NULL), TD_OK);
    assert_int_equal(r.flags[0].level, TD_RULES_OK);
    assert_int_equal(r.nflags, 2);
    assert_string_equal(r.flags[1].what, "common movement");
    assert_int_equal(r.flags[1].level, TD_RULES_WATCH);
    td_positions_free(q);
    td_positions_free(p);
}

static void since_moves_the_baseline(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    double t1 = p->readings[4].t_s;
    /* A third survey identical to the 10-month one, 200 days later. */
    td_positions *q = copy(p, INFINITY, -INFINITY, 0, 0, 0);
    for (size_t i = 4; i < 8; i++) {
        const td_positions_reading *a = &p->readings[i];
        const char *nm = p->names[a->bearing];
        assert_int_equal(
            td_positions_add(q, a->t_s + 200 * 86400.0, nm, strlen(nm), a->x_m, a->y_m, 0, NULL),
            TD_OK);
    }
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    cfg.use_since = true;
    cfg.since_t_s = t1;
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, q, &r, NULL), TD_OK);
    assert_int_equal(r.flags[0].level, TD_RULES_OK);
    td_assert_near(r.coupling_m, 0.0, 0.0);
    assert_int_equal(r.bearings[2].nused, 2);
    /* A since after every reading leaves the bearings without data. */
    cfg.since_t_s = t1 + 1e9;
    td_error err;
    assert_int_equal(td_positions_analyze(&cfg, q, &r, &err), TD_ESHORT);
    assert_non_null(strstr(err.msg, "bearing 1"));
    td_positions_free(q);
    td_positions_free(p);
}

static void drift_is_least_squares(void **state)
{
    (void)state;
    /* 10 um/month along x on bearing 3 with a +-2 um scatter that has zero
     * mean and zero least-squares slope over the 6 monthly readings. */
    td_positions *q = td_positions_alloc(NULL);
    const double rate = 10e-6 / TD_POSITIONS_MONTH_S;
    const double scatter[6] = {2e-6, -2e-6, 0.0, 0.0, -2e-6, 2e-6};
    for (int k = 0; k < 6; k++) {
        double t = 1.1e9 + k * TD_POSITIONS_MONTH_S;
        const char *names[4] = {"B1", "B2", "B3", "B4"};
        for (int b = 0; b < 4; b++) {
            double x = (b == 2) ? rate * (t - 1.1e9) + scatter[k] : 0.0;
            assert_int_equal(td_positions_add(q, t, names[b], 2, x, 0.0, 0, NULL), TD_OK);
        }
    }
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, q, &r, NULL), TD_OK);
    /* The scatter is symmetric about the middle time, so the fit returns
     * the rate to rounding. */
    td_assert_rel(r.bearings[2].drift_x_m_s, rate, 1e-9);
    td_assert_rel(r.bearings[2].drift_x_m_s * TD_POSITIONS_MONTH_S, 10e-6, 1e-9);
    td_assert_near(r.bearings[0].drift_m_s, 0.0, 0.0);
    /* First to last reading B3 moved 50 um (the scatter is +2 um at both
     * ends), B2 not: the common mode cancels in the differential; "2" and
     * "3" match B2 and B3 by number. */
    td_assert_near(r.coupling_m, 50e-6, 1e-12);
    td_assert_rel(r.coupling_drift_m_s, rate, 1e-9);
    td_positions_free(q);
}

static void iso_times_parse(void **state)
{
    (void)state;
    double t;
    bool d;
    assert_int_equal(td_positions_parse_time("1970-01-01", 10, &t, &d), 0);
    td_assert_near(t, 0.0, 0.0);
    assert_true(d);
    assert_int_equal(td_positions_parse_time("2005-11-10", 10, &t, &d), 0);
    double t2;
    assert_int_equal(td_positions_parse_time("2005-01-10", 10, &t2, &d), 0);
    td_assert_near(t - t2, 304 * 86400.0, 0.0);
    /* 2000-03-01 follows a leap day. */
    assert_int_equal(td_positions_parse_time("2000-03-01", 10, &t, &d), 0);
    assert_int_equal(td_positions_parse_time("2000-02-28", 10, &t2, &d), 0);
    td_assert_near(t - t2, 2 * 86400.0, 0.0);
    const char *a = "2005-01-10T08:30:15.5Z", *b = "2005-01-10 10:30:15.5+02:00";
    assert_int_equal(td_positions_parse_time(a, strlen(a), &t, &d), 0);
    assert_int_equal(td_positions_parse_time(b, strlen(b), &t2, &d), 0);
    td_assert_near(t, t2, 0.0);
    assert_int_equal(td_positions_parse_time("2005-01-10", 10, &t2, &d), 0);
    td_assert_near(t - t2, 8 * 3600 + 30 * 60 + 15.5, 1e-6);
    assert_int_equal(td_positions_parse_time(" 12.5 ", 6, &t, &d), 0);
    td_assert_near(t, 12.5, 0.0);
    assert_false(d);
    const char *bad[] = {"2005-02-29", "2005-1-10", "2005-01-10T25:00", "2005-01-10x", "12abc",
                         ""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(td_positions_parse_time(bad[i], strlen(bad[i]), &t, &d), -1);
}

static const char *write_file(const char *name, const char *text)
{
    static char path[4200];
    snprintf(path, sizeof path, "%s/%s", td_test_tmpdir(), name);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
    return path;
}

static void wide_layout_reads(void **state)
{
    (void)state;
    const char *path = write_file("wide.csv",
                                  "time_s;B1_x_um;B1_y_um;B2_x_um;B2_y_um;B3_x_um;B3_y_um\n"
                                  "0;1;2;3;4;5;6\n"
                                  "# a comment row\n"
                                  "86400;1;2;;;15;16\n");
    td_error err;
    td_positions *p = td_positions_read_csv(path, &err);
    if (p == NULL)
        fail_msg("%s", err.msg);
    assert_false(p->time_is_date);
    assert_int_equal(p->nbearings, 3);
    assert_int_equal(p->nreadings, 5); /* B2 has no second reading */
    assert_string_equal(p->names[2], "B3");
    td_assert_near(p->readings[4].x_m, 15e-6, TOL_M);
    td_assert_near(p->readings[4].t_s, 86400.0, 0.0);
    assert_int_equal(p->readings[4].line, 4);
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, p, &r, &err), TD_OK);
    /* B3 moved (10, 10) um, B1 and B2 not: common (3.33, 3.33); B2-B3 =
     * (-10, -10) um. */
    td_assert_near(r.coupling_m, hypot(10e-6, 10e-6), TOL_M);
    td_positions_free(p);
}

static void bad_number_names_file_line_column(void **state)
{
    (void)state;
    const char *path = write_file("bad.csv", "time,bearing,x_um,y_um\n"
                                             "2005-01-10,1,-135,268\n"
                                             "2005-01-10,2,-151,abc\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_int_equal(err.code, TD_EFORMAT);
    assert_non_null(strstr(err.msg, "bad.csv:3:"));
    assert_non_null(strstr(err.msg, "y_um"));
    assert_non_null(strstr(err.msg, "abc"));
}

static void missing_column_is_named(void **state)
{
    (void)state;
    const char *path = write_file("nocol.csv", "time,bearing,x_um\n2005-01-10,1,-135\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_non_null(strstr(err.msg, "nocol.csv:1:"));
    assert_non_null(strstr(err.msg, "y_um"));
    path = write_file("notime.csv", "when,bearing,x_um,y_um\n1,1,1,1\n");
    assert_null(td_positions_read_csv(path, &err));
    assert_non_null(strstr(err.msg, "no time column"));
}

static void mixed_times_are_refused(void **state)
{
    (void)state;
    const char *path = write_file("mixed.csv", "time,bearing,x_um,y_um\n"
                                               "2005-01-10,1,1,1\n"
                                               "3600,1,1,1\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_non_null(strstr(err.msg, "mixed.csv:3:"));
    assert_non_null(strstr(err.msg, "seconds"));
}

static void bad_date_is_refused(void **state)
{
    (void)state;
    const char *path = write_file("date.csv", "time,bearing,x_um,y_um\n2005-13-10,1,1,1\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_non_null(strstr(err.msg, "date.csv:2: column time"));
}

static void field_count_is_checked(void **state)
{
    (void)state;
    const char *path = write_file("count.csv", "time,bearing,x_um,y_um\n2005-01-10,1,1\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_non_null(strstr(err.msg, "count.csv:2: 3 fields"));
}

static void empty_file_is_refused(void **state)
{
    (void)state;
    const char *path = write_file("empty.csv", "time,bearing,x_um,y_um\n");
    td_error err;
    assert_null(td_positions_read_csv(path, &err));
    assert_int_equal(err.code, TD_ESHORT);
    assert_null(td_positions_read_csv("/nonexistent/x.csv", &err));
    assert_int_equal(err.code, TD_EIO);
}

static void unknown_coupling_bearing_is_refused(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    snprintf(cfg.coupling_b, sizeof cfg.coupling_b, "%s", "7");
    td_positions_result r;
    td_error err;
    assert_int_equal(td_positions_analyze(&cfg, p, &r, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "'7'"));
    assert_non_null(strstr(err.msg, "1, 2, 3, 4"));
    td_positions_free(p);
}

static void absolute_eccentricity_when_centred(void **state)
{
    (void)state;
    td_positions *p = load_table1();
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    cfg.absolute_eccentricity = true;
    td_positions_result r;
    assert_int_equal(td_positions_analyze(&cfg, p, &r, NULL), TD_OK);
    /* Latest: B1 414 um (1.18), B2 433 (1.24), B3 404 (1.16), B4 446
     * (1.28): all beyond the clearance, which no journal reaches, so four
     * instrument (probe reference) flags of unknown level, and no
     * eccentricity alert. */
    assert_int_equal(r.nflags, 5);
    for (size_t k = 1; k < 5; k++) {
        assert_string_equal(r.flags[k].what, "probe reference");
        assert_int_equal(r.flags[k].level, TD_RULES_UNKNOWN);
        assert_true(r.bearings[k - 1].beyond_clearance);
        assert_non_null(strstr(r.flags[k].explanation, "instrument or reference problem"));
    }
    td_positions_free(p);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(table1_flags_coupling_misalignment),
    cmocka_unit_test(after_overhaul_alone_flags_nothing),
    cmocka_unit_test(common_movement_flags_nothing),
    cmocka_unit_test(since_moves_the_baseline),
    cmocka_unit_test(drift_is_least_squares),
    cmocka_unit_test(iso_times_parse),
    cmocka_unit_test(wide_layout_reads),
    cmocka_unit_test(bad_number_names_file_line_column),
    cmocka_unit_test(missing_column_is_named),
    cmocka_unit_test(mixed_times_are_refused),
    cmocka_unit_test(bad_date_is_refused),
    cmocka_unit_test(field_count_is_checked),
    cmocka_unit_test(empty_file_is_refused),
    cmocka_unit_test(unknown_coupling_bearing_is_refused),
    cmocka_unit_test(absolute_eccentricity_when_centred),
};

TD_TEST_MAIN("positions", tests)
