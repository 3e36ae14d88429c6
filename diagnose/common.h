/* Shared by the diagnose subcommands: messages and exit codes. */
#ifndef TD_DIAGNOSE_COMMON_H
#define TD_DIAGNOSE_COMMON_H

#include <signal.h>
#include <stdio.h>
#include "turbodiag/error.h"
#include "turbodiag/ofile.h"
#include "turbodiag/pipeline.h"

/* Name the subcommand being run ("scan"; NULL for the default analysis):
 * diag_usage_error's hint then points to "diagnose scan --help".  Called
 * once by main() before it dispatches; name must outlive the run. */
void diag_set_subcommand(const char *name);

/* The subcommands with one line each, for diagnose --help (main.c). */
void diag_print_subcommands(FILE *f);

/* Print "diagnose: <message>" and a hint, return the usage exit status. */
#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
int diag_usage_error(const char *fmt, ...);

/* Parse an option's decimal number within [lo, hi]; prints one message
 * (why the text is no number, or the range) and returns -1 if not.  opt is
 * the option's name without dashes ("speed-rpm", "j"). */
int diag_opt_number(const char *opt, const char *text, double lo, double hi, double *out);

/* Refuse, before anything is read, an output that is the same file as an
 * input or another output (td_ofile_check_roles); prints the message and
 * returns its exit status, or returns 0 when every output is distinct. */
int diag_check_paths(const td_ofile_role outputs[], size_t n_out, const td_ofile_role inputs[],
                     size_t n_in);

/* The same for a whole number in [lo, hi]. */
int diag_opt_whole(const char *opt, const char *text, long lo, long hi, long *out);

/* Exactly n decimal numbers separated by sep ("1.8,4.5,11.2"); form names
 * them for the message ("AB,BC,CD in mm/s").  Prints and returns -1 if
 * the text is anything else. */
int diag_opt_numbers(const char *opt, const char *text, char sep, size_t n, const char *form,
                     double *out);

/* FILE:CH -> the path (into buf[n]) and the channel (1..1024); without a
 * numeric suffix, channel 1.  -1 when the channel is out of range or the
 * path does not fit. */
int diag_split_channel(const char *arg, char *buf, size_t n, int *ch);

/* Print the error and return its exit status. */
int diag_fail(const td_error *err);

/* The one signal discipline of both programs (turbodiag/interrupt.h),
 * installed by main() for every subcommand: SIGINT, SIGTERM and SIGHUP
 * remove the temporaries of the outputs being written (td_ofile registers
 * them) and end the run with exit 8; SIGXFSZ becomes a "File too large"
 * write error, exit 3.  A subcommand that runs children (scan) installs
 * its own handler over it, which forwards the signal to them. */
void diag_catch_signals(void);

/* Hold SIGINT, SIGTERM and SIGHUP while outputs are written (restore with
 * sigprocmask(SIG_SETMASK, old, NULL)), so that an interrupted run leaves
 * each output whole or absent. */
void diag_hold_signals(sigset_t *old);

/* Print the analysis warnings of a pipeline run (the recording's, then
 * the baseline's it analysed) as "diagnose: warning: PATH: ...". */
void diag_print_warnings(const td_pipeline_result *run);

/* Subcommands: argv[0] is the subcommand name. */
int diag_cmd_analyze(int argc, char **argv);
int diag_cmd_positions(int argc, char **argv);
int diag_cmd_orbit(int argc, char **argv);
int diag_cmd_compare(int argc, char **argv);
int diag_cmd_scan(int argc, char **argv);
int diag_cmd_watch(int argc, char **argv);
int diag_cmd_trend(int argc, char **argv);
int diag_cmd_bode(int argc, char **argv);
int diag_cmd_machine(int argc, char **argv);
int diag_cmd_phase(int argc, char **argv);
int diag_cmd_baseline(int argc, char **argv);
int diag_cmd_fit(int argc, char **argv);

#endif
