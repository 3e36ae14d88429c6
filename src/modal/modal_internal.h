/*
 * Workspace of the modal module, shared by modal.c (eigen analysis) and
 * harmonic.c (forced response).  Everything is allocated by td_modal_alloc
 * and freed by td_modal_free; dense matrices are column-major.
 */
#ifndef TURBODIAG_MODAL_INTERNAL_H
#define TURBODIAG_MODAL_INTERNAL_H

#include <complex.h>
#include <stddef.h>

#include <lapacke.h>

#include "turbodiag/modal.h"
#include "turbodiag/sparse.h"

/* The LAPACKE functions the module calls, loaded on first use (lapack.c,
 * the only file that resolves them); the table is the process's, never
 * freed.  NULL with err set when liblapacke cannot be loaded. */
typedef struct td_modal_lapack {
    __typeof__(LAPACKE_dpotrf_work) *dpotrf_work;
    __typeof__(LAPACKE_dpotrs_work) *dpotrs_work;
    __typeof__(LAPACKE_dgeev_work) *dgeev_work;
    __typeof__(LAPACKE_zgesv_work) *zgesv_work;
} td_modal_lapack;
const td_modal_lapack *td_modal_lapack_load(td_error *err);

typedef struct td_modal_root {
    double imag;                    /* Im lambda, the sort key               */
    int col;                        /* column of its real part in vr         */
} td_modal_root;

/* ARPACK shift-invert solver (arpack.c, the only user of ARPACK) on the
 * model's sparse matrices, which it reads but does not own. */
typedef struct td_modal_arpack td_modal_arpack;
td_modal_arpack *td_modal_arpack_alloc(const td_sparse_csc *M, const td_sparse_csc *K, const td_sparse_csc *C,
                                       const td_sparse_csc *G, td_error *err);
void td_modal_arpack_free(td_modal_arpack *ar);
/* The nev roots s of (M s^2 + (C + Omega G) s + K) x = 0 nearest the real
 * shift sigma: *nconv (<= nev + 1) values lam_re + i lam_im and their x
 * vectors, column j of x_re + i x_im (n x (nev + 1), caller's).  A value
 * that could not be paired with its vector is NAN. */
td_status td_modal_arpack_solve(td_modal_arpack *ar, double speed_rad_s, double sigma, int nev,
                                double *lam_re, double *lam_im, double *x_re, double *x_im,
                                int *nconv, td_error *err);

struct td_modal {
    const td_modal_lapack *lapack;  /* the loaded LAPACKE functions          */
    int n;                          /* DOFs; the state has 2n               */
    td_modal_method method;         /* DENSE or SPARSE, chosen at alloc      */
    td_modal_method last_method;    /* what the last solve used              */
    int method_auto;                /* chosen by size: may fall back to dense */
    td_sparse_csc *Msp, *Ksp, *Csp, *Gsp;  /* copies of the model's sparse matrices */
    double *M, *K, *C, *G;          /* n x n, copies of the model            */
    /* Dense eigen workspace, made by the first dense solve. */
    int dense_ready;
    double *minv_k, *minv_c, *minv_g; /* n x n, M^-1 times K, C, G          */
    double *a;                      /* 2n x 2n state matrix (dgeev input)    */
    double *vr;                     /* 2n x 2n right eigenvectors            */
    double *wr, *wi;                /* size 2n, eigenvalues                  */
    double *work;                   /* size lwork, dgeev workspace           */
    int lwork;
    td_modal_root *order;           /* size 2n, kept roots sorted            */
    /* Sparse solver and its buffers (grown to the largest request). */
    td_modal_arpack *ar;
    size_t sp_cap;                  /* values the buffers below hold         */
    double *sp_lre, *sp_lim;        /* size sp_cap                           */
    double *sp_xre, *sp_xim;        /* n x sp_cap                            */
    td_modal_root *sp_order;        /* size sp_cap                           */
    /* Modes of the last solve, in frequency order. */
    size_t nmodes;                  /* modes written by the last solve       */
    size_t sh_cap;
    double *sh_re, *sh_im;          /* n x sh_cap, their shapes              */
    double *lam_re, *lam_im;        /* size sh_cap, their eigenvalues        */
    char *is_alpha;                 /* size n, 1 on torsional DOFs           */
    int *node_v, *node_w;           /* size nnodes, lateral DOFs per node    */
    size_t nnodes;
    double *fc, *fs;                /* size n, unbalance vectors (kg m)      */
    double complex *z;              /* n x n, dynamic stiffness              */
    double complex *zb;             /* size n, right-hand side / solution    */
    lapack_int *ipiv;               /* size n                                */
    double *tmp;                    /* size 2n, scratch                      */
    double *tmp2;                   /* size 2n, scratch                      */
};

#endif
