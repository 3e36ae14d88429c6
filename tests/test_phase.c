/*
 * Phase across channels (src/phase) and the cross-spectrum it rests on
 * (td_spectrum_welch_cross, src/spectrum).
 *
 * The synthetic recording: a shaft at 24.7 Hz (not on a bin of the 0.5 Hz
 * grid, so the window's scalloping and phase response are exercised),
 * sampled at 2048 Hz for 30 s; three channels, each A1 cos(theta - phi1) +
 * A2 cos(2 theta - phi2) plus independent white Gaussian noise of 0.5 r.m.s.
 * (lines 14-23 dB above the noise of one line); a keyphasor channel whose
 * pulse starts at theta = 0 (45 degrees wide, edges smoothed by a Gaussian
 * of one sample, as an anti-aliasing filter leaves them).  With the lag
 * convention of turbodiag/order.h the keyphasor phase of channel c at
 * order k is phi_k[c] and its relative phase phi_k[c] - phi_k[0].
 */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/io.h"
#include "turbodiag/phase.h"
#include "turbodiag/spectrum.h"

#define PI 3.14159265358979323846
#define FS 2048.0
#define SHAFT 24.7
#define DUR 30.0
#define NS ((size_t)(FS * DUR))
#define NOISE 0.5
#define PHASE_TOL_DEG 2.0

static const double A1[3] = {1.0, 0.8, 0.6}, A2[3] = {0.5, 0.6, 0.4};
static const double P1[3] = {30.0, 210.0, 95.0}, P2[3] = {100.0, 137.0, 320.0};

/* Smallest angle between a and b, degrees. */
static double angdiff(double a, double b)
{
    double d = fmod(a - b, 360.0);
    if (d > 180.0)
        d -= 360.0;
    if (d < -180.0)
        d += 360.0;
    return fabs(d);
}

/* ppr identical pulses per turn, the first at theta = 0: the angle from
 * the nearest pulse start, in [-pi/ppr, pi/ppr). */
static double kp_at(double theta, int ppr)
{
    double per = 2 * PI / ppr;
    double w = fmod(theta + 0.5 * per, per) - 0.5 * per;
    double s = 2 * PI * SHAFT / FS;              /* one sample of angle */
    double pw = 45.0 * PI / 180.0;
    return 0.5 * (erf(w / (sqrt(2.0) * s)) - erf((w - pw) / (sqrt(2.0) * s)));
}

/* x[c] for c < 3 and kp; caller frees each. */
static void make_signals_ex(double *x[3], double **kp, uint64_t seed, int drop_2x_ch1,
                            double noise, int ppr)
{
    td_test_rng rng = {seed};
    for (int c = 0; c < 3; c++)
        x[c] = malloc(NS * sizeof *x[c]);
    *kp = malloc(NS * sizeof **kp);
    for (size_t i = 0; i < NS; i++) {
        double th = 2 * PI * SHAFT * (double)i / FS;
        for (int c = 0; c < 3; c++) {
            double a2 = (drop_2x_ch1 && c == 1) ? 0.0 : A2[c];
            x[c][i] = sqrt(2.0) * A1[c] * cos(th - P1[c] * PI / 180.0) +
                      sqrt(2.0) * a2 * cos(2 * th - P2[c] * PI / 180.0) +
                      noise * td_test_gauss(&rng);
        }
        (*kp)[i] = kp_at(th, ppr);
    }
}

static void make_signals(double *x[3], double **kp, uint64_t seed, int drop_2x_ch1)
{
    make_signals_ex(x, kp, seed, drop_2x_ch1, NOISE, 1);
}

static void free_signals(double *x[3], double *kp)
{
    for (int c = 0; c < 3; c++)
        free(x[c]);
    free(kp);
}

/* The auto-spectrum of the cross estimator is the single-channel PSD, the
 * result does not depend on the chunking, S_10 = conj(S_01), identical
 * channels are fully coherent and independent noise is not. */
