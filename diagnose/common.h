/* Shared by the diagnose subcommands: messages and exit codes. */
#ifndef TD_DIAGNOSE_COMMON_H
#define TD_DIAGNOSE_COMMON_H

#include <signal.h>
#include "turbodiag/error.h"
#include "turbodiag/ofile.h"

/* Print "diagnose: <message>" and a hint, return the usage exit status. */
#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
int diag_usage_error(const char *fmt, ...);

/* Parse an option's number within [lo, hi]; prints and returns -1 if not. */
int diag_opt_number(const char *opt, const char *text, double lo, double hi, double *out);

/* Refuse, before anything is read, an output that is the same file as an
 * input or another output (td_ofile_check_roles); prints the message and
 * returns its exit status, or returns 0 when every output is distinct. */
int diag_check_paths(const td_ofile_role outputs[], size_t n_out, const td_ofile_role inputs[],
                     size_t n_in);

/* Print the error and return its exit status. */
int diag_fail(const td_error *err);

/* Hold SIGINT, SIGTERM and SIGHUP while outputs are written (restore with
 * sigprocmask(SIG_SETMASK, old, NULL)), so that an interrupted run leaves
 * each output whole or absent. */
void diag_hold_signals(sigset_t *old);

/* Subcommands: argv[0] is the subcommand name. */
int diag_cmd_analyze(int argc, char **argv);
int diag_cmd_positions(int argc, char **argv);
int diag_cmd_orbit(int argc, char **argv);
int diag_cmd_compare(int argc, char **argv);
int diag_cmd_scan(int argc, char **argv);
int diag_cmd_trend(int argc, char **argv);
int diag_cmd_bode(int argc, char **argv);

#endif
