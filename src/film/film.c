/* Short-bearing oil film with cavitation, see turbodiag/film.h. */
#include "turbodiag/film.h"
#include "turbodiag/units.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Smallest sensible quadrature: below it the cavitation kink is resolved by
 * too few points for the second-order error law to hold. */
#define FILM_MIN_NODES 8

/* Equilibrium search: stop when the force balance is met to this fraction
 * of the load (round-off of the quadrature sum is ~1e-15 of it). */
#define FILM_EQ_TOL 1e-12
#define FILM_EQ_MAX_ITER 100
/* A Newton step may cover at most this share of the remaining distance to
 * the bore, so an iterate never leaves the clearance: the film force grows
 * without bound towards the wall and Newton's linear model overshoots. */
#define FILM_EQ_WALL_SHARE 0.5
/* Starting offset of the equilibrium search, a share of the clearance. */
#define FILM_EQ_START 0.1

struct td_film {
    td_film_config cfg;
    /* Per node: cos, sin, and the two terms of the film shape that do not
     * move with the journal, h0 = c - d |sin| and g0 = -d d|sin|/dtheta,
     * so that the hot loop forms h and dh/dtheta with the same operations
     * in the same order as from the angles. */
    double *cs;      /* nodes x (cos, sin, h0, g0)                            */
    double d_m;      /* lemon lobe offset preload * c                        */
    double w;        /* quadrature weight 2 pi / nodes times R               */
    double k;        /* mu L^3                                               */
};

void td_film_config_init(td_film_config *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->nodes = TD_FILM_DEFAULT_NODES;
}

td_film *td_film_alloc(const td_film_config *cfg, td_error *err)
{
    static const char *names[] = {"radius_m", "length_m", "clearance_m", "viscosity_pa_s"};
    const double vals[] = {cfg->radius_m, cfg->length_m, cfg->clearance_m, cfg->viscosity_pa_s};
    for (int i = 0; i < 4; i++)
        if (!(vals[i] > 0) || !isfinite(vals[i])) {
            td_error_set(err, TD_EINVAL, "oil film: %s must be > 0 (got %g)", names[i], vals[i]);
            return NULL;
        }
    if (!(cfg->preload >= 0 && cfg->preload < 1)) {
        td_error_set(err, TD_EINVAL, "oil film: preload must be in [0, 1) (got %g)", cfg->preload);
        return NULL;
    }
    if (cfg->nodes < FILM_MIN_NODES) {
        td_error_set(err, TD_EINVAL, "oil film: nodes must be >= %d (got %d)", FILM_MIN_NODES,
                     cfg->nodes);
        return NULL;
    }
    td_film *f = calloc(1, sizeof *f);
    double *cs = f != NULL ? malloc(4 * (size_t)cfg->nodes * sizeof *cs) : NULL;
    if (cs == NULL) {
        free(f);
        td_error_set(err, TD_ENOMEM, "oil film: out of memory for %d nodes", cfg->nodes);
        return NULL;
    }
    f->cfg = *cfg;
    f->cs = cs;
    f->d_m = cfg->preload * cfg->clearance_m;
    f->w = cfg->radius_m * 2.0 * TD_PI / (double)cfg->nodes;
    f->k = cfg->viscosity_pa_s * cfg->length_m * cfg->length_m * cfg->length_m;
    /* Midpoint angles: none falls on the split line (theta = 0, pi), where
     * |sin theta| of the lemon bore has its kink. */
    for (int j = 0; j < cfg->nodes; j++) {
        double th = (j + 0.5) * 2.0 * TD_PI / (double)cfg->nodes;
        double c = cos(th), s = sin(th);
        cs[4 * j] = c;
        cs[4 * j + 1] = s;
        cs[4 * j + 2] = cfg->clearance_m - f->d_m * (s >= 0 ? s : -s);
        /* d(d |sin theta|)/dtheta = d sign(sin theta) cos theta */
        cs[4 * j + 3] = -f->d_m * ((s >= 0 ? 1.0 : -1.0) * c);
    }
    return f;
}

void td_film_free(td_film *f)
{
    if (f == NULL)
        return;
    free(f->cs);
    free(f);
}

