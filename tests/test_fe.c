/*
 * Timoshenko shaft element and global assembly: beam frequencies against
 * Timoshenko beam theory, torsion against the wave solution, and
 * conservation / symmetry / sign-convention properties of the assembly.
 */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/modal.h"

#define PI 3.14159265358979323846
#define STEEL_RHO 7850.0
#define STEEL_E 210e9
#define STEEL_G 81.2e9
/* Beam-theory comparison tolerance stated by the project: 0.5 %. */
#define THEORY_REL_TOL 0.005
/* "Pinned" end: a bearing this stiff leaves the pinned frequencies within
 * about 1e-4 of the ideal ones for the beams below. */
#define PIN_STIFFNESS_N_M 1e15
#define MAX_MODES 128

/* ---- machine builders (arrays calloc'ed as td_machine_load would) ---- */

static td_machine *beam_machine(double length_m, double od_m, double id_m, int elements,
                                int nbearings)
{
    td_machine *m = calloc(1, sizeof *m);
    strcpy(m->path, "beam.ini");
    m->nmaterials = 1;
    m->materials = calloc(1, sizeof *m->materials);
    m->materials[0] = (td_material){.name = "steel", .density_kg_m3 = STEEL_RHO,
                                    .youngs_modulus_pa = STEEL_E, .shear_modulus_pa = STEEL_G};
    m->nrotors = 1;
    m->rotors = calloc(1, sizeof *m->rotors);
    strcpy(m->rotors[0].name, "beam");
    m->rotors[0].nsections = 1;
    m->rotors[0].sections = calloc(1, sizeof(td_section));
    m->rotors[0].sections[0] = (td_section){.length_m = length_m, .outer_diameter_m = od_m,
                                            .inner_diameter_m = id_m, .elements = elements,
                                            .line = 2};
    m->nbearings = (size_t)nbearings;
    m->bearings = calloc(2, sizeof(td_bearing));
    for (int b = 0; b < nbearings; b++) {
        m->bearings[b].position_m = b ? length_m : 0.0;
        m->bearings[b].k_n_m[0][0] = m->bearings[b].k_n_m[1][1] = PIN_STIFFNESS_N_M;
        m->bearings[b].line = 10 + b;
    }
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

/* Two rotors (the second hollow, in two sections), disks, pedestals on
 * symmetric bearings, a linear link coupling, Rayleigh damping, gravity. */
static td_machine *train_machine(void)
{
    td_machine *m = calloc(1, sizeof *m);
    strcpy(m->path, "train.ini");
    m->gravity_m_s2 = 9.81;
    m->nmaterials = 1;
    m->materials = calloc(1, sizeof *m->materials);
    m->materials[0] = (td_material){.name = "steel", .density_kg_m3 = STEEL_RHO,
                                    .youngs_modulus_pa = STEEL_E, .shear_modulus_pa = STEEL_G};
    m->nrotors = 2;
    m->rotors = calloc(2, sizeof *m->rotors);
    td_rotor *a = &m->rotors[0], *b = &m->rotors[1];
    strcpy(a->name, "HPR");
    a->nsections = 1;
    a->sections = calloc(1, sizeof(td_section));
    a->sections[0] = (td_section){.length_m = 3.0, .outer_diameter_m = 0.4, .elements = 6};
    a->ndisks = 1;
    a->disks = calloc(1, sizeof(td_disk));
    a->disks[0] = (td_disk){.position_m = 1.5, .mass_kg = 500, .polar_kg_m2 = 60,
                            .diametral_kg_m2 = 30};
    a->nunbalances = 1;
    a->unbalances = calloc(1, sizeof(td_unbalance));
    a->unbalances[0] = (td_unbalance){.position_m = 1.5, .magnitude_kg_m = 0.01,
                                      .phase_rad = PI / 6};
    a->rayleigh_alpha_1_s = 0.5;
    a->rayleigh_beta_s = 2e-5;
    strcpy(b->name, "MLPR");
    b->nsections = 2;
    b->sections = calloc(2, sizeof(td_section));
    b->sections[0] = (td_section){.length_m = 2.0, .outer_diameter_m = 0.5,
                                  .inner_diameter_m = 0.1, .elements = 4};
    b->sections[1] = (td_section){.length_m = 1.2, .outer_diameter_m = 0.35, .elements = 3};
    m->nbearings = 4;
    m->bearings = calloc(4, sizeof(td_bearing));
    const double pos[4] = {0.0, 3.0, 0.5, 3.2};
    for (int k = 0; k < 4; k++) {
        td_bearing *br = &m->bearings[k];
        snprintf(br->name, sizeof br->name, "B%d", k + 1);
        br->rotor = k < 2 ? 0 : 1;
        br->position_m = pos[k];
        br->k_n_m[0][0] = 2e8;
        br->k_n_m[1][1] = 4e8;
        br->k_n_m[0][1] = br->k_n_m[1][0] = 3e7;
        br->c_n_s_m[0][0] = br->c_n_s_m[1][1] = 1e5;
        br->pedestal_mass_kg = k % 2 ? 0.0 : 300.0 + 100 * k;
        br->pedestal_k_n_m[0] = 1e9;
        br->pedestal_k_n_m[1] = 2e9;
        br->pedestal_c_n_s_m[0] = br->pedestal_c_n_s_m[1] = 2e5;
        br->line = 20 + k;
    }
    m->coupling.kind = TD_COUPLING_LINK;
    m->coupling.driver = 0;
    m->coupling.driven = 1;
    m->coupling.link_lateral_n_m = 5e9;
    m->coupling.link_angular_n_m_rad = 1e8;
    m->coupling.link_torsional_n_m_rad = 2e7;
    return m;
}

/* Lowest frequencies of one kind, skipping the twin of each lateral pair
 * (the two bending planes of a round beam). */
static size_t modes_of_kind(const td_machine *m, td_modal_mode_kind kind, double *f, size_t nf)
{
    td_error err;
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    td_modal *w = td_modal_alloc(md, &err);
    assert_non_null(w);
    td_modal_mode *modes = calloc(MAX_MODES, sizeof *modes);
    size_t n = 0, k = 0;
    assert_int_equal(td_modal_solve(w, 0, modes, MAX_MODES, &n, &err), TD_OK);
    for (size_t i = 0; i < n && k < nf; i++) {
        if (modes[i].kind != kind)
            continue;
        if (kind == TD_MODE_LATERAL) {
            /* The twin has the same frequency (round section, speed 0). */
            size_t j = i + 1;
            while (j < n && modes[j].kind != kind)
                j++;
            assert_true(j < n);
            td_assert_rel(modes[j].freq_hz, modes[i].freq_hz, 1e-6);
            modes[j].kind = (td_modal_mode_kind)-1;
        }
        f[k++] = modes[i].freq_hz;
    }
    free(modes);
    td_modal_free(w);
    td_fe_model_free(md);
    return k;
}

static double kappa_of(double od, double id)
{
    return td_fe_shear_coefficient(od, id, STEEL_E / (2 * STEEL_G) - 1);
}

/* Timoshenko pinned-pinned beam, mode n: with k = n pi / L the exact
 * frequency equation (Timoshenko 1921; e.g. Han, Benaroya & Wei 1999) is
 *   rho^2 I/(kappa G) w^4 - (rho A + rho I k^2 (1 + E/(kappa G))) w^2
 *   + E I k^4 = 0,  the smaller root being the bending frequency. */
static double timoshenko_pinned_hz(double L, double od, double id, int n)
{
    double A = PI / 4 * (od * od - id * id), I = PI / 64 * (pow(od, 4) - pow(id, 4));
    double kap = kappa_of(od, id), k = n * PI / L;
    double a = STEEL_RHO * STEEL_RHO * I / (kap * STEEL_G);
    double b = STEEL_RHO * A + STEEL_RHO * I * k * k * (1 + STEEL_E / (kap * STEEL_G));
    double c = STEEL_E * I * pow(k, 4);
    double w2 = (b - sqrt(b * b - 4 * a * c)) / (2 * a);
    return sqrt(w2) / (2 * PI);
}

static void pinned_pinned_beam_matches_timoshenko(void **state)
{
    (void)state;
    /* Stocky solid steel beam, L/d = 6.7: shear lowers mode 4 by ~20 %. */
    const double L = 2.0, od = 0.3;
    td_machine *m = beam_machine(L, od, 0.0, 40, 2);
    double f[4];
    assert_int_equal(modes_of_kind(m, TD_MODE_LATERAL, f, 4), 4);
    for (int n = 1; n <= 4; n++) {
        double want = timoshenko_pinned_hz(L, od, 0.0, n);
        fprintf(stderr, "pinned-pinned mode %d: FE %.3f Hz, Timoshenko %.3f Hz (%.4f %%)\n", n,
                f[n - 1], want, 100 * (f[n - 1] / want - 1));
        td_assert_rel(f[n - 1], want, THEORY_REL_TOL);
    }
    free_machine(m);
}

/* Hollow section: the same equation with the hollow A, I and kappa. */
static void pinned_pinned_hollow_beam_matches_timoshenko(void **state)
{
    (void)state;
    const double L = 3.0, od = 0.4, id = 0.25;
    td_machine *m = beam_machine(L, od, id, 40, 2);
    double f[4];
    assert_int_equal(modes_of_kind(m, TD_MODE_LATERAL, f, 4), 4);
    for (int n = 1; n <= 4; n++)
        td_assert_rel(f[n - 1], timoshenko_pinned_hz(L, od, id, n), THEORY_REL_TOL);
    free_machine(m);
}

/*
 * Free-free Timoshenko beam: the frequency equation is solved numerically.
 * With deflection v and section rotation psi, harmonic motion obeys
 *   v''   = psi' - rho w^2 / (kappa G) v
 *   psi'' = (-rho I w^2 psi - kappa G A (v' - psi)) / (E I)
 * and a free end has no moment (psi' = 0) and no shear (v' - psi = 0).
 * Two solutions satisfy the conditions at x = 0, (v, v', psi, psi') =
 * (1,0,0,0) and (0,1,1,0); integrating both to x = L (RK4, 200 steps) the
 * frequencies are the roots of the 2x2 determinant of the end conditions.
 */
typedef struct ff_beam {
    double A, I, kap, L;
} ff_beam;

static void ff_rhs(const ff_beam *b, double w, const double y[4], double dy[4])
{
    dy[0] = y[1];
    dy[1] = y[3] - STEEL_RHO * w * w / (b->kap * STEEL_G) * y[0];
    dy[2] = y[3];
    dy[3] = (-STEEL_RHO * b->I * w * w * y[2] - b->kap * STEEL_G * b->A * (y[1] - y[2])) /
            (STEEL_E * b->I);
}

static void ff_shoot(const ff_beam *b, double w, double y[4])
{
    const int steps = 200;
    double h = b->L / steps, k1[4], k2[4], k3[4], k4[4], t[4];
    for (int s = 0; s < steps; s++) {
        ff_rhs(b, w, y, k1);
        for (int i = 0; i < 4; i++)
            t[i] = y[i] + 0.5 * h * k1[i];
        ff_rhs(b, w, t, k2);
        for (int i = 0; i < 4; i++)
            t[i] = y[i] + 0.5 * h * k2[i];
        ff_rhs(b, w, t, k3);
        for (int i = 0; i < 4; i++)
            t[i] = y[i] + h * k3[i];
        ff_rhs(b, w, t, k4);
        for (int i = 0; i < 4; i++)
            y[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
}

static double ff_det(const ff_beam *b, double w)
{
    double y1[4] = {1, 0, 0, 0}, y2[4] = {0, 1, 1, 0};
    ff_shoot(b, w, y1);
    ff_shoot(b, w, y2);
    return y1[3] * (y2[1] - y2[2]) - y2[3] * (y1[1] - y1[2]);
}

static size_t timoshenko_free_free_hz(double L, double od, double *f, size_t nf)
{
    ff_beam b = {PI / 4 * od * od, PI / 64 * pow(od, 4), kappa_of(od, 0), L};
    size_t k = 0;
    /* Scan upward in 1 % steps from 10 rad/s (above the rigid modes at 0;
     * neighbouring roots are more than 25 % apart), then bisect every sign
     * change. */
    double w0 = 10, d0 = ff_det(&b, w0);
    while (k < nf && w0 < 1e6) {
        double w1 = w0 * 1.01, d1 = ff_det(&b, w1);
        if ((d0 < 0) != (d1 < 0)) {
            double lo = w0, hi = w1, dlo = d0;
            for (int it = 0; it < 60; it++) {
                double mid = 0.5 * (lo + hi), dm = ff_det(&b, mid);
                if ((dm < 0) == (dlo < 0)) {
                    lo = mid;
                    dlo = dm;
                } else {
                    hi = mid;
                }
            }
            f[k++] = 0.5 * (lo + hi) / (2 * PI);
        }
        w0 = w1;
        d0 = d1;
    }
    return k;
}

static void free_free_beam_matches_timoshenko(void **state)
{
    (void)state;
    const double L = 2.0, od = 0.3;
    td_machine *m = beam_machine(L, od, 0.0, 40, 0);
    double f[4], want[4];
    assert_int_equal(modes_of_kind(m, TD_MODE_LATERAL, f, 4), 4);
    assert_int_equal(timoshenko_free_free_hz(L, od, want, 4), 4);
    for (int n = 0; n < 4; n++) {
        fprintf(stderr, "free-free mode %d: FE %.3f Hz, Timoshenko %.3f Hz (%.4f %%)\n", n + 1,
                f[n], want[n], 100 * (f[n] / want[n] - 1));
        td_assert_rel(f[n], want[n], THEORY_REL_TOL);
    }
    /* The shooting solver itself: for a slender beam it must approach the
     * Euler-Bernoulli free-free roots (beta L = 4.7300, 7.8532) within 0.5 %. */
    double fs[2];
    assert_int_equal(timoshenko_free_free_hz(2.0, 0.01, fs, 2), 2);
    double c = sqrt(STEEL_E * (0.01 * 0.01 / 16) / STEEL_RHO) / (2 * PI * 4.0);
    td_assert_rel(fs[0], 4.7300 * 4.7300 * c, 0.005);
    td_assert_rel(fs[1], 7.8532 * 7.8532 * c, 0.005);
    free_machine(m);
}

/* Uniform free-free shaft in torsion: f_n = n / (2 L) sqrt(G / rho). */
static void free_free_torsion_matches_theory(void **state)
{
    (void)state;
    const double L = 6.0;
    td_machine *m = beam_machine(L, 0.3, 0.1, 48, 0);
    double f[4];
    assert_int_equal(modes_of_kind(m, TD_MODE_TORSIONAL, f, 4), 4);
    for (int n = 1; n <= 4; n++) {
        double want = n / (2 * L) * sqrt(STEEL_G / STEEL_RHO);
        fprintf(stderr, "torsion mode %d: FE %.3f Hz, theory %.3f Hz (%.4f %%)\n", n, f[n - 1],
                want, 100 * (f[n - 1] / want - 1));
        td_assert_rel(f[n - 1], want, THEORY_REL_TOL);
    }
    free_machine(m);
}

/* ---- element ---- */

static void shear_coefficient_is_cowper(void **state)
{
    (void)state;
    /* Solid: 6 (1+nu) / (7 + 6 nu). */
    td_assert_near(td_fe_shear_coefficient(0.3, 0, 0.3), 6 * 1.3 / (7 + 1.8), 1e-15);
    /* Thin tube (m -> 1): 2 (1+nu) / (4 + 3 nu), Cowper's thin-walled limit. */
    td_assert_rel(td_fe_shear_coefficient(1.0, 0.999999, 0.3), 2 * 1.3 / (4 + 0.9), 1e-5);
    td_fe_beam b = {0.5, 0.3, 0.0, STEEL_RHO, STEEL_E, STEEL_G};
    double A = PI / 4 * 0.09, I = PI / 64 * pow(0.3, 4);
    td_assert_rel(td_fe_shear_parameter(&b),
                  12 * STEEL_E * I / (kappa_of(0.3, 0) * STEEL_G * A * 0.25), 1e-14);
}

static void element_matrices_properties(void **state)
{
    (void)state;
    td_fe_beam b = {0.4, 0.3, 0.12, STEEL_RHO, STEEL_E, STEEL_G};
    double me[100], ke[100], ge[100];
    assert_int_equal(td_fe_shaft_matrices(&b, me, ke, ge, NULL), TD_OK);
    double kmax = 0, mmax = 0;
    for (int i = 0; i < 100; i++) {
        kmax = fmax(kmax, fabs(ke[i]));
        mmax = fmax(mmax, fabs(me[i]));
    }
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 10; j++) {
            td_assert_near(me[i * 10 + j], me[j * 10 + i], 1e-14 * mmax);
            td_assert_near(ke[i * 10 + j], ke[j * 10 + i], 1e-14 * kmax);
            td_assert_near(ge[i * 10 + j], -ge[j * 10 + i], 1e-14 * mmax);
        }
    /* Rigid-body motions strain nothing: with x1 = 0, x2 = L,
     * rotation gamma about z moves v = gamma x, rotation beta about y moves
     * w = -beta x (right-handed axes). */
    const double L = b.length_m;
    double rig[5][10] = {{1, 0, 0, 0, 0, 1, 0, 0, 0, 0},
                         {0, 1, 0, 0, 0, 0, 1, 0, 0, 0},
                         {0, 0, 1, 0, 0, 0, 0, 1, 0, 0},
                         {0, 0, 0, 0, 1, L, 0, 0, 0, 1},
                         {0, 0, 0, 1, 0, 0, -L, 0, 1, 0}};
    for (int r = 0; r < 5; r++)
        for (int i = 0; i < 10; i++) {
            double s = 0;
            for (int j = 0; j < 10; j++)
                s += ke[i * 10 + j] * rig[r][j];
            td_assert_near(s, 0, 1e-12 * kmax);
        }
    /* The wrong sign (w = +beta x) must strain the element. */
    double wrong[10] = {0, 0, 0, 1, 0, 0, L, 0, 1, 0}, s = 0;
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 10; j++)
            s += wrong[i] * ke[i * 10 + j] * wrong[j];
    assert_true(s > 1e-6 * kmax);
    /* Translational kinetic energy of a unit v translation = element mass. */
    double mass = STEEL_RHO * PI / 4 * (0.09 - 0.0144) * L, mv = 0;
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 10; j++)
            mv += rig[0][i] * me[i * 10 + j] * rig[0][j];
    td_assert_rel(mv, mass, 1e-12);
    /* Polar inertia of a unit alpha rotation = rho Jp L. */
    double jp = PI / 32 * (pow(0.3, 4) - pow(0.12, 4)), ma = 0;
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 10; j++)
            ma += rig[2][i] * me[i * 10 + j] * rig[2][j];
    td_assert_rel(ma, STEEL_RHO * jp * L, 1e-12);
    /* Gyroscopic direction, as for a disk spinning about +x:
     * I_d beta'' + Omega I_p gamma' = M_y, so G couples a uniform gamma
     * rate into the beta equations with a positive sign. */
    double tilt_b[10] = {0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, tilt_g[10] = {0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    double gbg = 0;
    for (int i = 0; i < 10; i++)
        for (int j = 0; j < 10; j++)
            gbg += tilt_b[i] * ge[i * 10 + j] * tilt_g[j];
    assert_true(gbg > 0);
    b.inner_diameter_m = 0.3;
    td_error err;
    assert_int_equal(td_fe_shaft_matrices(&b, me, NULL, NULL, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "diameter"));
    b.inner_diameter_m = 0.1;
    b.shear_modulus_pa = STEEL_E / 4; /* nu = 1: not a Poisson ratio */
    assert_int_equal(td_fe_shaft_matrices(&b, me, NULL, NULL, &err), TD_EINVAL);
}

/* ---- assembly ---- */

static double entry(const td_sparse_csc *a, int32_t i, int32_t j)
{
    for (int32_t p = a->Ap[j]; p < a->Ap[j + 1]; p++)
        if (a->Ai[p] == i)
            return a->Ax[p];
    return 0;
}

static double max_abs(const td_sparse_csc *a)
{
    double s = 0;
    for (int32_t p = 0; p < td_sparse_csc_nnz(a); p++)
        s = fmax(s, fabs(a->Ax[p]));
    return s;
}

static void assembly_symmetry_and_mass(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = train_machine();
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    /* 7 + 8 nodes, two pedestals. */
    assert_int_equal(md->n_dof, 15 * 5 + 4);
    const int n = md->n_dof;
    double mm = max_abs(md->M), km = max_abs(md->K), cm = max_abs(md->C), gm = max_abs(md->G);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            td_assert_near(entry(md->M, i, j), entry(md->M, j, i), 1e-13 * mm);
            td_assert_near(entry(md->K, i, j), entry(md->K, j, i), 1e-13 * km);
            td_assert_near(entry(md->C, i, j), entry(md->C, j, i), 1e-13 * cm);
            td_assert_near(entry(md->G, i, j), -entry(md->G, j, i), 1e-13 * gm);
        }
    /* Conservation: a unit y translation of everything carries the total
     * mass = shafts + disk + pedestals. */
    double shafts = STEEL_RHO * PI / 4 *
                    (0.16 * 3.0 + (0.25 - 0.01) * 2.0 + 0.35 * 0.35 * 1.2);
    double total = shafts + 500 + 300 + 500;
    for (int dir = 0; dir < 2; dir++) {
        double *u = calloc((size_t)n, sizeof(double)), *mu = calloc((size_t)n, sizeof(double));
        for (size_t r = 0; r < md->nrotors; r++)
            for (size_t i = 0; i < md->rotors[r].nodes; i++)
                u[td_fe_model_node_dof(md, r, i, dir ? TD_FE_W : TD_FE_V)] = 1;
        for (size_t k = 0; k < md->nbearings; k++)
            if (td_fe_model_pedestal_dof(md, k, dir) >= 0)
                u[td_fe_model_pedestal_dof(md, k, dir)] = 1;
        td_sparse_csc_matvec(md->M, u, mu);
        double e = 0;
        for (int i = 0; i < n; i++)
            e += u[i] * mu[i];
        td_assert_rel(e, total, 1e-12);
        free(u);
        free(mu);
    }
    td_assert_rel(md->rotors[0].shaft_mass_kg + md->rotors[1].shaft_mass_kg, shafts, 1e-12);
    td_assert_near(md->rigid_mass_kg, 500, 1e-12);
    td_assert_near(md->pedestal_mass_kg, 800, 1e-12);
    /* Gravity: total weight along -z, nothing along y. */
    double fz = 0, fy = 0;
    for (size_t r = 0; r < md->nrotors; r++)
        for (size_t i = 0; i < md->rotors[r].nodes; i++) {
            fz += md->f_gravity_n[td_fe_model_node_dof(md, r, i, TD_FE_W)];
            fy += md->f_gravity_n[td_fe_model_node_dof(md, r, i, TD_FE_V)];
        }
    for (size_t k = 0; k < md->nbearings; k++)
        if (td_fe_model_pedestal_dof(md, k, 1) >= 0)
            fz += md->f_gravity_n[td_fe_model_pedestal_dof(md, k, 1)];
    td_assert_rel(fz, -9.81 * total, 1e-12);
    td_assert_near(fy, 0, 1e-9);
    td_fe_model_free(md);
    free_machine(m);
}

