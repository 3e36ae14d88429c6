/*
 * Global assembly of a rotor train: shaft elements, rigid disks, bearings
 * between journal and pedestal (or ground), pedestal masses, the linear link
 * coupling, Rayleigh shaft damping, gravity and unbalance.  Matrices are
 * collected as triplets and compressed to CSC by td_fe_model_finish().
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/units.h"

struct td_fe_model_assembly {
    td_sparse_triplet *t[4];               /* indexed by td_fe_model_matrix            */
};

/* Where a machine entry came from, for error messages. */
static const char *src_name(const td_machine *m)
{
    return m->path[0] ? m->path : "machine";
}

static void model_free_assembly(td_fe_model *md)
{
    if (!md->assembly)
        return;
    for (int k = 0; k < 4; k++)
        td_sparse_triplet_free(md->assembly->t[k]);
    free(md->assembly);
    md->assembly = NULL;
}

void td_fe_model_free(td_fe_model *md)
{
    if (!md)
        return;
    model_free_assembly(md);
    if (md->rotors)
        for (size_t r = 0; r < md->nrotors; r++)
            free(md->rotors[r].node_x_m);
    free(md->rotors);
    free(md->bearing_rotor);
    free(md->bearing_node);
    free(md->pedestal_dof);
    td_sparse_csc_free(md->M);
    td_sparse_csc_free(md->K);
    td_sparse_csc_free(md->C);
    td_sparse_csc_free(md->G);
    free(md->f_gravity_n);
    free(md->f_unbalance_cos);
    free(md->f_unbalance_sin);
    free(md);
}

int32_t td_fe_model_node_dof(const td_fe_model *md, size_t rotor, size_t node, td_fe_dir d)
{
    if (!md || rotor >= md->nrotors || node >= md->rotors[rotor].nodes || (int)d < 0 ||
        (int)d >= TD_FE_NODE_DOFS)
        return -1;
    return md->rotors[rotor].first_dof + (int32_t)(node * TD_FE_NODE_DOFS) + (int32_t)d;
}

const char *td_fe_model_dof_describe(const td_fe_model *md, const td_machine *m, int32_t dof, char *buf,
                                  size_t n)
{
    static const char *const dir_names[TD_FE_NODE_DOFS] = {"v (y)", "w (z)", "alpha (torsion)",
                                                           "beta (about y)", "gamma (about z)"};
    if (n == 0)
        return buf;
    snprintf(buf, n, "DOF %d", (int)dof);
    if (md == NULL || dof < 0 || dof >= md->n_dof)
        return buf;
    for (size_t r = 0; r < md->nrotors; r++) {
        const td_fe_model_rotor *ro = &md->rotors[r];
        int32_t rel = dof - ro->first_dof;
        if (rel >= 0 && rel < (int32_t)(ro->nodes * TD_FE_NODE_DOFS)) {
            size_t node = (size_t)rel / TD_FE_NODE_DOFS;
            snprintf(buf, n, "DOF %d: rotor %s node %zu (x = %.4g m), %s", (int)dof,
                     (m != NULL && r < m->nrotors) ? m->rotors[r].name : "?", node,
                     ro->node_x_m[node], dir_names[rel % TD_FE_NODE_DOFS]);
            return buf;
        }
    }
    for (size_t b = 0; b < md->nbearings; b++) {
        if (md->pedestal_dof[b] >= 0 && (dof == md->pedestal_dof[b] || dof == md->pedestal_dof[b] + 1)) {
            snprintf(buf, n, "DOF %d: pedestal of bearing %s, %s", (int)dof,
                     (m != NULL && b < m->nbearings) ? m->bearings[b].name : "?",
                     dof == md->pedestal_dof[b] ? "y" : "z");
            return buf;
        }
    }
    return buf;
}

int32_t td_fe_model_pedestal_dof(const td_fe_model *md, size_t bearing, int direction)
{
    if (!md || bearing >= md->nbearings || direction < 0 || direction > 1 ||
        md->pedestal_dof[bearing] < 0)
        return -1;
    return md->pedestal_dof[bearing] + direction;
}

