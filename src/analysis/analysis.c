/* The diagnose pipeline for one recording: read -> condition -> spectrum ->
 * features.  Each stage is a small static function over a shared context so
 * that the chain reads in order in td_analysis_run(). */
/* sched_getaffinity and CPU_COUNT (stage_threads). */
#define _GNU_SOURCE
#include "turbodiag/analysis.h"
#include "turbodiag/tach.h"

#include <math.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <pthread.h>
#include <sched.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/floor.h"
#include "turbodiag/io.h"
#include "turbodiag/parse.h"
#include "turbodiag/units.h"

/* Most samples read per call, straight into the Welch estimator's buffer
 * (which bounds a read to its free run, half a segment at 50 % overlap):
 * large enough to amortise the call overhead. */
#define TD_ANALYSIS_BLOCK 65536

/* The two-thread stage's queue: eight blocks of this many samples (256 kB
 * each, 2 MB in all whatever the recording's length).  A thread that waits
 * is woken only when half the queue is ready for it (QUEUE_WAKE blocks), so
 * that on a loaded machine, where every wake-up costs a scheduling delay,
 * the two threads hand over four blocks per wake-up, not one. */
#define QUEUE_BLOCK 32768
#define QUEUE_BLOCKS 8
#define QUEUE_WAKE 4

/* A mean above this fraction of the AC r.m.s. is worth a warning: an
 * AC-coupled accelerometer reads zero mean, so a DC level points to a sensor
 * bias, a DC-coupled input or a drifting ICP supply. */
#define DC_WARN_FRACTION 0.1

/* The 1X line is accepted as measured when it stands this many times
 * (10 dB) above the median line level between 0.5X and 1.5X: clearly a
 * line, not a noise maximum, even from a single average. */
#define SHAFT_LINE_PROMINENCE 3.16
#define SHAFT_FLOOR_LO 0.5
#define SHAFT_FLOOR_HI 1.5

/* Fewest bins on either side of a line's excluded window that its noise
 * floor is taken from (a median of 16 bins or more). */
#define FLOOR_MIN_BINS 8

/* Peaks looked at when searching for the 1X line. */
#define SHAFT_SEARCH_PEAKS 64

/* Half-width of an order line's search window can never exceed this
 * fraction of the shaft frequency, so that neighbouring orders (79X, 80X,
 * 81X) are never confused. */
#define ORDER_SEARCH_MAX_FRACTION 0.4

/* Uncertainty of a nominal shaft speed (grid-synchronous machines hold
 * 50 Hz within about 1 %), and of a measured 1X line in bins (interpolated
 * peaks are good to 0.1 bin; a quarter bin leaves margin for noise). */
#define NOMINAL_SPEED_UNCERTAINTY 0.01
#define MEASURED_SPEED_UNCERTAINTY_BINS 0.25

void td_analysis_config_init(td_analysis_config *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->channel = 0; /* the reader's default, channel 1; 0 also lets --column choose */
    cfg->scale = 1.0;
    cfg->window = TD_WINDOW_HANN;
    cfg->overlap = TD_WELCH_DEFAULT_OVERLAP;
    cfg->resolution_hz = 1.0;
    cfg->speed_hz = 3000.0 / 60.0;
    cfg->speed_search = 0.10;
    cfg->packets = 80;
    cfg->max_peaks = 10;
    static const td_analysis_band defaults[] = {
        {"hf", TD_ANALYSIS_HF_LO_HZ, TD_ANALYSIS_HF_HI_HZ, TD_BAND_HZ},
        /* Limits filled from the packet count when the features are
         * computed (TD_ANALYSIS_MESH_HALF_WIDTH). */
        {TD_RULES_MESH_BAND_NAME, 0.0, 0.0, TD_BAND_MESH_AUTO},
        {TD_RULES_DAMAGE_BAND_NAME, TD_RULES_DAMAGE_LO_HZ, TD_RULES_DAMAGE_HI_HZ, TD_BAND_HZ},
    };
    snprintf(cfg->units, sizeof cfg->units, "%s", "m/s2");
    for (size_t i = 0; i < sizeof defaults / sizeof defaults[0]; i++)
        cfg->bands[cfg->nbands++] = defaults[i];
}

td_status td_analysis_config_add_coupling_bands(td_analysis_config *cfg, td_error *err)
{
    if (cfg->packets < 2)
        return TD_OK;
    td_analysis_config def;
    td_analysis_config_init(&def);
    for (size_t i = 0; i < def.nbands; i++) {
        bool have = false;
        for (size_t j = 0; j < cfg->nbands; j++)
            have = have || strcmp(cfg->bands[j].name, def.bands[i].name) == 0;
        if (have)
            continue;
        if (cfg->nbands >= TD_ANALYSIS_MAX_BANDS)
            return td_error_set(err, TD_EINVAL, "too many bands (at most %d)",
                                TD_ANALYSIS_MAX_BANDS);
        cfg->bands[cfg->nbands++] = def.bands[i];
    }
    cfg->mesh_configured = true;
    return TD_OK;
}

static td_status set_band(td_analysis_config *cfg, const char *name, double lo, double hi,
                          td_analysis_band_unit unit, td_error *err)
{
    size_t len = strlen(name);
    if (len == 0 || len >= TD_ANALYSIS_NAME_MAX)
        return td_error_set(err, TD_EINVAL, "band name must be 1 to %d characters (got \"%s\")",
                            TD_ANALYSIS_NAME_MAX - 1, name);
    if (unit == TD_BAND_HZ && (!isfinite(lo) || !isfinite(hi) || lo < 0.0 || hi <= lo))
        return td_error_set(err, TD_EINVAL,
                            "band %s: need 0 <= lo_hz < hi_hz (got %g to %g Hz)", name, lo, hi);
    if (unit == TD_BAND_ORDERS && (!isfinite(lo) || !isfinite(hi) || lo <= 0.0 || hi <= lo))
        return td_error_set(err, TD_EINVAL,
                            "band %s: need 0 < low order < high order (got %gX to %gX)", name, lo,
                            hi);
    for (size_t i = 0; i < cfg->nbands; i++) {
        if (strcmp(cfg->bands[i].name, name) == 0) {
            cfg->bands[i].lo_hz = lo;
            cfg->bands[i].hi_hz = hi;
            cfg->bands[i].unit = unit;
            return TD_OK;
        }
    }
    if (cfg->nbands >= TD_ANALYSIS_MAX_BANDS)
        return td_error_set(err, TD_EINVAL, "too many bands (at most %d)", TD_ANALYSIS_MAX_BANDS);
    td_analysis_band *b = &cfg->bands[cfg->nbands++];
    memcpy(b->name, name, len + 1);
    b->lo_hz = lo;
    b->hi_hz = hi;
    b->unit = unit;
    return TD_OK;
}

td_status td_analysis_config_set_band(td_analysis_config *cfg, const char *name,
                                      double lo_hz, double hi_hz, td_error *err)
{
    return set_band(cfg, name, lo_hz, hi_hz, TD_BAND_HZ, err);
}

td_status td_analysis_config_set_band_orders(td_analysis_config *cfg, const char *name,
                                             double lo_order, double hi_order, td_error *err)
{
    return set_band(cfg, name, lo_order, hi_order, TD_BAND_ORDERS, err);
}

/* One limit of a --band: a number, with a trailing X (or x) for orders. */
static int parse_limit(const char *s, size_t n, double *v, bool *orders)
{
    *orders = n > 0 && (s[n - 1] == 'X' || s[n - 1] == 'x');
    if (*orders)
        n--;
    return n == 0 ? -1 : td_parse_double(s, n, v);
}

td_status td_analysis_config_parse_band(td_analysis_config *cfg, const char *text,
                                        td_error *err)
{
    const char *c1 = strchr(text, ':');
    const char *c2 = c1 != NULL ? strchr(c1 + 1, ':') : NULL;
    double lo, hi;
    bool olo, ohi;
    char name[TD_ANALYSIS_NAME_MAX];
    if (c1 == NULL || c2 == NULL || (size_t)(c1 - text) >= sizeof name ||
        parse_limit(c1 + 1, (size_t)(c2 - c1 - 1), &lo, &olo) != 0 ||
        parse_limit(c2 + 1, strlen(c2 + 1), &hi, &ohi) != 0)
        return td_error_set(err, TD_EINVAL,
                            "--band takes NAME:LO_HZ:HI_HZ or NAME:LOX:HIX in shaft orders "
                            "(got \"%s\")", text);
    if (olo != ohi)
        return td_error_set(err, TD_EINVAL,
                            "--band %s: give both limits in Hz or both in orders (got \"%s\")",
                            "NAME:LO:HI", text);
    memcpy(name, text, (size_t)(c1 - text));
    name[c1 - text] = '\0';
    return set_band(cfg, name, lo, hi, olo ? TD_BAND_ORDERS : TD_BAND_HZ, err);
}

