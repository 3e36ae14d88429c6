/*
 * Outside libraries loaded when first needed (dlopen), for the optional
 * formats and services whose libraries cost more to load than the work
 * most runs do: libmatio brings HDF5, libcurl, GnuTLS and Kerberos, 37
 * shared objects that took 10 ms of every `diagnose` run's CPU time before
 * its first sample was read, whether or not a MAT file was involved
 * (docs/benchmarks.md, issue 23 item 10).
 *
 * The library is named by the soname the build linked against (the
 * Makefile reads it from the development library, e.g. TD_MATIO_SONAME
 * "libmatio.so.11"), so the ABI is the one the headers describe; the file
 * that uses the library declares its function pointers with the headers'
 * own prototypes (__typeof__) and is still the only file that uses it.
 *
 * Ownership: the loaded library stays loaded for the process (dlclose is
 * never called: function pointers into it may be held anywhere).  Nothing
 * here prints.  A user file declares one static td_dynlib (TD_DYNLIB_INIT)
 * over its static table of pointers and calls td_dynlib_ensure() before
 * the first call through the table: the first caller loads, under the
 * td_dynlib's mutex, so that the table is written once and read only
 * after; the outcome is kept in the td_dynlib (a fact of the process, the
 * same for every later caller), not as error state of a call.
 */
#ifndef TURBODIAG_DYNLIB_H
#define TURBODIAG_DYNLIB_H

#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One symbol to resolve: its name, whether the caller can do without it,
 * and where its address goes (written with memcpy, so a function pointer
 * of any type can receive it without converting an object pointer). */
typedef struct td_dynlib_symbol {
    const char *name;
    bool optional;
    void *dest;      /* address of the caller's pointer variable       */
    size_t dest_len; /* sizeof that variable                            */
} td_dynlib_symbol;

/* One symbol of a table: TD_DYNLIB_SYM(mio, Mat_Open) for the member
 * Mat_Open of the static struct mio. */
#define TD_DYNLIB_SYM(table, fn) {#fn, false, &(table).fn, sizeof (table).fn}

/* A library loaded on first use, with its symbols (static storage). */
typedef struct td_dynlib {
    const char *soname, *what, *package;   /* as td_dynlib_load()          */
    const td_dynlib_symbol *syms;
    size_t nsyms;
    pthread_mutex_t lock;
    bool tried;                            /* the load was attempted       */
    td_error status;                       /* its outcome                  */
} td_dynlib;

#define TD_DYNLIB_INIT(soname, what, package, syms)                                 \
    {(soname), (what), (package), (syms), sizeof(syms) / sizeof((syms)[0]),         \
     PTHREAD_MUTEX_INITIALIZER, false, {TD_OK, ""}}

/* TD_OK once lib is loaded and its table filled (the first call loads);
 * the load's failure, copied into err, on this and every later call. */
td_status td_dynlib_ensure(td_dynlib *lib, td_error *err);

/* Load soname and resolve syms[0..n-1] from it and the libraries it
 * depends on.  TD_EIO when the library cannot be loaded or a required
 * symbol is missing: the message says what needed it ("what", e.g.
 * "reading MAT files"), the soname, the package that provides it
 * ("package", may be NULL) and the loader's own reason.  On failure no
 * destination is written. */
td_status td_dynlib_load(const char *soname, const char *what, const char *package,
                         const td_dynlib_symbol *syms, /* size n */
                         size_t n, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
