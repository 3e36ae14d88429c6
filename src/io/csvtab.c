/*
 * Streaming CSV rows: a pull interface over libcsv's push parser.
 *
 * The file is read in fixed chunks.  Each call to csv_parse() is given the
 * bytes up to and including the next '\n' (or the rest of the chunk when the
 * line continues in the next one), so that only a few rows can complete per
 * feed; completed rows wait in a small queue until td_csvtab_next() hands
 * them out one by one.  Physical lines are counted here, not by libcsv, so
 * that every row knows the line on which it starts even when blank lines
 * were skipped or a quoted field spans lines.
 */
#define _POSIX_C_SOURCE 200809L
#include "io/csvtab.h"

#include <csv.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Bytes read from the file per fread(): large enough that the system call
 * cost vanishes, small enough to be irrelevant next to the memory budget. */
#define CSVTAB_CHUNK ((size_t)1 << 16)

/* libcsv grows its field buffer in blocks of this many bytes. */
#define CSVTAB_CSV_BLOCK 1024

/* A completed row waiting in the queue: a range of fields in the arena. */
typedef struct qrow {
    size_t line;   /* 1-based line where the row starts */
    size_t first;  /* index of its first field in t->foff/t->flen */
    size_t count;  /* number of fields */
} qrow;

struct td_csvtab {
    char *path;
    FILE *fp;
    struct csv_parser parser;
    int parser_ready;
    char delim;

    unsigned char *buf; /* size CSVTAB_CHUNK */
    size_t pos, len;    /* unread bytes are buf[pos..len) */
    int eof;            /* the file has been read to the end */
    int finished;       /* csv_fini has been called */

    size_t line;        /* 1-based number of the physical line being fed */
    size_t line_bytes;  /* bytes of that line fed so far */
    int in_row;         /* a row has started and not yet ended */
    size_t row_start;   /* line where the current row started */
    size_t row_bytes;   /* bytes fed since the current row started */

    /* Arena of field bytes for the rows in the queue (and the row being
     * assembled): each field is NUL-terminated. */
    char *arena;
    size_t arena_len, arena_cap;
    size_t *foff, *flen; /* per field: offset in arena and length */
    size_t nf, fcap, flcap;
    size_t row_first;    /* first field of the row being assembled */

    qrow *queue;
    size_t qhead, qlen, qcap;

    /* Row handed to the caller: pointers rebuilt from the arena. */
    const char **fptr;
    size_t fptr_cap;

    int cb_nomem;        /* a callback ran out of memory */
    int in_comment;      /* inside a '#' comment line */

    /* Streams (standard input): bytes served before the stream, the stream
     * is not ours to close, and a copy of the bytes read for a replay. */
    int borrowed_fp;
    const unsigned char *pre;
    size_t npre, prepos;
    int recording;
    unsigned char *rec;
    size_t nrec, reccap;
};

/* libcsv trims these around unquoted fields.  A tab delimiter must not be
 * trimmed away, so there are two variants. */
static int space_blank_tab(unsigned char c) { return c == ' ' || c == '\t'; }
static int space_blank(unsigned char c) { return c == ' '; }

/* Make room for need elements of size elem in the array at p (capacity
 * *cap); returns the (possibly moved) array, or NULL with p untouched. */
static void *grow(void *p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return p;
    size_t ncap = *cap ? *cap : 16;
    while (ncap < need)
        ncap *= 2;
    void *q = realloc(p, ncap * elem);
    if (q)
        *cap = ncap;
    return q;
}

/* Grow arr in place; 1 on success, 0 when out of memory (arr kept). */
#define GROW(tmp, arr, cap, need)                                        \
    (((tmp) = grow((arr), &(cap), (need), sizeof *(arr))) != NULL        \
         ? ((arr) = (tmp), 1)                                            \
         : 0)

static void on_field(void *s, size_t n, void *data)
{
    td_csvtab *t = data;
    if (t->cb_nomem)
        return;
    void *tmp;
    if (!GROW(tmp, t->arena, t->arena_cap, t->arena_len + n + 1) ||
        !GROW(tmp, t->foff, t->fcap, t->nf + 1) || !GROW(tmp, t->flen, t->flcap, t->nf + 1)) {
        t->cb_nomem = 1;
        return;
    }
    if (n > 0)
        memcpy(t->arena + t->arena_len, s, n);
    t->arena[t->arena_len + n] = '\0';
    t->foff[t->nf] = t->arena_len;
    t->flen[t->nf] = n;
    t->arena_len += n + 1;
    t->nf++;
}

