/*
 * The analysis processes of diagnose scan and diagnose watch (scanjob.h):
 * the child's work, the parent's reading of its report, and the reaping.
 */
#define _GNU_SOURCE /* F_SETLEASE (fcntl(2)): is a recording still being written? */
#include "scanjob.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common.h"
#include "turbodiag/history.h"
#include "turbodiag/report.h"
#include "turbodiag/severity.h"

diag_job_table diag_jobs = {.parent_fd = {-1, -1}};
const int diag_job_signals[3] = {SIGINT, SIGTERM, SIGHUP};

/* What a child writes first into its pipe, then the JSON line. */
typedef struct diag_job_msg {
    int status;                  /* td_status                               */
    int outcome;                 /* DIAG_JOB_*                              */
    char verdict[8];
    char levels[TD_RULES_FAULT_COUNT][16];
    char zone[4];
    char message[TD_ERROR_MSG_MAX];
} diag_job_msg;

static void set_text(char *dst, size_t n, const char *src)
{
    snprintf(dst, n, "%s", src);
}

/* Every byte of b[n] to fd, retrying short writes and EINTR; -1 on an
 * error. */
static int write_all(int fd, const char *b, size_t n)
{
    size_t off = 0;
    while (off < n) {
        ssize_t w = write(fd, b + off, n - off);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return -1;
        off += (size_t)w;
    }
    return 0;
}

/* watch's JSON line, appended whole: under an exclusive lock of the
 * output (the other children, and the orphans of a killed watcher, append
 * to the same file), and for a regular file cut back to its size before
 * the write when the write fails half way (a full disk), so that the log
 * only ever holds whole lines. */
static td_status append_line(int fd, const char *line, td_error *err)
{
    while (flock(fd, LOCK_EX) != 0 && errno == EINTR)
        ;
    struct stat sb;
    bool regular = fstat(fd, &sb) == 0 && S_ISREG(sb.st_mode);
    off_t before = regular ? lseek(fd, 0, SEEK_END) : -1;
    td_status st = TD_OK;
    if (write_all(fd, line, strlen(line)) != 0) {
        st = td_error_set(err, TD_EIO, "cannot write the JSON line: %s", strerror(errno));
        if (before >= 0 && ftruncate(fd, before) != 0)
            td_error_prefix(err, "(and the part written could not be removed) ");
    }
    flock(fd, LOCK_UN);
    return st;
}

/* Is some process writing to the file?  A read lease (fcntl F_SETLEASE)
 * is refused with EAGAIN exactly when the file is open for writing
 * anywhere; it is released at once.  Where leases are not available (not
 * our file without CAP_LEASE, a network file system) the answer is "no":
 * the closing or renaming event is then the only sign of completeness. */
static bool being_written(int fd)
{
    if (fcntl(fd, F_SETLEASE, F_RDLCK) == 0) {
        fcntl(fd, F_SETLEASE, F_UNLCK);
        return false;
    }
    return errno == EAGAIN;
}

/* watch, before the analysis: lock the recording (held until the child
 * exits), and tell whether it is to be analysed.  Returns DIAG_JOB_*;
 * *status set when the history could not be read. */
static int once_check(const diag_scan_opts *o, const char *path, td_status *status,
                      td_error *err)
{
    /* Not through a link (the folder's own files only, as scan's search),
     * and never blocking on a FIFO put in the recording's place. */
    int fd = open(path, O_RDONLY | O_NOCTTY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0)
        return errno == ENOENT || errno == ELOOP ? DIAG_JOB_GONE
                               : (*status = td_error_set(err, TD_EIO, "%s: cannot open: %s",
                                                         path, strerror(errno)),
                                  DIAG_JOB_ANALYSED);
    struct stat sb;
    if (fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        close(fd);
        return DIAG_JOB_GONE;
    }
    while (flock(fd, LOCK_EX) != 0 && errno == EINTR)
        ;
    if (being_written(fd))
        return DIAG_JOB_BUSY;
    char id[TD_HISTORY_ID_MAX];
    bool known = false;
    td_history *h = NULL;
    td_status st = td_history_content_id(path, id, err);
    if (st == TD_OK && (h = td_history_open(o->outs.history_path, err)) == NULL)
        st = err->code;
    if (st == TD_OK)
        st = td_history_has_content(h, id, &known, err);
    td_history_close(h);
    *status = st;
    /* fd stays open: the lock lasts until the child exits. */
    return st == TD_OK && known ? DIAG_JOB_KNOWN : DIAG_JOB_ANALYSED;
}

