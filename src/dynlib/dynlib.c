/* Outside libraries loaded on first use: see dynlib.h. */
#define _POSIX_C_SOURCE 200809L
#include "dynlib/dynlib.h"

#include <dlfcn.h>
#include <string.h>

td_status td_dynlib_load(const char *soname, const char *what, const char *package,
                         const td_dynlib_symbol *syms, size_t n, td_error *err)
{
    /* RTLD_LOCAL: the library's symbols do not become visible to other
     * libraries loaded later; RTLD_NOW: a broken installation is found
     * here, with a message, not at the first call in the middle of a
     * read. */
    void *h = dlopen(soname, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        const char *why = dlerror();
        return td_error_set(err, TD_EIO, "%s needs %s%s%s%s, which could not be loaded (%s)",
                            what, soname, package != NULL ? " (Debian package " : "",
                            package != NULL ? package : "", package != NULL ? ")" : "",
                            why != NULL ? why : "no reason given");
    }
    void *addr[64];
    if (n > sizeof addr / sizeof addr[0])
        return td_error_set(err, TD_EINTERNAL, "%s: %zu symbols asked of %s, at most %zu", what, n,
                            soname, sizeof addr / sizeof addr[0]);
    for (size_t i = 0; i < n; i++) {
        dlerror();
        addr[i] = dlsym(h, syms[i].name);
        if (addr[i] == NULL && !syms[i].optional)
            return td_error_set(err, TD_EIO, "%s needs %s from %s, which does not have it", what,
                                syms[i].name, soname);
    }
    for (size_t i = 0; i < n; i++) {
        if (syms[i].dest_len != sizeof addr[i])
            return td_error_set(err, TD_EINTERNAL, "%s: the pointer for %s has %zu bytes, not %zu",
                                what, syms[i].name, syms[i].dest_len, sizeof addr[i]);
    }
    for (size_t i = 0; i < n; i++)
        memcpy(syms[i].dest, &addr[i], sizeof addr[i]);
    return TD_OK;
}

td_status td_dynlib_ensure(td_dynlib *lib, td_error *err)
{
    pthread_mutex_lock(&lib->lock);
    if (!lib->tried) {
        td_error_clear(&lib->status);
        td_dynlib_load(lib->soname, lib->what, lib->package, lib->syms, lib->nsyms,
                       &lib->status);
        lib->tried = true;
    }
    td_status st = lib->status.code;
    if (st != TD_OK)
        td_error_set(err, st, "%s", lib->status.msg);
    pthread_mutex_unlock(&lib->lock);
    return st;
}
