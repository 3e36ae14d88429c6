/*
 * Triplet assembly and compressed-column matrices (see turbodiag/sparse.h).
 *
 * Conversion from triplets is two counting sorts (by row, then stably by
 * column), so that row indices come out sorted in every column without a
 * comparison sort, followed by summing adjacent duplicates.  Explicitly
 * stored zeros are kept: the pattern, not the values, is what the sparse LU
 * analyses, and a model that assembles a zero today may change it later.
 */
#include "turbodiag/sparse.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Smallest capacity a triplet starts with, so that tiny hints still leave
 * room for a few appends before the first growth. */
#define TRIPLET_MIN_CAP 16

td_sparse_triplet *td_sparse_triplet_alloc(int32_t n_rows, int32_t n_cols, size_t cap_hint, td_error *err)
{
    if (n_rows < 0 || n_cols < 0) {
        td_error_set(err, TD_EINVAL, "triplet: matrix size must be >= 0 (got %ld x %ld)",
                     (long)n_rows, (long)n_cols);
        return NULL;
    }
    td_sparse_triplet *t = calloc(1, sizeof *t);
    size_t cap = cap_hint < TRIPLET_MIN_CAP ? TRIPLET_MIN_CAP : cap_hint;
    if (t != NULL) {
        t->i = malloc(cap * sizeof *t->i);
        t->j = malloc(cap * sizeof *t->j);
        t->x = malloc(cap * sizeof *t->x);
    }
    if (t == NULL || t->i == NULL || t->j == NULL || t->x == NULL) {
        td_sparse_triplet_free(t);
        td_error_set(err, TD_ENOMEM, "triplet: out of memory for %zu entries", cap);
        return NULL;
    }
    t->n_rows = n_rows;
    t->n_cols = n_cols;
    t->cap = cap;
    return t;
}

void td_sparse_triplet_free(td_sparse_triplet *t)
{
    if (t == NULL)
        return;
    free(t->i);
    free(t->j);
    free(t->x);
    free(t);
}

/* Make room for `extra` more entries, doubling the capacity. */
static td_status triplet_reserve(td_sparse_triplet *t, size_t extra, td_error *err)
{
    if (t->nnz + extra <= t->cap)
        return TD_OK;
    /* CSC indices are int32_t, so more entries could never be converted. */
    if (extra > (size_t)INT32_MAX || t->nnz + extra > (size_t)INT32_MAX)
        return td_error_set(err, TD_ERANGE, "triplet: more than %ld entries", (long)INT32_MAX);
    size_t cap = t->cap;
    while (cap < t->nnz + extra)
        cap *= 2;
    int32_t *ni = realloc(t->i, cap * sizeof *ni);
    if (ni != NULL)
        t->i = ni;
    int32_t *nj = realloc(t->j, cap * sizeof *nj);
    if (nj != NULL)
        t->j = nj;
    double *nx = realloc(t->x, cap * sizeof *nx);
    if (nx != NULL)
        t->x = nx;
    if (ni == NULL || nj == NULL || nx == NULL)
        return td_error_set(err, TD_ENOMEM, "triplet: out of memory growing to %zu entries", cap);
    t->cap = cap;
    return TD_OK;
}

static td_status triplet_check(const td_sparse_triplet *t, int32_t i, int32_t j, double x, td_error *err)
{
    if (i < 0 || i >= t->n_rows || j < 0 || j >= t->n_cols)
        return td_error_set(err, TD_ERANGE,
                            "triplet: entry (%ld,%ld) outside the %ld x %ld matrix", (long)i,
                            (long)j, (long)t->n_rows, (long)t->n_cols);
    if (!isfinite(x))
        return td_error_set(err, TD_EINVAL, "triplet: entry (%ld,%ld) is not finite (got %g)",
                            (long)i, (long)j, x);
    return TD_OK;
}

td_status td_sparse_triplet_add(td_sparse_triplet *t, int32_t i, int32_t j, double x, td_error *err)
{
    td_status s = triplet_check(t, i, j, x, err);
    if (s == TD_OK)
        s = triplet_reserve(t, 1, err);
    if (s != TD_OK)
        return s;
    t->i[t->nnz] = i;
    t->j[t->nnz] = j;
    t->x[t->nnz] = x;
    t->nnz++;
    return TD_OK;
}

