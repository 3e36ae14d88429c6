/*
 * Lowest damped modes of a large rotor model through ARPACK (arpack-ng,
 * the only file that uses it): implicitly restarted Arnoldi on the
 * shift-inverted first-order form of the quadratic eigenproblem
 *     (M s^2 + D s + K) x = 0,   D = C + Omega G.
 *
 * With the state z = [x; y], y = s x, the problem is the pencil
 *     A z = s B z,   A = [0 I; -K -D],   B = [I 0; 0 M],
 * and for a real shift sigma the operator OP = (A - sigma B)^-1 B has the
 * eigenvalues nu = 1 / (s - sigma) with the same eigenvectors.  The roots s
 * nearest the shift are the largest |nu|, which Arnoldi finds first.  OP is
 * applied without forming any 2n x 2n matrix: for u = [u1; u2]
 *     P(sigma) x = -(M (u2 + sigma u1) + D u1),   P(sigma) = K + sigma D + sigma^2 M,
 *     OP u = [x; u1 + sigma x],
 * one sparse LU solve (KLU through td_sparse_lu) per product.  P is real for a
 * real shift, so the real nonsymmetric driver (dnaupd/dneupd, regular mode
 * on OP) serves and every solve is a real one.
 *
 * ARPACK keeps internal state (timers, the seed of its random start) in
 * Fortran common blocks: a run is not reentrant, so one workspace must not
 * be used from two threads, nor two workspaces at once.  The start vector is
 * ours and fixed, so results do not depend on the order of earlier runs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <arpack/arpack.h>

#include "dynlib/dynlib.h"

#include "modal/modal_internal.h"
#include "turbodiag/sparse.h"

/* Restarts of the Arnoldi iteration before ARPACK gives up.  The wanted
 * eigenvalues of the shift-inverted operator are its dominant ones and
 * well separated from the rest, so convergence takes a handful of restarts;
 * the bound only stops a pathological case. */
#define ARPACK_MAX_RESTARTS 500

/* libarpack is loaded when the first sparse solver is made (src/dynlib):
 * with LAPACK, OpenBLAS and libgfortran under it, it cost every run of
 * `diagnose` its start (docs/benchmarks.md, issue 23 item 10).  The
 * pointers have arpack.h's prototypes; the soname is the one the build
 * linked against (TD_ARPACK_SONAME).  Written once by td_dynlib_ensure
 * under arpack_lib's lock and read only after. */
#ifndef TD_ARPACK_SONAME
#error "TD_ARPACK_SONAME must name libarpack's soname (the Makefile passes it)"
#endif
static struct {
    __typeof__(dnaupd_c) *dnaupd_c;
    __typeof__(dneupd_c) *dneupd_c;
} arpack;
static const td_dynlib_symbol arpack_syms[] = {
    TD_DYNLIB_SYM(arpack, dnaupd_c),
    TD_DYNLIB_SYM(arpack, dneupd_c),
};
static td_dynlib arpack_lib = TD_DYNLIB_INIT(TD_ARPACK_SONAME, "the sparse modal solver", "libarpack2", arpack_syms);

struct td_modal_arpack {
    int n;                          /* DOFs; the state has 2n               */
    const td_sparse_csc *M, *K, *C, *G;    /* the model's matrices, not owned       */
    td_sparse_csc *P;                      /* union pattern, K + sigma D + sigma^2 M */
    td_sparse_lu *lu;
    double *t;                      /* size n, scratch                       */
    /* ARPACK buffers, grown to the largest ncv asked for so far. */
    int cap_ncv;
    double *resid, *v, *workd, *workl, *z, *dr, *di, *workev;
    a_int *select;
    double speed, sigma;            /* of the current factorization          */
};

void td_modal_arpack_free(td_modal_arpack *ar)
{
    if (ar == NULL)
        return;
    td_sparse_lu_free(ar->lu);
    td_sparse_csc_free(ar->P);
    free(ar->t);
    free(ar->resid);
    free(ar->v);
    free(ar->workd);
    free(ar->workl);
    free(ar->z);
    free(ar->dr);
    free(ar->di);
    free(ar->workev);
    free(ar->select);
    free(ar);
}