static void assembly_couplings_bearings_unbalance(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = train_machine();
    m->bearings[0].k_n_m[0][1] = 5e7;
    m->bearings[0].k_n_m[1][0] = -2e7;
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    /* Bearing 1 (pedestal): journal-pedestal coupling with row = force. */
    int32_t jy = td_fe_model_journal_dof(md, 0, 0), jz = td_fe_model_journal_dof(md, 0, 1);
    int32_t py = td_fe_model_pedestal_dof(md, 0, 0), pz = td_fe_model_pedestal_dof(md, 0, 1);
    assert_true(py >= 75 && pz == py + 1);
    td_assert_near(entry(md->K, jy, pz), -5e7, 1e-6);
    td_assert_near(entry(md->K, jz, py), 2e7, 1e-6);
    td_assert_near(entry(md->K, py, py), 2e8 + 1e9, 1e-3);
    td_assert_near(entry(md->K, pz, pz), 4e8 + 2e9, 1e-3);
    td_assert_near(entry(md->M, pz, pz), 300, 1e-12);
    td_assert_near(entry(md->C, py, jy), -1e5, 1e-9);
    /* Bearing 2 is tied to ground: no pedestal DOF. */
    assert_int_equal(td_fe_model_pedestal_dof(md, 1, 0), -1);
    assert_int_equal(td_fe_model_journal_dof(md, 1, 0), td_fe_model_node_dof(md, 0, 6, TD_FE_V));
    /* Link coupling: last HPR node to first MLPR node. */
    int32_t a = td_fe_model_node_dof(md, 0, 6, TD_FE_W), b = td_fe_model_node_dof(md, 1, 0, TD_FE_W);
    td_assert_near(entry(md->K, a, b), -5e9, 1e-3);
    a = td_fe_model_node_dof(md, 0, 6, TD_FE_ALPHA);
    b = td_fe_model_node_dof(md, 1, 0, TD_FE_ALPHA);
    td_assert_near(entry(md->K, a, b), -2e7, 1e-6);
    a = td_fe_model_node_dof(md, 0, 6, TD_FE_GAMMA);
    b = td_fe_model_node_dof(md, 1, 0, TD_FE_GAMMA);
    td_assert_near(entry(md->K, a, b), -1e8, 1e-6);
    /* Disk gyroscopics: +Ip at (beta, gamma) of the disk node, on top of the
     * shaft's own share. */
    td_fe_model *bare = NULL;
    td_machine *m2 = train_machine();
    m2->rotors[0].ndisks = 0;
    bare = td_fe_model_build(m2, &err);
    int32_t db = td_fe_model_node_dof(md, 0, 3, TD_FE_BETA), dg = td_fe_model_node_dof(md, 0, 3, TD_FE_GAMMA);
    td_assert_near(entry(md->G, db, dg) - entry(bare->G, db, dg), 60, 1e-9);
    td_assert_near(entry(md->M, db, db) - entry(bare->M, db, db), 30, 1e-9);
    int32_t dal = td_fe_model_node_dof(md, 0, 3, TD_FE_ALPHA);
    td_assert_near(entry(md->M, dal, dal) - entry(bare->M, dal, dal), 60, 1e-9);
    /* Rayleigh damping on rotor 0 only: C - bearing parts = a M + b K there. */
    int32_t s0 = td_fe_model_node_dof(md, 0, 3, TD_FE_V), s1 = td_fe_model_node_dof(md, 0, 4, TD_FE_GAMMA);
    td_assert_rel(entry(bare->C, s0, s1),
                  0.5 * entry(bare->M, s0, s1) + 2e-5 * entry(bare->K, s0, s1), 1e-12);
    int32_t t0 = td_fe_model_node_dof(md, 1, 4, TD_FE_V), t1 = td_fe_model_node_dof(md, 1, 5, TD_FE_V);
    td_assert_near(entry(md->C, t0, t1), 0, 0);
    /* Unbalance 0.01 kg m at 30 deg: F = Omega^2 me (cos(Wt+p), sin(Wt+p)). */
    int32_t uv = td_fe_model_node_dof(md, 0, 3, TD_FE_V), uw = td_fe_model_node_dof(md, 0, 3, TD_FE_W);
    td_assert_near(md->f_unbalance_cos[uv], 0.01 * cos(PI / 6), 1e-15);
    td_assert_near(md->f_unbalance_cos[uw], 0.01 * sin(PI / 6), 1e-15);
    td_assert_near(md->f_unbalance_sin[uv], -0.01 * sin(PI / 6), 1e-15);
    td_assert_near(md->f_unbalance_sin[uw], 0.01 * cos(PI / 6), 1e-15);
    /* Node positions and lookups. */
    td_assert_near(td_fe_model_node_x_m(md, 1, 4), 2.0, 1e-12);
    td_assert_near(td_fe_model_node_x_m(md, 1, 7), 3.2, 1e-12);
    assert_int_equal(td_fe_model_node_at(md, 1, 2.4), 5);
    assert_int_equal(td_fe_model_node_at(md, 1, 2.45), -1);
    assert_int_equal(td_fe_model_node_dof(md, 2, 0, TD_FE_V), -1);
    assert_true(isnan(td_fe_model_node_x_m(md, 0, 7)));
    td_fe_model_free(bare);
    td_fe_model_free(md);
    free_machine(m2);
    free_machine(m);
}

