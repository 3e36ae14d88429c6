/*
 * The sparse eigensolver against the dense one (the oracle), the Campbell
 * diagram with modes tracked by MAC against ROSS 2.3's reference rotor, the
 * order-line crossings, and the onset of instability against an
 * independent bisection on the dense solver.
 *
 * Reference values: ROSS 2.3 (petrobras/ross, rotor_example) as
 * tests/test_modal.c holds them: 13.2426 (x2), 63.0331 (x2), 119.2623 (x2)
 * Hz at 0 rpm and 13.1964 B, 13.2890 F, 59.6773 B, 66.2009 F, 118.9028 B,
 * 119.6221 F Hz at 3000 rpm.  Stated tolerances: eigenvalues of the two
 * solvers 1e-8 relative (both are accurate to ~1e-11 here: ARPACK's
 * residual is at machine precision relative to the shift-inverted value);
 * ROSS's frequencies 1 %; the onset 2 % (the requirement; the
 * bisection reaches 1e-4).
 */
#include "tdtest.h"

#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/machine.h"
#include "turbodiag/modal.h"

#define RPM (3.14159265358979323846 / 30.0)
#define EIG_REL_TOL 1e-8
#define FREQ_REL_TOL 0.01
#define ONSET_REL_TOL 0.02

static void compare_solvers(const char *ini, const td_machine_override *ov, size_t nov,
                            double rpm, size_t want)
{
    td_error err;
    td_machine *m = td_machine_load(ini, ov, nov, &err);
    assert_non_null(m);
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    td_modal *d = td_modal_alloc_method(md, TD_MODAL_DENSE, &err);
    td_modal *s = td_modal_alloc_method(md, TD_MODAL_SPARSE, &err);
    assert_non_null(d);
    assert_non_null(s);
    td_modal_mode *a = calloc(want, sizeof *a), *b = calloc(want, sizeof *b);
    size_t na = 0, nb = 0;
    assert_int_equal(td_modal_solve(d, rpm * RPM, a, want, &na, &err), TD_OK);
    assert_int_equal(td_modal_solve(s, rpm * RPM, b, want, &nb, &err), TD_OK);
    assert_int_equal(td_modal_last_method(s), TD_MODAL_SPARSE);
    assert_int_equal(td_modal_last_method(d), TD_MODAL_DENSE);
    assert_int_equal(na, want);
    assert_int_equal(nb, want);
    double worst = 0;
    for (size_t k = 0; k < want; k++) {
        double complex la = a[k].eig_re_1_s + I * a[k].eig_im_rad_s;
        double complex lb = b[k].eig_re_1_s + I * b[k].eig_im_rad_s;
        double e = cabs(la - lb) / cabs(la);
        worst = fmax(worst, e);
        assert_true(e <= EIG_REL_TOL);
        assert_int_equal(a[k].kind, b[k].kind);
        /* The whirl of a well-separated mode does not depend on the solver. */
        if (a[k].kind == TD_MODE_LATERAL && rpm > 0)
            td_assert_near(a[k].forward_share, b[k].forward_share, 1e-6);
    }
    print_message("%s at %.0f rpm: %zu modes, worst relative eigenvalue difference %.2e\n", ini,
                  rpm, want, worst);
    free(a);
    free(b);
    td_modal_free(d);
    td_modal_free(s);
    td_fe_model_free(md);
    td_machine_free(m);
}

