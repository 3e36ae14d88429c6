/*
 * Run-up and coast-down (simulate's speed ramp and keyphasor, diagnose
 * bode): the speed profile and its angle against their closed forms; the
 * keyphasor's pulses against the programmed speed; a simulated run-up of
 * ROSS's reference rotor through its first critical (fixtures/
 * ross-runup.ini) analysed by bin/diagnose bode against the steady
 * unbalance response of the same machine (td_simulate_unbalance_machine, src/modal/
 * unbalance.c); and one test per error path of the new keys and options.
 */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/machine.h"
#include "turbodiag/simrun.h"
#include "turbodiag/simulate.h"
#include "turbodiag/unbalance.h"
#include "turbodiag/units.h"

#define RUNUP_INI "fixtures/ross-runup.ini"
#define PI 3.14159265358979323846

/* ---- speed profile ------------------------------------------------------ */

/* Simpson's rule of the speed over [0, t] in 2 m panels. */
static double angle_by_quadrature(const td_simrun_config *c, double t, int m)
{
    double h = t / (2.0 * m), s = td_simrun_speed_rad_s(c, 0) + td_simrun_speed_rad_s(c, t);
    for (int i = 1; i < 2 * m; i++)
        s += (i % 2 ? 4.0 : 2.0) * td_simrun_speed_rad_s(c, i * h);
    return s * h / 3.0;
}

static void test_speed_profile(void **state)
{
    (void)state;
    td_simrun_config c;
    /* Run-up 50 -> 150 rad/s at 20 rad/s^2 from t = 1 s: ramp over 1..6 s. */
    td_simrun_config_init(&c, 50.0, 1e-4, 1000.0);
    c.speed_end_rad_s = 150.0;
    c.ramp_rad_s2 = 20.0;
    c.ramp_start_s = 1.0;
    td_assert_near(td_simrun_speed_rad_s(&c, 0.5), 50.0, 1e-12);
    td_assert_near(td_simrun_speed_rad_s(&c, 3.5), 100.0, 1e-12);
    td_assert_near(td_simrun_speed_rad_s(&c, 9.0), 150.0, 1e-12);
    td_assert_near(td_simrun_accel_rad_s2(&c, 3.5), 20.0, 1e-12);
    td_assert_near(td_simrun_accel_rad_s2(&c, 7.0), 0.0, 0);
    /* Angle: 50 t, then + the ramp's mean 100 over 5 s, then 150 (t - 6). */
    td_assert_near(td_simrun_angle_rad(&c, 0.5), 25.0, 1e-12);
    td_assert_rel(td_simrun_angle_rad(&c, 6.0), 50.0 + 500.0, 1e-14);
    td_assert_rel(td_simrun_angle_rad(&c, 8.0), 550.0 + 300.0, 1e-14);
    /* The integral of the speed everywhere (Simpson is exact on each
     * linear piece up to the two kinks, hence the fine panels). */
    for (double t = 0.3; t < 9.0; t += 0.7)
        td_assert_rel(td_simrun_angle_rad(&c, t), angle_by_quadrature(&c, t, 20000), 1e-7);
    /* Coast-down 150 -> 0 at 30 rad/s^2 from 0: stops at 5 s and stays. */
    td_simrun_config_init(&c, 150.0, 1e-4, 1000.0);
    c.speed_end_rad_s = 0.0;
    c.ramp_rad_s2 = 30.0;
    td_assert_near(td_simrun_speed_rad_s(&c, 2.0), 90.0, 1e-12);
    td_assert_near(td_simrun_accel_rad_s2(&c, 2.0), -30.0, 1e-12);
    td_assert_rel(td_simrun_angle_rad(&c, 5.0), 375.0, 1e-14);
    td_assert_rel(td_simrun_angle_rad(&c, 7.0), 375.0, 1e-14);
    /* No ramp: phi = Omega t, the constant-speed runs as before. */
    td_simrun_config_init(&c, 314.0, 1e-4, 1000.0);
    td_assert_near(td_simrun_angle_rad(&c, 2.0), 628.0, 1e-12);
    td_assert_near(td_simrun_accel_rad_s2(&c, 2.0), 0.0, 0);
}

