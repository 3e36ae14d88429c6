/*
 * Internal to src/spectrum/: the cosine-sum coefficients of each window and
 * its analytic transform, shared by the estimator (window samples) and the
 * peak interpolation (scalloping).
 */
#ifndef TD_SPECTRUM_WINDOW_INTERNAL_H
#define TD_SPECTRUM_WINDOW_INTERNAL_H

#include <stddef.h>
#include "turbodiag/spectrum.h"
#include "turbodiag/units.h"


/* Largest number of cosine terms of any window (the 5-term flat top). */
#define TD_SPECTRUM_WINDOW_MAX_TERMS 5

/* Coefficients a_0..a_{terms-1} of w[n] = sum_m (-1)^m a_m cos(2 pi m n / N).
 * Returns the number of terms, 0 for an invalid window. */
size_t td_spectrum_window_coefs(td_spectrum_window window,
                                double a[TD_SPECTRUM_WINDOW_MAX_TERMS]);

/* Sample n of the periodic length-N window. */
double td_spectrum_window_sample(td_spectrum_window window, size_t n, size_t len);

/* Fill w[0..len-1] with the periodic window and return its sum; *sum_sq
 * gets the sum of squares (the two normalisations a Welch estimate needs:
 * coherent gain for lines, noise bandwidth for densities). */
double td_spectrum_window_fill(td_spectrum_window window, double *w, size_t len, double *sum_sq);

/* Magnitude of the window's transform at x bins from its centre, in the
 * large-N limit, normalised so that G(0) = a_0 (the coherent gain):
 *   G(x) = a_0 sinc(x) + sum_{m>=1} (a_m / 2) (sinc(x - m) + sinc(x + m)),
 * with sinc(x) = sin(pi x) / (pi x).  The alternating signs of the cosine
 * terms cancel the alternating phases of the shifted kernels, which is why
 * all terms add here. */
double td_spectrum_window_transform(td_spectrum_window window, double x);

#endif
