/*
 * Streaming multichannel Welch cross-spectral density (turbodiag/spectrum.h,
 * "Cross-spectrum").  FFTW is used here and in welch.c only.
 *
 * Frames (one sample of every channel) go into a ring of one segment per
 * channel.  When it is full, each channel's segment is copied out in time
 * order, its mean removed, windowed and transformed with one r2c plan made
 * at allocation; then conj(X_i) X_j is added to a running sum for every
 * pair i <= j (the auto-spectra are the pairs i == i).  The segmenting is
 * that of td_spectrum_welch, so the auto-spectrum of a channel equals its td_spectrum_welch
 * PSD and, as there, the result does not depend on the chunking.
 */
#include "turbodiag/spectrum.h"

#include <fftw3.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "spectrum/window.h"

/* Same bound as the single-channel estimator (welch.c). */
#define CROSS_MAX_SEGMENT ((size_t)1 << 24)

struct td_spectrum_welch_cross {
    double fs_hz;
    size_t n, hop, bins, nch, npairs;
    double sum_w, sum_w2;
    double *win;          /* [n]                                          */
    double *ring;         /* [n * nch], frame-major (interleaved)         */
    double *spec;         /* [nch * bins * 2] this segment's X_ik         */
    double *acc;          /* [npairs * bins * 2] sum of conj(X_i) X_j      */
    double *in;           /* [n] FFTW input                                */
    fftw_complex *out;    /* [bins] FFTW output                            */
    fftw_plan plan;
    size_t pos, have, averages, pushed;
};

/* Index of the pair (i, j), i <= j, in the upper triangle row by row. */
static size_t pair_index(size_t nch, size_t i, size_t j)
{
    return i * nch - i * (i - 1) / 2 + (j - i);
}

void td_spectrum_welch_cross_free(td_spectrum_welch_cross *w)
{
    if (w == NULL)
        return;
    if (w->plan != NULL)
        fftw_destroy_plan(w->plan);
    fftw_free(w->in);
    fftw_free(w->out);
    free(w->win);
    free(w->ring);
    free(w->spec);
    free(w->acc);
    free(w);
}

void td_spectrum_welch_cross_reset(td_spectrum_welch_cross *w)
{
    if (w == NULL)
        return;
    memset(w->acc, 0, w->npairs * w->bins * 2 * sizeof *w->acc);
    w->pos = w->have = w->averages = w->pushed = 0;
}

td_spectrum_welch_cross *td_spectrum_welch_cross_alloc(const td_spectrum_welch_config *cfg, size_t channels,
                                     td_error *err)
{
    /* The same rules as td_spectrum_welch's configuration check (welch.c), repeated
     * here rather than making a throw-away single-channel plan for it. */
    if (cfg == NULL) {
        td_error_set(err, TD_EINVAL, "cross-spectrum: configuration is NULL");
        return NULL;
    }
    if (!isfinite(cfg->sample_rate_hz) || cfg->sample_rate_hz <= 0.0) {
        td_error_set(err, TD_EINVAL,
                     "cross-spectrum: sample_rate_hz must be finite and > 0 (got %g)",
                     cfg->sample_rate_hz);
        return NULL;
    }
    if (cfg->segment_samples < 2 || cfg->segment_samples > CROSS_MAX_SEGMENT ||
        cfg->segment_samples % 2 != 0) {
        td_error_set(err, TD_EINVAL,
                     "cross-spectrum: segment_samples must be even and in 2 .. %zu (got %zu)",
                     CROSS_MAX_SEGMENT, cfg->segment_samples);
        return NULL;
    }
    if (!isfinite(cfg->overlap) || cfg->overlap < 0.0 || cfg->overlap >= 1.0) {
        td_error_set(err, TD_EINVAL,
                     "cross-spectrum: overlap must be a fraction in [0, 1) (got %g)",
                     cfg->overlap);
        return NULL;
    }
    if (strcmp(td_spectrum_window_name(cfg->window), "unknown") == 0) {
        td_error_set(err, TD_EINVAL, "cross-spectrum: window must be hann, flattop or rect");
        return NULL;
    }
    if (channels < 1 || channels > TD_WELCH_CROSS_MAX_CHANNELS) {
        td_error_set(err, TD_EINVAL, "cross-spectrum: channels must be in 1 .. %d (got %zu)",
                     TD_WELCH_CROSS_MAX_CHANNELS, channels);
        return NULL;
    }
    size_t n = cfg->segment_samples;
    td_spectrum_welch_cross *w = calloc(1, sizeof *w);
    if (w == NULL) {
        td_error_set(err, TD_ENOMEM, "cross-spectrum: out of memory");
        return NULL;
    }
    w->fs_hz = cfg->sample_rate_hz;
    w->n = n;
    w->bins = n / 2 + 1;
    w->nch = channels;
    w->npairs = channels * (channels + 1) / 2;
    size_t shared = (size_t)floor(cfg->overlap * (double)n);
    if (shared > n - 1)
        shared = n - 1;
    w->hop = n - shared;
    w->win = malloc(n * sizeof *w->win);
    w->ring = malloc(n * channels * sizeof *w->ring);
    w->spec = malloc(channels * w->bins * 2 * sizeof *w->spec);
    w->acc = malloc(w->npairs * w->bins * 2 * sizeof *w->acc);
    w->in = fftw_alloc_real(n);
    w->out = fftw_alloc_complex(w->bins);
    if (w->win == NULL || w->ring == NULL || w->spec == NULL || w->acc == NULL ||
        w->in == NULL || w->out == NULL) {
        td_spectrum_welch_cross_free(w);
        td_error_set(err, TD_ENOMEM,
                     "cross-spectrum: out of memory for %zu channels of %zu-sample segments",
                     channels, n);
        return NULL;
    }
    w->sum_w = td_spectrum_window_fill(cfg->window, w->win, n, &w->sum_w2);
    unsigned flags = (cfg->measure_plan ? FFTW_MEASURE : FFTW_ESTIMATE) | FFTW_DESTROY_INPUT;
    w->plan = fftw_plan_dft_r2c_1d((int)n, w->in, w->out, flags);
    if (w->plan == NULL) {
        td_spectrum_welch_cross_free(w);
        td_error_set(err, TD_EINTERNAL, "cross-spectrum: FFTW could not plan %zu points", n);
        return NULL;
    }
    td_spectrum_welch_cross_reset(w);
    return w;
}

