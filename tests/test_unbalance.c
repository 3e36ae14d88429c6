/* Unbalance response (turbodiag/unbalance.h): the Jeffcott rotor of
 * fixtures/jeffcott.ini against its closed form, peaks located off the
 * grid, the API 684 separation-margin table, and each error path. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/machine.h"
#include "turbodiag/simulate.h"
#include "turbodiag/unbalance.h"
#include "turbodiag/units.h"

/* fixtures/jeffcott.ini: k = 2 x 2e6 N/m, c = 2 x cyy, disk 100 kg plus
 * the shaft (density 0.01 kg/m^3, 1 m of 1 m diameter), m e = 1e-3 kg m. */
#define JK_FIXTURE "fixtures/jeffcott.ini"
#define JK_K 4e6
#define JK_ME 1e-3
#define JK_DISK_KG 100.0
#define JK_PI 3.14159265358979323846

static double jk_mass(void)
{
    return JK_DISK_KG + 1.0 * JK_PI / 4.0 * 0.1 * 0.1 * 1.0;
}

/* Closed form: |x| = m e W^2 / sqrt((k - M W^2)^2 + (c W)^2), lag behind the
 * unbalance force atan2(c W, k - M W^2). */
static double jk_amp(double c, double w)
{
    double M = jk_mass(), re = JK_K - M * w * w, im = c * w;
    return JK_ME * w * w / sqrt(re * re + im * im);
}

static double jk_lag(double c, double w)
{
    return atan2(c * w, JK_K - jk_mass() * w * w);
}

static double jk_peak(double c)
{
    double wn = sqrt(JK_K / jk_mass()), zeta = c / (2.0 * sqrt(JK_K * jk_mass()));
    return wn / sqrt(1.0 - 2.0 * zeta * zeta);
}

/* Where the closed form falls to level between a (above) and b (below),
 * by bisection to machine precision. */
static double jk_cross(double c, double a, double b, double level)
{
    for (int i = 0; i < 200; i++) {
        double m = 0.5 * (a + b);
        if ((jk_amp(c, m) > level) == (jk_amp(c, a) > level))
            a = m;
        else
            b = m;
    }
    return 0.5 * (a + b);
}

static void jk_half_power(double c, double *w1, double *w2)
{
    double wp = jk_peak(c), level = jk_amp(c, wp) / sqrt(2.0);
    *w1 = jk_cross(c, wp, 0.5 * wp, level);
    *w2 = jk_cross(c, wp, 2.0 * wp, level);
}

