/*
 * Newmark-beta speed: microseconds per time step for rotor-like banded
 * systems (beam elements with 5 DOF per node, so 10 x 10 element blocks
 * overlapping at the shared node), one line per case:
 *   - linear 65 DOF (12 elements) and 400 DOF (79 elements): Keff factored
 *     once, a step is two sparse products and one solve;
 *   - 65 DOF with cubic bearing springs at both end nodes through the force
 *     callback: Newton with a Jacobian that changes every iteration, so
 *     every iteration refactors Keff.
 * Reference: ROSS's Newmark needs about 80 us/step on a 65-DOF rotor; the
 * aim is <= 4 us/step for the linear case.
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "turbodiag/newmark.h"

/* Five DOF per node as in the paper: y, z, and rotations about X, Y, Z. */
#define DOF_PER_NODE 5
/* Time step of the paper's simulations. */
#define DT_S 1e-5

static uint64_t rng_state = 12345;
static double rng_unit(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1.0p-52 - 1.0;
}

/* Assemble a banded SPD matrix from random SPD 10 x 10 element blocks
 * B B' + diag, scaled by s; skew != 0 instead adds a skew-symmetric
 * gyroscopic-like block pattern scaled by skew. */
static td_sparse_csc *assemble(int nel, double s, double diag, double skew)
{
    enum { NE = 2 * DOF_PER_NODE };
    int32_t n = (nel + 1) * DOF_PER_NODE;
    td_sparse_triplet *t = td_sparse_triplet_alloc(n, n, (size_t)nel * NE * NE, NULL);
    for (int e = 0; e < nel; e++) {
        double b[NE * NE], blk[NE * NE];
        int32_t idx[NE];
        for (int k = 0; k < NE; k++)
            idx[k] = e * DOF_PER_NODE + k;
        for (int k = 0; k < NE * NE; k++)
            b[k] = rng_unit();
        for (int r = 0; r < NE; r++)
            for (int c = 0; c < NE; c++) {
                double v = 0;
                for (int k = 0; k < NE; k++)
                    v += b[r * NE + k] * b[c * NE + k];
                if (skew != 0)
                    v = (r < c ? 1.0 : r > c ? -1.0 : 0.0) * fabs(b[r * NE + c]) * skew;
                blk[r * NE + c] = s * (v + (r == c ? diag : 0.0));
            }
        td_sparse_triplet_add_block(t, idx, idx, NE, NE, blk, NULL);
    }
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    return a;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Cubic bearing springs on the y, z DOF of the first and last node. */
struct bearings {
    int32_t dof[4];
    double k3;
};
static int bearing_force(void *user, double t, const double *q, const double *qd, double *F,
                         double *jq, double *jqd)
{
    (void)t, (void)qd, (void)jqd;
    const struct bearings *b = user;
    for (int k = 0; k < 4; k++) {
        double x = q[b->dof[k]];
        F[b->dof[k]] = -b->k3 * x * x * x;
        if (jq != NULL)
            jq[k] = -3.0 * b->k3 * x * x;
    }
    return 0;
}

static int run_case(const char *label, int nel, long nsteps, int nonlinear)
{
    td_error err;
    /* Magnitudes of a steel rotor: mass ~ 10 kg per element, stiffness
     * ~ 1e8 N/m, modal damping ~ 1e3 N s/m, gyroscopic ~ Omega I_p. */
    td_sparse_csc *M = assemble(nel, 10.0, 1.0, 0.0);
    td_sparse_csc *K = assemble(nel, 1e8, 1.0, 0.0);
    td_sparse_csc *C = assemble(nel, 1e2, 1.0, 0.0);
    td_sparse_csc *G = assemble(nel, 1.0, 0.0, 50.0);
    const td_sparse_csc *parts[2] = {C, G};
    const double coef[2] = {1.0, 1.0};
    td_sparse_csc *D = td_sparse_csc_union_pattern(parts, 2, &err);
    td_sparse_csc_lincomb_into(D, parts, coef, 2);
    int32_t n = M->n_rows;

    struct bearings br = {{0, 1, n - DOF_PER_NODE, n - DOF_PER_NODE + 1}, 1e14};
    td_sparse_triplet *jt = td_sparse_triplet_alloc(n, n, 4, NULL);
    for (int k = 0; k < 4; k++)
        td_sparse_triplet_add(jt, br.dof[k], br.dof[k], 1.0, NULL);
    td_sparse_csc *J = td_sparse_csc_from_triplet(jt, NULL);
    td_sparse_triplet_free(jt);

    td_newmark_config cfg;
    td_newmark_config_init(&cfg, DT_S);
    if (nonlinear) {
        cfg.force = bearing_force;
        cfg.force_user = &br;
        cfg.jac_pattern = J;
    }
    td_newmark *nm = td_newmark_alloc(&cfg, M, D, K, &err);
    double *q = calloc((size_t)n, sizeof *q), *v = calloc((size_t)n, sizeof *v);
    if (nm == NULL || q == NULL || v == NULL) {
        fprintf(stderr, "bench_newmark: %s\n", err.msg);
        return 1;
    }
    /* An initial deflection of 50 um everywhere and a harmonic load on the
     * middle node keep every DOF moving. */
    for (int32_t i = 0; i < n; i++)
        q[i] = 5e-5;
    double *P = td_newmark_load(nm);
    if (td_newmark_set_state(nm, 0.0, q, v, &err) != TD_OK) {
        fprintf(stderr, "bench_newmark: %s\n", err.msg);
        return 1;
    }
    int32_t mid = (nel / 2) * DOF_PER_NODE;
    double t0 = now_s();
    for (long s = 0; s < nsteps; s++) {
        P[mid] = 1e3 * sin(2 * 3.14159265358979 * 50.0 * (double)(s + 1) * DT_S);
        if (td_newmark_step(nm, &err) != TD_OK) {
            fprintf(stderr, "bench_newmark: %s\n", err.msg);
            return 1;
        }
    }
    double el = now_s() - t0;
    printf("newmark %-10s %4d DOF: %8.3f us/step  (%ld steps, %.2f Newton iterations/step, "
           "%ld factorizations)\n",
           label, (int)n, 1e6 * el / (double)nsteps, nsteps,
           (double)td_newmark_total_iterations(nm) / (double)nsteps,
           td_newmark_total_factorizations(nm));
    td_newmark_free(nm);
    free(q);
    free(v);
    td_sparse_csc_free(M);
    td_sparse_csc_free(K);
    td_sparse_csc_free(C);
    td_sparse_csc_free(G);
    td_sparse_csc_free(D);
    td_sparse_csc_free(J);
    return 0;
}

int main(void)
{
    int rc = 0;
    rc |= run_case("linear", 12, 400000, 0);
    rc |= run_case("linear", 79, 50000, 0);
    rc |= run_case("nonlinear", 12, 100000, 1);
    return rc;
}
