/* Condition history on a PostgreSQL server (see history.h and
 * history_impl.h).  libpq is used only here.
 *
 * Design: the public td_history_* functions stay in history.c, which hands
 * a PostgreSQL handle to the td_history_pg_* functions of this file; what
 * the two backends must do alike is written once in history.c (the rows of
 * an entry, td_history_entry_rows; the trend from the rows of two queries,
 * td_history_build_*), so that the same entries give the same trend, and
 * only the SQL and the connection are here.  A thin SQL driver under one
 * shared set of statements was the other choice; the two dialects differ
 * where it matters (SQLite's PRAGMAs, application id, journal and busy
 * timeout against PostgreSQL's catalog, advisory locks and identity
 * columns), so such a driver would hide two code paths behind one name.
 *
 * Schema: the same tables and columns as the SQLite history (meta,
 * recordings, band_levels, order_levels, verdicts and, from schema version
 * 2, spectra), REAL as DOUBLE PRECISION, BLOB as BYTEA (written as binary
 * parameters, read as text and unescaped: the rest of the row is text,
 * and PQunescapeBytea gives the length that is checked against the
 * lines), the id an identity column, in the connection's current schema
 * (search_path; options=-csearch_path=NAME in the connection string puts a
 * history in a schema of its own).  meta holds the schema version and
 * application_id 0x54444849, which marks the tables as a history as the
 * header field does an SQLite file.
 *
 * Many writers at once: an entry is one READ COMMITTED transaction that
 * first takes a transaction-level advisory lock on the hash of its (path,
 * content id), then deletes the earlier entry of that recording and inserts
 * the new one.  Two writers of the same recording take turns at the lock;
 * the second's DELETE runs after the first has committed and (READ
 * COMMITTED: each statement sees what was committed before it began)
 * removes that entry, so the replace is atomic and nothing is duplicated.
 * Writers of different recordings never wait for each other, and a
 * transaction that holds one lock cannot deadlock.  UNIQUE(content_id,
 * path) stays as the guarantee: a writer that skipped the lock would fail,
 * never duplicate.  SERIALIZABLE with retries would also be correct, but
 * it aborts writers of different recordings that touch the same index
 * pages, and a retry loop replays the whole entry.  Creating the tables
 * takes another advisory lock (the two-key and one-key lock spaces of
 * PostgreSQL are apart), so that the first scans started at once on an
 * empty database create them once.
 *
 * Messages name the history by its connection string with the password
 * replaced by "***" (and any libpq message that repeats the password
 * masked the same way), and never quote SQL.
 *
 * libpq is loaded by the first PostgreSQL history a process opens
 * (src/dynlib), not linked: a run that uses an SQLite history or none
 * never loads it and the twenty libraries it brings.
 */
#define _POSIX_C_SOURCE 200809L
#include "history/history_impl.h"

#include <libpq-fe.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "dynlib/dynlib.h"

/* The functions of libpq, with libpq-fe.h's prototypes, loaded by the
 * first PostgreSQL history a process opens (src/dynlib): libpq brings
 * OpenSSL, GnuTLS, Kerberos and LDAP, some 20 shared objects that every
 * run of the programs would load otherwise.  td_dynlib_ensure fills pq
 * once, under pq_lib's lock, and pq is read only after. */
#ifndef TD_PQ_SONAME
#error "TD_PQ_SONAME must name libpq's soname (the Makefile passes it)"
#endif
static struct {
    __typeof__(PQclear) *PQclear;
    __typeof__(PQcmdStatus) *PQcmdStatus;
    __typeof__(PQcmdTuples) *PQcmdTuples;
    __typeof__(PQconnectdbParams) *PQconnectdbParams;
    __typeof__(PQconninfoFree) *PQconninfoFree;
    __typeof__(PQconninfoParse) *PQconninfoParse;
    __typeof__(PQerrorMessage) *PQerrorMessage;
    __typeof__(PQexec) *PQexec;
    __typeof__(PQexecParams) *PQexecParams;
    __typeof__(PQfinish) *PQfinish;
    __typeof__(PQfreemem) *PQfreemem;
    __typeof__(PQgetisnull) *PQgetisnull;
    __typeof__(PQgetvalue) *PQgetvalue;
    __typeof__(PQntuples) *PQntuples;
    __typeof__(PQresultErrorField) *PQresultErrorField;
    __typeof__(PQresultStatus) *PQresultStatus;
    __typeof__(PQsetNoticeProcessor) *PQsetNoticeProcessor;
    __typeof__(PQstatus) *PQstatus;
    __typeof__(PQunescapeBytea) *PQunescapeBytea;
} pq;
static const td_dynlib_symbol pq_syms[] = {
    TD_DYNLIB_SYM(pq, PQclear),
    TD_DYNLIB_SYM(pq, PQcmdStatus),
    TD_DYNLIB_SYM(pq, PQcmdTuples),
    TD_DYNLIB_SYM(pq, PQconnectdbParams),
    TD_DYNLIB_SYM(pq, PQconninfoFree),
    TD_DYNLIB_SYM(pq, PQconninfoParse),
    TD_DYNLIB_SYM(pq, PQerrorMessage),
    TD_DYNLIB_SYM(pq, PQexec),
    TD_DYNLIB_SYM(pq, PQexecParams),
    TD_DYNLIB_SYM(pq, PQfinish),
    TD_DYNLIB_SYM(pq, PQfreemem),
    TD_DYNLIB_SYM(pq, PQgetisnull),
    TD_DYNLIB_SYM(pq, PQgetvalue),
    TD_DYNLIB_SYM(pq, PQntuples),
    TD_DYNLIB_SYM(pq, PQresultErrorField),
    TD_DYNLIB_SYM(pq, PQresultStatus),
    TD_DYNLIB_SYM(pq, PQsetNoticeProcessor),
    TD_DYNLIB_SYM(pq, PQstatus),
    TD_DYNLIB_SYM(pq, PQunescapeBytea),
};
static td_dynlib pq_lib =
    TD_DYNLIB_INIT(TD_PQ_SONAME, "a PostgreSQL history", "libpq5", pq_syms);

