/* simulate -o DIR: the run's files commit together (turbodiag/rundir.h).
 * After a SIGKILL at any moment, a full disk (a file-size limit) or a
 * SIGTERM, DIR holds the previous run or the new one, never a mix, and no
 * temporary is left in it; a DIR that holds the input or files simulate did
 * not write is refused untouched; SIGTERM ends a run within 0.5 s in the
 * static start, the warm-up and the integration; [simulation] keys that
 * make a run impossible are refused at load.  Everything is written inside
 * one scratch folder per test (td_test_scratch_setup), removed whole afterwards. */
#define _XOPEN_SOURCE 700 /* posix_openpt and the pty calls, with POSIX 2008 */
#include "tdtest.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/error.h"
#include "turbodiag/io.h"
#include "turbodiag/machine.h"
#include "turbodiag/simulate.h"

#define PATH_LEN 4608

/* argv[0] of this test, for the helper mode of main. */
static const char *self_path;

/* The two runs every comparison tells apart: A (0.1 s) and B (0.15 s) of
 * the linear K-60 train, so that every data file differs between them. */
#define RUN_A "--duration-s 0.1 --warmup-s 0"
#define RUN_B "--duration-s 0.15 --warmup-s 0"

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run_sim(const char *args, char **err)
{
    char cmd[3 * PATH_LEN];
    snprintf(cmd, sizeof cmd, "%s %s", td_test_bin("simulate"), args);
    return td_test_run(cmd, NULL, err);
}

/* ---- folder snapshots ---------------------------------------------------- */

typedef struct snap {
    size_t n;
    char *name[64];
    char *data[64];
    size_t len[64];
} snap;

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every entry of dir, sorted, with its bytes (n = 0 when dir is absent). */
static void snap_take(const char *dir, snap *s)
{
    memset(s, 0, sizeof *s);
    DIR *d = opendir(dir);
    if (d == NULL)
        return;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        /* The run folder's marker (src/rundir: the previous run carries it
         * for the instant of the switch, so that a kill -9 there leaves a
         * folder the next run recognises and removes) is not the run's
         * content: the run is the old or the new one around it. */
        if (strcmp(e->d_name, ".turbodiag-run") == 0)
            continue;
        assert_true(s->n < 64);
        s->name[s->n++] = strdup(e->d_name);
    }
    closedir(d);
    qsort(s->name, s->n, sizeof *s->name, cmp_str);
    for (size_t i = 0; i < s->n; i++) {
        char p[PATH_LEN];
        snprintf(p, sizeof p, "%s/%s", dir, s->name[i]);
        s->data[i] = td_test_slurp(p, &s->len[i]);
    }
}

static void snap_free(snap *s)
{
    for (size_t i = 0; i < s->n; i++) {
        free(s->name[i]);
        free(s->data[i]);
    }
    s->n = 0;
}

/* summary.json's written duration, or -1. */
static double snap_duration(const snap *s)
{
    for (size_t i = 0; i < s->n; i++)
        if (strcmp(s->name[i], "summary.json") == 0 && s->data[i] != NULL) {
            json_error_t je;
            json_t *j = json_loads(s->data[i], 0, &je);
            double d = json_real_value(json_object_get(json_object_get(j, "parameters"),
                                                       "duration_s"));
            json_decref(j);
            return d;
        }
    return -1;
}

/* Equal bytes, except a WAV's PEAK chunk timestamp (libsndfile writes the
 * time of writing there: 4 bytes, 12 after "PEAK"). */
static int same_bytes(const char *name, const char *x, const char *y, size_t n)
{
    size_t skip = (size_t)-1;
    const char *dot = strrchr(name, '.');
    if (dot != NULL && strcmp(dot, ".wav") == 0)
        for (size_t i = 0; i + 16 <= n && i < 512; i++)
            if (memcmp(x + i, "PEAK", 4) == 0) {
                skip = i + 12;
                break;
            }
    for (size_t i = 0; i < n; i++)
        if (x[i] != y[i] && !(skip != (size_t)-1 && i >= skip && i < skip + 4))
            return 0;
    return 1;
}

/* Whether s is exactly the run r: the same names and the same bytes in
 * every file, summary.json (which carries the wall time) compared by its
 * duration. */
static int snap_is(const snap *s, const snap *r)
{
    if (s->n != r->n)
        return 0;
    for (size_t i = 0; i < s->n; i++) {
        if (strcmp(s->name[i], r->name[i]) != 0 || s->data[i] == NULL || r->data[i] == NULL)
            return 0;
        if (strcmp(s->name[i], "summary.json") == 0)
            continue;
        if (s->len[i] != r->len[i] || !same_bytes(s->name[i], s->data[i], r->data[i], s->len[i]))
            return 0;
    }
    return snap_duration(s) == snap_duration(r);
}

