/* The rotor train with its toothed-wheel coupling, see train.h. */
#define _POSIX_C_SOURCE 200809L
#include "train.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "turbodiag/film.h"
#include "turbodiag/newmark.h"
#include "turbodiag/units.h"

#define NC TD_COUPLING_NDOF

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void td_simulate_train_free(td_simulate_train *tr)
{
    if (tr == NULL)
        return;
    td_model_free(tr->md);
    td_coupling_free(tr->cm);
    td_csc_free(tr->jac);
    free(tr->jmap);
    free(tr->block);
    free(tr->jblk_q);
    free(tr->jblk_qd);
    for (size_t i = 0; tr->film != NULL && i < tr->nfilm; i++)
        td_film_free(tr->film[i]);
    free(tr->film);
    free(tr->film_bearing);
    free(tr->film_at);
    free(tr->film_ped);
    free(tr->film_hmin_m);
    free(tr->f_torque_n);
    free(tr->q_static);
    free(tr);
}

/* Spread torque T about x evenly over the nodes of a rotor's disks (its
 * blade rows), or put it on the middle node of a rotor without disks. */
static void spread_torque(const td_machine *m, const td_model *md, size_t r, double T,
                          double *f)
{
    const td_rotor *ro = &m->rotors[r];
    if (ro->ndisks == 0) {
        f[td_model_node_dof(md, r, md->rotors[r].nodes / 2, TD_FE_ALPHA)] += T;
        return;
    }
    for (size_t k = 0; k < ro->ndisks; k++)
        f[td_model_node_dof(md, r, ro->disks[k].node, TD_FE_ALPHA)] += T / (double)ro->ndisks;
}

/* The film bearings of a NONLINEAR train: one td_film each, their block
 * DOFs after the coupling's, and the block list itself. */
static td_status setup_films(td_simulate_train *tr, const td_machine *m, td_error *err)
{
    const td_model *md = tr->md;
    size_t nf = 0;
    for (size_t b = 0; b < m->nbearings; b++)
        nf += m->bearings[b].film;
    size_t cap = TD_COUPLING_NDOF + 4 * nf;
    tr->block = malloc(cap * sizeof *tr->block);
    tr->film = calloc(nf ? nf : 1, sizeof *tr->film);
    tr->film_bearing = calloc(nf ? nf : 1, sizeof *tr->film_bearing);
    tr->film_at = calloc(nf ? nf : 1, sizeof *tr->film_at);
    tr->film_ped = calloc(nf ? nf : 1, sizeof *tr->film_ped);
    tr->film_hmin_m = calloc(nf ? nf : 1, sizeof *tr->film_hmin_m);
    if (!tr->block || !tr->film || !tr->film_bearing || !tr->film_at || !tr->film_ped ||
        !tr->film_hmin_m)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    tr->film_fail = -1;
    memcpy(tr->block, tr->cdof, sizeof tr->cdof);
    int nb = TD_COUPLING_NDOF;
    for (size_t b = 0; b < m->nbearings; b++) {
        const td_bearing *br = &m->bearings[b];
        if (!br->film)
            continue;
        td_film_config fc;
        td_film_config_init(&fc);
        fc.radius_m = 0.5 * br->diameter_m;
        fc.length_m = br->length_m;
        fc.clearance_m = br->radial_clearance_m;
        fc.preload = br->preload;
        fc.viscosity_pa_s = br->viscosity_pa_s;
        fc.nodes = (int)br->film_nodes;
        size_t i = tr->nfilm;
        tr->film[i] = td_film_alloc(&fc, err);
        if (tr->film[i] == NULL) {
            td_error_prefix(err, "%s:%d: bearing %s: ", m->path, br->line, br->name);
            return err != NULL ? err->code : TD_EINVAL;
        }
        tr->nfilm++;
        tr->film_bearing[i] = b;
        tr->film_at[i] = nb;
        tr->film_ped[i] = td_model_pedestal_dof(md, b, 0) >= 0;
        for (int d = 0; d < 2; d++)
            tr->block[nb++] = td_model_journal_dof(md, b, d);
        for (int d = 0; d < 2 && tr->film_ped[i]; d++)
            tr->block[nb++] = td_model_pedestal_dof(md, b, d);
    }
    tr->nblock = nb;
    size_t nn = (size_t)nb * (size_t)nb;
    tr->jblk_q = calloc(nn, sizeof *tr->jblk_q);
    tr->jblk_qd = calloc(nn, sizeof *tr->jblk_qd);
    if (!tr->jblk_q || !tr->jblk_qd)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    return TD_OK;
}

