/* Condition history in SQLite (see history.h).  libsqlite3 is used only
 * here; the PostgreSQL backend is pg.c, and what both share is declared in
 * history_impl.h (each public function hands a PostgreSQL handle to pg.c
 * in its first lines). */
/* realpath() is XSI. */
#define _XOPEN_SOURCE 700
#include "turbodiag/history.h"
#include "history/history_impl.h"

#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <sqlite3.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <time.h>

struct td_history {
    sqlite3 *db;
    char path[4096];
    bool in_tx;
    int schema_version;  /* of the open database (check_version); 0 new */
    td_history_pg *pg; /* a PostgreSQL history: db is NULL, pg does all */
};

/* Schema version 2 (issue 25): each recording's decimated spectrum
 * (history.h, "spectra").  Portable SQL: a BLOB column (BYTEA in
 * PostgreSQL), no SQLite-only types or functions. */
static const char spectra_sql[] =
    "CREATE TABLE spectra("
    "  recording_id INTEGER PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,"
    "  spectrum_format TEXT NOT NULL,"
    "  df_hz REAL NOT NULL, decimation INTEGER NOT NULL, lines INTEGER NOT NULL,"
    "  analysis_bins INTEGER NOT NULL,"
    "  window_name TEXT NOT NULL, enbw_bins REAL NOT NULL, averages INTEGER NOT NULL,"
    "  shaft_hz REAL,"
    "  peak_rms_db BLOB NOT NULL, band_rms_db BLOB NOT NULL);";

/* A handle on a PostgreSQL history (history_impl.h), or NULL. */
static td_history *pg_handle(const char *conninfo, td_history_pg_mode mode, td_error *err)
{
    td_history_pg *p = td_history_pg_open(conninfo, mode, err);
    if (p == NULL)
        return NULL;
    td_history *h = calloc(1, sizeof *h);
    if (h == NULL) {
        td_error_set(err, TD_ENOMEM, "%s: out of memory", td_history_pg_name(p));
        td_history_pg_close(p);
        return NULL;
    }
    h->pg = p;
    snprintf(h->path, sizeof h->path, "%s", td_history_pg_name(p));
    return h;
}

static const char schema_sql[] =
    "CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);"
    "CREATE TABLE recordings("
    "  id INTEGER PRIMARY KEY,"
    "  path TEXT NOT NULL,"
    "  content_id TEXT NOT NULL,"
    "  machine TEXT NOT NULL,"
    "  sensor TEXT NOT NULL,"
    "  recorded_at_s REAL NOT NULL,"
    "  analysed_at_s REAL NOT NULL,"
    "  sample_rate_hz REAL, duration_s REAL, shaft_hz REAL,"
    "  overall_rms_m_s2 REAL, velocity_rms_m_s REAL, velocity_zone TEXT,"
    "  verdict TEXT NOT NULL,"
    "  time_source TEXT,"
    "  UNIQUE(content_id, path));"
    "CREATE INDEX recordings_by_time ON recordings(machine, sensor, recorded_at_s);"
    "CREATE TABLE band_levels("
    "  recording_id INTEGER NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL, name TEXT NOT NULL, lo_hz REAL, hi_hz REAL,"
    "  rms_m_s2 REAL, change_db REAL, PRIMARY KEY(recording_id, name));"
    "CREATE TABLE order_levels("
    "  recording_id INTEGER NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL, name TEXT NOT NULL, freq_hz REAL, rms_m_s2 REAL,"
    "  PRIMARY KEY(recording_id, name));"
    "CREATE TABLE verdicts("
    "  recording_id INTEGER NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  fault TEXT NOT NULL, level TEXT NOT NULL, evaluated INTEGER NOT NULL,"
    "  explanation TEXT NOT NULL, PRIMARY KEY(recording_id, fault));";

static td_status db_error(td_history *h, td_error *err, const char *what)
{
    int code = sqlite3_errcode(h->db);
    td_status st = (code == SQLITE_NOMEM)                              ? TD_ENOMEM
                   : (code == SQLITE_CORRUPT || code == SQLITE_NOTADB) ? TD_EFORMAT
                                                                       : TD_EIO;
    return td_error_set(err, st, "%s: %s: %s", h->path, what, sqlite3_errmsg(h->db));
}

/* Run SQL; a failure names what was being done (never the SQL text). */
static td_status exec(td_history *h, const char *sql, const char *what, td_error *err)
{
    if (sqlite3_exec(h->db, sql, NULL, NULL, NULL) != SQLITE_OK)
        return db_error(h, err, what);
    return TD_OK;
}

/* ---- whose database is it? ---------------------------------------------- */

/* The tables (and index) of schema version 1, which is all a history
 * holds.  A database made by turbodiag before the application id was set
 * is recognised by holding exactly these. */
static const char *const own_objects[] = {"meta",         "recordings", "recordings_by_time",
                                          "band_levels", "order_levels", "verdicts"};
#define N_OWN_OBJECTS (sizeof own_objects / sizeof own_objects[0])

/* The first bytes of every SQLite 3 database file (file format, "The
 * database header"). */
static const char sqlite_magic[16] = "SQLite format 3";

/* What a file that is no SQLite database looks like, for the message: the
 * files a user might pass by mistake are recordings, reports and tables. */