static void process_segment(td_spectrum_welch_cross *w)
{
    size_t n = w->n, c = w->nch, b = w->bins;
    for (size_t ch = 0; ch < c; ch++) {
        /* Oldest frame at pos. */
        for (size_t i = 0; i < n; i++)
            w->in[i] = w->ring[((w->pos + i) % n) * c + ch];
        double sum = 0.0;
        for (size_t i = 0; i < n; i++)
            sum += w->in[i];
        double mean = sum / (double)n;
        for (size_t i = 0; i < n; i++)
            w->in[i] = (w->in[i] - mean) * w->win[i];
        fftw_execute(w->plan);
        double *s = w->spec + ch * b * 2;
        for (size_t k = 0; k < b; k++) {
            s[2 * k] = w->out[k][0];
            s[2 * k + 1] = w->out[k][1];
        }
    }
    for (size_t i = 0; i < c; i++) {
        const double *xi = w->spec + i * b * 2;
        for (size_t j = i; j < c; j++) {
            const double *xj = w->spec + j * b * 2;
            double *a = w->acc + pair_index(c, i, j) * b * 2;
            for (size_t k = 0; k < b; k++) {
                double ar = xi[2 * k], ai = xi[2 * k + 1];
                double br = xj[2 * k], bi = xj[2 * k + 1];
                /* conj(a) b */
                a[2 * k] += ar * br + ai * bi;
                a[2 * k + 1] += ar * bi - ai * br;
            }
        }
    }
    w->averages++;
    w->have = n - w->hop;
}

td_status td_spectrum_welch_cross_push(td_spectrum_welch_cross *w, const double *frames, size_t n,
                              td_error *err)
{
    if (w == NULL)
        return td_error_set(err, TD_EINVAL, "cross-spectrum: estimator is NULL");
    if (n == 0)
        return TD_OK;
    if (frames == NULL)
        return td_error_set(err, TD_EINVAL, "cross-spectrum: %zu frames from a NULL array", n);
    for (size_t i = 0; i < n * w->nch; i++)
        if (!isfinite(frames[i]))
            return td_error_set(err, TD_ERANGE,
                                "cross-spectrum: sample %zu of channel %zu is not finite (%g)",
                                w->pushed + i / w->nch, i % w->nch + 1, frames[i]);
    for (size_t f = 0; f < n; f++) {
        memcpy(w->ring + w->pos * w->nch, frames + f * w->nch, w->nch * sizeof *frames);
        w->pos = (w->pos + 1) % w->n;
        w->have++;
        w->pushed++;
        if (w->have == w->n)
            process_segment(w);
    }
    return TD_OK;
}

