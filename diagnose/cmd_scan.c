/*
 * diagnose scan PATH...: every recording under the given files and folders,
 * one JSON line per recording (JSON Lines) and a summary table of verdicts.
 *
 * Each recording is analysed in a child process (fork): -j N keeps N of
 * them running.  Processes rather than threads because FFTW's planner is
 * not thread-safe and because a recording that crashes its analysis must
 * not take the others with it; each child reports through a pipe.  The
 * lines come out in the order of the recordings (sorted within folders),
 * whatever the order the children finish in.  The child's work, the
 * reading of its report and the reaping are shared with diagnose watch
 * (scanjob.c).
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
#include "scanjob.h"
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

enum { OPT_FAIL_ON = 800, OPT_SUMMARY, OPT_FOLLOW_LINKS };

typedef struct scan_list {
    diag_job *jobs;
    size_t n, cap;
} scan_list;

static int list_add(scan_list *l, const char *path)
{
    if (l->n == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 64;
        diag_job *g = realloc(l->jobs, cap * sizeof *g);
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


/* Only async-signal-safe calls (kill, waitpid, unlink, write, _exit). */
static void scan_on_signal(int sig)
{
    int saved = errno;
    for (size_t i = 0; i < diag_jobs.nrun; i++)
        if (diag_jobs.run[i].pid > 0)
            kill(diag_jobs.run[i].pid, sig);
    for (size_t i = 0; i < diag_jobs.nrun; i++)
        if (diag_jobs.run[i].pid > 0)
            while (waitpid(diag_jobs.run[i].pid, NULL, 0) < 0 && errno == EINTR)
                ;
    if (diag_jobs.tmp != NULL)
        unlink(diag_jobs.tmp);
    const char *parts[3] = {"diagnose: scan: interrupted by a signal (",
                            sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "SIGHUP",
                            diag_jobs.tmp != NULL
                                ? "): the analyses were stopped and the --jsonl file not written\n"
                                : "): the analyses were stopped\n"};
    for (int i = 0; i < 3; i++) {
        ssize_t w = write(STDERR_FILENO, parts[i], strlen(parts[i])); /* strlen: safe */
        (void)w;
    }
    errno = saved;
    _exit(8); /* TD_EINTERRUPT's exit status (error.h), a constant here */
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
        const diag_job *j = &l->jobs[i];
        /* A name with a newline or an escape sequence would break the table. */
        char *path = diag_escaped(j->path);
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
            char *msg = diag_escaped(j->message != NULL ? j->message : "");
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
    static const struct option opts[] = {DIAG_SCAN_LONG_OPTIONS,
                                         {"fail-on", required_argument, NULL, OPT_FAIL_ON},
                                         {"summary", required_argument, NULL, OPT_SUMMARY},
                                         {"follow-links", no_argument, NULL, OPT_FOLLOW_LINKS},
                                         {NULL, 0, NULL, 0}};
    diag_scan_opts o;
    memset(&o, 0, sizeof o);
    td_pipeline_config_init(&o.pcfg);
    diag_scan_args sa;
    diag_scan_begin(&o, &sa);
    const char *summary_path = NULL;
    int fail_on = -1; /* td_rules_level, -1: never */
    td_walk_options walk_opt = {.follow_links = false};
    td_alarm *alarm = NULL;
    int c, r;

    optind = 0;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":hj:", opts, NULL)) != -1) {
        if ((r = diag_scan_option(&o, &sa, c, optarg)) != 0) {
            if (r < 0)
                return td_error_exit_code(TD_EUSAGE);
            continue;
        }
        switch (c) {
        case OPT_FAIL_ON:
            if (strcmp(optarg, "watch") == 0)
                fail_on = TD_RULES_WATCH;
            else if (strcmp(optarg, "alert") == 0)
                fail_on = TD_RULES_ALERT;
            else
                return diag_usage_error("--fail-on takes watch or alert (got \"%s\")", optarg);
            break;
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
    if ((r = diag_scan_finish(&o, &sa, "scan")) != 0)
        return r;
    const char *baseline_path = sa.baseline, *jsonl_path = sa.jsonl;
    const diag_baseline_input bin = sa.bin;
    const long jobs_max = sa.jobs_max;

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
    diag_jobs_catch_signals((void (*const[3])(int)){scan_on_signal, scan_on_signal,
                                                     scan_on_signal});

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
            char *msg = diag_escaped(ent[i].message);
            fprintf(stderr, "diagnose: scan: warning: %s\n", msg != NULL ? msg : ent[i].path);
            free(msg);
        } else if ((rc = list_add(&l, ent[i].path)) == 0 && ent[i].kind == TD_WALK_FAILED) {
            diag_job_fail(&l.jobs[l.n - 1], ent[i].code, ent[i].message);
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
    if (rc == 0) {
        int arc = diag_alarm_open(&sa.alarm, o.outs.history_path, &alarm);
        if (arc != 0) {
            list_free(&l);
            diag_baselines_free(&base);
            return arc;
        }
    }
    diag_running *run = NULL;
    if (w == NULL || rc != 0 || (run = calloc((size_t)jobs_max, sizeof *run)) == NULL) {
        td_alarm_free(alarm);
        list_free(&l);
        diag_baselines_free(&base);
        td_error_set(&err, TD_ENOMEM, "out of memory listing the recordings");
        return diag_fail(&err);
    }
    diag_jobs.run = run;
    diag_jobs.nrun = (size_t)jobs_max;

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
            diag_jobs.of = of;
            diag_jobs.tmp = td_ofile_tmp_path(of);
        }
        sigprocmask(SIG_SETMASK, &held, NULL);
        if (of == NULL) {
            td_alarm_free(alarm);
            diag_jobs.run = NULL;
            diag_jobs.nrun = 0;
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
            if (diag_job_start(&o, l.jobs[next].path, l.jobs[next].baseline, next, &run[slot]) != 0) {
                /* No process for it: reported as failed, the rest go on. */
                char m[160];
                snprintf(m, sizeof m, "no analysis process: %s", strerror(errno));
                diag_job_fail(&l.jobs[next], TD_EINTERNAL, m);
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
            diag_running *rr = &run[map[k]];
            if (diag_job_drain(rr)) {
                close(rr->fd);
                int ws = diag_job_reap(rr);
                diag_job_finish(&l.jobs[rr->job], rr, ws);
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
    diag_jobs.of = NULL;
    diag_jobs.tmp = NULL;
    diag_jobs.run = NULL;
    diag_jobs.nrun = 0;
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
            char *msg = diag_escaped(l.jobs[i].message != NULL ? l.jobs[i].message : l.jobs[i].path);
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
