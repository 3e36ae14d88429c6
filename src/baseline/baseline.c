/* Statistical baselines over healthy runs: turbodiag/baseline.h. */
#include "turbodiag/baseline.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* One feature of a spectrum, read through the same table for every kind. */
typedef struct feat {
    char name[TD_RULES_NAME_MAX];
    td_baseline_kind kind;
    size_t index;
    double rms, floor, lo_hz, hi_hz, margin_db;
    bool available, at_floor;
} feat;

static const char *const mesh_names[3] = {"NZ-1", "NZ", "NZ+1"};

const char *td_baseline_kind_name(td_baseline_kind kind)
{
    switch (kind) {
    case TD_BASELINE_BAND: return "band";
    case TD_BASELINE_HARMONIC: return "harmonic";
    case TD_BASELINE_HALF: return "half";
    case TD_BASELINE_MESH: return "mesh";
    }
    return NULL;
}

static bool usable(double rms) { return isfinite(rms) && rms > 0.0; }

static size_t spectrum_features(const td_rules_spectrum *s, feat f[TD_BASELINE_MAX_FEATURES])
{
    size_t n = 0;
    for (size_t i = 0; i < s->nbands && i < TD_RULES_MAX_BANDS; i++) {
        const td_rules_band *b = &s->bands[i];
        feat *x = &f[n++];
        memset(x, 0, sizeof *x);
        snprintf(x->name, sizeof x->name, "%s", b->name);
        x->kind = TD_BASELINE_BAND;
        x->index = i;
        x->rms = b->rms_m_s2;
        x->floor = b->floor_rms_m_s2;
        x->available = b->available && usable(b->rms_m_s2);
        x->at_floor = b->at_floor;
        x->lo_hz = b->lo_hz;
        x->hi_hz = b->hi_hz;
        x->margin_db = b->margin_db;
    }
    const td_rules_orders *o = &s->orders;
    for (size_t k = 0; k < o->nharmonics && k < TD_RULES_MAX_HARMONICS; k++) {
        feat *x = &f[n++];
        memset(x, 0, sizeof *x);
        snprintf(x->name, sizeof x->name, "%zuX", k + 1);
        x->kind = TD_BASELINE_HARMONIC;
        x->index = k;
        x->rms = o->harmonic_rms_m_s2[k];
        x->floor = o->harmonic_floor_m_s2[k];
        x->at_floor = o->harmonic_at_floor[k];
        x->available = usable(x->rms);
        x->margin_db = o->line_margin_db;
    }
    for (size_t k = 0; k < o->nhalf && k < TD_RULES_MAX_HALF; k++) {
        feat *x = &f[n++];
        memset(x, 0, sizeof *x);
        snprintf(x->name, sizeof x->name, "%zu.5X", k);
        x->kind = TD_BASELINE_HALF;
        x->index = k;
        x->rms = o->half_rms_m_s2[k];
        x->floor = o->half_floor_m_s2[k];
        x->at_floor = o->half_at_floor[k];
        x->available = usable(x->rms);
        x->margin_db = o->line_margin_db;
    }
    if (o->mesh_available)
        for (size_t k = 0; k < 3; k++) {
            feat *x = &f[n++];
            memset(x, 0, sizeof *x);
            snprintf(x->name, sizeof x->name, "%s", mesh_names[k]);
            x->kind = TD_BASELINE_MESH;
            x->index = k;
            x->rms = o->mesh_rms_m_s2[k];
            x->floor = o->mesh_floor_m_s2[k];
            x->at_floor = o->mesh_at_floor[k];
            x->available = usable(x->rms);
            x->margin_db = o->line_margin_db;
        }
    return n;
}

/* The feature of kind/index (bands: by name) in f, or NULL. */
static const feat *find(const feat *f, size_t n, const td_baseline_feature *want)
{
    for (size_t i = 0; i < n; i++) {
        if (f[i].kind != want->kind)
            continue;
        if (want->kind == TD_BASELINE_BAND ? strcmp(f[i].name, want->name) == 0
                                           : f[i].index == want->index)
            return &f[i];
    }
    return NULL;
}

static double db(double rms) { return 20.0 * log10(rms); }

void td_baseline_stats_init(td_baseline_stats *s)
{
    memset(s, 0, sizeof *s);
}

