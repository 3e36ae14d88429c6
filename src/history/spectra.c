/* Spectra in the history (issue 25): the decimation of an analysis
 * result's spectrum to at most TD_HISTORY_SPECTRUM_LINES stored lines, its
 * 16-bit encoding, the level over a band of a stored spectrum and the
 * parsing of the points a spectrum trend is taken at (history.h); and what
 * both backends do alike with a spectra row (history_impl.h): its encoding
 * for a write, the checks and decoding of a row read back.  The SQL that
 * stores and reads them is in history.c (SQLite) and pg.c (PostgreSQL). */
#include "turbodiag/history.h"
#include "history/history_impl.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void td_history_spectrum_clear(td_history_spectrum *s)
{
    if (s == NULL)
        return;
    free(s->peak_rms_m_s2);
    free(s->band_rms_m_s2);
    s->peak_rms_m_s2 = NULL;
    s->band_rms_m_s2 = NULL;
    s->lines = 0;
}

size_t td_history_spectra_sensor_end(const td_history_spectra *sp, size_t a)
{
    size_t b = a + 1;
    while (b < sp->n && strcmp(sp->s[b].machine, sp->s[a].machine) == 0 &&
           strcmp(sp->s[b].sensor, sp->s[a].sensor) == 0)
        b++;
    return b;
}

/* The last analysis line stored line j holds. */
static size_t last_bin(const td_history_spectrum *s, size_t j)
{
    size_t k = j * s->decimation + s->decimation - 1;
    return k < s->analysis_bins ? k : s->analysis_bins - 1;
}

td_status td_history_spectrum_decimate(const td_analysis_result *r, td_history_spectrum *out,
                                       td_error *err)
{
    memset(out, 0, sizeof *out);
    out->shaft_hz = NAN;
    if (r->bins < 2 || r->rms == NULL || r->psd == NULL || !(r->resolution_hz > 0.0))
        return td_error_set(err, TD_EINVAL, "%s: the result has no spectrum to store", r->path);
    size_t span = r->bins - 1; /* analysis lines above DC */
    size_t d = span <= TD_HISTORY_SPECTRUM_LINES
                   ? 1
                   : (span + TD_HISTORY_SPECTRUM_LINES - 1) / TD_HISTORY_SPECTRUM_LINES;
    out->df_hz = r->resolution_hz;
    out->decimation = d;
    out->analysis_bins = r->bins;
    out->lines = (r->bins + d - 1) / d;
    snprintf(out->window, sizeof out->window, "%s", td_spectrum_window_name(r->window));
    out->enbw_bins = td_spectrum_window_enbw_bins(r->window);
    out->averages = r->averages;
    /* The speed the orders of this recording were taken at: the measured
     * 1X, or the speed given; none (NAN) when the analysis knew no speed. */
    out->shaft_hz = r->shaft_hz > 0.0 && isfinite(r->shaft_hz) ? r->shaft_hz : NAN;
    out->peak_rms_m_s2 = malloc(out->lines * sizeof *out->peak_rms_m_s2);
    out->band_rms_m_s2 = malloc(out->lines * sizeof *out->band_rms_m_s2);
    if (out->peak_rms_m_s2 == NULL || out->band_rms_m_s2 == NULL) {
        td_history_spectrum_clear(out);
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", r->path);
    }
    for (size_t j = 0; j < out->lines; j++) {
        double peak = 0.0, power = 0.0;
        for (size_t k = j * d; k <= last_bin(out, j); k++) {
            if (r->rms[k] > peak)
                peak = r->rms[k];
            power += r->psd[k] * r->resolution_hz;
        }
        out->peak_rms_m_s2[j] = peak;
        out->band_rms_m_s2[j] = sqrt(power);
    }
    return TD_OK;
}

double td_history_spectrum_line_hz(const td_history_spectrum *s, size_t j)
{
    return 0.5 * (double)(j * s->decimation + last_bin(s, j)) * s->df_hz;
}

void td_history_spectrum_line_span(const td_history_spectrum *s, size_t j, double *lo_hz,
                                   double *hi_hz)
{
    /* Analysis cell k is [k - 1/2, k + 1/2] df clipped to [0, Nyquist]. */
    double nyquist = (double)(s->analysis_bins - 1) * s->df_hz;
    *lo_hz = fmax(0.0, ((double)(j * s->decimation) - 0.5) * s->df_hz);
    *hi_hz = fmin(nyquist, ((double)last_bin(s, j) + 0.5) * s->df_hz);
}

