/*
 * Newmark-beta time integration with Newton-Raphson iteration (paper,
 * section 4, eq. 10-14), see turbodiag/newmark.h.
 *
 * The unknown of each step is q at t + dt.  With dq = q_{n+1} - q_n the
 * Newmark relations give
 *     q''_{n+1} = c0 dq - c2 q'_n - c3 q''_n
 *     q'_{n+1}  = c1 dq - c4 q'_n - c5 q''_n
 * (coefficients below; for beta = 1/4, gamma = 1/2 these are eq. 13 and
 * q'_{n+1} = 2/dt dq - q'_n), and Newton drives the residual of eq. (10) at
 * t + dt,  R = P + F - M q'' - D q' - K q,  to zero with the tangent
 *     Keff = c0 M + c1 (D - dF/dq') + K - dF/dq.
 * The paper's eq. (14) is this update for the default beta and gamma (its
 * printed right-hand side drops the -K q term; the residual here keeps it).
 */
#include "turbodiag/newmark.h"
#include "core/kernel.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Average-acceleration (trapezoidal) Newmark: unconditionally stable and,
 * for linear undamped systems, energy conserving. */
#define DEFAULT_BETA 0.25
#define DEFAULT_GAMMA 0.5
/* Relative residual at which Newton stops: eight digits of force balance,
 * far below modelling errors but well above round-off of the solves. */
#define DEFAULT_NEWTON_TOL 1e-8
/* A well-posed step with a good Jacobian converges in a handful of
 * iterations; twenty leaves room for strong nonlinearity before giving up. */
#define DEFAULT_MAX_ITER 20
/* Divergence limit on |q_i|, see the header. */
#define DEFAULT_Q_LIMIT 1e3
/* Backtracking of the low-rank Newton: the smallest step fraction tried
 * (eight halvings) before a non-decreasing full step is accepted. */
#define LOWRANK_MIN_LAMBDA (1.0 / 256.0)

struct td_newmark {
    int32_t n;
    td_newmark_config cfg;
    const td_sparse_csc *M, *D, *K;          /* borrowed                           */
    td_sparse_csc *Mt, *Dt;                  /* transposes, for the per-step RHS   */
    /* M^T and D^T on the union of their patterns (NULL without D), so that
     * the per-step right-hand side M w1 + D w2 is one pass over one index
     * array instead of two. */
    td_sparse_csc *MDt_m, *MDt_d;
    /* The same values by groups of consecutive columns with the same rows
     * (the DOFs of a beam node), interleaved so that the right-hand side
     * reads each row index and each w1, w2 pair once per group: group g
     * has the columns gcol[g] .. gcol[g + 1] - 1 and the rows of its first
     * column in MDt_m; for each of its rows, the pairs (M^T, D^T) of its w
     * columns, from 2 MDt_m->Ap[gcol[g]] in mdg (see group_md()).  w12
     * (size 2 n) holds the pairs (w1, w2) of linear_rhs(), so that a row's
     * pair is one load and each entry one paired multiply and add. */
    int32_t ng;
    int32_t *gcol;
    double *mdg;
    double *w12;
    int md_pairs;                     /* two columns per four-lane vector
                                       * (td_kernel_wide_registers())      */
    double c0, c1, c2, c3, c4, c5;    /* Newmark coefficients, see top      */
    td_sparse_csc *keff;                     /* union pattern of M, D, K, J        */
    double *kbase;                    /* c0 M + c1 D + K on keff's pattern  */
    int32_t nj;                       /* stored entries of jac_pattern      */
    int32_t *jmap;                    /* jac entry k -> index in keff->Ax   */
    double *jq, *jqd;                 /* Jacobian values of this iterate    */
    double *jq_f, *jqd_f;             /* Jacobian values Keff was built on  */
    int keff_valid;                   /* lu holds Keff for jq_f, jqd_f      */
    td_sparse_lu *lu;                      /* Keff                               */
    td_sparse_lu *mlu;                     /* M, for the initial acceleration    */
    double *q, *v, *a;                /* state at t                         */
    double *qt, *vt, *at;             /* trial state at t + dt              */
    double *P, *F, *R, *w;            /* load, force, residual, scratch     */
    double t0, t;
    int state_set;
    long steps, total_iter, total_fact;
    int32_t diverged_dof;             /* DOF that blew up, -1 while none     */
    int last_iter;
    double last_res;
    /* Low-rank nonlinear block (cfg.block_n > 0), see the header. */
    int32_t nb;                       /* block size, 0 when off             */
    int32_t *bd;                      /* size nb, the block's DOFs          */
    int32_t *bpos;                    /* size n, block index of a DOF, -2 - a
                                       * for the partner of entry a, or -1 */
    int32_t *bp;                      /* size nb, partner DOF of an entry or -1 */
    double *bw;                       /* size nb, |column|^2 of B: 1 or 2   */
    int32_t njb;                      /* jac entries read (d x d ones)      */
    int32_t *jk;                      /* size njb, their jac entry k        */
    int32_t *jblk;                    /* size njb, their a * nb + b         */
    double *W;                        /* n x nb row-major, K0^-T B          */
    double *Zb;                       /* nb x nb row-major, B^T K0^-1 B     */
    double *Zbi;                      /* nb x nb row-major, Zb^-1           */
    double *phi, *dphi;               /* block force unknowns, update       */
    double *phi0, *rb;                /* last accepted phi, block residual  */
    double *phi_prev;                 /* converged phi of the step before   */
    int phi_hist;                     /* steps of history in phi, phi_prev  */
    double *xl;                       /* size nb, B^T q_lin                 */
    double *A;                        /* nb x nb, Newton tangent            */
    int32_t *piv;                     /* size nb                            */
    double *rhs;                      /* size n, right-hand side of a step  */
    int prev_iter;                    /* Newton iterations of the last step */
};

void td_newmark_config_init(td_newmark_config *cfg, double dt_s)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->dt_s = dt_s;
    cfg->beta = DEFAULT_BETA;
    cfg->gamma = DEFAULT_GAMMA;
    cfg->newton_tol = DEFAULT_NEWTON_TOL;
    cfg->max_iter = DEFAULT_MAX_ITER;
    cfg->q_limit = DEFAULT_Q_LIMIT;
}

static td_status check_config(const td_newmark_config *c, td_error *err)
{
    if (!(c->dt_s > 0) || !isfinite(c->dt_s))
        return td_error_set(err, TD_EINVAL, "newmark: dt_s must be > 0 (got %g)", c->dt_s);
    if (!(c->beta > 0) || !isfinite(c->beta))
        return td_error_set(err, TD_EINVAL, "newmark: beta must be > 0 (got %g)", c->beta);
    if (!(c->gamma >= 0) || !isfinite(c->gamma))
        return td_error_set(err, TD_EINVAL, "newmark: gamma must be >= 0 (got %g)", c->gamma);
    if (!(c->newton_tol > 0))
        return td_error_set(err, TD_EINVAL, "newmark: newton_tol must be > 0 (got %g)",
                            c->newton_tol);
    if (c->max_iter < 1)
        return td_error_set(err, TD_EINVAL, "newmark: max_iter must be >= 1 (got %d)",
                            c->max_iter);
    if (!(c->q_limit > 0))
        return td_error_set(err, TD_EINVAL, "newmark: q_limit must be > 0 (got %g)", c->q_limit);
    return TD_OK;
}

