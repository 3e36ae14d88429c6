/*
 * Toothed-wheel coupling with plate packets (paper section 3, eq. 4-9).
 * docs/coupling.md derives the kinematics used here; the comments below
 * only recall the pieces needed to read the code.
 *
 * Relative motion at the mesh plane (linear in the 10 node DOFs):
 *   r0 = Ey  = v2 - v1 + x2 gamma2 - x1 gamma1        lateral, y
 *   r1 = Ez  = w2 - w1 - x2 beta2  + x1 beta1         lateral, z
 *   r2 = tw  = alpha2 - alpha1                        relative twist
 *   r3 = db  = beta2 - beta1                          relative tilt
 *   r4 = dg  = gamma2 - gamma1
 * with x1 = +a1 (mesh plane downstream of the driver's node) and
 * x2 = -a2 (upstream of the driven node).  For notch k at angle
 * u = alpha_k + spin (frame) and psi = u + alpha0 (flank point):
 *   d(1) = R (sin psi db - cos psi dg)                 axial
 *   d(2) = sin u Ey - cos u Ez - R cos(alpha0) tw      tangential
 *   d(3) = cos u Ey + sin u Ez - R sin(alpha0) tw      radial
 * i.e. d = S(u) r, and d' = S(u) r' + Omega dS/du r (eq. 6, the notch frame
 * turning with the shaft).  The generalised forces are Q = P^T sum S^T F_2k
 * (eq. 8 with the lever arms of the reference state).
 */
#include "turbodiag/coupling.h"
#include "turbodiag/units.h"
#include "core/kernel.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define NDOF TD_COUPLING_NDOF
/* Components of the mesh-plane relative motion r. */
#define NR 5

/* Paper section 5 values used by td_coupling_paper_defaults(). */
#define PAPER_PACKETS TD_COUPLING_DEFAULT_PACKETS /* machine.h, also the loader's default */
#define PAPER_HALF_MASS_KG 241.0
#define PAPER_JCP_M4 2.15e-3
#define PAPER_JCD_M4 1.075e-3
#define PAPER_DENSITY_KG_M3 7850.0
#define PAPER_NOTCH_RADIUS_M 0.374
#define PAPER_OUTER_RADIUS_M 0.424
#define PAPER_AXIAL_OFFSET_M 0.035
#define PAPER_NOTCH_WIDTH_M 15.180e-3
#define PAPER_GAP_M 90e-6
#define PAPER_KY_N_M 7.47e9
#define PAPER_KZ_N_M 1.050e9
#define PAPER_CY_N_S_M 5.0e3
#define PAPER_FRICTION 0.10
#define PAPER_POWER_W 40e6
#define PAPER_TORQUE_SHARE 0.70

/* Fewest packets for which the symmetric sums over the notches
 * (sum sin^2 = NZ/2, sum sin cos = 0, ...) hold, i.e. for which the
 * coupling is laterally isotropic. */
#define MIN_PACKETS 3

struct td_coupling_model {
    int nz;
    double R;                   /* notch radius R1 = R2                      */
    double Rc, Rs;              /* R cos(alpha0), R sin(alpha0)              */
    double cos_alpha0, sin_alpha0;
    double x1, x2;              /* axial positions of the mesh plane from the
                                   driver's and driven node                  */
    double c_y;
    double k_z;
    double v_reg;
    double radial_gap;          /* <= 0: no radial stop                      */
    double mass, polar, diametral;
    double power, share;
    double omega;
    double torque;
    int torque_pair;
    double rmis[NR];            /* misalignment, added to r                  */
    /* Per packet, size nz. */
    double *ca, *sa;            /* cos, sin alpha_k                          */
    double *gap, *ky, *fric;
    /* Per packet, 4, 4 and 2 entries: (s, s, c, s), (s, c, c, 1) and
     * (c, 1) with s, c = sin, cos alpha_k, the factors of the Jacobian
     * sums' terms in the lanes of basis_terms() (one allocation with the
     * arrays above, freed with ca). */
    double *bas_a, *bas_b, *bas_c;
    /* Pass 3 of td_coupling_eval adds its five bases in one loop when the
     * processor has the registers for their accumulators, else one basis
     * per loop (td_kernel_wide_registers(), set at alloc). */
    int wide_sums;
};

/* Packet scatter.  The draws must be the same on every platform and for
 * every build, so they use only integer arithmetic and additions: a
 * splitmix64 stream gives uniforms, and the sum of 12 uniforms minus 6
 * (Irwin-Hall) has mean 0 and variance exactly 1 and is close to normal.
 * Draws beyond SCATTER_TRUNC_Z are redrawn: a plate or notch that far out
 * of tolerance would have been rejected at assembly. */
#define SCATTER_SUM_TERMS 12
#define SCATTER_TRUNC_Z 3.0

static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static double scatter_draw(uint64_t *s)
{
    for (;;) {
        double z = -0.5 * SCATTER_SUM_TERMS;
        for (int i = 0; i < SCATTER_SUM_TERMS; i++)
            z += (double)(splitmix64(s) >> 11) * 0x1p-53;
        if (fabs(z) <= SCATTER_TRUNC_Z)
            return z;
    }
}

/* off[k] = sigma (z_k - mean z): zero mean, so the scatter moves no
 * clearance on average, and |off[k]| <= TD_COUPLING_SCATTER_MAX_Z sigma. */
static void scatter_offsets(double sigma, long seed, int n, double off[])
{
    uint64_t s = (uint64_t)seed;
    double mean = 0;
    for (int k = 0; k < n; k++) {
        off[k] = scatter_draw(&s);
        mean += off[k];
    }
    mean /= n;
    for (int k = 0; k < n; k++)
        off[k] = sigma * (off[k] - mean);
}

/* r = P q, the mesh-plane relative motion (header comment of this file):
 *   Ey = v2 - v1 + x2 g2 - x1 g1,  Ez = w2 - w1 - x2 b2 + x1 b1,
 *   tw = alpha2 - alpha1,  db = beta2 - beta1,  dg = gamma2 - gamma1.
 * Written out rather than as a sparse table because the evaluation applies
 * P and P^T 17 times per call. */
static void apply_p(const td_coupling_model *cm, const double q[NDOF], double r[NR])
{
    const double x1 = cm->x1, x2 = cm->x2;
    /* Summed in the order of the DOFs. */
    r[0] = -q[0] - x1 * q[4] + q[5] + x2 * q[9];
    r[1] = -q[1] + x1 * q[3] + q[6] - x2 * q[8];
    r[2] = -q[2] + q[7];
    r[3] = -q[3] + q[8];
    r[4] = -q[4] + q[9];
}

/* y = P^T x (x a 5-vector of mesh-plane loads, y the 10 nodal loads); x and
 * y are read and written with strides, so that the same code maps rows and
 * columns of a matrix. */
