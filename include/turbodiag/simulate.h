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

/* Damped modes at speed_rad_s as JSON (path NULL or "-": stdout).
 * opts (may be NULL; out_dir unused): cancel is read before writing, and
 * progress gets TD_SIMULATE_MODAL before the eigenvalue solve (one LAPACK
 * call, which nothing interrupts) and TD_SIMULATE_WRITE before the output
 * is opened, so that a front end knows when a temporary may exist. */
td_status td_simulate_modal(const td_machine *m, double speed_rad_s, const char *path,
                            const td_simulate_opts *opts, td_error *err);

/* Campbell diagram over [lo, hi] rad/s in nsteps >= 2 speeds, with the 1X
 * critical speeds, as CSV (path NULL or "-": stdout).  opts as for
 * td_simulate_modal; cancel is also read between two speeds. */
td_status td_simulate_campbell(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nsteps, const char *path, const td_simulate_opts *opts,
                               td_error *err);

#ifdef __cplusplus
}
#endif
#endif
