/* Shaft-position trends: readings, ISO 8601 times, per-bearing change and
 * drift, common-mode removal and the coupling misalignment flag.  See
 * include/turbodiag/positions.h. */
#include "turbodiag/positions.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/parse.h"
#include "turbodiag/units.h"

/* First capacity of the readings array; doubles as needed. */
#define INITIAL_READINGS 64
#define SECONDS_PER_DAY 86400.0

/* ---- readings ----------------------------------------------------------- */

td_positions *td_positions_alloc(td_error *err)
{
    td_positions *p = calloc(1, sizeof *p);
    if (p == NULL) {
        td_error_set(err, TD_ENOMEM, "positions: out of memory");
        return NULL;
    }
    p->readings = malloc(INITIAL_READINGS * sizeof *p->readings);
    if (p->readings == NULL) {
        free(p);
        td_error_set(err, TD_ENOMEM, "positions: out of memory");
        return NULL;
    }
    p->cap = INITIAL_READINGS;
    return p;
}

void td_positions_free(td_positions *p)
{
    if (p == NULL)
        return;
    free(p->readings);
    free(p);
}

/* "12" for a line of a file (the reader prefixes the path), "positions"
 * for a reading added in code. */
static const char *where(size_t line, char buf[24])
{
    if (line == 0)
        return "positions";
    snprintf(buf, 24, "%zu", line);
    return buf;
}

td_status td_positions_add(td_positions *p, double t_s, const char *name, size_t name_len,
                           double x_m, double y_m, size_t line, td_error *err)
{
    char at[24];
    if (p == NULL || name == NULL)
        return td_error_set(err, TD_EINVAL, "positions: NULL argument");
    while (name_len > 0 && isspace((unsigned char)name[0])) {
        name++;
        name_len--;
    }
    while (name_len > 0 && isspace((unsigned char)name[name_len - 1]))
        name_len--;
    if (name_len == 0)
        return td_error_set(err, TD_EFORMAT, "%s: empty bearing name", where(line, at));
    if (name_len >= TD_POSITIONS_NAME_MAX)
        return td_error_set(err, TD_EFORMAT, "%s: bearing name longer than %d characters",
                            where(line, at), TD_POSITIONS_NAME_MAX - 1);
    if (!isfinite(t_s) || !isfinite(x_m) || !isfinite(y_m))
        return td_error_set(err, TD_ERANGE, "%s: time and position must be finite",
                            where(line, at));
    if (fabs(x_m) > TD_POSITIONS_MAX_ABS_M || fabs(y_m) > TD_POSITIONS_MAX_ABS_M)
        return td_error_set(err, TD_ERANGE,
                            "%s: position (%g, %g) m is beyond +-%g m, the reach of any "
                            "proximity probe and of a journal in its bearing",
                            where(line, at), x_m, y_m, TD_POSITIONS_MAX_ABS_M);
    size_t b = 0;
    while (b < p->nbearings &&
           !(strlen(p->names[b]) == name_len && memcmp(p->names[b], name, name_len) == 0))
        b++;
    if (b == p->nbearings) {
        if (p->nbearings == TD_POSITIONS_MAX_BEARINGS)
            return td_error_set(err, TD_ERANGE, "%s: more than %d bearings", where(line, at),
                                TD_POSITIONS_MAX_BEARINGS);
        memcpy(p->names[b], name, name_len);
        p->names[b][name_len] = '\0';
        p->nbearings++;
    }
    if (p->nreadings == p->cap) {
        td_positions_reading *r = realloc(p->readings, 2 * p->cap * sizeof *r);
        if (r == NULL)
            return td_error_set(err, TD_ENOMEM, "positions: out of memory at %zu readings",
                                p->nreadings);
        p->readings = r;
        p->cap *= 2;
    }
    p->readings[p->nreadings++] = (td_positions_reading){t_s, b, x_m, y_m, line};
    return TD_OK;
}

/* ---- ISO 8601 time -------------------------------------------------------- */

/* Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's
 * days_from_civil). */
static long days_from_civil(long y, long m, long d)
{
    y -= m <= 2;
    long era = (y >= 0 ? y : y - 399) / 400;
    long yoe = y - era * 400;
    long doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
    long doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + doe - 719468;
}