size_t td_spectrum_welch_cross_averages(const td_spectrum_welch_cross *w) { return w ? w->averages : 0; }
size_t td_spectrum_welch_cross_bins(const td_spectrum_welch_cross *w) { return w ? w->bins : 0; }
size_t td_spectrum_welch_cross_channels(const td_spectrum_welch_cross *w) { return w ? w->nch : 0; }
size_t td_spectrum_welch_cross_segment_samples(const td_spectrum_welch_cross *w) { return w ? w->n : 0; }
size_t td_spectrum_welch_cross_samples_pushed(const td_spectrum_welch_cross *w) { return w ? w->pushed : 0; }
double td_spectrum_welch_cross_resolution_hz(const td_spectrum_welch_cross *w)
{
    return w ? w->fs_hz / (double)w->n : NAN;
}
double td_spectrum_welch_cross_enbw_bins(const td_spectrum_welch_cross *w)
{
    return w ? (double)w->n * w->sum_w2 / (w->sum_w * w->sum_w) : NAN;
}
size_t td_spectrum_welch_cross_independent_segments(const td_spectrum_welch_cross *w)
{
    if (w == NULL || w->averages == 0)
        return 0;
    size_t used = (w->averages - 1) * w->hop + w->n;
    size_t k = used / w->n;
    return k > 0 ? k : 1;
}

td_status td_spectrum_welch_cross_csd(const td_spectrum_welch_cross *w, size_t i, size_t j, double *re,
                             double *im, td_error *err)
{
    if (w == NULL || re == NULL || im == NULL)
        return td_error_set(err, TD_EINVAL, "cross-spectrum: NULL estimator or output");
    if (i >= w->nch || j >= w->nch)
        return td_error_set(err, TD_EINVAL,
                            "cross-spectrum: channel pair (%zu, %zu) out of 0 .. %zu", i, j,
                            w->nch - 1);
    if (w->averages == 0)
        return td_error_set(err, TD_ESHORT,
                            "cross-spectrum: input too short: one %zu-sample segment (%g s at "
                            "%g Hz) is needed, got %zu samples",
                            w->n, (double)w->n / w->fs_hz, w->fs_hz, w->pushed);
    /* S_ji = conj(S_ij): only the upper triangle is stored. */
    double sign = 1.0;
    if (i > j) {
        size_t t = i;
        i = j;
        j = t;
        sign = -1.0;
    }
    const double *a = w->acc + pair_index(w->nch, i, j) * w->bins * 2;
    double scale = 1.0 / ((double)w->averages * w->fs_hz * w->sum_w2);
    for (size_t k = 0; k < w->bins; k++) {
        double c = (k == 0 || k == w->bins - 1) ? 1.0 : 2.0;
        re[k] = c * a[2 * k] * scale;
        im[k] = sign * c * a[2 * k + 1] * scale;
    }
    return TD_OK;
}

td_status td_spectrum_welch_cross_coherence(const td_spectrum_welch_cross *w, size_t i, size_t j,
                                   double *coh, td_error *err)
{
    if (w == NULL || coh == NULL)
        return td_error_set(err, TD_EINVAL, "cross-spectrum: NULL estimator or output");
    if (i >= w->nch || j >= w->nch)
        return td_error_set(err, TD_EINVAL,
                            "cross-spectrum: channel pair (%zu, %zu) out of 0 .. %zu", i, j,
                            w->nch - 1);
    if (w->averages == 0)
        return td_error_set(err, TD_ESHORT, "cross-spectrum: no complete segment yet");
    size_t lo = i < j ? i : j, hi = i < j ? j : i;
    const double *a = w->acc + pair_index(w->nch, lo, hi) * w->bins * 2;
    const double *pi = w->acc + pair_index(w->nch, i, i) * w->bins * 2;
    const double *pj = w->acc + pair_index(w->nch, j, j) * w->bins * 2;
    for (size_t k = 0; k < w->bins; k++) {
        double d = pi[2 * k] * pj[2 * k];
        double m = a[2 * k] * a[2 * k] + a[2 * k + 1] * a[2 * k + 1];
        /* A bin empty in either channel has no defined coherence. */
        coh[k] = d > 0.0 ? m / d : NAN;
        if (coh[k] > 1.0)
            coh[k] = 1.0;   /* round-off when one segment makes it exactly 1 */
    }
    return TD_OK;
}
