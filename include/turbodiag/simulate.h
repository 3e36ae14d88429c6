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

typedef struct td_simulate_opts {
    const char *out_dir;            /* existing folder for the outputs        */
    /* Polled between output blocks: when it becomes non-zero the run stops
     * with TD_EINTERRUPT and removes every temporary (set it from a signal
     * handler).  NULL: never. */
    volatile sig_atomic_t *cancel;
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
 * warmup_s + duration_s; the warm-up is simulated but not written.  Nothing
 * appears in out_dir unless the whole run succeeds.  summary may be NULL. */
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

/* Damped modes at speed_rad_s as JSON (path NULL or "-": stdout), with the
 * count asked for and found, and a warning naming each mode whose damping
 * ratio is zero or negative (unstable at that speed).  opts and summary
 * may be NULL. */
td_status td_simulate_modal(const td_machine *m, double speed_rad_s,
                            const td_simulate_modal_opts *opts, const char *path,
                            td_simulate_modal_summary *summary, td_error *err);

/* Campbell diagram over [lo, hi] rad/s in nsteps >= 2 speeds, modes
 * tracked by MAC, the order-line crossings of every tracked mode and the
 * onsets of instability, as CSV (path NULL or "-": stdout); a warning for
 * each onset and each mode unstable at the machine's running speed. */
td_status td_simulate_campbell(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nsteps, const td_simulate_modal_opts *opts,
                               const char *path, td_simulate_modal_summary *summary,
                               td_error *err);

#ifdef __cplusplus
}
#endif
#endif