static void sparse_matches_dense_ross(void **state)
{
    (void)state;
    compare_solvers("fixtures/ross-reference-rotor.ini", NULL, 0, 0, 16);
    compare_solvers("fixtures/ross-reference-rotor.ini", NULL, 0, 3000, 16);
    /* The paper's anisotropic, cross-coupled, damped bearings. */
    const td_machine_override ov[] = {
        {"bearing left.kyy_n_m=100e6"},  {"bearing left.kyz_n_m=50e6"},
        {"bearing left.kzy_n_m=-20e6"},  {"bearing left.kzz_n_m=300e6"},
        {"bearing left.cyy_n_s_m=50e3"}, {"bearing left.czz_n_s_m=50e3"},
        {"bearing right.kyy_n_m=100e6"}, {"bearing right.kyz_n_m=50e6"},
        {"bearing right.kzy_n_m=-20e6"}, {"bearing right.kzz_n_m=300e6"},
        {"bearing right.cyy_n_s_m=50e3"}, {"bearing right.czz_n_s_m=50e3"},
    };
    compare_solvers("fixtures/ross-reference-rotor.ini", ov, sizeof ov / sizeof ov[0], 3000, 16);
}

static void sparse_matches_dense_k60(void **state)
{
    (void)state;
    compare_solvers("fixtures/k60.ini", NULL, 0, 3000, 24);
}

/* The default choice follows the model's size. */
static void method_by_size(void **state)
{
    (void)state;
    td_error err;
    const char *ini[2] = {"fixtures/ross-reference-rotor.ini", "fixtures/k60.ini"};
    for (int i = 0; i < 2; i++) {
        td_machine *m = td_machine_load(ini[i], NULL, 0, &err);
        td_fe_model *md = td_fe_model_build(m, &err);
        assert_non_null(md);
        td_modal *w = td_modal_alloc(md, &err);
        assert_non_null(w);
        assert_int_equal(td_modal_method_of(w), md->n_dof > TD_MODAL_DENSE_MAX_DOF
                                                    ? TD_MODAL_SPARSE
                                                    : TD_MODAL_DENSE);
        td_modal_free(w);
        td_fe_model_free(md);
        td_machine_free(m);
    }
}

/* Logarithmic decrement: ln of the ratio of successive peaks of
 * exp(Re(lambda) t) cos(Im(lambda) t), one damped period apart. */
static void log_dec_is_decay_per_cycle(void **state)
{
    (void)state;
    for (double z = -0.2; z <= 0.6; z += 0.05) {
        double wn = 100.0, wd = wn * sqrt(1 - z * z), re = -z * wn;
        double ratio = exp(-re * 2 * 3.14159265358979323846 / wd);
        td_assert_near(td_modal_log_dec(z), log(ratio), 1e-12);
    }
    assert_true(isnan(td_modal_log_dec(1.0)));
}

/* ---- Campbell on ROSS's rotor --------------------------------------- */

typedef struct ross_solver {
    const char *ini;
    td_modal_method method;
    double lambda;      /* cross-coupling q = lambda * c * Omega, see below */
    double c_n_s_m;
    td_machine *m;
    td_fe_model *md;
    td_modal *w;
} ross_solver;

static void ross_solver_drop(ross_solver *rs)
{
    td_modal_free(rs->w);
    td_fe_model_free(rs->md);
    td_machine_free(rs->m);
    rs->w = NULL;
    rs->md = NULL;
    rs->m = NULL;
}

/* A fresh model per speed: with lambda > 0 each bearing has the direct
 * damping c and the cross-coupled stiffness of a fluid film whose mean
 * circumferential flow turns at lambda times the shaft speed,
 * kyz = -kzy = lambda c Omega (Muszynska's model; lambda = 0.5 for a plain
 * journal bearing).  It feeds forward whirl; the first forward mode of
 * frequency w_f goes unstable where q exceeds c w_f, about Omega = w_f /
 * lambda (oil whip at twice the first critical). */
