/* Machine description: the K-60 fixtures, node lookup, overrides and one
 * test per error path of the loader (tiny INI files in a scratch dir). */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/coupling.h"
#include "turbodiag/machine.h"

#define PI 3.14159265358979323846

/* ------------------------------------------------------------------ */
/* Helpers                                                             */

/* A small valid machine; every line is distinct so that a test can edit
 * one by its text.  Rotor R: 1.0 m in 5 elements, nodes every 0.2 m. */
static const char *const base_lines[] = {
    "[machine]",                 /*  1 */
    "speed_rpm = 3000",          /*  2 */
    "[material steel]",          /*  3 */
    "density_kg_m3 = 7850",      /*  4 */
    "youngs_modulus_pa = 210e9", /*  5 */
    "shear_modulus_pa = 81e9",   /*  6 */
    "[rotor R]",                 /*  7 */
    "material = steel",          /*  8 */
    "section = 1.0 0.2 0 5",     /*  9 */
    "[bearing A]",               /* 10 */
    "rotor = R",                 /* 11 */
    "position_m = 0",            /* 12 */
    "kyy_n_m = 1e8",             /* 13 */
    "kzz_n_m = 1e8",             /* 14 */
    "cyy_n_s_m = 1e3",           /* 15 */
    "czz_n_s_m = 1e3",           /* 16 */
    "[bearing B]",               /* 17 */
    "rotor  =  R",               /* 18 */
    "position_m = 1.0",          /* 19 */
    "kyy_n_m = 2e8",             /* 20 */
    "kzz_n_m = 2e8",             /* 21 */
    "cyy_n_s_m = 2e3",           /* 22 */
    "czz_n_s_m = 2e3",           /* 23 */
    "[sensor S]",                /* 24 */
    "kind = displacement",       /* 25 */
    "at = journal A",            /* 26 */
    "direction = y",             /* 27 */
};
#define BASE_N (sizeof base_lines / sizeof base_lines[0])

typedef struct scratch {
    char dir[4096];
    char path[4200];
} scratch;

