/*
 * Order tracking (src/order) on a synthetic 10-minute run-up sampled at
 * 10 kHz: shaft speed 5 -> 60 Hz, a once-per-revolution keyphasor with
 * smooth edges and a 1X + 2X vibration.  Prints the time to find the
 * pulses and to track the 1X/2X of every revolution, per second of
 * signal, and the memory the whole channels take (diagnose bode holds
 * them).
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "turbodiag/order.h"

#define FS_HZ 10000.0
#define DURATION_S 600.0
#define F0_HZ 5.0
#define F1_HZ 60.0
#define PI 3.14159265358979323846

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    const size_t n = (size_t)(FS_HZ * DURATION_S);
    const double beta = (F1_HZ - F0_HZ) / DURATION_S;
    double *kp = malloc(n * sizeof *kp), *x = malloc(n * sizeof *x);
    size_t cap = n / 2 + 1;
    double *t = malloc(cap * sizeof *t);
    if (kp == NULL || x == NULL || t == NULL)
        return 1;
    for (size_t i = 0; i < n; i++) {
        double ti = (double)i / FS_HZ, th = 2 * PI * (F0_HZ * ti + 0.5 * beta * ti * ti);
        /* A 30-degree pulse with edges a few samples wide. */
        double rel = fmod(th, 2 * PI);
        kp[i] = 0.5 * (tanh(20 * rel) - tanh(20 * (rel - PI / 6)));
        x[i] = 1e-5 * cos(th - 1.0) + 2e-6 * cos(2 * th - 0.5);
    }
    td_error err;
    td_error_clear(&err);
    td_order_pulse_config pc;
    td_order_pulse_config_init(&pc);
    size_t np = 0;
    double t0 = now_s();
    if (td_order_pulses(&pc, kp, n, FS_HZ, 0.0, t, cap, &np, &err) != TD_OK) {
        fprintf(stderr, "bench_order: %s\n", err.msg);
        return 1;
    }
    double t_pulses = now_s() - t0;
    td_order_config oc;
    td_order_config_init(&oc);
    size_t revs = td_order_revolutions(&oc, np), nout = 0;
    td_order_point *pts = malloc(revs * sizeof *pts);
    t0 = now_s();
    if (pts == NULL || td_order_track(&oc, t, np, x, n, FS_HZ, 0.0, pts, revs, &nout, &err) != TD_OK) {
        fprintf(stderr, "bench_order: %s\n", err.msg);
        return 1;
    }
    double t_track = now_s() - t0;
    printf("order tracking, %.0f s at %.0f Hz (%zu revolutions, %d angles each): pulses %.3f s, "
           "1X/2X %.3f s (%.2f us per revolution; %.0fx real time); channels in memory %.1f MB "
           "each\n",
           DURATION_S, FS_HZ, nout, oc.samples_per_rev, t_pulses, t_track,
           1e6 * t_track / (double)(nout ? nout : 1), DURATION_S / (t_pulses + t_track),
           (double)n * sizeof(double) / 1048576.0);
    free(kp);
    free(x);
    free(t);
    free(pts);
    return 0;
}