td_modal_arpack *td_modal_arpack_alloc(const td_sparse_csc *M, const td_sparse_csc *K, const td_sparse_csc *C,
                                       const td_sparse_csc *G, td_error *err)
{
    if (td_dynlib_ensure(&arpack_lib, err) != TD_OK)
        return NULL;
    td_modal_arpack *ar = calloc(1, sizeof *ar);
    if (ar == NULL) {
        td_error_set(err, TD_ENOMEM, "modal (sparse): out of memory");
        return NULL;
    }
    ar->n = K->n_cols;
    ar->M = M;
    ar->K = K;
    ar->C = C;
    ar->G = G;
    ar->speed = ar->sigma = NAN;
    const td_sparse_csc *mats[4] = {K, C, G, M};
    ar->P = td_sparse_csc_union_pattern(mats, 4, err);
    ar->t = malloc((size_t)ar->n * sizeof *ar->t);
    if (ar->P == NULL || ar->t == NULL) {
        if (ar->P != NULL)
            td_error_set(err, TD_ENOMEM, "modal (sparse): out of memory for %d DOFs", ar->n);
        td_modal_arpack_free(ar);
        return NULL;
    }
    ar->lu = td_sparse_lu_alloc(ar->P, err);
    if (ar->lu == NULL) {
        td_modal_arpack_free(ar);
        return NULL;
    }
    return ar;
}

static td_status grow(td_modal_arpack *ar, int ncv, td_error *err)
{
    if (ncv <= ar->cap_ncv)
        return TD_OK;
    const size_t s = 2 * (size_t)ar->n, c = (size_t)ncv;
    free(ar->resid);
    free(ar->v);
    free(ar->workd);
    free(ar->workl);
    free(ar->z);
    free(ar->dr);
    free(ar->di);
    free(ar->workev);
    free(ar->select);
    ar->resid = malloc(s * sizeof(double));
    ar->v = malloc(s * c * sizeof(double));
    ar->workd = malloc(3 * s * sizeof(double));
    ar->workl = malloc((3 * c * c + 6 * c) * sizeof(double));
    /* dneupd may return nev + 1 values (a conjugate pair split at nev). */
    ar->z = malloc(s * (c + 1) * sizeof(double));
    ar->dr = malloc((c + 1) * sizeof(double));
    ar->di = malloc((c + 1) * sizeof(double));
    ar->workev = malloc(3 * c * sizeof(double));
    ar->select = malloc(c * sizeof(a_int));
    if (!ar->resid || !ar->v || !ar->workd || !ar->workl || !ar->z || !ar->dr || !ar->di ||
        !ar->workev || !ar->select) {
        ar->cap_ncv = 0;
        return td_error_set(err, TD_ENOMEM,
                            "modal (sparse): out of memory for %d Arnoldi vectors of %zu", ncv, s);
    }
    ar->cap_ncv = ncv;
    return TD_OK;
}

/* out = OP u, see the header comment. */
static td_status apply_op(td_modal_arpack *ar, const double *u, double *out, td_error *err)
{
    const int n = ar->n;
    const double sg = ar->sigma;
    const double *u1 = u, *u2 = u + n;
    double *x = out, *y = out + n;
    /* y is scratch until the end: u2 + sigma u1. */
    for (int i = 0; i < n; i++)
        y[i] = u2[i] + sg * u1[i];
    td_sparse_csc_matvec(ar->M, y, ar->t);
    td_sparse_csc_matvec_add(ar->C, 1.0, u1, ar->t);
    if (ar->speed != 0.0)
        td_sparse_csc_matvec_add(ar->G, ar->speed, u1, ar->t);
    td_status st = td_sparse_lu_solve(ar->lu, ar->t, err);
    if (st != TD_OK)
        return st;
    for (int i = 0; i < n; i++) {
        x[i] = -ar->t[i];
        y[i] = u1[i] + sg * x[i];
    }
    return TD_OK;
}

static td_status factor_at(td_modal_arpack *ar, double speed, double sigma, td_error *err)
{
    if (speed == ar->speed && sigma == ar->sigma)
        return TD_OK;
    const td_sparse_csc *mats[4] = {ar->K, ar->C, ar->G, ar->M};
    const double coef[4] = {1.0, sigma, sigma * speed, sigma * sigma};
    td_sparse_csc_lincomb_into(ar->P, mats, coef, 4);
    ar->speed = ar->sigma = NAN;
    td_status st = td_sparse_lu_factor(ar->lu, ar->P, err);
    if (st != TD_OK)
        return st;
    ar->speed = speed;
    ar->sigma = sigma;
    return TD_OK;
}

