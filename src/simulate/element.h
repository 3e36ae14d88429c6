/*
 * Force elements of a rotor train (internal to the simulate module): each
 * nonlinear element (the toothed-wheel coupling, a film bearing, later a
 * seal or a rub) is a handler table in the manner of sox's effect
 * handlers, td_element_kind, plus its own state.  The train
 * (src/simulate/train.c) knows elements only through the table: it takes
 * the union of their DOFs as the nonlinear block the integrator's
 * low-rank path iterates on, sums their forces and dense Jacobians there,
 * adds their linearisations to the model for --modal, and takes the
 * smallest of their step limits in the static solve.
 *
 * Every handler works on the element's own DOFs only, in the order of
 * td_element.dof: q, qd, dq and F are vectors of size ndof, Jacobians and
 * linearisations ndof x ndof row-major (entry [a * ndof + b] = d F_a /
 * d q_b).  The train gathers and scatters.
 *
 * Return codes, SUNDIALS style (CVODE's right-hand side: 0 ok, > 0
 * recoverable, < 0 unrecoverable):
 *   TD_ELEMENT_OK (0)     the outputs are filled;
 *   TD_ELEMENT_RETRY (>0) the state is outside the element's domain (a
 *                         journal at its bore): the outputs are undefined,
 *                         and the caller may cut its step and try again
 *                         (the static Newton solve halves the step back
 *                         towards the last iterate, see td_newmark_static_solve);
 *                         where no cut is possible (a fixed time step) it
 *                         fails like a fatal code;
 *   TD_ELEMENT_FATAL (<0) the element cannot be evaluated at all (a state
 *                         that is not finite, a broken configuration): the
 *                         run stops.
 * On a non-zero code the handler words the message in err (naming the
 * machine file, line and the element, e.g. the bearing), and the train
 * keeps it for the caller.
 *
 * Ownership: a constructor (td_element_toothed_init, td_element_film_init)
 * fills a td_element that the caller allocated (the train keeps an array)
 * and allocates the element's state; td_element_free releases the state
 * (NULL-safe, also on a td_element whose constructor failed or that was
 * only zeroed), never the td_element itself.  What a constructor borrows is
 * said at the constructor.
 */
#ifndef TD_SIMULATE_ELEMENT_H
#define TD_SIMULATE_ELEMENT_H

#include <stdint.h>

#include "turbodiag/coupling.h"
#include "turbodiag/error.h"
#include "turbodiag/machine.h"

#define TD_ELEMENT_OK 0
#define TD_ELEMENT_RETRY 1
#define TD_ELEMENT_FATAL (-1)

/* Most DOFs one element acts on (the coupling's 10: two nodes of five). */
#define TD_ELEMENT_MAX_DOF 16

typedef struct td_element_kind {
    const char *name; /* "toothed coupling", "film bearing"                  */
    /* Force F(t, q, qd) and, when J and Jd are not NULL, dF/dq and dF/dqd.
     * Hot path: called at every Newton iteration of every step. */
    int (*eval)(void *self, double t_s, const double *q, const double *qd, double *F, double *J,
                double *Jd, td_error *err);
    /* Stiffness K = -dF/dq and damping C = -dF/dqd of the element
     * linearised at the static state q (qd = 0), for modal analysis.  q is
     * NULL when no static state was solved; a kind that needs one sets
     * linearise_needs_static and returns TD_ELEMENT_FATAL on NULL. */
    int (*linearise)(void *self, const double *q, double *K, double *C, td_error *err);
    int linearise_needs_static;
    /* The share lambda in (0, 1] of a static Newton step dq from q that
     * keeps the element inside its domain.  NULL: 1 (no limit). */
    double (*step_limit)(void *self, const double *q, const double *dq);
    /* Provisional linear stiffness of the element for the starting
     * solution of the static solve (ndof x ndof, added to the model's K).
     * NULL: none. */
    void (*start_stiffness)(void *self, double *K);
    /* From that starting solution q, move the element's DOFs to where the
     * element alone carries the load its provisional spring carried (a
     * start inside the domain, near the answer).  NULL: q stays. */
    int (*place)(void *self, double *q, td_error *err);
    void (*free)(void *self);
} td_element_kind;