static int days_in_month(long y, long m)
{
    static const int dm[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    bool leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    return m == 2 && leap ? 29 : dm[m - 1];
}

/* n decimal digits at s[*i] into *v. */
static int digits(const char *s, size_t len, size_t *i, int n, long *v)
{
    long x = 0;
    for (int k = 0; k < n; k++) {
        if (*i >= len || !isdigit((unsigned char)s[*i]))
            return -1;
        x = 10 * x + (s[(*i)++] - '0');
    }
    *v = x;
    return 0;
}

static int parse_iso(const char *s, size_t len, double *t_s)
{
    size_t i = 0;
    long y, mo, d, hh = 0, mi = 0;
    double sec = 0.0;
    if (digits(s, len, &i, 4, &y) || i >= len || s[i++] != '-' || digits(s, len, &i, 2, &mo) ||
        i >= len || s[i++] != '-' || digits(s, len, &i, 2, &d))
        return -1;
    if (mo < 1 || mo > 12 || d < 1 || d > days_in_month(y, mo))
        return -1;
    double offset_s = 0.0;
    if (i < len && (s[i] == 'T' || s[i] == ' ')) {
        i++;
        if (digits(s, len, &i, 2, &hh) || i >= len || s[i++] != ':' ||
            digits(s, len, &i, 2, &mi))
            return -1;
        if (i < len && s[i] == ':') {
            i++;
            size_t start = i;
            while (i < len && (isdigit((unsigned char)s[i]) || s[i] == '.'))
                i++;
            if (i - start < 2 || td_parse_double(s + start, i - start, &sec) != 0)
                return -1;
        }
        if (hh > 23 || mi > 59 || sec < 0.0 || sec >= 61.0)
            return -1;
        if (i < len && s[i] == 'Z') {
            i++;
        } else if (i < len && (s[i] == '+' || s[i] == '-')) {
            int sign = s[i++] == '-' ? -1 : 1;
            long oh, om = 0;
            if (digits(s, len, &i, 2, &oh))
                return -1;
            if (i < len && s[i] == ':')
                i++;
            if (i < len && digits(s, len, &i, 2, &om))
                return -1;
            if (oh > 23 || om > 59)
                return -1;
            /* Local time = UTC + offset, so UTC = local - offset. */
            offset_s = sign * (oh * 3600.0 + om * 60.0);
        }
    }
    if (i != len)
        return -1;
    *t_s = (double)days_from_civil(y, mo, d) * SECONDS_PER_DAY + hh * 3600.0 + mi * 60.0 + sec -
           offset_s;
    return 0;
}

int td_positions_parse_time(const char *s, size_t len, double *t_s, bool *is_date)
{
    if (s == NULL || t_s == NULL || is_date == NULL)
        return -1;
    while (len > 0 && isspace((unsigned char)s[0])) {
        s++;
        len--;
    }
    while (len > 0 && isspace((unsigned char)s[len - 1]))
        len--;
    /* A date starts with four digits and a dash; anything else must be a
     * plain number of seconds. */
    if (len >= 5 && isdigit((unsigned char)s[0]) && isdigit((unsigned char)s[1]) &&
        isdigit((unsigned char)s[2]) && isdigit((unsigned char)s[3]) && s[4] == '-') {
        if (parse_iso(s, len, t_s) != 0)
            return -1;
        *is_date = true;
        return 0;
    }
    double v;
    int rc = td_parse_double(s, len, &v);
    if (rc == TD_PARSE_RANGE)
        return -2;
    if (rc != 0)
        return -1;
    if (fabs(v) > TD_POSITIONS_MAX_TIME_S)
        return -2;
    *t_s = v;
    *is_date = false;
    return 0;
}

/* ---- analysis --------------------------------------------------------------- */

void td_positions_config_default(td_positions_config *cfg)
{
    if (cfg == NULL)
        return;
    memset(cfg, 0, sizeof *cfg);
    cfg->clearance_m = 350e-6;
    snprintf(cfg->coupling_a, sizeof cfg->coupling_a, "%s", "2");
    snprintf(cfg->coupling_b, sizeof cfg->coupling_b, "%s", "3");
    cfg->coupling_watch_m = 30e-6;
    cfg->coupling_alert_m = 60e-6;
    cfg->coupling_watch_fraction = 0.2;
    cfg->coupling_alert_fraction = 0.4;
    cfg->common_watch_fraction = 0.5;
    cfg->absolute_eccentricity = false;
    cfg->eccentricity_watch = 0.7;
    cfg->eccentricity_alert = 0.9;
}

double td_positions_coupling_watch_m(const td_positions_config *cfg)
{
    return cfg->coupling_watch_m > 0.0 ? cfg->coupling_watch_m
                                       : cfg->coupling_watch_fraction * cfg->clearance_m;
}

double td_positions_coupling_alert_m(const td_positions_config *cfg)
{
    return cfg->coupling_alert_m > 0.0 ? cfg->coupling_alert_m
                                       : cfg->coupling_alert_fraction * cfg->clearance_m;
}

td_status td_positions_config_check(const td_positions_config *cfg, td_error *err)
{
    if (cfg == NULL)
        return td_error_set(err, TD_EINVAL, "positions: config is NULL");
    if (!(isfinite(cfg->clearance_m) && cfg->clearance_m > 0.0))
        return td_error_set(err, TD_EINVAL, "positions: clearance_m must be > 0 (got %g)",
                            cfg->clearance_m);
    if (!(cfg->coupling_watch_fraction > 0.0 &&
          cfg->coupling_watch_fraction < cfg->coupling_alert_fraction &&
          isfinite(cfg->coupling_alert_fraction)))
        return td_error_set(err, TD_EINVAL,
                            "positions: need 0 < coupling_watch_fraction < "
                            "coupling_alert_fraction (got %g, %g)",
                            cfg->coupling_watch_fraction, cfg->coupling_alert_fraction);
    if (!(isfinite(cfg->coupling_watch_m) && isfinite(cfg->coupling_alert_m) &&
          cfg->coupling_watch_m >= 0.0 && cfg->coupling_alert_m >= 0.0))
        return td_error_set(err, TD_EINVAL,
                            "positions: coupling_watch_m and coupling_alert_m must be >= 0 "
                            "(got %g, %g)", cfg->coupling_watch_m, cfg->coupling_alert_m);
    if (!(td_positions_coupling_watch_m(cfg) < td_positions_coupling_alert_m(cfg)))
        return td_error_set(err, TD_EINVAL,
                            "positions: the misalignment watch level must be below the alert "
                            "level (got %g um and %g um)",
                            td_positions_coupling_watch_m(cfg) * TD_UM_PER_M,
                            td_positions_coupling_alert_m(cfg) * TD_UM_PER_M);
    if (!(isfinite(cfg->common_watch_fraction) && cfg->common_watch_fraction > 0.0))
        return td_error_set(err, TD_EINVAL, "positions: common_watch_fraction must be > 0");
    if (!(cfg->eccentricity_watch > 0.0 && cfg->eccentricity_watch < cfg->eccentricity_alert &&
          isfinite(cfg->eccentricity_alert)))
        return td_error_set(err, TD_EINVAL,
                            "positions: need 0 < eccentricity_watch < eccentricity_alert");
    if (cfg->use_since && !isfinite(cfg->since_t_s))
        return td_error_set(err, TD_EINVAL, "positions: since_t_s must be finite");
    if (memchr(cfg->coupling_a, '\0', sizeof cfg->coupling_a) == NULL ||
        memchr(cfg->coupling_b, '\0', sizeof cfg->coupling_b) == NULL ||
        cfg->coupling_a[0] == '\0' || cfg->coupling_b[0] == '\0')
        return td_error_set(err, TD_EINVAL, "positions: coupling bearing names must be set");
    return TD_OK;
}

static bool all_digits(const char *s)
{
    if (*s == '\0')
        return false;
    for (; *s; s++)
        if (!isdigit((unsigned char)*s))
            return false;
    return true;
}

/* Exact (case-insensitive) name, or a bare number matching the trailing
 * number of a name ("3" matches "B3" and "bearing 3", not "B13"). */
static bool name_matches(const char *want, const char *have)
{
    size_t lw = strlen(want), lh = strlen(have);
    if (lw == lh) {
        size_t i = 0;
        while (i < lw && tolower((unsigned char)want[i]) == tolower((unsigned char)have[i]))
            i++;
        if (i == lw)
            return true;
    }
    if (!all_digits(want))
        return false;
    size_t start = lh;
    while (start > 0 && isdigit((unsigned char)have[start - 1]))
        start--;
    if (start == lh)
        return false;
    return strtol(want, NULL, 10) == strtol(have + start, NULL, 10);
}

static long find_bearing(const td_positions *d, const char *want)
{
    for (size_t b = 0; b < d->nbearings; b++)
        if (name_matches(want, d->names[b]))
            return (long)b;
    return -1;
}

static void evidence(td_positions_flag *f, const char *name, double value, const char *unit)
{
    td_rules_add_evidence(f->evidence, &f->nevidence, name, value, unit);
}

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void explain(td_positions_flag *f, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(f->explanation, sizeof f->explanation, fmt, ap);
    va_end(ap);
}

/* Baseline and latest reading, and least-squares slopes, of one bearing. */
static td_status bearing_trend(const td_positions_config *cfg, const td_positions *d, size_t b,
                               td_positions_bearing *r, td_error *err)
{
    memset(r, 0, sizeof *r);
    snprintf(r->name, sizeof r->name, "%s", d->names[b]);
    const td_positions_reading *first = NULL, *last = NULL;
    double st = 0.0, sx = 0.0, sy = 0.0;
    for (size_t i = 0; i < d->nreadings; i++) {
        const td_positions_reading *q = &d->readings[i];
        if (q->bearing != b || (cfg->use_since && q->t_s < cfg->since_t_s))
            continue;
        if (first == NULL || q->t_s < first->t_s)
            first = q;
        if (last == NULL || q->t_s >= last->t_s)
            last = q;
        r->nused++;
        st += q->t_s;
        sx += q->x_m;
        sy += q->y_m;
    }
    if (first == NULL)
        return td_error_set(err, TD_ESHORT, "positions: bearing %s has no reading at or after "
                                            "the baseline time", d->names[b]);
    r->t0_s = first->t_s;
    r->t1_s = last->t_s;
    r->x0_m = first->x_m;
    r->y0_m = first->y_m;
    r->x1_m = last->x_m;
    r->y1_m = last->y_m;
    r->dx_m = r->x1_m - r->x0_m;
    r->dy_m = r->y1_m - r->y0_m;
    r->moved_m = hypot(r->dx_m, r->dy_m);
    r->eccentricity = hypot(r->x1_m, r->y1_m) / cfg->clearance_m;
    /* Slopes about the means (centred sums keep the seconds-since-1970
     * times from swamping the differences). */
    double n = (double)r->nused, mt = st / n, mx = sx / n, my = sy / n;
    double stt = 0.0, stx = 0.0, sty = 0.0;
    for (size_t i = 0; i < d->nreadings; i++) {
        const td_positions_reading *q = &d->readings[i];
        if (q->bearing != b || (cfg->use_since && q->t_s < cfg->since_t_s))
            continue;
        double dt = q->t_s - mt;
        stt += dt * dt;
        stx += dt * (q->x_m - mx);
        sty += dt * (q->y_m - my);
    }
    if (r->nused >= 2 && stt > 0.0) {
        r->have_drift = true;
        r->drift_x_m_s = stx / stt;
        r->drift_y_m_s = sty / stt;
        r->drift_m_s = hypot(r->drift_x_m_s, r->drift_y_m_s);
    }
    return TD_OK;
}

/* Thresholds are inclusive ("watch from 20 %"), and a movement that is
 * exactly at one in the file's micrometres must read so: 70 um of a 350 um
 * clearance is 0.19999999999999998 after the conversions to metres, the
 * differences and hypot().  The round-off of those few operations is a few
 * units in 1e-16; readings are printed to well under 10 significant
 * digits, so a relative margin of 1e-9 only absorbs the arithmetic and
 * never moves a threshold by anything a probe can resolve. */
#define THRESHOLD_REL_TOL 1e-9

static bool at_least(double v, double threshold)
{
    return v >= threshold * (1.0 - THRESHOLD_REL_TOL);
}

static td_rules_level level_of(double v, double watch, double alert)
{
    return at_least(v, alert) ? TD_RULES_ALERT : at_least(v, watch) ? TD_RULES_WATCH : TD_RULES_OK;
}

static void coupling_flag(const td_positions_config *cfg, td_positions_result *out,
                          td_positions_flag *f)
{
    const td_positions_bearing *a = &out->bearings[out->coupling_a];
    const td_positions_bearing *b = &out->bearings[out->coupling_b];
    snprintf(f->what, sizeof f->what, "%s", "misalignment");
    double watch_m = td_positions_coupling_watch_m(cfg);
    f->level = level_of(out->coupling_m, watch_m, td_positions_coupling_alert_m(cfg));
    char nm[TD_RULES_NAME_MAX];
    snprintf(nm, sizeof nm, "%.12s-%.12s differential", a->name, b->name);
    evidence(f, nm, out->coupling_m, "m");
    evidence(f, "differential/clearance", out->coupling_fraction, "1");
    snprintf(nm, sizeof nm, "%.16s residual", a->name);
    evidence(f, nm, a->res_m, "m");
    snprintf(nm, sizeof nm, "%.16s residual", b->name);
    evidence(f, nm, b->res_m, "m");
    snprintf(nm, sizeof nm, "%.16s moved", a->name);
    evidence(f, nm, a->moved_m, "m");
    snprintf(nm, sizeof nm, "%.16s moved", b->name);
    evidence(f, nm, b->moved_m, "m");
    evidence(f, "common movement", out->common_m, "m");
    evidence(f, "differential drift", out->coupling_drift_m_s, "m/s");
    evidence(f, "watch from", watch_m, "m");
    evidence(f, "alert from", td_positions_coupling_alert_m(cfg), "m");
    double days = (fmax(a->t1_s, b->t1_s) - fmin(a->t0_s, b->t0_s)) / SECONDS_PER_DAY;
    const td_positions_bearing *most = a->res_m >= b->res_m ? a : b;
    if (f->level == TD_RULES_OK)
        explain(f, "Bearings %s and %s either side of the coupling moved %.0f um apart (%.0f %% of "
                   "the %.0f um clearance; watch from %.0f um) after removing the common movement "
                   "of all bearings: no sign of misalignment across the coupling.",
                a->name, b->name, out->coupling_m * TD_UM_PER_M, 100.0 * out->coupling_fraction,
                cfg->clearance_m * TD_UM_PER_M, watch_m * TD_UM_PER_M);
    else
        explain(f, "Bearings %s and %s either side of the coupling moved %.0f um apart over %.0f "
                   "days after removing the common movement of all bearings (watch from %.0f "
                   "um, alert from %.0f um), mostly bearing %s (%.0f um): the rotors are "
                   "becoming misaligned across the coupling; check the alignment.",
                a->name, b->name, out->coupling_m * TD_UM_PER_M, days, watch_m * TD_UM_PER_M, td_positions_coupling_alert_m(cfg) * TD_UM_PER_M, most->name,
                most->res_m * TD_UM_PER_M);
}

td_status td_positions_analyze(const td_positions_config *cfg, const td_positions *data,
                               td_positions_result *out, td_error *err)
{
    td_status s = td_positions_config_check(cfg, err);
    if (s != TD_OK)
        return s;
    if (data == NULL || out == NULL)
        return td_error_set(err, TD_EINVAL, "positions: data and result are required");
    if (data->nreadings == 0 || data->nbearings == 0)
        return td_error_set(err, TD_ESHORT, "positions: no readings");
    long ia = find_bearing(data, cfg->coupling_a), ib = find_bearing(data, cfg->coupling_b);
    if (ia < 0 || ib < 0 || ia == ib) {
        char have[TD_POSITIONS_MAX_BEARINGS * 8] = "";
        for (size_t b = 0; b < data->nbearings; b++) {
            size_t n = strlen(have);
            snprintf(have + n, sizeof have - n, "%s%.6s", b ? ", " : "", data->names[b]);
        }
        return td_error_set(err, TD_EINVAL,
                            "positions: coupling bearings '%s' and '%s' must be two different "
                            "bearings of the data (it has %s)",
                            cfg->coupling_a, cfg->coupling_b, have);
    }
    memset(out, 0, sizeof *out);
    out->nbearings = data->nbearings;
    for (size_t b = 0; b < data->nbearings; b++)
        if ((s = bearing_trend(cfg, data, b, &out->bearings[b], err)) != TD_OK)
            return s;

    /* Common mode: the mean displacement of all bearings. */
    double cx = 0.0, cy = 0.0;
    for (size_t b = 0; b < out->nbearings; b++) {
        cx += out->bearings[b].dx_m;
        cy += out->bearings[b].dy_m;
    }
    cx /= (double)out->nbearings;
    cy /= (double)out->nbearings;
    out->common_dx_m = cx;
    out->common_dy_m = cy;
    out->common_m = hypot(cx, cy);
    for (size_t b = 0; b < out->nbearings; b++) {
        td_positions_bearing *r = &out->bearings[b];
        r->res_dx_m = r->dx_m - cx;
        r->res_dy_m = r->dy_m - cy;
        r->res_m = hypot(r->res_dx_m, r->res_dy_m);
    }

    out->have_coupling = true;
    out->coupling_a = (size_t)ia;
    out->coupling_b = (size_t)ib;
    const td_positions_bearing *a = &out->bearings[ia], *b = &out->bearings[ib];
    out->coupling_dx_m = a->res_dx_m - b->res_dx_m;
    out->coupling_dy_m = a->res_dy_m - b->res_dy_m;
    out->coupling_m = hypot(out->coupling_dx_m, out->coupling_dy_m);
    out->coupling_fraction = out->coupling_m / cfg->clearance_m;
    if (a->have_drift && b->have_drift)
        out->coupling_drift_m_s =
            hypot(a->drift_x_m_s - b->drift_x_m_s, a->drift_y_m_s - b->drift_y_m_s);
    coupling_flag(cfg, out, &out->flags[out->nflags++]);

    double common_fraction = out->common_m / cfg->clearance_m;
    if (at_least(common_fraction, cfg->common_watch_fraction)) {
        td_positions_flag *f = &out->flags[out->nflags++];
        snprintf(f->what, sizeof f->what, "%s", "common movement");
        f->level = TD_RULES_WATCH;
        evidence(f, "common dx", cx, "m");
        evidence(f, "common dy", cy, "m");
        evidence(f, "common/clearance", common_fraction, "1");
        explain(f, "All journals moved together by %.0f um (%.0f %% of the clearance): not a "
                   "misalignment, but a change of load, oil temperature or foundation worth "
                   "checking.", out->common_m * TD_UM_PER_M, 100.0 * common_fraction);
    }
    if (cfg->absolute_eccentricity) {
        for (size_t k = 0; k < out->nbearings; k++) {
            td_positions_bearing *r = &out->bearings[k];
            /* A journal inside its bearing is at most one radial clearance
             * from the centre (metal contact).  A reading beyond that is not
             * a position the shaft can have: the probe's zero (reference
             * gap), its sensitivity or the clearance given is wrong. */
            if (r->eccentricity > 1.0) {
                r->beyond_clearance = true;
                td_positions_flag *f = &out->flags[out->nflags++];
                snprintf(f->what, sizeof f->what, "%s", "probe reference");
                f->level = TD_RULES_UNKNOWN;
                char nm[TD_RULES_NAME_MAX];
                snprintf(nm, sizeof nm, "%.16s position/clearance", r->name);
                evidence(f, nm, r->eccentricity, "1");
                explain(f, "Bearing %s reads %.0f %% of the %.0f um clearance from the bearing "
                           "centre, which a journal inside its bearing cannot reach: an instrument "
                           "or reference problem (probe zero or gap voltage, sensitivity, or the "
                           "clearance given), not an eccentricity.  Check the probes before "
                           "judging the oil film.",
                        r->name, 100.0 * r->eccentricity, cfg->clearance_m * TD_UM_PER_M);
                continue;
            }
            td_rules_level l =
                level_of(r->eccentricity, cfg->eccentricity_watch, cfg->eccentricity_alert);
            if (l == TD_RULES_OK)
                continue;
            td_positions_flag *f = &out->flags[out->nflags++];
            snprintf(f->what, sizeof f->what, "%s", "eccentricity");
            f->level = l;
            char nm[TD_RULES_NAME_MAX];
            snprintf(nm, sizeof nm, "%.16s eccentricity", r->name);
            evidence(f, nm, r->eccentricity, "1");
            explain(f, "The journal in bearing %s runs at %.0f %% of the %.0f um clearance from "
                       "the bearing centre: little oil film is left on that side.",
                    r->name, 100.0 * r->eccentricity, cfg->clearance_m * TD_UM_PER_M);
        }
    }
    return TD_OK;
}
