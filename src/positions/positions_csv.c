#define _POSIX_C_SOURCE 200809L
/*
 * Shaft-position CSV reader over the internal CSV row API (csvtab.h).
 *
 * Two layouts, told apart by the header row (names case-insensitive,
 * surrounding blanks ignored):
 *   long  time,bearing,x_um,y_um    one row per reading, columns in any
 *                                   order, extra columns ignored
 *   wide  time,B1_x_um,B1_y_um,...  one row per time, a column pair
 *                                   <bearing>_x_um / <bearing>_y_um per
 *                                   bearing; a pair left empty on a row
 *                                   means no reading of that bearing then
 * The time column may be called time, date, datetime, timestamp, t_s or
 * time_s; it holds ISO 8601 dates or datetimes, or seconds, the same kind
 * on every row.  Rows whose first field starts with '#' are comments.
 * Micrometres become metres here, at the edge.  Every error names
 * file:line and the column.
 */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include "io/csvtab.h"
#include "turbodiag/parse.h"
#include "turbodiag/io.h"
#include "turbodiag/positions.h"
#include "turbodiag/units.h"

/* Metres per micrometre: the file is in um, the library in m. */
#define M_PER_UM (1.0 / TD_UM_PER_M)

typedef struct span {
    const char *s;
    size_t len;
} span;

static span trim(const char *s, size_t len)
{
    while (len > 0 && isspace((unsigned char)s[0])) {
        s++;
        len--;
    }
    while (len > 0 && isspace((unsigned char)s[len - 1]))
        len--;
    return (span){s, len};
}

static int eq(span a, const char *b)
{
    return a.len == strlen(b) && strncasecmp(a.s, b, a.len) == 0;
}

/* Ends with suffix (case-insensitive) and has something before it. */
static int ends_with(span a, const char *suffix)
{
    size_t n = strlen(suffix);
    return a.len > n && strncasecmp(a.s + a.len - n, suffix, n) == 0;
}