struct td_history_pg {
    PGconn *c;
    char name[1024];  /* the connection string, password redacted */
    char secret[256]; /* the password as written in it, to mask   */
    bool in_tx;
    int version;      /* meta's schema_version (check_version)    */
};

#define PG_PARAMS_MAX 14

/* The tables of the history, which is all its schema holds; spectra came
 * with schema version 2, and a version-1 history has all but it. */
static const char *const own_tables[] = {"band_levels", "meta",    "order_levels",
                                         "recordings",  "spectra", "verdicts"};
#define N_OWN_TABLES (sizeof own_tables / sizeof own_tables[0])
#define SPECTRA_TABLE "spectra"

static const char schema_sql[] =
    "CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);"
    "CREATE TABLE recordings("
    "  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,"
    "  path TEXT NOT NULL,"
    "  content_id TEXT NOT NULL,"
    "  machine TEXT NOT NULL,"
    "  sensor TEXT NOT NULL,"
    "  recorded_at_s DOUBLE PRECISION NOT NULL,"
    "  analysed_at_s DOUBLE PRECISION NOT NULL,"
    "  sample_rate_hz DOUBLE PRECISION, duration_s DOUBLE PRECISION,"
    "  shaft_hz DOUBLE PRECISION, overall_rms_m_s2 DOUBLE PRECISION,"
    "  velocity_rms_m_s DOUBLE PRECISION, velocity_zone TEXT,"
    "  verdict TEXT NOT NULL,"
    "  time_source TEXT,"
    "  UNIQUE(content_id, path));"
    "CREATE INDEX recordings_by_time ON recordings(machine, sensor, recorded_at_s);"
    "CREATE TABLE band_levels("
    "  recording_id BIGINT NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL, name TEXT NOT NULL, lo_hz DOUBLE PRECISION,"
    "  hi_hz DOUBLE PRECISION, rms_m_s2 DOUBLE PRECISION, change_db DOUBLE PRECISION,"
    "  PRIMARY KEY(recording_id, name));"
    "CREATE TABLE order_levels("
    "  recording_id BIGINT NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  idx INTEGER NOT NULL, name TEXT NOT NULL, freq_hz DOUBLE PRECISION,"
    "  rms_m_s2 DOUBLE PRECISION, PRIMARY KEY(recording_id, name));"
    "CREATE TABLE verdicts("
    "  recording_id BIGINT NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,"
    "  fault TEXT NOT NULL, level TEXT NOT NULL, evaluated INTEGER NOT NULL,"
    "  explanation TEXT NOT NULL, PRIMARY KEY(recording_id, fault));";

/* Schema version 2 (issue 25): each recording's decimated spectrum, the
 * columns of history.c's spectra table, the two 16-bit arrays as BYTEA and
 * the integers BIGINT (SQLite's INTEGER is 64 bits).  Its own text, so that
 * the migration from version 1 adds it alone. */
static const char spectra_sql[] =
    "CREATE TABLE spectra("
    "  recording_id BIGINT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,"
    "  spectrum_format TEXT NOT NULL,"
    "  df_hz DOUBLE PRECISION NOT NULL, decimation BIGINT NOT NULL, lines BIGINT NOT NULL,"
    "  analysis_bins BIGINT NOT NULL,"
    "  window_name TEXT NOT NULL, enbw_bins DOUBLE PRECISION NOT NULL,"
    "  averages BIGINT NOT NULL, shaft_hz DOUBLE PRECISION,"
    "  peak_rms_db BYTEA NOT NULL, band_rms_db BYTEA NOT NULL);";

/* ---- the connection string --------------------------------------------- */

/* libpq's connection keywords that may begin a key=value string
 * (PostgreSQL manual, "Parameter Key Words"). */
static const char *const conn_keywords[] = {
    "host",    "hostaddr",        "port",    "dbname",           "user",
    "password", "passfile",       "service", "connect_timeout",  "sslmode",
    "options", "application_name", "target_session_attrs"};

bool td_history_pg_is_conninfo(const char *s)
{
    if (s == NULL)
        return false;
    if (strncmp(s, "postgresql://", 13) == 0 || strncmp(s, "postgres://", 11) == 0)
        return true;
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = 0;
    while (s[n] == '_' || (s[n] >= 'a' && s[n] <= 'z'))
        n++;
    const char *eq = s + n;
    while (*eq == ' ' || *eq == '\t')
        eq++;
    if (n == 0 || *eq != '=')
        return false;
    for (size_t k = 0; k < sizeof conn_keywords / sizeof conn_keywords[0]; k++)
        if (strlen(conn_keywords[k]) == n && strncmp(s, conn_keywords[k], n) == 0)
            return true;
    return false;
}

/* Append text[0..n) to out (size cap, used *k), truncating. */
static void put_span(char *out, size_t cap, size_t *k, const char *text, size_t n)
{
    for (size_t i = 0; i < n && *k + 1 < cap; i++)
        out[(*k)++] = text[i];
    out[*k] = '\0';
}

/* The end of a password value that starts at v: in a URI up to '&' or
 * '#'; in a key=value string up to white space, or the closing quote of a
 * quoted value (backslash escapes the next character). */
static const char *value_end(const char *v, bool uri)
{
    if (uri)
        return v + strcspn(v, "&#");
    if (*v == '\'') {
        const char *p = v + 1;
        while (*p != '\0' && *p != '\'')
            p += (p[0] == '\\' && p[1] != '\0') ? 2 : 1;
        return *p == '\'' ? p + 1 : p;
    }
    return v + strcspn(v, " \t\r\n");
}

/* The connection string with every password replaced by "***": the one in
 * a URI's user:password@ and every password=VALUE parameter.  The first
 * password seen goes to secret (for masking libpq's messages). */
