/*
 * The condition report as one self-contained HTML page (see report.h).
 *
 * Layout of the page: a header with machine and recording, the verdicts,
 * the severity zones, the spectra, the tables of bands, orders and peaks,
 * then the optional parts (comparison, shaft positions, orbits, trend).
 * Numbers go into one inline JSON-like object (`TD`) that the page script
 * (src/report/assets/report.js, embedded at build time) hands to uPlot; tables are plain HTML so that the numbers can be read
 * (and found by the browser test) without the script.
 *
 * The chart library, the page's style (src/report/assets/page.css) and
 * its script are embedded at build time (report.mk generates
 * td_report_assets.h with tools/embed.sh).  Without that header the page
 * is still written, with the tables and a notice in place of the plots.
 */
#define _POSIX_C_SOURCE 200809L /* gmtime_r */
#include "turbodiag/report.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "turbodiag/ofile.h"
#include "turbodiag/units.h"
#include "turbodiag/version.h"
#include "core/html.h"

#if defined(__has_include)
#if __has_include("td_report_assets.h")
#include "td_report_assets.h"
#endif
#endif

/* Significant digits of plotted values: a plot resolves far less than
 * five digits, and the page stays small (a 25 600-line spectrum is about
 * 300 kB). */
#define HTML_PLOT_DIGITS 5
/* The zoomed spectrum: the coupling's range (turbodiag/analysis.h). */
#define HTML_ZOOM_LO_HZ TD_ANALYSIS_HF_LO_HZ
#define HTML_ZOOM_HI_HZ TD_ANALYSIS_HF_HI_HZ
/* The mesh family drawn on the spectra: the mesh order NZ and its
 * sidebands NZ +- k for k up to this (NZ +- 1 are the rules' mesh lines,
 * the others are labelled where there is room). */
#define HTML_MESH_SIDEBANDS 3

/* ------------------------------------------------------------- escaping */

static void put_num(FILE *f, double v)
{
    td_html_put_num(f, v, HTML_PLOT_DIGITS);
}

static void put_array(FILE *f, const double *v, size_t n, double scale)
{
    td_html_put_array(f, v, n, scale, HTML_PLOT_DIGITS);
}

/* A Unix time to 0.01 s: the plots' 5 digits would round it to a day. */
#define HTML_TIME_DIGITS 12
static void put_times(FILE *f, const double *t_s, size_t n)
{
    td_html_put_array(f, t_s, n, 1.0, HTML_TIME_DIGITS);
}

static double db20(double v)
{
    return (isfinite(v) && v > 0.0) ? 20.0 * log10(v) : NAN;
}


/* ------------------------------------------------------------- sections */

static const char *level_str(const td_rules_flag *fl)
{
    return fl->evaluated ? td_rules_level_name(fl->level) : "not_evaluated";
}

static void put_badge(FILE *f, const char *level)
{
    fprintf(f, "<span class=\"v v-%s\">", level);
    td_html_put_text(f, strcmp(level, "not_evaluated") == 0 ? "not evaluated" : level);
    fputs("</span>", f);
}

static void put_evidence(FILE *f, size_t n, const td_rules_evidence *ev)
{
    for (size_t e = 0; e < n; e++) {
        if (e)
            fputs("<br>", f);
        td_html_put_text(f, ev[e].name);
        fputs(" = ", f);
        if (isfinite(ev[e].value))
            fprintf(f, "%.4g", ev[e].value);
        else
            fputs("n/a", f);
        if (ev[e].unit[0]) {
            fputc(' ', f);
            td_html_put_text(f, ev[e].unit);
        }
    }
}

/* Peak over r.m.s. of the whole recording: the peak is of |x| and the
 * r.m.s. about the mean, so a DC offset (which an accelerometer does not
 * measure) is not counted as vibration in the r.m.s. */
static double crest_factor(const td_analysis_result *r)
{
    return r->overall_rms_m_s2 > 0.0 ? r->peak_abs_m_s2 / r->overall_rms_m_s2 : NAN;
}

