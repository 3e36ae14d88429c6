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
 * KLU (klu_extract) and solved by tri_solve() below: the first solve goes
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
    t->valid = 1;
    return 1;
}

/* b = A^-1 b from the copied factors: x = P (R \ b), L y = x, U z = y,
 * b = Q z (column-oriented triangular solves, as in klu_solve). */
static void tri_solve(tri_factors *t, int n, double *b)
{
    double *restrict x = t->x;
    const int *restrict P = t->P, *restrict Q = t->Q;
    const double *restrict rsinv = t->rsinv;
    for (int k = 0; k < n; k++)
        x[k] = b[P[k]] * rsinv[k];
    const int *restrict Lp = t->Lp, *restrict Li = t->Li;
    const double *restrict Lx = t->Lx;
    for (int k = 0; k < n; k++) {
        const double xk = x[k];
        for (int p = Lp[k]; p < Lp[k + 1]; p++)
            x[Li[p]] -= Lx[p] * xk;
    }
    const int *restrict Up = t->Up, *restrict Ui = t->Ui;
    const double *restrict Ux = t->Ux, *restrict udinv = t->udinv;
    for (int k = n - 1; k >= 0; k--) {
        const double xk = x[k] * udinv[k];
        x[k] = xk;
        for (int p = Up[k]; p < Up[k + 1]; p++)
            x[Ui[p]] -= Ux[p] * xk;
    }
    for (int k = 0; k < n; k++)
        b[Q[k]] = x[k];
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
        tri_solve(&lu->tf, lu->n, b);
        return TD_OK;
    }
    if (!klu_solve(lu->symbolic, lu->numeric, lu->n, 1, b, &lu->common))
        return td_error_set(err, TD_EINTERNAL, "sparse LU: KLU solve failed with status %d",
                            lu->common.status);
    return TD_OK;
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