static void test_cross_matches_welch(void **state)
{
    (void)state;
    size_t n = 20000, seg = 512;
    double *fr = malloc(2 * n * sizeof *fr), *x0 = malloc(n * sizeof *x0);
    td_test_rng rng = {7};
    for (size_t i = 0; i < n; i++) {
        fr[2 * i] = x0[i] = td_test_gauss(&rng);
        fr[2 * i + 1] = td_test_gauss(&rng);
    }
    td_spectrum_welch_config wc;
    td_spectrum_welch_config_init(&wc, 1000.0, seg);
    td_error err;
    td_spectrum_welch *w = td_spectrum_welch_alloc(&wc, &err);
    td_spectrum_welch_cross *a = td_spectrum_welch_cross_alloc(&wc, 2, &err), *b = td_spectrum_welch_cross_alloc(&wc, 2, &err);
    assert_non_null(w);
    assert_non_null(a);
    assert_non_null(b);
    assert_int_equal(td_spectrum_welch_push(w, x0, n, &err), TD_OK);
    assert_int_equal(td_spectrum_welch_cross_push(a, fr, n, &err), TD_OK);
    for (size_t i = 0; i < n; i += 777)
        assert_int_equal(td_spectrum_welch_cross_push(b, fr + 2 * i, (n - i < 777 ? n - i : 777), &err),
                         TD_OK);
    size_t bins = td_spectrum_welch_bins(w);
    assert_int_equal(td_spectrum_welch_cross_bins(a), bins);
    assert_int_equal(td_spectrum_welch_cross_averages(a), td_spectrum_welch_averages(w));
    double *psd = malloc(bins * sizeof *psd), *re = malloc(bins * sizeof *re),
           *im = malloc(bins * sizeof *im), *re2 = malloc(bins * sizeof *re2),
           *im2 = malloc(bins * sizeof *im2), *coh = malloc(bins * sizeof *coh);
    assert_int_equal(td_spectrum_welch_psd(w, psd, &err), TD_OK);
    assert_int_equal(td_spectrum_welch_cross_csd(a, 0, 0, re, im, &err), TD_OK);
    for (size_t k = 0; k < bins; k++) {
        td_assert_rel(re[k], psd[k], 1e-12);
        assert_true(im[k] == 0.0);
    }
    assert_int_equal(td_spectrum_welch_cross_csd(a, 0, 1, re, im, &err), TD_OK);
    assert_int_equal(td_spectrum_welch_cross_csd(b, 0, 1, re2, im2, &err), TD_OK);
    for (size_t k = 0; k < bins; k++) {
        assert_true(re[k] == re2[k] && im[k] == im2[k]);
    }
    assert_int_equal(td_spectrum_welch_cross_csd(a, 1, 0, re2, im2, &err), TD_OK);
    for (size_t k = 0; k < bins; k++)
        assert_true(re2[k] == re[k] && im2[k] == -im[k]);
    /* Independent noise: E[gamma^2] = 1 / n_avg for n_avg independent
     * averages; the 50 % overlapped ones are correlated, so it is bounded
     * by 1 / independent segments. */
    assert_int_equal(td_spectrum_welch_cross_coherence(a, 0, 1, coh, &err), TD_OK);
    double mean = 0.0;
    for (size_t k = 1; k + 1 < bins; k++)
        mean += coh[k];
    mean /= (double)(bins - 2);
    assert_true(mean < 1.5 / (double)td_spectrum_welch_cross_independent_segments(a));
    assert_true(mean > 0.5 / (double)td_spectrum_welch_cross_averages(a));
    assert_int_equal(td_spectrum_welch_cross_coherence(a, 0, 0, coh, &err), TD_OK);
    for (size_t k = 1; k + 1 < bins; k++)
        td_assert_near(coh[k], 1.0, 1e-12);
    /* Errors. */
    assert_int_equal(td_spectrum_welch_cross_csd(a, 0, 2, re, im, &err), TD_EINVAL);
    fr[5] = NAN;
    td_spectrum_welch_cross_reset(a);
    assert_int_equal(td_spectrum_welch_cross_push(a, fr, n, &err), TD_ERANGE);
    assert_non_null(strstr(err.msg, "channel 2"));
    assert_int_equal(td_spectrum_welch_cross_csd(a, 0, 1, re, im, &err), TD_ESHORT);
    assert_null(td_spectrum_welch_cross_alloc(&wc, 0, &err));
    assert_int_equal(err.code, TD_EINVAL);
    td_spectrum_welch_free(w);
    td_spectrum_welch_cross_free(a);
    td_spectrum_welch_cross_free(b);
    td_spectrum_welch_cross_free(NULL);
    free(fr), free(x0), free(psd), free(re), free(im), free(re2), free(im2), free(coh);
}

