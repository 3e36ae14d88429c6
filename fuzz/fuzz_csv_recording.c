/*
 * libFuzzer target: CSV recordings (td_io_recording_open / td_io_recording_read
 * on a ".csv" file), once with the sample rate taken from the time stamps
 * and once with a rate given, which takes the other branches of the probe
 * (headerless first column tested for time, stamps not checked).
 */
#include "fuzz_common.h"

#include <math.h>

#include "turbodiag/io.h"

/* Samples read per call: small, so that block boundaries are crossed. */
#define FUZZ_READ_CHUNK 97

/* A rate given on the command line in the second pass. */
#define FUZZ_GIVEN_RATE_HZ 1000.0

static void run(const char *path, const td_io_recording_opts *opts, size_t size)
{
    td_error err;
    td_error_clear(&err);
    td_io_recording *r = td_io_recording_open(path, opts, &err);
    if (r == NULL) {
        fuzz_check_error(&err, path);
        return;
    }
    const td_io_recording_info *info = td_io_recording_get_info(r);
    if (!(info->sample_rate_hz > 0) || !isfinite(info->sample_rate_hz) || info->channels < 1)
        abort();
    double x[FUZZ_READ_CHUNK];
    size_t total = 0, n;
    while ((n = td_io_recording_read(r, x, FUZZ_READ_CHUNK, &err)) > 0) {
        for (size_t i = 0; i < n; i++)
            if (!isfinite(x[i]))
                abort();
        total += n;
        /* Every CSV sample is a row, and a row takes at least one byte.
         * (Content that libsndfile recognises is read as audio even from a
         * .csv name, and compressed audio may expand.) */
        if (total > size && strcmp(info->format, "CSV") == 0)
            abort();
    }
    if (err.code != TD_OK)
        fuzz_check_error(&err, path);
    td_io_recording_close(r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_write_input("td-fuzz-csv", ".csv", data, size);
    td_io_recording_opts opts = {0};
    run(path, &opts, size);
    opts.rate_hz = FUZZ_GIVEN_RATE_HZ;
    opts.channel = 2;
    run(path, &opts, size);
    return 0;
}
