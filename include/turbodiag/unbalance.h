/*
 * Steady unbalance (1X) response over a speed range, its peaks, and the
 * API 684 figures of each peak: amplification factor by the half-power
 * method and the separation margin from the operating speed with the
 * margin API 617 / API 684 require (src/unbalance/unbalance.c; README,
 * "Unbalance response").
 *
 * A probe reads the motion of a (y, z) pair of DOFs of the model, possibly
 * relative to another pair (a proximity probe reads the journal relative
 * to its housing).  The 1X response at spin speed Omega is the complex
 * amplitude X with q(t) = Re(X e^{i Omega t}); in a direction d the probe
 * reads A_d cos(Omega t - phi_d) with A_d = |X_d| (zero to peak) and the
 * phase lag phi_d = -arg X_d in [0, 2 pi): the angle the rotor turns from
 * its angle reference (the +y axis at t = 0, from which the unbalance
 * phases are measured, i.e. a keyphasor firing at rotor angle 0) to the
 * positive peak of the probe's signal.  A single unbalance at phase 0 on
 * a Jeffcott rotor gives a y lag of 0 well below its critical speed, 90
 * degrees at the critical and 180 degrees well above it.
 *
 * The model is reached through a callback that returns the full complex
 * response at one speed (td_unbalance_solve_fn), so that a caller can
 * re-linearise speed-dependent bearings at every speed; td_unbalance_modal
 * adapts td_modal_unbalance_response (a model with constant matrices).
 *
 * Units: SI inside (rad/s, m, rad); rpm and degrees only at the edges.
 */
#ifndef TURBODIAG_UNBALANCE_H
#define TURBODIAG_UNBALANCE_H

#include <stddef.h>
#include <stdint.h>

#include "turbodiag/error.h"
#include "turbodiag/machine.h"

