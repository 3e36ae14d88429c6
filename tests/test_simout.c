/* Simulation outputs: the anti-alias resampler keeps what is below the
 * output band, rejects what would alias, starts without ringing on a static
 * offset, is aligned in time, and the files appear only on commit; the
 * sensor noise has the asked r.m.s., a flat spectrum, is reproducible,
 * independent between channels and absent when zero. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/io.h"
#include "turbodiag/simout.h"
#include "turbodiag/spectrum.h"

#define TWO_PI 6.283185307179586
#define FS_IN 100000.0
#define FS_OUT 51200.0

/* Push n frames of f(t) (one channel) and read the WAV back. */
static double *run(const char *dir, double (*f)(double t), size_t n, size_t *nout)
{
    td_simout_channel ch = {.name = "s", .unit = "m_s2"};
    td_error err;
    td_simout *so = td_simout_open(dir, &ch, 1, FS_IN, FS_OUT, &err);
    assert_non_null(so);
    double block[1000];
    for (size_t done = 0; done < n; done += 1000) {
        size_t k = n - done < 1000 ? n - done : 1000;
        for (size_t i = 0; i < k; i++)
            block[i] = f((double)(done + i) / FS_IN);
        assert_int_equal(td_simout_push(so, block, k, &err), TD_OK);
    }
    size_t frames = 0;
    assert_int_equal(td_simout_commit(so, &frames, &err), TD_OK);
    char path[4200];
    snprintf(path, sizeof path, "%s/s.wav", dir);
    td_io_recording *r = td_io_recording_open(path, NULL, &err);
    assert_non_null(r);
    double *y = malloc((frames + 1) * sizeof *y);
    size_t got = td_io_recording_read(r, y, frames + 1, &err);
    td_io_recording_close(r);
    assert_int_equal(got, frames);
    *nout = frames;
    return y;
}

/* Least-squares amplitude and phase of a sine of frequency f in y. */
static void fit(const double *y, size_t n, double fs, double f, double *amp, double *phase)
{
    double cc = 0, ss = 0, cs = 0, yc = 0, ys = 0;
    for (size_t i = 0; i < n; i++) {
        double c = cos(TWO_PI * f * (double)i / fs), s = sin(TWO_PI * f * (double)i / fs);
        cc += c * c;
        ss += s * s;
        cs += c * s;
        yc += y[i] * c;
        ys += y[i] * s;
    }
    double det = cc * ss - cs * cs;
    double a = (yc * ss - ys * cs) / det, b = (ys * cc - yc * cs) / det;
    *amp = hypot(a, b);
    *phase = atan2(-b, a);
}

static double tone_4k(double t) { return 2.0 * cos(TWO_PI * 4000.0 * t + 0.3); }
static double tone_40k(double t) { return 2.0 * cos(TWO_PI * 40000.0 * t); }
static double offset(double t) { return -1.6e-4 + 0.0 * t; }

/* A 4 kHz tone (the mesh band) passes with its amplitude within 0.1 % and
 * its phase within 1e-3 rad: the output is aligned with the input's time. */