/* A film's 2x2 matrix A, acting on the journal relative to its pedestal,
 * spread over the journal (y, z) and pedestal (y, z) DOFs: +A on
 * journal-journal and pedestal-pedestal, -A across; nd = 4 with a pedestal,
 * 2 without.  blk is nd x nd row-major.  One pattern for the Jacobian of
 * the force callback, the linearised films of modal analysis and the
 * provisional springs of the static start. */
static void film_block(const double A[4], int nd, double blk[16])
{
    for (int r = 0; r < nd; r++)
        for (int c = 0; c < nd; c++) {
            double v = A[(r % 2) * 2 + c % 2];
            blk[r * nd + c] = (r < 2) == (c < 2) ? v : -v;
        }
}

/* The film matrix A of bearing b added to the model as a stiffness or
 * damping (force = -A x). */
static td_status add_film_matrix(td_model *md, td_model_matrix which, size_t b,
                                 const double A[4], td_error *err)
{
    int32_t d[4] = {td_model_journal_dof(md, b, 0), td_model_journal_dof(md, b, 1),
                    td_model_pedestal_dof(md, b, 0), td_model_pedestal_dof(md, b, 1)};
    const int nd = d[2] >= 0 ? 4 : 2;
    double blk[16];
    film_block(A, nd, blk);
    return td_model_add_block(md, which, d, nd, blk, err);
}

td_status td_simulate_train_film_coefficients(const td_simulate_train *tr, size_t i, double K[4],
                                              double C[4])
{
    const int32_t *d = tr->block + tr->film_at[i];
    const int ped = tr->film_ped[i];
    double x[2], v[2] = {0, 0}, F[2], J[4], Jd[4];
    for (int k = 0; k < 2; k++)
        x[k] = tr->q_static[d[k]] - (ped ? tr->q_static[d[2 + k]] : 0.0);
    td_status st = td_film_eval(tr->film[i], tr->omega_rad_s, x, v, F, J, Jd, NULL);
    for (int k = 0; k < 4 && st == TD_OK; k++) {
        K[k] = -J[k];
        C[k] = -Jd[k];
    }
    return st;
}

/* For the linear train of modal analysis: every film bearing enters as its
 * eight coefficients linearised at the static equilibrium of the nonlinear
 * train at the machine's speed (the journal's place under its load), the
 * standard way a film bearing enters a modal or stability analysis. */
static td_status add_linearised_films(td_model *md, const td_machine *m, td_error *err)
{
    size_t nf = 0;
    for (size_t b = 0; b < m->nbearings; b++)
        nf += m->bearings[b].film;
    if (nf == 0)
        return TD_OK;
    td_simulate_train *nl = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, err);
    td_status st = nl != NULL ? td_simulate_train_static(nl, m, err)
                              : (err != NULL ? err->code : TD_EINVAL);
    for (size_t i = 0; st == TD_OK && i < nl->nfilm; i++) {
        double K[4], C[4];
        st = td_simulate_train_film_coefficients(nl, i, K, C);
        if (st != TD_OK)
            st = td_error_set(err, TD_EINTERNAL, "train: film %zu outside its bore at rest", i);
        if (st == TD_OK)
            st = add_film_matrix(md, TD_MODEL_K, nl->film_bearing[i], K, err);
        if (st == TD_OK)
            st = add_film_matrix(md, TD_MODEL_C, nl->film_bearing[i], C, err);
    }
    if (st != TD_OK)
        td_error_prefix(err, "modal: linearising the film bearings: ");
    td_simulate_train_free(nl);
    return st;
}