/* The unbalance load through a ramp is minus the unbalance's mass times
 * its acceleration: with U(t) = Fc cos phi + Fs sin phi (= m e times the
 * unit vector toward the unbalance), P = -U'' = Omega^2 U + Omega' (Fc sin
 * phi - Fs cos phi).  Checked against the second difference of U on the
 * ROSS run-up machine, through the ramp (where the tangential term is
 * present) and after it. */
static void test_ramp_load_is_unbalance_inertia(void **state)
{
    (void)state;
    td_error e;
    td_error_clear(&e);
    td_machine *m = td_machine_load(RUNUP_INI, NULL, 0, &e);
    assert_non_null(m);
    td_fe_model *md = td_fe_model_build(m, &e);
    assert_non_null(md);
    td_simrun_config c;
    td_simrun_config_init(&c, td_rpm_to_rad_s(500), 5e-4, 2000.0);
    c.speed_end_rad_s = td_rpm_to_rad_s(1100);
    c.ramp_rad_s2 = td_rpm_to_rad_s(600); /* fast: the tangential term is 13 % at 500 rpm */
    c.ramp_start_s = 0.2;
    td_simrun_probe pr = {.dof = 0, .ref_dof = -1, .kind = TD_SENSOR_DISPLACEMENT};
    td_simrun *sr = td_simrun_alloc(&c, md, &pr, 1, &e);
    assert_non_null(sr);
    size_t n = (size_t)md->n_dof;
    double *P = calloc(n, sizeof *P);
    const double h = 1e-4;
    const double times[] = {0.5, 0.9, 1.1, 1.5}; /* not at the ramp's ends (0.2, 1.2 s) */
    for (size_t k = 0; k < sizeof times / sizeof times[0]; k++) {
        double t = times[k];
        td_simrun_load(sr, t, P);
        double worst = 0, scale = 0;
        for (size_t i = 0; i < n; i++) {
            double u[3];
            for (int j = 0; j < 3; j++) {
                double ph = td_simrun_angle_rad(&c, t + (j - 1) * h);
                u[j] = md->f_unbalance_cos[i] * cos(ph) + md->f_unbalance_sin[i] * sin(ph);
            }
            double want = -(u[2] - 2 * u[1] + u[0]) / (h * h);
            worst = fabs(P[i] - want) > worst ? fabs(P[i] - want) : worst;
            scale = fabs(want) > scale ? fabs(want) : scale;
        }
        assert_true(scale > 0);
        /* Second difference: error (h Omega)^2 / 12 ~ 1e-4 of the load. */
        if (!(worst <= 1e-3 * scale))
            fail_msg("t = %g s: load off by %g of %g", t, worst, scale);
    }
    free(P);
    td_simrun_free(sr);
    td_fe_model_free(md);
    td_machine_free(m);
}

/* ---- helpers -------------------------------------------------------------- */

static json_t *load_json(const char *path)
{
    json_error_t je;
    json_t *doc = json_load_file(path, 0, &je);
    if (doc == NULL)
        fail_msg("%s: %s (line %d)", path, je.text, je.line);
    return doc;
}

static double jnum(const json_t *o, const char *key)
{
    const json_t *v = json_object_get(o, key);
    assert_non_null(v);
    return json_number_value(v);
}

/* simulate -o DIR with extra options; returns the exit status, *err the
 * messages (caller frees). */
static int simulate(const char *opts, const char *dir, const char *ini, char **err)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s %s -o %s %s", td_test_bin("simulate"), opts, dir, ini);
    return td_test_run(cmd, NULL, err);
}

static int bode(const char *args, char **err)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "%s bode %s", td_test_bin("diagnose"), args);
    return td_test_run(cmd, NULL, err);
}

/* ---- the ROSS run-up ------------------------------------------------------ */

