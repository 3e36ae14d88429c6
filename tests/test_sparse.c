/* Triplet assembly, CSC operations and the KLU sparse LU, checked against
 * dense arithmetic and manufactured solutions. */
#include "tdtest.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sparse/lu_path.h"
#include "tdtrain.h"
#include "turbodiag/fe.h"
#include "turbodiag/sparse.h"

/* splitmix64: a tiny deterministic generator so every run sees the same
 * matrices. */
static uint64_t rng_state;
static uint64_t rng_next(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
/* Uniform in [-1, 1). */
static double rng_unit(void) { return (double)(rng_next() >> 11) * 0x1.0p-52 - 1.0; }
static int32_t rng_index(int32_t n) { return (int32_t)(rng_next() % (uint64_t)n); }

/* A random n_rows x n_cols matrix with about `per_col` entries per column,
 * with deliberate duplicates; its dense sum goes to dense (column-major). */
static td_sparse_csc *random_csc(int32_t nr, int32_t nc, int per_col, double *dense)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(nr, nc, 4, NULL);
    assert_non_null(t);
    if (dense != NULL)
        memset(dense, 0, (size_t)nr * (size_t)nc * sizeof *dense);
    for (int32_t c = 0; c < nc; c++)
        for (int k = 0; k < per_col; k++) {
            int32_t r = rng_index(nr);
            double v = rng_unit();
            int reps = 1 + (int)(rng_next() % 3); /* up to 3 copies, summed */
            for (int q = 0; q < reps; q++) {
                assert_int_equal(td_sparse_triplet_add(t, r, c, v, NULL), TD_OK);
                if (dense != NULL)
                    dense[(size_t)c * (size_t)nr + (size_t)r] += v;
            }
        }
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    assert_non_null(a);
    td_sparse_triplet_free(t);
    return a;
}

static void assert_sorted_unique(const td_sparse_csc *a)
{
    for (int32_t c = 0; c < a->n_cols; c++)
        for (int32_t k = a->Ap[c] + 1; k < a->Ap[c + 1]; k++)
            assert_true(a->Ai[k - 1] < a->Ai[k]);
}

static void triplets_sum_duplicates_and_sort_rows(void **state)
{
    (void)state;
    rng_state = 1;
    int32_t nr = 37, nc = 23;
    double *want = malloc((size_t)nr * nc * sizeof *want);
    double *got = malloc((size_t)nr * nc * sizeof *got);
    td_sparse_csc *a = random_csc(nr, nc, 6, want);
    assert_sorted_unique(a);
    td_sparse_csc_to_dense(a, got);
    for (int32_t k = 0; k < nr * nc; k++)
        td_assert_near(got[k], want[k], 1e-15);
    /* Copies are deep and equal. */
    td_sparse_csc *b = td_sparse_csc_copy(a, NULL);
    assert_non_null(b);
    assert_int_equal(td_sparse_csc_nnz(b), td_sparse_csc_nnz(a));
    assert_memory_equal(b->Ai, a->Ai, (size_t)td_sparse_csc_nnz(a) * sizeof *a->Ai);
    assert_true(b->Ax != a->Ax);
    td_sparse_csc_free(b);
    td_sparse_csc_free(a);
    free(want);
    free(got);
}