static inline __attribute__((always_inline)) void apply_pt(const td_coupling_model *cm,
                                                           const double *x, int xs, double *y,
                                                           int ys)
{
    const double x1 = cm->x1, x2 = cm->x2;
    const double a = x[0], b = x[xs], t = x[2 * xs], u = x[3 * xs], v = x[4 * xs];
    y[0] = -a;
    y[ys] = -b;
    y[2 * ys] = -t;
    y[3 * ys] = x1 * b - u;
    y[4 * ys] = -x1 * a - v;
    y[5 * ys] = a;
    y[6 * ys] = b;
    y[7 * ys] = t;
    y[8 * ys] = -x2 * b + u;
    y[9 * ys] = x2 * a + v;
}

/* out (10x10) = P^T A P for A 5x5, both row-major: B = A P row by row
 * (B^T = P^T A^T), then out = P^T B, whose rows are combinations of the
 * rows of B: the same arithmetic as apply_pt() on every column of B, one
 * row at a time, so that the loops over the 10 columns vectorise. */
static inline __attribute__((always_inline)) void congruence(const td_coupling_model *cm,
                                                             const double A[NR * NR],
                                                             double out[NDOF * NDOF])
{
    const double x1 = cm->x1, x2 = cm->x2;
    double B[NR * NDOF];        /* A P, 5x10 row-major */
    for (int a = 0; a < NR; a++)
        apply_pt(cm, A + a * NR, 1, B + a * NDOF, 1);
    const double *const b0 = B, *const b1 = B + NDOF, *const b2 = B + 2 * NDOF;
    const double *const b3 = B + 3 * NDOF, *const b4 = B + 4 * NDOF;
    for (int j = 0; j < NDOF; j++) {
        out[0 * NDOF + j] = -b0[j];
        out[1 * NDOF + j] = -b1[j];
        out[2 * NDOF + j] = -b2[j];
        out[3 * NDOF + j] = x1 * b1[j] - b3[j];
        out[4 * NDOF + j] = -x1 * b0[j] - b4[j];
        out[5 * NDOF + j] = b0[j];
        out[6 * NDOF + j] = b1[j];
        out[7 * NDOF + j] = b2[j];
        out[8 * NDOF + j] = -x2 * b1[j] + b3[j];
        out[9 * NDOF + j] = x2 * b0[j] + b4[j];
    }
}

void td_coupling_paper_defaults(td_coupling *c)
{
    memset(c, 0, sizeof *c);
    c->kind = TD_COUPLING_TOOTHED;
    strcpy(c->name, "TWC");
    c->driver = 0;
    c->driven = 1;
    c->packets = PAPER_PACKETS;
    c->half_mass_kg = PAPER_HALF_MASS_KG;
    (void)td_coupling_mass_moments(PAPER_HALF_MASS_KG, PAPER_JCP_M4, PAPER_JCD_M4,
                                   PAPER_DENSITY_KG_M3, &c->half_polar_kg_m2,
                                   &c->half_diametral_kg_m2, NULL);
    c->notch_radius_m = PAPER_NOTCH_RADIUS_M;
    c->outer_radius_m = PAPER_OUTER_RADIUS_M;
    c->axial_offset_m = PAPER_AXIAL_OFFSET_M;
    c->notch_width_m = PAPER_NOTCH_WIDTH_M;
    c->gap_m = PAPER_GAP_M;
    c->k_y_n_m = PAPER_KY_N_M;
    c->k_z_n_m = PAPER_KZ_N_M;
    c->c_y_n_s_m = PAPER_CY_N_S_M;
    c->friction = PAPER_FRICTION;
    c->friction_reg_m_s = TD_COUPLING_DEFAULT_FRICTION_REG_M_S;
    c->power_w = PAPER_POWER_W;
    c->torque_share = PAPER_TORQUE_SHARE;
    c->fretting_packets = NULL;
    c->pitch_scatter_m = 0.0;
    c->scatter_seed = TD_COUPLING_DEFAULT_SCATTER_SEED;
}

td_status td_coupling_mass_moments(double mass_kg, double jcp_m4, double jcd_m4,
                                   double density_kg_m3, double *polar_kg_m2,
                                   double *diametral_kg_m2, td_error *err)
{
    if (!(mass_kg > 0) || !(jcp_m4 > 0) || !(jcd_m4 > 0) || !(density_kg_m3 > 0) ||
        !isfinite(mass_kg + jcp_m4 + jcd_m4 + density_kg_m3))
        return td_error_set(err, TD_EINVAL,
                            "coupling mass moments: mass %g kg, J_cp %g m^4, J_cd %g m^4 and "
                            "density %g kg/m^3 must all be > 0 and finite",
                            mass_kg, jcp_m4, jcd_m4, density_kg_m3);
    /* Solid cylinder with polar area moment J_cp = A^2 / (2 pi). */
    const double area = sqrt(2.0 * TD_PI * jcp_m4);
    const double length = mass_kg / (density_kg_m3 * area);
    *polar_kg_m2 = density_kg_m3 * jcp_m4 * length;
    *diametral_kg_m2 = density_kg_m3 * jcd_m4 * length;
    return TD_OK;
}

/* Checks one value; returns nonzero (and sets err) when it is not in range. */
static int bad(td_error *err, const td_coupling *c, const char *key, double v, int ok,
               const char *want)
{
    if (ok && isfinite(v))
        return 0;
    td_error_set(err, TD_EINVAL, "coupling %s (line %d): %s must be %s (got %g)", c->name,
                 c->line, key, want, v);
    return 1;
}