td_status td_film_eval(const td_film *f, double omega_rad_s, const double x[2],
                       const double xd[2], double F[2], double dFdx[4], double dFdxd[4],
                       double *hmin_m)
{
    const double half_w = 0.5 * omega_rad_s;
    const double y = x[0], z = x[1], yd = xd[0], zd = xd[1];
    double fy = 0, fz = 0, hmin = HUGE_VAL;
    /* Jacobian sums over the loaded nodes: a_xy = sum x y h^-3 and b_xy =
     * sum 3 G h^-4 x y for x, y in (cos, sin).  With P = -G h^-3,
     * dh/dy = -cos, dh/dz = -sin, dG/dy = (omega/2) sin, dG/dz = -(omega/2)
     * cos, dG/dyd = -cos, dG/dzd = -sin:
     *     dFy/dy = (omega/2) a_cs + b_cc    dFy/dz = -(omega/2) a_cc + b_cs
     *     dFz/dy = (omega/2) a_ss + b_cs    dFz/dz = -(omega/2) a_cs + b_ss
     *     dF/dq' = -[a_cc a_cs; a_cs a_ss]
     * (times mu L^3 and the quadrature weight): six sums per node instead
     * of the eight entries. */
    double acc = 0, acs = 0, ass = 0, bcc = 0, bcs = 0, bss = 0;
    const int jac = dFdx != NULL || dFdxd != NULL;
    for (int j = 0; j < f->cfg.nodes; j++) {
        const double ct = f->cs[4 * j], st = f->cs[4 * j + 1];
        const double h = f->cs[4 * j + 2] - y * ct - z * st;
        if (h < hmin)
            hmin = h;
        if (!(h > 0))
            return TD_ERANGE;
        /* G = (omega/2) dh/dtheta + dh/dt; the film carries pressure only
         * where G < 0 (a converging or squeezed film). */
        const double dh_dth = f->cs[4 * j + 3] + y * st - z * ct;
        const double G = half_w * dh_dth - yd * ct - zd * st;
        if (G >= 0)
            continue;
        const double ih = 1.0 / h, ih3 = ih * ih * ih;
        const double P = -G * ih3; /* times mu L^3, applied at the end */
        fy -= P * ct;
        fz -= P * st;
        if (!jac)
            continue;
        const double g3 = 3.0 * G * ih3 * ih, cc = ct * ct, cs = ct * st, ss = st * st;
        acc += cc * ih3;
        acs += cs * ih3;
        ass += ss * ih3;
        bcc += g3 * cc;
        bcs += g3 * cs;
        bss += g3 * ss;
    }
    const double s = f->k * f->w;
    F[0] = s * fy;
    F[1] = s * fz;
    if (dFdx != NULL) {
        dFdx[0] = s * (half_w * acs + bcc);
        dFdx[1] = s * (-half_w * acc + bcs);
        dFdx[2] = s * (half_w * ass + bcs);
        dFdx[3] = s * (-half_w * acs + bss);
    }
    if (dFdxd != NULL) {
        dFdxd[0] = -s * acc;
        dFdxd[1] = dFdxd[2] = -s * acs;
        dFdxd[3] = -s * ass;
    }
    if (hmin_m != NULL)
        *hmin_m = hmin;
    return TD_OK;
}

void td_film_ocvirk(const td_film_config *cfg, double omega_rad_s, double eps,
                    double *radial_n, double *tangential_n)
{
    const double L = cfg->length_m, c = cfg->clearance_m;
    const double a = cfg->viscosity_pa_s * omega_rad_s * cfg->radius_m * L * L * L / (c * c);
    const double q = 1.0 - eps * eps;
    *radial_n = a * eps * eps / (q * q);
    *tangential_n = a * TD_PI * eps / (4.0 * q * sqrt(q));
}

td_status td_film_equilibrium(const td_film *f, double omega_rad_s, const double load_n[2],
                              double x[2], td_error *err)
{
    const double W = hypot(load_n[0], load_n[1]);
    x[0] = x[1] = 0.0;
    if (W == 0)
        return TD_OK;
    if (!(omega_rad_s > 0))
        return td_error_set(err, TD_EINVAL,
                            "oil film: a static load of %g N needs a running journal (omega = %g "
                            "rad/s)",
                            W, omega_rad_s);
    /* Start a tenth of the clearance off-centre along the load: at the
     * exact centre of a cylindrical bore the still film has no converging
     * part and its Jacobian is singular. */
    const double zero[2] = {0, 0};
    x[0] = FILM_EQ_START * f->cfg.clearance_m * load_n[0] / W;
    x[1] = FILM_EQ_START * f->cfg.clearance_m * load_n[1] / W;
    double res = HUGE_VAL;
    for (int it = 0; it < FILM_EQ_MAX_ITER; it++) {
        double F[2], J[4], hmin;
        if (td_film_eval(f, omega_rad_s, x, zero, F, J, NULL, &hmin) != TD_OK)
            break;
        double r0 = F[0] + load_n[0], r1 = F[1] + load_n[1];
        res = hypot(r0, r1) / W;
        if (res <= FILM_EQ_TOL)
            return TD_OK;
        /* J dx = -r */
        double det = J[0] * J[3] - J[1] * J[2];
        if (!(fabs(det) > 0))
            break;
        double dx0 = (-r0 * J[3] + r1 * J[1]) / det;
        double dx1 = (-r1 * J[0] + r0 * J[2]) / det;
        double step = hypot(dx0, dx1), lim = FILM_EQ_WALL_SHARE * hmin;
        double lam = step > lim ? lim / step : 1.0;
        x[0] += lam * dx0;
        x[1] += lam * dx1;
    }
    return td_error_set(err, TD_ENOTCONV,
                        "oil film: no equilibrium for a %g N load at %g rad/s (force balance "
                        "residual %.3g of the load)",
                        W, omega_rad_s, res);
}
