/*
 * Sparse matrices in compressed-column form, assembled from triplets.
 *
 * Ownership: td_sparse_triplet_alloc / td_sparse_csc_* functions that return a pointer
 * allocate; the caller frees with td_sparse_triplet_free / td_sparse_csc_free (NULL-safe).
 * Indices are 0-based int32_t, as KLU takes them.
 *
 * A model assembles each matrix once into triplets, converts to CSC (which
 * sums duplicates and sorts row indices in each column) and then only
 * changes values.  Linear combinations on a fixed union pattern
 * (td_sparse_csc_union_pattern + td_sparse_csc_lincomb_into) let an integrator build
 * 4/dt^2 M + 2/dt C + K once per step without reallocating.
 */
#ifndef TURBODIAG_SPARSE_H
#define TURBODIAG_SPARSE_H

#include <stddef.h>
#include <stdint.h>
#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct td_sparse_triplet {
    int32_t n_rows, n_cols;
    size_t nnz, cap;
    int32_t *i;                     /* size cap, row indices                 */
    int32_t *j;                     /* size cap, column indices              */
    double *x;                      /* size cap, values (duplicates add up)  */
} td_sparse_triplet;

typedef struct td_sparse_csc {
    int32_t n_rows, n_cols;
    int32_t *Ap;                    /* size n_cols+1, column pointers        */
    int32_t *Ai;                    /* size nnz, row indices, sorted per col */
    double *Ax;                     /* size nnz, values                      */
} td_sparse_csc;

td_sparse_triplet *td_sparse_triplet_alloc(int32_t n_rows, int32_t n_cols, size_t cap_hint, td_error *err);
void td_sparse_triplet_free(td_sparse_triplet *t);
/* Append a(i,j) += x; grows as needed.  Out-of-range indices are an error. */
td_status td_sparse_triplet_add(td_sparse_triplet *t, int32_t i, int32_t j, double x, td_error *err);
/* Add a dense block (row-major, nr x nc) at rows ri[], columns cj[]. */
td_status td_sparse_triplet_add_block(td_sparse_triplet *t, const int32_t ri[], /* size nr */
                               const int32_t cj[],                /* size nc */
                               int nr, int nc, const double *blk, /* size nr*nc */
                               td_error *err);

td_sparse_csc *td_sparse_csc_from_triplet(const td_sparse_triplet *t, td_error *err);
td_sparse_csc *td_sparse_csc_copy(const td_sparse_csc *a, td_error *err);
void td_sparse_csc_free(td_sparse_csc *a);
static inline int32_t td_sparse_csc_nnz(const td_sparse_csc *a) { return a->Ap[a->n_cols]; }

/* y = A x (y size n_rows, x size n_cols). */
void td_sparse_csc_matvec(const td_sparse_csc *a, const double *x, double *y);
/* y += alpha A x. */
void td_sparse_csc_matvec_add(const td_sparse_csc *a, double alpha, const double *x, double *y);

/* y += alpha A^T x (x size n_rows, y size n_cols): a dot product per
 * column, reading x and writing y in order.  With the transpose stored,
 * td_sparse_csc_matvec_t_add(At, ...) computes A x without the scattered writes of
 * td_sparse_csc_matvec_add: the faster form for a matrix applied at every step. */
void td_sparse_csc_matvec_t_add(const td_sparse_csc *a, double alpha, const double *x, double *y);

/* The transpose (new pattern and values).  NULL on failure. */
td_sparse_csc *td_sparse_csc_transpose(const td_sparse_csc *a, td_error *err);
/* Refresh at's values from a, whose values changed but not its pattern;
 * at must come from td_sparse_csc_transpose(a). */
void td_sparse_csc_transpose_values(const td_sparse_csc *a, td_sparse_csc *at);

/* A matrix whose pattern is the union of the given matrices' patterns
 * (all of the same size), values zero.  n >= 1. */
td_sparse_csc *td_sparse_csc_union_pattern(const td_sparse_csc *const mats[], size_t n, td_error *err);
/* out = sum coef[k] * mats[k], where out's pattern contains every pattern
 * (from td_sparse_csc_union_pattern); no allocation. */
void td_sparse_csc_lincomb_into(td_sparse_csc *out, const td_sparse_csc *const mats[], const double coef[], size_t n);
/* Pointer to out(i,j) within its pattern, or NULL if (i,j) is not stored. */
double *td_sparse_csc_entry(td_sparse_csc *a, int32_t i, int32_t j);

/* Dense copy (column-major, n_rows x n_cols, caller-allocated). */
void td_sparse_csc_to_dense(const td_sparse_csc *a, double *dense);

/*
 * Sparse LU through SuiteSparse KLU: symbolic analysis once per pattern,
 * numeric factorization, refactor when only values change, many solves.
 */
typedef struct td_sparse_lu td_sparse_lu;

/* Analyse the pattern of a (square).  NULL on failure. */
td_sparse_lu *td_sparse_lu_alloc(const td_sparse_csc *a, td_error *err);
/* Numeric factorization of a (same pattern as at alloc).  The first call
 * factors; later calls refactor, reusing the pivot order, and fall back to a
 * full factorization if the pivots have become poor. */
td_status td_sparse_lu_factor(td_sparse_lu *lu, const td_sparse_csc *a, td_error *err);
/* Solve A x = b in place (b size n, holds x on return).  From the second
 * solve with one factorization on, the factors are copied out of KLU once
 * and solved by plain triangular loops (when KLU's block triangular form
 * has no off-diagonal blocks): the same solution to round-off, at about
 * half klu_solve's cost for a time integrator's single right-hand side. */
td_status td_sparse_lu_solve(td_sparse_lu *lu, double *b, td_error *err);
/* Solve A^T x = b in place (b size n, holds x on return). */
td_status td_sparse_lu_solve_t(td_sparse_lu *lu, double *b, td_error *err);
/* Reciprocal condition estimate of the last factorization (KLU rcond). */
double td_sparse_lu_rcond(const td_sparse_lu *lu);
void td_sparse_lu_free(td_sparse_lu *lu);

#ifdef __cplusplus
}
#endif
#endif
