/*
 * Damped modes of the rotor model: dense (LAPACK dgeev on the first-order
 * state matrix) or sparse (ARPACK shift-invert, arpack.c), whirl and kind
 * of each mode, Campbell diagram and critical speeds.
 *
 * Dense: M is factored (Cholesky) and M^-1 K, M^-1 C and M^-1 G are formed
 * at the first dense solve, so a solve at a new speed only rebuilds
 *     A = [ 0  I ; -M^-1 K  -(M^-1 C + Omega M^-1 G) ]
 * and runs dgeev in workspaces sized once.
 */
#include <complex.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "modal/modal_internal.h"
#include "turbodiag/modal.h"
#include "turbodiag/units.h"

/* A mode is torsional when more than half of its kinetic energy sits in the
 * alpha DOFs: torsion and bending are uncoupled in the linear model, so
 * real modes have shares near 0 or 1 and the split point is not critical. */
#define TORSIONAL_SHARE_MIN 0.5
/* The sparse solver's disk around its shift must reach this factor beyond
 * the |lambda - sigma| of the last mode returned: a mode of lower frequency
 * outside it would have |Re lambda| > sqrt(1.5^2 - 1) Im lambda, a damping
 * ratio above 0.74, which no longer rings as a resonance. */
#define SPARSE_RADIUS_MARGIN 1.5
/* Roots asked of ARPACK beyond two per wanted mode at the first try: room
 * for the rigid-body roots near zero (five per free rotor) and the
 * overdamped real ones; more are asked when the disk falls short. */
#define SPARSE_EXTRA_ROOTS 12
/* A sparse request for more than this fraction of all 2n roots goes to the
 * dense solver, which returns them all at a cost Arnoldi cannot beat. */
#define SPARSE_MAX_FRACTION 0.25
/* Shifts tried when K + sigma D + sigma^2 M is singular at the first:
 * -1, -e, -e^2 rad/s; a real root on each of them in turn would be a
 * coincidence the error message then names. */
#define SPARSE_SHIFT_TRIES 3
#define SPARSE_SHIFT_STEP 2.718281828459045
/* A node takes part in the whirl classification when its orbit size
 * |v|^2 + |w|^2 is at least this fraction of the largest one: nodes at rest
 * (at a nodal point of the shape, or held by a stiff bearing) have orbits
 * that are rounding noise with a random sense.  On ROSS's reference rotor
 * the disk node of its second mode is such a node, and ROSS still calls
 * that mode forward or backward. */
#define WHIRL_NODE_FRACTION 1e-3


double td_modal_log_dec(double z)
{
    if (!(fabs(z) < 1.0))
        return NAN;
    return 2.0 * TD_PI * z / sqrt(1.0 - z * z);
}

int td_modal_unstable(const td_modal_mode *m)
{
    return m->damping_ratio < -TD_MODAL_NEUTRAL_ZETA;
}

const char *td_modal_method_name(td_modal_method m)
{
    switch (m) {
    case TD_MODAL_DENSE: return "dense";
    case TD_MODAL_SPARSE: return "sparse";
    case TD_MODAL_AUTO: return "auto";
    }
    return "auto";
}

void td_modal_free(td_modal *w)
{
    if (!w)
        return;
    td_sparse_csc_free(w->Msp);
    td_sparse_csc_free(w->Ksp);
    td_sparse_csc_free(w->Csp);
    td_sparse_csc_free(w->Gsp);
    free(w->M);
    free(w->K);
    free(w->C);
    free(w->G);
    free(w->minv_k);
    free(w->minv_c);
    free(w->minv_g);
    free(w->a);
    free(w->vr);
    free(w->wr);
    free(w->wi);
    free(w->work);
    free(w->order);
    td_modal_arpack_free(w->ar);
    free(w->sp_lre);
    free(w->sp_lim);
    free(w->sp_xre);
    free(w->sp_xim);
    free(w->sp_order);
    free(w->sh_re);
    free(w->sh_im);
    free(w->lam_re);
    free(w->lam_im);
    free(w->is_alpha);
    free(w->node_v);
    free(w->node_w);
    free(w->fc);
    free(w->fs);
    free(w->z);
    free(w->zb);
    free(w->ipiv);
    free(w->tmp);
    free(w->tmp2);
    free(w);
}

