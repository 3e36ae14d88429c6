/* The HTML reports rendered in headless Chromium (tests/browser/render.sh):
 * each page draws every plot it promises (the page counts the uPlot
 * instances and the canvases with pixels on <body>), raises no script
 * error, and shows its verdicts.  Cases: a simulated-like fretting case
 * against a healthy baseline; the Brito rig's misalignment against its
 * healthy recording; a comparison; a trend; shaft positions and orbits;
 * and, when bin/simulate is there, the K-60 fixture train's fretted against
 * its healthy run.
 *
 * TD_REPORT_SHOTS=DIR keeps a screenshot of every page in DIR.
 * Needs the Debian package chromium (or $TD_CHROMIUM).  Without it the test
 * fails, unless TD_SKIP_BROWSER=1 is set, when it is skipped. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/io.h"
#include "turbodiag/orbit.h"
#include "turbodiag/positions.h"
#include "turbodiag/report.h"
#include "turbodiag/severity.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static char dir[4096];

static int have_browser(void)
{
    const char *b = getenv("TD_CHROMIUM");
    char cmd[4200];
    snprintf(cmd, sizeof cmd, "command -v '%s'", b != NULL ? b : "chromium");
    if (td_test_run(cmd, NULL, NULL) == 0)
        return 1;
    const char *skip = getenv("TD_SKIP_BROWSER");
    if (skip != NULL && strcmp(skip, "1") == 0)
        return 0;
    fail_msg("chromium not found: install the Debian packages chromium and chromium-driver, "
             "set TD_CHROMIUM, or TD_SKIP_BROWSER=1 to skip");
    return 0;
}

/* Render and check the counters the page writes onto <body>: plots drawn,
 * canvases painted (equal), no script error.  Returns the DOM (caller
 * frees) for further checks. */
static char *render(const char *html, int want_plots)
{
    char cmd[9000], shot[4400] = "", *dom = NULL, *errs = NULL;
    /* TD_REPORT_SHOTS=DIR keeps a screenshot of each page there, to look at. */
    const char *shots = getenv("TD_REPORT_SHOTS");
    if (shots != NULL && shots[0]) {
        const char *base = strrchr(html, '/');
        snprintf(shot, sizeof shot, "'%s/%s.png'", shots, base != NULL ? base + 1 : html);
    }
    snprintf(cmd, sizeof cmd, "sh tests/browser/render.sh '%s' %s", html, shot);
    assert_int_equal(td_test_run(cmd, &dom, &errs), 0);
    free(errs);
    assert_non_null(dom);
    char want[160];
    snprintf(want, sizeof want, "data-td-plots=\"%d\" data-td-painted=\"%d\" data-td-errors=\"0\"",
             want_plots, want_plots);
    if (strstr(dom, want) == NULL) {
        const char *body = strstr(dom, "<body");
        fail_msg("%s: expected <body %s>, got %.200s", html, want, body != NULL ? body : "(none)");
    }
    /* Nothing left over from development, and no cursor readout of "--"
     * (uPlot's placeholder) before the cursor is on a plot. */
    assert_null(strstr(dom, "plots drawn"));
    assert_null(strstr(dom, ">--<"));
    return dom;
}

/* The series a plot drew, as the page records them on the plot's element:
 * data-td-series="label|stroke|dash|points;..."; NULL when the plot is not
 * there.  Points to inside dom. */
static const char *plot_series(const char *dom, const char *id)
{
    char key[128];
    snprintf(key, sizeof key, "id=\"%s\"", id);
    const char *p = strstr(dom, key);
    if (p == NULL)
        return NULL;
    const char *tag = p;
    while (tag > dom && *tag != '<')
        tag--;
    const char *end = strchr(p, '>');
    const char *s = strstr(tag, "data-td-series=\"");
    if (s == NULL || end == NULL || s > end)
        return NULL;
    return s + strlen("data-td-series=\"");
}

/* One series of a plot whose label starts with label: its stroke, dash and
 * number of points drawn.  Fails the test when there is none. */