static void triplet_block_and_zero_entries(void **state)
{
    (void)state;
    td_sparse_triplet *t = td_sparse_triplet_alloc(4, 4, 0, NULL);
    const int32_t idx[2] = {3, 1};
    const double blk[4] = {1, 2, 3, 4}; /* row-major: (3,3)=1 (3,1)=2 (1,3)=3 (1,1)=4 */
    assert_int_equal(td_sparse_triplet_add_block(t, idx, idx, 2, 2, blk, NULL), TD_OK);
    assert_int_equal(td_sparse_triplet_add_block(t, idx, idx, 2, 2, blk, NULL), TD_OK);
    /* An explicit zero stays in the pattern. */
    assert_int_equal(td_sparse_triplet_add(t, 0, 2, 0.0, NULL), TD_OK);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    assert_int_equal(td_sparse_csc_nnz(a), 5);
    td_assert_near(*td_sparse_csc_entry(a, 3, 3), 2.0, 0.0);
    td_assert_near(*td_sparse_csc_entry(a, 3, 1), 4.0, 0.0);
    td_assert_near(*td_sparse_csc_entry(a, 1, 3), 6.0, 0.0);
    td_assert_near(*td_sparse_csc_entry(a, 1, 1), 8.0, 0.0);
    assert_non_null(td_sparse_csc_entry(a, 0, 2));
    assert_null(td_sparse_csc_entry(a, 2, 2));
    assert_null(td_sparse_csc_entry(a, 4, 0));
    td_sparse_csc_free(a);
    td_sparse_triplet_free(t);
}

static void triplet_rejects_bad_entries(void **state)
{
    (void)state;
    td_error err;
    td_sparse_triplet *t = td_sparse_triplet_alloc(3, 2, 0, NULL);
    assert_int_equal(td_sparse_triplet_add(t, 3, 0, 1.0, &err), TD_ERANGE);
    assert_non_null(strstr(err.msg, "(3,0) outside the 3 x 2"));
    assert_int_equal(td_sparse_triplet_add(t, 0, 0, NAN, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "not finite"));
    /* A block with one bad index adds nothing. */
    const int32_t ri[2] = {0, 1}, cj[2] = {0, -1};
    const double blk[4] = {1, 1, 1, 1};
    assert_int_equal(td_sparse_triplet_add_block(t, ri, cj, 2, 2, blk, &err), TD_ERANGE);
    assert_int_equal((int)t->nnz, 0);
    td_sparse_triplet_free(t);
    assert_null(td_sparse_triplet_alloc(-1, 2, 0, &err));
    assert_int_equal(err.code, TD_EINVAL);
}

static void matvec_matches_dense(void **state)
{
    (void)state;
    rng_state = 2;
    int32_t nr = 29, nc = 31;
    double *d = malloc((size_t)nr * nc * sizeof *d);
    td_sparse_csc *a = random_csc(nr, nc, 4, d);
    double x[31], y[29], y2[29];
    for (int c = 0; c < nc; c++)
        x[c] = rng_unit();
    td_sparse_csc_matvec(a, x, y);
    for (int r = 0; r < nr; r++) {
        double s = 0;
        for (int c = 0; c < nc; c++)
            s += d[(size_t)c * nr + r] * x[c];
        td_assert_near(y[r], s, 1e-13);
        y2[r] = 1.0;
    }
    td_sparse_csc_matvec_add(a, -2.5, x, y2);
    for (int r = 0; r < nr; r++)
        td_assert_near(y2[r], 1.0 - 2.5 * y[r], 1e-13);
    td_sparse_csc_free(a);
    free(d);
}

