/*
 * Time response of an assembled rotor model (turbodiag/fe.h) at constant
 * spin speed: start from the static equilibrium under gravity (and any
 * nonlinear forces at rest), integrate
 *     M q'' + (C + Omega G) q' + K q = f_gravity
 *                                      + Omega^2 (Fc cos(Omega t) + Fs sin(Omega t))
 *                                      + F(t, q, q')
 * with Newmark-beta (turbodiag/newmark.h), and sample probes at a fixed rate.
 *
 * Only these fields of td_fe_model are read: n_dof, M, K, C, G (C and G may be
 * NULL), f_gravity_n, f_unbalance_cos, f_unbalance_sin (NULL: zero).  The
 * model must outlive the run object; its matrices are read at alloc (D =
 * C + Omega G is copied) and M, K on every step.
 *
 * Ownership: td_simrun_alloc allocates everything (including the static
 * solve and the integrator); td_simrun_free (NULL-safe) releases it.  The
 * caller owns the output array of td_simrun_run.
 */
#ifndef TURBODIAG_SIMRUN_H
#define TURBODIAG_SIMRUN_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>
#include "turbodiag/error.h"
#include "turbodiag/fe.h"
#include "turbodiag/machine.h"
#include "turbodiag/newmark.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One probe reads  x[dof] - x[ref_dof]  where x is q, q' or q'' by kind;
 * dof or ref_dof = -1 stands for ground (reads 0). */
typedef struct td_simrun_probe {
    int32_t dof;
    int32_t ref_dof;
    td_sensor_kind kind;
} td_simrun_probe;

/* Map a machine sensor onto the model's DOFs: a pedestal sensor reads the
 * housing (ground, i.e. 0, when the bearing has no pedestal mass), a journal
 * sensor the journal relative to its pedestal, a node sensor the rotor node. */
td_status td_simrun_probe_from_sensor(const td_fe_model *md, const td_sensor *s,
                                      td_simrun_probe *p, td_error *err);

typedef struct td_simrun_config {
    double speed_rad_s;     /* spin speed Omega, >= 0                          */
    double dt_s;            /* integration step, > 0                           */
    double sample_rate_hz;  /* output rate, > 0; samples between steps are
                             * interpolated (cubic Hermite in q and q',
                             * linear in q'', all from the two step ends)   */
    double settle_s;        /* simulated before the first sample, so that the
                             * start-up transient of the unbalance decays;
                             * >= 0                                           */
    int static_start;       /* 1 (default): start at the static equilibrium;
                             * 0: start at q = 0                              */
    /* Optional nonlinear forces (bearings, toothed coupling) with their
     * Jacobian pattern, as in td_newmark_config. */
    td_newmark_force_fn force;
    void *force_user;
    const td_sparse_csc *jac_pattern;
    double newton_tol;      /* default as td_newmark_config_init              */
    int max_iter;           /* default as td_newmark_config_init              */
    double q_limit;         /* default as td_newmark_config_init              */
    /* Optional low-rank nonlinear block of the force (td_newmark_config
     * block_dofs / block_n): the DOFs the force acts on, e.g. the 10 DOFs of
     * a toothed coupling.  Borrowed until td_simrun_alloc returns. */
    const int32_t *block_dofs;
    int block_n;
    const int32_t *block_partner; /* NULL or size block_n (td_newmark_config) */
    /* Optional constant load (size n_dof, borrowed for the life of the run)
     * added to P(t) and to the static load: e.g. the driving and resisting
     * torques of a train.  NULL: none. */
    const double *f_extra_n;
    /* Optional start state (size n_dof, copied at alloc): when not NULL the
     * run starts from q_start at rest instead of solving the static
     * equilibrium (the caller solved it, e.g. with a constraint on a free
     * rigid-body mode); td_simrun_static_q returns it. */
    const double *q_start;
    /* Optional speed ramp (run-up, coast-down): when ramp_rad_s2 > 0 the
     * speed is speed_rad_s until ramp_start_s, then changes at
     * ramp_rad_s2 toward speed_end_rad_s (>= 0) and holds there.  The
     * rotor's angle is the integral of that speed (phi = Omega t at
     * constant speed); the unbalance load becomes
     *     Omega^2 (Fc cos phi + Fs sin phi) + Omega' (Fc sin phi - Fs cos phi)
     * (the tangential part m e Omega' of the unbalance's acceleration),
     * and D = C + Omega G follows the speed: it is refactored before a
     * step once the speed has moved by 1e-4 of the ramp's top speed since
     * the last factorization (and at the ramp's end).  For linear models;
     * a force callback gets the same t but no speed. */
    double speed_end_rad_s;
    double ramp_rad_s2;
    double ramp_start_s;
    /* Optional interruption flag (borrowed for the life of the run), read
     * before every integration step and every Newton iteration of the
     * static start: when it is non-zero the call under way stops with
     * TD_EINTERRUPT, the state left at the last completed step.  It is
     * meant to be set from a signal handler that the caller installs; the
     * library installs none.  NULL: never. */
    volatile sig_atomic_t *cancel;
    /* Optional progress report, called every TD_SIMRUN_PROGRESS_STEPS
     * integration steps with the simulated time reached (the settling time
     * included) and progress_user.  NULL: none. */
    void (*progress)(void *user, double t_s);
    void *progress_user;
} td_simrun_config;