/* Entries of parent whose name starts with prefix. */
static int count_prefixed(const char *parent, const char *prefix)
{
    DIR *d = opendir(parent);
    int n = 0;
    struct dirent *e;
    while (d != NULL && (e = readdir(d)) != NULL)
        n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
    if (d != NULL)
        closedir(d);
    return n;
}

/* The reference runs A and B, each in a folder of its own under tmp. */
static void make_refs(const char *tmp, snap *a, snap *b)
{
    char args[2 * PATH_LEN], dir[PATH_LEN];
    snprintf(dir, sizeof dir, "%s/ref-a", tmp);
    snprintf(args, sizeof args, RUN_A " -o %s fixtures/k60.ini", dir);
    assert_int_equal(run_sim(args, NULL), 0);
    snap_take(dir, a);
    snprintf(dir, sizeof dir, "%s/ref-b", tmp);
    snprintf(args, sizeof args, RUN_B " -o %s fixtures/k60.ini", dir);
    assert_int_equal(run_sim(args, NULL), 0);
    snap_take(dir, b);
    assert_true(a->n >= 4);
    assert_false(snap_is(a, b));
}

static pid_t spawn_sim(const char *extra, const char *dir, const char *log, rlim_t fsize)
{
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        if (freopen(log, "w", stderr) == NULL)
            _exit(126);
        if (fsize > 0) {
            /* Writes beyond the limit fail with EFBIG instead of killing
             * the process, as a full disk fails them with ENOSPC. */
            signal(SIGXFSZ, SIG_IGN);
            struct rlimit rl = {fsize, fsize};
            if (setrlimit(RLIMIT_FSIZE, &rl) != 0)
                _exit(125);
        }
        char cmd[3 * PATH_LEN];
        snprintf(cmd, sizeof cmd, "exec %s %s -o '%s' fixtures/k60.ini", td_test_bin("simulate"),
                 extra, dir);
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    return pid;
}

/* The temporary folder a run is writing beside dir, if any: its path. */
static int find_tmp(const char *tmp, char *out, size_t n)
{
    DIR *d = opendir(tmp);
    struct dirent *e;
    int found = 0;
    while (d != NULL && (e = readdir(d)) != NULL)
        if (strncmp(e->d_name, "out.tmp.", 8) == 0 && strlen(e->d_name) == 14) {
            snprintf(out, n, "%s/%s", tmp, e->d_name);
            found = 1;
        }
    if (d != NULL)
        closedir(d);
    return found;
}

/* SIGKILL at many moments of a run that replaces A by B: the whole run at
 * even fractions, and the commit itself (as soon as the manifest appears
 * in the temporary folder, then a little later each time).  After each,
 * DIR is A or B, file for file, and holds nothing else; the next run
 * clears the temporary the killed one left beside DIR. */
static void sigkill_at_any_moment_leaves_old_or_new(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN], log[PATH_LEN], args[2 * PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snap a, b, now;
    make_refs(tmp, &a, &b);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    snprintf(log, sizeof log, "%s/log", tmp);
    snprintf(args, sizeof args, RUN_A " -o %s fixtures/k60.ini", dir);
    double w0 = mono_s();
    assert_int_equal(run_sim(args, NULL), 0);
    double wall = mono_s() - w0;
    int saw_a = 0, saw_b = 0, in_commit = 0;
    const int n_even = 10, n_commit = 12;
    for (int i = 0; i < n_even + n_commit; i++) {
        pid_t pid = spawn_sim(RUN_B, dir, log, 0);
        if (i < n_even) {
            struct timespec ts = {0, (long)(1e9 * wall * 1.2 * i / n_even)};
            while (ts.tv_nsec >= 1000000000L) {
                ts.tv_sec++;
                ts.tv_nsec -= 1000000000L;
            }
            nanosleep(&ts, NULL);
        } else {
            /* Wait for the commit to begin: the manifest is its first
             * file; then kill after 0, 50, 100, ... us. */
            char t[PATH_LEN], man[PATH_LEN + 32];
            double until = mono_s() + 30.0;
            int seen = 0;
            while (!seen && mono_s() < until) {
                if (find_tmp(tmp, t, sizeof t)) {
                    snprintf(man, sizeof man, "%s/manifest.txt", t);
                    seen = access(man, F_OK) == 0;
                }
                if (waitpid(pid, NULL, WNOHANG) == pid) {
                    pid = -1;
                    break;
                }
            }
            if (pid < 0)
                continue; /* finished before it was seen: nothing to kill */
            in_commit += seen;
            struct timespec ts = {0, 50000L * (i - n_even)};
            nanosleep(&ts, NULL);
        }
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
        snap_take(dir, &now);
        int is_a = snap_is(&now, &a), is_b = snap_is(&now, &b);
        if (!is_a && !is_b)
            fprintf(stderr, "kill %d: DIR is neither run (%zu entries)\n", i, now.n);
        assert_true(is_a || is_b);
        saw_a += is_a;
        saw_b += is_b;
        snap_free(&now);
        assert_true(count_prefixed(tmp, "out.tmp.") <= 1);
        /* Back to A for the next kill. */
        if (is_b)
            assert_int_equal(run_sim(args, NULL), 0);
    }
    fprintf(stderr, "sigkill: %d kills left the previous run, %d the new one, %d in the commit\n",
            saw_a, saw_b, in_commit);
    assert_true(saw_a > 0);
    assert_true(in_commit > 0);
    /* A complete run clears what the killed ones left beside DIR. */
    snprintf(args, sizeof args, RUN_B " -o %s fixtures/k60.ini", dir);
    assert_int_equal(run_sim(args, NULL), 0);
    snap_take(dir, &now);
    assert_true(snap_is(&now, &b));
    snap_free(&now);
    assert_int_equal(count_prefixed(tmp, "out.tmp."), 0);
    assert_int_equal(count_prefixed(tmp, "out.new."), 0);
    snap_free(&a);
    snap_free(&b);
}

