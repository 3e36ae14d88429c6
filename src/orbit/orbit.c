/* Shaft orbits: S_max, exact S_p-p (convex hull diameter), the 1X ellipse
 * and decimated plot points.  See include/turbodiag/orbit.h. */
#include "turbodiag/orbit.h"
#include "turbodiag/units.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>


/* Default plot resolution: 512 points draw a smooth orbit of a few
 * revolutions without bloating a JSON report. */
#define DEFAULT_PLOT_POINTS 512
/* Probe axes closer than ~0.06 degree to parallel cannot resolve the
 * perpendicular direction: |sin(angle between them)| must exceed this. */
#define MIN_PROBE_SEPARATION_SIN 1e-3
/* An ellipse whose minor axis is below this fraction of the major one is
 * reported as a line: its turning sense is below the fit's resolution. */
#define LINEAR_MINOR_FRACTION 1e-3
/* Relative pivot below which the 3x3 normal equations count as singular. */
#define SINGULAR_REL 1e-12

typedef struct pt {
    double x, y;
} pt;

struct td_orbit {
    td_orbit_config cfg;
    size_t cap;
    double *h, *v;        /* size cap: samples in the h/v frame     */
    pt *sorted;           /* size cap: copy sorted for the hull     */
    pt *hull;             /* size 2 cap: monotone chain output      */
    double *plot_h, *plot_v; /* size max_plot_points                */
};

void td_orbit_config_default(td_orbit_config *cfg)
{
    if (cfg == NULL)
        return;
    cfg->probe_x_angle_rad = TD_PI / 4.0;
    cfg->probe_y_angle_rad = -TD_PI / 4.0;
    cfg->rotation_ccw = false;
    cfg->max_plot_points = DEFAULT_PLOT_POINTS;
}

static td_status check_config(const td_orbit_config *cfg, td_error *err)
{
    if (cfg == NULL)
        return td_error_set(err, TD_EINVAL, "orbit: config is NULL");
    if (!isfinite(cfg->probe_x_angle_rad) || !isfinite(cfg->probe_y_angle_rad))
        return td_error_set(err, TD_EINVAL, "orbit: probe angles must be finite");
    double s = sin(cfg->probe_x_angle_rad - cfg->probe_y_angle_rad);
    if (fabs(s) < MIN_PROBE_SEPARATION_SIN)
        return td_error_set(err, TD_EINVAL,
                            "orbit: probe axes are parallel (x at %g rad, y at %g rad from "
                            "vertical); they must differ by more than 0.06 degree",
                            cfg->probe_x_angle_rad, cfg->probe_y_angle_rad);
    if (cfg->max_plot_points < 2)
        return td_error_set(err, TD_EINVAL, "orbit: max_plot_points must be >= 2 (got %zu)",
                            cfg->max_plot_points);
    return TD_OK;
}

td_status td_orbit_probes_to_hv(const td_orbit_config *cfg, double a_m, double b_m,
                                double *h_m, double *v_m, td_error *err)
{
    td_status s = check_config(cfg, err);
    if (s != TD_OK)
        return s;
    /* Solve [sin tx  cos tx; sin ty  cos ty] [h; v] = [a; b]. */
    double tx = cfg->probe_x_angle_rad, ty = cfg->probe_y_angle_rad;
    double det = sin(tx - ty);
    *h_m = (a_m * cos(ty) - b_m * cos(tx)) / det;
    *v_m = (b_m * sin(tx) - a_m * sin(ty)) / det;
    return TD_OK;
}

void td_orbit_free(td_orbit *o)
{
    if (o == NULL)
        return;
    free(o->h);
    free(o->v);
    free(o->sorted);
    free(o->hull);
    free(o->plot_h);
    free(o->plot_v);
    free(o);
}

