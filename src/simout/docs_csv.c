/* The CSV documents of a simulate run (turbodiag/simout.h): the Campbell
 * diagram and the unbalance response. */
#include "turbodiag/simout.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "turbodiag/units.h"

/* A value with `digits` decimals, or an empty field when it is not
 * defined. */
static int put_num(FILE *f, int digits, double v)
{
    return isfinite(v) ? fprintf(f, "%.*f", digits, v) : 0;
}

td_status td_simout_write_campbell_csv(const td_simout_campbell *c, const char *path,
                                       td_error *err)
{
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    FILE *f = td_ofile_stream(of);
    int bad = fprintf(f, "speed_rpm,mode,freq_hz,damping_ratio,log_dec,whirl,forward_share,type,"
                         "mac\n") < 0;
    for (size_t s = 0; s < c->nspeeds && !bad; s++)
        for (size_t k = 0; k < c->ntracks && !bad; k++) {
            const td_simout_mode *m = &c->table[s * c->ntracks + k];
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
        const td_simout_critical *x = &c->crit[i];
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
        const td_simout_onset *o = &c->onsets[i];
        bad = fprintf(f, "%.3f,%zu,%.6f,%s,", o->speed_rpm, o->mode.id, o->mode.freq_hz,
                      o->mode.whirl) < 0 ||
              put_num(f, 4, o->mode.forward_share) < 0 ||
              fprintf(f, ",%s,%.3f,%.3f,%s\n", o->mode.type, o->bracket_lo_rpm,
                      o->bracket_hi_rpm, o->method) < 0;
    }
    (void)bad; /* a failed write is reported by the commit, with its reason */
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

td_status td_simout_write_unbalance_csv(const td_unbalance_result *r, const char *path,
                                        td_error *err)
{
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    FILE *f = td_ofile_stream(of);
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
    (void)bad; /* a failed write is reported by the commit, with its reason */
    return td_ofile_commit(of, err);
}