td_status td_sparse_triplet_add_block(td_sparse_triplet *t, const int32_t ri[], const int32_t cj[], int nr,
                               int nc, const double *blk, td_error *err)
{
    if (nr < 0 || nc < 0)
        return td_error_set(err, TD_EINVAL, "triplet: block size must be >= 0 (got %d x %d)",
                            nr, nc);
    /* Validate the whole block first so that a bad entry leaves t unchanged. */
    for (int a = 0; a < nr; a++)
        for (int b = 0; b < nc; b++) {
            td_status s = triplet_check(t, ri[a], cj[b], blk[(size_t)a * (size_t)nc + (size_t)b],
                                        err);
            if (s != TD_OK)
                return s;
        }
    td_status s = triplet_reserve(t, (size_t)nr * (size_t)nc, err);
    if (s != TD_OK)
        return s;
    for (int a = 0; a < nr; a++)
        for (int b = 0; b < nc; b++) {
            t->i[t->nnz] = ri[a];
            t->j[t->nnz] = cj[b];
            t->x[t->nnz] = blk[(size_t)a * (size_t)nc + (size_t)b];
            t->nnz++;
        }
    return TD_OK;
}

/* An empty CSC of the given size with room for nnz entries. */
static td_sparse_csc *csc_alloc(int32_t n_rows, int32_t n_cols, size_t nnz, td_error *err)
{
    td_sparse_csc *a = calloc(1, sizeof *a);
    /* malloc(0) may return NULL; keep at least one element. */
    size_t cap = nnz > 0 ? nnz : 1;
    if (a != NULL) {
        a->Ap = calloc((size_t)n_cols + 1, sizeof *a->Ap);
        a->Ai = malloc(cap * sizeof *a->Ai);
        a->Ax = malloc(cap * sizeof *a->Ax);
    }
    if (a == NULL || a->Ap == NULL || a->Ai == NULL || a->Ax == NULL) {
        td_sparse_csc_free(a);
        td_error_set(err, TD_ENOMEM, "csc: out of memory for a %ld x %ld matrix with %zu entries",
                     (long)n_rows, (long)n_cols, nnz);
        return NULL;
    }
    a->n_rows = n_rows;
    a->n_cols = n_cols;
    return a;
}

void td_sparse_csc_free(td_sparse_csc *a)
{
    if (a == NULL)
        return;
    free(a->Ap);
    free(a->Ai);
    free(a->Ax);
    free(a);
}

td_sparse_csc *td_sparse_csc_from_triplet(const td_sparse_triplet *t, td_error *err)
{
    if (t->nnz > (size_t)INT32_MAX) {
        td_error_set(err, TD_ERANGE, "csc: %zu entries exceed the int32 index range", t->nnz);
        return NULL;
    }
    size_t nz = t->nnz;
    int32_t nr = t->n_rows, nc = t->n_cols;
    td_sparse_csc *a = csc_alloc(nr, nc, nz, err);
    int32_t *rp = calloc((size_t)nr + 1, sizeof *rp);
    int32_t *pos = malloc(((size_t)(nr > nc ? nr : nc) + 1) * sizeof *pos);
    int32_t *tj = malloc((nz > 0 ? nz : 1) * sizeof *tj);
    double *tx = malloc((nz > 0 ? nz : 1) * sizeof *tx);
    int32_t *ti = malloc((nz > 0 ? nz : 1) * sizeof *ti);
    if (a == NULL || rp == NULL || pos == NULL || tj == NULL || tx == NULL || ti == NULL) {
        if (a != NULL)
            td_error_set(err, TD_ENOMEM, "csc: out of memory converting %zu triplets", nz);
        td_sparse_csc_free(a);
        a = NULL;
        goto done;
    }
    /* Pass 1: counting sort by row into (ti, tj, tx). */
    for (size_t k = 0; k < nz; k++)
        rp[t->i[k] + 1]++;
    for (int32_t r = 0; r < nr; r++)
        rp[r + 1] += rp[r];
    memcpy(pos, rp, (size_t)nr * sizeof *pos);
    for (size_t k = 0; k < nz; k++) {
        int32_t d = pos[t->i[k]]++;
        ti[d] = t->i[k];
        tj[d] = t->j[k];
        tx[d] = t->x[k];
    }
    /* Pass 2: stable counting sort by column; rows stay ascending. */
    for (size_t k = 0; k < nz; k++)
        a->Ap[tj[k] + 1]++;
    for (int32_t c = 0; c < nc; c++)
        a->Ap[c + 1] += a->Ap[c];
    memcpy(pos, a->Ap, (size_t)nc * sizeof *pos);
    for (size_t k = 0; k < nz; k++) {
        int32_t d = pos[tj[k]]++;
        a->Ai[d] = ti[k];
        a->Ax[d] = tx[k];
    }
    /* Pass 3: sum adjacent duplicates, compacting in place. */
    int32_t w = 0;
    for (int32_t c = 0; c < nc; c++) {
        int32_t start = a->Ap[c], end = a->Ap[c + 1];
        a->Ap[c] = w;
        for (int32_t k = start; k < end; k++) {
            if (w > a->Ap[c] && a->Ai[w - 1] == a->Ai[k]) {
                a->Ax[w - 1] += a->Ax[k];
            } else {
                a->Ai[w] = a->Ai[k];
                a->Ax[w] = a->Ax[k];
                w++;
            }
        }
    }
    a->Ap[nc] = w;
done:
    free(rp);
    free(pos);
    free(tj);
    free(tx);
    free(ti);
    return a;
}