static const char *looks_like(const unsigned char *b, size_t n)
{
    if (n >= 12 && memcmp(b, "RIFF", 4) == 0 && memcmp(b + 8, "WAVE", 4) == 0)
        return "a WAV recording";
    if (n >= 4 && memcmp(b, "fLaC", 4) == 0)
        return "a FLAC recording";
    if (n >= 2 && b[0] == 0x1f && b[1] == 0x8b)
        return "gzip-compressed data";
    if (n >= 4 && memcmp(b, "PK\x03\x04", 4) == 0)
        return "a ZIP archive";
    if (n >= 5 && memcmp(b, "%PDF-", 5) == 0)
        return "a PDF document";
    size_t i = 0;
    while (i < n && (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n'))
        i++;
    if (i < n && (b[i] == '{' || b[i] == '['))
        return "JSON text";
    if (i < n && b[i] == '<')
        return "HTML or XML text";
    for (size_t k = 0; k < n; k++)
        if (b[k] < 0x20 && b[k] != '\t' && b[k] != '\r' && b[k] != '\n')
            return "binary data";
    return "text";
}

/* Check the file before SQLite opens it: a missing file (*exists = false),
 * an empty one (*size = 0), or an SQLite database; anything else refused
 * with what it looks like. */
typedef struct file_info {
    bool exists;
    long long size;
    uint32_t app_id; /* from the header, 0 if none or not SQLite */
    bool wal;        /* the header's read/write versions say WAL mode */
} file_info;

static td_status probe_file(const char *path, file_info *fi, td_error *err)
{
    struct stat sb;
    memset(fi, 0, sizeof *fi);
    bool *exists = &fi->exists;
    long long *size = &fi->size;
    uint32_t *app_id = &fi->app_id;
    if (stat(path, &sb) != 0) {
        if (errno == ENOENT)
            return TD_OK;
        return td_error_set(err, TD_EIO, "%s: cannot open the history: %s", path,
                            strerror(errno));
    }
    if (!S_ISREG(sb.st_mode))
        return td_error_set(err, TD_EIO,
                            "%s: is %s, not a history file", path,
                            S_ISDIR(sb.st_mode) ? "a directory" : "not a regular file");
    *exists = true;
    *size = (long long)sb.st_size;
    if (sb.st_size == 0)
        return TD_OK;
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return td_error_set(err, TD_EIO, "%s: cannot open the history: %s", path,
                            strerror(errno));
    unsigned char head[512];
    size_t n = fread(head, 1, sizeof head, f);
    int bad = ferror(f);
    fclose(f);
    if (bad)
        return td_error_set(err, TD_EIO, "%s: cannot read the history", path);
    if (n < 100 || memcmp(head, sqlite_magic, sizeof sqlite_magic) != 0)
        return td_error_set(err, TD_EFORMAT,
                            "%s: is not an SQLite database (it looks like %s), so not a "
                            "turbodiag history; left unchanged",
                            path, looks_like(head, n));
    /* The application id: a big-endian 32-bit integer at offset 68 of the
     * header (file format, section 1.3.15). */
    *app_id = (uint32_t)head[68] << 24 | (uint32_t)head[69] << 16 | (uint32_t)head[70] << 8 |
              (uint32_t)head[71];
    /* File format write and read versions (offsets 18, 19): 2 is WAL. */
    fi->wal = head[18] == 2 || head[19] == 2;
    return TD_OK;
}

typedef enum owner { OWNER_EMPTY, OWNER_OURS, OWNER_OURS_LEGACY, OWNER_OTHER } owner;

/* Who made the open database: nobody yet (no tables, application id 0),
 * turbodiag (our application id, or id 0 with exactly our tables), or
 * another program.  For another program the message names the id and the
 * tables. */
static td_status whose(td_history *h, owner *who, td_error *err)
{
    sqlite3_stmt *st = NULL;
    if (sqlite3_prepare_v2(h->db, "PRAGMA application_id", -1, &st, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the database header");
    int rc = sqlite3_step(st);
    uint32_t app = rc == SQLITE_ROW ? (uint32_t)sqlite3_column_int64(st, 0) : 0;
    sqlite3_finalize(st);
    if (rc != SQLITE_ROW)
        return db_error(h, err, "cannot read the database header");
    if (sqlite3_prepare_v2(h->db,
                           "SELECT name FROM sqlite_master WHERE name NOT LIKE 'sqlite_%' "
                           "ORDER BY type DESC, name",
                           -1, &st, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot list the tables");
    char names[400] = "";
    size_t used = 0, nobj = 0, nown = 0, nother = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        const char *name = (const char *)sqlite3_column_text(st, 0);
        if (name == NULL)
            name = "";
        nobj++;
        bool own = false;
        for (size_t k = 0; k < N_OWN_OBJECTS; k++)
            own = own || strcmp(name, own_objects[k]) == 0;
        if (own)
            nown++;
        else
            nother++;
        td_history_list_name(names, sizeof names, &used, name);
    }
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE)
        return db_error(h, err, "cannot list the tables");
    if (app == TD_HISTORY_APPLICATION_ID) {
        *who = OWNER_OURS;
        return TD_OK;
    }
    /* A database without tables is empty only if nothing marks it as
     * someone's: a user_version set by another program (issue 24) makes
     * it that program's, as a table or an application id would. */
    if (sqlite3_prepare_v2(h->db, "PRAGMA user_version", -1, &st, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the database header");
    rc = sqlite3_step(st);
    long long user_version = rc == SQLITE_ROW ? sqlite3_column_int64(st, 0) : 0;
    sqlite3_finalize(st);
    if (rc != SQLITE_ROW)
        return db_error(h, err, "cannot read the database header");
    if (app == 0 && nobj == 0 && user_version == 0) {
        *who = OWNER_EMPTY;
        return TD_OK;
    }
    if (app == 0 && nobj == 0) {
        *who = OWNER_OTHER;
        return td_error_set(err, TD_EFORMAT,
                            "%s: is an SQLite database of another program (no tables, but "
                            "user_version %lld), not a turbodiag history; left unchanged",
                            h->path, user_version);
    }
    if (app == 0 && nother == 0 && nown == N_OWN_OBJECTS) {
        *who = OWNER_OURS_LEGACY;
        return TD_OK;
    }
    *who = OWNER_OTHER;
    return td_error_set(err, TD_EFORMAT,
                        "%s: is an SQLite database of another program (application_id "
                        "0x%08" PRIx32 ", tables: %s), not a turbodiag history; left unchanged",
                        h->path, app, nobj ? names : "none");
}

/* Our schema version, from the meta table. */
static td_status check_version(td_history *h, td_error *err)
{
    sqlite3_stmt *st = NULL;
    char version[32] = "";
    if (sqlite3_prepare_v2(h->db, "SELECT value FROM meta WHERE key='schema_version'", -1, &st,
                           NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the schema version");
    if (sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0) != NULL)
        snprintf(version, sizeof version, "%s", (const char *)sqlite3_column_text(st, 0));
    sqlite3_finalize(st);
    int number = 0;
    td_status vs = td_history_version_is_ours(h->path, version, &number, err);
    h->schema_version = number;
    return vs;
}

/* Whether the recordings table has the time_source column (which
 * histories written before issue 23 lack; their entries have no source). */
static bool has_time_source(td_history *h)
{
    sqlite3_stmt *st = NULL;
    bool yes = sqlite3_prepare_v2(h->db, "SELECT time_source FROM recordings LIMIT 0", -1, &st,
                                  NULL) == SQLITE_OK;
    sqlite3_finalize(st);
    return yes;
}

/* A handle named path (for messages) on the database file name (path, or
 * a URI for it). */
static td_history *open_named(const char *path, const char *name, int flags, td_error *err)
{
    td_history *h = calloc(1, sizeof *h);
    if (h == NULL) {
        td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        return NULL;
    }
    snprintf(h->path, sizeof h->path, "%s", path);
    if (sqlite3_open_v2(name, &h->db, flags, NULL) != SQLITE_OK) {
        td_error_set(err, TD_EIO, "%s: cannot open the history: %s", path,
                     h->db != NULL ? sqlite3_errmsg(h->db) : "out of memory");
        td_history_close(h);
        return NULL;
    }
    sqlite3_busy_timeout(h->db, TD_HISTORY_BUSY_TIMEOUT_MS);
    return h;
}

static td_history *open_handle(const char *path, int flags, td_error *err)
{
    return open_named(path, path, flags, err);
}

/* Read-only connection and the owner check, shared by the reader and the
 * first look of the writer: nothing in the file changes, whoever made it. */
/* A URI for path with immutable=1 (URI syntax: '%', '?' and '#' and
 * anything outside the unreserved set percent-encoded). */
static int immutable_uri(const char *path, char *uri, size_t n)
{
    static const char hex[] = "0123456789ABCDEF";
    size_t k = 0;
    const char *pre = path[0] == '/' ? "file:" : "file:./";
    for (const char *p = pre; *p != '\0' && k + 1 < n; p++)
        uri[k++] = *p;
    for (const unsigned char *p = (const unsigned char *)path; *p != '\0'; p++) {
        bool plain = (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') ||
                     (*p >= '0' && *p <= '9') || strchr("/-._~", *p) != NULL;
        if (k + 4 >= n)
            return -1;
        if (plain) {
            uri[k++] = (char)*p;
        } else {
            uri[k++] = '%';
            uri[k++] = hex[*p >> 4];
            uri[k++] = hex[*p & 15];
        }
    }
    static const char tail[] = "?immutable=1";
    if (k + sizeof tail > n)
        return -1;
    memcpy(uri + k, tail, sizeof tail);
    return 0;
}

/* Another program's database in WAL mode: a read-only connection would
 * create its -wal and -shm files beside it and leave them there.  It is
 * looked at as an immutable file instead (no locks, no side files; its
 * last WAL frames unseen, which only the list of tables in the message
 * could miss).  TD_OK if it could be ours after all (then opened as usual),
 * the refusal otherwise. */
static td_status refuse_foreign_wal(const char *path, td_error *err)
{
    char uri[4096 * 3 + 32];
    if (immutable_uri(path, uri, sizeof uri) != 0)
        return td_error_set(err, TD_EIO, "%s: path too long", path);
    td_history *h = open_named(path, uri, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, err);
    if (h == NULL)
        return err != NULL ? err->code : TD_EIO;
    owner who;
    td_status st = whose(h, &who, err);
    td_history_close(h);
    return st;
}

static td_history *open_checked_readonly(const char *path, const file_info *fi, owner *who,
                                        bool *interrupted, td_error *err)
{
    *interrupted = false;
    if (fi->wal && fi->app_id != TD_HISTORY_APPLICATION_ID &&
        refuse_foreign_wal(path, err) != TD_OK)
        return NULL;
    td_history *h = open_handle(path, SQLITE_OPEN_READONLY, err);
    if (h == NULL)
        return NULL;
    td_status s = whose(h, who, err);
    if (s != TD_OK && sqlite3_extended_errcode(h->db) == SQLITE_READONLY_ROLLBACK) {
        /* A hot journal: a read-only connection may not roll it back. */
        *interrupted = true;
        if (fi->app_id == TD_HISTORY_APPLICATION_ID)
            td_error_set(err, TD_EIO,
                         "%s: a write to this database was interrupted (a process was killed "
                         "while writing); the next run that writes to it (diagnose --history) "
                         "rolls the unfinished entry back",
                         path);
        else
            td_error_set(err, TD_EIO,
                         "%s: a write to this database was interrupted, and it carries no "
                         "history application id, so it is left to the program that made it "
                         "(opening it once with that program or the sqlite3 shell rolls the "
                         "write back)",
                         path);
    }
    if (s == TD_OK && (*who == OWNER_OURS || *who == OWNER_OURS_LEGACY))
        s = check_version(h, err);
    if (s != TD_OK) {
        td_history_close(h);
        return NULL;
    }
    return h;
}

td_history *td_history_open_readonly(const char *path, td_error *err)
{
    if (td_history_pg_is_conninfo(path))
        return pg_handle(path, TD_HISTORY_PG_READ, err);
    bool interrupted;
    file_info fi;
    if (probe_file(path, &fi, err) != TD_OK)
        return NULL;
    if (!fi.exists) {
        td_error_set(err, TD_EIO, "%s: no such history (nothing has been written to it yet)",
                     path);
        return NULL;
    }
    if (fi.size == 0) {
        td_error_set(err, TD_EFORMAT,
                     "%s: is empty, not a history (nothing has been written to it yet)", path);
        return NULL;
    }
    owner who;
    td_history *h = open_checked_readonly(path, &fi, &who, &interrupted, err);
    if (h != NULL && who == OWNER_EMPTY) {
        td_error_set(err, TD_EFORMAT,
                     "%s: is an empty SQLite database, not a history (nothing has been "
                     "written to it yet)",
                     path);
        td_history_close(h);
        return NULL;
    }
    return h;
}

td_status td_history_probe(const char *path, td_error *err)
{
    if (td_history_pg_is_conninfo(path)) {
        td_history *h = pg_handle(path, TD_HISTORY_PG_PROBE, err);
        if (h == NULL)
            return err != NULL && err->code != TD_OK ? err->code : TD_EIO;
        td_history_close(h);
        return TD_OK;
    }
    bool interrupted;
    file_info fi;
    td_status s = probe_file(path, &fi, err);
    if (s != TD_OK || !fi.exists || fi.size == 0)
        return s;
    owner who;
    td_history *h = open_checked_readonly(path, &fi, &who, &interrupted, err);
    if (h == NULL && !(interrupted && fi.app_id == TD_HISTORY_APPLICATION_ID))
        return err != NULL && err->code != TD_OK ? err->code : TD_EFORMAT;
    td_history_close(h);
    td_error_clear(err);
    return TD_OK;
}

/* A failed td_history_open: the handle closed and, when this open made
 * the file, the file removed while it is still empty.  SQLite creates it at
 * once and writes it only at the first commit; after a failure there (a
 * full disk, issue 24) a 0-byte "database" would stay and be adopted by the
 * next run.  A history another process wrote meanwhile is not empty and
 * stays. */
static td_history *abandon_open(td_history *h, const char *path, const file_info *fi)
{
    td_history_close(h);
    struct stat sb;
    if (!fi->exists && lstat(path, &sb) == 0 && S_ISREG(sb.st_mode) && sb.st_size == 0)
        unlink(path);
    return NULL;
}

/* Schema version 1 to 2 inside the caller's write transaction: the
 * spectra table added and the version set; the older entries simply have
 * no spectrum. */
static td_status migrate_to_2(td_history *h, td_error *err)
{
    td_status s = exec(h, spectra_sql, "cannot add the spectra table to the history", err);
    if (s == TD_OK)
        s = exec(h, "UPDATE meta SET value='2' WHERE key='schema_version'",
                 "cannot add the spectra table to the history", err);
    if (s == TD_OK)
        h->schema_version = 2;
    return s;
}

td_history *td_history_open(const char *path, td_error *err)
{
    if (td_history_pg_is_conninfo(path))
        return pg_handle(path, TD_HISTORY_PG_WRITE, err);
    bool interrupted;
    file_info fi;
    if (probe_file(path, &fi, err) != TD_OK)
        return NULL;
    /* A database with content is looked at read-only first, so that the
     * database of another program is refused before a read-write
     * connection (and, for WAL databases, its -wal and -shm files) ever
     * touches it. */
    if (fi.exists && fi.size > 0) {
        owner who;
        td_history *ro = open_checked_readonly(path, &fi, &who, &interrupted, err);
        /* An interrupted write to a database that carries our application
         * id is rolled back by the read-write connection below, as SQLite
         * does on any open; the journal of another program's database is
         * left for that program. */
        if (ro == NULL && !(interrupted && fi.app_id == TD_HISTORY_APPLICATION_ID))
            return NULL;
        td_history_close(ro);
    }
    td_history *h =
        open_handle(path, SQLITE_OPEN_READWRITE | (fi.exists ? 0 : SQLITE_OPEN_CREATE), err);
    if (h == NULL)
        return NULL;
    /* Rollback journal with full syncs: each committed entry survives a
     * crash, and the journal also works where WAL's shared memory does not. */
    if (exec(h, "PRAGMA foreign_keys=ON; PRAGMA synchronous=FULL;", "cannot set up the history",
             err) != TD_OK ||
        exec(h, "BEGIN IMMEDIATE", "cannot lock the history", err) != TD_OK)
        return abandon_open(h, path, &fi);
    h->in_tx = true;
    /* Again under the write lock: another process may have created the
     * database, or replaced the file, since the first look. */
    owner who;
    td_status s = whose(h, &who, err);
    if (s == TD_OK && who == OWNER_EMPTY) {
        char sql[128];
        snprintf(sql, sizeof sql, "PRAGMA application_id=%ld;",
                 (long)TD_HISTORY_APPLICATION_ID);
        s = exec(h, sql, "cannot mark the database as a history", err);
        if (s == TD_OK)
            s = exec(h, schema_sql, "cannot create the history tables", err);
        if (s == TD_OK)
            s = exec(h, spectra_sql, "cannot create the history tables", err);
        if (s == TD_OK) {
            snprintf(sql, sizeof sql,
                     "INSERT INTO meta(key, value) VALUES('schema_version', '%d')",
                     TD_HISTORY_SCHEMA_VERSION);
            s = exec(h, sql, "cannot create the history tables", err);
        }
    } else if (s == TD_OK) {
        s = check_version(h, err);
        /* The recording time's source, a column added without a new schema
         * version: older readers ignore it, older entries have none (NULL). */
        if (s == TD_OK && !has_time_source(h))
            s = exec(h, "ALTER TABLE recordings ADD COLUMN time_source TEXT",
                     "cannot add the time source to the history", err);
        /* A history of an earlier turbodiag gets its application id. */
        if (s == TD_OK && who == OWNER_OURS_LEGACY) {
            char sql[64];
            snprintf(sql, sizeof sql, "PRAGMA application_id=%ld;",
                     (long)TD_HISTORY_APPLICATION_ID);
            s = exec(h, sql, "cannot mark the database as a history", err);
        }
        /* Version 1 to 2: the spectra table, in this transaction. */
        if (s == TD_OK && h->schema_version == 1)
            s = migrate_to_2(h, err);
    }
    if (s == TD_OK)
        s = exec(h, "COMMIT", "cannot write the history", err);
    if (s != TD_OK)
        return abandon_open(h, path, &fi);
    h->in_tx = false;
    return h;
}

void td_history_close(td_history *h)
{
    if (h == NULL)
        return;
    td_history_pg_close(h->pg);
    if (h->in_tx)
        td_history_rollback(h);
    sqlite3_close(h->db);
    free(h);
}

/* FNV-1a, 64 bits (offset basis and prime from the FNV reference). */
#define FNV64_OFFSET 0xcbf29ce484222325ull
#define FNV64_PRIME 0x100000001b3ull
#define HASH_CHUNK 65536

td_status td_history_content_id(const char *path, char id[TD_HISTORY_ID_MAX], td_error *err)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return td_error_set(err, TD_EIO, "%s: cannot open: %s", path, strerror(errno));
    unsigned char *buf = malloc(HASH_CHUNK);
    if (buf == NULL) {
        fclose(f);
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    }
    uint64_t hash = FNV64_OFFSET;
    uint64_t size = 0;
    size_t n;
    while ((n = fread(buf, 1, HASH_CHUNK, f)) > 0) {
        for (size_t i = 0; i < n; i++) {
            hash ^= buf[i];
            hash *= FNV64_PRIME;
        }
        size += n;
    }
    int bad = ferror(f);
    free(buf);
    fclose(f);
    if (bad)
        return td_error_set(err, TD_EIO, "%s: read failed", path);
    snprintf(id, TD_HISTORY_ID_MAX, "fnv1a64:%016" PRIx64 ":%" PRIu64, hash, size);
    return TD_OK;
}

td_status td_history_begin(td_history *h, td_error *err)
{
    if (h->pg != NULL)
        return td_history_pg_begin(h->pg, err);
    if (h->in_tx)
        return td_error_set(err, TD_EINTERNAL, "%s: transaction already open", h->path);
    /* IMMEDIATE takes the write lock now, so two appending processes wait
     * for each other here instead of deadlocking on a lock upgrade. */
    td_status st = exec(h, "BEGIN IMMEDIATE", "cannot lock the history", err);
    if (st == TD_OK)
        h->in_tx = true;
    return st;
}

td_status td_history_commit(td_history *h, td_error *err)
{
    if (h->pg != NULL)
        return td_history_pg_commit(h->pg, err);
    if (!h->in_tx)
        return td_error_set(err, TD_EINTERNAL, "%s: no transaction to commit", h->path);
    td_status st = exec(h, "COMMIT", "cannot write the history", err);
    if (st != TD_OK)
        td_history_rollback(h);
    h->in_tx = false;
    return st;
}

void td_history_rollback(td_history *h)
{
    if (h->pg != NULL) {
        td_history_pg_rollback(h->pg);
        return;
    }
    if (h->in_tx)
        sqlite3_exec(h->db, "ROLLBACK", NULL, NULL, NULL);
    h->in_tx = false;
}

/* Bind a double, NULL when not finite (SQLite has no NaN). */
static int bind_real(sqlite3_stmt *s, int i, double v)
{
    return isfinite(v) ? sqlite3_bind_double(s, i, v) : sqlite3_bind_null(s, i);
}

static int bind_text(sqlite3_stmt *s, int i, const char *t)
{
    return sqlite3_bind_text(s, i, t != NULL ? t : "", -1, SQLITE_TRANSIENT);
}

/* The overall verdict as the rules define it: "unknown" when no rule could
 * be evaluated, never a silent "ok". */
static const char *worst_verdict(const td_rules_result *rules)
{
    if (rules == NULL)
        return "";
    return td_rules_level_name(td_rules_overall(rules));
}

/* Run a prepared statement to completion and reset it for reuse. */
static td_status step_done(td_history *h, sqlite3_stmt *s, td_error *err, const char *what)
{
    int rc = sqlite3_step(s);
    sqlite3_reset(s);
    sqlite3_clear_bindings(s);
    return rc == SQLITE_DONE ? TD_OK : db_error(h, err, what);
}

/* The spectra row of an entry (td_history_spectrum_store, as the
 * PostgreSQL backend stores it). */
typedef struct sqlite_spectrum {
    td_history *h;
    sqlite3_int64 id;
} sqlite_spectrum;

static td_status sqlite_spectrum_row(void *ctx, const td_history_spectrum *sp,
                                     const unsigned char *peak, const unsigned char *band,
                                     td_error *err)
{
    const sqlite_spectrum *w = ctx;
    sqlite3_stmt *s = NULL;
    if (sqlite3_prepare_v2(w->h->db,
                           "INSERT INTO spectra(recording_id, spectrum_format, df_hz, decimation, "
                           "lines, analysis_bins, window_name, enbw_bins, averages, shaft_hz, "
                           "peak_rms_db, band_rms_db) "
                           "VALUES(?1,?2,?3,?4,?5,?6,?7,?8,?9,?10,?11,?12)",
                           -1, &s, NULL) != SQLITE_OK)
        return db_error(w->h, err, "prepare spectrum insert");
    sqlite3_bind_int64(s, 1, w->id);
    bind_text(s, 2, TD_HISTORY_SPECTRUM_FORMAT);
    sqlite3_bind_double(s, 3, sp->df_hz);
    sqlite3_bind_int64(s, 4, (sqlite3_int64)sp->decimation);
    sqlite3_bind_int64(s, 5, (sqlite3_int64)sp->lines);
    sqlite3_bind_int64(s, 6, (sqlite3_int64)sp->analysis_bins);
    bind_text(s, 7, sp->window);
    bind_real(s, 8, sp->enbw_bins);
    sqlite3_bind_int64(s, 9, (sqlite3_int64)sp->averages);
    bind_real(s, 10, sp->shaft_hz);
    sqlite3_bind_blob(s, 11, peak, (int)(2 * sp->lines), SQLITE_STATIC);
    sqlite3_bind_blob(s, 12, band, (int)(2 * sp->lines), SQLITE_STATIC);
    td_status st = step_done(w->h, s, err, "insert the spectrum");
    sqlite3_finalize(s);
    return st;
}

/* The rows of an entry into SQLite (td_history_entry_rows). */
typedef struct sqlite_rows {
    td_history *h;
    sqlite3_int64 id;
    sqlite3_stmt *s[3]; /* band, order and verdict inserts */
} sqlite_rows;

static td_status sqlite_band(void *ctx, size_t idx, const char *name, double lo_hz,
                             double hi_hz, double rms_m_s2, double change_db, td_error *err)
{
    sqlite_rows *w = ctx;
    sqlite3_stmt *s = w->s[0];
    sqlite3_bind_int64(s, 1, w->id);
    sqlite3_bind_int64(s, 2, (sqlite3_int64)idx);
    bind_text(s, 3, name);
    bind_real(s, 4, lo_hz);
    bind_real(s, 5, hi_hz);
    bind_real(s, 6, rms_m_s2);
    bind_real(s, 7, change_db);
    return step_done(w->h, s, err, "insert a band level");
}

static td_status sqlite_order(void *ctx, size_t idx, const char *name, double freq_hz,
                              double rms_m_s2, td_error *err)
{
    sqlite_rows *w = ctx;
    sqlite3_stmt *s = w->s[1];
    sqlite3_bind_int64(s, 1, w->id);
    sqlite3_bind_int64(s, 2, (sqlite3_int64)idx);
    bind_text(s, 3, name);
    bind_real(s, 4, freq_hz);
    bind_real(s, 5, rms_m_s2);
    return step_done(w->h, s, err, "insert an order level");
}

static td_status sqlite_verdict(void *ctx, const char *fault, const char *level, int evaluated,
                                const char *explanation, td_error *err)
{
    sqlite_rows *w = ctx;
    sqlite3_stmt *s = w->s[2];
    sqlite3_bind_int64(s, 1, w->id);
    bind_text(s, 2, fault);
    bind_text(s, 3, level);
    sqlite3_bind_int(s, 4, evaluated);
    bind_text(s, 5, explanation);
    return step_done(w->h, s, err, "insert a verdict");
}

td_status td_history_put(td_history *h, const td_history_entry *e, const char *content_id,
                         bool *replaced, td_error *err)
{
    if (!h->in_tx && h->pg == NULL)
        return td_error_set(err, TD_EINTERNAL, "%s: put outside a transaction", h->path);
    if (e->result == NULL || e->path == NULL)
        return td_error_set(err, TD_EINVAL, "%s: history entry without a result", h->path);
    const td_analysis_result *r = e->result;
    char abspath[PATH_MAX];
    const char *path = realpath(e->path, abspath) != NULL ? abspath : e->path;
    if (h->pg != NULL)
        return td_history_pg_put(h->pg, e, path, content_id, replaced, err);
    sqlite3_stmt *s = NULL;
    td_status st = TD_OK;

    if (sqlite3_prepare_v2(h->db, "DELETE FROM recordings WHERE content_id=?1 AND path=?2", -1,
                           &s, NULL) != SQLITE_OK)
        return db_error(h, err, "prepare delete");
    bind_text(s, 1, content_id);
    bind_text(s, 2, path);
    st = step_done(h, s, err, "delete the earlier entry");
    sqlite3_finalize(s);
    if (st != TD_OK)
        return st;
    if (replaced != NULL)
        *replaced = sqlite3_changes(h->db) > 0;

    if (sqlite3_prepare_v2(h->db,
                           "INSERT INTO recordings(path, content_id, machine, sensor, "
                           "recorded_at_s, analysed_at_s, sample_rate_hz, duration_s, shaft_hz, "
                           "overall_rms_m_s2, velocity_rms_m_s, velocity_zone, verdict, "
                           "time_source) "
                           "VALUES(?1,?2,?3,?4,?5,?6,?7,?8,?9,?10,?11,?12,?13,?14)",
                           -1, &s, NULL) != SQLITE_OK)
        return db_error(h, err, "prepare insert");
    bind_text(s, 1, path);
    bind_text(s, 2, content_id);
    bind_text(s, 3, e->machine);
    bind_text(s, 4, e->sensor);
    sqlite3_bind_double(s, 5, e->recorded_t_s);
    sqlite3_bind_double(s, 6, (double)time(NULL));
    bind_real(s, 7, r->sample_rate_hz);
    bind_real(s, 8, r->duration_s);
    bind_real(s, 9, r->shaft_hz);
    bind_real(s, 10, r->overall_rms_m_s2);
    bind_real(s, 11, r->velocity_rms_m_s);
    if (e->velocity_zone != NULL)
        bind_text(s, 12, td_severity_zone_name(e->velocity_zone->zone));
    else
        sqlite3_bind_null(s, 12);
    bind_text(s, 13, worst_verdict(e->rules));
    if (e->time_source != NULL)
        bind_text(s, 14, e->time_source);
    else
        sqlite3_bind_null(s, 14);
    st = step_done(h, s, err, "insert the recording");
    sqlite3_finalize(s);
    if (st != TD_OK)
        return st;
    sqlite3_int64 id = sqlite3_last_insert_rowid(h->db);
    sqlite_spectrum spw = {.h = h, .id = id};
    if ((st = td_history_spectrum_store(r, sqlite_spectrum_row, &spw, err)) != TD_OK)
        return st;

    /* The band, order and verdict rows, as both backends store them. */
    sqlite_rows rows = {.h = h, .id = id};
    static const char *const sql[3] = {
        "INSERT INTO band_levels(recording_id, idx, name, lo_hz, hi_hz, rms_m_s2, change_db) "
        "VALUES(?1,?2,?3,?4,?5,?6,?7)",
        "INSERT INTO order_levels(recording_id, idx, name, freq_hz, rms_m_s2) "
        "VALUES(?1,?2,?3,?4,?5)",
        "INSERT INTO verdicts(recording_id, fault, level, evaluated, explanation) "
        "VALUES(?1,?2,?3,?4,?5)"};
    for (int k = 0; k < 3 && st == TD_OK; k++)
        if (sqlite3_prepare_v2(h->db, sql[k], -1, &rows.s[k], NULL) != SQLITE_OK)
            st = db_error(h, err, "prepare an insert");
    if (st == TD_OK) {
        const td_history_row_sink sink = {
            .ctx = &rows, .band = sqlite_band, .order = sqlite_order, .verdict = sqlite_verdict};
        st = td_history_entry_rows(e, &sink, err);
    }
    for (int k = 0; k < 3; k++)
        sqlite3_finalize(rows.s[k]);
    return st;
}

td_status td_history_append(td_history *h, const td_history_entry *e, bool *replaced,
                            td_error *err)
{
    char id[TD_HISTORY_ID_MAX];
    td_status st = td_history_content_id(e->path, id, err);
    if (st != TD_OK)
        return st;
    if ((st = td_history_begin(h, err)) != TD_OK)
        return st;
    if ((st = td_history_put(h, e, id, replaced, err)) != TD_OK) {
        td_history_rollback(h);
        return st;
    }
    return td_history_commit(h, err);
}

/* A single integer from a query. */
static td_status query_count(td_history *h, const char *sql, sqlite3_int64 *n, td_error *err)
{
    sqlite3_stmt *s = NULL;
    if (sqlite3_prepare_v2(h->db, sql, -1, &s, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the history");
    td_status st = TD_OK;
    if (sqlite3_step(s) == SQLITE_ROW)
        *n = sqlite3_column_int64(s, 0);
    else
        st = db_error(h, err, "cannot read the history");
    sqlite3_finalize(s);
    return st;
}

td_status td_history_count(td_history *h, size_t *n, td_error *err)
{
    if (h->pg != NULL)
        return td_history_pg_count(h->pg, n, err);
    sqlite3_int64 c = 0;
    td_status st = query_count(h, "SELECT count(*) FROM recordings", &c, err);
    *n = (size_t)c;
    return st;
}

td_status td_history_check(td_history *h, td_error *err)
{
    if (h->pg != NULL)
        return td_history_pg_check(h->pg, err);
    sqlite3_stmt *s = NULL;
    if (sqlite3_prepare_v2(h->db, "PRAGMA integrity_check", -1, &s, NULL) != SQLITE_OK)
        return db_error(h, err, "integrity_check");
    td_status st = TD_OK;
    if (sqlite3_step(s) != SQLITE_ROW ||
        strcmp((const char *)sqlite3_column_text(s, 0), "ok") != 0)
        st = td_error_set(err, TD_EFORMAT, "%s: integrity check failed: %s", h->path,
                          sqlite3_column_text(s, 0) ? (const char *)sqlite3_column_text(s, 0)
                                                    : sqlite3_errmsg(h->db));
    sqlite3_finalize(s);
    if (st != TD_OK)
        return st;
    sqlite3_int64 n = 0;
    if ((st = query_count(h, "SELECT count(*) FROM pragma_foreign_key_check", &n, err)) != TD_OK)
        return st;
    if (n != 0)
        return td_error_set(err, TD_EFORMAT, "%s: %lld rows refer to missing recordings",
                            h->path, (long long)n);
    /* An entry is written whole: a recording with a verdict has the rows of
     * the rules that apply to it (how many depends on the machine: four
     * spectrum rules, more with detectors), one without has none. */
    if ((st = query_count(h, TD_HISTORY_SQL_INCOMPLETE_VERDICTS, &n, err)) != TD_OK)
        return st;
    if (n != 0)
        return td_error_set(err, TD_EFORMAT, "%s: %lld recordings with incomplete verdicts",
                            h->path, (long long)n);
    return TD_OK;
}

/* ---- trend ------------------------------------------------------------- */

static void copy_col(char *dst, size_t n, sqlite3_stmt *s, int col)
{
    const unsigned char *t = sqlite3_column_text(s, col);
    snprintf(dst, n, "%s", t != NULL ? (const char *)t : "");
}

void td_history_trend_free(td_history_trend *t)
{
    if (t == NULL)
        return;
    for (size_t i = 0; i < t->nseries; i++) {
        free(t->series[i].t_s);
        free(t->series[i].rms_m_s2);
        free(t->series[i].record);
        free(t->series[i].freq_hz);
    }
    free(t->series);
    free(t->records);
    free(t);
}

/* Least-squares slope of 20 log10(rms) against time, and last - first. */
static void series_drift(td_history_series *s)
{
    double st = 0, sy = 0, stt = 0, sty = 0, first = NAN, last = NAN;
    size_t n = 0;
    for (size_t i = 0; i < s->n; i++) {
        double v = s->rms_m_s2[i];
        if (!(isfinite(v) && v > 0.0))
            continue;
        double y = 20.0 * log10(v), t = s->t_s[i] - s->t_s[0];
        if (n == 0)
            first = y;
        last = y;
        st += t;
        sy += y;
        stt += t * t;
        sty += t * y;
        n++;
    }
    s->change_db = (n >= 1) ? last - first : NAN;
    double den = (double)n * stt - st * st;
    /* Distinct times make den > 0; a relative guard rejects round-off. */
    s->have_drift = n >= 2 && den > 1e-12 * (double)n * stt;
    s->drift_db_per_month =
        s->have_drift ? ((double)n * sty - st * sy) / den * TD_HISTORY_MONTH_S : NAN;
}

/* Recordings by database id, so that each level of a series names its
 * recording (an index into t->records) by binary search. */
typedef struct rec_key {
    long long id;
    size_t idx;
} rec_key;

static int cmp_rec_key(const void *a, const void *b)
{
    long long x = ((const rec_key *)a)->id, y = ((const rec_key *)b)->id;
    return (x > y) - (x < y);
}

/* The index in t->records of recording id, or SIZE_MAX. */
static size_t record_index(const rec_key *keys, size_t n, long long id)
{
    rec_key k = {.id = id, .idx = SIZE_MAX};
    const rec_key *f = bsearch(&k, keys, n, sizeof *keys, cmp_rec_key);
    return f != NULL ? f->idx : SIZE_MAX;
}

/* ---- a trend from query rows, for both backends (history_impl.h) ------ */

void td_history_build_init(td_history_build *b, td_history_trend *t, const char *who)
{
    memset(b, 0, sizeof *b);
    b->t = t;
    b->who = who;
}

void td_history_build_free(td_history_build *b)
{
    free(b->keys);
    free(b->first_idx);
    b->keys = NULL;
    b->first_idx = NULL;
}

td_status td_history_build_record(td_history_build *b, td_history_record **rec, td_error *err)
{
    td_history_trend *t = b->t;
    if (t->nrecords == b->cap_records) {
        size_t cap = b->cap_records ? 2 * b->cap_records : 16;
        td_history_record *g = realloc(t->records, cap * sizeof *g);
        if (g == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", b->who);
        t->records = g;
        b->cap_records = cap;
    }
    *rec = &t->records[t->nrecords++];
    memset(*rec, 0, sizeof **rec);
    return TD_OK;
}

td_status td_history_build_index(td_history_build *b, td_error *err)
{
    td_history_trend *t = b->t;
    rec_key *keys = malloc((t->nrecords ? t->nrecords : 1) * sizeof *keys);
    if (keys == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", b->who);
    for (size_t i = 0; i < t->nrecords; i++)
        keys[i] = (rec_key){.id = t->records[i].id, .idx = i};
    qsort(keys, t->nrecords, sizeof *keys, cmp_rec_key);
    b->keys = keys;
    b->start = t->nseries;
    return TD_OK;
}

td_status td_history_build_level(td_history_build *b, bool orders, const char *m,
                                 const char *sn, const char *name, double t_s, double rms_m_s2,
                                 long long recording_id, size_t idx, td_error *err)
{
    td_history_trend *t = b->t;
    td_history_series *cur = b->cur;
    if (cur == NULL || strcmp(cur->machine, m) != 0 || strcmp(cur->sensor, sn) != 0 ||
        strcmp(cur->name, name) != 0) {
        td_history_series *grown = realloc(t->series, (t->nseries + 1) * sizeof *t->series);
        if (grown == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", b->who);
        t->series = grown;
        size_t *gi = realloc(b->first_idx, (t->nseries + 1 - b->start) * sizeof *gi);
        if (gi == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", b->who);
        b->first_idx = gi;
        b->first_idx[t->nseries - b->start] = SIZE_MAX;
        cur = b->cur = &t->series[t->nseries++];
        memset(cur, 0, sizeof *cur);
        snprintf(cur->machine, sizeof cur->machine, "%s", m);
        snprintf(cur->sensor, sizeof cur->sensor, "%s", sn);
        snprintf(cur->name, sizeof cur->name, "%s", name);
        cur->is_order = orders;
        b->cap_pts = 0;
    }
    if (cur->n == b->cap_pts) {
        size_t cap = b->cap_pts ? 2 * b->cap_pts : 16;
        double *nt = realloc(cur->t_s, cap * sizeof *nt);
        if (nt != NULL)
            cur->t_s = nt;
        double *nr = realloc(cur->rms_m_s2, cap * sizeof *nr);
        if (nr != NULL)
            cur->rms_m_s2 = nr;
        size_t *ni = realloc(cur->record, cap * sizeof *ni);
        if (ni != NULL)
            cur->record = ni;
        if (nt == NULL || nr == NULL || ni == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", b->who);
        b->cap_pts = cap;
    }
    cur->t_s[cur->n] = t_s;
    cur->rms_m_s2[cur->n] = rms_m_s2;
    cur->record[cur->n] = record_index(b->keys, t->nrecords, recording_id);
    cur->n++;
    size_t *fi = &b->first_idx[t->nseries - 1 - b->start];
    if (idx < *fi)
        *fi = idx;
    return TD_OK;
}

void td_history_build_series_end(td_history_build *b)
{
    td_history_trend *t = b->t;
    size_t start = b->start, *first_idx = b->first_idx;
    /* Series in the recordings' band (order) order within each sensor:
     * insertion sort, the number of series is small. */
    for (size_t i = start + 1; i < t->nseries; i++) {
        td_history_series tmp = t->series[i];
        size_t tmp_idx = first_idx[i - start];
        size_t j = i;
        while (j > start) {
            const td_history_series *p = &t->series[j - 1];
            int c = strcmp(p->machine, tmp.machine);
            if (c == 0)
                c = strcmp(p->sensor, tmp.sensor);
            if (c < 0 || (c == 0 && first_idx[j - 1 - start] <= tmp_idx))
                break;
            t->series[j] = t->series[j - 1];
            first_idx[j - start] = first_idx[j - 1 - start];
            j--;
        }
        t->series[j] = tmp;
        first_idx[j - start] = tmp_idx;
    }
    for (size_t i = start; i < t->nseries; i++)
        series_drift(&t->series[i]);
    free(b->first_idx);
    b->first_idx = NULL;
    b->cur = NULL;
    b->start = t->nseries;
}

static td_status read_series(td_history *h, td_history_build *b, bool orders,
                             const char *machine, const char *sensor, td_error *err)
{
    char sql[768];
    snprintf(sql, sizeof sql,
             "SELECT r.machine, r.sensor, l.name, r.recorded_at_s, l.rms_m_s2, l.idx, r.id "
             "FROM %s l JOIN recordings r ON r.id = l.recording_id "
             "WHERE (?1 = '' OR r.machine = ?1) AND (?2 = '' OR r.sensor = ?2) "
             "ORDER BY r.machine, r.sensor, l.name, r.recorded_at_s, r.id",
             orders ? "order_levels" : "band_levels");
    sqlite3_stmt *s = NULL;
    if (sqlite3_prepare_v2(h->db, sql, -1, &s, NULL) != SQLITE_OK)
        return db_error(h, err, "prepare trend query");
    bind_text(s, 1, machine);
    bind_text(s, 2, sensor);
    td_status st = TD_OK;
    int rc;
    while ((rc = sqlite3_step(s)) == SQLITE_ROW && st == TD_OK) {
        char m[TD_HISTORY_TEXT_MAX], sn[TD_HISTORY_TEXT_MAX], name[TD_RULES_NAME_MAX];
        copy_col(m, sizeof m, s, 0);
        copy_col(sn, sizeof sn, s, 1);
        copy_col(name, sizeof name, s, 2);
        double rms =
            sqlite3_column_type(s, 4) == SQLITE_NULL ? NAN : sqlite3_column_double(s, 4);
        st = td_history_build_level(b, orders, m, sn, name, sqlite3_column_double(s, 3), rms,
                                    (long long)sqlite3_column_int64(s, 6),
                                    (size_t)sqlite3_column_int64(s, 5), err);
    }
    if (st == TD_OK && rc != SQLITE_DONE)
        st = db_error(h, err, "trend query");
    sqlite3_finalize(s);
    if (st == TD_OK)
        td_history_build_series_end(b);
    return st;
}

td_status td_history_trend_query(td_history *h, const char *machine, const char *sensor,
                                 td_history_trend **out, td_error *err)
{
    *out = NULL;
    td_history_trend *t = calloc(1, sizeof *t);
    if (t == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", h->path);
    if (machine == NULL)
        machine = "";
    if (sensor == NULL)
        sensor = "";
    if (h->pg != NULL) {
        td_status pst = td_history_pg_trend(h->pg, machine, sensor, t, err);
        if (pst != TD_OK) {
            td_history_trend_free(t);
            return pst;
        }
        *out = t;
        return TD_OK;
    }
    sqlite3_stmt *s = NULL;
    td_history_build b;
    td_history_build_init(&b, t, h->path);
    td_status st = TD_OK;
    /* One read transaction, so that the records and levels are of the same
     * state of a database that another process may be appending to. */
    if ((st = exec(h, "BEGIN", "cannot read the history", err)) != TD_OK) {
        free(t);
        return st;
    }
    char rsql[512];
    snprintf(rsql, sizeof rsql,
             "SELECT path, machine, sensor, recorded_at_s, verdict, %s, id FROM recordings "
             "WHERE (?1 = '' OR machine = ?1) AND (?2 = '' OR sensor = ?2) "
             "ORDER BY recorded_at_s, id",
             has_time_source(h) ? "time_source" : "NULL");
    if (sqlite3_prepare_v2(h->db, rsql, -1, &s, NULL) != SQLITE_OK) {
        st = db_error(h, err, "prepare record query");
        goto done;
    }
    bind_text(s, 1, machine);
    bind_text(s, 2, sensor);
    int rc;
    while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
        td_history_record *r = NULL;
        if ((st = td_history_build_record(&b, &r, err)) != TD_OK)
            goto done;
        copy_col(r->path, sizeof r->path, s, 0);
        copy_col(r->machine, sizeof r->machine, s, 1);
        copy_col(r->sensor, sizeof r->sensor, s, 2);
        r->recorded_t_s = sqlite3_column_double(s, 3);
        copy_col(r->verdict, sizeof r->verdict, s, 4);
        copy_col(r->time_source, sizeof r->time_source, s, 5);
        r->id = (long long)sqlite3_column_int64(s, 6);
    }
    if (rc != SQLITE_DONE) {
        st = db_error(h, err, "record query");
        goto done;
    }
    if ((st = td_history_build_index(&b, err)) != TD_OK)
        goto done;
    if ((st = read_series(h, &b, false, machine, sensor, err)) == TD_OK)
        st = read_series(h, &b, true, machine, sensor, err);
done:
    td_history_build_free(&b);
    sqlite3_finalize(s);
    sqlite3_exec(h->db, "COMMIT", NULL, NULL, NULL);
    if (st != TD_OK) {
        td_history_trend_free(t);
        return st;
    }
    *out = t;
    return TD_OK;
}

/* ---- for both backends (history_impl.h) ------------------------------- */

td_status td_history_version_is_ours(const char *who, const char *version, int *number,
                                     td_error *err)
{
    char want[32];
    snprintf(want, sizeof want, "%d", TD_HISTORY_SCHEMA_VERSION);
    /* Version 1 (no spectra) is read as it is and migrated by a writer. */
    if (strcmp(version, want) == 0)
        *number = TD_HISTORY_SCHEMA_VERSION;
    else if (strcmp(version, "1") == 0)
        *number = 1;
    else
        return td_error_set(err, TD_EFORMAT,
                            "%s: history schema version %s, this turbodiag reads versions 1 to %s",
                            who, version[0] ? version : "(none)", want);
    return TD_OK;
}

void td_history_list_name(char *names, size_t cap, size_t *used, const char *name)
{
    if (*used + 8 >= cap)
        return;
    int w = snprintf(names + *used, cap - *used, "%s%s", *used ? ", " : "", name);
    *used = w < 0 ? *used : *used + (size_t)w;
    if (*used >= cap) {
        *used = cap - 1;
        memcpy(names + cap - 4, "...", 4);
    }
}

const char *td_history_entry_verdict(const td_history_entry *e)
{
    return worst_verdict(e->rules);
}

td_status td_history_entry_rows(const td_history_entry *e, const td_history_row_sink *k,
                                td_error *err)
{
    const td_analysis_result *r = e->result;
    td_status st = TD_OK;
    for (size_t i = 0; i < r->nbands && st == TD_OK; i++) {
        double change = NAN;
        if (e->rules != NULL && e->rules->have_baseline && i < e->rules->nbands &&
            e->rules->bands[i].available)
            change = e->rules->bands[i].change_db;
        st = k->band(k->ctx, i, r->bands[i].name, r->bands[i].lo_hz, r->bands[i].hi_hz,
                     r->bands[i].rms_m_s2, change, err);
    }
    const td_rules_orders *o = &r->features.orders;
    size_t idx = 0;
    for (size_t j = 0; j < o->nharmonics && st == TD_OK; j++, idx++) {
        char name[16];
        snprintf(name, sizeof name, "%zuX", j + 1);
        st = k->order(k->ctx, idx, name, (double)(j + 1) * o->shaft_hz,
                      o->harmonic_rms_m_s2[j], err);
    }
    for (int d = -1; d <= 1 && st == TD_OK && o->mesh_available; d++, idx++) {
        char name[16];
        long ord = (long)o->mesh_teeth + d;
        snprintf(name, sizeof name, "%ldX", ord);
        st = k->order(k->ctx, idx, name, (double)ord * o->shaft_hz, o->mesh_rms_m_s2[d + 1],
                      err);
    }
    for (int f = 0; e->rules != NULL && f < TD_RULES_FAULT_COUNT && st == TD_OK; f++) {
        const td_rules_flag *fl = &e->rules->flags[f];
        if (!fl->applies)
            continue;
        st = k->verdict(k->ctx, td_rules_fault_name(fl->fault),
                        fl->evaluated ? td_rules_level_name(fl->level) : "not_evaluated",
                        fl->evaluated ? 1 : 0, fl->explanation, err);
    }
    return st;
}

/* Backed by the UNIQUE(content_id, path) index, whose first column is the
 * content id: one index lookup, whatever the size of the history. */
td_status td_history_has_content(td_history *h, const char *content_id, bool *known,
                                 td_error *err)
{
    *known = false;
    if (h->pg != NULL)
        return td_history_pg_has_content(h->pg, content_id, known, err);
    sqlite3_stmt *s = NULL;
    if (sqlite3_prepare_v2(h->db, "SELECT 1 FROM recordings WHERE content_id=?1 LIMIT 1", -1,
                           &s, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the history");
    bind_text(s, 1, content_id);
    int rc = sqlite3_step(s);
    *known = rc == SQLITE_ROW;
    sqlite3_finalize(s);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? TD_OK
                                                 : db_error(h, err, "cannot read the history");
}

/* ---- the verdict before a recording's (alarms) -------------------------- */

td_status td_history_last_id(td_history *h, long long *id, td_error *err)
{
    if (h->pg != NULL)
        return td_history_pg_last_id(h->pg, id, err);
    sqlite3_int64 n = 0;
    td_status st = query_count(h, "SELECT coalesce(max(id), 0) FROM recordings", &n, err);
    *id = (long long)n;
    return st;
}

/* The recording columns of the row s is on (id, path, content_id,
 * recorded_at_s, time_source, verdict) and its verdict rows. */
static td_status read_levels(td_history *h, sqlite3_stmt *s, td_history_levels *out,
                             td_error *err)
{
    memset(out, 0, sizeof *out);
    out->found = true;
    out->id = (long long)sqlite3_column_int64(s, 0);
    copy_col(out->path, sizeof out->path, s, 1);
    copy_col(out->content_id, sizeof out->content_id, s, 2);
    out->recorded_t_s = sqlite3_column_double(s, 3);
    copy_col(out->time_source, sizeof out->time_source, s, 4);
    copy_col(out->verdict, sizeof out->verdict, s, 5);
    sqlite3_stmt *v = NULL;
    if (sqlite3_prepare_v2(h->db,
                           "SELECT fault, level FROM verdicts WHERE recording_id=?1 "
                           "ORDER BY fault",
                           -1, &v, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the history");
    sqlite3_bind_int64(v, 1, (sqlite3_int64)out->id);
    int rc;
    while ((rc = sqlite3_step(v)) == SQLITE_ROW && out->nfaults < TD_RULES_FAULT_COUNT) {
        copy_col(out->fault[out->nfaults], sizeof out->fault[0], v, 0);
        copy_col(out->level[out->nfaults], sizeof out->level[0], v, 1);
        out->nfaults++;
    }
    td_status st = rc == SQLITE_ROW || rc == SQLITE_DONE ? TD_OK
                                                         : db_error(h, err, "cannot read the history");
    sqlite3_finalize(v);
    return st;
}

/* Run a query of one recording row (the columns of read_levels) bound by
 * the caller; found false when it gives none. */
static td_status levels_query(td_history *h, sqlite3_stmt *s, td_history_levels *out,
                              td_error *err)
{
    memset(out, 0, sizeof *out);
    int rc = sqlite3_step(s);
    if (rc == SQLITE_ROW)
        return read_levels(h, s, out, err);
    return rc == SQLITE_DONE ? TD_OK : db_error(h, err, "cannot read the history");
}

td_status td_history_previous_levels(td_history *h, const char *machine, const char *sensor,
                                     const char *path, const char *content_id,
                                     long long before_id, td_history_levels *self,
                                     td_history_levels *prev, td_error *err)
{
    char abspath[PATH_MAX];
    const char *p = realpath(path, abspath) != NULL ? abspath : path;
    if (h->pg != NULL)
        return td_history_pg_previous_levels(h->pg, machine, sensor, p, content_id, before_id,
                                             self, prev, err);
    sqlite3_stmt *s = NULL;
    td_status st = TD_OK;
    if (self != NULL) {
        if (sqlite3_prepare_v2(h->db,
                               "SELECT id, path, content_id, recorded_at_s, time_source, verdict "
                               "FROM recordings WHERE content_id=?1 AND path=?2",
                               -1, &s, NULL) != SQLITE_OK)
            return db_error(h, err, "cannot read the history");
        bind_text(s, 1, content_id);
        bind_text(s, 2, p);
        st = levels_query(h, s, self, err);
        sqlite3_finalize(s);
        if (st != TD_OK)
            return st;
    }
    if (sqlite3_prepare_v2(h->db,
                           "SELECT id, path, content_id, recorded_at_s, time_source, verdict "
                           "FROM recordings WHERE machine=?1 AND sensor=?2 AND id<=?3 "
                           "AND NOT (content_id=?4 AND path=?5) "
                           "ORDER BY recorded_at_s DESC, id DESC LIMIT 1",
                           -1, &s, NULL) != SQLITE_OK)
        return db_error(h, err, "cannot read the history");
    bind_text(s, 1, machine);
    bind_text(s, 2, sensor);
    sqlite3_bind_int64(s, 3, (sqlite3_int64)before_id);
    bind_text(s, 4, content_id);
    bind_text(s, 5, p);
    st = levels_query(h, s, prev, err);
    sqlite3_finalize(s);
    return st;
}

/* ---- spectra (schema version 2, issue 25) -------------------------------- */

void td_history_spectra_free(td_history_spectra *sp)
{
    if (sp == NULL)
        return;
    for (size_t i = 0; i < sp->n; i++)
        td_history_spectrum_clear(&sp->s[i]);
    free(sp->s);
    free(sp);
}

/* One row of the spectra query into s: the columns as put_spectrum()
 * wrote them, checked and decoded by td_history_spectrum_from_row (as the
 * PostgreSQL backend's). */
static td_status read_spectrum_row(td_history *h, sqlite3_stmt *q, td_history_spectrum *s,
                                   td_error *err)
{
    s->recording_id = (long long)sqlite3_column_int64(q, 0);
    copy_col(s->path, sizeof s->path, q, 1);
    copy_col(s->machine, sizeof s->machine, q, 2);
    copy_col(s->sensor, sizeof s->sensor, q, 3);
    s->recorded_t_s = sqlite3_column_double(q, 4);
    const td_history_spectrum_row row = {
        .format = (const char *)sqlite3_column_text(q, 5),
        .df_hz = sqlite3_column_double(q, 6),
        .decimation = (long long)sqlite3_column_int64(q, 7),
        .lines = (long long)sqlite3_column_int64(q, 8),
        .analysis_bins = (long long)sqlite3_column_int64(q, 9),
        .window = (const char *)sqlite3_column_text(q, 10),
        .enbw_bins =
            sqlite3_column_type(q, 11) == SQLITE_NULL ? NAN : sqlite3_column_double(q, 11),
        .averages = (long long)sqlite3_column_int64(q, 12),
        .shaft_hz =
            sqlite3_column_type(q, 13) == SQLITE_NULL ? NAN : sqlite3_column_double(q, 13),
        .peak = sqlite3_column_blob(q, 14),
        .peak_bytes = (size_t)sqlite3_column_bytes(q, 14),
        .band = sqlite3_column_blob(q, 15),
        .band_bytes = (size_t)sqlite3_column_bytes(q, 15)};
    return td_history_spectrum_from_row(h->path, &row, s, err);
}

/* The spectra of an SQLite history into sp (td_history_spectra_query). */
static td_status sqlite_spectra_query(td_history *h, const char *machine, const char *sensor,
                                      td_history_spectra *sp, td_error *err)
{
    /* A version-1 history opened read-only has no spectra table. */
    if (h->schema_version == 1)
        return TD_OK;
    sqlite3_stmt *q = NULL;
    if (sqlite3_prepare_v2(h->db,
                           TD_HISTORY_SQL_SPECTRA_SELECT
                           "WHERE (?1 = '' OR r.machine = ?1) AND (?2 = '' OR "
                           "r.sensor = ?2) ORDER BY r.machine, r.sensor, r.recorded_at_s, r.id",
                           -1, &q, NULL) != SQLITE_OK)
        return db_error(h, err, "prepare spectra query");
    bind_text(q, 1, machine != NULL ? machine : "");
    bind_text(q, 2, sensor != NULL ? sensor : "");
    size_t cap = 0;
    td_status st = TD_OK;
    int rc;
    while (st == TD_OK && (rc = sqlite3_step(q)) == SQLITE_ROW) {
        td_history_spectrum *s = td_history_spectra_push(sp, &cap, h->path, err);
        st = s != NULL ? read_spectrum_row(h, q, s, err) : TD_ENOMEM;
    }
    if (st == TD_OK && rc != SQLITE_DONE)
        st = db_error(h, err, "spectra query");
    sqlite3_finalize(q);
    return st;
}

td_status td_history_spectra_query(td_history *h, const char *machine, const char *sensor,
                                   td_history_spectra **out, td_error *err)
{
    *out = NULL;
    td_history_spectra *sp = calloc(1, sizeof *sp);
    if (sp == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", h->path);
    td_status st = h->pg != NULL ? td_history_pg_spectra_query(h->pg, machine, sensor, sp, err)
                                 : sqlite_spectra_query(h, machine, sensor, sp, err);
    if (st != TD_OK) {
        td_history_spectra_free(sp);
        return st;
    }
    *out = sp;
    return TD_OK;
}

/* The half-width of the band a spectrum-trend level is taken over: the
 * window's main lobe (where a tone's power lies), and for an order at
 * least TD_HISTORY_AT_ORDER_FRACTION of its frequency. */
static double at_half_width_hz(const td_history_spectrum *s, const td_history_at *at,
                               double f_hz)
{
    td_spectrum_window w = TD_WINDOW_HANN;
    td_error e;
    if (td_spectrum_window_from_name(s->window, &w, &e) != TD_OK)
        w = TD_WINDOW_FLATTOP; /* the widest lobe of the windows known */
    double lobe = td_spectrum_window_mainlobe_halfwidth_bins(w) * s->df_hz;
    return at->is_order ? fmax(lobe, TD_HISTORY_AT_ORDER_FRACTION * f_hz) : lobe;
}

td_status td_history_spectrum_trend(const td_history_spectra *sp, const td_history_at *at,
                                    size_t nat, td_history_trend *t, td_error *err)
{
    rec_key *keys = malloc((t->nrecords ? t->nrecords : 1) * sizeof *keys);
    if (keys == NULL)
        return td_error_set(err, TD_ENOMEM, "out of memory");
    for (size_t i = 0; i < t->nrecords; i++)
        keys[i] = (rec_key){.id = t->records[i].id, .idx = i};
    qsort(keys, t->nrecords, sizeof *keys, cmp_rec_key);
    td_status st = TD_OK;
    /* The spectra come by machine and sensor: one run of them per sensor. */
    for (size_t a = 0; a < sp->n && st == TD_OK;) {
        size_t b = td_history_spectra_sensor_end(sp, a);
        for (size_t k = 0; k < nat && st == TD_OK; k++) {
            td_history_series *grown = realloc(t->series, (t->nseries + 1) * sizeof *grown);
            if (grown == NULL) {
                st = td_error_set(err, TD_ENOMEM, "out of memory");
                break;
            }
            t->series = grown;
            td_history_series *s = &t->series[t->nseries];
            memset(s, 0, sizeof *s);
            memcpy(s->machine, sp->s[a].machine, sizeof s->machine);
            memcpy(s->sensor, sp->s[a].sensor, sizeof s->sensor);
            snprintf(s->name, sizeof s->name, "%s", at[k].name);
            s->is_order = at[k].is_order;
            s->from_spectrum = true;
            s->at_order = at[k].is_order ? at[k].value : NAN;
            s->at_hz = at[k].is_order ? NAN : at[k].value;
            size_t n = b - a;
            s->t_s = malloc(n * sizeof *s->t_s);
            s->rms_m_s2 = malloc(n * sizeof *s->rms_m_s2);
            s->record = malloc(n * sizeof *s->record);
            s->freq_hz = malloc(n * sizeof *s->freq_hz);
            t->nseries++; /* counted now, so that td_history_trend_free frees it */
            if (s->t_s == NULL || s->rms_m_s2 == NULL || s->record == NULL ||
                s->freq_hz == NULL) {
                st = td_error_set(err, TD_ENOMEM, "out of memory");
                break;
            }
            for (size_t i = 0; i < n; i++) {
                const td_history_spectrum *x = &sp->s[a + i];
                double f = at[k].is_order ? at[k].value * x->shaft_hz : at[k].value;
                bool ok = isfinite(f) && f > 0.0;
                s->t_s[i] = x->recorded_t_s;
                s->freq_hz[i] = ok ? f : NAN;
                s->rms_m_s2[i] =
                    ok ? td_history_spectrum_band_rms(x, f, at_half_width_hz(x, &at[k], f)) : NAN;
                s->record[i] = record_index(keys, t->nrecords, x->recording_id);
            }
            s->n = n;
            series_drift(s);
        }
        a = b;
    }
    free(keys);
    return st;
}
