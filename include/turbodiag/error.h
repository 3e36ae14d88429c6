/*
 * turbodiag error reporting.
 *
 * The library never prints and never exits, and it keeps no global error
 * state.  Every call that can fail takes a caller-owned td_error and fills
 * it with a status code from the single table below and a message that
 * names the place, for example
 *     turbine.ini:12: bearing kzz_n_m must be > 0 (got -3e+07)
 * Passing err == NULL is allowed everywhere: the status is still returned.
 */
#ifndef TURBODIAG_ERROR_H
#define TURBODIAG_ERROR_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* X-macro: code, exit status of the programs, short description.
 * The exit statuses are documented in README.md ("Exit status"). */
#define TD_STATUS_TABLE(X)                                                   \
    X(TD_OK,          0, "success")                                          \
    X(TD_EUSAGE,      1, "invalid command-line usage")                       \
    X(TD_EINVAL,      2, "invalid argument or configuration value")          \
    X(TD_EIO,         3, "file could not be opened, read or written")        \
    X(TD_EFORMAT,     4, "malformed input data")                             \
    X(TD_ERANGE,      4, "input value out of the accepted range")            \
    X(TD_ESHORT,      4, "input too short for the requested analysis")       \
    X(TD_ENOMEM,      5, "out of memory")                                    \
    X(TD_ENOTCONV,    6, "nonlinear iteration did not converge")             \
    X(TD_EDIVERGED,   6, "simulation diverged")                              \
    X(TD_ESINGULAR,   6, "singular matrix")                                  \
    X(TD_EINTERNAL,   7, "internal error")                                   \
    X(TD_EINTERRUPT,  8, "interrupted by a signal")

typedef enum td_status {
#define TD_STATUS_ENUM(code, exitc, text) code,
    TD_STATUS_TABLE(TD_STATUS_ENUM)
#undef TD_STATUS_ENUM
    TD_STATUS_COUNT
} td_status;

/* Size of the message buffer; long enough for a path and a sentence. */
#define TD_ERROR_MSG_MAX 1024

typedef struct td_error {
    td_status code;                  /* TD_OK when nothing went wrong      */
    char msg[TD_ERROR_MSG_MAX];      /* NUL-terminated, "" when code==TD_OK */
} td_error;

/* Reset err to TD_OK with an empty message.  NULL-safe. */
void td_error_clear(td_error *err);

/* Record an error (printf-style message) and return code, so that callers
 * can write   return td_error_set(err, TD_EINVAL, "%s:%d: ...", ...);
 * NULL-safe: with err == NULL only the code is returned. */
td_status td_error_set(td_error *err, td_status code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Prefix an existing message, e.g. with the file name:  "x.wav: " + msg.
 * Keeps the code.  NULL-safe. */
void td_error_prefix(td_error *err, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Constant description of a status code (never NULL). */
const char *td_error_str(td_status code);

/* Program exit status for a status code, per the table above. */
int td_error_exit_code(td_status code);

#ifdef __cplusplus
}
#endif
#endif
