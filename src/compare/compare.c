/* Recording-versus-recording spectrum comparison (see compare.h). */
#include "turbodiag/compare.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/spectrum.h"

void td_compare_config_default(td_compare_config *cfg)
{
    cfg->lsd_lo_hz = TD_ANALYSIS_HF_LO_HZ;
    cfg->lsd_hi_hz = TD_ANALYSIS_HF_HI_HZ;
    cfg->line_tol_bins = 2.0;
    cfg->line_tol_rel = 0.005;
}

td_status td_compare_config_check(const td_compare_config *cfg, td_error *err)
{
    if (!isfinite(cfg->lsd_lo_hz) || !isfinite(cfg->lsd_hi_hz) || cfg->lsd_lo_hz < 0.0 ||
        cfg->lsd_lo_hz >= cfg->lsd_hi_hz)
        return td_error_set(err, TD_EINVAL,
                            "compare: LSD range must satisfy 0 <= lo < hi (got %g-%g Hz)",
                            cfg->lsd_lo_hz, cfg->lsd_hi_hz);
    if (!isfinite(cfg->line_tol_bins) || cfg->line_tol_bins < 0.0)
        return td_error_set(err, TD_EINVAL, "compare: line_tol_bins must be >= 0 (got %g)",
                            cfg->line_tol_bins);
    if (!isfinite(cfg->line_tol_rel) || cfg->line_tol_rel < 0.0)
        return td_error_set(err, TD_EINVAL, "compare: line_tol_rel must be >= 0 (got %g)",
                            cfg->line_tol_rel);
    return TD_OK;
}

static double ratio_db(double b, double a)
{
    return (isfinite(a) && isfinite(b) && a > 0.0 && b > 0.0) ? 20.0 * log10(b / a) : NAN;
}

typedef struct pair {
    size_t i, j;
    double dist_hz;
} pair;

static int pair_cmp(const void *pa, const void *pb)
{
    const pair *x = pa, *y = pb;
    if (x->dist_hz != y->dist_hz)
        return x->dist_hz < y->dist_hz ? -1 : 1;
    if (x->i != y->i)
        return x->i < y->i ? -1 : 1;
    return (x->j > y->j) - (x->j < y->j);
}

static int line_cmp(const void *pa, const void *pb)
{
    const td_compare_line *x = pa, *y = pb;
    /* Pairs first, then lines of a only, then lines of b only; each by
     * frequency. */
    int cx = (x->in_a && x->in_b) ? 0 : x->in_a ? 1 : 2;
    int cy = (y->in_a && y->in_b) ? 0 : y->in_a ? 1 : 2;
    if (cx != cy)
        return cx - cy;
    double fx = x->in_a ? x->freq_a_hz : x->freq_b_hz;
    double fy = y->in_a ? y->freq_a_hz : y->freq_b_hz;
    return (fx > fy) - (fx < fy);
}

/* Greedy pairing, closest first: for well separated lines this is the
 * unique sensible matching, and it never pairs one line twice. */
static void match_lines(const td_compare_config *cfg, double df_hz, const td_analysis_result *a,
                        const td_analysis_result *b, td_compare_result *out)
{
    pair cand[TD_ANALYSIS_MAX_PEAKS * TD_ANALYSIS_MAX_PEAKS];
    size_t nc = 0;
    for (size_t i = 0; i < a->npeaks; i++) {
        for (size_t j = 0; j < b->npeaks; j++) {
            double fa = a->peaks[i].freq_hz, fb = b->peaks[j].freq_hz;
            double tol = fmax(cfg->line_tol_bins * df_hz, cfg->line_tol_rel * fmax(fa, fb));
            double d = fabs(fa - fb);
            if (d <= tol)
                cand[nc++] = (pair){i, j, d};
        }
    }
    qsort(cand, nc, sizeof cand[0], pair_cmp);
    bool used_a[TD_ANALYSIS_MAX_PEAKS] = {false}, used_b[TD_ANALYSIS_MAX_PEAKS] = {false};
    out->nlines = 0;
    out->nmatched = 0;
    for (size_t c = 0; c < nc; c++) {
        if (used_a[cand[c].i] || used_b[cand[c].j])
            continue;
        used_a[cand[c].i] = used_b[cand[c].j] = true;
        const td_analysis_peak *pa = &a->peaks[cand[c].i], *pb = &b->peaks[cand[c].j];
        td_compare_line *l = &out->lines[out->nlines++];
        *l = (td_compare_line){.in_a = true,
                               .in_b = true,
                               .freq_a_hz = pa->freq_hz,
                               .freq_b_hz = pb->freq_hz,
                               .rms_a_m_s2 = pa->rms_m_s2,
                               .rms_b_m_s2 = pb->rms_m_s2,
                               .dfreq_hz = pb->freq_hz - pa->freq_hz,
                               .diff_db = ratio_db(pb->rms_m_s2, pa->rms_m_s2)};
        memcpy(l->order, pa->order[0] ? pa->order : pb->order, sizeof l->order);
        out->nmatched++;
    }
    for (size_t i = 0; i < a->npeaks; i++) {
        if (used_a[i])
            continue;
        td_compare_line *l = &out->lines[out->nlines++];
        *l = (td_compare_line){.in_a = true, .freq_a_hz = a->peaks[i].freq_hz,
                               .rms_a_m_s2 = a->peaks[i].rms_m_s2, .freq_b_hz = NAN,
                               .rms_b_m_s2 = NAN, .dfreq_hz = NAN, .diff_db = NAN};
        memcpy(l->order, a->peaks[i].order, sizeof l->order);
    }
    for (size_t j = 0; j < b->npeaks; j++) {
        if (used_b[j])
            continue;
        td_compare_line *l = &out->lines[out->nlines++];
        *l = (td_compare_line){.in_b = true, .freq_b_hz = b->peaks[j].freq_hz,
                               .rms_b_m_s2 = b->peaks[j].rms_m_s2, .freq_a_hz = NAN,
                               .rms_a_m_s2 = NAN, .dfreq_hz = NAN, .diff_db = NAN};
        memcpy(l->order, b->peaks[j].order, sizeof l->order);
    }
    qsort(out->lines, out->nlines, sizeof out->lines[0], line_cmp);
}