static void passband_amplitude_and_alignment(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    size_t n;
    double *y = run(dir, tone_4k, 100000, &n);
    /* 1 s in, 51200 frames out. */
    assert_int_equal(n, 51200);
    double amp, ph;
    /* Skip the last 2 ms where the converter's end is flushed. */
    fit(y, n - 100, FS_OUT, 4000.0, &amp, &ph);
    td_assert_rel(amp, 2.0, 1e-3);
    td_assert_near(ph, 0.3, 1e-3);
    free(y);
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

/* A 40 kHz tone, above the output Nyquist frequency, would alias to
 * 11.2 kHz: the filter takes it down by more than 90 dB. */
static void alias_is_rejected(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    size_t n;
    double *y = run(dir, tone_40k, 100000, &n);
    double rms = 0;
    for (size_t i = 1000; i < n - 1000; i++)
        rms += y[i] * y[i];
    rms = sqrt(rms / (double)(n - 2000));
    assert_true(rms < 2.0 / sqrt(2.0) * pow(10.0, -90.0 / 20.0));
    free(y);
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

/* A static offset (a journal's sag) comes out constant from the first
 * frame: the converter was primed with it and does not ring. */
static void static_offset_does_not_ring(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    size_t n;
    double *y = run(dir, offset, 20000, &n);
    for (size_t i = 0; i < n - 200; i++)
        td_assert_near(y[i], -1.6e-4, 1.6e-4 * 1e-5);
    free(y);
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

/* Nothing is in the folder before commit, nothing after abort; commit
 * brings the WAV and the CSV with its header. */
static void files_appear_only_on_commit(void **state)
{
    (void)state;
    const char *dir0 = td_test_tmpdir();
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", dir0);
    td_simout_channel ch[2] = {{.name = "B2 vertical", .unit = "m_s2"},
                               {.name = "J2-y", .unit = "m"}};
    td_error err;
    td_simout *so = td_simout_open(dir, ch, 2, FS_IN, FS_OUT, &err);
    assert_non_null(so);
    double fr[2] = {1.0, 2.0};
    for (int i = 0; i < 5000; i++)
        assert_int_equal(td_simout_push(so, fr, 1, &err), TD_OK);
    td_simout_abort(so);
    assert_int_equal(td_test_count_files(dir), 0);

    so = td_simout_open(dir, ch, 2, FS_IN, FS_OUT, &err);
    for (int i = 0; i < 5000; i++)
        assert_int_equal(td_simout_push(so, fr, 1, &err), TD_OK);
    /* A non-finite value is refused with its frame and channel. */
    double bad[2] = {1.0, NAN};
    assert_int_equal(td_simout_push(so, bad, 1, &err), TD_ERANGE);
    assert_non_null(strstr(err.msg, "channel 2"));
    /* Before commit only temporaries exist, under other names. */
    char path[4300];
    snprintf(path, sizeof path, "%s/sensors.csv", dir);
    assert_int_equal(access(path, F_OK), -1);
    size_t frames = 0;
    assert_int_equal(td_simout_commit(so, &frames, &err), TD_OK);
    assert_int_equal(frames, 2560);
    assert_int_equal(td_test_count_files(dir), 3);
    char *csv = td_test_slurp(path, NULL);
    assert_non_null(csv);
    assert_memory_equal(csv, "time_s,B2 vertical_m_s2,J2-y_m\n", 31);
    free(csv);
    snprintf(path, sizeof path, "%s/B2 vertical.wav", dir);
    assert_int_equal(access(path, R_OK), 0);
    snprintf(path, sizeof path, "%s/J2-y.wav", dir);
    assert_int_equal(access(path, R_OK), 0);
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

static void invalid_rates_are_refused(void **state)
{
    (void)state;
    td_simout_channel ch = {.name = "s", .unit = "m"};
    td_error err;
    assert_null(td_simout_open("/tmp", &ch, 1, 1000.0, 2000.0, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_null(td_simout_open("/tmp", &ch, 0, 1000.0, 500.0, &err));
    assert_null(td_simout_open("/no/such/dir", &ch, 1, 1000.0, 500.0, &err));
    assert_int_equal(err.code, TD_EIO);
}


/* ---- sensor noise ---------------------------------------------------------- */

/* Output frames of 1 s in (FS_IN frames) at FS_OUT. */
#define NOISE_FRAMES 51200
#define NOISE_IN 100000

/* Push NOISE_IN frames of nch channels, channel c carrying tone_amp[c] *
 * cos(2 pi 4 kHz t), and read every WAV back into y[c] (NOISE_FRAMES). */
static void run_noise(const char *dir, const td_simout_channel *ch, size_t nch,
                      const double *tone_amp, double **y)
{
    td_error err;
    td_simout *so = td_simout_open(dir, ch, nch, FS_IN, FS_OUT, &err);
    if (so == NULL)
        fail_msg("%s", err.msg);
    double *block = malloc(1000 * nch * sizeof *block);
    assert_non_null(block);
    for (size_t done = 0; done < NOISE_IN; done += 1000) {
        for (size_t i = 0; i < 1000; i++)
            for (size_t c = 0; c < nch; c++)
                block[i * nch + c] =
                    tone_amp[c] * cos(TWO_PI * 4000.0 * (double)(done + i) / FS_IN);
        assert_int_equal(td_simout_push(so, block, 1000, &err), TD_OK);
    }
    free(block);
    size_t frames = 0;
    assert_int_equal(td_simout_commit(so, &frames, &err), TD_OK);
    assert_int_equal(frames, NOISE_FRAMES);
    for (size_t c = 0; c < nch; c++) {
        char path[4300];
        snprintf(path, sizeof path, "%s/%s.wav", dir, ch[c].name);
        td_io_recording *r = td_io_recording_open(path, NULL, &err);
        assert_non_null(r);
        y[c] = malloc((NOISE_FRAMES + 1) * sizeof *y[c]);
        assert_non_null(y[c]);
        assert_int_equal(td_io_recording_read(r, y[c], NOISE_FRAMES + 1, &err), NOISE_FRAMES);
        td_io_recording_close(r);
    }
}

static void rm_dir(const char *dir)
{
    char cmd[4300];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

/* Noise alone (zero signal): over 51200 frames its r.m.s. is the asked
 * 2e-3 within 2 % (the estimate's own scatter is 1/sqrt(2 N) = 0.3 %), its
 * mean is within 4 standard errors of 0, and its Welch PSD (Hann, 1024
 * points, 50 Hz bins, 99 averages) is flat: each of 16 equal bands from
 * 100 Hz to the Nyquist frequency holds the white level rms^2 / (fs/2)
 * within 10 % (each band averages about 3000 bin-segments: 2 % scatter). */
static void noise_has_its_rms_and_a_flat_spectrum(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    const double rms_want = 2e-3;
    td_simout_channel ch = {.name = "n", .unit = "m_s2", .noise_rms_si = rms_want,
                            .noise_seed = 12345};
    double zero = 0.0, *y = NULL;
    run_noise(dir, &ch, 1, &zero, &y);
    double sum = 0, sum2 = 0;
    for (size_t i = 0; i < NOISE_FRAMES; i++) {
        sum += y[i];
        sum2 += y[i] * y[i];
    }
    double mean = sum / NOISE_FRAMES, rms = sqrt(sum2 / NOISE_FRAMES);
    td_assert_rel(rms, rms_want, 0.02);
    td_assert_near(mean, 0.0, 4.0 * rms_want / sqrt((double)NOISE_FRAMES));

    td_spectrum_welch_config cfg;
    td_spectrum_welch_config_init(&cfg, FS_OUT, 1024);
    td_error err;
    td_spectrum_welch *w = td_spectrum_welch_alloc(&cfg, &err);
    assert_non_null(w);
    assert_int_equal(td_spectrum_welch_push(w, y, NOISE_FRAMES, &err), TD_OK);
    size_t bins = td_spectrum_welch_bins(w);
    double *psd = malloc(bins * sizeof *psd);
    assert_non_null(psd);
    assert_int_equal(td_spectrum_welch_psd(w, psd, &err), TD_OK);
    double df = td_spectrum_welch_resolution_hz(w), level = rms_want * rms_want / (FS_OUT / 2.0);
    const double lo0 = 100.0, width = (FS_OUT / 2.0 - lo0) / 16.0;
    for (int b = 0; b < 16; b++) {
        double lo = lo0 + b * width, hi = lo + width;
        double p = td_spectrum_band_power(psd, bins, df, lo, hi);
        td_assert_rel(p / (hi - lo), level, 0.10);
    }
    /* The whole band holds the whole variance. */
    td_assert_rel(td_spectrum_band_rms(psd, bins, df, 0.0, FS_OUT / 2.0), rms_want, 0.03);
    td_spectrum_welch_free(w);
    free(psd);
    free(y);
    rm_dir(dir);
}

/* The same seed draws the same noise, sample for sample; another seed
 * draws other noise. */
static void noise_is_reproducible(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    double zero[2] = {0.0, 0.0}, *a[2], *b[2];
    td_simout_channel ch[2] = {
        {.name = "a", .unit = "m", .noise_rms_si = 1e-7, .noise_seed = 7},
        {.name = "b", .unit = "m", .noise_rms_si = 1e-7, .noise_seed = 8},
    };
    run_noise(dir, ch, 2, zero, a);
    ch[1].noise_seed = 7; /* b now draws what a drew */
    run_noise(dir, ch, 2, zero, b);
    assert_memory_equal(a[0], b[0], NOISE_FRAMES * sizeof *a[0]);
    assert_memory_equal(a[0], b[1], NOISE_FRAMES * sizeof *a[0]);
    size_t same = 0;
    for (size_t i = 0; i < NOISE_FRAMES; i++)
        same += a[0][i] == a[1][i];
    assert_true(same < 10); /* seeds 7 and 8: other noise */
    for (int c = 0; c < 2; c++) {
        free(a[c]);
        free(b[c]);
    }
    rm_dir(dir);
}

/* Two channels with neighbouring seeds (as bin/simulate gives sensors i
 * and i + 1) carry independent noise: their correlation coefficient over
 * 51200 frames is within 4 standard errors (4 / sqrt(N) = 0.018) of 0, and
 * so are the lag-1 autocorrelations (white).  The noise rides on a 4 kHz
 * tone in channel 1 without changing the tone's amplitude (0.5 %). */
static void noise_is_independent_between_channels(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    double amp[2] = {0.0, 1e-2}, *y[2];
    td_simout_channel ch[2] = {
        {.name = "a", .unit = "m_s2", .noise_rms_si = 1e-3, .noise_seed = 41},
        {.name = "b", .unit = "m_s2", .noise_rms_si = 1e-3, .noise_seed = 42},
    };
    run_noise(dir, ch, 2, amp, y);
    /* Channel b's noise: b minus its tone (fitted). */
    double tamp, tph;
    fit(y[1], NOISE_FRAMES, FS_OUT, 4000.0, &tamp, &tph);
    td_assert_rel(tamp, 1e-2, 0.005);
    double *nb = malloc(NOISE_FRAMES * sizeof *nb);
    assert_non_null(nb);
    for (size_t i = 0; i < NOISE_FRAMES; i++)
        nb[i] = y[1][i] - tamp * cos(TWO_PI * 4000.0 * (double)i / FS_OUT + tph);
    double saa = 0, sbb = 0, sab = 0, a1 = 0, b1 = 0;
    for (size_t i = 0; i < NOISE_FRAMES; i++) {
        saa += y[0][i] * y[0][i];
        sbb += nb[i] * nb[i];
        sab += y[0][i] * nb[i];
        if (i > 0) {
            a1 += y[0][i] * y[0][i - 1];
            b1 += nb[i] * nb[i - 1];
        }
    }
    double tol = 4.0 / sqrt((double)NOISE_FRAMES);
    td_assert_near(sab / sqrt(saa * sbb), 0.0, tol);
    td_assert_near(a1 / saa, 0.0, tol);
    td_assert_near(b1 / sbb, 0.0, tol);
    td_assert_rel(sqrt(sbb / NOISE_FRAMES), 1e-3, 0.02);
    free(nb);
    free(y[0]);
    free(y[1]);
    rm_dir(dir);
}

/* A channel with noise 0 is bit-identical to one without the noise
 * fields, whatever the other channels do. */
static void zero_noise_is_bit_identical(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    double amp[2] = {3e-2, 1e-2}, *plain[2], *mixed[2];
    td_simout_channel ch0[2] = {{.name = "a", .unit = "m_s2"}, {.name = "b", .unit = "m_s2"}};
    run_noise(dir, ch0, 2, amp, plain);
    td_simout_channel ch1[2] = {
        {.name = "a", .unit = "m_s2", .noise_rms_si = 0.0, .noise_seed = 99},
        {.name = "b", .unit = "m_s2", .noise_rms_si = 1e-3, .noise_seed = 100},
    };
    run_noise(dir, ch1, 2, amp, mixed);
    assert_memory_equal(plain[0], mixed[0], NOISE_FRAMES * sizeof *plain[0]);
    size_t same = 0;
    for (size_t i = 0; i < NOISE_FRAMES; i++)
        same += plain[1][i] == mixed[1][i];
    assert_true(same < 10); /* the noisy channel did change */
    for (int c = 0; c < 2; c++) {
        free(plain[c]);
        free(mixed[c]);
    }
    rm_dir(dir);
}

/* A negative or non-finite noise r.m.s. is refused, naming the sensor. */
static void bad_noise_is_refused(void **state)
{
    (void)state;
    td_error err;
    td_simout_channel ch = {.name = "B2-vertical", .unit = "m_s2", .noise_rms_si = -1e-3};
    assert_null(td_simout_open("/tmp", &ch, 1, FS_IN, FS_OUT, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "sensor B2-vertical noise r.m.s. must be finite and >= 0 "
                                    "(got -0.001)"));
    ch.noise_rms_si = INFINITY;
    assert_null(td_simout_open("/tmp", &ch, 1, FS_IN, FS_OUT, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "(got inf)"));
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(passband_amplitude_and_alignment),
    cmocka_unit_test(alias_is_rejected),
    cmocka_unit_test(static_offset_does_not_ring),
    cmocka_unit_test(files_appear_only_on_commit),
    cmocka_unit_test(invalid_rates_are_refused),
    cmocka_unit_test(noise_has_its_rms_and_a_flat_spectrum),
    cmocka_unit_test(noise_is_reproducible),
    cmocka_unit_test(noise_is_independent_between_channels),
    cmocka_unit_test(zero_noise_is_bit_identical),
    cmocka_unit_test(bad_noise_is_refused),
};

TD_TEST_MAIN("simout", tests)