td_simulate_train *td_simulate_train_alloc(const td_machine *m, td_simulate_train_mode mode,
                                           td_error *err)
{
    const td_coupling *c = &m->coupling;
    if (c->kind != TD_COUPLING_TOOTHED) {
        td_error_set(err, TD_EINVAL, "%s: train: the machine has no toothed coupling", m->path);
        return NULL;
    }
    td_simulate_train *tr = calloc(1, sizeof *tr);
    if (tr == NULL) {
        td_error_set(err, TD_ENOMEM, "train: out of memory");
        return NULL;
    }
    tr->omega_rad_s = m->speed_rad_s;
    tr->driver = c->driver;
    tr->driven = c->driven;
    tr->cm = td_coupling_alloc(c, m->speed_rad_s, err);
    if (tr->cm == NULL)
        goto fail;
    tr->md = td_model_begin(m, err);
    if (tr->md == NULL)
        goto fail;
    td_model *md = tr->md;
    size_t last = md->rotors[c->driver].nodes - 1;
    for (int d = 0; d < TD_FE_NODE_DOFS; d++) {
        tr->cdof[d] = td_model_node_dof(md, c->driver, last, (td_fe_dir)d);
        tr->cdof[TD_FE_NODE_DOFS + d] = td_model_node_dof(md, c->driven, 0, (td_fe_dir)d);
    }
    /* The semi-couplings are rigid bodies on the facing rotor ends: mass,
     * polar and diametral inertia with their gyroscopic terms, and weight
     * (appendix C; the same blocks as td_coupling_half_blocks). */
    if (td_model_add_rigid_body(md, c->driver, last, c->half_mass_kg, c->half_polar_kg_m2,
                                c->half_diametral_kg_m2, m->gravity_m_s2, err) != TD_OK ||
        td_model_add_rigid_body(md, c->driven, 0, c->half_mass_kg, c->half_polar_kg_m2,
                                c->half_diametral_kg_m2, m->gravity_m_s2, err) != TD_OK)
        goto fail;
    if (mode == TD_TRAIN_LINEAR) {
        double K[NC * NC];
        td_coupling_linear_stiffness(tr->cm, K);
        if (td_model_add_block(md, TD_MODEL_K, tr->cdof, NC, K, err) != TD_OK ||
            add_linearised_films(md, m, err) != TD_OK)
            goto fail;
    }
    if (td_model_finish(md, err) != TD_OK)
        goto fail;
    size_t n = (size_t)md->n_dof;
    tr->f_torque_n = calloc(n, sizeof *tr->f_torque_n);
    tr->q_static = calloc(n, sizeof *tr->q_static);
    if (tr->f_torque_n == NULL || tr->q_static == NULL) {
        td_error_set(err, TD_ENOMEM, "train: out of memory for %zu DOF", n);
        goto fail;
    }
    size_t gen = md->rotors[c->driven].nodes - 1;
    tr->pin_dof = td_model_node_dof(md, c->driven, gen, TD_FE_ALPHA);
    if (m->speed_rad_s > 0) {
        double T = c->power_w / m->speed_rad_s, s = c->torque_share;
        spread_torque(m, md, c->driver, s * T, tr->f_torque_n);
        spread_torque(m, md, c->driven, (1.0 - s) * T, tr->f_torque_n);
        tr->f_torque_n[tr->pin_dof] -= T;
    }
    if (mode == TD_TRAIN_NONLINEAR) {
        if (setup_films(tr, m, err) != TD_OK)
            goto fail;
        /* Pattern: the dense coupling block and a dense block per film
         * bearing on its journal and pedestal DOFs. */
        int nb = tr->nblock;
        td_triplet *t = td_triplet_alloc(md->n_dof, md->n_dof, NC * NC + 16 * (int32_t)tr->nfilm,
                                         err);
        double ones[NC * NC];
        for (int k = 0; k < NC * NC; k++)
            ones[k] = 1.0;
        td_status ts = t != NULL ? td_triplet_add_block(t, tr->cdof, tr->cdof, NC, NC, ones, err)
                                 : TD_ENOMEM;
        for (size_t i = 0; i < tr->nfilm && ts == TD_OK; i++) {
            int32_t k = tr->film_ped[i] ? 4 : 2;
            const int32_t *d = tr->block + tr->film_at[i];
            ts = td_triplet_add_block(t, d, d, k, k, ones, err);
        }
        if (ts != TD_OK) {
            td_triplet_free(t);
            goto fail;
        }
        tr->jac = td_csc_from_triplet(t, err);
        td_triplet_free(t);
        if (tr->jac == NULL)
            goto fail;
        int32_t nnz = td_csc_nnz(tr->jac);
        tr->jmap = malloc((size_t)nnz * sizeof *tr->jmap);
        if (tr->jmap == NULL) {
            td_error_set(err, TD_ENOMEM, "train: out of memory");
            goto fail;
        }
        for (int32_t col = 0; col < md->n_dof; col++)
            for (int32_t k = tr->jac->Ap[col]; k < tr->jac->Ap[col + 1]; k++) {
                int a = -1, b = -1;
                for (int i = 0; i < nb; i++) {
                    if (tr->block[i] == tr->jac->Ai[k])
                        a = i;
                    if (tr->block[i] == col)
                        b = i;
                }
                tr->jmap[k] = a * nb + b;
            }
    }
    return tr;
fail:
    td_simulate_train_free(tr);
    return NULL;
}