/* The child: analyse one recording, report through fd, never return. */
static void child_run(const diag_scan_opts *o, const char *path,
                      const td_analysis_result *baseline, int fd)
{
    diag_job_msg msg;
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
    if (st == TD_OK && !o->once && stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
        st = td_error_set(&err, TD_EIO, "%s: no longer a regular file: not read", path);
    if (st == TD_OK && o->once)
        msg.outcome = once_check(o, path, &st, &err);
    /* read -> ... -> severity: the library's pipeline. */
    if (st == TD_OK && msg.outcome == DIAG_JOB_ANALYSED)
        st = td_pipeline_run(&o->pcfg, path, NULL, baseline, &run, &err);
    bool have_res = st == TD_OK && msg.outcome == DIAG_JOB_ANALYSED;
    if (have_res) {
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
        /* The history write is watch's commit point: the recording counts
         * as diagnosed once its entry is there. */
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
    if (o->once && line != NULL && line[0] != '\0' && msg.outcome == DIAG_JOB_ANALYSED) {
        td_error lerr;
        if (append_line(o->line_fd, line, &lerr) != TD_OK && st == TD_OK) {
            st = lerr.code;
            err = lerr;
        }
    }
    msg.status = (int)st;
    set_text(msg.message, sizeof msg.message, err.msg);
    /* Every byte (a pipe takes PIPE_BUF at once). */
    int bad = write_all(fd, (const char *)&msg, sizeof msg) != 0 ||
              (line != NULL && write_all(fd, line, strlen(line)) != 0);
    close(fd);
    if (have_res)
        td_pipeline_result_free(&run);
    free(line);
    _exit(bad ? 7 : td_error_exit_code(st));
}

void diag_job_finish(diag_job *j, diag_running *r, int wstatus)
{
    j->done = true;
    if (r->len >= sizeof(diag_job_msg)) {
        diag_job_msg msg;
        memcpy(&msg, r->buf, sizeof msg);
        j->ok = msg.status == TD_OK;
        j->outcome = msg.outcome;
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
         * kill): the recording is failed, the run goes on. */
        char m[160];
        if (WIFSIGNALED(wstatus))
            snprintf(m, sizeof m, "analysis process killed by signal %d", WTERMSIG(wstatus));
        else
            snprintf(m, sizeof m, "analysis process ended without a result (status %d)",
                     WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : -1);
        diag_job_fail(j, TD_EINTERNAL, m);
    }
    free(r->buf);
    r->buf = NULL;
    r->len = r->cap = 0;
}

/* In a new child, before anything else: the parent's handler must never
 * run here (it would stop the other children and remove the parent's
 * temporary), so the signals get their default action, which ends the
 * child at once; and the descriptors only the parent uses are closed (the
 * other children's pipes, the --jsonl temporary, watch's inotify). */
static void child_detach(void)
{
    for (int i = 0; i < 3; i++)
        if (diag_jobs.caught[i])
            signal(diag_job_signals[i], SIG_DFL);
    for (size_t i = 0; i < diag_jobs.nrun; i++)
        if (diag_jobs.run[i].pid > 0)
            close(diag_jobs.run[i].fd);
    if (diag_jobs.of != NULL) {
        int fd = fileno(td_ofile_stream(diag_jobs.of));
        if (fd > STDERR_FILENO)
            close(fd);
    }
    for (int i = 0; i < 2; i++)
        if (diag_jobs.parent_fd[i] >= 0)
            close(diag_jobs.parent_fd[i]);
}

void diag_jobs_catch_signals(void (*const handler[3])(int))
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; i++)
        sigaddset(&sa.sa_mask, diag_job_signals[i]);
    for (int i = 0; i < 3; i++) {
        struct sigaction old;
        if (diag_job_signals[i] == SIGHUP && sigaction(SIGHUP, NULL, &old) == 0 &&
            old.sa_handler == SIG_IGN)
            continue;
        sa.sa_handler = handler[i];
        diag_jobs.caught[i] = sigaction(diag_job_signals[i], &sa, NULL) == 0;
    }
}

