/*
 * Sparse LU through SuiteSparse KLU (the only file that uses KLU).
 *
 * KLU splits the work into klu_analyze (ordering, once per pattern),
 * klu_factor (numeric factorization with partial pivoting, allocates the
 * Numeric object) and klu_refactor (same pivot sequence, new values, no
 * allocation).  A time integrator refactors the same pattern many times, so
 * td_sparse_lu_factor refactors whenever it can and only falls back to a full
 * factorization, with fresh pivoting, when the refactored pivots have
 * degraded (see REFACTOR_RCOND_DROP).
 */
#include "turbodiag/sparse.h"
#include "sparse/lu_path.h"

#include <float.h>
#include <stdlib.h>
#include <string.h>

#include <klu.h>

/* KLU's 32-bit interface takes int arrays; td_sparse_csc stores int32_t. */
_Static_assert(sizeof(int) == sizeof(int32_t), "KLU int must be 32 bits");

/* A refactorization reuses the pivot order chosen for earlier values.  If
 * the crude reciprocal condition number min|U_kk| / max|U_kk| (klu_rcond)
 * after a refactor has dropped below this fraction of its value at the last
 * full factorization, the old pivots no longer suit the new values (a pivot
 * has become small relative to the rest) and a full factorization with
 * fresh partial pivoting is done instead.  Three orders of magnitude leave
 * ordinary value changes (a new time step, a Newton Jacobian update) on the
 * fast path while still catching pivots that have collapsed. */
#define REFACTOR_RCOND_DROP 1e-3

/* A factorization whose klu_rcond is below machine epsilon has a pivot that
 * is round-off relative to the largest one: solves would amplify rounding
 * by more than 1/eps, so the matrix is reported as numerically singular. */
#define RCOND_SINGULAR DBL_EPSILON

/* Solves with one factorization after which the factors are copied out of
 * KLU (klu_extract) and solved by rows_solve() below: the first solve goes
 * through klu_solve, so that a factorization used once (a full Newton
 * iteration) costs no copy. */
#define FAST_SOLVE_AFTER 1

/*
 * The factors of P (R \ A) Q = L U as plain compressed columns, for the
 * solve of a time integrator, which applies one factorization thousands of
 * times to a single right-hand side: klu_solve's generic path (several
 * right-hand sides, blocks of the block triangular form, packed index and
 * value storage) costs about twice the arithmetic of the two triangular
 * solves on a 300-DOF rotor.  Used when the matrix has no off-diagonal
 * blocks in KLU's block triangular form (nzoff = 0), the case of a
 * connected rotor train; otherwise every solve goes through klu_solve.
 */
/*
 * A supernode of a triangular factor: w consecutive columns (in the order
 * of the solve: ascending for L, descending for U) whose entries outside the
 * supernode's own columns lie in the same m rows.  The row blocks below are
 * cut from them; tri_solve(), the column-oriented solve that the row blocks
 * replaced, runs on them for the benchmark and the tests (sparse/lu_path.h).  The beam nodes of a rotor
 * give supernodes of their 4-5 DOFs, so the solve reads the m row indices
 * once per supernode instead of once per entry, and updates the m gathered
 * values with w unit-stride axpy passes that the compiler vectorizes.  Each
 * entry of x receives its updates in the same column order as in the
 * column-by-column solve, so the results are the same bits.
 *
 * Storage per supernode s: columns col[s] .. in solve order (ascending from
 * col[s] for L, descending from col[s] for U), width w[s]; the entries
 * inside the supernode column by column (for L, rows below the column; for
 * U, rows above it, both in solve order), then the m[s] x w[s] block of the
 * other rows, column-major, its rows rows[ro[s] ..].
 */
typedef struct supernodes {
    int ns;
    int *col, *w, *m, *ro, *vo;
    int *rows;
    double *val;
} supernodes;

/*
 * The same factors by rows, in blocks of at most 4 consecutive rows, for
 * td_sparse_lu_solve's solve with the copied factors (see rows_solve() for
 * why).  A block of w rows
 * starts at row r0 (L: rows r0 .. r0 + w - 1, ascending; U: r0 .. r0 - w +
 * 1, descending) and is a piece of a supernode, whose inside triangle is
 * dense.  Its "near" columns are the wp rows of the block solved just before
 * it, when every row of the block has an entry in each of them (wp = 0
 * otherwise).  Each row of a block, in solve order, has "far" entries (the
 * other columns, read from memory through fi[], their number in nf[] when
 * the block has any), then wp near entries, then the entries in the
 * triangle of the rows solved before it in the block; val[] holds them in
 * that order, the order in which the column-oriented solve applies them.
 * Consecutive blocks of one kind (RB_KIND: wp, w and whether any row has
 * far entries) form a run: run s has cnt[s] blocks from row r0[s].
 */
typedef struct rowblocks {
    int nruns;
    int *r0, *cnt;
    unsigned char *kind;
    int *nf;                   /* per row of the blocks with far entries     */
    int *fi;                   /* far column indices                         */
    double *val;
} rowblocks;

