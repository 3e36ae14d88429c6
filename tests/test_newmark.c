/* Newmark-beta with Newton-Raphson and the static solve: conservation laws,
 * convergence order, analytic steady states, and every error path. */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/newmark.h"

static const double PI = 3.14159265358979323846;

static uint64_t rng_state;
static uint64_t rng_next(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double rng_unit(void) { return (double)(rng_next() >> 11) * 0x1.0p-52 - 1.0; }

/* CSC from a dense column-major n x n array, storing only nonzeros. */
static td_sparse_csc *from_dense(int32_t n, const double *d)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(n, n, 0, NULL);
    for (int32_t c = 0; c < n; c++)
        for (int32_t r = 0; r < n; r++)
            if (d[c * n + r] != 0.0)
                assert_int_equal(td_sparse_triplet_add(t, r, c, d[c * n + r], NULL), TD_OK);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    assert_non_null(a);
    return a;
}

static td_sparse_csc *diag1(double v) { return from_dense(1, &v); }

static double quad(const td_sparse_csc *a, const double *x, double *w)
{
    td_sparse_csc_matvec(a, x, w);
    double s = 0;
    for (int32_t i = 0; i < a->n_rows; i++)
        s += x[i] * w[i];
    return s;
}

/* Spring-mass chain, fixed at one end: masses m_i, springs k_i, tridiagonal K. */
static void chain(int32_t n, td_sparse_csc **M, td_sparse_csc **K)
{
    double *m = calloc((size_t)n * n, sizeof *m), *k = calloc((size_t)n * n, sizeof *k);
    for (int32_t i = 0; i < n; i++) {
        m[i * n + i] = 1.0 + 0.5 * i;
        double ki = 100.0 * (1.0 + 0.3 * i), knext = i + 1 < n ? 100.0 * (1.0 + 0.3 * (i + 1)) : 0;
        k[i * n + i] = ki + knext;
        if (i + 1 < n) {
            k[i * n + i + 1] = -knext;
            k[(i + 1) * n + i] = -knext;
        }
    }
    *M = from_dense(n, m);
    *K = from_dense(n, k);
    free(m);
    free(k);
}

/* Average acceleration is energy conserving for linear undamped systems:
 * over 1e5 steps E = 1/2 v'Mv + 1/2 q'Kq must stay within 1e-8 relative. */
static void linear_undamped_conserves_energy(void **state)
{
    (void)state;
    enum { N = 5 };
    td_sparse_csc *M, *K;
    chain(N, &M, &K);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 2e-3);
    td_error err;
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, K, &err);
    assert_non_null(nm);
    double q0[N] = {0.01, -0.02, 0.005, 0.0, 0.015}, v0[N] = {0, 0.1, 0, -0.2, 0}, w[N];
    assert_int_equal(td_newmark_set_state(nm, 0.0, q0, v0, &err), TD_OK);
    double e0 = 0.5 * quad(M, v0, w) + 0.5 * quad(K, q0, w), maxdev = 0;
    for (int s = 0; s < 100000; s++) {
        assert_int_equal(td_newmark_step(nm, &err), TD_OK);
        if (s % 97 == 0 || s == 99999) {
            double e = 0.5 * quad(M, td_newmark_qd(nm), w) + 0.5 * quad(K, td_newmark_q(nm), w);
            maxdev = fmax(maxdev, fabs(e - e0) / e0);
        }
    }
    print_message("energy drift over 1e5 steps: %.3g relative\n", maxdev);
    assert_true(maxdev < 1e-8);
    td_assert_near(td_newmark_t(nm), 200.0, 1e-9);
    assert_int_equal(td_newmark_total_steps(nm), 100000);
    assert_int_equal(td_newmark_total_factorizations(nm), 1); /* linear: once */
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
}

/* Damped SDOF free vibration m q'' + c q' + k q = 0, exact solution. */
static double sdof_exact(double t, double wn, double zeta, double q0)
{
    double wd = wn * sqrt(1 - zeta * zeta);
    return q0 * exp(-zeta * wn * t) * (cos(wd * t) + zeta * wn / wd * sin(wd * t));
}

