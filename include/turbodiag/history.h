/*
 * Condition history: an SQLite database (libsqlite3 is used only in
 * src/history/history.c) or a PostgreSQL database (libpq is used only in
 * src/history/pg.c) to which every analysed recording appends its
 * machine, sensor, recording time, band levels, order levels, verdicts
 * and (schema version 2) its decimated spectrum, and from which the trend
 * of each level and the stored spectra are read back.
 *
 * Which one: every function that takes a path takes a PostgreSQL
 * connection string there too, a postgresql:// or postgres:// URI or a
 * libpq key=value string that starts with a libpq keyword (host=,
 * dbname=, user=, ...); anything else is an SQLite file.  Both hold the
 * same tables and give the same entries, counts and trends through the
 * same functions (docs/diagnose.md, "A history on a PostgreSQL server").
 * On PostgreSQL several writers on several computers append at once: an
 * entry is one READ COMMITTED transaction holding an advisory lock on its
 * (path, content id), so the replace below is atomic and no entry is lost
 * or duplicated (src/history/pg.c).  The tables are those of the
 * connection's current schema; meta's application_id row marks them as a
 * history, as the SQLite header does a file, and a schema with other
 * tables, or of another version, is refused unchanged (TD_EFORMAT).  A
 * malformed connection string is TD_EINVAL, a server that cannot be
 * reached or refuses the connection TD_EIO.  Messages name a PostgreSQL
 * history by its connection string with the password as "***".
 *
 * Identity of a recording: its absolute path (realpath) together with a
 * content id, the 64-bit FNV-1a hash of the file's bytes and its size
 * ("fnv1a64:<16 hex>:<size>").  Appending a recording whose (path, content
 * id) is already stored replaces that entry (a re-run with other settings
 * updates it and never duplicates it); the same bytes under another path,
 * or new bytes under the same path (a file overwritten with a new
 * measurement), are new entries.  FNV-1a is not a cryptographic hash: it
 * tells recordings of an archive apart (a chance collision of two files
 * with the same path and size is about 2^-64), not files crafted to
 * collide.
 *
 * Consistency: every entry is written in one transaction (BEGIN IMMEDIATE
 * ... COMMIT, rollback journal, synchronous=FULL), so a process killed at
 * any moment leaves the database with each entry either whole or absent;
 * several processes may append at once (each waits for the write lock,
 * up to TD_HISTORY_BUSY_TIMEOUT_MS).  The database must be on a local file
 * system (SQLite's locking is unreliable over NFS).
 *
 * Whose file: the history only ever writes to a database it created,
 * marked with TD_HISTORY_APPLICATION_ID; another program's SQLite database
 * and a file that is no SQLite database are refused unchanged, looked at
 * through a read-only (for WAL databases, immutable) connection first.
 * Readers use td_history_open_readonly() and never create or change a
 * file.  Messages name the file and never quote SQL.
 *
 * Ownership: td_history_open() returns a handle closed by
 * td_history_close() (NULL-safe).  td_history_trend_query() allocates a
 * td_history_trend freed by td_history_trend_free() (NULL-safe), which
 * also frees the series td_history_spectrum_trend() appended.
 * td_history_spectra_query() allocates a td_history_spectra freed by
 * td_history_spectra_free() (NULL-safe); td_history_spectrum_decimate()
 * fills a caller's td_history_spectrum whose arrays
 * td_history_spectrum_clear() frees.
 */
#ifndef TURBODIAG_HISTORY_H
#define TURBODIAG_HISTORY_H

#include <stdbool.h>
#include <stddef.h>
#include "turbodiag/analysis.h"
#include "turbodiag/error.h"
#include "turbodiag/rules.h"
#include "turbodiag/severity.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Schema version stored in the database's meta table. */
/* Version 2 (issue 25) added the spectra table; a version-1 history is
 * migrated by its next writer (td_history_open: the table added and the
 * version set in one transaction, its older entries without a spectrum)
 * and read as it is by td_history_open_readonly(). */
