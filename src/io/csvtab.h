/*
 * Internal: streaming CSV rows through libcsv.  This is the only interface
 * to libcsv in turbodiag; src/io/csvtab.c is the only file that includes
 * <csv.h>.  Recording readers and the shaft-position reader sit on top.
 *
 * Pull interface: td_csvtab_open(), then td_csvtab_next() once per row until
 * it returns 0 (end of file) or -1 (error, err set with file:line), then
 * td_csvtab_close() (NULL-safe).  Memory does not grow with the number of
 * rows: only the current row is held.
 *
 * Handled here, so that no reader has to: a UTF-8 byte-order mark, CRLF and
 * LF line ends, quoted fields, blank lines (skipped, but counted in line
 * numbers), lines longer than TD_CSVTAB_MAX_LINE (an error naming the line),
 * NUL bytes inside a field (an error naming the line and the column: a text
 * table has none, and C strings would cut the field at it),
 * lines whose first non-blank character is '#' (comments, skipped but
 * counted in line numbers), and delimiter detection (',', ';' or tab, from the first non-blank line:
 * the one that occurs most often outside quotes; ',' when none does).
 */
#ifndef TD_IO_CSVTAB_H
#define TD_IO_CSVTAB_H

#include <stddef.h>
#include <stdio.h>
#include "turbodiag/error.h"

/* Longest physical line accepted, in bytes.  A wide multichannel export is
 * far below this; anything longer is not a table a DAQ writes. */
#define TD_CSVTAB_MAX_LINE (1u << 20)

typedef struct td_csvtab td_csvtab;

typedef struct td_csvtab_row {
    size_t line;              /* 1-based line number where the row starts    */
    size_t nfields;           /* number of fields                            */
    const char *const *field; /* size nfields, NUL-terminated, owned by csvtab,
                                 valid until the next call                   */
    const size_t *len;        /* size nfields, byte lengths of the fields    */
} td_csvtab_row;

/* delimiter: ',', ';', '\t', or 0 to detect.  NULL on failure (err set). */
td_csvtab *td_csvtab_open(const char *path, char delimiter, td_error *err);

/* Bytes of a stream kept for a second reading (the probe of a recording on
 * standard input): the header and the probe rows of any plausible export
 * fit many times over. */
#define TD_CSVTAB_MAX_REPLAY (64u << 20)

/* A stream (standard input): pre[0..npre) is served first (caller's, kept
 * alive until close), then fp (borrowed, not closed).  With record, every
 * byte read is copied, for td_csvtab_take_record(). */
td_csvtab *td_csvtab_open_stream(const char *name, FILE *fp, const unsigned char *pre,
                                 size_t npre, int record, char delimiter, td_error *err);

/* Hand the recorded bytes to the caller (who frees them); recording stops.
 * 0, or -1 when the table was not recording. */
int td_csvtab_take_record(td_csvtab *t, unsigned char **bytes, size_t *n);

/* 1: *row holds the next row; 0: end of file; -1: error (err set). */
int td_csvtab_next(td_csvtab *t, td_csvtab_row *row, td_error *err);

/* The delimiter in use (after detection). */
char td_csvtab_delimiter(const td_csvtab *t);

/* The path given to open (for messages). */
const char *td_csvtab_path(const td_csvtab *t);

void td_csvtab_close(td_csvtab *t);

#endif
