/*
 * simulate's jobs on a machine description: the time response written to
 * an output folder, the damped modes at the running speed, and the Campbell
 * diagram.  Each job builds the finite-element model itself, runs, writes
 * its outputs atomically and frees everything; the front end only parses
 * arguments and prints messages.
 */
#ifndef TURBODIAG_SIMULATE_H
#define TURBODIAG_SIMULATE_H

#include <signal.h>
#include <stddef.h>

#include "turbodiag/error.h"
#include "turbodiag/machine.h"
#include "turbodiag/unbalance.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The phases of a time run, in order, as reported to a progress callback. */
typedef enum td_simulate_phase {
    TD_SIMULATE_STATIC,  /* building the model, static equilibrium       */
    TD_SIMULATE_WARMUP,  /* simulating warmup_s, not written             */
    TD_SIMULATE_RUN,     /* simulating duration_s, written               */
    TD_SIMULATE_WRITE,   /* finishing the files, putting DIR in place    */
    TD_SIMULATE_MODAL    /* modal or Campbell eigenvalue solves          */
} td_simulate_phase;

/* Name of a phase for messages ("static start", "warm-up", ...). */
const char *td_simulate_phase_name(td_simulate_phase phase);

typedef struct td_simulate_progress {
    td_simulate_phase phase;
    double t_s;        /* simulated time reached (warm-up included), s    */
    double warmup_s;   /* where the written part starts                   */
    double end_s;      /* warmup_s + duration_s                           */
} td_simulate_progress;

/* Called at the start of every phase and, while integrating, every
 * TD_SIMRUN_PROGRESS_STEPS steps (a few milliseconds).  It runs on the
 * run's thread; it may print but must not call back into the run. */
typedef void (*td_simulate_progress_fn)(void *user, const td_simulate_progress *p);

typedef struct td_simulate_opts {
    /* The output folder: created, or replaced as a whole when it holds
     * nothing but a previous run (turbodiag/rundir.h). */
    const char *out_dir;
    /* Read before every integration step, every Newton iteration of the
     * static start and between the output files: when it becomes non-zero
     * the run stops with TD_EINTERRUPT, removes every temporary and leaves
     * out_dir as it was.  It is meant to be set from a signal handler that
     * the caller installs (the library installs none).  NULL: never. */
    volatile sig_atomic_t *cancel;
    td_simulate_progress_fn progress; /* NULL: none                          */
    void *progress_user;
} td_simulate_opts;

typedef struct td_simulate_summary {
    size_t n_dof;
    size_t steps;
    size_t newton_iterations;
    size_t factorizations;
    size_t output_frames;
    double wall_s;
} td_simulate_summary;

/* Time response: every [sensor] as <name>.wav (float32, SI units), all of
 * them in sensors.csv with a time column, and summary.json (machine,
 * parameters, run statistics, static journal positions).  The run covers
 * warmup_s + duration_s; the warm-up is simulated but not written.  The
 * files are written into a temporary folder beside out_dir that takes its
 * place at the end in one rename (turbodiag/rundir.h, which also lists the
 * refusals: TD_EINVAL when out_dir holds files simulate did not write or
 * the machine file): out_dir is the previous run or the new one, never a
 * mix, and a failed or interrupted run leaves it as it was.  summary may
 * be NULL. */
td_status td_simulate_run(const td_machine *m, const td_simulate_opts *opts,
                          td_simulate_summary *summary, td_error *err);

/* Modes asked for by default: --modal (every mode of interest below the
 * tooth-mesh band of a two-rotor train, as before --modes existed) and
 * --campbell (the lateral and torsional modes of a train up to a few times
 * its running speed). */
#define TD_SIMULATE_MODAL_MODES 64
#define TD_SIMULATE_CAMPBELL_MODES 16
/* Order lines a Campbell diagram takes at most. */
#define TD_SIMULATE_MAX_ORDERS 8
/* Warnings a modal job returns at most. */
#define TD_SIMULATE_MAX_WARNINGS 16
#define TD_SIMULATE_WARNING_MAX 320