/* Codes: 0 is zero or below the range, c >= 1 is DB_MIN + (c - 1) STEP dB. */
#define CODE_MAX 65535u

void td_history_spectrum_pack(const double *v_m_s2, size_t n, unsigned char *bytes)
{
    for (size_t i = 0; i < n; i++) {
        double v = v_m_s2[i];
        unsigned code = 0;
        if (v > 0.0) {
            double db = 20.0 * log10(v / TD_HISTORY_SPECTRUM_REF_M_S2);
            double c = 1.0 + round((db - TD_HISTORY_SPECTRUM_DB_MIN) / TD_HISTORY_SPECTRUM_DB_STEP);
            /* A level of +inf saturates; NaN (no level) is stored as zero. */
            code = c < 1.0 ? 0u : c >= (double)CODE_MAX ? CODE_MAX : (unsigned)c;
        }
        bytes[2 * i] = (unsigned char)(code & 0xffu);
        bytes[2 * i + 1] = (unsigned char)(code >> 8);
    }
}

void td_history_spectrum_unpack(const unsigned char *bytes, size_t n, double *v_m_s2)
{
    for (size_t i = 0; i < n; i++) {
        unsigned code = (unsigned)bytes[2 * i] | (unsigned)bytes[2 * i + 1] << 8;
        v_m_s2[i] = code == 0 ? 0.0
                              : TD_HISTORY_SPECTRUM_REF_M_S2 *
                                    pow(10.0, (TD_HISTORY_SPECTRUM_DB_MIN +
                                               (double)(code - 1) * TD_HISTORY_SPECTRUM_DB_STEP) /
                                                  20.0);
    }
}

/* ---- a spectra row, for both backends (history_impl.h) ---------------- */

td_status td_history_spectrum_store(const td_analysis_result *r,
                                    td_history_spectrum_writer write, void *ctx, td_error *err)
{
    /* A hand-made result without a spectrum stores none. */
    if (r->bins < 2 || r->rms == NULL || r->psd == NULL)
        return TD_OK;
    td_history_spectrum sp;
    td_status st = td_history_spectrum_decimate(r, &sp, err);
    if (st != TD_OK)
        return st;
    unsigned char *blob = malloc(4 * sp.lines);
    if (blob == NULL) {
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", r->path);
    } else {
        td_history_spectrum_pack(sp.peak_rms_m_s2, sp.lines, blob);
        td_history_spectrum_pack(sp.band_rms_m_s2, sp.lines, blob + 2 * sp.lines);
        st = write(ctx, &sp, blob, blob + 2 * sp.lines, err);
    }
    free(blob);
    td_history_spectrum_clear(&sp);
    return st;
}