double td_baseline_shaft_hz_std(const td_baseline_stats *s)
{
    return s->runs > 1 ? sqrt(s->shaft_hz_m2 / (double)(s->runs - 1)) : 0.0;
}

td_status td_baseline_stats_add(td_baseline_stats *s, const td_rules_spectrum *run,
                                double speed_tolerance, td_error *err)
{
    if (s == NULL || run == NULL)
        return td_error_set(err, TD_EINVAL, "baseline: NULL stats or spectrum");
    feat f[TD_BASELINE_MAX_FEATURES];
    size_t nf = spectrum_features(run, f);
    double shaft = run->orders.shaft_hz;
    if (s->runs == 0) {
        s->sample_rate_hz = run->sample_rate_hz;
        snprintf(s->units, sizeof s->units, "%s", run->units);
        s->shaft_measured = run->shaft_measured;
        s->mesh_teeth = run->orders.mesh_teeth;
        s->mesh_available = run->orders.mesh_available;
        s->line_margin_db = run->orders.line_margin_db;
        s->nbands = run->nbands;
        s->nharmonics = run->orders.nharmonics;
        s->nhalf = run->orders.nhalf;
        s->nfeatures = nf;
        for (size_t i = 0; i < nf; i++) {
            td_baseline_feature *b = &s->features[i];
            memset(b, 0, sizeof *b);
            snprintf(b->name, sizeof b->name, "%s", f[i].name);
            b->kind = f[i].kind;
            b->index = f[i].index;
            b->lo_hz = f[i].lo_hz;
            b->hi_hz = f[i].hi_hz;
            b->floor_mean_db = NAN;
            b->min_db = INFINITY;
            b->max_db = -INFINITY;
        }
    } else {
        if (strcmp(s->units, run->units) != 0)
            return td_error_set(err, TD_EINVAL,
                                "baseline: run %zu is in \"%s\", the first in \"%s\"",
                                s->runs + 1, run->units, s->units);
        if (s->sample_rate_hz > 0 && run->sample_rate_hz > 0 &&
            s->sample_rate_hz != run->sample_rate_hz)
            return td_error_set(err, TD_EINVAL,
                                "baseline: run %zu is sampled at %g Hz, the first at %g Hz",
                                s->runs + 1, run->sample_rate_hz, s->sample_rate_hz);
        if (speed_tolerance > 0 &&
            fabs(shaft - s->shaft_hz_mean) > speed_tolerance * s->shaft_hz_mean)
            return td_error_set(err, TD_EINVAL,
                                "baseline: run %zu has its shaft at %.4g Hz, the runs before "
                                "at %.4g Hz on average (more than %g %% apart): a baseline is "
                                "one operating point",
                                s->runs + 1, shaft, s->shaft_hz_mean, 100.0 * speed_tolerance);
        s->shaft_measured = s->shaft_measured && run->shaft_measured;
        s->mesh_available = s->mesh_available && run->orders.mesh_available;
        for (size_t i = 0; i < s->nfeatures; i++)
            if (s->features[i].kind == TD_BASELINE_BAND && find(f, nf, &s->features[i]) == NULL)
                return td_error_set(err, TD_EINVAL,
                                    "baseline: run %zu has no band \"%s\" that the first has",
                                    s->runs + 1, s->features[i].name);
    }
    /* Welford's update: numerically stable for levels that differ little. */
    s->runs++;
    double d = shaft - s->shaft_hz_mean;
    s->shaft_hz_mean += d / (double)s->runs;
    s->shaft_hz_m2 += d * (shaft - s->shaft_hz_mean);
    for (size_t i = 0; i < s->nfeatures; i++) {
        td_baseline_feature *b = &s->features[i];
        const feat *x = find(f, nf, b);
        if (x == NULL || !x->available)
            continue;
        double l = db(x->rms);
        b->n++;
        double e = l - b->mean_db;
        b->mean_db += e / (double)b->n;
        b->m2_db2 += e * (l - b->mean_db);
        b->std_db = b->n > 1 ? sqrt(b->m2_db2 / (double)(b->n - 1)) : 0.0;
        b->min_db = fmin(b->min_db, l);
        b->max_db = fmax(b->max_db, l);
        if (x->at_floor)
            b->n_at_floor++;
        if (usable(x->floor)) {
            b->n_floor++;
            double fl = db(x->floor);
            if (b->n_floor == 1)
                b->floor_mean_db = fl;
            else
                b->floor_mean_db += (fl - b->floor_mean_db) / (double)b->n_floor;
        }
        if (x->kind == TD_BASELINE_BAND)
            b->margin_db = x->margin_db;
    }
    return TD_OK;
}