static void test_runup_ross_bode(void **state)
{
    (void)state;
    char dir[4096], args[8192], json[4200], html[4200];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    snprintf(json, sizeof json, "%s/bode.json", td_test_scratch_dir());
    snprintf(html, sizeof html, "%s/bode.html", td_test_scratch_dir());
    char *err = NULL;
    int rc = simulate("", dir, RUNUP_INI, &err);
    if (rc != 0)
        fail_msg("simulate: %s", err);
    free(err);
    snprintf(args, sizeof args,
             "--keyphasor %s/kp.wav --machine %s --json %s --report %s %s/disk-y.wav", dir,
             RUNUP_INI, json, html, dir);
    rc = bode(args, &err);
    if (rc != 0)
        fail_msg("diagnose bode: %s", err);
    free(err);

    /* The steady response of the same machine (its unbalance, damping and
     * gyroscopics at each speed), peak refined on the exact response. */
    td_error e;
    td_error_clear(&e);
    td_machine *m = td_machine_load(RUNUP_INI, NULL, 0, &e);
    assert_non_null(m);
    td_unbalance_result *ur = NULL;
    assert_int_equal(td_simulate_unbalance_machine(m, td_rpm_to_rad_s(500), td_rpm_to_rad_s(1100), 121,
                                          &ur, &e),
                     TD_OK);
    assert_int_equal(ur->probes[0].npeaks, 1);
    const td_unbalance_peak *sp = &ur->probes[0].peaks[0];
    double steady_rpm = td_rad_s_to_rpm(sp->speed_rad_s);

    json_t *doc = load_json(json);
    const json_t *probe = json_array_get(json_object_get(doc, "probes"), 0);
    const json_t *peaks = json_object_get(probe, "peaks");
    const json_t *pts = json_object_get(probe, "points");
    assert_int_equal(json_array_size(peaks), 1);
    const json_t *pk = json_array_get(peaks, 0);
    double run_rpm = jnum(pk, "speed_rpm"), dphi = jnum(pk, "phase_change_deg");
    print_message("run-up peak %.2f rpm, steady %.2f rpm (%+.2f %%); phase change %.1f deg; "
                  "AF %.2f (steady %.2f)\n",
                  run_rpm, steady_rpm, 100 * (run_rpm / steady_rpm - 1), dphi,
                  jnum(pk, "amplification_factor"), sp->amplification_factor);
    td_assert_rel(run_rpm, steady_rpm, 0.02);
    /* A run-up passes the peak late, never early: the response lags the
     * sweep. */
    assert_true(run_rpm >= steady_rpm);
    assert_true(dphi >= 150.0 && dphi <= 210.0);
    /* The half-power band of a slow run-up is the steady one, widened a
     * little by the sweep: AF within 10 %. */
    td_assert_rel(jnum(pk, "amplification_factor"), sp->amplification_factor, 0.10);

    /* Every revolution: the keyphasor's speed is the programmed ramp
     * (500 rpm + 20 rpm/s from the start of the written record, which is
     * the end of the warm-up), and well below the critical the 1X vector
     * is the steady one at that speed. */
    size_t n = json_array_size(pts);
    assert_true(n > 400);
    double worst_speed = 0;
    for (size_t k = 0; k < n; k++) {
        const json_t *p = json_array_get(pts, k);
        double t = jnum(p, "t_s"), rpm = jnum(p, "speed_rpm");
        /* The ramp ends at 30 s; the last second holds 1100 rpm. */
        double want = t < 30.0 ? 500.0 + 20.0 * t : 1100.0;
        if (fabs(t - 30.0) < 0.1)
            continue; /* the revolution that straddles the ramp's end */
        double es = fabs(rpm / want - 1);
        worst_speed = es > worst_speed ? es : worst_speed;
    }
    print_message("keyphasor speed: worst %.2g relative to the ramp over %zu revolutions\n",
                  worst_speed, n);
    assert_true(worst_speed < 1e-3);
    /* Far below the critical (the first revolutions, ~510 rpm) against the
     * steady grid point at 510 rpm, within 3 % and 3 degrees: the sweep
     * has little effect there. */
    const json_t *p0 = json_array_get(pts, 2);
    double rpm0 = jnum(p0, "speed_rpm");
    size_t gi = (size_t)llround((rpm0 - 500.0) / 5.0);
    const td_unbalance_point *g = &ur->probes[0].points[gi];
    double srpm = td_rad_s_to_rpm(g->speed_rad_s);
    /* Interpolate the steady amplitude to the revolution's speed from the
     * neighbouring grid point (5 rpm apart). */
    const td_unbalance_point *g2 = &ur->probes[0].points[gi + 1];
    double f = (rpm0 - srpm) / (td_rad_s_to_rpm(g2->speed_rad_s) - srpm);
    double a_st = (1 - f) * td_unbalance_amplitude_m(g, 0) + f * td_unbalance_amplitude_m(g2, 0);
    double ph_st = ((1 - f) * td_unbalance_phase_lag_rad(g, 0) + f * td_unbalance_phase_lag_rad(g2, 0)) *
                   TD_DEG_PER_RAD;
    print_message("at %.1f rpm: run-up %.4g m, %.2f deg; steady %.4g m, %.2f deg\n", rpm0,
                  jnum(p0, "amplitude_1x"), jnum(p0, "phase_lag_1x_deg"), a_st, ph_st);
    td_assert_rel(jnum(p0, "amplitude_1x"), a_st, 0.03);
    td_assert_near(remainder(jnum(p0, "phase_lag_1x_deg") - ph_st, 360.0), 0.0, 3.0);

    /* --machine: the predicted critical beside the measured one is the
     * steady peak (its own grid over the record's speeds, refined). */
    const json_t *pred = json_object_get(doc, "predicted");
    assert_non_null(pred);
    const json_t *ppk =
        json_array_get(json_object_get(json_array_get(json_object_get(pred, "probes"), 0), "peaks"), 0);
    assert_non_null(ppk);
    td_assert_rel(jnum(ppk, "speed_rpm"), steady_rpm, 1e-6);

    /* The report has the Bode and polar plots and the peak table. */
    char *page = td_test_slurp(html, NULL);
    assert_non_null(page);
    assert_non_null(strstr(page, "id=plot-bode-0"));
    assert_non_null(strstr(page, "id=plot-polar-0"));
    assert_non_null(strstr(page, "bode:[{name:"));
    assert_non_null(strstr(page, "id=bode-predicted"));
    free(page);
    json_decref(doc);
    td_unbalance_result_free(ur);
    td_machine_free(m);
}