int diag_job_start(const diag_scan_opts *o, const char *path, const td_analysis_result *baseline,
                   size_t job, diag_running *r)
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
        /* watch: a child finishes its recording whatever the signal to the
         * watcher's process group (Ctrl-C, systemd's stop): the watcher
         * decides, and waits for it. */
        if (o->once) {
            signal(SIGINT, SIG_IGN);
            signal(SIGTERM, SIG_IGN);
            signal(SIGHUP, SIG_IGN);
            signal(SIGIO, SIG_IGN); /* a lease break is no reason to die */
        }
        sigprocmask(SIG_SETMASK, &old, NULL);
        close(p[0]);
        child_run(o, path, baseline, p[1]);
    }
    int saved = errno;
    close(p[1]);
    if (pid < 0)
        close(p[0]);
    else
        *r = (diag_running){.pid = pid, .fd = p[0], .job = job};
    sigprocmask(SIG_SETMASK, &old, NULL);
    errno = saved;
    return pid < 0 ? -1 : 0;
}

/* waitid with WNOWAIT first, signals free: the child stays a zombie, so
 * its pid cannot be reused while it is still in run[]; then the reaping
 * and the freeing of the slot happen together with the signals held. */
int diag_job_reap(diag_running *r)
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

int diag_job_drain(diag_running *r)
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

void diag_scan_begin(diag_scan_opts *o, diag_scan_args *a)
{
    memset(a, 0, sizeof *a);
    a->jobs_max = 1;
    td_alarm_config_init(&a->alarm);
    diag_input_init(&o->in);
    o->in.cfg = o->pcfg.analysis; /* with a machine description's settings */
    o->in.pcfg = &o->pcfg;        /* the machine-knowledge options go there */
}

int diag_scan_option(diag_scan_opts *o, diag_scan_args *a, int c, const char *arg)
{
    int r;
    if ((r = diag_input_option(&o->in, c, arg)) != 0 ||
        (r = diag_outputs_option(&o->outs, c, arg)) != 0 ||
        (r = diag_baseline_input_option(&a->bin, c, arg)) != 0 ||
        (r = diag_alarm_option(&a->alarm, c, arg)) != 0)
        return r;
    long whole;
    double pct;
    switch (c) {
    case 'j':
        if (diag_opt_whole("j", arg, 0, 4096, &whole) != 0)
            return -1;
        a->jobs_max = whole;
        return 1;
    case DIAG_OPT_SCAN_BASELINE:
        a->baseline = arg;
        return 1;
    case DIAG_OPT_SCAN_JSONL:
        a->jsonl = arg;
        return 1;
    case DIAG_OPT_SCAN_BASELINE_TOL:
        if (diag_opt_number("baseline-speed-tol", arg, 0.01, 99, &pct) != 0)
            return -1;
        o->pcfg.rules.baseline_speed_tolerance = pct / 100.0;
        return 1;
    default:
        return 0;
    }
}

int diag_scan_finish(diag_scan_opts *o, diag_scan_args *a, const char *cmd)
{
    if (o->outs.report_path != NULL || o->outs.text_path != NULL)
        return diag_usage_error("%s writes JSON Lines; --report and --text are for single "
                                "recordings", cmd);
    if (o->outs.have_recorded_at)
        return diag_usage_error("%s takes each recording's time from its file; drop "
                                "--recorded-at", cmd);
    if (diag_input_finish(&o->in) != 0)
        return td_error_exit_code(TD_EUSAGE);
    o->pcfg.analysis = o->in.cfg;
    o->pcfg.calibration = o->in.cal;
    o->in.pcfg = NULL; /* it pointed into o, which the caller may copy */
    td_error cerr;
    if (td_pipeline_config_finish(&o->pcfg, &cerr) != TD_OK)
        return diag_usage_error("%s", cerr.msg);
    if (a->jobs_max == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        a->jobs_max = n > 0 ? n : 1;
    }
    return 0;
}

void diag_job_fail(diag_job *j, td_status code, const char *message)
{
    j->done = true;
    j->ok = false;
    j->outcome = DIAG_JOB_ANALYSED;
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

void diag_job_clear(diag_job *j)
{
    free(j->path);
    free(j->line);
    free(j->message);
    memset(j, 0, sizeof *j);
}

char *diag_escaped(const char *text)
{
    size_t n = td_report_escape_text(NULL, 0, text) + 1;
    char *e = malloc(n);
    if (e != NULL)
        td_report_escape_text(e, n, text);
    return e;
}