static int is_time_name(span a)
{
    static const char *const names[] = {"time", "date", "datetime", "timestamp", "t_s", "time_s"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (eq(a, names[i]))
            return 1;
    return 0;
}

typedef struct layout {
    int wide;
    size_t ncols;          /* header field count                   */
    size_t time_col;
    size_t bearing_col;    /* long                                 */
    size_t x_col, y_col;   /* long                                 */
    size_t npairs;         /* wide                                 */
    size_t px[TD_POSITIONS_MAX_BEARINGS], py[TD_POSITIONS_MAX_BEARINGS];
    char pname[TD_POSITIONS_MAX_BEARINGS][TD_POSITIONS_NAME_MAX];
} layout;

#define NONE ((size_t)-1)

static td_status read_header(const char *path, const td_csvtab_row *row, layout *L,
                             td_error *err)
{
    memset(L, 0, sizeof *L);
    L->ncols = row->nfields;
    L->time_col = L->bearing_col = L->x_col = L->y_col = NONE;
    for (size_t c = 0; c < row->nfields; c++) {
        span f = trim(row->field[c], row->len[c]);
        if (is_time_name(f) && L->time_col == NONE)
            L->time_col = c;
        else if (eq(f, "bearing"))
            L->bearing_col = c;
        else if (eq(f, "x_um"))
            L->x_col = c;
        else if (eq(f, "y_um"))
            L->y_col = c;
    }
    if (L->time_col == NONE)
        return td_error_set(err, TD_EFORMAT,
                            "%s:%zu: no time column: expected a header such as "
                            "time,bearing,x_um,y_um or time,B1_x_um,B1_y_um,...",
                            path, row->line);
    if (L->bearing_col != NONE || L->x_col != NONE || L->y_col != NONE) {
        if (L->bearing_col == NONE || L->x_col == NONE || L->y_col == NONE)
            return td_error_set(err, TD_EFORMAT,
                                "%s:%zu: long format needs the columns bearing, x_um and y_um "
                                "(missing %s)", path, row->line,
                                L->bearing_col == NONE ? "bearing"
                                : L->x_col == NONE     ? "x_um"
                                                       : "y_um");
        return TD_OK;
    }
    /* Wide: every other column is <name>_x_um or <name>_y_um, in pairs. */
    L->wide = 1;
    for (size_t c = 0; c < row->nfields; c++) {
        if (c == L->time_col)
            continue;
        span f = trim(row->field[c], row->len[c]);
        int isx = ends_with(f, "_x_um"), isy = ends_with(f, "_y_um");
        if (!isx && !isy)
            return td_error_set(err, TD_EFORMAT,
                                "%s:%zu: column %zu '%.*s': expected <bearing>_x_um or "
                                "<bearing>_y_um", path, row->line, c + 1, (int)f.len, f.s);
        span name = {f.s, f.len - strlen("_x_um")};
        if (name.len >= TD_POSITIONS_NAME_MAX)
            return td_error_set(err, TD_EFORMAT, "%s:%zu: column %zu: bearing name too long",
                                path, row->line, c + 1);
        size_t p = 0;
        while (p < L->npairs &&
               !(strlen(L->pname[p]) == name.len && memcmp(L->pname[p], name.s, name.len) == 0))
            p++;
        if (p == L->npairs) {
            if (L->npairs == TD_POSITIONS_MAX_BEARINGS)
                return td_error_set(err, TD_ERANGE, "%s:%zu: more than %d bearings", path,
                                    row->line, TD_POSITIONS_MAX_BEARINGS);
            memcpy(L->pname[p], name.s, name.len);
            L->pname[p][name.len] = '\0';
            L->px[p] = L->py[p] = NONE;
            L->npairs++;
        }
        size_t *slot = isx ? &L->px[p] : &L->py[p];
        if (*slot != NONE)
            return td_error_set(err, TD_EFORMAT, "%s:%zu: column %zu '%.*s' repeats column %zu",
                                path, row->line, c + 1, (int)f.len, f.s, *slot + 1);
        *slot = c;
    }
    if (L->npairs == 0)
        return td_error_set(err, TD_EFORMAT,
                            "%s:%zu: no position columns: expected bearing,x_um,y_um or "
                            "<bearing>_x_um,<bearing>_y_um pairs", path, row->line);
    for (size_t p = 0; p < L->npairs; p++)
        if (L->px[p] == NONE || L->py[p] == NONE)
            return td_error_set(err, TD_EFORMAT, "%s:%zu: bearing %s has no %s column", path,
                                row->line, L->pname[p], L->px[p] == NONE ? "_x_um" : "_y_um");
    return TD_OK;
}

static td_status number_um(const char *path, const td_csvtab_row *row, size_t c,
                           const char *column, double *m, td_error *err)
{
    double v;
    int rc = td_parse_double(row->field[c], row->len[c], &v);
    if (rc != 0)
        return td_error_set(err, rc == TD_PARSE_RANGE ? TD_ERANGE : TD_EFORMAT,
                            "%s:%zu: column %s: expected a position in um, got '%.40s' (it %s)",
                            path, row->line, column, row->field[c], td_parse_problem(rc));
    if (!(fabs(v * M_PER_UM) <= TD_POSITIONS_MAX_ABS_M))
        return td_error_set(err, TD_ERANGE,
                            "%s:%zu: column %s: position %g um is beyond +-%.0f um (0.1 m): "
                            "no proximity probe reads that far and no journal moves that much "
                            "in its bearing; is the column in um?",
                            path, row->line, column, v, TD_POSITIONS_MAX_ABS_M / M_PER_UM);
    *m = v * M_PER_UM;
    return TD_OK;
}

static td_status add(const char *path, td_positions *p, double t, const char *name,
                     size_t len, double x, double y, size_t line, td_error *err)
{
    td_status s = td_positions_add(p, t, name, len, x, y, line, err);
    if (s != TD_OK)
        td_error_prefix(err, "%s:", path);
    return s;
}

/* A binary file given where a table of positions is expected: an audio
 * recording (probe waveforms, for `diagnose orbit`) or a database is named
 * as such, instead of failing on its first "line".  1 when refused. */
static int not_a_table(const char *path, td_error *err)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return 0; /* the table reader reports it */
    unsigned char head[16];
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    int binary = 0;
    for (size_t i = 0; i < n; i++)
        if (head[i] == 0 || (head[i] < 0x20 && head[i] != '\t' && head[i] != '\r' &&
                             head[i] != '\n'))
            binary = 1;
    if (!binary)
        return 0;
    if (n >= 16 && memcmp(head, "SQLite format 3", 16) == 0) {
        td_error_set(err, TD_EFORMAT,
                     "%s: not a positions table: it is an SQLite database (a --history "
                     "file?); positions reads a CSV of time, bearing, x_um, y_um",
                     path);
        return 1;
    }
    td_error rerr;
    td_io_recording *r = td_io_recording_open(path, NULL, &rerr);
    if (r != NULL) {
        const td_io_recording_info *info = td_io_recording_get_info(r);
        td_error_set(err, TD_EFORMAT,
                     "%s: not a positions table: it is a %d-channel %s audio recording (probe "
                     "waveforms? `diagnose orbit` reads those); positions reads a CSV of shaft "
                     "centre positions: time, bearing, x_um, y_um",
                     path, info->channels, info->format);
        td_io_recording_close(r);
        return 1;
    }
    td_error_set(err, TD_EFORMAT,
                 "%s: not a positions table: a binary file, not CSV text; positions reads a "
                 "CSV of time, bearing, x_um, y_um",
                 path);
    return 1;
}

