/*
 * Strict text-to-number conversion shared by every reader (CSV recordings,
 * shaft positions, machine descriptions, command lines).  A field is a
 * number only if the whole of it (after surrounding blanks) is one decimal
 * number: "12abc", "", "1e999", a hexadecimal float such as "0x1p3", the
 * spellings "inf", "nan" and "infinity", and a field holding a NUL byte are
 * all refused, so that nothing is silently guessed.  (strtod() alone
 * accepts hex floats and inf/nan, and a C string view of a field stops at
 * an embedded NUL: "1.5\0junk" would read as 1.5.)
 *
 * Accepted grammar (C locale, no thousands separators):
 *     [+-] digits [. [digits]] [(e|E) [+-] digits]
 *     [+-] . digits [(e|E) [+-] digits]
 */
#ifndef TURBODIAG_PARSE_H
#define TURBODIAG_PARSE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Results of the parsers; every failure is negative, so callers may test
 * "!= 0" and choose a message by the code. */
#define TD_PARSE_OK 0
#define TD_PARSE_NOT_NUMBER (-1)  /* empty, or not a number at all          */
#define TD_PARSE_RANGE (-2)       /* inf/nan spelled out, overflow, or an
                                     integer outside [lo, hi]               */
#define TD_PARSE_NUL (-3)         /* a NUL byte inside the field            */
#define TD_PARSE_HEX (-4)         /* a hexadecimal number (0x...)           */

/* Parse len bytes of s (need not be NUL-terminated) as a finite decimal
 * double.  Returns TD_PARSE_OK and sets *out, or one of the codes above
 * (*out untouched). */
int td_parse_double(const char *s, size_t len, double *out);

/* Parse a decimal integer in [lo, hi].  Same codes; TD_PARSE_RANGE when
 * outside [lo, hi] or beyond long. */
int td_parse_long(const char *s, size_t len, long lo, long hi, long *out);

/* Why a field was refused, as a phrase to follow the field in a message:
 * "is not a number", "contains a NUL byte", "is a hexadecimal number (only
 * decimal numbers are accepted)", "is not finite or too large".  rc is a
 * negative code above; never NULL. */
const char *td_parse_problem(int rc);

#ifdef __cplusplus
}
#endif
#endif