static void scratch_write(scratch *s, const char *text)
{
    snprintf(s->dir, sizeof s->dir, "%s", td_test_tmpdir());
    snprintf(s->path, sizeof s->path, "%s/t.ini", s->dir);
    FILE *f = fopen(s->path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static void scratch_remove(const scratch *s)
{
    unlink(s->path);
    rmdir(s->dir);
}

/* The base text with the first line equal to old replaced by repl (which
 * may hold several lines, or be "" to delete it); old == NULL appends repl.
 * *edit_line gets the file line of repl's first line. */
static char *base_edit(const char *old, const char *repl, int *edit_line)
{
    size_t cap = 8192 + strlen(repl);
    char *t = malloc(cap);
    assert_non_null(t);
    t[0] = '\0';
    int line = 0;
    bool done = false;
    for (size_t i = 0; i < BASE_N; i++) {
        if (!done && old != NULL && strcmp(base_lines[i], old) == 0) {
            done = true;
            *edit_line = line + 1;
            strcat(t, repl);
            if (repl[0] != '\0' && repl[strlen(repl) - 1] != '\n')
                strcat(t, "\n");
            for (const char *p = repl; *p; p++)
                line += *p == '\n';
            if (repl[0] != '\0' && repl[strlen(repl) - 1] != '\n')
                line++;
            continue;
        }
        strcat(t, base_lines[i]);
        strcat(t, "\n");
        line++;
    }
    if (old == NULL) {
        *edit_line = line + 1;
        strcat(t, repl);
        strcat(t, "\n");
    } else {
        assert_true(done); /* the test names a line that exists */
    }
    return t;
}

/* Load text (with overrides); returns the machine or NULL with err. */
static td_machine *load_text(const char *text, const td_machine_override *ov, size_t nov,
                             td_error *err, char *path_out, size_t path_n)
{
    scratch s;
    scratch_write(&s, text);
    td_machine *m = td_machine_load(s.path, ov, nov, err);
    if (path_out != NULL)
        snprintf(path_out, path_n, "%s", s.path);
    scratch_remove(&s);
    return m;
}

/* The edited base must fail with code, at "t.ini:LINE:" where LINE is the
 * edit line plus line_offset (or at the given absolute line if >0 and
 * absolute is set), with want in the message. */
static void expect_fail_at(const char *old, const char *repl, int line_offset, int absolute,
                           td_status code, const char *want)
{
    int el = 0;
    char *t = base_edit(old, repl, &el);
    td_error err;
    char path[4200];
    td_machine *m = load_text(t, NULL, 0, &err, path, sizeof path);
    free(t);
    if (m != NULL) {
        td_machine_free(m);
        fail_msg("loaded but expected an error containing '%s'", want);
    }
    char prefix[4300];
    snprintf(prefix, sizeof prefix, "%s:%d: ", path, absolute > 0 ? absolute : el + line_offset);
    if (strncmp(err.msg, prefix, strlen(prefix)) != 0 || strstr(err.msg, want) == NULL)
        fail_msg("error '%s'\n  wanted prefix '%s' and '%s'", err.msg, prefix, want);
    assert_int_equal(err.code, code);
}

static void expect_fail(const char *old, const char *repl, td_status code, const char *want)
{
    expect_fail_at(old, repl, 0, 0, code, want);
}

static td_machine *load_edit_ok(const char *old, const char *repl)
{
    int el = 0;
    char *t = base_edit(old, repl, &el);
    td_error err;
    td_machine *m = load_text(t, NULL, 0, &err, NULL, 0);
    free(t);
    if (m == NULL)
        fail_msg("unexpected error: %s", err.msg);
    return m;
}

static double section_mass(const td_rotor *r, double rho)
{
    double m = 0;
    for (size_t i = 0; i < r->nsections; i++) {
        const td_section *s = &r->sections[i];
        double d2 = s->outer_diameter_m * s->outer_diameter_m -
                    s->inner_diameter_m * s->inner_diameter_m;
        m += PI / 4.0 * d2 * s->length_m * rho;
    }
    return m;
}

/* ------------------------------------------------------------------ */
/* Fixtures                                                            */

static void k60_fixture_loads(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    assert_string_equal(m->name, "K-60 turbine train");
    td_assert_rel(m->speed_rad_s, 3000.0 * 2.0 * PI / 60.0, 1e-12);
    td_assert_near(m->gravity_m_s2, 9.81, 0.0);
    assert_int_equal(m->nrotors, 2);
    assert_int_equal(m->nbearings, 4);
    assert_int_equal(m->nsensors, 12);
    assert_int_equal(m->nwarnings, 0);

    long hpr = td_machine_find_rotor(m, "HPR"), mlpr = td_machine_find_rotor(m, "MLPR");
    assert_true(hpr >= 0 && mlpr >= 0);
    const td_rotor *h = &m->rotors[hpr], *l = &m->rotors[mlpr];
    double rho = m->materials[h->material].density_kg_m3;
    td_assert_near(rho, 7850.0, 0.0);
    /* Shaft masses from the sections: HPR 8-12 t, MLPR 25-40 t, and the
     * library's sum agrees with the test's to rounding. */
    double mh = section_mass(h, rho), ml = section_mass(l, rho);
    assert_true(mh > 8000 && mh < 12000);
    assert_true(ml > 25000 && ml < 40000);
    td_assert_rel(td_machine_rotor_shaft_mass_kg(h, &m->materials[h->material]), mh, 1e-12);
    td_assert_rel(td_machine_rotor_shaft_mass_kg(l, &m->materials[l->material]), ml, 1e-12);
    /* With the disks the MLPR stays within the range too. */
    double disks = 0;
    for (size_t i = 0; i < l->ndisks; i++)
        disks += l->disks[i].mass_kg;
    assert_true(ml + disks < 40000);
    /* Mesh: 20-40 elements per rotor. */
    assert_true(td_machine_rotor_elements(h) >= 20 && td_machine_rotor_elements(h) <= 40);
    assert_true(td_machine_rotor_elements(l) >= 20 && td_machine_rotor_elements(l) <= 40);
    assert_int_equal(td_machine_rotor_nodes(h), td_machine_rotor_elements(h) + 1);

    /* Paper's coefficients at every bearing; journals 0.300 x 0.300 m
     * around each bearing's node. */
    for (size_t i = 0; i < m->nbearings; i++) {
        const td_bearing *b = &m->bearings[i];
        td_assert_near(b->k_n_m[0][0], 100e6, 0);
        td_assert_near(b->k_n_m[0][1], 50e6, 0);
        td_assert_near(b->k_n_m[1][0], -20e6, 0);
        td_assert_near(b->k_n_m[1][1], 300e6, 0);
        td_assert_near(b->c_n_s_m[0][0], 50e3, 0);
        td_assert_near(b->c_n_s_m[1][1], 50e3, 0);
        td_assert_near(b->c_n_s_m[0][1], 0, 0);
        td_assert_near(b->radial_clearance_m, 350e-6, 0);
        assert_true(b->pedestal_mass_kg >= 1000 && b->pedestal_mass_kg <= 10000);
        const td_rotor *r = &m->rotors[b->rotor];
        td_assert_near(td_machine_rotor_node_x_m(r, b->node), b->position_m, TD_NODE_TOL_M);
        size_t sec = td_machine_rotor_element_section(r, b->node);
        td_assert_near(r->sections[sec].outer_diameter_m, 0.300, 0);
        td_assert_near(r->sections[sec].length_m, 0.300, 0);
    }
    /* B1, B2 on the HPR, B3, B4 on the MLPR. */
    assert_int_equal(m->bearings[td_machine_find_bearing(m, "B1")].rotor, (size_t)hpr);
    assert_int_equal(m->bearings[td_machine_find_bearing(m, "B2")].rotor, (size_t)hpr);
    assert_int_equal(m->bearings[td_machine_find_bearing(m, "B3")].rotor, (size_t)mlpr);
    assert_int_equal(m->bearings[td_machine_find_bearing(m, "B4")].rotor, (size_t)mlpr);

    long s = td_machine_find_sensor(m, "B2-vertical");
    assert_true(s >= 0);
    assert_int_equal(m->sensors[s].kind, TD_SENSOR_ACCELERATION);
    assert_int_equal(m->sensors[s].site, TD_SITE_PEDESTAL);
    assert_int_equal(m->sensors[s].direction, 1);
    assert_int_equal(m->sensors[s].target, (size_t)td_machine_find_bearing(m, "B2"));
    s = td_machine_find_sensor(m, "J3-y");
    assert_int_equal(m->sensors[s].site, TD_SITE_JOURNAL);
    assert_int_equal(m->sensors[s].kind, TD_SENSOR_DISPLACEMENT);
    assert_int_equal(m->sensors[s].direction, 0);

    assert_int_equal(m->coupling.kind, TD_COUPLING_LINK);
    assert_int_equal(m->coupling.driver, (size_t)hpr);
    assert_int_equal(m->coupling.driven, (size_t)mlpr);
    assert_true(m->coupling.link_lateral_n_m > 1e9);
    /* 180 degrees in the file is pi inside. */
    td_assert_near(h->unbalances[1].phase_rad, PI, 1e-15);

    td_assert_near(m->sim.dt_s, 1e-5, 0);
    td_assert_near(m->sim.duration_s, 1.0, 0);
    td_assert_near(m->sim.warmup_s, 0.2, 0);
    td_assert_near(m->sim.output_rate_hz, 51200, 0);
    assert_int_equal(m->sim.newton_max_iter, 20);
    td_machine_free(m);
}

static void k60_toothed_fixture_loads(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60-twc-healthy-40mw.ini", NULL, 0, &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    const td_coupling *c = &m->coupling;
    assert_int_equal(c->kind, TD_COUPLING_TOOTHED);
    assert_string_equal(c->name, "TWC");
    assert_int_equal(c->packets, 80);
    td_assert_near(c->half_mass_kg, 241, 0);
    /* Mass moments are rho J L (paper appendix C) with L of the solid
     * cylinder of area moment J and mass 241 kg: L = m / (rho sqrt(2 pi J)),
     * 0.264 m; the coupling module converts the same way. */
    double len = 241.0 / (7850.0 * sqrt(2.0 * PI * 2.15e-3));
    td_assert_near(len, 0.2641, 1e-4);
    td_assert_rel(c->half_polar_kg_m2, 7850 * 2.15e-3 * len, 1e-12);
    td_assert_rel(c->half_diametral_kg_m2, 7850 * 1.075e-3 * len, 1e-12);
    double ip = 0, id = 0;
    assert_int_equal(td_coupling_mass_moments(241, 2.15e-3, 1.075e-3, 7850, &ip, &id, NULL), TD_OK);
    td_assert_rel(c->half_polar_kg_m2, ip, 1e-12);
    td_assert_rel(c->half_diametral_kg_m2, id, 1e-12);
    td_assert_near(c->friction_reg_m_s, 1e-4, 0);
    td_assert_near(c->notch_radius_m, 0.374, 0);
    td_assert_near(c->outer_radius_m, 0.424, 0);
    td_assert_near(c->gap_m, 90e-6, 0);
    td_assert_near(c->k_y_n_m, 7.47e9, 0);
    td_assert_near(c->friction, 0.10, 0);
    td_assert_rel(c->power_w, 40e6, 1e-15); /* power_mw = 40 */
    td_assert_near(c->torque_share, 0.70, 0);
    assert_null(c->fretting_packets);
    /* 80 packets at 50 Hz pass at 4 kHz: dt 1e-5 gives 25 steps, 51.2 kHz
     * output resolves it, so no warning. */
    assert_int_equal(m->nwarnings, 0);
    /* The semi-couplings are not also disks on the rotor ends. */
    for (size_t r = 0; r < m->nrotors; r++)
        for (size_t i = 0; i < m->rotors[r].ndisks; i++)
            assert_true(m->rotors[r].disks[i].mass_kg != 241);
    td_machine_free(m);
}

/* ------------------------------------------------------------------ */
/* Nodes                                                               */

static uint64_t splitmix(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform(uint64_t *s)
{
    return (double)(splitmix(s) >> 11) * (1.0 / 9007199254740992.0);
}

static void node_lookup_properties(void **state)
{
    (void)state;
    uint64_t seed = 42;
    td_section secs[6];
    for (int trial = 0; trial < 50; trial++) {
        td_rotor r;
        memset(&r, 0, sizeof r);
        r.nsections = 1 + splitmix(&seed) % 6;
        r.sections = secs;
        double len = 0;
        size_t ne = 0;
        for (size_t i = 0; i < r.nsections; i++) {
            /* Elements longer than 10 mm so that the 1 mm windows of
             * neighbouring nodes never overlap. */
            secs[i].length_m = 0.05 + uniform(&seed) * 2.0;
            secs[i].elements = 1 + (int)(splitmix(&seed) % 4);
            secs[i].outer_diameter_m = 0.3;
            secs[i].inner_diameter_m = 0;
            len += secs[i].length_m;
            ne += (size_t)secs[i].elements;
        }
        assert_int_equal(td_machine_rotor_nodes(&r), ne + 1);
        td_assert_rel(td_machine_rotor_length_m(&r), len, 1e-14);
        td_assert_near(td_machine_rotor_node_x_m(&r, 0), 0.0, 0.0);
        td_assert_rel(td_machine_rotor_node_x_m(&r, ne), len, 1e-14);
        for (size_t k = 0; k <= ne; k++) {
            double x = td_machine_rotor_node_x_m(&r, k);
            if (k > 0)
                assert_true(x > td_machine_rotor_node_x_m(&r, k - 1));
            assert_int_equal(td_machine_rotor_node_at(&r, x, NULL, NULL), (long)k);
            assert_int_equal(td_machine_rotor_node_at(&r, x + 0.99e-3, NULL, NULL), (long)k);
            assert_int_equal(td_machine_rotor_node_at(&r, x - 0.99e-3, NULL, NULL), (long)k);
            if (k < ne) {
                double x1 = td_machine_rotor_node_x_m(&r, k + 1);
                double below = 0, above = 0;
                assert_int_equal(td_machine_rotor_node_at(&r, 0.5 * (x + x1), &below, &above), -1);
                td_assert_near(below, x, 0.0);
                td_assert_near(above, x1, 0.0);
                assert_int_equal(td_machine_rotor_node_at(&r, x + 1.01e-3, NULL, NULL), -1);
            }
        }
        /* Outside the rotor there is no node on one side. */
        double below = 0, above = 0;
        assert_int_equal(td_machine_rotor_node_at(&r, -0.5, &below, &above), -1);
        assert_true(isnan(below));
        td_assert_near(above, 0.0, 0.0);
        assert_int_equal(td_machine_rotor_node_at(&r, len + 0.5, &below, &above), -1);
        assert_true(isnan(above));
        /* Every element belongs to a section, in order. */
        size_t e = 0;
        for (size_t i = 0; i < r.nsections; i++)
            for (int j = 0; j < secs[i].elements; j++)
                assert_int_equal(td_machine_rotor_element_section(&r, e++), i);
        assert_int_equal(td_machine_rotor_element_section(&r, e), r.nsections);
    }
}

static void position_within_1mm_is_on_node(void **state)
{
    (void)state;
    td_machine *m = load_edit_ok("position_m = 0", "position_m = 0.2009");
    assert_int_equal(m->bearings[0].node, 1);
    td_machine_free(m);
    m = load_edit_ok("position_m = 0", "position_m = 0.1991");
    assert_int_equal(m->bearings[0].node, 1);
    td_machine_free(m);
}

static void position_off_node_names_nearest(void **state)
{
    (void)state;
    expect_fail("position_m = 0", "position_m = 0.25", TD_ERANGE,
                "bearing position 0.25 m is not on a node of rotor R: the nearest nodes are at "
                "0.2 m and 0.4 m");
    expect_fail("position_m = 0", "position_m = 0.4011", TD_ERANGE,
                "nearest nodes are at 0.4 m and 0.6 m");
    expect_fail("position_m = 0", "position_m = 1.5", TD_ERANGE,
                "bearing position 1.5 m is outside rotor R (0 to 1 m)");
    expect_fail_at(NULL, "[sensor N]\nat = node R 0.5\nkind = velocity\ndirection = z", 1, 0,
                   TD_ERANGE, "sensor position 0.5 m is not on a node");
    expect_fail_at("section = 1.0 0.2 0 5", "section = 1.0 0.2 0 5\ndisk = 0.3 10 1 1", 1, 0,
                   TD_ERANGE, "rotor disk position 0.3 m is not on a node");
    expect_fail_at("section = 1.0 0.2 0 5", "section = 1.0 0.2 0 5\nunbalance = 0.7 1e-3 0", 1,
                   0, TD_ERANGE, "rotor unbalance position 0.7 m is not on a node");
}

/* ------------------------------------------------------------------ */
/* Base file and parser behaviour                                      */

static void base_loads_with_defaults(void **state)
{
    (void)state;
    td_machine *m = load_edit_ok("direction = y", "direction = y");
    assert_int_equal(m->nrotors, 1);
    /* name defaults to the file's base name */
    assert_string_equal(m->name, "t");
    td_assert_near(m->gravity_m_s2, 9.81, 0);
    td_assert_near(m->bearings[0].radial_clearance_m, 350e-6, 0);
    td_assert_near(m->bearings[0].k_n_m[0][1], 0, 0);
    td_assert_near(m->bearings[0].pedestal_mass_kg, 0, 0);
    td_assert_near(m->bearings[1].k_n_m[1][1], 2e8, 0);
    assert_int_equal(m->bearings[1].node, 5);
    assert_int_equal(m->coupling.kind, TD_COUPLING_NONE);
    td_assert_near(m->sim.dt_s, 1e-5, 0);
    td_assert_near(m->sim.newton_tol, 1e-8, 0);
    assert_int_equal(m->sensors[0].node, 0);
    assert_string_equal(td_machine_sensor_kind_name(m->sensors[0].kind), "displacement");
    assert_string_equal(td_machine_sensor_site_name(m->sensors[0].site), "journal");
    assert_int_equal(m->nwarnings, 0);
    td_machine_free(m);
}

static void inline_comments_and_indentation(void **state)
{
    (void)state;
    /* ';' after a blank starts a comment (inih's rule) ... */
    td_machine *m = load_edit_ok("kzz_n_m = 1e8", "kzz_n_m = 3e8 ; N/m, paper");
    td_assert_near(m->bearings[0].k_n_m[1][1], 3e8, 0);
    td_machine_free(m);
    /* ... an indented line is a key of its own, not a continuation ... */
    m = load_edit_ok("kzz_n_m = 1e8", "    kzz_n_m = 4e8");
    td_assert_near(m->bearings[0].k_n_m[1][1], 4e8, 0);
    td_machine_free(m);
    /* ... and a header may carry a comment. */
    m = load_edit_ok("[bearing A]", "[bearing A]   ; the front bearing");
    assert_string_equal(m->bearings[0].name, "A");
    td_machine_free(m);
    /* Without a blank the ';' is part of the value, and '#' is no inline
     * comment at all. */
    expect_fail("kzz_n_m = 1e8", "kzz_n_m = 1e8;x", TD_EFORMAT,
                "bearing kzz_n_m: expected a number (got '1e8;x')");
    expect_fail("kzz_n_m = 1e8", "kzz_n_m = 1e8 # N/m", TD_EFORMAT,
                "expected a number (got '1e8 # N/m')");
}

static void malformed_lines(void **state)
{
    (void)state;
    expect_fail("[bearing A]", "[bearing A", TD_EFORMAT, "section header without ']'");
    expect_fail("[bearing A]", "[bearing A] x", TD_EFORMAT, "text after the section header");
    expect_fail("[bearing A]", "[bearing A B]", TD_EFORMAT, "[kind] or [kind name]");
    expect_fail("kzz_n_m = 1e8", "kzz_n_m 1e8", TD_EFORMAT, "expected 'key = value'");
    expect_fail("kzz_n_m = 1e8", "= 1e8", TD_EFORMAT, "missing key before '='");
    expect_fail("kzz_n_m = 1e8", "kzz_n_m = abc", TD_EFORMAT, "expected a number (got 'abc')");
    expect_fail("kzz_n_m = 1e8", "kzz_n_m = 1e999", TD_ERANGE, "not finite");
    char longline[400];
    memset(longline, ' ', sizeof longline);
    memcpy(longline, "kzz_n_m = 1e8", 13);
    memcpy(longline + 250, "; x", 3);
    longline[260] = '\0';
    expect_fail("kzz_n_m = 1e8", longline, TD_EFORMAT, "characters long, at most");
    /* A key before any section. */
    int el = 0;
    char *t = base_edit(NULL, "", &el);
    size_t n = strlen(t);
    char *t2 = malloc(n + 32);
    assert_non_null(t2);
    snprintf(t2, n + 32, "speed_rpm = 1\n%s", t);
    td_error err;
    char path[4200];
    assert_null(load_text(t2, NULL, 0, &err, path, sizeof path));
    assert_non_null(strstr(err.msg, ":1: key 'speed_rpm' before any [section]"));
    free(t);
    free(t2);
}

static void missing_file(void **state)
{
    (void)state;
    td_error err;
    assert_null(td_machine_load("no/such/machine.ini", NULL, 0, &err));
    assert_int_equal(err.code, TD_EIO);
    assert_non_null(strstr(err.msg, "no/such/machine.ini: cannot open"));
}

/* ------------------------------------------------------------------ */
/* Error paths                                                         */

static void unknown_section(void **state)
{
    (void)state;
    expect_fail(NULL, "[gearbox G]\nratio = 2", TD_EFORMAT, "unknown section [gearbox G]");
    expect_fail(NULL, "[rotor]\nmaterial = steel", TD_EFORMAT, "needs a name: [rotor NAME]");
    expect_fail(NULL, "[simulation X]", TD_EFORMAT, "[simulation] takes no name");
}

static void unknown_key(void **state)
{
    (void)state;
    expect_fail("kzz_n_m = 1e8", "kzz_nm = 1e8", TD_EFORMAT,
                "unknown key 'kzz_nm' in [bearing A]");
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\nradial_clearance_um = 350", 1, 0,
                   TD_EFORMAT, "radial_clearance_m, in metres");
}

static void missing_required_key(void **state)
{
    (void)state;
    /* Named at the section's header, line 10. */
    expect_fail_at("kzz_n_m = 1e8", "", 0, 10, TD_EFORMAT,
                   "[bearing A] lacks the required key kzz_n_m");
    expect_fail_at("speed_rpm = 3000", "", 0, 1, TD_EFORMAT,
                   "[machine] lacks the required key speed_rpm");
    expect_fail_at("section = 1.0 0.2 0 5", "", 0, 7, TD_EFORMAT,
                   "[rotor R] lacks the required key section");
}

static void missing_sections(void **state)
{
    (void)state;
    td_error err;
    char path[4200];
    assert_null(load_text("[material steel]\n", NULL, 0, &err, path, sizeof path));
    assert_non_null(strstr(err.msg, "no [machine] section"));
    assert_null(load_text("[machine]\nspeed_rpm = 1\n", NULL, 0, &err, path, sizeof path));
    assert_non_null(strstr(err.msg, "no [rotor NAME] section"));
}

static void duplicate_section(void **state)
{
    (void)state;
    expect_fail(NULL, "[bearing A]", TD_EFORMAT, "duplicate section [bearing A] (first at line 10)");
    expect_fail(NULL, "[machine]", TD_EFORMAT, "duplicate section [machine] (first at line 1)");
}

static void duplicate_scalar_key(void **state)
{
    (void)state;
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\nkzz_n_m = 2e8", 1, 0, TD_EFORMAT,
                   "duplicate key kzz_n_m (first at line 14)");
}

static void list_keys_repeat(void **state)
{
    (void)state;
    td_machine *m = load_edit_ok("section = 1.0 0.2 0 5",
                                 "section = 0.4 0.2 0 2\nsection = 0.6 0.3 0.1 3\n"
                                 "disk = 0.4 100 2 1.5\ndisk = 1.0 50 1 1\n"
                                 "unbalance = 0.4 1e-3 90");
    const td_rotor *r = &m->rotors[0];
    assert_int_equal(r->nsections, 2);
    assert_int_equal(r->ndisks, 2);
    assert_int_equal(r->nunbalances, 1);
    assert_int_equal(r->disks[0].node, 2);
    assert_int_equal(r->disks[1].node, 5);
    td_assert_near(r->sections[1].inner_diameter_m, 0.1, 0);
    td_assert_near(r->unbalances[0].phase_rad, PI / 2, 1e-15);
    td_machine_free(m);
}

static void missing_material(void **state)
{
    (void)state;
    expect_fail("material = steel", "material = iron", TD_EFORMAT,
                "rotor material 'iron' is not defined (no [material iron])");
}

static void nonphysical_values(void **state)
{
    (void)state;
    const char *sec = "section = 1.0 0.2 0 5";
    expect_fail(sec, "section = -1.0 0.2 0 5", TD_ERANGE,
                "rotor section length_m must be > 0 (got -1)");
    expect_fail(sec, "section = 1.0 0 0 5", TD_ERANGE, "outer_diameter_m must be > 0 (got 0)");
    expect_fail(sec, "section = 1.0 0.2 -0.1 5", TD_ERANGE, "inner_diameter_m must be >= 0");
    expect_fail(sec, "section = 1.0 0.2 0.2 5", TD_ERANGE,
                "inner_diameter_m must be < outer_diameter_m (got 0.2 >= 0.2)");
    expect_fail(sec, "section = 1.0 0.2 0 0", TD_ERANGE,
                "elements must be an integer from 1 to 10000 (got 0)");
    expect_fail(sec, "section = 1.0 0.2 0 2.5", TD_ERANGE, "elements must be an integer");
    expect_fail(sec, "section = 1.0 0.2 0", TD_EFORMAT,
                "rotor section needs 4 fields 'length_m outer_diameter_m inner_diameter_m "
                "elements' (got 3");
    expect_fail_at(sec, "section = 1.0 0.2 0 5\ndisk = 0.4 -5 1 1", 1, 0, TD_ERANGE,
                   "rotor disk mass_kg must be > 0 (got -5)");
    expect_fail_at(sec, "section = 1.0 0.2 0 5\ndisk = 0.4 5 3 1", 1, 0, TD_ERANGE,
                   "exceeds twice diametral_kg_m2");
    expect_fail_at(sec, "section = 1.0 0.2 0 5\nunbalance = 0.4 -1e-3 0", 1, 0, TD_ERANGE,
                   "rotor unbalance kg_m must be >= 0");
    expect_fail("youngs_modulus_pa = 210e9", "youngs_modulus_pa = -210e9", TD_ERANGE,
                "material youngs_modulus_pa must be > 0 (got -2.1e+11)");
    expect_fail("density_kg_m3 = 7850", "density_kg_m3 = 0", TD_ERANGE,
                "material density_kg_m3 must be > 0 (got 0)");
    /* G = 60 GPa with E = 210 GPa would mean Poisson's ratio 0.75. */
    expect_fail("shear_modulus_pa = 81e9", "shear_modulus_pa = 60e9", TD_ERANGE,
                "Poisson's ratio E/(2G) - 1 = 0.75");
    expect_fail("speed_rpm = 3000", "speed_rpm = -3000", TD_ERANGE,
                "machine speed_rpm must be >= 0 (got -3000)");
    expect_fail_at("speed_rpm = 3000", "speed_rpm = 3000\ngravity_m_s2 = -9.81", 1, 0, TD_ERANGE,
                   "machine gravity_m_s2 must be >= 0");
    expect_fail_at("section = 1.0 0.2 0 5", "section = 1.0 0.2 0 5\nrayleigh_beta_s = -1e-6", 1,
                   0, TD_ERANGE, "rotor rayleigh_beta_s must be >= 0");
}

static void bearing_coefficients(void **state)
{
    (void)state;
    expect_fail("kzz_n_m = 1e8", "kzz_n_m = -3e7", TD_ERANGE,
                "bearing kzz_n_m must be > 0 (got -3e+07)");
    expect_fail("kyy_n_m = 1e8", "kyy_n_m = 0", TD_ERANGE, "bearing kyy_n_m must be > 0 (got 0)");
    expect_fail("cyy_n_s_m = 1e3", "cyy_n_s_m = -1", TD_ERANGE,
                "bearing cyy_n_s_m must be >= 0 (got -1)");
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\nradial_clearance_m = 0", 1, 0, TD_ERANGE,
                   "bearing radial_clearance_m must be > 0");
    /* Cross-coupled terms take any sign. */
    td_machine *m = load_edit_ok("kzz_n_m = 1e8", "kzz_n_m = 1e8\nkyz_n_m = -5e7\nkzy_n_m = 2e7\n"
                                                  "cyz_n_s_m = -10\nczy_n_s_m = 10");
    td_assert_near(m->bearings[0].k_n_m[0][1], -5e7, 0);
    td_assert_near(m->bearings[0].k_n_m[1][0], 2e7, 0);
    td_assert_near(m->bearings[0].c_n_s_m[0][1], -10, 0);
    td_assert_near(m->bearings[0].c_n_s_m[1][0], 10, 0);
    td_machine_free(m);
}

