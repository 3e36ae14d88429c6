/* bin/simulate --unbalance-response end to end on fixtures/jeffcott.ini:
 * the JSON keys and values, the CSV tables, both outputs at once, and the
 * failures (usage, no unbalance) that leave no output behind. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define JK "fixtures/jeffcott.ini"

static json_t *obj(json_t *o, const char *key)
{
    json_t *v = json_object_get(o, key);
    if (v == NULL)
        fail_msg("no key \"%s\"", key);
    return v;
}

static double num(json_t *o, const char *key)
{
    json_t *v = obj(o, key);
    if (!json_is_number(v))
        fail_msg("\"%s\" is not a number", key);
    return json_number_value(v);
}

static void json_keys_and_values(void **state)
{
    (void)state;
    char cmd[4096], *out = NULL, *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --unbalance-response 1000:3000:41 --json - %s",
             td_test_bin("simulate"), JK);
    int rc = td_test_run(cmd, &out, &err);
    if (rc != 0)
        fprintf(stderr, "%s\n", err ? err : "");
    assert_int_equal(rc, 0);
    json_error_t jerr;
    json_t *doc = json_loads(out, 0, &jerr);
    assert_non_null(doc);
    assert_string_equal(json_string_value(obj(doc, "tool")),
                        "turbodiag simulate --unbalance-response");
    assert_string_equal(json_string_value(obj(doc, "machine")), "Jeffcott rotor");
    td_assert_near(num(doc, "running_speed_rpm"), 3000.0, 1e-9);
    assert_int_equal((int)num(doc, "speeds"), 41);
    json_t *lines = obj(doc, "unbalance");
    assert_int_equal(json_array_size(lines), 1);
    td_assert_near(num(json_array_get(lines, 0), "kg_m"), 1e-3, 1e-15);
    td_assert_near(num(json_array_get(lines, 0), "phase_deg"), 0.0, 1e-12);
    json_t *probes = obj(doc, "probes");
    /* Three displacement sensors; the accelerometer is left out. */
    assert_int_equal(json_array_size(probes), 3);
    json_t *p = json_array_get(probes, 0);
    assert_string_equal(json_string_value(obj(p, "name")), "disk-y");
    assert_string_equal(json_string_value(obj(p, "site")), "node");
    assert_string_equal(json_string_value(obj(p, "direction")), "y");
    assert_string_equal(json_string_value(obj(json_array_get(probes, 2), "at")), "journal left");
    /* In service at 3000 rpm (r = 1.571): |x| = (m e / M) r^2 / sqrt((1 - r^2)^2
     * + (2 zeta r)^2), well above the critical, lagging by nearly 180. */
    json_t *run = obj(p, "at_running_speed");
    td_assert_near(num(run, "speed_rpm"), 3000.0, 1e-9);
    {
        double r = 3000.0 / 1909.8593, zeta = 0.02;
        double x = 1e-3 / 100.00785 * r * r /
                   sqrt((1 - r * r) * (1 - r * r) + (2 * zeta * r) * (2 * zeta * r));
        td_assert_rel(num(obj(run, "y"), "amplitude_m"), x, 1e-3);
        td_assert_near(num(obj(run, "y"), "phase_deg"),
                       180.0 - 57.29577951 * atan2(2 * zeta * r, r * r - 1), 0.05);
    }
    json_t *resp = obj(p, "response");
    assert_int_equal(json_array_size(resp), 41);
    json_t *first = json_array_get(resp, 0);
    td_assert_near(num(first, "speed_rpm"), 1000.0, 1e-9);
    td_assert_near(num(json_array_get(resp, 40), "speed_rpm"), 3000.0, 1e-9);
    assert_true(num(obj(first, "y"), "amplitude_m") > 0.0);
    (void)num(obj(first, "y"), "phase_deg");
    (void)num(obj(first, "z"), "amplitude_m");
    (void)num(obj(first, "z"), "phase_deg");
    td_assert_rel(num(first, "major_semi_axis_m"), num(obj(first, "y"), "amplitude_m"), 1e-6);
    (void)num(first, "minor_semi_axis_m");
    /* A circular orbit has no major axis. */
    assert_true(json_is_null(obj(first, "major_angle_deg")));
    assert_string_equal(json_string_value(obj(first, "whirl")), "forward");
    json_t *peaks = obj(p, "peaks");
    assert_int_equal(json_array_size(peaks), 1);
    json_t *k = json_array_get(peaks, 0);
    /* 200.07 rad/s = 1910.55 rpm (tests/test_unbalance.c has the closed
     * form); AF about 25, 36 % below 3000 rpm, 16 % required. */
    td_assert_rel(num(k, "speed_rpm"), 1910.55, 1e-4);
    td_assert_rel(num(k, "amplification_factor"), 24.96, 1e-3);
    td_assert_near(num(k, "phase_deg"), 91.15, 0.01);
    td_assert_near(num(k, "separation_margin_pct"), 36.315, 0.01);
    td_assert_near(num(k, "required_margin_pct"), 16.0, 1e-9);
    assert_true(json_is_true(obj(k, "meets_api")));
    assert_string_equal(json_string_value(obj(k, "side")), "below_operating_speed");
    assert_true(num(k, "half_power_low_rpm") < num(k, "speed_rpm"));
    assert_true(num(k, "half_power_high_rpm") > num(k, "speed_rpm"));
    (void)num(k, "amplitude_m");
    (void)obj(k, "ellipse");
    json_t *shape = obj(k, "deflected_shape");
    assert_int_equal(json_array_size(shape), 3);
    td_assert_near(num(json_array_get(shape, 2), "x_m"), 1.0, 1e-12);
    td_assert_rel(num(json_array_get(shape, 2), "major_semi_axis_m"), num(k, "amplitude_m"), 1e-5);
    td_assert_rel(num(obj(k, "largest_deflection"), "major_semi_axis_m"), num(k, "amplitude_m"),
                  1e-5);
    json_decref(doc);
    free(out);
    free(err);
}

