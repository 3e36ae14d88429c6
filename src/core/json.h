/*
 * The small pieces both wings' JSON writers share (the diagnosis documents
 * in src/report/json.c, the simulation documents in src/simout/docs_json.c):
 * one definition, in the core, so that neither wing includes the other.
 * Private to the library (not installed, as jansson's types must not reach
 * the public headers); static inline, nothing to link.
 */
#ifndef TD_CORE_JSON_H
#define TD_CORE_JSON_H

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/error.h"
#include "turbodiag/ofile.h"

/* A finite real, or null: JSON has no NaN, and "not available" must never
 * read as zero. */
static inline json_t *td_json_real_or_null(double v)
{
    return isfinite(v) ? json_real(v) : json_null();
}

/* jansson refuses strings that are not UTF-8 (a path or a CSV header from
 * another code page); such a string is written with its bytes above 0x7f
 * replaced by '?', so that the document is still produced and readable. */
static inline json_t *td_json_string_lossy(const char *s)
{
    json_t *j = json_string(s);
    if (j != NULL)
        return j;
    char buf[4096];
    size_t n = strlen(s);
    if (n >= sizeof buf)
        n = sizeof buf - 1;
    for (size_t i = 0; i < n; i++)
        buf[i] = ((unsigned char)s[i] < 0x80) ? s[i] : '?';
    buf[n] = '\0';
    return json_string(buf);
}

/* Dump a document, indented, with reals to `digits` significant digits,
 * to path (NULL or "-": standard output), atomically through td_ofile.  A
 * failed write is reported by the commit, with its reason.  The caller
 * keeps (and frees) doc. */
static inline td_status td_json_dump_doc(json_t *doc, const char *path, int digits, td_error *err)
{
    size_t flags = JSON_INDENT(2) | JSON_REAL_PRECISION(digits) | JSON_ENSURE_ASCII;
    if (doc == NULL)
        return td_error_set(err, TD_EINTERNAL, "JSON document could not be built");
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    if (json_dumpf(doc, td_ofile_stream(of), flags) == 0)
        fputc('\n', td_ofile_stream(of));
    return td_ofile_commit(of, err);
}

#endif
