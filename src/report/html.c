/*
 * The condition report as one self-contained HTML page (see report.h).
 *
 * Layout of the page: a header with machine and recording, the verdicts,
 * the severity zones, the spectra, the tables of bands, orders and peaks,
 * then the optional parts (comparison, shaft positions, orbits, trend).
 * Numbers go into one inline JSON-like object (`TD`) that a short script
 * hands to uPlot; tables are plain HTML so that the numbers can be read
 * (and found by the browser test) without the script.
 *
 * The chart library is embedded at build time (report.mk generates
 * td_report_assets.h from the npm package).  Without that header the page
 * is still written, with the tables and a notice in place of the plots.
 */
#include "turbodiag/report.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "turbodiag/units.h"

#if defined(__has_include)
#if __has_include("td_report_assets.h")
#include "td_report_assets.h"
#endif
#endif

/* Significant digits of plotted values: a plot resolves far less than
 * five digits, and the page stays small (a 25 600-line spectrum is about
 * 300 kB). */
#define HTML_PLOT_DIGITS 5
/* The zoomed spectrum: the paper's coupling range. */
#define HTML_ZOOM_LO_HZ 3000.0
#define HTML_ZOOM_HI_HZ 7000.0
/* Micrometres per metre, for position and orbit plots. */
#define HTML_UM_PER_M 1e6

/* ------------------------------------------------------------- escaping */

/* Text inside HTML elements and attribute values. */
static void put_html(FILE *f, const char *s)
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
static void put_js_string(FILE *f, const char *s)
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

static void put_num(FILE *f, double v)
{
    if (isfinite(v))
        fprintf(f, "%.*g", HTML_PLOT_DIGITS, v);
    else
        fputs("null", f);
}

/* A formatted cell: "—" when v is not finite (never a misleading 0).  A
 * macro so that the format stays a literal the compiler checks. */
#define PUT_CELL(f, fmt, v)                                                  \
    do {                                                                     \
        double cell_v_ = (v);                                                \
        fputs("<td class=num>", (f));                                        \
        if (isfinite(cell_v_))                                               \
            fprintf((f), fmt, cell_v_);                                      \
        else                                                                 \
            fputs("&mdash;", (f));                                           \
        fputs("</td>", (f));                                                 \
    } while (0)

static void put_array(FILE *f, const double *v, size_t n, double scale)
{
    fputc('[', f);
    for (size_t i = 0; i < n; i++) {
        if (i)
            fputc(',', f);
        put_num(f, v[i] * scale);
    }
    fputc(']', f);
}

static double db20(double v)
{
    return (isfinite(v) && v > 0.0) ? 20.0 * log10(v) : NAN;
}

/* ------------------------------------------------------------------ CSS */

static const char page_css[] =
    "body{font:14px/1.4 system-ui,sans-serif;margin:1.5em auto;max-width:1100px;color:#222;"
    "padding:0 1em}"
    "h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.2em;margin-top:1.6em;"
    "border-bottom:1px solid #ccc}"
    "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ddd;"
    "padding:.2em .5em;vertical-align:top}th{background:#f3f3f3;text-align:left}"
    "td.num{text-align:right;font-variant-numeric:tabular-nums}"
    ".v{font-weight:bold;padding:.1em .6em;border-radius:.3em;color:#fff}"
    ".v-ok{background:#2e7d32}.v-watch{background:#e69500}.v-alert{background:#c62828}"
    ".v-not_evaluated{background:#888}"
    ".v-unknown{background:#6a4c93}"
    ".plot{margin:.5em 0 1em}.note{color:#555;font-size:.9em}"
    ".zones{display:flex;height:1.6em;width:100%;max-width:700px;position:relative;"
    "margin:.4em 0 1.6em}.zones div{color:#fff;text-align:center;font-weight:bold}"
    ".zA{background:#2e7d32}.zB{background:#7cb342}.zC{background:#e69500}"
    ".zD{background:#c62828}.marker{position:absolute;top:-.3em;bottom:-.3em;width:3px;"
    "background:#000}.marker span{position:absolute;top:2em;left:-3em;width:7em;"
    "text-align:center;font-size:.85em}"
    "tr.cur td{font-weight:bold;background:#fff8e1}"
    ".flex{display:flex;flex-wrap:wrap;gap:1em}"
    "#verdict-table td:nth-child(3){white-space:nowrap}";

/* ------------------------------------------------------------- sections */

static const char *level_str(const td_rules_flag *fl)
{
    return fl->evaluated ? td_rules_level_name(fl->level) : "not_evaluated";
}

static void put_badge(FILE *f, const char *level)
{
    fprintf(f, "<span class=\"v v-%s\">", level);
    put_html(f, strcmp(level, "not_evaluated") == 0 ? "not evaluated" : level);
    fputs("</span>", f);
}

static void put_evidence(FILE *f, size_t n, const td_rules_evidence *ev)
{
    for (size_t e = 0; e < n; e++) {
        if (e)
            fputs("<br>", f);
        put_html(f, ev[e].name);
        fputs(" = ", f);
        if (isfinite(ev[e].value))
            fprintf(f, "%.4g", ev[e].value);
        else
            fputs("n/a", f);
        if (ev[e].unit[0]) {
            fputc(' ', f);
            put_html(f, ev[e].unit);
        }
    }
}

static void section_header(FILE *f, const td_report *rep)
{
    const td_analysis_result *r = rep->current;
    fputs("<h1>turbodiag condition report</h1>\n<table>", f);
    if (rep->machine_name != NULL && rep->machine_name[0]) {
        fputs("<tr><th>machine</th><td>", f);
        put_html(f, rep->machine_name);
        fputs("</td></tr>", f);
    }
    if (rep->sensor_name != NULL && rep->sensor_name[0]) {
        fputs("<tr><th>sensor</th><td>", f);
        put_html(f, rep->sensor_name);
        fputs("</td></tr>", f);
    }
    if (r != NULL) {
        fputs("<tr><th>recording</th><td>", f);
        put_html(f, r->path);
        fputs(" (", f);
        put_html(f, r->format);
        fprintf(f, ", channel %d of %d", r->channel, r->channels);
        if (r->column[0]) {
            fputs(", column ", f);
            put_html(f, r->column);
        }
        fprintf(f, ")</td></tr><tr><th>sampling</th><td>%.6g Hz, %zu samples, %.6g s</td></tr>",
                r->sample_rate_hz, r->samples, r->duration_s);
        fprintf(f,
                "<tr><th>spectrum</th><td>%s window, %zu-sample segments, %.6g Hz resolution, "
                "%zu averages, %.0f %% overlap</td></tr>",
                td_spectrum_window_name(r->window), r->segment_samples, r->resolution_hz,
                r->averages, 100.0 * r->overlap);
        fprintf(f, "<tr><th>shaft</th><td>%.6g Hz (%.6g r/min), %s</td></tr>", r->shaft_hz,
                60.0 * r->shaft_hz,
                r->shaft_measured ? "measured from the 1X line" : "nominal speed");
        fprintf(f,
                "<tr><th>overall</th><td>%.4g m/s&sup2; r.m.s., peak %.4g m/s&sup2;, "
                "housing velocity ",
                r->overall_rms_m_s2, r->peak_abs_m_s2);
        if (isfinite(r->velocity_rms_m_s))
            fprintf(f, "%.4g mm/s r.m.s. (10-1000 Hz)", 1e3 * r->velocity_rms_m_s);
        else
            fputs("not available (1000 Hz above Nyquist)", f);
        fputs("</td></tr>", f);
    }
    if (rep->calibration != NULL) {
        const td_report_calibration *c = rep->calibration;
        fprintf(f, "<tr><th>calibration</th><td>samples &times; %.6g = ", c->scale);
        put_html(f, c->units);
        if (c->sensitivity_mv_per_g > 0.0)
            fprintf(f, " (sensitivity %.6g mV/g, full scale %.6g V)", c->sensitivity_mv_per_g,
                    c->full_scale_v);
        fprintf(f, "; %.6g to m/s&sup2;</td></tr>", c->scale_to_si);
    }
    if (rep->baseline != NULL) {
        fputs("<tr><th>baseline</th><td>", f);
        put_html(f, rep->baseline->path);
        fprintf(f, " (%.6g Hz, %.6g s)</td></tr>", rep->baseline->sample_rate_hz,
                rep->baseline->duration_s);
    }
    fputs("</table>\n", f);
    if (r != NULL && r->nwarnings > 0) {
        fputs("<p><b>Warnings:</b></p><ul>", f);
        for (size_t i = 0; i < r->nwarnings; i++) {
            fputs("<li>", f);
            put_html(f, r->warnings[i]);
            fputs("</li>", f);
        }
        fputs("</ul>\n", f);
    }
}

