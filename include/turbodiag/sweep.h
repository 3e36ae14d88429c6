/*
 * Parameter sweeps of the simulator (docs/simulate.md "simulate sweep").
 *
 * A SWEEP.ini names a base machine description, fixed overrides and the
 * parameters to vary; td_sweep_load() expands it into cases (a full grid of
 * value lists and ranges, or a Latin hypercube with a seed).
 * td_sweep_prepare() writes the sweep folder: one command line per case in
 * commands.txt (each writes CASE.tmp and renames it to CASE when the
 * simulation is complete, and does nothing when CASE is already complete),
 * the Slurm job-array script sweep.sbatch that runs line
 * $SLURM_ARRAY_TASK_ID of commands.txt, pending.txt (the lines of the cases
 * not yet complete) and manifest.jsonl.  td_sweep_run_parallel() hands
 * pending.txt to GNU parallel; td_sweep_write_manifest() records the status
 * of every case from the folders.
 *
 * Ownership: td_sweep_load() allocates; td_sweep_free() frees (NULL-safe).
 */
#ifndef TURBODIAG_SWEEP_H
#define TURBODIAG_SWEEP_H

#include <stddef.h>
#include <stdint.h>
#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TD_SWEEP_MAX_PARAMS 8
#define TD_SWEEP_MAX_KEYS 8
#define TD_SWEEP_MAX_VALUES 1000
#define TD_SWEEP_MAX_CASES 100000
/* Exit status of `simulate sweep` when some cases did not complete. */
#define TD_SWEEP_EXIT_INCOMPLETE 9

typedef struct td_sweep td_sweep;

/* Read and expand SWEEP.ini.  Relative paths in it are relative to its own
 * folder.  NULL with err naming file:line on failure. */
td_sweep *td_sweep_load(const char *path, td_error *err);
void td_sweep_free(td_sweep *s);

size_t td_sweep_ncases(const td_sweep *s);
size_t td_sweep_nparams(const td_sweep *s);
const char *td_sweep_param_name(const td_sweep *s, size_t p);
double td_sweep_case_value(const td_sweep *s, size_t icase, size_t p);
/* The sweep folder (absolute). */
const char *td_sweep_dir(const td_sweep *s);
/* 1 when the case's folder holds a complete simulate output. */
int td_sweep_case_done(const td_sweep *s, size_t icase);

/* Create the sweep folder, remove the temporaries of unfinished cases and
 * write commands.txt, pending.txt, sweep.sbatch and manifest.jsonl (each
 * through a temporary name).  simulate_bin is the absolute path of the
 * simulate program the command lines call.  *pending gets the number of
 * cases not yet complete. */
td_status td_sweep_prepare(td_sweep *s, const char *simulate_bin, size_t *pending,
                           td_error *err);

/* Rewrite manifest.jsonl atomically with every case's status: "done" when
 * its folder is complete, otherwise "pending", or "failed" when failed is
 * nonzero (after a run).  *ndone gets the complete cases. */
td_status td_sweep_write_manifest(const td_sweep *s, int failed, size_t *ndone, td_error *err);

/* Run `parallel -j JOBS --joblog DIR/joblog.txt [--bar] < DIR/pending.txt`
 * and wait for it; progress bar when bar is nonzero.  *exit_status gets
 * parallel's exit status (the number of failed jobs, 0 when all
 * succeeded; 255 or more: parallel itself failed).  TD_EIO when parallel
 * cannot be started. */
td_status td_sweep_run_parallel(const td_sweep *s, unsigned jobs, int bar, int *exit_status,
                                td_error *err);

/* Latin hypercube: the documented small PRNG (splitmix64, Steele, Lea and
 * Flood 2014) that draws the designs, exposed for tests. */
uint64_t td_sweep_rng_next(uint64_t *state);

#ifdef __cplusplus
}
#endif
#endif