int td_modal_n_dof(const td_modal *w)
{
    return w ? w->n : 0;
}

td_modal_method td_modal_method_of(const td_modal *w)
{
    return w ? w->method : TD_MODAL_AUTO;
}

td_modal_method td_modal_last_method(const td_modal *w)
{
    return w ? w->last_method : TD_MODAL_AUTO;
}

static td_status dense_from(const td_sparse_csc *a, int n, double **out, td_error *err)
{
    if (!a || a->n_rows != n || a->n_cols != n)
        return td_error_set(err, TD_EUSAGE, "modal: model matrices missing or not %d x %d "
                                            "(call td_fe_model_finish first)",
                            n, n);
    *out = calloc((size_t)n * (size_t)n, sizeof(double));
    if (!*out)
        return td_error_set(err, TD_ENOMEM, "modal: out of memory for a %d x %d matrix", n, n);
    td_sparse_csc_to_dense(a, *out);
    return TD_OK;
}

td_modal *td_modal_alloc(const td_fe_model *md, td_error *err)
{
    return td_modal_alloc_method(md, TD_MODAL_AUTO, err);
}

td_modal *td_modal_alloc_method(const td_fe_model *md, td_modal_method method, td_error *err)
{
    if (!md || md->n_dof < 1) {
        td_error_set(err, TD_EUSAGE, "modal: model is NULL or empty");
        return NULL;
    }
    td_modal *w = calloc(1, sizeof *w);
    if (!w) {
        td_error_set(err, TD_ENOMEM, "modal: out of memory");
        return NULL;
    }
    const int n = md->n_dof;
    const size_t nn = (size_t)n * (size_t)n;
    w->n = n;
    w->lapack = td_modal_lapack_load(err);
    if (w->lapack == NULL)
        goto fail;
    w->method_auto = method == TD_MODAL_AUTO;
    if (method == TD_MODAL_AUTO)
        method = n > TD_MODAL_DENSE_MAX_DOF ? TD_MODAL_SPARSE : TD_MODAL_DENSE;
    w->method = w->last_method = method;
    if (dense_from(md->M, n, &w->M, err) != TD_OK || dense_from(md->K, n, &w->K, err) != TD_OK ||
        dense_from(md->C, n, &w->C, err) != TD_OK || dense_from(md->G, n, &w->G, err) != TD_OK)
        goto fail;
    w->Msp = td_sparse_csc_copy(md->M, err);
    w->Ksp = td_sparse_csc_copy(md->K, err);
    w->Csp = td_sparse_csc_copy(md->C, err);
    w->Gsp = td_sparse_csc_copy(md->G, err);
    if (!w->Msp || !w->Ksp || !w->Csp || !w->Gsp)
        goto fail;
    w->is_alpha = calloc((size_t)n, 1);
    w->fc = malloc((size_t)n * sizeof(double));
    w->fs = malloc((size_t)n * sizeof(double));
    w->z = malloc(nn * sizeof(double complex));
    w->zb = malloc((size_t)n * sizeof(double complex));
    w->ipiv = malloc((size_t)n * sizeof(lapack_int));
    w->tmp = malloc(2 * (size_t)n * sizeof(double));
    w->tmp2 = malloc(2 * (size_t)n * sizeof(double));
    size_t nodes = 0;
    for (size_t r = 0; r < md->nrotors; r++)
        nodes += md->rotors[r].nodes;
    w->nnodes = nodes;
    w->node_v = malloc((nodes ? nodes : 1) * sizeof(int));
    w->node_w = malloc((nodes ? nodes : 1) * sizeof(int));
    if (!w->is_alpha || !w->fc || !w->fs || !w->z || !w->zb || !w->ipiv || !w->tmp ||
        !w->tmp2 || !w->node_v || !w->node_w) {
        td_error_set(err, TD_ENOMEM, "modal: out of memory for %d DOFs", n);
        goto fail;
    }
    size_t k = 0;
    for (size_t r = 0; r < md->nrotors; r++)
        for (size_t i = 0; i < md->rotors[r].nodes; i++, k++) {
            w->node_v[k] = td_fe_model_node_dof(md, r, i, TD_FE_V);
            w->node_w[k] = td_fe_model_node_dof(md, r, i, TD_FE_W);
            w->is_alpha[td_fe_model_node_dof(md, r, i, TD_FE_ALPHA)] = 1;
        }
    memcpy(w->fc, md->f_unbalance_cos, (size_t)n * sizeof(double));
    memcpy(w->fs, md->f_unbalance_sin, (size_t)n * sizeof(double));

    /* M must be positive definite for either method (every DOF needs mass
     * or inertia): checked here once by its Cholesky factor, which the
     * dense path keeps. */
    double *chol = malloc(nn * sizeof(double));
    if (!chol) {
        td_error_set(err, TD_ENOMEM, "modal: out of memory for %d DOFs", n);
        goto fail;
    }
    memcpy(chol, w->M, nn * sizeof(double));
    lapack_int info = w->lapack->dpotrf_work(LAPACK_COL_MAJOR, 'L', n, chol, n);
    free(chol);
    if (info != 0) {
        td_error_set(err, TD_ESINGULAR,
                     "modal: mass matrix is not positive definite (Cholesky pivot %d); "
                     "every DOF needs mass or inertia",
                     (int)info);
        goto fail;
    }
    return w;
fail:
    td_modal_free(w);
    return NULL;
}

