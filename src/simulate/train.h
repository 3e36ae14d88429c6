/*
 * A rotor train with its nonlinear force elements (internal to the simulate
 * module): the finite-element model, and the force elements of
 * src/simulate/element.h (the toothed-wheel coupling, each film bearing)
 * as one td_newmark force callback on the union of their DOFs (a dense
 * block Jacobian, the block the integrator's low-rank path iterates on).
 * With a toothed coupling the two semi-couplings are rigid bodies on the
 * facing rotor ends, the driving and resisting torques a constant load;
 * any other train (a link coupling, none) is the model as built, its
 * elements the film bearings only.  The static equilibrium under gravity
 * (and torque) is what a run starts from.
 *
 * Torque (docs/coupling.md, "The train"): the turbine power P at speed
 * Omega is a torque P / Omega.  The coupling carries the share s of it, so
 * the driver's (HPR) stages put +s P / Omega into the train, spread evenly
 * over that rotor's disks (blade rows); the driven rotor's (MLPR) stages
 * add (1 - s) P / Omega over its disks, and the generator resists
 * -P / Omega at the driven rotor's last node.  These are external torques
 * on the train, not the coupling's torque pair: the shafts twist as they do
 * in service and the coupling carries s P / Omega through its packets.
 * A train without the toothed coupling carries no torque (as the linear
 * model of td_fe_model_build).
 *
 * Ownership: td_simulate_train_alloc allocates everything (model, coupling
 * model, elements, pattern, vectors); td_simulate_train_free (NULL-safe)
 * releases it.  The machine is read during alloc, and its path is borrowed
 * by the elements' messages: it must outlive the train.
 */
#ifndef TD_SIMULATE_TRAIN_H
#define TD_SIMULATE_TRAIN_H

#include <signal.h>
#include <stdint.h>

#include "element.h"
#include "turbodiag/coupling.h"
#include "turbodiag/error.h"
#include "turbodiag/fe.h"
#include "turbodiag/machine.h"
#include "turbodiag/simrun.h"
#include "turbodiag/sparse.h"

typedef enum td_simulate_train_mode {
    /* The elements are the nonlinear force callback (time runs). */
    TD_TRAIN_NONLINEAR,
    /* Each element enters the model as its linearisation (kind->linearise:
     * the coupling's equivalent linear stiffness, each film bearing's
     * coefficients at the static equilibrium of the NONLINEAR train); no
     * callback (modal analysis, and the reference of the linearity
     * test). */
    TD_TRAIN_LINEAR
} td_simulate_train_mode;

typedef struct td_simulate_train {
    td_fe_model *md;                   /* owned                                  */
    int toothed;                    /* 1: the machine's coupling is toothed   */
    td_coupling_model *cm;          /* owned; NULL without a toothed coupling */
    int32_t cdof[TD_COUPLING_NDOF]; /* global DOF of each coupling DOF (toothed) */
    /* Force elements: the coupling first (toothed), then each film bearing
     * in the machine's order. */
    td_element *el;                 /* size nel, owned                        */
    size_t nel;
    /* The union of the elements' DOFs, in element order (a DOF shared by
     * two elements appears once): the DOFs of the Jacobian pattern, and a
     * low-rank block on absolute DOFs (the runs use lr_* below).  With
     * the toothed coupling block[i] = cdof[i] for i < 10. */
    int32_t *block;                 /* size nblock                            */
    int nblock;
    /* The integrator's low-rank block (td_simrun_config block_dofs,
     * block_n, block_partner): the block with each relative element (a
     * film on a pedestal, td_element.relative) on its relative coordinates,
     * journal DOFs with their pedestal DOFs as partners, when no other
     * element shares its DOFs; lr_n <= nblock. */
    int32_t *lr_dofs, *lr_partner;  /* size lr_n                              */
    int lr_n;
    td_sparse_csc *jac;                    /* pattern: a dense block per element (NONLINEAR, nel > 0) */
    int32_t *jmap;                  /* jac entry k -> a * nblock + b (block indices) */
    /* The last callback's failure: fail_rc is the code of the element
     * fail_el (TD_ELEMENT_RETRY or _FATAL; 0: the last call succeeded) and
     * fail its message.  Reset at every call. */
    int fail_rc;
    long fail_el;
    td_error fail;
    double *f_torque_n;             /* size n_dof: driving/resisting torques   */
    double *q_static;               /* size n_dof, after td_simulate_train_static */
    size_t driver, driven;          /* rotor indices (toothed)                */
    double omega_rad_s;
    double spin0_rad;               /* notch angle offset: mean static torsion */
    int32_t pin_dof;                /* torsion DOF held in the static solve, -1: none */
    int static_iterations;
    /* Interruption flag read at every Newton iteration of the static start
     * (td_newmark_static_config.cancel); NULL: never.  Borrowed. */
    volatile sig_atomic_t *cancel;
    /* Statistics of the force callback: calls, and with timing != 0 the
     * time in each element (td_element.eval_s), sampled: one call in 16 is
     * timed and counts 16 times (an estimate, within a few per cent over
     * the thousands of calls of a run). */
    int timing;
    long evals;
} td_simulate_train;

