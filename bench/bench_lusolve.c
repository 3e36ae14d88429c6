/*
 * The time step's sparse solve on the K-60 train with the toothed coupling
 * (fixtures/k60-twc-healthy-40mw.ini, 318 DOF): the matrix the low-rank
 * integrator factors once for the whole run, K0 = c0 M + K + c1 D on the
 * union pattern of M, K, D and the coupling's Jacobian (average-
 * acceleration Newmark at the file's dt, D = C + Omega G), factored by
 * td_sparse_lu_factor, then N solves of one right-hand side through each
 * path of td_sparse_lu_solve (klu_solve, the copied factors by column
 * supernodes, by row blocks) in turns, the minimum of several repeats per
 * path, as ratios in the same run: this machine's speed drifts between
 * minutes.  Also checks that the two copied-factor paths give the same bits
 * and solve the manufactured system.  Optional arguments: solves per
 * repeat, repeats.
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "simulate/train.h"
#include "sparse/lu_path.h"
#include "turbodiag/fe.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* K0 as td_newmark_alloc and td_simrun_alloc build it (beta = 1/4,
 * gamma = 1/2, the Jacobian's entries zero). */
static td_sparse_csc *build_k0(const td_fe_model *md, const td_sparse_csc *jac, double dt_s,
                               double speed_rad_s, td_sparse_csc **d_out, td_error *err)
{
    const td_sparse_csc *dp[2];
    double dc[2];
    size_t np = 0;
    if (md->C != NULL) {
        dp[np] = md->C;
        dc[np++] = 1.0;
    }
    if (md->G != NULL) {
        dp[np] = md->G;
        dc[np++] = speed_rad_s;
    }
    td_sparse_csc *d = np > 0 ? td_sparse_csc_union_pattern(dp, np, err) : NULL;
    if (d == NULL)
        return NULL;
    td_sparse_csc_lincomb_into(d, dp, dc, np);
    *d_out = d;
    const td_sparse_csc *mats[4] = {md->M, md->K, d, jac};
    td_sparse_csc *k = td_sparse_csc_union_pattern(mats, jac != NULL ? 4 : 3, err);
    if (k == NULL)
        return NULL;
    const double beta = 0.25, gamma = 0.5;
    const double coef[3] = {1.0 / (beta * dt_s * dt_s), 1.0, gamma / (beta * dt_s)};
    td_sparse_csc_lincomb_into(k, mats, coef, 3);
    return k;
}

int main(int argc, char **argv)
{
    long nsolve = argc > 1 ? atol(argv[1]) : 20000;
    int reps = argc > 2 ? atoi(argv[2]) : 15;
    if (nsolve < 1 || reps < 1) {
        fprintf(stderr, "bench_lusolve: solves and repeats must be >= 1\n");
        return 2;
    }
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60-twc-healthy-40mw.ini", NULL, 0, &err);
    td_simulate_train *tr = m != NULL ? td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err) : NULL;
    td_sparse_csc *d = NULL;
    td_sparse_csc *k = tr != NULL ? build_k0(tr->md, tr->jac, m->sim.dt_s, m->speed_rad_s, &d, &err)
                                  : NULL;
    td_sparse_lu *lu = k != NULL ? td_sparse_lu_alloc(k, &err) : NULL;
    if (lu == NULL || td_sparse_lu_factor(lu, k, &err) != TD_OK) {
        fprintf(stderr, "bench_lusolve: %s\n", err.msg);
        return 1;
    }
    const int n = k->n_cols;
    double *xt = malloc((size_t)n * sizeof *xt), *b0 = malloc((size_t)n * sizeof *b0);
    double *b = malloc((size_t)n * sizeof *b), *ref = malloc((size_t)n * sizeof *ref);
    if (xt == NULL || b0 == NULL || b == NULL || ref == NULL) {
        fprintf(stderr, "bench_lusolve: out of memory\n");
        return 1;
    }
    /* A displacement of micrometres, the order of a step's solution. */
    for (int i = 0; i < n; i++)
        xt[i] = 1e-6 * sin(0.37 * i + 0.1);
    td_sparse_csc_matvec(k, xt, b0);

    enum { NPATH = 3 };
    const td_sparse_lu_path path[NPATH] = {TD_SPARSE_LU_PATH_KLU, TD_SPARSE_LU_PATH_COLUMNS,
                                           TD_SPARSE_LU_PATH_ROWS};
    const char *name[NPATH] = {"klu_solve", "column supernodes (before)", "row blocks (after)"};
    double err_rel[NPATH], best[NPATH];
    for (int p = 0; p < NPATH; p++) {
        memcpy(b, b0, (size_t)n * sizeof *b);
        if (td_sparse_lu_solve_path(lu, path[p], b, &err) != TD_OK) {
            fprintf(stderr, "bench_lusolve: %s\n", err.msg);
            return 1;
        }
        double num = 0.0, den = 0.0;
        for (int i = 0; i < n; i++) {
            num += (b[i] - xt[i]) * (b[i] - xt[i]);
            den += xt[i] * xt[i];
        }
        err_rel[p] = sqrt(num / den);
        if (p == 1)
            memcpy(ref, b, (size_t)n * sizeof *ref);
        best[p] = INFINITY;
    }
    const int same_bits = memcmp(ref, b, (size_t)n * sizeof *b) == 0;
    for (int r = 0; r < reps; r++)
        for (int p = 0; p < NPATH; p++) {
            double t0 = now_s();
            for (long i = 0; i < nsolve; i++) {
                memcpy(b, b0, (size_t)n * sizeof *b);
                (void)td_sparse_lu_solve_path(lu, path[p], b, &err);
            }
            double t = (now_s() - t0) / (double)nsolve;
            if (t < best[p])
                best[p] = t;
        }
    printf("K-60 + TWC K0, %d DOF, %d entries: %ld solves x %d repeats per path, min\n", n,
           td_sparse_csc_nnz(k), nsolve, reps);
    for (int p = 0; p < NPATH; p++)
        printf("  %-28s %7.3f us per solve  %.3f x the column path   relative error %.1e\n",
               name[p], 1e6 * best[p], best[p] / best[1], err_rel[p]);
    printf("  row blocks and column supernodes give the same bits: %s\n", same_bits ? "yes" : "NO");
    free(xt);
    free(b0);
    free(b);
    free(ref);
    td_sparse_lu_free(lu);
    td_sparse_csc_free(k);
    td_sparse_csc_free(d);
    td_simulate_train_free(tr);
    td_machine_free(m);
    return same_bits ? 0 : 1;
}