/* The dense eigen workspace, made on first use. */
static td_status dense_prepare(td_modal *w, td_error *err)
{
    if (w->dense_ready)
        return TD_OK;
    const int n = w->n, s = 2 * n;
    const size_t nn = (size_t)n * (size_t)n, ss = (size_t)s * (size_t)s;
    w->minv_k = malloc(nn * sizeof(double));
    w->minv_c = malloc(nn * sizeof(double));
    w->minv_g = malloc(nn * sizeof(double));
    w->a = malloc(ss * sizeof(double));
    w->vr = malloc(ss * sizeof(double));
    w->wr = malloc((size_t)s * sizeof(double));
    w->wi = malloc((size_t)s * sizeof(double));
    w->order = malloc((size_t)s * sizeof *w->order);
    if (!w->minv_k || !w->minv_c || !w->minv_g || !w->a || !w->vr || !w->wr || !w->wi ||
        !w->order)
        return td_error_set(err, TD_ENOMEM, "modal: out of memory for the dense %d-state "
                                            "eigenproblem",
                            s);
    /* Cholesky of M (into a), then M^-1 K, M^-1 C, M^-1 G. */
    memcpy(w->a, w->M, nn * sizeof(double));
    lapack_int info = w->lapack->dpotrf_work(LAPACK_COL_MAJOR, 'L', n, w->a, n);
    if (info != 0)
        return td_error_set(err, TD_ESINGULAR,
                            "modal: mass matrix is not positive definite (Cholesky pivot %d)",
                            (int)info);
    memcpy(w->minv_k, w->K, nn * sizeof(double));
    memcpy(w->minv_c, w->C, nn * sizeof(double));
    memcpy(w->minv_g, w->G, nn * sizeof(double));
    if (w->lapack->dpotrs_work(LAPACK_COL_MAJOR, 'L', n, n, w->a, n, w->minv_k, n) != 0 ||
        w->lapack->dpotrs_work(LAPACK_COL_MAJOR, 'L', n, n, w->a, n, w->minv_c, n) != 0 ||
        w->lapack->dpotrs_work(LAPACK_COL_MAJOR, 'L', n, n, w->a, n, w->minv_g, n) != 0)
        return td_error_set(err, TD_EINTERNAL, "modal: dpotrs failed");
    /* Workspace query for dgeev. */
    double q = 0;
    info = w->lapack->dgeev_work(LAPACK_COL_MAJOR, 'N', 'V', s, w->a, s, w->wr, w->wi, NULL, 1,
                              w->vr, s, &q, -1);
    if (info != 0 || !(q >= 1))
        return td_error_set(err, TD_EINTERNAL, "modal: dgeev workspace query failed (%d)",
                            (int)info);
    w->lwork = (int)q;
    w->work = malloc((size_t)w->lwork * sizeof(double));
    if (!w->work)
        return td_error_set(err, TD_ENOMEM, "modal: out of memory for the eigen workspace");
    w->dense_ready = 1;
    return TD_OK;
}