/* Build the train of a machine with a toothed coupling or film bearings
 * (any other machine has no force element: TD_EINVAL).  NULL on failure. */
td_simulate_train *td_simulate_train_alloc(const td_machine *m, td_simulate_train_mode mode,
                                           td_error *err);
void td_simulate_train_free(td_simulate_train *tr);

/* 1 if machine m needs a train (a toothed coupling or a film bearing). */
int td_simulate_train_needed(const td_machine *m);

/* td_newmark_force_fn of the elements (user = the train): gathers each
 * element's DOFs, calls its eval and sums its force and Jacobians into the
 * block.  Returns the first non-zero element code (fail_rc, fail_el and
 * fail say which and why; td_simulate_train_error words it). */
int td_simulate_train_force(void *user, double t_s, const double *q, const double *qd,
                            double *F, double *dFdq_vals, double *dFdqd_vals);

/* Put the train into a run's configuration: the elements as its force
 * callback (td_simulate_train_force, user tr) with their Jacobian
 * pattern, the low-rank block (lr_dofs, lr_n, lr_partner), the torques as
 * the extra load and the static state as the start (after
 * td_simulate_train_static).  cfg borrows from tr. */
void td_simulate_train_simrun(td_simulate_train *tr, td_simrun_config *cfg);

/* Static equilibrium K q = f_gravity + f_torque + F(q) into tr->q_static.
 * With the toothed coupling the train's free rigid torsion is held at
 * pin_dof (the generator end; the net external torque is zero, so the pin
 * carries none), and the start is the linear-coupling solution with the
 * relative twist set to td_coupling_static_twist_rad.  Each element with
 * a provisional stiffness (kind->start_stiffness) enters the starting
 * solution with it and is then placed (kind->place).  NONLINEAR mode
 * only. */
td_status td_simulate_train_static(td_simulate_train *tr, const td_machine *m, td_error *err);

/* Film element i's eight coefficients at the static state (after
 * td_simulate_train_static): K = -dF/dx and C = -dF/dxd of the journal
 * relative to its pedestal, 2x2 row-major (yy, yz, zy, zz), the paper's
 * eq. 3 form.  TD_ERANGE if the state is outside the bore, TD_EINVAL if
 * element i is no film. */
td_status td_simulate_train_film_coefficients(const td_simulate_train *tr, size_t i, double K[4],
                                              double C[4]);

/* After a failed step or static solve: if the last callback failed in an
 * element, replace err by the element's message (naming the bearing, the
 * time) and return its code; otherwise return err's code. */
td_status td_simulate_train_error(const td_simulate_train *tr, td_error *err);

/* Seconds spent in the eval of the elements of one kind (with timing). */
double td_simulate_train_eval_s(const td_simulate_train *tr, const td_element_kind *kind);

/* The 10 coupling DOFs of a full state vector. */
void td_simulate_train_gather(const td_simulate_train *tr, const double *x,
                              double xc[TD_COUPLING_NDOF]);


