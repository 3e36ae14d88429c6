/* History writes per second, SQLite and PostgreSQL (src/history).
 *
 * Each entry is what diagnose --history stores for a turbine recording:
 * the recordings row, 3 band levels, 2 harmonics and the 3 mesh orders,
 * and the 4 verdicts of the spectrum rules.  Two figures per backend:
 *  - appends: td_history_append() on one open handle (content id of a
 *    small file, one transaction per entry), entries per second;
 *  - open+append+close: what diagnose and each recording of scan do (a
 *    new connection or file open per entry, the owner and version checks);
 * each by one writer and by 4 writer processes at once (the figure is then
 * the whole's: entries over the wall time from the first start to the last
 * end).
 * SQLite: a file in a scratch folder (rollback journal, synchronous=FULL,
 * so each commit waits for the disk).  PostgreSQL: the database named by
 * $TD_BENCH_PG (bench/run.sh starts a scratch server on a unix socket,
 * fsync on, so that each commit waits for the disk as SQLite's does),
 * skipped with a line when unset.
 * Usage: bench_history [entries] (default 300). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/wait.h>
#include <unistd.h>

#include "turbodiag/history.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void fill(td_analysis_result *r, td_rules_result *ru, size_t k)
{
    memset(r, 0, sizeof *r);
    r->sample_rate_hz = 25600.0;
    r->duration_s = 10.0;
    r->shaft_hz = 50.0;
    r->overall_rms_m_s2 = 0.3;
    r->velocity_rms_m_s = NAN;
    r->nbands = 3;
    static const char *const names[3] = {"mesh", "damage", "hf"};
    for (size_t b = 0; b < 3; b++) {
        snprintf(r->bands[b].name, sizeof r->bands[b].name, "%s", names[b]);
        r->bands[b].lo_hz = 1000.0 * (double)(b + 3);
        r->bands[b].hi_hz = 1000.0 * (double)(b + 4);
        r->bands[b].rms_m_s2 = 0.01 * (double)(b + 1) * (1.0 + 1e-3 * (double)k);
    }
    td_rules_orders *o = &r->features.orders;
    o->shaft_hz = 50.0;
    o->nharmonics = 2;
    o->harmonic_rms_m_s2[0] = 0.01;
    o->harmonic_rms_m_s2[1] = 0.005;
    o->mesh_available = true;
    o->mesh_teeth = 80;
    for (int d = 0; d < 3; d++)
        o->mesh_rms_m_s2[d] = 0.1 + 0.05 * d;
    memset(ru, 0, sizeof *ru);
    for (int f = 0; f < TD_RULES_FAULT_COUNT; f++) {
        ru->flags[f].fault = (td_rules_fault)f;
        ru->flags[f].applies = ru->flags[f].evaluated = f <= TD_RULES_LOOSENESS;
        snprintf(ru->flags[f].explanation, sizeof ru->flags[f].explanation,
                 "level below the watch threshold");
    }
}

/* n entries; with reopen each through its own open and close.  first:
 * the first of the 16 recordings this writer appends (in turn). */
static int append_n(const char *history, const char *dir, size_t n, bool reopen, size_t first)
{
    td_error err;
    td_analysis_result r;
    td_rules_result ru;
    td_history *h = reopen ? NULL : td_history_open(history, &err);
    if (!reopen && h == NULL) {
        fprintf(stderr, "bench_history: %s\n", err.msg);
        return 1;
    }
    for (size_t k = 0; k < n; k++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/rec%zu.wav", dir, first + k % 16);
        if (reopen && (h = td_history_open(history, &err)) == NULL) {
            fprintf(stderr, "bench_history: %s\n", err.msg);
            return 1;
        }
        fill(&r, &ru, k);
        td_history_entry e = {.path = path, .machine = "K-60", .sensor = "B2",
                              .recorded_t_s = 1.7e9 + 60.0 * (double)k, .time_source = "option",
                              .result = &r, .rules = &ru};
        if (td_history_append(h, &e, NULL, &err) != TD_OK) {
            fprintf(stderr, "bench_history: %s\n", err.msg);
            td_history_close(h);
            return 1;
        }
        if (reopen) {
            td_history_close(h);
            h = NULL;
        }
    }
    td_history_close(h);
    return 0;
}

/* writers processes at once, n entries in all; entries per second of the
 * whole, from the first start to the last end. */
static int run(const char *label, const char *history, const char *dir, size_t n, bool reopen,
               int writers)
{
    double t0 = now_s();
    pid_t pid[4];
    int bad = 0;
    for (int w = 0; w < writers; w++) {
        pid[w] = fork();
        if (pid[w] == 0)
            _exit(append_n(history, dir, n / (size_t)writers, reopen, 16 * (size_t)w));
        bad |= pid[w] < 0;
    }
    for (int w = 0; w < writers; w++) {
        int st = 0;
        if (pid[w] > 0 && (waitpid(pid[w], &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st)))
            bad = 1;
    }
    double dt = now_s() - t0;
    if (bad)
        return 1;
    size_t done = n / (size_t)writers * (size_t)writers;
    char what[64];
    snprintf(what, sizeof what, "%s, %d writer%s", reopen ? "open+append+close" : "appends",
             writers, writers > 1 ? "s" : "");
    printf("%-11s %-30s %5zu entries %7.3f s %8.1f entries/s %6.2f ms/entry\n", label, what,
           done, dt, (double)done / dt, 1e3 * dt / (double)done);
    return 0;
}

/* The four measurements of one backend. */
static int run_all(const char *label, const char *history, const char *dir, size_t n)
{
    return run(label, history, dir, n, false, 1) || run(label, history, dir, n, false, 4) ||
           run(label, history, dir, n / 3, true, 1) || run(label, history, dir, n / 3, true, 4);
}

int main(int argc, char **argv)
{
    size_t n = argc > 1 ? (size_t)strtoul(argv[1], NULL, 10) : 300;
    char dir[] = "/tmp/bench_history.XXXXXX";
    const char *tmp = getenv("TMPDIR");
    char dirbuf[4096];
    snprintf(dirbuf, sizeof dirbuf, "%s/bench_history.XXXXXX", tmp != NULL ? tmp : "/tmp");
    char *d = mkdtemp(tmp != NULL ? dirbuf : dir);
    if (d == NULL) {
        perror("bench_history: mkdtemp");
        return 1;
    }
    /* 64 small recordings, distinct bytes, 16 per writer; appending one
     * again replaces its entry, as a re-run does (each append still writes
     * a whole entry). */
    for (int k = 0; k < 64; k++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/rec%d.wav", d, k);
        FILE *f = fopen(path, "wb");
        if (f == NULL)
            return 1;
        fprintf(f, "recording %d", k);
        fclose(f);
    }
    char db[4200];
    snprintf(db, sizeof db, "%s/history.db", d);
    int rc = run_all("sqlite", db, d, n);
    const char *pg = getenv("TD_BENCH_PG");
    if (pg != NULL && pg[0] != '\0')
        rc = rc || run_all("postgresql", pg, d, n);
    else
        printf("postgresql   skipped: TD_BENCH_PG not set (bench/run.sh starts a server)\n");
    for (int k = 0; k < 64; k++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/rec%d.wav", d, k);
        unlink(path);
    }
    unlink(db);
    rmdir(d);
    return rc;
}