/* Room for k modes of the last solve. */
static td_status shapes_reserve(td_modal *w, size_t k, td_error *err)
{
    if (k <= w->sh_cap)
        return TD_OK;
    const size_t n = (size_t)w->n;
    double *re = realloc(w->sh_re, n * k * sizeof(double));
    if (re)
        w->sh_re = re;
    double *im = realloc(w->sh_im, n * k * sizeof(double));
    if (im)
        w->sh_im = im;
    double *lr = realloc(w->lam_re, k * sizeof(double));
    if (lr)
        w->lam_re = lr;
    double *li = realloc(w->lam_im, k * sizeof(double));
    if (li)
        w->lam_im = li;
    if (!re || !im || !lr || !li)
        return td_error_set(err, TD_ENOMEM, "modal: out of memory for %zu mode shapes", k);
    w->sh_cap = k;
    return TD_OK;
}

/* Sort helper: kept roots by Im lambda ascending. */
static int by_imag(const void *a, const void *b)
{
    double x = ((const td_modal_root *)a)->imag, y = ((const td_modal_root *)b)->imag;
    return (x > y) - (x < y);
}

/* Whirl of one mode on the shaft nodes, the way ROSS classifies it: at each
 * node the orbit of q = Re(X e^{i w t}) splits into a forward circle of
 * radius |V + i W| / 2 and a backward one of radius |V - i W| / 2, and
 * kappa = (r_f - r_b) / (r_f + r_b) is the signed ratio of the orbit's minor
 * to its major axis (> 0: the orbit turns from +y toward +z, with the
 * spin).  ROSS calls a mode forward when every node has kappa >= -tol,
 * backward when every node has kappa <= tol, mixed otherwise.  Here each
 * node that moves (WHIRL_NODE_FRACTION) and is not planar votes with its
 * orbit size |V|^2 + |W|^2 as weight: the forward share is the forward
 * weight over the total, and the mode is forward (backward) when the
 * weight whirling the other way is below the same noise fraction.  A mode
 * mixed only at nodes that barely move thus reads as nearly all forward,
 * and the share says how mixed a mixed mode is. */