/*
 * Coupling and bearing outputs of a time run (all CSV, written to
 * temporaries and renamed by td_simulate_trainout_commit; abort removes
 * them):
 *   coupling.csv   every `decimation`-th step: time, semi-coupling
 *                  displacement in the global frame (paper Fig. 6), the
 *                  relative displacement of the traced packets in their
 *                  notch frames (Fig. 7), contact share, dissipated power,
 *                  net coupling force on the driven half
 *   packets.csv    per packet over the record: contact and loaded shares,
 *                  mean and largest force, extremes of the relative
 *                  displacement, dissipated energy
 *   bearings.csv   per bearing: static and mean journal position relative
 *                  to the pedestal (what Table 1 measures), peak-to-peak
 *   train.csv      key,value,unit lines: run statistics and the figures of
 *                  docs/paper-results.md
 * Ownership: open allocates, commit or abort frees (abort NULL-safe).
 */
typedef struct td_simulate_trainout td_simulate_trainout;

/* Running mean and extremes of one sampled quantity (a journal position,
 * a semi-coupling displacement).  NAN results while empty. */
typedef struct td_simulate_range {
    double sum, lo, hi;
    long n;
} td_simulate_range;

void td_simulate_range_init(td_simulate_range *r);
void td_simulate_range_add(td_simulate_range *r, double x);
double td_simulate_range_mean(const td_simulate_range *r);
double td_simulate_range_pp(const td_simulate_range *r);
/* Largest excursion from the mean (an amplitude of the vibration). */
double td_simulate_range_amp(const td_simulate_range *r);

/* Semi-coupling translations traced (global frame): hpr_y, hpr_z (the
 * driver's half), mlpr_y, mlpr_z (the driven half). */
#define TD_TRAINOUT_SEMI 4

/* Packets traced in coupling.csv (1-based): packet 1 as in the paper's
 * Fig. 7, and three more a quarter turn apart. */
#define TD_TRAINOUT_TRACED 4

td_simulate_trainout *td_simulate_trainout_open(const char *dir, const td_machine *m,
                                                td_simulate_train *tr, double dt_s,
                                                int decimation, td_error *err);

/* Pushes before the next one that writes a coupling.csv row (0: the next
 * push does). */
long td_simulate_trainout_until_row(const td_simulate_trainout *to);

/* Ask the toothed element to keep the per-packet states of the step at
 * t_s (the time of the next row, the sample time the caller will push):
 * the row is then written from what the integrator's step computed
 * (td_element_keep) instead of a second evaluation of the coupling.  The
 * caller must push that row before the next step runs.  Arming is
 * optional: a row whose step was not kept (not armed, or a sample that
 * falls between two steps) evaluates the coupling at the pushed state. */
void td_simulate_trainout_arm(td_simulate_trainout *to, double t_s);

/* Rows written from kept states so far (the rest were evaluated again). */
long td_simulate_trainout_kept_rows(const td_simulate_trainout *to);

/* One integration step's state: t and the 10 coupling DOFs and rates.
 * Samples are taken every step; every decimation-th one writes a row of
 * coupling.csv and enters packets.csv, from the states kept at its step
 * (td_simulate_trainout_arm) or else from the coupling evaluated at qc,
 * qdc. */
td_status td_simulate_trainout_push(td_simulate_trainout *to, double t_s,
                                    const double qc[TD_COUPLING_NDOF],
                                    const double qdc[TD_COUPLING_NDOF], td_error *err);

/* The semi-coupling statistics so far (copies) and their names, the same
 * figures train.csv gets as semi_NAME_mean_m, _pp_m and _amp_m.  Call
 * before commit. */
void td_simulate_trainout_semi(const td_simulate_trainout *to,
                               td_simulate_range semi[TD_TRAINOUT_SEMI],
                               const char *names[TD_TRAINOUT_SEMI]);

/* Run statistics for train.csv. */
typedef struct td_simulate_trainout_run {
    double wall_s;
    double simulated_s;
    long steps;
    long newton_iterations;
    long factorizations;
    double coupling_eval_s;
    long coupling_evals;
    int static_iterations;
    /* Journal positions relative to their pedestals over the written
     * record, [2 b] = y and [2 b + 1] = z of bearing b (size 2 nbearings;
     * the caller samples them, for bearings.csv). */
    const td_simulate_range *journal;
} td_simulate_trainout_run;

td_status td_simulate_trainout_commit(td_simulate_trainout *to,
                                      const td_simulate_trainout_run *run, td_error *err);
void td_simulate_trainout_abort(td_simulate_trainout *to);

#endif