void td_simulate_train_gather(const td_simulate_train *tr, const double *x, double xc[NC])
{
    for (int i = 0; i < NC; i++)
        xc[i] = x[tr->cdof[i]];
}

/* Add a 2x2 film Jacobian to the dense block Jacobian at block index at
 * (journal y; the pedestal follows at at + 2 when ped). */
static void add_film_block(double *J, int nb, int at, int ped, const double a[4])
{
    const int nd = ped ? 4 : 2;
    double blk[16];
    film_block(a, nd, blk);
    for (int r = 0; r < nd; r++)
        for (int c = 0; c < nd; c++)
            J[(at + r) * nb + at + c] += blk[r * nd + c];
}

int td_simulate_train_force(void *user, double t_s, const double *q, const double *qd, double *F,
                            double *dFdq_vals, double *dFdqd_vals)
{
    td_simulate_train *tr = user;
    const int nb = tr->nblock, jac = dFdq_vals != NULL || dFdqd_vals != NULL;
    double qc[NC], qdc[NC], Fc[NC], J[NC * NC], Jd[NC * NC];
    td_simulate_train_gather(tr, q, qc);
    td_simulate_train_gather(tr, qd, qdc);
    double t0 = tr->timing ? now_s() : 0.0;
    td_coupling_eval(tr->cm, t_s, tr->omega_rad_s * t_s + tr->spin0_rad, qc, qdc, Fc,
                     jac ? J : NULL, jac ? Jd : NULL, NULL);
    if (tr->timing)
        tr->eval_s += now_s() - t0;
    tr->evals++;
    memset(F, 0, (size_t)tr->md->n_dof * sizeof *F);
    for (int i = 0; i < NC; i++)
        F[tr->cdof[i]] += Fc[i];
    if (jac) {
        size_t nn = (size_t)nb * (size_t)nb;
        memset(tr->jblk_q, 0, nn * sizeof *tr->jblk_q);
        memset(tr->jblk_qd, 0, nn * sizeof *tr->jblk_qd);
        for (int a = 0; a < NC; a++)
            for (int b = 0; b < NC; b++) {
                tr->jblk_q[a * nb + b] = J[a * NC + b];
                tr->jblk_qd[a * nb + b] = Jd[a * NC + b];
            }
    }
    double t1 = tr->timing && tr->nfilm > 0 ? now_s() : 0.0;
    for (size_t i = 0; i < tr->nfilm; i++) {
        const int at = tr->film_at[i], ped = tr->film_ped[i];
        const int32_t *d = tr->block + at;
        double x[2], xd[2], Ff[2], A[4], Ad[4];
        for (int k = 0; k < 2; k++) {
            x[k] = q[d[k]] - (ped ? q[d[2 + k]] : 0.0);
            xd[k] = qd[d[k]] - (ped ? qd[d[2 + k]] : 0.0);
        }
        if (td_film_eval(tr->film[i], tr->omega_rad_s, x, xd, Ff, jac ? A : NULL,
                         jac ? Ad : NULL, &tr->film_hmin_m[i]) != TD_OK) {
            tr->film_fail = (long)i;
            tr->film_fail_t_s = t_s;
            return 1;
        }
        for (int k = 0; k < 2; k++) {
            F[d[k]] += Ff[k];
            if (ped)
                F[d[2 + k]] -= Ff[k];
        }
        if (jac) {
            add_film_block(tr->jblk_q, nb, at, ped, A);
            add_film_block(tr->jblk_qd, nb, at, ped, Ad);
        }
    }
    if (tr->timing && tr->nfilm > 0)
        tr->film_s += now_s() - t1;
    if (jac) {
        int32_t nnz = td_csc_nnz(tr->jac);
        for (int32_t k = 0; k < nnz; k++) {
            if (dFdq_vals != NULL)
                dFdq_vals[k] = tr->jblk_q[tr->jmap[k]];
            if (dFdqd_vals != NULL)
                dFdqd_vals[k] = tr->jblk_qd[tr->jmap[k]];
        }
    }
    return 0;
}