#define RB_KIND(wp, w, far) (64 * (far) + 8 * (wp) + (w))

typedef struct tri_factors {
    int valid;                 /* holds the current factorization            */
    int cap_l, cap_u;          /* allocated entries of Li/Lx and Ui/Ux       */
    int *Lp, *Li;              /* L without its unit diagonal, by column     */
    double *Lx;
    int *Up, *Ui;              /* U without its diagonal, by column          */
    double *Ux;
    double *udinv;             /* 1 / U_kk                                   */
    int *P, *Q;                /* row and column permutations                */
    double *rsinv;             /* 1 / Rs[k], the row scaling (in pivot order) */
    double *x;                 /* workspace, size n                          */
    /* klu_extract's output before the diagonals are split off. */
    int *eLp, *eLi, *eUp, *eUi;
    double *eLx, *eUx, *eRs;
    /* The same factors by supernodes (see find_supernodes()), which
     * tri_solve() uses. */
    supernodes sl, su;
    /* And by row blocks, which td_sparse_lu_solve uses (rows_solve()). */
    rowblocks rl, ru;
} tri_factors;

struct td_sparse_lu {
    int n;
    int nnz;
    int *Ap, *Ai;              /* copy of the analysed pattern, to check calls */
    klu_common common;
    klu_symbolic *symbolic;
    klu_numeric *numeric;      /* NULL until the first successful factor     */
    double rcond;              /* klu_rcond of the current factorization     */
    double rcond_full;         /* klu_rcond at the last full factorization   */
    long solves;               /* solves since the last factorization        */
    td_sparse_lu_path last_path;   /* the path of the last td_sparse_lu_solve */
    tri_factors tf;
};

td_sparse_lu *td_sparse_lu_alloc(const td_sparse_csc *a, td_error *err)
{
    if (a->n_rows != a->n_cols || a->n_rows < 1) {
        td_error_set(err, TD_EINVAL, "sparse LU: matrix must be square and non-empty (got %ld x %ld)",
                     (long)a->n_rows, (long)a->n_cols);
        return NULL;
    }
    td_sparse_lu *lu = calloc(1, sizeof *lu);
    int n = a->n_cols, nz = td_sparse_csc_nnz(a);
    if (lu != NULL) {
        lu->Ap = malloc(((size_t)n + 1) * sizeof *lu->Ap);
        lu->Ai = malloc(((size_t)nz > 0 ? (size_t)nz : 1) * sizeof *lu->Ai);
    }
    if (lu == NULL || lu->Ap == NULL || lu->Ai == NULL) {
        td_sparse_lu_free(lu);
        td_error_set(err, TD_ENOMEM, "sparse LU: out of memory for a %d x %d pattern", n, n);
        return NULL;
    }
    lu->n = n;
    lu->nnz = nz;
    memcpy(lu->Ap, a->Ap, ((size_t)n + 1) * sizeof *lu->Ap);
    memcpy(lu->Ai, a->Ai, (size_t)nz * sizeof *lu->Ai);
    klu_defaults(&lu->common);
    lu->symbolic = klu_analyze(n, lu->Ap, lu->Ai, &lu->common);
    if (lu->symbolic == NULL) {
        td_status code = lu->common.status == KLU_OUT_OF_MEMORY ? TD_ENOMEM : TD_EINVAL;
        td_error_set(err, code, "sparse LU: symbolic analysis of the %d x %d pattern failed (KLU status %d)",
                     n, n, lu->common.status);
        td_sparse_lu_free(lu);
        return NULL;
    }
    return lu;
}

static void sn_free(supernodes *sn)
{
    free(sn->col);
    free(sn->w);
    free(sn->m);
    free(sn->ro);
    free(sn->vo);
    free(sn->rows);
    free(sn->val);
    memset(sn, 0, sizeof *sn);
}

/* Sorts the entries of each column of a split factor by row (KLU leaves
 * them in its own order), insertion sort: the columns are short. */
static void sort_columns(int n, const int *Cp, int *Ci, double *Cx)
{
    for (int k = 0; k < n; k++)
        for (int p = Cp[k] + 1; p < Cp[k + 1]; p++) {
            const int r = Ci[p];
            const double v = Cx[p];
            int q = p;
            for (; q > Cp[k] && Ci[q - 1] > r; q--) {
                Ci[q] = Ci[q - 1];
                Cx[q] = Cx[q - 1];
            }
            Ci[q] = r;
            Cx[q] = v;
        }
}

/* Supernodes of a split factor with sorted columns (Cp, Ci, Cx, diagonal
 * removed): lower = 1 for L (solve order ascending, entries below the
 * diagonal), 0 for U (descending, entries above).  Column j + dir (dir = +1
 * for L, -1 for U) joins the supernode of column j when the entries of
 * column j are exactly row j + dir and the rows of column j + dir: then all
 * columns of the supernode share the rows outside it.  0 when out of
 * memory. */