static void redact(const char *in, char *out, size_t cap, char *secret, size_t ncap)
{
    size_t k = 0;
    out[0] = '\0';
    secret[0] = '\0';
    bool uri = strncmp(in, "postgresql://", 13) == 0 || strncmp(in, "postgres://", 11) == 0;
    const char *p = in;
    if (uri) {
        const char *auth = strstr(in, "://") + 3;
        size_t alen = strcspn(auth, "/?");
        const char *at = NULL;
        for (const char *q = auth; q < auth + alen; q++)
            if (*q == '@')
                at = q;
        const char *colon = at != NULL ? memchr(auth, ':', (size_t)(at - auth)) : NULL;
        if (colon != NULL) {
            put_span(out, cap, &k, in, (size_t)(colon + 1 - in));
            put_span(out, cap, &k, "***", 3);
            size_t sn = (size_t)(at - colon - 1);
            snprintf(secret, ncap, "%.*s", (int)sn, colon + 1);
            p = at;
        }
    }
    while (*p != '\0') {
        /* password= at the start of a parameter. */
        bool starts = p == in || (uri ? (p[-1] == '?' || p[-1] == '&')
                                      : (p[-1] == ' ' || p[-1] == '\t'));
        if (starts && strncmp(p, "password", 8) == 0) {
            const char *v = p + 8;
            while (!uri && (*v == ' ' || *v == '\t'))
                v++;
            if (*v == '=') {
                v++;
                while (!uri && (*v == ' ' || *v == '\t'))
                    v++;
                put_span(out, cap, &k, p, (size_t)(v - p));
                put_span(out, cap, &k, "***", 3);
                const char *e = value_end(v, uri);
                if (secret[0] == '\0')
                    snprintf(secret, ncap, "%.*s", (int)(e - v), v);
                p = e;
                continue;
            }
        }
        put_span(out, cap, &k, p, 1);
        p++;
    }
}

/* A libpq message in one line, the password masked, trailing space cut. */
static void clean_message(const td_history_pg *p, const char *msg, char *out, size_t cap)
{
    size_t k = 0;
    out[0] = '\0';
    if (msg == NULL)
        msg = "";
    size_t sl = strlen(p->secret);
    for (const char *m = msg; *m != '\0';) {
        if (sl > 0 && strncmp(m, p->secret, sl) == 0) {
            put_span(out, cap, &k, "***", 3);
            m += sl;
        } else if (*m == '\n' || *m == '\t' || *m == '\r') {
            if (k > 0 && out[k - 1] != ' ')
                put_span(out, cap, &k, "; ", 2);
            m++;
        } else {
            put_span(out, cap, &k, m, 1);
            m++;
        }
    }
    while (k > 0 && (out[k - 1] == ' ' || out[k - 1] == ';'))
        out[--k] = '\0';
}

/* ---- queries ----------------------------------------------------------- */

/* The failure of a query: what was being done and the server's primary
 * message (never the SQL). */
static td_status query_error(td_history_pg *p, PGresult *r, const char *what, td_error *err)
{
    const char *m = r != NULL ? pq.PQresultErrorField(r, PG_DIAG_MESSAGE_PRIMARY) : NULL;
    char msg[512];
    clean_message(p, m != NULL ? m : pq.PQerrorMessage(p->c), msg, sizeof msg);
    return td_error_set(err, TD_EIO, "%s: %s: %s", p->name, what, msg);
}

/* Run a statement with parameters, text unless formats[i] is 1 (binary,
 * lengths[i] bytes; lengths and formats NULL: all text), NULL for SQL
 * NULL; *out gets the result of a query (caller pq.PQclear()s) or NULL to
 * discard it. */
static td_status run_bin(td_history_pg *p, const char *sql, int n, const char *const *params,
                         const int *lengths, const int *formats, const char *what,
                         PGresult **out, td_error *err)
{
    if (out != NULL)
        *out = NULL;
    /* Without parameters the simple protocol, which takes several
     * statements at once (the schema). */
    PGresult *r = n == 0 ? pq.PQexec(p->c, sql)
                         : pq.PQexecParams(p->c, sql, n, NULL, params, lengths, formats, 0);
    ExecStatusType s = r != NULL ? pq.PQresultStatus(r) : PGRES_FATAL_ERROR;
    if (s != PGRES_COMMAND_OK && s != PGRES_TUPLES_OK) {
        td_status st = query_error(p, r, what, err);
        pq.PQclear(r);
        return st;
    }
    if (out != NULL)
        *out = r;
    else
        pq.PQclear(r);
    return TD_OK;
}

/* run_bin with text parameters only. */
static td_status run(td_history_pg *p, const char *sql, int n, const char *const *params,
                     const char *what, PGresult **out, td_error *err)
{
    return run_bin(p, sql, n, params, NULL, NULL, what, out, err);
}

/* A parameter for a double, exact to the bit (17 significant digits), or
 * NULL when not finite (as the SQLite history stores it). */
static const char *real_param(char *buf, size_t n, double v)
{
    if (!isfinite(v))
        return NULL;
    snprintf(buf, n, "%.17g", v);
    return buf;
}

/* A double column; NAN for NULL. */
static double real_col(const PGresult *r, int row, int col)
{
    return pq.PQgetisnull(r, row, col) ? NAN : strtod(pq.PQgetvalue(r, row, col), NULL);
}

/* Libpq prints notices (CREATE ... IF NOT EXISTS, a lock wait warning) to
 * stderr by default; the library never prints. */
static void silent_notice(void *arg, const char *message)
{
    (void)arg;
    (void)message;
}

/* ---- whose database ---------------------------------------------------- */

/* The tables (ordinary, partitioned, views, foreign) of the current schema:
 * none (*empty), exactly the history's (version 1's lack spectra, and
 * *spectra tells whether it is there) with its application id in meta, or
 * another program's, refused with the tables named. */
