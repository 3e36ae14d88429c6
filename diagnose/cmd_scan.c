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
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common.h"
#include "outputs.h"
#include "turbodiag/history.h"
#include "turbodiag/ofile.h"
#include "turbodiag/report.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"

/* Exit statuses of scan beyond the common table (README "diagnose scan"). */
#define SCAN_EXIT_FAILED 9     /* one or more recordings not analysed       */
#define SCAN_EXIT_FAIL_ON 10   /* a verdict reached --fail-on               */
#define SCAN_EXIT_BOTH 11      /* both of the above                         */
#define SCAN_EXIT_UNKNOWN 12   /* all analysed, none reached --fail-on, and
                                  for one or more no rule could be evaluated */
/* Folder depth limit: far deeper than any archive, it stops symlink loops. */
#define SCAN_MAX_DEPTH 32

static const char usage_text[] =
    "usage: diagnose scan [options] PATH...\n"
    "Analyses every recording under the files and folders given (folders are\n"
    "searched recursively for .wav .flac .rf64 .w64 .csv .aif .aiff .caf; files\n"
    "named on the command line are always taken).  Writes one JSON line per\n"
    "recording and a summary table of verdicts; a recording that fails is\n"
    "reported and the rest go on.\n"
    "\n"
    "  -j N                 analyse N recordings at once (0: one per CPU; default 1)\n"
    "  --baseline REC       healthy recording of the same sensor for every recording\n"
    "  --fail-on watch|alert  exit 10 when any fault verdict is at least this\n"
    "  --jsonl FILE         JSON Lines there instead of standard output\n"
    "  --summary FILE|-     summary table there (default standard error; - stdout)\n"
    "  --history FILE.db    append every analysed recording to the history\n"
    "  --machine-name NAME  --sensor NAME   stored with each recording\n"
    "  --baseline-speed-tol PCT  refuse the baseline for a recording whose shaft\n"
    "                       speed differs by more than PCT % (default 5)\n"
    "exit status: 0 all analysed; 9 some failed; 10 --fail-on reached; 11 both;\n"
    "12 all analysed but some verdicts unknown (no rule could be evaluated); 1 usage.\n";

enum { OPT_BASELINE = 800, OPT_FAIL_ON, OPT_JSONL, OPT_SUMMARY, OPT_BASELINE_TOL };

typedef struct scan_job {
    char *path;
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

static bool is_recording_name(const char *name)
{
    static const char *const ext[] = {".wav", ".flac", ".rf64", ".w64", ".csv",
                                      ".aif", ".aiff", ".caf"};
    size_t n = strlen(name);
    for (size_t i = 0; i < sizeof ext / sizeof ext[0]; i++) {
        size_t e = strlen(ext[i]);
        if (n > e && strcasecmp(name + n - e, ext[i]) == 0)
            return true;
    }
    return false;
}

static int name_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Recordings under dir, sorted by name at each level. */
static int walk(scan_list *l, const char *dir, int depth)
{
    if (depth > SCAN_MAX_DEPTH)
        return 0;
    DIR *d = opendir(dir);
    if (d == NULL)
        return list_add(l, dir); /* reported as a failed recording */
    char **names = NULL;
    size_t n = 0, cap = 0;
    struct dirent *de;
    int rc = 0;
    while ((de = readdir(d)) != NULL) {
        if (de->d_name[0] == '.')
            continue; /* ., .. and hidden files (temporaries, .git) */
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            char **g = realloc(names, cap * sizeof *g);
            if (g == NULL) {
                rc = -1;
                break;
            }
            names = g;
        }
        if ((names[n] = strdup(de->d_name)) == NULL) {
            rc = -1;
            break;
        }
        n++;
    }
    closedir(d);
    qsort(names, n, sizeof *names, name_cmp);
    for (size_t i = 0; i < n && rc == 0; i++) {
        size_t len = strlen(dir) + strlen(names[i]) + 2;
        char *p = malloc(len);
        if (p == NULL) {
            rc = -1;
            break;
        }
        snprintf(p, len, "%s%s%s", dir, dir[strlen(dir) - 1] == '/' ? "" : "/", names[i]);
        struct stat sb;
        if (stat(p, &sb) == 0 && S_ISDIR(sb.st_mode))
            rc = walk(l, p, depth + 1);
        else if (is_recording_name(names[i]))
            rc = list_add(l, p);
        free(p);
    }
    for (size_t i = 0; i < n; i++)
        free(names[i]);
    free(names);
    return rc;
}

typedef struct scan_opts {
    diag_input in;
    diag_outputs outs;
    const td_analysis_result *baseline;
    td_rules_config rules;
    td_severity_config sev;
} scan_opts;

static void set_text(char *dst, size_t n, const char *src)
{
    snprintf(dst, n, "%s", src);
}