td_orbit *td_orbit_alloc(const td_orbit_config *cfg, size_t max_samples, td_error *err)
{
    if (check_config(cfg, err) != TD_OK)
        return NULL;
    if (max_samples < 3 || max_samples > SIZE_MAX / (2 * sizeof(pt))) {
        td_error_set(err, TD_EINVAL, "orbit: max_samples must be >= 3 (got %zu)", max_samples);
        return NULL;
    }
    td_orbit *o = calloc(1, sizeof *o);
    if (o == NULL) {
        td_error_set(err, TD_ENOMEM, "orbit: out of memory");
        return NULL;
    }
    o->cfg = *cfg;
    o->cap = max_samples;
    o->h = malloc(max_samples * sizeof *o->h);
    o->v = malloc(max_samples * sizeof *o->v);
    o->sorted = malloc(max_samples * sizeof *o->sorted);
    o->hull = malloc(2 * max_samples * sizeof *o->hull);
    o->plot_h = malloc(cfg->max_plot_points * sizeof *o->plot_h);
    o->plot_v = malloc(cfg->max_plot_points * sizeof *o->plot_v);
    if (!o->h || !o->v || !o->sorted || !o->hull || !o->plot_h || !o->plot_v) {
        td_orbit_free(o);
        td_error_set(err, TD_ENOMEM, "orbit: out of memory for %zu samples", max_samples);
        return NULL;
    }
    return o;
}

const char *td_orbit_precession_name(td_orbit_precession p)
{
    switch (p) {
    case TD_ORBIT_FORWARD: return "forward";
    case TD_ORBIT_REVERSE: return "reverse";
    case TD_ORBIT_LINEAR: return "linear";
    }
    return "unknown";
}

/* ---- convex hull and diameter ------------------------------------------ */

static int cmp_pt(const void *pa, const void *pb)
{
    const pt *a = pa, *b = pb;
    if (a->x != b->x)
        return a->x < b->x ? -1 : 1;
    if (a->y != b->y)
        return a->y < b->y ? -1 : 1;
    return 0;
}

static double cross(pt o, pt a, pt b)
{
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

static double dist2(pt a, pt b)
{
    double dx = a.x - b.x, dy = a.y - b.y;
    return dx * dx + dy * dy;
}

/* Andrew's monotone chain: hull vertices counter-clockwise, collinear
 * points dropped.  Returns the vertex count. */
static size_t convex_hull(pt *p, size_t n, pt *hull)
{
    qsort(p, n, sizeof *p, cmp_pt);
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        while (k >= 2 && cross(hull[k - 2], hull[k - 1], p[i]) <= 0.0)
            k--;
        hull[k++] = p[i];
    }
    for (size_t i = n - 1, lo = k + 1; i-- > 0;) {
        while (k >= lo && cross(hull[k - 2], hull[k - 1], p[i]) <= 0.0)
            k--;
        hull[k++] = p[i];
    }
    return k > 1 ? k - 1 : k; /* the last point repeats the first */
}

/* Largest distance between hull vertices by rotating calipers; the pair
 * goes to *a, *b. */
static double hull_diameter(const pt *h, size_t m, pt *a, pt *b)
{
    *a = h[0];
    *b = h[0];
    if (m < 2)
        return 0.0;
    if (m == 2) {
        *b = h[1];
        return sqrt(dist2(h[0], h[1]));
    }
    double best = 0.0;
    size_t j = 1;
    for (size_t i = 0; i < m; i++) {
        size_t i1 = (i + 1) % m;
        /* Advance the antipodal vertex while it gets farther from edge i. */
        while (fabs(cross(h[i], h[i1], h[(j + 1) % m])) > fabs(cross(h[i], h[i1], h[j])))
            j = (j + 1) % m;
        double d1 = dist2(h[i], h[j]), d2 = dist2(h[i1], h[j]);
        if (d1 > best) {
            best = d1;
            *a = h[i];
            *b = h[j];
        }
        if (d2 > best) {
            best = d2;
            *a = h[i1];
            *b = h[j];
        }
    }
    return sqrt(best);
}