static void section_header(FILE *f, const td_report *rep)
{
    const td_analysis_result *r = rep->current;
    /* A comparison is its own document: its title names both sides. */
    if (rep->compare != NULL) {
        fputs("<h1>turbodiag comparison: ", f);
        td_html_put_text(f, rep->baseline != NULL ? rep->baseline->path : "a");
        fputs(" (a) against ", f);
        td_html_put_text(f, rep->current != NULL ? rep->current->path : "b");
        fputs(" (b)</h1>\n<table id=header-table>", f);
    } else {
        fputs("<h1>turbodiag condition report</h1>\n<table id=header-table>", f);
    }
    if (rep->machine_name != NULL && rep->machine_name[0]) {
        fputs("<tr><th>machine</th><td>", f);
        td_html_put_text(f, rep->machine_name);
        fputs("</td></tr>", f);
    }
    if (rep->sensor_name != NULL && rep->sensor_name[0]) {
        fputs("<tr><th>sensor</th><td>", f);
        td_html_put_text(f, rep->sensor_name);
        fputs("</td></tr>", f);
    }
    if (rep->have_recorded_t && isfinite(rep->recorded_t_s)) {
        char when[64];
        td_report_utc_text(rep->recorded_t_s, when, sizeof when);
        fprintf(f, "<tr><th>recorded</th><td id=recorded-at>%s</td>", when);
        if (rep->recorded_source != NULL)
            fprintf(f, "<td id=recorded-source>from the %s</td>",
                    td_report_time_source_name(rep->recorded_source));
        fputs("</tr>", f);
    }
    if (r != NULL) {
        fputs("<tr><th>recording</th><td>", f);
        td_html_put_text(f, r->path);
        fputs(" (", f);
        td_html_put_text(f, r->format);
        fprintf(f, ", channel %d of %d", r->channel, r->channels);
        if (r->column[0]) {
            fputs(", column ", f);
            td_html_put_text(f, r->column);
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
                "<tr><th>overall</th><td>%.4g m/s&sup2; r.m.s., peak %.4g m/s&sup2;, crest "
                "factor %.3g, housing velocity ",
                r->overall_rms_m_s2, r->peak_abs_m_s2, crest_factor(r));
        if (isfinite(r->velocity_rms_m_s))
            fprintf(f, "%.4g mm/s r.m.s. (10-1000 Hz)", 1e3 * r->velocity_rms_m_s);
        else
            fputs("not available (1000 Hz above Nyquist)", f);
        fputs("</td></tr>", f);
    }
    if (rep->calibration != NULL) {
        const td_report_calibration *c = rep->calibration;
        fprintf(f, "<tr><th>calibration</th><td>samples &times; %.6g = ", c->scale);
        td_html_put_text(f, c->units);
        if (c->sensitivity_mv_per_g > 0.0)
            fprintf(f, " (sensitivity %.6g mV/g, full scale %.6g V)", c->sensitivity_mv_per_g,
                    c->full_scale_v);
        fprintf(f, "; %.6g to m/s&sup2;</td></tr>", c->scale_to_si);
    }
    if (rep->baseline != NULL) {
        fputs("<tr><th>baseline</th><td>", f);
        td_html_put_text(f, rep->baseline->path);
        fprintf(f, " (%.6g Hz, %.6g s)</td></tr>", rep->baseline->sample_rate_hz,
                rep->baseline->duration_s);
    }
    fputs("<tr><th>written by</th><td id=tool-version>turbodiag ", f);
    td_html_put_text(f, rep->tool_version != NULL ? rep->tool_version : TD_VERSION);
    fputs("</td></tr></table>\n", f);
    if (r != NULL && r->nwarnings > 0) {
        fputs("<p><b>Warnings:</b></p><ul>", f);
        for (size_t i = 0; i < r->nwarnings; i++) {
            fputs("<li>", f);
            td_html_put_text(f, r->warnings[i]);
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
        td_html_put_text(f, strcmp(ov, "unknown") == 0
                        ? "No rule could be evaluated (see the reasons below): the condition is "
                          "unknown, not ok."
                        : "The worst level of the rules that could be evaluated.");
        fputs("</td></tr>\n", f);
        for (int i = 0; i < TD_RULES_FAULT_COUNT; i++) {
            const td_rules_flag *fl = &rep->rules->flags[i];
            if (!fl->applies)
                continue;
            fprintf(f, "<tr data-fault=\"%s\" data-level=\"%s\"><td>",
                    td_rules_fault_name(fl->fault), level_str(fl));
            td_html_put_text(f, td_rules_fault_name(fl->fault));
            fputs("</td><td>", f);
            put_badge(f, level_str(fl));
            fputs("</td><td>", f);
            put_evidence(f, fl->nevidence, fl->evidence);
            fputs("</td><td>", f);
            td_html_put_text(f, fl->explanation);
            fputs("</td></tr>\n", f);
        }
    }
    if (rep->positions_result != NULL) {
        for (size_t i = 0; i < rep->positions_result->nflags; i++) {
            const td_positions_flag *fl = &rep->positions_result->flags[i];
            const char *lv = td_rules_level_name(fl->level);
            fprintf(f, "<tr data-fault=\"positions:%s\" data-level=\"%s\"><td>shaft positions: ",
                    fl->what, lv);
            td_html_put_text(f, fl->what);
            fputs("</td><td>", f);
            put_badge(f, lv);
            fputs("</td><td>", f);
            put_evidence(f, fl->nevidence, fl->evidence);
            fputs("</td><td>", f);
            td_html_put_text(f, fl->explanation);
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
        td_html_put_text(f, td_severity_zone_meaning((td_severity_zone)i));
        fputs("</td></tr>", f);
    }
    fputs("</table>\n", f);
}

static void section_severity(FILE *f, const td_report *rep)
{
    int any = rep->velocity_zone != NULL || td_report_unit_unknown(rep);
    for (size_t i = 0; i < rep->norbits; i++)
        any |= rep->orbits[i].zone != NULL;
    if (!any)
        return;
    fputs("<h2 id=severity>Severity zones</h2>\n", f);
    if (rep->velocity_zone == NULL && td_report_unit_unknown(rep))
        fputs("<p id=zones-velocity-unknown>Bearing-housing velocity: the unit of the values "
              "is unknown (no <code>--units</code> and no unit in a header), so no ISO zone is "
              "judged.</p>\n",
              f);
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
        put_zones(f, id, title, rep->orbits[i].zone, TD_UM_PER_M, "&micro;m");
    }
}

/* The change cell of a band or order line against the baseline: the dB
 * change when compared, "new, N dB above floor" for content the baseline
 * did not have, the state's name (absent, hidden...) when it could not be
 * compared, so that no line the explanations cite reads "-". */
static void change_cell(FILE *f, const td_rules_change *c)
{
    if (c == NULL)
        TD_HTML_CELL(f, "%+.2f", NAN);
    else if (c->state == TD_RULES_NEW)
        fprintf(f, "<td class=num>new, %.2f dB above floor</td>", c->new_content_db);
    else if (c->state != TD_RULES_COMPARED && c->state != TD_RULES_UNAVAILABLE)
        fprintf(f, "<td class=num>%s</td>", td_rules_state_name(c->state));
    else
        TD_HTML_CELL(f, "%+.2f", c->available ? c->change_db : NAN);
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
        td_html_put_text(f, r->bands[i].name);
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.6g", r->bands[i].lo_hz);
        TD_HTML_CELL(f, "%.6g", r->bands[i].hi_hz);
        TD_HTML_CELL(f, "%.4g", r->bands[i].rms_m_s2);
        TD_HTML_CELL(f, "%.2f", db20(r->bands[i].rms_m_s2));
        TD_HTML_CELL(f, "%.4g", r->bands[i].floor_rms_m_s2);
        TD_HTML_CELL(f, "%.1f", r->bands[i].snr_db);
        if (b != NULL) {
            double brms = NAN;
            for (size_t j = 0; j < b->nbands; j++)
                if (strcmp(b->bands[j].name, r->bands[i].name) == 0)
                    brms = b->bands[j].rms_m_s2;
            TD_HTML_CELL(f, "%.4g", brms);
            change_cell(f, ru != NULL && ru->have_baseline && i < ru->nbands ? &ru->bands[i]
                                                                             : NULL);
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
        TD_HTML_CELL(f, "%.2f", freq);
        TD_HTML_CELL(f, "%.4g", rms);
        if (ru != NULL && ru->have_baseline) {
            /* The mesh lines are named NZ-1, NZ, NZ+1 in the rules. */
            static const char *const mesh_names[3] = {"NZ-1", "NZ", "NZ+1"};
            const char *want = k < o->nharmonics ? name : mesh_names[k - o->nharmonics];
            const td_rules_change *c = NULL;
            for (size_t j = 0; j < ru->norders && c == NULL; j++)
                if (strcmp(ru->orders[j].name, want) == 0)
                    c = &ru->orders[j];
            change_cell(f, c);
        }
        fputs("</tr>\n", f);
    }
    fputs("</table>\n", f);

    fputs("<h2 id=peaks>Largest peaks</h2>\n<table id=peak-table><tr><th>frequency (Hz)</th>"
          "<th>r.m.s. (m/s&sup2;)</th><th>order</th></tr>\n",
          f);
    for (size_t i = 0; i < r->npeaks; i++) {
        fputs("<tr>", f);
        TD_HTML_CELL(f, "%.2f", r->peaks[i].freq_hz);
        TD_HTML_CELL(f, "%.4g", r->peaks[i].rms_m_s2);
        fputs("<td>", f);
        td_html_put_text(f, r->peaks[i].order);
        fputs("</td></tr>\n", f);
    }
    fputs("</table>\n", f);
}

static void section_waveform(FILE *f, const td_analysis_result *r)
{
    if (r->wave_m_s2 == NULL || r->nwave == 0)
        return;
    fprintf(f,
            "<h2 id=waveform>Time waveform</h2>\n<table id=wave-table><tr><th>excerpt</th>"
            "<td>samples %zu to %zu of %zu (%.4g s to %.4g s), about the recording's largest "
            "peak</td></tr><tr><th>peak</th><td class=num>%.4g m/s&sup2;</td></tr>"
            "<tr><th>r.m.s.</th><td class=num>%.4g m/s&sup2;</td></tr><tr><th>crest factor"
            "</th><td class=num>%.3g</td></tr></table>\n<p class=note>Peak, r.m.s. and crest "
            "factor are of the whole recording; the plot shows the excerpt the analysis "
            "keeps (its length is fixed, so memory does not grow with the recording), with "
            "&plusmn;r.m.s. about the mean dashed and the peak circled.</p>\n"
            "<div class=plot id=plot-wave></div>\n",
            r->wave_start, r->wave_start + r->nwave - 1, r->samples,
            (double)r->wave_start / r->sample_rate_hz,
            (double)(r->wave_start + r->nwave - 1) / r->sample_rate_hz, r->peak_abs_m_s2,
            r->overall_rms_m_s2, crest_factor(r));
}

static void section_compare(FILE *f, const td_report *rep)
{
    const td_compare_result *c = rep->compare;
    fputs("<h2 id=compare>Comparison</h2>\n<p>Reference (a): ", f);
    td_html_put_text(f, rep->baseline != NULL ? rep->baseline->path : "a");
    fputs("; compared (b): ", f);
    td_html_put_text(f, rep->current != NULL ? rep->current->path : "b");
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
        td_html_put_text(f, c->bands[i].name);
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.4g", c->bands[i].rms_a_m_s2);
        TD_HTML_CELL(f, "%.4g", c->bands[i].rms_b_m_s2);
        TD_HTML_CELL(f, "%+.2f", c->bands[i].diff_db);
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
        td_html_put_text(f, l->order);
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.2f", l->freq_a_hz);
        TD_HTML_CELL(f, "%.2f", l->freq_b_hz);
        TD_HTML_CELL(f, "%+.3f", l->dfreq_hz);
        TD_HTML_CELL(f, "%.4g", l->rms_a_m_s2);
        TD_HTML_CELL(f, "%.4g", l->rms_b_m_s2);
        TD_HTML_CELL(f, "%+.2f", l->diff_db);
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
            td_html_put_text(f, b->name);
            fprintf(f, "</td><td class=num>%zu</td>", b->nused);
            TD_HTML_CELL(f, "%.1f", b->moved_m * TD_UM_PER_M);
            TD_HTML_CELL(f, "%.1f", b->res_m * TD_UM_PER_M);
            TD_HTML_CELL(f, "%.2f",
                     b->have_drift ? b->drift_m_s * TD_POSITIONS_MONTH_S * TD_UM_PER_M : NAN);
            TD_HTML_CELL(f, "%.3f", b->eccentricity);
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
        td_html_put_text(f, o->source_path);
        if (o->channels != NULL) {
            fputs(" (", f);
            td_html_put_text(f, o->channels);
            fputs(")", f);
        }
        fputs("</td>", f);
        TD_HTML_CELL(f, "%.1f", o->res->s_max_m * TD_UM_PER_M);
        TD_HTML_CELL(f, "%.1f", o->res->s_pp_m * TD_UM_PER_M);
        if (o->res->have_ellipse) {
            fprintf(f, "<td class=num>%.1f &times; %.1f</td><td>",
                    o->res->x1.semi_major_m * TD_UM_PER_M,
                    o->res->x1.semi_minor_m * TD_UM_PER_M);
            td_html_put_text(f, td_orbit_precession_name(o->res->x1.precession));
            fputs("</td>", f);
        } else {
            fputs("<td>&mdash;</td><td>&mdash;</td>", f);
        }
        fputs("</tr>\n", f);
    }
    fputs("</table>\n<p class=note>Each plot: the orbit as measured, the 1X-filtered orbit "
          "(the fitted ellipse, when the speed is given) and the mean position; the radial "
          "clearance, when given, is drawn about the mean position, since the probes do not "
          "give the bearing centre. An orbit recording carries no keyphasor channel, so no "
          "once-per-revolution mark is drawn.</p>\n<div class=flex>",
          f);
    for (size_t i = 0; i < rep->norbits; i++)
        fprintf(f, "<div class=plot id=plot-orbit-%zu></div>", i);
    fputs("</div>\n", f);
}

