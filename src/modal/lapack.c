/*
 * The LAPACKE functions of the modal module (modal.c, harmonic.c), loaded
 * when the first modal workspace is made (src/dynlib): liblapacke brings
 * LAPACK, OpenBLAS and libgfortran, thousands of relocations that every
 * run of `diagnose` paid at its start whether or not it solved anything
 * (docs/benchmarks.md, issue 23 item 10).  This is the only file that
 * resolves LAPACKE; the others call through the table with the
 * prototypes of lapacke.h.  The soname is the one the build linked
 * against (the Makefile's TD_LAPACKE_SONAME).
 */
#include "modal/modal_internal.h"

#include "dynlib/dynlib.h"

#ifndef TD_LAPACKE_SONAME
#error "TD_LAPACKE_SONAME must name liblapacke's soname (the Makefile passes it)"
#endif

/* The table, filled on first use by td_dynlib_ensure (src/dynlib), which
 * writes it once under its lock. */
static td_modal_lapack lapack;
static const td_dynlib_symbol lapack_syms[] = {
    {"LAPACKE_dpotrf_work", false, &lapack.dpotrf_work, sizeof lapack.dpotrf_work},
    {"LAPACKE_dpotrs_work", false, &lapack.dpotrs_work, sizeof lapack.dpotrs_work},
    {"LAPACKE_dgeev_work", false, &lapack.dgeev_work, sizeof lapack.dgeev_work},
    {"LAPACKE_zgesv_work", false, &lapack.zgesv_work, sizeof lapack.zgesv_work},
};
static td_dynlib lapack_lib =
    TD_DYNLIB_INIT(TD_LAPACKE_SONAME, "modal analysis", "liblapacke", lapack_syms);

const td_modal_lapack *td_modal_lapack_load(td_error *err)
{
    return td_dynlib_ensure(&lapack_lib, err) == TD_OK ? &lapack : NULL;
}