static int find_supernodes(int n, const int *Cp, const int *Ci, const double *Cx, int lower,
                           supernodes *sn)
{
    sn_free(sn);
    const size_t nn = (size_t)n, nz = (size_t)Cp[n] > 0 ? (size_t)Cp[n] : 1;
    sn->col = malloc(nn * sizeof *sn->col);
    sn->w = malloc(nn * sizeof *sn->w);
    sn->m = malloc(nn * sizeof *sn->m);
    sn->ro = malloc(nn * sizeof *sn->ro);
    sn->vo = malloc(nn * sizeof *sn->vo);
    sn->rows = malloc(nz * sizeof *sn->rows);
    sn->val = malloc(nz * sizeof *sn->val);
    if (!sn->col || !sn->w || !sn->m || !sn->ro || !sn->vo || !sn->rows || !sn->val) {
        sn_free(sn);
        return 0;
    }
    const int dir = lower ? 1 : -1;
    int nr = 0, nv = 0, ns = 0;
    for (int j0 = lower ? 0 : n - 1; lower ? j0 < n : j0 >= 0;) {
        int w = 1;
        for (;;) {
            const int j = j0 + dir * (w - 1), jn = j + dir;
            if (jn < 0 || jn >= n)
                break;
            const int len = Cp[j + 1] - Cp[j], lenn = Cp[jn + 1] - Cp[jn];
            if (len != lenn + 1)
                break;
            /* Row jn is the first entry of column j for L, the last for U;
             * the other entries of column j must be those of column jn. */
            const int pj = lower ? Cp[j] + 1 : Cp[j];
            const int pd = lower ? Cp[j] : Cp[j + 1] - 1;
            if (Ci[pd] != jn || memcmp(Ci + pj, Ci + Cp[jn], (size_t)lenn * sizeof *Ci) != 0)
                break;
            w++;
        }
        const int last = j0 + dir * (w - 1);
        const int m = Cp[last + 1] - Cp[last];
        sn->col[ns] = j0;
        sn->w[ns] = w;
        sn->m[ns] = m;
        sn->ro[ns] = nr;
        sn->vo[ns] = nv;
        /* Entries inside the supernode: column jl has w - 1 - jl of them,
         * in solve order (for L ascending rows, right after the diagonal;
         * for U descending rows, just above it). */
        for (int jl = 0; jl < w; jl++) {
            const int j = j0 + dir * jl, inside = w - 1 - jl;
            for (int t = 0; t < inside; t++)
                sn->val[nv++] = lower ? Cx[Cp[j] + t] : Cx[Cp[j + 1] - 1 - t];
        }
        /* The other rows, those of the last column, and the block. */
        memcpy(sn->rows + nr, Ci + Cp[last], (size_t)m * sizeof *Ci);
        nr += m;
        for (int jl = 0; jl < w; jl++) {
            const int j = j0 + dir * jl, p0 = lower ? Cp[j] + (w - 1 - jl) : Cp[j];
            memcpy(sn->val + nv, Cx + p0, (size_t)m * sizeof *Cx);
            nv += m;
        }
        ns++;
        j0 = last + dir;
    }
    sn->ns = ns;
    return 1;
}

static void rb_free(rowblocks *rb)
{
    free(rb->r0);
    free(rb->cnt);
    free(rb->kind);
    free(rb->nf);
    free(rb->fi);
    free(rb->val);
    memset(rb, 0, sizeof *rb);
}

/* The widest block: the supernodes of a 4-DOF beam node, and as many
 * values as the 16 SSE registers hold beside the near ones and the sums. */
#define RB_MAX 4

/* Row blocks (see struct rowblocks) of a split factor with sorted columns
 * (Cp, Ci, Cx, diagonal removed) and its supernodes sn; lower as for
 * find_supernodes().  0 when out of memory or when a supernode's triangle
 * is not dense (it always is: then the column path serves the solves). */
