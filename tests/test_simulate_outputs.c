/* Sensor noise and the run summary: the noise keys of a [sensor] section
 * and [simulation] sensor_noise_seed (values, defaults and one test per
 * error), bin/simulate adding the asked noise to the asked sensors only,
 * reproducibly, and summary.json carrying the journal positions of every
 * bearing (linear and toothed-coupling runs) and the semi-coupling figures,
 * equal to bearings.csv and train.csv. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/io.h"
#include "turbodiag/machine.h"

/* ---- machine keys ---------------------------------------------------------- */

/* A small valid machine: rotor R (1 m, 5 elements) on bearings A and B;
 * sensor S's section is last, so that extra lines append to it. */
static const char base_ini[] =
    "[machine]\n" /*  1 */
    "speed_rpm = 3000\n" /*  2 */
    "[material steel]\n" /*  3 */
    "density_kg_m3 = 7850\n" /*  4 */
    "youngs_modulus_pa = 210e9\n" /*  5 */
    "shear_modulus_pa = 81e9\n" /*  6 */
    "[rotor R]\n" /*  7 */
    "material = steel\n" /*  8 */
    "section = 1.0 0.2 0 5\n" /*  9 */
    "[bearing A]\n" /* 10 */
    "rotor = R\n" /* 11 */
    "position_m = 0\n" /* 12 */
    "kyy_n_m = 1e8\n" /* 13 */
    "kzz_n_m = 1e8\n" /* 14 */
    "cyy_n_s_m = 1e3\n" /* 15 */
    "czz_n_s_m = 1e3\n" /* 16 */
    "[bearing B]\n" /* 17 */
    "rotor = R\n" /* 18 */
    "position_m = 1.0\n" /* 19 */
    "kyy_n_m = 2e8\n" /* 20 */
    "kzz_n_m = 2e8\n" /* 21 */
    "cyy_n_s_m = 2e3\n" /* 22 */
    "czz_n_s_m = 2e3\n" /* 23 */
    "[sensor S]\n" /* 24 */
    "at = journal A\n" /* 25 */
    "direction = y\n"; /* 26 */
#define BASE_LINES 26

/* Load the base with `kind` and `extra` lines appended to sensor S (line
 * 23 on); NULL with err on failure.  *path gets the file's name. */
static td_machine *load_with(const char *kind, const char *extra, td_error *err, char *path,
                             size_t n)
{
    const char *dir = td_test_tmpdir();
    snprintf(path, n, "%s/t.ini", dir);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, "%skind = %s\n%s", base_ini, kind, extra);
    fclose(f);
    td_machine *m = td_machine_load(path, NULL, 0, err);
    unlink(path);
    rmdir(dir);
    return m;
}

/* The error must start with "PATH:LINE: " and contain want. */
static void expect_error(const char *kind, const char *extra, int line, td_status code,
                         const char *want)
{
    td_error err;
    char path[4200], prefix[4300];
    td_machine *m = load_with(kind, extra, &err, path, sizeof path);
    if (m != NULL) {
        td_machine_free(m);
        fail_msg("loaded, expected an error with '%s'", want);
    }
    snprintf(prefix, sizeof prefix, "%s:%d: ", path, line);
    if (strncmp(err.msg, prefix, strlen(prefix)) != 0 || strstr(err.msg, want) == NULL)
        fail_msg("error '%s'\n  wanted prefix '%s' and '%s'", err.msg, prefix, want);
    assert_int_equal(err.code, code);
}

/* Each kind takes the key with its own unit; without one the noise is 0
 * and the seed is unset (-1); a seed is read as given. */