static td_status validate(const td_coupling *c, double speed, td_error *err)
{
    if (c->kind != TD_COUPLING_TOOTHED)
        return td_error_set(err, TD_EINVAL,
                            "coupling %s (line %d): kind must be toothed for the "
                            "toothed-wheel model (got %d)",
                            c->name, c->line, (int)c->kind);
    if (c->packets < MIN_PACKETS)
        return td_error_set(err, TD_EINVAL, "coupling %s (line %d): packets must be >= %d (got %d)",
                            c->name, c->line, MIN_PACKETS, c->packets);
    if (bad(err, c, "half_mass_kg", c->half_mass_kg, c->half_mass_kg >= 0, ">= 0") ||
        bad(err, c, "half_polar_kg_m2", c->half_polar_kg_m2, c->half_polar_kg_m2 >= 0, ">= 0") ||
        bad(err, c, "half_diametral_kg_m2", c->half_diametral_kg_m2,
            c->half_diametral_kg_m2 >= 0, ">= 0") ||
        bad(err, c, "notch_radius_m", c->notch_radius_m, c->notch_radius_m > 0, "> 0") ||
        bad(err, c, "outer_radius_m", c->outer_radius_m,
            c->outer_radius_m >= c->notch_radius_m, ">= notch_radius_m") ||
        bad(err, c, "axial_offset_m", c->axial_offset_m, c->axial_offset_m >= 0, ">= 0") ||
        bad(err, c, "notch_width_m", c->notch_width_m,
            c->notch_width_m >= 0 && c->notch_width_m < 2.0 * c->notch_radius_m,
            ">= 0 and < 2 notch_radius_m") ||
        bad(err, c, "gap_m", c->gap_m, c->gap_m >= 0, ">= 0") ||
        bad(err, c, "k_y_n_m", c->k_y_n_m, c->k_y_n_m > 0, "> 0") ||
        bad(err, c, "k_z_n_m", c->k_z_n_m, c->k_z_n_m >= 0, ">= 0") ||
        bad(err, c, "c_y_n_s_m", c->c_y_n_s_m, c->c_y_n_s_m >= 0, ">= 0") ||
        bad(err, c, "friction", c->friction, c->friction >= 0, ">= 0") ||
        bad(err, c, "friction_reg_m_s", c->friction_reg_m_s, c->friction_reg_m_s > 0, "> 0") ||
        bad(err, c, "power_w", c->power_w, c->power_w >= 0, ">= 0") ||
        bad(err, c, "torque_share", c->torque_share,
            c->torque_share >= 0 && c->torque_share <= 1, "in [0, 1]") ||
        bad(err, c, "offset_y_m", c->offset_y_m, 1, "finite") ||
        bad(err, c, "offset_z_m", c->offset_z_m, 1, "finite") ||
        bad(err, c, "angle_y_rad", c->angle_y_rad, 1, "finite") ||
        bad(err, c, "angle_z_rad", c->angle_z_rad, 1, "finite") ||
        bad(err, c, "fretting_extra_gap_m", c->fretting_extra_gap_m,
            c->fretting_extra_gap_m >= 0, ">= 0") ||
        bad(err, c, "fretting_friction", c->fretting_friction, c->fretting_friction >= 0,
            ">= 0") ||
        bad(err, c, "fretting_stiffness_loss", c->fretting_stiffness_loss,
            c->fretting_stiffness_loss >= 0 && c->fretting_stiffness_loss < 1, "in [0, 1)") ||
        bad(err, c, "pitch_scatter_m", c->pitch_scatter_m,
            c->pitch_scatter_m >= 0 && c->pitch_scatter_m <= c->gap_m / TD_COUPLING_SCATTER_MAX_Z,
            ">= 0 and <= gap_m / 6, so that no gap turns negative"))
        return TD_EINVAL;
    if (c->scatter_seed < 0)
        return td_error_set(err, TD_EINVAL,
                            "coupling %s (line %d): scatter_seed must be >= 0 (got %ld)", c->name,
                            c->line, c->scatter_seed);
    if (!(speed >= 0) || !isfinite(speed))
        return td_error_set(err, TD_EINVAL, "coupling %s (line %d): speed must be >= 0 rad/s (got %g)",
                            c->name, c->line, speed);
    return TD_OK;
}

static void update_torque(td_coupling_model *cm)
{
    /* At standstill no power passes: the torque is taken as zero rather
     * than P / 0. */
    cm->torque = cm->omega > 0 ? cm->share * cm->power / cm->omega : 0.0;
}

td_coupling_model *td_coupling_alloc(const td_coupling *c, double speed_rad_s, td_error *err)
{
    if (!c) {
        td_error_set(err, TD_EINVAL, "coupling: no coupling description given");
        return NULL;
    }
    if (validate(c, speed_rad_s, err) != TD_OK)
        return NULL;
    td_coupling_model *cm = calloc(1, sizeof *cm);
    const size_t n = (size_t)c->packets;
    double *blk = cm ? malloc(15 * n * sizeof(double)) : NULL;
    if (!blk) {
        free(cm);
        td_error_set(err, TD_ENOMEM, "coupling %s: out of memory for %zu packets", c->name, n);
        return NULL;
    }
    cm->ca = blk;
    cm->sa = blk + n;
    cm->gap = blk + 2 * n;
    cm->ky = blk + 3 * n;
    cm->fric = blk + 4 * n;
    cm->bas_a = blk + 5 * n;
    cm->bas_b = blk + 9 * n;
    cm->bas_c = blk + 13 * n;
    cm->wide_sums = td_kernel_wide_registers();
    cm->nz = c->packets;
    cm->R = c->notch_radius_m;
    /* sin(alpha0) = b / (2 R1): the flank point sits half a notch width off
     * the notch's centre line. */
    const double alpha0 = asin(c->notch_width_m / (2.0 * c->notch_radius_m));
    cm->cos_alpha0 = cos(alpha0);
    cm->sin_alpha0 = sin(alpha0);
    cm->Rc = cm->R * cm->cos_alpha0;
    cm->Rs = cm->R * cm->sin_alpha0;
    cm->x1 = c->axial_offset_m;
    cm->x2 = -c->axial_offset_m;
    cm->c_y = c->c_y_n_s_m;
    cm->k_z = c->k_z_n_m;
    cm->v_reg = c->friction_reg_m_s;
    cm->radial_gap = 0.0;
    cm->mass = c->half_mass_kg;
    cm->polar = c->half_polar_kg_m2;
    cm->diametral = c->half_diametral_kg_m2;
    cm->power = c->power_w;
    cm->share = c->torque_share;
    cm->omega = speed_rad_s;
    update_torque(cm);
    cm->torque_pair = 0;
    /* The scatter offsets go into gap[] first, then the nominal gap and
     * the fretting wear are added to them. */
    if (c->pitch_scatter_m > 0)
        scatter_offsets(c->pitch_scatter_m, c->scatter_seed, cm->nz, cm->gap);
    else
        memset(cm->gap, 0, n * sizeof *cm->gap);
    for (size_t k = 0; k < n; k++) {
        const double ak = 2.0 * TD_PI * (double)k / (double)n;
        cm->ca[k] = cos(ak);
        cm->sa[k] = sin(ak);
        const double ab[10] = {cm->sa[k], cm->sa[k], cm->ca[k], cm->sa[k], cm->sa[k],
                               cm->ca[k], cm->ca[k], 1.0,       cm->ca[k], 1.0};
        memcpy(cm->bas_a + 4 * k, ab, 4 * sizeof(double));
        memcpy(cm->bas_b + 4 * k, ab + 4, 4 * sizeof(double));
        memcpy(cm->bas_c + 2 * k, ab + 8, 2 * sizeof(double));
        const int damaged = c->fretting_packets ? c->fretting_packets[k] : 1;
        cm->gap[k] += c->gap_m + (damaged ? c->fretting_extra_gap_m : 0.0);
        cm->ky[k] = c->k_y_n_m * (damaged ? 1.0 - c->fretting_stiffness_loss : 1.0);
        cm->fric[k] = (damaged && c->fretting_friction > 0) ? c->fretting_friction : c->friction;
    }
    /* The misaligned driver half is displaced by q1_mis = (oy, oz, 0,
     * -angle_z, angle_y) (axis slopes dy/dx = gamma, dz/dx = -beta); its
     * contribution to r = P q is -P q1_mis. */
    double qmis[NDOF] = {0};
    qmis[0] = c->offset_y_m;
    qmis[1] = c->offset_z_m;
    qmis[3] = -c->angle_z_rad;
    qmis[4] = c->angle_y_rad;
    apply_p(cm, qmis, cm->rmis);
    return cm;
}

void td_coupling_free(td_coupling_model *cm)
{
    if (!cm)
        return;
    free(cm->ca);
    free(cm);
}

void td_coupling_set_radial_stop(td_coupling_model *cm, double radial_gap_m)
{
    cm->radial_gap = radial_gap_m > 0 ? radial_gap_m : 0.0;
}