#define TD_HISTORY_SCHEMA_VERSION 2
/* PRAGMA application_id of a history: the ASCII bytes "TDHI" (turbodiag
 * history) as a big-endian 32-bit integer, as SQLite's file format asks of
 * applications that use it as their file format.  It is set when the
 * history is created; a database that carries another id, or id 0 with
 * tables that are not exactly the history's, belongs to another program
 * and is refused unchanged. */
#define TD_HISTORY_APPLICATION_ID 0x54444849
/* How long an append waits for another process's write: a scan of many
 * long recordings holds the lock for milliseconds per entry, so a minute
 * is far beyond any wait that is not a stuck process. */
#define TD_HISTORY_BUSY_TIMEOUT_MS 60000
/* "fnv1a64:" + 16 hex digits + ":" + size in decimal + NUL. */
#define TD_HISTORY_ID_MAX 48
#define TD_HISTORY_TEXT_MAX 256
/* A month for drift rates: 30.44 days, as TD_POSITIONS_MONTH_S. */
#define TD_HISTORY_MONTH_S (30.44 * 86400.0)

typedef struct td_history td_history;

/* Open a history for writing: a missing or empty (0-byte) file, or an
 * SQLite database without tables, becomes a new history (application id
 * and tables written in one transaction); a history opens as it is.
 * Anything else is refused before it is written to: TD_EFORMAT for a file
 * that is no SQLite database (the message says what it looks like), for
 * another program's SQLite database (its application id and tables named)
 * and for another schema version; TD_EIO if the file cannot be opened.
 * A history written by turbodiag before the application id existed (id 0,
 * exactly the history's tables) is recognised and gets the id. */
td_history *td_history_open(const char *path, td_error *err);

/* Would td_history_open() accept path?  TD_OK for a missing or empty file
 * and for a history; the same refusals otherwise.  Nothing is created or
 * written, so a program can refuse a wrong --history before it analyses
 * anything or writes any other output. */
td_status td_history_probe(const char *path, td_error *err);

/* Open a history for reading only (SQLITE_OPEN_READONLY): nothing is ever
 * created or changed.  TD_EIO for a missing file ("no such history") and
 * for a database with an interrupted write (a read-only connection may not
 * roll it back; the next writer does), TD_EFORMAT for an empty file or
 * database and for anything td_history_open() refuses.  Only
 * td_history_trend_query(), td_history_count() and td_history_check() may
 * be used on the handle, and td_history_spectra_query(). */
td_history *td_history_open_readonly(const char *path, td_error *err);
void td_history_close(td_history *h);

/* The content id of a file (see above).  TD_EIO if unreadable. */
td_status td_history_content_id(const char *path, char id[TD_HISTORY_ID_MAX], td_error *err);

/* Whether the history holds an entry of content_id (td_history_content_id)
 * under any path: *known is set to true or false.  diagnose watch asks it
 * before diagnosing a recording, so that a recording already in the
 * history (the same bytes, whatever its path now) is never diagnosed
 * twice.  TD_EIO (err set, *known false) when the history cannot be read. */
td_status td_history_has_content(td_history *h, const char *content_id, bool *known,
                                 td_error *err);

/* One analysed recording. */
typedef struct td_history_entry {
    const char *path;                        /* recording file             */
    const char *machine;                     /* "" when not given          */
    const char *sensor;                      /* "" when not given          */
    double recorded_t_s;                     /* Unix time of the recording */
    /* Where recorded_t_s came from: "option" (--recorded-at), "name"
     * (--time-from-name), "bext", "list", "csv" (the file's metadata) or
     * "mtime" (its modification time); NULL: not stated. */
    const char *time_source;
    const td_analysis_result *result;        /* required                   */
    const td_rules_result *rules;            /* optional                   */
    const td_severity_result *velocity_zone; /* optional                   */
} td_history_entry;

/* Append one entry in its own transaction: content id, BEGIN, put,
 * COMMIT.  *replaced (may be NULL) tells whether an entry of the same
 * recording was replaced. */
td_status td_history_append(td_history *h, const td_history_entry *e, bool *replaced,
                            td_error *err);

