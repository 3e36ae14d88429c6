/* The K-60 train on nonlinear oil-film bearings (model = film): the
 * static equilibrium's force balance (the films carry
 * the rotors' weight), each journal at its own film's equilibrium, and the
 * error paths of the film bearing in the machine description and in the
 * programs (the assembled Jacobian is checked in tests/test_train.c). */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"
#include "tdtrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "simulate/train.h"
#include "turbodiag/film.h"

#define FIXTURE "fixtures/k60-twc-healthy-40mw.ini"

static const char *const film_sets[] = {"bearing B1.model=film", "bearing B2.model=film",
                                        "bearing B3.model=film", "bearing B4.model=film"};

static td_machine *load_film(const char *extra)
{
    td_machine_override ov[6] = {{NULL}};
    size_t n = 0;
    for (; n < 4; n++)
        ov[n].assignment = film_sets[n];
    if (extra != NULL)
        ov[n++].assignment = extra;
    return td_test_machine_load(FIXTURE, ov, n);
}

/* At the static state the four films carry the weight of both rotors and
 * semi-couplings (every vertical load on the rotor DOFs), to the solver's
 * tolerance, and each journal sits where its film alone balances the load
 * it carries (td_film_equilibrium under that load gives the same place). */
static void test_film_static_balance(void **state)
{
    (void)state;
    td_machine *m = load_film(NULL);
    td_simulate_train *tr = td_test_train_static(m);
    const td_fe_model *md = tr->md;
    int32_t n = md->n_dof;
    double *F = malloc((size_t)n * sizeof *F), *qd = calloc((size_t)n, sizeof *qd);
    assert_int_equal(td_simulate_train_force(tr, 0.0, tr->q_static, qd, F, NULL, NULL), 0);
    double weight = 0, film_z = 0;
    for (size_t r = 0; r < md->nrotors; r++)
        for (size_t k = 0; k < md->rotors[r].nodes; k++)
            weight -= md->f_gravity_n[td_fe_model_node_dof(md, r, k, TD_FE_W)];
    for (size_t i = 0; i < tr->nel; i++) {
        if (tr->el[i].kind != &td_element_film_kind)
            continue;
        size_t b = tr->el[i].bearing;
        int32_t jy = td_fe_model_journal_dof(md, b, 0), jz = td_fe_model_journal_dof(md, b, 1);
        int32_t py = td_fe_model_pedestal_dof(md, b, 0), pz = td_fe_model_pedestal_dof(md, b, 1);
        film_z += F[jz];
        double x[2] = {tr->q_static[jy] - tr->q_static[py], tr->q_static[jz] - tr->q_static[pz]};
        double W[2] = {-F[jy], -F[jz]}, xe[2];
        td_error err;
        assert_int_equal(td_film_equilibrium(td_element_film(&tr->el[i]), m->speed_rad_s, W, xe, &err), TD_OK);
        td_assert_near(x[0], xe[0], 1e-9);
        td_assert_near(x[1], xe[1], 1e-9);
        double c = m->bearings[b].radial_clearance_m;
        print_message("bearing %s: load %.1f kN, journal (%.1f, %.1f) um, eps %.3f\n",
                      m->bearings[b].name, hypot(W[0], W[1]) / 1e3, x[0] * 1e6, x[1] * 1e6,
                      hypot(x[0], x[1]) / c);
        assert_true(hypot(x[0], x[1]) < c);
    }
    print_message("rotor weight %.1f kN, carried by the films %.1f kN\n", weight / 1e3,
                  film_z / 1e3);
    td_assert_rel(film_z, weight, 1e-8);
    free(F), free(qd);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* A film bearing without its geometry, a bad model name, a bad preload,
 * and a viscosity far too low for the load (the journal reaches the bore
 * in the static solve): each a message naming the file, line or bearing. */
static void test_film_errors(void **state)
{
    (void)state;
    td_error err;
    td_machine_override ov[2] = {{"bearing B2.model=fluid"}, {NULL}};
    assert_null(td_machine_load(FIXTURE, ov, 1, &err));
    assert_non_null(strstr(err.msg, "bearing model must be linear or film (got 'fluid')"));
    ov[0].assignment = "bearing B2.preload=1";
    assert_null(td_machine_load(FIXTURE, ov, 1, &err));
    assert_non_null(strstr(err.msg, "preload"));
    ov[0].assignment = "bearing B2.viscosity_pa_s=-0.02";
    assert_null(td_machine_load(FIXTURE, ov, 1, &err));
    assert_non_null(strstr(err.msg, "viscosity_pa_s must be > 0 (got -0.02)"));
    /* 1e-6 Pa s (a gas): the film cannot carry 135 kN inside 350 um. */
    td_machine *m = load_film("bearing B3.viscosity_pa_s=1e-6");
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    assert_non_null(tr);
    td_status st = td_simulate_train_static(tr, m, &err);
    assert_int_not_equal(st, TD_OK);
    print_message("too thin an oil: %s\n", err.msg);
    assert_non_null(strstr(err.msg, "bearing B3"));
    td_simulate_train_free(tr);
    /* The linear train of --modal linearises the films at that static
     * state, so it fails with the same message. */
    assert_null(td_simulate_train_alloc(m, TD_TRAIN_LINEAR, &err));
    assert_non_null(strstr(err.msg, "linearising the film bearings"));
    assert_non_null(strstr(err.msg, "bearing B3"));
    td_machine_free(m);
}

/* Through bin/simulate: --modal on film bearings writes the modes of the
 * train with the films linearised (stiffer than the paper's coefficients:
 * its lowest mode rises), and a film bearing in a train without a toothed
 * coupling (the K-60 on its linear link) simulates too (issue 17; once a
 * configuration error, see tests/test_elements.c for its physics). */
static double lowest_mode_hz(const char *extra, const char *path)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "%s --modal --json %s %s %s", td_test_bin("simulate"), path, extra,
             FIXTURE);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    json_error_t jerr;
    json_t *doc = json_load_file(path, 0, &jerr);
    assert_non_null(doc);
    json_t *modes = json_object_get(doc, "modes");
    assert_true(json_array_size(modes) >= 10);
    double f = json_real_value(json_object_get(json_array_get(modes, 0), "freq_hz"));
    json_decref(doc);
    return f;
}

