/*
 * Inside the history module: what its two backends share.  history.c
 * holds the public td_history_* functions, the SQLite backend and the
 * code both backends use (the rows an entry is stored as, the assembly of
 * a trend from the rows a query returns); pg.c holds the PostgreSQL
 * backend, the only file that uses libpq, as history.c is the only one
 * that uses libsqlite3.
 *
 * A td_history handle names its backend: h->pg is NULL for an SQLite
 * file, or the PostgreSQL connection, and each public function hands a
 * PostgreSQL handle to its td_history_pg_* counterpart below.  Nothing here
 * is public API; programs see only include/turbodiag/history.h.
 *
 * Porting an addition to the SQLite backend is one td_history_pg_*
 * function here and in pg.c, and one dispatch line in the public function
 * (td_history_has_content is the example).  A new table goes into both
 * schema_sql texts and both lists of the history's own tables
 * (own_objects in history.c, own_tables in pg.c), which decide whether a
 * database is a history or another program's; rows an entry adds go
 * through td_history_entry_rows, so that both backends store the same.
 * A table that comes with a new schema version also gets its migration in
 * both (history.c's td_history_open, pg.c's create_or_check: under the
 * write lock, in the opening transaction, meta's version set), and a
 * reader of the older version must not expect it (spectra, version 2).
 * What a row holds beyond SQL values is encoded and checked once for both
 * (td_history_spectrum_encode, td_history_spectrum_from_row below); a
 * backend only moves the columns.
 */
#ifndef TD_HISTORY_IMPL_H
#define TD_HISTORY_IMPL_H

#include <stdbool.h>
#include <stddef.h>
#include "turbodiag/history.h"

/* ---- the rows of one entry (both backends write the same rows) -------- */

/* Called for each row of an entry's band_levels, order_levels and
 * verdicts, in the order they are stored (idx); a non-TD_OK return stops
 * the walk and is returned by td_history_entry_rows(). */
typedef struct td_history_row_sink {
    void *ctx;
    td_status (*band)(void *ctx, size_t idx, const char *name, double lo_hz, double hi_hz,
                      double rms_m_s2, double change_db, td_error *err);
    td_status (*order)(void *ctx, size_t idx, const char *name, double freq_hz,
                       double rms_m_s2, td_error *err);
    td_status (*verdict)(void *ctx, const char *fault, const char *level, int evaluated,
                         const char *explanation, td_error *err);
} td_history_row_sink;

td_status td_history_entry_rows(const td_history_entry *e, const td_history_row_sink *sink,
                                td_error *err);

/* The recordings row's verdict column: the worst fault level, "unknown"
 * when no rule could be evaluated, "" without rules. */
const char *td_history_entry_verdict(const td_history_entry *e);

/* TD_OK if version (meta's schema_version, "" when absent) is one this
 * turbodiag reads (1, without spectra, migrated by a writer, or
 * TD_HISTORY_SCHEMA_VERSION), with *number that version; TD_EFORMAT
 * naming both otherwise. */
td_status td_history_version_is_ours(const char *who, const char *version, int *number,
                                     td_error *err);

/* Append name to the list of tables in a refusal ("a, b, c"), names of
 * size cap with *used bytes in it; a list that does not fit ends "...". */
void td_history_list_name(char *names, size_t cap, size_t *used, const char *name);

/* td_history_check's query, the same SQL in both dialects: the recordings
 * with a verdict but no verdict row, or verdict rows but no verdict. */
#define TD_HISTORY_SQL_INCOMPLETE_VERDICTS                                              \
    "SELECT count(*) FROM recordings r WHERE (r.verdict = '') = "                       \
    "EXISTS (SELECT 1 FROM verdicts v WHERE v.recording_id = r.id)"

/* ---- a stored spectrum (both backends store and read the same) -------- */

/* Writes one spectra row: sp as td_history_spectrum_decimate() made it
 * and its two arrays packed (td_history_spectrum_pack), 2 sp->lines bytes
 * each; all of it owned by the caller, td_history_spectrum_store. */
typedef td_status (*td_history_spectrum_writer)(void *ctx, const td_history_spectrum *sp,
                                                const unsigned char *peak,
                                                const unsigned char *band, td_error *err);

/* The spectra row of a result (history.h, "spectra"), decimated and
 * packed, handed to the backend's write(ctx, ...) and released after;
 * TD_OK without a call for a result without a spectrum, which stores
 * none.  write's status, or TD_EINVAL, TD_ENOMEM. */
td_status td_history_spectrum_store(const td_analysis_result *r,
                                    td_history_spectrum_writer write, void *ctx, td_error *err);

/* The spectra columns of one row as a backend read them; the blobs are
 * the backend's (not copied). */
typedef struct td_history_spectrum_row {
    const char *format;
    double df_hz;
    long long decimation, lines, analysis_bins;
    const char *window;
    double enbw_bins;                        /* NAN for NULL               */
    long long averages;
    double shaft_hz;                         /* NAN for NULL               */
    const unsigned char *peak, *band;
    size_t peak_bytes, band_bytes;
} td_history_spectrum_row;

