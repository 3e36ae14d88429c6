/*
 * Modal analysis against ROSS 2.3 (petrobras/ross) on its reference rotor:
 * steel (E 210 GPa, G 81.2 GPa, rho 7850 kg/m^3), solid shaft 0.3 m x 6 m
 * in 12 equal elements, rigid disk at midspan (1000 kg, Ip 200, Id 100
 * kg m^2), a bearing at each end to ground.  ROSS maps our y to its x and
 * our z to its y.  Stated tolerances: frequencies within 1 %, damping
 * ratios within 10 % or 0.0005, whichever is larger.
 */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/modal.h"

#define RPM_TO_RAD_S (3.14159265358979323846 / 30.0)
#define FREQ_REL_TOL 0.01
#define ZETA_REL_TOL 0.10
#define ZETA_ABS_TOL 0.0005
#define MAX_MODES 64

typedef struct ross_case {
    double k[2][2], c[2][2];
} ross_case;

static td_machine *ross_machine(const ross_case *bc)
{
    td_machine *m = calloc(1, sizeof *m);
    m->nmaterials = 1;
    m->materials = calloc(1, sizeof *m->materials);
    m->materials[0] = (td_material){.name = "steel", .density_kg_m3 = 7850.0,
                                    .youngs_modulus_pa = 210e9, .shear_modulus_pa = 81.2e9};
    m->nrotors = 1;
    m->rotors = calloc(1, sizeof *m->rotors);
    td_rotor *r = &m->rotors[0];
    strcpy(r->name, "ross");
    r->nsections = 1;
    r->sections = calloc(1, sizeof *r->sections);
    r->sections[0] = (td_section){.length_m = 6.0, .outer_diameter_m = 0.3, .elements = 12};
    r->ndisks = 1;
    r->disks = calloc(1, sizeof *r->disks);
    r->disks[0] = (td_disk){.position_m = 3.0, .mass_kg = 1000.0, .polar_kg_m2 = 200.0,
                             .diametral_kg_m2 = 100.0};
    m->nbearings = 2;
    m->bearings = calloc(2, sizeof *m->bearings);
    for (int b = 0; b < 2; b++) {
        td_bearing *br = &m->bearings[b];
        snprintf(br->name, sizeof br->name, "B%d", b + 1);
        br->position_m = b ? 6.0 : 0.0;
        memcpy(br->k_n_m, bc->k, sizeof br->k_n_m);
        memcpy(br->c_n_s_m, bc->c, sizeof br->c_n_s_m);
        br->line = 4 + b;
    }
    strcpy(m->path, "ross.ini");
    return m;
}

static void free_machine(td_machine *m)
{
    for (size_t r = 0; r < m->nrotors; r++) {
        free(m->rotors[r].sections);
        free(m->rotors[r].disks);
        free(m->rotors[r].unbalances);
    }
    free(m->rotors);
    free(m->materials);
    free(m->bearings);
    free(m);
}

static size_t solve(const ross_case *bc, double rpm, td_modal_mode *modes)
{
    td_error err;
    td_machine *m = ross_machine(bc);
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    td_modal *w = td_modal_alloc(md, &err);
    assert_non_null(w);
    size_t n = 0;
    assert_int_equal(td_modal_solve(w, rpm * RPM_TO_RAD_S, modes, MAX_MODES, &n, &err), TD_OK);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
    return n;
}

typedef struct ross_ref {
    double freq_hz, zeta;
    int whirl; /* 'F', 'B' or 0 (not stated by the reference) */
} ross_ref;

/* The k-th lateral mode must match ROSS's k-th entry. */
static void check_against(const td_modal_mode *m, size_t n, const ross_ref *ref, size_t nref,
                          int check_zeta)
{
    size_t k = 0;
    for (size_t i = 0; i < n && k < nref; i++) {
        if (m[i].kind != TD_MODE_LATERAL)
            continue;
        td_assert_rel(m[i].freq_hz, ref[k].freq_hz, FREQ_REL_TOL);
        if (check_zeta) {
            double tol = fmax(ZETA_REL_TOL * fabs(ref[k].zeta), ZETA_ABS_TOL);
            td_assert_near(m[i].damping_ratio, ref[k].zeta, tol);
        }
        if (ref[k].whirl == 'F')
            assert_int_equal(m[i].whirl, TD_WHIRL_FORWARD);
        if (ref[k].whirl == 'B')
            assert_int_equal(m[i].whirl, TD_WHIRL_BACKWARD);
        k++;
    }
    assert_int_equal(k, nref);
}

