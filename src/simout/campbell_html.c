/*
 * The Campbell diagram of simulate --campbell as one self-contained HTML
 * page (turbodiag/simout.h): the tracked frequencies against speed with
 * the order lines, drawn by uPlot, and the crossing and onset tables.
 *
 * uPlot, the pages' style (src/report/assets/page.css, shared with the
 * condition report) and the page script (src/simout/assets/campbell.js)
 * are embedded at build time: report.mk generates td_modal_campbell_assets.h
 * with tools/embed.sh.  Without that header the page still carries the
 * tables.
 */
#include "turbodiag/simout.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "core/html.h"

#if defined(__has_include)
#if __has_include("td_modal_campbell_assets.h")
#include "td_modal_campbell_assets.h"
#endif
#endif

/* Significant digits of plotted values, as in the condition report: a
 * plot resolves far less than five digits. */
#define CAMPBELL_PLOT_DIGITS 5

static void put_num(FILE *f, double v)
{
    td_html_put_num(f, v, CAMPBELL_PLOT_DIGITS);
}

static void put_array(FILE *f, const double *v, size_t n, double scale)
{
    td_html_put_array(f, v, n, scale, CAMPBELL_PLOT_DIGITS);
}

#ifdef TD_CAMPBELL_HAVE_ASSETS
static void put_bytes(FILE *f, const unsigned char *p, size_t n)
{
    fwrite(p, 1, n, f);
}
#endif

/* Colours of the whirl classes (forward, backward, mixed, torsional). */
static const char *campbell_colour(const char *whirl, const char *type)
{
    if (type != NULL && strcmp(type, "torsional") == 0)
        return "#2ca02c";
    if (whirl != NULL && strcmp(whirl, "forward") == 0)
        return "#1f77b4";
    if (whirl != NULL && strcmp(whirl, "backward") == 0)
        return "#d62728";
    return "#7f7f7f";
}