td_status td_compare_run(const td_compare_config *cfg, const td_analysis_result *a,
                         const td_analysis_result *b, td_compare_result *out, td_error *err)
{
    memset(out, 0, sizeof *out);
    td_status st = td_compare_config_check(cfg, err);
    if (st != TD_OK)
        return st;
    if (a->psd == NULL || a->bins < 2 || b->psd == NULL || b->bins < 2)
        return td_error_set(err, TD_EINVAL, "compare: both recordings need a spectrum");
    if (a->npeaks > TD_ANALYSIS_MAX_PEAKS || b->npeaks > TD_ANALYSIS_MAX_PEAKS)
        return td_error_set(err, TD_EINVAL, "compare: more peaks than TD_ANALYSIS_MAX_PEAKS");

    /* Regridding onto a finer grid than a spectrum's own would invent detail
     * it does not have, so the common grid takes the coarser spacing. */
    double df = fmax(a->resolution_hz, b->resolution_hz);
    double nyq = fmin((double)(a->bins - 1) * a->resolution_hz,
                      (double)(b->bins - 1) * b->resolution_hz);
    /* A cell whose upper half would reach past the lower Nyquist would be
     * NAN on one side; the grid stops at the last whole cell. */
    size_t bins = (size_t)floor(nyq / df * (1.0 + 1e-12)) + 1;
    if (bins < 2)
        return td_error_set(err, TD_EINVAL, "compare: no common frequency range");
    out->psd_a = malloc(bins * sizeof *out->psd_a);
    out->psd_b = malloc(bins * sizeof *out->psd_b);
    if (out->psd_a == NULL || out->psd_b == NULL) {
        td_compare_result_free(out);
        return td_error_set(err, TD_ENOMEM, "compare: out of memory for %zu bins", bins);
    }
    out->df_hz = df;
    out->bins = bins;
    if ((st = td_spectrum_regrid(a->psd, a->bins, a->resolution_hz, out->psd_a, bins, df, err)) !=
            TD_OK ||
        (st = td_spectrum_regrid(b->psd, b->bins, b->resolution_hz, out->psd_b, bins, df, err)) !=
            TD_OK) {
        td_compare_result_free(out);
        return st;
    }

    for (size_t i = 0; i < a->nbands; i++) {
        for (size_t j = 0; j < b->nbands; j++) {
            if (strcmp(a->bands[i].name, b->bands[j].name) != 0)
                continue;
            td_compare_band *cb = &out->bands[out->nbands++];
            memcpy(cb->name, a->bands[i].name, sizeof cb->name);
            cb->lo_hz = a->bands[i].lo_hz;
            cb->hi_hz = a->bands[i].hi_hz;
            cb->rms_a_m_s2 = a->bands[i].rms_m_s2;
            cb->rms_b_m_s2 = b->bands[j].rms_m_s2;
            cb->diff_db = ratio_db(cb->rms_b_m_s2, cb->rms_a_m_s2);
            cb->available = isfinite(cb->diff_db);
            break;
        }
    }

    out->lsd_lo_hz = cfg->lsd_lo_hz;
    out->lsd_hi_hz = cfg->lsd_hi_hz;
    out->lsd_db = NAN;
    double sum = 0.0;
    for (size_t k = 0; k < bins; k++) {
        double f = (double)k * df;
        if (f < cfg->lsd_lo_hz || f > cfg->lsd_hi_hz)
            continue;
        double pa = out->psd_a[k], pb = out->psd_b[k];
        if (!(pa > 0.0) || !(pb > 0.0)) {
            out->lsd_skipped++;
            continue;
        }
        double d = 10.0 * log10(pb / pa);
        sum += d * d;
        out->lsd_cells++;
    }
    /* The range counts as measured only if it lies on the grid. */
    if (out->lsd_cells > 0 && cfg->lsd_hi_hz <= (double)(bins - 1) * df + 0.5 * df)
        out->lsd_db = sqrt(sum / (double)out->lsd_cells);

    out->line_tol_bins = cfg->line_tol_bins;
    out->line_tol_rel = cfg->line_tol_rel;
    match_lines(cfg, df, a, b, out);
    return TD_OK;
}

void td_compare_result_free(td_compare_result *r)
{
    if (r == NULL)
        return;
    free(r->psd_a);
    free(r->psd_b);
    r->psd_a = r->psd_b = NULL;
    r->bins = 0;
}
