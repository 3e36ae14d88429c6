/* diagnose watch: recordings dropped into a watched folder by four writers
 * at once (written in one go, slowly in several writes, or renamed in) are
 * each diagnosed exactly once, also across a kill -9 of the watcher and a
 * restart; the catch-up on start; SIGTERM finishes the recording in hand
 * and exits 8; SIGHUP rereads --config; the error paths.  No timing is
 * asserted: every wait polls for a condition with a generous bound. */
#define _GNU_SOURCE /* prctl */
#include "tdtest.h"

#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <math.h>
#include <signal.h>
#include <stdbool.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/io.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define TURBINE "--speed-rpm 3000 --packets 80"
#define N_REC 200
#define N_WRITERS 4
/* The bound of every wait: far above what the work takes on a busy
 * machine (seconds), so that only a watcher that never gets there fails. */
#define WAIT_S 240.0

/* A 1 s recording at 25.6 kHz, a mesh tone and noise from seed: every
 * seed gives other bytes, so another content id. */
static void write_rec(const char *path, uint64_t seed)
{
    size_t n = 25600;
    double *x = malloc(n * sizeof *x);
    assert_non_null(x);
    td_test_rng rng = {seed * 0x9E3779B97F4A7C15ull + 1};
    for (size_t i = 0; i < n; i++) {
        double t = (double)i / 25600.0;
        x[i] = 0.3 * sin(2 * M_PI * 4000.0 * t) + 0.05 * sin(2 * M_PI * 50.0 * t) +
               0.01 * (td_test_uniform(&rng) - 0.5);
    }
    td_error err;
    assert_int_equal(td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, 25600.0, 1, x, n,
                                            &err),
                     TD_OK);
    free(x);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void pause_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR)
        ;
}

/* Recordings in the history, and distinct content ids among them (-1 when
 * it cannot be read yet). */
