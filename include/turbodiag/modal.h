/*
 * Modal analysis and harmonic response of an assembled rotor model
 * (turbodiag/fe.h): the damped modes through dense LAPACK (dgeev) for small
 * models and through a sparse shift-invert Arnoldi solver (ARPACK on a KLU
 * factorization) for large ones, Campbell diagrams with modes tracked
 * across speeds, and the harmonic response (dense LAPACK).
 *
 * The damped eigenvalues lambda are those of the first-order state matrix
 *     A = [ 0  I ; -M^-1 K  -M^-1 (C + Omega G) ]
 * at spin speed Omega.  Each oscillating mode is reported once (Im lambda > 0):
 *     freq_hz        = Im lambda / 2 pi   (damped natural frequency, as
 *                      ROSS's ModalResults.wd and its Campbell diagram)
 *     undamped_hz    = |lambda| / 2 pi    (ROSS's wn)
 *     damping_ratio  = -Re lambda / |lambda|  (negative: unstable)
 * Roots with |lambda| < TD_MODAL_RIGID_RAD_S (rigid-body motion of a free
 * rotor, torsional rigid rotation) and non-oscillating real roots
 * (overdamped) are left out.
 *
 * Ownership: td_modal_alloc() copies the model's matrices into dense
 * workspaces sized once; the model may be freed afterwards.  td_modal_free()
 * frees everything (NULL-safe).  Modes are written into caller arrays.
 */
#ifndef TURBODIAG_MODAL_H
#define TURBODIAG_MODAL_H

#include <stddef.h>
#include "turbodiag/error.h"
#include "turbodiag/fe.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Eigenvalues below 1 rad/s (0.16 Hz) in modulus count as rigid-body
 * motion: far below any bending or torsional mode of a turbine rotor, and
 * far above the numerical spread of the double zero roots of a free rotor,
 * which is about sqrt(eps * ||A||) ~ 1e-2 rad/s for these models. */
#define TD_MODAL_RIGID_RAD_S 1.0

/* Models with more DOFs than this get the sparse solver by default.  The
 * dense QR iteration costs about 10 (2n)^3 flops whatever the number of
 * modes wanted, the sparse one a few dozen sparse solves and Arnoldi
 * sweeps of O(n nev) each.  bench/bench_modal.c measures both for 16
 * modes on ROSS's rotor lengthened to 125..545 DOFs: equal at 125 DOFs,
 * the sparse one 1.5 times faster at 185 and 45 times at 545 (K-60, 318
 * DOFs: 3-4 s against 0.1 s).  Below the switch the dense path is as fast
 * and returns every mode. */
#define TD_MODAL_DENSE_MAX_DOF 150

/* A shaft orbit counts as planar (no whirl sense) when the ratio of its
 * minor to its major axis is below this in magnitude: ROSS's tolerance on
 * the same ratio (kappa) in its whirl classification. */
#define TD_MODAL_WHIRL_PLANAR_KAPPA 1e-3

/* A mode counts as unstable when its damping ratio is below minus this: an
 * undamped (conservative, gyroscopic) model has damping ratios of rounding
 * size, up to about eps ||A|| / |lambda| ~ 1e-7 for the dense solver on
 * these models, and no real machine is damped within five orders of it
 * (API 684's least acceptable log dec, 0.1, is a damping ratio of 0.016). */
#define TD_MODAL_NEUTRAL_ZETA 1e-6
/* Two modes of one speed whose eigenvalues agree within this relative
 * distance are one repeated root (an isotropic rotor at rest): their
 * shapes are any basis of a shared plane, and tracking compares a shape
 * at the next speed with that plane, not with either basis vector. */
#define TD_CAMPBELL_REPEATED_REL 1e-6

typedef enum td_modal_method {
    TD_MODAL_AUTO,                  /* sparse above TD_MODAL_DENSE_MAX_DOF   */
    TD_MODAL_DENSE,                 /* LAPACK dgeev on the 2n state matrix   */
    TD_MODAL_SPARSE                 /* ARPACK shift-invert, KLU              */
} td_modal_method;

typedef enum td_modal_whirl {
    TD_WHIRL_FORWARD,               /* every shaft node precesses with the spin */
    TD_WHIRL_BACKWARD,              /* every shaft node precesses against it */
    TD_WHIRL_MIXED,                 /* some of each, or all orbits planar    */
    TD_WHIRL_NONE                   /* torsional mode: no lateral orbit      */
} td_modal_whirl;

typedef enum td_modal_mode_kind {
    TD_MODE_LATERAL,
    TD_MODE_TORSIONAL               /* most kinetic energy in the alpha DOFs */
} td_modal_mode_kind;