/* The same run-up with a noisy probe (1 um r.m.s. white noise per sample,
 * 40 % of the 1X at 500 rpm, 3 % of the peak): still exactly one critical,
 * within 2 % of the steady peak (the DFT over a revolution of ~100
 * samples averages the noise down tenfold). */
static void test_runup_noisy_probe(void **state)
{
    (void)state;
    char dir[4096], args[8192], json[4200];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    snprintf(json, sizeof json, "%s/bode.json", td_test_scratch_dir());
    char *err = NULL;
    int rc = simulate("--set 'sensor disk-y.noise_rms_m=1e-6'", dir, RUNUP_INI, &err);
    if (rc != 0)
        fail_msg("simulate: %s", err);
    free(err);
    snprintf(args, sizeof args, "--keyphasor %s/kp.wav --json %s %s/disk-y.wav", dir, json, dir);
    assert_int_equal(bode(args, &err), 0);
    free(err);
    td_error e;
    td_error_clear(&e);
    td_machine *m = td_machine_load(RUNUP_INI, NULL, 0, &e);
    td_unbalance_result *ur = NULL;
    assert_int_equal(td_simulate_unbalance_machine(m, td_rpm_to_rad_s(500), td_rpm_to_rad_s(1100), 61,
                                          &ur, &e),
                     TD_OK);
    json_t *doc = load_json(json);
    const json_t *peaks = json_object_get(json_array_get(json_object_get(doc, "probes"), 0), "peaks");
    assert_int_equal(json_array_size(peaks), 1);
    const json_t *pk = json_array_get(peaks, 0);
    td_assert_rel(jnum(pk, "speed_rpm"), td_rad_s_to_rpm(ur->probes[0].peaks[0].speed_rad_s), 0.02);
    assert_true(jnum(pk, "phase_change_deg") >= 150.0 && jnum(pk, "phase_change_deg") <= 210.0);
    json_decref(doc);
    td_unbalance_result_free(ur);
    td_machine_free(m);
}