/* Unsupported rotor: the assembled K has the five rigid-body motions in
 * its null space (and the modal count in test_modal leaves them out). */
static void free_rotor_has_rigid_body_modes(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(6.0, 0.3, 0.0, 12, 0);
    td_fe_model *md = td_fe_model_build(m, &err);
    const int n = md->n_dof;
    double *u = calloc((size_t)n, sizeof(double)), *ku = calloc((size_t)n, sizeof(double));
    double km = max_abs(md->K);
    for (int r = 0; r < 5; r++) {
        memset(u, 0, (size_t)n * sizeof(double));
        for (size_t i = 0; i < md->rotors[0].nodes; i++) {
            double x = td_fe_model_node_x_m(md, 0, i);
            if (r < 3)
                u[td_fe_model_node_dof(md, 0, i, (td_fe_dir)r)] = 1;
            else if (r == 3) {
                u[td_fe_model_node_dof(md, 0, i, TD_FE_V)] = x;
                u[td_fe_model_node_dof(md, 0, i, TD_FE_GAMMA)] = 1;
            } else {
                u[td_fe_model_node_dof(md, 0, i, TD_FE_W)] = -x;
                u[td_fe_model_node_dof(md, 0, i, TD_FE_BETA)] = 1;
            }
        }
        td_sparse_csc_matvec(md->K, u, ku);
        for (int i = 0; i < n; i++)
            td_assert_near(ku[i], 0, 1e-12 * km);
    }
    free(u);
    free(ku);
    td_fe_model_free(md);
    free_machine(m);
}