static long history_count(const char *db, long *distinct)
{
    if (access(db, F_OK) != 0)
        return -1;
    sqlite3 *h = NULL;
    long n = -1;
    if (sqlite3_open_v2(db, &h, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK) {
        sqlite3_busy_timeout(h, 10000);
        sqlite3_stmt *s = NULL;
        if (sqlite3_prepare_v2(h, "SELECT count(*), count(DISTINCT content_id) FROM recordings",
                               -1, &s, NULL) == SQLITE_OK &&
            sqlite3_step(s) == SQLITE_ROW) {
            n = (long)sqlite3_column_int64(s, 0);
            if (distinct != NULL)
                *distinct = (long)sqlite3_column_int64(s, 1);
        }
        sqlite3_finalize(s);
    }
    sqlite3_close(h);
    return n;
}

/* The machine stored for the recording whose path ends in name. */
static void history_machine(const char *db, const char *name, char *out, size_t n)
{
    sqlite3 *h = NULL;
    out[0] = '\0';
    assert_int_equal(sqlite3_open_v2(db, &h, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *s = NULL;
    assert_int_equal(sqlite3_prepare_v2(h, "SELECT machine FROM recordings WHERE path LIKE ?1",
                                        -1, &s, NULL),
                     SQLITE_OK);
    char pat[300];
    snprintf(pat, sizeof pat, "%%/%s", name);
    sqlite3_bind_text(s, 1, pat, -1, SQLITE_TRANSIENT);
    if (sqlite3_step(s) == SQLITE_ROW)
        snprintf(out, n, "%s", (const char *)sqlite3_column_text(s, 0));
    sqlite3_finalize(s);
    sqlite3_close(h);
}

static long count_lines(const char *path)
{
    size_t len = 0;
    char *t = td_test_slurp(path, &len);
    if (t == NULL)
        return 0;
    long n = 0;
    for (size_t i = 0; i < len; i++)
        n += t[i] == '\n';
    free(t);
    return n;
}

/* The stderr log of the watcher started last, printed when a wait fails. */
static char last_errlog[4400];

/* Start `diagnose watch ARGS`, its stderr appended to errlog; its pid. */
static pid_t start_watch(const char *args, const char *errlog)
{
    snprintf(last_errlog, sizeof last_errlog, "%s", errlog);
    char cmd[8000];
    snprintf(cmd, sizeof cmd, "exec %s watch %s >/dev/null 2>>%s", td_test_bin("diagnose"), args,
             errlog);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    return pid;
}

/* The exit status of pid, waited for up to WAIT_S (-1: it did not end). */
static int wait_exit(pid_t pid)
{
    double t0 = now_s();
    int ws = 0;
    while (now_s() - t0 < WAIT_S) {
        pid_t r = waitpid(pid, &ws, WNOHANG);
        if (r == pid)
            return WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws);
        pause_ms(20);
    }
    kill(pid, SIGKILL);
    waitpid(pid, &ws, 0);
    return -1;
}

/* SIGTERM, and the watcher's exit 8 after it. */
static void stop_watch(pid_t w)
{
    assert_int_equal(kill(w, SIGTERM), 0);
    assert_int_equal(wait_exit(w), 8);
}

/* Wait until the history holds want recordings and the log want lines. */
static void wait_for(const char *db, long want_rec, const char *log, long want_lines)
{
    double t0 = now_s();
    while (now_s() - t0 < WAIT_S) {
        if (history_count(db, NULL) >= want_rec && (log == NULL || count_lines(log) >= want_lines))
            return;
        pause_ms(20);
    }
    static char errs[16384];
    errs[0] = '\0';
    FILE *ef = last_errlog[0] ? fopen(last_errlog, "r") : NULL;
    if (ef != NULL) {
        errs[fread(errs, 1, sizeof errs - 1, ef)] = '\0';
        fclose(ef);
    }
    fail_msg("waited %.0f s: %ld of %ld recordings in the history, %ld of %ld lines; the "
             "watcher said:\n%s",
             WAIT_S, history_count(db, NULL), want_rec, log != NULL ? count_lines(log) : 0L,
             want_lines, errs[0] ? errs : "(nothing)");
}

static void wait_for_text(const char *path, const char *text)
{
    double t0 = now_s();
    while (now_s() - t0 < WAIT_S) {
        char *t = td_test_slurp(path, NULL);
        bool found = t != NULL && strstr(t, text) != NULL;
        free(t);
        if (found)
            return;
        pause_ms(20);
    }
    fail_msg("waited %.0f s for \"%s\" in %s", WAIT_S, text, path);
}

/* Copy src to dst: in one write, or in four with pauses between (a slow
 * writer: the file is open and incomplete for a while). */
static void copy_file(const char *src, const char *dst, bool slow)
{
    size_t n = 0;
    char *b = td_test_slurp(src, &n);
    if (b == NULL)
        _exit(2);
    int fd = open(dst, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0)
        _exit(3);
    size_t parts = slow ? 4 : 1, off = 0;
    for (size_t p = 0; p < parts; p++) {
        size_t end = p + 1 == parts ? n : n / parts * (p + 1);
        while (off < end) {
            ssize_t w = write(fd, b + off, end - off);
            if (w <= 0)
                _exit(4);
            off += (size_t)w;
        }
        if (slow && p + 1 < parts)
            pause_ms(15);
    }
    close(fd);
    free(b);
}

/* Writer w of N_WRITERS: recordings w, w + 4, ...; one in three written
 * in one go, one slowly, one renamed in from the staging folder (same
 * file system). */
static void writer(const char *dir, int w)
{
    for (int i = w; i < N_REC; i += N_WRITERS) {
        char src[4300], dst[4300];
        snprintf(src, sizeof src, "%s/stage/rec_%03d.wav", dir, i);
        snprintf(dst, sizeof dst, "%s/in/rec_%03d.wav", dir, i);
        switch (i % 3) {
        case 0:
            copy_file(src, dst, false);
            break;
        case 1:
            copy_file(src, dst, true);
            break;
        default:
            if (rename(src, dst) != 0)
                _exit(5);
        }
        pause_ms(5);
    }
    _exit(0);
}

/* Every line valid JSON of an analysed recording, each recording's path
 * once, n of them. */
static void check_lines(const char *log, long n)
{
    size_t len = 0;
    char *t = td_test_slurp(log, &len);
    assert_non_null(t);
    char **seen = calloc((size_t)n + 1, sizeof *seen);
    assert_non_null(seen);
    long k = 0;
    for (char *line = t, *nl; (nl = strchr(line, '\n')) != NULL; line = nl + 1) {
        *nl = '\0';
        json_error_t je;
        json_t *doc = json_loads(line, 0, &je);
        assert_non_null(doc);
        assert_string_equal(json_string_value(json_object_get(doc, "status")), "ok");
        const char *p =
            json_string_value(json_object_get(json_object_get(doc, "recording"), "path"));
        assert_non_null(p);
        for (long i = 0; i < k; i++)
            if (strcmp(seen[i], p) == 0)
                fail_msg("%s has two JSON lines", p);
        assert_true(k < n);
        seen[k++] = strdup(p);
        json_decref(doc);
    }
    assert_int_equal(k, n);
    for (long i = 0; i < k; i++)
        free(seen[i]);
    free(seen);
    free(t);
}

/* The files of a test in its scratch folder (each buffer PATHBUF bytes):
 * the watched folder in/ (made), the history, the JSON Lines log and the
 * watcher's stderr. */
#define PATHBUF 4300
static void scratch_files(char *in, char *db, char *log, char *errlog)
{
    const char *dir = td_test_scratch_dir();
    if (in != NULL) {
        snprintf(in, PATHBUF, "%s/in", dir);
        assert_int_equal(mkdir(in, 0700), 0);
    }
    snprintf(db, PATHBUF, "%s/h.db", dir);
    snprintf(log, PATHBUF, "%s/out.jsonl", dir);
    snprintf(errlog, PATHBUF, "%s/err.txt", dir);
}

/* The test: 200 recordings from 4 writers at once, the watcher
 * killed (kill -9) once a good part is in the history and started again
 * while the writers may still be writing: 200 entries, 200 content ids,
 * 200 JSON lines, each recording once. */
static void two_hundred_from_four_writers_once_across_kill9(void **state)
{
    (void)state;
    /* The killed watcher's analyses finish as orphans: they come to us. */
    assert_int_equal(prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0), 0);
    const char *dir = td_test_scratch_dir();
    char in[PATHBUF], stage[4300], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], args[6000];
    scratch_files(in, db, log, errlog);
    snprintf(stage, sizeof stage, "%s/stage", dir);
    assert_int_equal(mkdir(stage, 0700), 0);
    for (int i = 0; i < N_REC; i++) {
        char p[4300];
        snprintf(p, sizeof p, "%s/rec_%03d.wav", stage, i);
        write_rec(p, (uint64_t)i + 1);
    }
    snprintf(args, sizeof args, TURBINE " -j 2 --history %s --jsonl %s %s", db, log, in);
    pid_t w1 = start_watch(args, errlog);
    pid_t writers[N_WRITERS];
    for (int w = 0; w < N_WRITERS; w++) {
        writers[w] = fork();
        assert_true(writers[w] >= 0);
        if (writers[w] == 0)
            writer(dir, w);
    }
    wait_for(db, N_REC / 4, NULL, 0);
    assert_int_equal(kill(w1, SIGKILL), 0);
    assert_int_equal(wait_exit(w1), 128 + SIGKILL);
    pid_t w2 = start_watch(args, errlog);
    for (int w = 0; w < N_WRITERS; w++)
        assert_int_equal(wait_exit(writers[w]), 0);
    wait_for(db, N_REC, log, N_REC);
    stop_watch(w2);
    td_test_reap_children(); /* the orphans of the first, long finished */
    long distinct = 0;
    assert_int_equal(history_count(db, &distinct), N_REC);
    assert_int_equal(distinct, N_REC);
    check_lines(log, N_REC);
    char *errs = td_test_slurp(errlog, NULL);
    assert_non_null(errs);
    assert_null(strstr(errs, "FAILED"));
    assert_non_null(strstr(errs, "were finished and recorded"));
    free(errs);
}