td_status td_coupling_set_speed(td_coupling_model *cm, double speed_rad_s, td_error *err)
{
    if (!(speed_rad_s >= 0) || !isfinite(speed_rad_s))
        return td_error_set(err, TD_EINVAL, "coupling: speed must be >= 0 rad/s (got %g)",
                            speed_rad_s);
    cm->omega = speed_rad_s;
    update_torque(cm);
    return TD_OK;
}

td_status td_coupling_set_friction_reg(td_coupling_model *cm, double v_reg_m_s, td_error *err)
{
    if (!(v_reg_m_s > 0) || !isfinite(v_reg_m_s))
        return td_error_set(err, TD_EINVAL,
                            "coupling: friction regularisation speed must be > 0 m/s (got %g)",
                            v_reg_m_s);
    cm->v_reg = v_reg_m_s;
    return TD_OK;
}

double td_coupling_friction_reg_m_s(const td_coupling_model *cm) { return cm->v_reg; }

void td_coupling_set_torque_pair(td_coupling_model *cm, int on) { cm->torque_pair = on != 0; }
int td_coupling_packets(const td_coupling_model *cm) { return cm->nz; }
double td_coupling_speed_rad_s(const td_coupling_model *cm) { return cm->omega; }
double td_coupling_torque_n_m(const td_coupling_model *cm) { return cm->torque; }

/* Moment about x carried by the packets when every packet has tangential
 * relative displacement x (no lateral motion), and its slope. */
static double twist_moment(const td_coupling_model *cm, double x, double *slope)
{
    double m = 0, s = 0;
    for (int k = 0; k < cm->nz; k++)
        if (x > cm->gap[k]) {
            m += cm->ky[k] * (x - cm->gap[k]);
            s += cm->ky[k];
        }
    *slope = s * cm->Rc;
    return m * cm->Rc;
}

double td_coupling_static_twist_rad(const td_coupling_model *cm)
{
    if (!(cm->torque > 0))
        return 0.0;
    double gmax = 0, ksum = 0;
    for (int k = 0; k < cm->nz; k++) {
        if (cm->gap[k] > gmax)
            gmax = cm->gap[k];
        ksum += cm->ky[k];
    }
    /* Newton from above on the convex, piecewise linear moment curve
     * converges monotonically; each step passes at least one kink, so nz + 2
     * steps always suffice. */
    double x = gmax + cm->torque / (cm->Rc * ksum);
    for (int it = 0; it < cm->nz + 2; it++) {
        double slope;
        const double m = twist_moment(cm, x, &slope);
        if (!(slope > 0))
            break;
        const double step = (m - cm->torque) / slope;
        x -= step;
        if (fabs(step) <= 4 * DBL_EPSILON * fabs(x))
            break;
    }
    return -x / cm->Rc;
}

/* Sums over packets of coefficient * (sin^2, sin cos, cos^2, sin, cos, 1)
 * of an angle: in the packet loop of the fixed notch angles alpha_k, after
 * spin_basis() of the turning ones. */
typedef struct basis6 {
    double ss, sc, cc, s, c, n;
} basis6;

/* The sums of b for the angles alpha_k + phi, cos and sin phi = (cf, sf):
 * sin(a + phi) = sin a cf + cos a sf, cos(a + phi) = cos a cf - sin a sf. */
static basis6 spin_basis(const basis6 *b, double cf, double sf)
{
    basis6 o;
    o.ss = cf * cf * b->ss + 2 * cf * sf * b->sc + sf * sf * b->cc;
    o.sc = (cf * cf - sf * sf) * b->sc + cf * sf * (b->cc - b->ss);
    o.cc = cf * cf * b->cc - 2 * cf * sf * b->sc + sf * sf * b->ss;
    o.s = cf * b->s + sf * b->c;
    o.c = cf * b->c - sf * b->s;
    o.n = b->n;
    return o;
}

/* Per-packet sums from which the non-oil part of the Jacobians is formed
 * once per evaluation.  A packet adds to dF/dr the outer products
 * S2^T (ky2 S2) + S3^T (kz2 S2 + kz3 S3 + Omega cz3 S3') + S1^T gx and to
 * dF/dr' cz3 S3^T S3 + cx1 S1^T S1 (notation of eval_packets below).
 * The entries of S2 and S3 are su, cu or a constant (Rc, Rs), and those of
 * S1 are R sps and R cps with psi = u + alpha0, so every sum is a constant
 * times a sum over the packets of coefficient * (ss, sc, cc, s, c or 1) of
 * u = alpha_k + spin.  The packet loop accumulates these for the fixed
 * angles alpha_k (no per-packet trigonometry) and spin_basis() turns them
 * by the spin; this replaces the 5x5 updates per packet. */
typedef struct jac_sums {
    basis6 y;                   /* ky2                                       */
    basis6 b;                   /* kz2                                       */
    basis6 z;                   /* kz3 (radial stop)                         */
    basis6 d;                   /* cz3                                       */
    basis6 x;                   /* kx2                                       */
    basis6 a;                   /* cx1 (only ss, sc, cc used)                */
} jac_sums;

/* Packets per block of the packet loop of td_coupling_eval: the block's
 * per-packet arrays (25 of them on the stack, 6.4 kB) stay in the L1
 * cache between the passes. */
#define PACKET_BLOCK 32

/* The vectors (v4d, v2d of src/core/kernel.h) are loaded and stored
 * through memcpy, which needs no alignment. */

/* One basis's six sums as vector accumulators: lo = (ss, sc, cc, s),
 * hi = (c, n).  (The helpers below take pointers: a vector passed by
 * value would have an ABI that depends on the clone.) */
typedef struct basis_acc {
    v4d lo;
    v2d hi;
} basis_acc;

static inline __attribute__((always_inline)) void basis_acc_load(basis_acc *a, const basis6 *b)
{
    const v4d lo = {b->ss, b->sc, b->cc, b->s};
    const v2d hi = {b->c, b->n};
    a->lo = lo;
    a->hi = hi;
}

static inline __attribute__((always_inline)) void basis_acc_store(basis6 *b, const basis_acc *a)
{
    b->ss = a->lo[0];
    b->sc = a->lo[1];
    b->cc = a->lo[2];
    b->s = a->lo[3];
    b->c = a->hi[0];
    b->n = a->hi[1];
}

/* Adds one packet's terms with coefficient coef to the sums of a basis:
 * lane by lane (coef s) s, (coef s) c, (coef c) c, (coef s) 1 and
 * coef c, coef 1 with the packet's factors fa = (s, s, c, s),
 * fb = (s, c, c, 1), fc = (c, 1) (td_coupling_model bas_a...): the same
 * products as ts = coef s, tc = coef c, ss += ts s, sc += ts c,
 * cc += tc c, s += ts, c += tc, n += coef (x 1 is exact).  The sums are
 * vectorised across the six accumulators of a basis, not across the
 * packets, so that each still adds its terms packet by packet in k order:
 * the same bits as a plain per-packet loop, which a reduction across the
 * packets would not give.  A packet that contributes nothing has coef 0,
 * whose terms are +-0 and leave a sum unchanged: a sum that starts at +0
 * is never -0, and x + (+-0) = x for every other x.  hi = 0 leaves out c
 * and n (the cx1 sums use only ss, sc and cc).  (Loads go through memcpy,
 * which needs no alignment.) */