static void campbell_page(FILE *f, const td_simout_campbell *c, const char *machine_name,
                          const double *orders, size_t norders)
{
    fputs("<!DOCTYPE html>\n<html lang=en>\n<head>\n<meta charset=utf-8>\n<title>"
          "turbodiag Campbell diagram",
          f);
    if (machine_name != NULL && machine_name[0]) {
        fputs(": ", f);
        td_html_put_text(f, machine_name);
    }
    fputs("</title>\n<style>\n", f);
#ifdef TD_CAMPBELL_HAVE_ASSETS
    put_bytes(f, td_modal_campbell_uplot_css, td_modal_campbell_uplot_css_len);
    fputs("\n", f);
    put_bytes(f, td_modal_campbell_page_css, td_modal_campbell_page_css_len);
#endif
    fputs("\n</style>\n</head>\n<body>\n<h1>Campbell diagram", f);
    if (machine_name != NULL && machine_name[0]) {
        fputs(": ", f);
        td_html_put_text(f, machine_name);
    }
    fputs("</h1>\n<p class=note>Modes tracked across speeds by mode shape (MAC). Blue: "
          "forward whirl, red: backward, grey: mixed, green: torsional; dashed: the order "
          "lines.</p>\n<div class=plot id=plot-campbell></div>\n",
          f);
    fputs("<h2 id=critical>Order-line crossings</h2>\n<table id=crossings><tr><th>speed "
          "(rpm)</th><th>order</th><th>mode</th><th>frequency (Hz)</th><th>whirl</th>"
          "<th>forward share</th><th>type</th><th>damping ratio</th><th>log dec</th></tr>\n",
          f);
    for (size_t i = 0; i < c->ncrit; i++) {
        const td_simout_critical *x = &c->crit[i];
        fputs("<tr>", f);
        TD_HTML_CELL(f, "%.1f", x->speed_rpm);
        fprintf(f, "<td>%gX</td><td class=num>%zu</td>", x->order, x->mode.id);
        TD_HTML_CELL(f, "%.3f", x->mode.freq_hz);
        fputs("<td>", f);
        td_html_put_text(f, x->mode.whirl);
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.3f", x->mode.forward_share);
        fputs("<td>", f);
        td_html_put_text(f, x->mode.type);
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.5f", x->mode.damping_ratio);
        TD_HTML_CELL(f, "%.4f", x->mode.log_dec);
        fputs("</tr>\n", f);
    }
    fputs("</table>\n<h2 id=stability>Onsets of instability</h2>\n", f);
    if (c->nonsets == 0)
        fputs("<p>No tracked mode loses its damping over the range.</p>\n", f);
    else {
        fputs("<table id=onsets><tr><th>speed (rpm)</th><th>mode</th><th>frequency (Hz)</th>"
              "<th>whirl</th><th>type</th><th>method</th></tr>\n",
              f);
        for (size_t i = 0; i < c->nonsets; i++) {
            const td_simout_onset *o = &c->onsets[i];
            fputs("<tr class=cur>", f);
            TD_HTML_CELL(f, "%.1f", o->speed_rpm);
            fprintf(f, "<td class=num>%zu</td>", o->mode.id);
            TD_HTML_CELL(f, "%.3f", o->mode.freq_hz);
            fputs("<td>", f);
            td_html_put_text(f, o->mode.whirl);
            fputs("</td><td>", f);
            td_html_put_text(f, o->mode.type);
            fputs("</td><td>", f);
            td_html_put_text(f, o->method);
            fputs("</td></tr>\n", f);
        }
        fputs("</table>\n", f);
    }
    fputs("<p class=note id=td-status></p>\n<p class=note>Written by turbodiag simulate "
          "--campbell. Charts: uPlot (MIT licence), embedded.</p>\n<script>\n",
          f);
#ifdef TD_CAMPBELL_HAVE_ASSETS
    put_bytes(f, td_modal_campbell_uplot_js, td_modal_campbell_uplot_js_len);
#endif
    fputs("\n</script>\n<script>\nvar CB={rpm:", f);
    put_array(f, c->speeds_rpm, c->nspeeds, 1.0);
    double fmax = 0;
    fputs(",tracks:[", f);
    for (size_t t = 0; t < c->ntracks; t++) {
        const td_simout_mode *last = NULL;
        for (size_t s = 0; s < c->nspeeds; s++)
            if (isfinite(c->table[s * c->ntracks + t].freq_hz))
                last = &c->table[s * c->ntracks + t];
        if (last == NULL)
            continue;
        char label[96];
        snprintf(label, sizeof label, "mode %zu (%s%s)", last->id,
                 strcmp(last->type, "torsional") == 0 ? "torsional" : last->whirl,
                 strcmp(last->type, "torsional") == 0 ? "" : " whirl");
        fputs(t ? ",{label:" : "{label:", f);
        td_html_put_js_string(f, label);
        fputs(",colour:", f);
        td_html_put_js_string(f, campbell_colour(last->whirl, last->type));
        fputs(",f:[", f);
        for (size_t s = 0; s < c->nspeeds; s++) {
            double v = c->table[s * c->ntracks + t].freq_hz;
            if (s)
                fputc(',', f);
            put_num(f, v);
            if (isfinite(v) && v > fmax)
                fmax = v;
        }
        fputs("]}", f);
    }
    fputs("],orders:[", f);
    for (size_t o = 0; o < norders; o++) {
        if (o)
            fputc(',', f);
        put_num(f, orders[o]);
    }
    fputs("],fmax:", f);
    put_num(f, fmax > 0 ? 1.05 * fmax : 1.0);
    fputs("};\n", f);
#ifdef TD_CAMPBELL_HAVE_ASSETS
    /* The drawing script, src/simout/assets/campbell.js. */
    put_bytes(f, td_modal_campbell_page_js, td_modal_campbell_page_js_len);
#endif
    fputs("</script>\n</body>\n</html>\n", f);
}

td_status td_simout_write_campbell_html(const td_simout_campbell *c, const char *machine_name,
                                        const double *orders, size_t norders, const char *path,
                                        td_error *err)
{
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    campbell_page(td_ofile_stream(of), c, machine_name, orders, norders);
    return td_ofile_commit(of, err); /* reports a failed write with its reason */
}
