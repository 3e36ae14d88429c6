/*
 * Modal analysis speed: the K-60 Campbell diagram over 41 speeds (0-4000
 * rpm, 16 modes per speed, the sparse solver the train's size selects), one
 * solve of the dense and the sparse solver on the K-60 train, and the
 * dense/sparse crossover on the ROSS rotor lengthened by 12..96 more
 * elements (an extra section line), which is how TD_MODAL_DENSE_MAX_DOF
 * was chosen.  Wall times, one run
 * each (the machine is shared: read them as orders of magnitude).
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "turbodiag/fe.h"
#include "turbodiag/machine.h"
#include "turbodiag/modal.h"
#include "turbodiag/simulate.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double solve_s(const td_fe_model *md, td_modal_method method, size_t nm)
{
    td_error err;
    td_modal *w = td_modal_alloc_method(md, method, &err);
    td_modal_mode *modes = calloc(nm, sizeof *modes);
    size_t n = 0;
    double t0 = now_s();
    if (w == NULL || td_modal_solve(w, 314.159, modes, nm, &n, &err) != TD_OK) {
        fprintf(stderr, "bench_modal: %s\n", err.msg);
        exit(1);
    }
    double t = now_s() - t0;
    free(modes);
    td_modal_free(w);
    return t;
}

int main(void)
{
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    if (m == NULL) {
        fprintf(stderr, "bench_modal: %s\n", err.msg);
        return 1;
    }
    td_simulate_modal_summary sum;
    char path[256];
    snprintf(path, sizeof path, "%s/bench_modal_campbell.%ld.csv",
             getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp", (long)time(NULL));
    double t0 = now_s();
    if (td_simulate_campbell(m, 0, 4000 * 3.14159265358979323846 / 30, 41, NULL, path, NULL,
                             &sum, &err) != TD_OK) {
        fprintf(stderr, "bench_modal: %s\n", err.msg);
        return 1;
    }
    printf("K-60 Campbell 0-4000 rpm, 41 speeds, %zu modes/speed (%s): %.2f s wall, "
           "%zu 1X crossings\n",
           sum.modes_requested, sum.method, now_s() - t0, sum.ncritical);
    remove(path);
    td_fe_model *md = td_fe_model_build(m, &err);
    printf("K-60 train, %d DOFs, 16 modes at 3000 rpm: dense %.3f s, sparse %.3f s\n",
           md->n_dof, solve_s(md, TD_MODAL_DENSE, 16), solve_s(md, TD_MODAL_SPARSE, 16));
    td_fe_model_free(md);
    td_machine_free(m);
    static const char *const elems[] = {"12", "24", "36", "48", "96"};
    for (size_t i = 0; i < sizeof elems / sizeof elems[0]; i++) {
        char set[64];
        snprintf(set, sizeof set, "rotor shaft.section=6.0 0.3 0 %s", elems[i]);
        /* A section line adds to the fixture's one: a longer shaft. */
        td_machine_override ov[1] = {{set}};
        td_machine *r = td_machine_load("fixtures/ross-reference-rotor.ini", ov, 1, &err);
        td_fe_model *rm = r ? td_fe_model_build(r, &err) : NULL;
        if (rm == NULL) {
            fprintf(stderr, "bench_modal: %s\n", err.msg);
            return 1;
        }
        printf("ROSS rotor, %3d DOFs, 16 modes: dense %.4f s, sparse %.4f s\n", rm->n_dof,
               solve_s(rm, TD_MODAL_DENSE, 16), solve_s(rm, TD_MODAL_SPARSE, 16));
        td_fe_model_free(rm);
        td_machine_free(r);
    }
    return 0;
}