/* On start, the recordings that came while it was down; not the one
 * already diagnosed, not its copy under another name (same bytes), not
 * hidden or partial names. */
static void catch_up_on_start(void **state)
{
    (void)state;
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], args[6000], p[4400];
    scratch_files(in, db, log, errlog);
    snprintf(p, sizeof p, "%s/old.wav", in);
    write_rec(p, 7);
    /* -j 1: the queue is in name order, dup.wav is looked at before
     * new.wav, and so before the wait below ends. */
    snprintf(args, sizeof args, TURBINE " -j 1 --history %s --jsonl %s %s", db, log, in);
    pid_t w = start_watch(args, errlog);
    wait_for(db, 1, log, 1);
    stop_watch(w);
    /* While it is down. */
    snprintf(p, sizeof p, "%s/new.wav", in);
    write_rec(p, 8);
    /* The same bytes (not the same samples written again: libsndfile's
     * PEAK chunk holds the time of writing). */
    {
        char o[4400];
        snprintf(o, sizeof o, "%s/old.wav", in);
        size_t n = 0;
        char *bytes = td_test_slurp(o, &n);
        assert_non_null(bytes);
        snprintf(p, sizeof p, "%s/dup.wav", in);
        td_test_write_bytes(p, bytes, n);
        free(bytes);
    }
    snprintf(p, sizeof p, "%s/.hidden.wav", in);
    write_rec(p, 9);
    snprintf(p, sizeof p, "%s/part.wav.part", in);
    write_rec(p, 10);
    w = start_watch(args, errlog);
    wait_for(db, 2, log, 2);
    stop_watch(w);
    assert_int_equal(history_count(db, NULL), 2);
    check_lines(log, 2);
    char *t = td_test_slurp(log, NULL);
    assert_non_null(strstr(t, "new.wav"));
    assert_null(strstr(t, "dup.wav"));
    assert_null(strstr(t, "hidden"));
    assert_null(strstr(t, "part"));
    free(t);
    char *errs = td_test_slurp(errlog, NULL);
    assert_non_null(strstr(errs, "1 folder watched, 1 recording found on start"));
    assert_non_null(strstr(errs, "1 folder watched, 3 recordings found on start"));
    free(errs);
}