td_positions *td_positions_read_csv(const char *path, td_error *err)
{
    if (path == NULL) {
        td_error_set(err, TD_EINVAL, "positions: path is NULL");
        return NULL;
    }
    if (not_a_table(path, err))
        return NULL;
    td_csvtab *t = td_csvtab_open(path, 0, err);
    if (t == NULL)
        return NULL;
    td_positions *p = td_positions_alloc(err);
    if (p == NULL) {
        td_csvtab_close(t);
        return NULL;
    }
    layout L;
    int have_header = 0, kind = -1; /* kind: 1 dates, 0 seconds */
    td_csvtab_row row;
    int rc;
    td_status s = TD_OK;
    while ((rc = td_csvtab_next(t, &row, err)) == 1) {
        if (row.nfields == 0)
            continue;
        span first = trim(row.field[0], row.len[0]);
        if (first.len > 0 && first.s[0] == '#')
            continue;
        if (!have_header) {
            if ((s = read_header(path, &row, &L, err)) != TD_OK)
                break;
            have_header = 1;
            continue;
        }
        if (row.nfields != L.ncols) {
            s = td_error_set(err, TD_EFORMAT, "%s:%zu: %zu fields, the header has %zu", path,
                             row.line, row.nfields, L.ncols);
            break;
        }
        double tv;
        bool is_date;
        int trc = td_positions_parse_time(row.field[L.time_col], row.len[L.time_col], &tv,
                                          &is_date);
        if (trc == -2) {
            s = td_error_set(err, TD_ERANGE,
                             "%s:%zu: column time: '%.40s' seconds is not finite or beyond "
                             "+-%.0f s (the year 9999 in Unix seconds)",
                             path, row.line, row.field[L.time_col], TD_POSITIONS_MAX_TIME_S);
            break;
        }
        if (trc != 0) {
            s = td_error_set(err, TD_EFORMAT,
                             "%s:%zu: column time: expected an ISO 8601 date (2005-01-10), "
                             "datetime (2005-01-10T08:30:00) or seconds, got '%.40s'",
                             path, row.line, row.field[L.time_col]);
            break;
        }
        if (kind >= 0 && kind != (int)is_date) {
            s = td_error_set(err, TD_EFORMAT,
                             "%s:%zu: column time: '%.40s' mixes %s with the %s of the rows "
                             "above", path, row.line, row.field[L.time_col],
                             is_date ? "a date" : "seconds", kind ? "dates" : "seconds");
            break;
        }
        kind = is_date;
        if (!L.wide) {
            double x, y;
            if ((s = number_um(path, &row, L.x_col, "x_um", &x, err)) != TD_OK ||
                (s = number_um(path, &row, L.y_col, "y_um", &y, err)) != TD_OK ||
                (s = add(path, p, tv, row.field[L.bearing_col], row.len[L.bearing_col], x, y,
                         row.line, err)) != TD_OK)
                break;
            continue;
        }
        for (size_t k = 0; k < L.npairs && s == TD_OK; k++) {
            span fx = trim(row.field[L.px[k]], row.len[L.px[k]]);
            span fy = trim(row.field[L.py[k]], row.len[L.py[k]]);
            if (fx.len == 0 && fy.len == 0)
                continue; /* no reading of this bearing at this time */
            char cx[TD_POSITIONS_NAME_MAX + 8], cy[TD_POSITIONS_NAME_MAX + 8];
            snprintf(cx, sizeof cx, "%s_x_um", L.pname[k]);
            snprintf(cy, sizeof cy, "%s_y_um", L.pname[k]);
            double x, y;
            if ((s = number_um(path, &row, L.px[k], cx, &x, err)) != TD_OK ||
                (s = number_um(path, &row, L.py[k], cy, &y, err)) != TD_OK)
                break;
            s = add(path, p, tv, L.pname[k], strlen(L.pname[k]), x, y, row.line, err);
        }
        if (s != TD_OK)
            break;
    }
    td_csvtab_close(t);
    if (rc < 0)
        s = err != NULL && err->code != TD_OK ? err->code : TD_EFORMAT;
    if (s == TD_OK && !have_header)
        s = td_error_set(err, TD_ESHORT, "%s: empty file: expected a header row", path);
    if (s == TD_OK && p->nreadings == 0)
        s = td_error_set(err, TD_ESHORT, "%s: no readings after the header", path);
    if (s != TD_OK) {
        td_positions_free(p);
        return NULL;
    }
    p->time_is_date = kind == 1;
    return p;
}
