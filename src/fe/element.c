/*
 * Timoshenko rotating shaft element (paper appendix A and B).
 *
 * Bending is written once for a generic plane with DOFs (u1, theta1, u2,
 * theta2), where theta = du/dx for a slender beam, using the closed forms of
 * the interdependent Timoshenko interpolation (Friswell et al., "Dynamics of
 * Rotating Machines", 2010, section 5.4; the same matrices as ROSS's
 * ShaftElement for a uniform element).  The x-y plane maps onto it as
 * (v, gamma) since dv/dx = gamma; the x-z plane as (w, -beta) since
 * dw/dx = -beta, which is the sign matrix T = diag(1, -1, 1, -1).
 *
 * The gyroscopic matrix comes from the spin term of the kinetic energy of
 * the slices, rho J_p Omega (beta' gamma - ...): per unit length the beta
 * equation gets +Omega rho Jp gamma' and the gamma equation -Omega rho Jp
 * beta' (angular momentum of a spinning slice whose axis is tilted), so
 * with the rotation interpolation beta = -N_theta T q_b, gamma = N_theta q_a
 *     G_ab = 2 R T,   G_ba = -2 T R,
 * R being the rotary inertia matrix and J_p = 2 I for a circular section.
 */
#include <math.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/units.h"


/* Element DOF indices of the two bending planes and of torsion. */
static const int plane_xy[4] = {TD_FE_V, TD_FE_GAMMA, TD_FE_NODE_DOFS + TD_FE_V,
                                TD_FE_NODE_DOFS + TD_FE_GAMMA};
static const int plane_xz[4] = {TD_FE_W, TD_FE_BETA, TD_FE_NODE_DOFS + TD_FE_W,
                                TD_FE_NODE_DOFS + TD_FE_BETA};
/* theta = T * (w, beta) in the x-z plane. */
static const double plane_xz_sign[4] = {1.0, -1.0, 1.0, -1.0};

double td_fe_shear_coefficient(double outer_diameter_m, double inner_diameter_m, double poisson)
{
    double m = outer_diameter_m > 0 ? inner_diameter_m / outer_diameter_m : 0.0;
    double m2 = m * m;
    double s = (1.0 + m2) * (1.0 + m2);
    return 6.0 * (1.0 + poisson) * s / ((7.0 + 6.0 * poisson) * s + (20.0 + 12.0 * poisson) * m2);
}

static void section(const td_fe_beam *b, double *area, double *inertia)
{
    double d4o = pow(b->outer_diameter_m, 4), d4i = pow(b->inner_diameter_m, 4);
    *area = TD_PI / 4.0 * (b->outer_diameter_m * b->outer_diameter_m -
                          b->inner_diameter_m * b->inner_diameter_m);
    *inertia = TD_PI / 64.0 * (d4o - d4i);
}

double td_fe_shear_parameter(const td_fe_beam *b)
{
    double area, inertia;
    section(b, &area, &inertia);
    double nu = b->youngs_modulus_pa / (2.0 * b->shear_modulus_pa) - 1.0;
    double kappa = td_fe_shear_coefficient(b->outer_diameter_m, b->inner_diameter_m, nu);
    return 12.0 * b->youngs_modulus_pa * inertia /
           (kappa * b->shear_modulus_pa * area * b->length_m * b->length_m);
}

static td_status check_beam(const td_fe_beam *b, td_error *err)
{
    if (!(b->length_m > 0) || !isfinite(b->length_m))
        return td_error_set(err, TD_EINVAL, "shaft element length_m must be > 0 (got %g)",
                            b->length_m);
    if (!(b->outer_diameter_m > 0) || !(b->inner_diameter_m >= 0) ||
        !(b->inner_diameter_m < b->outer_diameter_m))
        return td_error_set(err, TD_EINVAL,
                            "shaft element needs 0 <= inner < outer diameter (got %g, %g)",
                            b->inner_diameter_m, b->outer_diameter_m);
    if (!(b->density_kg_m3 > 0) || !(b->youngs_modulus_pa > 0) || !(b->shear_modulus_pa > 0))
        return td_error_set(err, TD_EINVAL,
                            "shaft material needs density, E and G > 0 (got %g, %g, %g)",
                            b->density_kg_m3, b->youngs_modulus_pa, b->shear_modulus_pa);
    /* E/(2G) - 1 is the Poisson ratio; outside (-1, 0.5] the material is not
     * isotropic-elastic and the shear coefficient is meaningless. */
    double nu = b->youngs_modulus_pa / (2.0 * b->shear_modulus_pa) - 1.0;
    if (!(nu > -1.0 && nu <= 0.5))
        return td_error_set(err, TD_EINVAL,
                            "shaft material E/(2G)-1 = %g is not a Poisson ratio in (-1, 0.5]", nu);
    return TD_OK;
}

