/* The low-rank nonlinear block path of the Newmark integrator
 * (td_newmark_config.block_dofs, block_partner): the same trajectory as
 * the full refactoring Newton path, on absolute and on relative block
 * coordinates, and its error paths. */
#include "tdtest.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/newmark.h"

#define N 9
/* The nonlinear element joins two non-adjacent, non-contiguous DOFs, so
 * that the block-to-global mapping is exercised. */
static const int32_t BLOCK[2] = {6, 2};

static td_sparse_csc *from_dense(int32_t n, const double *d)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(n, n, 16, NULL);
    for (int32_t i = 0; i < n; i++)
        for (int32_t j = 0; j < n; j++)
            if (d[i * n + j] != 0)
                td_sparse_triplet_add(t, i, j, d[i * n + j], NULL);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    return a;
}

/* Grounded spring-mass chain with unequal masses and light damping. */
static void chain(td_sparse_csc **M, td_sparse_csc **D, td_sparse_csc **K)
{
    double m[N * N] = {0}, d[N * N] = {0}, k[N * N] = {0};
    for (int i = 0; i < N; i++) {
        m[i * N + i] = 1.0 + 0.3 * i;
        double kk = 1e4 * (1.0 + 0.1 * i);
        k[i * N + i] += kk;
        if (i + 1 < N) {
            k[i * N + i] += kk;
            k[(i + 1) * N + i + 1] += kk;
            k[i * N + i + 1] -= kk;
            k[(i + 1) * N + i] -= kk;
        }
        d[i * N + i] = 0.5;
    }
    *M = from_dense(N, m);
    *D = from_dense(N, d);
    *K = from_dense(N, k);
}

/* A cubic spring with a quadratic damper between BLOCK[0] and BLOCK[1]. */
typedef struct nl {
    double k3, cq;
    int leak;   /* 1: put a force on a DOF outside the block; 2: make the
                 * force on DOF 2 not the opposite of DOF 6's (error tests) */
} nl;

static int nl_force(void *user, double t, const double *q, const double *qd, double *F,
                    double *jq, double *jqd)
{
    (void)t;
    const nl *p = user;
    memset(F, 0, N * sizeof *F);
    int a = BLOCK[0], b = BLOCK[1];
    double x = q[a] - q[b], v = qd[a] - qd[b];
    double f = -p->k3 * x * x * x - p->cq * v * fabs(v);
    double dfx = -3.0 * p->k3 * x * x, dfv = -2.0 * p->cq * fabs(v);
    F[a] = f;
    F[b] = -f;
    if (p->leak == 1)
        F[0] = 1e-3;
    if (p->leak == 2)
        F[b] += 1e-3 * (1.0 + fabs(f));
    /* x = q6 - q2, F6 = f(x), F2 = -f(x).  Pattern entries in CSC order:
     * (2,2) (6,2) (2,6) (6,6). */
    const double sign[4] = {1.0, -1.0, -1.0, 1.0};
    for (int k = 0; k < 4; k++) {
        if (jq != NULL)
            jq[k] = sign[k] * dfx;
        if (jqd != NULL)
            jqd[k] = sign[k] * dfv;
    }
    return 0;
}

static td_sparse_csc *block_pattern(void)
{
    double d[N * N] = {0};
    d[2 * N + 2] = d[2 * N + 6] = d[6 * N + 2] = d[6 * N + 6] = 1.0;
    return from_dense(N, d);
}

typedef struct sys {
    td_sparse_csc *M, *D, *K, *jp;
    nl p;
} sys;

static void sys_init(sys *s)
{
    chain(&s->M, &s->D, &s->K);
    s->jp = block_pattern();
    s->p.k3 = 4e9;
    s->p.cq = 30.0;
    s->p.leak = 0;
}

static void sys_free(sys *s)
{
    td_sparse_csc_free(s->M);
    td_sparse_csc_free(s->D);
    td_sparse_csc_free(s->K);
    td_sparse_csc_free(s->jp);
}

/* lowrank 0: the full path; 1: the block {6, 2}; 2: the one relative
 * coordinate q6 - q2 (DOF 6 with its partner 2). */