typedef struct td_simulate_modal_opts {
    size_t nmodes;                  /* modes per speed; 0: the default       */
    int method;                     /* td_modal_method; 0 (auto) by size     */
    const double *orders;           /* Campbell order lines; NULL: 1X only   */
    size_t norders;
    /* Campbell: bisect every onset of instability on the solver (1) or only
     * interpolate between grid speeds (0). */
    int refine_onsets;
    /* Campbell: also the diagram as an HTML page there (NULL: none). */
    const char *html_path;
} td_simulate_modal_opts;

typedef struct td_simulate_modal_summary {
    const char *method;             /* dense | sparse (static string)        */
    size_t modes_requested;
    size_t modes_found;             /* Campbell: the fewest at any speed     */
    size_t ncritical, nonsets, nunstable;
    double wall_s;
    size_t nwarnings;
    char warnings[TD_SIMULATE_MAX_WARNINGS][TD_SIMULATE_WARNING_MAX];
} td_simulate_modal_summary;

/* The unbalance response of a machine (src/simulate/unbalance_job.c: the
 * bearings linearised at the train's static equilibrium, then
 * turbodiag/unbalance.h) from its [rotor] unbalance lines at
 * its displacement [sensor]s over nspeeds >= 2 speeds lo..hi rad/s, with
 * the peaks and API 684 margins from its running speed.  Allocates *out;
 * free with td_unbalance_result_free (NULL-safe).  TD_EINVAL (message
 * naming the file) without unbalance or without a displacement sensor. */
td_status td_simulate_unbalance_machine(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nspeeds, td_unbalance_result **out, td_error *err);

/* The same with the margins taken from an operating range
 * [min_operating_rad_s, max_operating_rad_s] instead of the running speed
 * (a variable-speed machine: N_min and N_mcs of API 617); TD_EINVAL unless
 * 0 < min <= max. */
td_status td_simulate_unbalance_machine_range(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                     size_t nspeeds, double min_operating_rad_s,
                                     double max_operating_rad_s, td_unbalance_result **out,
                                     td_error *err);

/* simulate --unbalance-response: td_simulate_unbalance_machine (above) written as JSON to json_path and/or as CSV to csv_path (each
 * NULL: not written, "-": standard output; both NULL: JSON on standard
 * output).  Nothing is written unless the whole computation succeeds.
 * opts (may be NULL; out_dir unused) as for td_simulate_modal: progress
 * gets TD_SIMULATE_MODAL before the sweep and TD_SIMULATE_WRITE before the
 * first output is opened; cancel is read between the two. */
td_status td_simulate_unbalance(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                size_t nspeeds, const char *json_path, const char *csv_path,
                                const td_simulate_opts *opts, td_error *err);

/* The same with an operating range for the margins (as
 * td_simulate_unbalance_machine_range). */
td_status td_simulate_unbalance_range(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                      size_t nspeeds, double min_operating_rad_s,
                                      double max_operating_rad_s, const char *json_path,
                                      const char *csv_path, const td_simulate_opts *opts,
                                      td_error *err);

/* Damped modes at speed_rad_s as JSON (path NULL or "-": stdout), with the
 * count asked for and found, and a warning naming each mode whose damping
 * ratio is zero or negative (unstable at that speed).  mopts, opts and
 * summary may be NULL.  opts (out_dir unused): cancel is read after the
 * eigenvalue solve (one LAPACK or ARPACK call, which nothing interrupts),
 * and progress gets TD_SIMULATE_MODAL before it and TD_SIMULATE_WRITE
 * before the output is opened, so that a front end knows when a temporary
 * may exist. */
td_status td_simulate_modal(const td_machine *m, double speed_rad_s,
                            const td_simulate_modal_opts *mopts, const char *path,
                            const td_simulate_opts *opts, td_simulate_modal_summary *summary,
                            td_error *err);

/* Campbell diagram over [lo, hi] rad/s in nsteps >= 2 speeds, modes
 * tracked by MAC, the order-line crossings of every tracked mode and the
 * onsets of instability, as CSV (path NULL or "-": stdout); a warning for
 * each onset and each mode unstable at the machine's running speed.  opts
 * as for td_simulate_modal; cancel is also read before each speed's
 * solve. */
td_status td_simulate_campbell(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nsteps, const td_simulate_modal_opts *mopts,
                               const char *path, const td_simulate_opts *opts,
                               td_simulate_modal_summary *summary,
                               td_error *err);

#ifdef __cplusplus
}
#endif
#endif
