/*
 * Linear unbalance response: the Newmark transient (src/newmark), started
 * from rest, must settle on the harmonic solution of td_modal (dense
 * complex solve) within 1 % of the response amplitude.
 *
 * Rotor: the ROSS reference rotor (steel 0.3 m x 6 m, 12 elements, disk
 * 1000 kg / Ip 200 / Id 100 at midspan) on anisotropic, damped bearings,
 * with Rayleigh shaft damping so that the start-up transient decays: after
 * 6 s the free vibration left is below 0.1 % of the 1X amplitude (measured:
 * 0.43 % after 4 s, 0.10 % after 8 s at the worst DOF).
 */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/modal.h"
#include "turbodiag/newmark.h"

#define PI 3.14159265358979323846
#define SPEED_RAD_S (3000.0 * PI / 30.0)
/* 200 steps per revolution: the Newmark amplitude error at 1X is
 * ~(Omega dt)^2 / 12 = 8e-5, far inside the 1 % tolerance. */
#define DT_S 1e-4
#define DURATION_S 6.0
#define MATCH_REL_TOL 0.01

typedef struct load_ctx {
    const td_fe_model *md;
} load_ctx;

static int unbalance_load(void *user, double t_s, double *P)
{
    const load_ctx *c = user;
    double o2 = SPEED_RAD_S * SPEED_RAD_S, cs = cos(SPEED_RAD_S * t_s), sn = sin(SPEED_RAD_S * t_s);
    for (int32_t i = 0; i < c->md->n_dof; i++)
        P[i] = o2 * (c->md->f_unbalance_cos[i] * cs + c->md->f_unbalance_sin[i] * sn);
    return 0;
}

static td_machine *rotor_machine(void)
{
    td_machine *m = calloc(1, sizeof *m);
    strcpy(m->path, "harmonic.ini");
    m->nmaterials = 1;
    m->materials = calloc(1, sizeof *m->materials);
    m->materials[0] = (td_material){.name = "steel", .density_kg_m3 = 7850,
                                    .youngs_modulus_pa = 210e9, .shear_modulus_pa = 81.2e9};
    m->nrotors = 1;
    m->rotors = calloc(1, sizeof *m->rotors);
    td_rotor *r = &m->rotors[0];
    strcpy(r->name, "ross");
    r->nsections = 1;
    r->sections = calloc(1, sizeof(td_section));
    r->sections[0] = (td_section){.length_m = 6.0, .outer_diameter_m = 0.3, .elements = 12};
    r->ndisks = 1;
    r->disks = calloc(1, sizeof(td_disk));
    r->disks[0] = (td_disk){.position_m = 3.0, .mass_kg = 1000, .polar_kg_m2 = 200,
                            .diametral_kg_m2 = 100};
    r->nunbalances = 2;
    r->unbalances = calloc(2, sizeof(td_unbalance));
    r->unbalances[0] = (td_unbalance){.position_m = 3.0, .magnitude_kg_m = 0.02,
                                      .phase_rad = 0.3};
    r->unbalances[1] = (td_unbalance){.position_m = 1.5, .magnitude_kg_m = 0.01,
                                      .phase_rad = 2.0};
    r->rayleigh_alpha_1_s = 5.0;
    r->rayleigh_beta_s = 2e-5;
    m->nbearings = 2;
    m->bearings = calloc(2, sizeof(td_bearing));
    for (int b = 0; b < 2; b++) {
        td_bearing *br = &m->bearings[b];
        br->position_m = b ? 6.0 : 0.0;
        br->k_n_m[0][0] = 1e8;
        br->k_n_m[1][1] = 2e8;
        br->k_n_m[0][1] = 2e7;
        br->c_n_s_m[0][0] = br->c_n_s_m[1][1] = 1e5;
        /* One bearing on a pedestal, to cover those DOFs too. */
        if (b == 1) {
            br->pedestal_mass_kg = 400;
            br->pedestal_k_n_m[0] = br->pedestal_k_n_m[1] = 5e8;
            br->pedestal_c_n_s_m[0] = br->pedestal_c_n_s_m[1] = 1e5;
        }
    }
    return m;
}

static void free_machine(td_machine *m)
{
    free(m->rotors[0].sections);
    free(m->rotors[0].disks);
    free(m->rotors[0].unbalances);
    free(m->rotors);
    free(m->materials);
    free(m->bearings);
    free(m);
}