static td_status whose(td_history_pg *p, bool *empty, bool *spectra, td_error *err)
{
    PGresult *r = NULL;
    *empty = false;
    *spectra = false;
    td_status st = run(p,
                       "SELECT c.relname FROM pg_class c JOIN pg_namespace n "
                       "ON n.oid = c.relnamespace WHERE n.nspname = current_schema() "
                       "AND c.relkind IN ('r','p','v','m','f') ORDER BY c.relname COLLATE \"C\"",
                       0, NULL, "cannot list the tables", &r, err);
    if (st != TD_OK)
        return st;
    int n = pq.PQntuples(r);
    size_t nown = 0, used = 0;
    char names[400] = "";
    for (int i = 0; i < n; i++) {
        const char *name = pq.PQgetvalue(r, i, 0);
        for (size_t k = 0; k < N_OWN_TABLES; k++)
            nown += strcmp(name, own_tables[k]) == 0;
        *spectra = *spectra || strcmp(name, SPECTRA_TABLE) == 0;
        td_history_list_name(names, sizeof names, &used, name);
    }
    pq.PQclear(r);
    if (n == 0) {
        *empty = true;
        return TD_OK;
    }
    char app[64] = "";
    if ((size_t)n == nown && nown == N_OWN_TABLES - !*spectra) {
        if ((st = run(p, "SELECT value FROM meta WHERE key = 'application_id'", 0, NULL,
                      "cannot read the history's meta table", &r, err)) != TD_OK)
            return st;
        if (pq.PQntuples(r) == 1)
            snprintf(app, sizeof app, "%s", pq.PQgetvalue(r, 0, 0));
        pq.PQclear(r);
        char want[32];
        snprintf(want, sizeof want, "0x%08lx", (unsigned long)TD_HISTORY_APPLICATION_ID);
        if (strcmp(app, want) == 0)
            return TD_OK;
    }
    return td_error_set(err, TD_EFORMAT,
                        "%s: is a PostgreSQL database of another program (%s%s%stables: %s), "
                        "not a turbodiag history; left unchanged",
                        p->name, app[0] ? "application_id " : "", app, app[0] ? ", " : "",
                        names);
}

/* meta's schema version, one this turbodiag reads (p->version), and the
 * tables of that version: version 2 with its spectra table, version 1
 * without. */
static td_status check_version(td_history_pg *p, bool spectra, td_error *err)
{
    PGresult *r = NULL;
    td_status st = run(p, "SELECT value FROM meta WHERE key = 'schema_version'", 0, NULL,
                       "cannot read the schema version", &r, err);
    if (st != TD_OK)
        return st;
    char version[32] = "";
    if (pq.PQntuples(r) == 1)
        snprintf(version, sizeof version, "%s", pq.PQgetvalue(r, 0, 0));
    pq.PQclear(r);
    if ((st = td_history_version_is_ours(p->name, version, &p->version, err)) != TD_OK)
        return st;
    if (spectra != (p->version >= 2))
        return td_error_set(err, TD_EFORMAT,
                            "%s: history schema version %d %s a spectra table; left unchanged",
                            p->name, p->version, spectra ? "with" : "without");
    return TD_OK;
}

/* The tables of a new history, under the creation lock so that scans
 * started at once on an empty database create them once; or the check of
 * an existing one, which a writer migrates from version 1 to 2 under the
 * same lock in the same transaction (the spectra table added and meta's
 * version set, as the SQLite history does in td_history_open): writers
 * started at once migrate it once, and a failure leaves version 1 whole.
 * The older entries simply have no spectrum. */
static td_status create_or_check(td_history_pg *p, td_error *err)
{
    char lock[128];
    snprintf(lock, sizeof lock, "SELECT pg_advisory_xact_lock(%ld)",
             (long)TD_HISTORY_APPLICATION_ID);
    td_status st = run(p, "BEGIN ISOLATION LEVEL READ COMMITTED", 0, NULL,
                       "cannot write the history", NULL, err);
    if (st == TD_OK)
        st = run(p, lock, 0, NULL, "cannot lock the history", NULL, err);
    bool empty = false, spectra = false;
    if (st == TD_OK)
        st = whose(p, &empty, &spectra, err);
    if (st == TD_OK && empty) {
        st = run(p, schema_sql, 0, NULL, "cannot create the history tables", NULL, err);
        if (st == TD_OK)
            st = run(p, spectra_sql, 0, NULL, "cannot create the history tables", NULL, err);
        char sql[160];
        snprintf(sql, sizeof sql,
                 "INSERT INTO meta(key, value) VALUES('schema_version', '%d'), "
                 "('application_id', '0x%08lx')",
                 TD_HISTORY_SCHEMA_VERSION, (unsigned long)TD_HISTORY_APPLICATION_ID);
        if (st == TD_OK)
            st = run(p, sql, 0, NULL, "cannot create the history tables", NULL, err);
        p->version = TD_HISTORY_SCHEMA_VERSION;
    } else if (st == TD_OK) {
        st = check_version(p, spectra, err);
        /* Version 1 to 2: the spectra table, in this transaction. */
        if (st == TD_OK && p->version == 1) {
            st = run(p, spectra_sql, 0, NULL, "cannot add the spectra table to the history",
                     NULL, err);
            if (st == TD_OK)
                st = run(p, "UPDATE meta SET value = '2' WHERE key = 'schema_version'", 0, NULL,
                         "cannot add the spectra table to the history", NULL, err);
            if (st == TD_OK)
                p->version = 2;
        }
    }
    if (st == TD_OK)
        return run(p, "COMMIT", 0, NULL, "cannot write the history", NULL, err);
    pq.PQclear(pq.PQexec(p->c, "ROLLBACK"));
    return st;
}

/* ---- open and close ---------------------------------------------------- */

