/* The turbodiag report page's drawing script (issue 14).  Embedded into
 * every HTML report at build time by tools/embed.sh, after uPlot and
 * after the page's data object TD (written by src/report/html.c).
 *
 * It builds the uPlot instances from TD: spectra (0-Nyquist, 0-20X in shaft
 * orders with harmonic cursors, 3-7 kHz with the mesh family), acceleration
 * or velocity, the time waveform, comparison, shaft centrelines, orbits,
 * trends with alarm levels, the levels-over-history heat map and Bode
 * plots.  When done it records on <body> how many plots exist, how many
 * canvases carry pixels and how many script errors occurred, and on each
 * plot's element (data-td-series) every series as
 * "label|stroke|dash|points;" so that the browser test can check what was
 * drawn. */
(function () {
'use strict';
var errors = [];
window.addEventListener('error', function (e) { errors.push(String(e.message)); });
var plots = {};           /* element id -> uPlot */
var COL = ['#1f5fbf', '#888888', '#c62828', '#2e7d32', '#6a1b9a', '#e69500', '#00838f', '#5d4037'];
/* The current trace on top in full colour; the baseline (and a
 * comparison's reference) beneath it, lighter, so neither hides the other. */
var CUR = '#1f5fbf', BASE = 'rgba(217,95,2,0.55)';
var VCOL = {ok: '#2e7d32', watch: '#e69500', alert: '#c62828', unknown: '#6a4c93'};
var QTY = 'acc';          /* spectra in acceleration ('acc') or velocity ('vel') */
function px() { return window.devicePixelRatio || 1; }
function width() { return Math.min(1060, document.body.clientWidth || 1000); }
function fmt(v, d) { return v == null || !isFinite(v) ? '' : (+v).toPrecision(d || 4); }
function logTicks(u, vals) { return vals.map(function (v) { return v == null ? '' : (+v).toExponential(0); }); }
function expTicks(u, vals) { return vals.map(function (v) { return v == null ? '' : v === 0 ? '0' : (+v).toExponential(1); }); }
/* The legend's readout: empty until the cursor is on the plot (uPlot would
 * print "--"). */
function yval(unit) { return function (u, v) { return v == null ? '' : fmt(v, 4) + (unit ? ' ' + unit : ''); }; }
var HINT = 'point at the plot to read the values';

function register(id, u) {
    plots[id] = u;
    var el = document.getElementById(id);
    if (!el) return u;
    var s = u.series.slice(1).map(function (ser, i) {
        var d = u.data[i + 1], n = 0;
        if (u.mode === 2) d = d ? d[1] : [];
        (d || []).forEach(function (v) { if (v != null) n++; });
        return ser.label + '|' + (typeof ser.stroke === 'function' ? ser.stroke(u, i + 1) : ser.stroke) +
            '|' + (ser.dash && ser.dash.length ? ser.dash.join(',') : 'solid') + '|' + n + ';';
    });
    el.setAttribute('data-td-series', s.join(''));
    /* Every legend entry carries its full name as a tooltip too. */
    el.querySelectorAll('.u-legend .u-series').forEach(function (row, i) {
        var ser = u.series[i];
        if (ser && ser.label) row.setAttribute('title', ser.label);
    });
    return u;
}

/* Greedy label rows: each label goes into the first row where it does not
 * touch the previous one; a label that fits in none is left out (its line
 * stays drawn), so labels never overlap. */
function placeLabels(c, items, rows, pad, taken) {
    taken = taken || [];
    for (var k = 0; k < rows; k++) taken[k] = taken[k] || [];
    items.sort(function (a, b) { return a.x - b.x; });
    items.forEach(function (it) {
        var w = c.measureText(it.text).width, l = it.x - w / 2 - pad, r = it.x + w / 2 + pad;
        it.row = -1;
        for (var k = 0; k < rows; k++) {
            var free = taken[k].every(function (iv) { return r <= iv[0] || l >= iv[1]; });
            if (free) { taken[k].push([l, r]); it.row = k; break; }
        }
    });
    return items;
}
function textBox(c, text, x, y, color) {
    var w = c.measureText(text).width, h = 12 * px();
    c.fillStyle = 'rgba(255,255,255,0.85)';
    c.fillRect(x - w / 2 - 2 * px(), y - h + 2 * px(), w + 4 * px(), h);
    c.fillStyle = color;
    c.fillText(text, x, y);
}

/* Bands: a band that contains another (the hf band holds mesh and damage)
 * is drawn as a bracket along the top of the plot, not shaded, so that the
 * narrow bands inside it stay readable; the others are shaded full height
 * and named at the bottom. */
function containers(bands) {
    return bands.map(function (b) {
        return bands.some(function (c) { return c !== b && b.lo <= c.lo && b.hi >= c.hi; });
    });
}
var SHADE = ['rgba(230,149,0,0.16)', 'rgba(46,125,50,0.14)', 'rgba(198,40,40,0.14)', 'rgba(106,27,154,0.12)'];
function bandShade(bands, xs) {
    var wide = containers(bands);
    return function (u) {
        var c = u.ctx, t = u.bbox.top, h = u.bbox.height, k = 0;
        c.save();
        bands.forEach(function (b, i) {
            var x0 = u.valToPos(b.lo * xs, 'x', true), x1 = u.valToPos(b.hi * xs, 'x', true);
            x0 = Math.max(x0, u.bbox.left); x1 = Math.min(x1, u.bbox.left + u.bbox.width);
            if (x1 <= x0) { if (!wide[i]) k++; return; }
            if (wide[i]) {
                c.fillStyle = 'rgba(31,95,191,0.35)';
                c.fillRect(x0, t, x1 - x0, 5 * px());
            } else {
                c.fillStyle = SHADE[k++ % SHADE.length];
                c.fillRect(x0, t + 5 * px(), x1 - x0, h - 5 * px());
            }
        });
        c.restore();
    };
}
function bandNames(bands, xs) {
    var wide = containers(bands);
    return function (u) {
        var c = u.ctx, lo = u.scales.x.min, hi = u.scales.x.max, items = [];
        c.save();
        c.font = (11 * px()) + 'px sans-serif'; c.textAlign = 'center';
        bands.forEach(function (b, i) {
            var a = Math.max(b.lo * xs, lo), e = Math.min(b.hi * xs, hi);
            if (e <= a) return;
            if (wide[i]) {
                var x = Math.max(u.valToPos(a, 'x', true), u.bbox.left) + 4 * px();
                var txt = b.name + ' band ' + fmt(b.lo, 4) + '-' + fmt(b.hi, 4) + ' Hz';
                textBox(c, txt, x + c.measureText(txt).width / 2, u.bbox.top + 17 * px(), '#1f4f9f');
            } else {
                items.push({x: u.valToPos((a + e) / 2, 'x', true), text: b.name});
            }
        });
        placeLabels(c, items, 3, 2 * px()).forEach(function (it) {
            if (it.row < 0) return;
            textBox(c, it.text, it.x, u.bbox.top + u.bbox.height - (6 + 13 * it.row) * px(), '#333');
        });
        c.restore();
    };
}
/* Vertical cursors with labels placed without overlap (mesh family and
 * sidebands, or shaft harmonics). */
function cursors(lines, top) {
    return function (u) {
        var c = u.ctx, lo = u.scales.x.min, hi = u.scales.x.max, items = [];
        c.save();
        c.font = (11 * px()) + 'px sans-serif'; c.textAlign = 'center';
        /* A sideband line closer than 4 px to another line is left out:
         * at a wide zoom the family would merge into one blot. */
        lines.forEach(function (m) {
            if (m.x < lo || m.x > hi) return;
            var x = u.valToPos(m.x, 'x', true);
            if (!m.main && lines.some(function (o) {
                return o !== m && Math.abs(u.valToPos(o.x, 'x', true) - x) < 4 * px();
            })) return;
            c.strokeStyle = m.color; c.lineWidth = (m.main ? 1.2 : 0.8) * px();
            c.setLineDash(m.main ? [5 * px(), 3 * px()] : [2 * px(), 3 * px()]);
            c.beginPath(); c.moveTo(x, u.bbox.top + top * px()); c.lineTo(x, u.bbox.top + u.bbox.height); c.stroke();
            items.push({x: x, text: m.label, color: m.color, main: m.main});
        });
        c.setLineDash([]);
        /* Main lines first, so that they win the rows; the others take the
         * room that is left. */
        var taken = [];
        var main = placeLabels(c, items.filter(function (i) { return i.main; }), 3, 2 * px(), taken);
        var side = placeLabels(c, items.filter(function (i) { return !i.main; }), 3, 2 * px(), taken);
        main.concat(side).forEach(function (it) {
            if (it.row >= 0) textBox(c, it.text, it.x, u.bbox.top + (top + 12 + 13 * it.row) * px(), it.color);
        });
        c.restore();
    };
}

function freqs(n, df, xs) { var x = new Array(n); for (var i = 0; i < n; i++) x[i] = i * df * xs; return x; }
/* One spectrum's x and y over [lo, hi] (in x units), in the chosen quantity:
 * velocity per line = acceleration per line / (2 pi f), i.e. the PSD over
 * (2 pi f)^2, in mm/s. */
function specXY(d, xs, lo, hi) {
    var x = [], y = [];
    for (var i = 0; i < d.rms.length; i++) {
        var f = i * d.df, xv = f * xs;
        if (xv < lo || xv > hi) continue;
        var v = d.rms[i];
        if (!(v > 0)) v = null;
        else if (QTY === 'vel') v = f > 0 ? 1e3 * v / (2 * Math.PI * f) : null;
        x.push(xv); y.push(v);
    }
    return [x, y];
}
var SPECS = [];
function spectrum(o) {
    var el = document.getElementById(o.id);
    if (!el || !TD.cur) return;
    var xs = o.orders ? 1 / TD.shaft : 1;
    var nyq = (TD.cur.rms.length - 1) * TD.cur.df * xs;
    var lo = o.range ? o.range[0] : 0, hi = o.range ? Math.min(o.range[1], nyq) : nyq;
    var unit = QTY === 'vel' ? 'mm/s' : 'm/s\u00b2';
    var xv = function (u, v) {
        if (v == null) return HINT;
        if (o.orders) return v.toFixed(2) + 'X (' + (v * TD.shaft).toFixed(1) + ' Hz)';
        return v.toFixed(1) + ' Hz' + (TD.shaft > 0 ? ' (' + (v / TD.shaft).toFixed(2) + 'X)' : '');
    };
    var series = [{label: o.orders ? 'order' : 'frequency', value: xv}];
    var cur = specXY(TD.cur, xs, lo, hi), data;
    if (TD.base) {
        /* The baseline first, so drawn beneath the current trace: lighter
         * and dashed; the current one on top. */
        var b = specXY(TD.base, xs, lo, hi);
        data = uPlot.join([b, cur]);
        series.push({label: 'baseline: ' + TD.base.label, stroke: BASE, width: 1.3, dash: [6, 3],
                     points: {show: false}, spanGaps: true, value: yval(unit)});
    } else data = cur;
    series.push({label: 'current: ' + TD.cur.label, stroke: CUR, width: 1, points: {show: false},
                 spanGaps: true, value: yval(unit)});
    var lines = [];
    if (o.marks === 'mesh') lines = TD.mesh.map(function (m) {
        return {x: m.f * xs, label: m.label, main: m.main, color: m.main ? '#c62828' : '#e57373'};
    });
    if (o.marks === 'harm') for (var k = 1; k <= 20; k++)
        lines.push({x: k, label: k + 'X', main: k <= 10 || k % 2 === 0, color: '#5d4037'});
    var opts = {title: o.title, width: width(), height: 340, series: series,
        scales: {x: {time: false}, y: {distr: 3, log: 10}},
        axes: [{label: o.orders ? 'shaft order (X = ' + fmt(TD.shaft, 5) + ' Hz)' : 'frequency (Hz)'},
               {label: (QTY === 'vel' ? 'velocity (mm/s' : 'acceleration (m/s\u00b2') + ' r.m.s. per line)',
                size: 70, values: logTicks}],
        cursor: {drag: {x: true, y: false}},
        hooks: {drawClear: [bandShade(TD.bands, xs)],
                draw: [cursors(lines, 22), bandNames(TD.bands, xs)]}};
    if (plots[o.id]) { plots[o.id].destroy(); el.innerHTML = ''; }
    register(o.id, new uPlot(opts, data, el));
}

function waveform() {
    var w = TD.wave, el = document.getElementById('plot-wave');
    if (!w || !el || !w.x.length) return;
    var t = [], ip = 0;
    for (var i = 0; i < w.x.length; i++) {
        t.push((w.start + i) / w.fs);
        if (Math.abs(w.x[i]) > Math.abs(w.x[ip])) ip = i;
    }
    var mark = function (u) {
        var c = u.ctx; c.save();
        c.strokeStyle = '#888'; c.setLineDash([4 * px(), 3 * px()]); c.lineWidth = px();
        [w.mean + w.rms, w.mean - w.rms].forEach(function (v) {
            var y = u.valToPos(v, 'y', true);
            c.beginPath(); c.moveTo(u.bbox.left, y); c.lineTo(u.bbox.left + u.bbox.width, y); c.stroke();
        });
        c.setLineDash([]);
        var x = u.valToPos(t[ip], 'x', true), y = u.valToPos(w.x[ip], 'y', true);
        c.strokeStyle = '#c62828'; c.lineWidth = 2 * px();
        c.beginPath(); c.arc(x, y, 5 * px(), 0, 2 * Math.PI); c.stroke();
        c.font = (11 * px()) + 'px sans-serif'; c.textAlign = 'center';
        var txt = 'peak ' + fmt(w.x[ip], 4) + ' m/s\u00b2', tw = c.measureText(txt).width;
        var tx = Math.min(Math.max(x, u.bbox.left + tw / 2 + 4), u.bbox.left + u.bbox.width - tw / 2 - 4);
        var ty = Math.min(Math.max(y + (w.x[ip] > 0 ? -10 : 20) * px(), u.bbox.top + 14 * px()), u.bbox.top + u.bbox.height - 4);
        textBox(c, txt, tx, ty, '#c62828');
        c.restore();
    };
    var title = 'Time waveform: ' + w.x.length + ' samples about the largest peak (of ' + w.samples +
        '); recording peak ' + fmt(w.peak, 4) + ' m/s\u00b2, r.m.s. ' + fmt(w.rms, 4) +
        ' m/s\u00b2, crest factor ' + fmt(w.crest, 3);
    register('plot-wave', new uPlot({title: title, width: width(), height: 300,
        series: [{label: 'time', value: function (u, v) { return v == null ? HINT : v.toFixed(5) + ' s'; }},
                 {label: 'acceleration', stroke: CUR, width: 1, points: {show: false}, value: yval('m/s\u00b2')}],
        scales: {x: {time: false}},
        axes: [{label: 'time since the start of the recording (s)'}, {label: 'acceleration (m/s\u00b2)', size: 70}],
        cursor: {drag: {x: true, y: false}},
        hooks: {draw: [mark]}}, [t, w.x], el));
}

function xy(id, title, sets, lim, labels) {
    var el = document.getElementById(id);
    if (!el) return;
    var series = [{}], data = [null];
    /* Uplot's scatter mode draws no point markers of its own: a single
     * position (mean, first or last reading) is drawn as a small ring. */
    sets.forEach(function (s) {
        if (s.points !== 'only') return;
        var ring = circle((lim[1] - lim[0]) * 0.006 * (s.size || 5) / 5, s.x[0], s.y[0]);
        s.x = ring.x; s.y = ring.y; s.width = s.width || 2.5;
    });
    sets.forEach(function (s, i) {
        series.push({label: s.label, stroke: s.color || COL[i], width: s.width || 1.5, dash: s.dash,
                     fill: null, paths: uPlot.paths.linear(),
                     points: {show: !!s.points, size: s.size || 5, fill: s.color || COL[i]},
                     facets: [{scale: 'x', auto: false}, {scale: 'y', auto: false}]});
        data.push([s.x, s.y]);
    });
    /* Equal scales on both axes, so that a circle stays a circle: the
     * ranges are square, and the height is set so that the plot area is. */
    var u = new uPlot({mode: 2, title: title, width: 420, height: 440, series: series, legend: {live: false},
        scales: {x: {time: false, auto: false, range: [lim[0], lim[1]]}, y: {auto: false, range: [lim[2], lim[3]]}},
        axes: [{label: labels ? labels[0] : 'horizontal (\u00b5m)'}, {label: labels ? labels[1] : 'vertical (\u00b5m)', size: 60}]},
        data, el);
    var d = (u.bbox.width - u.bbox.height) / px();
    if (Math.abs(d) > 1) u.setSize({width: 420, height: 440 + d});
    register(id, u);
}
function circle(r, cx, cy) {
    var x = [], y = [];
    for (var i = 0; i <= 128; i++) { var a = 2 * Math.PI * i / 128; x.push(cx + r * Math.cos(a)); y.push(cy + r * Math.sin(a)); }
    return {x: x, y: y};
}
/* The 1X-filtered orbit: the fitted ellipse about the mean position. */
function ellipse(e, cx, cy) {
    var x = [], y = [], ci = Math.cos(e.inc), si = Math.sin(e.inc);
    for (var i = 0; i <= 128; i++) {
        var a = 2 * Math.PI * i / 128, p = e.a * Math.cos(a), q = e.b * Math.sin(a);
        x.push(cx + p * ci - q * si); y.push(cy + p * si + q * ci);
    }
    return {x: x, y: y};
}
function limits(xs, ys, minHalf, cx0, cy0) {
    var lo = Infinity, hi = -Infinity, lo2 = Infinity, hi2 = -Infinity;
    xs.forEach(function (v) { if (v != null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } });
    ys.forEach(function (v) { if (v != null) { lo2 = Math.min(lo2, v); hi2 = Math.max(hi2, v); } });
    var cx = cx0 != null ? cx0 : (lo + hi) / 2, cy = cy0 != null ? cy0 : (lo2 + hi2) / 2;
    var h = Math.max(hi - cx, cx - lo, hi2 - cy, cy - lo2, minHalf) * 1.1;
    if (!(h > 0)) h = 1;
    return [cx - h, cx + h, cy - h, cy + h];
}

function trends() {
    if (!TD.trend || !TD.trend.length) return;
    var box = document.getElementById('plot-trend-box');
    var byT = {};
    (TD.rec || []).forEach(function (r) { byT[r.t] = r.v; });
    var groups = {}, keys = [];
    /* Band and order series; the spectrum trends (--at) apart. */
    var spec = {}, skeys = [];
    TD.trend.forEach(function (s) {
        var k = s.machine + '\u0000' + s.sensor;
        if (s.spec) {
            if (!spec[k]) { spec[k] = []; skeys.push(k); }
            spec[k].push(s);
            return;
        }
        if (!groups[k]) { groups[k] = []; keys.push(k); }
        groups[k].push(s);
    });
    spectrumTrends(spec, skeys, byT);
    var n = 0;
    keys.forEach(function (k) {
        var g = groups[k], who = (g[0].machine ? g[0].machine + ' / ' : '') + (g[0].sensor || '(no sensor name)');
        g.forEach(function (s) {
            if (s.order) return;
            var id = 'plot-trend-' + n++, el = document.createElement('div');
            el.className = 'plot'; el.id = id; box.appendChild(el);
            var ref = null;
            s.db.forEach(function (v) { if (ref == null && v != null) ref = v; });
            var watch = s.t.map(function () { return ref == null ? null : ref + TD.alarm.watch; });
            var alert = s.t.map(function () { return ref == null ? null : ref + TD.alarm.alert; });
            /* Each point in the colour of its recording's verdict. */
            var verdicts = function (u) {
                var c = u.ctx; c.save();
                for (var i = 0; i < s.t.length; i++) {
                    if (s.db[i] == null) continue;
                    c.fillStyle = VCOL[byT[s.t[i]]] || '#444';
                    c.beginPath();
                    c.arc(u.valToPos(s.t[i], 'x', true), u.valToPos(s.db[i], 'y', true), 5 * px(), 0, 2 * Math.PI);
                    c.fill();
                }
                c.restore();
            };
            register(id, new uPlot({title: s.name + ' band over time: ' + who +
                    ' (points coloured by the recording\'s verdict)', width: width(), height: 280,
                series: [{label: 'time', value: function (u, v) {
                             return v == null ? HINT : new Date(v * 1e3).toISOString().replace('T', ' ').slice(0, 19) + ' UTC'; }},
                         {label: s.name, stroke: CUR, width: 1.5, points: {show: false}, spanGaps: true,
                          value: function (u, v, si, idx) {
                              return v == null || idx == null ? '' : fmt(v, 4) + ' dB, verdict ' + (byT[s.t[idx]] || 'not stored');
                          }},
                         {label: 'watch: first + ' + TD.alarm.watch + ' dB', stroke: VCOL.watch, dash: [6, 4], width: 1.2,
                          points: {show: false}, value: yval('dB')},
                         {label: 'alert: first + ' + TD.alarm.alert + ' dB', stroke: VCOL.alert, dash: [6, 4], width: 1.2,
                          points: {show: false}, value: yval('dB')}],
                scales: {x: {time: true}},
                axes: [{label: 'recording time (UTC)'}, {label: 'level (dB re 1 m/s\u00b2)', size: 60}],
                hooks: {draw: [verdicts]},
                tzDate: function (ts) { return uPlot.tzDate(new Date(ts * 1e3), 'Etc/UTC'); }},
                [s.t, s.db, watch, alert], el));
        });
    });
    /* The heat map shows each band's and order line's change since its
     * first recording. */
    var hb = document.getElementById('plot-heat-box');
    keys.forEach(function (k, gi) {
        var g = groups[k], el = document.createElement('div'), id = 'plot-heat-' + gi;
        el.className = 'plot'; el.id = id; hb.appendChild(el);
        var ts = [];
        g.forEach(function (s) { s.t.forEach(function (t) { if (ts.indexOf(t) < 0) ts.push(t); }); });
        ts.sort(function (a, b) { return a - b; });
        var span = ts.length > 1 ? ts[ts.length - 1] - ts[0] : 86400, pad = span / Math.max(ts.length - 1, 1) / 2;
        var rows = g.length;
        var heat = function (u) {
            var c = u.ctx; c.save();
            g.forEach(function (s, r) {
                var ref = null;
                s.db.forEach(function (v) { if (ref == null && v != null) ref = v; });
                for (var i = 0; i < s.t.length; i++) {
                    var t0 = i > 0 ? (s.t[i - 1] + s.t[i]) / 2 : s.t[i] - pad;
                    var t1 = i + 1 < s.t.length ? (s.t[i] + s.t[i + 1]) / 2 : s.t[i] + pad;
                    var x0 = u.valToPos(t0, 'x', true), x1 = u.valToPos(t1, 'x', true);
                    var y0 = u.valToPos(r + 1, 'y', true), y1 = u.valToPos(r, 'y', true);
                    var v = s.db[i], d = v == null || ref == null ? null : Math.max(-1, Math.min(1, (v - ref) / TD.alarm.alert));
                    c.fillStyle = d == null ? '#ddd' : d >= 0 ? 'rgb(255,' + Math.round(255 * (1 - d)) + ',' + Math.round(255 * (1 - d)) + ')'
                        : 'rgb(' + Math.round(255 * (1 + d)) + ',' + Math.round(255 * (1 + d)) + ',255)';
                    c.fillRect(x0, y0, x1 - x0 - px(), y1 - y0 - px());
                    c.strokeStyle = '#ccc'; c.lineWidth = px();
                    c.strokeRect(x0, y0, x1 - x0 - px(), y1 - y0 - px());
                }
            });
            c.restore();
        };
        register(id, new uPlot({title: 'Levels over the history: ' + (g[0].machine ? g[0].machine + ' / ' : '') +
                (g[0].sensor || '(no sensor name)') + ' (change since the first recording; white 0, red +' +
                TD.alarm.alert + ' dB or more, blue -' + TD.alarm.alert + ' dB)',
            width: width(), height: 60 + 22 * rows, legend: {show: false},
            series: [{}, {label: 'cells', stroke: 'rgba(0,0,0,0)', points: {show: false}}],
            scales: {x: {time: true, auto: false, range: [ts[0] - pad, ts[ts.length - 1] + pad]},
                     y: {auto: false, range: [0, rows]}},
            axes: [{label: 'recording time (UTC)'},
                   {size: 70, splits: function () { return g.map(function (_, r) { return r + 0.5; }); },
                    values: function () { return g.map(function (s) { return s.name; }); }, grid: {show: false}}],
            hooks: {draw: [heat]},
            tzDate: function (t) { return uPlot.tzDate(new Date(t * 1e3), 'Etc/UTC'); }},
            [ts, ts.map(function () { return null; })], el));
    });
}

/* Spectrum trends (diagnose trend --at, --at-hz): per sensor one plot of
 * the level at each chosen order or frequency over time; a point not
 * available (an order without a stored speed) is a gap. */
function spectrumTrends(spec, skeys, byT) {
    var box = document.getElementById('plot-spectrend-box');
    if (!box) return;
    skeys.forEach(function (k, gi) {
        var g = spec[k], who = (g[0].machine ? g[0].machine + ' / ' : '') + (g[0].sensor || '(no sensor name)');
        var id = 'plot-spectrend-' + gi, el = document.createElement('div');
        el.className = 'plot'; el.id = id; box.appendChild(el);
        var series = [{label: 'time', value: function (u, v) {
            return v == null ? HINT : new Date(v * 1e3).toISOString().replace('T', ' ').slice(0, 19) + ' UTC'; }}];
        var data = [g[0].t];
        g.forEach(function (s, i) {
            series.push({label: s.name + (s.order ? ' (order)' : ''), stroke: COL[i % COL.length], width: 1.5,
                         points: {show: true, size: 6}, spanGaps: false,
                         value: function (u, v, si, idx) {
                             if (idx == null) return '';
                             if (v == null) return 'not available';
                             return fmt(v, 4) + ' dB at ' + fmt(s.hz[idx], 5) + ' Hz, verdict ' + (byT[s.t[idx]] || 'not stored');
                         }});
            data.push(s.db);
        });
        register(id, new uPlot({title: 'Spectrum trend: ' + who + ' (band r.m.s. around each order or frequency)',
            width: width(), height: 300, series: series, scales: {x: {time: true}},
            axes: [{label: 'recording time (UTC)'}, {label: 'level (dB re 1 m/s\u00b2)', size: 60}],
            tzDate: function (ts) { return uPlot.tzDate(new Date(ts * 1e3), 'Etc/UTC'); }}, data, el));
    });
}

/* A colour for x in [0, 1]: dark blue through purple, red and orange to
 * yellow (a perceptually ordered ramp, as the usual "inferno" maps). */
var RAMP = [[0, 0, 4], [40, 11, 84], [101, 21, 110], [159, 42, 99], [212, 72, 66], [245, 125, 21], [250, 193, 39], [252, 255, 164]];
function ramp(x) {
    x = Math.max(0, Math.min(1, x)) * (RAMP.length - 1);
    var i = Math.min(RAMP.length - 2, Math.floor(x)), t = x - i, a = RAMP[i], b = RAMP[i + 1];
    return 'rgb(' + Math.round(a[0] + t * (b[0] - a[0])) + ',' + Math.round(a[1] + t * (b[1] - a[1])) + ',' +
        Math.round(a[2] + t * (b[2] - a[2])) + ')';
}
var WF_RANGE_DB = 60;

/* Waterfalls of the stored spectra: per sensor a map of frequency (across)
 * against recording (down, in time order), each pixel column the largest
 * of the stored lines it covers (max-hold, as the stored lines are), so
 * that no line is lost to the screen's resolution.  The element records
 * rows, lines, the frequency range and the dB range drawn, and the cells
 * painted, for the browser test. */
function waterfalls() {
    var box = document.getElementById('plot-waterfall-box');
    if (!box || !TD.wf) return;
    TD.wf.forEach(function (g, gi) {
        var id = 'plot-waterfall-' + gi, el = document.createElement('div');
        el.className = 'plot'; el.id = id; box.appendChild(el);
        var rows = g.rows, fmax = 0, top = -Infinity, lines = 0;
        rows.forEach(function (r) {
            fmax = Math.max(fmax, r.fn);
            lines = Math.max(lines, r.db.length);
            r.db.forEach(function (v) { if (v != null && v > top) top = v; });
        });
        if (!(fmax > 0)) fmax = 1;
        if (!isFinite(top)) top = 0;
        var cells = 0;
        var draw = function (u) {
            var c = u.ctx, L = u.bbox.left, W = u.bbox.width, step = Math.max(1, Math.round(px()));
            var x0 = u.scales.x.min, x1 = u.scales.x.max;
            c.save();
            cells = 0;
            rows.forEach(function (r, ri) {
                var ya = u.valToPos(ri + 1, 'y', true), yb = u.valToPos(ri, 'y', true);
                for (var xc = 0; xc < W; xc += step) {
                    var fa = x0 + xc / W * (x1 - x0), fb = x0 + (xc + step) / W * (x1 - x0);
                    var ja = Math.max(0, Math.floor((fa - r.f0) / r.df + 0.5)), jb = Math.min(r.db.length - 1, Math.floor((fb - r.f0) / r.df + 0.5));
                    var v = null;
                    for (var j = ja; j <= jb; j++) if (r.db[j] != null && (v == null || r.db[j] > v)) v = r.db[j];
                    if (v == null) continue;
                    c.fillStyle = ramp(1 - (top - v) / WF_RANGE_DB);
                    c.fillRect(L + xc, ya, step, yb - ya);
                    cells++;
                }
            });
            c.restore();
            el.setAttribute('data-td-cells', String(cells));
        };
        var who = (g.machine ? g.machine + ' / ' : '') + (g.sensor || '(no sensor name)');
        var n = rows.length, every = Math.max(1, Math.ceil(n / 12));
        register(id, new uPlot({title: 'Waterfall: ' + who + ' (' + n + ' recordings; colour: level, dB re 1 m/s\u00b2, ' +
                fmt(top - WF_RANGE_DB, 3) + ' to ' + fmt(top, 3) + ')',
            width: width(), height: 80 + Math.max(120, Math.min(600, 14 * n)), legend: {show: false},
            series: [{}, {label: 'spectra', stroke: 'rgba(0,0,0,0)', points: {show: false}}],
            scales: {x: {time: false, auto: false, range: [0, fmax]}, y: {auto: false, range: [0, n]}},
            axes: [{label: 'frequency (Hz)'},
                   {size: 150, grid: {show: false},
                    splits: function () { var s = []; for (var r = 0; r < n; r += every) s.push(r + 0.5); return s; },
                    values: function (u, sp) { return sp.map(function (v) {
                        var r = rows[Math.floor(v)];
                        return r ? new Date(r.t * 1e3).toISOString().replace('T', ' ').slice(0, 16) : ''; }); }}],
            hooks: {draw: [draw]}}, [[0, fmax], [null, null]], el));
        el.setAttribute('data-td-rows', String(n));
        el.setAttribute('data-td-lines', String(lines));
        el.setAttribute('data-td-fmax', String(fmax));
        el.setAttribute('data-td-db', fmt(top - WF_RANGE_DB, 4) + ':' + fmt(top, 4));
    });
}

function bode() {
    if (!TD.bode) return;
    TD.bode.forEach(function (p, i) {
        var el = document.getElementById('plot-bode-' + i);
        var k = p.rpm.map(function (_, j) { return j; }).sort(function (a, b) { return p.rpm[a] - p.rpm[b]; });
        var x = k.map(function (j) { return p.rpm[j]; }), a = k.map(function (j) { return p.amp[j]; }),
            g = k.map(function (j) { return p.lag[j]; });
        for (var j = 1; j < g.length; j++) {
            while (g[j] - g[j - 1] > 180) g[j] -= 360;
            while (g[j] - g[j - 1] < -180) g[j] += 360;
        }
        register('plot-bode-' + i, new uPlot({title: 'Bode: ' + p.name + ' (1X amplitude and phase lag)', width: width(), height: 360,
            series: [{label: 'speed', value: function (u, v) { return v == null ? HINT : v.toFixed(0) + ' r/min'; }},
                     {label: '1X amplitude (' + p.unit + ')', stroke: COL[0], width: 1.5, scale: 'a', points: {show: false}, value: yval('')},
                     {label: 'phase lag (\u00b0)', stroke: COL[2], width: 1.5, scale: 'p', points: {show: false}, value: yval('\u00b0')}],
            scales: {x: {time: false}},
            axes: [{label: 'speed (r/min)'}, {scale: 'a', label: '1X amplitude', size: 70, values: expTicks},
                   {scale: 'p', side: 1, label: 'phase lag (\u00b0)', grid: {show: false}}]}, [x, a, g], el));
        var px_ = [], py = [], lim = 0;
        for (j = 0; j < x.length; j++) {
            var r = a[j], t = g[j] * Math.PI / 180;
            px_.push(r * Math.cos(t)); py.push(-r * Math.sin(t)); lim = Math.max(lim, r);
        }
        if (!(lim > 0)) lim = 1;
        var c = circle(lim, 0, 0);
        lim *= 1.1;
        register('plot-polar-' + i, new uPlot({mode: 2, title: 'Polar: ' + p.name + ' (lag clockwise)', width: 420, height: 440,
            legend: {live: false},
            series: [{}, {label: '1X', stroke: COL[0], width: 1.5, paths: uPlot.paths.linear(), points: {show: false},
                          facets: [{scale: 'x', auto: false}, {scale: 'y', auto: false}]},
                     {label: 'peak amplitude', stroke: '#888', width: 1, paths: uPlot.paths.linear(), points: {show: false},
                      facets: [{scale: 'x', auto: false}, {scale: 'y', auto: false}]}],
            scales: {x: {time: false, auto: false, range: [-lim, lim]}, y: {auto: false, range: [-lim, lim]}},
            axes: [{label: 'in phase', values: expTicks}, {label: 'quadrature', size: 70, values: expTicks}]},
            [null, [px_, py], [c.x, c.y]], document.getElementById('plot-polar-' + i)));
    });
}

function drawSpectra() { SPECS.forEach(spectrum); }

function run() {
    if (typeof uPlot === 'undefined') { errors.push('chart library not embedded'); return; }
    if (TD.cur) {
        SPECS = [{id: 'plot-full', title: 'Spectrum, 0 to Nyquist (drag to zoom, double-click to reset)', marks: 'mesh'},
                 {id: 'plot-zoom', title: 'Spectrum, 3-7 kHz: mesh family (79X/80X/81X) and sidebands', marks: 'mesh',
                  range: TD.zoom}];
        if (TD.shaft > 0)
            SPECS.splice(1, 0, {id: 'plot-orders', title: 'Low frequency in shaft orders, 0-20X, with the harmonic cursors',
                                orders: true, range: [0, 20.5], marks: 'harm'});
        /* REPORT.html#velocity opens with the velocity spectra. */
        if (location.hash === '#velocity') QTY = 'vel';
        drawSpectra();
        document.querySelectorAll('input[name=td-qty]').forEach(function (r) {
            r.checked = r.value === QTY;
            r.addEventListener('change', function () { if (r.checked) { QTY = r.value; drawSpectra(); } });
        });
        waveform();
    }
    if (TD.cmp) {
        var c = TD.cmp, x = freqs(c.psdA.length, c.df, 1);
        var asd = function (v) { return v != null && v > 0 ? Math.sqrt(v) : null; };
        register('plot-compare', new uPlot({title: 'Comparison: amplitude spectral density on the common grid', width: width(), height: 340,
            /* The reference (a) first, beneath b, lighter and dashed. */
            series: [{label: 'frequency', value: function (u, v) { return v == null ? HINT : v.toFixed(1) + ' Hz'; }},
                     {label: 'a: ' + c.a, stroke: BASE, width: 1.3, dash: [6, 3], points: {show: false}, spanGaps: true, value: yval('')},
                     {label: 'b: ' + c.b, stroke: CUR, width: 1, points: {show: false}, spanGaps: true, value: yval('')}],
            scales: {x: {time: false}, y: {distr: 3, log: 10}},
            axes: [{label: 'frequency (Hz)'}, {label: 'ASD (m/s\u00b2/\u221aHz)', size: 70, values: logTicks}],
            hooks: {drawClear: [bandShade(TD.bands || [], 1)], draw: [bandNames(TD.bands || [], 1)]}},
            [x, c.psdA.map(asd), c.psdB.map(asd)], document.getElementById('plot-compare')));
    }
    if (TD.pos) TD.pos.bearings.forEach(function (b, i) {
        var r = TD.pos.clearance, last = b.x.length - 1;
        var sets = [{label: 'centreline ' + b.name, x: b.x, y: b.y}];
        if (last >= 0) {
            sets.push({label: 'first reading', x: [b.x[0]], y: [b.y[0]], points: 'only', size: 9, color: '#2e7d32'});
            sets.push({label: 'last reading', x: [b.x[last]], y: [b.y[last]], points: 'only', size: 9, color: '#c62828'});
        }
        if (r > 0) { var cc = circle(r, 0, 0); sets.push({label: 'clearance ' + r + ' \u00b5m', x: cc.x, y: cc.y, color: '#888', width: 1}); }
        xy('plot-pos-' + i, 'Shaft centreline, bearing ' + b.name + ': since the first reading', sets,
           limits(b.x, b.y, r > 0 ? r : 1, r > 0 ? 0 : null, r > 0 ? 0 : null));
    });
    if (TD.orbits) TD.orbits.forEach(function (o, i) {
        var sets = [{label: 'orbit (unfiltered)', x: o.h, y: o.v, color: COL[0], width: 1}];
        if (o.e) { var e = ellipse(o.e, o.mh, o.mv); sets.push({label: '1X-filtered orbit', x: e.x, y: e.y, color: '#6a1b9a', width: 2}); }
        sets.push({label: 'mean position', x: [o.mh], y: [o.mv], points: 'only', size: 8, color: '#c62828'});
        var half = 1;
        if (o.clear > 0) {
            var cc = circle(o.clear, o.mh, o.mv);
            sets.push({label: 'clearance ' + fmt(o.clear, 4) + ' \u00b5m (about the mean)', x: cc.x, y: cc.y, color: '#555', width: 1.2, dash: [5, 3]});
            half = o.clear;
        }
        xy('plot-orbit-' + i, 'Orbit ' + (i + 1) + ': ' + o.label, sets, limits(o.h, o.v, half, o.mh, o.mv));
    });
    trends();
    waterfalls();
    bode();
}
try { run(); } catch (e) { errors.push(String(e && e.message || e)); }
function check() {
    var painted = 0, n = 0;
    for (var id in plots) if (plots.hasOwnProperty(id)) n++;
    document.querySelectorAll('.uplot canvas').forEach(function (cv) {
        try {
            var d = cv.getContext('2d').getImageData(0, 0, cv.width, cv.height).data;
            for (var i = 3; i < d.length; i += 16) if (d[i] !== 0) { painted++; break; }
        } catch (e) { errors.push(String(e.message)); }
    });
    var b = document.body;
    b.setAttribute('data-td-qty', QTY);
    b.setAttribute('data-td-plots', n);
    b.setAttribute('data-td-painted', painted);
    b.setAttribute('data-td-errors', errors.length);
    var s = document.getElementById('td-status');
    if (s && errors.length) s.textContent = 'The plots could not all be drawn: ' + errors.join('; ');
}
setTimeout(check, 0);
})();
