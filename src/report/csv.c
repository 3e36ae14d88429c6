/* The spectrum as CSV, one line per frequency bin. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "turbodiag/report.h"
#include "turbodiag/units.h"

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
    (void)bad; /* a failed write is reported by the commit, with its reason */
    return td_ofile_commit(of, err);
}

