/*
 * Example 1: the spectrum and band levels of a signal held in memory.
 *
 * A plant's own software often has the samples already (from its data
 * acquisition) and wants turbodiag's calibrated spectrum without writing a
 * file.  This program makes 4 s of a synthetic bearing-housing
 * acceleration at 25.6 kHz: a 4 kHz tone (the tooth mesh of an 80-packet
 * coupling at 3000 rpm, 80 x 50 Hz) of 1 m/s^2 amplitude in white noise
 * of 0.1 m/s^2 r.m.s.  It streams the samples into a Welch estimator in
 * chunks, as a live acquisition would, and prints the r.m.s. of three
 * bands and the largest peak.
 *
 * It checks its own result against what the signal is known to hold and
 * exits with 1 when a value is off (so `make check` can rely on it):
 *   - the mesh band 3900-4100 Hz holds the tone and 200 Hz of noise:
 *     sqrt(A^2/2 + 2 s^2 B / fs), within 1 %;
 *   - the damage band 6000-6500 Hz holds only noise: sqrt(2 s^2 B / fs),
 *     within 10 % (the Welch estimate of noise scatters by a few percent);
 *   - the largest peak is the tone: 4000 Hz within a tenth of a bin and
 *     A / sqrt 2 within 1 % (td_spectrum_peaks corrects the scalloping).
 *
 * Build against an installed turbodiag:
 *   cc spectrum_bands.c -o spectrum_bands $(pkg-config --cflags --libs turbodiag) -lm
 * (-lm for this program's own sin, log and sqrt.)
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <turbodiag.h>

#define FS_HZ 25600.0
#define DURATION_S 4.0
#define TONE_HZ 4000.0
#define TONE_AMPLITUDE_M_S2 1.0
#define NOISE_RMS_M_S2 0.1

/* A small deterministic noise source (xorshift64* and Box-Muller), so that
 * every run prints the same numbers. */
static uint64_t rng_state = 0x9e3779b97f4a7c15u;

static double uniform01(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    /* 53 random bits into (0, 1): never 0, so log() below is finite. */
    return ((double)((rng_state * 2685821657736338717u) >> 11) + 0.5) / 9007199254740992.0;
}

static double gauss(void)
{
    return sqrt(-2.0 * log(uniform01())) * cos(TD_TWO_PI * uniform01());
}

/* 1 when |got - want| <= rel |want|, printing the comparison. */
static int check(const char *what, double got, double want, double rel)
{
    int ok = fabs(got - want) <= rel * fabs(want);
    printf("  %-28s %.6g (expected %.6g within %g %%) %s\n", what, got, want, rel * 100.0,
           ok ? "ok" : "WRONG");
    return ok;
}

