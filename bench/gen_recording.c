/* Writes the benchmark recording: a float WAV of a bearing-housing-like
 * signal (mesh tone family near 4 kHz, a 1X line and white noise) of a given
 * length, streamed in blocks so the generator's memory is flat too.
 * usage: gen_recording OUT.wav SECONDS [RATE_HZ [SEED]]
 * (SEED: another noise, so other bytes: bench_watch.sh needs recordings
 * that are not copies of each other.) */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "turbodiag/io.h"

#define BLOCK 8192

static uint64_t state = 12345;
static double uniform01(void)
{
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: gen_recording OUT.wav SECONDS [RATE_HZ [SEED]]\n");
        return 1;
    }
    double seconds = atof(argv[2]);
    double fs = argc > 3 ? atof(argv[3]) : 51200.0;
    if (argc > 4)
        state = strtoull(argv[4], NULL, 10);
    const double two_pi = 6.283185307179586;
    td_error err;
    td_io_wavout *w = td_io_wavout_open(argv[1], fs, 1, &err);
    if (w == NULL) {
        fprintf(stderr, "gen_recording: %s\n", err.msg);
        return 1;
    }
    size_t frames = (size_t)(seconds * fs);
    double block[BLOCK];
    for (size_t done = 0; done < frames; done += BLOCK) {
        size_t n = frames - done < BLOCK ? frames - done : BLOCK;
        for (size_t i = 0; i < n; i++) {
            double t = (double)(done + i) / fs;
            double u = uniform01(), v = uniform01();
            block[i] = 0.5 * sin(two_pi * 50.0 * t) + 2.0 * sin(two_pi * 4000.0 * t) +
                       0.7 * sin(two_pi * 3950.0 * t) + 0.7 * sin(two_pi * 4050.0 * t) +
                       0.2 * sqrt(-2.0 * log(u)) * cos(two_pi * v);
        }
        if (td_io_wavout_write(w, block, n, &err) != TD_OK) {
            fprintf(stderr, "gen_recording: %s\n", err.msg);
            td_io_wavout_abort(w);
            return 1;
        }
    }
    if (td_io_wavout_commit(w, &err) != TD_OK) {
        fprintf(stderr, "gen_recording: %s\n", err.msg);
        return 1;
    }
    return 0;
}
