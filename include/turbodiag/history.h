/*
 * Condition history: an SQLite database (libsqlite3 is used only in
 * src/history/history.c) or a PostgreSQL database (libpq is used only in
 * src/history/pg.c) to which every analysed recording appends its
 * machine, sensor, recording time, band levels, order levels and verdicts,
 * and from which the trend of each level over time is read back.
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
 * td_history_trend freed by td_history_trend_free() (NULL-safe).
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
#define TD_HISTORY_SCHEMA_VERSION 1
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
 * be used on the handle. */
td_history *td_history_open_readonly(const char *path, td_error *err);
void td_history_close(td_history *h);

/* The content id of a file (see above).  TD_EIO if unreadable. */
td_status td_history_content_id(const char *path, char id[TD_HISTORY_ID_MAX], td_error *err);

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

/* Is a recording with this content id (td_history_content_id) stored,
 * under any path?  Readers and writers may ask. */
td_status td_history_has_content(td_history *h, const char *content_id, bool *known,
                                 td_error *err);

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

#ifdef __cplusplus
}
#endif
#endif