td_history_pg *td_history_pg_open(const char *conninfo, td_history_pg_mode mode, td_error *err)
{
    td_history_pg *p = calloc(1, sizeof *p);
    if (p == NULL) {
        td_error_set(err, TD_ENOMEM, "PostgreSQL history: out of memory");
        return NULL;
    }
    redact(conninfo, p->name, sizeof p->name, p->secret, sizeof p->secret);
    td_error le;
    td_error_clear(&le);
    if (td_dynlib_ensure(&pq_lib, &le) != TD_OK) {
        td_error_set(err, le.code, "%s: %s", p->name, le.msg);
        free(p);
        return NULL;
    }
    char *perr = NULL;
    PQconninfoOption *opts = pq.PQconninfoParse(conninfo, &perr);
    if (opts == NULL) {
        char msg[512];
        clean_message(p, perr != NULL ? perr : "out of memory", msg, sizeof msg);
        td_error_set(err, TD_EINVAL, "%s: not a valid PostgreSQL connection string: %s",
                     p->name, msg);
        pq.PQfreemem(perr);
        td_history_pg_close(p);
        return NULL;
    }
    pq.PQconninfoFree(opts);
    /* A server that does not answer fails the connection after
     * connect_timeout seconds (10 unless the string sets it: later values
     * override earlier ones), instead of waiting for the TCP timeout. */
    const char *const keys[] = {"connect_timeout", "application_name", "dbname", NULL};
    const char *const vals[] = {"10", "turbodiag", conninfo, NULL};
    p->c = pq.PQconnectdbParams(keys, vals, 1);
    if (p->c == NULL || pq.PQstatus(p->c) != CONNECTION_OK) {
        char msg[512];
        clean_message(p, p->c != NULL ? pq.PQerrorMessage(p->c) : "out of memory", msg,
                      sizeof msg);
        td_error_set(err, TD_EIO, "%s: cannot connect to the history: %s", p->name, msg);
        td_history_pg_close(p);
        return NULL;
    }
    pq.PQsetNoticeProcessor(p->c, silent_notice, NULL);
    /* Doubles as text exact to the bit (extra_float_digits > 0 gives the
     * shortest exact form from PostgreSQL 12 on), so that the trend is the
     * SQLite one; a reader's session writes nothing. */
    td_status st = run(p,
                       mode == TD_HISTORY_PG_WRITE
                           ? "SET extra_float_digits = 3"
                           : "SET extra_float_digits = 3; SET default_transaction_read_only = on",
                       0, NULL, "cannot set up the session", NULL, err);
    bool empty = false, spectra = false;
    if (st == TD_OK && mode == TD_HISTORY_PG_WRITE) {
        st = create_or_check(p, err);
    } else if (st == TD_OK) {
        /* A reader takes a version-1 history as it is (no spectra). */
        st = whose(p, &empty, &spectra, err);
        if (st == TD_OK && !empty)
            st = check_version(p, spectra, err);
        if (st == TD_OK && empty && mode == TD_HISTORY_PG_READ)
            st = td_error_set(err, TD_EFORMAT,
                              "%s: is an empty database, not a history (nothing has been "
                              "written to it yet)",
                              p->name);
    }
    if (st != TD_OK) {
        td_history_pg_close(p);
        return NULL;
    }
    return p;
}

void td_history_pg_close(td_history_pg *p)
{
    if (p == NULL)
        return;
    /* The server rolls back a transaction left open. */
    if (p->c != NULL)
        pq.PQfinish(p->c);
    free(p);
}

const char *td_history_pg_name(const td_history_pg *p) { return p->name; }

/* ---- writing ----------------------------------------------------------- */

td_status td_history_pg_begin(td_history_pg *p, td_error *err)
{
    if (p->in_tx)
        return td_error_set(err, TD_EINTERNAL, "%s: transaction already open", p->name);
    /* READ COMMITTED whatever the server's default (see the head of the
     * file: the advisory lock makes the replace atomic at this level). */
    td_status st = run(p, "BEGIN ISOLATION LEVEL READ COMMITTED", 0, NULL,
                       "cannot write the history", NULL, err);
    if (st == TD_OK)
        p->in_tx = true;
    return st;
}

td_status td_history_pg_commit(td_history_pg *p, td_error *err)
{
    if (!p->in_tx)
        return td_error_set(err, TD_EINTERNAL, "%s: no transaction to commit", p->name);
    p->in_tx = false;
    PGresult *r = pq.PQexec(p->c, "COMMIT");
    /* COMMIT of a transaction a failed statement aborted answers ROLLBACK. */
    bool ok = r != NULL && pq.PQresultStatus(r) == PGRES_COMMAND_OK &&
              strcmp(pq.PQcmdStatus(r), "COMMIT") == 0;
    td_status st = ok ? TD_OK : query_error(p, r, "cannot write the history", err);
    if (!ok && r != NULL && pq.PQresultStatus(r) == PGRES_COMMAND_OK)
        st = td_error_set(err, TD_EIO, "%s: the entry was rolled back by the server", p->name);
    pq.PQclear(r);
    return st;
}

void td_history_pg_rollback(td_history_pg *p)
{
    if (p->in_tx)
        pq.PQclear(pq.PQexec(p->c, "ROLLBACK"));
    p->in_tx = false;
}

/* The rows of an entry (td_history_entry_rows) as INSERTs. */
typedef struct pg_rows {
    td_history_pg *p;
    char id[32];
} pg_rows;

static td_status pg_band(void *ctx, size_t idx, const char *name, double lo_hz, double hi_hz,
                         double rms_m_s2, double change_db, td_error *err)
{
    pg_rows *w = ctx;
    char i[32], b[4][32];
    snprintf(i, sizeof i, "%zu", idx);
    const char *v[7] = {w->id,
                        i,
                        name,
                        real_param(b[0], sizeof b[0], lo_hz),
                        real_param(b[1], sizeof b[1], hi_hz),
                        real_param(b[2], sizeof b[2], rms_m_s2),
                        real_param(b[3], sizeof b[3], change_db)};
    return run(w->p,
               "INSERT INTO band_levels(recording_id, idx, name, lo_hz, hi_hz, rms_m_s2, "
               "change_db) VALUES($1,$2,$3,$4,$5,$6,$7)",
               7, v, "cannot insert a band level", NULL, err);
}

static td_status pg_order(void *ctx, size_t idx, const char *name, double freq_hz,
                          double rms_m_s2, td_error *err)
{
    pg_rows *w = ctx;
    char i[32], b[2][32];
    snprintf(i, sizeof i, "%zu", idx);
    const char *v[5] = {w->id, i, name, real_param(b[0], sizeof b[0], freq_hz),
                        real_param(b[1], sizeof b[1], rms_m_s2)};
    return run(w->p,
               "INSERT INTO order_levels(recording_id, idx, name, freq_hz, rms_m_s2) "
               "VALUES($1,$2,$3,$4,$5)",
               5, v, "cannot insert an order level", NULL, err);
}

static td_status pg_verdict(void *ctx, const char *fault, const char *level, int evaluated,
                            const char *explanation, td_error *err)
{
    pg_rows *w = ctx;
    const char *v[5] = {w->id, fault, level, evaluated ? "1" : "0",
                        explanation != NULL ? explanation : ""};
    return run(w->p,
               "INSERT INTO verdicts(recording_id, fault, level, evaluated, explanation) "
               "VALUES($1,$2,$3,$4,$5)",
               5, v, "cannot insert a verdict", NULL, err);
}