static void rigid_body_and_blocks_while_open(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 0);
    td_fe_model *md = td_fe_model_begin(m, &err);
    assert_non_null(md);
    assert_null(md->M);
    assert_int_equal(td_fe_model_add_rigid_body(md, 0, 4, 241, 40, 20, 9.81, &err), TD_OK);
    int32_t d[2] = {td_fe_model_node_dof(md, 0, 0, TD_FE_V), td_fe_model_node_dof(md, 0, 4, TD_FE_V)};
    const double blk[4] = {1e6, -1e6, -1e6, 1e6};
    assert_int_equal(td_fe_model_add_block(md, TD_MODEL_K, d, 2, blk, &err), TD_OK);
    assert_int_equal(td_fe_model_add_rigid_body(md, 0, 5, 1, 1, 1, 0, &err), TD_EINVAL);
    assert_int_equal(td_fe_model_add_rigid_body(md, 0, 1, -1, 1, 1, 0, &err), TD_EINVAL);
    assert_int_equal(td_fe_model_finish(md, &err), TD_OK);
    /* The machine has gravity off; the body brings its own weight. */
    td_assert_near(md->f_gravity_n[td_fe_model_node_dof(md, 0, 4, TD_FE_W)], -241 * 9.81, 1e-9);
    td_assert_near(entry(md->M, d[1], d[1]) - entry(md->M, d[0], d[0]), 241, 1e-9);
    td_assert_near(entry(md->K, d[0], d[1]), -1e6, 1e-9);
    /* Closed: further additions are a usage error. */
    assert_int_equal(td_fe_model_add_rigid_body(md, 0, 1, 1, 1, 1, 0, &err), TD_EUSAGE);
    assert_int_equal(td_fe_model_add_block(md, TD_MODEL_M, d, 2, blk, &err), TD_EUSAGE);
    assert_int_equal(td_fe_model_finish(md, &err), TD_EUSAGE);
    td_fe_model_free(md);
    td_fe_model_free(NULL);
    free_machine(m);
}