static td_status ross_solve(void *user, double speed, const td_modal **solved, td_modal_mode *modes,
                            size_t max_modes, size_t *n, td_error *err)
{
    ross_solver *rs = user;
    ross_solver_drop(rs);
    char buf[8][64];
    td_machine_override ov[8];
    size_t nov = 0;
    if (rs->lambda > 0) {
        double q = rs->lambda * rs->c_n_s_m * speed;
        const char *side[2] = {"left", "right"};
        for (int b = 0; b < 2; b++) {
            snprintf(buf[nov], sizeof buf[nov], "bearing %s.kyz_n_m=%.17g", side[b], q);
            ov[nov].assignment = buf[nov];
            nov++;
            snprintf(buf[nov], sizeof buf[nov], "bearing %s.kzy_n_m=%.17g", side[b], -q);
            ov[nov].assignment = buf[nov];
            nov++;
            snprintf(buf[nov], sizeof buf[nov], "bearing %s.cyy_n_s_m=%.17g", side[b],
                     rs->c_n_s_m);
            ov[nov].assignment = buf[nov];
            nov++;
            snprintf(buf[nov], sizeof buf[nov], "bearing %s.czz_n_s_m=%.17g", side[b],
                     rs->c_n_s_m);
            ov[nov].assignment = buf[nov];
            nov++;
        }
    }
    rs->m = td_machine_load(rs->ini, ov, nov, err);
    rs->md = rs->m ? td_fe_model_build(rs->m, err) : NULL;
    rs->w = rs->md ? td_modal_alloc_method(rs->md, rs->method, err) : NULL;
    if (rs->w == NULL)
        return err->code;
    *solved = rs->w;
    return td_modal_solve(rs->w, speed, modes, max_modes, n, err);
}

static td_modal_campbell *ross_campbell(ross_solver *rs, double lo_rpm, double hi_rpm, size_t ns,
                                  size_t nm)
{
    td_error err;
    td_modal_campbell *c = NULL;
    td_modal_mode *modes = calloc(nm, sizeof *modes);
    for (size_t s = 0; s < ns; s++) {
        double sp = (lo_rpm + (hi_rpm - lo_rpm) * (double)s / (double)(ns - 1)) * RPM;
        const td_modal *w = NULL;
        size_t n = 0;
        assert_int_equal(ross_solve(rs, sp, &w, modes, nm, &n, &err), TD_OK);
        if (c == NULL)
            c = td_modal_campbell_alloc(td_modal_n_dof(w), &err);
        assert_non_null(c);
        assert_int_equal(td_modal_campbell_add(c, sp, w, modes, n, &err), TD_OK);
    }
    free(modes);
    return c;
}

/* Tracked over 0..3000 rpm, the six lateral tracks at 3000 rpm are ROSS's
 * six modes with ROSS's whirl; each track keeps its whirl and kind at
 * every speed above 0 (at 0 rpm the pairs are degenerate and have none),
 * its MAC between neighbours is high, and at 0 rpm the tracks of a pair
 * start from ROSS's shared frequency. */
static void ross_campbell_tracks_match_ross(void **state)
{
    (void)state;
    ross_solver rs = {.ini = "fixtures/ross-reference-rotor.ini", .method = TD_MODAL_SPARSE};
    const size_t ns = 13;
    td_modal_campbell *c = ross_campbell(&rs, 0, 3000, ns, 16);
    const double f0[6] = {13.2426, 13.2426, 63.0331, 63.0331, 119.2623, 119.2623};
    const double f3000[6] = {13.1964, 13.2890, 59.6773, 66.2009, 118.9028, 119.6221};
    const td_modal_whirl w3000[6] = {TD_WHIRL_BACKWARD, TD_WHIRL_FORWARD, TD_WHIRL_BACKWARD,
                               TD_WHIRL_FORWARD,  TD_WHIRL_BACKWARD, TD_WHIRL_FORWARD};
    /* The lateral tracks alive at 3000 rpm, by frequency there. */
    size_t nt = td_modal_campbell_ntracks(c), got = 0;
    int *matched = calloc(nt, sizeof *matched);
    for (size_t k = 0; k < 6; k++) {
        for (size_t t = 0; t < nt; t++) {
            const td_modal_mode *m = td_modal_campbell_mode(c, ns - 1, t);
            if (!m || m->kind != TD_MODE_LATERAL || fabs(m->freq_hz / f3000[k] - 1) > FREQ_REL_TOL)
                continue;
            if (m->whirl != w3000[k] || matched[t])
                continue;
            matched[t] = 1;
            got++;
            const td_modal_mode *m0 = td_modal_campbell_mode(c, 0, t);
            assert_non_null(m0);
            td_assert_rel(m0->freq_hz, f0[k], FREQ_REL_TOL);
            for (size_t s = 1; s < ns; s++) {
                const td_modal_mode *ms = td_modal_campbell_mode(c, s, t);
                assert_non_null(ms);
                assert_int_equal(ms->whirl, w3000[k]);
                assert_int_equal(ms->kind, TD_MODE_LATERAL);
                if (s >= 2)
                    assert_true(td_modal_campbell_mac(c, s, t) > 0.99);
            }
            break;
        }
    }
    assert_int_equal(got, 6);
    free(matched);
    td_modal_campbell_free(c);
    ross_solver_drop(&rs);
}