int main(void)
{
    td_error err;

    /* 1. Configure and allocate the estimator once: 8192-sample Hann
     *    segments (3.125 Hz bins) with 50 % overlap, the defaults. */
    td_spectrum_welch_config cfg;
    td_spectrum_welch_config_init(&cfg, FS_HZ, 8192);
    td_spectrum_welch *w = td_spectrum_welch_alloc(&cfg, &err);
    if (w == NULL) {
        fprintf(stderr, "spectrum_bands: %s\n", err.msg);
        return 1;
    }

    /* 2. Stream the signal in chunks of 1000 samples: the estimate does
     *    not depend on how the stream is cut. */
    const size_t n = (size_t)(FS_HZ * DURATION_S);
    double chunk[1000];
    for (size_t i0 = 0; i0 < n; i0 += 1000) {
        size_t m = n - i0 < 1000 ? n - i0 : 1000;
        for (size_t k = 0; k < m; k++) {
            double t_s = (double)(i0 + k) / FS_HZ;
            chunk[k] = TONE_AMPLITUDE_M_S2 * sin(TD_TWO_PI * TONE_HZ * t_s) +
                       NOISE_RMS_M_S2 * gauss();
        }
        if (td_spectrum_welch_push(w, chunk, m, &err) != TD_OK) {
            fprintf(stderr, "spectrum_bands: %s\n", err.msg);
            td_spectrum_welch_free(w);
            return 1;
        }
    }

    /* 3. Read the PSD ((m/s^2)^2/Hz) and the amplitude spectrum (m/s^2 per
     *    line) into arrays of td_spectrum_welch_bins() values that we own. */
    size_t bins = td_spectrum_welch_bins(w);
    double df_hz = td_spectrum_welch_resolution_hz(w);
    double *psd = malloc(bins * sizeof *psd);
    double *rms = malloc(bins * sizeof *rms);
    if (psd == NULL || rms == NULL || td_spectrum_welch_psd(w, psd, &err) != TD_OK ||
        td_spectrum_welch_rms(w, rms, &err) != TD_OK) {
        fprintf(stderr, "spectrum_bands: %s\n", psd && rms ? err.msg : "out of memory");
        free(psd);
        free(rms);
        td_spectrum_welch_free(w);
        return 1;
    }
    printf("%zu averages of %zu samples, %zu bins of %.3f Hz\n", td_spectrum_welch_averages(w),
           td_spectrum_welch_segment_samples(w), bins, df_hz);

    /* 4. Band levels: the r.m.s. in a band, partial edge bins included. */
    static const struct {
        const char *name;
        double lo_hz, hi_hz;
    } bands[] = {{"mesh", 3900.0, 4100.0}, {"damage", 6000.0, 6500.0}, {"hf", 3000.0, 7000.0}};
    printf("%-8s %8s %8s %14s\n", "band", "lo_hz", "hi_hz", "rms_m_s2");
    for (size_t b = 0; b < sizeof bands / sizeof bands[0]; b++)
        printf("%-8s %8.0f %8.0f %14.6f\n", bands[b].name, bands[b].lo_hz, bands[b].hi_hz,
               td_spectrum_band_rms(psd, bins, df_hz, bands[b].lo_hz, bands[b].hi_hz));

    /* 5. The largest peaks of the amplitude spectrum. */
    td_spectrum_peak peaks[3];
    size_t np = td_spectrum_peaks(rms, bins, df_hz, cfg.window, peaks, 3);
    for (size_t p = 0; p < np; p++)
        printf("peak %zu: %.2f Hz, %.6f m/s^2 r.m.s.\n", p + 1, peaks[p].freq_hz, peaks[p].rms);

    /* 6. Check against the signal.  White noise of variance s^2 has the
     *    one-sided PSD 2 s^2 / fs, so a band of width B holds 2 s^2 B / fs
     *    of power; a sine of amplitude A has the power A^2 / 2. */
    double noise_psd = 2.0 * NOISE_RMS_M_S2 * NOISE_RMS_M_S2 / FS_HZ;
    double tone_power = TONE_AMPLITUDE_M_S2 * TONE_AMPLITUDE_M_S2 / 2.0;
    int ok = 1;
    printf("checks:\n");
    ok &= check("mesh band rms_m_s2", td_spectrum_band_rms(psd, bins, df_hz, 3900.0, 4100.0),
                sqrt(tone_power + noise_psd * 200.0), 0.01);
    ok &= check("damage band rms_m_s2", td_spectrum_band_rms(psd, bins, df_hz, 6000.0, 6500.0),
                sqrt(noise_psd * 500.0), 0.10);
    ok &= np >= 1;
    if (np >= 1) {
        ok &= check("largest peak freq_hz", peaks[0].freq_hz, TONE_HZ, 0.1 * df_hz / TONE_HZ);
        ok &= check("largest peak rms_m_s2", peaks[0].rms, sqrt(tone_power), 0.01);
    }

    free(psd);
    free(rms);
    td_spectrum_welch_free(w);
    printf("%s\n", ok ? "spectrum_bands: all checks passed" : "spectrum_bands: CHECK FAILED");
    return ok ? 0 : 1;
}
