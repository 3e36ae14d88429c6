/*
 * The paths of td_sparse_lu_solve, for the benchmark and the tests only
 * (not an installed header): bench_lusolve times them against each other
 * in one run, test_sparse checks that the copied-factor paths give the same
 * bits.  td_sparse_lu_solve takes klu_solve for the first solve after a
 * factorization, and the row blocks after it when KLU's block triangular
 * form has no off-diagonal blocks (klu_solve otherwise).
 */
#ifndef TD_SPARSE_LU_PATH_H
#define TD_SPARSE_LU_PATH_H

#include "turbodiag/sparse.h"

typedef enum td_sparse_lu_path {
    TD_SPARSE_LU_PATH_KLU,     /* klu_solve                                    */
    TD_SPARSE_LU_PATH_COLUMNS, /* the copied factors by column supernodes      */
    TD_SPARSE_LU_PATH_ROWS     /* the copied factors by row blocks (default)   */
} td_sparse_lu_path;

/* b = A^-1 b through path, without counting as a solve of td_sparse_lu_solve.
 * The copied-factor paths copy the factors out of KLU if that has not been
 * done yet (td_sparse_lu_solve then uses the copy from its next solve on);
 * TD_EUSAGE when they cannot be (off-diagonal blocks). */
td_status td_sparse_lu_solve_path(td_sparse_lu *lu, td_sparse_lu_path path, double *b,
                                  td_error *err);

/* The path that the last td_sparse_lu_solve took (KLU before any solve). */
td_sparse_lu_path td_sparse_lu_last_path(const td_sparse_lu *lu);

#endif