static void find_series(const char *dom, const char *id, const char *label, char *stroke,
                        size_t cap, char *dash, size_t dcap, long *points)
{
    const char *s = plot_series(dom, id);
    if (s == NULL)
        fail_msg("plot %s is not in the page or records no series", id);
    const char *end = strchr(s, '"');
    for (const char *q = s; q != NULL && q < end;) {
        if (strncmp(q, label, strlen(label)) == 0) {
            const char *a = strchr(q, '|'), *b = a ? strchr(a + 1, '|') : NULL;
            const char *c = b ? strchr(b + 1, '|') : NULL;
            assert_non_null(c);
            snprintf(stroke, cap, "%.*s", (int)(b - a - 1), a + 1);
            snprintf(dash, dcap, "%.*s", (int)(c - b - 1), b + 1);
            *points = strtol(c + 1, NULL, 10);
            return;
        }
        q = strchr(q, ';');
        if (q != NULL)
            q++;
    }
    fail_msg("plot %s has no series \"%s\": %.300s", id, label, s);
}

static long series_points(const char *dom, const char *id, const char *label)
{
    char stroke[64], dash[64];
    long n = 0;
    find_series(dom, id, label, stroke, sizeof stroke, dash, sizeof dash, &n);
    return n;
}

/* A spectrum with a baseline (issue 23 item 7): both traces exist with
 * data, in distinct colours; the baseline is drawn first, so beneath the
 * current trace, lighter (a colour with alpha below 1) and dashed; the
 * current trace is on top in full colour.  first/second name the series
 * labels ("baseline: " / "current: ", or a comparison's "a: " / "b: "). */
static void assert_beneath(const char *dom, const char *id, const char *under, const char *over)
{
    char s1[64], d1[64], s2[64], d2[64];
    long n1 = 0, n2 = 0;
    find_series(dom, id, over, s1, sizeof s1, d1, sizeof d1, &n1);
    find_series(dom, id, under, s2, sizeof s2, d2, sizeof d2, &n2);
    assert_true(n1 > 10);
    assert_true(n2 > 10);
    assert_string_not_equal(s1, s2);
    assert_string_not_equal(d2, "solid");
    assert_string_equal(d1, "solid");
    /* Drawn in the order recorded: the lower one first. */
    const char *all = plot_series(dom, id), *a = strstr(all, under), *b = strstr(all, over);
    assert_true(a != NULL && b != NULL && a < b);
    /* Lighter: rgba(..., alpha < 1); the current one opaque. */
    double alpha = 1.0;
    assert_int_equal(strncmp(s2, "rgba(", 5), 0);
    const char *comma = strrchr(s2, ',');
    assert_non_null(comma);
    alpha = strtod(comma + 1, NULL);
    assert_true(alpha > 0.0 && alpha < 1.0);
    assert_null(strstr(s1, "rgba("));
}

static void assert_both_traces(const char *dom, const char *id)
{
    assert_beneath(dom, id, "baseline: ", "current: ");
}

/* Every legend entry of plot id carries its full name, wrapped rather
 * than cut, and as its tooltip: want is the whole label. */
static void assert_legend_name(const char *dom, const char *want)
{
    char attr[1200];
    snprintf(attr, sizeof attr, "title=\"%s\"", want);
    if (strstr(dom, attr) == NULL)
        fail_msg("no legend entry with the tooltip %s", attr);
}

/* The mesh cases' machine: 3000 r/min, a toothed coupling of 80 packets. */
#define TURBINE "--speed-rpm 3000 --packets 80"

static void write_case(const char *path, int fretting)
{
    td_test_write_mesh_case(path, fretting, fretting ? 11 : 13);
}