static void union_pattern_and_lincomb_match_dense(void **state)
{
    (void)state;
    rng_state = 3;
    enum { N = 40, NM = 3 };
    double *dd[NM];
    td_sparse_csc *m[NM];
    for (int k = 0; k < NM; k++) {
        dd[k] = malloc((size_t)N * N * sizeof(double));
        m[k] = random_csc(N, N, 2 + k, dd[k]);
    }
    const td_sparse_csc *const mats[NM] = {m[0], m[1], m[2]};
    td_sparse_csc *u = td_sparse_csc_union_pattern(mats, NM, NULL);
    assert_non_null(u);
    assert_sorted_unique(u);
    /* Every stored entry of every summand is in the union, and the union
     * holds nothing else. */
    int32_t count = 0;
    for (int32_t c = 0; c < N; c++)
        for (int32_t r = 0; r < N; r++) {
            int in_any = 0;
            for (int k = 0; k < NM; k++)
                in_any |= td_sparse_csc_entry(m[k], r, c) != NULL;
            assert_int_equal(in_any, td_sparse_csc_entry(u, r, c) != NULL);
            count += in_any;
        }
    assert_int_equal(count, td_sparse_csc_nnz(u));
    const double coef[NM] = {4.0e6, -0.5, 1.25};
    td_sparse_csc_lincomb_into(u, mats, coef, NM);
    double *got = malloc((size_t)N * N * sizeof *got);
    td_sparse_csc_to_dense(u, got);
    for (size_t e = 0; e < (size_t)N * N; e++) {
        double want = 0;
        for (int k = 0; k < NM; k++)
            want += coef[k] * dd[k][e];
        td_assert_near(got[e], want, 1e-9);
    }
    /* A second combination overwrites the first completely. */
    const double coef2[NM] = {0.0, 1.0, 0.0};
    td_sparse_csc_lincomb_into(u, mats, coef2, NM);
    td_sparse_csc_to_dense(u, got);
    for (size_t e = 0; e < (size_t)N * N; e++)
        td_assert_near(got[e], dd[1][e], 1e-15);
    free(got);
    td_sparse_csc_free(u);
    for (int k = 0; k < NM; k++) {
        td_sparse_csc_free(m[k]);
        free(dd[k]);
    }
}

static void union_rejects_mismatched_sizes(void **state)
{
    (void)state;
    td_error err;
    td_sparse_csc *a = random_csc(3, 3, 1, NULL), *b = random_csc(3, 4, 1, NULL);
    const td_sparse_csc *const mats[2] = {a, b};
    assert_null(td_sparse_csc_union_pattern(mats, 2, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "matrix 1"));
    td_sparse_csc_free(a);
    td_sparse_csc_free(b);
}

/* Random sparse nonsymmetric matrix made well conditioned by a dominant
 * diagonal (|a_ii| > sum of the column's off-diagonal magnitudes). */
static td_sparse_csc *random_dominant(int32_t n, int per_col, double diag)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(n, n, 0, NULL);
    for (int32_t c = 0; c < n; c++) {
        for (int k = 0; k < per_col; k++)
            td_sparse_triplet_add(t, rng_index(n), c, rng_unit() / per_col, NULL);
        td_sparse_triplet_add(t, c, c, diag * (rng_unit() < 0 ? -1.0 : 1.0) * (2.0 + rng_unit()), NULL);
    }
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    return a;
}

static double rel_err(const double *got, const double *want, int n)
{
    double num = 0, den = 0;
    for (int k = 0; k < n; k++) {
        num += (got[k] - want[k]) * (got[k] - want[k]);
        den += want[k] * want[k];
    }
    return sqrt(num / den);
}

static void splu_solves_manufactured_system(void **state)
{
    (void)state;
    rng_state = 4;
    enum { N = 300 };
    td_error err;
    td_sparse_csc *a = random_dominant(N, 5, 1.5);
    double x[N], b[N];
    for (int k = 0; k < N; k++)
        x[k] = rng_unit();
    td_sparse_csc_matvec(a, x, b);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_non_null(lu);
    assert_int_equal(td_sparse_lu_rcond(lu), 0.0);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    assert_true(td_sparse_lu_rcond(lu) > 1e-3);
    assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
    assert_true(rel_err(b, x, N) < 1e-10);

    /* New values on the same pattern: refactor and solve again. */
    for (int32_t k = 0; k < td_sparse_csc_nnz(a); k++)
        a->Ax[k] *= 1.0 + 0.3 * rng_unit();
    for (int k = 0; k < N; k++)
        x[k] = rng_unit();
    td_sparse_csc_matvec(a, x, b);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
    assert_true(rel_err(b, x, N) < 1e-10);
    td_sparse_lu_free(lu);
    td_sparse_csc_free(a);
}