static void test_film_modal_and_program_errors(void **state)
{
    (void)state;
    char cmd[2048], dir[1024], p1[1100], p2[1100];
    snprintf(p1, sizeof p1, "%s/modal-linear.json", td_test_tmpdir());
    snprintf(p2, sizeof p2, "%s/modal-film.json", td_test_tmpdir());
    double f_lin = lowest_mode_hz("", p1);
    double f_film = lowest_mode_hz("--set 'bearing B1.model=film' --set 'bearing B2.model=film' "
                                   "--set 'bearing B3.model=film' --set 'bearing B4.model=film'",
                                   p2);
    print_message("lowest mode: %.2f Hz on the paper's coefficients, %.2f Hz on the films\n",
                  f_lin, f_film);
    assert_true(f_film > f_lin);
    snprintf(dir, sizeof dir, "%s/film-notrain", td_test_tmpdir());
    snprintf(cmd, sizeof cmd,
             "%s -o %s --duration-s 0.01 --warmup-s 0.005 --set 'bearing B1.model=film' "
             "--set 'bearing B1.diameter_m=0.3' --set 'bearing B1.length_m=0.3' "
             "--set 'bearing B1.viscosity_pa_s=0.02' fixtures/k60.ini",
             td_test_bin("simulate"), dir);
    char *err = NULL;
    int rc = td_test_run(cmd, NULL, &err);
    if (rc != 0)
        print_error("%s\n", err);
    assert_int_equal(rc, 0);
    assert_true(td_test_count_files(dir) > 0);
    free(err);
}

/* A short time run on film bearings through bin/simulate: summary.json
 * names each bearing's model, and its mean eccentricity ratio is the mean
 * journal position over the clearance, inside the bore; the journals
 * vibrate about the static place the run started from; the film's eight
 * coefficients there are reported. */