static void synthetic_fretting_report(void **state)
{
    (void)state;
    if (!have_browser())
        skip();
    char h[4300], f[4300], html[4300], cmd[16000];
    snprintf(h, sizeof h, "%s/healthy.wav", dir);
    snprintf(f, sizeof f, "%s/fretting.wav", dir);
    snprintf(html, sizeof html, "%s/fretting.html", dir);
    write_case(h, 0);
    write_case(f, 1);
    /* Without a coupling of packets the page has no mesh panel. */
    snprintf(cmd, sizeof cmd, "%s --speed-rpm 3000 --baseline %s --report %s --json - %s",
             td_test_bin("diagnose"), h, html, f);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    char *dom = render(html, 3);
    assert_null(strstr(dom, "id=\"plot-zoom\""));
    assert_null(strstr(dom, "{label:\"80X\""));
    free(dom);
    unlink(html);
    /* With the K-60's 80 packets: 0-Nyquist, 0-20X, 3-7 kHz spectra and the
     * waveform. */
    snprintf(cmd, sizeof cmd, "%s --speed-rpm 3000 --packets 80 --baseline %s --report %s --json - %s",
             td_test_bin("diagnose"), h, html, f);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    dom = render(html, 4);
    {
        char full[4400];
        snprintf(full, sizeof full, "current: %s", f);
        assert_legend_name(dom, full);
        snprintf(full, sizeof full, "baseline: %s", h);
        assert_legend_name(dom, full);
    }
    /* Every order the rules speak of has its cell: a change, "new", or
     * the state (absent, hidden), never an empty dash. */
    {
        const char *t = strstr(dom, "id=\"order-table\""), *e = t ? strstr(t, "</table>") : NULL;
        assert_non_null(e);
        const char *dash = strstr(t, "\u2014");
        assert_true(dash == NULL || dash > e);
    }
    assert_non_null(strstr(dom, "data-fault=\"fretting\" data-level=\"alert\""));
    assert_non_null(strstr(dom, "class=\"uplot"));
    assert_both_traces(dom, "plot-full");
    assert_both_traces(dom, "plot-orders");
    assert_both_traces(dom, "plot-zoom");
    /* The waveform: its excerpt (4096 samples) and its crest factor. */
    assert_int_equal(series_points(dom, "plot-wave", "acceleration"), 4096);
    assert_non_null(strstr(dom, "<th>crest factor</th>"));
    /* The header: recording time (the file's, no --recorded-at) and version. */
    assert_non_null(strstr(dom, "id=\"recorded-at\">20"));
    assert_non_null(strstr(dom, "id=\"tool-version\">turbodiag "));
    free(dom);

    /* The comparison of the same two: spectra and the overlay. */
    unlink(html);
    snprintf(html, sizeof html, "%s/compare.html", dir);
    snprintf(cmd, sizeof cmd, "%s compare " TURBINE " --report %s %s %s", td_test_bin("diagnose"),
             html, h, f);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    dom = render(html, 5); /* full, orders, 3-7 kHz (80 packets), waveform, comparison */
    assert_non_null(strstr(dom, "id=\"compare-bands\""));
    assert_true(series_points(dom, "plot-compare", "a: ") > 10);
    assert_true(series_points(dom, "plot-compare", "b: ") > 10);
    /* Its own title with the sides' own names, the reference beneath. */
    assert_null(strstr(dom, "<h1>turbodiag condition report"));
    {
        char title[9000];
        snprintf(title, sizeof title, "<h1>turbodiag comparison: %s (a) against %s (b)</h1>", h, f);
        assert_non_null(strstr(dom, title));
    }
    assert_beneath(dom, "plot-compare", "a: ", "b: ");
    free(dom);
    unlink(html);
    unlink(h);
    unlink(f);
}

/* The Brito rig: misalignment sensor 1 against healthy sensor 1 at the
 * rig's 1238 r/min: the misalignment rule is not "ok" (the 2X line rose by
 * about 9 dB, 2X/1X by 6.5 dB, see test_rules). */