/* Repeated solves with one factorization (the time integrator's use): the
 * first goes through klu_solve, the later ones through the factors copied
 * out of KLU; both solve the manufactured system and agree to round-off,
 * for a matrix whose block triangular form is one block and for one with
 * off-diagonal blocks (where every solve stays with klu_solve).  The
 * transposed solve is checked against A^T x as well. */
static void splu_repeated_and_transposed_solves(void **state)
{
    (void)state;
    rng_state = 11;
    enum { N = 200 };
    td_error err;
    for (int reducible = 0; reducible < 2; reducible++) {
        td_sparse_csc *a = random_dominant(N, 4, 1.5);
        if (reducible) {
            /* Keep only the entries on or above the block diagonal of two
             * halves: the lower-left block is empty, so BTF splits it. */
            td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
            for (int32_t c = 0; c < N; c++)
                for (int32_t k = a->Ap[c]; k < a->Ap[c + 1]; k++)
                    if (!(a->Ai[k] >= N / 2 && c < N / 2))
                        td_sparse_triplet_add(t, a->Ai[k], c, a->Ax[k], NULL);
            td_sparse_csc_free(a);
            a = td_sparse_csc_from_triplet(t, NULL);
            td_sparse_triplet_free(t);
        }
        td_sparse_csc *at = td_sparse_csc_transpose(a, &err);
        assert_non_null(at);
        td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
        assert_non_null(lu);
        assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
        double x[N], b[N], first[N];
        for (int k = 0; k < N; k++)
            x[k] = rng_unit();
        td_sparse_csc_matvec(a, x, b);
        double b0[N];
        memcpy(b0, b, sizeof b);
        for (int rep = 0; rep < 3; rep++) {
            memcpy(b, b0, sizeof b);
            assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
            assert_true(rel_err(b, x, N) < 1e-10);
            if (rep == 0)
                memcpy(first, b, sizeof b);
            else
                assert_true(rel_err(b, first, N) < 1e-13);
        }
        td_sparse_csc_matvec(at, x, b);
        assert_int_equal(td_sparse_lu_solve_t(lu, b, &err), TD_OK);
        assert_true(rel_err(b, x, N) < 1e-10);
        /* New values: the copied factors are those of the new matrix. */
        for (int32_t k = 0; k < td_sparse_csc_nnz(a); k++)
            a->Ax[k] *= 1.0 + 0.3 * rng_unit();
        assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
        td_sparse_csc_matvec(a, x, b0);
        for (int rep = 0; rep < 3; rep++) {
            memcpy(b, b0, sizeof b);
            assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
            assert_true(rel_err(b, x, N) < 1e-10);
        }
        td_sparse_lu_free(lu);
        td_sparse_csc_free(at);
        td_sparse_csc_free(a);
    }
}

/* A chain of dense node blocks, as a beam model gives (5 DOFs per node,
 * every DOF of a node coupled with every DOF of its neighbours): its
 * factors have supernodes of several columns, which the solve with the
 * copied factors takes as blocks.  The repeated solves must solve the
 * system and agree with the first (klu_solve) to round-off, before and
 * after new values. */
static void splu_block_chain_solves(void **state)
{
    (void)state;
    rng_state = 23;
    enum { NODES = 40, B = 5, N = NODES * B };
    td_error err;
    td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
    for (int e = 0; e + 1 < NODES; e++)
        for (int i = 0; i < 2 * B; i++)
            for (int j = 0; j < 2 * B; j++)
                td_sparse_triplet_add(t, e * B + i, e * B + j,
                                      i == j ? 4.0 * B : rng_unit() - 0.5, NULL);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    assert_non_null(a);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_non_null(lu);
    for (int values = 0; values < 2; values++) {
        if (values)
            for (int32_t k = 0; k < td_sparse_csc_nnz(a); k++)
                a->Ax[k] *= 1.0 + 0.3 * rng_unit();
        assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
        double x[N], b0[N], b[N], first[N];
        for (int k = 0; k < N; k++)
            x[k] = rng_unit() - 0.5;
        td_sparse_csc_matvec(a, x, b0);
        for (int rep = 0; rep < 3; rep++) {
            memcpy(b, b0, sizeof b);
            assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
            assert_true(rel_err(b, x, N) < 1e-12);
            if (rep == 0)
                memcpy(first, b, sizeof b);
            else
                assert_true(rel_err(b, first, N) < 1e-13);
        }
    }
    td_sparse_lu_free(lu);
    td_sparse_csc_free(a);
}

