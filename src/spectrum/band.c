/*
 * Band integrals of one-sided PSDs with partial edge bins, velocity from
 * acceleration, and band-conserving regridding.
 */
#include "turbodiag/spectrum.h"

#include <math.h>

#include "spectrum/window.h"

/* A band edge may exceed Nyquist by this fraction of a bin and still count as
 * reaching exactly Nyquist: callers compute fs/2 and (bins-1) df along
 * different paths, which differ in the last bits. */
#define BAND_TOP_ALLOWANCE_BINS 1e-9

bool td_spectrum_band_available(size_t bins, double df_hz, double lo_hz, double hi_hz)
{
    if (bins < 2 || !isfinite(df_hz) || df_hz <= 0.0)
        return false;
    if (!isfinite(lo_hz) || !isfinite(hi_hz) || lo_hz < 0.0 || !(lo_hz < hi_hz))
        return false;
    double top = (double)(bins - 1) * df_hz;
    return hi_hz <= top + BAND_TOP_ALLOWANCE_BINS * df_hz;
}

/* Integrate psd[k] * weight(f_k) over [lo, hi] with cell overlaps.  With
 * velocity set, the weight is 1 / (2 pi f_k)^2 and the DC bin is skipped.
 * The band must be available. */
static double integrate(const double *psd, size_t bins, double df, double lo, double hi,
                        bool velocity)
{
    double top = (double)(bins - 1) * df;
    if (hi > top)
        hi = top;
    /* Cell k is [(k - 1/2) df, (k + 1/2) df]: the cells that touch [lo, hi]
     * are those from round(lo/df) to round(hi/df). */
    size_t kmin = (size_t)floor(lo / df + 0.5);
    size_t kmax = (size_t)floor(hi / df + 0.5);
    if (kmax > bins - 1)
        kmax = bins - 1;
    double sum = 0.0;
    for (size_t k = kmin; k <= kmax; k++) {
        double c_lo = ((double)k - 0.5) * df, c_hi = ((double)k + 0.5) * df;
        if (c_lo < 0.0)
            c_lo = 0.0;
        if (c_hi > top)
            c_hi = top;
        double a = lo > c_lo ? lo : c_lo, b = hi < c_hi ? hi : c_hi;
        if (!(b > a))
            continue;
        /* DC and Nyquist values are power per full df (not doubled) but
         * their cells are half as wide, so their density is twice the value. */
        double density = (k == 0 || k == bins - 1) ? 2.0 * psd[k] : psd[k];
        if (velocity) {
            if (k == 0)
                continue;
            double omega = 2.0 * TD_PI * (double)k * df;
            density /= omega * omega;
        }
        sum += density * (b - a);
    }
    return sum;
}

double td_spectrum_band_power(const double *psd, size_t bins, double df_hz, double lo_hz,
                              double hi_hz)
{
    if (psd == NULL || !td_spectrum_band_available(bins, df_hz, lo_hz, hi_hz))
        return NAN;
    return integrate(psd, bins, df_hz, lo_hz, hi_hz, false);
}

double td_spectrum_band_rms(const double *psd, size_t bins, double df_hz, double lo_hz,
                            double hi_hz)
{
    return sqrt(td_spectrum_band_power(psd, bins, df_hz, lo_hz, hi_hz));
}

double td_spectrum_velocity_rms_m_s(const double *psd_accel, size_t bins, double df_hz,
                                    double lo_hz, double hi_hz)
{
    if (psd_accel == NULL || !td_spectrum_band_available(bins, df_hz, lo_hz, hi_hz))
        return NAN;
    return sqrt(integrate(psd_accel, bins, df_hz, lo_hz, hi_hz, true));
}

td_status td_spectrum_regrid(const double *psd_in, size_t bins_in, double df_in_hz,
                             double *psd_out, size_t bins_out, double df_out_hz,
                             td_error *err)
{
    if (psd_in == NULL || psd_out == NULL)
        return td_error_set(err, TD_EINVAL, "regrid: %s array is NULL",
                            psd_in == NULL ? "input" : "output");
    if (bins_in < 2 || bins_out < 2)
        return td_error_set(err, TD_EINVAL,
                            "regrid: both grids need >= 2 bins (got %zu in, %zu out)",
                            bins_in, bins_out);
    if (!isfinite(df_in_hz) || df_in_hz <= 0.0 || !isfinite(df_out_hz) || df_out_hz <= 0.0)
        return td_error_set(err, TD_EINVAL,
                            "regrid: bin spacings must be finite and > 0 (got %g Hz in, "
                            "%g Hz out)", df_in_hz, df_out_hz);
    double top_out = (double)(bins_out - 1) * df_out_hz;
    for (size_t j = 0; j < bins_out; j++) {
        double lo = ((double)j - 0.5) * df_out_hz, hi = ((double)j + 0.5) * df_out_hz;
        if (lo < 0.0)
            lo = 0.0;
        if (hi > top_out)
            hi = top_out;
        /* Power of the output cell over a full output df: interior cells are
         * a density, and DC and Nyquist follow the not-doubled convention. */
        if (td_spectrum_band_available(bins_in, df_in_hz, lo, hi))
            psd_out[j] = integrate(psd_in, bins_in, df_in_hz, lo, hi, false) / df_out_hz;
        else
            psd_out[j] = NAN;
    }
    return TD_OK;
}
