/*
 * Implicit time integration of  M q'' + D q' + K q = P(t) + F(t, q, q')
 * by the Newmark-beta method with Newton-Raphson iteration (paper eq. 10-14),
 * and the static equilibrium  K q = P + F(q)  by Newton's method.
 *
 * M, D (= C + Omega G, assembled by the caller) and K are sparse (td_sparse_csc).
 * The nonlinear force F (bearings, coupling) comes from an optional callback
 * together with its Jacobians dF/dq and dF/dq' on a sparsity pattern declared
 * once at alloc, so that the effective matrix
 *     Keff = M / (beta dt^2) + gamma / (beta dt) (D - dF/dq') + K - dF/dq
 * (4/dt^2 M + 2/dt (D - dF/dq') + K - dF/dq for the default average
 * acceleration beta = 1/4, gamma = 1/2) has a fixed pattern: KLU analyses it
 * once, and it is numerically refactored only when the Jacobian values
 * change.  Without a force callback the system is linear, Keff is factored
 * once for the whole run, and a step costs two sparse products and one solve.
 *
 * Ownership: td_newmark_alloc allocates every workspace; td_newmark_free
 * (NULL-safe) releases them.  The integrator BORROWS M, D and K: they must
 * outlive it.  Their values are read by td_newmark_alloc and on every step;
 * after changing them (e.g. a new speed in D) call td_newmark_matrices_changed.
 * The pointers returned by the state accessors belong to the integrator and
 * stay valid until the next td_newmark_step / td_newmark_set_state* call.
 * Nothing is allocated per step.
 */
#ifndef TURBODIAG_NEWMARK_H
#define TURBODIAG_NEWMARK_H