/* The first values make diagonal pivots natural; the second make the (0,0)
 * pivot tiny, so a refactor with the old pivot order would lose about 14
 * digits.  The fallback to a full factorization must keep the solve
 * accurate. */
static void splu_refactor_falls_back_on_poor_pivots(void **state)
{
    (void)state;
    td_error err;
    td_sparse_triplet *t = td_sparse_triplet_alloc(2, 2, 0, NULL);
    td_sparse_triplet_add(t, 0, 0, 2.0, NULL);
    td_sparse_triplet_add(t, 1, 0, 1.0, NULL);
    td_sparse_triplet_add(t, 0, 1, 1.0, NULL);
    td_sparse_triplet_add(t, 1, 1, 2.0, NULL);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    *td_sparse_csc_entry(a, 0, 0) = 1e-14;
    *td_sparse_csc_entry(a, 1, 1) = 1.0;
    const double x[2] = {0.3, -0.7};
    double b[2];
    td_sparse_csc_matvec(a, x, b);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
    assert_true(rel_err(b, x, 2) < 1e-12);
    td_sparse_lu_free(lu);
    td_sparse_csc_free(a);
}

static void splu_reports_singular_matrix(void **state)
{
    (void)state;
    td_error err;
    /* [[1 2 0],[2 4 0],[0 0 1]]: elimination leaves an exact zero pivot. */
    td_sparse_triplet *t = td_sparse_triplet_alloc(3, 3, 0, NULL);
    td_sparse_triplet_add(t, 0, 0, 1.0, NULL);
    td_sparse_triplet_add(t, 1, 0, 2.0, NULL);
    td_sparse_triplet_add(t, 0, 1, 2.0, NULL);
    td_sparse_triplet_add(t, 1, 1, 4.0, NULL);
    td_sparse_triplet_add(t, 2, 2, 1.0, NULL);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_non_null(lu);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_ESINGULAR);
    assert_non_null(strstr(err.msg, "singular"));
    assert_non_null(strstr(err.msg, "3 x 3"));
    double b[3] = {1, 1, 1};
    assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_EUSAGE);
    assert_true(td_sparse_lu_rcond(lu) == 0.0);
    /* Regular values on the same pattern recover. */
    *td_sparse_csc_entry(a, 1, 1) = 5.0;
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    td_sparse_lu_free(lu);
    td_sparse_csc_free(a);
}

static void splu_rejects_other_pattern_and_shape(void **state)
{
    (void)state;
    td_error err;
    rng_state = 5;
    td_sparse_csc *a = random_dominant(10, 2, 2.0);
    td_sparse_csc *b = random_dominant(10, 3, 2.0);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_int_equal(td_sparse_lu_factor(lu, b, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "pattern differs"));
    td_sparse_lu_free(lu);
    td_sparse_csc *r = random_csc(4, 5, 1, NULL);
    assert_null(td_sparse_lu_alloc(r, &err));
    assert_int_equal(err.code, TD_EINVAL);
    td_sparse_lu_free(NULL);
    td_sparse_csc_free(r);
    td_sparse_csc_free(a);
    td_sparse_csc_free(b);
}

/* The solve by row blocks (td_sparse_lu_solve after the first solve) must
 * give the same bits as the column-oriented solve by supernodes it replaced
 * (the order of every sum is kept, so any difference is a defect, not
 * round-off), solve the manufactured system A x = b to tol, and be the path
 * td_sparse_lu_solve takes. */