static inline __attribute__((always_inline)) void basis_terms(basis_acc *a, double coef,
                                                              const double *fa, const double *fb,
                                                              const double *fc, const int hi)
{
    v4d va, vb;
    v2d vc;
    memcpy(&va, fa, sizeof va);
    memcpy(&vb, fb, sizeof vb);
    memcpy(&vc, fc, sizeof vc);
    const v4d c4 = {coef, coef, coef, coef};
    const v2d c2 = __builtin_shufflevector(c4, c4, 0, 1);
    a->lo += (c4 * va) * vb;
    if (hi)
        a->hi += c2 * vc;
}

/* Adds the terms of the n packets of a block, coefficients coef[], to the
 * sums of one basis (factors fa, fb, fc of the block's first packet), as
 * basis_terms() does lane by lane but on vectors of two doubles only: the
 * baseline x86-64 copy has no registers of four, and GCC's lowering of a
 * four-lane vector there goes through memory (two 16-byte stores read back
 * as one, which the processor cannot forward), a stall on each sum's
 * chain.  The same products and sums per lane, so the same bits. */
static inline __attribute__((always_inline)) void basis_block(basis6 *sum, const double *coef,
                                                              const double *fa, const double *fb,
                                                              const double *fc, int n, const int hi)
{
    v2d l0 = {sum->ss, sum->sc}, l1 = {sum->cc, sum->s}, h = {sum->c, sum->n};
    for (int i = 0; i < n; i++) {
        v2d a0, a1, b0, b1, c;
        memcpy(&a0, fa + 4 * i, sizeof a0);
        memcpy(&a1, fa + 4 * i + 2, sizeof a1);
        memcpy(&b0, fb + 4 * i, sizeof b0);
        memcpy(&b1, fb + 4 * i + 2, sizeof b1);
        memcpy(&c, fc + 2 * i, sizeof c);
        const v2d k = {coef[i], coef[i]};
        l0 += (k * a0) * b0;
        l1 += (k * a1) * b1;
        if (hi)
            h += k * c;
    }
    sum->ss = l0[0];
    sum->sc = l0[1];
    sum->cc = l1[0];
    sum->s = l1[1];
    sum->c = h[0];
    sum->n = h[1];
}

/* Kr = dF/dr and Cr = dF/dr' (5x5) from the sums of the fixed angles, at
 * spin (cs, ss). */
static void jac_assemble(const td_coupling_model *cm, const jac_sums *js, double cs, double ss,
                         double Kr[NR * NR], double Cr[NR * NR])
{
    const double W = cm->omega, R = cm->R, Rc = cm->Rc, Rs = cm->Rs, c = cm->c_y;
    const double c0 = cm->cos_alpha0, s0 = cm->sin_alpha0;
    const double R2 = R * R;
    const basis6 y = spin_basis(&js->y, cs, ss), b = spin_basis(&js->b, cs, ss);
    const basis6 z = spin_basis(&js->z, cs, ss), d = spin_basis(&js->d, cs, ss);
    const basis6 x = spin_basis(&js->x, cs, ss);
    /* cx1 sums of psi = u + alpha0: sps^2 (ss), sps cps (sc), cps^2 (cc). */
    const basis6 a = spin_basis(&js->a, cs * c0 - ss * s0, ss * c0 + cs * s0);
    /* kx2 sums of sps su, sps cu, sps, cps su, cps cu, cps with
     * sps = su c0 + cu s0 and cps = cu c0 - su s0. */
    const double x_ps = c0 * x.ss + s0 * x.sc, x_pc = c0 * x.sc + s0 * x.cc;
    const double x_p = c0 * x.s + s0 * x.c;
    const double x_qs = c0 * x.sc - s0 * x.ss, x_qc = c0 * x.cc - s0 * x.sc;
    const double x_q = c0 * x.c - s0 * x.s;

    /* ky2 S2^T S2 + kz2 S3^T S2 + kz3 S3^T S3 + Omega cz3 S3^T S3' with
     * S2 = (su, -cu, -Rc), S3 = (cu, su, -Rs), S3' = (-su, cu, 0). */
    Kr[0 * NR + 0] = y.ss + b.sc + z.cc - W * d.sc;
    Kr[0 * NR + 1] = -y.sc - b.cc + z.sc + W * d.cc;
    Kr[0 * NR + 2] = -Rc * y.s - Rc * b.c - Rs * z.c;
    Kr[1 * NR + 0] = -y.sc + b.ss + z.sc - W * d.ss;
    Kr[1 * NR + 1] = y.cc - b.sc + z.ss + W * d.sc;
    Kr[1 * NR + 2] = Rc * y.c - Rc * b.s - Rs * z.s;
    Kr[2 * NR + 0] = -Rc * y.s - Rs * b.s - Rs * z.c + Rs * W * d.s;
    Kr[2 * NR + 1] = Rc * y.c + Rs * b.c - Rs * z.s - Rs * W * d.c;
    Kr[2 * NR + 2] = Rc * Rc * y.n + Rs * Rc * b.n + Rs * Rs * z.n;
    /* S1^T gx, S1 = (0, 0, 0, R sps, -R cps),
     * gx = (kx2 S2, Omega cx1 R cps, Omega cx1 R sps). */
    Kr[0 * NR + 3] = Kr[0 * NR + 4] = 0;
    Kr[1 * NR + 3] = Kr[1 * NR + 4] = 0;
    Kr[2 * NR + 3] = Kr[2 * NR + 4] = 0;
    Kr[3 * NR + 0] = R * x_ps;
    Kr[3 * NR + 1] = -R * x_pc;
    Kr[3 * NR + 2] = -R * Rc * x_p;
    Kr[3 * NR + 3] = W * R2 * a.sc;
    Kr[3 * NR + 4] = W * R2 * a.ss;
    Kr[4 * NR + 0] = -R * x_qs;
    Kr[4 * NR + 1] = R * x_qc;
    Kr[4 * NR + 2] = R * Rc * x_q;
    Kr[4 * NR + 3] = -W * R2 * a.cc;
    Kr[4 * NR + 4] = -W * R2 * a.sc;
    /* cz3 S3^T S3 + cx1 S1^T S1 (symmetric). */
    memset(Cr, 0, sizeof(double) * NR * NR);
    Cr[0 * NR + 0] = d.cc;
    Cr[0 * NR + 1] = Cr[1 * NR + 0] = d.sc;
    Cr[0 * NR + 2] = Cr[2 * NR + 0] = -Rs * d.c;
    Cr[1 * NR + 1] = d.ss;
    Cr[1 * NR + 2] = Cr[2 * NR + 1] = -Rs * d.s;
    Cr[2 * NR + 2] = Rs * Rs * d.n;
    Cr[3 * NR + 3] = R2 * a.ss;
    Cr[3 * NR + 4] = Cr[4 * NR + 3] = -R2 * a.sc;
    Cr[4 * NR + 4] = R2 * a.cc;

    /* Oil film on every packet: F_y = -c d(2)', so dF/dr' = -c S2^T S2 and
     * dF/dr = -c Omega S2^T S2' with S2' = (cu, su, 0, 0, 0).  Summed over
     * nz >= MIN_PACKETS equally spaced notches, whatever the spin:
     * sum su^2 = sum cu^2 = nz / 2 and sum su cu = sum su = sum cu = 0
     * (the packet loop used to add these up and got them to round-off). */
    const double half = 0.5 * cm->nz;
    Cr[0 * NR + 0] += -c * half;
    Cr[1 * NR + 1] += -c * half;
    Cr[2 * NR + 2] += -c * Rc * Rc * cm->nz;
    const double cw = -c * W;
    Kr[0 * NR + 1] += cw * half;
    Kr[1 * NR + 0] += -cw * half;
}