static int find_rowblocks(int n, const int *Cp, const int *Ci, const double *Cx, int lower,
                          const supernodes *sn, rowblocks *rb)
{
    rb_free(rb);
    const size_t nn = (size_t)n, nz = (size_t)Cp[n] > 0 ? (size_t)Cp[n] : 1;
    int *Rp = calloc(nn + 1, sizeof *Rp), *Rc = malloc(nz * sizeof *Rc);
    int *next = malloc(nn * sizeof *next);
    double *Rv = malloc(nz * sizeof *Rv);
    rb->r0 = malloc(nn * sizeof *rb->r0);
    rb->cnt = malloc(nn * sizeof *rb->cnt);
    rb->kind = malloc(nn * sizeof *rb->kind);
    rb->nf = malloc(nn * sizeof *rb->nf);
    rb->fi = malloc(nz * sizeof *rb->fi);
    rb->val = malloc(nz * sizeof *rb->val);
    int ok = Rp && Rc && next && Rv && rb->r0 && rb->cnt && rb->kind && rb->nf && rb->fi && rb->val;
    if (ok) {
        /* The transpose: rows with their columns ascending. */
        for (int p = 0; p < Cp[n]; p++)
            Rp[Ci[p] + 1]++;
        for (int k = 0; k < n; k++)
            Rp[k + 1] += Rp[k];
        memcpy(next, Rp, nn * sizeof *next);
        for (int c = 0; c < n; c++)
            for (int p = Cp[c]; p < Cp[c + 1]; p++) {
                const int q = next[Ci[p]]++;
                Rc[q] = c;
                Rv[q] = Cx[p];
            }
    }
    const int dir = lower ? 1 : -1;
    int nb = 0, nv = 0, nfi = 0, nrow = 0, wprev = 0;
    for (int s = 0; ok && s < sn->ns; s++)
        for (int off = 0; ok && off < sn->w[s]; off += RB_MAX) {
            const int r0 = sn->col[s] + dir * off;
            const int w = sn->w[s] - off < RB_MAX ? sn->w[s] - off : RB_MAX;
            /* Near: every row has an entry in each of the wprev rows solved
             * just before (r0 - wprev .. r0 - 1 for L, r0 + 1 .. r0 + wprev
             * for U); triangle: row i of the block has i entries among the
             * block's rows solved before it. */
            int wp = wprev;
            for (int i = 0; i < w; i++) {
                const int r = r0 + dir * i;
                int near = 0, tri = 0;
                for (int p = Rp[r]; p < Rp[r + 1]; p++) {
                    const int d = dir * (Rc[p] - r0);   /* > 0 after r0 in solve order */
                    near += d < 0 && d >= -wprev;
                    tri += d >= 0;
                }
                if (near != wprev)
                    wp = 0;
                if (tri != i)
                    ok = 0;
            }
            int far = 0;
            for (int i = 0; i < w; i++) {
                const int r = r0 + dir * i;
                far |= Rp[r + 1] - Rp[r] > wp + i;
            }
            for (int i = 0; ok && i < w; i++) {
                const int r = r0 + dir * i, len = Rp[r + 1] - Rp[r];
                /* In solve order: L's row ascending, U's descending, which
                 * puts far, near and triangle entries in that order. */
                for (int t = 0; t < len; t++)
                    rb->val[nv + t] = lower ? Rv[Rp[r] + t] : Rv[Rp[r + 1] - 1 - t];
                const int nfar = len - wp - i;
                for (int t = 0; t < nfar; t++)
                    rb->fi[nfi + t] = lower ? Rc[Rp[r] + t] : Rc[Rp[r + 1] - 1 - t];
                if (far)
                    rb->nf[nrow++] = nfar;
                nv += len;
                nfi += nfar;
            }
            const unsigned char kind = (unsigned char)RB_KIND(wp, w, far);
            if (nb > 0 && rb->kind[nb - 1] == kind) {
                rb->cnt[nb - 1]++;
            } else {
                rb->r0[nb] = r0;
                rb->cnt[nb] = 1;
                rb->kind[nb++] = kind;
            }
            wprev = w;
        }
    rb->nruns = nb;
    free(Rp);
    free(Rc);
    free(Rv);
    free(next);
    if (!ok)
        rb_free(rb);
    return ok;
}

static void tri_free(tri_factors *t)
{
    free(t->Lp);
    free(t->Li);
    free(t->Lx);
    free(t->Up);
    free(t->Ui);
    free(t->Ux);
    free(t->udinv);
    free(t->P);
    free(t->Q);
    free(t->rsinv);
    free(t->x);
    free(t->eLp);
    free(t->eLi);
    free(t->eUp);
    free(t->eUi);
    free(t->eLx);
    free(t->eUx);
    free(t->eRs);
    sn_free(&t->sl);
    sn_free(&t->su);
    rb_free(&t->rl);
    rb_free(&t->ru);
    memset(t, 0, sizeof *t);
}

/* Copy the current factors into lu->tf.  0 when they cannot be used (off-
 * diagonal blocks, or out of memory: klu_solve then serves every solve). */
