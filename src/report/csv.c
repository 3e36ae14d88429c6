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
                   ? td_error_set(err, TD_EIO, "standard output: write failed")
                   : TD_OK;
    if (bad) {
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: write failed", path);
    }
    return td_ofile_commit(of, err);
}

/* A CSV field of a value that may be missing: empty when not finite. */
static int csv_real(FILE *f, double v)
{
    return isfinite(v) ? fprintf(f, ",%.9g", v) : fprintf(f, ",");
}

/* A probe name in a CSV field: quoted when it holds a comma or a quote. */
static int csv_name(FILE *f, const char *s)
{
    if (strpbrk(s, ",\"\n\r") == NULL)
        return fprintf(f, "%s", s);
    if (fputc('"', f) == EOF)
        return -1;
    for (; *s; s++)
        if ((*s == '"' && fputc('"', f) == EOF) || fputc(*s, f) == EOF)
            return -1;
    return fputc('"', f) == EOF ? -1 : 1;
}

td_status td_report_write_unbalance_csv(const td_unbalance_result *r, const char *path,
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
    int bad = fprintf(f, "probe,speed_rpm,y_amplitude_m,y_phase_deg,z_amplitude_m,z_phase_deg,"
                         "major_semi_axis_m,minor_semi_axis_m,major_angle_deg,whirl\n") < 0;
    for (size_t p = 0; p < r->nprobes && !bad; p++)
        for (size_t s = 0; s < r->nspeeds && !bad; s++) {
            const td_unbalance_point *pt = &r->probes[p].points[s];
            td_unbalance_ellipse e;
            td_unbalance_ellipse_of(pt, &e);
            bad = csv_name(f, r->probes[p].name) < 0 ||
                  csv_real(f, td_rad_s_to_rpm(pt->speed_rad_s)) < 0;
            for (int d = 0; d < 2 && !bad; d++)
                bad = csv_real(f, td_unbalance_amplitude_m(pt, d)) < 0 ||
                      csv_real(f, TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(pt, d)) < 0;
            if (!bad)
                bad = csv_real(f, e.major_m) < 0 || csv_real(f, e.minor_m) < 0 ||
                      csv_real(f, TD_DEG_PER_RAD * e.major_angle_rad) < 0 ||
                      fprintf(f, ",%s\n",
                              !(e.major_m > 0.0) ? "none"
                              : e.whirl > 0      ? "forward"
                              : e.whirl < 0      ? "backward"
                                                 : "straight") < 0;
        }
    if (!bad)
        bad = fprintf(f, "\nprobe,speed_rpm,amplitude_m,phase_deg,half_power_low_rpm,"
                         "half_power_high_rpm,amplification_factor,separation_margin_pct,"
                         "required_margin_pct,meets_api,side\n") < 0;
    for (size_t p = 0; p < r->nprobes && !bad; p++)
        for (size_t k = 0; k < r->probes[p].npeaks && !bad; k++) {
            const td_unbalance_peak *pk = &r->probes[p].peaks[k];
            const char *side = pk->margin.side == TD_API684_BELOW   ? "below_operating_speed"
                               : pk->margin.side == TD_API684_ABOVE ? "above_operating_speed"
                               : pk->margin.side == TD_API684_INSIDE
                                   ? "within_operating_speed"
                                   : "no_operating_speed";
            bad = csv_name(f, r->probes[p].name) < 0 ||
                  csv_real(f, td_rad_s_to_rpm(pk->speed_rad_s)) < 0 ||
                  csv_real(f, pk->amplitude_m) < 0 ||
                  csv_real(f, TD_DEG_PER_RAD * pk->phase_lag_rad) < 0 ||
                  csv_real(f, td_rad_s_to_rpm(pk->half_power_lo_rad_s)) < 0 ||
                  csv_real(f, td_rad_s_to_rpm(pk->half_power_hi_rad_s)) < 0 ||
                  csv_real(f, pk->amplification_factor) < 0 ||
                  csv_real(f, pk->margin.separation_margin_pct) < 0 ||
                  csv_real(f, pk->margin.required_margin_pct) < 0 ||
                  fprintf(f, ",%s,%s\n",
                          pk->margin.meets < 0 ? "" : pk->margin.meets ? "true" : "false",
                          side) < 0;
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