typedef struct td_modal_mode {
    double freq_hz;                 /* damped, Im lambda / 2 pi              */
    double undamped_hz;             /* |lambda| / 2 pi                       */
    double damping_ratio;           /* -Re lambda / |lambda|                 */
    double eig_re_1_s;              /* Re lambda                             */
    double eig_im_rad_s;            /* Im lambda (> 0)                       */
    double log_dec;                 /* 2 pi zeta / sqrt(1 - zeta^2)          */
    td_modal_whirl whirl;
    /* Share of the shaft nodes' orbit size (|v|^2 + |w|^2 summed) on nodes
     * that whirl forward, among nodes whose orbit is not planar; 1 for a
     * forward mode, 0 for a backward one, NAN when every orbit is planar. */
    double forward_share;
    td_modal_mode_kind kind;
    double torsional_share;         /* kinetic energy fraction in alpha DOFs */
} td_modal_mode;

typedef struct td_modal td_modal;

/* 1 when the mode grows (damping ratio < -TD_MODAL_NEUTRAL_ZETA). */
int td_modal_unstable(const td_modal_mode *m);

/* Workspace for the model with the method chosen by its size
 * (TD_MODAL_AUTO).  NULL on failure. */
td_modal *td_modal_alloc(const td_fe_model *model, td_error *err);
/* Workspace with a given method: TD_MODAL_DENSE or TD_MODAL_SPARSE force
 * one (the test oracle and the benchmark compare them). */
td_modal *td_modal_alloc_method(const td_fe_model *model, td_modal_method method, td_error *err);
void td_modal_free(td_modal *modal);

/* Number of DOFs of the model the workspace was made for. */
int td_modal_n_dof(const td_modal *modal);
/* The method chosen at alloc (DENSE or SPARSE), and the one the last solve
 * used: a sparse workspace asked for more than a quarter of all the roots
 * solves densely, where Arnoldi has no advantage. */
td_modal_method td_modal_method_of(const td_modal *modal);
td_modal_method td_modal_last_method(const td_modal *modal);
const char *td_modal_method_name(td_modal_method m);

/* Damped modes at a spin speed: the max_modes lowest in freq_hz, sorted by
 * it; *n_modes gets the number written (fewer when the model has fewer).
 * The sparse solver finds every root within a disk around its shift
 * (-TD_MODAL_RIGID_RAD_S) whose radius is at least 1.5 times the |lambda|
 * of the last mode returned, so a lower-frequency mode it could miss would
 * need a damping ratio above 0.74.  TD_ESINGULAR if M is not positive
 * definite, TD_ENOTCONV if the eigen iteration fails. */
td_status td_modal_solve(td_modal *modal, double speed_rad_s, td_modal_mode *modes, size_t max_modes,
                         size_t *n_modes, td_error *err);

/* Logarithmic decrement of a damping ratio: 2 pi zeta / sqrt(1 - zeta^2),
 * the decay of the amplitude per cycle, ln(x_k / x_k+1) (negative: the
 * mode grows).  NAN for |zeta| >= 1 (no oscillation). */
double td_modal_log_dec(double damping_ratio);

/* Mode shape k (0-based, in the order of the last td_modal_solve) as the
 * complex displacement amplitudes q = re + i im (size n_dof each),
 * normalised so that the largest |q_j| is 1 and real. */
td_status td_modal_shape(const td_modal *modal, size_t k, double *re, double *im, td_error *err);

/* Campbell diagram: td_modal_solve at every speed, the lowest nmodes modes
 * written row by row into table (size nspeeds * nmodes); counts[s] (size
 * nspeeds) gets how many were found at speed s. */
td_status td_modal_campbell_run(td_modal *modal, const double speeds_rad_s[], size_t nspeeds,
                            size_t nmodes, td_modal_mode *table, size_t counts[], td_error *err);

/* Critical speeds where the k-th forward lateral mode (k-th in frequency
 * order among forward lateral modes at each speed) crosses the line
 * f = harmonic * speed / 2 pi, linearly interpolated between the Campbell
 * speeds.  Writes at most max_out speeds in increasing order into
 * crit_rad_s and returns how many were found. */
size_t td_modal_critical_speeds(const double speeds_rad_s[], size_t nspeeds, size_t nmodes,
                                const td_modal_mode *table, const size_t counts[], double harmonic,
                                double *crit_rad_s, size_t max_out);

/*
 * Campbell diagram with modes tracked across speeds.  The caller solves at
 * each speed in increasing order (with one workspace, or with a new model
 * per speed when the bearings change with it: the DOF numbering must stay
 * the same) and hands the modes of each solve to td_modal_campbell_add, which
 * assigns them to tracks by the modal assurance criterion between the
 * shapes at consecutive speeds,
 *     MAC(a, b) = |a^H b|^2 / ((a^H a) (b^H b)),
 * pairing the best MAC first, one to one.  A mode whose best MAC with any
 * unpaired mode of the previous speed is below TD_CAMPBELL_MAC_MIN starts a
 * new track (a mode entering the band, or one that changed beyond
 * recognition between two grid speeds).  Track ids are 0-based, in the
 * frequency order of the first speed, then in order of appearance.
 *
 * Ownership: td_modal_campbell_alloc allocates, td_modal_campbell_free frees (NULL-
 * safe); the shapes are copied, the workspaces may be freed after each add.
 */