/* Against scipy.signal.csd and scipy.signal.coherence (scipy 1.10.1;
 * hann, nperseg 256, noverlap 128, detrend constant, density) on a signal
 * both can compute: two tones with a 0.8 rad lag, other tones, and
 * deterministic chaotic "noise" sin(i^2 a), shared in part.  Values
 * printed by scipy, reproduced here to 1e-9. */
static void test_cross_matches_scipy(void **state)
{
    (void)state;
    enum { N = 5000 };
    double *fr = malloc(2 * N * sizeof *fr);
    for (int i = 0; i < N; i++) {
        double t = i / 1000.0, di = (double)i;
        double nx = sin(di * di * 0.7133), ny = sin(di * di * 0.4177 + 0.3);
        fr[2 * i] = sin(2 * PI * 37.3 * t) + 0.3 * sin(2 * PI * 120.1 * t + 1) + 0.5 * nx;
        fr[2 * i + 1] = 0.5 * sin(2 * PI * 37.3 * t - 0.8) + cos(2 * PI * 200.7 * t) +
                        0.5 * ny + 0.2 * nx;
    }
    static const struct {
        size_t k;
        double re, im, coh;
    } ref[] = {{0, 5.12969701455217e-05, 0.0, 0.23919115990855316},
               {10, 0.02227342361876337, -0.02383853152163273, 0.9855026701076559},
               {30, 0.0002789227531043035, -5.208094320050536e-05, 0.05999383985186441},
               {61, 6.871126514824995e-05, 8.5212814391198e-06, 0.06747187699896273},
               {128, 1.051256140539728e-05, 0.0, 0.009867705622816974}};
    td_spectrum_welch_config wc;
    td_spectrum_welch_config_init(&wc, 1000.0, 256);
    td_error err;
    td_spectrum_welch_cross *w = td_spectrum_welch_cross_alloc(&wc, 2, &err);
    assert_non_null(w);
    assert_int_equal(td_spectrum_welch_cross_push(w, fr, N, &err), TD_OK);
    assert_int_equal(td_spectrum_welch_cross_averages(w), 38);
    size_t bins = td_spectrum_welch_cross_bins(w);
    double *re = malloc(bins * sizeof *re), *im = malloc(bins * sizeof *im),
           *coh = malloc(bins * sizeof *coh);
    assert_int_equal(td_spectrum_welch_cross_csd(w, 0, 1, re, im, &err), TD_OK);
    assert_int_equal(td_spectrum_welch_cross_coherence(w, 0, 1, coh, &err), TD_OK);
    for (size_t j = 0; j < sizeof ref / sizeof ref[0]; j++) {
        size_t k = ref[j].k;
        double mag = hypot(ref[j].re, ref[j].im);
        td_assert_near(re[k], ref[j].re, 1e-9 * mag);
        td_assert_near(im[k], ref[j].im, 1e-9 * mag);
        td_assert_rel(coh[k], ref[j].coh, 1e-9);
    }
    /* The 37.3 Hz lag read at bin 10 (39.06 Hz, off the tone by 0.45 bin
     * and with the noise): 0.8 rad = 45.8 degrees within 1.5. */
    double lag = -atan2(im[10], re[10]) * 180.0 / PI;
    td_assert_near(lag, 0.8 * 180.0 / PI, 1.5);
    td_spectrum_welch_cross_free(w);
    free(fr), free(re), free(im), free(coh);
}