static void bearing_pedestal(void **state)
{
    (void)state;
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\npedestal_kyy_n_m = 1e9", 1, 0, TD_EFORMAT,
                   "bearing pedestal_kyy_n_m given but pedestal_mass_kg is 0");
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\npedestal_mass_kg = 2000\npedestal_kyy_n_m = 1e9",
                   0, 10, TD_EFORMAT, "[bearing A] lacks the required key pedestal_kzz_n_m");
    expect_fail_at("kzz_n_m = 1e8", "kzz_n_m = 1e8\npedestal_mass_kg = -1", 1, 0, TD_ERANGE,
                   "bearing pedestal_mass_kg must be >= 0");
    td_machine *m = load_edit_ok("kzz_n_m = 1e8",
                                 "kzz_n_m = 1e8\npedestal_mass_kg = 2000\npedestal_kyy_n_m = 1e9\n"
                                 "pedestal_kzz_n_m = 2e9\npedestal_czz_n_s_m = 5e4");
    td_assert_near(m->bearings[0].pedestal_k_n_m[1], 2e9, 0);
    td_assert_near(m->bearings[0].pedestal_c_n_s_m[0], 0, 0);
    td_assert_near(m->bearings[0].pedestal_c_n_s_m[1], 5e4, 0);
    td_machine_free(m);
}