void td_report_utc_text(double t_s, char *buf, size_t n)
{
    time_t tt = (time_t)floor(t_s);
    struct tm tm;
    if (n > 0)
        buf[0] = '\0';
    if (gmtime_r(&tt, &tm) == NULL || strftime(buf, n, "%Y-%m-%d %H:%M:%S UTC", &tm) == 0)
        snprintf(buf, n, "%.0f", t_s);
}

/* ---- diagnose bode: peaks table, Bode and polar plots per probe ------- */

static void section_bode(FILE *f, const td_report_bode *b)
{
    fprintf(f, "<h2 id=bode>Run-up / coast-down: 1X against speed</h2>\n<p>Keyphasor ");
    td_html_put_text(f, b->keyphasor);
    fprintf(f, " (%d pulse%s per revolution, %zu pulses, %.6g Hz). 1X vector per revolution "
               "by computed order tracking; phase is the lag after the pulse, growing through "
               "a resonance.</p>\n",
            b->pulses_per_rev, b->pulses_per_rev == 1 ? "" : "s", b->npulses, b->sample_rate_hz);
    if (!b->swept)
        fprintf(f, "<p id=bode-steady><b>Steady speed: no run-up.</b> The speed stayed within "
                   "%.1f &ndash; %.1f r/min, less than %.0f %% of the top speed apart: no "
                   "critical speeds are reported.</p>\n",
                td_rad_s_to_rpm(b->speed_lo_rad_s), td_rad_s_to_rpm(b->speed_hi_rad_s),
                100.0 * TD_ORDER_MIN_SWEEP_FRACTION);
    fputs("<table id=bode-table><tr><th>probe</th><th>peak (r/min)</th><th>1X amplitude</th>"
          "<th>phase lag (&deg;)</th><th>half-power band (r/min)</th><th>amplification "
          "factor</th><th>phase change (&deg;)</th></tr>\n",
          f);
    for (size_t i = 0; i < b->nprobes; i++) {
        const td_report_bode_probe *p = &b->probes[i];
        if (p->npeaks == 0) {
            fputs("<tr><td>", f);
            td_html_put_text(f, p->name);
            fputs(b->swept ? "</td><td colspan=6>no peak with both half-power points in the "
                             "record</td></tr>\n"
                           : "</td><td colspan=6>steady speed: no run-up</td></tr>\n",
                  f);
        }
        for (size_t k = 0; k < p->npeaks; k++) {
            const td_order_peak *pk = &p->peaks[k];
            fputs("<tr><td>", f);
            td_html_put_text(f, p->name);
            fputs("</td>", f);
            TD_HTML_CELL(f, "%.1f", td_rad_s_to_rpm(pk->speed_rad_s));
            TD_HTML_CELL(f, "%.4g", pk->amp);
            TD_HTML_CELL(f, "%.1f", pk->phase_rad * TD_DEG_PER_RAD);
            fprintf(f, "<td class=num>%.1f &ndash; %.1f</td>",
                    td_rad_s_to_rpm(pk->lo_rad_s),
                    td_rad_s_to_rpm(pk->hi_rad_s));
            TD_HTML_CELL(f, "%.2f", pk->amplification_factor);
            TD_HTML_CELL(f, "%.1f", pk->phase_change_rad * TD_DEG_PER_RAD);
            fputs("</tr>\n", f);
        }
    }
    fputs("</table>\n", f);
    if (b->predicted != NULL) {
        const td_unbalance_result *u = b->predicted;
        fputs("<p>Predicted for ", f);
        td_html_put_text(f, u->machine_path);
        fputs(" (steady unbalance response, as <code>simulate --unbalance-response</code>; a "
              "run-up passes its peaks a little late, a coast-down a little early):</p>\n"
              "<table id=bode-predicted><tr><th>sensor</th><th>peak (r/min)</th><th>phase lag "
              "(&deg;)</th><th>amplification factor</th></tr>\n",
              f);
        for (size_t i = 0; i < u->nprobes; i++)
            for (size_t k = 0; k < u->probes[i].npeaks; k++) {
                const td_unbalance_peak *q = &u->probes[i].peaks[k];
                fputs("<tr><td>", f);
                td_html_put_text(f, u->probes[i].name);
                fputs("</td>", f);
                TD_HTML_CELL(f, "%.1f", td_rad_s_to_rpm(q->speed_rad_s));
                TD_HTML_CELL(f, "%.1f", q->phase_lag_rad * TD_DEG_PER_RAD);
                TD_HTML_CELL(f, "%.2f", q->amplification_factor);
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
        td_html_put_js_string(f, p->name);
        fputs(",unit:", f);
        td_html_put_js_string(f, p->unit);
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

/* The stored spectra (issue 25): a waterfall per sensor, and the
 * spectrum trends at --at / --at-hz. */
static void section_waterfall(FILE *f, const td_report *rep)
{
    const td_history_trend *t = rep->trend;
    size_t nspec = 0;
    for (size_t i = 0; i < t->nseries; i++)
        nspec += t->series[i].from_spectrum;
    size_t nstored = rep->spectra != NULL ? rep->spectra->n : 0;
    fprintf(f,
            "<h3 id=waterfall>Waterfall of the stored spectra</h3>\n<p class=note>%zu of the "
            "%zu recordings have a stored spectrum (a history written before spectra were kept, "
            "or entries made without one, have none).",
            nstored, t->nrecords);
    if (nstored > 0)
        fputs(" One map per sensor: frequency across, one row per recording in time order, "
              "the colour the level of the strongest analysis line in each stored line "
              "(max-hold, acceleration r.m.s. per line, dB re 1 m/s&sup2;), from dark (60 dB "
              "below the map's strongest line or less) to bright yellow (its strongest). "
              "A line that grows brightens down its column; a line that follows the speed "
              "slants.",
              f);
    fputs("</p>\n<div id=plot-waterfall-box></div>\n", f);
    if (nspec > 0)
        fputs("<h3 id=spectrum-trend>Spectrum trend at chosen orders and frequencies</h3>\n"
              "<p class=note>The level at each point: the band r.m.s. of the stored spectrum "
              "over the window's main lobe around it (for an order at least &plusmn;0.5 % of "
              "its frequency, the order taken of each recording's own stored shaft speed); "
              "an order of a recording without a stored speed is not available and left "
              "out of the plot.</p>\n<div id=plot-spectrend-box></div>\n",
              f);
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
        td_html_put_text(f, s->machine);
        fputs("</td><td>", f);
        td_html_put_text(f, s->sensor);
        fputs("</td><td>", f);
        td_html_put_text(f, s->name);
        if (s->from_spectrum)
            fputs(" (from the spectra)", f);
        fprintf(f, "</td><td class=num>%zu</td>", s->n);
        TD_HTML_CELL(f, "%.2f", s->n ? db20(s->rms_m_s2[0]) : NAN);
        TD_HTML_CELL(f, "%.2f", s->n ? db20(s->rms_m_s2[s->n - 1]) : NAN);
        TD_HTML_CELL(f, "%+.2f", s->change_db);
        TD_HTML_CELL(f, "%+.3f", s->have_drift ? s->drift_db_per_month : NAN);
        fputs("</tr>\n", f);
    }
    fputs("</table>\n<p class=note>One plot per band: the level of each recording, its "
          "point coloured by that recording's verdict (green ok, orange watch, red alert, "
          "purple unknown), and the alarm levels the rules use for a change against a "
          "baseline, drawn above the band's first level.</p>\n<div id=plot-trend-box></div>\n"
          "<h3 id=history-map>Levels over the history</h3>\n<p class=note>The change of every "
          "band and order line since its first recording. A line at its noise floor changes with "
          "the noise; the verdicts judge each level against its floor.</p>\n"
          "<div id=plot-heat-box></div>\n",
          f);
    section_waterfall(f, rep);
}

/* ---------------------------------------------------------------- data */

static void data_spectrum(FILE *f, const char *key, const td_analysis_result *r)
{
    fprintf(f, "%s:{df:", key);
    put_num(f, r->resolution_hz);
    fputs(",label:", f);
    td_html_put_js_string(f, r->path);
    fputs(",rms:", f);
    put_array(f, r->rms, r->bins, 1.0);
    fputs("},\n", f);
}

/* The stored spectra for the waterfall, by sensor: per recording its time,
 * the centre of its first line and the line spacing, and the max-hold
 * levels in dB re 1 m/s^2 to 0.1 dB (null: zero). */
static void data_waterfall(FILE *f, const td_history_spectra *sp)
{
    fputs("wf:[", f);
    for (size_t a = 0, g = 0; sp != NULL && a < sp->n; g++) {
        size_t b = td_history_spectra_sensor_end(sp, a);
        fputs(g ? ",{machine:" : "{machine:", f);
        td_html_put_js_string(f, sp->s[a].machine);
        fputs(",sensor:", f);
        td_html_put_js_string(f, sp->s[a].sensor);
        fputs(",rows:[", f);
        for (size_t i = a; i < b; i++) {
            const td_history_spectrum *x = &sp->s[i];
            fputs(i > a ? ",{t:" : "{t:", f);
            td_html_put_num(f, x->recorded_t_s, HTML_TIME_DIGITS);
            fputs(",f0:", f);
            put_num(f, td_history_spectrum_line_hz(x, 0));
            fputs(",df:", f);
            put_num(f, (double)x->decimation * x->df_hz);
            fputs(",fn:", f);
            put_num(f, (double)(x->analysis_bins - 1) * x->df_hz);
            fputs(",db:[", f);
            for (size_t j = 0; j < x->lines; j++) {
                double d = db20(x->peak_rms_m_s2[j]);
                if (j)
                    fputc(',', f);
                if (isfinite(d))
                    fprintf(f, "%.1f", d);
                else
                    fputs("null", f);
            }
            fputs("]}", f);
        }
        fputs("]}", f);
        a = b;
    }
    fputs("],\n", f);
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
            td_html_put_js_string(f, r->bands[i].name);
            fputs(",lo:", f);
            put_num(f, r->bands[i].lo_hz);
            fputs(",hi:", f);
            put_num(f, r->bands[i].hi_hz);
            fputc('}', f);
        }
        fputs("],\nmesh:[", f);
        const td_rules_orders *o = &r->features.orders;
        /* Mesh cursors only for a machine with a coupling of packets. */
        for (int d = -HTML_MESH_SIDEBANDS; r->mesh_configured && d <= HTML_MESH_SIDEBANDS; d++) {
            long ord = (long)o->mesh_teeth + d;
            if (ord < 1)
                continue;
            fprintf(f, "%s{label:\"%ldX\",main:%s,f:", d > -HTML_MESH_SIDEBANDS ? "," : "",
                    ord, d >= -1 && d <= 1 ? "true" : "false");
            put_num(f, (double)ord * r->shaft_hz);
            fputc('}', f);
        }
        fputs("],\nshaft:", f);
        put_num(f, r->shaft_hz);
        fputs(",\nwave:", f);
        if (r->wave_m_s2 != NULL && r->nwave > 0) {
            fprintf(f, "{fs:%.17g,start:%zu,samples:%zu,peak:", r->sample_rate_hz, r->wave_start,
                    r->samples);
            put_num(f, r->peak_abs_m_s2);
            fputs(",rms:", f);
            put_num(f, r->overall_rms_m_s2);
            fputs(",mean:", f);
            put_num(f, r->mean_m_s2);
            fputs(",crest:", f);
            put_num(f, crest_factor(r));
            fputs(",x:", f);
            put_array(f, r->wave_m_s2, r->nwave, 1.0);
            fputc('}', f);
        } else {
            fputs("null", f);
        }
        fprintf(f, ",\nzoom:[%g,%g],\n", HTML_ZOOM_LO_HZ, HTML_ZOOM_HI_HZ);
    }
    if (rep->compare != NULL) {
        const td_compare_result *c = rep->compare;
        fputs("cmp:{df:", f);
        put_num(f, c->df_hz);
        fputs(",a:", f);
        td_html_put_js_string(f, rep->baseline != NULL ? rep->baseline->path : "a");
        fputs(",b:", f);
        td_html_put_js_string(f, r != NULL ? r->path : "b");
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
        put_num(f, clearance * TD_UM_PER_M);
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
            td_html_put_js_string(f, p->names[b]);
            fputs(",x:[", f);
            size_t k = 0;
            for (size_t i = 0; i < p->nreadings; i++) {
                const td_positions_reading *rd = &p->readings[i];
                if (rd->bearing != b || rd->t_s < since)
                    continue;
                if (k++)
                    fputc(',', f);
                put_num(f, (rd->x_m - x0) * TD_UM_PER_M);
            }
            fputs("],y:[", f);
            k = 0;
            for (size_t i = 0; i < p->nreadings; i++) {
                const td_positions_reading *rd = &p->readings[i];
                if (rd->bearing != b || rd->t_s < since)
                    continue;
                if (k++)
                    fputc(',', f);
                put_num(f, (rd->y_m - y0) * TD_UM_PER_M);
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
            td_html_put_js_string(f, rep->orbits[i].source_path);
            fputs(",h:", f);
            put_array(f, o->plot_h_m, o->nplot, TD_UM_PER_M);
            fputs(",v:", f);
            put_array(f, o->plot_v_m, o->nplot, TD_UM_PER_M);
            fputs(",mh:", f);
            put_num(f, o->mean_h_m * TD_UM_PER_M);
            fputs(",mv:", f);
            put_num(f, o->mean_v_m * TD_UM_PER_M);
            /* The clearance circle: the orbit's own, else the positions'. */
            double clear = rep->orbits[i].clearance_m;
            if (!(clear > 0.0) && rep->positions_cfg != NULL)
                clear = rep->positions_cfg->clearance_m;
            fputs(",clear:", f);
            put_num(f, clear > 0.0 ? clear * TD_UM_PER_M : 0.0);
            if (o->have_ellipse) {
                fputs(",e:{a:", f);
                put_num(f, o->x1.semi_major_m * TD_UM_PER_M);
                fputs(",b:", f);
                put_num(f, o->x1.semi_minor_m * TD_UM_PER_M);
                fputs(",inc:", f);
                put_num(f, o->x1.inclination_rad);
                fputc('}', f);
            }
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
            fputs(k++ ? ",{machine:" : "{machine:", f);
            td_html_put_js_string(f, s->machine);
            fputs(",sensor:", f);
            td_html_put_js_string(f, s->sensor);
            fputs(",name:", f);
            td_html_put_js_string(f, s->name);
            fprintf(f, ",order:%s,spec:%s,t:", s->is_order ? "true" : "false",
                    s->from_spectrum ? "true" : "false");
            put_times(f, s->t_s, s->n);
            fputs(",db:[", f);
            for (size_t j = 0; j < s->n; j++) {
                if (j)
                    fputc(',', f);
                put_num(f, db20(s->rms_m_s2[j]));
            }
            fputc(']', f);
            if (s->from_spectrum && s->freq_hz != NULL) {
                fputs(",hz:", f);
                put_array(f, s->freq_hz, s->n, 1.0);
            }
            fputc('}', f);
        }
        fputs("],\n", f);
        data_waterfall(f, rep->spectra);
        fputs("rec:[", f);
        for (size_t i = 0; i < t->nrecords; i++) {
            fputs(i ? ",{t:" : "{t:", f);
            td_html_put_num(f, t->records[i].recorded_t_s, HTML_TIME_DIGITS);
            fputs(",v:", f);
            td_html_put_js_string(f, t->records[i].verdict);
            fputc('}', f);
        }
        td_rules_config rc;
        if (rep->rules_cfg != NULL)
            rc = *rep->rules_cfg;
        else
            td_rules_config_default(&rc);
        fputs("],\nalarm:{watch:", f);
        put_num(f, rc.watch_db);
        fputs(",alert:", f);
        put_num(f, rc.alert_db);
        fputs("},\n", f);
    }
    if (rep->bode != NULL)
        data_bode(f, rep->bode);
    fputs("};\n", f);
}

