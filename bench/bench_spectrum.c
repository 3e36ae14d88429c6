/*
 * Benchmark of the streaming Welch estimator on the project's target case:
 * ten minutes of a bearing-housing acceleration at 51.2 kHz, generated on
 * the fly in 4096-sample chunks (the way bin/diagnose reads a recording), so
 * that the only large memory is the estimator's own.
 *
 * Prints, per segment length: the time spent in td_spectrum_welch_push (signal
 * generation excluded), the throughput, the real-time factor, the band RMS
 * over the paper's bands and the process's peak resident memory.
 *
 *   build/bench/bench_spectrum [seconds]      (default 600)
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <time.h>

#include "turbodiag/spectrum.h"

#define FS_HZ 51200.0          /* the rig's sample rate                     */
#define CHUNK 4096             /* samples per read, as a WAV reader gives   */
#define DEFAULT_SECONDS 600.0  /* the 10-minute recording of the target     */
#define TWO_PI 6.28318530717958647692

/* A test signal: shaft 1X, TWC mesh 80X, a damage tone, and broadband noise.
 * Oscillators are complex rotations so that generation costs far less than
 * the estimator being measured. */
typedef struct source {
    double re[3], im[3], cr[3], ci[3], amp[3];
    uint64_t rng;
} source;

static void source_init(source *s)
{
    const double f[3] = { 50.0, 4000.0, 6250.0 }, a[3] = { 0.5, 3.0, 0.8 };
    for (int j = 0; j < 3; j++) {
        s->re[j] = 1.0;
        s->im[j] = 0.0;
        s->cr[j] = cos(TWO_PI * f[j] / FS_HZ);
        s->ci[j] = sin(TWO_PI * f[j] / FS_HZ);
        s->amp[j] = a[j] * sqrt(2.0);
    }
    s->rng = 0x1234567ull;
}

static void source_fill(source *s, double *x, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        double v = 0.0;
        for (int j = 0; j < 3; j++) {
            double r = s->re[j] * s->cr[j] - s->im[j] * s->ci[j];
            s->im[j] = s->re[j] * s->ci[j] + s->im[j] * s->cr[j];
            s->re[j] = r;
            v += s->amp[j] * s->im[j];
        }
        s->rng ^= s->rng << 13;
        s->rng ^= s->rng >> 7;
        s->rng ^= s->rng << 17;
        v += 0.2 * ((double)(s->rng >> 11) / 9007199254740992.0 - 0.5);
        x[i] = v;
    }
    /* Renormalise the rotations once per chunk against round-off drift. */
    for (int j = 0; j < 3; j++) {
        double m = hypot(s->re[j], s->im[j]);
        s->re[j] /= m;
        s->im[j] /= m;
    }
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run(size_t segment, bool measure, double seconds)
{
    td_spectrum_welch_config cfg;
    td_spectrum_welch_config_init(&cfg, FS_HZ, segment);
    cfg.measure_plan = measure;
    td_error err;
    double t0 = now_s();
    td_spectrum_welch *w = td_spectrum_welch_alloc(&cfg, &err);
    double t_plan = now_s() - t0;
    if (w == NULL) {
        fprintf(stderr, "bench_spectrum: %s\n", err.msg);
        return 1;
    }
    size_t total = (size_t)(seconds * FS_HZ), bins = td_spectrum_welch_bins(w);
    double *x = malloc(CHUNK * sizeof *x), *psd = malloc(bins * sizeof *psd);
    if (x == NULL || psd == NULL) {
        fprintf(stderr, "bench_spectrum: out of memory\n");
        td_spectrum_welch_free(w);
        free(x);
        free(psd);
        return 1;
    }
    source src;
    source_init(&src);
    double t_push = 0.0;
    for (size_t done = 0; done < total; done += CHUNK) {
        size_t m = total - done < CHUNK ? total - done : CHUNK;
        source_fill(&src, x, m);
        double t1 = now_s();
        if (td_spectrum_welch_push(w, x, m, &err) != TD_OK) {
            fprintf(stderr, "bench_spectrum: %s\n", err.msg);
            break;
        }
        t_push += now_s() - t1;
    }
    int rc = 0;
    if (td_spectrum_welch_psd(w, psd, &err) != TD_OK) {
        fprintf(stderr, "bench_spectrum: %s\n", err.msg);
        rc = 1;
    } else {
        double df = td_spectrum_welch_resolution_hz(w);
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        printf("segment %6zu (%-8s) plan %.3f s  push %.3f s  %.1f Msamples/s  "
               "%.0fx real time  %zu averages  band 3000-7000 %.4f  3180-4100 %.4f  "
               "6000-6500 %.4f m/s^2  peak RSS %.1f MB\n",
               segment, measure ? "measure" : "estimate", t_plan, t_push,
               (double)total / t_push / 1e6, seconds / t_push, td_spectrum_welch_averages(w),
               td_spectrum_band_rms(psd, bins, df, 3000.0, 7000.0),
               td_spectrum_band_rms(psd, bins, df, 3180.0, 4100.0),
               td_spectrum_band_rms(psd, bins, df, 6000.0, 6500.0),
               (double)ru.ru_maxrss / 1024.0);
    }
    td_spectrum_welch_free(w);
    free(x);
    free(psd);
    return rc;
}

int main(int argc, char **argv)
{
    double seconds = DEFAULT_SECONDS;
    if (argc > 1) {
        char *end;
        seconds = strtod(argv[1], &end);
        if (*end != '\0' || !(seconds > 0.0)) {
            fprintf(stderr, "usage: bench_spectrum [seconds > 0]\n");
            return 1;
        }
    }
    printf("bench_spectrum: %.0f s of signal at %.0f Hz, pushed in %d-sample chunks\n",
           seconds, FS_HZ, CHUNK);
    int rc = 0;
    rc |= run(65536, false, seconds); /* the scipy reference's segment       */
    rc |= run(51200, false, seconds); /* 1 Hz resolution                    */
    rc |= run(51200, true, seconds);  /* same with a measured plan          */
    rc |= run(2048, false, seconds);  /* 25 Hz resolution, many short FFTs  */
    return rc;
}