td_status td_modal_arpack_solve(td_modal_arpack *ar, double speed_rad_s, double sigma, int nev,
                                double *lam_re, double *lam_im, double *x_re, double *x_im,
                                int *nconv, td_error *err)
{
    *nconv = 0;
    const int s = 2 * ar->n;
    if (nev < 1 || nev > s - 2)
        return td_error_set(err, TD_EUSAGE,
                            "modal (sparse): %d eigenvalues asked of a %d-state problem "
                            "(1 to %d)",
                            nev, s, s - 2);
    /* ARPACK's advice: ncv >= 2 nev + 1 for the nonsymmetric driver. */
    int ncv = 2 * nev + 1;
    if (ncv > s)
        ncv = s;
    td_status st = grow(ar, ncv, err);
    if (st == TD_OK)
        st = factor_at(ar, speed_rad_s, sigma, err);
    if (st != TD_OK)
        return st;
    /* A fixed, deterministic start vector with every component non-zero
     * (so that no eigenvector is orthogonal to it by the model's symmetry):
     * a Weyl sequence in (0.5, 1.5). */
    for (int i = 0; i < s; i++)
        ar->resid[i] = 0.5 + fmod(0.6180339887498949 * (double)(i + 1), 1.0);
    a_int ido = 0, info = 1, iparam[11] = {0}, ipntr[14] = {0};
    iparam[0] = 1; /* exact shifts */
    iparam[2] = ARPACK_MAX_RESTARTS;
    iparam[6] = 1; /* regular mode on OP: the shift-inversion is ours */
    const a_int lworkl = 3 * ncv * ncv + 6 * ncv;
    /* tol = 0: ARPACK's default, machine precision relative to |nu|. */
    for (;;) {
        arpack.dnaupd_c(&ido, "I", s, "LM", nev, 0.0, ar->resid, ncv, ar->v, s, iparam, ipntr, ar->workd,
                 ar->workl, lworkl, &info);
        if (ido != -1 && ido != 1)
            break;
        st = apply_op(ar, ar->workd + ipntr[0] - 1, ar->workd + ipntr[1] - 1, err);
        if (st != TD_OK)
            return st;
    }
    if (info < 0 || (info != 0 && info != 1))
        return td_error_set(err, TD_EINTERNAL, "modal (sparse): ARPACK dnaupd failed (info %d)",
                            (int)info);
    /* info == 1: the restart bound was hit; the converged values (iparam[4]
     * of them) are still right, and the caller sees that fewer came back. */
    /* select is dneupd's workspace with howmny "A", but the C binding
     * reads it to convert it to Fortran logicals: give it defined values. */
    memset(ar->select, 0, (size_t)ncv * sizeof *ar->select);
    a_int rinfo = 0;
    arpack.dneupd_c(1, "A", ar->select, ar->dr, ar->di, ar->z, s, 0.0, 0.0, ar->workev, "I", s, "LM",
             nev, 0.0, ar->resid, ncv, ar->v, s, iparam, ipntr, ar->workd, ar->workl, lworkl,
             &rinfo);
    if (rinfo != 0)
        return td_error_set(err, TD_ENOTCONV,
                            "modal (sparse): ARPACK dneupd failed at %g rad/s (info %d)",
                            speed_rad_s, (int)rinfo);
    int nc = (int)iparam[4];
    if (nc > nev + 1)
        nc = nev + 1;
    const int n = ar->n;
    for (int j = 0; j < nc; j++) {
        double nr = ar->dr[j], ni = ar->di[j], m2 = nr * nr + ni * ni;
        /* s = sigma + 1 / nu. */
        lam_re[j] = sigma + nr / m2;
        lam_im[j] = -ni / m2;
        const double *zr = ar->z + (size_t)j * (size_t)s;
        double *xr = x_re + (size_t)j * (size_t)n, *xi = x_im + (size_t)j * (size_t)n;
        if (ni == 0.0) {
            memcpy(xr, zr, (size_t)n * sizeof(double));
            memset(xi, 0, (size_t)n * sizeof(double));
        } else if (ni > 0.0) {
            /* dneupd: columns j, j+1 hold the real and imaginary parts of
             * the vector of the value with positive imaginary part; its
             * partner j+1 (if returned) has the conjugate vector. */
            const double *zi = zr + s;
            memcpy(xr, zr, (size_t)n * sizeof(double));
            memcpy(xi, zi, (size_t)n * sizeof(double));
            if (j + 1 < nc) {
                double *xr2 = xr + n, *xi2 = xi + n;
                memcpy(xr2, zr, (size_t)n * sizeof(double));
                for (int i = 0; i < n; i++)
                    xi2[i] = -zi[i];
                j++;
                double nr2 = ar->dr[j], ni2 = ar->di[j], m22 = nr2 * nr2 + ni2 * ni2;
                lam_re[j] = sigma + nr2 / m22;
                lam_im[j] = -ni2 / m22;
            }
        } else {
            /* Negative imaginary part first: not ARPACK's order, so the
             * vector cannot be told; mark the value as unusable. */
            lam_re[j] = lam_im[j] = NAN;
        }
    }
    *nconv = nc;
    return TD_OK;
}