static void test_phase_relative_and_keyphasor(void **state)
{
    (void)state;
    double *x[3], *kp;
    make_signals(x, &kp, 11, 0);
    td_phase_config cfg;
    td_phase_config_init(&cfg);
    td_phase_result *r = malloc(sizeof *r);
    td_error err;
    /* Relative phase alone, the speed from the 1X line near a nominal
     * 1500 rpm (1.2 % off the true 24.7 Hz). */
    cfg.shaft_hz = 25.0;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, NULL, r, &err),
                     TD_OK);
    assert_int_equal(r->speed_source, TD_PHASE_SPEED_SPECTRUM);
    td_assert_near(r->shaft_hz, SHAFT, 0.01);
    assert_true(r->independent_segments >= TD_PHASE_MIN_AVERAGES);
    for (int c = 0; c < 3; c++) {
        const td_phase_line *l1 = &r->lines[c][0], *l2 = &r->lines[c][1];
        assert_int_equal(l1->order, 1);
        assert_int_equal(l2->order, 2);
        assert_true(l1->rel_valid && l2->rel_valid);
        assert_true(angdiff(l1->rel_phase_deg, P1[c] - P1[0]) <= PHASE_TOL_DEG);
        assert_true(angdiff(l2->rel_phase_deg, P2[c] - P2[0]) <= PHASE_TOL_DEG);
        assert_true(l1->coherence >= TD_PHASE_MIN_COHERENCE);
        assert_true(l1->rel_phase_std_deg < 1.0);
        /* Amplitude: the main-lobe power of the line, r.m.s., within 3 %
         * (the noise in the five bins adds ~0.2 %). */
        td_assert_rel(l1->amplitude_rms, A1[c], 0.03);
        td_assert_rel(l2->amplitude_rms, A2[c], 0.03);
        assert_true(isnan(l1->kp_phase_deg));
    }
    /* With the keyphasor: the speed measured from the pulses and the
     * absolute phases. */
    cfg.shaft_hz = 0.0;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, kp, r, &err),
                     TD_OK);
    assert_int_equal(r->speed_source, TD_PHASE_SPEED_KEYPHASOR);
    td_assert_rel(r->shaft_hz, SHAFT, 1e-5);
    assert_true(r->revolutions >= 700);
    for (int c = 0; c < 3; c++) {
        const td_phase_line *l1 = &r->lines[c][0], *l2 = &r->lines[c][1];
        assert_true(l1->kp_valid && l2->kp_valid);
        assert_true(angdiff(l1->kp_phase_deg, P1[c]) <= PHASE_TOL_DEG);
        assert_true(angdiff(l2->kp_phase_deg, P2[c]) <= PHASE_TOL_DEG);
        assert_true(l1->kp_phase_deg >= 0.0 && l1->kp_phase_deg < 360.0);
        td_assert_rel(l1->kp_amplitude_rms, A1[c], 0.03);
        assert_true(l1->kp_consistency > 0.9);
        assert_true(angdiff(l1->rel_phase_deg, P1[c] - P1[0]) <= PHASE_TOL_DEG);
    }
    free(r);
    free_signals(x, kp);
}

/* A tachometer with two pulses per turn: the same speed, and the phases up
 * to the half turn between its pulses. */
static void test_phase_two_pulses_per_rev(void **state)
{
    (void)state;
    double *x[3], *kp;
    make_signals_ex(x, &kp, 21, 0, NOISE, 2);
    td_phase_config cfg;
    td_phase_config_init(&cfg);
    cfg.pulses_per_rev = 2;
    td_phase_result *r = malloc(sizeof *r);
    td_error err;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, kp, r, &err),
                     TD_OK);
    td_assert_rel(r->shaft_hz, SHAFT, 1e-5);
    assert_true(r->npulses >= 2 * r->revolutions);
    for (int c = 0; c < 3; c++) {
        assert_true(r->lines[c][0].kp_valid && r->lines[c][1].kp_valid);
        /* Which of the two pulses is the first is unknown (here the one
         * half a turn in: the record starts on a pulse's edge), so 1X is
         * referenced to 0 or 180 degrees; 2X turns a whole cycle in half a
         * turn and is unambiguous. */
        double e1 = angdiff(r->lines[c][0].kp_phase_deg, P1[c]);
        assert_true(e1 <= PHASE_TOL_DEG || fabs(e1 - 180.0) <= PHASE_TOL_DEG);
        assert_true(angdiff(r->lines[c][1].kp_phase_deg, P2[c]) <= PHASE_TOL_DEG);
    }
    free(r);
    free_signals(x, kp);
}

/* The random error of the relative phase against its Bendat & Piersol
 * estimate, over 8 noise seeds at 8 times the noise (coherence about
 * 0.96): the r.m.s. error must not exceed 1.5 times the predicted sigma
 * (the prediction counts only non-overlapping segments, so it is
 * conservative) nor fall below a quarter of it. */