static void section_verdicts(FILE *f, const td_report *rep)
{
    if (rep->rules == NULL && rep->positions_result == NULL)
        return;
    fputs("<h2 id=verdicts>Verdicts</h2>\n<table id=verdict-table><tr><th>fault</th>"
          "<th>verdict</th><th>evidence</th><th>explanation</th></tr>\n",
          f);
    if (rep->rules != NULL) {
        /* The overall verdict: "unknown" when no rule could be evaluated,
         * shown apart from ok. */
        const char *ov = td_rules_level_name(td_rules_overall(rep->rules));
        fprintf(f, "<tr data-fault=\"overall\" data-level=\"%s\"><td>overall</td><td>", ov);
        put_badge(f, ov);
        fputs("</td><td></td><td>", f);
        put_html(f, strcmp(ov, "unknown") == 0
                        ? "No rule could be evaluated (see the reasons below): the condition is "
                          "unknown, not ok."
                        : "The worst level of the rules that could be evaluated.");
        fputs("</td></tr>\n", f);
        for (int i = 0; i < TD_RULES_FAULT_COUNT; i++) {
            const td_rules_flag *fl = &rep->rules->flags[i];
            fprintf(f, "<tr data-fault=\"%s\" data-level=\"%s\"><td>",
                    td_rules_fault_name(fl->fault), level_str(fl));
            put_html(f, td_rules_fault_name(fl->fault));
            fputs("</td><td>", f);
            put_badge(f, level_str(fl));
            fputs("</td><td>", f);
            put_evidence(f, fl->nevidence, fl->evidence);
            fputs("</td><td>", f);
            put_html(f, fl->explanation);
            fputs("</td></tr>\n", f);
        }
    }
    if (rep->positions_result != NULL) {
        for (size_t i = 0; i < rep->positions_result->nflags; i++) {
            const td_positions_flag *fl = &rep->positions_result->flags[i];
            const char *lv = td_rules_level_name(fl->level);
            fprintf(f, "<tr data-fault=\"positions:%s\" data-level=\"%s\"><td>shaft positions: ",
                    fl->what, lv);
            put_html(f, fl->what);
            fputs("</td><td>", f);
            put_badge(f, lv);
            fputs("</td><td>", f);
            put_evidence(f, fl->nevidence, fl->evidence);
            fputs("</td><td>", f);
            put_html(f, fl->explanation);
            fputs("</td></tr>\n", f);
        }
    }
    fputs("</table>\n", f);
    if (rep->rules != NULL && !rep->rules->have_baseline)
        fputs("<p class=note>No baseline was given: the order rules need one and are not "
              "evaluated; fretting is judged from structured content in the damage band "
              "above its noise floor, with the mesh family present.</p>\n",
              f);
}

/* One severity scale: a bar of the four zones with the value marked, and
 * the table of boundaries. */
static void put_zones(FILE *f, const char *id, const char *title, const td_severity_result *z,
                      double unit_scale, const char *unit)
{
    /* The bar ends a third beyond the C/D boundary (or beyond the value)
     * so that zone D has visible width. */
    double top = fmax(z->cd * 4.0 / 3.0, z->value * 1.05);
    double b[5] = {0.0, z->ab, z->bc, z->cd, top};
    fprintf(f, "<h3>%s</h3><div class=zones id=\"%s\">", title, id);
    for (int i = 0; i < 4; i++)
        fprintf(f, "<div class=z%c style=\"width:%.3f%%\">%c</div>", 'A' + i,
                100.0 * (b[i + 1] - b[i]) / top, 'A' + i);
    fprintf(f, "<div class=marker style=\"left:%.3f%%\"><span>%.3g %s</span></div></div>\n",
            100.0 * fmin(z->value / top, 1.0), z->value * unit_scale, unit);
    fprintf(f, "<table><tr><th>zone</th><th>range (%s)</th><th>meaning</th></tr>", unit);
    for (int i = 0; i < 4; i++) {
        fprintf(f, "<tr%s><td>%c</td><td>", (int)z->zone == i ? " class=cur" : "", 'A' + i);
        if (i == 3)
            fprintf(f, "&ge; %.3g", b[3] * unit_scale);
        else
            fprintf(f, "%.3g &ndash; %.3g", b[i] * unit_scale, b[i + 1] * unit_scale);
        fputs("</td><td>", f);
        put_html(f, td_severity_zone_meaning((td_severity_zone)i));
        fputs("</td></tr>", f);
    }
    fputs("</table>\n", f);
}

static void section_severity(FILE *f, const td_report *rep)
{
    int any = rep->velocity_zone != NULL;
    for (size_t i = 0; i < rep->norbits; i++)
        any |= rep->orbits[i].zone != NULL;
    if (!any)
        return;
    fputs("<h2 id=severity>Severity zones</h2>\n", f);
    if (rep->velocity_zone != NULL)
        put_zones(f, "zones-velocity",
                  "Bearing-housing velocity, r.m.s. 10-1000 Hz (ISO 10816-2 / 20816-2)",
                  rep->velocity_zone, 1e3, "mm/s");
    for (size_t i = 0; i < rep->norbits; i++) {
        if (rep->orbits[i].zone == NULL)
            continue;
        char id[48], title[256];
        snprintf(id, sizeof id, "zones-orbit-%zu", i);
        snprintf(title, sizeof title, "Shaft displacement S<sub>p-p</sub>, orbit %zu (ISO 7919-2)",
                 i + 1);
        put_zones(f, id, title, rep->orbits[i].zone, HTML_UM_PER_M, "&micro;m");
    }
}