static td_newmark *make(sys *s, int lowrank, td_error *err)
{
    td_newmark_config c;
    td_newmark_config_init(&c, 2e-4);
    c.newton_tol = 1e-13;
    c.max_iter = 50;
    c.force = nl_force;
    c.force_user = &s->p;
    c.jac_pattern = s->jp;
    static const int32_t partner[1] = {BLOCK[1]};
    if (lowrank == 1) {
        c.block_dofs = BLOCK;
        c.block_n = 2;
    }
    if (lowrank == 2) {
        c.block_dofs = BLOCK;
        c.block_n = 1;
        c.block_partner = partner;
    }
    return td_newmark_alloc(&c, s->M, s->D, s->K, err);
}

static void start(td_newmark *nm)
{
    double q[N] = {0}, v[N] = {0};
    /* Large enough that the cubic spring dominates the linear one
     * (k3 x^2 = 4e9 * (5e-3)^2 = 1e5 > 1e4 N/m). */
    q[6] = 5e-3;
    q[2] = -3e-3;
    v[4] = 0.2;
    assert_int_equal(td_newmark_set_state(nm, 0.0, q, v, NULL), TD_OK);
}

/* The analytic Jacobian of the test force is right (else the comparison
 * below would compare two wrong Newtons). */
static void test_force_jacobian_is_right(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_newmark_config c;
    td_newmark_config_init(&c, 1e-4);
    c.force = nl_force;
    c.force_user = &s.p;
    c.jac_pattern = s.jp;
    double q[N] = {0}, v[N] = {0};
    /* The state of the run below: at large q the cubic force would drown
     * the damper's differences in cancellation. */
    q[6] = 3e-3, q[2] = -2e-3, v[6] = 0.5, v[2] = -0.1;
    double e = 1;
    int32_t wi = -1, wj = -1;
    assert_int_equal(td_newmark_check_jacobian(&c, N, 0, q, v, &e, &wi, &wj, NULL), TD_OK);
    print_message("test force: Jacobian vs central differences %.3g (at %d, %d)\n", e, (int)wi,
                  (int)wj);
    /* The checker's step h = 6e-6 against x = 5e-3: the truncation error of
     * central differences, h^2 f''' / (6 f') = h^2 / x^2 / 2, is 7e-7. */
    assert_true(e < 2e-6);
    sys_free(&s);
}

/* 3000 steps through strongly nonlinear motion: the low-rank path (on the
 * block of mode 1 or 2 of make()) and the full refactoring path agree to
 * 1e-10 of the motion's size. */
static void lowrank_matches_full_path(int mode)
{
    sys s;
    sys_init(&s);
    td_error err;
    td_newmark *full = make(&s, 0, &err), *lr = make(&s, mode, &err);
    assert_non_null(full);
    assert_non_null(lr);
    start(full);
    start(lr);
    double maxq = 0, maxd = 0, maxv = 0, maxdv = 0;
    for (int k = 0; k < 3000; k++) {
        assert_int_equal(td_newmark_step(full, &err), TD_OK);
        assert_int_equal(td_newmark_step(lr, &err), TD_OK);
        const double *a = td_newmark_q(full), *b = td_newmark_q(lr);
        const double *va = td_newmark_qd(full), *vb = td_newmark_qd(lr);
        for (int i = 0; i < N; i++) {
            maxq = fmax(maxq, fabs(a[i]));
            maxd = fmax(maxd, fabs(a[i] - b[i]));
            maxv = fmax(maxv, fabs(va[i]));
            maxdv = fmax(maxdv, fabs(va[i] - vb[i]));
        }
    }
    print_message("low-rank vs full: max |dq| / max |q| = %.3g, |dq'| / |q'| = %.3g; "
                  "iterations %ld vs %ld, factorizations %ld vs %ld\n",
                  maxd / maxq, maxdv / maxv, td_newmark_total_iterations(lr),
                  td_newmark_total_iterations(full), td_newmark_total_factorizations(lr),
                  td_newmark_total_factorizations(full));
    assert_true(maxd / maxq < 1e-10);
    assert_true(maxdv / maxv < 1e-10);
    /* The point of the path: one factorization for the whole run. */
    assert_int_equal(td_newmark_total_factorizations(lr), 1);
    assert_true(td_newmark_total_factorizations(full) > 1000);
    td_newmark_free(full);
    td_newmark_free(lr);
    sys_free(&s);
}

