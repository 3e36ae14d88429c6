/*
 * The analysis processes of diagnose scan and diagnose watch (one piece of
 * code for both): each recording is analysed in a child process (fork)
 * that reports through a pipe, a fixed record (diag_job_msg) then the JSON
 * line.  Processes rather than threads because FFTW's planner is not
 * thread-safe and because a recording that crashes its analysis must not
 * take the others with it.
 *
 * The parent keeps its children in a table of slots (diag_running) that
 * its signal handler may read (diag_jobs): changed only with SIGINT,
 * SIGTERM and SIGHUP held, so the handler sees each change whole.
 *
 * Ownership: a diag_job's path, line and message are malloc'ed and freed
 * by diag_job_clear(); a slot's buffer is freed by diag_job_finish().
 */
#ifndef TD_DIAGNOSE_SCANJOB_H
#define TD_DIAGNOSE_SCANJOB_H

#include "alarms.h"
#include <stdbool.h>
#include <stddef.h>
#include <sys/types.h>

#include "outputs.h"
#include "turbodiag/analysis.h"
#include "turbodiag/error.h"
#include "turbodiag/ofile.h"
#include "turbodiag/pipeline.h"
#include "turbodiag/rules.h"

/* How the children of a run analyse. */
typedef struct diag_scan_opts {
    diag_input in;
    diag_outputs outs;
    td_pipeline_config pcfg;     /* in.cfg and in.cal with the rules       */
    /* diagnose watch: once = true.  The child takes the recording under an
     * exclusive flock(2) (so that two processes never diagnose the same
     * file at once, a killed watcher's orphans included), refuses a file
     * still open for writing (a read lease cannot be had: status busy),
     * skips one whose content is already in --history (status known), and
     * after the history commit writes the JSON line itself to line_fd, whole,
     * under an exclusive flock of line_fd.  scan: false, the parent writes
     * the lines in the order of the recordings. */
    bool once;
    int line_fd;
} diag_scan_opts;

/* The options scan and watch share beyond the analysis ones (codes clear
 * of outputs.h's and of each subcommand's own). */
enum { DIAG_OPT_SCAN_BASELINE = 760, DIAG_OPT_SCAN_JSONL, DIAG_OPT_SCAN_BASELINE_TOL };

#define DIAG_SCAN_LONG_OPTIONS                                                \
    DIAG_INPUT_LONG_OPTIONS, DIAG_OUTPUT_LONG_OPTIONS, DIAG_BASELINE_LONG_OPTIONS, \
    {"baseline", required_argument, NULL, DIAG_OPT_SCAN_BASELINE},            \
    {"jsonl", required_argument, NULL, DIAG_OPT_SCAN_JSONL},                  \
    {"baseline-speed-tol", required_argument, NULL, DIAG_OPT_SCAN_BASELINE_TOL}, \
    DIAG_ALARM_LONG_OPTIONS, {"help", no_argument, NULL, 'h'}

typedef struct diag_scan_args {
    long jobs_max;               /* -j N; 0 becomes one per CPU at finish  */
    const char *baseline;        /* --baseline REC|DIR                      */
    const char *jsonl;           /* --jsonl FILE                            */
    diag_baseline_input bin;     /* --baseline-variable, --baseline-rate    */
    td_alarm_config alarm;       /* --mqtt, --topic, --on-alarm, ...        */
} diag_scan_args;

/* Before the options: a's defaults, and o's analysis input over o->pcfg as
 * the caller set it up (td_pipeline_config_init, and a machine description
 * applied when there is one). */
void diag_scan_begin(diag_scan_opts *o, diag_scan_args *a);

/* Handle option c of the shared ones: 1 handled, 0 not one, -1 a bad value
 * (message printed). */
int diag_scan_option(diag_scan_opts *o, diag_scan_args *a, int c, const char *arg);

/* After the options: refuse those that are for single recordings, combine
 * the calibration and check the pipeline's settings, and turn -j 0 into
 * the number of CPUs.  0, or the exit status after a printed message; cmd
 * names the subcommand ("scan"). */
int diag_scan_finish(diag_scan_opts *o, diag_scan_args *a, const char *cmd);

/* What happened to a job in once mode, besides an analysis. */
enum { DIAG_JOB_ANALYSED = 0, DIAG_JOB_KNOWN = 1, DIAG_JOB_BUSY = 2, DIAG_JOB_GONE = 3 };

typedef struct diag_job {
    char *path;
    const td_analysis_result *baseline; /* its baseline, NULL for none      */
    /* Filled from the child's report. */
    bool done, ok;
    int outcome;                 /* DIAG_JOB_*                              */
    int exit_code;
    char verdict[8];
    char levels[TD_RULES_FAULT_COUNT][16];
    char zone[4];
    char *line;                  /* the JSON line, malloc'ed                */
    char *message;               /* error message, malloc'ed                */
} diag_job;

typedef struct diag_running {
    pid_t pid;                   /* 0: the slot is free                      */
    int fd;
    size_t job;                  /* the caller's index of the job            */
    char *buf;
    size_t len, cap;
} diag_running;

/* What the signal handlers read: a child is in run[] from the moment it
 * exists until it is reaped (never a pid that could already belong to
 * another process), and tmp names scan's --jsonl temporary until it is
 * committed.  keep_fd[] are descriptors only the parent uses (watch's
 * inotify descriptor), closed in every child. */
typedef struct diag_job_table {
    diag_running *run;           /* nrun slots                               */
    size_t nrun;
    td_ofile *of;                /* --jsonl being written (scan)             */
    const char *tmp;             /* its temporary (NULL if written in place) */
    bool caught[3];              /* which of diag_job_signals[] are caught  */
    int parent_fd[2];            /* -1 when unused                           */
} diag_job_table;

extern diag_job_table diag_jobs;
extern const int diag_job_signals[3];   /* SIGINT, SIGTERM, SIGHUP */

/* Install handler[i] for diag_job_signals[i], each blocking the three while
 * it runs, and note which were installed (diag_jobs.caught: the children
 * reset those).  SIGHUP stays ignored when the caller ignores it (nohup).
 * SIGINT is caught even when ignored on entry, as a shell starts background
 * commands: a script's kill -INT must act as SIGTERM does (simulate does
 * the same). */
void diag_jobs_catch_signals(void (*const handler[3])(int));

/* Start the analysis of path in a child, in slot r (the job's index is
 * kept in r->job).  -1 (errno set) when no process could be made. */
int diag_job_start(const diag_scan_opts *o, const char *path, const td_analysis_result *baseline,
                   size_t job, diag_running *r);

/* Read what the child sent; 1 once its pipe is at end of file. */
int diag_job_drain(diag_running *r);

/* Wait for a child that closed its pipe and free its slot; returns its
 * wait status. */
int diag_job_reap(diag_running *r);

/* Turn a finished child's bytes and wait status into the job's result. */
void diag_job_finish(diag_job *j, diag_running *r, int wstatus);

/* A job that ends without a child: failed, with its message and JSON error
 * line. */
void diag_job_fail(diag_job *j, td_status code, const char *message);

/* Free what the job holds (path, line, message) and zero it. */
void diag_job_clear(diag_job *j);

/* Text from a name for the terminal: control characters escaped
 * (td_report_escape_text); malloc'ed, NULL when out of memory. */
char *diag_escaped(const char *text);

#endif