static size_t count_lines(const char *s, const char *prefix)
{
    size_t n = 0;
    for (const char *l = s; l != NULL && *l != '\0';) {
        if (strncmp(l, prefix, strlen(prefix)) == 0)
            n++;
        const char *nl = strchr(l, '\n');
        l = nl != NULL ? nl + 1 : NULL;
    }
    return n;
}

/* --csv and --json together: both files, the CSV with one row per probe
 * and speed, a blank line, then the peaks; an unavailable value (the
 * range ends inside the peak) is an empty field. */
static void csv_and_json_files(void **state)
{
    (void)state;
    char cmd[8192];
    const char *csv = td_test_scratch_path("u.csv");
    const char *json = td_test_scratch_path("u.json");
    snprintf(cmd, sizeof cmd, "%s --unbalance-response 1500:1930:44 --csv %s --json %s %s",
             td_test_bin("simulate"), csv, json, JK);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    char *c = td_test_slurp(csv, NULL), *j = td_test_slurp(json, NULL);
    assert_non_null(c);
    assert_non_null(j);
    assert_true(strncmp(c,
                        "probe,speed_rpm,y_amplitude_m,y_phase_deg,z_amplitude_m,z_phase_deg,"
                        "major_semi_axis_m,minor_semi_axis_m,major_angle_deg,whirl\n",
                        strlen("probe,speed_rpm,y_amplitude_m")) == 0);
    assert_int_equal(count_lines(c, "disk-y,"), 44 + 1);
    assert_int_equal(count_lines(c, "left-y,"), 44 + 1);
    const char *t = strstr(c, "\n\nprobe,speed_rpm,amplitude_m,phase_deg,half_power_low_rpm,"
                              "half_power_high_rpm,amplification_factor,separation_margin_pct,"
                              "required_margin_pct,meets_api,side\n");
    assert_non_null(t);
    const char *row = strstr(t, "\ndisk-y,");
    assert_non_null(row);
    /* speed, amplitude, phase, low, (empty high), (empty AF), SM,
     * (empty required), (empty verdict), side */
    double rpm, amp, ph, lo, sm;
    char side[64];
    assert_int_equal(sscanf(row + 1, "disk-y,%lf,%lf,%lf,%lf,,,%lf,,,%63s", &rpm, &amp, &ph, &lo,
                            &sm, side),
                     6);
    td_assert_rel(rpm, 1910.55, 1e-4);
    assert_string_equal(side, "below_operating_speed");
    json_error_t jerr;
    json_t *doc = json_loads(j, 0, &jerr);
    assert_non_null(doc);
    json_t *k = json_array_get(json_object_get(json_array_get(json_object_get(doc, "probes"), 0),
                                               "peaks"),
                               0);
    assert_true(json_is_null(json_object_get(k, "amplification_factor")));
    assert_true(json_is_null(json_object_get(k, "meets_api")));
    json_decref(doc);
    free(c);
    free(j);
}