/* The steps of td_history_append(), for callers that batch entries or
 * need to stop inside a transaction (the kill test does). */
td_status td_history_begin(td_history *h, td_error *err);
td_status td_history_put(td_history *h, const td_history_entry *e, const char *content_id,
                         bool *replaced, td_error *err);
td_status td_history_commit(td_history *h, td_error *err);
void td_history_rollback(td_history *h);

/* Number of stored recordings. */
td_status td_history_count(td_history *h, size_t *n, td_error *err);

/* PRAGMA integrity_check and foreign_key_check, and every recording has
 * its verdict rows: TD_EFORMAT naming the first problem otherwise. */
td_status td_history_check(td_history *h, td_error *err);

/* ---- trend ------------------------------------------------------------- */

typedef struct td_history_record {
    char path[TD_HISTORY_TEXT_MAX * 4];
    char machine[TD_HISTORY_TEXT_MAX];
    char sensor[TD_HISTORY_TEXT_MAX];
    double recorded_t_s;
    char verdict[8];                         /* worst fault level          */
    char time_source[16];                    /* as td_history_entry; "" for
                                                entries stored without one */
    long long id;                            /* the entry's database id    */
} td_history_record;

/* One band or order line of one sensor over time, in time order. */
typedef struct td_history_series {
    char machine[TD_HISTORY_TEXT_MAX];
    char sensor[TD_HISTORY_TEXT_MAX];
    char name[TD_RULES_NAME_MAX];            /* "damage", "80X", ...       */
    bool is_order;
    size_t n;
    double *t_s;                             /* size n, increasing         */
    double *rms_m_s2;                        /* size n; NAN if unavailable */
    size_t *record;                          /* size n: the recording of
                                                each level, an index into
                                                td_history_trend.records  */
    bool have_drift;                         /* >= 2 finite levels at
                                                distinct times            */
    double drift_db_per_month;               /* least-squares slope of
                                                20 log10(rms) over time   */
    double change_db;                        /* last finite - first finite */
    /* A spectrum trend (td_history_spectrum_trend): the level at an order
     * or a frequency taken from the stored spectra; false, NAN and NULL
     * for the band and order series of td_history_trend_query(). */
    bool from_spectrum;
    double at_order;                         /* NAN for a frequency        */
    double at_hz;                            /* NAN for an order           */
    double *freq_hz;                         /* size n: where each level was
                                                taken; NAN when unavailable
                                                (an order without a speed) */
} td_history_series;

typedef struct td_history_trend {
    size_t nrecords;
    td_history_record *records;              /* in time order              */
    size_t nseries;
    td_history_series *series;               /* bands first, then orders   */
} td_history_trend;

/* Read the trend of every band and order of the recordings of machine and
 * sensor (NULL or "" for any).  An empty history gives nrecords = 0. */
td_status td_history_trend_query(td_history *h, const char *machine, const char *sensor,
                                 td_history_trend **out, td_error *err);
void td_history_trend_free(td_history_trend *t);

/* ---- the verdict before a recording's (alarms, turbodiag/alarm.h) ------- */

/* What the history holds of one recording: its identity, time and
 * verdicts.  found false: no such entry (the other fields are empty). */
#define TD_HISTORY_LEVEL_MAX 16
typedef struct td_history_levels {
    bool found;
    long long id;                            /* the entry's database id    */
    char path[TD_HISTORY_TEXT_MAX * 4];
    char content_id[TD_HISTORY_ID_MAX];
    double recorded_t_s;
    char time_source[16];                    /* "" when stored without one */
    char verdict[TD_HISTORY_LEVEL_MAX];      /* overall: ok watch alert unknown */
    size_t nfaults;                          /* the rules that applied     */
    char fault[TD_RULES_FAULT_COUNT][TD_RULES_NAME_MAX];
    char level[TD_RULES_FAULT_COUNT][TD_HISTORY_LEVEL_MAX]; /* or "not_evaluated" */
} td_history_levels;

/* The largest entry id stored (0 for an empty history): an entry with a
 * larger id was appended after this call. */
td_status td_history_last_id(td_history *h, long long *id, td_error *err);