td_status td_simulate_train_film_error(const td_simulate_train *tr, const td_machine *m,
                                       td_error *err)
{
    if (tr->film_fail < 0)
        return err != NULL ? err->code : TD_EINVAL;
    const td_bearing *b = &m->bearings[tr->film_bearing[tr->film_fail]];
    return td_error_set(err, TD_EDIVERGED,
                        "%s:%d: bearing %s: the journal reached the bore at t = %.6g s (radial "
                        "clearance %g m): the oil film cannot carry the load; check the load, "
                        "viscosity_pa_s and the clearance",
                        m->path, b->line, b->name, tr->film_fail_t_s, b->radial_clearance_m);
}

/* Share of the smallest film thickness that one static Newton step may
 * close, so that no iterate puts a journal through its bore (the film
 * force grows without bound towards the wall and the linear model of a
 * Newton step overshoots there). */
#define TRAIN_FILM_STEP_SHARE 0.5

static double film_step_limit(void *user, const double *q, const double *dq)
{
    (void)q;
    const td_simulate_train *tr = user;
    double lambda = 1.0;
    for (size_t i = 0; i < tr->nfilm; i++) {
        const int32_t *d = tr->block + tr->film_at[i];
        double dy = dq[d[0]] - (tr->film_ped[i] ? dq[d[2]] : 0.0);
        double dz = dq[d[1]] - (tr->film_ped[i] ? dq[d[3]] : 0.0);
        double step = hypot(dy, dz), lim = TRAIN_FILM_STEP_SHARE * tr->film_hmin_m[i];
        if (step > lim)
            lambda = fmin(lambda, lim / step);
    }
    return lambda;
}

/* Provisional isotropic stiffness of a film for the linear starting
 * solution: the cross-coupled stiffness of the film at the bore centre,
 * pi mu Omega R L^3 / (4 c^3), the film's stiffness scale at low load. */
static double film_start_stiffness(const td_bearing *b, double omega)
{
    const double pi = acos(-1.0), c = b->radial_clearance_m, L = b->length_m;
    return pi * b->viscosity_pa_s * omega * 0.5 * b->diameter_m * L * L * L / (4.0 * c * c * c);
}

/* K + pin on the union pattern of K, the force pattern and the pin entry;
 * with lin != NULL the linear coupling stiffness is added on the coupling
 * block and each film bearing's provisional stiffness on its DOFs. */
static td_csc *pinned_stiffness(const td_simulate_train *tr, const td_machine *m, double k_pin,
                                const double *lin, td_error *err)
{
    const td_model *md = tr->md;
    td_triplet *t = td_triplet_alloc(md->n_dof, md->n_dof, 1, err);
    if (t == NULL || td_triplet_add(t, tr->pin_dof, tr->pin_dof, k_pin, err) != TD_OK) {
        td_triplet_free(t);
        return NULL;
    }
    td_csc *pin = td_csc_from_triplet(t, err);
    td_triplet_free(t);
    if (pin == NULL)
        return NULL;
    const td_csc *mats[3] = {md->K, pin, tr->jac};
    td_csc *k = td_csc_union_pattern(mats, 3, err);
    if (k != NULL) {
        const double coef[2] = {1.0, 1.0};
        td_csc_lincomb_into(k, mats, coef, 2);
        for (int a = 0; lin != NULL && a < NC; a++)
            for (int b = 0; b < NC; b++)
                *td_csc_entry(k, tr->cdof[a], tr->cdof[b]) += lin[a * NC + b];
        for (size_t i = 0; lin != NULL && i < tr->nfilm; i++) {
            double kf = film_start_stiffness(&m->bearings[tr->film_bearing[i]], tr->omega_rad_s);
            const double A[4] = {kf, 0, 0, kf};
            const int32_t *d = tr->block + tr->film_at[i];
            const int nd = tr->film_ped[i] ? 4 : 2;
            double blk[16];
            film_block(A, nd, blk);
            for (int r = 0; r < nd; r++)
                for (int c = 0; c < nd; c++)
                    *td_csc_entry(k, d[r], d[c]) += blk[r * nd + c];
        }
    }
    td_csc_free(pin);
    return k;
}

/* Put every film journal at the film's own equilibrium under the load its
 * provisional spring carried in the linear start (journal DOFs only): a
 * starting point inside the clearance, near the answer. */
