/*
 * Harmonic (frequency-domain) response of the linear model: one complex
 * dense LU solve (LAPACK zgesv) of the dynamic stiffness
 *     Z(w) = K - w^2 M + i w (C + Omega G).
 */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "modal/modal_internal.h"
#include "turbodiag/modal.h"

td_status td_modal_harmonic(td_modal *w, double speed_rad_s, double freq_rad_s,
                            const double *f_re, const double *f_im, double *x_re, double *x_im,
                            td_error *err)
{
    if (!w || !f_re || !x_re || !x_im)
        return td_error_set(err, TD_EUSAGE, "harmonic: NULL workspace, force or output");
    if (!isfinite(speed_rad_s) || !isfinite(freq_rad_s))
        return td_error_set(err, TD_EINVAL, "harmonic: speed and frequency must be finite "
                                            "(got %g, %g rad/s)",
                            speed_rad_s, freq_rad_s);
    const int n = w->n;
    const double w2 = freq_rad_s * freq_rad_s;
    for (size_t i = 0; i < (size_t)n * (size_t)n; i++)
        w->z[i] = (w->K[i] - w2 * w->M[i]) + I * (freq_rad_s * (w->C[i] + speed_rad_s * w->G[i]));
    for (int i = 0; i < n; i++)
        w->zb[i] = f_re[i] + I * (f_im ? f_im[i] : 0.0);
    lapack_int info = w->lapack->zgesv_work(LAPACK_COL_MAJOR, n, 1, w->z, n, w->ipiv, w->zb, n);
    if (info > 0)
        return td_error_set(err, TD_ESINGULAR,
                            "harmonic: dynamic stiffness is singular at %g rad/s "
                            "(pivot %d is zero; unsupported rigid-body motion or resonance "
                            "without damping)",
                            freq_rad_s, (int)info);
    if (info < 0)
        return td_error_set(err, TD_EINTERNAL, "harmonic: zgesv argument %d invalid", (int)-info);
    for (int i = 0; i < n; i++) {
        x_re[i] = creal(w->zb[i]);
        x_im[i] = cimag(w->zb[i]);
    }
    return TD_OK;
}

td_status td_modal_unbalance_response(td_modal *w, double speed_rad_s, double *x_re,
                                      double *x_im, td_error *err)
{
    if (!w)
        return td_error_set(err, TD_EUSAGE, "harmonic: NULL workspace");
    /* F(t) = Omega^2 (Fc cos + Fs sin) = Re(Omega^2 (Fc - i Fs) e^{i Omega t});
     * tmp holds the real and imaginary parts of that amplitude. */
    const int n = w->n;
    const double o2 = speed_rad_s * speed_rad_s;
    for (int i = 0; i < n; i++) {
        w->tmp[i] = o2 * w->fc[i];
        w->tmp[n + i] = -o2 * w->fs[i];
    }
    return td_modal_harmonic(w, speed_rad_s, speed_rad_s, w->tmp, w->tmp + n, x_re, x_im, err);
}
