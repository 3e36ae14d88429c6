/*
 * diagnose scan PATH...: every recording under the given files and folders,
 * one JSON line per recording (JSON Lines) and a summary table of verdicts.
 *
 * Each recording is analysed in a child process (fork): -j N keeps N of
 * them running.  Processes rather than threads because FFTW's planner is
 * not thread-safe and because a recording that crashes its analysis must
 * not take the others with it; each child reports through a pipe.  The
 * lines come out in the order of the recordings (sorted within folders),
 * whatever the order the children finish in.
 *
 * The search itself (links, loops, special files) is the library's
 * (turbodiag/walk.h).  Signals: SIGINT, SIGTERM and SIGHUP end the scan
 * from the handler itself, whatever the parent is doing (the baseline's
 * analysis, the search, waiting for children): it forwards the signal to
 * the children, waits for them, removes the temporary of --jsonl and exits
 * 8.  The table the handler reads (children, temporary) is only changed
 * with those signals held, so it never sees half a change.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "alarms.h"
#include "common.h"
#include "outputs.h"
#include "scanbase.h"
#include "turbodiag/history.h"
#include "turbodiag/ofile.h"
#include "turbodiag/pipeline.h"
#include "turbodiag/report.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"
#include "turbodiag/walk.h"

/* Exit statuses of scan beyond the common table (docs/diagnose.md "diagnose scan"). */
#define SCAN_EXIT_FAILED 9     /* one or more recordings not analysed       */
#define SCAN_EXIT_FAIL_ON 10   /* a verdict reached --fail-on               */
#define SCAN_EXIT_BOTH 11      /* both of the above                         */
#define SCAN_EXIT_UNKNOWN 12   /* all analysed, none reached --fail-on, and
                                  for one or more no rule could be evaluated */

static const char usage_text[] =
    "usage: diagnose scan [options] PATH...\n"
    "Analyses every recording under the files and folders given (folders are\n"
    "searched recursively for .wav .flac .rf64 .w64 .csv .aif .aiff .caf .mat; files\n"
    "named on the command line are always taken; each file once).  Writes one\n"
    "JSON line per recording and a summary table of verdicts; a recording that\n"
    "fails is reported and the rest go on.  FIFOs, sockets and devices are\n"
    "skipped with a warning, never opened.\n"
    "\n"
    "  -j N                 analyse N recordings at once (0: one per CPU; default 1)\n"
    "  --baseline REC|DIR   healthy recording of the same sensor for every recording;\n"
    "                       a folder: one baseline per sensor, each recording gets\n"
    "                       the one of its file name or sensor (docs/diagnose.md)\n"
    "  --baseline-variable NAME  --baseline-rate HZ  the baseline's MAT variable and\n"
    "                       sample rate when they differ from the recordings'\n"
    "  --fail-on watch|alert  exit 10 when any fault verdict is at least this\n"
    "  --jsonl FILE         JSON Lines there instead of standard output\n"
    "  --summary FILE|-     summary table there (default standard error; - stdout)\n"
    "  --follow-links       follow symbolic links inside the folders (default: not\n"
    "                       followed, the search stays in the folders given)\n"
    "  --history FILE.db    append every analysed recording to the history (an\n"
    "                       SQLite file or postgresql://USER@HOST/DB)\n"
    "  --machine-name NAME  --sensor NAME   stored with each recording\n"
    "  --baseline-speed-tol PCT  refuse the baseline for a recording whose shaft\n"
    "                       speed differs by more than PCT % (default 5)\n"
    "exit status: 0 all analysed; 9 some failed; 10 --fail-on reached; 11 both;\n"
    "12 all analysed but some verdicts unknown (no rule could be evaluated);\n"
    "1 usage; 8 interrupted (SIGINT, SIGTERM, SIGHUP: the analyses are stopped\n"
    "and the --jsonl temporary removed).\n";

enum {
    OPT_BASELINE = 800,
    OPT_FAIL_ON,
    OPT_JSONL,
    OPT_SUMMARY,
    OPT_FOLLOW_LINKS,
    OPT_BASELINE_TOL
};

typedef struct scan_job {
    char *path;
    const td_analysis_result *baseline; /* its baseline, NULL for none      */
    /* Filled from the child's report. */
    bool done, ok;
    int exit_code;
    char verdict[8];
    char levels[TD_RULES_FAULT_COUNT][16];
    char zone[4];
    char *line;                  /* the JSON line, malloc'ed                */
    char *message;               /* error message, malloc'ed                */
} scan_job;