static int tri_extract(td_sparse_lu *lu)
{
    tri_factors *t = &lu->tf;
    klu_numeric *nu = lu->numeric;
    const size_t n = (size_t)lu->n;
    t->valid = 0;
    if (nu->nzoff != 0)
        return 0;
    if (t->x == NULL) {
        t->Lp = malloc((n + 1) * sizeof *t->Lp);
        t->Up = malloc((n + 1) * sizeof *t->Up);
        t->eLp = malloc((n + 1) * sizeof *t->eLp);
        t->eUp = malloc((n + 1) * sizeof *t->eUp);
        t->udinv = malloc(n * sizeof *t->udinv);
        t->P = malloc(n * sizeof *t->P);
        t->Q = malloc(n * sizeof *t->Q);
        t->rsinv = malloc(n * sizeof *t->rsinv);
        t->eRs = malloc(n * sizeof *t->eRs);
        t->x = malloc(n * sizeof *t->x);
        if (!t->Lp || !t->Up || !t->eLp || !t->eUp || !t->udinv || !t->P || !t->Q ||
            !t->rsinv || !t->eRs || !t->x) {
            tri_free(t);
            return 0;
        }
    }
    if (nu->lnz > t->cap_l || nu->unz > t->cap_u) {
        size_t nl = (size_t)nu->lnz, nuu = (size_t)nu->unz;
        free(t->Li);
        free(t->Lx);
        free(t->eLi);
        free(t->eLx);
        free(t->Ui);
        free(t->Ux);
        free(t->eUi);
        free(t->eUx);
        t->Li = malloc(nl * sizeof *t->Li);
        t->Lx = malloc(nl * sizeof *t->Lx);
        t->eLi = malloc(nl * sizeof *t->eLi);
        t->eLx = malloc(nl * sizeof *t->eLx);
        t->Ui = malloc(nuu * sizeof *t->Ui);
        t->Ux = malloc(nuu * sizeof *t->Ux);
        t->eUi = malloc(nuu * sizeof *t->eUi);
        t->eUx = malloc(nuu * sizeof *t->eUx);
        if (!t->Li || !t->Lx || !t->eLi || !t->eLx || !t->Ui || !t->Ux || !t->eUi || !t->eUx) {
            tri_free(t);
            return 0;
        }
        t->cap_l = nu->lnz;
        t->cap_u = nu->unz;
    }
    if (!klu_extract(nu, lu->symbolic, t->eLp, t->eLi, t->eLx, t->eUp, t->eUi, t->eUx, NULL,
                     NULL, NULL, t->P, t->Q, t->eRs, NULL, &lu->common))
        return 0;
    /* Split off the diagonals: L's is one, U's is applied as a product
     * with its reciprocal. */
    int nl = 0, nuu = 0;
    for (int k = 0; k < lu->n; k++) {
        t->Lp[k] = nl;
        for (int p = t->eLp[k]; p < t->eLp[k + 1]; p++)
            if (t->eLi[p] != k) {
                t->Li[nl] = t->eLi[p];
                t->Lx[nl++] = t->eLx[p];
            }
        t->Up[k] = nuu;
        double d = 0.0;
        for (int p = t->eUp[k]; p < t->eUp[k + 1]; p++)
            if (t->eUi[p] != k) {
                t->Ui[nuu] = t->eUi[p];
                t->Ux[nuu++] = t->eUx[p];
            } else {
                d = t->eUx[p];
            }
        if (!(d != 0.0))
            return 0;
        t->udinv[k] = 1.0 / d;
        t->rsinv[k] = 1.0 / t->eRs[k];
    }
    t->Lp[lu->n] = nl;
    t->Up[lu->n] = nuu;
    sort_columns(lu->n, t->Lp, t->Li, t->Lx);
    sort_columns(lu->n, t->Up, t->Ui, t->Ux);
    if (!find_supernodes(lu->n, t->Lp, t->Li, t->Lx, 1, &t->sl) ||
        !find_supernodes(lu->n, t->Up, t->Ui, t->Ux, 0, &t->su) ||
        !find_rowblocks(lu->n, t->Lp, t->Li, t->Lx, 1, &t->sl, &t->rl) ||
        !find_rowblocks(lu->n, t->Up, t->Ui, t->Ux, 0, &t->su, &t->ru))
        return 0;
    t->valid = 1;
    return 1;
}

/* One supernode of the forward solve with L: its w columns from f, the
 * entries inside it (v, w (w - 1) / 2 of them), then the m x w block of
 * the other rows.  Called with a constant w for the common widths, so that
 * the compiler keeps the supernode's values of x in registers. */
static inline void sn_lower(double *restrict x, int f, int w, const double *restrict v,
                            const int *restrict rows, int m)
{
    for (int jl = 0; jl < w - 1; jl++) {
        const double xj = x[f + jl];
        for (int il = jl + 1; il < w; il++)
            x[f + il] -= *v++ * xj;
    }
    const double *restrict xs = x + f;
    for (int i = 0; i < m; i++) {
        double t = x[rows[i]];
        for (int jl = 0; jl < w; jl++)
            t -= v[jl * m + i] * xs[jl];
        x[rows[i]] = t;
    }
}

/* One supernode of the backward solve with U: columns h, h - 1, ..., each
 * divided by its pivot once its updates are in, then the block. */
static inline void sn_upper(double *restrict x, const double *restrict udinv, int h, int w,
                            const double *restrict v, const int *restrict rows, int m)
{
    for (int jl = 0; jl < w; jl++) {
        const double xj = x[h - jl] * udinv[h - jl];
        x[h - jl] = xj;
        for (int il = jl + 1; il < w; il++)
            x[h - il] -= *v++ * xj;
    }
    for (int i = 0; i < m; i++) {
        double t = x[rows[i]];
        for (int jl = 0; jl < w; jl++)
            t -= v[jl * m + i] * x[h - jl];
        x[rows[i]] = t;
    }
}