td_sparse_csc *td_sparse_csc_copy(const td_sparse_csc *a, td_error *err)
{
    size_t nz = (size_t)td_sparse_csc_nnz(a);
    td_sparse_csc *b = csc_alloc(a->n_rows, a->n_cols, nz, err);
    if (b == NULL)
        return NULL;
    memcpy(b->Ap, a->Ap, ((size_t)a->n_cols + 1) * sizeof *b->Ap);
    memcpy(b->Ai, a->Ai, nz * sizeof *b->Ai);
    memcpy(b->Ax, a->Ax, nz * sizeof *b->Ax);
    return b;
}

void td_sparse_csc_matvec(const td_sparse_csc *a, const double *x, double *y)
{
    memset(y, 0, (size_t)a->n_rows * sizeof *y);
    td_sparse_csc_matvec_add(a, 1.0, x, y);
}

void td_sparse_csc_matvec_add(const td_sparse_csc *a, double alpha, const double *x, double *y)
{
    const int32_t *Ap = a->Ap, *Ai = a->Ai;
    const double *Ax = a->Ax;
    for (int32_t c = 0; c < a->n_cols; c++) {
        double xc = alpha * x[c];
        for (int32_t k = Ap[c]; k < Ap[c + 1]; k++)
            y[Ai[k]] += Ax[k] * xc;
    }
}

void td_sparse_csc_matvec_t_add(const td_sparse_csc *a, double alpha, const double *x, double *y)
{
    const int32_t *Ap = a->Ap, *Ai = a->Ai;
    const double *Ax = a->Ax;
    for (int32_t c = 0; c < a->n_cols; c++) {
        double s = 0.0;
        for (int32_t k = Ap[c]; k < Ap[c + 1]; k++)
            s += Ax[k] * x[Ai[k]];
        y[c] += alpha * s;
    }
}

td_sparse_csc *td_sparse_csc_transpose(const td_sparse_csc *a, td_error *err)
{
    int32_t nnz = td_sparse_csc_nnz(a);
    td_sparse_csc *t = calloc(1, sizeof *t);
    if (t != NULL) {
        t->Ap = calloc((size_t)a->n_rows + 1, sizeof *t->Ap);
        t->Ai = malloc(((size_t)nnz + 1) * sizeof *t->Ai);
        t->Ax = malloc(((size_t)nnz + 1) * sizeof *t->Ax);
    }
    if (t == NULL || t->Ap == NULL || t->Ai == NULL || t->Ax == NULL) {
        td_sparse_csc_free(t);
        td_error_set(err, TD_ENOMEM, "sparse: out of memory for a transpose");
        return NULL;
    }
    t->n_rows = a->n_cols;
    t->n_cols = a->n_rows;
    /* Count per row of a, prefix-sum, then place: walking a's columns in
     * order leaves each column of the transpose with sorted rows. */
    for (int32_t k = 0; k < nnz; k++)
        t->Ap[a->Ai[k] + 1]++;
    for (int32_t r = 0; r < a->n_rows; r++)
        t->Ap[r + 1] += t->Ap[r];
    int32_t *next = malloc(((size_t)a->n_rows + 1) * sizeof *next);
    if (next == NULL) {
        td_sparse_csc_free(t);
        td_error_set(err, TD_ENOMEM, "sparse: out of memory for a transpose");
        return NULL;
    }
    memcpy(next, t->Ap, (size_t)a->n_rows * sizeof *next);
    for (int32_t c = 0; c < a->n_cols; c++)
        for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++) {
            int32_t dst = next[a->Ai[k]]++;
            t->Ai[dst] = c;
            t->Ax[dst] = a->Ax[k];
        }
    free(next);
    return t;
}

void td_sparse_csc_transpose_values(const td_sparse_csc *a, td_sparse_csc *at)
{
    /* The same walk as td_sparse_csc_transpose, with the row pointers as cursors:
     * entries land where they did then. */
    int32_t n = a->n_rows;
    for (int32_t c = 0; c < a->n_cols; c++)
        for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++) {
            int32_t r = a->Ai[k];
            int32_t dst = at->Ap[r]++;
            at->Ax[dst] = a->Ax[k];
        }
    /* Each at->Ap[r] now holds the start of row r + 1: shift back. */
    for (int32_t r = n; r > 0; r--)
        at->Ap[r] = at->Ap[r - 1];
    at->Ap[0] = 0;
}