static const char *text_or_empty(const char *s) { return s != NULL ? s : ""; }

/* The spectra row of an entry (td_history_spectrum_store, as the SQLite
 * backend stores it): the two arrays as binary BYTEA parameters, the rest
 * as text; ctx is the recording's id. */
static td_status pg_spectrum_row(void *ctx, const td_history_spectrum *sp,
                                 const unsigned char *peak, const unsigned char *band,
                                 td_error *err)
{
    const pg_rows *w = ctx;
    char dec[32], lines[32], bins[32], avg[32], b[3][32];
    snprintf(dec, sizeof dec, "%zu", sp->decimation);
    snprintf(lines, sizeof lines, "%zu", sp->lines);
    snprintf(bins, sizeof bins, "%zu", sp->analysis_bins);
    snprintf(avg, sizeof avg, "%zu", sp->averages);
    const char *v[12] = {w->id,
                         TD_HISTORY_SPECTRUM_FORMAT,
                         real_param(b[0], sizeof b[0], sp->df_hz),
                         dec,
                         lines,
                         bins,
                         sp->window,
                         real_param(b[1], sizeof b[1], sp->enbw_bins),
                         avg,
                         real_param(b[2], sizeof b[2], sp->shaft_hz),
                         (const char *)peak,
                         (const char *)band};
    int len[12] = {0}, fmt[12] = {0};
    len[10] = len[11] = (int)(2 * sp->lines);
    fmt[10] = fmt[11] = 1;
    return run_bin(w->p,
                   "INSERT INTO spectra(recording_id, spectrum_format, df_hz, decimation, lines, "
                   "analysis_bins, window_name, enbw_bins, averages, shaft_hz, peak_rms_db, "
                   "band_rms_db) VALUES($1,$2,$3,$4,$5,$6,$7,$8,$9,$10,$11,$12)",
                   12, v, len, fmt, "cannot insert the spectrum", NULL, err);
}

td_status td_history_pg_put(td_history_pg *p, const td_history_entry *e, const char *abspath,
                            const char *content_id, bool *replaced, td_error *err)
{
    if (!p->in_tx)
        return td_error_set(err, TD_EINTERNAL, "%s: put outside a transaction", p->name);
    const td_analysis_result *r = e->result;
    const char *key[2] = {content_id, abspath};
    char lock[128];
    snprintf(lock, sizeof lock, "SELECT pg_advisory_xact_lock(%ld, hashtext($1 || '/' || $2))",
             (long)TD_HISTORY_APPLICATION_ID);
    td_status st = run(p, lock, 2, key, "cannot lock the recording's entry", NULL, err);
    PGresult *res = NULL;
    if (st == TD_OK)
        st = run(p, "DELETE FROM recordings WHERE content_id = $1 AND path = $2", 2, key,
                 "cannot delete the earlier entry", &res, err);
    if (st != TD_OK)
        return st;
    if (replaced != NULL)
        *replaced = atoi(pq.PQcmdTuples(res)) > 0;
    pq.PQclear(res);

    char b[7][32];
    const char *v[PG_PARAMS_MAX] = {
        abspath,
        content_id,
        text_or_empty(e->machine),
        text_or_empty(e->sensor),
        real_param(b[0], sizeof b[0], e->recorded_t_s),
        real_param(b[1], sizeof b[1], (double)time(NULL)),
        real_param(b[2], sizeof b[2], r->sample_rate_hz),
        real_param(b[3], sizeof b[3], r->duration_s),
        real_param(b[4], sizeof b[4], r->shaft_hz),
        real_param(b[5], sizeof b[5], r->overall_rms_m_s2),
        real_param(b[6], sizeof b[6], r->velocity_rms_m_s),
        e->velocity_zone != NULL ? td_severity_zone_name(e->velocity_zone->zone) : NULL,
        td_history_entry_verdict(e),
        e->time_source};
    if ((st = run(p,
                  "INSERT INTO recordings(path, content_id, machine, sensor, recorded_at_s, "
                  "analysed_at_s, sample_rate_hz, duration_s, shaft_hz, overall_rms_m_s2, "
                  "velocity_rms_m_s, velocity_zone, verdict, time_source) "
                  "VALUES($1,$2,$3,$4,$5,$6,$7,$8,$9,$10,$11,$12,$13,$14) RETURNING id",
                  PG_PARAMS_MAX, v, "cannot insert the recording", &res, err)) != TD_OK)
        return st;
    pg_rows rows = {.p = p};
    snprintf(rows.id, sizeof rows.id, "%s", pq.PQgetvalue(res, 0, 0));
    pq.PQclear(res);
    if ((st = td_history_spectrum_store(r, pg_spectrum_row, &rows, err)) != TD_OK)
        return st;
    const td_history_row_sink sink = {
        .ctx = &rows, .band = pg_band, .order = pg_order, .verdict = pg_verdict};
    return td_history_entry_rows(e, &sink, err);
}

/* ---- reading ----------------------------------------------------------- */

/* One integer from a query without parameters or with one. */
static td_status query_int(td_history_pg *p, const char *sql, const char *param, long long *n,
                           td_error *err)
{
    PGresult *r = NULL;
    td_status st =
        run(p, sql, param != NULL ? 1 : 0, &param, "cannot read the history", &r, err);
    if (st != TD_OK)
        return st;
    *n = pq.PQntuples(r) > 0 ? strtoll(pq.PQgetvalue(r, 0, 0), NULL, 10) : 0;
    pq.PQclear(r);
    return TD_OK;
}

td_status td_history_pg_count(td_history_pg *p, size_t *n, td_error *err)
{
    long long c = 0;
    td_status st = query_int(p, "SELECT count(*) FROM recordings", NULL, &c, err);
    *n = (size_t)c;
    return st;
}

td_status td_history_pg_has_content(td_history_pg *p, const char *content_id, bool *known,
                                    td_error *err)
{
    long long c = 0;
    td_status st = query_int(p, "SELECT count(*) FROM (SELECT 1 FROM recordings WHERE "
                                "content_id = $1 LIMIT 1) x",
                             content_id, &c, err);
    *known = st == TD_OK && c > 0;
    return st;
}