/* For the recording at path (made absolute as td_history_append stores it)
 * with content id content_id: *self, its own entry if stored, and *prev,
 * the entry of machine and sensor (exactly as stored, "" for none) with
 * the latest recording time (the larger id on a tie) among those with an
 * id <= before_id, the recording itself excepted.  before_id is what
 * td_history_last_id said when the caller began, so that entries its own
 * run appends meanwhile (other processes of a parallel scan) never count,
 * whatever order they are written in.  self may be NULL. */
td_status td_history_previous_levels(td_history *h, const char *machine, const char *sensor,
                                     const char *path, const char *content_id,
                                     long long before_id, td_history_levels *self,
                                     td_history_levels *prev, td_error *err);


/* ---- spectra (schema version 2, issue 25) -------------------------------- */

/* Each appended recording whose result has a spectrum (bins > 0) stores it
 * in the table spectra, decimated to at most TD_HISTORY_SPECTRUM_LINES
 * lines from 0 to the recording's Nyquist frequency (the lines of a
 * 3200-line analyser; the stored line spacing is an integer number D of
 * the analysis's lines, D = ceil((bins - 1) / 3200), so the axis is exact
 * and a spectrum of 3200 lines or fewer is stored line for line).  Stored
 * line j holds the analysis lines k = jD .. jD + D - 1 (the last one fewer,
 * ending at Nyquist), centred on (jD + (D - 1)/2) df_hz.  Two arrays:
 *   peak  max over those lines of the r.m.s. per line (m/s^2, acceleration,
 *         coherent-gain corrected as td_spectrum_welch_rms): max-hold keeps
 *         a tone's level whatever D, so a waterfall reads lines as the
 *         analysis did (a power sum would add the noise of D lines and
 *         read a tone ENBW high);
 *   band  sqrt(sum of psd x df_hz) over them (m/s^2): the band r.m.s., a
 *         power sum, so the stored lines add up to the recording's power
 *         (Parseval) and a level taken over a band is the band's r.m.s.
 * Both quantised to 16 bits, little-endian unsigned: code 0 is zero (or
 * below the range), code c >= 1 is TD_HISTORY_SPECTRUM_DB_MIN + (c - 1)
 * TD_HISTORY_SPECTRUM_DB_STEP dB re TD_HISTORY_SPECTRUM_REF_M_S2, so
 * -120 dB to +207.67 dB re 1 um/s^2 (1e-12 to 2.4e4 m/s^2; above it
 * saturates) in steps of 0.005 dB (an amplitude within 0.029 %).  The
 * analysis line spacing, D, the window and its ENBW, the averages and the
 * measured shaft speed are stored beside them, so that a spectrum is
 * self-describing.  Size: 4 bytes per stored line, 12,804 bytes for 3201
 * lines, plus about 60 bytes of columns. */
#define TD_HISTORY_SPECTRUM_LINES 3200
#define TD_HISTORY_SPECTRUM_REF_M_S2 1e-6 /* ISO 1683 reference acceleration */
#define TD_HISTORY_SPECTRUM_DB_MIN (-120.0)
#define TD_HISTORY_SPECTRUM_DB_STEP 0.005
/* The spectra.spectrum_format of this encoding. */
#define TD_HISTORY_SPECTRUM_FORMAT "u16le-db1e-6m/s2-min-120-step0.005"
/* A level at an order is taken over +- this fraction of the order's
 * frequency (at least the window's main lobe): the stored 1X is each
 * recording's measured speed, and 0.5 % keeps orders up to 100X within
 * half the +-1X sideband spacing, so a sideband never enters the band. */
#define TD_HISTORY_AT_ORDER_FRACTION 0.005

