/*
 * Escaping for the self-contained HTML pages that both wings write (the
 * condition report in src/report, the Campbell diagram in src/simout):
 * one definition, in the core, so that neither wing includes the other.
 * Private to the library (not installed); static inline, nothing to link.
 */
#ifndef TD_CORE_HTML_H
#define TD_CORE_HTML_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>

/* Text inside HTML elements and attribute values. */
static inline void td_html_put_text(FILE *f, const char *s)
{
    for (; s != NULL && *s; s++) {
        switch (*s) {
        case '&': fputs("&amp;", f); break;
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '"': fputs("&quot;", f); break;
        case '\'': fputs("&#39;", f); break;
        default: fputc(*s, f);
        }
    }
}

/* A JavaScript string literal that is also safe inside <script>: '<' is
 * escaped so that no "</script>" can end the element early. */
static inline void td_html_put_js_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; s != NULL && *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c < 0x20 || c == '<' || c == '>' || c == '&')
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

/* A formatted table cell: "&mdash;" when v is not finite (never a
 * misleading 0).  A macro so that the format stays a literal the compiler
 * checks. */
#define TD_HTML_CELL(f, fmt, v)                                              \
    do {                                                                     \
        double cell_v_ = (v);                                                \
        fputs("<td class=num>", (f));                                        \
        if (isfinite(cell_v_))                                               \
            fprintf((f), fmt, cell_v_);                                      \
        else                                                                 \
            fputs("&mdash;", (f));                                           \
        fputs("</td>", (f));                                                 \
    } while (0)

/* A number for a page's script: `digits` significant digits (a plot
 * resolves far fewer than a file keeps), or null when not finite (never
 * a misleading 0). */
static inline void td_html_put_num(FILE *f, double v, int digits)
{
    if (isfinite(v))
        fprintf(f, "%.*g", digits, v);
    else
        fputs("null", f);
}

/* A JavaScript array of v[0..n-1] * scale, each as td_html_put_num. */
static inline void td_html_put_array(FILE *f, const double *v, size_t n, double scale, int digits)
{
    fputc('[', f);
    for (size_t i = 0; i < n; i++) {
        if (i)
            fputc(',', f);
        td_html_put_num(f, v[i] * scale, digits);
    }
    fputc(']', f);
}

#endif