/* Out of space (a file-size limit, so write fails with EFBIG as a full
 * disk fails it with ENOSPC) at several sizes, so at several points of the
 * run (the limit is met first by sensors.csv, the largest file): exit 3
 * with the reason and the final file name, DIR still the previous run, no
 * temporary anywhere. */
static void full_disk_leaves_the_previous_run(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN], log[PATH_LEN], args[2 * PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snap a, b, now;
    make_refs(tmp, &a, &b);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    snprintf(log, sizeof log, "%s/log", tmp);
    snprintf(args, sizeof args, RUN_A " -o %s fixtures/k60.ini", dir);
    assert_int_equal(run_sim(args, NULL), 0);
    /* Run B's sensors.csv grows to 1.4 MB. */
    static const rlim_t limits[] = {2000, 20000, 100000, 1000000};
    for (size_t i = 0; i < sizeof limits / sizeof limits[0]; i++) {
        pid_t pid = spawn_sim(RUN_B, dir, log, limits[i]);
        int status = 0;
        waitpid(pid, &status, 0);
        assert_true(WIFEXITED(status));
        char *msg = td_test_slurp(log, NULL);
        if (WEXITSTATUS(status) != td_error_exit_code(TD_EIO))
            fprintf(stderr, "limit %lu: exit %d: %s\n", (unsigned long)limits[i],
                    WEXITSTATUS(status), msg);
        assert_int_equal(WEXITSTATUS(status), td_error_exit_code(TD_EIO));
        assert_non_null(strstr(msg, strerror(EFBIG)));
        assert_null(strstr(msg, "No Error"));
        assert_null(strstr(msg, ".tmp."));  /* names DIR/FILE, not the temporary */
        assert_non_null(strstr(msg, dir));
        free(msg);
        snap_take(dir, &now);
        assert_true(snap_is(&now, &a));
        snap_free(&now);
        assert_int_equal(count_prefixed(tmp, "out.tmp."), 0);
    }
    snap_free(&a);
    snap_free(&b);
}

/* The WAV writer on a full disk: libsndfile reports a short write of its
 * virtual I/O as "No Error."; the message must carry the system's reason.
 * In a child with a 64 kB file-size limit (SIGXFSZ ignored: EFBIG). */
static void wav_write_failure_gives_the_reason(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], path[PATH_LEN], log[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(path, sizeof path, "%s/big.wav", tmp);
    snprintf(log, sizeof log, "%s/msg", tmp);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit rl = {65536, 65536};
        if (setrlimit(RLIMIT_FSIZE, &rl) != 0)
            _exit(125);
        size_t n = 200000; /* 800 kB of float samples */
        double *x = calloc(n, sizeof *x);
        if (x == NULL)
            _exit(124);
        td_error err;
        td_status st = td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, 51200, 1, x, n,
                                           &err);
        free(x);
        FILE *f = fopen(log, "w");
        if (f == NULL)
            _exit(123);
        fputs(err.msg, f);
        fclose(f);
        _exit(st == TD_EIO ? 0 : 1);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    char *msg = td_test_slurp(log, NULL);
    fprintf(stderr, "WAV on a full disk: %s\n", msg ? msg : "(none)");
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
    assert_non_null(strstr(msg, strerror(EFBIG)));
    assert_null(strstr(msg, "No Error"));
    free(msg);
    unlink(log);
    assert_int_equal(td_test_count_files(tmp), 0); /* the temporary is gone */
}

/* SIGTERM after `delay_s` to a run: exit 8 within 0.5 s (a bound on the
 * signal path: every step and Newton iteration reads the flag), the
 * message names the phase, and nothing is left in or beside DIR. */
