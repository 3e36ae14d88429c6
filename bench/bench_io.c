/* Streaming reader: speed and peak memory on a 10-minute 51.2 kHz
 * recording, as float32 WAV and as CSV (time_s,accel).  The peak resident
 * set must stay far below 32 MB however long the recording is.
 * Usage: bench_io [seconds] (default 600). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/io.h"

#define RATE_HZ 51200.0
#define CHUNK 4096

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double peak_rss_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0; /* kB on Linux */
}

static double signal_at(size_t i)
{
    double t = (double)i / RATE_HZ;
    return 0.02 * sin(6.283185307179586 * 21.7 * t) + 0.01 * sin(6.283185307179586 * 43.4 * t);
}

static int read_through(const char *path, const char *label, size_t want)
{
    td_error err;
    double t0 = now_s();
    td_io_recording *r = td_io_recording_open(path, NULL, &err);
    if (!r) {
        fprintf(stderr, "%s\n", err.msg);
        return 1;
    }
    static double x[CHUNK];
    size_t total = 0, k;
    double sum2 = 0;
    while ((k = td_io_recording_read(r, x, CHUNK, &err)) > 0) {
        for (size_t i = 0; i < k; i++)
            sum2 += x[i] * x[i];
        total += k;
    }
    td_io_recording_close(r);
    if (err.code != TD_OK || total != want) {
        fprintf(stderr, "%s: %s (read %zu of %zu)\n", label, err.msg, total, want);
        return 1;
    }
    double dt = now_s() - t0;
    printf("read %-5s %zu samples in %.2f s (%.1f Msamples/s), rms %.6g, peak RSS %.1f MB\n",
           label, total, dt, (double)total / dt / 1e6, sqrt(sum2 / (double)total), peak_rss_mb());
    return 0;
}

int main(int argc, char **argv)
{
    double seconds = argc > 1 ? atof(argv[1]) : 600;
    size_t n = (size_t)(seconds * RATE_HZ);
    const char *tmp = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    char wav[4096], csv[4096];
    snprintf(wav, sizeof wav, "%s/bench_io.%ld.wav", tmp, (long)getpid());
    snprintf(csv, sizeof csv, "%s/bench_io.%ld.csv", tmp, (long)getpid());

    td_error err;
    td_io_wavout *w = td_io_wavout_open(wav, RATE_HZ, 1, &err);
    FILE *f = fopen(csv, "w");
    if (!w || !f) {
        fprintf(stderr, "%s\n", w ? "cannot write CSV" : err.msg);
        return 1;
    }
    fputs("time_s,accel_m_s2\n", f);
    static double x[CHUNK];
    for (size_t i = 0; i < n; i += CHUNK) {
        size_t k = n - i < CHUNK ? n - i : CHUNK;
        for (size_t j = 0; j < k; j++) {
            x[j] = signal_at(i + j);
            fprintf(f, "%.9f,%.9g\n", (double)(i + j) / RATE_HZ, x[j]);
        }
        if (td_io_wavout_write(w, x, k, &err) != TD_OK) {
            fprintf(stderr, "%s\n", err.msg);
            return 1;
        }
    }
    fclose(f);
    if (td_io_wavout_commit(w, &err) != TD_OK) {
        fprintf(stderr, "%s\n", err.msg);
        return 1;
    }
    printf("bench_io: %.0f s at %.0f Hz (%zu samples), peak RSS after writing %.1f MB\n", seconds,
           RATE_HZ, n, peak_rss_mb());
    int rc = read_through(wav, "WAV", n) || read_through(csv, "CSV", n);
    unlink(wav);
    unlink(csv);
    return rc;
}