int32_t td_fe_model_journal_dof(const td_fe_model *md, size_t bearing, int direction)
{
    if (!md || bearing >= md->nbearings || direction < 0 || direction > 1)
        return -1;
    return td_fe_model_node_dof(md, md->bearing_rotor[bearing], md->bearing_node[bearing],
                             direction == 0 ? TD_FE_V : TD_FE_W);
}

double td_fe_model_node_x_m(const td_fe_model *md, size_t rotor, size_t node)
{
    if (!md || rotor >= md->nrotors || node >= md->rotors[rotor].nodes)
        return NAN;
    return md->rotors[rotor].node_x_m[node];
}

static long node_at(const td_fe_model_rotor *r, double x_m)
{
    long best = -1;
    double dbest = TD_FE_NODE_TOL_M;
    for (size_t i = 0; i < r->nodes; i++) {
        double d = fabs(r->node_x_m[i] - x_m);
        if (d <= dbest) {
            dbest = d;
            best = (long)i;
        }
    }
    return best;
}

long td_fe_model_node_at(const td_fe_model *md, size_t rotor, double x_m)
{
    if (!md || rotor >= md->nrotors || !isfinite(x_m))
        return -1;
    return node_at(&md->rotors[rotor], x_m);
}

static td_status open_check(const td_fe_model *md, td_error *err)
{
    if (!md || !md->assembly)
        return td_error_set(err, TD_EUSAGE, "model is already finished (or NULL): "
                                            "add bodies and blocks before td_fe_model_finish");
    return TD_OK;
}

td_status td_fe_model_add_block(td_fe_model *md, td_fe_model_matrix which, const int32_t dofs[], int n,
                             const double *blk, td_error *err)
{
    td_status st = open_check(md, err);
    if (st != TD_OK)
        return st;
    if ((int)which < 0 || (int)which > 3)
        return td_error_set(err, TD_EINVAL, "unknown model matrix %d", (int)which);
    return td_sparse_triplet_add_block(md->assembly->t[which], dofs, dofs, n, n, blk, err);
}

td_status td_fe_model_add_rigid_body(td_fe_model *md, size_t rotor, size_t node, double mass_kg,
                                  double polar_kg_m2, double diametral_kg_m2,
                                  double gravity_m_s2, td_error *err)
{
    td_status st = open_check(md, err);
    if (st != TD_OK)
        return st;
    if (rotor >= md->nrotors || node >= md->rotors[rotor].nodes)
        return td_error_set(err, TD_EINVAL, "rigid body on rotor %zu node %zu: no such node",
                            rotor, node);
    if (!(mass_kg >= 0) || !(polar_kg_m2 >= 0) || !(diametral_kg_m2 >= 0) ||
        !isfinite(mass_kg + polar_kg_m2 + diametral_kg_m2))
        return td_error_set(err, TD_EINVAL,
                            "rigid body on rotor %zu node %zu: mass and inertias must be >= 0 "
                            "(got %g kg, %g, %g kg m^2)",
                            rotor, node, mass_kg, polar_kg_m2, diametral_kg_m2);
    int32_t d0 = td_fe_model_node_dof(md, rotor, node, TD_FE_V);
    td_sparse_triplet *tm = md->assembly->t[TD_MODEL_M], *tg = md->assembly->t[TD_MODEL_G];
    const double diag[TD_FE_NODE_DOFS] = {mass_kg, mass_kg, polar_kg_m2, diametral_kg_m2,
                                          diametral_kg_m2};
    for (int d = 0; d < TD_FE_NODE_DOFS && st == TD_OK; d++)
        st = td_sparse_triplet_add(tm, d0 + d, d0 + d, diag[d], err);
    /* Spin about +x: I_d beta'' + Omega I_p gamma' = M_y and
     * I_d gamma'' - Omega I_p beta' = M_z. */
    if (st == TD_OK)
        st = td_sparse_triplet_add(tg, d0 + TD_FE_BETA, d0 + TD_FE_GAMMA, polar_kg_m2, err);
    if (st == TD_OK)
        st = td_sparse_triplet_add(tg, d0 + TD_FE_GAMMA, d0 + TD_FE_BETA, -polar_kg_m2, err);
    if (st != TD_OK)
        return st;
    md->f_gravity_n[d0 + TD_FE_W] -= mass_kg * gravity_m_s2;
    md->rigid_mass_kg += mass_kg;
    return TD_OK;
}