void td_analysis_result_free(td_analysis_result *r)
{
    if (r == NULL)
        return;
    free(r->psd);
    free(r->rms);
    free(r->wave_m_s2);
    if (r->hook_free != NULL)
        r->hook_free(r->hook_state);
    r->hook_state = NULL;
    r->hook_free = NULL;
    r->psd = NULL;
    r->rms = NULL;
    r->wave_m_s2 = NULL;
    r->nwave = 0;
}

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void add_warning(td_analysis_result *r, const char *fmt, ...)
{
    if (r->nwarnings >= TD_ANALYSIS_MAX_WARNINGS)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->warnings[r->nwarnings++], TD_ANALYSIS_WARNING_MAX, fmt, ap);
    va_end(ap);
}

static td_status check_config(const td_analysis_config *cfg, td_error *err)
{
    if (!(cfg->scale > 0.0) || !isfinite(cfg->scale))
        return td_error_set(err, TD_EINVAL, "scale must be a finite number > 0 (got %g)",
                            cfg->scale);
    /* 0: no speed given; the orders are then not measured. */
    if (!(cfg->speed_hz >= 0.0) || !isfinite(cfg->speed_hz))
        return td_error_set(err, TD_EINVAL, "shaft speed must be >= 0 (got %g Hz)", cfg->speed_hz);
    if (cfg->tach_channel < 0 ||
        (cfg->tach_channel > 0 && !(cfg->pulses_per_rev >= 1.0 && isfinite(cfg->pulses_per_rev))))
        return td_error_set(err, TD_EINVAL,
                            "a tach channel needs its pulses per revolution >= 1 (got %g)",
                            cfg->pulses_per_rev);
    if (!(cfg->speed_search >= 0.0 && cfg->speed_search < 0.5))
        return td_error_set(err, TD_EINVAL, "speed search must be in [0, 0.5) (got %g)",
                            cfg->speed_search);
    /* 0: the machine has no toothed coupling (no mesh lines). */
    if (cfg->packets == 1)
        return td_error_set(err, TD_EINVAL, "packets must be 0 (no coupling) or >= 2 (got %u)",
                            cfg->packets);
    if (cfg->max_peaks > TD_ANALYSIS_MAX_PEAKS)
        return td_error_set(err, TD_EINVAL, "at most %d peaks (got %zu)", TD_ANALYSIS_MAX_PEAKS,
                            cfg->max_peaks);
    if (!(cfg->resolution_hz > 0.0) || !isfinite(cfg->resolution_hz))
        return td_error_set(err, TD_EINVAL, "resolution must be > 0 Hz (got %g)",
                            cfg->resolution_hz);
    return TD_OK;
}

/* Running mean and variance over the stream, merged block by block (Chan,
 * Golub and LeVeque 1979, the pairwise update): a block's own sum and sum
 * of squared deviations are taken around a shift close to the mean (the
 * running mean so far), which avoids the cancellation of the textbook sum
 * of squares, and then combined with the totals.  Welford's per-sample
 * update, used before, is as accurate but divides once per sample in one
 * dependency chain, which cost a fifth of the streamed stage.  The blocks
 * are the stream's samples [k B, (k+1) B) with B = STATS_BLOCK, whatever
 * chunks the stream comes in (a partial one waits in pend), so that the
 * result does not depend on the chunking, bit for bit. */
#define STATS_BLOCK TD_ANALYSIS_WAVE_SAMPLES
typedef struct stats {
    size_t n;              /* samples seen                                 */
    double mean, m2, peak;
    size_t nm;             /* samples merged into mean and m2              */
    double *pend;          /* [STATS_BLOCK] the current partial block      */
    size_t npend;
    /* The waveform excerpt: ring holds the last TD_ANALYSIS_WAVE_SAMPLES
     * samples; when sample index wave_end is reached (half an excerpt
     * after the largest peak so far) the ring is copied into wave.  A
     * later, larger peak moves wave_end on, so the copy that stays is the
     * one about the largest peak. */
    double *ring, *wave;
    size_t wave_end, nwave;
} stats;

static void wave_snapshot(stats *s)
{
    const size_t N = TD_ANALYSIS_WAVE_SAMPLES;
    size_t len = s->n < N ? s->n : N;
    for (size_t k = 0; k < len; k++)
        s->wave[k] = s->ring[(s->n - len + k) % N];
    s->nwave = len;
}

/* Append x[0..n-1] to the excerpt ring (only the last N can stay). */
static void ring_append(stats *s, const double *x, size_t n)
{
    const size_t N = TD_ANALYSIS_WAVE_SAMPLES;
    if (n > N) {
        s->n += n - N;
        x += n - N;
        n = N;
    }
    size_t at = s->n % N, first = N - at < n ? N - at : n;
    memcpy(s->ring + at, x, first * sizeof *x);
    memcpy(s->ring, x + first, (n - first) * sizeof *x);
    s->n += n;
}

/* Sum of x - shift, of its square, and the largest |x|, in four
 * interleaved chains so that the additions overlap.  On x86-64 the four
 * chains are two SSE2 registers of two lanes each (SSE2 is part of the
 * x86-64 base architecture, so no CPU lacks it): the compiler does not
 * pack these reductions itself without -ffast-math, and the scalar chains
 * took a tenth of diagnose's instructions (docs/benchmarks.md, issue 23
 * item 10).  Each lane does exactly what its scalar chain does, in the
 * same order, and the lanes are summed as the chains are, so both
 * versions give the same bits. */
#if defined(__SSE2__)
static double block_moments(const double *restrict x, size_t n, double shift, double *s1,
                            double *s2)
{
    const __m128d sign = _mm_set1_pd(-0.0), sh = _mm_set1_pd(shift);
    __m128d a01 = _mm_setzero_pd(), a23 = a01, b01 = a01, b23 = a01, m01 = a01, m23 = a01;
    size_t i = 0, n4 = n - n % 4;
    for (; i < n4; i += 4) {
        __m128d x01 = _mm_loadu_pd(x + i), x23 = _mm_loadu_pd(x + i + 2);
        __m128d d01 = _mm_sub_pd(x01, sh), d23 = _mm_sub_pd(x23, sh);
        a01 = _mm_add_pd(a01, d01);
        a23 = _mm_add_pd(a23, d23);
        b01 = _mm_add_pd(b01, _mm_mul_pd(d01, d01));
        b23 = _mm_add_pd(b23, _mm_mul_pd(d23, d23));
        m01 = _mm_max_pd(_mm_andnot_pd(sign, x01), m01);
        m23 = _mm_max_pd(_mm_andnot_pd(sign, x23), m23);
    }
    double a[4], b[4], m[4];
    _mm_storeu_pd(a, a01);
    _mm_storeu_pd(a + 2, a23);
    _mm_storeu_pd(b, b01);
    _mm_storeu_pd(b + 2, b23);
    _mm_storeu_pd(m, m01);
    _mm_storeu_pd(m + 2, m23);
    for (; i < n; i++) {
        double d = x[i] - shift, v = fabs(x[i]);
        a[0] += d;
        b[0] += d * d;
        m[0] = v > m[0] ? v : m[0];
    }
    *s1 = (a[0] + a[1]) + (a[2] + a[3]);
    *s2 = (b[0] + b[1]) + (b[2] + b[3]);
    double ma = m[0] > m[1] ? m[0] : m[1], mb = m[2] > m[3] ? m[2] : m[3];
    return ma > mb ? ma : mb;
}