/* A watcher (args: its command line, 6000 bytes) on a fresh in/ with one
 * recording in hand: renamed in while we hold its lock (*fd), so that its
 * analysis process exists and waits for us, which is waited for here. */
static pid_t start_with_one_held(char *in, char *db, char *log, char *errlog, char *args,
                                 uint64_t seed, int *fd)
{
    const char *dir = td_test_scratch_dir();
    char src[4400], dst[4400];
    scratch_files(in, db, log, errlog);
    snprintf(args, 6000, TURBINE " --history %s --jsonl %s %s", db, log, in);
    pid_t w = start_watch(args, errlog);
    wait_for_text(errlog, "1 folder watched");
    snprintf(src, sizeof src, "%s/held.wav", dir);
    snprintf(dst, sizeof dst, "%s/held.wav", in);
    write_rec(src, seed);
    *fd = open(src, O_RDONLY | O_CLOEXEC);
    assert_true(*fd >= 0);
    assert_int_equal(flock(*fd, LOCK_EX), 0);
    assert_int_equal(rename(src, dst), 0);
    double t0 = now_s();
    while (td_test_descendants(w, (pid_t[8]){0}, 8) < 2 && now_s() - t0 < WAIT_S)
        pause_ms(20);
    assert_true(td_test_descendants(w, (pid_t[8]){0}, 8) >= 2);
    return w;
}

/* SIGTERM while a recording is in hand: the watcher waits for it, records
 * it, then exits 8.  The recording is held in hand by our lock on it (the
 * analysis process waits for the file's lock), so nothing is left to
 * timing. */
static void sigterm_finishes_the_recording_in_hand(void **state)
{
    (void)state;
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], args[6000];
    int fd = -1;
    pid_t w = start_with_one_held(in, db, log, errlog, args, 11, &fd);
    assert_int_equal(kill(w, SIGTERM), 0);
    /* It may not end before the recording in hand is done, which it
     * cannot be while we hold the lock. */
    pause_ms(200);
    assert_int_equal(waitpid(w, NULL, WNOHANG), 0);
    assert_int_equal(history_count(db, NULL), 0);
    close(fd);
    assert_int_equal(wait_exit(w), 8);
    assert_int_equal(history_count(db, NULL), 1);
    check_lines(log, 1);
    char *errs = td_test_slurp(errlog, NULL);
    assert_non_null(strstr(errs, "SIGTERM: the recordings in hand were finished and recorded"));
    free(errs);
}

/* A second SIGTERM stops the analysis in hand at once: exit 8, nothing
 * recorded (so it is diagnosed after a restart: the next start takes it). */