static void classify_whirl(const td_modal *w, const double *re, const double *im, td_modal_mode *md)
{
    const double tol = TD_MODAL_WHIRL_PLANAR_KAPPA;
    double wf = 0, wb = 0, amax = 0;
    for (size_t k = 0; k < w->nnodes; k++) {
        double vr = re[w->node_v[k]], vi = im[w->node_v[k]];
        double wr = re[w->node_w[k]], wi = im[w->node_w[k]];
        amax = fmax(amax, vr * vr + vi * vi + wr * wr + wi * wi);
    }
    for (size_t k = 0; k < w->nnodes; k++) {
        double vr = re[w->node_v[k]], vi = im[w->node_v[k]];
        double wr = re[w->node_w[k]], wi = im[w->node_w[k]];
        /* V + i W and V - i W. */
        double rf = 0.5 * hypot(vr - wi, vi + wr), rb = 0.5 * hypot(vr + wi, vi - wr);
        double a = vr * vr + vi * vi + wr * wr + wi * wi;
        if (!(rf + rb > 0) || a < WHIRL_NODE_FRACTION * amax)
            continue;
        double kappa = (rf - rb) / (rf + rb);
        if (kappa > tol)
            wf += a;
        else if (kappa < -tol)
            wb += a;
    }
    md->forward_share = wf + wb > 0 ? wf / (wf + wb) : NAN;
    /* Unanimity as ROSS has it, up to the same noise floor on the weight
     * that whirls the other way as on the nodes themselves. */
    md->whirl = !(wf + wb > 0)                         ? TD_WHIRL_MIXED
                : wb <= WHIRL_NODE_FRACTION * (wf + wb) ? TD_WHIRL_FORWARD
                : wf <= WHIRL_NODE_FRACTION * (wf + wb) ? TD_WHIRL_BACKWARD
                                                        : TD_WHIRL_MIXED;
}

static void classify(td_modal *w, const double *re, const double *im, td_modal_mode *md)
{
    const int n = w->n;
    classify_whirl(w, re, im, md);
    /* Kinetic energy split: Re(conj(q_j) (M q)_j) summed over alpha DOFs. */
    double *mr = w->tmp, *mi = w->tmp + n;
    td_sparse_csc_matvec(w->Msp, re, mr);
    td_sparse_csc_matvec(w->Msp, im, mi);
    double et = 0, ea = 0;
    for (int i = 0; i < n; i++) {
        double e = re[i] * mr[i] + im[i] * mi[i];
        et += e;
        if (w->is_alpha[i])
            ea += e;
    }
    md->torsional_share = et > 0 ? ea / et : 0;
    md->kind = md->torsional_share > TORSIONAL_SHARE_MIN ? TD_MODE_TORSIONAL : TD_MODE_LATERAL;
    if (md->kind == TD_MODE_TORSIONAL) {
        /* What lateral motion a torsional mode shows is rounding noise. */
        md->whirl = TD_WHIRL_NONE;
        md->forward_share = NAN;
    }
}

/* Normalise a shape so that its largest |q_j| is 1 and real. */
static void normalise(double *re, double *im, int n)
{
    double best = -1;
    int bi = 0;
    for (int i = 0; i < n; i++) {
        double a = re[i] * re[i] + im[i] * im[i];
        if (a > best) {
            best = a;
            bi = i;
        }
    }
    if (best > 0) {
        double complex sc = conj(re[bi] + I * im[bi]) / best;
        for (int i = 0; i < n; i++) {
            double complex z = (re[i] + I * im[i]) * sc;
            re[i] = creal(z);
            im[i] = cimag(z);
        }
        im[bi] = 0.0;
    }
}

static void fill_mode(td_modal *w, size_t k, td_modal_mode *m)
{
    double lr = w->lam_re[k], li = w->lam_im[k], mag = hypot(lr, li);
    m->eig_re_1_s = lr;
    m->eig_im_rad_s = li;
    m->freq_hz = li / (2 * TD_PI);
    m->undamped_hz = mag / (2 * TD_PI);
    m->damping_ratio = -lr / mag;
    m->log_dec = td_modal_log_dec(m->damping_ratio);
    const size_t n = (size_t)w->n;
    classify(w, w->sh_re + k * n, w->sh_im + k * n, m);
}