/* A fast coast-down 1100 -> 500 rpm at 200 rpm/s: the keyphasor gives the
 * falling speed revolution by revolution, and the speed holds after the
 * ramp's end. */
static void test_coastdown_keyphasor_speed(void **state)
{
    (void)state;
    char dir[4096], args[8192], json[4200];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    snprintf(json, sizeof json, "%s/bode.json", td_test_scratch_dir());
    char *err = NULL;
    int rc = simulate("--ramp 1100:500:200 --duration-s 4 --warmup-s 0.5", dir, RUNUP_INI, &err);
    if (rc != 0)
        fail_msg("simulate: %s", err);
    free(err);
    snprintf(args, sizeof args, "--keyphasor %s/sensors.csv:2 --json %s %s/sensors.csv:1", dir,
             json, dir);
    rc = bode(args, &err);
    if (rc != 0)
        fail_msg("diagnose bode: %s", err);
    free(err);
    char sum[4200];
    snprintf(sum, sizeof sum, "%s/summary.json", dir);
    json_t *sdoc = load_json(sum);
    const json_t *ramp = json_object_get(json_object_get(sdoc, "parameters"), "ramp");
    assert_non_null(ramp);
    td_assert_rel(jnum(ramp, "speed_start_rpm"), 1100.0, 1e-12);
    td_assert_rel(jnum(ramp, "speed_end_rpm"), 500.0, 1e-12);
    td_assert_rel(jnum(ramp, "ramp_rpm_per_s"), 200.0, 1e-12);
    td_assert_rel(jnum(ramp, "ramp_start_s"), 0.5, 1e-12);
    json_decref(sdoc);
    json_t *doc = load_json(json);
    const json_t *pts =
        json_object_get(json_array_get(json_object_get(doc, "probes"), 0), "points");
    size_t n = json_array_size(pts);
    /* Revolutions in the record: 3 s ramp (mean 800 rpm) + 1 s at 500. */
    double revs = (800.0 * 3.0 + 500.0 * 1.0) / 60.0;
    assert_true(fabs((double)n - revs) < 2.0);
    for (size_t k = 0; k < n; k++) {
        const json_t *p = json_array_get(pts, k);
        double t = jnum(p, "t_s"), rpm = jnum(p, "speed_rpm");
        double want = t < 3.0 ? 1100.0 - 200.0 * t : 500.0;
        /* One revolution straddling the ramp's end is a mix of both. */
        if (fabs(t - 3.0) > 0.15)
            td_assert_rel(rpm, want, 1e-3);
    }
    json_decref(doc);
}

/* The Bode report renders in headless Chromium (tests/browser/render.sh):
 * both plots drawn, no script error.  Skipped with TD_SKIP_BROWSER=1 when
 * there is no browser, as tests/test_report_browser.c does. */
static void test_runup_report_renders(void **state)
{
    (void)state;
    char cmd[4200];
    const char *b = getenv("TD_CHROMIUM");
    snprintf(cmd, sizeof cmd, "command -v '%s'", b != NULL ? b : "chromium");
    if (td_test_run(cmd, NULL, NULL) != 0) {
        const char *skip = getenv("TD_SKIP_BROWSER");
        if (skip != NULL && strcmp(skip, "1") == 0)
            skip();
        fail_msg("no chromium (set TD_SKIP_BROWSER=1 to skip)");
    }
    char dir[4096], args[8192], html[4200];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    snprintf(html, sizeof html, "%s/bode.html", td_test_scratch_dir());
    char *err = NULL;
    assert_int_equal(simulate("--set simulation.ramp_rpm_per_s=200 --duration-s 4 --warmup-s 0.5",
                              dir, RUNUP_INI, &err),
                     0);
    free(err);
    snprintf(args, sizeof args, "--keyphasor %s/kp.wav --report %s %s/disk-y.wav", dir, html, dir);
    assert_int_equal(bode(args, &err), 0);
    free(err);
    char *dom = NULL;
    snprintf(cmd, sizeof cmd, "sh tests/browser/render.sh '%s'", html);
    assert_int_equal(td_test_run(cmd, &dom, NULL), 0);
    assert_non_null(dom);
    if (strstr(dom, "data-td-plots=\"2\" data-td-painted=\"2\" data-td-errors=\"0\"") == NULL)
        fail_msg("the Bode page did not draw its two plots cleanly");
    free(dom);
}