static td_status place_film_journals(td_simulate_train *tr, const td_machine *m, td_error *err)
{
    double *q = tr->q_static;
    for (size_t i = 0; i < tr->nfilm; i++) {
        const td_bearing *b = &m->bearings[tr->film_bearing[i]];
        const int32_t *d = tr->block + tr->film_at[i];
        double kf = film_start_stiffness(b, tr->omega_rad_s), x[2], W[2];
        for (int k = 0; k < 2; k++)
            W[k] = kf * (q[d[k]] - (tr->film_ped[i] ? q[d[2 + k]] : 0.0));
        if (td_film_equilibrium(tr->film[i], tr->omega_rad_s, W, x, err) != TD_OK) {
            td_error_prefix(err, "%s:%d: bearing %s: ", m->path, b->line, b->name);
            return err != NULL ? err->code : TD_ENOTCONV;
        }
        for (int k = 0; k < 2; k++)
            q[d[k]] = x[k] + (tr->film_ped[i] ? q[d[2 + k]] : 0.0);
    }
    return TD_OK;
}

/* A film thinner than this share of the clearance after a failed static
 * solve means the journal was being pressed into its bore: the film cannot
 * carry the load (the Newton steps, limited to stay inside, then crawl
 * towards the wall without converging). */
#define TRAIN_FILM_PRESSED_SHARE 0.02

/* After a failed static solve: if a film journal ended pressed against its
 * bore, replace err's message by one naming the bearing and return 1;
 * otherwise leave err as it is and return 0. */
static int film_pressed(const td_simulate_train *tr, const td_machine *m, td_error *err)
{
    long worst = -1;
    double share = TRAIN_FILM_PRESSED_SHARE;
    for (size_t i = 0; i < tr->nfilm; i++) {
        double c = m->bearings[tr->film_bearing[i]].radial_clearance_m;
        if (tr->film_hmin_m[i] / c < share) {
            share = tr->film_hmin_m[i] / c;
            worst = (long)i;
        }
    }
    if (worst < 0)
        return 0;
    const td_bearing *b = &m->bearings[tr->film_bearing[worst]];
    td_error_set(err, TD_ENOTCONV,
                        "%s:%d: bearing %s: no static equilibrium: the journal is pressed to %.3g m "
                        "of the bore (radial clearance %g m), the oil film cannot carry its load; "
                        "check viscosity_pa_s, diameter_m, length_m and the speed",
                        m->path, b->line, b->name, tr->film_hmin_m[worst], b->radial_clearance_m);
    return 1;
}

/* Friction continuation of the static solve: widening the regularisation
 * by TRAIN_REG_WIDEN per stage, TRAIN_REG_STAGES stages above the model's
 * own.  At rest the packets still slide (the spin turns the relative tilt
 * into an axial slip of ~1e-2 m/s), so the friction moment acts on the
 * hinge; when it is large enough to lock it (f >~ 0.2 on the K-60) the
 * equilibrium tilt lies inside the narrow regularisation band, where
 * Newton from the linear start overshoots forever.  A 1000x wider band
 * makes the law smooth there; each narrowing starts from the last
 * solution. */
#define TRAIN_REG_WIDEN 10.0
#define TRAIN_REG_STAGES 3