static void second_sigterm_stops_at_once(void **state)
{
    (void)state;
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], args[6000];
    int fd = -1;
    pid_t w = start_with_one_held(in, db, log, errlog, args, 12, &fd);
    assert_int_equal(kill(w, SIGTERM), 0);
    /* The first is taken (two pending at once would be one). */
    wait_for_text(errlog, "SIGTERM: finishing the 1 recording in hand");
    assert_int_equal(kill(w, SIGTERM), 0);
    assert_int_equal(wait_exit(w), 8); /* while we still hold the lock */
    assert_int_equal(history_count(db, NULL), 0);
    assert_int_equal(count_lines(log), 0);
    char *errs = td_test_slurp(errlog, NULL);
    assert_non_null(strstr(errs, "SIGTERM: the recordings in hand were stopped"));
    free(errs);
    close(fd);
    /* The next start takes it. */
    w = start_watch(args, errlog);
    wait_for(db, 1, log, 1);
    stop_watch(w);
    check_lines(log, 1);
}

/* A recording still open for writing when the watcher starts is not
 * taken by the catch-up (its bytes so far would be a truncated file), but
 * once its writer closes it: one entry, of its whole bytes. */
static void file_open_for_writing_waits_for_its_close(void **state)
{
    (void)state;
    const char *dir = td_test_scratch_dir();
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], args[6000], src[4400],
        dst[4400];
    scratch_files(in, db, log, errlog);
    snprintf(src, sizeof src, "%s/whole.wav", dir);
    snprintf(dst, sizeof dst, "%s/slow.wav", in);
    write_rec(src, 13);
    size_t n = 0;
    char *bytes = td_test_slurp(src, &n);
    assert_non_null(bytes);
    /* O_CLOEXEC: the watcher we start must not hold it open too. */
    int fd = open(dst, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, bytes, n / 2), (ssize_t)(n / 2));
    snprintf(args, sizeof args, TURBINE " --history %s --jsonl %s %s", db, log, in);
    pid_t w = start_watch(args, errlog);
    wait_for_text(errlog, "slow.wav: still open for writing: taken when it is closed");
    assert_int_equal(write(fd, bytes + n / 2, n - n / 2), (ssize_t)(n - n / 2));
    close(fd);
    wait_for(db, 1, log, 1);
    stop_watch(w);
    check_lines(log, 1); /* status ok: the whole file */
    assert_int_equal(history_count(db, NULL), 1);
    free(bytes);
}

static void write_config(const char *path, const char *text)
{
    char tmp[4400];
    snprintf(tmp, sizeof tmp, "%s.new", path);
    td_test_write_bytes(tmp, text, strlen(text));
    assert_int_equal(rename(tmp, path), 0);
}

/* SIGHUP rereads --config: a folder added is watched (and what it held
 * already is taken), the folder kept is still watched, with its names; a
 * configuration that does not read is refused and the one in force stays. */
static void sighup_rereads_the_configuration(void **state)
{
    (void)state;
    const char *dir = td_test_scratch_dir();
    char a[4300], b[4300], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], cfg[4300], args[6000], p[4400];
    snprintf(a, sizeof a, "%s/a", dir);
    snprintf(b, sizeof b, "%s/b", dir);
    scratch_files(NULL, db, log, errlog);
    snprintf(cfg, sizeof cfg, "%s/plant.ini", dir);
    assert_int_equal(mkdir(a, 0700), 0);
    assert_int_equal(mkdir(b, 0700), 0);
    write_config(cfg, "[folder pump]\npath = a\nmachine-name = pump-a\n");
    snprintf(args, sizeof args, TURBINE " --history %s --jsonl %s --config %s", db, log, cfg);
    pid_t w = start_watch(args, errlog);
    wait_for_text(errlog, "1 folder watched");
    snprintf(p, sizeof p, "%s/r1.wav", a);
    write_rec(p, 21);
    wait_for(db, 1, log, 1);
    snprintf(p, sizeof p, "%s/r2.wav", b); /* there before b is watched */
    write_rec(p, 22);
    write_config(cfg, "[folder pump]\npath = a\nmachine-name = pump-a\n\n"
                      "[folder fan]\npath = b\nmachine-name = fan-b\n");
    assert_int_equal(kill(w, SIGHUP), 0);
    wait_for_text(errlog, "configuration reread: 2 folders watched");
    wait_for(db, 2, log, 2);
    snprintf(p, sizeof p, "%s/r3.wav", a);
    write_rec(p, 23);
    wait_for(db, 3, log, 3);
    /* A bad configuration: refused, the two folders stay watched. */
    write_config(cfg, "[folder pump]\npath = a\ncolour = red\n");
    assert_int_equal(kill(w, SIGHUP), 0);
    wait_for_text(errlog, "the configuration in force stays");
    snprintf(p, sizeof p, "%s/r4.wav", b);
    write_rec(p, 24);
    wait_for(db, 4, log, 4);
    stop_watch(w);
    char m[256];
    history_machine(db, "r1.wav", m, sizeof m);
    assert_string_equal(m, "pump-a");
    history_machine(db, "r2.wav", m, sizeof m);
    assert_string_equal(m, "fan-b");
    history_machine(db, "r3.wav", m, sizeof m);
    assert_string_equal(m, "pump-a");
    history_machine(db, "r4.wav", m, sizeof m);
    assert_string_equal(m, "fan-b");
    check_lines(log, 4);
    char *errs = td_test_slurp(errlog, NULL);
    assert_non_null(strstr(errs, "plant.ini:3: unknown key 'colour'"));
    free(errs);
}