static int cmp_i32(const void *pa, const void *pb)
{
    int32_t a = *(const int32_t *)pa, b = *(const int32_t *)pb;
    return (a > b) - (a < b);
}

td_sparse_csc *td_sparse_csc_union_pattern(const td_sparse_csc *const mats[], size_t n, td_error *err)
{
    if (n == 0 || mats[0] == NULL) {
        td_error_set(err, TD_EINVAL, "csc union: need at least one matrix");
        return NULL;
    }
    int32_t nr = mats[0]->n_rows, nc = mats[0]->n_cols;
    size_t total = 0;
    for (size_t m = 0; m < n; m++) {
        if (mats[m] == NULL || mats[m]->n_rows != nr || mats[m]->n_cols != nc) {
            td_error_set(err, TD_EINVAL,
                         "csc union: matrix %zu is %s, expected %ld x %ld like matrix 0", m,
                         mats[m] == NULL ? "NULL" : "of another size", (long)nr, (long)nc);
            return NULL;
        }
        total += (size_t)td_sparse_csc_nnz(mats[m]);
    }
    if (total > (size_t)INT32_MAX) {
        td_error_set(err, TD_ERANGE, "csc union: %zu entries exceed the int32 index range",
                     total);
        return NULL;
    }
    /* Allocate for the sum of all patterns (an upper bound); the unused tail
     * costs a little memory and saves a second counting pass. */
    td_sparse_csc *u = csc_alloc(nr, nc, total, err);
    int32_t *mark = malloc(((size_t)nr > 0 ? (size_t)nr : 1) * sizeof *mark);
    if (u == NULL || mark == NULL) {
        if (u != NULL)
            td_error_set(err, TD_ENOMEM, "csc union: out of memory");
        td_sparse_csc_free(u);
        free(mark);
        return NULL;
    }
    for (int32_t r = 0; r < nr; r++)
        mark[r] = -1;
    int32_t w = 0;
    for (int32_t c = 0; c < nc; c++) {
        u->Ap[c] = w;
        for (size_t m = 0; m < n; m++) {
            const td_sparse_csc *a = mats[m];
            for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++) {
                int32_t r = a->Ai[k];
                if (mark[r] != c) {
                    mark[r] = c;
                    u->Ai[w++] = r;
                }
            }
        }
        qsort(u->Ai + u->Ap[c], (size_t)(w - u->Ap[c]), sizeof *u->Ai, cmp_i32);
    }
    u->Ap[nc] = w;
    for (int32_t k = 0; k < w; k++)
        u->Ax[k] = 0.0;
    free(mark);
    return u;
}

void td_sparse_csc_lincomb_into(td_sparse_csc *out, const td_sparse_csc *const mats[], const double coef[], size_t n)
{
    int32_t nz = td_sparse_csc_nnz(out);
    for (int32_t k = 0; k < nz; k++)
        out->Ax[k] = 0.0;
    /* Each column of a summand is a sorted subset of out's column, so one
     * forward walk per column finds every position. */
    for (size_t m = 0; m < n; m++) {
        const td_sparse_csc *a = mats[m];
        double s = coef[m];
        for (int32_t c = 0; c < out->n_cols; c++) {
            int32_t p = out->Ap[c];
            for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++) {
                while (out->Ai[p] != a->Ai[k])
                    p++;
                out->Ax[p] += s * a->Ax[k];
            }
        }
    }
}

double *td_sparse_csc_entry(td_sparse_csc *a, int32_t i, int32_t j)
{
    if (i < 0 || i >= a->n_rows || j < 0 || j >= a->n_cols)
        return NULL;
    int32_t lo = a->Ap[j], hi = a->Ap[j + 1];
    while (lo < hi) {
        int32_t mid = lo + (hi - lo) / 2;
        if (a->Ai[mid] < i)
            lo = mid + 1;
        else
            hi = mid;
    }
    return (lo < a->Ap[j + 1] && a->Ai[lo] == i) ? &a->Ax[lo] : NULL;
}

void td_sparse_csc_to_dense(const td_sparse_csc *a, double *dense)
{
    size_t nr = (size_t)a->n_rows;
    memset(dense, 0, nr * (size_t)a->n_cols * sizeof *dense);
    for (int32_t c = 0; c < a->n_cols; c++)
        for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++)
            dense[(size_t)c * nr + (size_t)a->Ai[k]] += a->Ax[k];
}
