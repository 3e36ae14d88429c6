/* The K-60 train with its toothed-wheel coupling (src/simulate/train.c):
 * the assembled coupling Jacobian against finite differences in global
 * indices, the zero-gap frictionless coupling against the explicit linear
 * spring (modal frequencies), the symmetry that forbids 1X in the net
 * coupling force, non-negative dissipation, and the run's extra outputs. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "simulate/train.h"
#include "turbodiag/modal.h"
#include "turbodiag/simrun.h"
#include "turbodiag/simulate.h"

#define FIXTURE "fixtures/k60-twc-healthy-40mw.ini"
#define NC TD_COUPLING_NDOF
static const double PI = 3.14159265358979323846;

static uint64_t rng_state;
static uint64_t rng_next(void)
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
static double rng_unit(void) { return (double)(rng_next() >> 11) * 0x1.0p-52 - 1.0; }

static td_machine *load(const char *const *sets, size_t n)
{
    td_machine_override ov[16] = {{NULL}};
    for (size_t i = 0; i < n; i++)
        ov[i].assignment = sets[i];
    td_error err;
    td_machine *m = td_machine_load(FIXTURE, ov, n, &err);
    if (m == NULL)
        print_error("%s\n", err.msg);
    assert_non_null(m);
    return m;
}

/* Largest difference between the callback's Jacobians, scattered through
 * the pattern, and central differences of the callback in the given global
 * DOFs (all n rows: a force outside the block or a misplaced entry shows
 * up), relative to the largest entry of each column's differences; steps
 * hq in q and hqd in q'. */
static double train_jacobian_error(td_simulate_train *tr, double t, double *q, double *qd,
                                   const int32_t *dofs, int nd, double hq, double hqd)
{
    int32_t n = tr->md->n_dof, nnz = td_sparse_csc_nnz(tr->jac);
    double *F = malloc((size_t)n * sizeof *F), *Fp = malloc((size_t)n * sizeof *Fp);
    double *Fm = malloc((size_t)n * sizeof *Fm);
    double *jq = malloc((size_t)nnz * sizeof *jq), *jqd = malloc((size_t)nnz * sizeof *jqd);
    double *dense = calloc((size_t)n * (size_t)n, sizeof *dense);
    assert_int_equal(td_simulate_train_force(tr, t, q, qd, F, jq, jqd), 0);
    double worst = 0;
    for (int pass = 0; pass < 2; pass++) {
        double *x = pass == 0 ? q : qd, *vals = pass == 0 ? jq : jqd;
        double h = pass == 0 ? hq : hqd;
        td_sparse_csc_to_dense(&(td_sparse_csc){n, n, tr->jac->Ap, tr->jac->Ai, vals}, dense);
        for (int c = 0; c < nd; c++) {
            int32_t j = dofs[c];
            double x0 = x[j], scale = 0, maxerr = 0;
            x[j] = x0 + h;
            assert_int_equal(td_simulate_train_force(tr, t, q, qd, Fp, NULL, NULL), 0);
            x[j] = x0 - h;
            assert_int_equal(td_simulate_train_force(tr, t, q, qd, Fm, NULL, NULL), 0);
            x[j] = x0;
            for (int32_t i = 0; i < n; i++) {
                double fd = (Fp[i] - Fm[i]) / (2 * h);
                double an = dense[(size_t)j * (size_t)n + (size_t)i]; /* column-major */
                scale = fmax(scale, fabs(fd));
                maxerr = fmax(maxerr, fabs(fd - an));
            }
            if (scale > 0)
                worst = fmax(worst, maxerr / scale);
        }
    }
    free(F), free(Fp), free(Fm), free(jq), free(jqd), free(dense);
    return worst;
}