static void sigterm_in_phase(const char *extra, double delay_s, const char *phase)
{
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN], log[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    snprintf(log, sizeof log, "%s/log", tmp);
    pid_t pid = spawn_sim(extra, dir, log, 0);
    struct timespec ts = {(time_t)delay_s, (long)(1e9 * (delay_s - (double)(time_t)delay_s))};
    nanosleep(&ts, NULL);
    double t_kill = mono_s();
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
    double took = mono_s() - t_kill;
    char *msg = td_test_slurp(log, NULL);
    fprintf(stderr, "SIGTERM in the %s: exit after %.3f s: %s", phase, took, msg);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), td_error_exit_code(TD_EINTERRUPT));
    assert_true(took < td_test_signal_bound_s());
    char want[64];
    snprintf(want, sizeof want, "interrupted during the %s", phase);
    assert_non_null(strstr(msg, want));
    assert_null(strchr(msg, '\r'));        /* no progress line off a terminal */
    assert_null(strstr(msg, "s simulated"));
    free(msg);
    assert_int_equal(access(dir, F_OK), -1);
    unlink(log);
    assert_int_equal(count_prefixed(tmp, "out"), 0);
}

static void sigterm_in_warmup_exits_8_fast(void **state)
{
    (void)state;
    sigterm_in_phase("--warmup-s 60 --duration-s 0.1", 0.6, "warm-up");
}

static void sigterm_in_integration_exits_8_fast(void **state)
{
    (void)state;
    /* Past the progress display's 1 s delay: stderr is a file here, so no
     * progress line may appear in it (checked in sigterm_in_phase). */
    sigterm_in_phase("--warmup-s 0 --duration-s 60", 1.3, "integration");
}

/* The static start of the toothed train takes milliseconds, too short to
 * aim a signal at; a SIGTERM that is already pending when simulate starts
 * (sent while blocked, kept through exec) is taken as soon as the handler
 * is installed, and the first check that reads the flag is the static
 * solver's first Newton iteration. */
static void sigterm_in_static_start_exits_8_fast(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN], log[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    snprintf(log, sizeof log, "%s/log", tmp);
    static const char *const fixtures[] = {"fixtures/k60.ini",
                                           "fixtures/k60-twc-healthy-40mw.ini"};
    for (int f = 0; f < 2; f++) {
        double t_start = mono_s();
        pid_t pid = fork();
        assert_true(pid >= 0);
        if (pid == 0) {
            if (freopen(log, "w", stderr) == NULL)
                _exit(126);
            /* Through this binary's own helper mode (see main): a process
             * forked under valgrind keeps blocked and pending signals in
             * valgrind's emulation, which exec does not carry over. */
            setenv("TD_TEST_PENDING_SIGTERM", "1", 1);
            execl(self_path, self_path, td_test_bin("simulate"), "-o", dir, fixtures[f],
                  (char *)NULL);
            _exit(127);
        }
        int status = 0;
        waitpid(pid, &status, 0);
        double took = mono_s() - t_start;
        char *msg = td_test_slurp(log, NULL);
        fprintf(stderr, "pending SIGTERM, %s: exit after %.3f s: %s", fixtures[f], took, msg);
        assert_true(WIFEXITED(status));
        assert_int_equal(WEXITSTATUS(status), td_error_exit_code(TD_EINTERRUPT));
        assert_true(took < td_test_signal_bound_s());
        assert_non_null(strstr(msg, "interrupted during the static start"));
        free(msg);
        assert_int_equal(access(dir, F_OK), -1);
        assert_int_equal(count_prefixed(tmp, "out"), 0);
    }
    unlink(log);
}

/* The library's side of it: a flag raised from the progress callback at
 * the first report of the static start stops the run there, with
 * TD_EINTERRUPT, before any warm-up step, and leaves no folder. */
typedef struct phase_probe {
    volatile sig_atomic_t flag;
    int max_phase;
    int calls;
} phase_probe;

static void raise_in_static(void *user, const td_simulate_progress *p)
{
    phase_probe *pp = user;
    pp->calls++;
    if ((int)p->phase > pp->max_phase)
        pp->max_phase = (int)p->phase;
    if (p->phase == TD_SIMULATE_STATIC)
        pp->flag = 1;
}

static void library_run_stops_in_static_start(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60-twc-healthy-40mw.ini", NULL, 0, &err);
    assert_non_null(m);
    phase_probe pp = {0, -1, 0};
    td_simulate_opts opts = {.out_dir = dir,
                             .cancel = &pp.flag,
                             .progress = raise_in_static,
                             .progress_user = &pp};
    assert_int_equal(td_simulate_run(m, &opts, NULL, &err), TD_EINTERRUPT);
    assert_non_null(strstr(err.msg, "interrupted during the static start"));
    assert_int_equal(pp.max_phase, TD_SIMULATE_STATIC);
    assert_int_equal(access(dir, F_OK), -1);
    assert_int_equal(count_prefixed(tmp, "out"), 0);
    td_machine_free(m);
}

/* CPU time of a running child (utime + stime from /proc/PID/stat), in
 * seconds; 0 when it cannot be read. */