static void bearing_rotor_reference(void **state)
{
    (void)state;
    expect_fail_at("rotor = R", "", 0, 10, TD_EFORMAT, "[bearing A] lacks the required key rotor");
    expect_fail("rotor = R", "rotor = Q", TD_EFORMAT,
                "bearing rotor 'Q' is not defined (no [rotor Q])");
}

static void bearing_support(void **state)
{
    (void)state;
    /* Bearing B moved onto A's node: two bearings on one node. */
    expect_fail_at("position_m = 1.0", "position_m = 0.0", 0, 17, TD_EFORMAT,
                   "bearing B is on the same node of rotor R as bearing A (line 10)");
    /* A second rotor with one bearing only. */
    expect_fail_at(NULL,
                   "[rotor Q]\nmaterial = steel\nsection = 1 0.2 0 2\n[bearing C]\nrotor = Q\n"
                   "position_m = 0.5\nkyy_n_m = 1e8\nkzz_n_m = 1e8\ncyy_n_s_m = 0\nczz_n_s_m = 0",
                   0, 0, TD_EFORMAT, "rotor Q is carried by 1 bearing; at least two are needed");
}

static void sensor_errors(void **state)
{
    (void)state;
    expect_fail("at = journal A", "at = pedestal Z", TD_EFORMAT,
                "sensor at: no bearing 'Z' (got 'pedestal Z')");
    expect_fail("at = journal A", "at = node Q 0.2", TD_EFORMAT, "sensor at: no rotor 'Q'");
    expect_fail("at = journal A", "at = shaft A", TD_EFORMAT,
                "sensor at must be 'pedestal BEARING', 'journal BEARING' or 'node ROTOR "
                "POSITION_M' (got 'shaft A')");
    expect_fail("kind = displacement", "kind = jerk", TD_EFORMAT,
                "sensor kind must be displacement, velocity, acceleration or keyphasor (got 'jerk')");
    expect_fail("direction = y", "direction = x", TD_EFORMAT,
                "sensor direction must be y (horizontal) or z (vertical) (got 'x')");
    td_machine *m = load_edit_ok("at = journal A", "at = node R 0.6");
    assert_int_equal(m->sensors[0].site, TD_SITE_NODE);
    assert_int_equal(m->sensors[0].node, 3);
    td_machine_free(m);
}