/* Largest |x|, in the same four lanes. */
static double block_absmax(const double *restrict x, size_t n)
{
    const __m128d sign = _mm_set1_pd(-0.0);
    __m128d m01 = _mm_setzero_pd(), m23 = m01;
    size_t i = 0, n4 = n - n % 4;
    for (; i < n4; i += 4) {
        m01 = _mm_max_pd(_mm_andnot_pd(sign, _mm_loadu_pd(x + i)), m01);
        m23 = _mm_max_pd(_mm_andnot_pd(sign, _mm_loadu_pd(x + i + 2)), m23);
    }
    double m[4];
    _mm_storeu_pd(m, m01);
    _mm_storeu_pd(m + 2, m23);
    for (; i < n; i++) {
        double v = fabs(x[i]);
        m[0] = v > m[0] ? v : m[0];
    }
    double ma = m[0] > m[1] ? m[0] : m[1], mb = m[2] > m[3] ? m[2] : m[3];
    return ma > mb ? ma : mb;
}
#else
static double block_moments(const double *restrict x, size_t n, double shift, double *s1,
                            double *s2)
{
    double a0 = 0, a1 = 0, a2 = 0, a3 = 0, b0 = 0, b1 = 0, b2 = 0, b3 = 0;
    double m0 = 0, m1 = 0, m2 = 0, m3 = 0;
    size_t i = 0, n4 = n - n % 4;
    for (; i < n4; i += 4) {
        double d0 = x[i] - shift, d1 = x[i + 1] - shift, d2 = x[i + 2] - shift,
               d3 = x[i + 3] - shift;
        double v0 = fabs(x[i]), v1 = fabs(x[i + 1]), v2 = fabs(x[i + 2]), v3 = fabs(x[i + 3]);
        a0 += d0;
        a1 += d1;
        a2 += d2;
        a3 += d3;
        b0 += d0 * d0;
        b1 += d1 * d1;
        b2 += d2 * d2;
        b3 += d3 * d3;
        m0 = v0 > m0 ? v0 : m0;
        m1 = v1 > m1 ? v1 : m1;
        m2 = v2 > m2 ? v2 : m2;
        m3 = v3 > m3 ? v3 : m3;
    }
    for (; i < n; i++) {
        double d = x[i] - shift, v = fabs(x[i]);
        a0 += d;
        b0 += d * d;
        m0 = v > m0 ? v : m0;
    }
    *s1 = (a0 + a1) + (a2 + a3);
    *s2 = (b0 + b1) + (b2 + b3);
    double ma = m0 > m1 ? m0 : m1, mb = m2 > m3 ? m2 : m3;
    return ma > mb ? ma : mb;
}

/* Largest |x|, four interleaved chains. */
static double block_absmax(const double *restrict x, size_t n)
{
    double m0 = 0, m1 = 0, m2 = 0, m3 = 0;
    size_t i = 0, n4 = n - n % 4;
    for (; i < n4; i += 4) {
        double v0 = fabs(x[i]), v1 = fabs(x[i + 1]), v2 = fabs(x[i + 2]), v3 = fabs(x[i + 3]);
        m0 = v0 > m0 ? v0 : m0;
        m1 = v1 > m1 ? v1 : m1;
        m2 = v2 > m2 ? v2 : m2;
        m3 = v3 > m3 ? v3 : m3;
    }
    for (; i < n; i++) {
        double v = fabs(x[i]);
        m0 = v > m0 ? v : m0;
    }
    double a = m0 > m1 ? m0 : m1, b = m2 > m3 ? m2 : m3;
    return a > b ? a : b;
}

#endif

/* Merge the block x[0..n-1] into the running mean and m2; returns its
 * largest |x|. */
static double moments_merge(stats *s, const double *x, size_t n)
{
    double shift = s->nm > 0 ? s->mean : x[0], s1, s2;
    double amax = block_moments(x, n, shift, &s1, &s2);
    double nb = (double)n, mean_b = shift + s1 / nb, m2_b = s2 - s1 * s1 / nb;
    if (m2_b < 0.0)
        m2_b = 0.0;
    if (s->nm == 0) {
        s->mean = mean_b;
        s->m2 = m2_b;
    } else {
        double na = (double)s->nm, nt = na + nb, delta = mean_b - s->mean;
        s->mean += delta * nb / nt;
        s->m2 += m2_b + delta * delta * na * nb / nt;
    }
    s->nm += n;
    return amax;
}

/* Feed x into the fixed blocks of the stream: complete the partial block,
 * merge whole blocks straight from x, keep the rest.  Returns the largest
 * |x| of the chunk. */
static double moments_push(stats *s, const double *x, size_t n)
{
    double amax = 0.0;
    if (s->npend > 0) {
        size_t take = STATS_BLOCK - s->npend < n ? STATS_BLOCK - s->npend : n;
        memcpy(s->pend + s->npend, x, take * sizeof *x);
        amax = block_absmax(x, take);
        s->npend += take;
        x += take;
        n -= take;
        if (s->npend < STATS_BLOCK)
            return amax;
        moments_merge(s, s->pend, STATS_BLOCK);
        s->npend = 0;
    }
    for (; n >= STATS_BLOCK; x += STATS_BLOCK, n -= STATS_BLOCK) {
        double m = moments_merge(s, x, STATS_BLOCK);
        amax = m > amax ? m : amax;
    }
    memcpy(s->pend, x, n * sizeof *x);
    s->npend = n;
    double m = block_absmax(x, n);
    return m > amax ? m : amax;
}

/* At the end of the stream: the last, partial block. */
static void stats_finish(stats *s)
{
    if (s->npend > 0)
        moments_merge(s, s->pend, s->npend);
    s->npend = 0;
}

/* The peak and excerpt bookkeeping one sample at a time, for a block that
 * holds a new largest |x| (rare after the first blocks). */
static void peaks_per_sample(stats *s, const double *x, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        s->ring[s->n % TD_ANALYSIS_WAVE_SAMPLES] = x[i];
        s->n++;
        double a = fabs(x[i]);
        if (a > s->peak || s->n == 1) {
            s->peak = a;
            s->wave_end = s->n - 1 + TD_ANALYSIS_WAVE_SAMPLES / 2;
            if (s->wave_end < TD_ANALYSIS_WAVE_SAMPLES)
                s->wave_end = TD_ANALYSIS_WAVE_SAMPLES;
        }
        if (s->n == s->wave_end)
            wave_snapshot(s);
    }
}

static void stats_push(stats *s, const double *x, size_t n)
{
    if (n == 0)
        return;
    double amax = moments_push(s, x, n);
    size_t n0 = s->n;
    /* Peak and excerpt: with no new peak in the block only the ring moves,
     * and the excerpt is taken when its end falls inside the block. */
    if (n0 == 0 || amax > s->peak) {
        peaks_per_sample(s, x, n);
        return;
    }
    if (s->wave_end > n0 && s->wave_end <= n0 + n) {
        size_t k = s->wave_end - n0;
        ring_append(s, x, k);
        wave_snapshot(s);
        ring_append(s, x + k, n - k);
    } else {
        ring_append(s, x, n);
    }
}

/* The streaming stages beside the spectrum (cfg.hooks) and the tach
 * channel, read in lockstep with the signal: both run on the thread that
 * reads, after the statistics of the same block. */
typedef struct sink {
    const td_analysis_hooks *hooks;
    void *state;                /* NULL: no hook for this recording          */
    td_io_recording *tach_rec;  /* NULL: no tach channel                     */
    double *tach;               /* [TD_ANALYSIS_BLOCK] its samples           */
    td_tach *meter;             /* the speed from the tach                   */
    const char *path;
} sink;

/* Feed one block to the tach and the hooks; an error stops the stream.
 * The tach channel is read block for block with the signal, so that both
 * end together: a tach channel that ends first is refused. */
static td_status sink_flow(sink *k, const double *x, size_t n, size_t start, td_error *err)
{
    const double *tach = NULL;
    if (k->tach_rec != NULL) {
        size_t got = 0;
        while (got < n) {
            size_t m = td_io_recording_read(k->tach_rec, k->tach + got, n - got, err);
            if (m == 0)
                break;
            got += m;
        }
        if (err != NULL && err->code != TD_OK)
            return err->code;
        if (got < n)
            return td_error_set(err, TD_EFORMAT, "%s: the tach channel ends at sample %zu, "
                                "before the signal", k->path, start + got);
        if (td_tach_push(k->meter, k->tach, n, err) != TD_OK) {
            td_error_prefix(err, "%s: tach channel: ", k->path);
            return err != NULL ? err->code : TD_EFORMAT;
        }
        tach = k->tach;
    }
    if (k->state != NULL && k->hooks->flow != NULL)
        return k->hooks->flow(k->state, x, tach, n, err);
    return TD_OK;
}

static bool sink_active(const sink *k) { return k != NULL && (k->state != NULL || k->tach_rec != NULL); }

/* The streamed stage on one thread: read, spectrum and statistics in
 * turn.  The reader writes straight into the estimator's segment buffer,
 * and the statistics read the samples there: no copy between the stages.
 * A read or spectrum error is left in rerr. */
static void stream_one_thread(td_io_recording *rec, td_spectrum_welch *w, stats *s, sink *k,
                              const char *path, td_error *rerr)
{
    for (;;) {
        size_t room = 0;
        double *block = td_spectrum_welch_buffer(w, &room);
        if (room > TD_ANALYSIS_BLOCK)
            room = TD_ANALYSIS_BLOCK;
        size_t n = td_io_recording_read(rec, block, room, rerr);
        if (n == 0)
            break;
        /* The estimator reports a non-finite value by its index in the
         * stream it was given; the message names the recording. */
        if (td_spectrum_welch_commit(w, n, rerr) != TD_OK) {
            for (size_t i = 0; i < n; i++) {
                if (!isfinite(block[i])) {
                    td_error_set(rerr, TD_ERANGE, "%s: sample %zu is not finite (%g)", path,
                                 s->n + i, block[i]);
                    break;
                }
            }
            break;
        }
        size_t start = s->n;
        stats_push(s, block, n);
        if (sink_active(k) && sink_flow(k, block, n, start, rerr) != TD_OK)
            break;
    }
}