static double child_cpu_s(pid_t pid)
{
    char path[64], buf[1024];
    snprintf(path, sizeof path, "/proc/%ld/stat", (long)pid);
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return 0.0;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = '\0';
    /* Fields after the command name in parentheses, which may hold spaces:
     * state is field 3, utime 14, stime 15. */
    const char *p = strrchr(buf, ')');
    if (p == NULL)
        return 0.0;
    unsigned long long ut = 0, st = 0;
    if (sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &ut, &st) != 2)
        return 0.0;
    return (double)(ut + st) / (double)sysconf(_SC_CLK_TCK);
}

/* --modal and --campbell: SIGTERM during the eigenvalue solves (a single
 * LAPACK call of about a second on the toothed train, which nothing can
 * poll inside) ends the job at once with exit 8: no file of it exists
 * before it starts writing, so there is nothing to remove. */
static void sigterm_in_modal_jobs_exits_8_fast(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], out[PATH_LEN], log[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(log, sizeof log, "%s/log", tmp);
    for (int job = 0; job < 2; job++) {
        snprintf(out, sizeof out, "%s/%s", tmp, job == 0 ? "modes.json" : "campbell.csv");
        pid_t pid = fork();
        assert_true(pid >= 0);
        if (pid == 0) {
            if (freopen(log, "w", stderr) == NULL)
                _exit(126);
            if (job == 0)
                execl(td_test_bin("simulate"), "simulate", "--modal", "--json", out,
                      "fixtures/k60-twc-healthy-40mw.ini", (char *)NULL);
            else
                execl(td_test_bin("simulate"), "simulate", "--campbell", "0:4000:50", "--csv",
                      out, "fixtures/k60-twc-healthy-40mw.ini", (char *)NULL);
            _exit(127);
        }
        /* Into the solve: the job's CPU time (utime + stime of
         * /proc/PID/stat) past what reading the machine and assembling
         * the model take (about 0.05 s of the 0.35 s of --modal on this
         * train, one OpenBLAS thread), not a fixed sleep, which a faster
         * build outlasted (the job ended before its signal). */
        double w0 = mono_s();
        while (child_cpu_s(pid) < 0.1 && mono_s() - w0 < 10.0) {
            struct timespec ts = {0, 2000000L};
            nanosleep(&ts, NULL);
        }
        double t_kill = mono_s();
        kill(pid, SIGTERM);
        int status = 0;
        waitpid(pid, &status, 0);
        double took = mono_s() - t_kill;
        fprintf(stderr, "SIGTERM in %s: exit after %.3f s\n", job == 0 ? "--modal" : "--campbell",
                took);
        assert_true(WIFEXITED(status));
        assert_int_equal(WEXITSTATUS(status), td_error_exit_code(TD_EINTERRUPT));
        assert_true(took < td_test_signal_bound_s());
        unlink(log);
        assert_int_equal(td_test_count_files(tmp), 0);
    }
}

/* On a terminal (a pseudo-terminal here) a run longer than a second shows
 * its progress line: phase, simulated seconds, rate and time left. */
static void progress_on_a_terminal(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    assert_true(master >= 0);
    assert_int_equal(grantpt(master), 0);
    assert_int_equal(unlockpt(master), 0);
    char slave_name[256];
    snprintf(slave_name, sizeof slave_name, "%s", ptsname(master));
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        int sl = open(slave_name, O_RDWR | O_NOCTTY);
        if (sl < 0 || dup2(sl, STDERR_FILENO) < 0)
            _exit(126);
        close(sl);
        close(master);
        execl(td_test_bin("simulate"), "simulate", "--warmup-s", "0", "--duration-s", "60", "-o",
              dir, "fixtures/k60.ini", (char *)NULL);
        _exit(127);
    }
    /* Read what it prints for 1.8 s (the line appears after 1 s). */
    char buf[65536];
    size_t got = 0;
    fcntl(master, F_SETFL, O_NONBLOCK);
    double until = mono_s() + 1.8;
    while (mono_s() < until && got + 1 < sizeof buf) {
        ssize_t r = read(master, buf + got, sizeof buf - 1 - got);
        if (r > 0)
            got += (size_t)r;
        else {
            struct timespec ts = {0, 10000000L};
            nanosleep(&ts, NULL);
        }
    }
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
    ssize_t r;
    while (got + 1 < sizeof buf && (r = read(master, buf + got, sizeof buf - 1 - got)) > 0)
        got += (size_t)r;
    close(master);
    buf[got] = '\0';
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), td_error_exit_code(TD_EINTERRUPT));
    assert_non_null(strstr(buf, "\rsimulate: integration: "));
    assert_non_null(strstr(buf, " of 60 s simulated, "));
    assert_non_null(strstr(buf, " s/s, "));
    assert_non_null(strstr(buf, " s left"));
    assert_int_equal(access(dir, F_OK), -1);
    assert_int_equal(count_prefixed(tmp, "out"), 0);
}

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