/* ---- 1X least squares -------------------------------------------------- */

/* Solve the symmetric 3x3 system A p = r by Gaussian elimination with
 * partial pivoting.  Returns -1 if singular. */
static int solve3(double A[3][3], double r[3], double p[3])
{
    double scale = fabs(A[0][0]) + fabs(A[1][1]) + fabs(A[2][2]);
    for (int c = 0; c < 3; c++) {
        int piv = c;
        for (int i = c + 1; i < 3; i++)
            if (fabs(A[i][c]) > fabs(A[piv][c]))
                piv = i;
        if (!(fabs(A[piv][c]) > SINGULAR_REL * scale))
            return -1;
        if (piv != c) {
            for (int k = 0; k < 3; k++) {
                double t = A[c][k];
                A[c][k] = A[piv][k];
                A[piv][k] = t;
            }
            double t = r[c];
            r[c] = r[piv];
            r[piv] = t;
        }
        for (int i = c + 1; i < 3; i++) {
            double f = A[i][c] / A[c][c];
            for (int k = c; k < 3; k++)
                A[i][k] -= f * A[c][k];
            r[i] -= f * r[c];
        }
    }
    for (int c = 2; c >= 0; c--) {
        double s = r[c];
        for (int k = c + 1; k < 3; k++)
            s -= A[c][k] * p[k];
        p[c] = s / A[c][c];
    }
    return 0;
}

static td_status fit_1x(const td_orbit *o, size_t n, double dt_s, double shaft_hz,
                        td_orbit_ellipse *e, td_error *err)
{
    double A[3][3] = {{0}}, rh[3] = {0}, rv[3] = {0};
    double w = 2.0 * TD_PI * shaft_hz * dt_s;
    for (size_t i = 0; i < n; i++) {
        double c = cos(w * (double)i), s = sin(w * (double)i);
        double basis[3] = {1.0, c, s};
        for (int a = 0; a < 3; a++) {
            for (int b = 0; b < 3; b++)
                A[a][b] += basis[a] * basis[b];
            rh[a] += basis[a] * o->h[i];
            rv[a] += basis[a] * o->v[i];
        }
    }
    double B[3][3];
    double ph[3], pv[3];
    memcpy(B, A, sizeof B);
    if (solve3(B, rh, ph) != 0 || (memcpy(B, A, sizeof B), solve3(B, rv, pv)) != 0)
        return td_error_set(err, TD_ESINGULAR,
                            "orbit: 1X fit is singular at %g Hz with dt %g s (1X at the "
                            "Nyquist frequency?)", shaft_hz, dt_s);
    /* z(t) = zc cos + zs sin = Zf e^{+i wt} + Zb e^{-i wt}, with
     * Zf = (zc - i zs) / 2 turning from +h to +v (counter-clockwise). */
    double zcr = ph[1], zci = pv[1], zsr = ph[2], zsi = pv[2];
    double zfr = 0.5 * (zcr + zsi), zfi = 0.5 * (zci - zsr);
    double zbr = 0.5 * (zcr - zsi), zbi = 0.5 * (zci + zsr);
    double rf = hypot(zfr, zfi), rb = hypot(zbr, zbi);
    e->forward_m = rf;
    e->backward_m = rb;
    e->semi_major_m = rf + rb;
    e->semi_minor_m = fabs(rf - rb);
    double incl = 0.5 * (atan2(zfi, zfr) + atan2(zbi, zbr));
    incl = fmod(incl, TD_PI);
    if (incl < 0.0)
        incl += TD_PI;
    e->inclination_rad = incl;
    if (e->semi_minor_m < LINEAR_MINOR_FRACTION * e->semi_major_m) {
        e->precession = TD_ORBIT_LINEAR;
    } else {
        bool ccw = rf > rb;
        e->precession = (ccw == o->cfg.rotation_ccw) ? TD_ORBIT_FORWARD : TD_ORBIT_REVERSE;
    }
    /* rf, rb are the radii of the counter-clockwise and clockwise circles;
     * report them as forward / backward relative to the shaft. */
    if (!o->cfg.rotation_ccw) {
        e->forward_m = rb;
        e->backward_m = rf;
    }
    return TD_OK;
}