/* Torsional modes are not restrained by the bearings; the disk's Ip enters. */
static void check_torsion(const td_modal_mode *m, size_t n)
{
    const double ref[2] = {268.78, 287.76};
    size_t k = 0;
    for (size_t i = 0; i < n && k < 2; i++)
        if (m[i].kind == TD_MODE_TORSIONAL)
            td_assert_rel(m[i].freq_hz, ref[k++], FREQ_REL_TOL);
    assert_int_equal(k, 2);
}

static void ross_isotropic_bearings(void **state)
{
    (void)state;
    ross_case bc = {{{1e9, 0}, {0, 1e9}}, {{0, 0}, {0, 0}}};
    td_modal_mode m[MAX_MODES];
    const ross_ref at0[6] = {{13.2426, 0, 0},  {13.2426, 0, 0},  {63.0331, 0, 0},
                             {63.0331, 0, 0},  {119.2623, 0, 0}, {119.2623, 0, 0}};
    const ross_ref at3000[6] = {{13.1964, 0, 'B'}, {13.2890, 0, 'F'}, {59.6773, 0, 'B'},
                                {66.2009, 0, 'F'}, {118.9028, 0, 'B'}, {119.6221, 0, 'F'}};
    size_t n = solve(&bc, 0, m);
    check_against(m, n, at0, 6, 1);
    check_torsion(m, n);
    n = solve(&bc, 3000, m);
    check_against(m, n, at3000, 6, 1);
    check_torsion(m, n);
}

static void ross_paper_bearings(void **state)
{
    (void)state;
    ross_case bc = {{{100e6, 50e6}, {-20e6, 300e6}}, {{50e3, 0}, {0, 50e3}}};
    td_modal_mode m[MAX_MODES];
    const ross_ref at0[6] = {{12.5719, 0.00211, 0}, {13.0456, 0.00029, 0},
                             {50.2394, 0.0345, 0},  {58.9362, 0.0060, 0},
                             {80.7180, 0.0751, 0},  {104.6079, 0.0201, 0}};
    /* ROSS: the two forward modes with negative damping are unstable. */
    const ross_ref at3000[6] = {{12.5680, 0.00317, 'B'}, {13.0495, -0.00090, 'F'},
                                {49.5581, 0.0439, 'B'},  {59.3505, -0.00672, 'F'},
                                {80.7140, 0.0759, 'B'},  {104.6146, 0.0193, 0}};
    size_t n = solve(&bc, 0, m);
    check_against(m, n, at0, 6, 1);
    n = solve(&bc, 3000, m);
    check_against(m, n, at3000, 6, 1);
    check_torsion(m, n);
}

/* ROSS reports damped natural frequencies (ModalResults.wd): with 7.5 %
 * damping the undamped |lambda| / 2 pi of the 80.7 Hz mode is 0.28 % higher
 * and ours must keep the two apart. */
static void frequency_is_damped(void **state)
{
    (void)state;
    ross_case bc = {{{100e6, 50e6}, {-20e6, 300e6}}, {{50e3, 0}, {0, 50e3}}};
    td_modal_mode m[MAX_MODES];
    size_t n = solve(&bc, 0, m);
    assert_true(n > 4);
    td_assert_rel(m[4].freq_hz, 80.7180, 1e-4);
    td_assert_rel(m[4].undamped_hz, m[4].freq_hz / sqrt(1 - m[4].damping_ratio * m[4].damping_ratio),
                  1e-12);
}

/* Without bearings the five rigid-body motions (v, w, beta, gamma, alpha)
 * give ten roots near zero: all are left out, every other root is an
 * undamped oscillation at speed 0. */
static void free_rotor_rigid_modes_left_out(void **state)
{
    (void)state;
    ross_case bc = {{{0}}, {{0}}};
    td_error err;
    td_machine *m = ross_machine(&bc);
    m->nbearings = 0;
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    td_modal *w = td_modal_alloc(md, &err);
    assert_non_null(w);
    td_modal_mode modes[80];
    size_t n = 0;
    assert_int_equal(td_modal_solve(w, 0, modes, 80, &n, &err), TD_OK);
    assert_int_equal((int)n, md->n_dof - 5);
    assert_true(modes[0].freq_hz > 1.0);
    for (size_t i = 0; i < n; i++)
        td_assert_near(modes[i].damping_ratio, 0, 1e-6);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
}

/* Campbell diagram 0..6000 rpm: the interpolated 1X critical speed of the
 * first forward mode must be a fixed point f(Omega_c) = Omega_c / 2 pi
 * (within 0.5 %, the error of linear interpolation on a 250 rpm grid). */