/* Check a rotor's description and count its nodes. */
static td_status check_rotor(const td_machine *m, size_t r, size_t *nodes, td_error *err)
{
    const td_rotor *ro = &m->rotors[r];
    if (ro->material >= m->nmaterials)
        return td_error_set(err, TD_EINVAL, "%s:%d: rotor %s: material index %zu out of range "
                                            "(%zu materials)",
                            src_name(m), ro->line, ro->name, ro->material, m->nmaterials);
    if (ro->nsections == 0 || !ro->sections)
        return td_error_set(err, TD_EINVAL, "%s:%d: rotor %s has no shaft sections",
                            src_name(m), ro->line, ro->name);
    if (!(ro->rayleigh_alpha_1_s >= 0) || !(ro->rayleigh_beta_s >= 0))
        return td_error_set(err, TD_EINVAL,
                            "%s:%d: rotor %s: Rayleigh damping coefficients must be >= 0 "
                            "(got alpha %g, beta %g)",
                            src_name(m), ro->line, ro->name, ro->rayleigh_alpha_1_s,
                            ro->rayleigh_beta_s);
    size_t n = 1;
    for (size_t s = 0; s < ro->nsections; s++) {
        const td_section *se = &ro->sections[s];
        if (se->elements < 1)
            return td_error_set(err, TD_EINVAL, "%s:%d: section elements must be >= 1 (got %d)",
                                src_name(m), se->line, se->elements);
        n += (size_t)se->elements;
    }
    *nodes = n;
    return TD_OK;
}


/* An element's 10 x 10 block without its exact zeros.  The Timoshenko
 * element decouples the two bending planes from each other and from
 * torsion, so more than half of each block is structurally zero; keeping
 * those entries out of the pattern halves the work of every product with
 * the matrices and the fill of their factorization.  A matrix whose values
 * change later (the speed in C + Omega G) changes only entries that are
 * not structurally zero. */
static td_status add_element_block(td_sparse_triplet *t, const int32_t dofs[TD_FE_ELEM_DOFS],
                                   const double *blk, td_error *err)
{
    for (int a = 0; a < TD_FE_ELEM_DOFS; a++)
        for (int c = 0; c < TD_FE_ELEM_DOFS; c++) {
            double v = blk[a * TD_FE_ELEM_DOFS + c];
            if (v != 0.0) {
                td_status st = td_sparse_triplet_add(t, dofs[a], dofs[c], v, err);
                if (st != TD_OK)
                    return st;
            }
        }
    return TD_OK;
}

static td_status add_shafts(td_fe_model *md, const td_machine *m, size_t r, td_error *err)
{
    const td_rotor *ro = &m->rotors[r];
    const td_material *mat = &m->materials[ro->material];
    td_fe_model_rotor *mr = &md->rotors[r];
    double me[TD_FE_ELEM_DOFS * TD_FE_ELEM_DOFS], ke[TD_FE_ELEM_DOFS * TD_FE_ELEM_DOFS];
    double ge[TD_FE_ELEM_DOFS * TD_FE_ELEM_DOFS], ce[TD_FE_ELEM_DOFS * TD_FE_ELEM_DOFS];
    double fg[TD_FE_ELEM_DOFS];
    int32_t dofs[TD_FE_ELEM_DOFS];
    size_t node = 0;
    double x = 0;
    mr->node_x_m[0] = 0;
    for (size_t s = 0; s < ro->nsections; s++) {
        const td_section *se = &ro->sections[s];
        td_fe_beam b = {se->length_m / se->elements, se->outer_diameter_m, se->inner_diameter_m,
                        mat->density_kg_m3, mat->youngs_modulus_pa, mat->shear_modulus_pa};
        td_status st = td_fe_shaft_matrices(&b, me, ke, ge, err);
        if (st != TD_OK) {
            td_error_prefix(err, "%s:%d: rotor %s: ", src_name(m), se->line, ro->name);
            return st;
        }
        td_fe_shaft_gravity(&b, m->gravity_m_s2, fg);
        for (int i = 0; i < TD_FE_ELEM_DOFS * TD_FE_ELEM_DOFS; i++)
            ce[i] = ro->rayleigh_alpha_1_s * me[i] + ro->rayleigh_beta_s * ke[i];
        double area = 0.25 * TD_PI *
                      (b.outer_diameter_m * b.outer_diameter_m -
                       b.inner_diameter_m * b.inner_diameter_m);
        for (int e = 0; e < se->elements; e++, node++) {
            for (int k = 0; k < TD_FE_ELEM_DOFS; k++)
                dofs[k] = mr->first_dof + (int32_t)(node * TD_FE_NODE_DOFS) + k;
            td_sparse_triplet *const *t = md->assembly->t;
            if ((st = add_element_block(t[TD_MODEL_M], dofs, me, err)) != TD_OK ||
                (st = add_element_block(t[TD_MODEL_K], dofs, ke, err)) != TD_OK ||
                (st = add_element_block(t[TD_MODEL_G], dofs, ge, err)) != TD_OK)
                return st;
            if (ro->rayleigh_alpha_1_s > 0 || ro->rayleigh_beta_s > 0)
                if ((st = add_element_block(t[TD_MODEL_C], dofs, ce, err)) != TD_OK)
                    return st;
            for (int k = 0; k < TD_FE_ELEM_DOFS; k++)
                md->f_gravity_n[dofs[k]] += fg[k];
            x += b.length_m;
            mr->node_x_m[node + 1] = x;
            mr->shaft_mass_kg += b.density_kg_m3 * area * b.length_m;
        }
    }
    return TD_OK;
}