/* The 1X crossings of the tracked modes are fixed points: a fresh solve at
 * the crossing speed has a mode of the same whirl at f = n / 60 within the
 * error of linear interpolation on a 250 rpm grid (0.5 %); the first two
 * are ROSS's first backward and forward modes (13.2 Hz, ~795 rpm), and a
 * 2X line crosses the same modes at about half the speed. */
static void ross_crossings_are_fixed_points(void **state)
{
    (void)state;
    ross_solver rs = {.ini = "fixtures/ross-reference-rotor.ini", .method = TD_MODAL_DENSE};
    td_modal_campbell *c = ross_campbell(&rs, 0, 6000, 25, 12);
    td_modal_campbell_crossing x[64], x2[64];
    size_t n = td_modal_campbell_crossings(c, 1.0, x, 64);
    assert_true(n >= 2);
    assert_int_equal(x[0].mode.whirl, TD_WHIRL_BACKWARD);
    assert_int_equal(x[1].mode.whirl, TD_WHIRL_FORWARD);
    td_assert_rel(x[0].speed_rad_s / RPM, 13.2 * 60, 0.01);
    td_assert_rel(x[1].speed_rad_s / RPM, 13.2 * 60, 0.01);
    td_error err;
    td_modal_mode modes[12];
    for (size_t i = 0; i < n; i++) {
        assert_true(i == 0 || x[i].speed_rad_s >= x[i - 1].speed_rad_s);
        if (x[i].mode.kind != TD_MODE_LATERAL)
            continue;
        const td_modal *w = NULL;
        size_t nm = 0;
        assert_int_equal(ross_solve(&rs, x[i].speed_rad_s, &w, modes, 12, &nm, &err), TD_OK);
        double best = INFINITY, f1x = x[i].speed_rad_s / (2 * 3.14159265358979323846);
        for (size_t k = 0; k < nm; k++)
            if (modes[k].whirl == x[i].mode.whirl && fabs(modes[k].freq_hz - f1x) < fabs(best - f1x))
                best = modes[k].freq_hz;
        td_assert_rel(best, f1x, 0.005);
    }
    size_t n2 = td_modal_campbell_crossings(c, 2.0, x2, 64);
    assert_true(n2 >= 2);
    td_assert_rel(x2[1].speed_rad_s, x[1].speed_rad_s / 2, 0.01);
    assert_int_equal(x2[1].track, x[1].track);
    td_modal_campbell_free(c);
    ross_solver_drop(&rs);
}

/* Damping ratio of the lowest lateral mode that whirls mostly forward
 * (forward share above one half) from the dense solver. */