static void check_row_blocks(const td_sparse_csc *a, double tol)
{
    td_error err;
    const int n = a->n_cols;
    double *x = malloc((size_t)n * sizeof *x), *b0 = malloc((size_t)n * sizeof *b0);
    double *r = malloc((size_t)n * sizeof *r), *c = malloc((size_t)n * sizeof *c);
    double *k = malloc((size_t)n * sizeof *k);
    assert_true(x && b0 && r && c && k);
    for (int i = 0; i < n; i++)
        x[i] = rng_unit();
    td_sparse_csc_matvec(a, x, b0);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_non_null(lu);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    /* td_sparse_lu_solve first: klu_solve, then the row blocks. */
    double *s = malloc((size_t)n * sizeof *s);
    assert_non_null(s);
    for (int rep = 0; rep < 3; rep++) {
        memcpy(s, b0, (size_t)n * sizeof *s);
        assert_int_equal(td_sparse_lu_solve(lu, s, &err), TD_OK);
        assert_int_equal(td_sparse_lu_last_path(lu),
                         rep == 0 ? TD_SPARSE_LU_PATH_KLU : TD_SPARSE_LU_PATH_ROWS);
    }
    memcpy(r, b0, (size_t)n * sizeof *r);
    memcpy(c, b0, (size_t)n * sizeof *c);
    memcpy(k, b0, (size_t)n * sizeof *k);
    assert_int_equal(td_sparse_lu_solve_path(lu, TD_SPARSE_LU_PATH_ROWS, r, &err), TD_OK);
    assert_int_equal(td_sparse_lu_solve_path(lu, TD_SPARSE_LU_PATH_COLUMNS, c, &err), TD_OK);
    assert_int_equal(td_sparse_lu_solve_path(lu, TD_SPARSE_LU_PATH_KLU, k, &err), TD_OK);
    assert_memory_equal(r, c, (size_t)n * sizeof *r);
    assert_true(rel_err(r, x, n) < tol);
    /* klu_solve divides by the pivots and row scales, the copied factors
     * multiply by their reciprocals: round-off apart. */
    assert_true(rel_err(r, k, n) < 1e-13);
    assert_memory_equal(r, s, (size_t)n * sizeof *r);
    free(s);
    td_sparse_lu_free(lu);
    free(x);
    free(b0);
    free(r);
    free(c);
    free(k);
}

/* A chain of `nodes` dense node blocks of b DOFs (the lateral DOFs of a
 * beam, every DOF of a node coupled with those of its neighbours), from
 * DOF first on; diag on the diagonal. */
static void add_block_chain(td_sparse_triplet *t, int first, int nodes, int b, double diag)
{
    for (int e = 0; e + 1 < nodes; e++)
        for (int i = 0; i < 2 * b; i++)
            for (int j = 0; j < 2 * b; j++)
                assert_int_equal(td_sparse_triplet_add(t, first + e * b + i, first + e * b + j,
                                                       i == j ? diag : rng_unit() - 0.5, NULL),
                                 TD_OK);
}

/* The row blocks on the structures they are built for and on others: a
 * tridiagonal chain (blocks of one row, each handing its value to the
 * next), chains of 4-DOF nodes (blocks of four, the K-60 lateral DOFs) and
 * of 5-DOF nodes (supernodes of five split into blocks of four and one,
 * the generic kernels), a two-rotor train (two 4-DOF chains and two
 * torsion chains joined at a coupling node, rows with far entries), random
 * sparse matrices (blocks without near entries), and the K-60 train's K0
 * as the integrator factors it. */
