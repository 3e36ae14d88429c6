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

#include <pthread.h>

#include "dynlib/dynlib.h"

#ifndef TD_LAPACKE_SONAME
#error "TD_LAPACKE_SONAME must name liblapacke's soname (the Makefile passes it)"
#endif

/* Written once by lapack_load under pthread_once and read only after;
 * lapack_status is that load's outcome, a fact of the process. */
static td_modal_lapack lapack;
static pthread_once_t lapack_once = PTHREAD_ONCE_INIT;
static td_error lapack_status;

static void lapack_load(void)
{
    const td_dynlib_symbol syms[] = {
        {"LAPACKE_dpotrf_work", false, &lapack.dpotrf_work, sizeof lapack.dpotrf_work},
        {"LAPACKE_dpotrs_work", false, &lapack.dpotrs_work, sizeof lapack.dpotrs_work},
        {"LAPACKE_dgeev_work", false, &lapack.dgeev_work, sizeof lapack.dgeev_work},
        {"LAPACKE_zgesv_work", false, &lapack.zgesv_work, sizeof lapack.zgesv_work},
    };
    td_error_clear(&lapack_status);
    td_dynlib_load(TD_LAPACKE_SONAME, "modal analysis", "liblapacke", syms,
                   sizeof syms / sizeof syms[0], &lapack_status);
}

const td_modal_lapack *td_modal_lapack_load(td_error *err)
{
    pthread_once(&lapack_once, lapack_load);
    if (lapack_status.code != TD_OK) {
        td_error_set(err, lapack_status.code, "%s", lapack_status.msg);
        return NULL;
    }
    return &lapack;
}
