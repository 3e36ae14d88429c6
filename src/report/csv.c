/* The spectrum as CSV, one line per frequency bin. */
#include <math.h>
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

/* A value with `digits` decimals, or an empty field when it is not
 * defined. */
static int put_num(FILE *f, int digits, double v)
{
    return isfinite(v) ? fprintf(f, "%.*f", digits, v) : 0;
}

td_status td_report_write_campbell_csv(const td_report_campbell *c, const char *path,
                                       td_error *err)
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
    int bad = fprintf(f, "speed_rpm,mode,freq_hz,damping_ratio,log_dec,whirl,forward_share,type,"
                         "mac\n") < 0;
    for (size_t s = 0; s < c->nspeeds && !bad; s++)
        for (size_t k = 0; k < c->ntracks && !bad; k++) {
            const td_report_mode *m = &c->table[s * c->ntracks + k];
            if (!isfinite(m->freq_hz))
                continue;
            bad = fprintf(f, "%.6g,%zu,%.6f,%.6f,%.6f,%s,", c->speeds_rpm[s], m->id, m->freq_hz,
                          m->damping_ratio, m->log_dec, m->whirl) < 0 ||
                  put_num(f, 4, m->forward_share) < 0 || fprintf(f, ",%s,", m->type) < 0 ||
                  put_num(f, 6, m->mac) < 0 || fputc('\n', f) == EOF;
        }
    if (!bad)
        bad = fprintf(f, "\ncritical_speed_rpm,order,mode,freq_hz,whirl,forward_share,type,"
                         "damping_ratio,log_dec\n") < 0;
    for (size_t i = 0; i < c->ncrit && !bad; i++) {
        const td_report_critical *x = &c->crit[i];
        bad = fprintf(f, "%.3f,%gX,%zu,%.6f,%s,", x->speed_rpm, x->order, x->mode.id,
                      x->mode.freq_hz, x->mode.whirl) < 0 ||
              put_num(f, 4, x->mode.forward_share) < 0 ||
              fprintf(f, ",%s,%.6f,%.6f\n", x->mode.type, x->mode.damping_ratio,
                      x->mode.log_dec) < 0;
    }
    if (!bad)
        bad = fprintf(f, "\nonset_speed_rpm,mode,freq_hz,whirl,forward_share,type,bracket_lo_rpm,"
                         "bracket_hi_rpm,method\n") < 0;
    for (size_t i = 0; i < c->nonsets && !bad; i++) {
        const td_report_onset *o = &c->onsets[i];
        bad = fprintf(f, "%.3f,%zu,%.6f,%s,", o->speed_rpm, o->mode.id, o->mode.freq_hz,
                      o->mode.whirl) < 0 ||
              put_num(f, 4, o->mode.forward_share) < 0 ||
              fprintf(f, ",%s,%.3f,%.3f,%s\n", o->mode.type, o->bracket_lo_rpm,
                      o->bracket_hi_rpm, o->method) < 0;
    }
    if (to_stdout)
        return (bad || fflush(stdout) != 0)
                   ? td_error_set(err, TD_EIO, "standard output: write failed")
                   : TD_OK;
    if (bad) {
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: write failed", path);
    }
    return td_ofile_commit(of, err);
}