td_status td_history_pg_check(td_history_pg *p, td_error *err)
{
    /* The server keeps its pages whole (checksums and WAL are its own);
     * what is checked is what the history promises: no level or verdict
     * without its recording, and each entry written whole. */
    long long n = 0;
    td_status st = query_int(p,
                             "SELECT (SELECT count(*) FROM band_levels l WHERE NOT EXISTS "
                             "(SELECT 1 FROM recordings r WHERE r.id = l.recording_id)) + "
                             "(SELECT count(*) FROM order_levels l WHERE NOT EXISTS "
                             "(SELECT 1 FROM recordings r WHERE r.id = l.recording_id)) + "
                             "(SELECT count(*) FROM verdicts l WHERE NOT EXISTS "
                             "(SELECT 1 FROM recordings r WHERE r.id = l.recording_id))",
                             NULL, &n, err);
    if (st != TD_OK)
        return st;
    if (n != 0)
        return td_error_set(err, TD_EFORMAT, "%s: %lld rows refer to missing recordings",
                            p->name, n);
    if ((st = query_int(p, TD_HISTORY_SQL_INCOMPLETE_VERDICTS, NULL, &n, err)) != TD_OK)
        return st;
    if (n != 0)
        return td_error_set(err, TD_EFORMAT, "%s: %lld recordings with incomplete verdicts",
                            p->name, n);
    return TD_OK;
}

static void copy_text(char *dst, size_t n, const PGresult *r, int row, int col)
{
    snprintf(dst, n, "%s", pq.PQgetisnull(r, row, col) ? "" : pq.PQgetvalue(r, row, col));
}

/* The level rows of bands or orders, in the order the SQLite backend reads
 * them: text compared byte by byte (COLLATE "C", as SQLite's BINARY). */
static td_status read_levels(td_history_pg *p, td_history_build *b, bool orders,
                             const char *const *filter, td_error *err)
{
    char sql[768];
    snprintf(sql, sizeof sql,
             "SELECT r.machine, r.sensor, l.name, r.recorded_at_s, l.rms_m_s2, l.idx, r.id "
             "FROM %s l JOIN recordings r ON r.id = l.recording_id "
             "WHERE ($1::text = '' OR r.machine = $1) AND ($2::text = '' OR r.sensor = $2) "
             "ORDER BY r.machine COLLATE \"C\", r.sensor COLLATE \"C\", l.name COLLATE \"C\", "
             "r.recorded_at_s, r.id",
             orders ? "order_levels" : "band_levels");
    PGresult *r = NULL;
    td_status st = run(p, sql, 2, filter, "trend query", &r, err);
    for (int i = 0; st == TD_OK && i < pq.PQntuples(r); i++)
        st = td_history_build_level(b, orders, pq.PQgetvalue(r, i, 0), pq.PQgetvalue(r, i, 1),
                                    pq.PQgetvalue(r, i, 2), real_col(r, i, 3), real_col(r, i, 4),
                                    strtoll(pq.PQgetvalue(r, i, 6), NULL, 10),
                                    (size_t)strtoull(pq.PQgetvalue(r, i, 5), NULL, 10), err);
    pq.PQclear(r);
    if (st == TD_OK)
        td_history_build_series_end(b);
    return st;
}

td_status td_history_pg_trend(td_history_pg *p, const char *machine, const char *sensor,
                              td_history_trend *t, td_error *err)
{
    const char *filter[2] = {machine, sensor};
    td_history_build b;
    td_history_build_init(&b, t, p->name);
    /* One snapshot for the records and their levels while others append. */
    td_status st = run(p, "BEGIN ISOLATION LEVEL REPEATABLE READ READ ONLY", 0, NULL,
                       "cannot read the history", NULL, err);
    if (st != TD_OK)
        return st;
    PGresult *r = NULL;
    st = run(p,
             "SELECT path, machine, sensor, recorded_at_s, verdict, time_source, id "
             "FROM recordings WHERE ($1::text = '' OR machine = $1) AND "
             "($2::text = '' OR sensor = $2) ORDER BY recorded_at_s, id",
             2, filter, "record query", &r, err);
    for (int i = 0; st == TD_OK && i < pq.PQntuples(r); i++) {
        td_history_record *rec = NULL;
        if ((st = td_history_build_record(&b, &rec, err)) != TD_OK)
            break;
        copy_text(rec->path, sizeof rec->path, r, i, 0);
        copy_text(rec->machine, sizeof rec->machine, r, i, 1);
        copy_text(rec->sensor, sizeof rec->sensor, r, i, 2);
        rec->recorded_t_s = real_col(r, i, 3);
        copy_text(rec->verdict, sizeof rec->verdict, r, i, 4);
        copy_text(rec->time_source, sizeof rec->time_source, r, i, 5);
        rec->id = strtoll(pq.PQgetvalue(r, i, 6), NULL, 10);
    }
    pq.PQclear(r);
    if (st == TD_OK)
        st = td_history_build_index(&b, err);
    if (st == TD_OK)
        st = read_levels(p, &b, false, filter, err);
    if (st == TD_OK)
        st = read_levels(p, &b, true, filter, err);
    td_history_build_free(&b);
    pq.PQclear(pq.PQexec(p->c, st == TD_OK ? "COMMIT" : "ROLLBACK"));
    return st;
}

/* ---- spectra (schema version 2) --------------------------------------- */

/* A BIGINT column. */
static long long int_col(const PGresult *r, int row, int col)
{
    return strtoll(pq.PQgetvalue(r, row, col), NULL, 10);
}

/* One row of the spectra query into s, as history.c's read_spectrum_row:
 * the two BYTEA columns come as text (hex) and are unescaped, and
 * td_history_spectrum_from_row checks their lengths against the lines. */