static double sdof_error(double dt, double wn, double zeta)
{
    td_sparse_csc *M = diag1(1.0), *D = diag1(2 * zeta * wn), *K = diag1(wn * wn);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, dt);
    td_newmark *nm = td_newmark_alloc(&cfg, M, D, K, NULL);
    assert_non_null(nm);
    double q0 = 1.0, v0 = 0.0;
    assert_int_equal(td_newmark_set_state(nm, 0.0, &q0, &v0, NULL), TD_OK);
    double maxe = 0;
    long nsteps = lround(1.0 / dt);
    for (long s = 1; s <= nsteps; s++) {
        assert_int_equal(td_newmark_step(nm, NULL), TD_OK);
        maxe = fmax(maxe, fabs(td_newmark_q(nm)[0] - sdof_exact(td_newmark_t(nm), wn, zeta, q0)));
    }
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(D);
    td_sparse_csc_free(K);
    return maxe;
}

static void error_falls_as_dt_squared(void **state)
{
    (void)state;
    const double wn = 2 * PI * 3.0, zeta = 0.05;
    double e1 = sdof_error(2e-3, wn, zeta), e2 = sdof_error(1e-3, wn, zeta),
           e3 = sdof_error(5e-4, wn, zeta);
    print_message("max error over 1 s: %.4g %.4g %.4g, ratios %.4f %.4f\n", e1, e2, e3, e1 / e2,
                  e2 / e3);
    td_assert_near(e1 / e2, 4.0, 0.4);
    td_assert_near(e2 / e3, 4.0, 0.4);
}

struct harmonic {
    double f0, w;
};
static int harmonic_load(void *user, double t, double *P)
{
    const struct harmonic *h = user;
    P[0] = h->f0 * cos(h->w * t);
    return 0;
}

/* m q'' + c q' + k q = F0 cos(W t): steady state X cos(W t - phi) with
 * X = F0 / sqrt((k - m W^2)^2 + (c W)^2), phi = atan2(c W, k - m W^2). */
static void damped_forced_sdof_steady_state(void **state)
{
    (void)state;
    const double m = 2.0, k = 2.0 * pow(2 * PI * 5.0, 2), zeta = 0.1;
    const double c = 2 * zeta * sqrt(k * m), W = 2 * PI * 4.0;
    struct harmonic h = {10.0, W};
    td_sparse_csc *M = diag1(m), *D = diag1(c), *K = diag1(k);
    const int per_period = 400;
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 2 * PI / W / per_period);
    cfg.load = harmonic_load;
    cfg.load_user = &h;
    td_newmark *nm = td_newmark_alloc(&cfg, M, D, K, NULL);
    double q0 = 0, v0 = 0;
    assert_int_equal(td_newmark_set_state(nm, 0.0, &q0, &v0, NULL), TD_OK);
    /* zeta wn = 3.1 /s: after 40 periods (10 s) the transient is e^-31. */
    for (int s = 0; s < 40 * per_period; s++)
        assert_int_equal(td_newmark_step(nm, NULL), TD_OK);
    /* Fourier coefficients over 5 whole periods (trapezoid = exact for
     * periodic samples). */
    double a = 0, b = 0;
    int ns = 5 * per_period;
    for (int s = 0; s < ns; s++) {
        assert_int_equal(td_newmark_step(nm, NULL), TD_OK);
        double t = td_newmark_t(nm), qv = td_newmark_q(nm)[0];
        a += qv * cos(W * t);
        b += qv * sin(W * t);
    }
    a *= 2.0 / ns;
    b *= 2.0 / ns;
    double X = h.f0 / sqrt(pow(k - m * W * W, 2) + pow(c * W, 2));
    double phi = atan2(c * W, k - m * W * W);
    print_message("amplitude %.6g (exact %.6g), phase %.6f rad (exact %.6f)\n", hypot(a, b), X,
                  atan2(b, a), phi);
    td_assert_rel(hypot(a, b), X, 0.005);
    td_assert_rel(atan2(b, a), phi, 0.005);
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(D);
    td_sparse_csc_free(K);
}

