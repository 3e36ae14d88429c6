/*
 * Campbell diagram with tracked modes: assignment by MAC between
 * consecutive speeds, order-line crossings, onsets of instability and
 * their bisection on the solver (see turbodiag/modal.h).
 */
#include <complex.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/modal.h"
#include "turbodiag/units.h"


/* Bisection steps at most: halving a grid interval 60 times reaches the
 * rounding of the speed itself, whatever rel_tol asks. */
#define BISECT_MAX_STEPS 60

typedef struct cb_speed {
    double speed_rad_s;
    size_t n;                       /* modes at this speed                   */
    td_modal_mode *modes;                 /* size n                                */
    size_t *track;                  /* size n, track of each mode            */
    double *mac;                    /* size n, MAC with its predecessor      */
    double *re, *im;                /* n_dof x n shapes                      */
} cb_speed;

struct td_modal_campbell {
    int n_dof;
    size_t nspeeds, cap;
    cb_speed *sp;
    size_t ntracks;
};

td_modal_campbell *td_modal_campbell_alloc(int n_dof, td_error *err)
{
    if (n_dof < 1) {
        td_error_set(err, TD_EUSAGE, "campbell: n_dof must be >= 1 (got %d)", n_dof);
        return NULL;
    }
    td_modal_campbell *c = calloc(1, sizeof *c);
    if (c == NULL) {
        td_error_set(err, TD_ENOMEM, "campbell: out of memory");
        return NULL;
    }
    c->n_dof = n_dof;
    return c;
}

static void speed_free(cb_speed *p)
{
    free(p->modes);
    free(p->track);
    free(p->mac);
    free(p->re);
    free(p->im);
}

void td_modal_campbell_free(td_modal_campbell *c)
{
    if (c == NULL)
        return;
    for (size_t s = 0; s < c->nspeeds; s++)
        speed_free(&c->sp[s]);
    free(c->sp);
    free(c);
}

size_t td_modal_campbell_nspeeds(const td_modal_campbell *c) { return c ? c->nspeeds : 0; }
size_t td_modal_campbell_ntracks(const td_modal_campbell *c) { return c ? c->ntracks : 0; }
double td_modal_campbell_speed(const td_modal_campbell *c, size_t s)
{
    return c && s < c->nspeeds ? c->sp[s].speed_rad_s : NAN;
}

static size_t find_track(const cb_speed *p, size_t t)
{
    for (size_t k = 0; k < p->n; k++)
        if (p->track[k] == t)
            return k;
    return (size_t)-1;
}

const td_modal_mode *td_modal_campbell_mode(const td_modal_campbell *c, size_t s, size_t t)
{
    if (!c || s >= c->nspeeds)
        return NULL;
    size_t k = find_track(&c->sp[s], t);
    return k == (size_t)-1 ? NULL : &c->sp[s].modes[k];
}

double td_modal_campbell_mac(const td_modal_campbell *c, size_t s, size_t t)
{
    if (!c || s >= c->nspeeds)
        return NAN;
    size_t k = find_track(&c->sp[s], t);
    return k == (size_t)-1 ? NAN : c->sp[s].mac[k];
}

static double mac(const double *ar, const double *ai, const double *br, const double *bi, int n)
{
    /* a^H b = sum (ar - i ai)(br + i bi). */
    double xr = 0, xi = 0, na = 0, nb = 0;
    for (int j = 0; j < n; j++) {
        xr += ar[j] * br[j] + ai[j] * bi[j];
        xi += ar[j] * bi[j] - ai[j] * br[j];
        na += ar[j] * ar[j] + ai[j] * ai[j];
        nb += br[j] * br[j] + bi[j] * bi[j];
    }
    return na > 0 && nb > 0 ? (xr * xr + xi * xi) / (na * nb) : 0.0;
}

/* Share of |b|^2 in the plane spanned by a1 and a2 (Gram-Schmidt). */
static double plane_mac(const double *a1r, const double *a1i, const double *a2r,
                        const double *a2i, const double *br, const double *bi, int n)
{
    double complex p = 0, q = 0, r = 0, n1 = 0, nb = 0;
    for (int j = 0; j < n; j++) {
        double complex a1 = a1r[j] + I * a1i[j], a2 = a2r[j] + I * a2i[j], b = br[j] + I * bi[j];
        n1 += conj(a1) * a1;
        p += conj(a1) * a2;
        q += conj(a1) * b;
        nb += conj(b) * b;
    }
    /* e2 = a2 - (a1^H a2 / a1^H a1) a1. */
    double complex c12 = p / n1, e2b = 0, n2 = 0;
    for (int j = 0; j < n; j++) {
        double complex a1 = a1r[j] + I * a1i[j], a2 = a2r[j] + I * a2i[j], b = br[j] + I * bi[j];
        double complex e2 = a2 - c12 * a1;
        e2b += conj(e2) * b;
        n2 += conj(e2) * e2;
    }
    (void)r;
    double v = creal(q * conj(q) / n1) + (creal(n2) > 0 ? creal(e2b * conj(e2b) / n2) : 0.0);
    return creal(nb) > 0 ? v / creal(nb) : 0.0;
}