static void noise_keys_load(void **state)
{
    (void)state;
    static const struct {
        const char *kind, *line;
        double want;
    } cases[] = {
        {"acceleration", "noise_rms_m_s2 = 4e-3\n", 4e-3},
        {"velocity", "noise_rms_m_s = 2e-5\n", 2e-5},
        {"displacement", "noise_rms_m = 2.5e-7\n", 2.5e-7},
        {"displacement", "", 0.0},
    };
    td_error err;
    char path[4200];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        td_machine *m = load_with(cases[i].kind, cases[i].line, &err, path, sizeof path);
        if (m == NULL)
            fail_msg("%s", err.msg);
        assert_int_equal(m->nsensors, 1);
        td_assert_near(m->sensors[0].noise_rms_si, cases[i].want, 0.0);
        assert_int_equal(m->sim.sensor_noise_seed, -1);
        td_machine_free(m);
    }
    td_machine *m = load_with("acceleration", "[simulation]\nsensor_noise_seed = 9876543210\n",
                              &err, path, sizeof path);
    if (m == NULL)
        fail_msg("%s", err.msg);
    assert_int_equal(m->sim.sensor_noise_seed, 9876543210L);
    td_machine_free(m);
}

/* A key whose unit is not the sensor's is refused at its line, naming the
 * right key, whatever the order of kind and noise lines. */
static void noise_key_must_match_kind(void **state)
{
    (void)state;
    expect_error("acceleration", "noise_rms_m = 1e-7\n", BASE_LINES + 2, TD_EFORMAT,
                 "sensor S has kind acceleration: its noise key is noise_rms_m_s2, not "
                 "noise_rms_m");
    expect_error("displacement", "noise_rms_m_s2 = 1e-3\n", BASE_LINES + 2, TD_EFORMAT,
                 "sensor S has kind displacement: its noise key is noise_rms_m, not "
                 "noise_rms_m_s2");
    expect_error("velocity", "noise_rms_m_s2 = 1e-3\n", BASE_LINES + 2, TD_EFORMAT,
                 "its noise key is noise_rms_m_s, not noise_rms_m_s2");
}

static void noise_value_errors(void **state)
{
    (void)state;
    expect_error("acceleration", "noise_rms_m_s2 = -1e-3\n", BASE_LINES + 2, TD_ERANGE,
                 "sensor noise_rms_m_s2 must be >= 0 (got -0.001)");
    expect_error("acceleration", "noise_rms_m_s2 = 1 mg\n", BASE_LINES + 2, TD_EFORMAT,
                 "sensor noise_rms_m_s2: expected a number (got '1 mg')");
    expect_error("acceleration", "noise_rms_m_s2 = 1e-3\nnoise_rms_m_s2 = 2e-3\n",
                 BASE_LINES + 3, TD_EFORMAT, "duplicate key noise_rms_m_s2");
    expect_error("acceleration", "noise_rms_mm_s2 = 1\n", BASE_LINES + 2, TD_EFORMAT,
                 "unknown key 'noise_rms_mm_s2' in [sensor S]");
    expect_error("acceleration", "[simulation]\nsensor_noise_seed = -2\n", BASE_LINES + 3,
                 TD_ERANGE, "simulation sensor_noise_seed must be an integer from 0 to");
    expect_error("acceleration", "[simulation]\nsensor_noise_seed = 1.5\n", BASE_LINES + 3,
                 TD_ERANGE, "(got '1.5')");
}

/* ---- bin/simulate ------------------------------------------------------------ */

/* Run bin/simulate with args; fails the test on a non-zero exit. */
static void simulate(const char *args)
{
    char cmd[16384], *err = NULL;
    snprintf(cmd, sizeof cmd, "%s %s", td_test_bin("simulate"), args);
    int rc = td_test_run(cmd, NULL, &err);
    if (rc != 0)
        fail_msg("%s: exit %d: %s", cmd, rc, err ? err : "");
    free(err);
}

/* A sensor's samples, *n of them. */
static double *read_wav(const char *dir, const char *name, size_t *n)
{
    char path[8400];
    snprintf(path, sizeof path, "%s/%s.wav", dir, name);
    td_error err;
    td_io_recording *r = td_io_recording_open(path, NULL, &err);
    if (r == NULL)
        fail_msg("%s", err.msg);
    size_t cap = (size_t)td_io_recording_get_info(r)->frames + 1;
    double *y = malloc(cap * sizeof *y);
    assert_non_null(y);
    *n = td_io_recording_read(r, y, cap, &err);
    td_io_recording_close(r);
    return y;
}

