/* The force-element handler table (src/simulate/element.h) and what it
 * opens (issue 17 item 1): a train with film bearings and no toothed
 * coupling (fixtures/k60-link-film.ini, the K-60 on its linear link)
 * finds its static equilibrium and simulates, and its free motion about
 * that equilibrium is --modal's mode (frequency and growth) to a stated
 * tolerance; each element's linearisation is minus its own Jacobian; the
 * return codes: a fatal code stops with a message naming the bearing, a
 * recoverable one cuts the static Newton step. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"
#include "tdtrain.h"

#include <complex.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "simulate/train.h"
#include "turbodiag/film.h"
#include "turbodiag/modal.h"
#include "turbodiag/newmark.h"

#define FIXTURE "fixtures/k60-link-film.ini"
#define PI 3.14159265358979323846
#define TOOTHED "fixtures/k60-twc-healthy-40mw.ini"

static td_machine *load(const char *path, const char *set)
{
    td_machine_override ov[1] = {{set}};
    return td_test_machine_load(path, ov, set != NULL ? 1 : 0);
}

/* The link train's elements are its four films, each on its journal and
 * pedestal (16 block DOFs, no coupling); at the static state they carry
 * the weight of both rotors and the link's semi-coupling disks to the
 * solver's tolerance, every journal inside its bore. */