td_status td_modal_campbell_add(td_modal_campbell *c, double speed_rad_s, const td_modal *solved,
                          const td_modal_mode *modes, size_t n, td_error *err)
{
    if (!c || (!modes && n > 0) || (!solved && n > 0))
        return td_error_set(err, TD_EUSAGE, "campbell: NULL tracker, workspace or modes");
    if (solved && td_modal_n_dof(solved) != c->n_dof)
        return td_error_set(err, TD_EINVAL, "campbell: model has %d DOFs, the diagram %d",
                            td_modal_n_dof(solved), c->n_dof);
    if (c->nspeeds > 0 && !(speed_rad_s > c->sp[c->nspeeds - 1].speed_rad_s))
        return td_error_set(err, TD_EINVAL,
                            "campbell: speeds must increase (%g rad/s after %g rad/s)",
                            speed_rad_s, c->sp[c->nspeeds - 1].speed_rad_s);
    if (c->nspeeds == c->cap) {
        size_t cap = c->cap ? 2 * c->cap : 16;
        cb_speed *sp = realloc(c->sp, cap * sizeof *sp);
        if (sp == NULL)
            return td_error_set(err, TD_ENOMEM, "campbell: out of memory");
        c->sp = sp;
        c->cap = cap;
    }
    cb_speed *p = &c->sp[c->nspeeds];
    memset(p, 0, sizeof *p);
    const size_t nd = (size_t)c->n_dof, m = n ? n : 1;
    p->speed_rad_s = speed_rad_s;
    p->modes = malloc(m * sizeof *p->modes);
    p->track = malloc(m * sizeof *p->track);
    p->mac = malloc(m * sizeof *p->mac);
    p->re = malloc(nd * m * sizeof *p->re);
    p->im = malloc(nd * m * sizeof *p->im);
    if (!p->modes || !p->track || !p->mac || !p->re || !p->im) {
        speed_free(p);
        return td_error_set(err, TD_ENOMEM, "campbell: out of memory for %zu shapes", n);
    }
    for (size_t k = 0; k < n; k++) {
        td_status st = td_modal_shape(solved, k, p->re + k * nd, p->im + k * nd, err);
        if (st != TD_OK) {
            speed_free(p);
            return st;
        }
        p->modes[k] = modes[k];
        p->track[k] = (size_t)-1;
        p->mac[k] = NAN;
    }
    p->n = n;
    if (c->nspeeds > 0) {
        const cb_speed *q = &c->sp[c->nspeeds - 1];
        double *tab = malloc((q->n ? q->n : 1) * m * sizeof *tab);
        char *used = calloc(q->n ? q->n : 1, 1);
        if (!tab || !used) {
            free(tab);
            free(used);
            speed_free(p);
            return td_error_set(err, TD_ENOMEM, "campbell: out of memory for the MAC table");
        }
        for (size_t i = 0; i < q->n; i++)
            for (size_t k = 0; k < n; k++)
                tab[i * n + k] = mac(q->re + i * nd, q->im + i * nd, p->re + k * nd,
                                     p->im + k * nd, c->n_dof);
        /* Repeated roots: the MAC with the plane they span, for each. */
        for (size_t i = 0; i + 1 < q->n; i++) {
            size_t j = i + 1;
            double complex li = q->modes[i].eig_re_1_s + I * q->modes[i].eig_im_rad_s;
            double complex lj = q->modes[j].eig_re_1_s + I * q->modes[j].eig_im_rad_s;
            if (!(cabs(li - lj) <= TD_CAMPBELL_REPEATED_REL * cabs(li)))
                continue;
            for (size_t k = 0; k < n; k++) {
                double v = plane_mac(q->re + i * nd, q->im + i * nd, q->re + j * nd,
                                     q->im + j * nd, p->re + k * nd, p->im + k * nd, c->n_dof);
                tab[i * n + k] = tab[j * n + k] = v;
            }
        }
        /* Greedy one-to-one pairing, best MAC first. */
        for (;;) {
            double best = TD_CAMPBELL_MAC_MIN;
            size_t bi = 0, bk = 0;
            int found = 0;
            for (size_t i = 0; i < q->n; i++) {
                if (used[i])
                    continue;
                for (size_t k = 0; k < n; k++)
                    if (p->track[k] == (size_t)-1 && tab[i * n + k] > best) {
                        best = tab[i * n + k];
                        bi = i;
                        bk = k;
                        found = 1;
                    }
            }
            if (!found)
                break;
            used[bi] = 1;
            p->track[bk] = q->track[bi];
            p->mac[bk] = best;
        }
        free(tab);
        free(used);
    }
    for (size_t k = 0; k < n; k++)
        if (p->track[k] == (size_t)-1)
            p->track[k] = c->ntracks++;
    c->nspeeds++;
    return TD_OK;
}