/* Steps between two progress calls: a few milliseconds of computing on a
 * train model, so that a progress display stays live at any step size. */
#define TD_SIMRUN_PROGRESS_STEPS 256

void td_simrun_config_init(td_simrun_config *cfg, double speed_rad_s, double dt_s,
                           double sample_rate_hz);

typedef struct td_simrun td_simrun;

/* Check the configuration, solve the static equilibrium and set up the
 * integrator.  probes (size nprobes >= 1) are copied.  NULL on failure. */
td_simrun *td_simrun_alloc(const td_simrun_config *cfg, const td_fe_model *md,
                           const td_simrun_probe *probes, size_t nprobes, td_error *err);
void td_simrun_free(td_simrun *sr);

/* Produce the next nsamples samples into out (size nsamples * nprobes,
 * sample-major: out[k * nprobes + p]).  The first call integrates through
 * the settling time first; later calls continue where the previous ended,
 * so a long record can be produced in chunks.  Sample k (counted over all
 * calls) is taken at t = settle + k / sample_rate_hz.  TD_EINTERRUPT when
 * cfg.cancel was set (the samples before the interruption are in out, and
 * td_simrun_samples_done counts them). */
td_status td_simrun_run(td_simrun *sr, double *out, size_t nsamples, td_error *err);

/* Static equilibrium the run started from (size n_dof). */
const double *td_simrun_static_q(const td_simrun *sr);
/* Samples produced so far, and the time of sample k. */
size_t td_simrun_samples_done(const td_simrun *sr);
double td_simrun_sample_time(const td_simrun *sr, size_t k);
/* Speed profile of the run (constant, or the ramp of the configuration):
 * the spin speed, its rate and the rotor's angle at time t_s >= 0. */
double td_simrun_speed_rad_s(const td_simrun_config *cfg, double t_s);
double td_simrun_accel_rad_s2(const td_simrun_config *cfg, double t_s);
double td_simrun_angle_rad(const td_simrun_config *cfg, double t_s);
/* The load P(t_s) of the run (size n_dof): gravity, the extra load and
 * the unbalance at the profile's speed, rate and angle, as the integrator
 * gets it. */
void td_simrun_load(const td_simrun *sr, double t_s, double *P);
/* The integrator, for its statistics (iterations, current state). */
const td_newmark *td_simrun_integrator(const td_simrun *sr);

#ifdef __cplusplus
}
#endif
#endif