/* b = A^-1 b from the copied factors: x = P (R \ b), L y = x, U z = y,
 * b = Q z (the column-oriented triangular solves of klu_solve, by
 * supernodes). */
static void tri_solve(tri_factors *t, int n, double *b)
{
    double *restrict x = t->x;
    const int *restrict P = t->P, *restrict Q = t->Q;
    const double *restrict rsinv = t->rsinv;
    for (int k = 0; k < n; k++)
        x[k] = b[P[k]] * rsinv[k];
    const supernodes *sl = &t->sl;
    for (int s = 0; s < sl->ns; s++) {
        const int f = sl->col[s], m = sl->m[s];
        const double *v = sl->val + sl->vo[s];
        const int *rows = sl->rows + sl->ro[s];
        switch (sl->w[s]) {
        case 1: sn_lower(x, f, 1, v, rows, m); break;
        case 2: sn_lower(x, f, 2, v, rows, m); break;
        case 4: sn_lower(x, f, 4, v, rows, m); break;
        default: sn_lower(x, f, sl->w[s], v, rows, m); break;
        }
    }
    const supernodes *su = &t->su;
    const double *restrict udinv = t->udinv;
    for (int s = 0; s < su->ns; s++) {
        const int h = su->col[s], m = su->m[s];
        const double *v = su->val + su->vo[s];
        const int *rows = su->rows + su->ro[s];
        switch (su->w[s]) {
        case 1: sn_upper(x, udinv, h, 1, v, rows, m); break;
        case 2: sn_upper(x, udinv, h, 2, v, rows, m); break;
        case 4: sn_upper(x, udinv, h, 4, v, rows, m); break;
        default: sn_upper(x, udinv, h, su->w[s], v, rows, m); break;
        }
    }
    for (int k = 0; k < n; k++)
        b[Q[k]] = x[k];
}

/*
 * The solve by rows.  The column-oriented solve of a rotor train is bound by
 * latency, not by its arithmetic: each row of a beam node needs the rows of
 * the node before it, and their values went through memory (a store, then
 * a load of the same address, whose forwarding costs about ten cycles on
 * this machine) between one supernode and the next.  By rows, a block keeps
 * the values it computes in registers and hands the next block its own
 * (q below, "near" entries), so that the chain through the train runs at
 * the latency of one multiplication and one subtraction per row.  Only the
 * other ("far") entries are read from x, values computed long before.
 *
 * The order of the arithmetic is that of the column-oriented solve: row r
 * of L starts from (P (R \ b))_r and subtracts L_rc x_c for its columns c
 * in ascending order, as the columns of the column solve reach it; row r of
 * U starts from that result, subtracts U_rc z_c for its columns in
 * descending order, then multiplies by 1 / U_rr.  So the results are the
 * same bits as tri_solve()'s (test_sparse checks that).
 */
/* The block kernels must be inlined with their constant widths for q and y
 * to stay in registers; GCC's heuristics leave some out of line. */
#ifdef __GNUC__
#define TD_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define TD_ALWAYS_INLINE inline
#endif

typedef struct rb_cursor {
    const int *nf, *fi;
    const double *v;
} rb_cursor;

/* q[j] holds the value of the row solved j + 1 rows before the block's
 * first (L: row r0 - 1 - j; U: row r0 + 1 + j).  After a block of w rows
 * whose values are y[0 .. w - 1] in solve order it moves on by w. */
static TD_ALWAYS_INLINE void rb_shift(double q[RB_MAX], const double y[RB_MAX], int w)
{
    double nq[RB_MAX];
    for (int j = 0; j < RB_MAX; j++)
        nq[j] = j < w ? y[w - 1 - j] : q[j - w];
    for (int j = 0; j < RB_MAX; j++)
        q[j] = nq[j];
}

/* One block of rows, wp near entries per row.  Of L (upper = 0): rows r0
 * .. r0 + w - 1, each starting from b[perm[r]] times scale[r] (P and the
 * reciprocal row scales).  Of U (upper = 1): rows r0, r0 - 1, .. r0 - w +
 * 1, each starting from x[r], multiplied by scale[r] (the reciprocal
 * pivot) once its updates are in, and stored into b[perm[r]] (Q, the
 * caller's order) as well.  Called with constant wp, w, far and upper, so
 * that q and y live in registers and the branches fold away. */