/* A folder's machine description (--config machine =) is applied to its
 * recordings: the CWRU inner-race record (fixtures/cwru) reads alert with
 * the motor's bearings of fixtures/cwru-motor.ini, and ok without them
 * (what scan gives it with the same options: no bearing to look for). */
static void folder_machine_description_applies(void **state)
{
    (void)state;
    const char *dir = td_test_scratch_dir();
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], cfg[4300], args[6000],
        cwd[4096], text[9000], dst[4400];
    scratch_files(in, db, log, errlog);
    assert_non_null(getcwd(cwd, sizeof cwd));
    snprintf(cfg, sizeof cfg, "%s/plant.ini", dir);
    snprintf(text, sizeof text, "[folder motor]\npath = in\nmachine = %s/fixtures/cwru-motor.ini\n",
             cwd);
    write_config(cfg, text);
    size_t n = 0;
    char *bytes = td_test_slurp("fixtures/cwru/cwru_IR007_1hp.wav", &n);
    assert_non_null(bytes);
    snprintf(dst, sizeof dst, "%s/ir.wav", in);
    td_test_write_bytes(dst, bytes, n);
    free(bytes);
    snprintf(args, sizeof args, "--speed-rpm 1772 --units g --history %s --jsonl %s --config %s",
             db, log, cfg);
    pid_t w = start_watch(args, errlog);
    wait_for(db, 1, log, 1);
    stop_watch(w);
    char *t = td_test_slurp(log, NULL);
    json_error_t je;
    json_t *doc = json_loads(t, 0, &je);
    assert_non_null(doc);
    assert_string_equal(json_string_value(json_object_get(doc, "verdict")), "alert");
    json_decref(doc);
    free(t);
    char cmd[12000], *out = NULL;
    snprintf(cmd, sizeof cmd, "%s scan --speed-rpm 1772 --units g %s 2>/dev/null",
             td_test_bin("diagnose"), dst);
    assert_int_equal(td_test_run(cmd, &out, NULL), 0);
    doc = json_loads(out, JSON_DISABLE_EOF_CHECK, &je);
    assert_non_null(doc);
    assert_string_equal(json_string_value(json_object_get(doc, "verdict")), "ok");
    json_decref(doc);
    free(out);
}

/* Each error path: its message and exit status, before anything is
 * watched. */
