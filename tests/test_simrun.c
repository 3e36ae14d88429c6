/* Constant-speed time response: a Jeffcott rotor against its analytic
 * static sag and unbalance response, sampling between steps, and a smoke
 * run of the K-60 fixture model. */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/simrun.h"

static td_sparse_csc *diag2(double a, double b)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(2, 2, 0, NULL);
    td_sparse_triplet_add(t, 0, 0, a, NULL);
    td_sparse_triplet_add(t, 1, 1, b, NULL);
    td_sparse_csc *m = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    return m;
}

/* Jeffcott rotor: point mass m on an isotropic shaft k, damping c, DOF
 * (y, z), gravity along -z, unbalance me rotating forward:
 *   F_y = me W^2 cos(W t),  F_z = me W^2 sin(W t). */
static const double JEF_M = 10.0, JEF_K = 1e6, JEF_ZETA = 0.05, JEF_ME = 1e-4, JEF_G = 9.81;

struct jeffcott {
    td_fe_model md;
    double fg[2], fc[2], fs[2];
};

static void jeffcott_init(struct jeffcott *j)
{
    memset(j, 0, sizeof *j);
    double c = 2 * JEF_ZETA * sqrt(JEF_K * JEF_M);
    j->md.n_dof = 2;
    j->md.M = diag2(JEF_M, JEF_M);
    j->md.K = diag2(JEF_K, JEF_K);
    j->md.C = diag2(c, c);
    j->fg[1] = -JEF_M * JEF_G;
    j->fc[0] = JEF_ME;
    j->fs[1] = JEF_ME;
    j->md.f_gravity_n = j->fg;
    j->md.f_unbalance_cos = j->fc;
    j->md.f_unbalance_sin = j->fs;
}

static void jeffcott_free(struct jeffcott *j)
{
    td_sparse_csc_free(j->md.M);
    td_sparse_csc_free(j->md.K);
    td_sparse_csc_free(j->md.C);
}

/* Samples at 5 kHz with dt = 1e-5 s (20 steps per sample) and at 51.2 kHz
 * (1.953 steps per sample, interpolated) must both follow
 *   y = X cos(W t - phi),  z = -m g / k + X sin(W t - phi). */
static void check_jeffcott(double rate_hz, double tol_rel)
{
    struct jeffcott j;
    jeffcott_init(&j);
    const double W = 200.0;
    const double c = 2 * JEF_ZETA * sqrt(JEF_K * JEF_M);
    const double X = JEF_ME * W * W / hypot(JEF_K - JEF_M * W * W, c * W);
    const double phi = atan2(c * W, JEF_K - JEF_M * W * W);
    const double sag = -JEF_M * JEF_G / JEF_K;
    td_simrun_config cfg;
    td_simrun_config_init(&cfg, W, 1e-5, rate_hz);
    /* zeta wn = 15.8 /s: after 1 s the start-up transient is e^-15.8. */
    cfg.settle_s = 1.0;
    const td_simrun_probe pr[3] = {{0, -1, TD_SENSOR_DISPLACEMENT},
                                   {1, -1, TD_SENSOR_DISPLACEMENT},
                                   {0, -1, TD_SENSOR_VELOCITY}};
    td_error err;
    td_simrun *sr = td_simrun_alloc(&cfg, &j.md, pr, 3, &err);
    assert_non_null(sr);
    td_assert_near(td_simrun_static_q(sr)[1], sag, 1e-12 * fabs(sag));
    td_assert_near(td_simrun_static_q(sr)[0], 0.0, 1e-18);
    enum { NS = 600 };
    double *out = malloc(NS * 3 * sizeof *out);
    /* Two chunks continue each other. */
    assert_int_equal(td_simrun_run(sr, out, NS / 2, &err), TD_OK);
    assert_int_equal(td_simrun_run(sr, out + NS / 2 * 3, NS - NS / 2, &err), TD_OK);
    assert_int_equal((int)td_simrun_samples_done(sr), NS);
    double maxe = 0;
    for (int k = 0; k < NS; k++) {
        double t = td_simrun_sample_time(sr, (size_t)k);
        double y = X * cos(W * t - phi), z = sag + X * sin(W * t - phi);
        double vy = -W * X * sin(W * t - phi);
        maxe = fmax(maxe, fabs(out[3 * k] - y) / X);
        maxe = fmax(maxe, fabs(out[3 * k + 1] - z) / X);
        maxe = fmax(maxe, fabs(out[3 * k + 2] - vy) / (W * X));
    }
    print_message("Jeffcott at %g Hz sampling: max error %.3g of the amplitude %.3g m\n",
                  rate_hz, maxe, X);
    assert_true(maxe < tol_rel);
    free(out);
    td_simrun_free(sr);
    jeffcott_free(&j);
}