/* (al, be) with su X + cu Y = sin(alpha_k) al + cos(alpha_k) be for
 * u = alpha_k + phi, (cf, sf) = cos and sin phi. */
static void fixed_frame(double X, double Y, double cf, double sf, double *al, double *be)
{
    *al = cf * X - sf * Y;
    *be = sf * X + cf * Y;
}

/* The packet loop is written as branch-free passes over arrays, which GCC
 * vectorises across the packets (the Makefile builds this file with
 * -fno-math-errno, so that sqrt needs no error branch, and
 * -fno-trapping-math, so that the selects below may be computed on every
 * packet; neither changes a result).  On x86-64 Linux the evaluation is
 * compiled twice, for AVX2 (4 doubles per instruction) and for the
 * baseline (SSE2, 2), and the dynamic loader picks one for the processor.
 * Both give the same bits: every operation is the same IEEE operation in
 * the same order (AVX2 does not bring FMA, and -std=c11 contracts
 * nothing), and every sum over the packets still runs in k order
 * (src/core/kernel.h; no AVX-512 clone: valgrind cannot run it). */

/* Loop invariants of the packet loop: the coefficients of d and d' in the
 * frame of the fixed notch angles (td_coupling_eval) and the force law's
 * constants. */
typedef struct packet_frame {
    double a1, b1, a2, b2, a3, b3, a4, b4, a5, b5, a6, b6, g2, g3, g5, g6;
    double c, vr2, radial_gap, k_z, Rc, Rs;
} packet_frame;

/* Per packet of a block: d, d', the force, the dissipated power, the slip
 * speed and the contact flags (as doubles, so that the loop has one
 * element size; only filled for the per-packet states), the terms of the force sums and the
 * Jacobian coefficients ky2, kz2, kz3, cz3, kx2, cx1 (0 for a packet that
 * adds none); and how many packets of the block are in flank contact, in
 * contact with friction and on the radial stop. */
typedef struct packet_block {
    double D1[PACKET_BLOCK], D2[PACKET_BLOCK], D3[PACKET_BLOCK];
    double DD1[PACKET_BLOCK], DD2[PACKET_BLOCK], DD3[PACKET_BLOCK];
    double FX[PACKET_BLOCK], FY[PACKET_BLOCK], FZ[PACKET_BLOCK], PW[PACKET_BLOCK], SL[PACKET_BLOCK];
    double CT[PACKET_BLOCK], RCT[PACKET_BLOCK];
    double TP1[PACKET_BLOCK], TP2[PACKET_BLOCK], TQ2[PACKET_BLOCK], TPS[PACKET_BLOCK],
        TPC[PACKET_BLOCK];
    double CKY[PACKET_BLOCK], CKZ[PACKET_BLOCK], CKR[PACKET_BLOCK], CCZ[PACKET_BLOCK],
        CKX[PACKET_BLOCK], CCX[PACKET_BLOCK];
    int ncon, nfr, nrad;
} packet_block;

/* Pass 1 over n packets, across the packets: the force law with selects
 * instead of branches.  The quiet comparisons (isgreaterequal...) give the
 * same answers as >= on numbers and no exception on a NaN.  The friction's
 * square roots and division run on every packet; where they are not
 * wanted the select drops them.  Inlined with the constant flags states
 * (fill the per-packet states) and stop (a radial stop is set), so that
 * each variant carries only the work it needs. */
static inline __attribute__((always_inline)) void
packet_forces(const packet_frame *pf, const double *sk_, const double *ck_, const double *gap_,
              const double *ky_, const double *f_, int n, packet_block *pb, const int states,
              const int stop)
{
    const double a1 = pf->a1, b1 = pf->b1, a2 = pf->a2, b2 = pf->b2, a3 = pf->a3, b3 = pf->b3;
    const double a4 = pf->a4, b4 = pf->b4, a5 = pf->a5, b5 = pf->b5, a6 = pf->a6, b6 = pf->b6;
    const double g2 = pf->g2, g3 = pf->g3, g5 = pf->g5, g6 = pf->g6;
    const double c = pf->c, vr2 = pf->vr2, radial_gap = pf->radial_gap, k_z = pf->k_z;
    const double Rc = pf->Rc, Rs = pf->Rs;
    /* Counters as wide as a double, so that the vectoriser keeps one
     * packet per lane of the doubles' vectors (with int counters it takes
     * twice as many packets per iteration and runs out of registers). */
    long ncon = 0, nfr = 0, nrad = 0;
    for (int i = 0; i < n; i++) {
        const double sk = sk_[i], ck = ck_[i];
        const double d1 = sk * a1 + ck * b1;
        const double d2 = sk * a2 + ck * b2 + g2;
        const double d3 = sk * a3 + ck * b3 + g3;
        const double dd1 = sk * a4 + ck * b4;
        const double dd2 = sk * a5 + ck * b5 + g5;
        const double dd3 = sk * a6 + ck * b6 + g6;

        /* Oil film on every packet. */
        const double Fy0 = -c * dd2;

        /* Flank contact beyond the gap, on the side of d(2). */
        const double gap = gap_[i], kk = ky_[i], f = f_[i];
        const double ad2 = fabs(d2);
        const long con = isgreaterequal(ad2, gap);
        const double sg = isgreaterequal(d2, 0.0) ? 1.0 : -1.0;
        const double Nk = kk * (ad2 - gap);
        const double Fy = con ? Fy0 - sg * Nk : Fy0;

        /* Friction f N_k on a packet in contact with f > 0, regularised
         * sign v / sqrt(v^2 + v_reg^2) in both directions with one
         * division: 1 / (r1 r3) times r3 and r1. */
        const long fr = con & isgreater(f, 0.0);
        const double r1 = sqrt(dd1 * dd1 + vr2), r3 = sqrt(dd3 * dd3 + vr2);
        const double p13 = 1.0 / (r1 * r3);
        const double h1 = r3 * p13, h3 = r1 * p13;
        const double s1 = dd1 * h1, s3 = dd3 * h3;
        const double fN = f * Nk;
        const double Fx = fr ? -fN * s1 : 0.0;
        const double Fzf = fr ? -fN * s3 : 0.0;

        /* Radial stop, frictionless. */
        double Fz = Fzf;
        long rad = 0;
        if (stop) {
            const double ad3 = fabs(d3);
            rad = isgreaterequal(ad3, radial_gap);
            const double sg3 = isgreaterequal(d3, 0.0) ? 1.0 : -1.0;
            Fz = rad ? Fzf - k_z * sg3 * (ad3 - radial_gap) : Fzf;
            pb->CKR[i] = rad ? -k_z : 0.0;
            nrad += rad;
        }

        pb->TP1[i] = sk * Fy + ck * Fz;
        pb->TP2[i] = ck * Fy - sk * Fz;
        pb->TQ2[i] = -Rc * Fy - Rs * Fz;
        pb->TPS[i] = sk * Fx;
        pb->TPC[i] = ck * Fx;

        /* Jacobian coefficients (see jac_sums). */
        const double fks = -f * kk * sg, fNv = -fN * vr2;
        pb->CKY[i] = con ? -kk : 0.0;
        pb->CKZ[i] = fr ? fks * s3 : 0.0;
        pb->CCZ[i] = fr ? fNv * h3 * h3 * h3 : 0.0;
        pb->CKX[i] = fr ? fks * s1 : 0.0;
        pb->CCX[i] = fr ? fNv * h1 * h1 * h1 : 0.0;
        ncon += con;
        nfr += fr;

        if (states) {
            const double power0 = c * dd2 * dd2;
            pb->D1[i] = d1;
            pb->D2[i] = d2;
            pb->D3[i] = d3;
            pb->DD1[i] = dd1;
            pb->DD2[i] = dd2;
            pb->DD3[i] = dd3;
            pb->FX[i] = Fx;
            pb->FY[i] = Fy;
            pb->FZ[i] = Fz;
            pb->PW[i] = fr ? power0 + fN * (dd1 * s1 + dd3 * s3) : power0;
            pb->SL[i] = sqrt(dd1 * dd1 + dd3 * dd3);
            pb->CT[i] = con ? sg : 0.0;
            pb->RCT[i] = rad ? 1.0 : 0.0;
        }
    }
    pb->ncon = ncon > 0;
    pb->nfr = nfr > 0;
    pb->nrad = nrad > 0;
}