/* The two-thread stage: a reader thread fills the queue's blocks in turn
 * (reading and taking the statistics), the calling thread pushes them into
 * the estimator in the same order, so the spectrum and the statistics are
 * those of the one-thread stage exactly. */
typedef struct stream_queue {
    pthread_mutex_t lock;
    pthread_cond_t filled, emptied;
    double *block[QUEUE_BLOCKS];
    size_t len[QUEUE_BLOCKS];   /* samples in a filled block                */
    size_t start[QUEUE_BLOCKS]; /* its first sample's index in the stream   */
    size_t head, count;         /* next block to push, blocks filled        */
    int done;                   /* the reader has finished (end or error)   */
    int stop;                   /* the spectrum failed: the reader quits    */
    int reader_waits, pusher_waits; /* a thread sleeps on its condition    */
    td_io_recording *rec;
    stats *s;
    sink *k;
    td_error rerr;              /* the reader's error, read after the join  */
} stream_queue;

static void *reader_thread(void *arg)
{
    stream_queue *q = arg;
    size_t tail = 0;
    for (;;) {
        pthread_mutex_lock(&q->lock);
        if (q->count == QUEUE_BLOCKS && !q->stop) {
            /* Full: sleep until QUEUE_WAKE blocks are free again. */
            q->reader_waits = 1;
            while (q->count > QUEUE_BLOCKS - QUEUE_WAKE && !q->stop)
                pthread_cond_wait(&q->emptied, &q->lock);
            q->reader_waits = 0;
        }
        int stop = q->stop;
        pthread_mutex_unlock(&q->lock);
        if (stop)
            break;
        /* The block at tail is free: only this thread writes it now. */
        size_t start = q->s->n;
        size_t n = td_io_recording_read(q->rec, q->block[tail], QUEUE_BLOCK, &q->rerr);
        if (n == 0)
            break;
        stats_push(q->s, q->block[tail], n);
        if (sink_active(q->k) && sink_flow(q->k, q->block[tail], n, start, &q->rerr) != TD_OK)
            break;
        pthread_mutex_lock(&q->lock);
        q->len[tail] = n;
        q->start[tail] = start;
        q->count++;
        if (q->pusher_waits && q->count >= QUEUE_WAKE)
            pthread_cond_signal(&q->filled);
        pthread_mutex_unlock(&q->lock);
        tail = (tail + 1) % QUEUE_BLOCKS;
    }
    pthread_mutex_lock(&q->lock);
    q->done = 1;
    pthread_cond_signal(&q->filled);
    pthread_mutex_unlock(&q->lock);
    return NULL;
}

/* 0 when the stage ran (its errors in rerr), -1 when it could not start
 * (no memory for the queue, no thread): nothing was read then, and the
 * caller runs the one-thread stage. */
static int stream_two_threads(td_io_recording *rec, td_spectrum_welch *w, stats *s, sink *k,
                              const char *path, td_error *rerr)
{
    stream_queue q;
    memset(&q, 0, sizeof q);
    q.rec = rec;
    q.s = s;
    q.k = k;
    td_error_clear(&q.rerr);
    int ok = 1;
    for (size_t i = 0; i < QUEUE_BLOCKS; i++) {
        q.block[i] = malloc(QUEUE_BLOCK * sizeof *q.block[i]);
        ok = ok && q.block[i] != NULL;
    }
    int inited = ok && pthread_mutex_init(&q.lock, NULL) == 0;
    int cond1 = inited && pthread_cond_init(&q.filled, NULL) == 0;
    int cond2 = cond1 && pthread_cond_init(&q.emptied, NULL) == 0;
    pthread_t tid;
    int started = cond2 && pthread_create(&tid, NULL, reader_thread, &q) == 0;
    if (started) {
        td_error werr;
        td_error_clear(&werr);
        for (;;) {
            pthread_mutex_lock(&q.lock);
            if (q.count == 0 && !q.done) {
                /* Empty: sleep until QUEUE_WAKE blocks are ready or the
                 * reader is done. */
                q.pusher_waits = 1;
                while (q.count < QUEUE_WAKE && !q.done)
                    pthread_cond_wait(&q.filled, &q.lock);
                q.pusher_waits = 0;
            }
            int have = q.count > 0;
            pthread_mutex_unlock(&q.lock);
            if (!have)
                break;
            const double *block = q.block[q.head];
            size_t n = q.len[q.head];
            if (td_spectrum_welch_push(w, block, n, &werr) != TD_OK) {
                for (size_t i = 0; i < n; i++) {
                    if (!isfinite(block[i])) {
                        td_error_set(&werr, TD_ERANGE, "%s: sample %zu is not finite (%g)",
                                     path, q.start[q.head] + i, block[i]);
                        break;
                    }
                }
                pthread_mutex_lock(&q.lock);
                q.stop = 1;
                pthread_cond_signal(&q.emptied);
                pthread_mutex_unlock(&q.lock);
                break;
            }
            pthread_mutex_lock(&q.lock);
            q.head = (q.head + 1) % QUEUE_BLOCKS;
            q.count--;
            if (q.reader_waits && q.count <= QUEUE_BLOCKS - QUEUE_WAKE)
                pthread_cond_signal(&q.emptied);
            pthread_mutex_unlock(&q.lock);
        }
        pthread_join(tid, NULL);
        /* The first error in the stream's order: a spectrum error stopped
         * the reader at a later block than the one refused. */
        if (werr.code != TD_OK)
            *rerr = werr;
        else if (q.rerr.code != TD_OK)
            *rerr = q.rerr;
    }
    if (cond2)
        pthread_cond_destroy(&q.emptied);
    if (cond1)
        pthread_cond_destroy(&q.filled);
    if (inited)
        pthread_mutex_destroy(&q.lock);
    for (size_t i = 0; i < QUEUE_BLOCKS; i++)
        free(q.block[i]);
    return started ? 0 : -1;
}

/* Open the tach channel (a second reader of the same file, on the tach
 * channel, uncalibrated: only its edges count) and start the hooks.  The
 * hooks' state goes into out at once, so that td_analysis_result_free
 * releases it on every path. */