/* -o onto a folder that holds the input (by name, or a hard link to it),
 * onto the input itself, or onto a folder with a file simulate did not
 * write: exit 2 before any computing, the message names the file, and the
 * input and the folder stay byte-identical. */
static void output_folder_with_input_or_foreign_files_is_refused(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], d[PATH_LEN], ini[PATH_LEN + 16], hl[PATH_LEN + 16];
    char args[3 * PATH_LEN], note[PATH_LEN + 16], *err = NULL;
    snprintf(tmp, sizeof tmp, "%s", t0);
    size_t n0;
    char *orig = td_test_slurp("fixtures/k60.ini", &n0);
    assert_non_null(orig);
    snap before, after;

    /* The input inside DIR (simulate -o fixtures fixtures/k60.ini). */
    snprintf(d, sizeof d, "%s/in", tmp);
    assert_int_equal(mkdir(d, 0777), 0);
    snprintf(ini, sizeof ini, "%s/k60.ini", d);
    write_file(ini, orig);
    snap_take(d, &before);
    snprintf(args, sizeof args, RUN_A " -o '%s' '%s'", d, ini);
    assert_int_equal(run_sim(args, &err), td_error_exit_code(TD_EINVAL));
    assert_non_null(strstr(err, "holds the input"));
    assert_non_null(strstr(err, "k60.ini"));
    free(err);
    snap_take(d, &after);
    assert_true(snap_is(&after, &before) && after.n == 1);
    assert_int_equal(after.len[0], n0);
    assert_memory_equal(after.data[0], orig, n0);
    snap_free(&after);

    /* The same through a trailing slash and a relative-looking path. */
    snprintf(args, sizeof args, RUN_A " -o '%s/' '%s'", d, ini);
    assert_int_equal(run_sim(args, NULL), td_error_exit_code(TD_EINVAL));

    /* The input given as DIR. */
    snprintf(args, sizeof args, RUN_A " -o '%s' '%s'", ini, ini);
    assert_int_equal(run_sim(args, &err), td_error_exit_code(TD_EINVAL));
    assert_non_null(strstr(err, "is the input"));
    free(err);
    snap_take(d, &after);
    assert_true(snap_is(&after, &before));
    snap_free(&after);
    snap_free(&before);

    /* A hard link to the input, under another name, in DIR. */
    snprintf(d, sizeof d, "%s/hard", tmp);
    assert_int_equal(mkdir(d, 0777), 0);
    snprintf(hl, sizeof hl, "%s/other-name.txt", d);
    assert_int_equal(link(ini, hl), 0);
    snprintf(args, sizeof args, RUN_A " -o '%s' '%s'", d, ini);
    assert_int_equal(run_sim(args, &err), td_error_exit_code(TD_EINVAL));
    assert_non_null(strstr(err, "holds the input"));
    assert_non_null(strstr(err, "other-name.txt"));
    free(err);
    assert_int_equal(td_test_count_files(d), 1);

    /* A user's file in DIR, then a previous run plus a user's file. */
    snprintf(d, sizeof d, "%s/mine", tmp);
    assert_int_equal(mkdir(d, 0777), 0);
    snprintf(note, sizeof note, "%s/notes.txt", d);
    write_file(note, "my notes\n");
    snap_take(d, &before);
    snprintf(args, sizeof args, RUN_A " -o '%s' fixtures/k60.ini", d);
    assert_int_equal(run_sim(args, &err), td_error_exit_code(TD_EINVAL));
    assert_non_null(strstr(err, "did not write (notes.txt)"));
    free(err);
    snap_take(d, &after);
    assert_true(snap_is(&after, &before));
    snap_free(&after);
    snap_free(&before);
    unlink(note);
    assert_int_equal(run_sim(args, NULL), 0); /* empty now: accepted */
    write_file(note, "my notes\n");
    snap_take(d, &before);
    assert_int_equal(run_sim(args, &err), td_error_exit_code(TD_EINVAL));
    assert_non_null(strstr(err, "notes.txt"));
    free(err);
    snap_take(d, &after);
    assert_true(snap_is(&after, &before));
    snap_free(&after);
    snap_free(&before);

    size_t n1;
    char *now = td_test_slurp(ini, &n1);
    assert_int_equal(n1, n0);
    assert_memory_equal(now, orig, n0);
    free(now);
    free(orig);
    /* No refusal left anything beside the folders. */
    assert_int_equal(count_prefixed(tmp, "in."), 0);
    assert_int_equal(count_prefixed(tmp, "hard."), 0);
    assert_int_equal(count_prefixed(tmp, "mine."), 0);
}

/* A previous run is replaced as a whole: files only it had (the coupling
 * tables of a toothed train) go, the folder keeps its mode, and a symlink
 * given as DIR stays a link to the replaced folder. */
