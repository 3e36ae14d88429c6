/*
 * The streamed spectral stage of diagnose against a bare libsndfile + FFTW
 * Welch loop on the same file, in the same run (issue 16 item 4: within
 * 1.3x of the bare loop on a 10-minute 51.2 kHz float recording).
 *
 * The bare loop is the reference a signal-processing engineer would write
 * in an afternoon: sf_readf_float into a float buffer of one segment, a
 * Hann window, one FFTW r2c plan made once (FFTW_ESTIMATE, as the library
 * plans by default), |X|^2 accumulated, 50 % overlap by moving the kept
 * half to the front.  It does none of what the library adds: no check of
 * every sample for NaN, no clipping count, no unit scale, no mean removal,
 * no running statistics, no waveform excerpt, no features.  It is allowed
 * to call libsndfile and FFTW directly because it is the reference, not
 * the library.
 *
 * The library side is td_analysis_run(), the whole read -> condition ->
 * spectrum -> features chain of one recording that `diagnose` runs
 * (src/io/recording.c through libsndfile, src/spectrum/welch.c,
 * src/analysis/analysis.c).
 *
 * Each measurement runs in a child process (fork), so that its peak
 * resident set is its own (wait4's rusage) and the page cache is the only
 * thing the runs share.  The file is read once beforehand so that every
 * side reads it from the page cache.  The bare loop and the stage on one
 * and on two threads run in turn, `repeats` times, in a rotating order;
 * the ratio of each run to its bare loop, wall and CPU time, and the min
 * and median of the ratios are printed: on a shared machine the other
 * users' load changes between runs, less within one repeat, and the CPU
 * time of one thread much less than its wall time.
 *
 *   build/bench/bench_welch_bare [seconds [resolution_hz [repeats]]]
 *                                (default 600 s, 1 Hz, 3 repeats)
 *   build/bench/bench_welch_bare --write FILE.wav [seconds]
 *   build/bench/bench_welch_bare --one bare|diagnose|diagnose2 FILE.wav [resolution_hz]
 *   build/bench/bench_welch_bare --programs DIAGNOSE [seconds [repeats]]
 * The --programs form compares whole programs on one core (issue 23 item
 * 10): `DIAGNOSE --resolution 0.78125 FILE` against this program's own
 * `--one bare FILE 0.78125`, each started by exec in a child bound to one
 * CPU (sched_setaffinity, as taskset does), in turns; CPU time (user +
 * system, wait4) includes loading the shared libraries, which the bare
 * side pays for this benchmark's own links as well, and the start alone
 * (`DIAGNOSE --version` against `--one none`) is printed beside it.
 * The last two write the recording and run one side once in-process, for
 * valgrind --tool=callgrind, whose instruction counts do not depend on the
 * machine's load.
 */
#define _GNU_SOURCE /* wait4, sched_setaffinity */
#include <fftw3.h>
#include <math.h>
#include <sched.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/analysis.h"
#include "turbodiag/io.h"
#include "turbodiag/spectrum.h"

#define RATE_HZ 51200.0
#define GEN_BLOCK 8192
#define MAX_REPEATS 15

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The recording: a 50 Hz 1X line, the 4 kHz mesh with two sidebands and
 * white noise, as float WAV (bench/gen_recording.c writes the same kind). */
