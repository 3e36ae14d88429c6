/*
 * Benchmark of the multichannel cross-spectrum (td_spectrum_welch_cross) that
 * diagnose phase uses: C channels of a 51.2 kHz recording streamed in
 * 4096-frame chunks through a 51200-sample (1 Hz) segment, for 1, 4 and 8
 * channels.  Prints the push time, the real-time factor per channel count
 * (the cost grows with C FFTs plus C (C + 1) / 2 bin products per segment)
 * and the peak resident memory, which must not grow with the length.
 *
 *   build/bench/bench_phase [seconds]      (default 120)
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <time.h>

#include "turbodiag/spectrum.h"

#define FS_HZ 51200.0
#define CHUNK 4096
#define SEGMENT 51200
#define DEFAULT_SECONDS 120.0

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run(size_t channels, double seconds)
{
    td_spectrum_welch_config cfg;
    td_spectrum_welch_config_init(&cfg, FS_HZ, SEGMENT);
    td_error err;
    td_spectrum_welch_cross *w = td_spectrum_welch_cross_alloc(&cfg, channels, &err);
    if (w == NULL) {
        fprintf(stderr, "bench_phase: %s\n", err.msg);
        return 1;
    }
    double *fr = malloc(CHUNK * channels * sizeof *fr);
    if (fr == NULL) {
        td_spectrum_welch_cross_free(w);
        return 1;
    }
    size_t total = (size_t)(seconds * FS_HZ);
    uint64_t rng = 0x9e3779b97f4a7c15ull;
    double t_push = 0.0;
    for (size_t done = 0; done < total; done += CHUNK) {
        size_t m = total - done < CHUNK ? total - done : CHUNK;
        for (size_t i = 0; i < m; i++) {
            double th = 2.0 * 3.14159265358979 * 50.0 * (double)(done + i) / FS_HZ;
            for (size_t c = 0; c < channels; c++) {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                fr[i * channels + c] = cos(th - 0.5 * (double)c) +
                                       0.1 * ((double)(rng >> 11) / 9007199254740992.0 - 0.5);
            }
        }
        double t1 = now_s();
        if (td_spectrum_welch_cross_push(w, fr, m, &err) != TD_OK) {
            fprintf(stderr, "bench_phase: %s\n", err.msg);
            break;
        }
        t_push += now_s() - t1;
    }
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    printf("cross-spectrum %zu channels: %.0f s at 51.2 kHz, push %.3f s, %.0fx real time, "
           "%zu averages, peak RSS %.1f MB\n",
           channels, seconds, t_push, seconds / t_push, td_spectrum_welch_cross_averages(w),
           (double)ru.ru_maxrss / 1024.0);
    td_spectrum_welch_cross_free(w);
    free(fr);
    return 0;
}

int main(int argc, char **argv)
{
    double seconds = argc > 1 ? atof(argv[1]) : DEFAULT_SECONDS;
    if (!(seconds > 1.0)) {
        fprintf(stderr, "usage: bench_phase [seconds > 1]\n");
        return 2;
    }
    int rc = 0;
    rc |= run(1, seconds);
    rc |= run(4, seconds);
    rc |= run(8, seconds);
    return rc;
}
