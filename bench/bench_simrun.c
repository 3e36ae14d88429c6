/*
 * Time response of the K-60 fixture model (two rotors on four bearings with
 * the linear link coupling): microseconds per Newmark step and the wall time
 * of 0.1 s of simulated time at the paper's dt = 1e-5 s, sampling every
 * sensor at the fixture's output rate.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "turbodiag/simrun.h"

/* Simulated time of the benchmark run. */
#define RUN_S 0.1

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    td_fe_model *md = m != NULL ? td_fe_model_build(m, &err) : NULL;
    if (md == NULL) {
        fprintf(stderr, "bench_simrun: %s\n", err.msg);
        td_machine_free(m);
        return 1;
    }
    td_simrun_probe *pr = calloc(m->nsensors, sizeof *pr);
    for (size_t s = 0; s < m->nsensors; s++)
        if (td_simrun_probe_from_sensor(md, &m->sensors[s], &pr[s], &err) != TD_OK) {
            fprintf(stderr, "bench_simrun: %s\n", err.msg);
            return 1;
        }
    td_simrun_config cfg;
    td_simrun_config_init(&cfg, m->speed_rad_s, m->sim.dt_s, m->sim.output_rate_hz);
    double t0 = now_s();
    td_simrun *sr = td_simrun_alloc(&cfg, md, pr, m->nsensors, &err);
    if (sr == NULL) {
        fprintf(stderr, "bench_simrun: %s\n", err.msg);
        return 1;
    }
    double t1 = now_s();
    size_t ns = (size_t)(RUN_S * m->sim.output_rate_hz);
    double *out = malloc(ns * m->nsensors * sizeof *out);
    if (out == NULL || td_simrun_run(sr, out, ns, &err) != TD_OK) {
        fprintf(stderr, "bench_simrun: %s\n", err.msg);
        return 1;
    }
    double t2 = now_s();
    long steps = td_newmark_total_steps(td_simrun_integrator(sr));
    printf("simrun K-60 %4ld DOF: %8.3f us/step  (%ld steps, %zu samples x %zu sensors, "
           "setup incl. static solve %.1f ms, %.3f s wall per simulated second)\n",
           (long)md->n_dof, 1e6 * (t2 - t1) / (double)steps, steps, ns, m->nsensors,
           1e3 * (t1 - t0), (t2 - t1) / RUN_S);
    free(out);
    free(pr);
    td_simrun_free(sr);
    td_fe_model_free(md);
    td_machine_free(m);
    return 0;
}