static void section_bands(FILE *f, const td_report *rep)
{
    const td_analysis_result *r = rep->current;
    const td_analysis_result *b = rep->baseline;
    const td_rules_result *ru = rep->rules;
    fputs("<h2 id=bands>Bands</h2>\n<table id=band-table><tr><th>band</th><th>from (Hz)</th>"
          "<th>to (Hz)</th><th>r.m.s. (m/s&sup2;)</th><th>level (dB re 1 m/s&sup2;)</th>"
          "<th>noise floor (m/s&sup2;)</th><th>SNR (dB)</th>",
          f);
    if (b != NULL)
        fputs("<th>baseline r.m.s. (m/s&sup2;)</th><th>change (dB)</th>", f);
    fputs("</tr>\n", f);
    for (size_t i = 0; i < r->nbands; i++) {
        fputs("<tr><td>", f);
        put_html(f, r->bands[i].name);
        fputs("</td>", f);
        PUT_CELL(f, "%.6g", r->bands[i].lo_hz);
        PUT_CELL(f, "%.6g", r->bands[i].hi_hz);
        PUT_CELL(f, "%.4g", r->bands[i].rms_m_s2);
        PUT_CELL(f, "%.2f", db20(r->bands[i].rms_m_s2));
        PUT_CELL(f, "%.4g", r->bands[i].floor_rms_m_s2);
        PUT_CELL(f, "%.1f", r->bands[i].snr_db);
        if (b != NULL) {
            double brms = NAN, ch = NAN;
            for (size_t j = 0; j < b->nbands; j++)
                if (strcmp(b->bands[j].name, r->bands[i].name) == 0)
                    brms = b->bands[j].rms_m_s2;
            if (ru != NULL && ru->have_baseline && i < ru->nbands && ru->bands[i].available)
                ch = ru->bands[i].change_db;
            PUT_CELL(f, "%.4g", brms);
            if (ru != NULL && i < ru->nbands && ru->bands[i].state == TD_RULES_NEW)
                /* Against a baseline at its floor there is no dB change. */
                fprintf(f, "<td class=num>new, %.2f dB above floor</td>",
                        ru->bands[i].new_content_db);
            else if (ru != NULL && i < ru->nbands && ru->bands[i].state != TD_RULES_COMPARED &&
                     ru->bands[i].state != TD_RULES_UNAVAILABLE)
                fprintf(f, "<td class=num>%s</td>", td_rules_state_name(ru->bands[i].state));
            else
                PUT_CELL(f, "%+.2f", ch);
        }
        fputs("</tr>\n", f);
    }
    fputs("</table>\n", f);

    /* Orders with the rules' changes (matched by position: the rules list
     * 1X.., half orders, mesh lines; the changes of the first two groups
     * carry the same names as here). */
    const td_rules_orders *o = &r->features.orders;
    fputs("<h2 id=orders>Shaft orders</h2>\n<table id=order-table><tr><th>order</th>"
          "<th>frequency (Hz)</th><th>r.m.s. (m/s&sup2;)</th>",
          f);
    if (ru != NULL && ru->have_baseline)
        fputs("<th>change (dB)</th>", f);
    fputs("</tr>\n", f);
    for (size_t k = 0; k < o->nharmonics + (o->mesh_available ? 3u : 0u); k++) {
        char name[32];
        double freq, rms;
        if (k < o->nharmonics) {
            snprintf(name, sizeof name, "%zuX", k + 1);
            freq = (double)(k + 1) * o->shaft_hz;
            rms = o->harmonic_rms_m_s2[k];
        } else {
            long ord = (long)o->mesh_teeth + (long)(k - o->nharmonics) - 1;
            snprintf(name, sizeof name, "%ldX", ord);
            freq = (double)ord * o->shaft_hz;
            rms = o->mesh_rms_m_s2[k - o->nharmonics];
        }
        fprintf(f, "<tr><td>%s</td>", name);
        PUT_CELL(f, "%.2f", freq);
        PUT_CELL(f, "%.4g", rms);
        if (ru != NULL && ru->have_baseline) {
            double ch = NAN;
            for (size_t j = 0; j < ru->norders; j++)
                if (strcmp(ru->orders[j].name, name) == 0 && ru->orders[j].available)
                    ch = ru->orders[j].change_db;
            /* The mesh lines are named NZ-1, NZ, NZ+1 in the rules. */
            if (k >= o->nharmonics) {
                static const char *const mesh_names[3] = {"NZ-1", "NZ", "NZ+1"};
                for (size_t j = 0; j < ru->norders; j++)
                    if (strcmp(ru->orders[j].name, mesh_names[k - o->nharmonics]) == 0 &&
                        ru->orders[j].available)
                        ch = ru->orders[j].change_db;
            }
            PUT_CELL(f, "%+.2f", ch);
        }
        fputs("</tr>\n", f);
    }
    fputs("</table>\n", f);

    fputs("<h2 id=peaks>Largest peaks</h2>\n<table id=peak-table><tr><th>frequency (Hz)</th>"
          "<th>r.m.s. (m/s&sup2;)</th><th>order</th></tr>\n",
          f);
    for (size_t i = 0; i < r->npeaks; i++) {
        fputs("<tr>", f);
        PUT_CELL(f, "%.2f", r->peaks[i].freq_hz);
        PUT_CELL(f, "%.4g", r->peaks[i].rms_m_s2);
        fputs("<td>", f);
        put_html(f, r->peaks[i].order);
        fputs("</td></tr>\n", f);
    }
    fputs("</table>\n", f);
}

static void section_compare(FILE *f, const td_report *rep)
{
    const td_compare_result *c = rep->compare;
    fputs("<h2 id=compare>Comparison</h2>\n<p>Reference (a): ", f);
    put_html(f, rep->baseline != NULL ? rep->baseline->path : "a");
    fputs("; compared (b): ", f);
    put_html(f, rep->current != NULL ? rep->current->path : "b");
    fprintf(f, ". Common grid %.6g Hz, 0 &ndash; %.6g Hz. Positive dB: b is higher.</p>\n",
            c->df_hz, (double)(c->bins - 1) * c->df_hz);
    fprintf(f, "<p id=lsd>Log-spectral distance %.6g &ndash; %.6g Hz: <b>", c->lsd_lo_hz,
            c->lsd_hi_hz);
    if (isfinite(c->lsd_db))
        fprintf(f, "%.2f dB r.m.s.</b> over %zu cells", c->lsd_db, c->lsd_cells);
    else
        fputs("not available</b> (range beyond the common grid)", f);
    fputs("</p>\n<div class=plot id=plot-compare></div>\n", f);
    fputs("<table id=compare-bands><tr><th>band</th><th>a r.m.s. (m/s&sup2;)</th>"
          "<th>b r.m.s. (m/s&sup2;)</th><th>b &minus; a (dB)</th></tr>\n",
          f);
    for (size_t i = 0; i < c->nbands; i++) {
        fputs("<tr><td>", f);
        put_html(f, c->bands[i].name);
        fputs("</td>", f);
        PUT_CELL(f, "%.4g", c->bands[i].rms_a_m_s2);
        PUT_CELL(f, "%.4g", c->bands[i].rms_b_m_s2);
        PUT_CELL(f, "%+.2f", c->bands[i].diff_db);
        fputs("</tr>\n", f);
    }
    fprintf(f,
            "</table>\n<p>Lines paired within max(%.3g cells, %.3g %% of the frequency): %zu "
            "pairs.</p>\n<table id=compare-lines><tr><th>order</th><th>a (Hz)</th>"
            "<th>b (Hz)</th><th>b &minus; a (Hz)</th><th>a r.m.s.</th><th>b r.m.s.</th>"
            "<th>b &minus; a (dB)</th></tr>\n",
            c->line_tol_bins, 100.0 * c->line_tol_rel, c->nmatched);
    for (size_t i = 0; i < c->nlines; i++) {
        const td_compare_line *l = &c->lines[i];
        fputs("<tr><td>", f);
        put_html(f, l->order);
        fputs("</td>", f);
        PUT_CELL(f, "%.2f", l->freq_a_hz);
        PUT_CELL(f, "%.2f", l->freq_b_hz);
        PUT_CELL(f, "%+.3f", l->dfreq_hz);
        PUT_CELL(f, "%.4g", l->rms_a_m_s2);
        PUT_CELL(f, "%.4g", l->rms_b_m_s2);
        PUT_CELL(f, "%+.2f", l->diff_db);
        fputs("</tr>\n", f);
    }
    fputs("</table>\n", f);
}