#ifdef TD_REPORT_HAVE_ASSETS
static void put_bytes(FILE *f, const unsigned char *p, size_t n)
{
    fwrite(p, 1, n, f);
}
#endif

/* The page up to <body>: the title (title, then ": " name, then " - "
 * path when given) and the inlined style. */
static void page_head(FILE *f, const char *title, const char *name, const char *path)
{
    fputs("<!DOCTYPE html>\n<html lang=en>\n<head>\n<meta charset=utf-8>\n"
          "<meta name=viewport content=\"width=device-width, initial-scale=1\">\n<title>",
          f);
    td_html_put_text(f, title);
    if (name != NULL && name[0]) {
        fputs(": ", f);
        td_html_put_text(f, name);
    }
    if (path != NULL) {
        fputs(" &ndash; ", f);
        td_html_put_text(f, path);
    }
    fputs("</title>\n<style>\n", f);
#ifdef TD_REPORT_HAVE_ASSETS
    put_bytes(f, td_report_uplot_css, td_report_uplot_css_len);
    fputs("\n", f);
    /* The page's style, src/report/assets/page.css. */
    put_bytes(f, td_report_page_css, td_report_page_css_len);
#endif
    fputs("\n</style>\n</head>\n<body>\n", f);
}

static void write_page(FILE *f, const td_report *rep)
{
    page_head(f, rep->compare != NULL ? "turbodiag comparison" : "turbodiag report",
              rep->machine_name, rep->current != NULL ? rep->current->path : NULL);
    section_header(f, rep);
    section_verdicts(f, rep);
    section_severity(f, rep);
    if (rep->current != NULL && rep->current->rms != NULL) {
        fputs("<h2 id=spectrum>Spectrum</h2>\n<p class=note>Log amplitude, r.m.s. per "
              "spectral line; drag to zoom, double-click to reset. Shaded: the bands (a band "
              "that contains others, such as hf, is the bar along the top); red dashed: the "
              "mesh order NZ&times;1X with its sidebands.",
              f);
        if (rep->baseline != NULL)
            fputs(" Blue, on top: the current recording; light orange dashed, beneath it: the "
                  "baseline.", f);
        fputs("</p>\n<p id=qty-toggle>Show: <label><input type=radio name=td-qty value=acc "
              "checked> acceleration (m/s&sup2;)</label> <label><input type=radio name=td-qty "
              "value=vel> velocity (mm/s = acceleration / 2&pi;f per line, i.e. PSD / "
              "(2&pi;f)&sup2;)</label></p>\n"
              "<noscript><p>The plots need JavaScript; the tables below hold the "
              "numbers.</p></noscript>\n<div class=plot id=plot-full></div>\n",
              f);
        if (rep->current->shaft_hz > 0.0)
            fputs("<div class=plot id=plot-orders></div>\n", f);
        /* The 3-7 kHz mesh-family panel only for a machine with a coupling
         * of packets (--packets, or a toothed [coupling]). */
        if (rep->current->mesh_configured)
            fputs("<div class=plot id=plot-zoom></div>\n", f);
        section_waveform(f, rep->current);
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
#ifdef TD_REPORT_HAVE_ASSETS
    /* The drawing script, src/report/assets/report.js. */
    put_bytes(f, td_report_page_js, td_report_page_js_len);
#endif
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


/* ---- diagnose machine --report: one page, the machine verdict first ---- */

static void machine_flags_row(FILE *f, const char *id, const td_rules_flag *fl,
                              const char *const *sensors)
{
    fprintf(f, "<tr data-fault=\"%s\" data-level=\"%s\"><td>", id, level_str(fl));
    td_html_put_text(f, td_rules_fault_name(fl->fault));
    fputs("</td><td>", f);
    put_badge(f, level_str(fl));
    fputs("</td><td>", f);
    for (size_t k = 0; sensors != NULL && sensors[k] != NULL; k++) {
        if (k > 0)
            fputs(", ", f);
        td_html_put_text(f, sensors[k]);
    }
    fputs("</td><td>", f);
    td_html_put_text(f, fl->explanation);
    fputs("</td></tr>\n", f);
}

static void machine_page(FILE *f, const td_report_machine *m)
{
    page_head(f, "turbodiag machine report", NULL, m->machine_path);
    const char *ov = td_rules_level_name(td_rules_overall(m->verdict));
    fputs("<h1>Machine diagnosis</h1>\n<table class=kv><tr><th>machine</th><td>", f);
    td_html_put_text(f, m->machine_path != NULL ? m->machine_path : "(no machine description)");
    fputs("</td></tr>", f);
    if (m->coupling_bearings[0] != NULL && m->coupling_bearings[1] != NULL) {
        fputs("<tr><th>coupling</th><td>between bearings ", f);
        td_html_put_text(f, m->coupling_bearings[0]);
        fputs(" and ", f);
        td_html_put_text(f, m->coupling_bearings[1]);
        fputs("</td></tr>", f);
    }
    fprintf(f, "<tr><th>sensors</th><td>%zu</td></tr></table>\n", m->nsensors);
    /* The machine verdict first: the weighing of every sensor. */
    fprintf(f, "<h2 id=machine-verdict>Machine verdict: ");
    put_badge(f, ov);
    fputs("</h2>\n<table id=machine-verdict-table><tr><th>fault</th><th>verdict</th>"
          "<th>sensors it rests on</th><th>explanation</th></tr>\n",
          f);
    for (int k = 0; k < TD_RULES_FAULT_COUNT; k++)
        machine_flags_row(f, td_rules_fault_name((td_rules_fault)k), &m->verdict->flags[k],
                          m->flag_sensors[k]);
    fputs("</table>\n<h2 id=machine-sensors>Sensors</h2>\n<table id=machine-sensor-table><tr>"
          "<th>sensor</th><th>bearing</th><th>recording</th><th>baseline</th><th>verdict</th>",
          f);
    for (int k = 0; k < TD_RULES_FAULT_COUNT; k++) {
        fputs("<th>", f);
        td_html_put_text(f, td_rules_fault_name((td_rules_fault)k));
        fputs("</th>", f);
    }
    fputs("<th>velocity zone</th></tr>\n", f);
    for (size_t i = 0; i < m->nsensors; i++) {
        const td_report_machine_sensor *x = &m->sensors[i];
        const td_rules_result *r = x->report != NULL ? x->report->rules : NULL;
        fprintf(f, "<tr id=machine-sensor-%zu><td>", i);
        td_html_put_text(f, x->name);
        fputs("</td><td>", f);
        td_html_put_text(f, x->bearing != NULL ? x->bearing : "");
        if (x->direction != NULL && x->direction[0]) {
            fputs(" ", f);
            td_html_put_text(f, x->direction);
        }
        fputs("</td><td>", f);
        td_html_put_text(f, x->path != NULL ? x->path : "");
        fprintf(f, " (channel %d)</td><td>", x->channel);
        td_html_put_text(f, x->baseline_path != NULL ? x->baseline_path : "none");
        fputs("</td>", f);
        if (!x->analysed || r == NULL) {
            fprintf(f, "<td colspan=%d>not analysed: ", TD_RULES_FAULT_COUNT + 2);
            td_html_put_text(f, x->reason != NULL ? x->reason : "");
            fputs("</td></tr>\n", f);
            continue;
        }
        fputs("<td>", f);
        put_badge(f, td_rules_level_name(td_rules_overall(r)));
        fputs("</td>", f);
        for (int k = 0; k < TD_RULES_FAULT_COUNT; k++) {
            fputs("<td>", f);
            put_badge(f, level_str(&r->flags[k]));
            fputs("</td>", f);
        }
        const td_severity_result *z = x->report->velocity_zone;
        if (z != NULL)
            fprintf(f, "<td>%s (%.2f mm/s)</td></tr>\n", td_severity_zone_name(z->zone),
                    1e3 * z->value);
        else
            fputs("<td>-</td></tr>\n", f);
    }
    fputs("</table>\n", f);
    if (m->nphases > 0) {
        fputs("<h2 id=machine-phases>Phase across the coupling</h2>\n<table "
              "id=machine-phase-table><tr><th>order</th><th>sensors</th><th>phase "
              "(&deg;)</th><th>standard error (&deg;)</th><th>coherence</th><th>baseline "
              "(&deg;)</th></tr>\n",
              f);
        for (size_t i = 0; i < m->nphases; i++) {
            const td_report_machine_phase *p = &m->phases[i];
            fprintf(f, "<tr><td>%dX</td><td>", p->order);
            td_html_put_text(f, p->a);
            fputs(" &minus; ", f);
            td_html_put_text(f, p->b);
            fputs("</td>", f);
            if (!p->measured) {
                fputs("<td colspan=4>not measured: ", f);
                td_html_put_text(f, p->reason != NULL ? p->reason : "");
                fputs("</td></tr>\n", f);
                continue;
            }
            TD_HTML_CELL(f, "%.1f", p->phase_deg);
            TD_HTML_CELL(f, "%.1f", p->sigma_deg);
            TD_HTML_CELL(f, "%.3f", p->coherence);
            TD_HTML_CELL(f, "%.1f", p->baseline_phase_deg);
            fputs("</tr>\n", f);
        }
        fputs("</table>\n", f);
    }
    /* Each sensor's own flags with their explanations. */
    for (size_t i = 0; i < m->nsensors; i++) {
        const td_report_machine_sensor *x = &m->sensors[i];
        if (!x->analysed || x->report == NULL || x->report->rules == NULL)
            continue;
        fprintf(f, "<h3 id=machine-sensor-flags-%zu>", i);
        td_html_put_text(f, x->name);
        fprintf(f, "</h3>\n<table class=flags><tr><th>fault</th><th>verdict</th><th>sensor"
                   "</th><th>explanation</th></tr>\n");
        const char *self[2] = {x->name, NULL};
        for (int k = 0; k < TD_RULES_FAULT_COUNT; k++)
            machine_flags_row(f, td_rules_fault_name((td_rules_fault)k),
                              &x->report->rules->flags[k], self);
        fputs("</table>\n", f);
    }
    fputs("<p class=note>Written by turbodiag.</p>\n</body>\n</html>\n", f);
}

td_status td_report_write_machine_html(const td_report_machine *m, const char *path,
                                       td_error *err)
{
    td_ofile *of = td_ofile_open(path != NULL ? path : "-", err);
    if (of == NULL)
        return err != NULL ? err->code : TD_EIO;
    machine_page(td_ofile_stream(of), m);
    return td_ofile_commit(of, err);
}