static td_status sink_open(sink *k, const char *path, const td_analysis_config *cfg,
                           const td_io_recording_opts *sig_opts, const td_io_recording_info *info,
                           td_analysis_result *out, td_error *err)
{
    memset(k, 0, sizeof *k);
    k->path = path;
    k->hooks = cfg->hooks;
    if (cfg->tach_channel > 0) {
        if (strcmp(path, "-") == 0)
            return td_error_set(err, TD_EINVAL,
                                "a tach channel cannot be read from standard input (the "
                                "file is read twice, once per channel)");
        if (cfg->tach_channel > info->channels || cfg->tach_channel == info->channel)
            return td_error_set(err, TD_EINVAL,
                                "%s: tach channel %d: the recording has %d channel%s and the "
                                "signal is channel %d",
                                path, cfg->tach_channel, info->channels,
                                info->channels == 1 ? "" : "s", info->channel);
        td_io_recording_opts topts = *sig_opts;
        topts.channel = cfg->tach_channel;
        topts.column = NULL;
        topts.scale = 1.0;
        topts.unit = "m/s2";
        td_tach_config tc;
        td_tach_config_init(&tc, info->sample_rate_hz);
        tc.pulses_per_rev = (int)cfg->pulses_per_rev;
        k->tach = malloc(TD_ANALYSIS_BLOCK * sizeof *k->tach);
        if (k->tach == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        if ((k->meter = td_tach_alloc(&tc, err)) == NULL)
            return err != NULL ? err->code : TD_EINVAL;
        if ((k->tach_rec = td_io_recording_open(path, &topts, err)) == NULL)
            return err != NULL ? err->code : TD_EIO;
    }
    if (k->hooks != NULL && k->hooks->start != NULL) {
        td_analysis_stream_info si = {.path = path,
                                      .sample_rate_hz = info->sample_rate_hz,
                                      .quantity = info->quantity,
                                      .have_tach = k->tach_rec != NULL,
                                      .pulses_per_rev = (int)cfg->pulses_per_rev,
                                      .speed_hz = cfg->speed_hz};
        td_error herr;
        td_error_clear(&herr);
        k->state = k->hooks->start(k->hooks->arg, &si, &herr);
        out->hook_free = k->hooks->free;
        out->hook_state = k->state;
        if (k->state == NULL && herr.code != TD_OK) {
            if (err != NULL)
                *err = herr;
            return herr.code;
        }
    }
    return TD_OK;
}

/* Close the tach (its speed into out) and the reader; err NULL after an
 * earlier error, which then stands. */
static void sink_close(sink *k, const td_analysis_config *cfg, td_analysis_result *out,
                       td_error *err)
{
    (void)cfg;
    if (k->meter != NULL && err != NULL) {
        td_tach_result tr;
        if (td_tach_finish(k->meter, err) == TD_OK &&
            td_tach_result_get(k->meter, &tr, err) == TD_OK) {
            out->tach_speed_hz = tr.speed_hz;
            out->tach_speed_min_hz = tr.min_rev_speed_hz;
            out->tach_speed_max_hz = tr.max_rev_speed_hz;
            out->tach_revolutions = tr.revolutions;
        } else {
            td_error_prefix(err, "%s: tach channel %d: ", k->path, cfg->tach_channel);
        }
    }
    td_tach_free(k->meter);
    td_io_recording_close(k->tach_rec);
    free(k->tach);
    memset(k, 0, sizeof *k);
}

/* The threads the streamed stage runs on: the configured number, or for
 * 0 (automatic) two when the process may run on two CPUs or more, else one.
 * The CPUs counted are those of the process's affinity mask (taskset, a
 * cgroup's cpuset, a batch system's core binding), not those online: on
 * one core the second thread only adds its copy of every block and the
 * hand-over (docs/benchmarks.md, issue 23 item 10). */
static int stage_threads(int configured)
{
    if (configured != 0)
        return configured == 1 ? 1 : 2;
    cpu_set_t set;
    CPU_ZERO(&set);
    if (sched_getaffinity(0, sizeof set, &set) != 0)
        return 2;
    return CPU_COUNT(&set) >= 2 ? 2 : 1;
}

/* Stage read + condition + spectrum: stream the recording into the Welch
 * estimator, keeping only the running statistics. */
static td_status stream_recording(const char *path, const td_analysis_config *cfg,
                                  td_analysis_result *out, td_spectrum_welch **welch_out, td_error *err)
{
    td_io_recording_opts opts = {
        .channel = cfg->channel,
        .column = cfg->column,
        .rate_hz = cfg->rate_hz,
        .delimiter = cfg->delimiter,
        .scale = cfg->scale,
        .unit = cfg->unit,
        .variable = cfg->variable,
        .rate_variable = cfg->rate_variable,
    };
    td_io_recording *rec = td_io_recording_open(path, &opts, err);
    if (rec == NULL)
        return err != NULL ? err->code : TD_EIO;
    const td_io_recording_info *info = td_io_recording_get_info(rec);
    snprintf(out->path, sizeof out->path, "%s", path);
    snprintf(out->format, sizeof out->format, "%s", info->format);
    if (info->column_name != NULL)
        snprintf(out->column, sizeof out->column, "%s", info->column_name);
    else if (info->column > 0)
        snprintf(out->column, sizeof out->column, "%d", info->column);
    out->sample_rate_hz = info->sample_rate_hz;
    out->channel = info->channel;
    out->channels = info->channels;
    out->quantity = info->quantity;
    snprintf(out->unit, sizeof out->unit, "%s", info->unit);
    out->unit_to_si = info->unit_to_si;
    snprintf(out->unit_source, sizeof out->unit_source, "%s", info->unit_source);
    out->metadata_speed_hz = info->speed_hz;
    out->mesh_configured = cfg->mesh_configured;
    out->have_start_time = info->have_start_time;
    out->start_unix_s = info->start_unix_s;
    snprintf(out->start_time_source, sizeof out->start_time_source, "%s",
             info->start_time_source != NULL ? info->start_time_source : "");

    size_t segment = 0;
    td_status st = td_spectrum_welch_segment_for_resolution(info->sample_rate_hz, cfg->resolution_hz,
                                                   &segment, err);
    if (st != TD_OK) {
        td_io_recording_close(rec);
        return st;
    }
    td_spectrum_welch_config wc;
    td_spectrum_welch_config_init(&wc, info->sample_rate_hz, segment);
    wc.window = cfg->window;
    wc.overlap = cfg->overlap;
    td_spectrum_welch *w = td_spectrum_welch_alloc(&wc, err);
    stats s;
    memset(&s, 0, sizeof s);
    s.pend = malloc(STATS_BLOCK * sizeof(double));
    s.ring = malloc(TD_ANALYSIS_WAVE_SAMPLES * sizeof(double));
    s.wave = malloc(TD_ANALYSIS_WAVE_SAMPLES * sizeof(double));
    if (w == NULL || s.pend == NULL || s.ring == NULL || s.wave == NULL) {
        td_spectrum_welch_free(w);
        free(s.pend);
        free(s.ring);
        free(s.wave);
        td_io_recording_close(rec);
        if (w == NULL)
            return err != NULL ? err->code : TD_EINVAL;
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    }
    td_error rerr;
    td_error_clear(&rerr);
    sink k;
    if (sink_open(&k, path, cfg, &opts, info, out, &rerr) == TD_OK &&
        (stage_threads(cfg->threads) == 1 ||
         stream_two_threads(rec, w, &s, &k, path, &rerr) != 0))
        stream_one_thread(rec, w, &s, &k, path, &rerr);
    sink_close(&k, cfg, out, rerr.code == TD_OK ? &rerr : NULL);
    stats_finish(&s);
    free(s.pend);
    /* The recording ended before half an excerpt followed its largest
     * peak: the last samples contain it. */
    if (s.nwave == 0 || s.wave_end > s.n)
        wave_snapshot(&s);
    free(s.ring);
    out->wave_m_s2 = s.wave;
    out->nwave = s.nwave;
    out->wave_start = s.n - s.nwave;
    if (s.wave_end <= s.n)
        out->wave_start = s.wave_end - s.nwave;
    out->clipped_samples = td_io_recording_clipped(rec);
    td_io_recording_close(rec);
    if (rerr.code != TD_OK) {
        td_spectrum_welch_free(w);
        if (err != NULL)
            *err = rerr;
        return rerr.code;
    }
    out->samples = s.n;
    out->duration_s = (double)s.n / out->sample_rate_hz;
    out->mean_m_s2 = s.mean;
    out->overall_rms_m_s2 = s.n > 1 ? sqrt(s.m2 / (double)s.n) : 0.0;
    out->peak_abs_m_s2 = s.peak;
    out->native_rms_si = out->overall_rms_m_s2;
    if (out->quantity != TD_QUANTITY_ACCELERATION) {
        /* Time-domain levels of a velocity or displacement are not
         * accelerations: the overall level comes from the differentiated
         * spectrum (take_spectrum), the peak is not known. */
        out->mean_m_s2 = 0.0;
        out->peak_abs_m_s2 = NAN;
    }
    if (s.n == 0) {
        td_spectrum_welch_free(w);
        return td_error_set(err, TD_ESHORT, "%s: the recording holds no samples", path);
    }
    if (td_spectrum_welch_averages(w) == 0) {
        td_spectrum_welch_free(w);
        return td_error_set(err, TD_ESHORT,
                            "%s: %zu samples are shorter than one spectrum segment of %zu "
                            "samples (%.3g Hz resolution at %g Hz); give a coarser --resolution",
                            path, s.n, segment, cfg->resolution_hz, out->sample_rate_hz);
    }
    *welch_out = w;
    return TD_OK;
}

static void condition_warnings(td_analysis_result *out)
{
    if (out->clipped_samples > 0)
        add_warning(out,
                    "clipping: %zu samples sit at the recorder's full scale; levels are "
                    "understated and the spectrum has distortion lines",
                    out->clipped_samples);
    if (out->quantity == TD_QUANTITY_ACCELERATION &&
        fabs(out->mean_m_s2) > DC_WARN_FRACTION * out->overall_rms_m_s2 &&
        out->overall_rms_m_s2 > 0.0)
        add_warning(out,
                    "DC offset: the mean %.4g m/s^2 exceeds %.0f%% of the AC r.m.s. %.4g m/s^2 "
                    "(sensor bias or DC-coupled input?); it is removed per segment",
                    out->mean_m_s2, 100.0 * DC_WARN_FRACTION, out->overall_rms_m_s2);
}

/* A velocity or displacement spectrum becomes an acceleration spectrum by
 * differentiation in the frequency domain: each line is multiplied by
 * (2 pi f) per derivative, each PSD bin by (2 pi f)^2.  The DC bin goes to
 * zero (a constant has no acceleration).  Cumulative sums in the time
 * domain would instead drift with any offset.  The velocity level
 * (10-1000 Hz) then divides the same factor back out, bin by bin, so a
 * velocity recording gives its own velocity exactly. */
static void differentiate_to_acceleration(td_analysis_result *out)
{
    int order = out->quantity == TD_QUANTITY_DISPLACEMENT ? 2 : 1;
    double power = 0.0;
    for (size_t k = 0; k < out->bins; k++) {
        double w = TD_TWO_PI * (double)k * out->resolution_hz;
        double g = order == 2 ? w * w : w;
        out->rms[k] *= g;
        out->psd[k] *= g * g;
        if (k > 0)
            power += out->psd[k] * out->resolution_hz;
    }
    out->overall_rms_m_s2 = sqrt(power);
}

/* Stage spectrum: fetch PSD and amplitude spectrum from the estimator. */
static td_status take_spectrum(td_spectrum_welch *w, const td_analysis_config *cfg,
                               td_analysis_result *out, td_error *err)
{
    out->window = cfg->window;
    out->segment_samples = td_spectrum_welch_segment_samples(w);
    out->resolution_hz = td_spectrum_welch_resolution_hz(w);
    out->averages = td_spectrum_welch_averages(w);
    out->overlap = cfg->overlap;
    out->samples_used = td_spectrum_welch_samples_used(w);
    out->bins = td_spectrum_welch_bins(w);
    out->psd = malloc(out->bins * sizeof *out->psd);
    out->rms = malloc(out->bins * sizeof *out->rms);
    if (out->psd == NULL || out->rms == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory for the spectrum", out->path);
    td_status st = td_spectrum_welch_psd(w, out->psd, err);
    if (st == TD_OK)
        st = td_spectrum_welch_rms(w, out->rms, err);
    if (st == TD_OK && out->quantity != TD_QUANTITY_ACCELERATION)
        differentiate_to_acceleration(out);
    return st;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* ---- noise floor ----------------------------------------------------------
 *
 * The floor and the presence of a line are the shared ones of
 * turbodiag/floor.h, over the result's spectrum. */
static td_floor_spectrum floor_spectrum(const td_analysis_result *out)
{
    td_floor_spectrum s = {out->psd, out->rms, out->bins, out->resolution_hz, out->window,
                           out->independent_segments, out->floor_bias};
    return s;
}

static double floor_psd(const td_analysis_result *out, long wlo, long whi, long xlo, long xhi)
{
    td_floor_spectrum s = floor_spectrum(out);
    return td_floor_psd(&s, wlo, whi, xlo, xhi);
}

/* Median line amplitude in bins [lo, hi] (upper median), the reference of
 * the 1X search. */
static double median_amplitude(const td_analysis_result *out, long lo, long hi)
{
    if (lo < 1)
        lo = 1;
    if (hi > (long)out->bins - 1)
        hi = (long)out->bins - 1;
    if (hi < lo)
        return 0.0;
    size_t n = (size_t)(hi - lo + 1);
    double *tmp = malloc(n * sizeof *tmp);
    if (tmp == NULL)
        return 0.0;
    memcpy(tmp, out->rms + lo, n * sizeof *tmp);
    qsort(tmp, n, sizeof *tmp, cmp_double);
    double m = tmp[n / 2];
    free(tmp);
    return m;
}

/* Noise power of one line (m/s^2)^2 for a floor PSD. */
static double line_noise_power(const td_analysis_result *out, double psd)
{
    td_floor_spectrum s = floor_spectrum(out);
    return td_floor_line_noise_power(&s, psd);
}

/* A line near f_hz within +-search_hz. */
typedef td_floor_line line_level;

/* The largest bin in [klo, khi] against a floor PSD, at the analysis'
 * margins. */
static line_level judge_line(const td_analysis_result *out, long klo, long khi, double fpsd)
{
    td_floor_spectrum s = floor_spectrum(out);
    return td_floor_judge(&s, klo, khi, fpsd, TD_ANALYSIS_LINE_MARGIN_DB, TD_ANALYSIS_FALSE_ALARM);
}

/* Stage features, part 1: the shaft frequency.  The largest line within
 * speed_search of the nominal speed is taken as 1X when it stands above its
 * noise floor (the median of 0.5X-1.5X outside the search window);
 * otherwise the nominal speed stands (and the result says so).  A 1X that
 * disagrees with the nominal speed by more than
 * TD_ANALYSIS_SPEED_WARN_FRACTION, or none near it while a prominent line
 * lies between 0.4 and 2.5 times it, gives a warning naming both. */
static void measure_shaft(double speed_hz, double speed_search,
                          td_analysis_result *out)
{
    out->shaft_hz_nominal = speed_hz;
    out->shaft_hz = speed_hz;
    out->shaft_measured = false;
    out->shaft_conflict_hz = 0.0;
    if (speed_search <= 0.0 || !(speed_hz > 0.0))
        return;
    double df = out->resolution_hz;
    double lo = speed_hz * (1.0 - speed_search);
    double hi = speed_hz * (1.0 + speed_search);
    long klo = (long)floor(lo / df), khi = (long)ceil(hi / df);
    if (klo < 1)
        klo = 1;
    if (khi + 1 >= (long)out->bins || khi <= klo + 2)
        return;
    long flo = (long)floor(SHAFT_FLOOR_LO * speed_hz / df);
    long fhi = (long)ceil(SHAFT_FLOOR_HI * speed_hz / df);
    double fpsd = floor_psd(out, flo, fhi, klo, khi);
    line_level l = judge_line(out, klo, khi, fpsd);
    /* The 1X line is accepted when its amplitude stands SHAFT_LINE_PROMINENCE
     * (10 dB) above the median line amplitude between 0.5X and 1.5X: for a
     * single average, noise exceeds the median power by 10 dB with
     * probability 2^-10 = 1e-3 per bin searched (exponential law). */
    double med = median_amplitude(out, flo, fhi);
    if (isfinite(l.peak_rms) && med > 0.0 && l.peak_rms > SHAFT_LINE_PROMINENCE * med &&
        l.freq_hz >= lo && l.freq_hz <= hi) {
        out->shaft_hz = l.freq_hz;
        out->shaft_measured = true;
        double rel = fabs(l.freq_hz - speed_hz) / speed_hz;
        if (rel > TD_ANALYSIS_SPEED_WARN_FRACTION)
            add_warning(out,
                        "speed: the measured 1X %.1f r/min (%.4g Hz) differs from the given "
                        "%.1f r/min (%.4g Hz) by %.1f %%; orders use the measured 1X",
                        60.0 * l.freq_hz, l.freq_hz, 60.0 * speed_hz, speed_hz,
                        100.0 * rel);
        return;
    }
    /* Nothing near the given speed: is there a shaft line elsewhere?  Each
     * local maximum between 0.4 and 2.5 times the given speed is judged
     * against the floor around it (+-0.25 of its frequency: symmetric, so
     * that a sloping spectrum such as brown noise reads its own level), at
     * the false-alarm threshold for the whole window. */
    long wlo = (long)floor(0.4 * speed_hz / df), whi = (long)ceil(2.5 * speed_hz / df);
    if (wlo < 2)
        wlo = 2;
    if (whi > (long)out->bins - 3)
        whi = (long)out->bins - 3;
    line_level w = {NAN, NAN, NAN, NAN, NAN, NAN, false};
    long lobe = (long)ceil(td_spectrum_window_mainlobe_halfwidth_bins(out->window));
    /* The SHAFT_SEARCH_PEAKS largest local maxima only, so that the cost
     * does not grow with the resolution. */
    td_spectrum_peak cand[SHAFT_SEARCH_PEAKS];
    size_t ncand = td_spectrum_peaks(out->rms + wlo - 1, (size_t)(whi - wlo + 3),
                                     out->resolution_hz, out->window, cand, SHAFT_SEARCH_PEAKS);
    for (size_t ci = 0; ci < ncand; ci++) {
        long k = wlo - 1 + (long)cand[ci].bin;
        if (k < wlo || k > whi)
            continue;
        long half = (long)ceil(0.25 * (double)k);
        if (half < 8)
            half = 8;
        double fp = floor_psd(out, k - half, k + half, k - lobe, k + lobe);
        line_level c = judge_line(out, k, k, fp);
        if (!isfinite(c.snr_db))
            continue;
        c.margin_db = fmax(TD_ANALYSIS_LINE_MARGIN_DB,
                           td_spectrum_false_alarm_db(out->independent_segments, (size_t)(whi - wlo + 1),
                                          TD_ANALYSIS_FALSE_ALARM));
        if (c.snr_db >= c.margin_db && !(c.snr_db <= w.snr_db))
            w = c;
    }
    if (!isfinite(w.snr_db))
        return;
    /* A line at about 2X or 3X of the given speed is consistent with it;
     * any other is evidence of another speed, which the baseline check
     * reads (it cannot confirm the speed of such a recording). */
    double r = w.freq_hz / speed_hz;
    double k = round(r);
    if (!(k >= 1.0 && k <= 3.0 && fabs(r / k - 1.0) <= TD_ANALYSIS_SPEED_WARN_FRACTION))
        out->shaft_conflict_hz = w.freq_hz;
    add_warning(out,
                    "speed: no 1X line within %.0f %% of the given %.1f r/min (%.4g Hz), but a "
                    "line %.1f dB above the floor at %.4g Hz (%.1f r/min): check --speed-rpm; "
                    "orders and order bands use the given speed",
                    100.0 * speed_search, 60.0 * speed_hz, speed_hz, w.snr_db,
                    w.freq_hz, 60.0 * w.freq_hz);
}

/* The order line near f_hz: the largest line within the search half-width,
 * judged against the floor of the spectrum within half a shaft order
 * either side (the search window excluded). */
static line_level order_level(const td_analysis_result *out, double f_hz, double search_hz)
{
    line_level l = {NAN, NAN, NAN, NAN, NAN, NAN, false};
    double df = out->resolution_hz;
    double nyq = (double)(out->bins - 1) * df;
    double lobe_hz = td_spectrum_window_mainlobe_halfwidth_bins(out->window) * df;
    if (f_hz + lobe_hz > nyq)
        return l;
    long klo = (long)floor((f_hz - search_hz) / df), khi = (long)ceil((f_hz + search_hz) / df);
    long flo = (long)floor((f_hz - 0.5 * out->shaft_hz) / df);
    long fhi = (long)ceil((f_hz + 0.5 * out->shaft_hz) / df);
    long lobe = (long)ceil(td_spectrum_window_mainlobe_halfwidth_bins(out->window));
    /* At least FLOOR_MIN_BINS on each side beyond the excluded bins, so that
     * coarse resolutions still have a floor to judge against. */
    if (flo > klo - lobe - FLOOR_MIN_BINS)
        flo = klo - lobe - FLOOR_MIN_BINS;
    if (fhi < khi + lobe + FLOOR_MIN_BINS)
        fhi = khi + lobe + FLOOR_MIN_BINS;
    double fpsd = floor_psd(out, flo, fhi, klo - lobe, khi + lobe);
    return judge_line(out, klo, khi, fpsd);
}

static double order_search_hz(const td_analysis_result *out, double order)
{
    double unc = out->shaft_measured
                     ? MEASURED_SPEED_UNCERTAINTY_BINS * out->resolution_hz / out->shaft_hz
                     : NOMINAL_SPEED_UNCERTAINTY;
    double lobe = td_spectrum_window_mainlobe_halfwidth_bins(out->window) * out->resolution_hz;
    double w = order * unc * out->shaft_hz;
    if (w < lobe)
        w = lobe;
    if (w > ORDER_SEARCH_MAX_FRACTION * out->shaft_hz)
        w = ORDER_SEARCH_MAX_FRACTION * out->shaft_hz;
    return w;
}

/* A band's floor, SNR and largest line.  The flanks are one band width
 * either side (clipped to the spectrum), the band's own bins excluded. */
static void band_floor(const td_analysis_result *out, td_analysis_band_level *lv)
{
    double df = out->resolution_hz;
    double width = lv->hi_hz - lv->lo_hz;
    long blo = (long)ceil(lv->lo_hz / df), bhi = (long)floor(lv->hi_hz / df);
    long wlo = (long)floor((lv->lo_hz - width) / df), whi = (long)ceil((lv->hi_hz + width) / df);
    double fpsd = floor_psd(out, wlo, whi, blo, bhi);
    lv->floor_rms_m_s2 = NAN;
    lv->snr_db = NAN;
    lv->present = true;
    /* The band power is a sum of about width/df bins of K segments each: its
     * own chi-square threshold is far below the margin for any real band,
     * but is kept for narrow bands and short recordings. */
    size_t nbins = (size_t)fmax(1.0, floor(width / df));
    lv->margin_db = fmax(TD_ANALYSIS_BAND_MARGIN_DB,
                         td_spectrum_false_alarm_db(out->independent_segments * nbins, 1,
                                        TD_ANALYSIS_FALSE_ALARM));
    if (isfinite(fpsd) && fpsd > 0.0 && isfinite(lv->rms_m_s2)) {
        double pf = fpsd * width;
        lv->floor_rms_m_s2 = sqrt(pf);
        lv->snr_db = 10.0 * log10(lv->rms_m_s2 * lv->rms_m_s2 / pf);
        lv->present = lv->snr_db >= lv->margin_db;
    }
    line_level l = judge_line(out, blo, bhi, fpsd);
    lv->line_freq_hz = l.freq_hz;
    lv->line_rms_m_s2 = l.rms;
    lv->line_snr_db = l.snr_db;
    lv->line_margin_db = l.margin_db;
}

/* A band's limits in Hz for the shaft frequency in use. */
static void resolve_band(const td_analysis_config *cfg, const td_analysis_band *b,
                         double shaft_hz, td_analysis_band_level *lv)
{
    lv->unit = b->unit;
    lv->lo_order = lv->hi_order = NAN;
    switch (b->unit) {
    case TD_BAND_HZ:
        lv->lo_hz = b->lo_hz;
        lv->hi_hz = b->hi_hz;
        return;
    case TD_BAND_ORDERS:
        lv->lo_order = b->lo_hz;
        lv->hi_order = b->hi_hz;
        break;
    case TD_BAND_MESH_AUTO:
        lv->lo_order = (double)cfg->packets * (1.0 - TD_ANALYSIS_MESH_HALF_WIDTH);
        lv->hi_order = (double)cfg->packets * (1.0 + TD_ANALYSIS_MESH_HALF_WIDTH);
        break;
    }
    lv->lo_hz = lv->lo_order * shaft_hz;
    lv->hi_hz = lv->hi_order * shaft_hz;
}

/* The speed the orders use: a tach's measurement, else the speed given
 * (with its source), else none. */
static void choose_speed(const td_analysis_config *cfg, td_analysis_result *out)
{
    if (out->tach_speed_hz > 0.0) {
        out->speed_hz = out->tach_speed_hz;
        snprintf(out->speed_source, sizeof out->speed_source, "tach");
        if (cfg->speed_hz > 0.0) {
            double rel = fabs(out->tach_speed_hz - cfg->speed_hz) / cfg->speed_hz;
            if (rel > TD_ANALYSIS_SPEED_WARN_FRACTION)
                add_warning(out,
                            "speed: the tach measured %.1f r/min, the given speed is %.1f "
                            "r/min (%.1f %% apart); orders use the tach",
                            60.0 * out->tach_speed_hz, 60.0 * cfg->speed_hz, 100.0 * rel);
        }
    } else if (!(cfg->speed_hz > 0.0) && out->metadata_speed_hz > 0.0) {
        /* The recording's own: a MAT file's RPM variable. */
        out->speed_hz = out->metadata_speed_hz;
        snprintf(out->speed_source, sizeof out->speed_source, "metadata");
    } else if (cfg->speed_hz > 0.0) {
        out->speed_hz = cfg->speed_hz;
        snprintf(out->speed_source, sizeof out->speed_source, "%s",
                 cfg->speed_source != NULL && cfg->speed_source[0] ? cfg->speed_source
                                                                   : "option");
    } else {
        out->speed_hz = 0.0;
        snprintf(out->speed_source, sizeof out->speed_source, "none");
    }
    out->speed_known = out->speed_hz > 0.0;
}

/* Stage features, part 2: bands, peaks, orders and the velocity level. */
static void compute_features(const td_analysis_config *cfg, td_analysis_result *out)
{
    double df = out->resolution_hz;
    double nyq = (double)(out->bins - 1) * df;
    out->independent_segments = out->segment_samples > 0 ? out->samples / out->segment_samples : 1;
    if (out->independent_segments < 1)
        out->independent_segments = 1;
    out->floor_bias = td_spectrum_chi2_median_ratio(out->independent_segments);
    td_rules_spectrum *fs = &out->features;
    memset(fs, 0, sizeof *fs);
    fs->sample_rate_hz = out->sample_rate_hz;
    /* The unit the recording was read in (option, header or default). */
    snprintf(fs->units, sizeof fs->units, "%s",
             out->unit[0] ? out->unit : (cfg->units[0] ? cfg->units : "m/s2"));

    /* The shaft frequency first: bands in orders follow it.  A tach gives
     * the speed itself, so that the 1X line is only looked for within the
     * speed's own variation over the recording (at least the nominal
     * uncertainty); without any speed there are no orders. */
    double speed_search = cfg->speed_search;
    if (strcmp(out->speed_source, "tach") == 0 && out->tach_speed_hz > 0.0)
        speed_search = fmin(cfg->speed_search,
                            fmax(NOMINAL_SPEED_UNCERTAINTY,
                                 (out->tach_speed_max_hz - out->tach_speed_min_hz) /
                                     out->tach_speed_hz));
    out->shaft_hz = 0.0;
    out->shaft_hz_nominal = 0.0;
    if (out->speed_known)
        measure_shaft(out->speed_hz, speed_search, out);
    fs->shaft_measured = out->shaft_measured;
    fs->shaft_conflict_hz = out->shaft_conflict_hz;

    out->nbands = cfg->nbands;
    fs->nbands = cfg->nbands;
    for (size_t i = 0; i < cfg->nbands; i++) {
        const td_analysis_band *b = &cfg->bands[i];
        td_analysis_band_level *lv = &out->bands[i];
        snprintf(lv->name, sizeof lv->name, "%s", b->name);
        resolve_band(cfg, b, out->shaft_hz, lv);
        bool no_order = b->unit != TD_BAND_HZ && !(out->shaft_hz > 0.0 && lv->hi_hz > lv->lo_hz);
        lv->rms_m_s2 = no_order ? NAN
                                : td_spectrum_band_rms(out->psd, out->bins, df, lv->lo_hz,
                                                       lv->hi_hz);
        if (no_order) {
            lv->floor_rms_m_s2 = lv->snr_db = lv->margin_db = NAN;
            lv->line_freq_hz = lv->line_rms_m_s2 = lv->line_snr_db = lv->line_margin_db = NAN;
            lv->present = false;
            add_warning(out, "band %s is given in shaft orders%s: not available", b->name,
                        out->shaft_hz > 0.0 ? " of a coupling this machine does not have"
                                            : ", and no shaft speed is known");
        } else if (!isfinite(lv->rms_m_s2)) {
            lv->rms_m_s2 = NAN;
            lv->floor_rms_m_s2 = lv->snr_db = lv->margin_db = NAN;
            lv->line_freq_hz = lv->line_rms_m_s2 = lv->line_snr_db = lv->line_margin_db = NAN;
            lv->present = false;
            add_warning(out,
                        "band %s (%g-%g Hz) reaches above the Nyquist frequency %g Hz: "
                        "not available",
                        b->name, lv->lo_hz, lv->hi_hz, nyq);
        } else {
            band_floor(out, lv);
        }
        td_rules_band *rb = &fs->bands[i];
        snprintf(rb->name, sizeof rb->name, "%s", b->name);
        rb->lo_hz = lv->lo_hz;
        rb->hi_hz = lv->hi_hz;
        rb->available = isfinite(lv->rms_m_s2);
        rb->rms_m_s2 = rb->available ? lv->rms_m_s2 : 0.0;
        rb->floor_rms_m_s2 = isfinite(lv->floor_rms_m_s2) ? lv->floor_rms_m_s2 : 0.0;
        rb->snr_db = lv->snr_db;
        rb->margin_db = lv->margin_db;
        rb->at_floor = rb->available && !lv->present;
        rb->line_freq_hz = lv->line_freq_hz;
        rb->line_rms_m_s2 = lv->line_rms_m_s2;
        rb->line_snr_db = lv->line_snr_db;
        rb->line_margin_db = lv->line_margin_db;
    }

    /* Peaks: only lines that stand above the spectrum's noise floor (its
     * bias-corrected median) by the line margin; in a clean spectrum the
     * remaining local maxima are round-off, not lines. */
    td_spectrum_peak peaks[TD_ANALYSIS_MAX_PEAKS];
    size_t found = td_spectrum_peaks(out->rms, out->bins, df, cfg->window, peaks, cfg->max_peaks);
    double noise_psd = floor_psd(out, 1, (long)out->bins - 2, -1, -1);
    double noise_line = isfinite(noise_psd) ? line_noise_power(out, noise_psd) : 0.0;
    double peak_margin = pow(10.0, TD_ANALYSIS_LINE_MARGIN_DB / 10.0);
    out->npeaks = 0;
    for (size_t i = 0; i < found; i++)
        if (out->rms[peaks[i].bin] * out->rms[peaks[i].bin] > peak_margin * noise_line)
            peaks[out->npeaks++] = peaks[i];
    double tol = out->shaft_hz > 0.0 ? td_spectrum_order_tolerance(df, out->shaft_hz) : 0.0;
    for (size_t i = 0; i < out->npeaks; i++) {
        out->peaks[i].freq_hz = peaks[i].freq_hz;
        out->peaks[i].rms_m_s2 = peaks[i].rms;
        out->peaks[i].order[0] = '\0';
        if (out->shaft_hz > 0.0)
            td_spectrum_order_label(peaks[i].freq_hz, out->shaft_hz, tol, out->peaks[i].order,
                                sizeof out->peaks[i].order);
    }

    td_rules_orders *o = &fs->orders;
    o->shaft_hz = out->shaft_hz;
    o->nharmonics = 0;
    o->line_margin_db = TD_ANALYSIS_LINE_MARGIN_DB;
    fs->speed_known = out->speed_known;
    snprintf(fs->speed_source, sizeof fs->speed_source, "%s", out->speed_source);
    out->velocity_rms_m_s = td_spectrum_velocity_rms_m_s(
        out->psd, out->bins, df, TD_ANALYSIS_VELOCITY_LO_HZ, TD_ANALYSIS_VELOCITY_HI_HZ);
    if (!(out->shaft_hz > 0.0))
        return;
    for (size_t k = 1; k <= TD_RULES_MAX_HARMONICS; k++) {
        line_level l = order_level(out, (double)k * out->shaft_hz,
                                   order_search_hz(out, (double)k));
        if (!isfinite(l.rms))
            break;
        bool shaft_line = k == 1 && out->shaft_measured;
        o->harmonic_rms_m_s2[k - 1] = shaft_line ? l.peak_rms : l.rms;
        o->harmonic_floor_m_s2[k - 1] = isfinite(l.floor_rms) ? l.floor_rms : 0.0;
        /* A measured 1X has passed the shaft search's own test (10 dB above
         * the median of 0.5X-1.5X): it is a line. */
        o->harmonic_at_floor[k - 1] = !(l.present || shaft_line);
        o->line_margin_db = fmax(o->line_margin_db, l.margin_db);
        o->nharmonics = k;
    }
    o->nhalf = 0;
    for (size_t k = 0; k < TD_RULES_MAX_HALF; k++) {
        double ord = (double)k + 0.5;
        line_level l = order_level(out, ord * out->shaft_hz, order_search_hz(out, ord));
        if (!isfinite(l.rms))
            break;
        o->half_rms_m_s2[k] = l.rms;
        o->half_floor_m_s2[k] = isfinite(l.floor_rms) ? l.floor_rms : 0.0;
        o->half_at_floor[k] = !l.present;
        o->line_margin_db = fmax(o->line_margin_db, l.margin_db);
        o->nhalf = k + 1;
    }
    o->mesh_teeth = cfg->packets;
    o->mesh_available = cfg->packets >= 2;
    for (int d = -1; d <= 1 && o->mesh_available; d++) {
        double ord = (double)cfg->packets + d;
        line_level l = order_level(out, ord * out->shaft_hz, order_search_hz(out, ord));
        if (!isfinite(l.rms))
            o->mesh_available = false;
        o->mesh_rms_m_s2[d + 1] = isfinite(l.rms) ? l.rms : 0.0;
        o->mesh_floor_m_s2[d + 1] = isfinite(l.floor_rms) ? l.floor_rms : 0.0;
        o->mesh_at_floor[d + 1] = !l.present;
        if (isfinite(l.margin_db))
            o->line_margin_db = fmax(o->line_margin_db, l.margin_db);
    }
}

bool td_analysis_unit_stated(const td_analysis_result *r)
{
    return strcmp(r->unit_source, "option") == 0 || strcmp(r->unit_source, "header") == 0;
}

td_status td_analysis_run(const char *path, const td_analysis_config *cfg,
                          td_analysis_result *out, td_error *err)
{
    memset(out, 0, sizeof *out);
    td_status st = check_config(cfg, err);
    if (st != TD_OK)
        return st;
    td_spectrum_welch *w = NULL;
    st = stream_recording(path, cfg, out, &w, err);
    if (st != TD_OK) {
        td_analysis_result_free(out);
        return st;
    }
    condition_warnings(out);
    st = take_spectrum(w, cfg, out, err);
    td_spectrum_welch_free(w);
    if (st != TD_OK) {
        td_analysis_result_free(out);
        return st;
    }
    choose_speed(cfg, out);
    compute_features(cfg, out);
    if (out->hook_state != NULL && cfg->hooks->stop != NULL &&
        (st = cfg->hooks->stop(out->hook_state, out, err)) != TD_OK) {
        td_analysis_result_free(out);
        return st;
    }
    return TD_OK;
}