static void previous_run_is_replaced_whole(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], real[PATH_LEN], lnk[PATH_LEN], args[2 * PATH_LEN], p[PATH_LEN + 32];
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(real, sizeof real, "%s/real", tmp);
    snprintf(lnk, sizeof lnk, "%s/link", tmp);
    assert_int_equal(mkdir(real, 0750), 0);
    assert_int_equal(chmod(real, 0750), 0);
    assert_int_equal(symlink("real", lnk), 0);
    snprintf(args, sizeof args,
             "--duration-s 0.02 --warmup-s 0 -o '%s' fixtures/k60-twc-healthy-40mw.ini", lnk);
    assert_int_equal(run_sim(args, NULL), 0);
    snprintf(p, sizeof p, "%s/coupling.csv", real);
    assert_int_equal(access(p, F_OK), 0);
    snprintf(args, sizeof args, RUN_A " -o '%s' fixtures/k60.ini", lnk);
    assert_int_equal(run_sim(args, NULL), 0);
    assert_int_equal(access(p, F_OK), -1);
    snprintf(p, sizeof p, "%s/sensors.csv", real);
    assert_int_equal(access(p, F_OK), 0);
    struct stat sb;
    assert_int_equal(lstat(lnk, &sb), 0);
    assert_true(S_ISLNK(sb.st_mode));
    assert_int_equal(stat(real, &sb), 0);
    assert_int_equal(sb.st_mode & 07777, 0750);
    assert_int_equal(count_prefixed(tmp, "real."), 0);
}

/* A run killed while it wrote its manifest leaves, in its folder beside
 * DIR, its files and the manifest's temporary (the manifest is renamed into
 * place only when complete, so a short list never stands as the manifest):
 * the next run removes that folder whole.  A stale folder whose complete
 * manifest does not list one of its files is left, with that file. */
static void stale_folder_killed_in_its_manifest_is_removed(void **state)
{
    (void)state;
    const char *tmp = td_test_scratch_dir();
    char out[PATH_LEN], stale[PATH_LEN], other[PATH_LEN], p[PATH_LEN + 64], args[2 * PATH_LEN];
    snprintf(out, sizeof out, "%s/out", tmp);
    snprintf(stale, sizeof stale, "%s/out.tmp.AbC123", tmp);
    snprintf(other, sizeof other, "%s/out.tmp.XyZ789", tmp);
    const char *dirs[2] = {stale, other};
    const char *manifest[2] = {"manifest.txt.tmp", "manifest.txt"};
    for (int k = 0; k < 2; k++) {
        assert_int_equal(mkdir(dirs[k], 0755), 0);
        snprintf(p, sizeof p, "%s/%s", dirs[k], manifest[k]);
        FILE *f = fopen(p, "w");
        assert_non_null(f);
        fputs("# Files written by one run of turbodiag's simulate.\nsensors.csv\n", f);
        assert_int_equal(fclose(f), 0);
        /* What a run writes into its temporary folder first: the marker
         * naming the folder's own device and inode (a folder is never
         * recognised by its name, issue 24). */
        struct stat sb;
        assert_int_equal(stat(dirs[k], &sb), 0);
        snprintf(p, sizeof p, "%s/.turbodiag-run", dirs[k]);
        f = fopen(p, "w");
        assert_non_null(f);
        fprintf(f, "turbodiag simulate run folder\nfolder %llu:%llu\n",
                (unsigned long long)sb.st_dev, (unsigned long long)sb.st_ino);
        assert_int_equal(fclose(f), 0);
        const char *files[2] = {"sensors.csv", k == 0 ? "summary.json" : "notes.txt"};
        for (int j = 0; j < 2; j++) {
            snprintf(p, sizeof p, "%s/%s", dirs[k], files[j]);
            f = fopen(p, "w");
            assert_non_null(f);
            fputs("x\n", f);
            assert_int_equal(fclose(f), 0);
        }
    }
    snprintf(args, sizeof args, RUN_A " -o '%s' fixtures/k60.ini", out);
    assert_int_equal(run_sim(args, NULL), 0);
    assert_int_equal(access(stale, F_OK), -1);
    snprintf(p, sizeof p, "%s/notes.txt", other);
    assert_int_equal(access(p, F_OK), 0);
    assert_int_equal(count_prefixed(tmp, "out.tmp."), 1);
    snprintf(p, sizeof p, "%s/manifest.txt.tmp", out);
    assert_int_equal(access(p, F_OK), -1);
    snprintf(p, sizeof p, "%s/manifest.txt", out);
    assert_int_equal(access(p, F_OK), 0);
}

/* [simulation] values that make the run impossible: refused at load with
 * the option or file:line and the valid range, before any folder is made. */