static void simulation_errors(void **state)
{
    (void)state;
    expect_fail_at(NULL, "[simulation]\ndt_s = 1e-4\noutput_rate_hz = 51200", 2, 0, TD_ERANGE,
                   "simulation output_rate_hz 51200 exceeds the integration rate 1/dt_s = "
                   "10000 Hz");
    expect_fail_at(NULL, "[simulation]\nwarmup_s = -0.1", 1, 0, TD_ERANGE,
                   "simulation warmup_s must be >= 0 (got -0.1)");
    expect_fail_at(NULL, "[simulation]\nduration_s = 0", 1, 0, TD_ERANGE,
                   "simulation duration_s must be > 0 (got 0)");
    expect_fail_at(NULL, "[simulation]\ndt_s = -1e-5", 1, 0, TD_ERANGE,
                   "simulation dt_s must be > 0");
    expect_fail_at(NULL, "[simulation]\nduration_s = 1e-6", 1, 0, TD_ERANGE,
                   "must be longer than dt_s");
    expect_fail_at(NULL, "[simulation]\nnewton_max_iter = 0", 1, 0, TD_ERANGE,
                   "simulation newton_max_iter must be an integer from 1 to 1000 (got '0')");
    expect_fail_at(NULL, "[simulation]\nnewton_tol = 2", 1, 0, TD_ERANGE,
                   "simulation newton_tol must be < 1");
}