/* Fill s (whose recording_id, path, machine, sensor and recorded_t_s the
 * caller has set) from row: the format, the declared line count against
 * the bins and decimation, and each array's bytes against the line count
 * (a declared size is checked against the bytes present), then the arrays
 * unpacked into s's own (allocated; td_history_spectrum_clear frees them).
 * TD_EFORMAT naming the history (who) and the recording, TD_ENOMEM. */
td_status td_history_spectrum_from_row(const char *who, const td_history_spectrum_row *row,
                                       td_history_spectrum *s, td_error *err);

/* A zeroed slot at the end of sp (*cap its capacity, 0 at first), counted
 * at once so that td_history_spectra_free() frees what is read into it;
 * NULL and err set (TD_ENOMEM, naming who) when memory runs out. */
td_history_spectrum *td_history_spectra_push(td_history_spectra *sp, size_t *cap,
                                             const char *who, td_error *err);

/* The spectra query's columns and join, the same in both dialects (the
 * order of the columns is the one both backends read them in); each
 * backend adds its filter and ORDER BY r.machine, r.sensor,
 * r.recorded_at_s, r.id with byte-wise text comparison. */
#define TD_HISTORY_SQL_SPECTRA_SELECT                                                     \
    "SELECT r.id, r.path, r.machine, r.sensor, r.recorded_at_s, s.spectrum_format, "       \
    "s.df_hz, s.decimation, s.lines, s.analysis_bins, s.window_name, s.enbw_bins, "        \
    "s.averages, s.shaft_hz, s.peak_rms_db, s.band_rms_db FROM spectra s "                \
    "JOIN recordings r ON r.id = s.recording_id "

/* ---- a trend from query rows (both backends read the same rows) ------- */

/* Filled in three steps: every record (td_history_build_record, in time
 * order), td_history_build_index, then for bands and again for orders the
 * level rows ordered by machine, sensor, name, time, id
 * (td_history_build_level) closed by td_history_build_series_end.  who
 * names the history in messages.  td_history_build_free releases the
 * builder, never the trend. */
typedef struct td_history_build {
    td_history_trend *t;
    const char *who;
    void *keys;                 /* records by database id, for the levels */
    size_t start;               /* first series of the current kind       */
    size_t cap_records, cap_pts;
    size_t *first_idx;          /* per series of the kind: smallest idx   */
    td_history_series *cur;
} td_history_build;

void td_history_build_init(td_history_build *b, td_history_trend *t, const char *who);
td_status td_history_build_record(td_history_build *b, td_history_record **rec, td_error *err);
td_status td_history_build_index(td_history_build *b, td_error *err);
td_status td_history_build_level(td_history_build *b, bool orders, const char *machine,
                                 const char *sensor, const char *name, double t_s,
                                 double rms_m_s2, long long recording_id, size_t idx,
                                 td_error *err);
void td_history_build_series_end(td_history_build *b);
void td_history_build_free(td_history_build *b);

/* ---- the PostgreSQL backend (pg.c) ------------------------------------ */

typedef struct td_history_pg td_history_pg;

/* Whether a --history argument names a PostgreSQL database: a
 * postgresql:// or postgres:// URI, or a libpq key=value string that
 * starts with one of libpq's connection keywords (host=, dbname=, ...). */
bool td_history_pg_is_conninfo(const char *name);

typedef enum td_history_pg_mode {
    TD_HISTORY_PG_WRITE,    /* create or migrate the tables if needed     */
    TD_HISTORY_PG_READ,     /* read-only session; an empty database fails */
    TD_HISTORY_PG_PROBE     /* look only: an empty database is fine       */
} td_history_pg_mode;

/* Connect and check whose the database is; NULL and err set otherwise.
 * td_history_pg_name() is the history's name for messages, the
 * connection string with its password replaced by "***". */
td_history_pg *td_history_pg_open(const char *conninfo, td_history_pg_mode mode, td_error *err);
void td_history_pg_close(td_history_pg *p);
const char *td_history_pg_name(const td_history_pg *p);

td_status td_history_pg_begin(td_history_pg *p, td_error *err);
td_status td_history_pg_put(td_history_pg *p, const td_history_entry *e, const char *abspath,
                            const char *content_id, bool *replaced, td_error *err);
td_status td_history_pg_commit(td_history_pg *p, td_error *err);
void td_history_pg_rollback(td_history_pg *p);
td_status td_history_pg_count(td_history_pg *p, size_t *n, td_error *err);
td_status td_history_pg_check(td_history_pg *p, td_error *err);
td_status td_history_pg_has_content(td_history_pg *p, const char *content_id, bool *known,
                                    td_error *err);
td_status td_history_pg_last_id(td_history_pg *p, long long *id, td_error *err);
td_status td_history_pg_previous_levels(td_history_pg *p, const char *machine,
                                        const char *sensor, const char *abspath,
                                        const char *content_id, long long before_id,
                                        td_history_levels *self, td_history_levels *prev,
                                        td_error *err);
td_status td_history_pg_trend(td_history_pg *p, const char *machine, const char *sensor,
                              td_history_trend *t, td_error *err);
td_status td_history_pg_spectra_query(td_history_pg *p, const char *machine,
                                      const char *sensor, td_history_spectra *sp,
                                      td_error *err);

#endif