static td_status read_spectrum_row(td_history_pg *p, const PGresult *r, int i,
                                   td_history_spectrum *s, td_error *err)
{
    s->recording_id = int_col(r, i, 0);
    copy_text(s->path, sizeof s->path, r, i, 1);
    copy_text(s->machine, sizeof s->machine, r, i, 2);
    copy_text(s->sensor, sizeof s->sensor, r, i, 3);
    s->recorded_t_s = real_col(r, i, 4);
    size_t nb[2] = {0, 0};
    unsigned char *bytes[2];
    for (int c = 0; c < 2; c++)
        bytes[c] = pq.PQunescapeBytea((const unsigned char *)pq.PQgetvalue(r, i, 14 + c),
                                      &nb[c]);
    td_status st = TD_OK;
    if (bytes[0] == NULL || bytes[1] == NULL) {
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", p->name);
    } else {
        const td_history_spectrum_row row = {.format = pq.PQgetvalue(r, i, 5),
                                             .df_hz = real_col(r, i, 6),
                                             .decimation = int_col(r, i, 7),
                                             .lines = int_col(r, i, 8),
                                             .analysis_bins = int_col(r, i, 9),
                                             .window = pq.PQgetvalue(r, i, 10),
                                             .enbw_bins = real_col(r, i, 11),
                                             .averages = int_col(r, i, 12),
                                             .shaft_hz = real_col(r, i, 13),
                                             .peak = bytes[0],
                                             .peak_bytes = nb[0],
                                             .band = bytes[1],
                                             .band_bytes = nb[1]};
        st = td_history_spectrum_from_row(p->name, &row, s, err);
    }
    pq.PQfreemem(bytes[0]);
    pq.PQfreemem(bytes[1]);
    return st;
}

td_status td_history_pg_spectra_query(td_history_pg *p, const char *machine,
                                      const char *sensor, td_history_spectra *sp,
                                      td_error *err)
{
    /* A version-1 history opened read-only has no spectra table. */
    if (p->version < 2)
        return TD_OK;
    const char *filter[2] = {machine != NULL ? machine : "", sensor != NULL ? sensor : ""};
    PGresult *r = NULL;
    td_status st = run(p,
                       TD_HISTORY_SQL_SPECTRA_SELECT
                       "WHERE ($1::text = '' OR r.machine = $1) AND ($2::text = '' OR "
                       "r.sensor = $2) ORDER BY r.machine COLLATE \"C\", r.sensor COLLATE "
                       "\"C\", r.recorded_at_s, r.id",
                       2, filter, "spectra query", &r, err);
    size_t cap = 0;
    for (int i = 0; st == TD_OK && i < pq.PQntuples(r); i++) {
        td_history_spectrum *s = td_history_spectra_push(sp, &cap, p->name, err);
        st = s != NULL ? read_spectrum_row(p, r, i, s, err) : TD_ENOMEM;
    }
    pq.PQclear(r);
    return st;
}

/* ---- the verdict before a recording's (alarms) ------------------------- */

/* As history.c's.  One difference with writers at once: PostgreSQL hands
 * out ids at INSERT and transactions commit in any order, so an entry with
 * an id at most before_id may still commit after td_history_last_id was
 * asked (SQLite's writers take turns, and its ids follow the commits).
 * Such an entry is one another process was writing at that moment. */

td_status td_history_pg_last_id(td_history_pg *p, long long *id, td_error *err)
{
    return query_int(p, "SELECT coalesce(max(id), 0) FROM recordings", NULL, id, err);
}

/* The recording row of r (id, path, content_id, recorded_at_s,
 * time_source, verdict), if any, and its verdict rows in fault order
 * (byte order, as SQLite's). */
static td_status pg_levels(td_history_pg *p, const char *sql, int n, const char *const *params,
                           td_history_levels *out, td_error *err)
{
    memset(out, 0, sizeof *out);
    PGresult *r = NULL;
    td_status st = run(p, sql, n, params, "cannot read the history", &r, err);
    if (st != TD_OK || pq.PQntuples(r) == 0) {
        pq.PQclear(r);
        return st;
    }
    out->found = true;
    out->id = strtoll(pq.PQgetvalue(r, 0, 0), NULL, 10);
    copy_text(out->path, sizeof out->path, r, 0, 1);
    copy_text(out->content_id, sizeof out->content_id, r, 0, 2);
    out->recorded_t_s = real_col(r, 0, 3);
    copy_text(out->time_source, sizeof out->time_source, r, 0, 4);
    copy_text(out->verdict, sizeof out->verdict, r, 0, 5);
    const char *id = pq.PQgetvalue(r, 0, 0);
    PGresult *v = NULL;
    st = run(p,
             "SELECT fault, level FROM verdicts WHERE recording_id = $1 "
             "ORDER BY fault COLLATE \"C\"",
             1, &id, "cannot read the history", &v, err);
    for (int i = 0; st == TD_OK && i < pq.PQntuples(v) && out->nfaults < TD_RULES_FAULT_COUNT;
         i++) {
        copy_text(out->fault[out->nfaults], sizeof out->fault[0], v, i, 0);
        copy_text(out->level[out->nfaults], sizeof out->level[0], v, i, 1);
        out->nfaults++;
    }
    pq.PQclear(v);
    pq.PQclear(r);
    return st;
}

td_status td_history_pg_previous_levels(td_history_pg *p, const char *machine,
                                        const char *sensor, const char *abspath,
                                        const char *content_id, long long before_id,
                                        td_history_levels *self, td_history_levels *prev,
                                        td_error *err)
{
    static const char cols[] = "SELECT id, path, content_id, recorded_at_s, time_source, verdict "
                               "FROM recordings ";
    char sql[512];
    td_status st = TD_OK;
    if (self != NULL) {
        const char *key[2] = {content_id, abspath};
        snprintf(sql, sizeof sql, "%sWHERE content_id = $1 AND path = $2", cols);
        if ((st = pg_levels(p, sql, 2, key, self, err)) != TD_OK)
            return st;
    }
    char before[32];
    snprintf(before, sizeof before, "%lld", before_id);
    const char *v[5] = {machine, sensor, before, content_id, abspath};
    snprintf(sql, sizeof sql,
             "%sWHERE machine = $1 AND sensor = $2 AND id <= $3 AND NOT (content_id = $4 AND "
             "path = $5) ORDER BY recorded_at_s DESC, id DESC LIMIT 1",
             cols);
    return pg_levels(p, sql, 5, v, prev, err);
}