static void section_positions(FILE *f, const td_report *rep)
{
    const td_positions_result *pr = rep->positions_result;
    fputs("<h2 id=positions>Shaft positions</h2>\n", f);
    if (pr != NULL) {
        fputs("<table id=position-table><tr><th>bearing</th><th>readings</th>"
              "<th>moved (&micro;m)</th><th>less common mode (&micro;m)</th>"
              "<th>drift (&micro;m/month)</th><th>eccentricity</th></tr>\n",
              f);
        for (size_t i = 0; i < pr->nbearings; i++) {
            const td_positions_bearing *b = &pr->bearings[i];
            fputs("<tr><td>", f);
            put_html(f, b->name);
            fprintf(f, "</td><td class=num>%zu</td>", b->nused);
            PUT_CELL(f, "%.1f", b->moved_m * HTML_UM_PER_M);
            PUT_CELL(f, "%.1f", b->res_m * HTML_UM_PER_M);
            PUT_CELL(f, "%.2f",
                     b->have_drift ? b->drift_m_s * TD_POSITIONS_MONTH_S * HTML_UM_PER_M : NAN);
            PUT_CELL(f, "%.3f", b->eccentricity);
            fputs("</tr>\n", f);
        }
        fputs("</table>\n", f);
    }
    if (rep->positions != NULL && rep->positions->nbearings > 0) {
        fputs("<p class=note>Each plot shows a journal's movement since its baseline "
              "reading (first point), with the radial clearance as a circle about that "
              "position.</p>\n<div class=flex>",
              f);
        for (size_t i = 0; i < rep->positions->nbearings; i++)
            fprintf(f, "<div class=plot id=plot-pos-%zu></div>", i);
        fputs("</div>\n", f);
    }
}

static void section_orbits(FILE *f, const td_report *rep)
{
    fputs("<h2 id=orbits>Orbits</h2>\n<table id=orbit-table><tr><th>orbit</th><th>source</th>"
          "<th>S<sub>max</sub> (&micro;m)</th><th>S<sub>p-p</sub> (&micro;m)</th>"
          "<th>1X ellipse (&micro;m)</th><th>precession</th></tr>\n",
          f);
    for (size_t i = 0; i < rep->norbits; i++) {
        const td_report_orbit *o = &rep->orbits[i];
        fprintf(f, "<tr><td>%zu</td><td>", i + 1);
        put_html(f, o->source_path);
        if (o->channels != NULL) {
            fputs(" (", f);
            put_html(f, o->channels);
            fputs(")", f);
        }
        fputs("</td>", f);
        PUT_CELL(f, "%.1f", o->res->s_max_m * HTML_UM_PER_M);
        PUT_CELL(f, "%.1f", o->res->s_pp_m * HTML_UM_PER_M);
        if (o->res->have_ellipse) {
            fprintf(f, "<td class=num>%.1f &times; %.1f</td><td>",
                    o->res->x1.semi_major_m * HTML_UM_PER_M,
                    o->res->x1.semi_minor_m * HTML_UM_PER_M);
            put_html(f, td_orbit_precession_name(o->res->x1.precession));
            fputs("</td>", f);
        } else {
            fputs("<td>&mdash;</td><td>&mdash;</td>", f);
        }
        fputs("</tr>\n", f);
    }
    fputs("</table>\n<div class=flex>", f);
    for (size_t i = 0; i < rep->norbits; i++)
        fprintf(f, "<div class=plot id=plot-orbit-%zu></div>", i);
    fputs("</div>\n", f);
}

/* ---- diagnose bode: peaks table, Bode and polar plots per probe ------- */

static void section_bode(FILE *f, const td_report_bode *b)
{
    fprintf(f, "<h2 id=bode>Run-up / coast-down: 1X against speed</h2>\n<p>Keyphasor ");
    put_html(f, b->keyphasor);
    fprintf(f, " (%d pulse%s per revolution, %zu pulses, %.6g Hz). 1X vector per revolution "
               "by computed order tracking; phase is the lag after the pulse, growing through "
               "a resonance.</p>\n",
            b->pulses_per_rev, b->pulses_per_rev == 1 ? "" : "s", b->npulses, b->sample_rate_hz);
    fputs("<table id=bode-table><tr><th>probe</th><th>peak (r/min)</th><th>1X amplitude</th>"
          "<th>phase lag (&deg;)</th><th>half-power band (r/min)</th><th>amplification "
          "factor</th><th>phase change (&deg;)</th></tr>\n",
          f);
    for (size_t i = 0; i < b->nprobes; i++) {
        const td_report_bode_probe *p = &b->probes[i];
        if (p->npeaks == 0) {
            fputs("<tr><td>", f);
            put_html(f, p->name);
            fputs("</td><td colspan=6>no peak with both half-power points in the record</td></tr>\n", f);
        }
        for (size_t k = 0; k < p->npeaks; k++) {
            const td_order_peak *pk = &p->peaks[k];
            fputs("<tr><td>", f);
            put_html(f, p->name);
            fputs("</td>", f);
            PUT_CELL(f, "%.1f", td_rad_s_to_rpm(pk->speed_rad_s));
            PUT_CELL(f, "%.4g", pk->amp);
            PUT_CELL(f, "%.1f", pk->phase_rad * TD_DEG_PER_RAD);
            fprintf(f, "<td class=num>%.1f &ndash; %.1f</td>",
                    td_rad_s_to_rpm(pk->lo_rad_s),
                    td_rad_s_to_rpm(pk->hi_rad_s));
            PUT_CELL(f, "%.2f", pk->amplification_factor);
            PUT_CELL(f, "%.1f", pk->phase_change_rad * TD_DEG_PER_RAD);
            fputs("</tr>\n", f);
        }
    }
    fputs("</table>\n", f);
    if (b->predicted != NULL) {
        const td_unbalance_result *u = b->predicted;
        fputs("<p>Predicted for ", f);
        put_html(f, u->machine_path);
        fputs(" (steady unbalance response, as <code>simulate --unbalance-response</code>; a "
              "run-up passes its peaks a little late, a coast-down a little early):</p>\n"
              "<table id=bode-predicted><tr><th>sensor</th><th>peak (r/min)</th><th>phase lag "
              "(&deg;)</th><th>amplification factor</th></tr>\n",
              f);
        for (size_t i = 0; i < u->nprobes; i++)
            for (size_t k = 0; k < u->probes[i].npeaks; k++) {
                const td_unbalance_peak *q = &u->probes[i].peaks[k];
                fputs("<tr><td>", f);
                put_html(f, u->probes[i].name);
                fputs("</td>", f);
                PUT_CELL(f, "%.1f", td_rad_s_to_rpm(q->speed_rad_s));
                PUT_CELL(f, "%.1f", q->phase_lag_rad * TD_DEG_PER_RAD);
                PUT_CELL(f, "%.2f", q->amplification_factor);
                fputs("</tr>\n", f);
            }
        fputs("</table>\n", f);
    }
    for (size_t i = 0; i < b->nprobes; i++)
        fprintf(f, "<div class=plot id=plot-bode-%zu></div><div class=flex><div class=plot "
                   "id=plot-polar-%zu></div></div>\n",
                i, i);
}

static void data_bode(FILE *f, const td_report_bode *b)
{
    const double rpm = td_rad_s_to_rpm(1.0), deg = TD_DEG_PER_RAD;
    fputs("bode:[", f);
    for (size_t i = 0; i < b->nprobes; i++) {
        const td_report_bode_probe *p = &b->probes[i];
        fputs(i ? ",{name:" : "{name:", f);
        put_js_string(f, p->name);
        fputs(",unit:", f);
        put_js_string(f, p->unit);
        const char *keys[3] = {",rpm:[", ",amp:[", ",lag:["};
        for (int a = 0; a < 3; a++) {
            fputs(keys[a], f);
            for (size_t k = 0; k < p->npoints; k++) {
                if (k)
                    fputc(',', f);
                const td_order_point *q = &p->points[k];
                put_num(f, a == 0 ? q->speed_rad_s * rpm : a == 1 ? q->amp[0] : q->phase_rad[0] * deg);
            }
            fputc(']', f);
        }
        fputs(",peaks:[", f);
        for (size_t k = 0; k < p->npeaks; k++) {
            fputs(k ? ",[" : "[", f);
            put_num(f, p->peaks[k].speed_rad_s * rpm);
            fputc(',', f);
            put_num(f, p->peaks[k].amp);
            fputc(']', f);
        }
        fputs("]}", f);
    }
    fputs("],\n", f);
}