typedef struct td_history_spectrum {
    long long recording_id;                  /* recordings.id              */
    char path[TD_HISTORY_TEXT_MAX * 4];
    char machine[TD_HISTORY_TEXT_MAX];
    char sensor[TD_HISTORY_TEXT_MAX];
    double recorded_t_s;
    double df_hz;                            /* the analysis's line spacing */
    size_t decimation;                       /* D, analysis lines per line */
    size_t lines;
    size_t analysis_bins;                    /* bins of the analysis       */
    char window[16];                         /* td_spectrum_window_name    */
    double enbw_bins;                        /* in analysis lines          */
    size_t averages;
    double shaft_hz;                         /* measured 1X; NAN: unknown  */
    double *peak_rms_m_s2;                   /* size lines (see above)     */
    double *band_rms_m_s2;                   /* size lines                 */
} td_history_spectrum;

typedef struct td_history_spectra {
    size_t n;
    td_history_spectrum *s;                  /* by machine, sensor, time   */
} td_history_spectra;

/* The decimated spectrum of an analysis result (not quantised), path and
 * names left empty.  Allocates out's arrays, released by
 * td_history_spectrum_clear().  TD_EINVAL for a result without a spectrum
 * (bins < 2 or no rms/psd), TD_ENOMEM. */
td_status td_history_spectrum_decimate(const td_analysis_result *r, td_history_spectrum *out,
                                       td_error *err);
void td_history_spectrum_clear(td_history_spectrum *s); /* NULL-safe; frees the arrays */

/* The centre frequency of stored line j, and its span [lo, hi] (the
 * analysis cells it holds, clipped at 0 and Nyquist). */
double td_history_spectrum_line_hz(const td_history_spectrum *s, size_t j);
void td_history_spectrum_line_span(const td_history_spectrum *s, size_t j, double *lo_hz,
                                   double *hi_hz);

/* The stored encoding of n levels (m/s^2) into 2n bytes and back. */
void td_history_spectrum_pack(const double *v_m_s2, size_t n, unsigned char *bytes);
void td_history_spectrum_unpack(const unsigned char *bytes, size_t n, double *v_m_s2);

/* The band r.m.s. (power sum of the band array) over the stored lines
 * whose span meets [f_hz - half_hz, f_hz + half_hz]; NAN when no line
 * does (above Nyquist). */
double td_history_spectrum_band_rms(const td_history_spectrum *s, double f_hz, double half_hz);

/* Read the spectra of the recordings of machine and sensor (NULL or "" for
 * any), by machine, sensor and time.  A version-1 history (read-only) and
 * entries stored without a spectrum give none.  *out allocated, freed by
 * td_history_spectra_free() (NULL-safe). */
td_status td_history_spectra_query(td_history *h, const char *machine, const char *sensor,
                                   td_history_spectra **out, td_error *err);
void td_history_spectra_free(td_history_spectra *sp);

/* The end of the run of spectra of one sensor that starts at sp->s[a]: the
 * first index after a of another machine or sensor (sp->n at the end). */
size_t td_history_spectra_sensor_end(const td_history_spectra *sp, size_t a);

/* Where a spectrum trend takes its level: at an order of the stored shaft
 * speed ("80X") or at a frequency ("4000" Hz). */
typedef struct td_history_at {
    bool is_order;
    double value;                            /* order, or Hz               */
    char name[TD_RULES_NAME_MAX];            /* "80X", "4000 Hz"           */
} td_history_at;

/* Parse a comma-separated list: orders ("1X,2X,80X", orders > 0) when
 * orders, else frequencies in Hz ("4000,6250", > 0), appended to at[*n..]
 * (cap in all).  TD_EINVAL naming the item and what was expected. */
td_status td_history_at_parse(const char *text, bool orders, td_history_at *at, size_t cap,
                              size_t *n, td_error *err);

/* Append to t one series per sensor of sp and point of at: the level of
 * each spectrum, td_history_spectrum_band_rms() at the frequency (an order
 * times that spectrum's shaft speed; unavailable, NAN, without one) over
 * +- the window's main lobe (TD_HISTORY_AT_ORDER_FRACTION of the frequency
 * for an order, if wider), with its change and drift as the other series.
 * Each point names its recording in t->records when t holds it (by
 * recordings.id), else SIZE_MAX.  TD_ENOMEM. */
td_status td_history_spectrum_trend(const td_history_spectra *sp, const td_history_at *at,
                                    size_t nat, td_history_trend *t, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