/* Duffing spring: F = -k3 q^3 (plus, for the 2-DOF check, a cubic damper
 * and a coupling), with analytic Jacobians on the declared pattern. */
struct duffing {
    double k3;
    double c3; /* cubic damper -c3 q'^3 on DOF 0 (0 for the conservative case) */
    int n;     /* 1, or 2 with a cubic coupling spring between the DOFs */
    int wrong; /* deliberately wrong Jacobian, to see the check fail */
    int calls;
};

static int duffing_force(void *user, double t, const double *q, const double *qd, double *F,
                         double *jq, double *jqd)
{
    (void)t;
    struct duffing *d = user;
    d->calls++;
    if (d->n == 1) {
        F[0] = -d->k3 * q[0] * q[0] * q[0];
        if (jq != NULL)
            jq[0] = -3 * d->k3 * q[0] * q[0] * (d->wrong ? 0.9 : 1.0);
        return 0;
    }
    /* Two DOFs, pattern full 2x2 (CSC order (0,0) (1,0) (0,1) (1,1)). */
    double u = q[0] - q[1];
    F[0] = -d->k3 * u * u * u - d->c3 * qd[0] * qd[0] * qd[0];
    F[1] = d->k3 * u * u * u;
    if (jq != NULL) {
        double g = 3 * d->k3 * u * u;
        jq[0] = -g;
        jq[1] = g;
        jq[2] = g;
        jq[3] = d->wrong ? 0.0 : -g;
        jqd[0] = -3 * d->c3 * qd[0] * qd[0];
    }
    return 0;
}

/* Linear coupling spring k (q0 - q1) whose Jacobian is declared on the
 * diagonal only (an incomplete pattern). */
static int coupling_diag_only(void *user, double t, const double *q, const double *qd, double *F,
                              double *jq, double *jqd)
{
    (void)user, (void)t, (void)qd, (void)jqd;
    F[0] = -5.0 * (q[0] - q[1]);
    F[1] = 5.0 * (q[0] - q[1]);
    if (jq != NULL)
        jq[0] = jq[1] = -5.0;
    return 0;
}

static td_sparse_csc *full_pattern(int32_t n)
{
    double d[4] = {1, 1, 1, 1};
    return from_dense(n, d);
}

static void duffing_converges_and_conserves_energy(void **state)
{
    (void)state;
    const double m = 1.0, k = 1.0;
    /* Hardening spring: at q = 1 the cubic term is 50 times the linear one
     * and the tangent stiffness 151, so omega dt <= sqrt(151) * 0.01 = 0.12. */
    struct duffing d = {.k3 = 50.0, .n = 1};
    td_sparse_csc *M = diag1(m), *K = diag1(k), *J = diag1(1.0);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 1e-2);
    /* The residual's round-off floor is about eps * 4/dt^2 |q| / |K q| ~ 1e-11
     * here (q'' comes from a difference of displacements), so 1e-10 is as
     * tight as is meaningful. */
    cfg.newton_tol = 1e-10;
    cfg.force = duffing_force;
    cfg.force_user = &d;
    cfg.jac_pattern = J;
    td_error err;
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, K, &err);
    assert_non_null(nm);
    double q0 = 1.0, v0 = 0.0;
    assert_int_equal(td_newmark_set_state(nm, 0.0, &q0, &v0, &err), TD_OK);
    td_assert_near(td_newmark_qdd(nm)[0], -(k + d.k3) * q0 / m, 1e-14);
    double e0 = 0.5 * k * q0 * q0 + 0.25 * d.k3 * pow(q0, 4), maxdev = 0;
    double efirst = 0, elast = 0;
    int maxit = 0;
    const int nsteps = 20000; /* 200 s, about 300 periods */
    for (int s = 0; s < nsteps; s++) {
        if (td_newmark_step(nm, &err) != TD_OK)
            fail_msg("%s", err.msg);
        maxit = td_newmark_last_iterations(nm) > maxit ? td_newmark_last_iterations(nm) : maxit;
        double q = td_newmark_q(nm)[0], v = td_newmark_qd(nm)[0];
        double e = 0.5 * m * v * v + 0.5 * k * q * q + 0.25 * d.k3 * pow(q, 4);
        maxdev = fmax(maxdev, fabs(e - e0) / e0);
        if (s < nsteps / 10)
            efirst += e / (nsteps / 10);
        else if (s >= nsteps - nsteps / 10)
            elast += e / (nsteps / 10);
    }
    print_message("Duffing: mean energy first/last tenth differ by %.3g relative\n",
                  fabs(elast - efirst) / e0);
    print_message("Duffing: max Newton iterations %d, mean %.2f, energy deviation %.3g\n", maxit,
                  (double)td_newmark_total_iterations(nm) / nsteps, maxdev);
    assert_true(maxit <= 4);
    assert_true(td_newmark_last_residual(nm) <= 1e-10);
    /* Trapezoidal Newmark is not exactly energy conserving for a nonlinear
     * spring, but keeps the energy bounded: it oscillates by O((omega dt)^2
     * / 8) = 1.8e-3 within each period and does not drift over 300 periods
     * (measured 1.65e-3 and 2e-6). */
    assert_true(maxdev < 3e-3);
    assert_true(fabs(elast - efirst) / e0 < 1e-4);
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
    td_sparse_csc_free(J);
}

