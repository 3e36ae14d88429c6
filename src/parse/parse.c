/* Strict number parsing: whole field or nothing, decimal only. */
#include "turbodiag/parse.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Numbers longer than this are not numbers a sensor or a person writes. */
#define PARSE_MAX_CHARS 127

static int is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

/* Copy the field without surrounding blanks into buf (NUL-terminated).
 * A NUL byte anywhere in the len bytes is refused before anything else:
 * C string functions would stop at it and read a shortened value. */
static int trim_copy(const char *s, size_t len, char *buf)
{
    if (memchr(s, '\0', len) != NULL)
        return TD_PARSE_NUL;
    while (len > 0 && (*s == ' ' || *s == '\t')) {
        s++;
        len--;
    }
    while (len > 0 && is_blank(s[len - 1]))
        len--;
    if (len == 0 || len > PARSE_MAX_CHARS)
        return TD_PARSE_NOT_NUMBER;
    memcpy(buf, s, len);
    buf[len] = '\0';
    return TD_PARSE_OK;
}

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* Does buf follow the decimal grammar of parse.h? */
static int is_decimal(const char *p)
{
    if (*p == '+' || *p == '-')
        p++;
    size_t digits = 0;
    while (is_digit(*p)) {
        p++;
        digits++;
    }
    if (*p == '.') {
        p++;
        while (is_digit(*p)) {
            p++;
            digits++;
        }
    }
    if (digits == 0)
        return 0;
    if (*p == 'e' || *p == 'E') {
        p++;
        if (*p == '+' || *p == '-')
            p++;
        if (!is_digit(*p))
            return 0;
        while (is_digit(*p))
            p++;
    }
    return *p == '\0';
}

/* What strtod() would take that the grammar refuses: told apart so that a
 * message can say why. */
static int classify_other(const char *p)
{
    if (*p == '+' || *p == '-')
        p++;
    if (p[0] == '0' && (p[1] == 'x' || p[1] == 'X'))
        return TD_PARSE_HEX;
    if (strncasecmp(p, "inf", 3) == 0 || strncasecmp(p, "nan", 3) == 0) {
        char *end = NULL;
        (void)strtod(p, &end);
        if (end != p && *end == '\0')
            return TD_PARSE_RANGE; /* inf, infinity, nan, nan(...) */
    }
    return TD_PARSE_NOT_NUMBER;
}

int td_parse_double(const char *s, size_t len, double *out)
{
    char buf[PARSE_MAX_CHARS + 1];
    int rc = trim_copy(s, len, buf);
    if (rc != TD_PARSE_OK)
        return rc;
    if (!is_decimal(buf))
        return classify_other(buf);
    char *end = NULL;
    errno = 0;
    double v = strtod(buf, &end);
    if (end == buf || *end != '\0')
        return TD_PARSE_NOT_NUMBER;
    /* Underflow to a subnormal or zero is kept (the value is that small);
     * overflow is not a value. */
    if (!isfinite(v) || (errno == ERANGE && fabs(v) > 1.0))
        return TD_PARSE_RANGE;
    *out = v;
    return TD_PARSE_OK;
}

int td_parse_long(const char *s, size_t len, long lo, long hi, long *out)
{
    char buf[PARSE_MAX_CHARS + 1];
    int rc = trim_copy(s, len, buf);
    if (rc != TD_PARSE_OK)
        return rc;
    const char *p = buf + (buf[0] == '+' || buf[0] == '-');
    if (p[0] == '0' && (p[1] == 'x' || p[1] == 'X'))
        return TD_PARSE_HEX;
    if (!is_digit(*p))
        return TD_PARSE_NOT_NUMBER;
    char *end = NULL;
    errno = 0;
    long v = strtol(buf, &end, 10);
    if (end == buf || *end != '\0')
        return TD_PARSE_NOT_NUMBER;
    if (errno == ERANGE || v < lo || v > hi)
        return TD_PARSE_RANGE;
    *out = v;
    return TD_PARSE_OK;
}

const char *td_parse_problem(int rc)
{
    switch (rc) {
    case TD_PARSE_NUL: return "contains a NUL byte";
    case TD_PARSE_HEX: return "is a hexadecimal number (only decimal numbers are accepted)";
    case TD_PARSE_RANGE: return "is not finite or too large";
    default: return "is not a number";
    }
}