static void campbell_critical_speed_is_fixed_point(void **state)
{
    (void)state;
    ross_case bc = {{{1e9, 0}, {0, 1e9}}, {{0, 0}, {0, 0}}};
    td_error err;
    td_machine *m = ross_machine(&bc);
    td_fe_model *md = td_fe_model_build(m, &err);
    td_modal *w = td_modal_alloc(md, &err);
    assert_non_null(w);
    enum { NS = 25, NM = 12 };
    double speeds[NS];
    for (int i = 0; i < NS; i++)
        speeds[i] = 250.0 * i * RPM_TO_RAD_S;
    td_modal_mode *table = calloc(NS * NM, sizeof *table);
    size_t counts[NS];
    assert_int_equal(td_modal_campbell_run(w, speeds, NS, NM, table, counts, &err), TD_OK);
    double crit[8];
    size_t nc = td_modal_critical_speeds(speeds, NS, NM, table, counts, 1.0, crit, 8);
    assert_true(nc >= 1);
    /* The first forward mode sits near 13.2 Hz = 795 rpm. */
    td_assert_rel(crit[0] / RPM_TO_RAD_S, 795.0, 0.01);
    td_modal_mode modes[MAX_MODES];
    size_t n = 0;
    assert_int_equal(td_modal_solve(w, crit[0], modes, MAX_MODES, &n, &err), TD_OK);
    size_t i = 0;
    while (i < n && modes[i].whirl != TD_WHIRL_FORWARD)
        i++;
    assert_true(i < n);
    td_assert_rel(modes[i].freq_hz, crit[0] / (2 * 3.14159265358979323846), 0.005);
    for (size_t k = 1; k < nc; k++)
        assert_true(crit[k] >= crit[k - 1]);
    free(table);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
}

static void mode_shape_normalised(void **state)
{
    (void)state;
    ross_case bc = {{{1e9, 0}, {0, 1e9}}, {{0, 0}, {0, 0}}};
    td_error err;
    td_machine *m = ross_machine(&bc);
    td_fe_model *md = td_fe_model_build(m, &err);
    td_modal *w = td_modal_alloc(md, &err);
    td_modal_mode modes[MAX_MODES];
    size_t n = 0;
    assert_int_equal(td_modal_solve(w, 3000 * RPM_TO_RAD_S, modes, MAX_MODES, &n, &err), TD_OK);
    double *re = calloc((size_t)md->n_dof, sizeof(double));
    double *im = calloc((size_t)md->n_dof, sizeof(double));
    assert_int_equal(td_modal_shape(w, 1, re, im, &err), TD_OK);
    double amax = 0;
    for (int i = 0; i < md->n_dof; i++)
        amax = fmax(amax, hypot(re[i], im[i]));
    td_assert_near(amax, 1.0, 1e-12);
    /* Forward circular whirl at the disk: w = -i v. */
    int32_t dv = td_fe_model_node_dof(md, 0, 6, TD_FE_V), dw = td_fe_model_node_dof(md, 0, 6, TD_FE_W);
    td_assert_near(re[dw], im[dv], 1e-6);
    td_assert_near(im[dw], -re[dv], 1e-6);
    assert_int_equal(td_modal_shape(w, n, re, im, &err), TD_ERANGE);
    free(re);
    free(im);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
}

static void modal_rejects_bad_arguments(void **state)
{
    (void)state;
    td_error err;
    assert_null(td_modal_alloc(NULL, &err));
    assert_int_equal(err.code, TD_EUSAGE);
    ross_case bc = {{{1e9, 0}, {0, 1e9}}, {{0, 0}, {0, 0}}};
    td_machine *m = ross_machine(&bc);
    /* An open (unfinished) model has no matrices yet. */
    td_fe_model *open = td_fe_model_begin(m, &err);
    assert_non_null(open);
    assert_null(td_modal_alloc(open, &err));
    assert_int_equal(err.code, TD_EUSAGE);
    td_fe_model_free(open);
    td_fe_model *md = td_fe_model_build(m, &err);
    td_modal *w = td_modal_alloc(md, &err);
    td_modal_mode modes[4];
    size_t n = 99;
    assert_int_equal(td_modal_solve(w, NAN, modes, 4, &n, &err), TD_EINVAL);
    assert_int_equal(n, 0);
    assert_int_equal(td_modal_solve(w, 0, modes, 4, &n, &err), TD_OK);
    assert_int_equal(n, 4);
    td_modal_free(w);
    td_modal_free(NULL);
    td_fe_model_free(md);
    free_machine(m);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(ross_isotropic_bearings),
    cmocka_unit_test(ross_paper_bearings),
    cmocka_unit_test(frequency_is_damped),
    cmocka_unit_test(free_rotor_rigid_modes_left_out),
    cmocka_unit_test(campbell_critical_speed_is_fixed_point),
    cmocka_unit_test(mode_shape_normalised),
    cmocka_unit_test(modal_rejects_bad_arguments),
};
TD_TEST_MAIN("modal", tests)