static void jacobian_matches_finite_differences(void **state)
{
    (void)state;
    struct duffing d = {.k3 = 3.0, .c3 = 0.7, .n = 2};
    td_sparse_csc *J = full_pattern(2);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 1e-3);
    cfg.force = duffing_force;
    cfg.force_user = &d;
    cfg.jac_pattern = J;
    const double q[2] = {0.4, -0.3}, qd[2] = {1.5, 0.2};
    double e;
    int32_t wi, wj;
    assert_int_equal(td_newmark_check_jacobian(&cfg, 2, 0.0, q, qd, &e, &wi, &wj, NULL), TD_OK);
    print_message("Jacobian vs central differences: %.3g relative\n", e);
    assert_true(e < 1e-8);
    /* A wrong entry is found and located. */
    d.wrong = 1;
    assert_int_equal(td_newmark_check_jacobian(&cfg, 2, 0.0, q, qd, &e, &wi, &wj, NULL), TD_OK);
    assert_true(e > 0.1);
    assert_int_equal(wi, 1);
    assert_int_equal(wj, 1);
    /* A derivative outside the declared pattern counts as a zero analytic
     * entry: a diagonal-only pattern misses the coupling terms. */
    double dg[4] = {1, 0, 0, 1};
    td_sparse_csc *Jd = from_dense(2, dg);
    cfg.force = coupling_diag_only;
    cfg.jac_pattern = Jd;
    assert_int_equal(td_newmark_check_jacobian(&cfg, 2, 0.0, q, qd, &e, &wi, &wj, NULL), TD_OK);
    td_assert_near(e, 1.0, 1e-6);
    assert_true(wi != wj);
    td_sparse_csc_free(Jd);
    td_sparse_csc_free(J);
}

/* A linear spring and damper supplied through the force callback (constant
 * Jacobians in q and q') must reproduce the run with them assembled into K
 * and D, and Keff must be factored only once since the Jacobian never
 * changes. */
static const double XK[4] = {30.0, -10.0, -10.0, 20.0}; /* column-major 2x2 */
static const double XD[4] = {0.4, -0.1, -0.1, 0.3};
static int linear_extra(void *user, double t, const double *q, const double *qd, double *F,
                        double *jq, double *jqd)
{
    (void)user, (void)t;
    for (int i = 0; i < 2; i++)
        F[i] = -(XK[i] * q[0] + XK[2 + i] * q[1]) - (XD[i] * qd[0] + XD[2 + i] * qd[1]);
    if (jq != NULL)
        for (int k = 0; k < 4; k++) {
            jq[k] = -XK[k];
            jqd[k] = -XD[k];
        }
    return 0;
}