static bool base_at_floor(const td_baseline_feature *b) { return 2 * b->n_at_floor > b->n; }

void td_baseline_mean_spectrum(const td_baseline_stats *s, td_rules_spectrum *out)
{
    memset(out, 0, sizeof *out);
    out->sample_rate_hz = s->sample_rate_hz;
    snprintf(out->units, sizeof out->units, "%s", s->units);
    out->shaft_measured = s->shaft_measured;
    td_rules_orders *o = &out->orders;
    o->shaft_hz = s->shaft_hz_mean;
    o->nharmonics = s->nharmonics;
    o->nhalf = s->nhalf;
    o->mesh_teeth = s->mesh_teeth;
    o->mesh_available = s->mesh_available;
    o->line_margin_db = s->line_margin_db;
    for (size_t i = 0; i < s->nfeatures; i++) {
        const td_baseline_feature *b = &s->features[i];
        double rms = b->n > 0 ? pow(10.0, b->mean_db / 20.0) : 0.0;
        double fl = b->n_floor > 0 ? pow(10.0, b->floor_mean_db / 20.0) : 0.0;
        bool at = b->n > 0 && base_at_floor(b);
        switch (b->kind) {
        case TD_BASELINE_BAND: {
            if (out->nbands >= TD_RULES_MAX_BANDS)
                break;
            td_rules_band *r = &out->bands[out->nbands++];
            snprintf(r->name, sizeof r->name, "%s", b->name);
            r->lo_hz = b->lo_hz;
            r->hi_hz = b->hi_hz;
            r->rms_m_s2 = rms;
            r->available = b->n > 0;
            r->floor_rms_m_s2 = fl;
            r->snr_db = fl > 0.0 && rms > 0.0 ? 20.0 * log10(rms / fl) : 0.0;
            r->margin_db = b->margin_db;
            r->at_floor = at;
            r->line_freq_hz = r->line_rms_m_s2 = r->line_snr_db = r->line_margin_db = NAN;
            break;
        }
        case TD_BASELINE_HARMONIC:
            if (b->index < TD_RULES_MAX_HARMONICS) {
                o->harmonic_rms_m_s2[b->index] = rms;
                o->harmonic_floor_m_s2[b->index] = fl;
                o->harmonic_at_floor[b->index] = at;
            }
            break;
        case TD_BASELINE_HALF:
            if (b->index < TD_RULES_MAX_HALF) {
                o->half_rms_m_s2[b->index] = rms;
                o->half_floor_m_s2[b->index] = fl;
                o->half_at_floor[b->index] = at;
            }
            break;
        case TD_BASELINE_MESH:
            if (b->index < 3) {
                o->mesh_rms_m_s2[b->index] = rms;
                o->mesh_floor_m_s2[b->index] = fl;
                o->mesh_at_floor[b->index] = at;
            }
            break;
        }
    }
}

void td_baseline_config_init(td_baseline_config *cfg)
{
    cfg->k_sigma = TD_BASELINE_DEFAULT_K;
    cfg->min_rise_db = TD_BASELINE_MIN_RISE_DB;
}

static td_rules_level step_level(const td_rules_config *rc, double rise)
{
    if (rise >= rc->alert_db)
        return TD_RULES_ALERT;
    if (rise >= rc->watch_db)
        return TD_RULES_WATCH;
    return TD_RULES_OK;
}