static td_status locate(const td_fe_model *md, const td_machine *m, size_t r, double x_m, int line,
                        const char *what, size_t *node, td_error *err)
{
    long n = node_at(&md->rotors[r], x_m);
    if (n < 0)
        return td_error_set(err, TD_EINVAL,
                            "%s:%d: %s at position_m %g on rotor %s is not at a node "
                            "(within %g m; the rotor is %g m long)",
                            src_name(m), line, what, x_m, m->rotors[r].name, TD_FE_NODE_TOL_M,
                            md->rotors[r].node_x_m[md->rotors[r].nodes - 1]);
    *node = (size_t)n;
    return TD_OK;
}

static td_status add_disks_unbalance(td_fe_model *md, const td_machine *m, size_t r, td_error *err)
{
    const td_rotor *ro = &m->rotors[r];
    td_status st;
    for (size_t k = 0; k < ro->ndisks; k++) {
        const td_disk *d = &ro->disks[k];
        size_t node;
        if ((st = locate(md, m, r, d->position_m, d->line, "disk", &node, err)) != TD_OK)
            return st;
        if ((st = td_fe_model_add_rigid_body(md, r, node, d->mass_kg, d->polar_kg_m2,
                                          d->diametral_kg_m2, m->gravity_m_s2, err)) != TD_OK) {
            td_error_prefix(err, "%s:%d: ", src_name(m), d->line);
            return st;
        }
    }
    for (size_t k = 0; k < ro->nunbalances; k++) {
        const td_unbalance *u = &ro->unbalances[k];
        size_t node;
        if ((st = locate(md, m, r, u->position_m, u->line, "unbalance", &node, err)) != TD_OK)
            return st;
        if (!isfinite(u->magnitude_kg_m) || !isfinite(u->phase_rad))
            return td_error_set(err, TD_EINVAL, "%s:%d: unbalance magnitude and phase must be "
                                                "finite",
                                src_name(m), u->line);
        /* F_y = me Omega^2 cos(Omega t + phi), F_z = me Omega^2 sin(Omega t + phi). */
        int32_t dv = td_fe_model_node_dof(md, r, node, TD_FE_V);
        int32_t dw = td_fe_model_node_dof(md, r, node, TD_FE_W);
        double c = cos(u->phase_rad), s = sin(u->phase_rad);
        md->f_unbalance_cos[dv] += u->magnitude_kg_m * c;
        md->f_unbalance_cos[dw] += u->magnitude_kg_m * s;
        md->f_unbalance_sin[dv] -= u->magnitude_kg_m * s;
        md->f_unbalance_sin[dw] += u->magnitude_kg_m * c;
    }
    return TD_OK;
}