static void usage_errors(void **state)
{
    (void)state;
    static const char *const bad[] = {"3000:1000:10", "1000:3000:1", "1000:3000:2.5",
                                      "-5:3000:10", "1000:3000"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char cmd[4096], *err = NULL;
        snprintf(cmd, sizeof cmd, "%s --unbalance-response %s %s", td_test_bin("simulate"),
                 bad[i], JK);
        assert_int_equal(td_test_run(cmd, NULL, &err), 1);
        assert_non_null(strstr(err, "--unbalance-response takes"));
        free(err);
    }
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s --unbalance-response 1000:3000:11 --modal %s",
             td_test_bin("simulate"), JK);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 1);
    char *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --unbalance-response 1000:3000:11 --json - --csv - %s",
             td_test_bin("simulate"), JK);
    assert_int_equal(td_test_run(cmd, NULL, &err), 1);
    assert_non_null(strstr(err, "standard output"));
    free(err);
}

/* A machine without unbalance: exit 2, the file named, nothing written. */
static void no_unbalance_writes_nothing(void **state)
{
    (void)state;
    const char *ini = td_test_scratch_path("bare.ini");
    char *src = td_test_slurp(JK, NULL);
    assert_non_null(src);
    FILE *f = fopen(ini, "w");
    assert_non_null(f);
    for (char *line = strtok(src, "\n"); line != NULL; line = strtok(NULL, "\n"))
        if (strncmp(line, "unbalance", 9) != 0)
            fprintf(f, "%s\n", line);
    fclose(f);
    free(src);
    const char *json = td_test_scratch_path("out.json");
    char cmd[8192], *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --unbalance-response 1000:3000:11 --json %s %s",
             td_test_bin("simulate"), json, ini);
    assert_int_equal(td_test_run(cmd, NULL, &err), 2);
    assert_non_null(strstr(err, ini));
    assert_non_null(strstr(err, "no unbalance"));
    struct stat st;
    assert_int_not_equal(stat(json, &st), 0);
    assert_int_equal(td_test_count_files(td_test_scratch_dir()), 1);
    free(err);
}

/* --operating-rpm: the margins from the range's nearer end (2200 rpm is
 * 13.2 % above the 1910.5 rpm peak, short of the 16 % its AF needs). */
static void operating_range(void **state)
{
    (void)state;
    char cmd[4096], *out = NULL;
    snprintf(cmd, sizeof cmd,
             "%s --unbalance-response 1000:3000:41 --operating-rpm 2200:3600 --json - %s",
             td_test_bin("simulate"), JK);
    assert_int_equal(td_test_run(cmd, &out, NULL), 0);
    json_error_t jerr;
    json_t *doc = json_loads(out, 0, &jerr);
    assert_non_null(doc);
    td_assert_near(num(doc, "min_operating_speed_rpm"), 2200.0, 1e-9);
    td_assert_near(num(doc, "max_continuous_speed_rpm"), 3600.0, 1e-9);
    json_t *k = json_array_get(obj(json_array_get(obj(doc, "probes"), 0), "peaks"), 0);
    double nc = num(k, "speed_rpm");
    td_assert_near(num(k, "separation_margin_pct"), 100.0 * (2200.0 - nc) / 2200.0, 1e-6);
    td_assert_near(num(k, "required_margin_pct"), 16.0, 1e-9);
    assert_true(json_is_false(obj(k, "meets_api")));
    json_decref(doc);
    free(out);
    static const char *const bad[] = {"0:3000", "3000:2000", "3000"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char *err = NULL;
        snprintf(cmd, sizeof cmd, "%s --unbalance-response 1000:3000:11 --operating-rpm %s %s",
                 td_test_bin("simulate"), bad[i], JK);
        assert_int_equal(td_test_run(cmd, NULL, &err), 1);
        assert_non_null(strstr(err, "--operating-rpm takes"));
        free(err);
    }
    char *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --modal --operating-rpm 2000:3000 %s", td_test_bin("simulate"),
             JK);
    assert_int_equal(td_test_run(cmd, NULL, &err), 1);
    assert_non_null(strstr(err, "goes with --unbalance-response"));
    free(err);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(json_keys_and_values),
        cmocka_unit_test_setup_teardown(csv_and_json_files, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test(usage_errors),
        cmocka_unit_test(operating_range),
        cmocka_unit_test_setup_teardown(no_unbalance_writes_nothing, td_test_scratch_setup,
                                        td_test_scratch_teardown),
    };
    return td_test_main("unbalance_cli", tests, sizeof tests / sizeof tests[0]);
}