static void splu_row_blocks_same_bits_as_columns(void **state)
{
    (void)state;
    rng_state = 31;
    td_error err;
    /* Tridiagonal, nonsymmetric. */
    {
        enum { N = 120 };
        td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
        for (int i = 0; i < N; i++) {
            td_sparse_triplet_add(t, i, i, 3.0 + rng_unit(), NULL);
            if (i > 0) {
                td_sparse_triplet_add(t, i, i - 1, rng_unit(), NULL);
                td_sparse_triplet_add(t, i - 1, i, rng_unit(), NULL);
            }
        }
        td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
        td_sparse_triplet_free(t);
        check_row_blocks(a, 1e-13);
        td_sparse_csc_free(a);
    }
    for (int b = 4; b <= 5; b++) {
        td_sparse_triplet *t = td_sparse_triplet_alloc(40 * b, 40 * b, 0, NULL);
        add_block_chain(t, 0, 40, b, 4.0 * b);
        td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
        td_sparse_triplet_free(t);
        check_row_blocks(a, 1e-12);
        td_sparse_csc_free(a);
    }
    /* Two rotors of 4-DOF nodes (30 and 20 nodes) joined through their
     * end nodes, each with a torsion chain tied to its end node's first
     * DOF, and a coupling DOF tied to both. */
    {
        enum { N1 = 30 * 4, N2 = 20 * 4, T1 = 30, T2 = 20, N = N1 + N2 + T1 + T2 + 1 };
        td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
        add_block_chain(t, 0, 30, 4, 16.0);
        add_block_chain(t, N1, 20, 4, 16.0);
        const int ends[4][2] = {{N1 - 4, N1}, {N1 + N2, N1 + N2 + T1 - 1},
                                {N1 + N2 + T1, N1 + N2 + T1 + T2 - 1}, {N - 1, N1 - 1}};
        for (int i = N1 + N2; i < N; i++) {
            td_sparse_triplet_add(t, i, i, 4.0 + rng_unit(), NULL);
            if (i > N1 + N2 && i != N1 + N2 + T1 && i != N - 1) {
                td_sparse_triplet_add(t, i, i - 1, rng_unit(), NULL);
                td_sparse_triplet_add(t, i - 1, i, rng_unit(), NULL);
            }
        }
        for (int e = 0; e < 4; e++) {
            td_sparse_triplet_add(t, ends[e][0], ends[e][1], rng_unit(), NULL);
            td_sparse_triplet_add(t, ends[e][1], ends[e][0], rng_unit(), NULL);
        }
        td_sparse_triplet_add(t, N - 1, N1 + 1, rng_unit(), NULL);
        td_sparse_triplet_add(t, N1 + 1, N - 1, rng_unit(), NULL);
        td_sparse_triplet_add(t, N - 1, N1 + N2 + T1, rng_unit(), NULL);
        td_sparse_triplet_add(t, N1 + N2 + T1, N - 1, rng_unit(), NULL);
        td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
        td_sparse_triplet_free(t);
        check_row_blocks(a, 1e-12);
        td_sparse_csc_free(a);
    }
    /* Random, with a cycle through all rows so that the block triangular
     * form is one block (the copied factors exist). */
    for (int per_col = 2; per_col <= 6; per_col += 2) {
        enum { N = 250 };
        td_sparse_csc *a0 = random_dominant(N, per_col, 1.5);
        td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
        for (int32_t c = 0; c < N; c++) {
            for (int32_t p = a0->Ap[c]; p < a0->Ap[c + 1]; p++)
                td_sparse_triplet_add(t, a0->Ai[p], c, a0->Ax[p], NULL);
            td_sparse_triplet_add(t, c, (c + 1) % N, 0.1 * rng_unit(), NULL);
        }
        td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
        td_sparse_triplet_free(t);
        check_row_blocks(a, 1e-10);
        td_sparse_csc_free(a);
        td_sparse_csc_free(a0);
    }
    /* K0 = 4/dt^2 M + K + 2/dt (C + Omega G) on the pattern with the
     * coupling's Jacobian, as td_newmark_alloc builds it for the train. */
    {
        td_machine *m = td_test_machine_load("fixtures/k60-twc-healthy-40mw.ini", NULL, 0);
        td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
        assert_non_null(tr);
        const td_fe_model *md = tr->md;
        const td_sparse_csc *dp[2] = {md->C, md->G};
        const double dc[2] = {1.0, m->speed_rad_s}, dt = m->sim.dt_s;
        td_sparse_csc *d = td_sparse_csc_union_pattern(dp, 2, &err);
        assert_non_null(d);
        td_sparse_csc_lincomb_into(d, dp, dc, 2);
        const td_sparse_csc *mats[4] = {md->M, md->K, d, tr->jac};
        td_sparse_csc *k0 = td_sparse_csc_union_pattern(mats, 4, &err);
        assert_non_null(k0);
        const double coef[3] = {4.0 / (dt * dt), 1.0, 2.0 / dt};
        td_sparse_csc_lincomb_into(k0, mats, coef, 3);
        check_row_blocks(k0, 1e-12);
        td_sparse_csc_free(k0);
        td_sparse_csc_free(d);
        td_simulate_train_free(tr);
        td_machine_free(m);
    }
}