/* What a child writes first into its pipe, then the JSON line. */
typedef struct scan_msg {
    int status;                  /* td_status                               */
    char verdict[8];
    char levels[TD_RULES_FAULT_COUNT][16];
    char zone[4];
    char message[TD_ERROR_MSG_MAX];
} scan_msg;

typedef struct scan_list {
    scan_job *jobs;
    size_t n, cap;
} scan_list;

static int list_add(scan_list *l, const char *path)
{
    if (l->n == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 64;
        scan_job *g = realloc(l->jobs, cap * sizeof *g);
        if (g == NULL)
            return -1;
        l->jobs = g;
        l->cap = cap;
    }
    memset(&l->jobs[l->n], 0, sizeof l->jobs[0]);
    l->jobs[l->n].path = strdup(path);
    if (l->jobs[l->n].path == NULL)
        return -1;
    l->n++;
    return 0;
}

static void list_free(scan_list *l)
{
    for (size_t i = 0; i < l->n; i++) {
        free(l->jobs[i].path);
        free(l->jobs[i].line);
        free(l->jobs[i].message);
    }
    free(l->jobs);
}

typedef struct scan_opts {
    diag_input in;
    diag_outputs outs;
    td_pipeline_config pcfg;     /* in.cfg and in.cal with the rules       */
} scan_opts;

static void set_text(char *dst, size_t n, const char *src)
{
    snprintf(dst, n, "%s", src);
}

/* The child: analyse one recording, report through fd, never return. */
static void child_run(const scan_opts *o, const char *path, const td_analysis_result *baseline,
                      int fd)
{
    scan_msg msg;
    memset(&msg, 0, sizeof msg);
    td_error err;
    td_error_clear(&err);
    char *line = NULL;
    size_t line_len = 0;
    FILE *mem = open_memstream(&line, &line_len);
    td_pipeline_result run;
    td_status st = mem != NULL ? TD_OK : td_error_set(&err, TD_ENOMEM, "out of memory");
    /* The search found a regular file; one replaced by a FIFO since would
     * block the open for ever. */
    struct stat sb;
    if (st == TD_OK && stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
        st = td_error_set(&err, TD_EIO, "%s: no longer a regular file: not read", path);
    /* read -> ... -> severity: the library's pipeline. */
    if (st == TD_OK)
        st = td_pipeline_run(&o->pcfg, path, NULL, baseline, &run, &err);
    bool have_res = st == TD_OK;
    if (st == TD_OK) {
        for (int f = 0; f < TD_RULES_FAULT_COUNT; f++) {
            const td_rules_flag *fl = &run.rules.flags[f];
            set_text(msg.levels[f], sizeof msg.levels[f],
                     fl->evaluated && fl->applies ? td_rules_level_name(fl->level) : "-");
        }
        set_text(msg.verdict, sizeof msg.verdict, td_rules_level_name(run.overall));
        set_text(msg.zone, sizeof msg.zone,
                 run.have_velocity_zone ? td_severity_zone_name(run.velocity_zone.zone) : "-");
        td_report rep = run.report;
        rep.machine_name = o->outs.machine_name;
        rep.sensor_name = o->outs.sensor;
        st = td_report_write_json_line(&rep, msg.verdict, mem, &err);
        if (st == TD_OK && o->outs.history_path != NULL) {
            td_history *h = td_history_open(o->outs.history_path, &err);
            st = h != NULL ? diag_outputs_history_append(&o->outs, h, &rep, &err) : err.code;
            td_history_close(h);
        }
    }
    if (st != TD_OK) {
        /* Whatever was written is dropped: the line describes the failure. */
        if (mem != NULL)
            fclose(mem);
        free(line);
        line = NULL;
        mem = open_memstream(&line, &line_len);
        if (mem != NULL)
            td_report_write_json_error_line(path, &err, mem, NULL);
    }
    if (mem != NULL)
        fclose(mem);
    msg.status = (int)st;
    set_text(msg.message, sizeof msg.message, err.msg);
    /* Every byte, retrying short writes (a pipe takes PIPE_BUF at once). */
    const char *parts[2] = {(const char *)&msg, line != NULL ? line : ""};
    size_t lens[2] = {sizeof msg, line != NULL ? strlen(line) : 0};
    int bad = 0;
    for (int i = 0; i < 2 && !bad; i++) {
        size_t off = 0;
        while (off < lens[i]) {
            ssize_t w = write(fd, parts[i] + off, lens[i] - off);
            if (w < 0 && errno == EINTR)
                continue;
            if (w <= 0) {
                bad = 1;
                break;
            }
            off += (size_t)w;
        }
    }
    close(fd);
    if (have_res)
        td_pipeline_result_free(&run);
    free(line);
    _exit(bad ? 7 : td_error_exit_code(st));
}

typedef struct running {
    pid_t pid;
    int fd;
    size_t job;
    char *buf;
    size_t len, cap;
} running;

/* What the signal handler reads.  Changed only with SIGINT, SIGTERM and
 * SIGHUP held (diag_hold_signals), so the handler sees each change whole:
 * a child is in run[] from the moment it exists until it is reaped (never
 * a pid that could already belong to another process), and tmp names the
 * --jsonl temporary until it is committed. */
static struct {
    running *run;       /* nrun slots, pid 0 when free                      */
    size_t nrun;
    td_ofile *of;       /* --jsonl being written                            */
    const char *tmp;    /* its temporary (NULL if it writes in place)       */
    bool caught[3];     /* which of scan_signals[] the handler took over    */
} scan_sig;

static const int scan_signals[3] = {SIGINT, SIGTERM, SIGHUP};

/* Only async-signal-safe calls (kill, waitpid, unlink, write, _exit). */
static void scan_on_signal(int sig)
{
    int saved = errno;
    for (size_t i = 0; i < scan_sig.nrun; i++)
        if (scan_sig.run[i].pid > 0)
            kill(scan_sig.run[i].pid, sig);
    for (size_t i = 0; i < scan_sig.nrun; i++)
        if (scan_sig.run[i].pid > 0)
            while (waitpid(scan_sig.run[i].pid, NULL, 0) < 0 && errno == EINTR)
                ;
    if (scan_sig.tmp != NULL)
        unlink(scan_sig.tmp);
    const char *parts[3] = {"diagnose: scan: interrupted by a signal (",
                            sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "SIGHUP",
                            scan_sig.tmp != NULL
                                ? "): the analyses were stopped and the --jsonl file not written\n"
                                : "): the analyses were stopped\n"};
    for (int i = 0; i < 3; i++) {
        ssize_t w = write(STDERR_FILENO, parts[i], strlen(parts[i])); /* strlen: safe */
        (void)w;
    }
    errno = saved;
    _exit(8); /* TD_EINTERRUPT's exit status (error.h), a constant here */
}

/* The handler for the three signals; SIGHUP stays ignored when the caller
 * ignores it (nohup).  SIGINT is caught even when ignored on entry, as a
 * shell starts background commands: a script's kill -INT must stop the
 * scan like SIGTERM does (simulate does the same).  Each blocks the others
 * while it runs. */
static void scan_catch_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = scan_on_signal;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; i++)
        sigaddset(&sa.sa_mask, scan_signals[i]);
    for (int i = 0; i < 3; i++) {
        struct sigaction old;
        if (scan_signals[i] == SIGHUP && sigaction(SIGHUP, NULL, &old) == 0 &&
            old.sa_handler == SIG_IGN)
            continue;
        scan_sig.caught[i] = sigaction(scan_signals[i], &sa, NULL) == 0;
    }
}

