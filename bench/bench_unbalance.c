/*
 * Unbalance response of the K-60 fixture (318 DOF, linear link coupling,
 * four journal probes) over 500-4000 rpm in 71 speeds, as
 * simulate --unbalance-response runs it: wall time of the whole job (sweep,
 * peak refinement, half-power speeds), the number of complex solves and the
 * time per solve.  CPU time is printed beside the wall time because the
 * machine is shared.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <time.h>

#include "turbodiag/simulate.h"
#include "turbodiag/unbalance.h"
#include "turbodiag/units.h"

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    td_error err;
    td_error_clear(&err);
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    if (m == NULL) {
        fprintf(stderr, "bench_unbalance: %s\n", err.msg);
        return 1;
    }
    const double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
    td_unbalance_result *r = NULL;
    td_status st = td_simulate_unbalance_machine(m, td_rpm_to_rad_s(500.0), td_rpm_to_rad_s(4000.0), 71,
                                        &r, &err);
    const double wall = clock_s(CLOCK_MONOTONIC) - w0;
    const double cpu = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0;
    if (st != TD_OK) {
        fprintf(stderr, "bench_unbalance: %s\n", err.msg);
        td_machine_free(m);
        return 1;
    }
    size_t npeaks = 0;
    for (size_t p = 0; p < r->nprobes; p++)
        npeaks += r->probes[p].npeaks;
    printf("K-60 unbalance response, %zu DOF, %zu probes, 71 speeds: %.2f s wall, %.2f s CPU, "
           "%zu solves (%.1f ms CPU each), %zu peaks\n",
           r->n_dof, r->nprobes, wall, cpu, r->solves, 1e3 * cpu / (double)r->solves, npeaks);
    td_unbalance_result_free(r);
    td_machine_free(m);
    return 0;
}