static void on_row(int c, void *data)
{
    (void)c;
    td_csvtab *t = data;
    if (t->cb_nomem)
        return;
    void *tmp;
    if (!GROW(tmp, t->queue, t->qcap, t->qhead + t->qlen + 1)) {
        t->cb_nomem = 1;
        return;
    }
    qrow *r = &t->queue[t->qhead + t->qlen];
    /* A row that began after the last line start we saw (several rows on one
     * line through lone CRs) starts on the current line. */
    r->line = t->in_row ? t->row_start : t->line;
    r->first = t->row_first;
    r->count = t->nf - t->row_first;
    t->qlen++;
    t->row_first = t->nf;
    t->in_row = 0;
    t->row_bytes = 0;
}

static int is_blank_byte(unsigned char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

/* Read the next chunk.  0 on success (possibly setting eof), -1 on error. */
static int fill(td_csvtab *t, td_error *err)
{
    t->pos = 0;
    if (t->prepos < t->npre) {
        size_t k = t->npre - t->prepos;
        if (k > CSVTAB_CHUNK)
            k = CSVTAB_CHUNK;
        memcpy(t->buf, t->pre + t->prepos, k);
        t->prepos += k;
        t->len = k;
    } else {
        t->len = t->fp ? fread(t->buf, 1, CSVTAB_CHUNK, t->fp) : 0;
    }
    if (t->recording && t->len > 0) {
        if (t->nrec + t->len > TD_CSVTAB_MAX_REPLAY)
            return td_error_set(err, TD_EFORMAT,
                                "%s:%zu: the first rows of the stream exceed %u bytes, which "
                                "is all that is kept to read them twice; save it to a file",
                                t->path, t->line, TD_CSVTAB_MAX_REPLAY),
                   -1;
        void *tmp;
        if (!GROW(tmp, t->rec, t->reccap, t->nrec + t->len))
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", t->path), -1;
        memcpy(t->rec + t->nrec, t->buf, t->len);
        t->nrec += t->len;
    }
    if (t->prepos < t->npre)
        return 0;
    if (t->len < CSVTAB_CHUNK) {
        if (!t->fp) {
            t->eof = 1;
            return 0;
        }
        if (ferror(t->fp))
            return td_error_set(err, TD_EIO, "%s:%zu: read error: %s", t->path, t->line,
                                strerror(errno)),
                   -1;
        t->eof = 1;
    }
    return 0;
}

/* Pick the delimiter from the first non-blank line in the first chunk: the
 * one of ',', ';', tab that occurs most often outside quotes. */
static char detect_delimiter(const unsigned char *b, size_t n)
{
    size_t i = 0;
    for (;;) {
        while (i < n && is_blank_byte(b[i]))
            i++;
        if (i < n && b[i] == '#') { /* a comment line */
            while (i < n && b[i] != '\n')
                i++;
            continue;
        }
        break;
    }
    size_t comma = 0, semi = 0, tab = 0;
    int quoted = 0;
    for (; i < n && (quoted || b[i] != '\n'); i++) {
        if (b[i] == '"')
            quoted = !quoted;
        else if (!quoted && b[i] == ',')
            comma++;
        else if (!quoted && b[i] == ';')
            semi++;
        else if (!quoted && b[i] == '\t')
            tab++;
    }
    if (semi > comma && semi >= tab)
        return ';';
    if (tab > comma && tab > semi)
        return '\t';
    return ',';
}

static int parse_error(td_csvtab *t, td_error *err)
{
    if (t->cb_nomem)
        return td_error_set(err, TD_ENOMEM, "%s:%zu: out of memory while reading rows", t->path,
                            t->line),
               -1;
    int e = csv_error(&t->parser);
    if (e == CSV_EPARSE)
        return td_error_set(err, TD_EFORMAT,
                            "%s:%zu: malformed quoted field (a quote inside an unquoted field, "
                            "text after a closing quote, or a quote that is never closed)",
                            t->path, t->in_row ? t->row_start : t->line),
               -1;
    return td_error_set(err, TD_ENOMEM, "%s:%zu: CSV parser: %s", t->path, t->line,
                        csv_strerror(e)),
           -1;
}

/* Feed the parser until at least one row is queued or the file ends.
 * 0 on success, -1 on error. */
static int feed(td_csvtab *t, td_error *err)
{
    while (t->qlen == 0 && !t->finished) {
        if (t->pos == t->len) {
            if (t->eof) {
                /* A last row without a final newline is completed here. */
                if (csv_fini(&t->parser, on_field, on_row, t) != 0 || t->cb_nomem)
                    return parse_error(t, err);
                t->finished = 1;
                break;
            }
            if (fill(t, err) != 0)
                return -1;
            continue;
        }
        const unsigned char *seg = t->buf + t->pos;
        size_t avail = t->len - t->pos;
        const unsigned char *nlp = memchr(seg, '\n', avail);
        size_t n = nlp ? (size_t)(nlp - seg) + 1 : avail;

        size_t content = nlp ? n - 1 : n;
        /* '#' first on a line (after blanks) makes it a comment, skipped
         * but counted; it may span chunks. */
        if (!t->in_row && !t->in_comment && t->line_bytes == 0) {
            size_t i = 0;
            while (i < content && (seg[i] == ' ' || seg[i] == '\t'))
                i++;
            if (i < content && seg[i] == '#')
                t->in_comment = 1;
        }
        if (t->in_comment) {
            t->pos += n;
            t->line_bytes += content;
            if (nlp) {
                t->line++;
                t->line_bytes = 0;
                t->in_comment = 0;
            }
            continue;
        }
        t->line_bytes += content;
        if (t->line_bytes > TD_CSVTAB_MAX_LINE)
            return td_error_set(err, TD_EFORMAT,
                                "%s:%zu: line longer than %u bytes (not a table a recorder "
                                "writes)",
                                t->path, t->line, TD_CSVTAB_MAX_LINE),
                   -1;
        if (!t->in_row) {
            for (size_t i = 0; i < n; i++) {
                if (!is_blank_byte(seg[i])) {
                    t->in_row = 1;
                    t->row_start = t->line;
                    t->row_bytes = 0;
                    break;
                }
            }
        }
        if (t->in_row) {
            t->row_bytes += n;
            /* A quoted field may span lines; bound the row as a whole too. */
            if (t->row_bytes > TD_CSVTAB_MAX_LINE)
                return td_error_set(err, TD_EFORMAT,
                                    "%s:%zu: row longer than %u bytes (an unclosed quote?)",
                                    t->path, t->row_start, TD_CSVTAB_MAX_LINE),
                       -1;
        }
        if (csv_parse(&t->parser, seg, n, on_field, on_row, t) != n || t->cb_nomem)
            return parse_error(t, err);
        t->pos += n;
        if (nlp) {
            t->line++;
            t->line_bytes = 0;
        }
    }
    return 0;
}

static td_csvtab *open_common(const char *path, FILE *fp, const unsigned char *pre,
                               size_t npre, int record, char delimiter, td_error *err);

td_csvtab *td_csvtab_open(const char *path, char delimiter, td_error *err)
{
    return open_common(path, NULL, NULL, 0, 0, delimiter, err);
}

td_csvtab *td_csvtab_open_stream(const char *name, FILE *fp, const unsigned char *pre,
                                 size_t npre, int record, char delimiter, td_error *err)
{
    if (!fp)
        return td_error_set(err, TD_EINVAL, "%s: no stream given", name ? name : "CSV"), NULL;
    return open_common(name, fp, pre, npre, record, delimiter, err);
}

int td_csvtab_take_record(td_csvtab *t, unsigned char **bytes, size_t *n)
{
    if (!t || !t->recording)
        return -1;
    *bytes = t->rec;
    *n = t->nrec;
    t->rec = NULL;
    t->nrec = t->reccap = 0;
    t->recording = 0;
    return 0;
}

static td_csvtab *open_common(const char *path, FILE *fp, const unsigned char *pre,
                               size_t npre, int record, char delimiter, td_error *err)
{
    if (!path)
        return td_error_set(err, TD_EINVAL, "CSV: no path given"), NULL;
    if (delimiter != 0 && delimiter != ',' && delimiter != ';' && delimiter != '\t')
        return td_error_set(err, TD_EINVAL,
                            "%s: delimiter must be ',', ';' or tab (got 0x%02x)", path,
                            (unsigned)(unsigned char)delimiter),
               NULL;
    td_csvtab *t = calloc(1, sizeof *t);
    if (!t)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path), NULL;
    t->line = 1;
    t->path = strdup(path);
    t->buf = malloc(CSVTAB_CHUNK);
    if (!t->path || !t->buf) {
        td_csvtab_close(t);
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path), NULL;
    }
    t->pre = pre; /* the caller's, never freed here */
    t->npre = npre;
    t->recording = record;
    t->borrowed_fp = fp != NULL;
    t->fp = fp ? fp : fopen(path, "rb");
    if (!t->fp) {
        td_error_set(err, TD_EIO, "%s: cannot open: %s", path, strerror(errno));
        td_csvtab_close(t);
        return NULL;
    }
    if (fill(t, err) != 0) {
        td_csvtab_close(t);
        return NULL;
    }
    /* A UTF-8 byte-order mark is not part of the first field. */
    if (t->len >= 3 && t->buf[0] == 0xEF && t->buf[1] == 0xBB && t->buf[2] == 0xBF)
        t->pos = 3;
    t->delim = delimiter ? delimiter : detect_delimiter(t->buf + t->pos, t->len - t->pos);

    /* Strict mode: a stray quote is an error rather than a silent guess. */
    if (csv_init(&t->parser, CSV_STRICT | CSV_STRICT_FINI | CSV_APPEND_NULL) != 0) {
        td_csvtab_close(t);
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path), NULL;
    }
    t->parser_ready = 1;
    csv_set_delim(&t->parser, (unsigned char)t->delim);
    csv_set_space_func(&t->parser, t->delim == '\t' ? space_blank : space_blank_tab);
    csv_set_blk_size(&t->parser, CSVTAB_CSV_BLOCK);
    return t;
}