/* Plane matrices in (u1, theta1, u2, theta2), row-major 4x4. */
static void plane_matrices(const td_fe_beam *b, double mt[16], double mr[16], double kb[16])
{
    double area, inertia;
    section(b, &area, &inertia);
    const double L = b->length_m, phi = td_fe_shear_parameter(b);
    const double p2 = phi * phi, d2 = (1.0 + phi) * (1.0 + phi);

    /* Translational inertia, rho A L / (1260 (1+phi)^2) * [...]. */
    double m1 = 468 + 882 * phi + 420 * p2;
    double m2 = 66 + 115.5 * phi + 52.5 * p2;
    double m3 = 162 + 378 * phi + 210 * p2;
    double m4 = 39 + 94.5 * phi + 52.5 * p2;
    double m5 = 12 + 21 * phi + 10.5 * p2;
    double m7 = 9 + 21 * phi + 10.5 * p2;
    double st = b->density_kg_m3 * area * L / (1260.0 * d2);
    const double t[16] = {m1,     L * m2,      m3,     -L * m4,
                          L * m2, L * L * m5,  L * m4, -L * L * m7,
                          m3,     L * m4,      m1,     -L * m2,
                          -L * m4, -L * L * m7, -L * m2, L * L * m5};
    /* Rotary inertia, rho I / (210 L (1+phi)^2) * [...]. */
    double r1 = 252, r2 = 21 - 105 * phi, r4 = 28 + 35 * phi + 70 * p2, r5 = 7 + 35 * phi - 35 * p2;
    double sr = b->density_kg_m3 * inertia / (210.0 * L * d2);
    const double r[16] = {r1,     L * r2,      -r1,     L * r2,
                          L * r2, L * L * r4,  -L * r2, -L * L * r5,
                          -r1,    -L * r2,     r1,      -L * r2,
                          L * r2, -L * L * r5, -L * r2, L * L * r4};
    /* Bending with shear, E I / (L^3 (1+phi)) * [...]. */
    double sk = b->youngs_modulus_pa * inertia / (L * L * L * (1.0 + phi));
    const double k[16] = {12,    6 * L,                 -12,    6 * L,
                          6 * L, (4 + phi) * L * L,     -6 * L, (2 - phi) * L * L,
                          -12,   -6 * L,                12,     -6 * L,
                          6 * L, (2 - phi) * L * L,     -6 * L, (4 + phi) * L * L};
    for (int i = 0; i < 16; i++) {
        mt[i] = st * t[i];
        mr[i] = sr * r[i];
        kb[i] = sk * k[i];
    }
}

td_status td_fe_shaft_matrices(const td_fe_beam *b, double *me, double *ke, double *ge,
                               td_error *err)
{
    td_status st = check_beam(b, err);
    if (st != TD_OK)
        return st;
    const int n = TD_FE_ELEM_DOFS;
    double mt[16], mr[16], kb[16];
    plane_matrices(b, mt, mr, kb);
    double area, inertia;
    section(b, &area, &inertia);
    const double jp = 2.0 * inertia, L = b->length_m;

    if (me)
        memset(me, 0, sizeof(double) * (size_t)(n * n));
    if (ke)
        memset(ke, 0, sizeof(double) * (size_t)(n * n));
    if (ge)
        memset(ge, 0, sizeof(double) * (size_t)(n * n));
    for (int r = 0; r < 4; r++) {
        for (int c = 0; c < 4; c++) {
            int ar = plane_xy[r], ac = plane_xy[c], br = plane_xz[r], bc = plane_xz[c];
            double sg = plane_xz_sign[r] * plane_xz_sign[c];
            if (me) {
                me[ar * n + ac] += mt[r * 4 + c] + mr[r * 4 + c];
                me[br * n + bc] += sg * (mt[r * 4 + c] + mr[r * 4 + c]);
            }
            if (ke) {
                ke[ar * n + ac] += kb[r * 4 + c];
                ke[br * n + bc] += sg * kb[r * 4 + c];
            }
            if (ge) {
                /* rho Jp = 2 rho I, hence the factor 2 on R. */
                ge[ar * n + bc] += 2.0 * mr[r * 4 + c] * plane_xz_sign[c];
                ge[br * n + ac] -= 2.0 * plane_xz_sign[r] * mr[r * 4 + c];
            }
        }
    }
    /* Torsion: linear interpolation of alpha, consistent polar inertia. */
    const int a1 = TD_FE_ALPHA, a2 = TD_FE_NODE_DOFS + TD_FE_ALPHA;
    if (me) {
        double mp = b->density_kg_m3 * jp * L / 6.0;
        me[a1 * n + a1] += 2 * mp;
        me[a2 * n + a2] += 2 * mp;
        me[a1 * n + a2] += mp;
        me[a2 * n + a1] += mp;
    }
    if (ke) {
        double kt = b->shear_modulus_pa * jp / L;
        ke[a1 * n + a1] += kt;
        ke[a2 * n + a2] += kt;
        ke[a1 * n + a2] -= kt;
        ke[a2 * n + a1] -= kt;
    }
    return TD_OK;
}

void td_fe_shaft_gravity(const td_fe_beam *b, double gravity_m_s2, double fe[TD_FE_ELEM_DOFS])
{
    double area, inertia;
    section(b, &area, &inertia);
    const double L = b->length_m, q = -b->density_kg_m3 * area * gravity_m_s2;
    /* The Timoshenko interpolation gives the same consistent load for a
     * uniform load as the Hermite cubic: (qL/2, qL^2/12, qL/2, -qL^2/12)
     * in (u1, theta1, u2, theta2); mapped onto the x-z plane by T. */
    const double plane[4] = {q * L / 2.0, q * L * L / 12.0, q * L / 2.0, -q * L * L / 12.0};
    memset(fe, 0, sizeof(double) * TD_FE_ELEM_DOFS);
    for (int r = 0; r < 4; r++)
        fe[plane_xz[r]] = plane_xz_sign[r] * plane[r];
}