static int write_recording(const char *path, double seconds)
{
    td_error err;
    td_io_wavout *w = td_io_wavout_open(path, RATE_HZ, 1, &err);
    if (w == NULL) {
        fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
        return 1;
    }
    size_t frames = (size_t)(seconds * RATE_HZ);
    static double block[GEN_BLOCK];
    unsigned long long state = 12345;
    const double two_pi = 6.283185307179586;
    for (size_t done = 0; done < frames; done += GEN_BLOCK) {
        size_t n = frames - done < GEN_BLOCK ? frames - done : GEN_BLOCK;
        for (size_t i = 0; i < n; i++) {
            double t = (double)(done + i) / RATE_HZ;
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            double u = (double)(state >> 11) / 9007199254740992.0 - 0.5;
            block[i] = 0.5 * sin(two_pi * 50.0 * t) + 2.0 * sin(two_pi * 4000.0 * t) +
                       0.7 * sin(two_pi * 3950.0 * t) + 0.7 * sin(two_pi * 4050.0 * t) +
                       0.7 * u;
        }
        if (td_io_wavout_write(w, block, n, &err) != TD_OK) {
            fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
            td_io_wavout_abort(w);
            return 1;
        }
    }
    if (td_io_wavout_commit(w, &err) != TD_OK) {
        fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
        return 1;
    }
    return 0;
}

/* Result of one measured run, sent from the child to the parent. */
typedef struct run_result {
    double wall_s;
    double band_rms; /* 3000-7000 Hz, m/s^2: both sides must agree */
    size_t averages;
    int ok;
} run_result;

static void band_result(run_result *r, const double *psd, size_t bins, double df)
{
    r->band_rms = td_spectrum_band_rms(psd, bins, df, 3000.0, 7000.0);
}

/* The bare loop.  The PSD is scaled as the library scales it (one-sided,
 * density) only to compare the band level; that costs nothing. */
static run_result bare_welch(const char *path, size_t n)
{
    run_result res = {0};
    double t0 = now_s();
    SF_INFO si;
    memset(&si, 0, sizeof si);
    SNDFILE *sf = sf_open(path, SFM_READ, &si);
    if (sf == NULL || si.channels != 1) {
        fprintf(stderr, "bench_welch_bare: %s: %s\n", path, sf_strerror(sf));
        return res;
    }
    size_t hop = n / 2, bins = n / 2 + 1;
    float *buf = malloc(n * sizeof *buf);
    double *win = malloc(n * sizeof *win), *acc = calloc(bins, sizeof *acc);
    double *in = fftw_alloc_real(n);
    fftw_complex *out = fftw_alloc_complex(bins);
    fftw_plan plan = fftw_plan_dft_r2c_1d((int)n, in, out, FFTW_ESTIMATE | FFTW_DESTROY_INPUT);
    double sum_w2 = 0.0;
    for (size_t i = 0; i < n; i++) {
        win[i] = 0.5 - 0.5 * cos(6.283185307179586 * (double)i / (double)n);
        sum_w2 += win[i] * win[i];
    }
    size_t have = (size_t)sf_readf_float(sf, buf, (sf_count_t)n);
    while (have == n) {
        for (size_t i = 0; i < n; i++)
            in[i] = (double)buf[i] * win[i];
        fftw_execute(plan);
        for (size_t k = 0; k < bins; k++)
            acc[k] += out[k][0] * out[k][0] + out[k][1] * out[k][1];
        res.averages++;
        memmove(buf, buf + hop, (n - hop) * sizeof *buf);
        have = n - hop + (size_t)sf_readf_float(sf, buf + n - hop, (sf_count_t)hop);
    }
    sf_close(sf);
    res.wall_s = now_s() - t0;
    double scale = 1.0 / ((double)res.averages * RATE_HZ * sum_w2);
    for (size_t k = 0; k < bins; k++)
        acc[k] *= (k == 0 || k == bins - 1 ? 1.0 : 2.0) * scale;
    band_result(&res, acc, bins, RATE_HZ / (double)n);
    res.ok = res.averages > 0;
    fftw_destroy_plan(plan);
    fftw_free(in);
    fftw_free(out);
    free(buf);
    free(win);
    free(acc);
    return res;
}