static td_status add_bearing(td_fe_model *md, const td_machine *m, size_t k, td_error *err)
{
    const td_bearing *b = &m->bearings[k];
    td_sparse_triplet *const *t = md->assembly->t;
    int32_t j[2] = {td_fe_model_journal_dof(md, k, 0), td_fe_model_journal_dof(md, k, 1)};
    int32_t p[2] = {td_fe_model_pedestal_dof(md, k, 0), td_fe_model_pedestal_dof(md, k, 1)};
    td_status st = TD_OK;
    /* Oil-film force on the journal: -Kb (u_j - u_p) - Cb (u_j' - u_p');
     * the reaction acts on the pedestal.  A film bearing (model = film)
     * gets no coefficients here: its force is the caller's nonlinear
     * callback, or the caller's linearisation added with td_fe_model_add_block. */
    for (int a = 0; a < 2 && st == TD_OK && !b->film; a++) {
        for (int c = 0; c < 2 && st == TD_OK; c++) {
            double kk = b->k_n_m[a][c], cc = b->c_n_s_m[a][c];
            st = td_sparse_triplet_add(t[TD_MODEL_K], j[a], j[c], kk, err);
            if (st == TD_OK)
                st = td_sparse_triplet_add(t[TD_MODEL_C], j[a], j[c], cc, err);
            if (p[0] >= 0 && st == TD_OK) {
                if ((st = td_sparse_triplet_add(t[TD_MODEL_K], j[a], p[c], -kk, err)) == TD_OK &&
                    (st = td_sparse_triplet_add(t[TD_MODEL_K], p[a], j[c], -kk, err)) == TD_OK &&
                    (st = td_sparse_triplet_add(t[TD_MODEL_K], p[a], p[c], kk, err)) == TD_OK &&
                    (st = td_sparse_triplet_add(t[TD_MODEL_C], j[a], p[c], -cc, err)) == TD_OK &&
                    (st = td_sparse_triplet_add(t[TD_MODEL_C], p[a], j[c], -cc, err)) == TD_OK)
                    st = td_sparse_triplet_add(t[TD_MODEL_C], p[a], p[c], cc, err);
            }
        }
    }
    if (p[0] >= 0) {
        for (int a = 0; a < 2 && st == TD_OK; a++) {
            if ((st = td_sparse_triplet_add(t[TD_MODEL_M], p[a], p[a], b->pedestal_mass_kg, err)) ==
                    TD_OK &&
                (st = td_sparse_triplet_add(t[TD_MODEL_K], p[a], p[a], b->pedestal_k_n_m[a], err)) ==
                    TD_OK)
                st = td_sparse_triplet_add(t[TD_MODEL_C], p[a], p[a], b->pedestal_c_n_s_m[a], err);
        }
        md->f_gravity_n[p[1]] -= b->pedestal_mass_kg * m->gravity_m_s2;
        md->pedestal_mass_kg += b->pedestal_mass_kg;
    }
    return st;
}

static td_status add_link(td_fe_model *md, const td_machine *m, td_error *err)
{
    const td_coupling *cp = &m->coupling;
    if (cp->kind != TD_COUPLING_LINK)
        return TD_OK;
    if (cp->driver >= m->nrotors || cp->driven >= m->nrotors || cp->driver == cp->driven)
        return td_error_set(err, TD_EINVAL,
                            "%s:%d: coupling %s must join two different rotors "
                            "(driver %zu, driven %zu, %zu rotors)",
                            src_name(m), cp->line, cp->name, cp->driver, cp->driven, m->nrotors);
    if (!(cp->link_lateral_n_m >= 0) || !(cp->link_angular_n_m_rad >= 0) ||
        !(cp->link_torsional_n_m_rad >= 0))
        return td_error_set(err, TD_EINVAL, "%s:%d: coupling %s link stiffnesses must be >= 0",
                            src_name(m), cp->line, cp->name);
    size_t last = md->rotors[cp->driver].nodes - 1;
    const double kd[TD_FE_NODE_DOFS] = {cp->link_lateral_n_m, cp->link_lateral_n_m,
                                        cp->link_torsional_n_m_rad, cp->link_angular_n_m_rad,
                                        cp->link_angular_n_m_rad};
    td_status st = TD_OK;
    for (int d = 0; d < TD_FE_NODE_DOFS && st == TD_OK; d++) {
        int32_t dofs[2] = {td_fe_model_node_dof(md, cp->driver, last, (td_fe_dir)d),
                           td_fe_model_node_dof(md, cp->driven, 0, (td_fe_dir)d)};
        const double blk[4] = {kd[d], -kd[d], -kd[d], kd[d]};
        st = td_sparse_triplet_add_block(md->assembly->t[TD_MODEL_K], dofs, dofs, 2, 2, blk, err);
    }
    return st;
}