static void jeffcott_matches_static_sag_and_unbalance_response(void **state)
{
    (void)state;
    /* Newmark's error at W dt = 2e-3 is O((W dt)^2) ~ 1e-6 (measured 9.5e-7
     * of X), plus the e^-15.8 = 1.4e-7 remnant of the start-up transient. */
    check_jeffcott(5000.0, 1e-5);
}

static void samples_between_steps_are_interpolated(void **state)
{
    (void)state;
    /* Hermite interpolation over a step of W dt = 2e-3 rad errs by
     * O((W dt)^4) in q: no visible loss against the on-step case, while a
     * sample placed at the wrong fraction of a step would err by up to
     * W dt = 2e-3 of X. */
    check_jeffcott(51200.0, 1e-5);
}

static void bad_configuration_is_rejected(void **state)
{
    (void)state;
    struct jeffcott j;
    jeffcott_init(&j);
    const td_simrun_probe pr[1] = {{5, -1, TD_SENSOR_DISPLACEMENT}};
    td_simrun_config cfg;
    td_simrun_config_init(&cfg, 100.0, 1e-5, 0.0);
    td_error err;
    assert_null(td_simrun_alloc(&cfg, &j.md, pr, 1, &err));
    assert_non_null(strstr(err.msg, "sample_rate_hz must be > 0"));
    td_simrun_config_init(&cfg, 100.0, 1e-5, 1000.0);
    assert_null(td_simrun_alloc(&cfg, &j.md, pr, 1, &err));
    assert_non_null(strstr(err.msg, "probe 0 reads DOF 5"));
    jeffcott_free(&j);
}

/* The K-60 fixture: every sensor maps onto the model, the static sag of
 * the journals is downward, and a short run stays finite. */
static void k60_fixture_runs(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    td_fe_model *md = td_fe_model_build(m, &err);
    if (md == NULL)
        fail_msg("%s", err.msg);
    td_simrun_probe *pr = calloc(m->nsensors, sizeof *pr);
    for (size_t s = 0; s < m->nsensors; s++)
        assert_int_equal(td_simrun_probe_from_sensor(md, &m->sensors[s], &pr[s], &err), TD_OK);
    td_simrun_config cfg;
    td_simrun_config_init(&cfg, m->speed_rad_s, m->sim.dt_s, m->sim.output_rate_hz);
    cfg.settle_s = 0.0;
    td_simrun *sr = td_simrun_alloc(&cfg, md, pr, m->nsensors, &err);
    if (sr == NULL)
        fail_msg("%s", err.msg);
    for (size_t b = 0; b < md->nbearings; b++) {
        int32_t dz = td_fe_model_journal_dof(md, b, 1);
        assert_true(td_simrun_static_q(sr)[dz] < 0);
    }
    enum { NS = 512 }; /* 10 ms at 51.2 kHz */
    double *out = malloc(NS * m->nsensors * sizeof *out);
    assert_int_equal(td_simrun_run(sr, out, NS, &err), TD_OK);
    for (size_t k = 0; k < NS * m->nsensors; k++)
        assert_true(isfinite(out[k]));
    print_message("K-60: %ld DOF, %ld steps, static journal sag B1 %.3g m\n", (long)md->n_dof,
                  td_newmark_total_steps(td_simrun_integrator(sr)),
                  td_simrun_static_q(sr)[td_fe_model_journal_dof(md, 0, 1)]);
    free(out);
    free(pr);
    td_simrun_free(sr);
    td_fe_model_free(md);
    td_machine_free(m);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(jeffcott_matches_static_sag_and_unbalance_response),
    cmocka_unit_test(samples_between_steps_are_interpolated),
    cmocka_unit_test(bad_configuration_is_rejected),
    cmocka_unit_test(k60_fixture_runs),
};
TD_TEST_MAIN("simrun", tests)