/* Turn a finished child's bytes and wait status into the job's result. */
static void finish_job(scan_job *j, running *r, int wstatus)
{
    j->done = true;
    if (r->len >= sizeof(scan_msg)) {
        scan_msg msg;
        memcpy(&msg, r->buf, sizeof msg);
        j->ok = msg.status == TD_OK;
        j->exit_code = td_error_exit_code((td_status)msg.status);
        memcpy(j->verdict, msg.verdict, sizeof j->verdict);
        memcpy(j->levels, msg.levels, sizeof j->levels);
        memcpy(j->zone, msg.zone, sizeof j->zone);
        msg.message[sizeof msg.message - 1] = '\0';
        if (!j->ok)
            j->message = strdup(msg.message);
        size_t n = r->len - sizeof msg;
        j->line = malloc(n + 1);
        if (j->line != NULL) {
            memcpy(j->line, r->buf + sizeof msg, n);
            j->line[n] = '\0';
        }
    } else {
        /* The child died before it could report (a crash in a decoder, a
         * kill): the recording is failed, the scan goes on. */
        char m[160];
        if (WIFSIGNALED(wstatus))
            snprintf(m, sizeof m, "analysis process killed by signal %d", WTERMSIG(wstatus));
        else
            snprintf(m, sizeof m, "analysis process ended without a result (status %d)",
                     WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : -1);
        j->ok = false;
        j->exit_code = td_error_exit_code(TD_EINTERNAL);
        j->message = strdup(m);
        td_error e;
        td_error_set(&e, TD_EINTERNAL, "%s", m);
        char *line = NULL;
        size_t len = 0;
        FILE *mem = open_memstream(&line, &len);
        if (mem != NULL) {
            td_report_write_json_error_line(j->path, &e, mem, NULL);
            fclose(mem);
        }
        j->line = line;
    }
    free(r->buf);
    r->buf = NULL;
    r->len = r->cap = 0;
}