static void disk_off_node_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 0);
    m->rotors[0].ndisks = 1;
    m->rotors[0].disks = calloc(1, sizeof(td_disk));
    m->rotors[0].disks[0] = (td_disk){.position_m = 0.3, .mass_kg = 10, .line = 7};
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "beam.ini:7: disk at position_m 0.3"));
    free_machine(m);
}

static void bearing_on_missing_rotor_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 2);
    m->bearings[1].rotor = 3;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "beam.ini:11: bearing"));
    free_machine(m);
}

static void bad_material_index_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 0);
    m->rotors[0].material = 2;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "material index 2"));
    free_machine(m);
}

static void zero_elements_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 0);
    m->rotors[0].sections[0].elements = 0;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "beam.ini:2: section elements must be >= 1"));
    free_machine(m);
}

static void bad_section_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = beam_machine(1.0, 0.2, 0.0, 4, 0);
    m->rotors[0].sections[0].inner_diameter_m = 0.25;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "beam.ini:2: rotor beam: shaft element needs"));
    free_machine(m);
}

static void link_to_same_rotor_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = train_machine();
    m->coupling.driven = 0;
    m->coupling.line = 40;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "train.ini:40: coupling"));
    free_machine(m);
}

static void negative_pedestal_mass_is_rejected(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = train_machine();
    m->bearings[2].pedestal_mass_kg = -5;
    assert_null(td_fe_model_build(m, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "train.ini:22: bearing B3 pedestal_mass_kg"));
    free_machine(m);
}