/* The child: analyse one recording, report through fd, never return. */
static void child_run(const scan_opts *o, const char *path, int fd)
{
    scan_msg msg;
    memset(&msg, 0, sizeof msg);
    td_error err;
    td_error_clear(&err);
    char *line = NULL;
    size_t line_len = 0;
    FILE *mem = open_memstream(&line, &line_len);
    td_analysis_result res;
    td_rules_result rules;
    td_severity_result vz;
    td_status st = mem != NULL ? TD_OK : td_error_set(&err, TD_ENOMEM, "out of memory");
    if (st == TD_OK)
        st = td_analysis_run(path, &o->in.cfg, &res, &err);
    bool have_res = st == TD_OK;
    if (st == TD_OK &&
        (st = td_rules_evaluate(&o->rules, &res.features,
                                o->baseline != NULL ? &o->baseline->features : NULL, &rules,
                                &err)) != TD_OK && o->baseline != NULL)
        td_error_prefix(&err, "%s against baseline %s: ", path, o->baseline->path);
    if (st == TD_OK) {
        bool have_vz = isfinite(res.velocity_rms_m_s) &&
                       td_severity_velocity(&o->sev, res.velocity_rms_m_s, &vz, NULL) == TD_OK;
        for (int f = 0; f < TD_RULES_FAULT_COUNT; f++) {
            const td_rules_flag *fl = &rules.flags[f];
            set_text(msg.levels[f], sizeof msg.levels[f],
                     fl->evaluated ? td_rules_level_name(fl->level) : "-");
        }
        set_text(msg.verdict, sizeof msg.verdict, td_rules_level_name(td_rules_overall(&rules)));
        set_text(msg.zone, sizeof msg.zone, have_vz ? td_severity_zone_name(vz.zone) : "-");
        td_report rep = {.current = &res,
                         .calibration = &o->in.cal,
                         .baseline = o->baseline,
                         .rules = &rules,
                         .velocity_zone = have_vz ? &vz : NULL,
                         .machine_name = o->outs.machine_name,
                         .sensor_name = o->outs.sensor};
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
        td_analysis_result_free(&res);
    free(line);
    _exit(bad ? 7 : td_status_exit_code(st));
}

typedef struct running {
    pid_t pid;
    int fd;
    size_t job;
    char *buf;
    size_t len, cap;
} running;

/* Turn a finished child's bytes and wait status into the job's result. */
static void finish_job(scan_job *j, running *r, int wstatus)
{
    j->done = true;
    if (r->len >= sizeof(scan_msg)) {
        scan_msg msg;
        memcpy(&msg, r->buf, sizeof msg);
        j->ok = msg.status == TD_OK;
        j->exit_code = td_status_exit_code((td_status)msg.status);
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
        j->exit_code = td_status_exit_code(TD_EINTERNAL);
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

static int start_job(const scan_opts *o, scan_list *l, size_t job, running *r)
{
    int p[2];
    if (pipe(p) != 0)
        return -1;
    fflush(NULL); /* nothing buffered is written twice */
    pid_t pid = fork();
    if (pid < 0) {
        close(p[0]);
        close(p[1]);
        return -1;
    }
    if (pid == 0) {
        close(p[0]);
        child_run(o, l->jobs[job].path, p[1]);
    }
    close(p[1]);
    *r = (running){.pid = pid, .fd = p[0], .job = job};
    return 0;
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

static const char *short_path(const char *p, size_t width)
{
    size_t n = strlen(p);
    return n > width ? p + (n - width) : p;
}

static void write_summary(FILE *f, const scan_list *l)
{
    size_t ok = 0, failed = 0, counts[4] = {0, 0, 0, 0};
    fprintf(f, "%-44s %-9s %-9s %-9s %-9s %-4s %s\n", "recording", "fretting", "misalign",
            "unbalance", "looseness", "zone", "verdict");
    for (size_t i = 0; i < l->n; i++) {
        const scan_job *j = &l->jobs[i];
        if (j->ok) {
            ok++;
            fprintf(f, "%-44s %-9s %-9s %-9s %-9s %-4s %s\n", short_path(j->path, 44),
                    j->levels[0], j->levels[1], j->levels[2], j->levels[3], j->zone, j->verdict);
            for (int k = 0; k < 4; k++)
                if (strcmp(j->verdict, td_rules_level_name((td_rules_level)k)) == 0)
                    counts[k]++;
        } else {
            failed++;
            fprintf(f, "%-44s FAILED: %s\n", short_path(j->path, 44),
                    j->message != NULL ? j->message : "");
        }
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
                                         {"baseline-speed-tol", required_argument, NULL,
                                          OPT_BASELINE_TOL},
                                         {"help", no_argument, NULL, 'h'},
                                         {NULL, 0, NULL, 0}};
    scan_opts o;
    memset(&o, 0, sizeof o);
    diag_input_init(&o.in);
    td_rules_config_default(&o.rules);
    td_severity_config_default(&o.sev);
    const char *baseline_path = NULL, *jsonl_path = NULL, *summary_path = NULL;
    int fail_on = -1; /* td_rules_level, -1: never */
    long jobs_max = 1;
    int c, r;
    double v;

    optind = 0;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "hj:", opts, NULL)) != -1) {
        if ((r = diag_input_option(&o.in, c, optarg)) != 0) {
            if (r < 0)
                return td_status_exit_code(TD_EUSAGE);
            continue;
        }
        if ((r = diag_outputs_option(&o.outs, c, optarg)) != 0) {
            if (r < 0)
                return td_status_exit_code(TD_EUSAGE);
            continue;
        }
        switch (c) {
        case 'j':
            if (diag_opt_number("j", optarg, 0, 4096, &v) != 0 || v != floor(v))
                return diag_usage_error("-j needs a whole number of processes (got \"%s\")",
                                        optarg);
            jobs_max = (long)v;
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
        case OPT_BASELINE_TOL:
            if (diag_opt_number("baseline-speed-tol", optarg, 0.01, 99, &v) != 0)
                return td_status_exit_code(TD_EUSAGE);
            o.rules.baseline_speed_tolerance = v / 100.0;
            break;
        case OPT_SUMMARY:
            summary_path = optarg;
            break;
        case 'h':
            fputs(usage_text, stdout);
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
        return td_status_exit_code(TD_EUSAGE);
    if (jobs_max == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        jobs_max = n > 0 ? n : 1;
    }

    td_error err;
    td_error_clear(&err);
    td_analysis_result base;
    memset(&base, 0, sizeof base);
    if (baseline_path != NULL) {
        if (td_analysis_run(baseline_path, &o.in.cfg, &base, &err) != TD_OK)
            return diag_fail(&err);
        o.baseline = &base;
    }
    /* Open (and create) the history once here, so that a bad path fails
     * the scan at once rather than every recording. */
    if (o.outs.history_path != NULL) {
        td_history *h = td_history_open(o.outs.history_path, &err);
        if (h == NULL) {
            td_analysis_result_free(&base);
            return diag_fail(&err);
        }
        td_history_close(h);
    }

    scan_list l = {0};
    int rc = 0;
    for (int i = optind; i < argc && rc == 0; i++) {
        struct stat sb;
        if (stat(argv[i], &sb) == 0 && S_ISDIR(sb.st_mode))
            rc = walk(&l, argv[i], 0);
        else
            rc = list_add(&l, argv[i]);
    }
    if (rc != 0) {
        td_analysis_result_free(&base);
        td_error_set(&err, TD_ENOMEM, "out of memory listing the recordings");
        return diag_fail(&err);
    }

    FILE *out = stdout;
    td_ofile *of = NULL;
    if (jsonl_path != NULL && strcmp(jsonl_path, "-") != 0) {
        if ((of = td_ofile_open(jsonl_path, &err)) == NULL) {
            td_analysis_result_free(&base);
            return diag_fail(&err);
        }
        out = td_ofile_stream(of);
    }

    running *run = calloc((size_t)jobs_max, sizeof *run);
    size_t next = 0, emitted = 0, active = 0;
    int status = 0;
    while ((next < l.n || active > 0) && run != NULL) {
        while (active < (size_t)jobs_max && next < l.n) {
            size_t slot = 0;
            while (run[slot].pid != 0)
                slot++;
            if (start_job(&o, &l, next, &run[slot]) != 0) {
                /* No process for it: reported as failed, the rest go on. */
                l.jobs[next].done = true;
                l.jobs[next].exit_code = td_status_exit_code(TD_EINTERNAL);
                l.jobs[next].message = strdup(strerror(errno));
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
                int ws = 0;
                close(rr->fd);
                while (waitpid(rr->pid, &ws, 0) < 0 && errno == EINTR)
                    ;
                finish_job(&l.jobs[rr->job], rr, ws);
                rr->pid = 0;
                active--;
            }
        }
        /* Lines in the order of the recordings. */
        while (emitted < l.n && l.jobs[emitted].done) {
            if (l.jobs[emitted].line != NULL)
                fputs(l.jobs[emitted].line, out);
            emitted++;
        }
        fflush(out);
    }
    free(run);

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
    if (of != NULL && td_ofile_commit(of, &err) != TD_OK)
        status = diag_fail(&err);
    sigprocmask(SIG_SETMASK, &old, NULL);

    FILE *sf = stderr;
    if (summary_path != NULL && strcmp(summary_path, "-") == 0)
        sf = stdout;
    else if (summary_path != NULL && (sf = fopen(summary_path, "w")) == NULL) {
        fprintf(stderr, "diagnose: %s: cannot write the summary: %s\n", summary_path,
                strerror(errno));
        sf = stderr;
    }
    write_summary(sf, &l);
    if (sf != stderr && sf != stdout)
        fclose(sf);
    for (size_t i = 0; i < l.n; i++) {
        if (!l.jobs[i].ok)
            fprintf(stderr, "diagnose: scan: %s\n",
                    l.jobs[i].message != NULL ? l.jobs[i].message : l.jobs[i].path);
        free(l.jobs[i].path);
        free(l.jobs[i].line);
        free(l.jobs[i].message);
    }
    free(l.jobs);
    td_analysis_result_free(&base);
    if (status != 0)
        return status;
    return any_failed    ? (any_fail_on ? SCAN_EXIT_BOTH : SCAN_EXIT_FAILED)
           : any_fail_on ? SCAN_EXIT_FAIL_ON
           : any_unknown ? SCAN_EXIT_UNKNOWN
                         : 0;
}