static void section_trend(FILE *f, const td_report *rep)
{
    const td_history_trend *t = rep->trend;
    fprintf(f, "<h2 id=trend>Condition history</h2>\n<p>%zu recordings.</p>\n", t->nrecords);
    fputs("<table id=trend-table><tr><th>machine</th><th>sensor</th><th>line</th>"
          "<th>points</th><th>first (dB)</th><th>last (dB)</th><th>change (dB)</th>"
          "<th>drift (dB/month)</th></tr>\n",
          f);
    for (size_t i = 0; i < t->nseries; i++) {
        const td_history_series *s = &t->series[i];
        fputs("<tr><td>", f);
        put_html(f, s->machine);
        fputs("</td><td>", f);
        put_html(f, s->sensor);
        fputs("</td><td>", f);
        put_html(f, s->name);
        fprintf(f, "</td><td class=num>%zu</td>", s->n);
        PUT_CELL(f, "%.2f", s->n ? db20(s->rms_m_s2[0]) : NAN);
        PUT_CELL(f, "%.2f", s->n ? db20(s->rms_m_s2[s->n - 1]) : NAN);
        PUT_CELL(f, "%+.2f", s->change_db);
        PUT_CELL(f, "%+.3f", s->have_drift ? s->drift_db_per_month : NAN);
        fputs("</tr>\n", f);
    }
    fputs("</table>\n<div id=plot-trend-box></div>\n", f);
}

/* ---------------------------------------------------------------- data */

static void data_spectrum(FILE *f, const char *key, const td_analysis_result *r)
{
    fprintf(f, "%s:{df:", key);
    put_num(f, r->resolution_hz);
    fputs(",label:", f);
    put_js_string(f, r->path);
    fputs(",rms:", f);
    put_array(f, r->rms, r->bins, 1.0);
    fputs("},\n", f);
}

static void write_data(FILE *f, const td_report *rep)
{
    const td_analysis_result *r = rep->current;
    fputs("var TD={\n", f);
    if (r != NULL && r->rms != NULL && r->bins >= 2) {
        data_spectrum(f, "cur", r);
        if (rep->baseline != NULL && rep->baseline->rms != NULL && rep->baseline->bins >= 2)
            data_spectrum(f, "base", rep->baseline);
        fputs("bands:[", f);
        for (size_t i = 0; i < r->nbands; i++) {
            fputs(i ? ",{name:" : "{name:", f);
            put_js_string(f, r->bands[i].name);
            fputs(",lo:", f);
            put_num(f, r->bands[i].lo_hz);
            fputs(",hi:", f);
            put_num(f, r->bands[i].hi_hz);
            fputc('}', f);
        }
        fputs("],\nmesh:[", f);
        const td_rules_orders *o = &r->features.orders;
        for (int d = -1; d <= 1; d++) {
            long ord = (long)o->mesh_teeth + d;
            fprintf(f, "%s{label:\"%ldX\",f:", d > -1 ? "," : "", ord);
            put_num(f, (double)ord * r->shaft_hz);
            fputc('}', f);
        }
        fprintf(f, "],\nzoom:[%g,%g],\n", HTML_ZOOM_LO_HZ, HTML_ZOOM_HI_HZ);
    }
    if (rep->compare != NULL) {
        const td_compare_result *c = rep->compare;
        fputs("cmp:{df:", f);
        put_num(f, c->df_hz);
        fputs(",a:", f);
        put_js_string(f, rep->baseline != NULL ? rep->baseline->path : "a");
        fputs(",b:", f);
        put_js_string(f, r != NULL ? r->path : "b");
        fputs(",psdA:", f);
        put_array(f, c->psd_a, c->bins, 1.0);
        fputs(",psdB:", f);
        put_array(f, c->psd_b, c->bins, 1.0);
        fputs("},\n", f);
    }
    if (rep->positions != NULL) {
        const td_positions *p = rep->positions;
        double clearance = rep->positions_cfg != NULL ? rep->positions_cfg->clearance_m : 0.0;
        fputs("pos:{clearance:", f);
        put_num(f, clearance * HTML_UM_PER_M);
        fputs(",bearings:[", f);
        for (size_t b = 0; b < p->nbearings; b++) {
            /* Movement relative to this bearing's first reading in the
             * analysis window (the baseline of the positions stage). */
            double since = (rep->positions_cfg != NULL && rep->positions_cfg->use_since)
                               ? rep->positions_cfg->since_t_s
                               : -INFINITY;
            double x0 = NAN, y0 = NAN, t0 = INFINITY;
            for (size_t i = 0; i < p->nreadings; i++) {
                const td_positions_reading *rd = &p->readings[i];
                if (rd->bearing == b && rd->t_s >= since && rd->t_s < t0) {
                    t0 = rd->t_s;
                    x0 = rd->x_m;
                    y0 = rd->y_m;
                }
            }
            fputs(b ? ",{name:" : "{name:", f);
            put_js_string(f, p->names[b]);
            fputs(",x:[", f);
            size_t k = 0;
            for (size_t i = 0; i < p->nreadings; i++) {
                const td_positions_reading *rd = &p->readings[i];
                if (rd->bearing != b || rd->t_s < since)
                    continue;
                if (k++)
                    fputc(',', f);
                put_num(f, (rd->x_m - x0) * HTML_UM_PER_M);
            }
            fputs("],y:[", f);
            k = 0;
            for (size_t i = 0; i < p->nreadings; i++) {
                const td_positions_reading *rd = &p->readings[i];
                if (rd->bearing != b || rd->t_s < since)
                    continue;
                if (k++)
                    fputc(',', f);
                put_num(f, (rd->y_m - y0) * HTML_UM_PER_M);
            }
            fputs("]}", f);
        }
        fputs("]},\n", f);
    }
    if (rep->norbits > 0) {
        fputs("orbits:[", f);
        for (size_t i = 0; i < rep->norbits; i++) {
            const td_orbit_result *o = rep->orbits[i].res;
            fputs(i ? ",{label:" : "{label:", f);
            put_js_string(f, rep->orbits[i].source_path);
            fputs(",h:", f);
            put_array(f, o->plot_h_m, o->nplot, HTML_UM_PER_M);
            fputs(",v:", f);
            put_array(f, o->plot_v_m, o->nplot, HTML_UM_PER_M);
            fputs(",mh:", f);
            put_num(f, o->mean_h_m * HTML_UM_PER_M);
            fputs(",mv:", f);
            put_num(f, o->mean_v_m * HTML_UM_PER_M);
            fputc('}', f);
        }
        fputs("],\n", f);
    }
    if (rep->trend != NULL) {
        const td_history_trend *t = rep->trend;
        fputs("trend:[", f);
        size_t k = 0;
        for (size_t i = 0; i < t->nseries; i++) {
            const td_history_series *s = &t->series[i];
            if (s->is_order)
                continue;
            fputs(k++ ? ",{machine:" : "{machine:", f);
            put_js_string(f, s->machine);
            fputs(",sensor:", f);
            put_js_string(f, s->sensor);
            fputs(",name:", f);
            put_js_string(f, s->name);
            fputs(",t:", f);
            put_array(f, s->t_s, s->n, 1.0);
            fputs(",db:[", f);
            for (size_t j = 0; j < s->n; j++) {
                if (j)
                    fputc(',', f);
                put_num(f, db20(s->rms_m_s2[j]));
            }
            fputs("]}", f);
        }
        fputs("],\n", f);
    }
    if (rep->bode != NULL)
        data_bode(f, rep->bode);
    fputs("};\n", f);
}