/* In a new child, before anything else: the parent's handler must never
 * run here (it would stop the other children and remove the parent's
 * temporary), so the signals get their default action, which ends the
 * child at once; and the descriptors only the parent uses are closed (the
 * other children's pipes, the --jsonl temporary). */
static void child_detach(void)
{
    for (int i = 0; i < 3; i++)
        if (scan_sig.caught[i])
            signal(scan_signals[i], SIG_DFL);
    for (size_t i = 0; i < scan_sig.nrun; i++)
        if (scan_sig.run[i].pid > 0)
            close(scan_sig.run[i].fd);
    if (scan_sig.of != NULL) {
        int fd = fileno(td_ofile_stream(scan_sig.of));
        if (fd > STDERR_FILENO)
            close(fd);
    }
}

static int start_job(const scan_opts *o, scan_list *l, size_t job, running *r)
{
    int p[2];
    if (pipe(p) != 0)
        return -1;
    fflush(NULL); /* nothing buffered is written twice */
    /* Held from before the fork until the child is in run[]: a signal in
     * between would miss it, and in the child until its handlers are reset. */
    sigset_t old;
    diag_hold_signals(&old);
    pid_t pid = fork();
    if (pid == 0) {
        child_detach();
        sigprocmask(SIG_SETMASK, &old, NULL);
        close(p[0]);
        child_run(o, l->jobs[job].path, l->jobs[job].baseline, p[1]);
    }
    int saved = errno;
    close(p[1]);
    if (pid < 0)
        close(p[0]);
    else
        *r = (running){.pid = pid, .fd = p[0], .job = job};
    sigprocmask(SIG_SETMASK, &old, NULL);
    errno = saved;
    return pid < 0 ? -1 : 0;
}

/* Wait for a child that closed its pipe and free its slot.  waitid with
 * WNOWAIT first, signals free: the child stays a zombie, so its pid cannot
 * be reused while it is still in run[]; then the reaping and the freeing
 * of the slot happen together with the signals held. */
static int reap_job(running *r)
{
    siginfo_t si;
    while (waitid(P_PID, r->pid, &si, WEXITED | WNOWAIT) < 0 && errno == EINTR)
        ;
    sigset_t old;
    diag_hold_signals(&old);
    int ws = 0;
    while (waitpid(r->pid, &ws, 0) < 0 && errno == EINTR)
        ;
    r->pid = 0;
    sigprocmask(SIG_SETMASK, &old, NULL);
    return ws;
}

/* Read what is there; returns 1 on end of file. */
static int drain(running *r)
{
    char chunk[16384];
    ssize_t n = read(r->fd, chunk, sizeof chunk);
    if (n < 0 && (errno == EINTR || errno == EAGAIN))
        return 0;
    if (n <= 0)
        return 1;
    if (r->len + (size_t)n > r->cap) {
        size_t cap = r->cap ? 2 * r->cap : 65536;
        while (cap < r->len + (size_t)n)
            cap *= 2;
        char *g = realloc(r->buf, cap);
        if (g == NULL)
            return 1; /* treated as a child that did not report */
        r->buf = g;
        r->cap = cap;
    }
    memcpy(r->buf + r->len, chunk, (size_t)n);
    r->len += (size_t)n;
    return 0;
}

/* A job that ends without a child (a path the search could not take, no
 * process for it): failed, with its message and JSON error line. */
static void fail_job(scan_job *j, td_status code, const char *message)
{
    j->done = true;
    j->ok = false;
    j->exit_code = td_error_exit_code(code);
    j->message = strdup(message);
    td_error e;
    td_error_set(&e, code, "%s", message);
    char *line = NULL;
    size_t len = 0;
    FILE *mem = open_memstream(&line, &len);
    if (mem != NULL) {
        td_report_write_json_error_line(j->path, &e, mem, NULL);
        fclose(mem);
    }
    j->line = line;
}

/* Text from a name for the terminal: control characters escaped
 * (td_report_escape_text); malloc'ed, NULL when out of memory. */
static char *escaped(const char *text)
{
    size_t n = td_report_escape_text(NULL, 0, text) + 1;
    char *e = malloc(n);
    if (e != NULL)
        td_report_escape_text(e, n, text);
    return e;
}

/* The last width bytes of p, starting on a whole UTF-8 character. */
/* A path as the summary table shows it: whole when it fits in width bytes,
 * else cut in the middle ("fixtures.../brito_test16_misalignment_s1.wav"), so
 * that both the folder it starts from and the file name stay readable.  The
 * cut never splits a UTF-8 sequence.  buf holds at least width + 1 bytes. */