#include <signal.h>
#include <stddef.h>
#include <stdint.h>
#include "turbodiag/error.h"
#include "turbodiag/sparse.h"

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Nonlinear force callback.  Fill F (size n) with F(t, q, q') and, when the
 * Jacobian arrays are not NULL, their values on the declared pattern:
 * dFdq_vals[k] = dF_i/dq_j and dFdqd_vals[k] = dF_i/dq'_j for the k-th stored
 * entry (i, j) of jac_pattern in CSC order.  Both arrays arrive zeroed, so
 * only nonzero derivatives need writing.  They are NULL when only F is
 * wanted (consistent initial acceleration) or when no pattern was declared.
 * Return 0 on success; any other value aborts the step with TD_EINVAL.
 */
typedef int (*td_newmark_force_fn)(void *user, double t_s, const double *q, /* size n */
                                   const double *qd,                       /* size n */
                                   double *F,                              /* size n */
                                   double *dFdq_vals,  /* size nnz(jac_pattern) or NULL */
                                   double *dFdqd_vals  /* size nnz(jac_pattern) or NULL */);

/* External load callback: fill P (size n) with P(t_s).  Return 0 on success. */
typedef int (*td_newmark_load_fn)(void *user, double t_s, double *P /* size n */);

typedef struct td_newmark_config {
    double dt_s;          /* time step, > 0                                      */
    double beta;          /* Newmark beta, > 0 (default 1/4: average accel.)     */
    double gamma;         /* Newmark gamma, >= 0 (default 1/2)                   */
    /* Newton stops when ||R||_2 <= newton_tol * (||P||_2 + ||F||_2 +
     * ||M q''||_2 + ||D q'||_2 + ||K q||_2 + ||M q'_n||_2 / (beta dt)), with
     * R = P + F - M q'' - D q' - K q the residual of eq. (10) at t + dt and
     * every norm taken at the current iterate: the sum is the size of the
     * forces being balanced.  The last term, the momentum carried into the
     * step, is the size of the pieces q'' is computed from, hence of the
     * residual's round-off; it keeps the test meaningful when the motion
     * passes through equilibrium with all forces near zero.  Default 1e-8. */
    double newton_tol;
    int max_iter;         /* Newton iterations (linear solves) per step, >= 1;
                           * default 20                                          */
    /* A step whose new state holds a non-finite q, q' or q'' or a |q_i| larger
     * than q_limit fails with TD_EDIVERGED.  Default 1e3 (in the units of q:
     * metres / radians for a rotor, a thousand times anything physical). */
    double q_limit;
    td_newmark_force_fn force;  /* optional nonlinear force; NULL: linear system */
    void *force_user;
    /* Pattern (values ignored, n x n) of dF/dq and dF/dq'; NULL: the force
     * declares no Jacobian and Newton uses Keff without it (a fixed-point
     * iteration, slower to converge). */
    const td_sparse_csc *jac_pattern;
    /* Optional load callback, called with t + dt before each step and with t
     * in td_newmark_set_state.  NULL: the caller writes the load vector
     * returned by td_newmark_load (initially zero) before those calls. */
    td_newmark_load_fn load;
    void *load_user;
    /*
     * Optional low-rank nonlinear block: the DOFs (distinct, any order) of a
     * force that depends on and acts on these DOFs only, such as a coupling
     * joining two nodes.  0 / NULL: off (the default).  With it,
     *     Keff = K0 - B J B^T,   K0 = c0 M + c1 D + K (constant),
     * where B selects the block and J = dF/dq + c1 dF/dq' is dense on it.
     * K0 is factored once and the influence vectors W = K0^-T B (block_n
     * transposed solves) and Zb = B^T K0^-1 B are stored.  A step forms the
     * right-hand side b of the linear part, its block part x_lin = W^T b
     * (no solve), runs Newton on the block_n unknowns phi (the block's
     * force):  phi = F(x_lin + Zb phi), tangent I - J Zb, a dense block_n x
     * block_n solve per iteration, and then solves K0 q = b + B phi once.
     * The result is the same Newton solution as the full path (the exact
     * tangent, no refactorization), within the tolerance.
     * Requirements, checked: force and jac_pattern are set and every entry
     * of jac_pattern lies in block x block (TD_EINVAL at alloc); F is zero
     * outside the block (checked on the converged iterate: TD_EINVAL at the
     * step otherwise).  During the
     * iteration the force callback gets q and q' whose entries outside the
     * block are those of the state at the start of the step; it must not
     * depend on them.  The convergence test is ||F - phi||_2 <= newton_tol (||P||_2 +
     * ||F||_2) on the block (the full residual is exactly B (F - phi)).
     */
    const int32_t *block_dofs;  /* size block_n; copied at alloc           */
    int block_n;                /* 0: off; 1..n                              */
    /*
     * Optional partners of the block (NULL: none; else size block_n,
     * copied at alloc): block_partner[a] = -1, or a DOF p (outside the
     * block, partner of no other entry) such that the force depends on the
     * two only through the relative coordinate x_a = q[block_dofs[a]] -
     * q[p] and acts as +F_a on block_dofs[a] and exactly -F_a on p, as an
     * oil film between a journal and its pedestal does.  Column a of B is
     * then e_d - e_p: the block holds one unknown per relative coordinate
     * instead of two absolute ones (a film's 4 DOFs become 2), which the
     * Newton iteration, Zb and W are sized by.  Mathematically the same
     * step; the convergence test uses ||B (F - phi)||_2 and ||B F||_2, the
     * full vectors as without partners.  The callback gets a q (and q')
     * whose partner entries are those of the start of the step and whose
     * block entries carry the relative motion; a force that depends on
     * the split breaks the formulation.  Checked: F[p] = -F[d] exactly on
     * the converged iterate (TD_EINVAL otherwise); Jacobian entries on p's
     * row or column are not read (they follow from the d x d ones).
     */
    const int32_t *block_partner;
} td_newmark_config;

/* Fill cfg with the defaults above for a time step dt_s (no callbacks). */
void td_newmark_config_init(td_newmark_config *cfg, double dt_s);

typedef struct td_newmark td_newmark;

/* Check cfg, build the union pattern of M, D, K and the Jacobian, analyse it
 * and (for a linear system) factor Keff.  D may be NULL (no damping).  M, D,
 * K must be square of one size.  NULL on failure. */
td_newmark *td_newmark_alloc(const td_newmark_config *cfg, const td_sparse_csc *M, const td_sparse_csc *D,
                             const td_sparse_csc *K, td_error *err);
void td_newmark_free(td_newmark *nm);

/* Re-read the values of M, D, K (same patterns) and refactor Keff. */
td_status td_newmark_matrices_changed(td_newmark *nm, td_error *err);

/* The load vector P (size n) used when cfg.load is NULL. */
double *td_newmark_load(td_newmark *nm);

/* Set time, displacement and velocity, and compute the consistent
 * acceleration from  M q'' = P(t) + F(t, q, q') - D q' - K q  (needs M
 * nonsingular: TD_ESINGULAR otherwise).  Also resets the step count. */
td_status td_newmark_set_state(td_newmark *nm, double t_s, const double *q, const double *qd,
                               td_error *err);
/* As td_newmark_set_state with a given acceleration (e.g. for a singular M). */
td_status td_newmark_set_state_full(td_newmark *nm, double t_s, const double *q,
                                    const double *qd, const double *qdd, td_error *err);

/* Advance one step of dt_s.  TD_ENOTCONV when Newton has not met newton_tol
 * after max_iter iterations, TD_EDIVERGED when the state blows up (see
 * q_limit); the messages name the step and time.  On failure the state stays
 * at the last completed step. */
td_status td_newmark_step(td_newmark *nm, td_error *err);

int32_t td_newmark_n(const td_newmark *nm);          /* number of DOF           */
double td_newmark_t(const td_newmark *nm);           /* current time, s         */
const double *td_newmark_q(const td_newmark *nm);    /* size n                  */
const double *td_newmark_qd(const td_newmark *nm);   /* size n                  */
const double *td_newmark_qdd(const td_newmark *nm);  /* size n                  */
/* Newton iterations (linear solves) of the last step: 1 for a linear system,
 * 0 if the predictor already met the tolerance. */
int td_newmark_last_iterations(const td_newmark *nm);
/* ||R|| / scale at the end of the last step (see newton_tol); 0 for a
 * linear system, whose single direct solve is not re-checked (that would
 * cost three more products per step for a round-off figure). */
double td_newmark_last_residual(const td_newmark *nm);
long td_newmark_total_steps(const td_newmark *nm);      /* since set_state */
long td_newmark_total_iterations(const td_newmark *nm); /* since set_state */
long td_newmark_total_factorizations(const td_newmark *nm); /* since alloc */
/* After a TD_EDIVERGED step: the DOF that blew up (-1 otherwise), so that a
 * caller who knows the model can name it. */
int32_t td_newmark_diverged_dof(const td_newmark *nm);

/*
 * Compare a force callback's Jacobians with central finite differences at
 * (t_s, q, qd).  *max_rel_err receives the largest |J_analytic - J_fd| over
 * ALL n x n entries of dF/dq and of dF/dq', each divided by the largest
 * magnitude found in that Jacobian (analytic or difference); entries outside
 * jac_pattern count as analytic zeros, so a missing pattern entry shows up.
 * *worst_i, *worst_j (may be NULL) receive where it occurred (-1 if all
 * zero).  The difference step is eps^(1/3) max(|q_j|, 1).  Allocates scratch.
 */
td_status td_newmark_check_jacobian(const td_newmark_config *cfg, int32_t n, double t_s,
                                    const double *q, const double *qd, double *max_rel_err,
                                    int32_t *worst_i, int32_t *worst_j, td_error *err);

/* Static equilibrium  K q = P + F(t_s, q, 0)  by Newton's method. */
typedef struct td_newmark_static_config {
    double tol;          /* ||R|| <= tol (||P|| + ||F|| + ||K q||), default 1e-10 */
    int max_iter;        /* default 50                                         */
    double t_s;          /* time passed to the force callback                  */
    /* Optional; called with q' = 0, and only dFdq_vals is used.  A
     * positive return (SUNDIALS' recoverable failure: the trial point is
     * outside the force's domain) cuts the Newton step, halved back towards
     * the last iterate down to 1/1024 of it; a negative one, a positive one
     * at the initial guess or after the last cut stops the solve with
     * TD_EINVAL. */
    td_newmark_force_fn force;
    void *force_user;
    const td_sparse_csc *jac_pattern;   /* as in td_newmark_config                    */
    /* Optional: the share lambda in (0, 1] of the Newton step dq (size n)
     * to take from q, called with force_user before every update.  A force
     * that exists only in part of the space (an oil film inside its
     * clearance) limits the step so that no iterate leaves it; NULL: full
     * steps. */
    double (*step_limit)(void *user, const double *q, const double *dq);
    /* Optional interruption flag, read before every Newton iteration: when
     * it is non-zero the solve stops with TD_EINTERRUPT (the caller sets it
     * from a signal handler; the library installs none).  NULL: never. */
    volatile sig_atomic_t *cancel;
} td_newmark_static_config;

void td_newmark_static_config_init(td_newmark_static_config *cfg);

/* Solve for q (size n): on entry the initial guess, on return the
 * equilibrium.  *iterations (may be NULL) receives the Newton iterations.
 * TD_ENOTCONV if max_iter is exhausted, TD_ESINGULAR for a singular
 * tangent stiffness, TD_EINTERRUPT when cfg->cancel was set.  Allocates and frees its own workspace. */
td_status td_newmark_static_solve(const td_newmark_static_config *cfg, const td_sparse_csc *K, const double *P,
                          double *q, int *iterations, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
