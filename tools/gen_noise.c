/* Writes a noise-only recording for the labelled evaluation (make eval,
 * docs/evaluation.md): Gaussian noise of one colour at an exact r.m.s., as
 * a 32-bit float WAV in m/s^2 (read back with diagnose --scale 1).
 *
 * usage: gen_noise OUT.wav white|pink|brown RMS_M_S2 SECONDS RATE_HZ SEED
 *
 * - white: independent standard normal samples (flat PSD).
 * - pink: the Voss-McCartney construction, the sum of 16 white rows where
 *   row k is redrawn every 2^k samples, plus one row redrawn every sample;
 *   its PSD falls as 1/f within about +-1 dB from rate/2^17 to rate/2.
 * - brown: white noise through the leaky integrator
 *   y[n] = a y[n-1] + w[n], a = exp(-2 pi 1 Hz / rate): 1/f^2 above 1 Hz,
 *   flat below, so the level does not wander without bound.
 * The whole record is made in memory (seconds x rate doubles: the eval uses
 * 2 s), its mean removed and scaled to the requested r.m.s. exactly, so
 * that "level" means the same for every colour.  The generator is
 * splitmix64 with Box-Muller, seeded with SEED: the same arguments give the
 * same file on every machine. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/io.h"

#define PINK_ROWS 16

typedef struct rng {
    uint64_t s;
} rng;

static double uniform01(rng *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

static double gauss(rng *r)
{
    double u = uniform01(r), v = uniform01(r);
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

static int parse_pos(const char *what, const char *s, double *v)
{
    char *end;
    *v = strtod(s, &end);
    if (end == s || *end != '\0' || !isfinite(*v) || *v <= 0.0) {
        fprintf(stderr, "gen_noise: %s must be a number > 0 (got \"%s\")\n", what, s);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: gen_noise OUT.wav white|pink|brown RMS_M_S2 SECONDS RATE_HZ "
                        "SEED\n");
        return 1;
    }
    const char *colour = argv[2];
    double rms, seconds, fs;
    if (parse_pos("RMS_M_S2", argv[3], &rms) || parse_pos("SECONDS", argv[4], &seconds) ||
        parse_pos("RATE_HZ", argv[5], &fs))
        return 1;
    char *end;
    unsigned long long seed = strtoull(argv[6], &end, 10);
    if (end == argv[6] || *end != '\0') {
        fprintf(stderr, "gen_noise: SEED must be a whole number (got \"%s\")\n", argv[6]);
        return 1;
    }
    int kind = strcmp(colour, "white") == 0   ? 0
               : strcmp(colour, "pink") == 0  ? 1
               : strcmp(colour, "brown") == 0 ? 2
                                              : -1;
    if (kind < 0) {
        fprintf(stderr, "gen_noise: colour must be white, pink or brown (got \"%s\")\n", colour);
        return 1;
    }
    size_t n = (size_t)llround(seconds * fs);
    if (n < 2) {
        fprintf(stderr, "gen_noise: %g s at %g Hz is fewer than 2 samples\n", seconds, fs);
        return 1;
    }
    double *x = malloc(n * sizeof *x);
    if (x == NULL) {
        fprintf(stderr, "gen_noise: out of memory for %zu samples\n", n);
        return 5;
    }
    rng r = {seed};
    double rows[PINK_ROWS] = {0}, a = exp(-6.283185307179586 * 1.0 / fs), y = 0.0;
    if (kind == 1)
        for (int k = 0; k < PINK_ROWS; k++)
            rows[k] = gauss(&r);
    for (size_t i = 0; i < n; i++) {
        if (kind == 0) {
            x[i] = gauss(&r);
        } else if (kind == 1) {
            /* Row k changes when bit k of the counter flips from 0 to 1,
             * i.e. at the lowest set bit of i + 1: one row per sample. */
            size_t c = i + 1;
            int k = 0;
            while (k < PINK_ROWS - 1 && (c & 1u) == 0) {
                c >>= 1;
                k++;
            }
            rows[k] = gauss(&r);
            double s = gauss(&r);
            for (int j = 0; j < PINK_ROWS; j++)
                s += rows[j];
            x[i] = s;
        } else {
            y = a * y + gauss(&r);
            x[i] = y;
        }
    }
    double mean = 0.0, ss = 0.0;
    for (size_t i = 0; i < n; i++)
        mean += x[i];
    mean /= (double)n;
    for (size_t i = 0; i < n; i++) {
        x[i] -= mean;
        ss += x[i] * x[i];
    }
    double g = rms / sqrt(ss / (double)n);
    for (size_t i = 0; i < n; i++)
        x[i] *= g;

    td_error err;
    td_io_wavout *w = td_io_wavout_open(argv[1], fs, 1, &err);
    if (w == NULL) {
        fprintf(stderr, "gen_noise: %s\n", err.msg);
        free(x);
        return td_error_exit_code(err.code);
    }
    if (td_io_wavout_write(w, x, n, &err) != TD_OK) {
        fprintf(stderr, "gen_noise: %s\n", err.msg);
        td_io_wavout_abort(w);
        free(x);
        return td_error_exit_code(err.code);
    }
    free(x);
    /* Commit frees w whatever happens. */
    if (td_io_wavout_commit(w, &err) != TD_OK) {
        fprintf(stderr, "gen_noise: %s\n", err.msg);
        return td_error_exit_code(err.code);
    }
    return 0;
}