/* More than half of one shape's norm projects on the other: with one-to-one
 * pairing no other mode can correlate better, and on a grid fine enough to
 * draw a Campbell diagram a mode's own MAC between neighbours is near 1. */
#define TD_CAMPBELL_MAC_MIN 0.5

typedef struct td_modal_campbell td_modal_campbell;

td_modal_campbell *td_modal_campbell_alloc(int n_dof, td_error *err);
void td_modal_campbell_free(td_modal_campbell *c);

/* The modes of the last td_modal_solve on `solved` (modes[0..n-1], as it
 * wrote them) at speed_rad_s, above the speed of the previous add. */
td_status td_modal_campbell_add(td_modal_campbell *c, double speed_rad_s, const td_modal *solved,
                          const td_modal_mode *modes, size_t n, td_error *err);

size_t td_modal_campbell_nspeeds(const td_modal_campbell *c);
size_t td_modal_campbell_ntracks(const td_modal_campbell *c);
double td_modal_campbell_speed(const td_modal_campbell *c, size_t s);
/* Track t at speed s, or NULL if the track has no mode there. */
const td_modal_mode *td_modal_campbell_mode(const td_modal_campbell *c, size_t s, size_t t);
/* MAC of track t between speeds s - 1 and s; NAN where it starts. */
double td_modal_campbell_mac(const td_modal_campbell *c, size_t s, size_t t);

typedef struct td_modal_campbell_crossing {
    double speed_rad_s;             /* where f = order * speed / 2 pi        */
    double order;                   /* 1 for 1X                              */
    size_t track;
    td_modal_mode mode;                   /* interpolated to the crossing          */
} td_modal_campbell_crossing;

/* Where each track crosses the line f = order * speed / 2 pi, linearly
 * interpolated between the grid speeds (frequency, damping and forward
 * share alike; the whirl of the nearer grid speed).  Every track counts:
 * forward, backward, mixed and torsional; the caller filters.  Writes at
 * most max_out in increasing speed, returns how many were written. */
size_t td_modal_campbell_crossings(const td_modal_campbell *c, double order, td_modal_campbell_crossing *out,
                             size_t max_out);

typedef struct td_modal_campbell_onset {
    size_t track;
    double speed_rad_s;             /* damping ratio crosses zero            */
    double lo_rad_s, hi_rad_s;      /* bracket: stable at lo, unstable at hi */
    td_modal_mode mode;                   /* at the onset (interpolated)           */
    int refined;                    /* 1 once bisected on the solver         */
} td_modal_campbell_onset;

/* Where a track goes from stable to unstable (td_modal_unstable) between
 * consecutive speeds (the onset of instability), and a track already
 * unstable at the first speed (bracket lo = hi = that speed).
 * Linear interpolation of the damping ratio; returns how many written. */
size_t td_modal_campbell_onsets(const td_modal_campbell *c, td_modal_campbell_onset *out, size_t max_out);

/* Solves at one speed for td_modal_campbell_refine_onset: the max_modes lowest
 * modes into modes, *n of them, and *solved the workspace that holds their
 * shapes (valid until the next call). */
typedef td_status (*td_modal_campbell_solver)(void *user, double speed_rad_s, const td_modal **solved,
                                        td_modal_mode *modes, size_t max_modes, size_t *n,
                                        td_error *err);

/* Bisection of an onset bracket on the solver: at the middle speed the mode
 * with the best MAC against the track's shape at the stable end is
 * followed; the bracket halves until its width is below rel_tol times the
 * speed, then the damping is interpolated in the last bracket.  Sets
 * o->refined.  An onset with lo == hi is left as it is. */
td_status td_modal_campbell_refine_onset(const td_modal_campbell *c, td_modal_campbell_onset *o,
                                   td_modal_campbell_solver solve, void *user, size_t max_modes,
                                   double rel_tol, td_error *err);

/* Harmonic response: solve (K - w^2 M + i w (C + Omega G)) X = F for the
 * complex amplitude X = x_re + i x_im, so that f(t) = Re(F e^{i w t})
 * gives q(t) = Re(X e^{i w t}).  Arrays of size n_dof; f_im may be NULL
 * (zero).  TD_ESINGULAR if the dynamic stiffness is singular. */
td_status td_modal_harmonic(td_modal *modal, double speed_rad_s, double freq_rad_s,
                            const double *f_re, const double *f_im, double *x_re, double *x_im,
                            td_error *err);

/* Steady unbalance response at spin speed Omega from the model's Fc, Fs:
 * q(t) = x_re cos(Omega t) - x_im sin(Omega t). */
td_status td_modal_unbalance_response(td_modal *modal, double speed_rad_s, double *x_re,
                                      double *x_im, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