static void warnings_are_collected(void **state)
{
    (void)state;
    /* A pedestal sensor on a bearing tied to ground reads zero. */
    td_machine *m = load_edit_ok("at = journal A", "at = pedestal A");
    assert_int_equal(m->nwarnings, 1);
    assert_non_null(strstr(m->warnings[0], ":26: sensor S is on the pedestal of bearing A"));
    assert_non_null(strstr(m->warnings[0], "will read zero"));
    td_machine_free(m);
    /* 2 ms steps are 10 per revolution at 3000 rpm, fewer than 20. */
    m = load_edit_ok(NULL, "[simulation]\ndt_s = 2e-3\noutput_rate_hz = 500");
    assert_int_equal(m->nwarnings, 1);
    assert_non_null(strstr(m->warnings[0], "gives 10.0 steps per revolution"));
    assert_false(td_machine_simulation_resolves(&m->sim, 50.0));
    assert_true(td_machine_simulation_resolves(&m->sim, 25.0));
    /* The list is bounded and counts what it drops. */
    for (int i = 0; i < TD_MACHINE_WARNINGS_MAX + 3; i++)
        td_machine_add_warning(m, "extra %d", i);
    assert_int_equal(m->nwarnings, TD_MACHINE_WARNINGS_MAX);
    assert_int_equal(m->nwarnings_dropped, 4);
    td_machine_free(m);
}

/* A toothed coupling between R and a second rotor Q on its own two
 * bearings, with extra lines. */