static void test_film_run_summary(void **state)
{
    (void)state;
    char cmd[2048], dir[1024], path[1100];
    snprintf(dir, sizeof dir, "%s/film-run", td_test_tmpdir());
    snprintf(cmd, sizeof cmd,
             "%s -o %s --duration-s 0.04 --warmup-s 0.02 --set 'bearing B1.model=film' "
             "--set 'bearing B2.model=film' --set 'bearing B3.model=film' "
             "--set 'bearing B4.model=film' %s",
             td_test_bin("simulate"), dir, FIXTURE);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    snprintf(path, sizeof path, "%s/summary.json", dir);
    json_error_t jerr;
    json_t *doc = json_load_file(path, 0, &jerr);
    assert_non_null(doc);
    json_t *bs = json_object_get(doc, "bearings");
    assert_int_equal(json_array_size(bs), 4);
    for (size_t i = 0; i < 4; i++) {
        json_t *b = json_array_get(bs, i);
        assert_string_equal(json_string_value(json_object_get(b, "model")), "film");
        double c = json_real_value(json_object_get(b, "radial_clearance_m"));
        double my = json_real_value(json_object_get(b, "mean_journal_y_m"));
        double mz = json_real_value(json_object_get(b, "mean_journal_z_m"));
        double sy = json_real_value(json_object_get(b, "static_journal_y_m"));
        double sz = json_real_value(json_object_get(b, "static_journal_z_m"));
        double e = json_real_value(json_object_get(b, "mean_eccentricity_ratio"));
        td_assert_rel(e, hypot(my, mz) / c, 1e-8); /* JSON keeps 10 digits */
        assert_true(e > 0.1 && e < 0.7);
        /* 1X whirl of a few um about the static place */
        td_assert_near(my, sy, 5e-6);
        td_assert_near(mz, sz, 5e-6);
        /* The film linearised where the journal sits: direct stiffness
         * and damping positive, damping symmetric (a property of the
         * Reynolds squeeze term). */
        json_t *co = json_object_get(b, "coefficients_at_static");
        double kyy = json_real_value(json_object_get(co, "kyy_n_m"));
        double kzz = json_real_value(json_object_get(co, "kzz_n_m"));
        double cyz = json_real_value(json_object_get(co, "cyz_n_s_m"));
        double czy = json_real_value(json_object_get(co, "czy_n_s_m"));
        double cyy = json_real_value(json_object_get(co, "cyy_n_s_m"));
        assert_true(kyy > 0 && kzz > 0 && cyy > 0);
        td_assert_rel(cyz, czy, 1e-8);
    }
    json_decref(doc);
}

/* Lowest mode among the Campbell CSV rows at speed rpm, or NAN (the mode
 * column is a track id, stable across speeds, not the frequency rank). */
static double campbell_first_hz(const char *csv, double rpm)
{
    char want[64];
    snprintf(want, sizeof want, "\n%.0f,", rpm);
    double best = NAN;
    for (const char *p = strstr(csv, want); p != NULL; p = strstr(p + 1, want)) {
        const char *q = strchr(p + strlen(want), ',');
        if (q == NULL)
            break;
        double f = strtod(q + 1, NULL);
        if (isnan(best) || f < best)
            best = f;
    }
    return best;
}

/* --campbell on film bearings re-linearises the films at every speed: its
 * 3000 rpm row is --modal's at 3000 rpm, its 1000 rpm row (a lighter
 * film, the journal further out) differs; a range from 0 rpm is refused
 * (exit 2) because a still journal has no film. */
static void test_film_campbell_per_speed(void **state)
{
    (void)state;
    const char *films = "--set 'bearing B1.model=film' --set 'bearing B2.model=film' "
                        "--set 'bearing B3.model=film' --set 'bearing B4.model=film'";
    char cmd[2048], path[1100], *out = NULL, *err = NULL;
    snprintf(cmd, sizeof cmd, "%s --campbell 1000:3000:3 %s %s", td_test_bin("simulate"), films,
             FIXTURE);
    assert_int_equal(td_test_run(cmd, &out, NULL), 0);
    snprintf(path, sizeof path, "%s/campbell-modal.json", td_test_tmpdir());
    double f_modal = lowest_mode_hz(films, path);
    double f3000 = campbell_first_hz(out, 3000), f1000 = campbell_first_hz(out, 1000);
    print_message("film Campbell first mode: %.4f Hz at 1000 rpm, %.4f Hz at 3000 rpm "
                  "(--modal %.4f Hz)\n",
                  f1000, f3000, f_modal);
    td_assert_rel(f3000, f_modal, 1e-6);
    assert_true(fabs(f1000 - f3000) > 0.05 * f3000);
    free(out);
    snprintf(cmd, sizeof cmd, "%s --campbell 0:3000:3 %s %s", td_test_bin("simulate"), films,
             FIXTURE);
    assert_int_equal(td_test_run(cmd, NULL, &err), 2);
    assert_non_null(strstr(err, "needs a running shaft (speed 0 rpm)"));
    free(err);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_film_campbell_per_speed),
    cmocka_unit_test(test_film_run_summary),
    cmocka_unit_test(test_film_modal_and_program_errors),
    cmocka_unit_test(test_film_static_balance),
    cmocka_unit_test(test_film_errors),
};

TD_TEST_MAIN("train_film", tests)