typedef struct td_element {
    const td_element_kind *kind; /* NULL: empty (never constructed)         */
    void *self;                  /* the kind's state, owned                  */
    int ndof;
    int32_t dof[TD_ELEMENT_MAX_DOF]; /* global DOF of each element DOF       */
    int at[TD_ELEMENT_MAX_DOF];      /* its index in the train's block       */
    /* The entry of the train's Jacobian pattern (CSC value index) of each
     * element Jacobian entry [a * ndof + b] (set by the train): the force
     * callback adds the element's Jacobians there directly. */
    int32_t jk[TD_ELEMENT_MAX_DOF * TD_ELEMENT_MAX_DOF];
    /* 1: ndof is even and the force depends on q only through q[dof[a]] -
     * q[dof[a + ndof/2]] (a < ndof/2), acting as +F_a on dof[a] and exactly
     * -F_a on dof[a + ndof/2]: a film between its journal and pedestal.
     * The integrator's block then carries the relative coordinates only. */
    int relative;
    size_t bearing;              /* machine bearing index (film bearings)    */
    /* Statistics kept by the train: calls and seconds in eval (timed only
     * when the train's timing is on, and then one call in 16, see
     * td_simulate_train.timing). */
    long evals;
    double eval_s;
} td_element;

extern const td_element_kind td_element_toothed_kind;
extern const td_element_kind td_element_film_kind;

/* The toothed-wheel coupling on its 10 DOFs (cdof, in the coupling's DOF
 * order): eval calls td_coupling_eval at spin angle Omega t + *spin0_rad;
 * its linearisation is the equivalent linear stiffness
 * (td_coupling_linear_stiffness, the packets in contact on their loaded
 * flank), which is also its provisional stiffness.  Borrows cm and
 * spin0_rad (the train's), which must outlive the element. */
td_status td_element_toothed_init(td_element *e, td_coupling_model *cm, const int32_t cdof[10],
                                  double omega_rad_s, const double *spin0_rad, td_error *err);

/* The oil film of bearing b of m (model = film) between its journal and
 * its pedestal (4 DOFs: journal y, z, pedestal y, z; 2 without a
 * pedestal), at shaft speed omega_rad_s.  Copies what its messages need
 * from m except the path, which it borrows (m->path must outlive it). */
td_status td_element_film_init(td_element *e, const td_machine *m, size_t b, int32_t jdof[2],
                               const int32_t pdof[2], double omega_rad_s, td_error *err);

/* Film element's eight coefficients at the element state q (2x2
 * row-major, the journal relative to its pedestal, paper eq. 3):
 * TD_ERANGE outside the bore. */
td_status td_element_film_coefficients(const td_element *e, const double *q, double K[4],
                                       double C[4]);
/* The smallest film thickness at the last evaluation, and the radial
 * clearance. */
double td_element_film_hmin_m(const td_element *e);
double td_element_film_clearance_m(const td_element *e);
/* The film itself (borrowed). */
const struct td_film *td_element_film(const td_element *e);

/* The toothed coupling's per-packet states of one step, kept for the
 * outputs (coupling.csv, packets.csv) instead of evaluating the coupling
 * again at the written state.  The caller arms it with the time of the
 * step it wants (want_t_s, the same instant within
 * TD_ELEMENT_KEEP_TIME_FRAC of a step, the integrator's own test).  An
 * evaluation at that time without Jacobians (the integrator asks for F
 * alone at the iterate it expects to converge) passes st to
 * td_coupling_eval, copies its force into F and sets t_s; one with
 * Jacobians sets t_s to NAN (nothing kept).  The integrator's last
 * evaluation of a step is at the converged Newton iterate (td_newmark_step
 * stops right after it), so when t_s is the step's time after the step,
 * st and F hold the force that was in equilibrium at the step, at the
 * block coordinates that the step's final sparse solve reproduces to
 * rounding.  Evaluations at other times leave everything alone. */
typedef struct td_element_keep {
    td_coupling_state *st; /* size td_coupling_packets, the caller's      */
    double want_t_s;       /* NAN: keep nothing                            */
    double tol_t_s;        /* TD_ELEMENT_KEEP_TIME_FRAC dt_s               */
    double t_s;
    double F[TD_COUPLING_NDOF];
} td_element_keep;

/* Two times closer than this fraction of a step are the same instant (as
 * SAME_TIME_FRAC in src/simrun/simrun.c, which decides when a sample is a
 * step's state rather than an interpolation between two steps). */
#define TD_ELEMENT_KEEP_TIME_FRAC 1e-9

/* Keep the states of the toothed coupling element e in k (borrowed until
 * the next call; NULL: keep nothing again). */
void td_element_toothed_keep(td_element *e, td_element_keep *k);

void td_element_free(td_element *e);

#endif