static td_unbalance_result *jk_run(const char *set, double lo_rpm, double hi_rpm, size_t n)
{
    td_machine_override ovr[4];
    size_t novr = 0;
    char buf[4][128];
    if (set != NULL) {
        /* "C" sets cyy and czz of both bearings to C N s/m. */
        const char *keys[4] = {"bearing left.cyy_n_s_m", "bearing left.czz_n_s_m",
                               "bearing right.cyy_n_s_m", "bearing right.czz_n_s_m"};
        for (int i = 0; i < 4; i++) {
            snprintf(buf[i], sizeof buf[i], "%s=%s", keys[i], set);
            ovr[novr++].assignment = buf[i];
        }
    }
    td_error err;
    td_error_clear(&err);
    td_machine *m = td_machine_load(JK_FIXTURE, ovr, novr, &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    td_unbalance_result *r = NULL;
    td_status st = td_simulate_unbalance_machine(m, td_rpm_to_rad_s(lo_rpm), td_rpm_to_rad_s(hi_rpm), n,
                                        &r, &err);
    td_machine_free(m);
    if (st != TD_OK)
        fail_msg("%s", err.msg);
    return r;
}

static const td_unbalance_probe_result *probe(const td_unbalance_result *r, const char *name)
{
    for (size_t p = 0; p < r->nprobes; p++)
        if (strcmp(r->probes[p].name, name) == 0)
            return &r->probes[p];
    fail_msg("no probe %s", name);
    return NULL;
}

static double deg_diff(double a, double b)
{
    double d = fmod(a - b, 360.0);
    if (d > 180.0)
        d -= 360.0;
    if (d < -180.0)
        d += 360.0;
    return d;
}

/* The brief's figures on a light damping (zeta = 0.02, AF about 25): peak
 * speed within 0.5 %, AF within 2 % of the closed form's exact half-power
 * points, phase 90 degrees within 2 at the peak. */
static void jeffcott_peak_af_phase(void **state)
{
    (void)state;
    const double c = 800.0;
    td_unbalance_result *r = jk_run(NULL, 1000, 3000, 41);
    const td_unbalance_probe_result *p = probe(r, "disk-y");
    assert_int_equal(p->npeaks, 1);
    const td_unbalance_peak *k = &p->peaks[0];
    double wp = jk_peak(c), w1, w2;
    jk_half_power(c, &w1, &w2);
    double af = wp / (w2 - w1);
    double e_speed = k->speed_rad_s / wp - 1.0, e_af = k->amplification_factor / af - 1.0;
    double lag_deg = TD_DEG_PER_RAD * k->phase_lag_rad;
    printf("# jeffcott zeta 0.02: peak %.4f rpm (closed form %.4f, error %.2e), AF %.4f "
           "(closed form %.4f, error %.2e), phase at the peak %.3f deg (closed form %.3f)\n",
           td_rad_s_to_rpm(k->speed_rad_s), td_rad_s_to_rpm(wp), e_speed,
           k->amplification_factor, af, e_af, lag_deg, TD_DEG_PER_RAD * jk_lag(c, wp));
    td_assert_near(e_speed, 0.0, 0.005);
    td_assert_near(e_af, 0.0, 0.02);
    td_assert_near(lag_deg, 90.0, 2.0);
    /* Tighter: the model is the closed form up to the shaft's 1e-6
     * compliance. */
    td_assert_near(lag_deg, TD_DEG_PER_RAD * jk_lag(c, wp), 0.05);
    td_assert_rel(k->amplitude_m, jk_amp(c, wp), 1e-3);
    td_assert_rel(k->half_power_lo_rad_s, w1, 1e-3);
    td_assert_rel(k->half_power_hi_rad_s, w2, 1e-3);
    td_assert_near(af, 1.0 / (2.0 * 0.02), 0.05 * 25.0); /* the light-damping rule */
    /* Below the 3000 rpm running speed: SM = 100 (3000 - Nc) / 3000. */
    assert_int_equal(k->margin.side, TD_API684_BELOW);
    td_assert_near(k->margin.separation_margin_pct,
                   100.0 * (3000.0 - td_rad_s_to_rpm(k->speed_rad_s)) / 3000.0, 1e-9);
    td_assert_near(k->margin.required_margin_pct, 16.0, 1e-12); /* min(16, 17 (1 - 1/23.5)) */
    assert_int_equal(k->margin.meets, 1);
    /* The deflected shape at the peak: the rigid shaft translates, every
     * node as far as the disk. */
    assert_int_equal(r->nnodes, 3);
    assert_non_null(p->shapes);
    for (size_t j = 0; j < r->nnodes; j++) {
        td_unbalance_ellipse e;
        td_unbalance_ellipse_of(&p->shapes[j], &e);
        td_assert_rel(e.major_m, k->amplitude_m, 1e-5);
    }
    td_assert_near(r->nodes[1].x_m, 0.5, 1e-12);
    assert_string_equal(r->nodes[1].rotor, "shaft");
    td_unbalance_result_free(r);
}

/* Every grid point against the closed form; the isotropic rotor whirls in
 * a forward circle, so z lags y by a quarter turn and minor = major. */
static void jeffcott_curve(void **state)
{
    (void)state;
    const double c = 800.0;
    td_unbalance_result *r = jk_run(NULL, 500, 4000, 36);
    const td_unbalance_probe_result *p = probe(r, "disk-y");
    const td_unbalance_probe_result *pz = probe(r, "disk-z");
    const td_unbalance_probe_result *pj = probe(r, "left-y");
    assert_int_equal(r->nprobes, 3); /* the accelerometer is not a probe */
    double worst_amp = 0.0, worst_deg = 0.0;
    for (size_t s = 0; s < r->nspeeds; s++) {
        const td_unbalance_point *pt = &p->points[s];
        double w = r->speeds_rad_s[s];
        double a = td_unbalance_amplitude_m(pt, 0);
        double lag = TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(pt, 0);
        worst_amp = fmax(worst_amp, fabs(a / jk_amp(c, w) - 1.0));
        worst_deg = fmax(worst_deg, fabs(deg_diff(lag, TD_DEG_PER_RAD * jk_lag(c, w))));
        td_assert_rel(td_unbalance_amplitude_m(pt, 1), a, 1e-9);
        td_assert_near(deg_diff(TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(pt, 1), lag), 90.0,
                       1e-6);
        td_unbalance_ellipse e;
        td_unbalance_ellipse_of(pt, &e);
        td_assert_rel(e.major_m, a, 1e-9);
        td_assert_rel(e.minor_m, a, 1e-6);
        assert_int_equal(e.whirl, 1);
        /* The same point seen by the z probe's result and the journal. */
        td_assert_rel(td_unbalance_amplitude_m(&pz->points[s], 0), a, 1e-12);
        td_assert_rel(td_unbalance_amplitude_m(&pj->points[s], 0), a, 1e-3);
    }
    printf("# jeffcott curve: largest amplitude error %.2e, phase error %.4f deg\n", worst_amp,
           worst_deg);
    assert_true(worst_amp < 1e-3);
    assert_true(worst_deg < 0.05);
    /* Far below and far above the critical: in phase, then opposite. */
    td_assert_near(TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(&p->points[0], 0), 0.0, 3.0);
    td_assert_near(TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(&p->points[r->nspeeds - 1], 0),
                   180.0, 10.0);
    td_unbalance_result_free(r);
}

/* Heavier damping (zeta = 0.1, AF about 5): the same figures, and the
 * required margin from API 617 eq. 2 of the AF found. */
static void jeffcott_heavier_damping(void **state)
{
    (void)state;
    const double c = 4000.0;
    td_unbalance_result *r = jk_run("2000", 1000, 3000, 41);
    const td_unbalance_probe_result *p = probe(r, "disk-y");
    assert_int_equal(p->npeaks, 1);
    const td_unbalance_peak *k = &p->peaks[0];
    double wp = jk_peak(c), w1, w2;
    jk_half_power(c, &w1, &w2);
    double af = wp / (w2 - w1);
    printf("# jeffcott zeta 0.1: peak error %.2e, AF %.4f (closed form %.4f, error %.2e)\n",
           k->speed_rad_s / wp - 1.0, k->amplification_factor, af,
           k->amplification_factor / af - 1.0);
    td_assert_rel(k->speed_rad_s, wp, 0.005);
    td_assert_rel(k->amplification_factor, af, 0.02);
    td_assert_near(k->margin.required_margin_pct,
                   17.0 * (1.0 - 1.0 / (k->amplification_factor - 1.5)), 1e-9);
    td_unbalance_result_free(r);
}

/* The peak and its AF do not depend on the grid: an 11-speed grid (200 rpm
 * apart, the peak's half-power width is 76 rpm) gives the 401-speed
 * result, at a speed that is no grid speed. */
static void peak_refined_off_grid(void **state)
{
    (void)state;
    td_unbalance_result *coarse = jk_run(NULL, 1000, 3000, 11);
    td_unbalance_result *fine = jk_run(NULL, 1000, 3000, 401);
    const td_unbalance_peak *a = &probe(coarse, "disk-y")->peaks[0];
    const td_unbalance_peak *b = &probe(fine, "disk-y")->peaks[0];
    assert_int_equal(probe(coarse, "disk-y")->npeaks, 1);
    td_assert_rel(a->speed_rad_s, b->speed_rad_s, 1e-6);
    td_assert_rel(a->amplification_factor, b->amplification_factor, 1e-6);
    double nearest = INFINITY;
    for (size_t s = 0; s < coarse->nspeeds; s++)
        nearest = fmin(nearest, fabs(coarse->speeds_rad_s[s] - a->speed_rad_s));
    assert_true(td_rad_s_to_rpm(nearest) > 50.0);
    td_unbalance_result_free(coarse);
    td_unbalance_result_free(fine);
}

/* A range that ends inside the peak: the upper half-power speed is not
 * found, so neither are AF and the verdict (unknown, never "meets"). */
static void half_power_outside_range(void **state)
{
    (void)state;
    td_unbalance_result *r = jk_run(NULL, 1500, 1930, 44);
    const td_unbalance_probe_result *p = probe(r, "disk-y");
    assert_int_equal(p->npeaks, 1);
    const td_unbalance_peak *k = &p->peaks[0];
    td_assert_rel(k->speed_rad_s, jk_peak(800.0), 0.005);
    assert_true(isfinite(k->half_power_lo_rad_s));
    assert_true(isnan(k->half_power_hi_rad_s));
    assert_true(isnan(k->amplification_factor));
    assert_true(isnan(k->margin.required_margin_pct));
    assert_int_equal(k->margin.meets, -1);
    td_unbalance_result_free(r);
}

/* API 617 7th ed. ch. 1 2.6.2.10 as API 684 explains it, at 3000 rpm. */
static void separation_margin_table(void **state)
{
    (void)state;
    const double run = td_rpm_to_rad_s(3000.0);
    static const struct {
        double crit_rpm, af;
        td_unbalance_api684_side side;
        double sm_pct, req_pct;
        int meets;
    } cases[] = {
        /* critically damped: no margin, wherever the peak is */
        {2900.0, 2.0, TD_API684_BELOW, 100.0 / 30.0, 0.0, 1},
        {3000.0, 2.49, TD_API684_INSIDE, 0.0, 0.0, 1},
        /* AF = 2.5: eq. 2 starts at 0 */
        {2000.0, 2.5, TD_API684_BELOW, 100.0 / 3.0, 0.0, 1},
        /* below: 17 (1 - 1/(AF - 1.5)) */
        {2000.0, 3.5, TD_API684_BELOW, 100.0 / 3.0, 8.5, 1},
        {2800.0, 3.5, TD_API684_BELOW, 20.0 / 3.0, 8.5, 0},
        {2000.0, 10.0, TD_API684_BELOW, 100.0 / 3.0, 17.0 * (1.0 - 1.0 / 8.5), 1},
        /* capped at 16 % for sharp peaks */
        {2000.0, 100.0, TD_API684_BELOW, 100.0 / 3.0, 16.0, 1},
        /* above: 10 + 17 (1 - 1/(AF - 1.5)), margin of the MCS */
        {3600.0, 5.0, TD_API684_ABOVE, 20.0, 10.0 + 17.0 * (1.0 - 1.0 / 3.5), 0},
        {4000.0, 5.0, TD_API684_ABOVE, 100.0 / 3.0, 10.0 + 17.0 * (1.0 - 1.0 / 3.5), 1},
        /* capped at 26 % */
        {4000.0, 50.0, TD_API684_ABOVE, 100.0 / 3.0, 26.0, 1},
        /* a sharp peak at the running speed */
        {3000.0, 8.0, TD_API684_INSIDE, 0.0, 17.0 * (1.0 - 1.0 / 6.5), 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        td_unbalance_api684_margin m;
        td_unbalance_api684_separation(td_rpm_to_rad_s(cases[i].crit_rpm), cases[i].af, run, run, &m);
        assert_int_equal(m.side, cases[i].side);
        td_assert_near(m.separation_margin_pct, cases[i].sm_pct, 1e-9);
        td_assert_near(m.required_margin_pct, cases[i].req_pct, 1e-9);
        assert_int_equal(m.meets, cases[i].meets);
    }
    /* An operating range: margins from its nearer end. */
    td_unbalance_api684_margin m;
    td_unbalance_api684_separation(td_rpm_to_rad_s(2000.0), 5.0, td_rpm_to_rad_s(2500.0),
                         td_rpm_to_rad_s(3600.0), &m);
    assert_int_equal(m.side, TD_API684_BELOW);
    td_assert_near(m.separation_margin_pct, 20.0, 1e-9);
    td_unbalance_api684_separation(td_rpm_to_rad_s(4320.0), 5.0, td_rpm_to_rad_s(2500.0),
                         td_rpm_to_rad_s(3600.0), &m);
    assert_int_equal(m.side, TD_API684_ABOVE);
    td_assert_near(m.separation_margin_pct, 20.0, 1e-9);
    /* Unknown AF, or no operating speed: no verdict. */
    td_unbalance_api684_separation(td_rpm_to_rad_s(2000.0), NAN, run, run, &m);
    assert_int_equal(m.meets, -1);
    assert_true(isnan(m.required_margin_pct));
    td_unbalance_api684_separation(td_rpm_to_rad_s(2000.0), 10.0, 0.0, 0.0, &m);
    assert_int_equal(m.side, TD_API684_NO_SPEED);
    assert_true(isnan(m.separation_margin_pct));
    assert_int_equal(m.meets, -1);
    td_unbalance_api684_separation(td_rpm_to_rad_s(2000.0), 2.0, 0.0, 0.0, &m);
    assert_int_equal(m.meets, 1); /* critically damped needs no margin */
}

/* Ellipse of a backward and of a straight-line orbit. */
static void ellipse_shapes(void **state)
{
    (void)state;
    /* y = cos, z = -sin: backward circle of 2 um. */
    td_unbalance_point b = {.speed_rad_s = 1.0, .y_re_m = 2e-6, .z_im_m = 2e-6};
    td_unbalance_ellipse e;
    td_unbalance_ellipse_of(&b, &e);
    assert_int_equal(e.whirl, -1);
    td_assert_rel(e.major_m, 2e-6, 1e-12);
    td_assert_rel(e.minor_m, 2e-6, 1e-12);
    assert_true(isnan(e.major_angle_rad)); /* a circle has no major axis */
    /* No motion: no orbit. */
    td_unbalance_point zero = {.speed_rad_s = 1.0};
    td_unbalance_ellipse_of(&zero, &e);
    assert_int_equal(e.whirl, 0);
    assert_true(isnan(e.major_angle_rad));
    td_assert_near(e.major_m, 0.0, 0.0);
    /* y = 3 cos, z = 3 cos: a line at 45 degrees, 3 sqrt 2 long. */
    td_unbalance_point l = {.speed_rad_s = 1.0, .y_re_m = 3e-6, .z_re_m = 3e-6};
    td_unbalance_ellipse_of(&l, &e);
    assert_int_equal(e.whirl, 0);
    td_assert_rel(e.major_m, 3e-6 * sqrt(2.0), 1e-12);
    td_assert_near(e.minor_m, 0.0, 1e-18);
    td_assert_near(TD_DEG_PER_RAD * e.major_angle_rad, 45.0, 1e-9);
    /* y = 2 cos, z = sin: forward ellipse, major along y. */
    td_unbalance_point f = {.speed_rad_s = 1.0, .y_re_m = 2e-6, .z_im_m = -1e-6};
    td_unbalance_ellipse_of(&f, &e);
    assert_int_equal(e.whirl, 1);
    td_assert_rel(e.major_m, 2e-6, 1e-12);
    td_assert_rel(e.minor_m, 1e-6, 1e-12);
    td_assert_near(TD_DEG_PER_RAD * e.major_angle_rad, 0.0, 1e-9);
    /* Lag: y = cos(W t - 30 deg) is 30 degrees late. */
    td_unbalance_point g = {.y_re_m = cos(JK_PI / 6), .y_im_m = -sin(JK_PI / 6)};
    td_assert_near(TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(&g, 0), 30.0, 1e-9);
    assert_true(isnan(td_unbalance_phase_lag_rad(&g, 1)));
}

/* Write fixtures/jeffcott.ini into the scratch folder without the lines
 * that start with `drop` (and without sensors at all when drop is
 * "[sensor"), and return its path. */
static const char *variant(const char *name, const char *drop)
{
    char *src = td_test_slurp(JK_FIXTURE, NULL);
    assert_non_null(src);
    const char *path = td_test_scratch_path(name);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    int skipping = 0;
    for (char *line = strtok(src, "\n"); line != NULL; line = strtok(NULL, "\n")) {
        if (line[0] == '[')
            skipping = strcmp(drop, "[sensor") == 0 && strncmp(line, "[sensor", 7) == 0;
        if (skipping || strncmp(line, drop, strlen(drop)) == 0)
            continue;
        fprintf(f, "%s\n", line);
    }
    fclose(f);
    free(src);
    return path;
}

static td_status run_path(const char *path, const td_machine_override *ovr, size_t novr,
                          double lo_rpm, double hi_rpm, size_t n, td_error *err)
{
    td_error_clear(err);
    td_machine *m = td_machine_load(path, ovr, novr, err);
    if (m == NULL)
        fail_msg("%s", err->msg);
    td_unbalance_result *r = NULL;
    td_status st =
        td_simulate_unbalance_machine(m, td_rpm_to_rad_s(lo_rpm), td_rpm_to_rad_s(hi_rpm), n, &r, err);
    assert_true((st == TD_OK) == (r != NULL));
    td_unbalance_result_free(r);
    td_machine_free(m);
    return st;
}

static void error_no_unbalance(void **state)
{
    (void)state;
    td_error err;
    const char *path = variant("no-unbalance.ini", "unbalance");
    assert_int_equal(run_path(path, NULL, 0, 1000, 3000, 11, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, path));
    assert_non_null(strstr(err.msg, "no unbalance"));
}

static void error_no_probe(void **state)
{
    (void)state;
    td_error err;
    const char *path = variant("no-sensor.ini", "[sensor");
    assert_int_equal(run_path(path, NULL, 0, 1000, 3000, 11, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "kind = displacement"));
}

static void error_bad_range(void **state)
{
    (void)state;
    td_error err;
    assert_int_equal(run_path(JK_FIXTURE, NULL, 0, 3000, 1000, 11, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "low < high"));
    assert_int_equal(run_path(JK_FIXTURE, NULL, 0, 1000, 3000, 1, &err), TD_EINVAL);
    /* An operating range must be 0 < min <= max. */
    td_error_clear(&err);
    td_machine *m = td_machine_load(JK_FIXTURE, NULL, 0, &err);
    assert_non_null(m);
    td_unbalance_result *r = NULL;
    assert_int_equal(td_simulate_unbalance_machine_range(m, 100.0, 300.0, 11, 300.0, 200.0, &r, &err),
                     TD_EINVAL);
    assert_null(r);
    assert_non_null(strstr(err.msg, "operating range"));
    td_machine_free(m);
}

/* A film bearing in a train without a toothed coupling (the Jeffcott
 * rotor) is linearised at each speed like any other (issue 17; it was
 * refused when the films lived in the coupling's callback). */
static void film_without_toothed_coupling(void **state)
{
    (void)state;
    td_error err;
    const td_machine_override ovr[] = {{"bearing left.model=film"},
                                       {"bearing left.diameter_m=0.1"},
                                       {"bearing left.length_m=0.05"},
                                       {"bearing left.viscosity_pa_s=0.02"}};
    td_status st = run_path(JK_FIXTURE, ovr, 4, 1000, 3000, 11, &err);
    if (st != TD_OK)
        print_error("%s\n", err.msg);
    assert_int_equal(st, TD_OK);
}

/* Film bearings are linearised at each speed: 0 rpm has no film. */
static void error_film_from_standstill(void **state)
{
    (void)state;
    td_error err;
    const td_machine_override ovr[] = {{"bearing B1.model=film"}};
    assert_int_equal(
        run_path("fixtures/k60-twc-healthy-40mw.ini", ovr, 1, 0, 3000, 11, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "above 0 rpm"));
}

/* ---- a synthetic model through the solve callback ---------------------- */

/* Two modal contributions in y (SDOF modes at w1, w2 with damping ratio
 * zeta and weights a1, a2: X = W^2 sum a / (w^2 - W^2 + 2 i zeta w W)) and a
 * rounding-size wiggle in z. */
typedef struct synth {
    double w[2], a[2], zeta;
    double wiggle_m;
} synth;

static double complex_abs_y(const synth *m, double W, double *re, double *im)
{
    double xr = 0.0, xi = 0.0;
    for (int j = 0; j < 2; j++) {
        double dr = m->w[j] * m->w[j] - W * W, di = 2.0 * m->zeta * m->w[j] * W;
        double d2 = dr * dr + di * di;
        xr += m->a[j] * W * W * dr / d2;
        xi += -m->a[j] * W * W * di / d2;
    }
    if (re != NULL)
        *re = xr;
    if (im != NULL)
        *im = xi;
    return hypot(xr, xi);
}

static td_status synth_solve(void *user, double W, double *x_re, double *x_im, td_error *err)
{
    (void)err;
    const synth *m = user;
    complex_abs_y(m, W, &x_re[0], &x_im[0]);
    x_re[1] = m->wiggle_m * (1.0 + 0.5 * sin(W / 3.0));
    x_im[1] = 0.0;
    return TD_OK;
}

/* Brute-force maximum of |X_y| on [a, b] (for the reference). */
static double synth_argmax(const synth *m, double a, double b)
{
    double best = a, fb = 0.0;
    for (int it = 0; it < 4; it++) {
        double h = (b - a) / 2000.0;
        for (int i = 0; i <= 2000; i++) {
            double w = a + h * i, f = complex_abs_y(m, w, NULL, NULL);
            if (f > fb) {
                fb = f;
                best = w;
            }
        }
        a = best - h;
        b = best + h;
    }
    return best;
}

static void callback_two_modes_and_floor(void **state)
{
    (void)state;
    synth m = {.w = {100.0, 300.0}, .a = {1e-3, 2e-3}, .zeta = 0.03, .wiggle_m = 1e-22};
    const td_unbalance_probe probes[] = {{.dof = {0, 1}, .ref_dof = {-1, -1}, .direction = 0},
                                         {.dof = {0, 1}, .ref_dof = {-1, -1}, .direction = 1}};
    td_error err;
    td_error_clear(&err);
    td_unbalance_work *u = td_unbalance_alloc(2, probes, 2, synth_solve, &m, &err);
    assert_non_null(u);
    enum { N = 60 };
    double speeds[N];
    for (int i = 0; i < N; i++)
        speeds[i] = 20.0 + 400.0 * i / (N - 1);
    td_unbalance_point grid[N * 2];
    assert_int_equal(td_unbalance_sweep(u, speeds, N, grid, &err), TD_OK);
    assert_int_equal(td_unbalance_solves(u), N);
    td_unbalance_config cfg;
    td_unbalance_config_init(&cfg, 250.0);
    td_unbalance_peak pk[8];
    size_t n = 0;
    assert_int_equal(td_unbalance_find_peaks(u, &cfg, speeds, N, grid, 0, pk, 8, &n, &err),
                     TD_OK);
    assert_int_equal(n, 2);
    td_assert_rel(pk[0].speed_rad_s, synth_argmax(&m, 80.0, 120.0), 1e-6);
    td_assert_rel(pk[1].speed_rad_s, synth_argmax(&m, 250.0, 350.0), 1e-6);
    /* Well separated light modes: AF close to 1/(2 zeta). */
    td_assert_rel(pk[0].amplification_factor, 1.0 / (2.0 * m.zeta), 0.05);
    td_assert_rel(pk[1].amplification_factor, 1.0 / (2.0 * m.zeta), 0.05);
    assert_int_equal(pk[0].margin.side, TD_API684_BELOW);
    assert_int_equal(pk[1].margin.side, TD_API684_ABOVE);
    /* The z reading is rounding noise: wiggles are grid maxima, but below
     * the floor they are not peaks. */
    assert_int_equal(td_unbalance_find_peaks(u, &cfg, speeds, N, grid, 1, pk, 8, &n, &err),
                     TD_OK);
    assert_true(n > 0);
    cfg.floor_m = TD_UNBALANCE_FLOOR_REL * td_unbalance_amplitude_m(&grid[0], 0);
    assert_int_equal(td_unbalance_find_peaks(u, &cfg, speeds, N, grid, 1, pk, 8, &n, &err),
                     TD_OK);
    assert_int_equal(n, 0);
    td_unbalance_free(u);
}

/* Two close modes, the second much stronger: between them the response
 * never falls to the first peak's half-power level, so its upper
 * half-power speed (and AF) is unknown, not a guess. */
static void callback_merged_peaks(void **state)
{
    (void)state;
    synth m = {.w = {100.0, 112.0}, .a = {1e-3, 4e-3}, .zeta = 0.03, .wiggle_m = 0.0};
    const td_unbalance_probe probe0 = {.dof = {0, 1}, .ref_dof = {-1, -1}, .direction = 0};
    td_error err;
    td_error_clear(&err);
    td_unbalance_work *u = td_unbalance_alloc(2, &probe0, 1, synth_solve, &m, &err);
    assert_non_null(u);
    enum { N = 121 };
    double speeds[N];
    for (int i = 0; i < N; i++)
        speeds[i] = 60.0 + 100.0 * i / (N - 1);
    td_unbalance_point grid[N];
    assert_int_equal(td_unbalance_sweep(u, speeds, N, grid, &err), TD_OK);
    td_unbalance_config cfg;
    td_unbalance_config_init(&cfg, 300.0);
    td_unbalance_peak pk[4];
    size_t n = 0;
    assert_int_equal(td_unbalance_find_peaks(u, &cfg, speeds, N, grid, 0, pk, 4, &n, &err),
                     TD_OK);
    assert_int_equal(n, 2);
    /* The set-up: the valley between stays above peak 1 / sqrt 2. */
    double valley = INFINITY;
    for (double w = pk[0].speed_rad_s; w < pk[1].speed_rad_s; w += 0.01)
        valley = fmin(valley, complex_abs_y(&m, w, NULL, NULL));
    assert_true(valley > pk[0].amplitude_m / sqrt(2.0));
    assert_true(isfinite(pk[0].half_power_lo_rad_s));
    assert_true(isnan(pk[0].half_power_hi_rad_s));
    assert_true(isnan(pk[0].amplification_factor));
    assert_int_equal(pk[0].margin.meets, -1);
    assert_true(isfinite(pk[1].amplification_factor));
    td_unbalance_free(u);
}

static void callback_bad_arguments(void **state)
{
    (void)state;
    synth m = {.w = {100.0, 300.0}, .a = {1e-3, 0.0}, .zeta = 0.03};
    td_error err;
    const td_unbalance_probe bad = {.dof = {0, 5}, .ref_dof = {-1, -1}, .direction = 0};
    td_error_clear(&err);
    assert_null(td_unbalance_alloc(2, &bad, 1, synth_solve, &m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "outside the model"));
    const td_unbalance_probe ok = {.dof = {0, 1}, .ref_dof = {-1, -1}, .direction = 0};
    td_error_clear(&err);
    assert_null(td_unbalance_alloc(2, &ok, 1, NULL, &m, &err));
    assert_int_equal(err.code, TD_EUSAGE);
    td_unbalance_work *u = td_unbalance_alloc(2, &ok, 1, synth_solve, &m, &err);
    assert_non_null(u);
    const double speeds[] = {10.0, -1.0};
    td_unbalance_point pts[2];
    td_error_clear(&err);
    assert_int_equal(td_unbalance_sweep(u, speeds, 2, pts, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "speed 1"));
    const double unsorted[] = {10.0, 30.0, 20.0};
    td_unbalance_point g3[3];
    assert_int_equal(td_unbalance_sweep(u, unsorted, 3, g3, &err), TD_OK);
    td_unbalance_config cfg;
    td_unbalance_config_init(&cfg, 100.0);
    td_unbalance_peak pk[2];
    size_t n = 9;
    td_error_clear(&err);
    assert_int_equal(td_unbalance_find_peaks(u, &cfg, unsorted, 3, g3, 0, pk, 2, &n, &err),
                     TD_EINVAL);
    assert_non_null(strstr(err.msg, "increase"));
    assert_int_equal(n, 0);
    td_unbalance_free(u);
    td_unbalance_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(jeffcott_peak_af_phase),
        cmocka_unit_test(jeffcott_curve),
        cmocka_unit_test(jeffcott_heavier_damping),
        cmocka_unit_test(peak_refined_off_grid),
        cmocka_unit_test(half_power_outside_range),
        cmocka_unit_test(separation_margin_table),
        cmocka_unit_test(ellipse_shapes),
        cmocka_unit_test(callback_two_modes_and_floor),
        cmocka_unit_test(callback_merged_peaks),
        cmocka_unit_test(callback_bad_arguments),
        cmocka_unit_test_setup_teardown(error_no_unbalance, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(error_no_probe, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test(error_bad_range),
        cmocka_unit_test(film_without_toothed_coupling),
        cmocka_unit_test(error_film_from_standstill),
    };
    return td_test_main("unbalance", tests, sizeof tests / sizeof tests[0]);
}