TD_KERNEL_CLONES
static void eval_packets(const td_coupling_model *cm, double spin_angle_rad, const double q[NDOF],
                         const double qd[NDOF], double F[NDOF], double dFdq[NDOF * NDOF],
                         double dFdqd[NDOF * NDOF], td_coupling_state *per_packet_out)
{
    double r[NR], rd[NR];
    apply_p(cm, q, r);
    apply_p(cm, qd, rd);
    for (int a = 0; a < NR; a++)
        r[a] += cm->rmis[a];

    const double cs = cos(spin_angle_rad), ss = sin(spin_angle_rad);
    const double c0 = cm->cos_alpha0, s0 = cm->sin_alpha0;
    /* Flank angle psi = alpha_k + alpha0 + spin. */
    const double cps0 = cs * c0 - ss * s0, sps0 = ss * c0 + cs * s0;
    const double W = cm->omega;
    const double R = cm->R, Rc = cm->Rc, Rs = cm->Rs;
    const double Ey = r[0], Ez = r[1], tw = r[2], db = r[3], dg = r[4];
    const double Eyd = rd[0], Ezd = rd[1], twd = rd[2], dbd = rd[3], dgd = rd[4];

    /* Every component of d and d' is sin(alpha_k) al + cos(alpha_k) be + ga
     * with al, be, ga the same for all packets: the mesh-plane motion is
     * turned back into the frame of the fixed notch angles once, instead of
     * turning every notch by the spin.  From the kinematics (file head):
     *   d(1)  = R (sps db - cps dg)
     *   d(2)  = su Ey - cu Ez - Rc tw
     *   d(3)  = cu Ey + su Ez - Rs tw
     *   d(1)' = sps R (db' + Omega dg) + cps R (Omega db - dg')
     *   d(2)' = su (Ey' + Omega Ez) + cu (Omega Ey - Ez') - Rc tw'
     *   d(3)' = su (Ez' - Omega Ey) + cu (Ey' + Omega Ez) - Rs tw' */
    double a1, b1, a2, b2, a3, b3, a4, b4, a5, b5, a6, b6;
    fixed_frame(R * db, -R * dg, cps0, sps0, &a1, &b1);
    fixed_frame(Ey, -Ez, cs, ss, &a2, &b2);
    fixed_frame(Ez, Ey, cs, ss, &a3, &b3);
    fixed_frame(R * (dbd + W * dg), R * (W * db - dgd), cps0, sps0, &a4, &b4);
    fixed_frame(Eyd + W * Ez, W * Ey - Ezd, cs, ss, &a5, &b5);
    fixed_frame(Ezd - W * Ey, Eyd + W * Ez, cs, ss, &a6, &b6);
    const double g2 = -Rc * tw, g3 = -Rs * tw, g5 = -Rc * twd, g6 = -Rs * twd;

    /* Everything the packet loop reads goes into locals first: the stores
     * to per_packet_out could otherwise alias the model and force a reload
     * of every field on every packet. */
    const int nz = cm->nz;
    const double *const ca = cm->ca, *const sa = cm->sa;
    const double *const gapv = cm->gap, *const kyv = cm->ky, *const fricv = cm->fric;
    const double c = cm->c_y, vr2 = cm->v_reg * cm->v_reg;
    const double radial_gap = cm->radial_gap, k_z = cm->k_z;
    const int has_stop = radial_gap > 0;
    const int jac = dFdq != NULL || dFdqd != NULL;
    const packet_frame pf = {a1, b1, a2, b2, a3, b3, a4, b4, a5, b5, a6, b6, g2, g3, g5, g6,
                             c, vr2, radial_gap, k_z, Rc, Rs};

    /* Force sums in the frame of the fixed notch angles a = alpha_k:
     * P1 = sum sin(a) Fy + cos(a) Fz, P2 = sum cos(a) Fy - sin(a) Fz,
     * Pxs = sum sin(a) Fx, Pxc = sum cos(a) Fx; Q2 directly. */
    double P1 = 0, P2 = 0, Q2 = 0, Pxs = 0, Pxc = 0;
    jac_sums js;
    memset(&js, 0, sizeof js);

    for (int k0 = 0; k0 < nz; k0 += PACKET_BLOCK) {
        const int n = nz - k0 > PACKET_BLOCK ? PACKET_BLOCK : nz - k0;
        const double *const sk_ = sa + k0, *const ck_ = ca + k0;
        const double *const gap_ = gapv + k0, *const ky_ = kyv + k0, *const f_ = fricv + k0;
        packet_block pb;
        if (per_packet_out) {
            if (has_stop)
                packet_forces(&pf, sk_, ck_, gap_, ky_, f_, n, &pb, 1, 1);
            else
                packet_forces(&pf, sk_, ck_, gap_, ky_, f_, n, &pb, 1, 0);
        } else {
            if (has_stop)
                packet_forces(&pf, sk_, ck_, gap_, ky_, f_, n, &pb, 0, 1);
            else
                packet_forces(&pf, sk_, ck_, gap_, ky_, f_, n, &pb, 0, 0);
        }

        /* Pass 2: the force sums, packet by packet in k order.  A packet
         * without friction has Fx = +0, whose terms leave the sums as they
         * are (basis_terms). */
        for (int i = 0; i < n; i++) {
            P1 += pb.TP1[i];
            P2 += pb.TP2[i];
            Q2 += pb.TQ2[i];
            Pxs += pb.TPS[i];
            Pxc += pb.TPC[i];
        }

        /* Pass 3: the Jacobian sums, packet by packet (basis_terms); the
         * bases none of whose packets in the block contributes are skipped
         * (their terms would all be zero). */
        if (jac) {
            const double *const fa = cm->bas_a + 4 * k0, *const fb = cm->bas_b + 4 * k0;
            const double *const fc = cm->bas_c + 2 * k0;
            if (pb.nfr > 0 && cm->wide_sums) {
                /* The five bases in one loop: ten independent chains of
                 * sums, which the processor overlaps. */
                /* (Zeroed first only to spare GCC 12 a false
                 * maybe-uninitialized on the vector lanes.) */
                basis_acc y = {0}, b = {0}, d = {0}, x = {0}, a = {0};
                basis_acc_load(&y, &js.y);
                basis_acc_load(&b, &js.b);
                basis_acc_load(&d, &js.d);
                basis_acc_load(&x, &js.x);
                basis_acc_load(&a, &js.a);
                for (int i = 0; i < n; i++) {
                    const double *const pa = fa + 4 * i, *const pb4 = fb + 4 * i,
                                        *const pc = fc + 2 * i;
                    basis_terms(&y, pb.CKY[i], pa, pb4, pc, 1);
                    basis_terms(&b, pb.CKZ[i], pa, pb4, pc, 1);
                    basis_terms(&d, pb.CCZ[i], pa, pb4, pc, 1);
                    basis_terms(&x, pb.CKX[i], pa, pb4, pc, 1);
                    basis_terms(&a, pb.CCX[i], pa, pb4, pc, 0);
                }
                basis_acc_store(&js.y, &y);
                basis_acc_store(&js.b, &b);
                basis_acc_store(&js.d, &d);
                basis_acc_store(&js.x, &x);
                basis_acc_store(&js.a, &a);
            } else if (pb.nfr > 0) {
                basis_block(&js.y, pb.CKY, fa, fb, fc, n, 1);
                basis_block(&js.b, pb.CKZ, fa, fb, fc, n, 1);
                basis_block(&js.d, pb.CCZ, fa, fb, fc, n, 1);
                basis_block(&js.x, pb.CKX, fa, fb, fc, n, 1);
                basis_block(&js.a, pb.CCX, fa, fb, fc, n, 0);
            } else if (pb.ncon > 0) {
                basis_block(&js.y, pb.CKY, fa, fb, fc, n, 1);
            }
            if (pb.nrad > 0)
                basis_block(&js.z, pb.CKR, fa, fb, fc, n, 1);
        }

        if (per_packet_out) {
            for (int i = 0; i < n; i++) {
                td_coupling_state *st = &per_packet_out[k0 + i];
                st->d_m[0] = pb.D1[i];
                st->d_m[1] = pb.D2[i];
                st->d_m[2] = pb.D3[i];
                st->dd_m_s[0] = pb.DD1[i];
                st->dd_m_s[1] = pb.DD2[i];
                st->dd_m_s[2] = pb.DD3[i];
                st->force_n[0] = pb.FX[i];
                st->force_n[1] = pb.FY[i];
                st->force_n[2] = pb.FZ[i];
                st->contact = (int)pb.CT[i];
                st->radial_contact = (int)pb.RCT[i];
                st->slip_m_s = pb.SL[i];
                st->power_w = pb.PW[i];
            }
        }
    }

    /* Q = sum S^T F_k turned by the spin: su Fy + cu Fz, -cu Fy + su Fz,
     * R sps Fx, -R cps Fx. */
    const double Q[NR] = {cs * P1 + ss * P2, ss * P1 - cs * P2, Q2,
                          R * (cps0 * Pxs + sps0 * Pxc), -R * (cps0 * Pxc - sps0 * Pxs)};
    apply_pt(cm, Q, 1, F, 1);
    if (cm->torque_pair) {
        F[2] += cm->torque;
        F[7] -= cm->torque;
    }
    if (!jac)
        return;

    double Kr[NR * NR], Cr[NR * NR];
    jac_assemble(cm, &js, cs, ss, Kr, Cr);
    if (dFdq)
        congruence(cm, Kr, dFdq);
    if (dFdqd)
        congruence(cm, Cr, dFdqd);
}

