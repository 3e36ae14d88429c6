/* Window definitions and their analytic properties. */
#include "spectrum/window.h"

#include <math.h>
#include <string.h>

/* scipy.signal.windows.flattop / MATLAB flattopwin coefficients (D'Antona and
 * Ferrero, "Digital Signal Processing for Measurement Systems", 2006).  Kept
 * identical so that amplitudes compare with scipy digit for digit. */
static const double flattop_coefs[TD_SPECTRUM_WINDOW_MAX_TERMS] = {
    0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368
};
static const double hann_coefs[2] = { 0.5, 0.5 };
static const double rect_coefs[1] = { 1.0 };

size_t td_spectrum_window_coefs(td_spectrum_window window,
                                double a[TD_SPECTRUM_WINDOW_MAX_TERMS])
{
    const double *src;
    size_t terms;
    switch (window) {
    case TD_WINDOW_HANN:    src = hann_coefs;    terms = 2; break;
    case TD_WINDOW_FLATTOP: src = flattop_coefs; terms = 5; break;
    case TD_WINDOW_RECT:    src = rect_coefs;    terms = 1; break;
    default: return 0;
    }
    memcpy(a, src, terms * sizeof *a);
    return terms;
}

double td_spectrum_window_sample(td_spectrum_window window, size_t n, size_t len)
{
    double a[TD_SPECTRUM_WINDOW_MAX_TERMS];
    size_t terms = td_spectrum_window_coefs(window, a);
    double phase = 2.0 * TD_PI * (double)n / (double)len;
    double v = 0.0;
    for (size_t m = 0; m < terms; m++) {
        double sign = (m % 2 == 0) ? 1.0 : -1.0;
        v += sign * a[m] * cos((double)m * phase);
    }
    return v;
}

static double sinc(double x)
{
    /* Below this |x| the series 1 - (pi x)^2/6 is exact to double precision,
     * and sin(pi x)/(pi x) would lose digits or divide by zero. */
    const double series_limit = 1e-8;
    if (fabs(x) < series_limit)
        return 1.0 - (TD_PI * x) * (TD_PI * x) / 6.0;
    return sin(TD_PI * x) / (TD_PI * x);
}

double td_spectrum_window_transform(td_spectrum_window window, double x)
{
    double a[TD_SPECTRUM_WINDOW_MAX_TERMS];
    size_t terms = td_spectrum_window_coefs(window, a);
    if (terms == 0)
        return NAN;
    double g = a[0] * sinc(x);
    for (size_t m = 1; m < terms; m++)
        g += 0.5 * a[m] * (sinc(x - (double)m) + sinc(x + (double)m));
    return fabs(g);
}

td_status td_spectrum_window_from_name(const char *name, td_spectrum_window *out,
                                       td_error *err)
{
    static const td_spectrum_window all[] = { TD_WINDOW_HANN, TD_WINDOW_FLATTOP,
                                              TD_WINDOW_RECT };
    if (name != NULL) {
        for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) {
            if (strcmp(name, td_spectrum_window_name(all[i])) == 0) {
                if (out != NULL)
                    *out = all[i];
                return TD_OK;
            }
        }
    }
    return td_error_set(err, TD_EINVAL,
                        "window: expected hann, flattop or rect (got \"%s\")",
                        name != NULL ? name : "(null)");
}

const char *td_spectrum_window_name(td_spectrum_window window)
{
    switch (window) {
    case TD_WINDOW_HANN:    return "hann";
    case TD_WINDOW_FLATTOP: return "flattop";
    case TD_WINDOW_RECT:    return "rect";
    default:                return "unknown";
    }
}

double td_spectrum_window_coherent_gain(td_spectrum_window window)
{
    double a[TD_SPECTRUM_WINDOW_MAX_TERMS];
    return td_spectrum_window_coefs(window, a) > 0 ? a[0] : NAN;
}

double td_spectrum_window_enbw_bins(td_spectrum_window window)
{
    /* For a periodic cosine sum, sum(w)/N = a_0 and sum(w^2)/N =
     * a_0^2 + sum_{m>=1} a_m^2 / 2 (orthogonality of the cosines). */
    double a[TD_SPECTRUM_WINDOW_MAX_TERMS];
    size_t terms = td_spectrum_window_coefs(window, a);
    if (terms == 0)
        return NAN;
    double s2 = a[0] * a[0];
    for (size_t m = 1; m < terms; m++)
        s2 += 0.5 * a[m] * a[m];
    return s2 / (a[0] * a[0]);
}

double td_spectrum_window_mainlobe_halfwidth_bins(td_spectrum_window window)
{
    /* A cosine sum of M terms has its first transform null at M bins: G(x)
     * vanishes at every integer |x| >= M (all shifted sincs are zero there). */
    double a[TD_SPECTRUM_WINDOW_MAX_TERMS];
    size_t terms = td_spectrum_window_coefs(window, a);
    return terms > 0 ? (double)terms : NAN;
}

double td_spectrum_window_fill(td_spectrum_window window, double *w, size_t len, double *sum_sq)
{
    double s1 = 0.0, s2 = 0.0;
    for (size_t i = 0; i < len; i++) {
        double v = td_spectrum_window_sample(window, i, len);
        w[i] = v;
        s1 += v;
        s2 += v * v;
    }
    *sum_sq = s2;
    return s1;
}