static td_status solve_dense(td_modal *w, double speed_rad_s, size_t max_modes, size_t *out,
                             td_error *err)
{
    td_status st = dense_prepare(w, err);
    if (st != TD_OK)
        return st;
    const int n = w->n, s = 2 * n;
    /* Column-major A: columns 0..n-1 hold [0; -M^-1 K], n..2n-1 [I; -D]. */
    for (int j = 0; j < n; j++) {
        double *col = w->a + (size_t)j * (size_t)s;
        const double *kc = w->minv_k + (size_t)j * (size_t)n;
        for (int i = 0; i < n; i++) {
            col[i] = 0;
            col[n + i] = -kc[i];
        }
        double *col2 = w->a + (size_t)(n + j) * (size_t)s;
        const double *cc = w->minv_c + (size_t)j * (size_t)n;
        const double *gc = w->minv_g + (size_t)j * (size_t)n;
        for (int i = 0; i < n; i++) {
            col2[i] = i == j ? 1.0 : 0.0;
            col2[n + i] = -(cc[i] + speed_rad_s * gc[i]);
        }
    }
    lapack_int info = w->lapack->dgeev_work(LAPACK_COL_MAJOR, 'N', 'V', s, w->a, s, w->wr, w->wi,
                                         NULL, 1, w->vr, s, w->work, w->lwork);
    if (info != 0)
        return td_error_set(err, TD_ENOTCONV,
                            "modal: eigenvalue iteration did not converge at %g rad/s (dgeev %d)",
                            speed_rad_s, (int)info);
    int cnt = 0;
    for (int j = 0; j < s; j++) {
        /* dgeev stores a conjugate pair as columns j (re) and j+1 (im) of
         * VR, with wi[j] > 0; the partner j+1 is skipped. */
        if (w->wi[j] > 0 && hypot(w->wr[j], w->wi[j]) >= TD_MODAL_RIGID_RAD_S) {
            w->order[cnt].imag = w->wi[j];
            w->order[cnt].col = j;
            cnt++;
        }
    }
    qsort(w->order, (size_t)cnt, sizeof *w->order, by_imag);
    size_t k_out = (size_t)cnt < max_modes ? (size_t)cnt : max_modes;
    st = shapes_reserve(w, k_out ? k_out : 1, err);
    if (st != TD_OK)
        return st;
    for (size_t k = 0; k < k_out; k++) {
        int j = w->order[k].col;
        const double *re = w->vr + (size_t)j * (size_t)s, *im = re + s;
        memcpy(w->sh_re + k * (size_t)n, re, (size_t)n * sizeof(double));
        memcpy(w->sh_im + k * (size_t)n, im, (size_t)n * sizeof(double));
        w->lam_re[k] = w->wr[j];
        w->lam_im[k] = w->wi[j];
    }
    *out = k_out;
    w->last_method = TD_MODAL_DENSE;
    return TD_OK;
}

static td_status sparse_reserve(td_modal *w, size_t k, td_error *err)
{
    if (k <= w->sp_cap)
        return TD_OK;
    const size_t n = (size_t)w->n;
    free(w->sp_lre);
    free(w->sp_lim);
    free(w->sp_xre);
    free(w->sp_xim);
    free(w->sp_order);
    w->sp_lre = malloc(k * sizeof(double));
    w->sp_lim = malloc(k * sizeof(double));
    w->sp_xre = malloc(n * k * sizeof(double));
    w->sp_xim = malloc(n * k * sizeof(double));
    w->sp_order = malloc(k * sizeof *w->sp_order);
    if (!w->sp_lre || !w->sp_lim || !w->sp_xre || !w->sp_xim || !w->sp_order) {
        w->sp_cap = 0;
        return td_error_set(err, TD_ENOMEM, "modal (sparse): out of memory for %zu vectors", k);
    }
    w->sp_cap = k;
    return TD_OK;
}