/* The page's drawing script: builds the uPlot instances from TD, then
 * records on <body> how many plots exist and how many canvases carry
 * pixels, for the browser test.  An array of pieces written in sequence:
 * C11 guarantees string literals of 4095 characters only. */
static const char *const page_js[] = {
    "(function(){\n",
    "var errors=[];window.addEventListener('error',function(e){errors.push(String(e.message));});\n",
    "var plots=[];\n",
    "var COL=['#1f5fbf','#888888','#c62828','#2e7d32','#6a1b9a','#e69500','#00838f','#5d4037'];\n",
    "function width(){return Math.min(1060,document.body.clientWidth||1000);}\n",
    "function pos(v){return v!=null&&v>0?v:null;}\n",
    "function logTicks(u,vals){return vals.map(function(v){return v==null?'':(+v).toExponential(0);});}\n",
    "function freqs(n,df){var x=new Array(n);for(var i=0;i<n;i++)x[i]=i*df;return x;}\n",
    "function shade(bands,mesh){return function(u){var c=u.ctx;c.save();\n",
    "  bands.forEach(function(b,i){var x0=u.valToPos(b.lo,'x',true),x1=u.valToPos(b.hi,'x',true);\n",
    "    c.fillStyle=['rgba(230,149,0,0.13)','rgba(31,95,191,0.10)','rgba(198,40,40,0.13)',",
    "'rgba(46,125,50,0.12)'][i%4];\n",
    "    c.fillRect(x0,u.bbox.top,x1-x0,u.bbox.height);});c.restore();};}\n",
    "function marks(bands,mesh){return function(u){var c=u.ctx,pr=devicePixelRatio||1;c.save();\n",
    "  c.font=(11*pr)+'px sans-serif';c.textAlign='center';\n",
    "  var x0=u.scales.x.min,x1=u.scales.x.max;\n",
    "  mesh.forEach(function(m){if(m.f<x0||m.f>x1)return;var x=u.valToPos(m.f,'x',true);\n",
    "    c.strokeStyle='#c62828';c.setLineDash([4*pr,3*pr]);c.beginPath();c.moveTo(x,u.bbox.top);\n",
    "    c.lineTo(x,u.bbox.top+u.bbox.height);c.stroke();c.fillStyle='#c62828';\n",
    "    c.fillText(m.label,x,u.bbox.top+12*pr);});\n",
    "  c.setLineDash([]);c.fillStyle='#444';bands.forEach(function(b){var lo=Math.max(b.lo,x0),",
    "hi=Math.min(b.hi,x1);if(hi<=lo)return;\n",
    "    c.fillText(b.name,u.valToPos((lo+hi)/2,'x',true),u.bbox.top+u.bbox.height-6*pr);});\n",
    "  c.restore();};}\n",
    "function spectrum(id,title,zoom){var el=document.getElementById(id);if(!el)return;\n",
    "  var d=TD.cur,n=d.rms.length,data,series=[{label:'frequency (Hz)'}];\n",
    "  var cur={label:'current: '+d.label,stroke:COL[0],width:1,points:{show:false},spanGaps:true};\n",
    "  var xc=freqs(n,d.df),yc=d.rms.map(pos);\n",
    "  if(TD.base){var b=TD.base,xb=freqs(b.rms.length,b.df);\n",
    "    data=uPlot.join([[xb,b.rms.map(pos)],[xc,yc]]);\n",
    "    series.push({label:'baseline: '+b.label,stroke:'rgba(120,120,120,0.75)',width:1,",
    "points:{show:false},spanGaps:true});series.push(cur);}\n",
    "  else{data=[xc,yc];series.push(cur);}\n",
    "  var u=new uPlot({title:title,width:width(),height:340,series:series,\n",
    "    scales:{x:{time:false},y:{distr:3,log:10}},\n",
    "    axes:[{label:'frequency (Hz)'},{label:'amplitude (m/s\\u00b2 r.m.s. per line)',size:70,values:logTicks}],\n",
    "    cursor:{drag:{x:true,y:false}},\n",
    "    hooks:{drawClear:[shade(TD.bands,TD.mesh)],draw:[marks(TD.bands,TD.mesh)]}},data,el);\n",
    "  if(zoom){var nyq=(n-1)*d.df;u.setScale('x',{min:Math.min(TD.zoom[0],nyq),",
    "max:Math.min(TD.zoom[1],nyq)});}\n",
    "  plots.push(u);}\n",
    "function xy(id,title,sets,lim){var el=document.getElementById(id);if(!el)return;\n",
    "  var series=[{}],data=[null];sets.forEach(function(s,i){series.push({label:s.label,",
    "stroke:s.color||COL[i],width:s.width||1.5,\n",
    "    fill:null,paths:uPlot.paths.linear(),points:{show:!!s.points,size:5,fill:s.color||COL[i]},",
    "facets:[{scale:'x',auto:false},{scale:'y',auto:false}]});\n",
    "    data.push([s.x,s.y]);});\n",
    "  var u=new uPlot({mode:2,title:title,width:380,height:400,series:series,legend:{live:false},\n",
    "    scales:{x:{time:false,auto:false,range:[lim[0],lim[1]]},y:{auto:false,range:[lim[2],lim[3]]}},\n",
    "    axes:[{label:'horizontal (\\u00b5m)'},{label:'vertical (\\u00b5m)',size:60}]},data,el);\n",
    "  plots.push(u);}\n",
    "function circle(r,cx,cy){var x=[],y=[];for(var i=0;i<=128;i++){var a=2*Math.PI*i/128;",
    "x.push(cx+r*Math.cos(a));y.push(cy+r*Math.sin(a));}return {x:x,y:y};}\n",
    "function limits(xs,ys,minHalf){var lo=Infinity,hi=-Infinity,lo2=Infinity,hi2=-Infinity;\n",
    "  xs.forEach(function(v){if(v!=null){lo=Math.min(lo,v);hi=Math.max(hi,v);}});\n",
    "  ys.forEach(function(v){if(v!=null){lo2=Math.min(lo2,v);hi2=Math.max(hi2,v);}});\n",
    "  var cx=(lo+hi)/2,cy=(lo2+hi2)/2,h=Math.max(hi-lo,hi2-lo2,2*minHalf)*0.55;\n",
    "  if(!(h>0))h=1;return [cx-h,cx+h,cy-h,cy+h];}\n",
    "function run(){\n",
    "  if(typeof uPlot==='undefined'){errors.push('chart library not embedded');return;}\n",
    "  if(TD.cur){spectrum('plot-full','Spectrum, 0 to Nyquist (drag to zoom, double-click to ",
    "reset)',false);\n",
    "    spectrum('plot-zoom','Spectrum, 3-7 kHz (drag to zoom, double-click to reset)',true);}\n",
    "  if(TD.cmp){var c=TD.cmp,n=c.psdA.length,x=freqs(n,c.df);\n",
    "    var u=new uPlot({title:'Comparison: amplitude spectral density on the common grid',",
    "width:width(),height:340,\n",
    "      series:[{label:'frequency (Hz)'},{label:'a: '+c.a,stroke:COL[1],width:1,",
    "points:{show:false},spanGaps:true},\n",
    "        {label:'b: '+c.b,stroke:COL[0],width:1,points:{show:false},spanGaps:true}],\n",
    "      scales:{x:{time:false},y:{distr:3,log:10}},\n",
    "      axes:[{label:'frequency (Hz)'},{label:'ASD (m/s\\u00b2/\\u221aHz)',size:70,values:logTicks}],\n",
    "      hooks:{drawClear:[shade(TD.bands||[],[])],draw:[marks(TD.bands||[],TD.mesh||[])]}},\n",
    "      [x,c.psdA.map(function(v){return pos(v)!=null?Math.sqrt(v):null;}),",
    "c.psdB.map(function(v){return pos(v)!=null?Math.sqrt(v):null;})],\n",
    "      document.getElementById('plot-compare'));plots.push(u);}\n",
    "  if(TD.pos){TD.pos.bearings.forEach(function(b,i){var r=TD.pos.clearance;\n",
    "    var sets=[{label:'bearing '+b.name,x:b.x,y:b.y,points:true}];\n",
    "    if(r>0){var c=circle(r,0,0);sets.push({label:'clearance '+r+' \\u00b5m',x:c.x,y:c.y,",
    "color:'#888',width:1});}\n",
    "    xy('plot-pos-'+i,'Bearing '+b.name+': movement since baseline',sets,",
    "limits(b.x,b.y,r>0?r:1));});}\n",
    "  if(TD.orbits){TD.orbits.forEach(function(o,i){var sets=[{label:'orbit',x:o.h,y:o.v}];\n",
    "    sets.push({label:'mean position',x:[o.mh],y:[o.mv],points:true,color:'#c62828'});\n",
    "    xy('plot-orbit-'+i,'Orbit '+(i+1)+': '+o.label,sets,limits(o.h,o.v,1));});}\n",
    "  if(TD.trend&&TD.trend.length){var groups={},keys=[];TD.trend.forEach(function(s){var ",
    "k=s.machine+'\\u0000'+s.sensor;\n",
    "      if(!groups[k]){groups[k]=[];keys.push(k);}groups[k].push(s);});\n",
    "    var box=document.getElementById('plot-trend-box');\n",
    "    keys.forEach(function(k,gi){var g=groups[k],el=document.createElement('div');",
    "el.className='plot';el.id='plot-trend-'+gi;box.appendChild(el);\n",
    "      var data=uPlot.join(g.map(function(s){return [s.t,s.db];}));\n",
    "      var series=[{label:'time'}].concat(g.map(function(s,i){return {label:s.name,",
    "stroke:COL[i%COL.length],width:1.5,points:{show:true,size:6},spanGaps:true};}));\n",
    "      var who=(g[0].machine?g[0].machine+' / ':'')+(g[0].sensor||'(no sensor name)');\n",
    "      plots.push(new uPlot({title:'Band levels over time: '+who,width:width(),height:300,",
    "series:series,\n",
    "        scales:{x:{time:true}},axes:[{label:'recording time (UTC)'},{label:'level ",
    "(dB re 1 m/s\\u00b2)',size:60}],\n",
    "        tzDate:function(ts){return uPlot.tzDate(new Date(ts*1e3),'Etc/UTC');}},data,el));});}\n",
    "  function expTicks(u,vals){return vals.map(function(v){return v==null?'':v===0?'0':",
    "(+v).toExponential(1);});}\n",
    "  if(TD.bode){TD.bode.forEach(function(p,i){var el=document.getElementById('plot-bode-'+i);\n",
    "    var o=[],k=p.rpm.map(function(_,j){return j;}).sort(function(a,b){return p.rpm[a]-p.rpm[b];});\n",
    "    var x=k.map(function(j){return p.rpm[j];}),a=k.map(function(j){return p.amp[j];}),",
    "g=k.map(function(j){return p.lag[j];});\n",
    "    for(var j=1;j<g.length;j++){while(g[j]-g[j-1]>180)g[j]-=360;while(g[j]-g[j-1]<-180)g[j]+=360;}\n",
    "    plots.push(new uPlot({title:'Bode: '+p.name+' (1X amplitude and phase lag)',width:width(),",
    "height:360,\n",
    "      series:[{label:'speed (r/min)'},{label:'1X amplitude ('+p.unit+')',stroke:COL[0],",
    "width:1.5,scale:'a',points:{show:false}},\n",
    "        {label:'phase lag (\\u00b0)',stroke:COL[2],width:1.5,scale:'p',points:{show:false}}],\n",
    "      scales:{x:{time:false}},axes:[{label:'speed (r/min)'},{scale:'a',label:'1X amplitude',",
    "size:70,values:expTicks},\n",
    "        {scale:'p',side:1,label:'phase lag (\\u00b0)',grid:{show:false}}]},[x,a,g],el));\n",
    "    var px=[],py=[],lim=0;for(var j=0;j<x.length;j++){var r=a[j],t=g[j]*Math.PI/180;",
    "px.push(r*Math.cos(t));py.push(-r*Math.sin(t));lim=Math.max(lim,r);}\n",
    "    if(!(lim>0))lim=1;lim*=1.1;var c=circle(lim/1.1,0,0);\n",
    "    var u=new uPlot({mode:2,title:'Polar: '+p.name+' (lag clockwise)',width:420,height:440,",
    "legend:{live:false},\n",
    "      series:[{},{label:'1X',stroke:COL[0],width:1.5,paths:uPlot.paths.linear(),",
    "points:{show:false},facets:[{scale:'x',auto:false},{scale:'y',auto:false}]},\n",
    "        {label:'peak amplitude',stroke:'#888',width:1,paths:uPlot.paths.linear(),",
    "points:{show:false},facets:[{scale:'x',auto:false},{scale:'y',auto:false}]}],\n",
    "      scales:{x:{time:false,auto:false,range:[-lim,lim]},y:{auto:false,range:[-lim,lim]}},\n",
    "      axes:[{label:'in phase',values:expTicks},{label:'quadrature',size:70,values:expTicks}]},",
    "[null,[px,py],[c.x,c.y]],",
    "document.getElementById('plot-polar-'+i));plots.push(u);});}\n",
    "}\n",
    "try{run();}catch(e){errors.push(String(e&&e.message||e));}\n",
    "function check(){var painted=0;document.querySelectorAll('.uplot canvas').forEach(",
    "function(cv){\n",
    "    try{var d=cv.getContext('2d').getImageData(0,0,cv.width,cv.height).data;\n",
    "      for(var i=3;i<d.length;i+=16)if(d[i]!==0){painted++;break;}}catch(e){errors.push(",
    "String(e.message));}});\n",
    "  var b=document.body;b.setAttribute('data-td-plots',plots.length);",
    "b.setAttribute('data-td-painted',painted);\n",
    "  b.setAttribute('data-td-errors',errors.length);\n",
    "  var s=document.getElementById('td-status');if(s)s.textContent=plots.length+' plots drawn'+",
    "(errors.length?'; errors: '+errors.join('; '):'');}\n",
    "setTimeout(check,0);\n",
    "})();\n",
    NULL};