static void callback_force_matches_assembled_matrices(void **state)
{
    (void)state;
    const double m[4] = {2.0, 0.0, 0.0, 1.0}, k[4] = {400.0, -150.0, -150.0, 300.0},
                 d[4] = {0.8, 0.0, 0.0, 0.5};
    double ksum[4], dsum[4];
    for (int e = 0; e < 4; e++) {
        ksum[e] = k[e] + XK[e];
        dsum[e] = d[e] + XD[e];
    }
    td_sparse_csc *M = from_dense(2, m), *K = from_dense(2, k), *D = from_dense(2, d);
    td_sparse_csc *K2 = from_dense(2, ksum), *D2 = from_dense(2, dsum), *J = full_pattern(2);
    td_newmark_config cl, cn;
    td_newmark_config_init(&cl, 2e-3);
    cn = cl;
    cn.force = linear_extra;
    cn.jac_pattern = J;
    cn.newton_tol = 1e-12;
    td_error err;
    td_newmark *lin = td_newmark_alloc(&cl, M, D2, K2, &err);
    td_newmark *nl = td_newmark_alloc(&cn, M, D, K, &err);
    assert_non_null(lin);
    assert_non_null(nl);
    const double q0[2] = {0.01, -0.02}, v0[2] = {0.3, 0.1};
    assert_int_equal(td_newmark_set_state(lin, 0.0, q0, v0, &err), TD_OK);
    assert_int_equal(td_newmark_set_state(nl, 0.0, q0, v0, &err), TD_OK);
    for (int i = 0; i < 2; i++)
        td_assert_near(td_newmark_qdd(nl)[i], td_newmark_qdd(lin)[i], 1e-12);
    double maxdiff = 0;
    for (int s = 0; s < 2000; s++) {
        double t = td_newmark_t(lin) + 2e-3;
        /* A caller-set load, the same for both. */
        td_newmark_load(lin)[0] = td_newmark_load(nl)[0] = sin(30.0 * t);
        assert_int_equal(td_newmark_step(lin, &err), TD_OK);
        assert_int_equal(td_newmark_step(nl, &err), TD_OK);
        for (int i = 0; i < 2; i++)
            maxdiff = fmax(maxdiff, fabs(td_newmark_q(nl)[i] - td_newmark_q(lin)[i]));
    }
    print_message("callback vs assembled: max |dq| %.3g, factorizations %ld\n", maxdiff,
                  td_newmark_total_factorizations(nl));
    assert_true(maxdiff < 1e-10);
    assert_int_equal(td_newmark_total_factorizations(nl), 1);
    td_newmark_free(lin);
    td_newmark_free(nl);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
    td_sparse_csc_free(D);
    td_sparse_csc_free(K2);
    td_sparse_csc_free(D2);
    td_sparse_csc_free(J);
}

/* max_iter = 1 with a very stiff cubic and a coarse step cannot converge. */
static void nonconvergence_is_reported(void **state)
{
    (void)state;
    struct duffing d = {.k3 = 1e6, .n = 1};
    td_sparse_csc *M = diag1(1.0), *K = diag1(1.0), *J = diag1(1.0);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 0.1);
    cfg.max_iter = 1;
    cfg.force = duffing_force;
    cfg.force_user = &d;
    cfg.jac_pattern = J;
    td_error err;
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, K, &err);
    double q0 = 1.0, v0 = 0.0;
    assert_int_equal(td_newmark_set_state(nm, 0.0, &q0, &v0, &err), TD_OK);
    assert_int_equal(td_newmark_step(nm, &err), TD_ENOTCONV);
    print_message("%s\n", err.msg);
    assert_non_null(strstr(err.msg, "step 1 (t = 0.1 s): Newton residual"));
    assert_non_null(strstr(err.msg, "after 1 iterations"));
    /* The state stays at the last completed step. */
    td_assert_near(td_newmark_q(nm)[0], 1.0, 0.0);
    td_assert_near(td_newmark_t(nm), 0.0, 0.0);
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
    td_sparse_csc_free(J);
}