static td_status solve_sparse(td_modal *w, double speed_rad_s, size_t max_modes, size_t *out,
                              int *use_dense, td_error *err)
{
    const int n = w->n, s = 2 * n;
    const double limit = SPARSE_MAX_FRACTION * (double)s;
    *use_dense = 0;
    if (w->ar == NULL) {
        w->ar = td_modal_arpack_alloc(w->Msp, w->Ksp, w->Csp, w->Gsp, err);
        if (w->ar == NULL)
            return err != NULL ? err->code : TD_ENOMEM;
    }
    /* The shift: just below zero on the real axis, where K + sigma D +
     * sigma^2 M is regular even for a free rotor (K singular), and the
     * roots nearest it are the lowest modes and the rigid-body roots. */
    double sigma = -TD_MODAL_RIGID_RAD_S;
    int shifts_left = SPARSE_SHIFT_TRIES - 1;
    double nev_d = 2.0 * (double)max_modes + SPARSE_EXTRA_ROOTS;
    for (;;) {
        if (nev_d > (double)(s - 2) || (w->method_auto && nev_d > limit)) {
            *use_dense = 1;
            return TD_OK;
        }
        int nev = (int)nev_d;
        td_status st = sparse_reserve(w, (size_t)nev + 1, err);
        int nc = 0;
        if (st == TD_OK)
            st = td_modal_arpack_solve(w->ar, speed_rad_s, sigma, nev, w->sp_lre, w->sp_lim,
                                       w->sp_xre, w->sp_xim, &nc, err);
        if (st == TD_ESINGULAR && shifts_left-- > 0) {
            /* A real root sits on the shift (an overdamped motion at
             * exactly -sigma): move the shift further out. */
            sigma *= SPARSE_SHIFT_STEP;
            continue;
        }
        if (st != TD_OK)
            return st;
        /* Every root with |s - sigma| below the largest found lies in the
         * disk ARPACK has covered (it returns the nev nearest). */
        double radius = 0;
        int cnt = 0;
        for (int j = 0; j < nc; j++) {
            double lr = w->sp_lre[j], li = w->sp_lim[j];
            if (!isfinite(lr) || !isfinite(li))
                continue;
            double d = hypot(lr - sigma, li);
            if (d > radius)
                radius = d;
            if (li > 0 && hypot(lr, li) >= TD_MODAL_RIGID_RAD_S) {
                w->sp_order[cnt].imag = li;
                w->sp_order[cnt].col = j;
                cnt++;
            }
        }
        qsort(w->sp_order, (size_t)cnt, sizeof *w->sp_order, by_imag);
        size_t k_out = (size_t)cnt < max_modes ? (size_t)cnt : max_modes;
        int complete = 0;
        if (nc >= nev && k_out == max_modes && k_out > 0) {
            int j = w->sp_order[k_out - 1].col;
            double d = hypot(w->sp_lre[j] - sigma, w->sp_lim[j]);
            complete = SPARSE_RADIUS_MARGIN * d <= radius;
        }
        if (!complete) {
            nev_d = 1.5 * nev_d + 2;
            continue;
        }
        st = shapes_reserve(w, k_out, err);
        if (st != TD_OK)
            return st;
        for (size_t k = 0; k < k_out; k++) {
            int j = w->sp_order[k].col;
            memcpy(w->sh_re + k * (size_t)n, w->sp_xre + (size_t)j * (size_t)n,
                   (size_t)n * sizeof(double));
            memcpy(w->sh_im + k * (size_t)n, w->sp_xim + (size_t)j * (size_t)n,
                   (size_t)n * sizeof(double));
            w->lam_re[k] = w->sp_lre[j];
            w->lam_im[k] = w->sp_lim[j];
        }
        *out = k_out;
        w->last_method = TD_MODAL_SPARSE;
        return TD_OK;
    }
}

td_status td_modal_solve(td_modal *w, double speed_rad_s, td_modal_mode *modes, size_t max_modes,
                         size_t *n_modes, td_error *err)
{
    if (n_modes)
        *n_modes = 0;
    if (!w || (!modes && max_modes > 0))
        return td_error_set(err, TD_EUSAGE, "modal: NULL workspace or mode array");
    if (!isfinite(speed_rad_s))
        return td_error_set(err, TD_EINVAL, "modal: speed_rad_s must be finite (got %g)",
                            speed_rad_s);
    w->nmodes = 0;
    size_t out = 0;
    td_status st = TD_OK;
    int use_dense = w->method == TD_MODAL_DENSE;
    if (!use_dense && max_modes > 0)
        st = solve_sparse(w, speed_rad_s, max_modes, &out, &use_dense, err);
    if (st == TD_OK && use_dense)
        st = solve_dense(w, speed_rad_s, max_modes, &out, err);
    if (st != TD_OK)
        return st;
    for (size_t k = 0; k < out; k++) {
        normalise(w->sh_re + k * (size_t)w->n, w->sh_im + k * (size_t)w->n, w->n);
        fill_mode(w, k, &modes[k]);
    }
    w->nmodes = out;
    if (n_modes)
        *n_modes = out;
    return TD_OK;
}