int td_csvtab_next(td_csvtab *t, td_csvtab_row *row, td_error *err)
{
    if (!t || !row)
        return td_error_set(err, TD_EINVAL, "td_csvtab_next: NULL argument"), -1;
    /* The row handed out last time is dropped now; when the queue is empty
     * the arena starts over, so memory stays bounded by a few rows. */
    if (t->qlen == 0 && t->qhead > 0) {
        size_t keep = t->nf - t->row_first; /* fields of a row still open */
        size_t base = keep ? t->foff[t->row_first] : t->arena_len;
        memmove(t->arena, t->arena + base, t->arena_len - base);
        for (size_t i = 0; i < keep; i++) {
            t->foff[i] = t->foff[t->row_first + i] - base;
            t->flen[i] = t->flen[t->row_first + i];
        }
        t->arena_len -= base;
        t->nf = keep;
        t->row_first = 0;
        t->qhead = 0;
    }
    if (feed(t, err) != 0)
        return -1;
    if (t->qlen == 0)
        return 0;
    qrow *r = &t->queue[t->qhead];
    t->qhead++;
    t->qlen--;
    void *tmp;
    if (!GROW(tmp, t->fptr, t->fptr_cap, r->count ? r->count : 1))
        return td_error_set(err, TD_ENOMEM, "%s:%zu: out of memory", t->path, r->line), -1;
    for (size_t i = 0; i < r->count; i++) {
        t->fptr[i] = t->arena + t->foff[r->first + i];
        /* A NUL byte is no character of a text table: every reader would
         * see the field cut at it (a number "1.5<NUL>7" read as 1.5, a
         * column name shortened), so the file is refused here, for all. */
        const char *nul = memchr(t->fptr[i], '\0', t->flen[r->first + i]);
        if (nul != NULL)
            return td_error_set(err, TD_EFORMAT,
                                "%s:%zu: column %zu contains a NUL byte (at byte %zu of the "
                                "field): not a text CSV file, or a damaged one",
                                t->path, r->line, i + 1, (size_t)(nul - t->fptr[i]) + 1),
                   -1;
    }
    row->line = r->line;
    row->nfields = r->count;
    row->field = t->fptr;
    row->len = t->flen + r->first;
    return 1;
}

char td_csvtab_delimiter(const td_csvtab *t) { return t ? t->delim : 0; }

const char *td_csvtab_path(const td_csvtab *t) { return t ? t->path : NULL; }

void td_csvtab_close(td_csvtab *t)
{
    if (!t)
        return;
    if (t->parser_ready)
        csv_free(&t->parser);
    if (t->fp && !t->borrowed_fp)
        fclose(t->fp);
    free(t->rec);
    free(t->path);
    free(t->buf);
    free(t->arena);
    free(t->foff);
    free(t->flen);
    free(t->queue);
    free(t->fptr);
    free(t);
}