static void transient_settles_on_harmonic_solution(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = rotor_machine();
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    const int32_t n = md->n_dof;

    /* Harmonic solution X: q(t) = x_re cos(Omega t) - x_im sin(Omega t). */
    td_modal *w = td_modal_alloc(md, &err);
    assert_non_null(w);
    double *xr = calloc((size_t)n, sizeof(double)), *xi = calloc((size_t)n, sizeof(double));
    assert_int_equal(td_modal_unbalance_response(w, SPEED_RAD_S, xr, xi, &err), TD_OK);

    /* D = C + Omega G on the union pattern. */
    const td_sparse_csc *cg[2] = {md->C, md->G};
    td_sparse_csc *D = td_sparse_csc_union_pattern(cg, 2, &err);
    assert_non_null(D);
    const double coef[2] = {1.0, SPEED_RAD_S};
    td_sparse_csc_lincomb_into(D, cg, coef, 2);

    td_newmark_config cfg;
    td_newmark_config_init(&cfg, DT_S);
    load_ctx ctx = {md};
    cfg.load = unbalance_load;
    cfg.load_user = &ctx;
    td_newmark *nm = td_newmark_alloc(&cfg, md->M, D, md->K, &err);
    assert_non_null(nm);
    double *zero = calloc((size_t)n, sizeof(double));
    assert_int_equal(td_newmark_set_state(nm, 0, zero, zero, &err), TD_OK);
    const long steps = lround(DURATION_S / DT_S);
    const long per_rev = lround(2 * PI / SPEED_RAD_S / DT_S);
    /* Compare over the last revolution, at every DOF of the disk node and
     * the pedestal, relative to the largest harmonic amplitude. */
    int32_t probe[4] = {td_fe_model_node_dof(md, 0, 6, TD_FE_V), td_fe_model_node_dof(md, 0, 6, TD_FE_W),
                        td_fe_model_pedestal_dof(md, 1, 0), td_fe_model_pedestal_dof(md, 1, 1)};
    double err_max[4] = {0}, amp[4];
    for (int k = 0; k < 4; k++)
        amp[k] = hypot(xr[probe[k]], xi[probe[k]]);
    for (long s = 1; s <= steps; s++) {
        assert_int_equal(td_newmark_step(nm, &err), TD_OK);
        if (s > steps - per_rev) {
            double t = td_newmark_t(nm);
            const double *q = td_newmark_q(nm);
            for (int k = 0; k < 4; k++) {
                double h = xr[probe[k]] * cos(SPEED_RAD_S * t) - xi[probe[k]] * sin(SPEED_RAD_S * t);
                err_max[k] = fmax(err_max[k], fabs(q[probe[k]] - h));
            }
        }
    }
    for (int k = 0; k < 4; k++) {
        fprintf(stderr, "DOF %d: harmonic amplitude %.4e m, transient deviation %.3e (%.4f %%)\n",
                probe[k], amp[k], err_max[k], 100 * err_max[k] / amp[k]);
        assert_true(amp[k] > 0);
        assert_true(err_max[k] <= MATCH_REL_TOL * amp[k]);
    }
    free(zero);
    td_newmark_free(nm);
    td_sparse_csc_free(D);
    free(xr);
    free(xi);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
}

/* Static-like check of the harmonic solver alone: at w -> 0 with no speed
 * the response to a force equals the static deflection K^-1 F; here a
 * simply supported beam's midspan deflection under a central load,
 * P L^3 / (48 E I) plus the Timoshenko shear term P L / (4 kappa G A). */
static void harmonic_at_zero_frequency_is_static(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = rotor_machine();
    m->rotors[0].ndisks = 0;
    m->rotors[0].rayleigh_alpha_1_s = m->rotors[0].rayleigh_beta_s = 0;
    for (int b = 0; b < 2; b++) {
        memset(m->bearings[b].k_n_m, 0, sizeof m->bearings[b].k_n_m);
        m->bearings[b].k_n_m[0][0] = m->bearings[b].k_n_m[1][1] = 1e16;
        m->bearings[b].pedestal_mass_kg = 0;
    }
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    /* Torsion is free between the "pins": hold it with a soft spring on
     * one alpha DOF so that K is regular (no effect on bending). */
    int32_t a0 = td_fe_model_node_dof(md, 0, 0, TD_FE_ALPHA);
    td_fe_model_free(md);
    md = td_fe_model_begin(m, &err);
    const double kt = 1.0;
    assert_int_equal(td_fe_model_add_block(md, TD_MODEL_K, &a0, 1, &kt, &err), TD_OK);
    assert_int_equal(td_fe_model_finish(md, &err), TD_OK);
    td_modal *w = td_modal_alloc(md, &err);
    const int32_t n = md->n_dof;
    double *f = calloc((size_t)n, sizeof(double)), *xr = calloc((size_t)n, sizeof(double)),
           *xi = calloc((size_t)n, sizeof(double));
    const double P = 1e5;
    int32_t mid = td_fe_model_node_dof(md, 0, 6, TD_FE_W);
    f[mid] = P;
    assert_int_equal(td_modal_harmonic(w, 0, 0, f, NULL, xr, xi, &err), TD_OK);
    double E = 210e9, G = 81.2e9, L = 6.0, d = 0.3, A = PI / 4 * d * d, I = PI / 64 * pow(d, 4);
    double kap = td_fe_shear_coefficient(d, 0, E / (2 * G) - 1);
    double want = P * L * L * L / (48 * E * I) + P * L / (4 * kap * G * A);
    td_assert_rel(xr[mid], want, 1e-6);
    td_assert_near(xi[mid], 0, 1e-12 * want);
    free(f);
    free(xr);
    free(xi);
    td_modal_free(w);
    td_fe_model_free(md);
    free_machine(m);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(transient_settles_on_harmonic_solution),
    cmocka_unit_test(harmonic_at_zero_frequency_is_static),
};
TD_TEST_MAIN("harmonic", tests)
