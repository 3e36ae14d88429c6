/* The single table of status codes, their messages and exit statuses. */
#include "turbodiag/error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static const char *const status_text[TD_STATUS_COUNT] = {
#define TD_STATUS_TEXT(code, exitc, text) text,
    TD_STATUS_TABLE(TD_STATUS_TEXT)
#undef TD_STATUS_TEXT
};

static const int status_exit[TD_STATUS_COUNT] = {
#define TD_STATUS_EXIT(code, exitc, text) exitc,
    TD_STATUS_TABLE(TD_STATUS_EXIT)
#undef TD_STATUS_EXIT
};

void td_error_clear(td_error *err)
{
    if (err == NULL)
        return;
    err->code = TD_OK;
    err->msg[0] = '\0';
}

td_status td_error_set(td_error *err, td_status code, const char *fmt, ...)
{
    if (err == NULL)
        return code;
    err->code = code;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    return code;
}

void td_error_prefix(td_error *err, const char *fmt, ...)
{
    if (err == NULL)
        return;
    char prefix[TD_ERROR_MSG_MAX];
    char old[TD_ERROR_MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(prefix, sizeof prefix, fmt, ap);
    va_end(ap);
    memcpy(old, err->msg, sizeof old);
    snprintf(err->msg, sizeof err->msg, "%s%s", prefix, old);
}

const char *td_error_str(td_status code)
{
    if ((int)code < 0 || code >= TD_STATUS_COUNT)
        return "unknown status";
    return status_text[code];
}

int td_error_exit_code(td_status code)
{
    if ((int)code < 0 || code >= TD_STATUS_COUNT)
        return status_exit[TD_EINTERNAL];
    return status_exit[code];
}