static void test_phase_error_matches_prediction(void **state)
{
    (void)state;
    td_phase_config cfg;
    td_phase_config_init(&cfg);
    cfg.shaft_hz = SHAFT;
    cfg.speed_search = 0.0;
    td_phase_result *r = malloc(sizeof *r);
    td_error err;
    double se = 0.0, sp = 0.0;
    int nrun = 8;
    for (int k = 0; k < nrun; k++) {
        double *x[3], *kp;
        make_signals_ex(x, &kp, 300 + (uint64_t)k, 0, 8.0 * NOISE, 1);
        assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, NULL, r, &err),
                         TD_OK);
        const td_phase_line *l = &r->lines[1][0];
        assert_true(l->rel_valid);
        double e = angdiff(l->rel_phase_deg, P1[1] - P1[0]);
        se += e * e;
        sp += l->rel_phase_std_deg * l->rel_phase_std_deg;
        free_signals(x, kp);
    }
    double rms_err = sqrt(se / nrun), pred = sqrt(sp / nrun);
    assert_true(pred > 0.5);
    assert_true(rms_err <= 1.5 * pred);
    assert_true(rms_err >= 0.25 * pred);
    free(r);
}

/* A line below its floor gives no phase, with the reason; a coherence
 * demand the noisy data cannot meet gives none either. */
static void test_phase_not_meaningful(void **state)
{
    (void)state;
    double *x[3], *kp;
    make_signals(x, &kp, 12, 1);
    td_phase_config cfg;
    td_phase_config_init(&cfg);
    cfg.shaft_hz = SHAFT;
    td_phase_result *r = malloc(sizeof *r);
    td_error err;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, kp, r, &err),
                     TD_OK);
    const td_phase_line *l = &r->lines[1][1];
    assert_false(l->present);
    assert_false(l->rel_valid);
    assert_true(isnan(l->rel_phase_deg));
    assert_non_null(strstr(l->rel_why, "noise floor"));
    assert_false(l->kp_valid);
    assert_true(isnan(l->kp_phase_deg));
    assert_true(r->lines[1][0].rel_valid);
    assert_true(r->lines[2][1].rel_valid);
    cfg.min_coherence = 1.0;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, NULL, r, &err),
                     TD_OK);
    assert_false(r->lines[1][0].rel_valid);
    assert_non_null(strstr(r->lines[1][0].rel_why, "coherence"));
    /* Too few averages: 3 s gives 1.5 independent 2 s segments. */
    cfg.min_coherence = TD_PHASE_MIN_COHERENCE;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, (size_t)(3 * FS), FS, NULL,
                                  r, &err),
                     TD_OK);
    assert_false(r->lines[1][0].rel_valid);
    assert_non_null(strstr(r->lines[1][0].rel_why, "averages"));
    free(r);
    free_signals(x, kp);
}

static void test_phase_errors(void **state)
{
    (void)state;
    double *x[3], *kp;
    make_signals(x, &kp, 13, 0);
    td_phase_config cfg;
    td_phase_config_init(&cfg);
    td_phase_result *r = malloc(sizeof *r);
    td_error err;
    /* No speed. */
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, NULL, r, &err),
                     TD_EINVAL);
    assert_non_null(strstr(err.msg, "keyphasor"));
    /* Shorter than one segment. */
    cfg.shaft_hz = SHAFT;
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, 1000, FS, NULL, r, &err),
                     TD_ESHORT);
    /* A flat keyphasor. */
    double *flat = calloc(NS, sizeof *flat);
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, flat, r, &err),
                     TD_EFORMAT);
    assert_non_null(strstr(err.msg, "keyphasor: "));
    free(flat);
    /* Orders. */
    assert_int_equal(td_phase_config_parse_orders(&cfg, "1,3", &err), TD_OK);
    assert_int_equal(cfg.norders, 2);
    assert_int_equal(cfg.orders[1], 3);
    assert_int_equal(td_phase_config_parse_orders(&cfg, "1,1", &err), TD_EINVAL);
    assert_int_equal(td_phase_config_parse_orders(&cfg, "0", &err), TD_EINVAL);
    assert_int_equal(td_phase_config_parse_orders(&cfg, "1,x", &err), TD_EINVAL);
    assert_int_equal(td_phase_config_parse_orders(&cfg, "1,2,3,4,5", &err), TD_EINVAL);
    /* 3X with a keyphasor: relative phase yes, keyphasor phase no. */
    assert_int_equal(td_phase_config_parse_orders(&cfg, "1,3", &err), TD_OK);
    assert_int_equal(td_phase_run(&cfg, (const double *const *)x, 3, NS, FS, kp, r, &err),
                     TD_OK);
    assert_false(r->lines[0][1].kp_valid);
    assert_non_null(strstr(r->lines[0][1].kp_why, "1X and 2X"));
    free(r);
    free_signals(x, kp);
}

