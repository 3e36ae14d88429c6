/*
 * bin/simulate: arguments, messages and exit codes around the library's
 * jobs (turbodiag/simulate.h).  Exit statuses are those of the status table
 * in include/turbodiag/error.h, listed in README.md.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/error.h"
#include "turbodiag/machine.h"
#include "turbodiag/parse.h"
#include "turbodiag/simulate.h"
#include "turbodiag/units.h"

static const char usage_text[] =
    "usage: simulate [options] MACHINE.ini\n"
    "Builds the finite-element model of the train described in MACHINE.ini\n"
    "(docs/machine.md) and runs one job:\n"
    "  -o DIR, --output DIR       time response: every [sensor] as DIR/NAME.wav\n"
    "                             (float32, SI units), DIR/sensors.csv and\n"
    "                             DIR/summary.json (the default job).  DIR is\n"
    "                             created, or replaced as a whole when it holds a\n"
    "                             previous run; files of others in it are refused\n"
    "  --modal                    damped modes at the running speed, JSON\n"
    "  --campbell LO:HI:STEPS     modes over LO..HI rpm in STEPS speeds and the\n"
    "                             1X critical speeds, CSV\n"
    "  --json FILE / --csv FILE   where --modal / --campbell write (default stdout)\n"
    "overrides (as if they were the last line of their section):\n"
    "  --speed-rpm R  --duration-s S  --dt-s S  --warmup-s S\n"
    "  --set 'SECTION.KEY=VALUE'  e.g. --set 'bearing B1.kzz_n_m=2e8'\n"
    "  -h, --help\n";

enum {
    OPT_MODAL = 256,
    OPT_CAMPBELL,
    OPT_JSON,
    OPT_CSV,
    OPT_SPEED,
    OPT_DURATION,
    OPT_DT,
    OPT_WARMUP,
    OPT_SET
};

static const struct option long_opts[] = {
    {"output", required_argument, NULL, 'o'},
    {"modal", no_argument, NULL, OPT_MODAL},
    {"campbell", required_argument, NULL, OPT_CAMPBELL},
    {"json", required_argument, NULL, OPT_JSON},
    {"csv", required_argument, NULL, OPT_CSV},
    {"speed-rpm", required_argument, NULL, OPT_SPEED},
    {"duration-s", required_argument, NULL, OPT_DURATION},
    {"dt-s", required_argument, NULL, OPT_DT},
    {"warmup-s", required_argument, NULL, OPT_WARMUP},
    {"set", required_argument, NULL, OPT_SET},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
static int usage_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("simulate: ", stderr);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputs("\n(see simulate --help)\n", stderr);
    return td_status_exit_code(TD_EUSAGE);
}

static void end_progress(void);

static int fail(const td_error *err)
{
    end_progress();
    fprintf(stderr, "simulate: %s\n", err->msg[0] ? err->msg : td_status_str(err->code));
    return td_status_exit_code(err->code);
}

/* Set by SIGINT/SIGTERM/SIGHUP; the run polls it at every step and Newton
 * iteration and removes its temporaries before returning TD_EINTERRUPT. */
static volatile sig_atomic_t interrupted;

/* For --modal and --campbell: 1 while the job computes, when no file of
 * its exists yet and a signal can end the process at once (the one
 * eigenvalue solve of --modal is a LAPACK call that nothing interrupts);
 * 0 once the job has said it begins writing (TD_SIMULATE_WRITE), from when
 * the signal only sets the flag so that the temporary is removed. */
static volatile sig_atomic_t exit_at_once;

static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
    if (exit_at_once)
        _exit(td_status_exit_code(TD_EINTERRUPT));
}

static void modal_progress(void *user, const td_simulate_progress *p)
{
    (void)user;
    if (p->phase == TD_SIMULATE_WRITE)
        exit_at_once = 0;
}

/* ---- progress on a terminal ----------------------------------------------
 * One line on stderr, rewritten in place at most PROGRESS_PERIOD_S apart:
 * the phase, simulated seconds out of the total, the rate (simulated
 * seconds per wall second) and the time left at that rate.  Only when
 * stderr is a terminal: a log file or a pipe gets no carriage returns. */
#define PROGRESS_PERIOD_S 0.25
/* No line at all for runs shorter than this: they end before it helps. */
#define PROGRESS_DELAY_S 1.0

typedef struct progress_state {
    double t0_wall, last_wall;
    double t0_sim;     /* simulated time when the rate's window started */
    int shown;         /* a line is on the terminal                     */
} progress_state;

static progress_state progress_st;

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void end_progress(void)
{
    if (progress_st.shown) {
        fputs("\r\033[K", stderr);
        progress_st.shown = 0;
    }
}

static void show_progress(void *user, const td_simulate_progress *p)
{
    progress_state *ps = user;
    double now = wall_now();
    if (now - ps->t0_wall < PROGRESS_DELAY_S || now - ps->last_wall < PROGRESS_PERIOD_S)
        return;
    ps->last_wall = now;
    double elapsed = now - ps->t0_wall;
    double rate = elapsed > 0 ? (p->t_s - ps->t0_sim) / elapsed : 0.0;
    fprintf(stderr, "\rsimulate: %s: %.4g of %.4g s simulated", td_simulate_phase_name(p->phase),
            p->t_s, p->end_s);
    if (p->phase != TD_SIMULATE_STATIC && p->phase != TD_SIMULATE_WRITE && rate > 0) {
        double left = (p->end_s - p->t_s) / rate;
        fprintf(stderr, ", %.3g s/s, %.0f s left", rate, left);
    }
    fputs("\033[K", stderr);
    fflush(stderr);
    ps->shown = 1;
}