/* With off-diagonal blocks in KLU's block triangular form there are no
 * copied factors: every solve goes through klu_solve, and the row path
 * reports that it cannot be taken. */
static void splu_reducible_matrix_stays_with_klu(void **state)
{
    (void)state;
    rng_state = 37;
    td_error err;
    enum { N = 60 };
    td_sparse_triplet *t = td_sparse_triplet_alloc(N, N, 0, NULL);
    for (int i = 0; i < N; i++) {
        td_sparse_triplet_add(t, i, i, 3.0 + rng_unit(), NULL);
        if (i > 0)
            td_sparse_triplet_add(t, i - 1, i, rng_unit(), NULL); /* upper bidiagonal */
        if (i > 0 && i != N / 2)
            td_sparse_triplet_add(t, i, i - 1, rng_unit(), NULL);
    }
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    double x[N], b0[N], b[N];
    for (int i = 0; i < N; i++)
        x[i] = rng_unit();
    td_sparse_csc_matvec(a, x, b0);
    td_sparse_lu *lu = td_sparse_lu_alloc(a, &err);
    assert_non_null(lu);
    assert_int_equal(td_sparse_lu_factor(lu, a, &err), TD_OK);
    for (int rep = 0; rep < 3; rep++) {
        memcpy(b, b0, sizeof b);
        assert_int_equal(td_sparse_lu_solve(lu, b, &err), TD_OK);
        assert_int_equal(td_sparse_lu_last_path(lu), TD_SPARSE_LU_PATH_KLU);
        assert_true(rel_err(b, x, N) < 1e-12);
    }
    memcpy(b, b0, sizeof b);
    assert_int_equal(td_sparse_lu_solve_path(lu, TD_SPARSE_LU_PATH_ROWS, b, &err), TD_EUSAGE);
    assert_non_null(strstr(err.msg, "off-diagonal blocks"));
    td_sparse_lu_free(lu);
    td_sparse_csc_free(a);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(triplets_sum_duplicates_and_sort_rows),
    cmocka_unit_test(triplet_block_and_zero_entries),
    cmocka_unit_test(triplet_rejects_bad_entries),
    cmocka_unit_test(matvec_matches_dense),
    cmocka_unit_test(union_pattern_and_lincomb_match_dense),
    cmocka_unit_test(union_rejects_mismatched_sizes),
    cmocka_unit_test(splu_solves_manufactured_system),
    cmocka_unit_test(splu_repeated_and_transposed_solves),
        cmocka_unit_test(splu_block_chain_solves),
    cmocka_unit_test(splu_refactor_falls_back_on_poor_pivots),
    cmocka_unit_test(splu_reports_singular_matrix),
    cmocka_unit_test(splu_rejects_other_pattern_and_shape),
    cmocka_unit_test(splu_row_blocks_same_bits_as_columns),
    cmocka_unit_test(splu_reducible_matrix_stays_with_klu),
};
TD_TEST_MAIN("sparse", tests)