/* Dense LU with partial pivoting of the nb x nb row-major A in place, and
 * the solve of A x = b (b overwritten).  The block is small (10 for a
 * coupling), so this costs well under a microsecond; TD_ESINGULAR for a
 * zero pivot. */
TD_KERNEL_CLONES static td_status dense_solve(double *A, int32_t *piv, double *b, int32_t n,
                                               td_error *err)
{
    for (int32_t k = 0; k < n; k++) {
        int32_t p = k;
        double best = fabs(A[k * n + k]);
        for (int32_t i = k + 1; i < n; i++)
            if (fabs(A[i * n + k]) > best) {
                best = fabs(A[i * n + k]);
                p = i;
            }
        if (!(best > 0))
            return td_error_set(err, TD_ESINGULAR,
                                "newmark: low-rank block tangent is singular (column %ld)",
                                (long)k);
        piv[k] = p;
        if (p != k) {
            for (int32_t j = 0; j < n; j++) {
                double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        double inv = 1.0 / A[k * n + k];
        /* Rows i and k are distinct (restrict tells the compiler so,
         * which spares the vectorized update its run-time overlap test). */
        const double *restrict ak = A + (size_t)k * (size_t)n;
        for (int32_t i = k + 1; i < n; i++) {
            double *restrict ai = A + (size_t)i * (size_t)n;
            double l = ai[k] * inv;
            if (l == 0)
                continue;
            for (int32_t j = k + 1; j < n; j++)
                ai[j] -= l * ak[j];
            b[i] -= l * b[k];
        }
    }
    for (int32_t i = n - 1; i >= 0; i--) {
        double x = b[i];
        for (int32_t j = i + 1; j < n; j++)
            x -= A[i * n + j] * b[j];
        b[i] = x / A[i * n + i];
    }
    return TD_OK;
}

/* Widest column group of the right-hand side (its sums live in
 * registers). */
#define MD_GROUP_MAX 8

/* The column groups of MDt_m's pattern (struct td_newmark); 0 when out of
 * memory. */
static int group_md(td_newmark *nm)
{
    const td_sparse_csc *a = nm->MDt_m;
    const int32_t n = a->n_cols;
    nm->gcol = malloc(((size_t)n + 1) * sizeof *nm->gcol);
    nm->mdg = malloc(2 * ((size_t)td_sparse_csc_nnz(a) + 1) * sizeof *nm->mdg);
    nm->w12 = aligned_alloc(sizeof(v2d), 2 * ((size_t)n + 1) * sizeof *nm->w12);
    /* The baseline x86-64 copy has no four-lane registers, and GCC lowers
     * a four-lane vector there through memory: it takes one column per
     * pair instead. */
    nm->md_pairs = td_kernel_wide_registers();
    if (nm->gcol == NULL || nm->mdg == NULL || nm->w12 == NULL)
        return 0;
    int32_t ng = 0;
    for (int32_t c = 0; c < n;) {
        const int32_t len = a->Ap[c + 1] - a->Ap[c];
        int32_t w = 1;
        while (c + w < n && w < MD_GROUP_MAX && a->Ap[c + w + 1] - a->Ap[c + w] == len &&
               memcmp(a->Ai + a->Ap[c], a->Ai + a->Ap[c + w], (size_t)len * sizeof *a->Ai) == 0)
            w++;
        nm->gcol[ng++] = c;
        c += w;
    }
    nm->gcol[ng] = n;
    nm->ng = ng;
    return 1;
}

/* The values of M^T and D^T on their union pattern, and their grouped
 * copy. */
static void fill_md_union(td_newmark *nm)
{
    const double one = 1.0;
    const td_sparse_csc *m = nm->Mt, *d = nm->Dt;
    td_sparse_csc_lincomb_into(nm->MDt_m, &m, &one, 1);
    td_sparse_csc_lincomb_into(nm->MDt_d, &d, &one, 1);
    const int32_t *Ap = nm->MDt_m->Ap;
    const double *Mx = nm->MDt_m->Ax, *Dx = nm->MDt_d->Ax;
    for (int32_t g = 0; g < nm->ng; g++) {
        const int32_t c0 = nm->gcol[g], w = nm->gcol[g + 1] - c0, len = Ap[c0 + 1] - Ap[c0];
        double *v = nm->mdg + 2 * (size_t)Ap[c0];
        for (int32_t k = 0; k < len; k++)
            for (int32_t j = 0; j < w; j++) {
                v[2 * (w * k + j)] = Mx[Ap[c0 + j] + k];
                v[2 * (w * k + j) + 1] = Dx[Ap[c0 + j] + k];
            }
    }
}

static td_status check_square(const char *name, const td_sparse_csc *a, int32_t n, td_error *err)
{
    if (a->n_rows != n || a->n_cols != n)
        return td_error_set(err, TD_EINVAL, "newmark: %s is %ld x %ld, expected %ld x %ld", name,
                            (long)a->n_rows, (long)a->n_cols, (long)n, (long)n);
    return TD_OK;
}

/* kbase = c0 M + c1 D + K on keff's pattern. */
static void build_base(td_newmark *nm)
{
    const td_sparse_csc *mats[3] = {nm->M, nm->K, nm->D};
    const double coef[3] = {nm->c0, 1.0, nm->c1};
    td_sparse_csc_lincomb_into(nm->keff, mats, coef, nm->D != NULL ? 3 : 2);
    memcpy(nm->kbase, nm->keff->Ax, (size_t)td_sparse_csc_nnz(nm->keff) * sizeof *nm->kbase);
}

/* Factor Keff = kbase - J (J from jq, jqd) and remember which J it holds. */
static td_status factor_keff(td_newmark *nm, td_error *err)
{
    memcpy(nm->keff->Ax, nm->kbase, (size_t)td_sparse_csc_nnz(nm->keff) * sizeof *nm->kbase);
    for (int32_t k = 0; k < nm->nj; k++)
        nm->keff->Ax[nm->jmap[k]] -= nm->jq[k] + nm->c1 * nm->jqd[k];
    nm->keff_valid = 0;
    td_status s = td_sparse_lu_factor(nm->lu, nm->keff, err);
    if (s != TD_OK) {
        td_error_prefix(err, "newmark: effective stiffness matrix: ");
        return s;
    }
    if (nm->nj > 0) {
        memcpy(nm->jq_f, nm->jq, (size_t)nm->nj * sizeof *nm->jq);
        memcpy(nm->jqd_f, nm->jqd, (size_t)nm->nj * sizeof *nm->jqd);
    }
    nm->keff_valid = 1;
    nm->total_fact++;
    return TD_OK;
}

/* Low-rank mode: factor K0 = kbase (the force Jacobian never enters the
 * sparse matrix) and compute the influence vectors W = K0^-T B (transposed
 * solves), whose columns give the block's part of any linear solution
 * without the solution itself: B^T K0^-1 b = W^T b.  Zb = B^T K0^-1 B =
 * W^T B is the block's response to unit block forces. */
static td_status factor_lowrank(td_newmark *nm, td_error *err)
{
    memset(nm->jq, 0, (size_t)nm->nj * sizeof *nm->jq);
    memset(nm->jqd, 0, (size_t)nm->nj * sizeof *nm->jqd);
    td_status s = factor_keff(nm, err);
    int32_t n = nm->n, nb = nm->nb;
    double *z = nm->w;
    for (int32_t a = 0; a < nb && s == TD_OK; a++) {
        memset(z, 0, (size_t)n * sizeof *z);
        z[nm->bd[a]] = 1.0;
        if (nm->bp[a] >= 0)
            z[nm->bp[a]] = -1.0;
        s = td_sparse_lu_solve_t(nm->lu, z, err);
        for (int32_t i = 0; i < n; i++)
            nm->W[(size_t)i * (size_t)nb + (size_t)a] = z[i];
        for (int32_t b = 0; b < nb; b++)
            nm->Zb[a * nb + b] = z[nm->bd[b]] - (nm->bp[b] >= 0 ? z[nm->bp[b]] : 0.0);
    }
    /* Zb^-1 (K0 condensed on the block), column by column, for the Newton
     * tangent of lowrank_step(). */
    for (int32_t b = 0; b < nb && s == TD_OK; b++) {
        memcpy(nm->A, nm->Zb, (size_t)nb * (size_t)nb * sizeof *nm->A);
        memset(nm->rb, 0, (size_t)nb * sizeof *nm->rb);
        nm->rb[b] = 1.0;
        s = dense_solve(nm->A, nm->piv, nm->rb, nb, err);
        if (s != TD_OK)
            td_error_prefix(err, "newmark: block response matrix B^T K0^-1 B: ");
        for (int32_t a = 0; a < nb; a++)
            nm->Zbi[a * nb + b] = nm->rb[a];
    }
    return s;
}

/* Validate the low-rank block of cfg and allocate its workspaces. */
static td_status setup_lowrank(td_newmark *nm, td_error *err)
{
    const td_newmark_config *c = &nm->cfg;
    int32_t n = nm->n, nb = c->block_n;
    if (nb < 0 || nb > n)
        return td_error_set(err, TD_EINVAL, "newmark: block_n must be 0..%ld (got %d)", (long)n,
                            c->block_n);
    if (nb == 0)
        return TD_OK;
    if (c->block_dofs == NULL || c->force == NULL || c->jac_pattern == NULL)
        return td_error_set(err, TD_EINVAL,
                            "newmark: a low-rank block needs block_dofs, a force callback and "
                            "its jac_pattern");
    size_t un = (size_t)n, ub = (size_t)nb;
    nm->bd = malloc(ub * sizeof *nm->bd);
    nm->bpos = malloc(un * sizeof *nm->bpos);
    nm->jblk = malloc((nm->nj > 0 ? (size_t)nm->nj : 1) * sizeof *nm->jblk);
    nm->jk = malloc((nm->nj > 0 ? (size_t)nm->nj : 1) * sizeof *nm->jk);
    nm->bp = malloc(ub * sizeof *nm->bp);
    nm->bw = malloc(ub * sizeof *nm->bw);
    nm->W = malloc(un * ub * sizeof *nm->W);
    nm->Zb = malloc(ub * ub * sizeof *nm->Zb);
    nm->Zbi = malloc(ub * ub * sizeof *nm->Zbi);
    nm->A = malloc(ub * ub * sizeof *nm->A);
    nm->phi = calloc(ub, sizeof *nm->phi);
    nm->dphi = calloc(ub, sizeof *nm->dphi);
    nm->phi0 = calloc(ub, sizeof *nm->phi0);
    nm->phi_prev = calloc(ub, sizeof *nm->phi_prev);
    nm->rb = calloc(ub, sizeof *nm->rb);
    nm->xl = calloc(ub, sizeof *nm->xl);
    nm->piv = malloc(ub * sizeof *nm->piv);
    nm->rhs = calloc(un, sizeof *nm->rhs);
    if (!nm->bd || !nm->bpos || !nm->jblk || !nm->jk || !nm->bp || !nm->bw || !nm->W || !nm->Zb || !nm->Zbi || !nm->A ||
        !nm->phi ||
        !nm->dphi || !nm->phi0 || !nm->phi_prev || !nm->rb || !nm->xl || !nm->piv || !nm->rhs)
        return td_error_set(err, TD_ENOMEM, "newmark: out of memory for a %d-DOF block", nb);
    for (int32_t i = 0; i < n; i++)
        nm->bpos[i] = -1;
    for (int32_t b = 0; b < nb; b++) {
        int32_t d = c->block_dofs[b];
        if (d < 0 || d >= n)
            return td_error_set(err, TD_EINVAL, "newmark: block DOF %ld (entry %ld) is not in 0..%ld",
                                (long)d, (long)b, (long)n - 1);
        if (nm->bpos[d] >= 0)
            return td_error_set(err, TD_EINVAL, "newmark: block DOF %ld appears twice (entries %ld and %ld)",
                                (long)d, (long)nm->bpos[d], (long)b);
        nm->bd[b] = d;
        nm->bpos[d] = b;
    }
    for (int32_t b = 0; b < nb; b++) {
        int32_t p = c->block_partner != NULL ? c->block_partner[b] : -1;
        if (p < -1 || p >= n)
            return td_error_set(err, TD_EINVAL,
                                "newmark: block partner %ld (entry %ld) is not -1 or in 0..%ld",
                                (long)p, (long)b, (long)n - 1);
        if (p >= 0 && nm->bpos[p] != -1)
            return td_error_set(err, TD_EINVAL,
                                "newmark: block partner %ld (entry %ld) is a block DOF or the "
                                "partner of another entry",
                                (long)p, (long)b);
        if (p >= 0)
            nm->bpos[p] = -2 - b;
        nm->bp[b] = p;
        nm->bw[b] = p >= 0 ? 2.0 : 1.0;
    }
    /* The tangent on the block reads the d x d entries of the Jacobian;
     * those on a partner's row or column follow from them (the force acts
     * through d - p only). */
    const td_sparse_csc *jp = c->jac_pattern;
    nm->njb = 0;
    for (int32_t col = 0; col < n; col++)
        for (int32_t k = jp->Ap[col]; k < jp->Ap[col + 1]; k++) {
            int32_t a = nm->bpos[jp->Ai[k]], b = nm->bpos[col];
            if (a == -1 || b == -1)
                return td_error_set(err, TD_EINVAL,
                                    "newmark: jac_pattern entry (%ld, %ld) lies outside the "
                                    "low-rank block",
                                    (long)jp->Ai[k], (long)col);
            if (a < 0 || b < 0)
                continue;
            nm->jk[nm->njb] = k;
            nm->jblk[nm->njb++] = a * nb + b;
        }
    nm->nb = nb;
    return TD_OK;
}

td_newmark *td_newmark_alloc(const td_newmark_config *cfg, const td_sparse_csc *M, const td_sparse_csc *D,
                             const td_sparse_csc *K, td_error *err)
{
    if (check_config(cfg, err) != TD_OK)
        return NULL;
    int32_t n = M->n_rows;
    if (check_square("M", M, n, err) != TD_OK || check_square("K", K, n, err) != TD_OK ||
        (D != NULL && check_square("D", D, n, err) != TD_OK) ||
        (cfg->jac_pattern != NULL && check_square("jac_pattern", cfg->jac_pattern, n, err) != TD_OK))
        return NULL;
    if (n < 1) {
        td_error_set(err, TD_EINVAL, "newmark: the system has no degrees of freedom");
        return NULL;
    }
    td_newmark *nm = calloc(1, sizeof *nm);
    if (nm == NULL) {
        td_error_set(err, TD_ENOMEM, "newmark: out of memory");
        return NULL;
    }
    nm->diverged_dof = -1;
    nm->n = n;
    nm->cfg = *cfg;
    if (cfg->force == NULL)
        nm->cfg.jac_pattern = NULL; /* a linear system has no Jacobian */
    nm->M = M;
    nm->D = D;
    nm->Mt = td_sparse_csc_transpose(M, err);
    if (nm->Mt == NULL) {
        td_newmark_free(nm);
        return NULL;
    }
    if (D != NULL) {
        nm->Dt = td_sparse_csc_transpose(D, err);
        const td_sparse_csc *both[2] = {nm->Mt, nm->Dt};
        nm->MDt_m = nm->Dt != NULL ? td_sparse_csc_union_pattern(both, 2, err) : NULL;
        nm->MDt_d = nm->MDt_m != NULL ? td_sparse_csc_copy(nm->MDt_m, err) : NULL;
        if (nm->MDt_d == NULL || !group_md(nm)) {
            if (nm->MDt_d != NULL)
                td_error_set(err, TD_ENOMEM, "newmark: out of memory");
            td_newmark_free(nm);
            return NULL;
        }
        fill_md_union(nm);
    }
    nm->K = K;
    double dt = cfg->dt_s, b = cfg->beta, g = cfg->gamma;
    nm->c0 = 1.0 / (b * dt * dt);
    nm->c1 = g / (b * dt);
    nm->c2 = 1.0 / (b * dt);
    nm->c3 = 1.0 / (2.0 * b) - 1.0;
    nm->c4 = g / b - 1.0;
    nm->c5 = dt * (g / (2.0 * b) - 1.0);

    const td_sparse_csc *mats[4];
    size_t nmats = 0;
    mats[nmats++] = M;
    mats[nmats++] = K;
    if (D != NULL)
        mats[nmats++] = D;
    if (nm->cfg.jac_pattern != NULL)
        mats[nmats++] = nm->cfg.jac_pattern;
    nm->keff = td_sparse_csc_union_pattern(mats, nmats, err);
    if (nm->keff == NULL)
        goto fail;
    size_t nnz = (size_t)td_sparse_csc_nnz(nm->keff), un = (size_t)n;
    nm->nj = nm->cfg.jac_pattern != NULL ? td_sparse_csc_nnz(nm->cfg.jac_pattern) : 0;
    size_t nj = nm->nj > 0 ? (size_t)nm->nj : 1;
    nm->kbase = malloc(nnz * sizeof *nm->kbase);
    nm->jmap = malloc(nj * sizeof *nm->jmap);
    nm->jq = calloc(nj, sizeof *nm->jq);
    nm->jqd = calloc(nj, sizeof *nm->jqd);
    nm->jq_f = calloc(nj, sizeof *nm->jq_f);
    nm->jqd_f = calloc(nj, sizeof *nm->jqd_f);
    double **vecs[] = {&nm->q, &nm->v, &nm->a, &nm->qt, &nm->vt, &nm->at,
                       &nm->P, &nm->F, &nm->R, &nm->w};
    int ok = nm->kbase && nm->jmap && nm->jq && nm->jqd && nm->jq_f && nm->jqd_f;
    for (size_t k = 0; k < sizeof vecs / sizeof vecs[0]; k++) {
        *vecs[k] = calloc(un, sizeof(double));
        ok = ok && *vecs[k] != NULL;
    }
    if (!ok) {
        td_error_set(err, TD_ENOMEM, "newmark: out of memory for %ld DOF", (long)n);
        goto fail;
    }
    if (nm->nj > 0) {
        const td_sparse_csc *jp = nm->cfg.jac_pattern;
        for (int32_t c = 0; c < n; c++)
            for (int32_t k = jp->Ap[c]; k < jp->Ap[c + 1]; k++)
                nm->jmap[k] = (int32_t)(td_sparse_csc_entry(nm->keff, jp->Ai[k], c) - nm->keff->Ax);
    }
    nm->lu = td_sparse_lu_alloc(nm->keff, err);
    if (nm->lu == NULL)
        goto fail;
    nm->mlu = td_sparse_lu_alloc(M, err);
    if (nm->mlu == NULL)
        goto fail;
    if (setup_lowrank(nm, err) != TD_OK)
        goto fail;
    build_base(nm);
    if (nm->nb > 0 && factor_lowrank(nm, err) != TD_OK)
        goto fail;
    /* A linear system factors Keff once, here, for the whole run. */
    if (cfg->force == NULL && factor_keff(nm, err) != TD_OK)
        goto fail;
    return nm;
fail:
    td_newmark_free(nm);
    return NULL;
}

void td_newmark_free(td_newmark *nm)
{
    if (nm == NULL)
        return;
    td_sparse_lu_free(nm->lu);
    td_sparse_lu_free(nm->mlu);
    td_sparse_csc_free(nm->Mt);
    td_sparse_csc_free(nm->Dt);
    td_sparse_csc_free(nm->MDt_m);
    td_sparse_csc_free(nm->MDt_d);
    free(nm->gcol);
    free(nm->mdg);
    free(nm->w12);
    td_sparse_csc_free(nm->keff);
    free(nm->kbase);
    free(nm->jmap);
    free(nm->jq);
    free(nm->jqd);
    free(nm->jq_f);
    free(nm->jqd_f);
    double *vecs[] = {nm->q, nm->v, nm->a, nm->qt, nm->vt, nm->at, nm->P, nm->F, nm->R, nm->w,
                      nm->W, nm->Zb, nm->Zbi, nm->A, nm->phi, nm->dphi, nm->phi0, nm->phi_prev, nm->rb, nm->xl, nm->rhs};
    for (size_t k = 0; k < sizeof vecs / sizeof vecs[0]; k++)
        free(vecs[k]);
    free(nm->bd);
    free(nm->bpos);
    free(nm->bp);
    free(nm->bw);
    free(nm->jk);
    free(nm->jblk);
    free(nm->piv);
    free(nm);
}

td_status td_newmark_matrices_changed(td_newmark *nm, td_error *err)
{
    td_sparse_csc_transpose_values(nm->M, nm->Mt);
    if (nm->D != NULL) {
        td_sparse_csc_transpose_values(nm->D, nm->Dt);
        fill_md_union(nm);
    }
    build_base(nm);
    nm->keff_valid = 0;
    if (nm->nb > 0)
        return factor_lowrank(nm, err);
    if (nm->cfg.force == NULL)
        return factor_keff(nm, err);
    return TD_OK;
}

double *td_newmark_load(td_newmark *nm) { return nm->P; }

static double norm2(const double *x, int32_t n)
{
    double s = 0;
    for (int32_t i = 0; i < n; i++)
        s += x[i] * x[i];
    return sqrt(s);
}

static td_status call_load(td_newmark *nm, long step, double t, td_error *err)
{
    if (nm->cfg.load == NULL)
        return TD_OK;
    int rc = nm->cfg.load(nm->cfg.load_user, t, nm->P);
    if (rc != 0)
        return td_error_set(err, TD_EINVAL, "newmark: step %ld (t = %.9g s): load callback failed (returned %d)",
                            step, t, rc);
    return TD_OK;
}

/* Evaluate F (and, with jac, its Jacobians) at (t, q, qd). */
static td_status call_force(td_newmark *nm, long step, double t, const double *q,
                            const double *qd, int jac, td_error *err)
{
    if (nm->cfg.force == NULL) {
        memset(nm->F, 0, (size_t)nm->n * sizeof *nm->F);
        return TD_OK;
    }
    double *jq = NULL, *jqd = NULL;
    if (jac && nm->nj > 0) {
        memset(nm->jq, 0, (size_t)nm->nj * sizeof *nm->jq);
        memset(nm->jqd, 0, (size_t)nm->nj * sizeof *nm->jqd);
        jq = nm->jq;
        jqd = nm->jqd;
    }
    int rc = nm->cfg.force(nm->cfg.force_user, t, q, qd, nm->F, jq, jqd);
    if (rc != 0)
        return td_error_set(err, TD_EINVAL, "newmark: step %ld (t = %.9g s): force callback failed (returned %d)",
                            step, t, rc);
    return TD_OK;
}

td_status td_newmark_set_state_full(td_newmark *nm, double t_s, const double *q,
                                    const double *qd, const double *qdd, td_error *err)
{
    nm->state_set = 0;
    for (int32_t i = 0; i < nm->n; i++)
        if (!isfinite(q[i]) || !isfinite(qd[i]) || !isfinite(qdd[i]))
            return td_error_set(err, TD_EINVAL,
                                "newmark: initial state of DOF %ld is not finite "
                                "(q = %g, q' = %g, q'' = %g)",
                                (long)i, q[i], qd[i], qdd[i]);
    size_t bytes = (size_t)nm->n * sizeof(double);
    memcpy(nm->q, q, bytes);
    memcpy(nm->v, qd, bytes);
    memcpy(nm->a, qdd, bytes);
    if (nm->nb > 0) {
        /* The block force of the initial state predicts the first step's. */
        td_status s = call_force(nm, 0, t_s, q, qd, 0, err);
        if (s != TD_OK)
            return s;
        for (int32_t b = 0; b < nm->nb; b++)
            nm->phi[b] = nm->F[nm->bd[b]];
        nm->phi_hist = 0;
        nm->prev_iter = 0;
    }
    nm->t0 = nm->t = t_s;
    nm->steps = nm->total_iter = 0;
    nm->last_iter = 0;
    nm->last_res = 0;
    nm->state_set = 1;
    return TD_OK;
}

td_status td_newmark_set_state(td_newmark *nm, double t_s, const double *q, const double *qd,
                               td_error *err)
{
    int32_t n = nm->n;
    nm->state_set = 0;
    td_status s = call_load(nm, 0, t_s, err);
    if (s == TD_OK)
        s = call_force(nm, 0, t_s, q, qd, 0, err);
    if (s != TD_OK)
        return s;
    /* M q'' = P + F - D q' - K q */
    for (int32_t i = 0; i < n; i++)
        nm->at[i] = nm->P[i] + nm->F[i];
    if (nm->D != NULL)
        td_sparse_csc_matvec_add(nm->D, -1.0, qd, nm->at);
    td_sparse_csc_matvec_add(nm->K, -1.0, q, nm->at);
    s = td_sparse_lu_factor(nm->mlu, nm->M, err);
    if (s == TD_OK)
        s = td_sparse_lu_solve(nm->mlu, nm->at, err);
    if (s != TD_OK) {
        td_error_prefix(err, "newmark: initial acceleration from the mass matrix: ");
        return s;
    }
    return td_newmark_set_state_full(nm, t_s, q, qd, nm->at, err);
}

/* The trial state must be finite and within q_limit. */
static td_status check_trial(td_newmark *nm, long step, double t, td_error *err)
{
    const double lim = nm->cfg.q_limit;
    for (int32_t i = 0; i < nm->n; i++) {
        const char *what = NULL;
        double val = 0;
        if (!isfinite(nm->qt[i]) || fabs(nm->qt[i]) > lim) {
            what = "q";
            val = nm->qt[i];
        } else if (!isfinite(nm->vt[i])) {
            what = "q'";
            val = nm->vt[i];
        } else if (!isfinite(nm->at[i])) {
            what = "q''";
            val = nm->at[i];
        }
        if (what != NULL) {
            nm->diverged_dof = i;
            return td_error_set(err, TD_EDIVERGED,
                                "newmark: step %ld (t = %.9g s): diverged at DOF %ld: %s = %g "
                                "(limit |q| <= %g)", step, t, (long)i, what, val, lim);
        }
    }
    return TD_OK;
}

int32_t td_newmark_diverged_dof(const td_newmark *nm) { return nm->diverged_dof; }

/* q'' and q' of the trial displacement qt (Newmark relations). */
static void trial_rates(td_newmark *nm)
{
    const double *q = nm->q, *v = nm->v, *a = nm->a;
    for (int32_t i = 0; i < nm->n; i++) {
        double dq = nm->qt[i] - q[i];
        nm->at[i] = nm->c0 * dq - nm->c2 * v[i] - nm->c3 * a[i];
        nm->vt[i] = nm->c1 * dq - nm->c4 * v[i] - nm->c5 * a[i];
    }
}

/* trial_rates() with check_trial()'s test folded into the same pass: 1 if
 * some q is beyond q_limit or not finite, or some q' or q'' is not finite
 * (x * 0 is NaN exactly for an infinite or NaN x, so one sum tests all of
 * them), after which check_trial() names the DOF. */
TD_KERNEL_CLONES static int trial_rates_suspect(td_newmark *nm)
{
    const double *restrict q = nm->q, *restrict v = nm->v, *restrict a = nm->a;
    const double *restrict qt = nm->qt;
    double *restrict at = nm->at, *restrict vt = nm->vt;
    const double c0 = nm->c0, c1 = nm->c1, c2 = nm->c2, c3 = nm->c3, c4 = nm->c4, c5 = nm->c5;
    const double lim = nm->cfg.q_limit;
    double nonfinite = 0.0;
    int beyond = 0;
    for (int32_t i = 0; i < nm->n; i++) {
        double dq = qt[i] - q[i];
        at[i] = c0 * dq - c2 * v[i] - c3 * a[i];
        vt[i] = c1 * dq - c4 * v[i] - c5 * a[i];
        beyond |= !(fabs(qt[i]) <= lim);
        nonfinite += at[i] * 0.0 + vt[i] * 0.0;
    }
    return beyond || nonfinite != 0.0;
}

/* b[j] = P[j] + sum_k M^T(k, j) w1(k) + sum_k D^T(k, j) w2(k) for the w
 * columns of one group (struct td_newmark), with the sums in the order of
 * the rows, as column by column.  The two sums of a column are the two
 * lanes of one pair s[j] = (sum M^T w1, sum D^T w2), fed by the row's pair
 * (w1, w2) from w12 and the entry's pair (M^T, D^T): each lane does the
 * scalar sum's operations in its order, so b is the same bits.  Called with
 * a constant w for the common widths, so that the w pairs stay in
 * registers. */
static inline void md_group(double *restrict b, const double *restrict P, int32_t w,
                            int32_t len, const int32_t *restrict ri, const double *restrict v,
                            const double *restrict w12)
{
    v2d sum[MD_GROUP_MAX];
    for (int32_t j = 0; j < w; j++)
        sum[j] = (v2d){0.0, 0.0};
    for (int32_t k = 0; k < len; k++) {
        v2d x;
        memcpy(&x, w12 + 2 * (size_t)ri[k], sizeof x);
        const double *restrict vk = v + 2 * (size_t)w * (size_t)k;
        for (int32_t j = 0; j < w; j++) {
            v2d e;
            memcpy(&e, vk + 2 * j, sizeof e);
            sum[j] += e * x;
        }
    }
    for (int32_t j = 0; j < w; j++)
        b[j] = P[j] + sum[j][0] + sum[j][1];
}

/* md_group() for an even width w, two columns per four-lane vector
 * (M^T, D^T of column j, then of column j + 1, against (w1, w2, w1, w2)):
 * the same lanes, so the same bits, with half the multiplies and adds on
 * AVX2. */
static inline void md_group_pairs(double *restrict b, const double *restrict P, int32_t w,
                                  int32_t len, const int32_t *restrict ri,
                                  const double *restrict v, const double *restrict w12)
{
    v4d sum[MD_GROUP_MAX / 2];
    for (int32_t j = 0; j < w / 2; j++)
        sum[j] = (v4d){0.0, 0.0, 0.0, 0.0};
    for (int32_t k = 0; k < len; k++) {
        v2d x;
        memcpy(&x, w12 + 2 * (size_t)ri[k], sizeof x);
        const v4d xx = __builtin_shufflevector(x, x, 0, 1, 0, 1);
        const double *restrict vk = v + 2 * (size_t)w * (size_t)k;
        for (int32_t j = 0; j < w / 2; j++) {
            v4d e;
            memcpy(&e, vk + 4 * j, sizeof e);
            sum[j] += e * xx;
        }
    }
    for (int32_t j = 0; j < w / 2; j++) {
        b[2 * j] = P[2 * j] + sum[j][0] + sum[j][1];
        b[2 * j + 1] = P[2 * j + 1] + sum[j][2] + sum[j][3];
    }
}

/* An even group by pairs of columns when the registers allow
 * (td_newmark.md_pairs), else column by column: the same bits. */
static inline void md_group_even(int pairs, double *restrict b, const double *restrict P,
                                 int32_t w, int32_t len, const int32_t *restrict ri,
                                 const double *restrict v, const double *restrict w12)
{
    if (pairs)
        md_group_pairs(b, P, w, len, ri, v, w12);
    else
        md_group(b, P, w, len, ri, v, w12);
}

/* The right-hand side of the linear part of a step,
 *     b = P + M (c0 q + c2 q' + c3 q'') + D (c1 q + c4 q' + c5 q''),
 * into b.  M w1 and D w2 are dot products per column of the stored
 * transposes (no scattered writes), both in one pass over their union
 * pattern. */
TD_KERNEL_CLONES static void linear_rhs(td_newmark *nm, double *restrict b)
{
    int32_t n = nm->n;
    const double *restrict q = nm->q, *restrict v = nm->v, *restrict a = nm->a;
    const double *restrict P = nm->P;
    double *restrict w1 = nm->w;
    const double c0 = nm->c0, c1 = nm->c1, c2 = nm->c2, c3 = nm->c3, c4 = nm->c4, c5 = nm->c5;
    if (nm->D == NULL) {
        for (int32_t i = 0; i < n; i++)
            w1[i] = c0 * q[i] + c2 * v[i] + c3 * a[i];
        memcpy(b, P, (size_t)n * sizeof *b);
        td_sparse_csc_matvec_t_add(nm->Mt, 1.0, w1, b);
        return;
    }
    double *restrict w12 = nm->w12;
    for (int32_t i = 0; i < n; i++) {
        w12[2 * i] = c0 * q[i] + c2 * v[i] + c3 * a[i];
        w12[2 * i + 1] = c1 * q[i] + c4 * v[i] + c5 * a[i];
    }
    const int32_t *restrict Ap = nm->MDt_m->Ap, *restrict Ai = nm->MDt_m->Ai;
    const int32_t *restrict gcol = nm->gcol;
    const double *restrict mdg = nm->mdg;
    for (int32_t g = 0; g < nm->ng; g++) {
        const int32_t c = gcol[g], w = gcol[g + 1] - c;
        const int32_t *ri = Ai + Ap[c];
        const int32_t len = Ap[c + 1] - Ap[c];
        const double *vg = mdg + 2 * (size_t)Ap[c];
        switch (w) {
        case 1: md_group(b + c, P + c, 1, len, ri, vg, w12); break;
        case 2: md_group_even(nm->md_pairs, b + c, P + c, 2, len, ri, vg, w12); break;
        case 4: md_group_even(nm->md_pairs, b + c, P + c, 4, len, ri, vg, w12); break;
        case 5: md_group(b + c, P + c, 5, len, ri, vg, w12); break;
        default: md_group(b + c, P + c, w, len, ri, vg, w12); break;
        }
    }
}

/* Linear system: Keff q_{n+1} = b (linear_rhs), solved into qt. */
static td_status linear_step(td_newmark *nm, int *suspect, td_error *err)
{
    linear_rhs(nm, nm->qt);
    td_status s = td_sparse_lu_solve(nm->lu, nm->qt, err);
    if (s != TD_OK)
        return s;
    *suspect = trial_rates_suspect(nm);
    nm->last_iter = 1;
    nm->last_res = 0;
    return TD_OK;
}

/* A force on a DOF outside the block breaks the low-rank formulation. */
static td_status check_outside_block(const td_newmark *nm, long step, double t1, td_error *err)
{
    /* A branch-free pass first (it vectorizes); the DOF is named in a
     * second pass only when one is found. */
    int bad = 0;
    for (int32_t i = 0; i < nm->n; i++)
        bad |= (nm->F[i] != 0) & (nm->bpos[i] == -1);
    for (int32_t i = 0; bad && i < nm->n; i++)
        if (nm->F[i] != 0 && nm->bpos[i] == -1)
            return td_error_set(err, TD_EINVAL,
                                "newmark: step %ld (t = %.9g s): force %g on DOF %ld "
                                "outside the low-rank block",
                                step, t1, nm->F[i], (long)i);
    for (int32_t a = 0; a < nm->nb; a++) {
        const int32_t p = nm->bp[a], d = nm->bd[a];
        if (p >= 0 && nm->F[p] != -nm->F[d])
            return td_error_set(err, TD_EINVAL,
                                "newmark: step %ld (t = %.9g s): force %g on DOF %ld is not "
                                "the opposite of %g on its block partner %ld",
                                step, t1, nm->F[p], (long)p, nm->F[d], (long)d);
    }
    return TD_OK;
}

/* xl = W^T rhs (see lowrank_step). */
TD_KERNEL_CLONES static void block_part(td_newmark *nm)
{
    /* xl = W^T b, the block part of K0^-1 b: a pass over the DOFs with the
     * nb sums held in xl. */
    const int32_t n = nm->n, nb = nm->nb;
    memset(nm->xl, 0, (size_t)nb * sizeof *nm->xl);
    /* Four rows per pass, added one after the other: the same sums bit
     * for bit as row by row, with a quarter of the loads and stores of
     * xl. */
    {
        int32_t r = 0;
        for (; r + 4 <= n; r += 4) {
            const double b0 = nm->rhs[r], b1 = nm->rhs[r + 1], b2 = nm->rhs[r + 2],
                         b3 = nm->rhs[r + 3];
            const double *restrict w0 = nm->W + (size_t)r * (size_t)nb;
            const double *restrict w1 = w0 + nb, *restrict w2 = w1 + nb, *restrict w3 = w2 + nb;
            double *restrict xl = nm->xl;
            for (int32_t a = 0; a < nb; a++)
                xl[a] = (((xl[a] + w0[a] * b0) + w1[a] * b1) + w2[a] * b2) + w3[a] * b3;
        }
        for (; r < n; r++) {
            const double bi = nm->rhs[r];
            const double *restrict w = nm->W + (size_t)r * (size_t)nb;
            double *restrict xl = nm->xl;
            for (int32_t a = 0; a < nb; a++)
                xl[a] += w[a] * bi;
        }
    }
}

/* Low-rank step (see the header): with b the right-hand side and phi the
 * block force, q = K0^-1 (b + B phi).  Its block part is x = W^T b + Zb phi,
 * so Newton on phi = F(x) runs on the block alone, and the one sparse solve
 * of the step comes after it, with the converged phi. */
static td_status lowrank_step(td_newmark *nm, long step, double t1, int *suspect, td_error *err)
{
    int32_t n = nm->n, nb = nm->nb;
    linear_rhs(nm, nm->rhs);
    block_part(nm);
    /* The force callback must not depend on the entries outside the block;
     * they hold the state at the start of the step. */
    memcpy(nm->qt, nm->q, (size_t)n * sizeof *nm->qt);
    memcpy(nm->vt, nm->v, (size_t)n * sizeof *nm->vt);
    /* Predictor: the block force extrapolated linearly from the last two
     * steps.  The force varies smoothly between the kinks of the contact
     * and friction laws (a few per mesh period of tens of steps), so the
     * extrapolation starts Newton closer than the last value does. */
    if (nm->phi_hist >= 1) {
        for (int32_t b = 0; b < nb; b++) {
            double p = nm->phi[b];
            nm->phi[b] = 2.0 * p - nm->phi_prev[b];
            nm->phi_prev[b] = p;
        }
    } else {
        memcpy(nm->phi_prev, nm->phi, (size_t)nb * sizeof *nm->phi_prev);
        nm->phi_hist = 1;
    }
    const double pn = norm2(nm->P, n);
    /* Contact laws are piecewise linear, and a full Newton step can jump
     * across a kink and back forever.  A step that does not lower the
     * residual is therefore halved (backtracking on ||F - phi||) down to
     * the fraction LOWRANK_MIN_LAMBDA, whose point is then accepted. */
    double prev_rn = HUGE_VAL, lambda = 1.0;
    td_status s;
    /* The Jacobians are only needed for an iterate that does not meet the
     * tolerance.  Successive steps of a smooth motion take the same number
     * of iterations, so the iterate with the last step's count is asked for
     * F alone; should it miss the tolerance, the force is evaluated again
     * at the same point with its Jacobians.  The trajectory is the same bit
     * for bit (F does not depend on whether the Jacobians are asked for);
     * the step saves the Jacobians' share of one evaluation. */
    const int final_guess = nm->prev_iter;
    for (int it = 0;; it++) {
        for (int32_t a = 0; a < nb; a++) {
            int32_t d = nm->bd[a], p = nm->bp[a];
            double x = nm->xl[a];
            for (int32_t b = 0; b < nb; b++)
                x += nm->Zb[a * nb + b] * nm->phi[b];
            if (p < 0) {
                double dq = x - nm->q[d];
                nm->qt[d] = x;
                nm->at[d] = nm->c0 * dq - nm->c2 * nm->v[d] - nm->c3 * nm->a[d];
                nm->vt[d] = nm->c1 * dq - nm->c4 * nm->v[d] - nm->c5 * nm->a[d];
                continue;
            }
            /* x is the relative coordinate: its rate by the same linear
             * Newmark relation, carried on d over the partner's state at
             * the start of the step (which qt, vt hold).  The force reads
             * no acceleration; trial_rates_suspect() forms every at from
             * the converged qt. */
            double dq = x - (nm->q[d] - nm->q[p]), vr = nm->v[d] - nm->v[p];
            double ar = nm->a[d] - nm->a[p];
            nm->qt[d] = x + nm->qt[p];
            nm->vt[d] = nm->c1 * dq - nm->c4 * vr - nm->c5 * ar + nm->vt[p];
        }
        const int jac = !(it > 0 && it == final_guess);
        s = call_force(nm, step, t1, nm->qt, nm->vt, jac, err);
        if (s != TD_OK)
            return s;
        /* The residual lives on the block: F outside it must be zero, which
         * check_outside_block() verifies once the iteration ends. */
        double rn = 0, fn = 0;
        for (int32_t a = 0; a < nb; a++) {
            double f = nm->F[nm->bd[a]];
            double r = f - nm->phi[a];
            nm->rb[a] = r;
            rn += nm->bw[a] * (r * r);
            fn += nm->bw[a] * (f * f);
        }
        double scale = pn + sqrt(fn);
        double res = scale > 0 ? sqrt(rn) / scale : sqrt(rn);
        if (!isfinite(res)) {
            s = check_outside_block(nm, step, t1, err);
            if (s != TD_OK)
                return s;
            return td_error_set(err, TD_EDIVERGED,
                                "newmark: step %ld (t = %.9g s): non-finite block residual after "
                                "%d iterations",
                                step, t1, it);
        }
        nm->last_res = res;
        nm->last_iter = it;
        if (res <= nm->cfg.newton_tol)
            break;
        if (it == nm->cfg.max_iter) {
            s = check_outside_block(nm, step, t1, err);
            if (s != TD_OK)
                return s;
            return td_error_set(err, TD_ENOTCONV,
                                "newmark: step %ld (t = %.9g s): Newton residual %.3g after %d "
                                "iterations (tolerance %.3g)",
                                step, t1, res, it, nm->cfg.newton_tol);
        }
        if (it > 0 && !(rn < prev_rn) && lambda > LOWRANK_MIN_LAMBDA) {
            lambda *= 0.5;
            for (int32_t b = 0; b < nb; b++)
                nm->phi[b] = nm->phi0[b] + lambda * nm->dphi[b];
            nm->total_iter++;
            continue;
        }
        if (!jac) {
            s = call_force(nm, step, t1, nm->qt, nm->vt, 1, err);
            if (s != TD_OK)
                return s;
        }
        prev_rn = rn;
        lambda = 1.0;
        memcpy(nm->phi0, nm->phi, (size_t)nb * sizeof *nm->phi0);
        /* The Newton step solves (I - J Zb) dphi = r, J = dF/dq + c1 dF/dq'
         * on the block.  With y = Zb dphi this is (Zb^-1 - J) y = r, whose
         * matrix is Zb^-1 with J's entries subtracted (no product with J),
         * and dphi = Zb^-1 y.  The iterate stays phi, from which x is
         * formed without cancellation. */
        memcpy(nm->A, nm->Zbi, (size_t)nb * (size_t)nb * sizeof *nm->A);
        for (int32_t i = 0; i < nm->njb; i++) {
            const int32_t k = nm->jk[i];
            nm->A[nm->jblk[i]] -= nm->jq[k] + nm->c1 * nm->jqd[k];
        }
        s = dense_solve(nm->A, nm->piv, nm->rb, nb, err);
        if (s != TD_OK) {
            td_error_prefix(err, "newmark: step %ld (t = %.9g s): ", step, t1);
            return s;
        }
        for (int32_t a = 0; a < nb; a++) {
            double d = 0.0;
            for (int32_t b = 0; b < nb; b++)
                d += nm->Zbi[a * nb + b] * nm->rb[b];
            nm->dphi[a] = d;
        }
        for (int32_t b = 0; b < nb; b++)
            nm->phi[b] += nm->dphi[b];
        nm->total_iter++;
    }
    nm->prev_iter = nm->last_iter;
    s = check_outside_block(nm, step, t1, err);
    if (s != TD_OK)
        return s;
    /* The converged state: q = K0^-1 (b + B phi), solved in place in rhs,
     * which then becomes the trial state (the arrays trade places). */
    for (int32_t b = 0; b < nb; b++) {
        nm->rhs[nm->bd[b]] += nm->phi[b];
        if (nm->bp[b] >= 0)
            nm->rhs[nm->bp[b]] -= nm->phi[b];
    }
    s = td_sparse_lu_solve(nm->lu, nm->rhs, err);
    if (s != TD_OK)
        return s;
    double *tmp = nm->qt;
    nm->qt = nm->rhs;
    nm->rhs = tmp;
    *suspect = trial_rates_suspect(nm);
    return TD_OK;
}

static td_status newton_step(td_newmark *nm, long step, double t1, td_error *err)
{
    int32_t n = nm->n;
    const double dt = nm->cfg.dt_s;
    /* Predictor: constant acceleration over the step (gives q''_{n+1} =
     * q''_n exactly), much closer than q_{n+1} = q_n for smooth motion. */
    for (int32_t i = 0; i < n; i++)
        nm->qt[i] = nm->q[i] + dt * nm->v[i] + 0.5 * dt * dt * nm->a[i];
    /* M q''_{n+1} is a small difference of terms of size M q'_n / (beta dt):
     * their size sets the round-off level of the residual and belongs in
     * its scale, or the relative residual would be undefined wherever the
     * motion passes through equilibrium with all forces near zero. */
    td_sparse_csc_matvec(nm->M, nm->v, nm->w);
    const double momentum_scale = nm->c2 * norm2(nm->w, n);
    for (int it = 0;; it++) {
        trial_rates(nm);
        td_status s = call_force(nm, step, t1, nm->qt, nm->vt, 1, err);
        if (s != TD_OK)
            return s;
        double scale = momentum_scale + norm2(nm->P, n) + norm2(nm->F, n);
        for (int32_t i = 0; i < n; i++)
            nm->R[i] = nm->P[i] + nm->F[i];
        const td_sparse_csc *mats[3] = {nm->M, nm->K, nm->D};
        const double *vecs[3] = {nm->at, nm->qt, nm->vt};
        for (int m = 0; m < 3; m++) {
            if (mats[m] == NULL)
                continue;
            td_sparse_csc_matvec(mats[m], vecs[m], nm->w);
            scale += norm2(nm->w, n);
            for (int32_t i = 0; i < n; i++)
                nm->R[i] -= nm->w[i];
        }
        double rn = norm2(nm->R, n);
        double res = scale > 0 ? rn / scale : rn;
        if (!isfinite(res)) {
            s = check_trial(nm, step, t1, err);
            if (s != TD_OK)
                return s;
            return td_error_set(err, TD_EDIVERGED,
                                "newmark: step %ld (t = %.9g s): non-finite residual after %d "
                                "iterations (force callback returned a non-finite value?)",
                                step, t1, it);
        }
        nm->last_res = res;
        nm->last_iter = it;
        if (res <= nm->cfg.newton_tol)
            return TD_OK;
        if (it == nm->cfg.max_iter)
            return td_error_set(err, TD_ENOTCONV,
                                "newmark: step %ld (t = %.9g s): Newton residual %.3g after %d "
                                "iterations (tolerance %.3g)",
                                step, t1, res, it, nm->cfg.newton_tol);
        size_t jb = (size_t)nm->nj * sizeof(double);
        if (!nm->keff_valid || memcmp(nm->jq, nm->jq_f, jb) != 0 ||
            memcmp(nm->jqd, nm->jqd_f, jb) != 0) {
            s = factor_keff(nm, err);
            if (s != TD_OK) {
                td_error_prefix(err, "newmark: step %ld (t = %.9g s): ", step, t1);
                return s;
            }
        }
        s = td_sparse_lu_solve(nm->lu, nm->R, err);
        if (s != TD_OK)
            return s;
        for (int32_t i = 0; i < n; i++)
            nm->qt[i] += nm->R[i];
        nm->total_iter++;
    }
}

td_status td_newmark_step(td_newmark *nm, td_error *err)
{
    if (!nm->state_set)
        return td_error_set(err, TD_EUSAGE, "newmark: step called before set_state");
    long step = nm->steps + 1;
    /* Time from the step count, so that rounding does not accumulate. */
    double t1 = nm->t0 + (double)step * nm->cfg.dt_s;
    td_status s = call_load(nm, step, t1, err);
    if (s != TD_OK)
        return s;
    /* The linear and low-rank paths test the trial state in the pass that
     * computes its rates; check_trial() then only runs to name a DOF. */
    int suspect = 1;
    if (nm->cfg.force == NULL) {
        s = linear_step(nm, &suspect, err);
        nm->total_iter++;
    } else if (nm->nb > 0) {
        s = lowrank_step(nm, step, t1, &suspect, err);
    } else {
        s = newton_step(nm, step, t1, err);
    }
    if (s == TD_OK && suspect)
        s = check_trial(nm, step, t1, err);
    if (s != TD_OK)
        return s;
    double *tmp;
    tmp = nm->q, nm->q = nm->qt, nm->qt = tmp;
    tmp = nm->v, nm->v = nm->vt, nm->vt = tmp;
    tmp = nm->a, nm->a = nm->at, nm->at = tmp;
    nm->t = t1;
    nm->steps = step;
    return TD_OK;
}

int32_t td_newmark_n(const td_newmark *nm) { return nm->n; }
double td_newmark_t(const td_newmark *nm) { return nm->t; }
const double *td_newmark_q(const td_newmark *nm) { return nm->q; }
const double *td_newmark_qd(const td_newmark *nm) { return nm->v; }
const double *td_newmark_qdd(const td_newmark *nm) { return nm->a; }
int td_newmark_last_iterations(const td_newmark *nm) { return nm->last_iter; }
double td_newmark_last_residual(const td_newmark *nm) { return nm->last_res; }
long td_newmark_total_steps(const td_newmark *nm) { return nm->steps; }
long td_newmark_total_iterations(const td_newmark *nm) { return nm->total_iter; }
long td_newmark_total_factorizations(const td_newmark *nm) { return nm->total_fact; }