td_status td_baseline_evaluate(const td_baseline_stats *s, const td_baseline_config *cfg,
                               const td_rules_config *rc, const td_rules_spectrum *current,
                               td_baseline_result *out, td_error *err)
{
    if (s == NULL || cfg == NULL || rc == NULL || current == NULL || out == NULL)
        return td_error_set(err, TD_EINVAL, "baseline: NULL argument");
    if (!isfinite(cfg->k_sigma) || cfg->k_sigma <= 0.0)
        return td_error_set(err, TD_EINVAL, "baseline: k_sigma must be finite and > 0 (got %g)",
                            cfg->k_sigma);
    if (!isfinite(cfg->min_rise_db) || cfg->min_rise_db < 0.0)
        return td_error_set(err, TD_EINVAL, "baseline: min_rise_db must be >= 0 (got %g)",
                            cfg->min_rise_db);
    if (s->runs < 1 || s->nfeatures > TD_BASELINE_MAX_FEATURES)
        return td_error_set(err, TD_EINVAL, "baseline: the stats hold no run");
    memset(out, 0, sizeof *out);
    out->k_sigma = cfg->k_sigma;
    out->runs = s->runs;
    feat f[TD_BASELINE_MAX_FEATURES];
    size_t nf = spectrum_features(current, f);
    bool any = false;
    td_rules_level worst = TD_RULES_OK;
    for (size_t i = 0; i < s->nfeatures; i++) {
        const td_baseline_feature *b = &s->features[i];
        td_baseline_check *c = &out->checks[out->nchecks++];
        snprintf(c->name, sizeof c->name, "%s", b->name);
        c->kind = b->kind;
        c->n = b->n;
        c->mean_db = b->n > 0 ? b->mean_db : NAN;
        c->std_db = b->n > 0 ? b->std_db : NAN;
        c->level_db = c->rise_db = c->z = c->limit_db = NAN;
        c->state = TD_RULES_UNAVAILABLE;
        c->level = TD_RULES_OK;
        const feat *x = find(f, nf, b);
        if (x == NULL || !x->available || b->n == 0)
            continue;
        any = true;
        c->level_db = db(x->rms);
        /* New content only for what no healthy run showed above its floor;
         * a line present in some runs and not in others is compared with
         * the spread of all of them (its at-floor runs carry the noise
         * maximum found, the healthy range of that feature). */
        bool bf = b->n_at_floor == b->n;
        if (!bf && !x->at_floor) {
            c->state = TD_RULES_COMPARED;
            c->rise_db = c->level_db - b->mean_db;
            if (b->n >= 2 && b->std_db > 0.0) {
                double sig = b->std_db * sqrt(1.0 + 1.0 / (double)b->n);
                c->statistical = true;
                c->z = c->rise_db / sig;
                c->limit_db = b->mean_db + fmax(cfg->k_sigma * sig, cfg->min_rise_db);
                if (c->z >= cfg->k_sigma && c->rise_db >= cfg->min_rise_db)
                    c->level = c->rise_db >= rc->alert_db ? TD_RULES_ALERT : TD_RULES_WATCH;
            } else {
                c->limit_db = b->mean_db + rc->watch_db;
                c->level = step_level(rc, c->rise_db);
            }
        } else if (bf && !x->at_floor) {
            /* New content: above the higher of the two floors. */
            double fl = b->n_floor > 0 ? b->floor_mean_db : -INFINITY;
            if (usable(x->floor))
                fl = fmax(fl, db(x->floor));
            if (!isfinite(fl)) {
                c->state = TD_RULES_UNAVAILABLE;
                continue;
            }
            c->rise_db = c->level_db - fl;
            c->limit_db = fl + rc->watch_db;
            if (c->rise_db > 0.0) {
                c->state = TD_RULES_NEW;
                c->level = step_level(rc, c->rise_db);
            } else {
                c->state = TD_RULES_HIDDEN;
            }
        } else if (!bf && x->at_floor) {
            c->state = TD_RULES_GONE;
            c->rise_db = c->level_db - b->mean_db;
        } else {
            c->state = TD_RULES_ABSENT;
        }
        if (c->level > worst)
            worst = c->level;
    }
    out->worst = any ? worst : TD_RULES_UNKNOWN;
    return TD_OK;
}

td_status td_baseline_apply(const td_baseline_stats *s, const td_baseline_config *cfg,
                            const td_rules_config *rules_cfg, const td_rules_spectrum *current,
                            td_rules_result *rules, td_baseline_result *stat, td_error *err)
{
    if (s == NULL)
        return td_error_set(err, TD_EINVAL, "baseline: NULL stats");
    td_rules_spectrum mean;
    td_baseline_mean_spectrum(s, &mean);
    td_status st = td_rules_evaluate(rules_cfg, current, &mean, rules, err);
    if (st != TD_OK)
        return st;
    return td_baseline_evaluate(s, cfg, rules_cfg, current, stat, err);
}