static void brito_misalignment_report(void **state)
{
    (void)state;
    if (!have_browser())
        skip();
    char html[4300], cmd[16000];
    const char *sh = td_test_brito_dir();
    snprintf(html, sizeof html, "%s/brito.html", dir);
    snprintf(cmd, sizeof cmd,
             "%s --speed-rpm 1238 --baseline %s/"
             "brito_test17_healthy_s1.wav --report %s --json - "
             "%s/brito_test16_misalignment_s1.wav",
             td_test_bin("diagnose"), sh, html, sh);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    /* The rig has no coupling: no 3-7 kHz mesh panel (issue 23 item 7). */
    char *dom = render(html, 3);
    assert_null(strstr(dom, "id=\"plot-zoom\""));
    /* The 1X/2X evidence is read in the order spectrum, 0-20X. */
    assert_both_traces(dom, "plot-orders");
    assert_null(strstr(dom, "data-fault=\"misalignment\" data-level=\"ok\""));
    assert_non_null(strstr(dom, "data-fault=\"misalignment\" data-level=\""));
    assert_non_null(strstr(dom, "brito_test17_healthy_s1.wav"));
    free(dom);
    unlink(html);
}

/* The text of attribute name of the element with id, "" when absent. */
static void attr_text(const char *dom, const char *id, const char *name, char *out, size_t n)
{
    char key[128];
    out[0] = '\0';
    snprintf(key, sizeof key, "id=\"%s\"", id);
    const char *p = strstr(dom, key);
    if (p == NULL)
        return;
    const char *tag = p;
    while (tag > dom && *tag != '<')
        tag--;
    const char *end = strchr(p, '>');
    snprintf(key, sizeof key, " %s=\"", name);
    const char *a = strstr(tag, key);
    if (a == NULL || end == NULL || a > end)
        return;
    a += strlen(key);
    const char *q = strchr(a, '"');
    snprintf(out, n, "%.*s", (int)(q - a), a);
}

static long attr_long(const char *dom, const char *id, const char *name)
{
    char v[64];
    attr_text(dom, id, name, v, sizeof v);
    if (v[0] == '\0')
        fail_msg("%s has no %s", id, name);
    return strtol(v, NULL, 10);
}

/* A history of three recordings drawn as a trend, with the waterfall of
 * their stored spectra and a spectrum trend at orders and a frequency. */
static void trend_report(void **state)
{
    (void)state;
    if (!have_browser())
        skip();
    char db[4300], rec[4300], html[4300], cmd[16000];
    snprintf(db, sizeof db, "%s/t.db", dir);
    snprintf(html, sizeof html, "%s/trend.html", dir);
    for (int k = 0; k < 3; k++) {
        /* Three files: the history identifies a recording by path and
         * content, and two of these have the same content. */
        snprintf(rec, sizeof rec, "%s/t%d.wav", dir, k);
        write_case(rec, k > 0);
        snprintf(cmd, sizeof cmd,
                 "%s " TURBINE " --history %s --sensor B2 --recorded-at 2026-0%d-01 --json - %s",
                 td_test_bin("diagnose"), db, k + 1, rec);
        assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
        unlink(rec);
    }
    snprintf(cmd, sizeof cmd, "%s trend --history %s --at 1X,80X --at-hz 6250 --report %s",
             td_test_bin("diagnose"), db, html);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    /* One plot per band (hf, mesh, damage), the levels map, the waterfall
     * and the spectrum trend. */
    char *dom = render(html, 6);
    assert_non_null(strstr(dom, "3 recordings."));
    /* Each band's trend with its three points and both alarm lines. */
    for (int i = 0; i < 3; i++) {
        char id[32];
        snprintf(id, sizeof id, "plot-trend-%d", i);
        assert_int_equal(series_points(dom, id, "watch: first + 6 dB"), 3);
        assert_int_equal(series_points(dom, id, "alert: first + 12 dB"), 3);
    }
    assert_non_null(plot_series(dom, "plot-heat-0"));
    /* The waterfall: three rows of stored lines up to Nyquist, a dB range
     * of 60 dB below the strongest line, cells painted, no NaN. */
    assert_non_null(strstr(dom, "3 of the 3 recordings have a stored spectrum"));
    assert_non_null(plot_series(dom, "plot-waterfall-0"));
    assert_int_equal(attr_long(dom, "plot-waterfall-0", "data-td-rows"), 3);
    long lines = attr_long(dom, "plot-waterfall-0", "data-td-lines");
    assert_true(lines > 100 && lines <= 3201);
    long fmax = attr_long(dom, "plot-waterfall-0", "data-td-fmax");
    assert_true(fmax > 6250 && fmax <= 100000);
    assert_true(attr_long(dom, "plot-waterfall-0", "data-td-cells") > 3 * 100);
    char range[64];
    attr_text(dom, "plot-waterfall-0", "data-td-db", range, sizeof range);
    double lo = NAN, hi = NAN;
    assert_int_equal(sscanf(range, "%lf:%lf", &lo, &hi), 2);
    assert_true(isfinite(lo) && isfinite(hi));
    td_assert_near(hi - lo, 60.0, 1e-9);
    /* The spectrum trend: each point drawn at each of the three recordings. */
    assert_int_equal(series_points(dom, "plot-spectrend-0", "1X (order)"), 3);
    assert_int_equal(series_points(dom, "plot-spectrend-0", "80X (order)"), 3);
    assert_int_equal(series_points(dom, "plot-spectrend-0", "6250 Hz"), 3);
    assert_null(strstr(dom, "NaN"));
    free(dom);
    unlink(db);
    unlink(html);
}