/* Overrides collected from the command line: the strings live as long as
 * main (argv, or the buffers below). */
#define MAX_OVERRIDES 64
#define OVERRIDE_TEXT 320

int main(int argc, char **argv)
{
    td_machine_override ovr[MAX_OVERRIDES];
    char ovr_text[MAX_OVERRIDES][OVERRIDE_TEXT];
    size_t novr = 0;
    const char *out_dir = NULL, *json_path = NULL, *csv_path = NULL;
    int modal = 0, campbell = 0;
    double c_lo = 0, c_hi = 0, c_steps = 0;
    int c;

    opterr = 0;
    while ((c = getopt_long(argc, argv, "ho:", long_opts, NULL)) != -1) {
        const char *key = NULL;
        switch (c) {
        case 'o':
            out_dir = optarg;
            break;
        case OPT_MODAL:
            modal = 1;
            break;
        case OPT_CAMPBELL:
            if (sscanf(optarg, "%lf:%lf:%lf", &c_lo, &c_hi, &c_steps) != 3 || c_lo < 0 ||
                c_hi <= c_lo || c_steps < 2 || c_steps > 100000)
                return usage_error("--campbell takes RPM_LO:RPM_HI:STEPS with 0 <= LO < HI and "
                                   "STEPS >= 2 (got \"%s\")",
                                   optarg);
            campbell = 1;
            break;
        case OPT_JSON:
            json_path = optarg;
            break;
        case OPT_CSV:
            csv_path = optarg;
            break;
        case OPT_SPEED:
            key = "machine.speed_rpm";
            break;
        case OPT_DURATION:
            key = "simulation.duration_s";
            break;
        case OPT_DT:
            key = "simulation.dt_s";
            break;
        case OPT_WARMUP:
            key = "simulation.warmup_s";
            break;
        case OPT_SET:
            if (novr >= MAX_OVERRIDES)
                return usage_error("at most %d overrides", MAX_OVERRIDES);
            ovr[novr++].assignment = optarg;
            break;
        case 'h':
            fputs(usage_text, stdout);
            return 0;
        case ':':
            return usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return usage_error("unknown option %s", argv[optind - 1]);
        }
        if (key != NULL) {
            if (novr >= MAX_OVERRIDES)
                return usage_error("at most %d overrides", MAX_OVERRIDES);
            snprintf(ovr_text[novr], OVERRIDE_TEXT, "%s=%s", key, optarg);
            ovr[novr].assignment = ovr_text[novr];
            novr++;
        }
    }
    if (optind != argc - 1)
        return usage_error(optind >= argc ? "give one MACHINE.ini" : "give exactly one MACHINE.ini");
    if (modal + campbell + (out_dir != NULL) != 1)
        return usage_error("choose one job: -o DIR (time response), --modal or --campbell");

    {
        /* From here on a signal asks the job to stop and clean up, even
         * one that arrives while the model is still being built.  No
         * SA_RESTART: a blocking call returns EINTR rather than finishing
         * first.  A signal inherited blocked is unblocked (and, if already
         * pending, taken at once) so that it cannot be held off. */
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_signal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, NULL);
        sigaction(SIGTERM, &sa, NULL);
        sigaction(SIGHUP, &sa, NULL);
        sigset_t set;
        sigemptyset(&set);
        sigaddset(&set, SIGINT);
        sigaddset(&set, SIGTERM);
        sigaddset(&set, SIGHUP);
        sigprocmask(SIG_UNBLOCK, &set, NULL);
    }

    td_error err;
    td_error_clear(&err);
    td_machine *m = td_machine_load(argv[optind], ovr, novr, &err);
    if (m == NULL)
        return fail(&err);
    for (size_t i = 0; i < m->nwarnings; i++)
        fprintf(stderr, "simulate: warning: %s\n", m->warnings[i]);

    td_status st;
    if (modal || campbell) {
        td_simulate_opts mopts = {.cancel = &interrupted, .progress = modal_progress};
        if (interrupted) {
            td_machine_free(m);
            td_error_set(&err, TD_EINTERRUPT, "%s: interrupted while loading; nothing written",
                         argv[optind]);
            return fail(&err);
        }
        exit_at_once = 1;
        if (modal)
            st = td_simulate_modal(m, m->speed_rad_s, json_path, &mopts, &err);
        else
            st = td_simulate_campbell(m, td_rpm_to_rad_s(c_lo), td_rpm_to_rad_s(c_hi),
                                      (size_t)c_steps, csv_path, &mopts, &err);
        exit_at_once = 0;
    } else {
        td_simulate_opts opts = {.out_dir = out_dir, .cancel = &interrupted};
        if (isatty(STDERR_FILENO)) {
            progress_st.t0_wall = wall_now();
            opts.progress = show_progress;
            opts.progress_user = &progress_st;
        }
        td_simulate_summary sum;
        st = td_simulate_run(m, &opts, &sum, &err);
        end_progress();
        if (st == TD_OK)
            fprintf(stderr,
                    "simulate: %s: %zu steps, %.2f Newton iterations per step, %.1f s wall; "
                    "wrote %zu frames per sensor to %s/\n",
                    m->name, sum.steps,
                    sum.steps ? (double)sum.newton_iterations / (double)sum.steps : 0.0,
                    sum.wall_s, sum.output_frames, out_dir);
    }
    td_machine_free(m);
    return st == TD_OK ? 0 : fail(&err);
}