static const char *short_path(const char *p, size_t width, char *buf)
{
    size_t n = strlen(p);
    if (n <= width || width < 8)
        return p;
    size_t keep = width - 3;
    /* Two thirds for the end, more when the file name needs it (it stays
     * whole unless it leaves fewer than 4 bytes of the start). */
    const char *slash = strrchr(p, '/');
    size_t base = slash != NULL ? n - (size_t)(slash - p) : n;
    size_t tail = keep - keep / 3;
    if (base > tail)
        tail = base < keep - 4 ? base : keep - 4;
    size_t head = keep - tail;
    size_t tail_at = n - tail;
    while (head > 0 && (((const unsigned char *)p)[head] & 0xC0) == 0x80)
        head--;
    while (tail_at < n && (((const unsigned char *)p)[tail_at] & 0xC0) == 0x80)
        tail_at++;
    memcpy(buf, p, head);
    memcpy(buf + head, "...", 3);
    memcpy(buf + head + 3, p + tail_at, n - tail_at + 1);
    return buf;
}

static void write_summary(FILE *f, const scan_list *l)
{
    size_t ok = 0, failed = 0, counts[4] = {0, 0, 0, 0};
    fprintf(f, "%-44s %-9s %-9s %-9s %-9s %-4s %s\n", "recording", "fretting", "misalign",
            "unbalance", "looseness", "zone", "verdict");
    for (size_t i = 0; i < l->n; i++) {
        const scan_job *j = &l->jobs[i];
        /* A name with a newline or an escape sequence would break the table. */
        char *path = escaped(j->path);
        char cut[45];
        const char *shown = short_path(path != NULL ? path : "(out of memory)", 44, cut);
        if (j->ok) {
            ok++;
            fprintf(f, "%-44s %-9s %-9s %-9s %-9s %-4s %s\n", shown,
                    j->levels[0], j->levels[1], j->levels[2], j->levels[3], j->zone, j->verdict);
            for (int k = 0; k < 4; k++)
                if (strcmp(j->verdict, td_rules_level_name((td_rules_level)k)) == 0)
                    counts[k]++;
        } else {
            failed++;
            char *msg = escaped(j->message != NULL ? j->message : "");
            fprintf(f, "%-44s FAILED: %s\n", shown, msg != NULL ? msg : "");
            free(msg);
        }
        free(path);
    }
    fprintf(f,
            "%zu recordings: %zu analysed (ok %zu, watch %zu, alert %zu, unknown %zu), %zu "
            "failed\n",
            l->n, ok, counts[0], counts[1], counts[2], counts[3], failed);
}