#ifdef TD_REPORT_HAVE_ASSETS
static void put_bytes(FILE *f, const unsigned char *p, size_t n)
{
    fwrite(p, 1, n, f);
}
#endif

static void write_page(FILE *f, const td_report *rep)
{
    fputs("<!DOCTYPE html>\n<html lang=en>\n<head>\n<meta charset=utf-8>\n"
          "<meta name=viewport content=\"width=device-width, initial-scale=1\">\n<title>",
          f);
    fputs("turbodiag report", f);
    if (rep->machine_name != NULL && rep->machine_name[0]) {
        fputs(": ", f);
        put_html(f, rep->machine_name);
    }
    if (rep->current != NULL) {
        fputs(" &ndash; ", f);
        put_html(f, rep->current->path);
    }
    fputs("</title>\n<style>\n", f);
#ifdef TD_REPORT_HAVE_ASSETS
    put_bytes(f, td_report_uplot_css, td_report_uplot_css_len);
#endif
    fputs("\n", f);
    fputs(page_css, f);
    fputs("\n</style>\n</head>\n<body>\n", f);
    section_header(f, rep);
    section_verdicts(f, rep);
    section_severity(f, rep);
    if (rep->current != NULL && rep->current->rms != NULL) {
        fputs("<h2 id=spectrum>Spectrum</h2>\n<p class=note>Log amplitude, r.m.s. per "
              "spectral line. Shaded: the bands; dashed: the mesh orders.",
              f);
        if (rep->baseline != NULL)
            fputs(" Grey: the baseline.", f);
        fputs("</p>\n<noscript><p>The plots need JavaScript; the tables below hold the "
              "numbers.</p></noscript>\n<div class=plot id=plot-full></div>\n"
              "<div class=plot id=plot-zoom></div>\n",
              f);
        section_bands(f, rep);
    }
    if (rep->compare != NULL)
        section_compare(f, rep);
    if (rep->positions != NULL || rep->positions_result != NULL)
        section_positions(f, rep);
    if (rep->norbits > 0)
        section_orbits(f, rep);
    if (rep->trend != NULL)
        section_trend(f, rep);
    if (rep->bode != NULL)
        section_bode(f, rep->bode);
    fputs("<p class=note id=td-status></p>\n<p class=note>Written by turbodiag. Charts: "
          "uPlot (MIT licence), embedded.</p>\n",
          f);
#ifndef TD_REPORT_HAVE_ASSETS
    fputs("<p><b>This build has no chart library embedded (see report.mk); only the "
          "tables are shown.</b></p>\n",
          f);
#endif
    fputs("<script>\n", f);
#ifdef TD_REPORT_HAVE_ASSETS
    put_bytes(f, td_report_uplot_js, td_report_uplot_js_len);
#endif
    fputs("\n</script>\n<script>\n", f);
    write_data(f, rep);
    for (size_t i = 0; page_js[i] != NULL; i++)
        fputs(page_js[i], f);
    fputs("</script>\n</body>\n</html>\n", f);
}