/* The program on a 4-channel float WAV (three probes and the keyphasor). */
static void test_phase_cli(void **state)
{
    (void)state;
    double *x[3], *kp;
    make_signals(x, &kp, 14, 0);
    double *fr = malloc(4 * NS * sizeof *fr);
    for (size_t i = 0; i < NS; i++) {
        for (int c = 0; c < 3; c++)
            fr[4 * i + (size_t)c] = x[c][i];
        fr[4 * i + 3] = kp[i];
    }
    char dir[4096];
    /* A td_test_tmpdir() of this test, removed by the teardown (td_test_run
     * makes its own, so the path is copied). */
    snprintf(dir, sizeof dir, "%s", td_test_scratch_dir());
    char wav[4200], out[4200], cmd[9000];
    snprintf(wav, sizeof wav, "%s/train.wav", dir);
    snprintf(out, sizeof out, "%s/phase.json", dir);
    td_error err;
    assert_int_equal(td_io_audio_write_file(wav, TD_AUDIO_WAV, TD_AUDIO_FLOAT, FS, 4, fr, NS, &err),
                     TD_OK);
    snprintf(cmd, sizeof cmd, "%s phase --keyphasor '%s:4' '%s:1' '%s:2' '%s:3' --json '%s'",
             td_test_bin("diagnose"), wav, wav, wav, wav, out);
    char *so = NULL, *se = NULL;
    int rc = td_test_run(cmd, &so, &se);
    assert_int_equal(rc, 0);
    char *js = td_test_slurp(out, NULL);
    assert_non_null(js);
    assert_non_null(strstr(js, "\"speed_source\": \"keyphasor\""));
    /* The second channel's 1X: relative phase 180 degrees, keyphasor 210. */
    const char *c2 = strstr(js, ":2\"");
    assert_non_null(c2);
    const char *p = strstr(c2, "\"phase_deg\":");
    const char *q = strstr(c2, "\"keyphasor_phase_deg\":");
    assert_non_null(p);
    assert_non_null(q);
    double rel = strtod(p + strlen("\"phase_deg\":"), NULL);
    double abs_ = strtod(q + strlen("\"keyphasor_phase_deg\":"), NULL);
    assert_true(angdiff(rel, 180.0) <= PHASE_TOL_DEG);
    assert_true(angdiff(abs_, 210.0) <= PHASE_TOL_DEG);
    free(js), free(so), free(se);
    /* No speed and no keyphasor: a usage error, no output. */
    snprintf(cmd, sizeof cmd, "%s phase '%s:1' '%s:2' --json '%s/none.json'",
             td_test_bin("diagnose"), wav, wav, dir);
    rc = td_test_run(cmd, &so, &se);
    assert_int_equal(rc, 1);
    assert_non_null(strstr(se, "--speed-rpm"));
    free(so), free(se);
    snprintf(out, sizeof out, "%s/none.json", dir);
    assert_null(td_test_slurp(out, NULL));
    /* A missing file: the I/O exit status, naming it. */
    snprintf(cmd, sizeof cmd, "%s phase --speed-rpm 1482 '%s/missing.wav' '%s:2' --json -",
             td_test_bin("diagnose"), dir, wav);
    rc = td_test_run(cmd, &so, &se);
    assert_int_equal(rc, 3);
    assert_non_null(strstr(se, "missing.wav"));
    free(so), free(se);
    free(fr);
    free_signals(x, kp);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cross_matches_welch),
        cmocka_unit_test(test_cross_matches_scipy),
        cmocka_unit_test(test_phase_relative_and_keyphasor),
        cmocka_unit_test(test_phase_two_pulses_per_rev),
        cmocka_unit_test(test_phase_error_matches_prediction),
        cmocka_unit_test(test_phase_not_meaningful),
        cmocka_unit_test(test_phase_errors),
        cmocka_unit_test_setup_teardown(test_phase_cli, td_test_scratch_setup, td_test_scratch_teardown),
    };
    return td_test_main("phase", tests, sizeof tests / sizeof tests[0]);
}
