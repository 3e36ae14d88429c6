/*
 * libFuzzer target: the recording path through libsndfile
 * (td_io_recording_open / td_io_recording_read on arbitrary bytes in a ".wav"
 * file: libsndfile detects the container from the content, so WAV, RF64,
 * W64, FLAC, AIFF and the rest are all reached; what it does not recognise
 * and looks like text goes to the CSV reader).  What is tested is our
 * handling of what libsndfile returns: header claims, frame counts,
 * channels, sample rates, NaN samples and truncation.
 */
#include "fuzz_common.h"

#include <math.h>

#include "turbodiag/io.h"

/* Samples read per call. */
#define FUZZ_READ_CHUNK 4096

/* Compressed formats can expand a few kilobytes into millions of samples
 * legitimately; the target stops there (this is not a hang). */
#define FUZZ_MAX_SAMPLES ((size_t)1 << 20)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_write_input("td-fuzz-audio", ".wav", data, size);
    td_error err;
    td_error_clear(&err);
    td_io_recording *r = td_io_recording_open(path, NULL, &err);
    if (r == NULL) {
        fuzz_check_error(&err, path);
        return 0;
    }
    const td_io_recording_info *info = td_io_recording_get_info(r);
    if (!(info->sample_rate_hz > 0) || !isfinite(info->sample_rate_hz) || info->channels < 1 ||
        info->channel < 1 || info->channel > info->channels)
        abort();
    static double x[FUZZ_READ_CHUNK];
    size_t total = 0, n;
    while (total < FUZZ_MAX_SAMPLES && (n = td_io_recording_read(r, x, FUZZ_READ_CHUNK, &err)) > 0) {
        for (size_t i = 0; i < n; i++)
            if (!isfinite(x[i]))
                abort();
        total += n;
    }
    /* After an error the samples of the failed call are counted but not
     * delivered, so the clip count is checked on clean reads only. */
    if (err.code != TD_OK)
        fuzz_check_error(&err, path);
    else if (td_io_recording_clipped(r) > total)
        abort();
    td_io_recording_close(r);
    return 0;
}