static double dense_first_forward_zeta(ross_solver *rs, double speed)
{
    td_error err;
    td_modal_mode modes[12];
    const td_modal *w = NULL;
    size_t n = 0;
    assert_int_equal(ross_solve(rs, speed, &w, modes, 12, &n, &err), TD_OK);
    for (size_t k = 0; k < n; k++)
        if (modes[k].kind == TD_MODE_LATERAL && modes[k].forward_share > 0.5)
            return modes[k].damping_ratio;
    fail_msg("no forward lateral mode at %g rad/s", speed);
    return NAN;
}

/* Oil-whip model (see ross_solve): the first forward mode loses its
 * damping near twice its frequency.  The tracked onset, bisected on the
 * sparse solver, must fall within 2 % of an independent bisection of the
 * lowest forward mode's damping on the dense solver; every other mode
 * stays stable over the range. */
static void instability_onset_matches_dense_bisection(void **state)
{
    (void)state;
    ross_solver rs = {.ini = "fixtures/ross-reference-rotor.ini",
                      .method = TD_MODAL_SPARSE,
                      .lambda = 0.5,
                      .c_n_s_m = 2e5};
    td_modal_campbell *c = ross_campbell(&rs, 200, 4000, 19, 12);
    td_modal_campbell_onset on[8];
    size_t n = td_modal_campbell_onsets(c, on, 8);
    assert_int_equal(n, 1);
    print_message("onset bracket %.1f-%.1f rpm: %.4f Hz, %s, forward share %.4f\n",
                  on[0].lo_rad_s / RPM, on[0].hi_rad_s / RPM, on[0].mode.freq_hz,
                  on[0].mode.whirl == TD_WHIRL_FORWARD ? "forward" : "not forward",
                  on[0].mode.forward_share);
    assert_int_equal(on[0].mode.whirl, TD_WHIRL_FORWARD);
    assert_int_equal(on[0].mode.kind, TD_MODE_LATERAL);
    td_assert_rel(on[0].mode.freq_hz, 13.3, 0.02);
    double lo = on[0].lo_rad_s, hi = on[0].hi_rad_s;
    td_error err;
    assert_int_equal(td_modal_campbell_refine_onset(c, &on[0], ross_solve, &rs, 12, 1e-4, &err), TD_OK);
    assert_true(on[0].refined);
    /* The oracle: plain bisection on the dense solver's first forward mode. */
    ross_solver rd = rs;
    rd.method = TD_MODAL_DENSE;
    rd.m = NULL;
    rd.md = NULL;
    rd.w = NULL;
    assert_true(dense_first_forward_zeta(&rd, lo) >= -TD_MODAL_NEUTRAL_ZETA);
    assert_true(dense_first_forward_zeta(&rd, hi) < -TD_MODAL_NEUTRAL_ZETA);
    for (int it = 0; it < 40 && hi - lo > 1e-7 * hi; it++) {
        double mid = 0.5 * (lo + hi);
        if (dense_first_forward_zeta(&rd, mid) >= -TD_MODAL_NEUTRAL_ZETA)
            lo = mid;
        else
            hi = mid;
    }
    double oracle = 0.5 * (lo + hi);
    print_message("onset: tracked+bisected %.3f rpm, dense bisection %.3f rpm, "
                  "w_f / lambda %.1f rpm\n",
                  on[0].speed_rad_s / RPM, oracle / RPM,
                  on[0].mode.freq_hz * 2 * 3.14159265358979323846 / rs.lambda / RPM);
    td_assert_rel(on[0].speed_rad_s, oracle, ONSET_REL_TOL);
    td_modal_campbell_free(c);
    ross_solver_drop(&rs);
    ross_solver_drop(&rd);
}