/* Shaft positions of three bearings and two orbits, assembled through the
 * library as the positions and orbit subcommands do. */
static void positions_and_orbits_report(void **state)
{
    (void)state;
    if (!have_browser())
        skip();
    td_error err;
    td_positions *p = td_positions_alloc(&err);
    assert_non_null(p);
    static const char *const names[3] = {"B1", "B2", "B3"};
    for (int d = 0; d < 10; d++)
        for (int b = 0; b < 3; b++)
            assert_int_equal(td_positions_add(p, d * 86400.0, names[b], 2,
                                              1e-6 * (10.0 * b + (b == 1 ? 8.0 * d : 0.5 * d)),
                                              1e-6 * (b == 1 ? -5.0 * d : 0.2 * d), 0, &err),
                             TD_OK);
    td_positions_config pc;
    td_positions_config_default(&pc);
    pc.coupling_a[0] = '2';
    pc.coupling_a[1] = '\0';
    static td_positions_result pr;
    assert_int_equal(td_positions_analyze(&pc, p, &pr, &err), TD_OK);

    td_orbit_config oc;
    td_orbit_config_default(&oc);
    enum { N = 2048 };
    static double x[N], y[N];
    td_orbit *o = td_orbit_alloc(&oc, N, &err);
    assert_non_null(o);
    static td_orbit_result res[2];
    td_severity_config sc;
    td_severity_config_default(&sc);
    td_severity_result zone[2];
    td_report_orbit ro[2];
    double hx[2][N], hy[2][N];
    for (int k = 0; k < 2; k++) {
        for (int i = 0; i < N; i++) {
            double t = i / 10240.0;
            x[i] = 60e-6 * (k + 1) * cos(2 * M_PI * 50.0 * t);
            y[i] = 30e-6 * sin(2 * M_PI * 50.0 * t + 0.3 * k);
        }
        assert_int_equal(td_orbit_measure(o, x, y, N, 1.0 / 10240.0, 50.0, &res[k], &err), TD_OK);
        /* The plot arrays belong to the td_orbit until the next measure. */
        memcpy(hx[k], res[k].plot_h_m, res[k].nplot * sizeof(double));
        memcpy(hy[k], res[k].plot_v_m, res[k].nplot * sizeof(double));
        res[k].plot_h_m = hx[k];
        res[k].plot_v_m = hy[k];
        assert_int_equal(td_severity_shaft(&sc, res[k].s_pp_m, 50.0, &zone[k], &err), TD_OK);
        ro[k] = (td_report_orbit){.source_path = k ? "bearing3.csv" : "bearing2.csv",
                                  .channels = "x_um,y_um",
                                  .sample_rate_hz = 10240.0,
                                  .samples = N,
                                  .shaft_hz = 50.0,
                                  .cfg = &oc,
                                  .res = &res[k],
                                  .zone = &zone[k],
                                  .clearance_m = k ? 0.0 : 250e-6};
    }
    td_report rep;
    memset(&rep, 0, sizeof rep);
    rep.machine_name = "K-60";
    rep.positions = p;
    rep.positions_cfg = &pc;
    rep.positions_result = &pr;
    rep.norbits = 2;
    rep.orbits = ro;
    char html[4300];
    snprintf(html, sizeof html, "%s/pos.html", dir);
    assert_int_equal(td_report_write_html(&rep, html, &err), TD_OK);
    char *dom = render(html, 5); /* three bearings, two orbits */
    assert_non_null(strstr(dom, "data-fault=\"positions:misalignment\""));
    /* Orbit 1 has its own clearance (250 um), orbit 2 that of the positions
     * (350 um): each circle drawn, with the 1X-filtered orbit. */
    assert_int_equal(series_points(dom, "plot-orbit-0", "clearance 250"), 129);
    assert_int_equal(series_points(dom, "plot-orbit-1", "clearance 350"), 129);
    assert_int_equal(series_points(dom, "plot-orbit-0", "1X-filtered orbit"), 129);
    assert_int_equal(series_points(dom, "plot-pos-1", "clearance 350"), 129);
    assert_int_equal(series_points(dom, "plot-pos-1", "centreline B2"), 10);
    assert_non_null(strstr(dom, "id=\"zones-orbit-1\""));
    free(dom);
    td_orbit_free(o);
    td_positions_free(p);
    unlink(html);
}