/* Negative stiffness: q grows like exp(t sqrt(k/m)) and passes q_limit. */
static void divergence_is_reported(void **state)
{
    (void)state;
    td_sparse_csc *M = diag1(1.0), *K = diag1(-100.0);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 1e-3);
    cfg.q_limit = 1e3;
    td_error err;
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, K, &err);
    double q0 = 1.0, v0 = 0.0;
    assert_int_equal(td_newmark_set_state(nm, 0.0, &q0, &v0, &err), TD_OK);
    td_status s = TD_OK;
    int steps = 0;
    while (s == TD_OK && steps < 10000) {
        s = td_newmark_step(nm, &err);
        steps++;
    }
    print_message("%s\n", err.msg);
    assert_int_equal(s, TD_EDIVERGED);
    /* cosh(10 t) = 1e3 at t = 0.76 s. */
    assert_true(steps > 700 && steps < 800);
    char want[64];
    snprintf(want, sizeof want, "step %d (t = ", steps);
    assert_non_null(strstr(err.msg, want));
    assert_non_null(strstr(err.msg, "diverged at DOF 0: q = "));
    assert_true(fabs(td_newmark_q(nm)[0]) <= 1e3);
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
}

static void bad_configuration_is_rejected(void **state)
{
    (void)state;
    td_sparse_csc *M = diag1(1.0), *K = full_pattern(2);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 0.0);
    td_error err;
    assert_null(td_newmark_alloc(&cfg, M, NULL, M, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "dt_s must be > 0"));
    td_newmark_config_init(&cfg, 1e-3);
    assert_null(td_newmark_alloc(&cfg, M, NULL, K, &err));
    assert_non_null(strstr(err.msg, "K is 2 x 2, expected 1 x 1"));
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, M, &err);
    assert_int_equal(td_newmark_step(nm, &err), TD_EUSAGE);
    td_newmark_free(nm);
    td_newmark_free(NULL);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
}

/* A load set by the caller (no callback) and a linear static solve agree
 * with a direct solve; a constant load then gives no motion at all. */
static void static_linear_equals_direct_solve_and_starts_at_rest(void **state)
{
    (void)state;
    enum { N = 6 };
    rng_state = 7;
    td_sparse_csc *M, *K;
    chain(N, &M, &K);
    double P[N], q[N] = {0}, x[N];
    for (int i = 0; i < N; i++)
        P[i] = -9.81 * (1.0 + 0.5 * i) * (1 + 0.1 * rng_unit()); /* gravity-like */
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    int iters = -1;
    td_error err;
    assert_int_equal(td_newmark_static_solve(&sc, K, P, q, &iters, &err), TD_OK);
    assert_int_equal(iters, 1);
    memcpy(x, P, sizeof x);
    td_sparse_lu *lu = td_sparse_lu_alloc(K, NULL);
    assert_int_equal(td_sparse_lu_factor(lu, K, NULL), TD_OK);
    assert_int_equal(td_sparse_lu_solve(lu, x, NULL), TD_OK);
    for (int i = 0; i < N; i++)
        td_assert_near(q[i], x[i], 1e-12 * fabs(x[i]));
    td_sparse_lu_free(lu);

    /* From static equilibrium under the same constant load nothing moves. */
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, 1e-3);
    td_newmark *nm = td_newmark_alloc(&cfg, M, NULL, K, &err);
    memcpy(td_newmark_load(nm), P, sizeof P);
    double v0[N] = {0};
    assert_int_equal(td_newmark_set_state(nm, 0.0, q, v0, &err), TD_OK);
    for (int s = 0; s < 1000; s++)
        assert_int_equal(td_newmark_step(nm, &err), TD_OK);
    /* Round-off of each solve (relative eps * cond) excites the undamped
     * modes a little and is never damped out: 1e-9 leaves room for 1000
     * steps of it, while a start off equilibrium would move O(1). */
    for (int i = 0; i < N; i++)
        td_assert_near(td_newmark_q(nm)[i], q[i], 1e-9 * fabs(q[i]));
    td_newmark_free(nm);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
}

