/* The spectrum as CSV, one line per frequency bin. */
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "turbodiag/report.h"

td_status td_report_write_spectrum_csv(const td_analysis_result *r, const char *path,
                                       td_error *err)
{
    td_ofile *of = td_ofile_open(path, err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    FILE *f = td_ofile_stream(of);
    int bad = fprintf(f, "freq_hz,psd_m2_s4_hz,rms_m_s2\n") < 0;
    for (size_t k = 0; k < r->bins && !bad; k++)
        bad = fprintf(f, "%.6f,%.9e,%.9e\n", (double)k * r->resolution_hz, r->psd[k], r->rms[k]) < 0;
    if (bad) {
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: write failed", path);
    }
    return td_ofile_commit(of, err);
}

td_status td_report_write_campbell_csv(const double *speeds_rpm, size_t nspeeds, size_t nmodes,
                                       const td_report_mode *table, const size_t *counts,
                                       const td_report_critical *crit, size_t ncrit,
                                       const char *path, td_error *err)
{
    int to_stdout = path == NULL || strcmp(path, "-") == 0;
    td_ofile *of = NULL;
    FILE *f = stdout;
    if (!to_stdout) {
        of = td_ofile_open(path, err);
        if (of == NULL)
            return err != NULL ? err->code : TD_EIO;
        f = td_ofile_stream(of);
    }
    int bad = fprintf(f, "speed_rpm,mode,freq_hz,damping_ratio,whirl,type\n") < 0;
    for (size_t s = 0; s < nspeeds && !bad; s++)
        for (size_t k = 0; k < counts[s] && k < nmodes && !bad; k++) {
            const td_report_mode *m = &table[s * nmodes + k];
            bad = fprintf(f, "%.6g,%zu,%.6f,%.6f,%s,%s\n", speeds_rpm[s], k + 1, m->freq_hz,
                          m->damping_ratio, m->whirl, m->type) < 0;
        }
    if (!bad)
        bad = fprintf(f, "\ncritical_speed_rpm,crossing,order\n") < 0;
    for (size_t i = 0; i < ncrit && !bad; i++)
        bad = fprintf(f, "%.3f,%zu,%gX\n", crit[i].speed_rpm, crit[i].crossing,
                      crit[i].order) < 0;
    if (to_stdout)
        return (bad || fflush(stdout) != 0)
                   ? td_error_set(err, TD_EIO, "standard output: write failed: %s",
                                  strerror(errno))
                   : TD_OK;
    if (bad) {
        int e = errno; /* the reason, before abort's calls change it */
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: write failed: %s", path, strerror(e));
    }
    return td_ofile_commit(of, err);
}