/* ---- entry ---------------------------------------------------------------- */

td_status td_orbit_measure(td_orbit *o, const double *x_m, const double *y_m, size_t n,
                           double dt_s, double shaft_hz, td_orbit_result *out, td_error *err)
{
    if (o == NULL || x_m == NULL || y_m == NULL || out == NULL)
        return td_error_set(err, TD_EINVAL, "orbit: NULL argument");
    if (n < 3)
        return td_error_set(err, TD_ESHORT, "orbit: need at least 3 samples (got %zu)", n);
    if (n > o->cap)
        return td_error_set(err, TD_EINVAL,
                            "orbit: %zu samples exceed the %zu allocated by td_orbit_alloc", n,
                            o->cap);
    if (!(isfinite(dt_s) && dt_s > 0.0))
        return td_error_set(err, TD_EINVAL, "orbit: dt_s must be > 0 (got %g)", dt_s);
    if (!(isfinite(shaft_hz) && shaft_hz >= 0.0))
        return td_error_set(err, TD_EINVAL, "orbit: shaft_hz must be >= 0 (got %g)", shaft_hz);
    if (shaft_hz > 0.0 && (double)n * dt_s * shaft_hz < 1.0)
        return td_error_set(err, TD_ESHORT,
                            "orbit: %zu samples at dt %g s span %.3g revolutions at %g Hz; the "
                            "1X fit needs at least one", n, dt_s, (double)n * dt_s * shaft_hz,
                            shaft_hz);
    memset(out, 0, sizeof *out);

    double mh = 0.0, mv = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x_m[i]) || !isfinite(y_m[i]))
            return td_error_set(err, TD_ERANGE, "orbit: sample %zu is not finite (x %g, y %g)",
                                i, x_m[i], y_m[i]);
        td_orbit_probes_to_hv(&o->cfg, x_m[i], y_m[i], &o->h[i], &o->v[i], NULL);
        mh += o->h[i];
        mv += o->v[i];
    }
    mh /= (double)n;
    mv /= (double)n;
    out->mean_h_m = mh;
    out->mean_v_m = mv;

    double smax2 = 0.0;
    for (size_t i = 0; i < n; i++) {
        double dh = o->h[i] - mh, dv = o->v[i] - mv;
        smax2 = fmax(smax2, dh * dh + dv * dv);
        /* Centred copy for the hull: keeps the cross products well scaled
         * when the mean position is large against the orbit. */
        o->sorted[i].x = dh;
        o->sorted[i].y = dv;
    }
    out->s_max_m = sqrt(smax2);

    size_t m = convex_hull(o->sorted, n, o->hull);
    pt a, b;
    out->s_pp_m = hull_diameter(o->hull, m, &a, &b);
    double dir = atan2(b.y - a.y, b.x - a.x);
    dir = fmod(dir, TD_PI);
    if (dir < 0.0)
        dir += TD_PI;
    out->s_pp_direction_rad = out->s_pp_m > 0.0 ? dir : 0.0;

    if (shaft_hz > 0.0) {
        td_status s = fit_1x(o, n, dt_s, shaft_hz, &out->x1, err);
        if (s != TD_OK)
            return s;
        out->have_ellipse = true;
    }

    size_t step = (n + o->cfg.max_plot_points - 1) / o->cfg.max_plot_points;
    size_t k = 0;
    for (size_t i = 0; i < n && k < o->cfg.max_plot_points; i += step, k++) {
        o->plot_h[k] = o->h[i];
        o->plot_v[k] = o->v[i];
    }
    out->nplot = k;
    out->plot_h_m = o->plot_h;
    out->plot_v_m = o->plot_v;
    return TD_OK;
}