static void test_lowrank_matches_full_path(void **state)
{
    (void)state;
    lowrank_matches_full_path(1);
}

/* The spring on its relative coordinate alone: a block of one. */
static void test_relative_block_matches_full_path(void **state)
{
    (void)state;
    lowrank_matches_full_path(2);
}

/* A partner that is a block DOF, the partner of two entries, or out of
 * range is refused at alloc. */
static void test_bad_partners_are_refused(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_newmark_config c;
    td_newmark_config_init(&c, 1e-4);
    c.force = nl_force;
    c.force_user = &s.p;
    c.jac_pattern = s.jp;
    const int32_t dofs[2] = {6, 5}, self[2] = {5, 2}, both[2] = {2, 2}, out[2] = {2, N};
    td_error err;
    c.block_dofs = dofs;
    c.block_n = 2;
    const int32_t *bad[3] = {self, both, out};
    const char *want[3] = {"is a block DOF", "partner of another entry", "is not -1 or in"};
    for (int k = 0; k < 3; k++) {
        c.block_partner = bad[k];
        assert_null(td_newmark_alloc(&c, s.M, s.D, s.K, &err));
        assert_int_equal(err.code, TD_EINVAL);
        assert_non_null(strstr(err.msg, want[k]));
    }
    sys_free(&s);
}

/* A force on a partner that is not the exact opposite of its block DOF's
 * breaks the relative formulation: the step fails naming both DOFs. */
static void test_partner_force_not_opposite_fails_the_step(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_error err;
    td_newmark *lr = make(&s, 2, &err);
    assert_non_null(lr);
    start(lr);
    s.p.leak = 2;
    assert_int_equal(td_newmark_step(lr, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "on DOF 2 is not the opposite"));
    assert_non_null(strstr(err.msg, "block partner 6"));
    td_newmark_free(lr);
    sys_free(&s);
}

/* A Jacobian pattern entry outside the block is refused at alloc. */
static void test_pattern_outside_block_is_refused(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_newmark_config c;
    td_newmark_config_init(&c, 1e-4);
    c.force = nl_force;
    c.force_user = &s.p;
    c.jac_pattern = s.jp;
    const int32_t one[1] = {2};
    c.block_dofs = one;
    c.block_n = 1;
    td_error err;
    assert_null(td_newmark_alloc(&c, s.M, s.D, s.K, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "outside the low-rank block"));
    sys_free(&s);
}

/* A repeated block DOF and an out-of-range one are refused. */
static void test_bad_block_dofs_are_refused(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_newmark_config c;
    td_newmark_config_init(&c, 1e-4);
    c.force = nl_force;
    c.force_user = &s.p;
    c.jac_pattern = s.jp;
    const int32_t twice[3] = {2, 6, 2}, out[2] = {2, N};
    td_error err;
    c.block_dofs = twice;
    c.block_n = 3;
    assert_null(td_newmark_alloc(&c, s.M, s.D, s.K, &err));
    assert_non_null(strstr(err.msg, "appears twice"));
    c.block_dofs = out;
    c.block_n = 2;
    assert_null(td_newmark_alloc(&c, s.M, s.D, s.K, &err));
    assert_int_equal(err.code, TD_EINVAL);
    sys_free(&s);
}

/* A force outside the block fails the step with a message naming the DOF. */
static void test_force_outside_block_fails_the_step(void **state)
{
    (void)state;
    sys s;
    sys_init(&s);
    td_error err;
    td_newmark *lr = make(&s, 1, &err);
    assert_non_null(lr);
    start(lr);
    s.p.leak = 1;
    assert_int_equal(td_newmark_step(lr, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "DOF 0 outside the low-rank block"));
    td_newmark_free(lr);
    sys_free(&s);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_force_jacobian_is_right),
    cmocka_unit_test(test_lowrank_matches_full_path),
    cmocka_unit_test(test_relative_block_matches_full_path),
    cmocka_unit_test(test_bad_partners_are_refused),
    cmocka_unit_test(test_partner_force_not_opposite_fails_the_step),
    cmocka_unit_test(test_pattern_outside_block_is_refused),
    cmocka_unit_test(test_bad_block_dofs_are_refused),
    cmocka_unit_test(test_force_outside_block_fails_the_step),
};

TD_TEST_MAIN("train_lowrank", tests)