td_status td_modal_shape(const td_modal *w, size_t k, double *re, double *im, td_error *err)
{
    if (!w || !re || !im)
        return td_error_set(err, TD_EUSAGE, "modal: NULL argument to td_modal_shape");
    if (k >= w->nmodes)
        return td_error_set(err, TD_ERANGE, "modal: mode %zu requested, the last solve found %zu",
                            k, w->nmodes);
    const size_t n = (size_t)w->n;
    memcpy(re, w->sh_re + k * n, n * sizeof(double));
    memcpy(im, w->sh_im + k * n, n * sizeof(double));
    return TD_OK;
}

td_status td_modal_campbell_run(td_modal *w, const double speeds_rad_s[], size_t nspeeds,
                            size_t nmodes, td_modal_mode *table, size_t counts[], td_error *err)
{
    if (!w || !speeds_rad_s || !table || !counts || nmodes == 0)
        return td_error_set(err, TD_EUSAGE, "modal: NULL argument or nmodes == 0 for Campbell");
    for (size_t i = 0; i < nspeeds; i++) {
        td_status st = td_modal_solve(w, speeds_rad_s[i], table + i * nmodes, nmodes,
                                      &counts[i], err);
        if (st != TD_OK) {
            td_error_prefix(err, "Campbell speed %zu: ", i);
            return st;
        }
    }
    return TD_OK;
}

/* k-th forward lateral mode of one Campbell row, or NULL. */
static const td_modal_mode *kth_forward(const td_modal_mode *row, size_t count, size_t k)
{
    for (size_t i = 0; i < count; i++)
        if (row[i].whirl == TD_WHIRL_FORWARD && row[i].kind == TD_MODE_LATERAL && k-- == 0)
            return &row[i];
    return NULL;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

size_t td_modal_critical_speeds(const double speeds_rad_s[], size_t nspeeds, size_t nmodes,
                                const td_modal_mode *table, const size_t counts[], double harmonic,
                                double *crit_rad_s, size_t max_out)
{
    size_t found = 0;
    if (!speeds_rad_s || !table || !counts || nspeeds < 2)
        return 0;
    for (size_t k = 0; k < nmodes; k++) {
        for (size_t i = 0; i + 1 < nspeeds; i++) {
            const td_modal_mode *a = kth_forward(table + i * nmodes, counts[i], k);
            const td_modal_mode *b = kth_forward(table + (i + 1) * nmodes, counts[i + 1], k);
            if (!a || !b)
                continue;
            double s0 = speeds_rad_s[i], s1 = speeds_rad_s[i + 1];
            double g0 = a->freq_hz - harmonic * s0 / (2 * TD_PI);
            double g1 = b->freq_hz - harmonic * s1 / (2 * TD_PI);
            /* A sign change, counted once when the crossing sits on a grid
             * speed (g1 == 0 belongs to this interval, g0 == 0 to the last). */
            if ((g0 > 0 && g1 <= 0) || (g0 < 0 && g1 >= 0)) {
                double x = s0 + (s1 - s0) * g0 / (g0 - g1);
                if (found < max_out && crit_rad_s)
                    crit_rad_s[found] = x;
                found++;
            }
        }
    }
    size_t out = found < max_out ? found : max_out;
    if (crit_rad_s && out > 1)
        qsort(crit_rad_s, out, sizeof(double), cmp_double);
    return out;
}