static void impossible_simulation_keys_refused_at_load(void **state)
{
    (void)state;
    const char *t0 = td_test_scratch_dir();
    char tmp[PATH_LEN], dir[PATH_LEN], args[3 * PATH_LEN], ini[PATH_LEN + 16], *err = NULL;
    snprintf(tmp, sizeof tmp, "%s", t0);
    snprintf(dir, sizeof dir, "%s/out", tmp);
    const int data = td_error_exit_code(TD_ERANGE);
    struct {
        const char *set, *want1, *want2;
    } cases[] = {
        /* libsamplerate converts at most 256:1 (1e5 Hz steps -> 391 Hz). */
        {"simulation.output_rate_hz=1", "--set simulation.output_rate_hz=1: ",
         "from 391 to 100000 Hz"},
        {"simulation.output_rate_hz=1000.5", "--set simulation.output_rate_hz=1000.5: ",
         "whole number of hertz"},
        {"simulation.output_rate_hz=2e5", "--set simulation.output_rate_hz=2e5: ",
         "exceeds the integration rate"},
        {"simulation.dt_s=1e-300", "--set simulation.dt_s=1e-300: ", "at most 2^53"},
        {"simulation.dt_s=1e-12", "--set simulation.dt_s=1e-12: ", "give dt_s >= 1.8"},
        {"simulation.duration_s=1e300", "--set simulation.duration_s=1e300: ", "at most 2^53"},
        {"simulation.warmup_s=1e300", "--set simulation.warmup_s=1e300: ", "at most 2^53"},
        {"simulation.newton_tol=1e-20", "--set simulation.newton_tol=1e-20: ", ">= 2.22e-16"},
        {"simulation.duration_s=1.5e-5", "--set simulation.duration_s=1.5e-5: ",
         "shorter than one output sample"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(args, sizeof args, "--set '%s' -o '%s' fixtures/k60.ini", cases[i].set, dir);
        int rc = run_sim(args, &err);
        if (rc != data || strstr(err, cases[i].want1) == NULL ||
            strstr(err, cases[i].want2) == NULL)
            fprintf(stderr, "%s: exit %d: %s", cases[i].set, rc, err);
        assert_int_equal(rc, data);
        assert_non_null(strstr(err, cases[i].want1));
        assert_non_null(strstr(err, cases[i].want2));
        assert_null(strstr(err, "simulate: simulate:"));
        free(err);
        assert_int_equal(access(dir, F_OK), -1);
    }
    /* In the file: its line. */
    size_t n;
    char *text = td_test_slurp("fixtures/k60.ini", &n);
    assert_non_null(text);
    char *at = strstr(text, "output_rate_hz = 51200");
    assert_non_null(at);
    int line = 1;
    for (const char *c = text; c < at; c++)
        line += *c == '\n';
    memcpy(at, "output_rate_hz = 00010", 22);
    snprintf(ini, sizeof ini, "%s/slow.ini", tmp);
    write_file(ini, text);
    free(text);
    snprintf(args, sizeof args, "-o '%s' '%s'", dir, ini);
    assert_int_equal(run_sim(args, &err), data);
    char want[PATH_LEN + 64];
    snprintf(want, sizeof want, "slow.ini:%d: simulation output_rate_hz 10 is below 1/256", line);
    assert_non_null(strstr(err, want));
    free(err);
    unlink(ini);
    assert_int_equal(td_test_count_files(tmp), 0);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test_setup_teardown(sigkill_at_any_moment_leaves_old_or_new, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(full_disk_leaves_the_previous_run, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(wav_write_failure_gives_the_reason, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(sigterm_in_warmup_exits_8_fast, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(sigterm_in_integration_exits_8_fast, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(sigterm_in_static_start_exits_8_fast, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(library_run_stops_in_static_start, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(sigterm_in_modal_jobs_exits_8_fast, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(progress_on_a_terminal, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(output_folder_with_input_or_foreign_files_is_refused, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(previous_run_is_replaced_whole, td_test_scratch_setup, td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(stale_folder_killed_in_its_manifest_is_removed, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(impossible_simulation_keys_refused_at_load, td_test_scratch_setup, td_test_scratch_teardown),
};

/* With TD_TEST_PENDING_SIGTERM set, this binary is a helper: it blocks
 * SIGTERM, sends it to itself (so it is pending) and executes argv[1..]
 * with it still blocked and pending, as exec keeps both. */
int main(int argc, char **argv)
{
    self_path = argv[0];
    if (getenv("TD_TEST_PENDING_SIGTERM") != NULL && argc >= 2) {
        sigset_t set;
        sigemptyset(&set);
        sigaddset(&set, SIGTERM);
        sigprocmask(SIG_BLOCK, &set, NULL);
        kill(getpid(), SIGTERM);
        unsetenv("TD_TEST_PENDING_SIGTERM");
        execv(argv[1], argv + 1);
        return 127;
    }
    return td_test_main("simulate_commit", tests, sizeof tests / sizeof tests[0]);
}