/* a + u (b - a) for every continuous field of a mode. */
static td_modal_mode lerp_mode(const td_modal_mode *a, const td_modal_mode *b, double u)
{
    td_modal_mode m = u < 0.5 ? *a : *b;
#define LERP(f) m.f = a->f + u * (b->f - a->f)
    LERP(freq_hz);
    LERP(undamped_hz);
    LERP(damping_ratio);
    LERP(eig_re_1_s);
    LERP(eig_im_rad_s);
    LERP(forward_share);
    LERP(torsional_share);
#undef LERP
    m.log_dec = td_modal_log_dec(m.damping_ratio);
    return m;
}

static int by_speed_crossing(const void *x, const void *y)
{
    double a = ((const td_modal_campbell_crossing *)x)->speed_rad_s;
    double b = ((const td_modal_campbell_crossing *)y)->speed_rad_s;
    return (a > b) - (a < b);
}

size_t td_modal_campbell_crossings(const td_modal_campbell *c, double order, td_modal_campbell_crossing *out,
                             size_t max_out)
{
    size_t found = 0;
    if (!c || !out || c->nspeeds < 2 || !(order > 0))
        return 0;
    for (size_t t = 0; t < c->ntracks; t++)
        for (size_t s = 0; s + 1 < c->nspeeds && found < max_out; s++) {
            const td_modal_mode *a = td_modal_campbell_mode(c, s, t), *b = td_modal_campbell_mode(c, s + 1, t);
            if (!a || !b)
                continue;
            double s0 = c->sp[s].speed_rad_s, s1 = c->sp[s + 1].speed_rad_s;
            double g0 = a->freq_hz - order * s0 / (2 * TD_PI);
            double g1 = b->freq_hz - order * s1 / (2 * TD_PI);
            /* A sign change, counted once when the crossing sits on a grid
             * speed (g1 == 0 belongs to this interval, g0 == 0 to the last). */
            if ((g0 > 0 && g1 <= 0) || (g0 < 0 && g1 >= 0)) {
                double u = g0 / (g0 - g1);
                td_modal_campbell_crossing *x = &out[found++];
                x->speed_rad_s = s0 + u * (s1 - s0);
                x->order = order;
                x->track = t;
                x->mode = lerp_mode(a, b, u);
            }
        }
    qsort(out, found, sizeof *out, by_speed_crossing);
    return found;
}

static int by_speed_onset(const void *x, const void *y)
{
    double a = ((const td_modal_campbell_onset *)x)->speed_rad_s;
    double b = ((const td_modal_campbell_onset *)y)->speed_rad_s;
    return (a > b) - (a < b);
}

size_t td_modal_campbell_onsets(const td_modal_campbell *c, td_modal_campbell_onset *out, size_t max_out)
{
    size_t found = 0;
    if (!c || !out || c->nspeeds < 1)
        return 0;
    for (size_t t = 0; t < c->ntracks && found < max_out; t++) {
        const td_modal_mode *first = NULL;
        size_t s_first = 0;
        for (size_t s = 0; s < c->nspeeds && !first; s++)
            if ((first = td_modal_campbell_mode(c, s, t)) != NULL)
                s_first = s;
        if (first && s_first == 0 && td_modal_unstable(first)) {
            td_modal_campbell_onset *o = &out[found++];
            o->track = t;
            o->speed_rad_s = o->lo_rad_s = o->hi_rad_s = c->sp[0].speed_rad_s;
            o->mode = *first;
            o->refined = 0;
            continue;
        }
        for (size_t s = 0; s + 1 < c->nspeeds && found < max_out; s++) {
            const td_modal_mode *a = td_modal_campbell_mode(c, s, t), *b = td_modal_campbell_mode(c, s + 1, t);
            if (!a || !b || td_modal_unstable(a) || !td_modal_unstable(b))
                continue;
            double u = fmin(fmax(a->damping_ratio / (a->damping_ratio - b->damping_ratio), 0), 1);
            td_modal_campbell_onset *o = &out[found++];
            o->track = t;
            o->lo_rad_s = c->sp[s].speed_rad_s;
            o->hi_rad_s = c->sp[s + 1].speed_rad_s;
            o->speed_rad_s = o->lo_rad_s + u * (o->hi_rad_s - o->lo_rad_s);
            o->mode = lerp_mode(a, b, u);
            o->refined = 0;
        }
    }
    qsort(out, found, sizeof *out, by_speed_onset);
    return found;
}