static td_status static_with_continuation(td_simulate_train *tr, const td_static_config *sc,
                                          const td_csc *kpin, const double *P, td_error *err)
{
    const int32_t n = tr->md->n_dof;
    double *q0 = malloc((size_t)n * sizeof *q0);
    if (q0 == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    memcpy(q0, tr->q_static, (size_t)n * sizeof *q0);
    td_status st = td_static_solve(sc, kpin, P, tr->q_static, &tr->static_iterations, err);
    if (st == TD_ENOTCONV && tr->film_fail < 0) {
        const double v_reg = td_coupling_friction_reg_m_s(tr->cm);
        memcpy(tr->q_static, q0, (size_t)n * sizeof *q0);
        int total = 0;
        for (int k = TRAIN_REG_STAGES; k >= 0; k--) {
            double w = v_reg * pow(TRAIN_REG_WIDEN, k);
            int it = 0;
            if ((st = td_coupling_set_friction_reg(tr->cm, w, err)) == TD_OK)
                st = td_static_solve(sc, kpin, P, tr->q_static, &it, err);
            total += it;
            if (st != TD_OK)
                break;
        }
        td_coupling_set_friction_reg(tr->cm, v_reg, NULL);
        tr->static_iterations = total;
    }
    free(q0);
    return st;
}

td_status td_simulate_train_static(td_simulate_train *tr, const td_machine *m, td_error *err)
{
    const td_model *md = tr->md;
    int32_t n = md->n_dof;
    if (tr->jac == NULL)
        return td_error_set(err, TD_EUSAGE, "train: static solve needs the nonlinear coupling");
    if (tr->nfilm > 0 && !(tr->omega_rad_s > 0)) {
        const td_bearing *b = &m->bearings[tr->film_bearing[0]];
        return td_error_set(err, TD_EINVAL,
                            "%s:%d: bearing %s has model = film, which needs a running shaft "
                            "(speed %g rpm): a still journal has no oil film to carry it",
                            m->path, b->line, b->name, td_rad_s_to_rpm(tr->omega_rad_s));
    }
    double lin[NC * NC];
    td_coupling_linear_stiffness(tr->cm, lin);
    /* The pin is as stiff as the coupling in torsion, which keeps the
     * tangent well conditioned; its value does not change the answer
     * because the external torques sum to zero, so it carries no moment. */
    const double k_pin = lin[(TD_FE_NODE_DOFS + TD_FE_ALPHA) * NC + TD_FE_NODE_DOFS + TD_FE_ALPHA];
    td_status st = TD_OK;
    double *P = malloc((size_t)n * sizeof *P);
    td_csc *klin = pinned_stiffness(tr, m, k_pin, lin, err);
    td_csc *kpin = klin != NULL ? pinned_stiffness(tr, m, k_pin, NULL, err) : NULL;
    td_splu *lu = NULL;
    if (P == NULL) {
        st = td_error_set(err, TD_ENOMEM, "train: out of memory");
        goto done;
    }
    if (klin == NULL || kpin == NULL) {
        st = err != NULL ? err->code : TD_ENOMEM;
        goto done;
    }
    for (int32_t i = 0; i < n; i++)
        P[i] = md->f_gravity_n[i] + tr->f_torque_n[i];
    /* Starting guess: the train with the equivalent linear coupling, whose
     * relative twist is then set to the one that puts every packet on its
     * loaded flank (a rigid turn of the driver rotor, which its free
     * torsion allows at no cost). */
    lu = td_splu_alloc(klin, err);
    memcpy(tr->q_static, P, (size_t)n * sizeof *P);
    if (lu == NULL || td_splu_factor(lu, klin, err) != TD_OK ||
        td_splu_solve(lu, tr->q_static, err) != TD_OK) {
        st = err != NULL ? err->code : TD_ESINGULAR;
        td_error_prefix(err, "train: static start: ");
        goto done;
    }
    double a1 = tr->q_static[tr->cdof[TD_FE_ALPHA]];
    double a2 = tr->q_static[tr->cdof[TD_FE_NODE_DOFS + TD_FE_ALPHA]];
    double shift = (a2 - a1) - td_coupling_static_twist_rad(tr->cm);
    for (size_t i = 0; i < md->rotors[tr->driver].nodes; i++)
        tr->q_static[td_model_node_dof(md, tr->driver, i, TD_FE_ALPHA)] += shift;
    /* The notches turn with the mean torsion of the two halves. */
    tr->spin0_rad = 0.5 * (tr->q_static[tr->cdof[TD_FE_ALPHA]] +
                           tr->q_static[tr->cdof[TD_FE_NODE_DOFS + TD_FE_ALPHA]]);
    if ((st = place_film_journals(tr, m, err)) != TD_OK)
        goto done;
    td_static_config sc;
    td_static_config_init(&sc);
    sc.force = td_simulate_train_force;
    sc.force_user = tr;
    sc.jac_pattern = tr->jac;
    sc.t_s = 0.0;
    sc.step_limit = tr->nfilm > 0 ? film_step_limit : NULL;
    sc.cancel = tr->cancel;
    st = static_with_continuation(tr, &sc, kpin, P, err);
    if (st == TD_EINTERRUPT)
        td_error_prefix(err, "train: static start: ");
    else if (st != TD_OK && tr->film_fail >= 0)
        st = td_simulate_train_film_error(tr, m, err);
    else if (st != TD_OK && !film_pressed(tr, m, err))
        td_error_prefix(err, "train: static equilibrium under gravity and torque: ");
done:
    td_splu_free(lu);
    td_csc_free(klin);
    td_csc_free(kpin);
    free(P);
    return st;
}