int diag_cmd_scan(int argc, char **argv)
{
    static const struct option opts[] = {DIAG_INPUT_LONG_OPTIONS,
                                         DIAG_OUTPUT_LONG_OPTIONS,
                                         {"baseline", required_argument, NULL, OPT_BASELINE},
                                         {"fail-on", required_argument, NULL, OPT_FAIL_ON},
                                         {"jsonl", required_argument, NULL, OPT_JSONL},
                                         {"summary", required_argument, NULL, OPT_SUMMARY},
                                         {"follow-links", no_argument, NULL, OPT_FOLLOW_LINKS},
                                         {"baseline-speed-tol", required_argument, NULL,
                                          OPT_BASELINE_TOL},
                                         DIAG_BASELINE_LONG_OPTIONS,
                                         DIAG_ALARM_LONG_OPTIONS,
                                         {"help", no_argument, NULL, 'h'},
                                         {NULL, 0, NULL, 0}};
    scan_opts o;
    memset(&o, 0, sizeof o);
    diag_input_init(&o.in);
    td_pipeline_config_init(&o.pcfg);
    o.in.pcfg = &o.pcfg; /* the machine-knowledge options go there */
    const char *baseline_path = NULL, *jsonl_path = NULL, *summary_path = NULL;
    diag_baseline_input bin = {0};
    int fail_on = -1; /* td_rules_level, -1: never */
    td_walk_options walk_opt = {.follow_links = false};
    long jobs_max = 1;
    td_alarm_config acfg;
    td_alarm_config_init(&acfg);
    td_alarm *alarm = NULL;
    int c, r;
    long whole;

    optind = 0;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":hj:", opts, NULL)) != -1) {
        if ((r = diag_input_option(&o.in, c, optarg)) != 0) {
            if (r < 0)
                return td_error_exit_code(TD_EUSAGE);
            continue;
        }
        if ((r = diag_outputs_option(&o.outs, c, optarg)) != 0 ||
            (r = diag_baseline_input_option(&bin, c, optarg)) != 0 ||
            (r = diag_alarm_option(&acfg, c, optarg)) != 0) {
            if (r < 0)
                return td_error_exit_code(TD_EUSAGE);
            continue;
        }
        switch (c) {
        case 'j':
            if (diag_opt_whole("j", optarg, 0, 4096, &whole) != 0)
                return td_error_exit_code(TD_EUSAGE);
            jobs_max = (long)whole;
            break;
        case OPT_BASELINE:
            baseline_path = optarg;
            break;
        case OPT_FAIL_ON:
            if (strcmp(optarg, "watch") == 0)
                fail_on = TD_RULES_WATCH;
            else if (strcmp(optarg, "alert") == 0)
                fail_on = TD_RULES_ALERT;
            else
                return diag_usage_error("--fail-on takes watch or alert (got \"%s\")", optarg);
            break;
        case OPT_JSONL:
            jsonl_path = optarg;
            break;
        case OPT_BASELINE_TOL: {
            double pct;
            if (diag_opt_number("baseline-speed-tol", optarg, 0.01, 99, &pct) != 0)
                return td_error_exit_code(TD_EUSAGE);
            o.pcfg.rules.baseline_speed_tolerance = pct / 100.0;
            break;
        }
        case OPT_SUMMARY:
            summary_path = optarg;
            break;
        case OPT_FOLLOW_LINKS:
            walk_opt.follow_links = true;
            break;
        case 'h':
            fputs(usage_text, stdout);
            fputs("alarms on changed verdicts (docs/diagnose.md \"Alarms\"; they never change\n"
                  "the exit status):\n", stdout);
            fputs(diag_alarm_usage, stdout);
            fputs(diag_input_usage, stdout);
            return 0;
        case ':':
            return diag_usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return diag_usage_error("scan: unknown option %s", argv[optind - 1]);
        }
    }
    if (optind >= argc)
        return diag_usage_error("scan needs at least one file or folder");
    if (o.outs.report_path != NULL || o.outs.text_path != NULL)
        return diag_usage_error("scan writes JSON Lines and a summary; --report and --text "
                                "are for single recordings");
    if (o.outs.have_recorded_at)
        return diag_usage_error("scan takes each recording's time from its file; drop "
                                "--recorded-at");
    if (diag_input_finish(&o.in) != 0)
        return td_error_exit_code(TD_EUSAGE);
    o.pcfg.analysis = o.in.cfg;
    o.pcfg.calibration = o.in.cal;
    {
        td_error cerr;
        if (td_pipeline_config_finish(&o.pcfg, &cerr) != TD_OK)
            return diag_usage_error("%s", cerr.msg);
    }
    if (jobs_max == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        jobs_max = n > 0 ? n : 1;
    }

    /* The outputs against the inputs named on the command line, before
     * anything is read; the recordings the search finds are checked once
     * they are known. */
    const td_ofile_role outputs[] = {{jsonl_path, "--jsonl"},
                                     {summary_path, "--summary"},
                                     {o.outs.history_path, "--history"}};
    const size_t n_outputs = sizeof outputs / sizeof outputs[0];
    {
        td_ofile_role named[2] = {{baseline_path, "--baseline"}, {NULL, "recording"}};
        int prc = diag_check_paths(outputs, n_outputs, named, 1);
        for (int i = optind; i < argc && prc == 0; i++) {
            named[1].path = argv[i];
            prc = diag_check_paths(outputs, n_outputs, named + 1, 1);
        }
        if (prc != 0)
            return prc;
    }

    /* From here a signal ends the scan at once, in every phase. */
    scan_catch_signals();

    td_error err;
    td_error_clear(&err);
    /* The baselines, read with the recordings' options but for their own
     * MAT variable and rate when given. */
    diag_baselines base;
    memset(&base, 0, sizeof base);
    if (baseline_path != NULL) {
        td_analysis_config bcfg = diag_baseline_config(&o.pcfg.analysis, &bin);
        if (diag_baselines_load(baseline_path, &bcfg, &base, &err) != TD_OK)
            return diag_fail(&err);
    } else if (diag_baseline_input_given(&bin)) {
        return diag_usage_error("--baseline-variable and --baseline-rate go with --baseline");
    }

    /* The recordings: found first, so that every warning about the tree
     * comes before the analyses and a path that cannot be taken is a
     * failed recording in its place in the order. */
    scan_list l = {0};
    int rc = 0;
    td_walk *w = td_walk_alloc(&walk_opt, &err);
    for (int i = optind; i < argc && w != NULL && rc == 0; i++)
        rc = td_walk_add(w, argv[i], &err) != TD_OK;
    size_t nent = 0;
    const td_walk_entry *ent = w != NULL && rc == 0 ? td_walk_entries(w, &nent) : NULL;
    for (size_t i = 0; i < nent && rc == 0; i++) {
        if (ent[i].kind == TD_WALK_SKIPPED) {
            char *msg = escaped(ent[i].message);
            fprintf(stderr, "diagnose: scan: warning: %s\n", msg != NULL ? msg : ent[i].path);
            free(msg);
        } else if ((rc = list_add(&l, ent[i].path)) == 0 && ent[i].kind == TD_WALK_FAILED) {
            fail_job(&l.jobs[l.n - 1], ent[i].code, ent[i].message);
        }
    }
    if (w != NULL && rc == 0) {
        td_walk_counts wc = td_walk_get_counts(w);
        if (wc.links_not_followed > 0)
            fprintf(stderr, "diagnose: scan: %zu symbolic link%s inside the folders not "
                    "followed (--follow-links follows them)\n", wc.links_not_followed,
                    wc.links_not_followed == 1 ? "" : "s");
        if (wc.repeats > 0)
            fprintf(stderr, "diagnose: scan: %zu file%s or folder%s reached a second time "
                    "(a link, a hard link or a path given twice) taken once\n", wc.repeats,
                    wc.repeats == 1 ? "" : "s", wc.repeats == 1 ? "" : "s");
    }
    /* A recording found in a folder may be an output too (--jsonl x.wav
     * inside the folder scanned). */
    for (size_t i = 0; i < nent && rc == 0; i++) {
        if (ent[i].kind != TD_WALK_RECORDING)
            continue;
        const td_ofile_role found = {ent[i].path, "recording found by the search"};
        int prc = diag_check_paths(outputs, n_outputs, &found, 1);
        if (prc != 0) {
            td_walk_free(w);
            list_free(&l);
            diag_baselines_free(&base);
            return prc;
        }
    }
    td_walk_free(w);
    /* Each recording's baseline (by its file name or sensor), and a word
     * when one baseline file serves recordings of several sensors. */
    const char **names = calloc(l.n ? l.n : 1, sizeof *names);
    for (size_t i = 0; i < l.n && names != NULL; i++) {
        names[i] = l.jobs[i].path;
        if (!l.jobs[i].done)
            l.jobs[i].baseline = diag_baselines_for(&base, l.jobs[i].path);
    }
    if (names != NULL)
        diag_baselines_warn_sensors(&base, names, l.n);
    free(names);
    /* Open (and create) the history once here, so that a bad path fails
     * the scan at once rather than every recording. */
    if (o.outs.history_path != NULL && rc == 0) {
        td_history *h = td_history_open(o.outs.history_path, &err);
        if (h == NULL) {
            list_free(&l);
            diag_baselines_free(&base);
            return diag_fail(&err);
        }
        td_history_close(h);
    }
    /* The alarms, once the history exists: its entries so far are the
     * previous verdicts (turbodiag/alarm.h). */
    if (diag_alarm_wanted(&acfg) && rc == 0) {
        acfg.history_path = o.outs.history_path;
        if ((alarm = td_alarm_alloc(&acfg, &err)) == NULL) {
            list_free(&l);
            diag_baselines_free(&base);
            return err.code == TD_EUSAGE ? diag_usage_error("%s", err.msg) : diag_fail(&err);
        }
    }
    running *run = NULL;
    if (w == NULL || rc != 0 || (run = calloc((size_t)jobs_max, sizeof *run)) == NULL) {
        td_alarm_free(alarm);
        list_free(&l);
        diag_baselines_free(&base);
        td_error_set(&err, TD_ENOMEM, "out of memory listing the recordings");
        return diag_fail(&err);
    }
    scan_sig.run = run;
    scan_sig.nrun = (size_t)jobs_max;

    FILE *out = stdout;
    td_ofile *of = NULL;
    {
        /* Standard output too goes through a td_ofile, whose writes are
         * checked: a full device fails the run with its reason (issue 24),
         * not exit 0 with lines lost. */
        if (jsonl_path == NULL)
            jsonl_path = "-";
        /* Held until the handler knows the temporary, which it removes. */
        sigset_t held;
        diag_hold_signals(&held);
        if ((of = td_ofile_open(jsonl_path, &err)) != NULL) {
            scan_sig.of = of;
            scan_sig.tmp = td_ofile_tmp_path(of);
        }
        sigprocmask(SIG_SETMASK, &held, NULL);
        if (of == NULL) {
            td_alarm_free(alarm);
            scan_sig.run = NULL;
            scan_sig.nrun = 0;
            free(run);
            list_free(&l);
            diag_baselines_free(&base);
            return diag_fail(&err);
        }
        out = td_ofile_stream(of);
    }

    size_t next = 0, emitted = 0, active = 0;
    int status = 0;
    while (next < l.n || active > 0) {
        while (active < (size_t)jobs_max && next < l.n) {
            if (l.jobs[next].done) {
                next++; /* failed before any analysis */
                continue;
            }
            size_t slot = 0;
            while (run[slot].pid != 0)
                slot++;
            if (start_job(&o, &l, next, &run[slot]) != 0) {
                /* No process for it: reported as failed, the rest go on. */
                char m[160];
                snprintf(m, sizeof m, "no analysis process: %s", strerror(errno));
                fail_job(&l.jobs[next], TD_EINTERNAL, m);
            } else {
                active++;
            }
            next++;
        }
        struct pollfd pfd[4096];
        size_t map[4096], np = 0;
        for (size_t s = 0; s < (size_t)jobs_max && np < 4096; s++)
            if (run[s].pid != 0) {
                pfd[np] = (struct pollfd){.fd = run[s].fd, .events = POLLIN};
                map[np++] = s;
            }
        if (np > 0 && poll(pfd, (nfds_t)np, -1) < 0 && errno != EINTR)
            break;
        for (size_t k = 0; k < np; k++) {
            if (!(pfd[k].revents & (POLLIN | POLLHUP | POLLERR)))
                continue;
            running *rr = &run[map[k]];
            if (drain(rr)) {
                close(rr->fd);
                int ws = reap_job(rr);
                finish_job(&l.jobs[rr->job], rr, ws);
                active--;
            }
        }
        /* Lines in the order of the recordings. */
        while (emitted < l.n && l.jobs[emitted].done) {
            if (l.jobs[emitted].line != NULL)
                fputs(l.jobs[emitted].line, out);
            /* The alarms in the same order, after the line they describe. */
            if (alarm != NULL && l.jobs[emitted].ok && l.jobs[emitted].line != NULL) {
                fflush(out);
                diag_alarm_post(alarm, l.jobs[emitted].line, "scan");
            }
            emitted++;
        }
        fflush(out);
    }

    bool any_failed = false, any_fail_on = false, any_unknown = false;
    for (size_t i = 0; i < l.n; i++) {
        if (!l.jobs[i].ok)
            any_failed = true;
        else if (strcmp(l.jobs[i].verdict, td_rules_level_name(TD_RULES_UNKNOWN)) == 0)
            any_unknown = true;
        else if (fail_on >= 0)
            for (int k = fail_on; k <= TD_RULES_ALERT; k++)
                if (strcmp(l.jobs[i].verdict, td_rules_level_name((td_rules_level)k)) == 0)
                    any_fail_on = true;
    }
    sigset_t old;
    diag_hold_signals(&old);
    /* From the commit on the temporary is the ofile's business again. */
    scan_sig.of = NULL;
    scan_sig.tmp = NULL;
    scan_sig.run = NULL;
    scan_sig.nrun = 0;
    free(run);
    if (of != NULL && td_ofile_commit(of, &err) != TD_OK)
        status = diag_fail(&err);
    sigprocmask(SIG_SETMASK, &old, NULL);

    /* The summary goes to standard error unless --summary names a file (or
     * "-"), which is written like every other output: whole or not at all,
     * in place for a device or a pipe. */
    if (summary_path == NULL) {
        write_summary(stderr, &l);
    } else {
        diag_hold_signals(&old);
        td_ofile *sof = td_ofile_open(summary_path, &err);
        if (sof != NULL) {
            write_summary(td_ofile_stream(sof), &l);
            if (td_ofile_commit(sof, &err) != TD_OK)
                sof = NULL;
        }
        sigprocmask(SIG_SETMASK, &old, NULL);
        if (sof == NULL && status == 0)
            status = diag_fail(&err);
    }
    for (size_t i = 0; i < l.n; i++) {
        if (!l.jobs[i].ok) {
            char *msg = escaped(l.jobs[i].message != NULL ? l.jobs[i].message : l.jobs[i].path);
            fprintf(stderr, "diagnose: scan: %s\n", msg != NULL ? msg : "(out of memory)");
            free(msg);
        }
        free(l.jobs[i].path);
        free(l.jobs[i].line);
        free(l.jobs[i].message);
    }
    free(l.jobs);
    diag_baselines_free(&base);
    td_alarm_free(alarm);
    if (status != 0)
        return status;
    return any_failed    ? (any_fail_on ? SCAN_EXIT_BOTH : SCAN_EXIT_FAILED)
           : any_fail_on ? SCAN_EXIT_FAIL_ON
           : any_unknown ? SCAN_EXIT_UNKNOWN
                         : 0;
}