static void error_paths(void **state)
{
    (void)state;
    const char *dir = td_test_scratch_dir();
    char cmd[12000], *errs = NULL, db[4300], file[4300], cfg[4300];
    snprintf(db, sizeof db, "%s/h.db", dir);
    snprintf(file, sizeof file, "%s/x.wav", dir);
    snprintf(cfg, sizeof cfg, "%s/bad.ini", dir);
    write_rec(file, 31);
    const char *bin = td_test_bin("diagnose");

    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " %s", bin, dir);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 1);
    assert_non_null(strstr(errs, "needs --history"));
    free(errs);

    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " --history %s %s/absent", bin, db, dir);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 3);
    assert_non_null(strstr(errs, "absent: cannot watch: No such file or directory"));
    free(errs);

    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " --history %s %s", bin, db, file);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 2);
    assert_non_null(strstr(errs, "x.wav: not a folder"));
    free(errs);

    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " --history %s", bin, db);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 1);
    assert_non_null(strstr(errs, "at least one folder"));
    free(errs);

    td_test_write_bytes(cfg, "[folder a]\npath = .\n[pump b]\npath = .\n", 37);
    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " --history %s --config %s", bin, db, cfg);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "bad.ini:3: section [pump b]: expected [folder NAME]"));
    free(errs);

    td_test_write_bytes(cfg, "[folder a]\nmachine-name = m\n", 28);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "bad.ini:1: [folder a] has no 'path = FOLDER'"));
    free(errs);

    /* A history that is no history: refused before anything is watched. */
    snprintf(cmd, sizeof cmd, "%s watch " TURBINE " --history %s %s", bin, file, dir);
    assert_int_equal(td_test_run(cmd, NULL, &errs), 4);
    assert_non_null(strstr(errs, "x.wav"));
    free(errs);
}

/* Alarms from a watcher (--on-alarm, the same options as scan): four
 * recordings of one sensor arriving one after the other, ok watch watch ok
 * (the support's mesh case, fretting watch with its damage line), give
 * three messages: the first (no previous verdict), the change to watch and
 * the return to ok, each against this watcher's memory; the repeated watch
 * none. */
static void alarms_of_recordings_as_they_arrive(void **state)
{
    (void)state;
    static const int dmg[] = {0, 1, 1, 0};
    static const char *const want[][3] = {
        {"r0.wav", "ok", "none"}, {"r1.wav", "watch", "memory"}, {"r3.wav", "ok", "memory"}};
    char in[PATHBUF], db[PATHBUF], log[PATHBUF], errlog[PATHBUF], got[PATHBUF], args[6000];
    scratch_files(in, db, log, errlog);
    snprintf(got, sizeof got, "%s/alarms.jsonl", td_test_scratch_dir());
    setenv("OUT", got, 1);
    snprintf(args, sizeof args,
             TURBINE " --sensor s1 --history %s --jsonl %s --on-alarm 'cat >> \"$OUT\"' %s", db,
             log, in);
    pid_t w = start_watch(args, errlog);
    for (int i = 0; i < 4; i++) {
        /* Written beside the folder and renamed in: taken whole. */
        char tmp[PATHBUF + 16], dst[PATHBUF + 16];
        snprintf(tmp, sizeof tmp, "%s/r%d.wav", td_test_scratch_dir(), i);
        snprintf(dst, sizeof dst, "%s/r%d.wav", in, i);
        td_test_write_mesh_case(tmp, dmg[i], (uint64_t)(i + 1));
        assert_int_equal(rename(tmp, dst), 0);
        wait_for(db, i + 1, log, i + 1);
    }
    stop_watch(w);
    unsetenv("OUT");
    size_t len = 0;
    char *text = td_test_slurp(got, &len);
    assert_non_null(text);
    char *save = NULL;
    size_t n = 0;
    for (char *line = strtok_r(text, "\n", &save); line != NULL;
         line = strtok_r(NULL, "\n", &save), n++) {
        assert_true(n < 3);
        json_error_t je;
        json_t *m = json_loads(line, 0, &je);
        assert_non_null(m);
        const char *path = json_string_value(
            json_object_get(json_object_get(m, "recording"), "path"));
        assert_non_null(path);
        assert_string_equal(strrchr(path, '/') + 1, want[n][0]);
        assert_string_equal(json_string_value(json_object_get(m, "level")), want[n][1]);
        assert_string_equal(json_string_value(json_object_get(m, "previous_from")), want[n][2]);
        assert_string_equal(json_string_value(json_object_get(m, "sensor")), "s1");
        json_decref(m);
    }
    assert_int_equal(n, 3);
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(two_hundred_from_four_writers_once_across_kill9,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(catch_up_on_start, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(sigterm_finishes_the_recording_in_hand,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(second_sigterm_stops_at_once, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(file_open_for_writing_waits_for_its_close,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(sighup_rereads_the_configuration, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(folder_machine_description_applies,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(error_paths, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(alarms_of_recordings_as_they_arrive,
                                        td_test_scratch_setup, td_test_scratch_teardown),
    };
    return td_test_main("watch", tests, sizeof tests / sizeof tests[0]);
}