/* ---- error paths ---------------------------------------------------------- */

static void expect_simulate_error(const char *opts, const char *ini, int status,
                                  const char *needle)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    char *err = NULL;
    int rc = simulate(opts, dir, ini, &err);
    if (rc != status || err == NULL || strstr(err, needle) == NULL)
        fail_msg("simulate %s: status %d (want %d), message: %s (want \"%s\")", opts, rc, status,
                 err ? err : "(none)", needle);
    free(err);
    /* Nothing written. */
    assert_true(td_test_count_files(dir) <= 0);
}

/* The run-up fixture without its lines starting with `drop`, in the
 * test's folder; returns the path (static). */
static const char *ini_without(const char *drop)
{
    static char path[4200];
    snprintf(path, sizeof path, "%s/m.ini", td_test_scratch_dir());
    char *text = td_test_slurp(RUNUP_INI, NULL);
    assert_non_null(text);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    for (char *line = strtok(text, "\n"); line != NULL; line = strtok(NULL, "\n"))
        if (strncmp(line, drop, strlen(drop)) != 0)
            fprintf(f, "%s\n", line);
    fclose(f);
    free(text);
    return path;
}

static void test_err_ramp_without_rate(void **state)
{
    (void)state;
    expect_simulate_error("", ini_without("ramp_rpm_per_s"), 4,
                          "speed_end_rpm needs ramp_rpm_per_s too");
}

static void test_err_rate_without_end(void **state)
{
    (void)state;
    expect_simulate_error("", ini_without("speed_end_rpm"), 4,
                          "ramp_rpm_per_s needs speed_end_rpm too");
}

static void test_err_start_without_ramp(void **state)
{
    (void)state;
    char path[4200];
    snprintf(path, sizeof path, "%s", ini_without("speed_end_rpm"));
    char *text = td_test_slurp(path, NULL);
    FILE *f = fopen(path, "w");
    for (char *line = strtok(text, "\n"); line != NULL; line = strtok(NULL, "\n"))
        if (strncmp(line, "ramp_rpm_per_s", 14) != 0)
            fprintf(f, "%s\n", line);
    fclose(f);
    free(text);
    expect_simulate_error("", path, 4, "speed_start_rpm needs speed_end_rpm");
}

static void test_err_ramp_rate_not_positive(void **state)
{
    (void)state;
    expect_simulate_error("--set simulation.ramp_rpm_per_s=0", RUNUP_INI, 4, "ramp_rpm_per_s");
}

static void test_err_keyphasor_key_on_probe(void **state)
{
    (void)state;
    expect_simulate_error("--set 'sensor disk-y.angle_deg=30'", RUNUP_INI, 4,
                          "belongs to kind = keyphasor");
}

static void test_err_keyphasor_width(void **state)
{
    (void)state;
    expect_simulate_error("--set 'sensor kp.pulse_width_deg=360'", RUNUP_INI, 4,
                          "pulse_width_deg must be below 360");
}

static void test_err_keyphasor_noise(void **state)
{
    (void)state;
    expect_simulate_error("--set 'sensor kp.noise_rms_m=1e-6'", RUNUP_INI, 4,
                          "takes no noise key");
}

static void test_err_ramp_toothed_train(void **state)
{
    (void)state;
    expect_simulate_error("--set simulation.speed_end_rpm=2000 --set simulation.ramp_rpm_per_s=100",
                          "fixtures/k60-twc-healthy-40mw.ini", 2, "toothed coupling");
}

static void test_err_bode_usage(void **state)
{
    (void)state;
    char *err = NULL;
    assert_int_equal(bode("probe.wav", &err), 1);
    assert_non_null(strstr(err, "--keyphasor"));
    free(err);
    assert_int_equal(bode("--keyphasor kp.wav", &err), 1);
    assert_non_null(strstr(err, "PROBE"));
    free(err);
    assert_int_equal(bode("--keyphasor kp.wav --pulses-per-rev 0 p.wav", &err), 1);
    free(err);
    assert_int_equal(bode("--keyphasor kp.wav:0 p.wav", &err), 1);
    free(err);
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    assert_int_equal(simulate("--ramp 500:1100", dir, RUNUP_INI, &err), 1);
    assert_non_null(strstr(err, "--ramp takes"));
    free(err);
    assert_int_equal(simulate("--ramp 500:1100:0", dir, RUNUP_INI, &err), 1);
    free(err);
}