/* k q + k3 q^3 = P with k = 1, k3 = 2, P = 3 has the root q = 1. */
static void static_duffing_finds_known_root(void **state)
{
    (void)state;
    struct duffing d = {.k3 = 2.0, .n = 1};
    td_sparse_csc *K = diag1(1.0), *J = diag1(1.0);
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    sc.force = duffing_force;
    sc.force_user = &d;
    sc.jac_pattern = J;
    double P = 3.0, q = 0.0;
    int iters = 0;
    td_error err;
    assert_int_equal(td_newmark_static_solve(&sc, K, &P, &q, &iters, &err), TD_OK);
    print_message("static Duffing: q = %.15g after %d iterations\n", q, iters);
    td_assert_near(q, 1.0, 1e-10);
    assert_true(iters >= 3 && iters <= 12);
    /* Too few iterations are reported. */
    sc.max_iter = 2;
    q = 0.0;
    assert_int_equal(td_newmark_static_solve(&sc, K, &P, &q, &iters, &err), TD_ENOTCONV);
    assert_non_null(strstr(err.msg, "after 2 iterations"));
    td_sparse_csc_free(K);
    td_sparse_csc_free(J);
}

/* A saturating restoring force F = -atan(q / w) (a regularised friction
 * or stop, w = 1e-3) on a weak spring k = 1e-3 under P = 0.5: from
 * q0 = 0.01, where the force is nearly flat, a full Newton step jumps to
 * q = -0.088 and the next to q = +16 (the iteration runs away); the
 * backtracking of td_newmark_static_solve halves the steps that do not lower the
 * residual and reaches the root w tan(P - k q). */
static int saturating_force(void *user, double t, const double *q, const double *qd, double *F,
                            double *dFdq, double *dFdqd)
{
    (void)user, (void)t, (void)qd, (void)dFdqd;
    const double w = 1e-3;
    F[0] = -atan(q[0] / w);
    if (dFdq != NULL)
        dFdq[0] = -w / (w * w + q[0] * q[0]);
    return 0;
}

static void static_backtracking_tames_a_saturating_force(void **state)
{
    (void)state;
    td_sparse_csc *K = diag1(1e-3), *J = diag1(1.0);
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    sc.force = saturating_force;
    sc.jac_pattern = J;
    double P = 0.5, q = 0.01;
    int iters = 0;
    td_error err;
    assert_int_equal(td_newmark_static_solve(&sc, K, &P, &q, &iters, &err), TD_OK);
    print_message("static saturating force: q = %.12g after %d iterations\n", q, iters);
    td_assert_near(q, 1e-3 * tan(P - 1e-3 * q), 1e-12);
    td_sparse_csc_free(K);
    td_sparse_csc_free(J);
}

static void static_singular_stiffness_is_reported(void **state)
{
    (void)state;
    /* A free-free two-mass system (rigid-body mode) has a singular K. */
    double k[4] = {1, -1, -1, 1};
    td_sparse_csc *K = from_dense(2, k);
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    double P[2] = {1, -1}, q[2] = {0, 0};
    td_error err;
    assert_int_equal(td_newmark_static_solve(&sc, K, P, q, NULL, &err), TD_ESINGULAR);
    assert_non_null(strstr(err.msg, "tangent stiffness"));
    td_sparse_csc_free(K);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(linear_undamped_conserves_energy),
    cmocka_unit_test(error_falls_as_dt_squared),
    cmocka_unit_test(damped_forced_sdof_steady_state),
    cmocka_unit_test(duffing_converges_and_conserves_energy),
    cmocka_unit_test(jacobian_matches_finite_differences),
    cmocka_unit_test(callback_force_matches_assembled_matrices),
    cmocka_unit_test(nonconvergence_is_reported),
    cmocka_unit_test(divergence_is_reported),
    cmocka_unit_test(bad_configuration_is_rejected),
    cmocka_unit_test(static_linear_equals_direct_solve_and_starts_at_rest),
    cmocka_unit_test(static_duffing_finds_known_root),
    cmocka_unit_test(static_backtracking_tames_a_saturating_force),
    cmocka_unit_test(static_singular_stiffness_is_reported),
};
TD_TEST_MAIN("newmark", tests)