/* The mode of a fresh solve that best matches a reference shape. */
static td_status follow(const td_modal_campbell *c, double speed, const double *rr, const double *ri,
                        td_modal_campbell_solver solve, void *user, td_modal_mode *modes, size_t max_modes,
                        double *sr, double *si, td_modal_mode *got, td_error *err)
{
    const td_modal *w = NULL;
    size_t n = 0;
    td_status st = solve(user, speed, &w, modes, max_modes, &n, err);
    if (st != TD_OK)
        return st;
    double best = -1;
    size_t bk = 0;
    for (size_t k = 0; k < n; k++) {
        st = td_modal_shape(w, k, sr, si, err);
        if (st != TD_OK)
            return st;
        double v = mac(rr, ri, sr, si, c->n_dof);
        if (v > best) {
            best = v;
            bk = k;
        }
    }
    if (!(best >= TD_CAMPBELL_MAC_MIN))
        return td_error_set(err, TD_ENOTCONV,
                            "campbell: the unstable mode could not be followed at %g rad/s "
                            "(best MAC %.3g)",
                            speed, best);
    *got = modes[bk];
    return td_modal_shape(w, bk, sr, si, err);
}

td_status td_modal_campbell_refine_onset(const td_modal_campbell *c, td_modal_campbell_onset *o,
                                   td_modal_campbell_solver solve, void *user, size_t max_modes,
                                   double rel_tol, td_error *err)
{
    if (!c || !o || !solve || max_modes == 0 || !(rel_tol > 0))
        return td_error_set(err, TD_EUSAGE, "campbell: bad arguments to the onset bisection");
    if (!(o->hi_rad_s > o->lo_rad_s))
        return TD_OK;
    size_t s_lo = 0;
    while (s_lo < c->nspeeds && c->sp[s_lo].speed_rad_s != o->lo_rad_s)
        s_lo++;
    const td_modal_mode *lo_mode = td_modal_campbell_mode(c, s_lo, o->track);
    if (s_lo == c->nspeeds || lo_mode == NULL)
        return td_error_set(err, TD_EUSAGE, "campbell: onset bracket not on the diagram's grid");
    const size_t nd = (size_t)c->n_dof;
    size_t k = find_track(&c->sp[s_lo], o->track);
    double *buf = malloc(4 * nd * sizeof *buf);
    td_modal_mode *modes = malloc(max_modes * sizeof *modes);
    if (!buf || !modes) {
        free(buf);
        free(modes);
        return td_error_set(err, TD_ENOMEM, "campbell: out of memory for the bisection");
    }
    double *rr = buf, *ri = buf + nd, *sr = buf + 2 * nd, *si = buf + 3 * nd;
    memcpy(rr, c->sp[s_lo].re + k * nd, nd * sizeof *rr);
    memcpy(ri, c->sp[s_lo].im + k * nd, nd * sizeof *ri);
    double lo = o->lo_rad_s, hi = o->hi_rad_s;
    td_modal_mode mlo = *lo_mode, mhi = mlo;
    td_status st = follow(c, hi, rr, ri, solve, user, modes, max_modes, sr, si, &mhi, err);
    for (int it = 0; st == TD_OK && it < BISECT_MAX_STEPS && hi - lo > rel_tol * hi; it++) {
        double mid = 0.5 * (lo + hi);
        td_modal_mode mm;
        st = follow(c, mid, rr, ri, solve, user, modes, max_modes, sr, si, &mm, err);
        if (st != TD_OK)
            break;
        if (!td_modal_unstable(&mm)) {
            lo = mid;
            mlo = mm;
            /* Follow from the newest stable shape: closer to the onset. */
            memcpy(rr, sr, nd * sizeof *rr);
            memcpy(ri, si, nd * sizeof *ri);
        } else {
            hi = mid;
            mhi = mm;
        }
    }
    if (st == TD_OK) {
        double u = mlo.damping_ratio > mhi.damping_ratio
                       ? fmin(fmax(mlo.damping_ratio / (mlo.damping_ratio - mhi.damping_ratio),
                                   0), 1)
                       : 0.5;
        o->lo_rad_s = lo;
        o->hi_rad_s = hi;
        o->speed_rad_s = lo + u * (hi - lo);
        o->mode = lerp_mode(&mlo, &mhi, u);
        o->refined = 1;
    }
    free(buf);
    free(modes);
    return st;
}