static TD_ALWAYS_INLINE void rb_rows(double *restrict x, double *restrict b,
                                     const int *restrict perm, const double *restrict scale,
                                     int r0, int wp, int w, int far, int upper,
                                     double q[RB_MAX], rb_cursor *c)
{
    double y[RB_MAX] = {0.0, 0.0, 0.0, 0.0};
    const int *restrict nf = c->nf, *restrict fi = c->fi;
    const double *restrict v = c->v;
#pragma GCC unroll 4
    for (int i = 0; i < w; i++) {
        const int r = upper ? r0 - i : r0 + i, nfar = far ? *nf++ : 0;
        double t = upper ? x[r] : b[perm[r]] * scale[r];
#pragma GCC unroll 1
        for (int k = 0; k < nfar; k++)
            t -= v[k] * x[fi[k]];
        v += nfar;
        fi += nfar;
#pragma GCC unroll 4
        for (int j = 0; j < wp; j++)
            t -= v[j] * q[wp - 1 - j];
        v += wp;
#pragma GCC unroll 4
        for (int j = 0; j < i; j++)
            t -= v[j] * y[j];
        v += i;
        if (upper)
            t *= scale[r];
        y[i] = t;
        x[r] = t;
        if (upper)
            b[perm[r]] = t;
    }
    rb_shift(q, y, w);
    c->nf = nf;
    c->fi = fi;
    c->v = v;
}

/* Every kind of block, each with its constant widths. */
#define RB_ALL_W(F, wp, far) F(wp, 1, far) F(wp, 2, far) F(wp, 3, far) F(wp, 4, far)
#define RB_ALL_F(F, wp) RB_ALL_W(F, wp, 0) RB_ALL_W(F, wp, 1)
#define RB_ALL(F) RB_ALL_F(F, 0) RB_ALL_F(F, 1) RB_ALL_F(F, 2) RB_ALL_F(F, 3) RB_ALL_F(F, 4)

/* b = A^-1 b by row blocks: the same arithmetic as tri_solve(). */
static void rows_solve(tri_factors *t, double *b)
{
    double *restrict x = t->x;
    const int *restrict P = t->P, *restrict Q = t->Q;
    const double *restrict rsinv = t->rsinv, *restrict udinv = t->udinv;
    double q[RB_MAX] = {0.0, 0.0, 0.0, 0.0};
    const rowblocks *rl = &t->rl, *ru = &t->ru;
    rb_cursor c = {rl->nf, rl->fi, rl->val};
    for (int s = 0; s < rl->nruns; s++) {
        const int r0 = rl->r0[s], cnt = rl->cnt[s], k = rl->kind[s];
        switch (k) {
#define RB_L(wp, w, far)                                                                   \
    case RB_KIND(wp, w, far):                                                              \
        for (int i = 0; i < cnt; i++)                                                      \
            rb_rows(x, b, P, rsinv, r0 + (w) * i, wp, w, far, 0, q, &c);                   \
        break;
        RB_ALL(RB_L)
        default: break; /* every kind is above */
        }
    }
    c = (rb_cursor){ru->nf, ru->fi, ru->val};
    for (int j = 0; j < RB_MAX; j++)
        q[j] = 0.0;
    for (int s = 0; s < ru->nruns; s++) {
        const int r0 = ru->r0[s], cnt = ru->cnt[s], k = ru->kind[s];
        switch (k) {
#define RB_U(wp, w, far)                                                                   \
    case RB_KIND(wp, w, far):                                                              \
        for (int i = 0; i < cnt; i++)                                                      \
            rb_rows(x, b, Q, udinv, r0 - (w) * i, wp, w, far, 1, q, &c);                   \
        break;
        RB_ALL(RB_U)
        default: break; /* every kind is above */
        }
    }
}

void td_sparse_lu_free(td_sparse_lu *lu)
{
    if (lu == NULL)
        return;
    tri_free(&lu->tf);
    if (lu->numeric != NULL)
        klu_free_numeric(&lu->numeric, &lu->common);
    if (lu->symbolic != NULL)
        klu_free_symbolic(&lu->symbolic, &lu->common);
    free(lu->Ap);
    free(lu->Ai);
    free(lu);
}

/* Message for a failed KLU numeric call. */
static td_status factor_error(td_sparse_lu *lu, td_error *err)
{
    if (lu->common.status == KLU_SINGULAR)
        return td_error_set(err, TD_ESINGULAR,
                            "sparse LU: %d x %d matrix is singular (zero pivot in column %d)",
                            lu->n, lu->n, lu->common.singular_col);
    if (lu->common.status == KLU_OUT_OF_MEMORY)
        return td_error_set(err, TD_ENOMEM, "sparse LU: out of memory factoring a %d x %d matrix",
                            lu->n, lu->n);
    return td_error_set(err, TD_EINTERNAL, "sparse LU: KLU failed with status %d on a %d x %d matrix",
                        lu->common.status, lu->n, lu->n);
}

/* Full factorization with fresh pivoting. */
static td_status full_factor(td_sparse_lu *lu, const td_sparse_csc *a, td_error *err)
{
    if (lu->numeric != NULL)
        klu_free_numeric(&lu->numeric, &lu->common);
    lu->numeric = klu_factor(a->Ap, a->Ai, a->Ax, lu->symbolic, &lu->common);
    if (lu->numeric == NULL)
        return factor_error(lu, err);
    klu_rcond(lu->symbolic, lu->numeric, &lu->common);
    lu->rcond = lu->rcond_full = lu->common.rcond;
    return TD_OK;
}