td_status td_history_spectrum_from_row(const char *who, const td_history_spectrum_row *row,
                                       td_history_spectrum *s, td_error *err)
{
    s->df_hz = row->df_hz;
    snprintf(s->window, sizeof s->window, "%s", row->window != NULL ? row->window : "");
    s->enbw_bins = row->enbw_bins;
    s->averages = row->averages > 0 ? (size_t)row->averages : 0;
    s->shaft_hz = row->shaft_hz;
    const char *format = row->format != NULL ? row->format : "";
    if (strcmp(format, TD_HISTORY_SPECTRUM_FORMAT) != 0)
        return td_error_set(err, TD_EFORMAT,
                            "%s: recording %lld: spectrum format \"%s\", this turbodiag reads "
                            "\"%s\"",
                            who, s->recording_id, format, TD_HISTORY_SPECTRUM_FORMAT);
    long long dec = row->decimation, lines = row->lines, bins = row->analysis_bins;
    if (!(s->df_hz > 0.0) || dec < 1 || lines < 1 || bins < lines ||
        lines > 16 * (long long)TD_HISTORY_SPECTRUM_LINES || (bins + dec - 1) / dec != lines)
        return td_error_set(err, TD_EFORMAT,
                            "%s: recording %lld: spectrum with df %g Hz, decimation %lld, %lld "
                            "lines of %lld bins",
                            who, s->recording_id, s->df_hz, dec, lines, bins);
    const size_t got[2] = {row->peak_bytes, row->band_bytes};
    for (int c = 0; c < 2; c++)
        if (got[c] != 2 * (size_t)lines)
            return td_error_set(err, TD_EFORMAT,
                                "%s: recording %lld: spectrum of %lld lines holds %zu bytes, "
                                "expected %lld",
                                who, s->recording_id, lines, got[c], 2 * lines);
    s->decimation = (size_t)dec;
    s->lines = (size_t)lines;
    s->analysis_bins = (size_t)bins;
    s->peak_rms_m_s2 = malloc(s->lines * sizeof *s->peak_rms_m_s2);
    s->band_rms_m_s2 = malloc(s->lines * sizeof *s->band_rms_m_s2);
    if (s->peak_rms_m_s2 == NULL || s->band_rms_m_s2 == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", who);
    td_history_spectrum_unpack(row->peak, s->lines, s->peak_rms_m_s2);
    td_history_spectrum_unpack(row->band, s->lines, s->band_rms_m_s2);
    return TD_OK;
}

td_history_spectrum *td_history_spectra_push(td_history_spectra *sp, size_t *cap,
                                             const char *who, td_error *err)
{
    if (sp->n == *cap) {
        size_t c = *cap ? 2 * *cap : 16;
        td_history_spectrum *g = realloc(sp->s, c * sizeof *g);
        if (g == NULL) {
            td_error_set(err, TD_ENOMEM, "%s: out of memory", who);
            return NULL;
        }
        sp->s = g;
        *cap = c;
    }
    td_history_spectrum *s = &sp->s[sp->n++];
    memset(s, 0, sizeof *s);
    return s;
}

double td_history_spectrum_band_rms(const td_history_spectrum *s, double f_hz, double half_hz)
{
    if (s->lines == 0 || !isfinite(f_hz) || !(half_hz >= 0.0))
        return NAN;
    double lo = f_hz - half_hz, hi = f_hz + half_hz;
    double nyquist = (double)(s->analysis_bins - 1) * s->df_hz;
    if (hi < 0.0 || lo > nyquist)
        return NAN;
    /* The analysis cells holding the ends, then the stored lines of those. */
    double klo = floor(fmax(lo, 0.0) / s->df_hz + 0.5);
    double khi = floor(fmin(hi, nyquist) / s->df_hz + 0.5);
    size_t jlo = (size_t)klo / s->decimation, jhi = (size_t)khi / s->decimation;
    if (jhi >= s->lines)
        jhi = s->lines - 1;
    double power = 0.0;
    for (size_t j = jlo; j <= jhi; j++)
        power += s->band_rms_m_s2[j] * s->band_rms_m_s2[j];
    return sqrt(power);
}

td_status td_history_at_parse(const char *text, bool orders, td_history_at *at, size_t cap,
                              size_t *n, td_error *err)
{
    const char *opt = orders ? "--at" : "--at-hz";
    const char *p = text;
    size_t item = 0;
    for (;;) {
        item++;
        const char *end = strchr(p, ',');
        size_t len = end != NULL ? (size_t)(end - p) : strlen(p);
        char buf[64];
        if (len == 0 || len >= sizeof buf)
            return td_error_set(err, TD_EINVAL,
                                "%s \"%s\": item %zu is %s; expected %s", opt, text, item,
                                len == 0 ? "empty" : "too long",
                                orders ? "orders such as 1X,2X,80X" : "frequencies in Hz such as 4000,6250");
        memcpy(buf, p, len);
        buf[len] = '\0';
        char *stop = NULL;
        double v = strtod(buf, &stop);
        bool good = stop != buf && isfinite(v) && v > 0.0;
        if (orders)
            good = good && (stop[0] == 'X' || stop[0] == 'x') && stop[1] == '\0';
        else
            good = good && (stop[0] == '\0' || strcmp(stop, "Hz") == 0);
        if (!good)
            return td_error_set(err, TD_EINVAL, "%s: item %zu \"%s\" is not %s", opt, item, buf,
                                orders ? "an order > 0 such as 1X or 80X"
                                       : "a frequency > 0 in Hz such as 4000");
        if (*n >= cap)
            return td_error_set(err, TD_EINVAL, "%s: more than %zu points", opt, cap);
        td_history_at *a = &at[(*n)++];
        a->is_order = orders;
        a->value = v;
        snprintf(a->name, sizeof a->name, orders ? "%gX" : "%g Hz", v);
        if (end == NULL)
            break;
        p = end + 1;
    }
    return TD_OK;
}