static void empty_machine_is_rejected(void **state)
{
    (void)state;
    td_error err;
    assert_null(td_fe_model_build(NULL, &err));
    assert_int_equal(err.code, TD_EINVAL);
    td_machine m;
    memset(&m, 0, sizeof m);
    assert_null(td_fe_model_build(&m, &err));
    assert_non_null(strstr(err.msg, "machine has no rotors"));
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(pinned_pinned_beam_matches_timoshenko),
    cmocka_unit_test(pinned_pinned_hollow_beam_matches_timoshenko),
    cmocka_unit_test(free_free_beam_matches_timoshenko),
    cmocka_unit_test(free_free_torsion_matches_theory),
    cmocka_unit_test(shear_coefficient_is_cowper),
    cmocka_unit_test(element_matrices_properties),
    cmocka_unit_test(assembly_symmetry_and_mass),
    cmocka_unit_test(assembly_couplings_bearings_unbalance),
    cmocka_unit_test(free_rotor_has_rigid_body_modes),
    cmocka_unit_test(rigid_body_and_blocks_while_open),
    cmocka_unit_test(disk_off_node_is_rejected),
    cmocka_unit_test(bearing_on_missing_rotor_is_rejected),
    cmocka_unit_test(bad_material_index_is_rejected),
    cmocka_unit_test(zero_elements_is_rejected),
    cmocka_unit_test(bad_section_is_rejected),
    cmocka_unit_test(link_to_same_rotor_is_rejected),
    cmocka_unit_test(negative_pedestal_mass_is_rejected),
    cmocka_unit_test(empty_machine_is_rejected),
};
TD_TEST_MAIN("fe", tests)