static char *toothed_text(const char *extra)
{
    static const char *const twc =
        "[rotor Q]\nmaterial = steel\nsection = 1 0.2 0 2\n"
        "[bearing C]\nrotor = Q\nposition_m = 0\nkyy_n_m = 1e8\nkzz_n_m = 1e8\n"
        "cyy_n_s_m = 0\nczz_n_s_m = 0\n"
        "[bearing D]\nrotor = Q\nposition_m = 1\nkyy_n_m = 1e8\nkzz_n_m = 1e8\n"
        "cyy_n_s_m = 0\nczz_n_s_m = 0\n"
        "[coupling T]\nrotors = R Q\nkind = toothed\nhalf_mass_kg = 241\n"
        "half_polar_kg_m2 = 4\nhalf_diametral_kg_m2 = 2.5\nnotch_radius_m = 0.374\n"
        "outer_radius_m = 0.424\naxial_offset_m = 0.035\nnotch_width_m = 15.18e-3\n"
        "gap_m = 90e-6\nk_y_n_m = 7.47e9\nk_z_n_m = 1.05e9\nc_y_n_s_m = 5e3\nfriction = 0.1\n"
        "power_w = 40e6\n";
    char *all = malloc(strlen(twc) + strlen(extra) + 2);
    assert_non_null(all);
    strcpy(all, twc);
    strcat(all, extra);
    int el = 0;
    char *t = base_edit(NULL, all, &el);
    free(all);
    return t;
}

static td_machine *load_toothed(const char *extra, td_error *err)
{
    char *t = toothed_text(extra);
    td_machine *m = load_text(t, NULL, 0, err, NULL, 0);
    free(t);
    return m;
}

static void expect_toothed_fail(const char *extra, td_status code, const char *want)
{
    td_error err;
    td_machine *m = load_toothed(extra, &err);
    if (m != NULL) {
        td_machine_free(m);
        fail_msg("loaded but expected '%s'", want);
    }
    if (strstr(err.msg, want) == NULL)
        fail_msg("error '%s' lacks '%s'", err.msg, want);
    assert_int_equal(err.code, code);
}