static td_status check_bearing(const td_machine *m, size_t k, td_error *err)
{
    const td_bearing *b = &m->bearings[k];
    if (b->rotor >= m->nrotors)
        return td_error_set(err, TD_EINVAL, "%s:%d: bearing %s: rotor index %zu out of range "
                                            "(%zu rotors)",
                            src_name(m), b->line, b->name, b->rotor, m->nrotors);
    for (int a = 0; a < 2; a++)
        for (int c = 0; c < 2; c++)
            if (!isfinite(b->k_n_m[a][c]) || !isfinite(b->c_n_s_m[a][c]))
                return td_error_set(err, TD_EINVAL, "%s:%d: bearing %s coefficients must be "
                                                    "finite",
                                    src_name(m), b->line, b->name);
    if (!(b->pedestal_mass_kg >= 0) || !isfinite(b->pedestal_mass_kg))
        return td_error_set(err, TD_EINVAL,
                            "%s:%d: bearing %s pedestal_mass_kg must be >= 0 (got %g)",
                            src_name(m), b->line, b->name, b->pedestal_mass_kg);
    if (b->pedestal_mass_kg > 0)
        for (int a = 0; a < 2; a++)
            if (!(b->pedestal_k_n_m[a] >= 0) || !(b->pedestal_c_n_s_m[a] >= 0))
                return td_error_set(err, TD_EINVAL,
                                    "%s:%d: bearing %s pedestal stiffness and damping must be "
                                    ">= 0 (got k %g, c %g)",
                                    src_name(m), b->line, b->name, b->pedestal_k_n_m[a],
                                    b->pedestal_c_n_s_m[a]);
    return TD_OK;
}

/* Allocate the DOF map and vectors; place bearings. */
static td_status model_layout(td_fe_model *md, const td_machine *m, td_error *err)
{
    md->nrotors = m->nrotors;
    md->rotors = calloc(m->nrotors, sizeof *md->rotors);
    if (!md->rotors)
        return td_error_set(err, TD_ENOMEM, "model: out of memory for %zu rotors", m->nrotors);
    int64_t dof = 0;
    td_status st;
    for (size_t r = 0; r < m->nrotors; r++) {
        size_t nodes = 0;
        if ((st = check_rotor(m, r, &nodes, err)) != TD_OK)
            return st;
        md->rotors[r].first_dof = (int32_t)dof;
        md->rotors[r].nodes = nodes;
        md->rotors[r].node_x_m = calloc(nodes, sizeof(double));
        if (!md->rotors[r].node_x_m)
            return td_error_set(err, TD_ENOMEM, "model: out of memory for %zu nodes", nodes);
        dof += (int64_t)nodes * TD_FE_NODE_DOFS;
        if (dof > INT32_MAX / 4)
            return td_error_set(err, TD_ERANGE, "%s:%d: model too large (%lld DOFs)",
                                src_name(m), m->rotors[r].line, (long long)dof);
    }
    md->nbearings = m->nbearings;
    size_t nb = m->nbearings ? m->nbearings : 1;
    md->bearing_rotor = calloc(nb, sizeof(size_t));
    md->bearing_node = calloc(nb, sizeof(size_t));
    md->pedestal_dof = calloc(nb, sizeof(int32_t));
    if (!md->bearing_rotor || !md->bearing_node || !md->pedestal_dof)
        return td_error_set(err, TD_ENOMEM, "model: out of memory for bearings");
    for (size_t k = 0; k < m->nbearings; k++) {
        if ((st = check_bearing(m, k, err)) != TD_OK)
            return st;
        md->bearing_rotor[k] = m->bearings[k].rotor;
        md->pedestal_dof[k] = -1;
        if (m->bearings[k].pedestal_mass_kg > 0) {
            md->pedestal_dof[k] = (int32_t)dof;
            dof += 2;
        }
    }
    md->n_dof = (int32_t)dof;
    md->f_gravity_n = calloc((size_t)dof, sizeof(double));
    md->f_unbalance_cos = calloc((size_t)dof, sizeof(double));
    md->f_unbalance_sin = calloc((size_t)dof, sizeof(double));
    if (!md->f_gravity_n || !md->f_unbalance_cos || !md->f_unbalance_sin)
        return td_error_set(err, TD_ENOMEM, "model: out of memory for %lld DOFs",
                            (long long)dof);
    return TD_OK;
}