static void test_link_film_static(void **state)
{
    (void)state;
    td_machine *m = load(FIXTURE, NULL);
    td_simulate_train *tr = td_test_train_static(m);
    assert_int_equal(tr->toothed, 0);
    assert_null(tr->cm);
    assert_int_equal(tr->nel, 4);
    assert_int_equal(tr->nblock, 16);
    /* The integrator's block: each film on its journal relative to its
     * pedestal (the journal DOFs with the pedestal's as partners). */
    assert_int_equal(tr->lr_n, 8);
    for (size_t i = 0; i < tr->nel; i++)
        for (int a = 0; a < 2; a++) {
            assert_int_equal(tr->lr_dofs[2 * i + (size_t)a], tr->el[i].dof[a]);
            assert_int_equal(tr->lr_partner[2 * i + (size_t)a], tr->el[i].dof[2 + a]);
        }
    const td_fe_model *md = tr->md;
    int32_t n = md->n_dof;
    double *F = malloc((size_t)n * sizeof *F), *qd = calloc((size_t)n, sizeof *qd);
    assert_int_equal(td_simulate_train_force(tr, 0.0, tr->q_static, qd, F, NULL, NULL), 0);
    double weight = 0, film_z = 0;
    for (size_t r = 0; r < md->nrotors; r++)
        for (size_t k = 0; k < md->rotors[r].nodes; k++)
            weight -= md->f_gravity_n[td_fe_model_node_dof(md, r, k, TD_FE_W)];
    for (size_t i = 0; i < tr->nel; i++) {
        const td_element *e = &tr->el[i];
        assert_ptr_equal(e->kind, &td_element_film_kind);
        film_z += F[e->dof[1]];
        double x = tr->q_static[e->dof[0]] - tr->q_static[e->dof[2]];
        double z = tr->q_static[e->dof[1]] - tr->q_static[e->dof[3]];
        double c = td_element_film_clearance_m(e);
        print_message("bearing %s: journal (%.1f, %.1f) um, eps %.3f\n",
                      m->bearings[e->bearing].name, x * 1e6, z * 1e6, hypot(x, z) / c);
        assert_true(hypot(x, z) < 0.9 * c);
    }
    print_message("link train: weight %.1f kN, carried by the films %.1f kN\n", weight / 1e3,
                  film_z / 1e3);
    td_assert_rel(film_z, weight, 1e-8);
    free(F), free(qd);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* Each element's linearisation is minus its own Jacobian at the static
 * state (the films' eight coefficients spread over journal and pedestal),
 * and the coupling's is its equivalent linear stiffness. */
static void test_linearise_is_the_jacobian(void **state)
{
    (void)state;
    td_machine *m = load(TOOTHED, "bearing B2.model=film");
    td_simulate_train *tr = td_test_train_static(m);
    assert_int_equal(tr->nel, 2);
    for (size_t i = 0; i < tr->nel; i++) {
        td_element *e = &tr->el[i];
        const int nd = e->ndof;
        double q[TD_ELEMENT_MAX_DOF], v[TD_ELEMENT_MAX_DOF] = {0}, F[TD_ELEMENT_MAX_DOF];
        double J[256], Jd[256], K[256], C[256];
        for (int a = 0; a < nd; a++)
            q[a] = tr->q_static[e->dof[a]];
        td_error err;
        assert_int_equal(e->kind->linearise(e->self, q, K, C, &err), TD_ELEMENT_OK);
        if (e->kind == &td_element_toothed_kind) {
            double lin[TD_COUPLING_NDOF * TD_COUPLING_NDOF];
            td_coupling_linear_stiffness(tr->cm, lin);
            for (int k = 0; k < nd * nd; k++) {
                assert_true(K[k] == lin[k]);
                assert_true(C[k] == 0.0);
            }
            continue;
        }
        assert_int_equal(e->kind->eval(e->self, 0.0, q, v, F, J, Jd, &err), TD_ELEMENT_OK);
        for (int k = 0; k < nd * nd; k++) {
            assert_true(K[k] == -J[k]);
            assert_true(C[k] == -Jd[k]);
        }
        /* Newton's third law: the pedestal gets the journal's reaction. */
        assert_true(F[2] == -F[0] && F[3] == -F[1]);
    }
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* Mode 1 of --modal on the link train (through bin/simulate's JSON). */
static void modal_mode1(double *freq_hz, double *undamped_hz, double *zeta)
{
    char cmd[2048], path[1100];
    snprintf(path, sizeof path, "%s/link-film-modes.json", td_test_tmpdir());
    snprintf(cmd, sizeof cmd, "%s --modal --json %s %s", td_test_bin("simulate"), path, FIXTURE);
    char *err = NULL;
    int rc = td_test_run(cmd, NULL, &err);
    if (rc != 0)
        print_error("%s\n", err);
    free(err);
    assert_int_equal(rc, 0);
    json_error_t jerr;
    json_t *doc = json_load_file(path, 0, &jerr);
    assert_non_null(doc);
    json_t *m1 = json_array_get(json_object_get(doc, "modes"), 0);
    assert_non_null(m1);
    *freq_hz = json_real_value(json_object_get(m1, "freq_hz"));
    *undamped_hz = json_real_value(json_object_get(m1, "undamped_hz"));
    *zeta = json_real_value(json_object_get(m1, "damping_ratio"));
    json_decref(doc);
}

/* Amplitude of the free motion (m or rad on the largest entry of the mode
 * shape, normalised to 1): small against the 350 um clearance, so the
 * film's nonlinearity (relative size ~ EPS / c) stays below 1e-3, and large
 * against the Newton tolerance's force error over the film stiffness. */
#define EPS 1e-7
/* Time the free motion is followed: about 2.3 periods of the 22.8 Hz mode. */
#define FOLLOW_S 0.1
/* Largest deviation of the simulated free motion from the modal solution
 * EPS Re(phi e^{lambda t}), relative to EPS: the nonlinearity (~ EPS / e c
 * ~ 1e-3 at most), Newmark's period error ((omega dt)^2 / 12 ~ 2e-7 per
 * radian) and the Newton tolerance.  Measured: 1.0e-4. */
#define FREE_TOL 1e-3

/* The linearised modes match --modal: the nonlinear link train (films
 * evaluated at every Newton iteration), started from its static state
 * displaced along --modal's first mode shape phi with the velocity
 * lambda phi, moves as EPS Re(phi e^{lambda t}) with --modal's eigenvalue
 * lambda (frequency and damping ratio, the growth of this mode unstable at
 * 3000 rpm: the cylindrical bores whirl), over every DOF.  The mode shape
 * comes from the library's linear train (the model --modal solves); its
 * frequency equals the JSON's. */
static void test_free_motion_is_the_modal_mode(void **state)
{
    (void)state;
    double f_hz, fn_hz, zeta;
    modal_mode1(&f_hz, &fn_hz, &zeta);
    td_machine *m = load(FIXTURE, NULL);
    td_error err;
    td_simulate_train *lin = td_simulate_train_alloc(m, TD_TRAIN_LINEAR, &err);
    assert_non_null(lin);
    td_modal *mo = td_modal_alloc(lin->md, &err);
    assert_non_null(mo);
    td_modal_mode modes[2];
    size_t nm = 0;
    assert_int_equal(td_modal_solve(mo, m->speed_rad_s, modes, 2, &nm, &err), TD_OK);
    td_assert_rel(modes[0].freq_hz, f_hz, 1e-9);
    const int32_t n = lin->md->n_dof;
    double *re = malloc((size_t)n * sizeof *re), *im = malloc((size_t)n * sizeof *im);
    assert_int_equal(td_modal_shape(mo, 0, re, im, &err), TD_OK);
    const double complex lam = -zeta * 2.0 * PI * fn_hz + I * 2.0 * PI * f_hz;

    td_simulate_train *tr = td_test_train_static(m);
    const td_fe_model *md = tr->md;
    assert_int_equal(md->n_dof, n);
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, m->sim.dt_s);
    cfg.newton_tol = 1e-10;
    cfg.force = td_simulate_train_force;
    cfg.force_user = tr;
    cfg.jac_pattern = tr->jac;
    cfg.block_dofs = tr->block;
    cfg.block_n = tr->nblock;
    const td_sparse_csc *parts[2] = {md->C, md->G};
    const double coef[2] = {1.0, m->speed_rad_s};
    td_sparse_csc *D = td_sparse_csc_union_pattern(parts, 2, &err);
    assert_non_null(D);
    td_sparse_csc_lincomb_into(D, parts, coef, 2);
    td_newmark *nmk = td_newmark_alloc(&cfg, md->M, D, md->K, &err);
    if (nmk == NULL)
        print_error("%s\n", err.msg);
    assert_non_null(nmk);
    memcpy(td_newmark_load(nmk), md->f_gravity_n, (size_t)n * sizeof(double));
    double *q = malloc((size_t)n * sizeof *q), *qd = malloc((size_t)n * sizeof *qd);
    for (int32_t i = 0; i < n; i++) {
        double complex phi = re[i] + I * im[i];
        q[i] = tr->q_static[i] + EPS * creal(phi);
        qd[i] = EPS * creal(lam * phi);
    }
    assert_int_equal(td_newmark_set_state(nmk, 0.0, q, qd, &err), TD_OK);
    const long steps = lround(FOLLOW_S / m->sim.dt_s), every = lround(1e-3 / m->sim.dt_s);
    double worst = 0, peak = 0;
    for (long s = 1; s <= steps; s++) {
        td_status st = td_newmark_step(nmk, &err);
        if (st != TD_OK)
            print_error("%s\n", err.msg);
        assert_int_equal(st, TD_OK);
        if (s % every != 0)
            continue;
        const double t = td_newmark_t(nmk), *qt = td_newmark_q(nmk);
        const double complex g = cexp(lam * t);
        for (int32_t i = 0; i < n; i++) {
            double want = EPS * creal((re[i] + I * im[i]) * g);
            worst = fmax(worst, fabs(qt[i] - tr->q_static[i] - want));
            peak = fmax(peak, fabs(want));
        }
    }
    print_message("--modal mode 1: %.4f Hz, damping ratio %.5f; free motion of the nonlinear "
                  "link train over %.2f s: largest deviation %.3g of the amplitude (tolerance "
                  "%.0e), peak %.3g of it\n",
                  f_hz, zeta, FOLLOW_S, worst / EPS, FREE_TOL, peak / EPS);
    assert_true(worst / EPS < FREE_TOL);
    /* The comparison has teeth: a frequency 0.1 % off (a phase error of
     * 2 pi 0.001 f T) or a damping ratio 0.001 off (an amplitude error of
     * 0.001 2 pi f T) after two periods misses by more than the
     * tolerance. */
    assert_true(2.0 * PI * 0.001 * f_hz * FOLLOW_S > FREE_TOL);
    free(q), free(qd), free(re), free(im);
    td_newmark_free(nmk);
    td_sparse_csc_free(D);
    td_modal_free(mo);
    td_simulate_train_free(lin);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* Through bin/simulate: the link train on films runs (exit 0), its
 * summary.json names each bearing's model, and each film's coefficients
 * at the static place are the train's. */
/* The toothed K-60 on film bearings (the 26-DOF block of bench_train)
 * stepped on the relative block (18: the coupling's 10, each film's 2)
 * and on the full block of absolute DOFs: the same Newton work and the
 * same trajectory to round-off, measured against what the Newton
 * tolerance itself allows (the full block at newton_tol / 100 departs by
 * about 4e-6 of the motion about the static state over these steps, the
 * relative block by about 4e-8): within 1e-6 of the motion and within a
 * tenth of the tolerance's own deviation. */
#define REL_STEPS 3000
#define REL_TOL 1e-6

/* relative 0: the full block; 1: the relative block; 2: the full block at
 * newton_tol / 100. */
static td_newmark *toothed_film_newmark(const td_simulate_train *tr, const td_machine *m,
                                        const td_sparse_csc *D, int relative)
{
    const td_fe_model *md = tr->md;
    td_newmark_config cfg;
    td_newmark_config_init(&cfg, m->sim.dt_s);
    cfg.force = td_simulate_train_force;
    cfg.force_user = (void *)(uintptr_t)tr;
    if (relative == 2)
        cfg.newton_tol *= 1e-2;
    cfg.jac_pattern = tr->jac;
    cfg.block_dofs = relative == 1 ? tr->lr_dofs : tr->block;
    cfg.block_n = relative == 1 ? tr->lr_n : tr->nblock;
    cfg.block_partner = relative == 1 ? tr->lr_partner : NULL;
    td_error err;
    td_newmark *nm = td_newmark_alloc(&cfg, md->M, D, md->K, &err);
    if (nm == NULL)
        print_error("%s\n", err.msg);
    assert_non_null(nm);
    const int32_t n = md->n_dof;
    double *P = td_newmark_load(nm), *qd = calloc((size_t)n, sizeof *qd);
    for (int32_t i = 0; i < n; i++)
        P[i] = md->f_gravity_n[i] + tr->f_torque_n[i];
    assert_int_equal(td_newmark_set_state(nm, 0.0, tr->q_static, qd, &err), TD_OK);
    free(qd);
    return nm;
}

static void test_relative_block_is_the_full_block(void **state)
{
    (void)state;
    td_machine_override ov[4] = {{"bearing B1.model=film"}, {"bearing B2.model=film"},
                                 {"bearing B3.model=film"}, {"bearing B4.model=film"}};
    td_error err;
    td_machine *m = td_test_machine_load(TOOTHED, ov, 4);
    td_simulate_train *tr = td_test_train_static(m);
    assert_int_equal(tr->nblock, 26);
    assert_int_equal(tr->lr_n, 18);
    const td_fe_model *md = tr->md;
    const td_sparse_csc *parts[2] = {md->C, md->G};
    const double coef[2] = {1.0, m->speed_rad_s};
    td_sparse_csc *D = td_sparse_csc_union_pattern(parts, 2, &err);
    assert_non_null(D);
    td_sparse_csc_lincomb_into(D, parts, coef, 2);
    td_newmark *full = toothed_film_newmark(tr, m, D, 0), *rel = toothed_film_newmark(tr, m, D, 1);
    td_newmark *tight = toothed_film_newmark(tr, m, D, 2);
    const int32_t n = md->n_dof;
    double dev = 0, amp = 0, tdev = 0;
    for (int s = 0; s < REL_STEPS; s++) {
        td_status st = td_newmark_step(full, &err);
        if (st == TD_OK)
            st = td_newmark_step(rel, &err);
        if (st == TD_OK)
            st = td_newmark_step(tight, &err);
        if (st != TD_OK)
            print_error("%s\n", err.msg);
        assert_int_equal(st, TD_OK);
        const double *a = td_newmark_q(full), *b = td_newmark_q(rel), *c = td_newmark_q(tight);
        for (int32_t i = 0; i < n; i++) {
            dev = fmax(dev, fabs(a[i] - b[i]));
            tdev = fmax(tdev, fabs(a[i] - c[i]));
            amp = fmax(amp, fabs(a[i] - tr->q_static[i]));
        }
    }

    const long itf = td_newmark_total_iterations(full), itr = td_newmark_total_iterations(rel);
    print_message("toothed K-60 on films, %d steps: relative block (%d) vs full block (%d): "
                  "largest deviation %.3g of the motion (%.3g m), the full block at newton_tol "
                  "/ 100 %.3g; Newton iterations %ld vs %ld\n",
                  REL_STEPS, tr->lr_n, tr->nblock, dev / amp, amp, tdev / amp, itr, itf);
    assert_true(amp > 0);
    assert_true(dev / amp < REL_TOL);
    assert_true(dev < 0.1 * tdev);
    assert_true(labs(itr - itf) <= itf / 100);
    td_newmark_free(full);
    td_newmark_free(rel);
    td_newmark_free(tight);
    td_sparse_csc_free(D);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

static void test_link_film_program(void **state)
{
    (void)state;
    char cmd[2048], dir[1024], path[1100];
    snprintf(dir, sizeof dir, "%s/link-film-run", td_test_tmpdir());
    snprintf(cmd, sizeof cmd, "%s -o %s --duration-s 0.02 --warmup-s 0.01 %s",
             td_test_bin("simulate"), dir, FIXTURE);
    char *err = NULL;
    int rc = td_test_run(cmd, NULL, &err);
    if (rc != 0)
        print_error("%s\n", err);
    free(err);
    assert_int_equal(rc, 0);
    snprintf(path, sizeof path, "%s/summary.json", dir);
    json_error_t jerr;
    json_t *doc = json_load_file(path, 0, &jerr);
    assert_non_null(doc);
    td_machine *m = load(FIXTURE, NULL);
    td_simulate_train *tr = td_test_train_static(m);
    json_t *bs = json_object_get(doc, "bearings");
    assert_int_equal(json_array_size(bs), 4);
    for (size_t i = 0; i < 4; i++) {
        json_t *b = json_array_get(bs, i);
        assert_string_equal(json_string_value(json_object_get(b, "model")), "film");
        double K[4], C[4];
        assert_int_equal(td_simulate_train_film_coefficients(tr, i, K, C), TD_OK);
        json_t *co = json_object_get(b, "coefficients_at_static");
        td_assert_rel(json_real_value(json_object_get(co, "kyy_n_m")), K[0], 1e-8);
        td_assert_rel(json_real_value(json_object_get(co, "czz_n_s_m")), C[3], 1e-8);
        double sz = json_real_value(json_object_get(b, "static_journal_z_m"));
        td_assert_rel(sz, tr->q_static[tr->el[i].dof[1]] - tr->q_static[tr->el[i].dof[3]],
                      1e-8);
    }
    json_decref(doc);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* A speed ramp on a film bearing is refused (exit 2) naming the file, the
 * line and the bearing, and writes nothing. */
static void test_film_ramp_refused(void **state)
{
    (void)state;
    char cmd[2048], dir[1024];
    snprintf(dir, sizeof dir, "%s/link-film-ramp", td_test_tmpdir());
    snprintf(cmd, sizeof cmd,
             "%s -o %s --set 'simulation.speed_end_rpm=2000' "
             "--set 'simulation.ramp_rpm_per_s=100' %s",
             td_test_bin("simulate"), dir, FIXTURE);
    char *err = NULL;
    assert_int_equal(td_test_run(cmd, NULL, &err), 2);
    print_message("%s", err);
    assert_non_null(strstr(err, FIXTURE ":"));
    assert_non_null(strstr(err, "bearing B1: a speed ramp"));
    assert_true(td_test_count_files(dir) <= 0);
    free(err);
}

/* An oil far too thin to carry B3's load on the link train: the static
 * solve (each step cut to stay inside the bore) ends with the journal
 * pressed against it, exit 6 naming the file, line and bearing, and
 * nothing written. */
static void test_link_film_too_thin(void **state)
{
    (void)state;
    char cmd[2048], dir[1024];
    snprintf(dir, sizeof dir, "%s/link-film-thin", td_test_tmpdir());
    snprintf(cmd, sizeof cmd,
             "%s -o %s --duration-s 0.01 --set 'bearing B3.viscosity_pa_s=1e-6' %s",
             td_test_bin("simulate"), dir, FIXTURE);
    char *err = NULL;
    assert_int_equal(td_test_run(cmd, NULL, &err), 6);
    print_message("%s", err);
    assert_non_null(strstr(err, FIXTURE ":139: bearing B3: no static equilibrium"));
    assert_true(td_test_count_files(dir) <= 0);
    free(err);
}

/* A fatal code (a journal state that is not finite) stops the force
 * callback and the static solve at once (no cut), and the train's message
 * names the file, the line and the bearing; a recoverable one (the journal
 * through its bore) is TD_ELEMENT_RETRY with its own message. */
static void test_element_codes(void **state)
{
    (void)state;
    td_machine *m = load(FIXTURE, NULL);
    td_simulate_train *tr = td_test_train_static(m);
    const int32_t n = tr->md->n_dof;
    double *q = malloc((size_t)n * sizeof *q), *qd = calloc((size_t)n, sizeof *qd);
    double *F = malloc((size_t)n * sizeof *F);
    td_error err;
    memcpy(q, tr->q_static, (size_t)n * sizeof *q);
    q[tr->el[1].dof[0]] = NAN; /* bearing B2's journal */
    assert_true(td_simulate_train_force(tr, 0.25, q, qd, F, NULL, NULL) < 0);
    assert_int_equal(tr->fail_rc, TD_ELEMENT_FATAL);
    assert_int_equal(tr->fail_el, 1);
    err.code = TD_OK;
    assert_int_equal(td_simulate_train_error(tr, &err), TD_EDIVERGED);
    print_message("fatal: %s\n", err.msg);
    assert_non_null(strstr(err.msg, FIXTURE ":"));
    assert_non_null(strstr(err.msg, "bearing B2: the journal state is not finite at t = 0.25 s"));
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    sc.force = td_simulate_train_force;
    sc.force_user = tr;
    sc.jac_pattern = tr->jac;
    int it = -1;
    assert_int_equal(td_newmark_static_solve(&sc, tr->md->K, tr->md->f_gravity_n, q, &it, &err),
                     TD_EINVAL);
    assert_int_equal(it, 0);
    assert_int_equal(td_simulate_train_error(tr, &err), TD_EDIVERGED);
    assert_non_null(strstr(err.msg, "bearing B2"));
    /* B3's journal 1.5 clearances from the bore centre. */
    memcpy(q, tr->q_static, (size_t)n * sizeof *q);
    q[tr->el[2].dof[1]] += 1.5 * td_element_film_clearance_m(&tr->el[2]);
    assert_int_equal(td_simulate_train_force(tr, 0.5, q, qd, F, NULL, NULL), TD_ELEMENT_RETRY);
    assert_int_equal(td_simulate_train_error(tr, &err), TD_EDIVERGED);
    print_message("recoverable: %s\n", err.msg);
    assert_non_null(strstr(err.msg, "bearing B3: the journal reached the bore at t = 0.5 s"));
    /* A later good call clears the record. */
    assert_int_equal(td_simulate_train_force(tr, 0.5, tr->q_static, qd, F, NULL, NULL), 0);
    assert_int_equal(tr->fail_rc, 0);
    free(q), free(qd), free(F);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* A one-DOF spring k q = P + F(q) against a wall at q = 1, F = w (1 - 1 /
 * (1 - q)), defined only for q < 1 (like a film inside its clearance).
 * From q = 0 the first full Newton step goes to q = 5, through the wall:
 * the callback's positive code there cuts the step (5 -> 2.5 -> 1.25 ->
 * 0.625) and Newton converges to the root; the same state with a negative
 * code stops the solve. */
typedef struct wall {
    double w;
    int code; /* returned outside the domain */
    int outside_calls;
} wall;

static int wall_force(void *user, double t_s, const double *q, const double *qd, double *F,
                      double *dFdq, double *dFdqd)
{
    (void)t_s, (void)qd, (void)dFdqd;
    wall *wl = user;
    if (!(q[0] < 1.0)) {
        wl->outside_calls++;
        return wl->code;
    }
    F[0] = wl->w * (1.0 - 1.0 / (1.0 - q[0]));
    if (dFdq != NULL)
        dFdq[0] = -wl->w / ((1.0 - q[0]) * (1.0 - q[0]));
    return 0;
}

static void test_positive_code_cuts_the_step(void **state)
{
    (void)state;
    td_error err;
    td_sparse_triplet *t = td_sparse_triplet_alloc(1, 1, 1, &err);
    assert_int_equal(td_sparse_triplet_add(t, 0, 0, 1.0, &err), TD_OK);
    td_sparse_csc *K = td_sparse_csc_from_triplet(t, &err);
    td_sparse_csc *J = td_sparse_csc_from_triplet(t, &err);
    td_sparse_triplet_free(t);
    const double P = 10.0;
    wall wl = {.w = 1.0, .code = TD_ELEMENT_RETRY};
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    sc.force = wall_force;
    sc.force_user = &wl;
    sc.jac_pattern = J;
    double q = 0.0;
    int it = 0;
    td_status st = td_newmark_static_solve(&sc, K, &P, &q, &it, &err);
    if (st != TD_OK)
        print_error("%s\n", err.msg);
    assert_int_equal(st, TD_OK);
    /* q = P + w (1 - 1 / (1 - q)): (1 - q)(11 - q) = 1, q = 6 - sqrt(26). */
    print_message("wall: %d iterations, %d trial points through the wall, q = %.12f\n", it,
                  wl.outside_calls, q);
    td_assert_near(q, 6.0 - sqrt(26.0), 1e-9);
    assert_true(wl.outside_calls >= 3); /* 5, 2.5, 1.25 at least */
    wl = (wall){.w = 1.0, .code = TD_ELEMENT_FATAL};
    q = 0.0;
    assert_int_equal(td_newmark_static_solve(&sc, K, &P, &q, &it, &err), TD_EINVAL);
    assert_int_equal(wl.outside_calls, 1);
    assert_non_null(strstr(err.msg, "force callback failed (returned -1)"));
    td_sparse_csc_free(K);
    td_sparse_csc_free(J);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_link_film_static),
    cmocka_unit_test(test_linearise_is_the_jacobian),
    cmocka_unit_test(test_free_motion_is_the_modal_mode),
    cmocka_unit_test(test_relative_block_is_the_full_block),
    cmocka_unit_test(test_link_film_program),
    cmocka_unit_test(test_film_ramp_refused),
    cmocka_unit_test(test_link_film_too_thin),
    cmocka_unit_test(test_element_codes),
    cmocka_unit_test(test_positive_code_cuts_the_step),
};

TD_TEST_MAIN("elements", tests)