static void campbell_rejects_bad_input(void **state)
{
    (void)state;
    td_error err;
    assert_null(td_modal_campbell_alloc(0, &err));
    assert_int_equal(err.code, TD_EUSAGE);
    ross_solver rs = {.ini = "fixtures/ross-reference-rotor.ini", .method = TD_MODAL_DENSE};
    td_modal_mode modes[4];
    const td_modal *w = NULL;
    size_t n = 0;
    assert_int_equal(ross_solve(&rs, 100, &w, modes, 4, &n, &err), TD_OK);
    td_modal_campbell *c = td_modal_campbell_alloc(td_modal_n_dof(w), &err);
    assert_int_equal(td_modal_campbell_add(c, 100, w, modes, n, &err), TD_OK);
    /* Speeds must increase. */
    assert_int_equal(td_modal_campbell_add(c, 100, w, modes, n, &err), TD_EINVAL);
    td_modal_campbell *c2 = td_modal_campbell_alloc(td_modal_n_dof(w) + 1, &err);
    assert_int_equal(td_modal_campbell_add(c2, 100, w, modes, n, &err), TD_EINVAL);
    assert_null(td_modal_campbell_mode(c, 5, 0));
    assert_true(isnan(td_modal_campbell_mac(c, 0, 0)));
    td_modal_campbell_free(c);
    td_modal_campbell_free(c2);
    td_modal_campbell_free(NULL);
    ross_solver_drop(&rs);
}

/* Through the program: the K-60 train on oil films (the case, a
 * first mode with damping ratio -0.0085 at 3000 rpm) is warned on stderr
 * and named in the JSON; the count asked for and found is reported; the
 * rigid-link K-60 has no unstable mode and no such warning. */
static void program_warns_unstable_mode_and_counts_modes(void **state)
{
    (void)state;
    const char *films = "--set 'bearing B1.model=film' --set 'bearing B2.model=film' "
                        "--set 'bearing B3.model=film' --set 'bearing B4.model=film'";
    char cmd[2048], *out = NULL, *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --modal --modes 6 --json - %s fixtures/k60-twc-healthy-40mw.ini",
             td_test_bin("simulate"), films);
    assert_int_equal(td_test_run(cmd, &out, &err), 0);
    assert_non_null(strstr(err, "warning: mode 1 ("));
    assert_non_null(strstr(err, "forward whirl, lateral) is unstable at 3000 rpm"));
    assert_non_null(strstr(err, "6 modes requested, 6 found (sparse eigensolver)"));
    assert_non_null(strstr(out, "\"modes_requested\": 6"));
    assert_non_null(strstr(out, "\"modes_found\": 6"));
    const char *u = strstr(out, "\"unstable_modes\": [");
    assert_non_null(u);
    const char *z = strstr(u, "\"damping_ratio\": ");
    assert_non_null(z);
    td_assert_near(strtod(z + strlen("\"damping_ratio\": "), NULL), -0.0085, 0.0005);
    free(out);
    free(err);
    /* More modes than the ROSS rotor has: found < requested, said so. */
    snprintf(cmd, sizeof cmd, "%s --modal --modes 500 --json - fixtures/ross-reference-rotor.ini",
             td_test_bin("simulate"));
    assert_int_equal(td_test_run(cmd, &out, &err), 0);
    assert_non_null(strstr(err, "500 modes asked for, the model has"));
    assert_null(strstr(err, "unstable"));
    assert_non_null(strstr(out, "\"modes_requested\": 500"));
    free(out);
    free(err);
    snprintf(cmd, sizeof cmd, "%s --modal --modes 0 fixtures/k60.ini", td_test_bin("simulate"));
    assert_int_equal(td_test_run(cmd, NULL, &err), 1);
    assert_non_null(strstr(err, "--modes takes a whole number"));
    free(err);
    snprintf(cmd, sizeof cmd, "%s --campbell 0:100:3 --orders 1,x fixtures/k60.ini",
             td_test_bin("simulate"));
    assert_int_equal(td_test_run(cmd, NULL, &err), 1);
    assert_non_null(strstr(err, "--orders takes"));
    free(err);
}

/* The case through the program: the K-60 Campbell over 41 speeds
 * finds its 1X critical speeds (a crossing per low mode, each a fixed point
 * f = n / 60 of a fresh --modal solve within 0.5 %, the interpolation error
 * on a 100 rpm grid), writes the same diagram as an HTML page with the
 * crossing table, and no onset on the paper's linear bearings. */
