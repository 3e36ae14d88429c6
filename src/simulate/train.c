/* The rotor train with its force elements, see train.h. */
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
#define ND TD_ELEMENT_MAX_DOF
/* One force call in this many is timed when the train's timing is on. */
#define TRAIN_TIMING_EVERY 16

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
    for (size_t i = 0; tr->el != NULL && i < tr->nel; i++)
        td_element_free(&tr->el[i]);
    free(tr->el);
    td_fe_model_free(tr->md);
    td_coupling_free(tr->cm);
    td_sparse_csc_free(tr->jac);
    free(tr->jmap);
    free(tr->block);
    free(tr->lr_dofs);
    free(tr->lr_partner);
    free(tr->f_torque_n);
    free(tr->q_static);
    free(tr);
}

int td_simulate_train_needed(const td_machine *m)
{
    if (m->coupling.kind == TD_COUPLING_TOOTHED)
        return 1;
    for (size_t b = 0; b < m->nbearings; b++)
        if (m->bearings[b].film)
            return 1;
    return 0;
}

/* Spread torque T about x evenly over the nodes of a rotor's disks (its
 * blade rows), or put it on the middle node of a rotor without disks. */
static void spread_torque(const td_machine *m, const td_fe_model *md, size_t r, double T,
                          double *f)
{
    const td_rotor *ro = &m->rotors[r];
    if (ro->ndisks == 0) {
        f[td_fe_model_node_dof(md, r, md->rotors[r].nodes / 2, TD_FE_ALPHA)] += T;
        return;
    }
    for (size_t k = 0; k < ro->ndisks; k++)
        f[td_fe_model_node_dof(md, r, ro->disks[k].node, TD_FE_ALPHA)] += T / (double)ro->ndisks;
}

/* The element DOFs of a full state vector, and back. */
static void gather(const td_element *e, const double *x, double *xe)
{
    for (int a = 0; a < e->ndof; a++)
        xe[a] = x[e->dof[a]];
}

static void scatter(const td_element *e, const double *xe, double *x)
{
    for (int a = 0; a < e->ndof; a++)
        x[e->dof[a]] = xe[a];
}

/* The force elements (the toothed coupling, then each film bearing), the
 * union of their DOFs as the block and each element's place in it. */