td_fe_model *td_fe_model_begin(const td_machine *m, td_error *err)
{
    if (!m || m->nrotors == 0 || !m->rotors) {
        td_error_set(err, TD_EINVAL, "%s: machine has no rotors", m ? src_name(m) : "machine");
        return NULL;
    }
    if (!isfinite(m->gravity_m_s2) || m->gravity_m_s2 < 0) {
        td_error_set(err, TD_EINVAL, "%s: gravity_m_s2 must be >= 0 (got %g)", src_name(m),
                     m->gravity_m_s2);
        return NULL;
    }
    td_fe_model *md = calloc(1, sizeof *md);
    if (!md) {
        td_error_set(err, TD_ENOMEM, "model: out of memory");
        return NULL;
    }
    td_status st = model_layout(md, m, err);
    if (st != TD_OK)
        goto fail;
    md->assembly = calloc(1, sizeof *md->assembly);
    if (!md->assembly) {
        td_error_set(err, TD_ENOMEM, "model: out of memory");
        goto fail;
    }
    /* A shaft element has 2 x 50 non-zeros per matrix pair of planes plus
     * torsion; 120 per element is a generous first guess. */
    size_t cap = (size_t)md->n_dof / TD_FE_NODE_DOFS * 120 + 64;
    for (int k = 0; k < 4; k++)
        if (!(md->assembly->t[k] = td_sparse_triplet_alloc(md->n_dof, md->n_dof, cap, err)))
            goto fail;
    for (size_t r = 0; r < m->nrotors; r++)
        if ((st = add_shafts(md, m, r, err)) != TD_OK)
            goto fail;
    for (size_t k = 0; k < m->nbearings; k++) {
        size_t node;
        if ((st = locate(md, m, m->bearings[k].rotor, m->bearings[k].position_m,
                         m->bearings[k].line, "bearing", &node, err)) != TD_OK)
            goto fail;
        md->bearing_node[k] = node;
        if ((st = add_bearing(md, m, k, err)) != TD_OK)
            goto fail;
    }
    for (size_t r = 0; r < m->nrotors; r++)
        if ((st = add_disks_unbalance(md, m, r, err)) != TD_OK)
            goto fail;
    if ((st = add_link(md, m, err)) != TD_OK)
        goto fail;
    return md;
fail:
    td_fe_model_free(md);
    return NULL;
}

td_status td_fe_model_finish(td_fe_model *md, td_error *err)
{
    td_status st = open_check(md, err);
    if (st != TD_OK)
        return st;
    td_sparse_csc **out[4] = {&md->M, &md->K, &md->C, &md->G};
    for (int k = 0; k < 4; k++) {
        *out[k] = td_sparse_csc_from_triplet(md->assembly->t[k], err);
        if (!*out[k]) {
            for (int q = 0; q < k; q++) {
                td_sparse_csc_free(*out[q]);
                *out[q] = NULL;
            }
            return err && err->code != TD_OK ? err->code : TD_ENOMEM;
        }
    }
    model_free_assembly(md);
    return TD_OK;
}

td_fe_model *td_fe_model_build(const td_machine *m, td_error *err)
{
    td_fe_model *md = td_fe_model_begin(m, err);
    if (!md)
        return NULL;
    if (td_fe_model_finish(md, err) != TD_OK) {
        td_fe_model_free(md);
        return NULL;
    }
    return md;
}