/* The coupling Jacobians at perturbed static states with random rates. */
static void test_train_jacobian_matches_differences(void **state)
{
    (void)state;
    td_machine *m = load(NULL, 0);
    td_error err;
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    assert_non_null(tr);
    assert_int_equal(td_simulate_train_static(tr, m, &err), TD_OK);
    int32_t n = tr->md->n_dof;
    double *q = malloc((size_t)n * sizeof *q), *qd = calloc((size_t)n, sizeof *qd);
    rng_state = 7;
    double worst = 0;
    for (int trial = 0; trial < 4; trial++) {
        memcpy(q, tr->q_static, (size_t)n * sizeof *q);
        /* Perturbations of 0.05 um / 0.05 urad keep every packet on its
         * loaded flank (0.40 um preload penetration); rates of mm/s. */
        for (int i = 0; i < NC; i++) {
            q[tr->cdof[i]] += 5e-8 * rng_unit();
            qd[tr->cdof[i]] = 1e-3 * rng_unit();
        }
        /* Displacement steps far below the preload penetration; rate
         * steps far below the friction regularisation speed 1e-4 m/s. */
        worst = fmax(worst, train_jacobian_error(tr, 1e-3 * (trial + 1), q, qd, tr->cdof, NC,
                                                 1e-10, 1e-7));
    }
    print_message("train coupling Jacobian vs central differences: %.3g of the largest entry\n",
                  worst);
    /* Central differences of a piecewise-smooth law away from its kinks:
     * round-off eps |F| / h with |F| ~ 1e5 and h = 1e-10 is ~ 1e-1 N/m
     * against entries of 1e11 N/m. */
    assert_true(worst < 1e-6);
    free(q), free(qd);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* On the nonlinear oil films (model = film): the journal and pedestal
 * columns of the 26-DOF block at the static state with whirl rates. */
static void test_film_train_jacobian(void **state)
{
    (void)state;
    static const char *const sets[] = {"bearing B1.model=film", "bearing B2.model=film",
                                       "bearing B3.model=film", "bearing B4.model=film"};
    td_machine *m = load(sets, 4);
    td_error err;
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    assert_non_null(tr);
    assert_int_equal(td_simulate_train_static(tr, m, &err), TD_OK);
    assert_int_equal(tr->nel, 1 + 4); /* the coupling and four films */
    assert_int_equal(tr->nblock, NC + 16);
    int32_t n = tr->md->n_dof;
    double *q = malloc((size_t)n * sizeof *q), *qd = calloc((size_t)n, sizeof *qd);
    memcpy(q, tr->q_static, (size_t)n * sizeof *q);
    rng_state = 99;
    for (int b = NC; b < tr->nblock; b++)
        qd[tr->block[b]] = 1e-3 * rng_unit();
    double worst = train_jacobian_error(tr, 1e-3, q, qd, tr->block + NC, tr->nblock - NC, 1e-10,
                                        1e-7);
    print_message("film train Jacobian vs central differences: %.3g of the largest entry\n",
                  worst);
    assert_true(worst < 1e-5);
    free(q), free(qd);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* Damped modes of a model; returns the count. */
static size_t modes_of(const td_fe_model *md, double speed, td_modal_mode *modes, size_t max)
{
    td_error err;
    td_modal *mo = td_modal_alloc(md, &err);
    assert_non_null(mo);
    size_t n = 0;
    assert_int_equal(td_modal_solve(mo, speed, modes, max, &n, &err), TD_OK);
    td_modal_free(mo);
    return n;
}

/* With zero gap, no friction and no oil film every packet is a linear
 * spring on both flanks: the train linearised through the callback at its
 * static state (K - dF/dq, C - dF/dq') has the natural frequencies of the
 * train with the explicit td_coupling_linear_stiffness block. */
static void linearised_train_matches_linear_train(const char *const *sets, size_t nsets,
                                                  const char *what)
{
    td_machine *m = load(sets, nsets);
    td_error err;
    td_simulate_train *nl = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    td_simulate_train *lin = td_simulate_train_alloc(m, TD_TRAIN_LINEAR, &err);
    assert_non_null(nl);
    assert_non_null(lin);
    assert_int_equal(td_simulate_train_static(nl, m, &err), TD_OK);
    int32_t n = nl->md->n_dof, nnz = td_sparse_csc_nnz(nl->jac);
    double *F = malloc((size_t)n * sizeof *F), *qd = calloc((size_t)n, sizeof *qd);
    double *jq = malloc((size_t)nnz * sizeof *jq), *jqd = malloc((size_t)nnz * sizeof *jqd);
    assert_int_equal(td_simulate_train_force(nl, 0.0, nl->q_static, qd, F, jq, jqd), 0);
    const int nblk = nl->nblock;
    double *K = calloc((size_t)(nblk * nblk), sizeof *K),
           *C = calloc((size_t)(nblk * nblk), sizeof *C);
    for (int32_t k = 0; k < nnz; k++) {
        K[nl->jmap[k]] = -jq[k];
        C[nl->jmap[k]] = -jqd[k];
    }
    /* The linearised model: the same train with -dF/dq and -dF/dq' as
     * blocks (the semi-couplings as in train.c). */
    const td_coupling *c = &m->coupling;
    td_fe_model *md = td_fe_model_begin(m, &err);
    assert_non_null(md);
    size_t last = md->rotors[c->driver].nodes - 1;
    assert_int_equal(td_fe_model_add_rigid_body(md, c->driver, last, c->half_mass_kg,
                                             c->half_polar_kg_m2, c->half_diametral_kg_m2,
                                             m->gravity_m_s2, &err),
                     TD_OK);
    assert_int_equal(td_fe_model_add_rigid_body(md, c->driven, 0, c->half_mass_kg,
                                             c->half_polar_kg_m2, c->half_diametral_kg_m2,
                                             m->gravity_m_s2, &err),
                     TD_OK);
    assert_int_equal(td_fe_model_add_block(md, TD_MODEL_K, nl->block, nblk, K, &err), TD_OK);
    assert_int_equal(td_fe_model_add_block(md, TD_MODEL_C, nl->block, nblk, C, &err), TD_OK);
    assert_int_equal(td_fe_model_finish(md, &err), TD_OK);
    enum { NM = 24 };
    td_modal_mode a[NM], b[NM];
    size_t na = modes_of(md, m->speed_rad_s, a, NM), nb = modes_of(lin->md, m->speed_rad_s, b, NM);
    assert_int_equal(na, nb);
    double worst = 0;
    for (size_t i = 0; i < na; i++)
        worst = fmax(worst, fabs(a[i].freq_hz - b[i].freq_hz) / b[i].freq_hz);
    print_message("%s: %zu modes %.2f..%.1f Hz, largest frequency difference "
                  "%.3g (relative)\n",
                  what, na, b[0].freq_hz, b[na - 1].freq_hz, worst);
    assert_true(na >= 10);
    assert_true(worst < 5e-3);
    free(F), free(qd), free(jq), free(jqd), free(K), free(C);
    td_fe_model_free(md);
    td_simulate_train_free(nl);
    td_simulate_train_free(lin);
    td_machine_free(m);
}

static void test_zero_gap_coupling_is_the_linear_spring(void **state)
{
    (void)state;
    static const char *const sets[] = {"coupling TWC.gap_m=0", "coupling TWC.friction=0",
                                       "coupling TWC.c_y_n_s_m=0"};
    linearised_train_matches_linear_train(sets, 3, "zero-gap coupling");
}

/* The same with the four bearings on nonlinear films: the linear train of
 * --modal (films linearised at the static state by
 * td_simulate_train_film_coefficients, placed on journal and pedestal)
 * against the callback's own linearisation of coupling and films. */
static void test_linearised_films_match_the_callback(void **state)
{
    (void)state;
    static const char *const sets[] = {"coupling TWC.gap_m=0",  "coupling TWC.friction=0",
                                       "coupling TWC.c_y_n_s_m=0", "bearing B1.model=film",
                                       "bearing B2.model=film", "bearing B3.model=film",
                                       "bearing B4.model=film"};
    linearised_train_matches_linear_train(sets, 7, "zero-gap coupling, film bearings");
}

/* A short time run of the train with every DOF probed; calls back per step
 * with the full state. */
typedef void (*step_fn)(void *user, const td_simulate_train *tr, double t, const double *q,
                        const double *qd);

static void run_train(td_machine *m, double settle_s, double run_s, step_fn fn, void *user)
{
    td_error err;
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    assert_non_null(tr);
    assert_int_equal(td_simulate_train_static(tr, m, &err), TD_OK);
    double dt = m->sim.dt_s;
    td_simrun_config rc;
    td_simrun_config_init(&rc, m->speed_rad_s, dt, 1.0 / dt);
    rc.settle_s = settle_s;
    rc.force = td_simulate_train_force;
    rc.force_user = tr;
    rc.jac_pattern = tr->jac;
    rc.block_dofs = tr->block;
    rc.block_n = tr->nblock;
    rc.f_extra_n = tr->f_torque_n;
    rc.q_start = tr->q_static;
    td_simrun_probe pr = {tr->cdof[0], -1, TD_SENSOR_DISPLACEMENT};
    td_simrun *sr = td_simrun_alloc(&rc, tr->md, &pr, 1, &err);
    assert_non_null(sr);
    long steps = lround(run_s / dt);
    double out;
    for (long k = 0; k < steps; k++) {
        assert_int_equal(td_simrun_run(sr, &out, 1, &err), TD_OK);
        const td_newmark *nm = td_simrun_integrator(sr);
        fn(user, tr, td_newmark_t(nm), td_newmark_q(nm), td_newmark_qd(nm));
    }
    td_simrun_free(sr);
    td_simulate_train_free(tr);
}

/* The net lateral force on the driven half, step by step. */
typedef struct harm {
    double omega, t0, dt;
    int nz;
    double *f[2];          /* y, z */
    long n, cap;
} harm;

static void harm_step(void *user, const td_simulate_train *tr, double t, const double *q,
                      const double *qd)
{
    harm *h = user;
    double qc[NC], qdc[NC], F[NC];
    td_simulate_train_gather(tr, q, qc);
    td_simulate_train_gather(tr, qd, qdc);
    td_coupling_eval(tr->cm, t, tr->omega_rad_s * t + tr->spin0_rad, qc, qdc, F, NULL, NULL,
                     NULL);
    if (h->n == 0)
        h->t0 = t;
    h->nz = td_coupling_packets(tr->cm);
    if (h->n < h->cap) {
        h->f[0][h->n] = F[TD_FE_NODE_DOFS + TD_FE_V];
        h->f[1][h->n] = F[TD_FE_NODE_DOFS + TD_FE_W];
        h->n++;
    }
}

/* Hann-windowed amplitude of the line at order o (largest of y and z):
 * the window keeps the decaying start-up modes out of the 1X bin. */
static double harm_amp(const harm *h, double o)
{
    double best = 0;
    for (int d = 0; d < 2; d++) {
        double re = 0, im = 0, ws = 0;
        for (long k = 0; k < h->n; k++) {
            double w = 0.5 * (1.0 - cos(2.0 * PI * (double)k / (double)h->n));
            double t = h->t0 + (double)k * h->dt;
            re += w * h->f[d][k] * cos(o * h->omega * t);
            im += w * h->f[d][k] * sin(o * h->omega * t);
            ws += w;
        }
        best = fmax(best, 2.0 * hypot(re, im) / ws);
    }
    return best;
}

static void measure(const char *const *sets, size_t nsets, harm *h)
{
    td_machine *m = load(sets, nsets);
    for (size_t r = 0; r < m->nrotors; r++)
        m->rotors[r].nunbalances = 0;
    memset(h, 0, sizeof *h);
    h->omega = m->speed_rad_s;
    h->dt = m->sim.dt_s;
    /* Eight revolutions after two of settling: 4 Hz Hann resolution. */
    double rev = 2.0 * PI / m->speed_rad_s;
    h->cap = lround(8.0 * rev / h->dt) + 1;
    h->f[0] = malloc((size_t)h->cap * sizeof(double));
    h->f[1] = malloc((size_t)h->cap * sizeof(double));
    run_train(m, 2.0 * rev, 8.0 * rev, harm_step, h);
    td_machine_free(m);
}

/* Identical packets, no offset, no unbalance: the coupling is symmetric
 * under a turn by one pitch, so its net lateral force carries 80X (and the
 * mean) but no 1X.  One fretted sector breaks the symmetry and makes 1X. */
static void test_symmetric_coupling_has_no_1x(void **state)
{
    (void)state;
    harm sym, dam;
    measure(NULL, 0, &sym);
    static const char *const fret[] = {"coupling TWC.fretting_extra_gap_m=2e-6",
                                       "coupling TWC.fretting_packets=1-10"};
    measure(fret, 2, &dam);
    double a1 = harm_amp(&sym, 1), a80 = harm_amp(&sym, sym.nz), d1 = harm_amp(&dam, 1);
    double mean = 0;
    for (long k = 0; k < sym.n; k++)
        mean += sym.f[1][k] / (double)sym.n;
    print_message("net lateral coupling force: symmetric 1X %.3g N, 80X %.3g N, mean z %.3g N; "
                  "one fretted sector 1X %.3g N\n",
                  a1, a80, mean, d1);
    for (int d = 0; d < 2; d++) {
        free(sym.f[d]);
        free(dam.f[d]);
    }
    /* Measured: symmetric 1X 0.88 N = 4e-5 of the mean lateral force (the
     * rest of the start-up transient: lightly damped modes near 50 Hz are
     * still ringing after two revolutions and leak into the 4 Hz wide Hann
     * bin), against 52 N with one fretted sector.  Bounds: 1e-4 of the
     * mean, and the fretted 1X at least 20 times the symmetric one. */
    assert_true(a1 < 1e-4 * fabs(mean));
    assert_true(d1 > 20.0 * a1);
}

/* Coupling dissipation (friction + oil film, per packet) and the train's
 * damping power q'^T C q' (bearing oil films, pedestals, shaft damping). */
typedef struct diss {
    double min_coupling_w, min_damping_w, e_coupling_j, e_damping_j, dt;
    td_coupling_state st[1000];
    double *w;
} diss;

static void diss_step(void *user, const td_simulate_train *tr, double t, const double *q,
                      const double *qd)
{
    diss *d = user;
    double qc[NC], qdc[NC], F[NC];
    td_simulate_train_gather(tr, q, qc);
    td_simulate_train_gather(tr, qd, qdc);
    td_coupling_eval(tr->cm, t, tr->omega_rad_s * t + tr->spin0_rad, qc, qdc, F, NULL, NULL,
                     d->st);
    double pc = 0;
    for (int k = 0; k < td_coupling_packets(tr->cm); k++) {
        pc += d->st[k].power_w;
        d->min_coupling_w = fmin(d->min_coupling_w, d->st[k].power_w);
    }
    td_sparse_csc_matvec(tr->md->C, qd, d->w);
    double pd = 0;
    for (int32_t i = 0; i < tr->md->n_dof; i++)
        pd += qd[i] * d->w[i];
    d->min_damping_w = fmin(d->min_damping_w, pd);
    d->e_coupling_j += pc * d->dt;
    d->e_damping_j += pd * d->dt;
}

static void test_dissipation_is_not_negative(void **state)
{
    (void)state;
    /* The misaligned case slides the plates hardest. */
    static const char *const sets[] = {"coupling TWC.offset_y_m=60e-6",
                                       "coupling TWC.angle_z_rad=1e-4"};
    td_machine *m = load(sets, 2);
    diss *d = calloc(1, sizeof *d);
    d->w = calloc(1000, sizeof *d->w);
    d->min_coupling_w = d->min_damping_w = HUGE_VAL;
    d->dt = m->sim.dt_s;
    run_train(m, 0.0, 0.02, diss_step, d);
    print_message("dissipation over 0.02 s: coupling %.4g J (smallest packet power %.3g W), "
                  "train damping %.4g J (smallest %.3g W)\n",
                  d->e_coupling_j, d->min_coupling_w, d->e_damping_j, d->min_damping_w);
    assert_true(d->min_coupling_w >= 0.0);
    assert_true(d->min_damping_w >= 0.0);
    assert_true(d->e_coupling_j > 0.0);
    assert_true(d->e_damping_j > 0.0);
    free(d->w);
    free(d);
    td_machine_free(m);
}

static size_t count_lines(const char *path)
{
    char *s = td_test_slurp(path, NULL);
    assert_non_null(s);
    size_t n = 0;
    for (const char *p = s; *p; p++)
        n += *p == '\n';
    free(s);
    return n;
}

/* td_simulate_run of the fixture with the overrides sets into the folder
 * name of the test's temporary folder (which td_simulate_run creates, or
 * replaces when a previous run left it); its path into dir. */
static td_simulate_summary run_into(const char *const *sets, size_t nsets, const char *name,
                                    char *dir, size_t len)
{
    td_machine *m = load(sets, nsets);
    snprintf(dir, len, "%s/%s", td_test_tmpdir(), name);
    td_simulate_opts o = {.out_dir = dir, .cancel = NULL};
    td_simulate_summary sum;
    td_error err;
    td_status st = td_simulate_run(m, &o, &sum, &err);
    if (st != TD_OK)
        print_error("%s\n", err.msg);
    assert_int_equal(st, TD_OK);
    td_machine_free(m);
    return sum;
}

/* td_simulate_run on the toothed train writes the coupling outputs; the
 * integrator factors the train once. */
static void test_run_writes_coupling_outputs(void **state)
{
    (void)state;
    static const char *const sets[] = {"simulation.duration_s=0.02", "simulation.warmup_s=0.005"};
    char dir[4096];
    td_simulate_summary sum = run_into(sets, 2, "train_run", dir, sizeof dir);
    assert_int_equal(sum.factorizations, 1);
    char path[4300];
    snprintf(path, sizeof path, "%s/packets.csv", dir);
    assert_int_equal(count_lines(path), 81);
    snprintf(path, sizeof path, "%s/bearings.csv", dir);
    assert_int_equal(count_lines(path), 5);
    snprintf(path, sizeof path, "%s/coupling.csv", dir);
    /* 0.02 s at 1e-5 s, every second step (the 51.2 kHz output rate). */
    assert_int_equal(count_lines(path), 1 + 1000);
    snprintf(path, sizeof path, "%s/train.csv", dir);
    char *s = td_test_slurp(path, NULL);
    assert_non_null(strstr(s, "mean_contact_share,1,"));
    free(s);
    /* 12 WAVs, sensors.csv, summary.json, the 4 coupling files and the
     * run's manifest.txt. */
    assert_int_equal(td_test_count_files(dir), 12 + 2 + 4 + 1);
}

/* The value of key in train.csv of folder dir (NAN if it is missing). */
static double train_csv_value(const char *dir, const char *key)
{
    char path[4300];
    snprintf(path, sizeof path, "%s/train.csv", dir);
    char *s = td_test_slurp(path, NULL);
    assert_non_null(s);
    char pat[128];
    snprintf(pat, sizeof pat, "\n%s,", key);
    const char *p = strstr(s, pat);
    double v = p != NULL ? strtod(p + strlen(pat), NULL) : NAN;
    free(s);
    return v;
}

/* The coupling.csv rows written from the states the step kept against
 * rows evaluated again: with the sample times on the steps (warm-up a
 * whole number of steps) most rows come from the step; with the samples
 * half a step off the steps (interpolated) none may, and the run still
 * writes every row (evaluated at the interpolated state). */
static void test_run_keeps_the_step_states_only_on_steps(void **state)
{
    (void)state;
    static const char *const on[] = {"simulation.duration_s=0.01", "simulation.warmup_s=0.005"};
    static const char *const off[] = {"simulation.duration_s=0.01",
                                      "simulation.warmup_s=0.005005"};
    const char *const *sets[2] = {on, off};
    double share[2];
    for (int c = 0; c < 2; c++) {
        char dir[4096];
        (void)run_into(sets[c], 2, c == 0 ? "train_keep_on" : "train_keep_off", dir, sizeof dir);
        char path[4300];
        snprintf(path, sizeof path, "%s/coupling.csv", dir);
        assert_int_equal(count_lines(path), 1 + 500);
        share[c] = train_csv_value(dir, "coupling_rows_kept_share");
    }
    print_message("coupling.csv rows from the step's own states: %.3g on the steps, %.3g "
                  "between them\n",
                  share[0], share[1]);
    /* Measured 0.60 on the K-60 (the rest ended their step with a
     * Jacobian evaluation and were evaluated again). */
    assert_true(share[0] > 0.3);
    assert_true(share[1] == 0.0);
}

/* The states the toothed element keeps for a step (td_element_keep) are
 * the coupling at the state the step wrote: the kept force and every
 * packet's displacement and force equal a fresh td_coupling_eval at the
 * written q, q' within newton_tol of their scale.  The kept evaluation is
 * at the converged iterate's block coordinates and the written state comes
 * from the step's final sparse solve with the same force, so the two
 * differ by rounding only; an earlier iterate would differ by more than
 * the tolerance (it failed the Newton test).  Contact flags agree on every
 * packet that is not within that tolerance of its gap. */
static void test_kept_states_are_the_written_state(void **state)
{
    (void)state;
    static const char *const sets[] = {"coupling TWC.offset_y_m=60e-6",
                                       "coupling TWC.angle_z_rad=1e-4"};
    td_machine *m = load(sets, 2);
    for (size_t r = 0; r < m->nrotors; r++)
        m->rotors[r].nunbalances = 0;
    td_error err;
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    assert_non_null(tr);
    assert_int_equal(td_simulate_train_static(tr, m, &err), TD_OK);
    const double dt = m->sim.dt_s;
    td_simrun_config rc;
    td_simrun_config_init(&rc, m->speed_rad_s, dt, 1.0 / dt);
    td_simulate_train_simrun(tr, &rc);
    const double tol = rc.newton_tol;
    td_simrun_probe pr = {tr->cdof[0], -1, TD_SENSOR_DISPLACEMENT};
    td_simrun *sr = td_simrun_alloc(&rc, tr->md, &pr, 1, &err);
    assert_non_null(sr);
    const int nz = td_coupling_packets(tr->cm);
    td_coupling_state *kept = calloc((size_t)nz, sizeof *kept);
    td_coupling_state *fresh = calloc((size_t)nz, sizeof *fresh);
    td_element_keep k = {.st = kept, .tol_t_s = TD_ELEMENT_KEEP_TIME_FRAC * dt, .t_s = NAN};
    td_element_toothed_keep(&tr->el[0], &k);
    /* 0.02 s: 2000 steps, every one armed. */
    long steps = lround(0.02 / dt), nkept = 0, flips = 0;
    double worst_f = 0, worst_d = 0, worst_pf = 0;
    double out;
    td_simrun_run(sr, &out, 1, &err); /* sample 0: the start, no step */
    for (long s = 0; s < steps; s++) {
        k.want_t_s = td_simrun_sample_time(sr, td_simrun_samples_done(sr));
        k.t_s = NAN;
        assert_int_equal(td_simrun_run(sr, &out, 1, &err), TD_OK);
        const td_newmark *nm = td_simrun_integrator(sr);
        double t = td_newmark_t(nm);
        if (!(fabs(k.t_s - t) <= k.tol_t_s))
            continue;
        nkept++;
        double qc[NC], qdc[NC], F[NC];
        td_simulate_train_gather(tr, td_newmark_q(nm), qc);
        td_simulate_train_gather(tr, td_newmark_qd(nm), qdc);
        td_coupling_eval(tr->cm, t, tr->omega_rad_s * t + tr->spin0_rad, qc, qdc, F, NULL, NULL,
                         fresh);
        double fs = 0, ds = 0, ps = 0;
        for (int i = 0; i < NC; i++)
            fs = fmax(fs, fabs(F[i]));
        for (int p = 0; p < nz; p++)
            for (int d = 0; d < 3; d++) {
                ds = fmax(ds, fabs(fresh[p].d_m[d]));
                ps = fmax(ps, fabs(fresh[p].force_n[d]));
            }
        for (int i = 0; i < NC; i++)
            worst_f = fmax(worst_f, fabs(k.F[i] - F[i]) / fs);
        for (int p = 0; p < nz; p++) {
            for (int d = 0; d < 3; d++) {
                worst_d = fmax(worst_d, fabs(kept[p].d_m[d] - fresh[p].d_m[d]) / ds);
                worst_pf = fmax(worst_pf, fabs(kept[p].force_n[d] - fresh[p].force_n[d]) / ps);
            }
            double gap = m->coupling.gap_m;
            if (kept[p].contact != fresh[p].contact &&
                fabs(fabs(fresh[p].d_m[1]) - gap) > tol * ds)
                flips++;
        }
    }
    print_message("kept states on %ld of %ld steps: largest departure from a fresh evaluation "
                  "at the written state: net force %.3g, packet displacement %.3g, packet force "
                  "%.3g (of their scale; bound newton_tol %.3g); contact flags off the gap "
                  "differing: %ld\n",
                  nkept, steps, worst_f, worst_d, worst_pf, tol, flips);
    assert_true(nkept > steps / 4);
    assert_true(worst_f <= tol);
    assert_true(worst_d <= tol);
    assert_true(worst_pf <= tol);
    assert_int_equal(flips, 0);
    /* Disarmed, the element keeps nothing. */
    td_element_toothed_keep(&tr->el[0], NULL);
    k.want_t_s = td_simrun_sample_time(sr, td_simrun_samples_done(sr));
    k.t_s = NAN;
    assert_int_equal(td_simrun_run(sr, &out, 1, &err), TD_OK);
    assert_true(isnan(k.t_s));
    free(kept);
    free(fresh);
    td_simrun_free(sr);
    td_simulate_train_free(tr);
    td_machine_free(m);
}

/* Relative tilt of the semi-couplings at the static state, |(db, dg)|. */
static double static_relative_tilt(const td_simulate_train *tr)
{
    const double *q = tr->q_static;
    double db = q[tr->cdof[NC / 2 + TD_FE_BETA]] - q[tr->cdof[TD_FE_BETA]];
    double dg = q[tr->cdof[NC / 2 + TD_FE_GAMMA]] - q[tr->cdof[TD_FE_GAMMA]];
    return hypot(db, dg);
}

/* With friction 0.5 (fretted steel) the packets' friction moment locks the
 * coupling's hinge at rest: the static solve, whose Newton overshoots
 * inside the narrow regularisation band, converges through the friction
 * continuation, and the relative tilt of the halves is far below the
 * sliding hinge's at f = 0.10 (1.9e-4 rad). */
static void test_high_friction_static_locks_the_hinge(void **state)
{
    (void)state;
    double tilt[2];
    static const char *const sets[] = {"coupling TWC.friction=0.5"};
    for (int k = 0; k < 2; k++) {
        td_machine *m = load(sets, (size_t)k);
        td_error err;
        td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
        assert_non_null(tr);
        td_status st = td_simulate_train_static(tr, m, &err);
        if (st != TD_OK)
            print_error("%s\n", err.msg);
        assert_int_equal(st, TD_OK);
        tilt[k] = static_relative_tilt(tr);
        /* the model's own regularisation is restored after the stages */
        td_assert_near(td_coupling_friction_reg_m_s(tr->cm), m->coupling.friction_reg_m_s, 0.0);
        td_simulate_train_free(tr);
        td_machine_free(m);
    }
    print_message("static relative tilt: f = 0.10 %.3g rad, f = 0.5 %.3g rad\n", tilt[0],
                  tilt[1]);
    assert_true(tilt[0] > 1e-4);
    assert_true(tilt[1] < 0.1 * tilt[0]);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_high_friction_static_locks_the_hinge),
    cmocka_unit_test(test_train_jacobian_matches_differences),
    cmocka_unit_test(test_film_train_jacobian),
    cmocka_unit_test(test_zero_gap_coupling_is_the_linear_spring),
    cmocka_unit_test(test_linearised_films_match_the_callback),
    cmocka_unit_test(test_symmetric_coupling_has_no_1x),
    cmocka_unit_test(test_dissipation_is_not_negative),
    cmocka_unit_test(test_run_writes_coupling_outputs),
    cmocka_unit_test(test_run_keeps_the_step_states_only_on_steps),
    cmocka_unit_test(test_kept_states_are_the_written_state),
};

TD_TEST_MAIN("train", tests)
