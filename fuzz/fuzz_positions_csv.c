/*
 * libFuzzer target: the shaft-position CSV reader
 * (td_positions_read_csv), then the analysis of what it read, since the
 * analysis is what consumes the reader's output.
 */
#include "fuzz_common.h"

#include <math.h>

#include "turbodiag/positions.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_write_input("td-fuzz-pos", ".csv", data, size);
    td_error err;
    td_error_clear(&err);
    td_positions *p = td_positions_read_csv(path, &err);
    if (p == NULL) {
        fuzz_check_error(&err, path);
        return 0;
    }
    if (p->nreadings == 0 || p->nbearings == 0 || p->nbearings > TD_POSITIONS_MAX_BEARINGS)
        abort();
    for (size_t i = 0; i < p->nreadings; i++) {
        const td_positions_reading *r = &p->readings[i];
        if (!isfinite(r->t_s) || !isfinite(r->x_m) || !isfinite(r->y_m) ||
            r->bearing >= p->nbearings)
            abort();
    }
    td_positions_config cfg;
    td_positions_config_default(&cfg);
    td_positions_result *res = malloc(sizeof *res);
    if (res == NULL)
        abort();
    td_error_clear(&err);
    if (td_positions_analyze(&cfg, p, res, &err) != TD_OK && err.msg[0] == '\0')
        abort();
    free(res);
    td_positions_free(p);
    return 0;
}
