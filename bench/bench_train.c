/*
 * The K-60 train with the toothed-wheel coupling (fixtures/k60-twc-
 * healthy-40mw.ini): 1 s of simulated time at dt = 1e-5 s through the
 * integrator's low-rank coupling block, one probe, on the paper's linear
 * bearings (eq. 3) and on the nonlinear oil films (model = film, whose
 * journal and pedestal DOFs join the block: 26 instead of 10).  Prints the
 * wall time per simulated second, the Newton iterations per step and the
 * share of the wall time spent in td_coupling_eval, and a fingerprint of
 * the final state (a hash of the bits of q, q' and q''), so that a change
 * meant to keep the arithmetic can be checked bit for bit against the
 * build before it.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "simulate/train.h"
#include "turbodiag/simrun.h"

/* Simulated time of the benchmark run (default; the first argument
 * overrides it, e.g. a short run under callgrind). */
static double run_s = 1.0;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* FNV-1a over the bytes of x[0 .. n-1]. */
static uint64_t fingerprint(uint64_t h, const double *x, int32_t n)
{
    for (int32_t i = 0; i < n; i++) {
        unsigned char b[sizeof(double)];
        memcpy(b, &x[i], sizeof b);
        for (size_t k = 0; k < sizeof b; k++) {
            h ^= b[k];
            h *= UINT64_C(0x100000001b3);
        }
    }
    return h;
}

static int run(int film)
{
    td_error err;
    td_machine_override ov[4] = {{"bearing B1.model=film"}, {"bearing B2.model=film"},
                                 {"bearing B3.model=film"}, {"bearing B4.model=film"}};
    td_machine *m = td_machine_load("fixtures/k60-twc-healthy-40mw.ini", film ? ov : NULL,
                                    film ? 4 : 0, &err);
    td_simulate_train *tr = m != NULL ? td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err) : NULL;
    if (tr == NULL || td_simulate_train_static(tr, m, &err) != TD_OK) {
        fprintf(stderr, "bench_train: %s\n", err.msg);
        return 1;
    }
    double dt = m->sim.dt_s;
    td_simrun_config rc;
    td_simrun_config_init(&rc, m->speed_rad_s, dt, 1.0 / dt);
    td_simulate_train_simrun(tr, &rc);
    td_simrun_probe pr = {tr->cdof[0], -1, TD_SENSOR_DISPLACEMENT};
    td_simrun *sr = td_simrun_alloc(&rc, tr->md, &pr, 1, &err);
    size_t ns = (size_t)(run_s / dt);
    double *out = malloc(ns * sizeof *out);
    if (sr == NULL || out == NULL) {
        fprintf(stderr, "bench_train: %s\n", err.msg);
        return 1;
    }
    tr->timing = 1;
    tr->evals = 0;
    double t0 = now_s();
    if (td_simrun_run(sr, out, ns, &err) != TD_OK) {
        fprintf(stderr, "bench_train: %s\n", err.msg);
        return 1;
    }
    double wall = now_s() - t0;
    const td_newmark *nm = td_simrun_integrator(sr);
    long steps = td_newmark_total_steps(nm);
    const char *label = film ? "train K-60 + TWC, film bearings" : "train K-60 + TWC";
    printf("%s %ld DOF (block %d on %d DOFs), %g s at dt %g s: %.2f s wall per simulated "
           "second, %.1f us/step, %.2f Newton iterations/step, %ld factorization(s)\n",
           label, (long)tr->md->n_dof, tr->lr_n, tr->nblock, run_s, dt, wall / run_s, 1e6 * wall / (double)steps,
           (double)td_newmark_total_iterations(nm) / (double)steps,
           td_newmark_total_factorizations(nm));
    int32_t n = td_newmark_n(nm);
    uint64_t h = UINT64_C(0xcbf29ce484222325);
    h = fingerprint(h, td_newmark_q(nm), n);
    h = fingerprint(h, td_newmark_qd(nm), n);
    h = fingerprint(h, td_newmark_qdd(nm), n);
    printf("%s: final state fingerprint %016llx\n", label, (unsigned long long)h);
    double coup_s = td_simulate_train_eval_s(tr, &td_element_toothed_kind);
    double film_s = td_simulate_train_eval_s(tr, &td_element_film_kind);
    printf("%s: coupling evaluation %ld calls, %.2f us each, %.1f %% of the wall time\n",
           label, tr->evals, 1e6 * coup_s / (double)tr->evals, 100.0 * coup_s / wall);
    if (film)
        printf("%s: film evaluation (4 bearings) %.2f us per call, %.1f %% of the wall time\n",
               label, 1e6 * film_s / (double)tr->evals, 100.0 * film_s / wall);
    free(out);
    td_simrun_free(sr);
    td_simulate_train_free(tr);
    td_machine_free(m);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1) {
        char *end;
        run_s = strtod(argv[1], &end);
        if (*end != '\0' || !(run_s > 0) || run_s > 100) {
            fprintf(stderr, "bench_train: simulated seconds must be in (0, 100] (got %s)\n", argv[1]);
            return 2;
        }
    }
    /* A second argument "linear" or "film" runs only that case. */
    int lin = argc <= 2 || argv[2][0] == 'l', film = argc <= 2 || argv[2][0] == 'f';
    return (lin && run(0) != 0) || (film && run(1) != 0);
}