static td_status setup_elements(td_simulate_train *tr, const td_machine *m, td_error *err)
{
    const td_fe_model *md = tr->md;
    size_t cap = (size_t)tr->toothed;
    for (size_t b = 0; b < m->nbearings; b++)
        cap += m->bearings[b].film;
    tr->el = calloc(cap ? cap : 1, sizeof *tr->el);
    if (tr->el == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    td_status st = TD_OK;
    if (tr->toothed) {
        st = td_element_toothed_init(&tr->el[0], tr->cm, tr->cdof, tr->omega_rad_s,
                                     &tr->spin0_rad, err);
        if (st != TD_OK)
            return st;
        tr->nel = 1;
    }
    for (size_t b = 0; b < m->nbearings; b++) {
        if (!m->bearings[b].film)
            continue;
        int32_t j[2], p[2];
        for (int d = 0; d < 2; d++) {
            j[d] = td_fe_model_journal_dof(md, b, d);
            p[d] = td_fe_model_pedestal_dof(md, b, d);
        }
        if ((st = td_element_film_init(&tr->el[tr->nel], m, b, j, p, tr->omega_rad_s, err)) !=
            TD_OK)
            return st;
        tr->nel++;
    }
    size_t ndofs = 0;
    for (size_t i = 0; i < tr->nel; i++)
        ndofs += (size_t)tr->el[i].ndof;
    tr->block = malloc((ndofs ? ndofs : 1) * sizeof *tr->block);
    if (tr->block == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    int nb = 0;
    for (size_t i = 0; i < tr->nel; i++) {
        td_element *e = &tr->el[i];
        for (int a = 0; a < e->ndof; a++) {
            int k = 0;
            while (k < nb && tr->block[k] != e->dof[a])
                k++;
            if (k == nb)
                tr->block[nb++] = e->dof[a];
            e->at[a] = k;
        }
    }
    tr->nblock = nb;
    tr->lr_dofs = malloc((ndofs ? ndofs : 1) * sizeof *tr->lr_dofs);
    tr->lr_partner = malloc((ndofs ? ndofs : 1) * sizeof *tr->lr_partner);
    if (tr->lr_dofs == NULL || tr->lr_partner == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    for (size_t i = 0; i < tr->nel; i++) {
        const td_element *e = &tr->el[i];
        /* A relative element enters on its relative coordinates only if no
         * other element acts on its DOFs (the force on a shared DOF would
         * not be the opposite of its partner's). */
        int alone = e->relative;
        for (size_t j = 0; j < tr->nel && alone; j++)
            for (int a = 0; j != i && a < e->ndof; a++)
                for (int b = 0; b < tr->el[j].ndof; b++)
                    alone &= e->dof[a] != tr->el[j].dof[b];
        const int h = alone ? e->ndof / 2 : e->ndof;
        for (int a = 0; a < h; a++) {
            int k = 0;
            while (k < tr->lr_n && tr->lr_dofs[k] != e->dof[a])
                k++;
            if (k < tr->lr_n)
                continue;
            tr->lr_dofs[tr->lr_n] = e->dof[a];
            tr->lr_partner[tr->lr_n++] = alone ? e->dof[h + a] : -1;
        }
    }
    return TD_OK;
}

/* The Jacobian pattern, a dense block per element on its DOFs, and the map
 * of its entries into the dense block scratch. */
static td_status setup_pattern(td_simulate_train *tr, td_error *err)
{
    const td_fe_model *md = tr->md;
    const int nb = tr->nblock;
    int32_t cap = 0;
    for (size_t i = 0; i < tr->nel; i++)
        cap += tr->el[i].ndof * tr->el[i].ndof;
    td_sparse_triplet *t = td_sparse_triplet_alloc(md->n_dof, md->n_dof, cap, err);
    double ones[ND * ND];
    for (int k = 0; k < ND * ND; k++)
        ones[k] = 1.0;
    td_status ts = t != NULL ? TD_OK : (err != NULL ? err->code : TD_ENOMEM);
    for (size_t i = 0; i < tr->nel && ts == TD_OK; i++) {
        const td_element *e = &tr->el[i];
        ts = td_sparse_triplet_add_block(t, e->dof, e->dof, e->ndof, e->ndof, ones, err);
    }
    if (ts != TD_OK) {
        td_sparse_triplet_free(t);
        return ts;
    }
    tr->jac = td_sparse_csc_from_triplet(t, err);
    td_sparse_triplet_free(t);
    if (tr->jac == NULL)
        return err != NULL ? err->code : TD_ENOMEM;
    int32_t nnz = td_sparse_csc_nnz(tr->jac);
    tr->jmap = malloc((size_t)(nnz ? nnz : 1) * sizeof *tr->jmap);
    if (tr->jmap == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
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
    for (size_t i = 0; i < tr->nel; i++) {
        td_element *e = &tr->el[i];
        for (int a = 0; a < e->ndof; a++)
            for (int b = 0; b < e->ndof; b++)
                e->jk[a * e->ndof + b] =
                    (int32_t)(td_sparse_csc_entry(tr->jac, e->dof[a], e->dof[b]) - tr->jac->Ax);
    }
    return TD_OK;
}

static int all_zero(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (x[i] != 0.0)
            return 0;
    return 1;
}

/* For the linear train of modal analysis: every element enters as its
 * linearisation.  Those that need the static state (the film bearings:
 * their eight coefficients where the journal sits under its load, the
 * standard way a film bearing enters a modal or stability analysis) are
 * linearised at the static equilibrium of the nonlinear train at the
 * machine's speed; the others (the coupling's equivalent stiffness) as
 * they are.  The two trains number their DOFs and elements alike. */
static td_status add_linearised(td_simulate_train *tr, const td_machine *m, td_error *err)
{
    td_simulate_train *nl = NULL;
    td_status st = TD_OK;
    for (size_t i = 0; i < tr->nel && nl == NULL; i++)
        if (tr->el[i].kind->linearise_needs_static) {
            nl = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, err);
            st = nl != NULL ? td_simulate_train_static(nl, m, err)
                            : (err != NULL ? err->code : TD_EINVAL);
            if (st != TD_OK)
                break;
        }
    for (size_t i = 0; st == TD_OK && i < tr->nel; i++) {
        const int at_static = tr->el[i].kind->linearise_needs_static;
        td_element *e = at_static ? &nl->el[i] : &tr->el[i];
        double q[ND], K[ND * ND], C[ND * ND];
        if (at_static)
            gather(e, nl->q_static, q);
        int rc = e->kind->linearise(e->self, at_static ? q : NULL, K, C, err);
        if (rc != TD_ELEMENT_OK) {
            st = err != NULL && err->code != TD_OK ? err->code : TD_EINTERNAL;
            break;
        }
        const int n = e->ndof;
        st = td_fe_model_add_block(tr->md, TD_MODEL_K, e->dof, n, K, err);
        if (st == TD_OK && !all_zero(C, n * n))
            st = td_fe_model_add_block(tr->md, TD_MODEL_C, e->dof, n, C, err);
    }
    if (st != TD_OK && nl != NULL)
        td_error_prefix(err, "modal: linearising the film bearings: ");
    td_simulate_train_free(nl);
    return st;
}

td_simulate_train *td_simulate_train_alloc(const td_machine *m, td_simulate_train_mode mode,
                                           td_error *err)
{
    const td_coupling *c = &m->coupling;
    if (!td_simulate_train_needed(m)) {
        td_error_set(err, TD_EINVAL,
                     "%s: train: the machine has no nonlinear force element (no toothed "
                     "coupling, no film bearing)",
                     m->path);
        return NULL;
    }
    td_simulate_train *tr = calloc(1, sizeof *tr);
    if (tr == NULL) {
        td_error_set(err, TD_ENOMEM, "train: out of memory");
        return NULL;
    }
    tr->toothed = c->kind == TD_COUPLING_TOOTHED;
    tr->omega_rad_s = m->speed_rad_s;
    tr->pin_dof = -1;
    tr->fail_el = -1;
    tr->md = td_fe_model_begin(m, err);
    if (tr->md == NULL)
        goto fail;
    td_fe_model *md = tr->md;
    if (tr->toothed) {
        tr->driver = c->driver;
        tr->driven = c->driven;
        tr->cm = td_coupling_alloc(c, m->speed_rad_s, err);
        if (tr->cm == NULL)
            goto fail;
        size_t last = md->rotors[c->driver].nodes - 1;
        for (int d = 0; d < TD_FE_NODE_DOFS; d++) {
            tr->cdof[d] = td_fe_model_node_dof(md, c->driver, last, (td_fe_dir)d);
            tr->cdof[TD_FE_NODE_DOFS + d] = td_fe_model_node_dof(md, c->driven, 0, (td_fe_dir)d);
        }
        /* The semi-couplings are rigid bodies on the facing rotor ends:
         * mass, polar and diametral inertia with their gyroscopic terms,
         * and weight (appendix C; the same blocks as
         * td_coupling_half_blocks). */
        if (td_fe_model_add_rigid_body(md, c->driver, last, c->half_mass_kg, c->half_polar_kg_m2,
                                    c->half_diametral_kg_m2, m->gravity_m_s2, err) != TD_OK ||
            td_fe_model_add_rigid_body(md, c->driven, 0, c->half_mass_kg, c->half_polar_kg_m2,
                                    c->half_diametral_kg_m2, m->gravity_m_s2, err) != TD_OK)
            goto fail;
    }
    if (setup_elements(tr, m, err) != TD_OK)
        goto fail;
    if (mode == TD_TRAIN_LINEAR && add_linearised(tr, m, err) != TD_OK)
        goto fail;
    if (td_fe_model_finish(md, err) != TD_OK)
        goto fail;
    size_t n = (size_t)md->n_dof;
    tr->f_torque_n = calloc(n, sizeof *tr->f_torque_n);
    tr->q_static = calloc(n, sizeof *tr->q_static);
    if (tr->f_torque_n == NULL || tr->q_static == NULL) {
        td_error_set(err, TD_ENOMEM, "train: out of memory for %zu DOF", n);
        goto fail;
    }
    if (tr->toothed) {
        size_t gen = md->rotors[c->driven].nodes - 1;
        tr->pin_dof = td_fe_model_node_dof(md, c->driven, gen, TD_FE_ALPHA);
        if (m->speed_rad_s > 0) {
            double T = c->power_w / m->speed_rad_s, s = c->torque_share;
            spread_torque(m, md, c->driver, s * T, tr->f_torque_n);
            spread_torque(m, md, c->driven, (1.0 - s) * T, tr->f_torque_n);
            tr->f_torque_n[tr->pin_dof] -= T;
        }
    }
    if (mode == TD_TRAIN_NONLINEAR && setup_pattern(tr, err) != TD_OK)
        goto fail;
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

/* Add an element's dense Jacobian J (n x n) into the pattern's values. */
static void add_values(double *restrict vals, const int32_t *restrict jk, const double *restrict J,
                       int nn)
{
    for (int k = 0; k < nn; k++)
        vals[jk[k]] += J[k];
}

int td_simulate_train_force(void *user, double t_s, const double *q, const double *qd, double *F,
                            double *dFdq_vals, double *dFdqd_vals)
{
    td_simulate_train *tr = user;
    const int jac = dFdq_vals != NULL || dFdqd_vals != NULL;
    tr->evals++;
    tr->fail_rc = 0;
    memset(F, 0, (size_t)tr->md->n_dof * sizeof *F);
    /* The Jacobians go straight into the pattern's values (its entries
     * only, a dense block per element: 164 on the toothed K-60 on films,
     * against 2 x 26^2 of a dense block scratch). */
    const size_t nnz = tr->jac != NULL ? (size_t)td_sparse_csc_nnz(tr->jac) : 0;
    if (dFdq_vals != NULL)
        memset(dFdq_vals, 0, nnz * sizeof *dFdq_vals);
    if (dFdqd_vals != NULL)
        memset(dFdqd_vals, 0, nnz * sizeof *dFdqd_vals);
    /* With timing on, every TRAIN_TIMING_EVERY-th call is timed, one clock
     * reading per element: each element's interval runs from the end of
     * the previous one (its gather and scatter included, a few per cent of
     * an evaluation) and counts TRAIN_TIMING_EVERY times.  Reading the
     * clock at every call (six readings with four films, some 20 ns each)
     * cost 2 % of a step. */
    const int timed = tr->timing && (tr->evals - 1) % TRAIN_TIMING_EVERY == 0;
    double t_prev = timed ? now_s() : 0.0;
    for (size_t i = 0; i < tr->nel; i++) {
        td_element *e = &tr->el[i];
        const int n = e->ndof;
        double qe[ND], qde[ND], Fe[ND], J[ND * ND], Jd[ND * ND];
        gather(e, q, qe);
        gather(e, qd, qde);
        int rc = e->kind->eval(e->self, t_s, qe, qde, Fe, jac ? J : NULL, jac ? Jd : NULL,
                               &tr->fail);
        e->evals++;
        if (rc != TD_ELEMENT_OK) {
            tr->fail_rc = rc;
            tr->fail_el = (long)i;
            return rc;
        }
        for (int a = 0; a < n; a++)
            F[e->dof[a]] += Fe[a];
        if (dFdq_vals != NULL)
            add_values(dFdq_vals, e->jk, J, n * n);
        if (dFdqd_vals != NULL)
            add_values(dFdqd_vals, e->jk, Jd, n * n);
        if (timed) {
            double t = now_s();
            e->eval_s += TRAIN_TIMING_EVERY * (t - t_prev);
            t_prev = t;
        }
    }
    return 0;
}

void td_simulate_train_simrun(td_simulate_train *tr, td_simrun_config *cfg)
{
    cfg->force = td_simulate_train_force;
    cfg->force_user = tr;
    cfg->jac_pattern = tr->jac;
    cfg->block_dofs = tr->lr_dofs;
    cfg->block_n = tr->lr_n;
    cfg->block_partner = tr->lr_partner;
    cfg->f_extra_n = tr->f_torque_n;
    cfg->q_start = tr->q_static;
}

td_status td_simulate_train_error(const td_simulate_train *tr, td_error *err)
{
    if (tr->fail_rc == 0)
        return err != NULL ? err->code : TD_EINVAL;
    if (err != NULL)
        *err = tr->fail;
    return tr->fail.code != TD_OK ? tr->fail.code : TD_EDIVERGED;
}

double td_simulate_train_eval_s(const td_simulate_train *tr, const td_element_kind *kind)
{
    double s = 0;
    for (size_t i = 0; i < tr->nel; i++)
        if (tr->el[i].kind == kind)
            s += tr->el[i].eval_s;
    return s;
}

td_status td_simulate_train_film_coefficients(const td_simulate_train *tr, size_t i, double K[4],
                                              double C[4])
{
    if (i >= tr->nel || tr->el[i].kind != &td_element_film_kind)
        return TD_EINVAL;
    double q[ND];
    gather(&tr->el[i], tr->q_static, q);
    return td_element_film_coefficients(&tr->el[i], q, K, C);
}

/* td_newmark_static_config.step_limit: the smallest of the elements' limits. */
static double train_step_limit(void *user, const double *q, const double *dq)
{
    const td_simulate_train *tr = user;
    double lambda = 1.0;
    for (size_t i = 0; i < tr->nel; i++) {
        const td_element *e = &tr->el[i];
        if (e->kind->step_limit == NULL)
            continue;
        double qe[ND], dqe[ND];
        gather(e, q, qe);
        gather(e, dq, dqe);
        lambda = fmin(lambda, e->kind->step_limit(e->self, qe, dqe));
    }
    return lambda;
}

static int any_step_limit(const td_simulate_train *tr)
{
    for (size_t i = 0; i < tr->nel; i++)
        if (tr->el[i].kind->step_limit != NULL)
            return 1;
    return 0;
}

/* K + the pins (stiffness k_pin at each DOF of pins) on the union pattern
 * of K, the force pattern and the pins; with provisional != 0 each
 * element's provisional stiffness is added on its DOFs (the coupling's
 * linear stiffness, each film's isotropic spring). */
static td_sparse_csc *pinned_stiffness(const td_simulate_train *tr, const int32_t *pins, int npins,
                                double k_pin, int provisional, td_error *err)
{
    const td_fe_model *md = tr->md;
    td_sparse_csc *pin = NULL;
    if (npins > 0) {
        td_sparse_triplet *t = td_sparse_triplet_alloc(md->n_dof, md->n_dof, npins, err);
        td_status ts = t != NULL ? TD_OK : TD_ENOMEM;
        for (int i = 0; i < npins && ts == TD_OK; i++)
            ts = td_sparse_triplet_add(t, pins[i], pins[i], k_pin, err);
        pin = ts == TD_OK ? td_sparse_csc_from_triplet(t, err) : NULL;
        td_sparse_triplet_free(t);
        if (pin == NULL)
            return NULL;
    }
    const td_sparse_csc *mats[3] = {md->K, pin != NULL ? pin : tr->jac, tr->jac};
    const int nm = pin != NULL ? 3 : 2;
    td_sparse_csc *k = td_sparse_csc_union_pattern(mats, nm, err);
    if (k != NULL) {
        const double coef[2] = {1.0, 1.0};
        td_sparse_csc_lincomb_into(k, mats, coef, pin != NULL ? 2 : 1);
        for (size_t i = 0; provisional && i < tr->nel; i++) {
            const td_element *e = &tr->el[i];
            if (e->kind->start_stiffness == NULL)
                continue;
            double blk[ND * ND];
            e->kind->start_stiffness(e->self, blk);
            for (int r = 0; r < e->ndof; r++)
                for (int c = 0; c < e->ndof; c++)
                    *td_sparse_csc_entry(k, e->dof[r], e->dof[c]) += blk[r * e->ndof + c];
        }
    }
    td_sparse_csc_free(pin);
    return k;
}

/* Put every element that can (the film journals) where it alone carries
 * the load its provisional spring carried in the linear start: a starting
 * point inside its domain, near the answer. */
static td_status place_elements(td_simulate_train *tr, td_error *err)
{
    for (size_t i = 0; i < tr->nel; i++) {
        const td_element *e = &tr->el[i];
        if (e->kind->place == NULL)
            continue;
        double qe[ND];
        gather(e, tr->q_static, qe);
        if (e->kind->place(e->self, qe, err) != TD_ELEMENT_OK)
            return err != NULL && err->code != TD_OK ? err->code : TD_ENOTCONV;
        scatter(e, qe, tr->q_static);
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
    for (size_t i = 0; i < tr->nel; i++) {
        const td_element *e = &tr->el[i];
        if (e->kind != &td_element_film_kind)
            continue;
        double s = td_element_film_hmin_m(e) / td_element_film_clearance_m(e);
        if (s < share) {
            share = s;
            worst = (long)i;
        }
    }
    if (worst < 0)
        return 0;
    const td_element *e = &tr->el[worst];
    const td_bearing *b = &m->bearings[e->bearing];
    td_error_set(err, TD_ENOTCONV,
                 "%s:%d: bearing %s: no static equilibrium: the journal is pressed to %.3g m "
                 "of the bore (radial clearance %g m), the oil film cannot carry its load; "
                 "check viscosity_pa_s, diameter_m, length_m and the speed",
                 m->path, b->line, b->name, td_element_film_hmin_m(e), b->radial_clearance_m);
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

static td_status static_with_continuation(td_simulate_train *tr, const td_newmark_static_config *sc,
                                          const td_sparse_csc *kpin, const double *P, td_error *err)
{
    const int32_t n = tr->md->n_dof;
    double *q0 = malloc((size_t)n * sizeof *q0);
    if (q0 == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    memcpy(q0, tr->q_static, (size_t)n * sizeof *q0);
    td_status st = td_newmark_static_solve(sc, kpin, P, tr->q_static, &tr->static_iterations, err);
    if (st == TD_ENOTCONV && tr->cm != NULL && tr->fail_rc == 0) {
        const double v_reg = td_coupling_friction_reg_m_s(tr->cm);
        memcpy(tr->q_static, q0, (size_t)n * sizeof *q0);
        int total = 0;
        for (int k = TRAIN_REG_STAGES; k >= 0; k--) {
            double w = v_reg * pow(TRAIN_REG_WIDEN, k);
            int it = 0;
            if ((st = td_coupling_set_friction_reg(tr->cm, w, err)) == TD_OK)
                st = td_newmark_static_solve(sc, kpin, P, tr->q_static, &it, err);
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
    const td_fe_model *md = tr->md;
    int32_t n = md->n_dof;
    if (tr->jac == NULL)
        return td_error_set(err, TD_EUSAGE, "train: static solve needs the nonlinear train");
    for (size_t i = 0; i < tr->nel; i++)
        if (tr->el[i].kind == &td_element_film_kind && !(tr->omega_rad_s > 0)) {
            const td_bearing *b = &m->bearings[tr->el[i].bearing];
            return td_error_set(err, TD_EINVAL,
                                "%s:%d: bearing %s has model = film, which needs a running shaft "
                                "(speed %g rpm): a still journal has no oil film to carry it",
                                m->path, b->line, b->name, td_rad_s_to_rpm(tr->omega_rad_s));
        }
    double k_pin = 0.0;
    int32_t *pins = malloc((md->nrotors ? md->nrotors : 1) * sizeof *pins);
    int npins = 0;
    if (pins == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    if (tr->cm != NULL) {
        /* The pin is as stiff as the coupling in torsion, which keeps the
         * tangent well conditioned; its value does not change the answer
         * because the external torques sum to zero, so it carries no
         * moment. */
        double lin[NC * NC];
        td_coupling_linear_stiffness(tr->cm, lin);
        k_pin = lin[(TD_FE_NODE_DOFS + TD_FE_ALPHA) * NC + TD_FE_NODE_DOFS + TD_FE_ALPHA];
        pins[npins++] = tr->pin_dof;
    } else {
        /* Without the toothed coupling the train carries no torque, and
         * its torsion is uncoupled from the lateral motion in K and in the
         * films: the static torsion is zero, and each rotor's free rigid
         * turn (singular in K) is held at its first node by a pin that
         * carries nothing, as stiff as the shaft there. */
        for (size_t r = 0; r < md->nrotors; r++) {
            int32_t d = td_fe_model_node_dof(md, r, 0, TD_FE_ALPHA);
            const double *kd = td_sparse_csc_entry(md->K, d, d);
            k_pin = fmax(k_pin, kd != NULL ? fabs(*kd) : 0.0);
            pins[npins++] = d;
        }
        if (!(k_pin > 0))
            k_pin = 1.0;
    }
    td_status st = TD_OK;
    double *P = malloc((size_t)n * sizeof *P);
    td_sparse_csc *klin = pinned_stiffness(tr, pins, npins, k_pin, 1, err);
    td_sparse_csc *kpin = klin != NULL ? pinned_stiffness(tr, pins, npins, k_pin, 0, err) : NULL;
    free(pins);
    td_sparse_lu *lu = NULL;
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
    /* Starting guess: the train with every element at its provisional
     * stiffness (the equivalent linear coupling, whose relative twist is
     * then set to the one that puts every packet on its loaded flank: a
     * rigid turn of the driver rotor, which its free torsion allows at no
     * cost). */
    lu = td_sparse_lu_alloc(klin, err);
    memcpy(tr->q_static, P, (size_t)n * sizeof *P);
    if (lu == NULL || td_sparse_lu_factor(lu, klin, err) != TD_OK ||
        td_sparse_lu_solve(lu, tr->q_static, err) != TD_OK) {
        st = err != NULL ? err->code : TD_ESINGULAR;
        td_error_prefix(err, "train: static start: ");
        goto done;
    }
    if (tr->cm != NULL) {
        double a1 = tr->q_static[tr->cdof[TD_FE_ALPHA]];
        double a2 = tr->q_static[tr->cdof[TD_FE_NODE_DOFS + TD_FE_ALPHA]];
        double shift = (a2 - a1) - td_coupling_static_twist_rad(tr->cm);
        for (size_t i = 0; i < md->rotors[tr->driver].nodes; i++)
            tr->q_static[td_fe_model_node_dof(md, tr->driver, i, TD_FE_ALPHA)] += shift;
        /* The notches turn with the mean torsion of the two halves. */
        tr->spin0_rad = 0.5 * (tr->q_static[tr->cdof[TD_FE_ALPHA]] +
                               tr->q_static[tr->cdof[TD_FE_NODE_DOFS + TD_FE_ALPHA]]);
    }
    if ((st = place_elements(tr, err)) != TD_OK)
        goto done;
    td_newmark_static_config sc;
    td_newmark_static_config_init(&sc);
    sc.force = td_simulate_train_force;
    sc.force_user = tr;
    sc.jac_pattern = tr->jac;
    sc.t_s = 0.0;
    sc.step_limit = any_step_limit(tr) ? train_step_limit : NULL;
    sc.cancel = tr->cancel;
    st = static_with_continuation(tr, &sc, kpin, P, err);
    if (st == TD_EINTERRUPT)
        td_error_prefix(err, "train: static start: ");
    else if (st != TD_OK && tr->fail_rc != 0)
        st = td_simulate_train_error(tr, err);
    else if (st != TD_OK && !film_pressed(tr, m, err))
        td_error_prefix(err, "train: static equilibrium under gravity and torque: ");
done:
    td_sparse_lu_free(lu);
    td_sparse_csc_free(klin);
    td_sparse_csc_free(kpin);
    free(P);
    return st;
}