static json_t *load_summary(const char *dir)
{
    char path[8400];
    snprintf(path, sizeof path, "%s/summary.json", dir);
    json_error_t jerr;
    json_t *doc = json_load_file(path, 0, &jerr);
    if (doc == NULL)
        fail_msg("%s: %s", path, jerr.text);
    return doc;
}

static json_t *find_named(json_t *arr, const char *name)
{
    size_t i;
    json_t *o;
    json_array_foreach(arr, i, o)
    {
        if (strcmp(json_string_value(json_object_get(o, "name")), name) == 0)
            return o;
    }
    fail_msg("no entry named %s", name);
    return NULL;
}

static void rm_rf(const char *dir)
{
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

/* Short runs of the linear K-60 fixture: 10 revolutions written. */
#define SHORT_RUN "--duration-s 0.2 --warmup-s 0.05"

/* The noise shows only on the sensors that ask for it, with the asked
 * r.m.s. (the difference to a noiseless run; 10240 frames, within 3 %,
 * the estimate's own scatter being 0.7 %); an explicit 0 changes nothing
 * (sensors.csv byte for byte); a rerun draws the same noise and another
 * sensor_noise_seed other noise; summary.json states levels and seed. */
static void simulate_adds_the_asked_noise(void **state)
{
    (void)state;
    char tmp[4096], d0[4200], dz[4200], dn[4200], dr[4200], ds[4200], args[16384];
    snprintf(tmp, sizeof tmp, "%s", td_test_tmpdir());
    snprintf(d0, sizeof d0, "%s/plain", tmp);
    snprintf(dz, sizeof dz, "%s/zero", tmp);
    snprintf(dn, sizeof dn, "%s/noisy", tmp);
    snprintf(dr, sizeof dr, "%s/again", tmp);
    snprintf(ds, sizeof ds, "%s/seed", tmp);
    snprintf(args, sizeof args, SHORT_RUN " -o %s fixtures/k60.ini", d0);
    simulate(args);
    snprintf(args, sizeof args,
             SHORT_RUN " --set 'sensor B2-vertical.noise_rms_m_s2=0' --set "
                       "'sensor J2-y.noise_rms_m=0' -o %s fixtures/k60.ini",
             dz);
    simulate(args);
    const char *noisy = SHORT_RUN " --set 'sensor B2-vertical.noise_rms_m_s2=1e-3' --set "
                                  "'sensor J2-y.noise_rms_m=2e-7'";
    snprintf(args, sizeof args, "%s -o %s fixtures/k60.ini", noisy, dn);
    simulate(args);
    snprintf(args, sizeof args, "%s -o %s fixtures/k60.ini", noisy, dr);
    simulate(args);
    snprintf(args, sizeof args, "%s --set 'simulation.sensor_noise_seed=5' -o %s fixtures/k60.ini",
             noisy, ds);
    simulate(args);

    char p0[8400], pz[8400];
    snprintf(p0, sizeof p0, "%s/sensors.csv", d0);
    snprintf(pz, sizeof pz, "%s/sensors.csv", dz);
    size_t l0, lz;
    char *c0 = td_test_slurp(p0, &l0), *cz = td_test_slurp(pz, &lz);
    assert_non_null(c0);
    assert_non_null(cz);
    assert_int_equal(l0, lz);
    assert_memory_equal(c0, cz, l0);
    free(c0);
    free(cz);

    static const struct {
        const char *name;
        double rms;
    } sensors[] = {{"B2-vertical", 1e-3}, {"J2-y", 2e-7}, {"B2-horizontal", 0.0},
                   {"J2-z", 0.0}};
    for (size_t s = 0; s < sizeof sensors / sizeof sensors[0]; s++) {
        size_t n0, nn, nr, nsd;
        double *y0 = read_wav(d0, sensors[s].name, &n0);
        double *yn = read_wav(dn, sensors[s].name, &nn);
        double *yr = read_wav(dr, sensors[s].name, &nr);
        double *ysd = read_wav(ds, sensors[s].name, &nsd);
        assert_int_equal(n0, 10240);
        assert_int_equal(nn, n0);
        assert_int_equal(nr, n0);
        assert_int_equal(nsd, n0);
        /* Same seed: the same samples. */
        assert_memory_equal(yn, yr, n0 * sizeof *yn);
        double e2 = 0;
        size_t same_seed5 = 0;
        for (size_t i = 0; i < n0; i++) {
            e2 += (yn[i] - y0[i]) * (yn[i] - y0[i]);
            same_seed5 += ysd[i] == yn[i];
        }
        if (sensors[s].rms > 0) {
            td_assert_rel(sqrt(e2 / (double)n0), sensors[s].rms, 0.03);
            assert_true(same_seed5 < 10);
        } else {
            assert_memory_equal(yn, y0, n0 * sizeof *yn);
        }
        free(y0);
        free(yn);
        free(yr);
        free(ysd);
    }

    json_t *sum = load_summary(dn);
    json_t *sens = json_object_get(sum, "sensors");
    td_assert_near(json_real_value(
                       json_object_get(find_named(sens, "B2-vertical"), "noise_rms_m_s2")),
                   1e-3, 0.0);
    td_assert_near(json_real_value(json_object_get(find_named(sens, "J2-y"), "noise_rms_m")),
                   2e-7, 0.0);
    td_assert_near(json_real_value(
                       json_object_get(find_named(sens, "B1-vertical"), "noise_rms_m_s2")),
                   0.0, 0.0);
    json_int_t seed =
        json_integer_value(json_object_get(json_object_get(sum, "parameters"),
                                           "sensor_noise_seed"));
    assert_true(seed >= 0);
    json_decref(sum);
    sum = load_summary(ds);
    assert_int_equal(json_integer_value(json_object_get(json_object_get(sum, "parameters"),
                                                        "sensor_noise_seed")),
                     5);
    json_decref(sum);
    /* The seed summary.json reports, given back, draws the same noise. */
    snprintf(args, sizeof args,
             "%s --set 'simulation.sensor_noise_seed=%lld' -o %s/back fixtures/k60.ini", noisy,
             (long long)seed, tmp);
    simulate(args);
    char dback[4200];
    snprintf(dback, sizeof dback, "%s/back", tmp);
    size_t nb, nn;
    double *yb = read_wav(dback, "B2-vertical", &nb), *yn = read_wav(dn, "B2-vertical", &nn);
    assert_int_equal(nb, nn);
    assert_memory_equal(yb, yn, nb * sizeof *yb);
    free(yb);
    free(yn);
    rm_rf(tmp);
}

/* Linear train, 50 whole revolutions written after the default warm-up:
 * the response to unbalance is periodic with zero mean, so every journal's
 * mean position equals its static one within 1 % of its vibration
 * amplitude (measured: at most 0.32 %; what is left is the decaying
 * start-up transient, about 10 Hz, 1 % of the 1X amplitude; with 10
 * revolutions it reaches 5 %), and the peak-to-peak is between one and
 * two amplitudes. */
static void linear_run_reports_bearing_means(void **state)
{
    (void)state;
    char tmp[4096], args[8400];
    snprintf(tmp, sizeof tmp, "%s", td_test_tmpdir());
    snprintf(args, sizeof args, "--duration-s 1 --warmup-s 0.2 -o %s/run fixtures/k60.ini", tmp);
    simulate(args);
    char dir[4200];
    snprintf(dir, sizeof dir, "%s/run", tmp);
    json_t *sum = load_summary(dir);
    json_t *bearings = json_object_get(sum, "bearings");
    assert_int_equal(json_array_size(bearings), 4);
    assert_null(json_object_get(sum, "coupling")); /* no toothed coupling */
    size_t i;
    json_t *b;
    json_array_foreach(bearings, i, b)
    {
        static const char *const axis[2] = {"y", "z"};
        for (int d = 0; d < 2; d++) {
            char key[64];
            snprintf(key, sizeof key, "static_journal_%s_m", axis[d]);
            double st = json_real_value(json_object_get(b, key));
            snprintf(key, sizeof key, "mean_journal_%s_m", axis[d]);
            double mean = json_real_value(json_object_get(b, key));
            snprintf(key, sizeof key, "amp_journal_%s_m", axis[d]);
            double amp = json_real_value(json_object_get(b, key));
            snprintf(key, sizeof key, "pp_journal_%s_m", axis[d]);
            double pp = json_real_value(json_object_get(b, key));
            assert_true(amp > 0);
            td_assert_near(mean, st, 0.01 * amp);
            assert_true(pp >= amp && pp <= 2.0 * amp);
        }
    }
    json_decref(sum);
    rm_rf(tmp);
}

/* Numbers of a key,value CSV line set or a header + rows table. */
static double train_value(const char *csv, const char *key)
{
    char pat[128];
    snprintf(pat, sizeof pat, "\n%s,", key);
    const char *p = strstr(csv, pat);
    if (p == NULL)
        fail_msg("train.csv has no %s", key);
    return strtod(p + strlen(pat), NULL);
}

/* Toothed coupling: summary.json's bearings agree with bearings.csv (which
 * prints 7 significant digits: relative 1e-6) and its coupling figures with
 * train.csv (9 digits: 1e-8). */
static void toothed_summary_matches_the_csv_files(void **state)
{
    (void)state;
    char tmp[4096], args[8400], dir[4200], path[8400];
    snprintf(tmp, sizeof tmp, "%s", td_test_tmpdir());
    snprintf(dir, sizeof dir, "%s/run", tmp);
    snprintf(args, sizeof args,
             "--duration-s 0.1 --warmup-s 0.05 -o %s fixtures/k60-twc-healthy-40mw.ini", dir);
    simulate(args);
    json_t *sum = load_summary(dir);
    snprintf(path, sizeof path, "%s/bearings.csv", dir);
    char *csv = td_test_slurp(path, NULL);
    assert_non_null(csv);
    static const char header[] =
        "bearing,static_y_m,static_z_m,mean_y_m,mean_z_m,pp_y_m,pp_z_m,amp_y_m,amp_z_m\n";
    assert_memory_equal(csv, header, strlen(header));
    static const char *const keys[8] = {"static_journal_y_m", "static_journal_z_m",
                                        "mean_journal_y_m",   "mean_journal_z_m",
                                        "pp_journal_y_m",     "pp_journal_z_m",
                                        "amp_journal_y_m",    "amp_journal_z_m"};
    json_t *bearings = json_object_get(sum, "bearings");
    size_t rows = 0;
    for (char *line = strtok(csv + strlen(header), "\n"); line != NULL;
         line = strtok(NULL, "\n"), rows++) {
        char *comma = strchr(line, ',');
        assert_non_null(comma);
        *comma = '\0';
        json_t *b = find_named(bearings, line);
        char *p = comma + 1;
        for (int k = 0; k < 8; k++) {
            char *end;
            double v = strtod(p, &end);
            assert_true(end != p);
            td_assert_rel(json_real_value(json_object_get(b, keys[k])), v, 1e-6);
            p = *end == ',' ? end + 1 : end;
        }
    }
    assert_int_equal(rows, 4);
    assert_int_equal(json_array_size(bearings), 4);
    free(csv);

    snprintf(path, sizeof path, "%s/train.csv", dir);
    csv = td_test_slurp(path, NULL);
    assert_non_null(csv);
    json_t *coupling = json_object_get(sum, "coupling");
    assert_non_null(coupling);
    assert_int_equal(json_object_size(coupling), 12);
    const char *key;
    json_t *v;
    json_object_foreach(coupling, key, v)
    {
        assert_true(strncmp(key, "semi_", 5) == 0);
        td_assert_rel(json_real_value(v), train_value(csv, key), 1e-8);
    }
    free(csv);
    json_decref(sum);
    rm_rf(tmp);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(noise_keys_load),
    cmocka_unit_test(noise_key_must_match_kind),
    cmocka_unit_test(noise_value_errors),
    cmocka_unit_test(simulate_adds_the_asked_noise),
    cmocka_unit_test(linear_run_reports_bearing_means),
    cmocka_unit_test(toothed_summary_matches_the_csv_files),
};

TD_TEST_MAIN("simulate_outputs", tests)