/* A shaft at rest: the keyphasor gives no train of pulses, exit 4 naming
 * the keyphasor's file. */
static void test_err_bode_flat_keyphasor(void **state)
{
    (void)state;
    char dir[4096], args[8192];
    snprintf(dir, sizeof dir, "%s/out", td_test_scratch_dir());
    char *err = NULL;
    int rc = simulate("--set simulation.speed_start_rpm=0 --set simulation.speed_end_rpm=0 "
                      "--duration-s 0.2 --warmup-s 0",
                      dir, RUNUP_INI, &err);
    if (rc != 0)
        fail_msg("simulate: %s", err);
    free(err);
    snprintf(args, sizeof args, "--keyphasor %s/kp.wav %s/disk-y.wav --json -", dir, dir);
    assert_int_equal(bode(args, &err), 4);
    assert_non_null(strstr(err, "kp.wav: keyphasor"));
    assert_non_null(strstr(err, "needs at least 4"));
    free(err);
}

/* A probe from another recording (another rate) is refused by name. */
static void test_err_bode_other_clock(void **state)
{
    (void)state;
    char d1[4096], d2[4096], args[12000];
    snprintf(d1, sizeof d1, "%s/a", td_test_scratch_dir());
    snprintf(d2, sizeof d2, "%s/b", td_test_scratch_dir());
    char *err = NULL;
    const char *o = "--set simulation.ramp_rpm_per_s=300 --duration-s 2 --warmup-s 0.1";
    assert_int_equal(simulate(o, d1, RUNUP_INI, &err), 0);
    free(err);
    char o2[512];
    snprintf(o2, sizeof o2, "%s --set simulation.output_rate_hz=500", o);
    assert_int_equal(simulate(o2, d2, RUNUP_INI, &err), 0);
    free(err);
    snprintf(args, sizeof args, "--keyphasor %s/kp.wav %s/disk-y.wav --json -", d1, d2);
    assert_int_equal(bode(args, &err), 2);
    assert_non_null(strstr(err, "recorded together"));
    free(err);
    /* --machine that does not exist: exit 3 naming it, nothing written. */
    char out[4200];
    snprintf(out, sizeof out, "%s/b.json", td_test_scratch_dir());
    snprintf(args, sizeof args, "--keyphasor %s/kp.wav %s/disk-y.wav --machine %s/none.ini --json %s",
             d1, d1, td_test_scratch_dir(), out);
    assert_int_equal(bode(args, &err), 3);
    assert_non_null(strstr(err, "none.ini"));
    free(err);
    assert_null(td_test_slurp(out, NULL));
}

#define SCRATCH(t) cmocka_unit_test_setup_teardown(t, td_test_scratch_setup, td_test_scratch_teardown)

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_speed_profile),
        cmocka_unit_test(test_ramp_load_is_unbalance_inertia),
        SCRATCH(test_runup_ross_bode),
        SCRATCH(test_runup_noisy_probe),
        SCRATCH(test_coastdown_keyphasor_speed),
        SCRATCH(test_runup_report_renders),
        SCRATCH(test_err_ramp_without_rate),
        SCRATCH(test_err_rate_without_end),
        SCRATCH(test_err_start_without_ramp),
        SCRATCH(test_err_ramp_rate_not_positive),
        SCRATCH(test_err_keyphasor_key_on_probe),
        SCRATCH(test_err_keyphasor_width),
        SCRATCH(test_err_keyphasor_noise),
        SCRATCH(test_err_ramp_toothed_train),
        SCRATCH(test_err_bode_usage),
        SCRATCH(test_err_bode_flat_keyphasor),
        SCRATCH(test_err_bode_other_clock),
    };
    return td_test_main("runup", tests, sizeof tests / sizeof tests[0]);
}