td_status td_report_write_html(const td_report *rep, const char *path, td_error *err)
{
    if (rep->current == NULL && rep->trend == NULL && rep->positions == NULL &&
        rep->positions_result == NULL && rep->norbits == 0 && rep->bode == NULL)
        return td_error_set(err, TD_EINVAL, "%s: the report has nothing to show",
                            path != NULL ? path : "report");
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    write_page(td_ofile_stream(of), rep);
    return td_ofile_commit(of, err); /* reports a failed write with its reason */
}

/* ------------------------------------------------------ Campbell page */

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

static const char *const campbell_js[] = {
    "(function(){var st=document.getElementById('td-status');\n",
    "if(typeof uPlot==='undefined'){st.textContent='chart library not embedded';return;}\n",
    "var series=[{label:'speed (rpm)'}],data=[CB.rpm];\n",
    "CB.tracks.forEach(function(t){series.push({label:t.label,stroke:t.colour,width:1.5,",
    "spanGaps:false});data.push(t.f);});\n",
    "CB.orders.forEach(function(o){series.push({label:o+'X',stroke:'#000',dash:[6,4],width:1});",
    "data.push(CB.rpm.map(function(r){return o*r/60;}));});\n",
    "var el=document.getElementById('plot-campbell');\n",
    "var w=Math.max(600,Math.min(1100,el.clientWidth||900));\n",
    "var u=new uPlot({title:'Campbell diagram: damped natural frequencies of the tracked modes',",
    "width:w,height:480,series:series,scales:{x:{time:false},y:{range:[0,CB.fmax]}},",
    "axes:[{label:'speed (rpm)'},{label:'frequency (Hz)'}]},data,el);\n",
    "st.textContent='plots: 1';})();\n",
    NULL};

static void campbell_page(FILE *f, const td_report_campbell *c, const char *machine_name,
                          const double *orders, size_t norders)
{
    fputs("<!DOCTYPE html>\n<html lang=en>\n<head>\n<meta charset=utf-8>\n<title>"
          "turbodiag Campbell diagram",
          f);
    if (machine_name != NULL && machine_name[0]) {
        fputs(": ", f);
        put_html(f, machine_name);
    }
    fputs("</title>\n<style>\n", f);
#ifdef TD_REPORT_HAVE_ASSETS
    put_bytes(f, td_report_uplot_css, td_report_uplot_css_len);
#endif
    fputs("\n", f);
    fputs(page_css, f);
    fputs("\n</style>\n</head>\n<body>\n<h1>Campbell diagram", f);
    if (machine_name != NULL && machine_name[0]) {
        fputs(": ", f);
        put_html(f, machine_name);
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
        const td_report_critical *x = &c->crit[i];
        fputs("<tr>", f);
        PUT_CELL(f, "%.1f", x->speed_rpm);
        fprintf(f, "<td>%gX</td><td class=num>%zu</td>", x->order, x->mode.id);
        PUT_CELL(f, "%.3f", x->mode.freq_hz);
        fputs("<td>", f);
        put_html(f, x->mode.whirl);
        fputs("</td>", f);
        PUT_CELL(f, "%.3f", x->mode.forward_share);
        fputs("<td>", f);
        put_html(f, x->mode.type);
        fputs("</td>", f);
        PUT_CELL(f, "%.5f", x->mode.damping_ratio);
        PUT_CELL(f, "%.4f", x->mode.log_dec);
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
            const td_report_onset *o = &c->onsets[i];
            fputs("<tr class=cur>", f);
            PUT_CELL(f, "%.1f", o->speed_rpm);
            fprintf(f, "<td class=num>%zu</td>", o->mode.id);
            PUT_CELL(f, "%.3f", o->mode.freq_hz);
            fputs("<td>", f);
            put_html(f, o->mode.whirl);
            fputs("</td><td>", f);
            put_html(f, o->mode.type);
            fputs("</td><td>", f);
            put_html(f, o->method);
            fputs("</td></tr>\n", f);
        }
        fputs("</table>\n", f);
    }
    fputs("<p class=note id=td-status></p>\n<p class=note>Written by turbodiag simulate "
          "--campbell. Charts: uPlot (MIT licence), embedded.</p>\n<script>\n",
          f);
#ifdef TD_REPORT_HAVE_ASSETS
    put_bytes(f, td_report_uplot_js, td_report_uplot_js_len);
#endif
    fputs("\n</script>\n<script>\nvar CB={rpm:", f);
    put_array(f, c->speeds_rpm, c->nspeeds, 1.0);
    double fmax = 0;
    fputs(",tracks:[", f);
    for (size_t t = 0; t < c->ntracks; t++) {
        const td_report_mode *last = NULL;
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
        put_js_string(f, label);
        fputs(",colour:", f);
        put_js_string(f, campbell_colour(last->whirl, last->type));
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
    for (size_t i = 0; campbell_js[i] != NULL; i++)
        fputs(campbell_js[i], f);
    fputs("</script>\n</body>\n</html>\n", f);
}

td_status td_report_write_campbell_html(const td_report_campbell *c, const char *machine_name,
                                        const double *orders, size_t norders, const char *path,
                                        td_error *err)
{
    if (path == NULL || strcmp(path, "-") == 0) {
        campbell_page(stdout, c, machine_name, orders, norders);
        if (fflush(stdout) != 0 || ferror(stdout))
            return td_error_set(err, TD_EIO, "standard output: write failed");
        return TD_OK;
    }
    td_ofile *of = td_ofile_open(path, err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    campbell_page(td_ofile_stream(of), c, machine_name, orders, norders);
    if (ferror(td_ofile_stream(of))) {
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: write failed", path);
    }
    return td_ofile_commit(of, err);
}