#ifdef __cplusplus
extern "C" {
#endif

/* API 684 (2nd ed., 2005, the tutorial on API 617 7th ed. 2002 ch. 1
 * 2.6.2.10 and API 612 6th ed.): a peak with an amplification factor
 * below 2.5 is critically damped and needs no separation margin. */
#define TD_API684_AF_CRITICALLY_DAMPED 2.5

/* Full complex response X = x_re + i x_im (size n_dof each) at spin speed
 * Omega; returns TD_OK or a status with err set. */
typedef td_status (*td_unbalance_solve_fn)(void *user, double speed_rad_s, double *x_re,
                                           double *x_im, td_error *err);

typedef struct td_unbalance_probe {
    int32_t dof[2];                 /* global DOF of the y and z motion, -1
                                       for ground (reads zero)               */
    int32_t ref_dof[2];             /* subtracted (a journal probe's housing),
                                       -1 for none                           */
    int direction;                  /* 0 = y, 1 = z: the probe's own reading,
                                       on which its peaks are found          */
} td_unbalance_probe;

/* One probe at one speed: complex amplitudes (m) in y and z. */
typedef struct td_unbalance_point {
    double speed_rad_s;
    double y_re_m, y_im_m;
    double z_re_m, z_im_m;
} td_unbalance_point;

/* The 1X orbit (an ellipse) of a point: semi-axes, angle of the major axis
 * from +y toward +z in [0, pi) (NAN for a circle or no motion), and the
 * whirl (+1 forward with the spin, -1 backward, 0 a straight line or no
 * motion). */
typedef struct td_unbalance_ellipse {
    double major_m, minor_m;
    double major_angle_rad;
    int whirl;
} td_unbalance_ellipse;

/* Zero-to-peak amplitude and phase lag (radians, [0, 2 pi); NAN when the
 * amplitude is zero) of direction d (0 = y, 1 = z). */
double td_unbalance_amplitude_m(const td_unbalance_point *p, int d);
double td_unbalance_phase_lag_rad(const td_unbalance_point *p, int d);
void td_unbalance_ellipse_of(const td_unbalance_point *p, td_unbalance_ellipse *e);

/* Where the peak lies against the operating speed. */
typedef enum td_unbalance_api684_side {
    TD_API684_BELOW,                /* below the minimum operating speed     */
    TD_API684_ABOVE,                /* above the maximum continuous speed    */
    TD_API684_INSIDE,               /* within the operating range            */
    TD_API684_NO_SPEED              /* no operating speed (<= 0) to compare  */
} td_unbalance_api684_side;

typedef struct td_unbalance_api684_margin {
    td_unbalance_api684_side side;
    double separation_margin_pct;   /* actual, >= 0 (0 inside the range);
                                       NAN without an operating speed (<= 0) */
    double required_margin_pct;     /* NAN when af is NAN, or AF >= 2.5
                                       without an operating speed; 0 when
                                       AF < 2.5                              */
    int meets;                      /* 1 yes, 0 no, -1 unknown (af or the
                                       margin NAN)                           */
} td_unbalance_api684_margin;

/* Separation margin of a peak at crit_rad_s with amplification factor af
 * from the operating range [min_rad_s, max_rad_s] (a constant-speed
 * machine gives its running speed twice), API 617 7th ed. ch. 1 2.6.2.10
 * as API 684 explains it (README.md, "Unbalance response"):
 *   actual  below: SM = 100 (N_min - N_c) / N_min
 *           above: SM = 100 (N_c - N_mcs) / N_mcs
 *   required   AF < 2.5: 0 (critically damped, no margin)
 *           AF >= 2.5 below: min(16, 17 (1 - 1 / (AF - 1.5)))
 *           AF >= 2.5 above: min(26, 10 + 17 (1 - 1 / (AF - 1.5)))
 * A peak inside the range with AF >= 2.5 meets nothing (required > 0,
 * actual 0). */
void td_unbalance_api684_separation(double crit_rad_s, double af, double min_rad_s, double max_rad_s,
                          td_unbalance_api684_margin *out);

/* A peak of one probe's reading, located finer than the grid. */
typedef struct td_unbalance_peak {
    double speed_rad_s;             /* refined (golden-section search)       */
    td_unbalance_point at;          /* response at that speed                */
    double amplitude_m;             /* in the probe's direction              */
    double phase_lag_rad;           /* in the probe's direction              */
    /* Half-power speeds where the amplitude is the peak's / sqrt(2), found
     * on the exact response; NAN when the range ends first or a higher
     * response intervenes. */
    double half_power_lo_rad_s, half_power_hi_rad_s;
    double amplification_factor;    /* N_c / (N_2 - N_1), NAN if either is  */
    td_unbalance_api684_margin margin;
} td_unbalance_peak;

typedef struct td_unbalance_config {
    /* Relative width (of the speed) to which peaks and half-power speeds
     * are located.  Default 1e-9. */
    double speed_rtol;
    /* Operating range for the separation margins (rad/s). */
    double min_operating_rad_s, max_operating_rad_s;
    /* Maxima of the grid amplitude below this (m) are not peaks: the
     * numerical floor of the solve (td_simulate_unbalance_machine sets it to
     * TD_UNBALANCE_FLOOR_REL times the largest amplitude of the sweep).
     * Default 0. */
    double floor_m;
} td_unbalance_config;

/* Relative accuracy of a dense LU solve of the dynamic stiffness is about
 * cond(Z) times the machine epsilon (2.2e-16); with condition numbers up to
 * 1e6 (stiff bearings on a soft shaft) responses below 1e-9 of the largest
 * one are rounding, not vibration, and their wiggles are not peaks. */
#define TD_UNBALANCE_FLOOR_REL 1e-9

void td_unbalance_config_init(td_unbalance_config *c, double running_rad_s);

/* Workspace: the probes and two response vectors of n_dof.  Allocates;
 * td_unbalance_free (NULL-safe) releases.  probes is copied. */
typedef struct td_unbalance_work td_unbalance_work;
td_unbalance_work *td_unbalance_alloc(size_t n_dof, const td_unbalance_probe *probes, size_t nprobes,
                                 td_unbalance_solve_fn solve, void *user, td_error *err);
void td_unbalance_free(td_unbalance_work *u);

/* Number of calls of the solve callback so far. */
size_t td_unbalance_solves(const td_unbalance_work *u);

/* Response of every probe at every speed: out[s * nprobes + p].  Speed 0
 * gives zero (there is no unbalance force) without a solve. */
td_status td_unbalance_sweep(td_unbalance_work *u, const double *speeds_rad_s, size_t nspeeds,
                             td_unbalance_point *out, td_error *err);

/* Peaks of probe p from its sweep (grid = the sweep's out, stride nprobes):
 * every interior local maximum of the grid amplitude in the probe's
 * direction is refined on the exact response, then its half-power speeds,
 * AF and margins.  At most max_peaks are written, in increasing speed;
 * *npeaks gets how many. */
td_status td_unbalance_find_peaks(td_unbalance_work *u, const td_unbalance_config *cfg,
                                  const double *speeds_rad_s, size_t nspeeds,
                                  const td_unbalance_point *grid, size_t p,
                                  td_unbalance_peak *peaks, size_t max_peaks, size_t *npeaks,
                                  td_error *err);

/* td_unbalance_solve_fn over a td_modal workspace (user = the td_modal *):
 * td_modal_unbalance_response of a model whose matrices do not change
 * with the speed. */
td_status td_unbalance_modal_solve(void *modal, double speed_rad_s, double *x_re, double *x_im,
                                   td_error *err);

/* ---- machine level (src/simulate/unbalance_job.c) ------------------------ */

/* One probe of a machine: a [sensor] of displacement kind. */
typedef struct td_unbalance_probe_result {
    char name[TD_NAME_MAX];         /* the sensor's name                     */
    char at[2 * TD_NAME_MAX + 32];  /* "journal B2", "node shaft 0.5", ...   */
    const char *site;               /* journal | pedestal | node             */
    int direction;                  /* 0 = y, 1 = z                          */
    td_unbalance_point *points;     /* size nspeeds (owned by the result)    */
    td_unbalance_peak *peaks;       /* size npeaks (owned by the result)     */
    size_t npeaks;
    /* The deflected shape of the train at each peak's speed: the response
     * of every rotor node (absolute), shapes[k * nnodes + j] for peak k and
     * node j of td_unbalance_result.nodes (owned by the result). */
    td_unbalance_point *shapes;
    /* The response at the machine's running speed (what the probe reads in
     * service); valid when has_running (speed_rpm > 0). */
    td_unbalance_point at_running;
    int has_running;
} td_unbalance_probe_result;

/* One [rotor] unbalance line, for the record. */
typedef struct td_unbalance_line {
    char rotor[TD_NAME_MAX];
    double position_m, magnitude_kg_m, phase_rad;
} td_unbalance_line;

/* A rotor node of the deflected shapes. */
typedef struct td_unbalance_node {
    char rotor[TD_NAME_MAX];
    double x_m;                     /* from the rotor's first node           */
} td_unbalance_node;

typedef struct td_unbalance_result {
    char machine_name[TD_NAME_MAX];
    char machine_path[4096];
    double running_rad_s;           /* the machine's speed_rpm               */
    double min_operating_rad_s, max_operating_rad_s;
    size_t n_dof;
    size_t nspeeds;
    double *speeds_rad_s;           /* size nspeeds                          */
    size_t nprobes;
    td_unbalance_probe_result *probes;
    size_t nlines;
    td_unbalance_line *lines;       /* size nlines                           */
    size_t nnodes;
    td_unbalance_node *nodes;       /* size nnodes: every rotor node in DOF
                                       order                                 */
    size_t solves;                  /* response solves, grid and refinement  */
    int per_speed_model;            /* 1: film bearings re-linearised at
                                       every speed                           */
} td_unbalance_result;

/* Most peaks kept per probe. */
#define TD_UNBALANCE_MAX_PEAKS 32

/* Free a result (src/unbalance/unbalance.c); NULL-safe.  The whole-machine
 * response that allocates one, td_simulate_unbalance_machine(), needs the train's
 * static equilibrium and is the simulator's (turbodiag/simulate.h). */
void td_unbalance_result_free(td_unbalance_result *r);

#ifdef __cplusplus
}
#endif
#endif