/* bin/simulate's K-60 fixture train, healthy and fretted, bearing 2
 * housing (0.3 s each): when the simulator is built, the fretted run's
 * report draws and says fretting is not ok. */
static void simulated_fixture_report(void **state)
{
    (void)state;
    if (!have_browser())
        skip();
    char cmd[16000], html[4300], hd[4300], fd[4300];
    snprintf(cmd, sizeof cmd, "%s --help", td_test_bin("simulate"));
    char *out = NULL;
    int rc = td_test_run(cmd, &out, NULL);
    int usable = rc == 0 && out != NULL && strstr(out, "--output") != NULL;
    free(out);
    if (!usable)
        skip(); /* the simulator of this build cannot write a time response */
    snprintf(hd, sizeof hd, "%s/sim-healthy", dir);
    snprintf(fd, sizeof fd, "%s/sim-fretted", dir);
    snprintf(cmd, sizeof cmd,
             "(%s --duration-s 0.3 -o %s fixtures/k60-twc-healthy-40mw.ini && "
             "%s --duration-s 0.3 -o %s fixtures/k60-twc-fretted-40mw.ini)",
             td_test_bin("simulate"), hd, td_test_bin("simulate"), fd);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    snprintf(html, sizeof html, "%s/sim.html", dir);
    snprintf(cmd, sizeof cmd,
             "%s --machine fixtures/k60-twc-healthy-40mw.ini --resolution 8 --baseline "
             "%s/B2-vertical.wav --report %s --json - %s/B2-vertical.wav",
             td_test_bin("diagnose"), hd, html, fd);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    char *dom = render(html, 4);
    assert_both_traces(dom, "plot-zoom");
    assert_null(strstr(dom, "data-fault=\"fretting\" data-level=\"ok\""));
    assert_non_null(strstr(dom, "data-fault=\"fretting\" data-level=\""));
    free(dom);
    snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s' '%s'", hd, fd, html);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(synthetic_fretting_report),
        cmocka_unit_test(brito_misalignment_report),
        cmocka_unit_test(trend_report),
        cmocka_unit_test(positions_and_orbits_report),
        cmocka_unit_test(simulated_fixture_report),
    };
    snprintf(dir, sizeof dir, "%s", td_test_tmpdir());
    int rc = td_test_main("report_browser", tests, sizeof tests / sizeof tests[0]);
    rmdir(dir);
    return rc;
}