td_status td_sparse_lu_factor(td_sparse_lu *lu, const td_sparse_csc *a, td_error *err)
{
    if (a->n_cols != lu->n || a->n_rows != lu->n || td_sparse_csc_nnz(a) != lu->nnz ||
        memcmp(a->Ap, lu->Ap, ((size_t)lu->n + 1) * sizeof *lu->Ap) != 0 ||
        memcmp(a->Ai, lu->Ai, (size_t)lu->nnz * sizeof *lu->Ai) != 0)
        return td_error_set(err, TD_EINVAL,
                            "sparse LU: matrix pattern differs from the one analysed at alloc "
                            "(%d x %d, %d entries)", lu->n, lu->n, lu->nnz);
    td_status s;
    lu->tf.valid = 0;
    lu->solves = 0;
    if (lu->numeric == NULL) {
        s = full_factor(lu, a, err);
    } else if (!klu_refactor(a->Ap, a->Ai, a->Ax, lu->symbolic, lu->numeric, &lu->common)) {
        /* A zero pivot in the old order: new pivoting may still succeed. */
        s = full_factor(lu, a, err);
    } else {
        klu_rcond(lu->symbolic, lu->numeric, &lu->common);
        lu->rcond = lu->common.rcond;
        s = TD_OK;
        if (!(lu->rcond >= REFACTOR_RCOND_DROP * lu->rcond_full))
            s = full_factor(lu, a, err);
    }
    if (s != TD_OK) {
        /* Leave no half-defined factors behind for td_sparse_lu_solve. */
        if (lu->numeric != NULL)
            klu_free_numeric(&lu->numeric, &lu->common);
        return s;
    }
    if (!(lu->rcond >= RCOND_SINGULAR)) {
        klu_free_numeric(&lu->numeric, &lu->common);
        return td_error_set(err, TD_ESINGULAR,
                            "sparse LU: %d x %d matrix is numerically singular "
                            "(pivot ratio min|U_kk|/max|U_kk| = %.3g < %.3g)",
                            lu->n, lu->n, lu->rcond, RCOND_SINGULAR);
    }
    return TD_OK;
}

td_status td_sparse_lu_solve(td_sparse_lu *lu, double *b, td_error *err)
{
    if (lu->numeric == NULL)
        return td_error_set(err, TD_EUSAGE,
                            "sparse LU: solve called without a successful factorization");
    if (lu->solves++ == FAST_SOLVE_AFTER)
        (void)tri_extract(lu);
    if (lu->tf.valid) {
        lu->last_path = TD_SPARSE_LU_PATH_ROWS;
        rows_solve(&lu->tf, b);
        return TD_OK;
    }
    lu->last_path = TD_SPARSE_LU_PATH_KLU;
    if (!klu_solve(lu->symbolic, lu->numeric, lu->n, 1, b, &lu->common))
        return td_error_set(err, TD_EINTERNAL, "sparse LU: KLU solve failed with status %d",
                            lu->common.status);
    return TD_OK;
}

td_status td_sparse_lu_solve_path(td_sparse_lu *lu, td_sparse_lu_path path, double *b,
                                  td_error *err)
{
    if (lu->numeric == NULL)
        return td_error_set(err, TD_EUSAGE,
                            "sparse LU: solve called without a successful factorization");
    if (path == TD_SPARSE_LU_PATH_KLU) {
        if (!klu_solve(lu->symbolic, lu->numeric, lu->n, 1, b, &lu->common))
            return td_error_set(err, TD_EINTERNAL, "sparse LU: KLU solve failed with status %d",
                                lu->common.status);
        return TD_OK;
    }
    if (!lu->tf.valid && !tri_extract(lu))
        return td_error_set(err, TD_EUSAGE,
                            "sparse LU: no copied factors for this %d x %d matrix (its block "
                            "triangular form has off-diagonal blocks)", lu->n, lu->n);
    if (path == TD_SPARSE_LU_PATH_COLUMNS)
        tri_solve(&lu->tf, lu->n, b);
    else
        rows_solve(&lu->tf, b);
    return TD_OK;
}

td_sparse_lu_path td_sparse_lu_last_path(const td_sparse_lu *lu)
{
    return lu->last_path;
}

td_status td_sparse_lu_solve_t(td_sparse_lu *lu, double *b, td_error *err)
{
    if (lu->numeric == NULL)
        return td_error_set(err, TD_EUSAGE,
                            "sparse LU: transposed solve called without a successful "
                            "factorization");
    if (!klu_tsolve(lu->symbolic, lu->numeric, lu->n, 1, b, &lu->common))
        return td_error_set(err, TD_EINTERNAL, "sparse LU: KLU transposed solve failed with status %d",
                            lu->common.status);
    return TD_OK;
}

double td_sparse_lu_rcond(const td_sparse_lu *lu)
{
    return lu->numeric != NULL ? lu->rcond : 0.0;
}