static run_result library_stage(const char *path, double resolution_hz, int threads)
{
    run_result res = {0};
    td_analysis_config cfg;
    td_analysis_config_init(&cfg);
    cfg.resolution_hz = resolution_hz;
    cfg.threads = threads;
    td_analysis_result out;
    td_error err;
    double t0 = now_s();
    if (td_analysis_run(path, &cfg, &out, &err) != TD_OK) {
        fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
        return res;
    }
    res.wall_s = now_s() - t0;
    res.averages = out.averages;
    band_result(&res, out.psd, out.bins, out.resolution_hz);
    res.ok = 1;
    td_analysis_result_free(&out);
    return res;
}

/* Run one side in a child; its wall time and band level come back through
 * a pipe, its peak RSS from wait4(). */
static int measure(int library, const char *path, size_t n, double resolution_hz,
                   run_result *res, double *rss_mb, double *cpu_s)
{
    int fd[2];
    if (pipe(fd) != 0)
        return 1;
    fflush(stdout);
    pid_t pid = fork();
    if (pid < 0)
        return 1;
    if (pid == 0) {
        close(fd[0]);
        run_result r = library ? library_stage(path, resolution_hz, library) : bare_welch(path, n);
        ssize_t k = write(fd[1], &r, sizeof r);
        _exit(k == (ssize_t)sizeof r && r.ok ? 0 : 1);
    }
    close(fd[1]);
    ssize_t k = read(fd[0], res, sizeof *res);
    close(fd[0]);
    int status = 0;
    struct rusage ru;
    if (wait4(pid, &status, 0, &ru) != pid || !WIFEXITED(status) ||
        WEXITSTATUS(status) != 0 || k != (ssize_t)sizeof *res)
        return 1;
    *rss_mb = (double)ru.ru_maxrss / 1024.0;
    /* The child's CPU time includes writing nothing but its own work (the
     * recording was written by the parent); the load of the other users
     * of the machine changes it much less than the wall time. */
    *cpu_s = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* One side once, in this process, on an existing file: for callgrind or
 * perf, which count instructions rather than time. */
static int one_side(const char *side, const char *path, double resolution_hz)
{
    size_t n = 0;
    td_error err;
    if (td_spectrum_welch_segment_for_resolution(RATE_HZ, resolution_hz, &n, &err) != TD_OK) {
        fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
        return 1;
    }
    if (strcmp(side, "none") == 0)
        return 0; /* the start of the program alone (--programs) */
    int library = strcmp(side, "diagnose") == 0 ? 1 : strcmp(side, "diagnose2") == 0 ? 2 : 0;
    if (!library && strcmp(side, "bare") != 0) {
        fprintf(stderr, "bench_welch_bare: --one takes bare, diagnose or diagnose2 (got %s)\n",
                side);
        return 1;
    }
    run_result r = library ? library_stage(path, resolution_hz, library) : bare_welch(path, n);
    if (!r.ok)
        return 1;
    printf("%s: %.3f s, band 3000-7000 Hz %.6g m/s^2, %zu segments\n", side, r.wall_s,
           r.band_rms, r.averages);
    return 0;
}


/* Run argv in a child bound to the CPU this process runs on; its CPU time
 * (user + system) from wait4.  Output goes to /dev/null. */
static int run_program(char *const argv[], double *cpu_s)
{
    fflush(stdout);
    pid_t pid = fork();
    if (pid < 0)
        return 1;
    if (pid == 0) {
        cpu_set_t one;
        CPU_ZERO(&one);
        int cpu = sched_getcpu();
        CPU_SET(cpu >= 0 ? cpu : 0, &one);
        if (sched_setaffinity(0, sizeof one, &one) != 0)
            _exit(126);
        if (freopen("/dev/null", "w", stdout) == NULL || freopen("/dev/null", "w", stderr) == NULL)
            _exit(126);
        execv(argv[0], argv);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    if (wait4(pid, &status, 0, &ru) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        fprintf(stderr, "bench_welch_bare: %s failed (status %d)\n", argv[0],
                WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return 1;
    }
    *cpu_s = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
    return 0;
}

/* The --programs form (see the head of this file). */
static int programs(const char *self, const char *diagnose, double seconds, int repeats)
{
    const char *tmp = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    char path[4096], json[4200], selfbuf[4096], diagbuf[4096];
    snprintf(path, sizeof path, "%s/bench_welch_bare.%ld.wav", tmp, (long)getpid());
    snprintf(json, sizeof json, "%s.json", path);
    snprintf(selfbuf, sizeof selfbuf, "%s", self);
    snprintf(diagbuf, sizeof diagbuf, "%s", diagnose);
    if (write_recording(path, seconds) != 0)
        return 1;
    char res[] = "0.78125", one[] = "--one", bare[] = "bare", none[] = "none", ver[] = "--version",
         reso[] = "--resolution", jsono[] = "--json";
    char *bare_argv[] = {selfbuf, one, bare, path, res, NULL};
    char *diag_argv[] = {diagbuf, reso, res, jsono, json, path, NULL};
    char *bare_start[] = {selfbuf, one, none, path, res, NULL};
    char *diag_start[] = {diagbuf, ver, NULL};
    double ratio[MAX_REPEATS], c[4];
    int rc = 0;
    /* The page cache warmed for both. */
    rc = run_program(bare_argv, &c[0]) || run_program(diag_argv, &c[1]);
    printf("bench_welch_bare --programs: %.0f s float WAV at %.0f Hz, 65536-point segments, "
           "one CPU, %d repeats\n",
           seconds, RATE_HZ, repeats);
    for (int i = 0; i < repeats && rc == 0; i++) {
        char *const *order[4] = {bare_argv, diag_argv, bare_start, diag_start};
        for (int k = 0; k < 4 && rc == 0; k++) {
            int side = (i + k) % 4;
            rc = run_program(order[side], &c[side]);
        }
        if (rc != 0)
            break;
        ratio[i] = c[1] / c[0];
        printf("  run %d: bare loop %.3f s CPU, diagnose %.3f s CPU: %.3f; start alone %.3f / "
               "%.3f s\n",
               i + 1, c[0], c[1], ratio[i], c[2], c[3]);
    }
    if (rc == 0) {
        qsort(ratio, (size_t)repeats, sizeof ratio[0], cmp_double);
        printf("diagnose / bare loop, whole programs on one CPU (goal <= 1.15): CPU min %.3f "
               "median %.3f\n",
               ratio[0], ratio[repeats / 2]);
    }
    unlink(path);
    unlink(json);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc >= 4 && strcmp(argv[1], "--one") == 0)
        return one_side(argv[2], argv[3], argc > 4 ? atof(argv[4]) : 1.0);
    if (argc >= 3 && strcmp(argv[1], "--programs") == 0) {
        int reps = argc > 4 ? atoi(argv[4]) : 5;
        if (reps < 1 || reps > MAX_REPEATS) {
            fprintf(stderr, "bench_welch_bare: --programs repeats must be 1..%d\n", MAX_REPEATS);
            return 1;
        }
        return programs(argv[0], argv[2], argc > 3 ? atof(argv[3]) : 600.0, reps);
    }
    if (argc >= 3 && strcmp(argv[1], "--write") == 0)
        return write_recording(argv[2], argc > 3 ? atof(argv[3]) : 600.0);
    double seconds = argc > 1 ? atof(argv[1]) : 600.0;
    double resolution_hz = argc > 2 ? atof(argv[2]) : 1.0;
    int repeats = argc > 3 ? atoi(argv[3]) : 3;
    if (!(seconds > 0.0) || !(resolution_hz > 0.0) || repeats < 1 || repeats > MAX_REPEATS) {
        fprintf(stderr, "usage: bench_welch_bare [seconds [resolution_hz [repeats 1..%d]]]\n",
                MAX_REPEATS);
        return 1;
    }
    size_t n = 0;
    td_error err;
    if (td_spectrum_welch_segment_for_resolution(RATE_HZ, resolution_hz, &n, &err) != TD_OK) {
        fprintf(stderr, "bench_welch_bare: %s\n", err.msg);
        return 1;
    }
    const char *tmp = getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp";
    char path[4096];
    snprintf(path, sizeof path, "%s/bench_welch_bare.%ld.wav", tmp, (long)getpid());
    if (write_recording(path, seconds) != 0)
        return 1;
    /* Warm the page cache (and the file system's metadata) for both. */
    run_result warm;
    double rss, cpu;
    if (measure(0, path, n, resolution_hz, &warm, &rss, &cpu) != 0) {
        unlink(path);
        return 1;
    }
    printf("bench_welch_bare: %.0f s float WAV at %.0f Hz, %zu-point hann segments, 50 %% "
           "overlap, %d repeats\n",
           seconds, RATE_HZ, n, repeats);
    /* ratio[t][i]: the stage on t + 1 threads over the bare loop, wall;
     * cpu_ratio: the same in CPU time (the one-thread stage only: with two
     * threads the CPU time is the sum over both). */
    double ratio[2][MAX_REPEATS], cpu_ratio[MAX_REPEATS];
    int rc = 0;
    for (int i = 0; i < repeats && rc == 0; i++) {
        run_result b, l[2];
        double rb, rl[2], cb, cl[2];
        /* The order of the three sides rotates from one repeat to the
         * next, so that a drift of the machine's load, or whatever favours
         * the first or the last of a sequence, does not always fall on the
         * same side. */
        for (int k = 0; k < 3 && rc == 0; k++) {
            int side = (i + k) % 3;
            if (side == 0)
                rc = measure(0, path, n, resolution_hz, &b, &rb, &cb);
            else
                rc = measure(side, path, n, resolution_hz, &l[side - 1], &rl[side - 1],
                             &cl[side - 1]);
        }
        if (rc != 0)
            break;
        for (int t = 0; t < 2; t++)
            ratio[t][i] = l[t].wall_s / b.wall_s;
        cpu_ratio[i] = cl[0] / cb;
        printf("  run %d: bare loop %.3f s wall %.3f s CPU (%.1f MB); diagnose stage, 1 thread "
               "%.3f s wall %.3f s CPU (%.1f MB), 2 threads %.3f s wall %.3f s CPU (%.1f MB); "
               "band 3000-7000 Hz %.6g / %.6g / %.6g m/s^2, %zu segments\n",
               i + 1, b.wall_s, cb, rb, l[0].wall_s, cl[0], rl[0], l[1].wall_s, cl[1], rl[1],
               b.band_rms, l[0].band_rms, l[1].band_rms, b.averages);
        /* The library removes each segment's mean and the bare loop does
         * not; a band far from DC must still agree closely, and the two
         * library runs exactly. */
        for (int t = 0; t < 2; t++)
            if (b.averages != l[t].averages ||
                fabs(b.band_rms - l[t].band_rms) > 1e-4 * b.band_rms)
                rc = 1;
        if (l[0].band_rms != l[1].band_rms)
            rc = 1;
        if (rc)
            fprintf(stderr, "bench_welch_bare: the spectra disagree\n");
    }
    if (rc == 0) {
        qsort(ratio[0], (size_t)repeats, sizeof ratio[0][0], cmp_double);
        qsort(ratio[1], (size_t)repeats, sizeof ratio[1][0], cmp_double);
        qsort(cpu_ratio, (size_t)repeats, sizeof cpu_ratio[0], cmp_double);
        printf("diagnose streamed stage / bare libsndfile+FFTW Welch (goal <= 1.3):\n"
               "  1 thread:  wall min %.2f median %.2f, CPU min %.2f median %.2f\n"
               "  2 threads: wall min %.2f median %.2f\n",
               ratio[0][0], ratio[0][repeats / 2], cpu_ratio[0], cpu_ratio[repeats / 2],
               ratio[1][0], ratio[1][repeats / 2]);
    }
    unlink(path);
    return rc;
}
