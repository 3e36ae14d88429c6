/* Transposes and the transposed product: A x through the stored transpose
 * equals the direct product, on a random nonsymmetric pattern; a values
 * refresh follows changed values. */
#include "tdtest.h"

#include <math.h>
#include <stdlib.h>

#include "turbodiag/sparse.h"

static td_sparse_csc *random_matrix(td_test_rng *r, int32_t nr, int32_t nc, size_t nnz)
{
    td_sparse_triplet *t = td_sparse_triplet_alloc(nr, nc, nnz, NULL);
    for (size_t k = 0; k < nnz; k++)
        td_sparse_triplet_add(t, (int32_t)(td_test_uniform(r) * nr), (int32_t)(td_test_uniform(r) * nc),
                       td_test_gauss(r), NULL);
    td_sparse_csc *a = td_sparse_csc_from_triplet(t, NULL);
    td_sparse_triplet_free(t);
    return a;
}

static void transpose_product_equals_direct(void **state)
{
    (void)state;
    td_test_rng r = {11};
    td_sparse_csc *a = random_matrix(&r, 37, 53, 400);
    td_sparse_csc *at = td_sparse_csc_transpose(a, NULL);
    assert_non_null(at);
    assert_int_equal(at->n_rows, 53);
    assert_int_equal(at->n_cols, 37);
    assert_int_equal(td_sparse_csc_nnz(at), td_sparse_csc_nnz(a));
    /* Rows sorted within each column of the transpose. */
    for (int32_t c = 0; c < at->n_cols; c++)
        for (int32_t k = at->Ap[c] + 1; k < at->Ap[c + 1]; k++)
            assert_true(at->Ai[k - 1] < at->Ai[k]);
    double x[53], y1[37] = {0}, y2[37] = {0};
    for (int i = 0; i < 53; i++)
        x[i] = td_test_gauss(&r);
    td_sparse_csc_matvec_add(a, 0.7, x, y1);
    td_sparse_csc_matvec_t_add(at, 0.7, x, y2);
    for (int i = 0; i < 37; i++)
        td_assert_near(y2[i], y1[i], 1e-13 * (1.0 + fabs(y1[i])));
    /* New values, same pattern: the refresh follows them. */
    for (int32_t k = 0; k < td_sparse_csc_nnz(a); k++)
        a->Ax[k] = td_test_gauss(&r);
    td_sparse_csc_transpose_values(a, at);
    double z1[37] = {0}, z2[37] = {0};
    td_sparse_csc_matvec_add(a, -1.0, x, z1);
    td_sparse_csc_matvec_t_add(at, -1.0, x, z2);
    for (int i = 0; i < 37; i++)
        td_assert_near(z2[i], z1[i], 1e-13 * (1.0 + fabs(z1[i])));
    /* The transpose of the transpose is the matrix. */
    td_sparse_csc *att = td_sparse_csc_transpose(at, NULL);
    assert_memory_equal(att->Ap, a->Ap, (size_t)(a->n_cols + 1) * sizeof *a->Ap);
    assert_memory_equal(att->Ai, a->Ai, (size_t)td_sparse_csc_nnz(a) * sizeof *a->Ai);
    assert_memory_equal(att->Ax, a->Ax, (size_t)td_sparse_csc_nnz(a) * sizeof *a->Ax);
    td_sparse_csc_free(att);
    td_sparse_csc_free(at);
    td_sparse_csc_free(a);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(transpose_product_equals_direct),
};

TD_TEST_MAIN("sparse-transpose", tests)