void td_coupling_eval(const td_coupling_model *cm, double t_s, double spin_angle_rad,
                      const double q[NDOF], const double qd[NDOF], double F[NDOF],
                      double dFdq[NDOF * NDOF], double dFdqd[NDOF * NDOF],
                      td_coupling_state *per_packet_out)
{
    (void)t_s;
    eval_packets(cm, spin_angle_rad, q, qd, F, dFdq, dFdqd, per_packet_out);
}

void td_coupling_summarize(const td_coupling_state *st, size_t n, td_coupling_summary *out)
{
    memset(out, 0, sizeof *out);
    if (n == 0)
        return;
    size_t nc = 0, nl = 0;
    for (size_t k = 0; k < n; k++) {
        nc += st[k].contact != 0;
        nl += st[k].contact > 0;
        out->power_w += st[k].power_w;
        if (st[k].slip_m_s > out->max_slip_m_s)
            out->max_slip_m_s = st[k].slip_m_s;
        if (fabs(st[k].force_n[1]) > out->max_force_n)
            out->max_force_n = fabs(st[k].force_n[1]);
    }
    out->contact_share = (double)nc / (double)n;
    out->loaded_share = (double)nl / (double)n;
}

void td_coupling_half_blocks(const td_coupling_model *cm, int half, double M[25],
                             double G_per_rad_s[25])
{
    /* Both halves carry the same rigid body (paper: m1 = m2). */
    (void)half;
    memset(M, 0, 25 * sizeof(double));
    memset(G_per_rad_s, 0, 25 * sizeof(double));
    M[0 * 5 + 0] = cm->mass;
    M[1 * 5 + 1] = cm->mass;
    M[2 * 5 + 2] = cm->polar;
    M[3 * 5 + 3] = cm->diametral;
    M[4 * 5 + 4] = cm->diametral;
    G_per_rad_s[3 * 5 + 4] = cm->polar;
    G_per_rad_s[4 * 5 + 3] = -cm->polar;
}

void td_coupling_linear_stiffness(const td_coupling_model *cm, double K[NDOF * NDOF])
{
    /* K_r = sum_k ky_k S2_k^T S2_k at spin 0 (tangential contact only). */
    double Kr[NR * NR] = {0};
    for (int k = 0; k < cm->nz; k++) {
        const double S2[3] = {cm->sa[k], -cm->ca[k], -cm->Rc};
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                Kr[i * NR + j] += cm->ky[k] * S2[i] * S2[j];
    }
    congruence(cm, Kr, K);
}