static void toothed_coupling(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = load_toothed("fretting_packets = 1 5 10-12\nfretting_extra_gap_m = 20e-6\n"
                                 "offset_y_um = 150\nangle_z_mrad = 0.5\n",
                                 &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    const td_coupling *c = &m->coupling;
    assert_int_equal(c->packets, 80);
    td_assert_near(c->friction_reg_m_s, 1e-4, 0);
    td_assert_near(c->torque_share, 1.0, 0);
    td_assert_rel(c->offset_y_m, 150e-6, 1e-12);
    td_assert_rel(c->angle_z_rad, 0.5e-3, 1e-12);
    td_assert_near(c->fretting_extra_gap_m, 20e-6, 0);
    assert_non_null(c->fretting_packets);
    int n = 0;
    for (int k = 0; k < c->packets; k++)
        n += c->fretting_packets[k];
    assert_int_equal(n, 5);
    assert_true(c->fretting_packets[0] && c->fretting_packets[4] && c->fretting_packets[9] &&
                c->fretting_packets[11] && !c->fretting_packets[12]);
    td_machine_free(m);

    /* Area moments with an explicit axial length: I = rho J L. */
    {
        char *t = toothed_text("");
        char *p = strstr(t, "half_polar_kg_m2 = 4\nhalf_diametral_kg_m2 = 2.5\n");
        assert_non_null(p);
        const char *repl = "material = steel\npolar_area_moment_m4 = 2e-3\n"
                           "diametral_area_moment_m4 = 1.5e-3\naxial_length_m = 0.3\n";
        size_t cut = strlen("half_polar_kg_m2 = 4\nhalf_diametral_kg_m2 = 2.5\n");
        char *t2 = malloc(strlen(t) + strlen(repl) + 1);
        assert_non_null(t2);
        memcpy(t2, t, (size_t)(p - t));
        strcpy(t2 + (p - t), repl);
        strcat(t2, p + cut);
        m = load_text(t2, NULL, 0, &err, NULL, 0);
        free(t);
        free(t2);
        if (m == NULL)
            fail_msg("%s", err.msg);
        td_assert_rel(m->coupling.half_polar_kg_m2, 7850 * 2e-3 * 0.3, 1e-12);
        td_assert_rel(m->coupling.half_diametral_kg_m2, 7850 * 1.5e-3 * 0.3, 1e-12);
        td_machine_free(m);
    }

    m = load_toothed("packets = 8\nfretting_packets = all\n", &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    for (int k = 0; k < 8; k++)
        assert_true(m->coupling.fretting_packets[k]);
    td_machine_free(m);
}

static void toothed_coupling_errors(void **state)
{
    (void)state;
    expect_toothed_fail("fretting_packets = 0 3\n", TD_ERANGE,
                        "fretting_packets: '0' is not a packet number or range a-b within 1 to "
                        "80");
    expect_toothed_fail("fretting_packets = 81\n", TD_ERANGE, "'81' is not a packet number");
    expect_toothed_fail("fretting_packets = 5-3\n", TD_ERANGE, "'5-3' is not a packet number");
    expect_toothed_fail("fretting_packets = 3 1-4\n", TD_EFORMAT, "packet 3 listed twice");
    expect_toothed_fail("power_mw = 40\n", TD_EFORMAT, "give power_w or power_mw, not both");
    expect_toothed_fail("lateral_stiffness_n_m = 1e9\n", TD_EFORMAT,
                        "unknown key 'lateral_stiffness_n_m' in [coupling T]: it applies only "
                        "to kind = link");
    expect_toothed_fail("polar_area_moment_m4 = 2e-3\n", TD_EFORMAT, "not both");
    expect_toothed_fail("fretting_stiffness_loss = 1\n", TD_ERANGE,
                        "coupling fretting_stiffness_loss must be >= 0 and < 1 (got 1)");
    expect_toothed_fail("torque_share = 1.5\n", TD_ERANGE,
                        "coupling torque_share must be between 0 and 1 (got 1.5)");
    expect_toothed_fail("friction_reg_m_s = 0\n", TD_ERANGE, "friction_reg_m_s must be > 0");
    expect_toothed_fail("packets = 0\n", TD_ERANGE, "packets must be an integer from 1 to 1000");
    /* 8 packets at 50 Hz pass at 400 Hz: fine for dt, but at 10 packets
     * and a 500 Hz output the packet frequency aliases. */
    td_error err;
    td_machine *m = load_toothed("packets = 10\n[simulation]\noutput_rate_hz = 500\n", &err);
    if (m == NULL)
        fail_msg("%s", err.msg);
    assert_int_equal(m->nwarnings, 1);
    assert_non_null(strstr(m->warnings[0], "will alias"));
    td_machine_free(m);
}

static void coupling_errors(void **state)
{
    (void)state;
    static const char *const q =
        "[rotor Q]\nmaterial = steel\nsection = 1 0.2 0 2\n"
        "[bearing C]\nrotor = Q\nposition_m = 0\nkyy_n_m = 1e8\nkzz_n_m = 1e8\n"
        "cyy_n_s_m = 0\nczz_n_s_m = 0\n[coupling L]\nkind = link\n"
        "lateral_stiffness_n_m = 1e10\nangular_stiffness_n_m_rad = 1e9\n"
        "torsional_stiffness_n_m_rad = 1e9\n";
    char buf[2048];
    /* One bearing on Q is enough once Q is coupled to R. */
    snprintf(buf, sizeof buf, "%srotors = R Q", q);
    int el = 0;
    char *t = base_edit(NULL, buf, &el);
    td_error err;
    td_machine *m = load_text(t, NULL, 0, &err, NULL, 0);
    free(t);
    if (m == NULL)
        fail_msg("%s", err.msg);
    assert_int_equal(m->coupling.kind, TD_COUPLING_LINK);
    assert_int_equal(m->coupling.driven, 1);
    td_machine_free(m);

    snprintf(buf, sizeof buf, "%srotors = R R", q);
    expect_fail_at(NULL, buf, 15, 0, TD_EFORMAT, "coupling rotors must be two different rotors");
    snprintf(buf, sizeof buf, "%srotors = R X", q);
    expect_fail_at(NULL, buf, 15, 0, TD_EFORMAT, "coupling rotors: no rotor 'X'");
    snprintf(buf, sizeof buf, "%srotors = R", q);
    expect_fail_at(NULL, buf, 15, 0, TD_EFORMAT, "must name two rotors, driver then driven");
    snprintf(buf, sizeof buf, "%srotors = R Q\nk_y_n_m = 1e9", q);
    expect_fail_at(NULL, buf, 16, 0, TD_EFORMAT, "it applies only to kind = toothed");
    snprintf(buf, sizeof buf, "%srotors = R Q\n[coupling M]", q);
    expect_fail_at(NULL, buf, 16, 0, TD_EFORMAT, "only one [coupling] is supported");
    expect_fail_at(NULL, "[coupling K]\nrotors = R R\nkind = gear", 2, 0, TD_EFORMAT,
                   "coupling kind must be link or toothed (got 'gear')");
}

/* ------------------------------------------------------------------ */
/* Overrides                                                           */

static void overrides_apply_last(void **state)
{
    (void)state;
    const td_machine_override ov[] = {
        {"machine.speed_rpm=3600"},
        {"simulation.dt_s=5e-6"},     /* creates [simulation] */
        {"bearing A.kzz_n_m = 2e8"},  /* replaces the file's line */
        {"bearing A.kzz_n_m=2.5e8"},  /* the last one wins */
        {"rotor R.disk=0.4 10 1 1"},  /* a list key gains an item */
    };
    int el = 0;
    char *t = base_edit(NULL, "", &el);
    td_error err;
    td_machine *m = load_text(t, ov, sizeof ov / sizeof ov[0], &err, NULL, 0);
    free(t);
    if (m == NULL)
        fail_msg("%s", err.msg);
    td_assert_rel(m->speed_rad_s, 3600.0 * 2 * PI / 60, 1e-12);
    td_assert_near(m->sim.dt_s, 5e-6, 0);
    td_assert_near(m->bearings[0].k_n_m[1][1], 2.5e8, 0);
    td_assert_near(m->bearings[1].k_n_m[1][1], 2e8, 0);
    assert_int_equal(m->rotors[0].ndisks, 1);
    assert_int_equal(m->rotors[0].disks[0].node, 2);
    td_machine_free(m);
}

static void override_errors(void **state)
{
    (void)state;
    int el = 0;
    char *t = base_edit(NULL, "", &el);
    struct {
        const char *set;
        td_status code;
        const char *want;
    } cases[] = {
        {"bearing A.kzz_n_m=-3e7", TD_ERANGE,
         "--set bearing A.kzz_n_m=-3e7: bearing kzz_n_m must be > 0 (got -3e+07)"},
        {"bearing Z.kzz_n_m=1e8", TD_EUSAGE, "--set bearing Z.kzz_n_m=1e8: "},
        {"machine.speedrpm=3000", TD_EFORMAT,
         "--set machine.speedrpm=3000: unknown key 'speedrpm' in [machine]"},
        {"speed_rpm=3000", TD_EUSAGE, "expected section.key=value"},
        {"machine.speed_rpm", TD_EUSAGE, "expected section.key=value"},
        {"simulation.dt_s=1e-3", TD_ERANGE, "--set simulation.dt_s=1e-3: simulation "
                                            "output_rate_hz 51200 exceeds"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        td_machine_override ov = {cases[i].set};
        td_error err;
        td_machine *m = load_text(t, &ov, 1, &err, NULL, 0);
        if (m != NULL) {
            td_machine_free(m);
            fail_msg("--set %s loaded", cases[i].set);
        }
        if (strstr(err.msg, cases[i].want) == NULL)
            fail_msg("--set %s: error '%s' lacks '%s'", cases[i].set, err.msg, cases[i].want);
        assert_int_equal(err.code, cases[i].code);
    }
    free(t);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(k60_fixture_loads),
    cmocka_unit_test(k60_toothed_fixture_loads),
    cmocka_unit_test(node_lookup_properties),
    cmocka_unit_test(position_within_1mm_is_on_node),
    cmocka_unit_test(position_off_node_names_nearest),
    cmocka_unit_test(base_loads_with_defaults),
    cmocka_unit_test(inline_comments_and_indentation),
    cmocka_unit_test(malformed_lines),
    cmocka_unit_test(missing_file),
    cmocka_unit_test(unknown_section),
    cmocka_unit_test(unknown_key),
    cmocka_unit_test(missing_required_key),
    cmocka_unit_test(missing_sections),
    cmocka_unit_test(duplicate_section),
    cmocka_unit_test(duplicate_scalar_key),
    cmocka_unit_test(list_keys_repeat),
    cmocka_unit_test(missing_material),
    cmocka_unit_test(nonphysical_values),
    cmocka_unit_test(bearing_coefficients),
    cmocka_unit_test(bearing_pedestal),
    cmocka_unit_test(bearing_rotor_reference),
    cmocka_unit_test(bearing_support),
    cmocka_unit_test(sensor_errors),
    cmocka_unit_test(simulation_errors),
    cmocka_unit_test(warnings_are_collected),
    cmocka_unit_test(toothed_coupling),
    cmocka_unit_test(toothed_coupling_errors),
    cmocka_unit_test(coupling_errors),
    cmocka_unit_test(overrides_apply_last),
    cmocka_unit_test(override_errors),
};

TD_TEST_MAIN("machine", tests)