static void k60_campbell_critical_speeds(void **state)
{
    (void)state;
    const char *dir = td_test_tmpdir();
    char csv[1100], html[1100], cmd[4096], *out = NULL, *err = NULL;
    snprintf(csv, sizeof csv, "%s/k60-campbell.csv", dir);
    snprintf(html, sizeof html, "%s/k60-campbell.html", dir);
    snprintf(cmd, sizeof cmd, "%s --campbell 0:4000:41 --csv %s --html %s fixtures/k60.ini",
             td_test_bin("simulate"), csv, html);
    assert_int_equal(td_test_run(cmd, NULL, &err), 0);
    assert_non_null(strstr(err, "41 speeds, 16 modes requested per speed, at least 16 found "
                                "(sparse eigensolver)"));
    assert_non_null(strstr(err, "0 onsets of instability"));
    free(err);
    char *text = td_test_slurp(csv, NULL);
    assert_non_null(text);
    const char *head = "critical_speed_rpm,order,mode,freq_hz,whirl,forward_share,type,"
                       "damping_ratio,log_dec\n";
    const char *p = strstr(text, head);
    assert_non_null(p);
    p += strlen(head);
    int nlat = 0;
    double last = 0;
    for (; *p != '\0' && *p != '\n'; p = strchr(p, '\n') + 1) {
        double rpm = 0, f = 0;
        unsigned mode = 0;
        char whirl[16] = "", rest[128] = "";
        assert_int_equal(sscanf(p, "%lf,1X,%u,%lf,%15[a-z],%127s", &rpm, &mode, &f, whirl, rest),
                         5);
        assert_true(rpm >= last);
        last = rpm;
        td_assert_rel(f, rpm / 60.0, 1e-4);
        if (strstr(rest, "lateral") == NULL || nlat >= 3) {
            nlat += strstr(rest, "lateral") != NULL;
            continue;
        }
        nlat++;
        snprintf(cmd, sizeof cmd, "%s --modal --modes 16 --speed-rpm %.6f --json - "
                 "fixtures/k60.ini", td_test_bin("simulate"), rpm);
        assert_int_equal(td_test_run(cmd, &out, NULL), 0);
        double best = INFINITY;
        for (const char *q = strstr(out, "\"freq_hz\": "); q != NULL;
             q = strstr(q + 1, "\"freq_hz\": ")) {
            double g = strtod(q + strlen("\"freq_hz\": "), NULL);
            if (fabs(g - rpm / 60) < fabs(best - rpm / 60))
                best = g;
        }
        td_assert_rel(best, rpm / 60, 0.005);
        free(out);
    }
    print_message("K-60: %d lateral 1X critical speeds in 0-4000 rpm\n", nlat);
    assert_true(nlat >= 5);
    free(text);
    char *page = td_test_slurp(html, NULL);
    assert_non_null(page);
    assert_non_null(strstr(page, "<table id=crossings>"));
    assert_non_null(strstr(page, "var CB={rpm:[0,100,"));
    assert_non_null(strstr(page, "mode 1 ("));
    free(page);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(k60_campbell_critical_speeds),
    cmocka_unit_test(program_warns_unstable_mode_and_counts_modes),
    cmocka_unit_test(sparse_matches_dense_ross),
    cmocka_unit_test(sparse_matches_dense_k60),
    cmocka_unit_test(method_by_size),
    cmocka_unit_test(log_dec_is_decay_per_cycle),
    cmocka_unit_test(ross_campbell_tracks_match_ross),
    cmocka_unit_test(ross_crossings_are_fixed_points),
    cmocka_unit_test(instability_onset_matches_dense_bisection),
    cmocka_unit_test(campbell_rejects_bad_input),
};
TD_TEST_MAIN("modal_campbell", tests)
