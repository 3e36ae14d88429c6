/* --mqtt URL --topic PREFIX --on-alarm CMD --alarm-timeout S: the alarms on
 * changed verdicts (turbodiag/alarm.h) of scan and of a single recording,
 * their options and the printing of what a post did. */
#ifndef TD_DIAGNOSE_ALARMS_H
#define TD_DIAGNOSE_ALARMS_H

#include <getopt.h>
#include <stdbool.h>

#include "turbodiag/alarm.h"
#include "turbodiag/report.h"

enum {
    DIAG_OPT_MQTT = 700,
    DIAG_OPT_TOPIC,
    DIAG_OPT_ON_ALARM,
    DIAG_OPT_ALARM_TIMEOUT
};

#define DIAG_ALARM_LONG_OPTIONS                                          \
    {"mqtt", required_argument, NULL, DIAG_OPT_MQTT},                    \
    {"topic", required_argument, NULL, DIAG_OPT_TOPIC},                  \
    {"on-alarm", required_argument, NULL, DIAG_OPT_ON_ALARM},            \
    {"alarm-timeout", required_argument, NULL, DIAG_OPT_ALARM_TIMEOUT}

extern const char diag_alarm_usage[];

/* Handle one alarm option (1), not one (0), a bad value (-1, printed). */
int diag_alarm_option(td_alarm_config *c, int opt, const char *arg);

/* Whether any alarm was asked for. */
bool diag_alarm_wanted(const td_alarm_config *c);

/* The alarm object for c over the history at history_path (NULL: none),
 * or *out NULL when no alarm was asked for: 0, or the exit status with the
 * refusal printed (a bad --mqtt URL or topic is a usage error).  Made once
 * the history exists: its entries so far are the previous verdicts. */
int diag_alarm_open(td_alarm_config *c, const char *history_path, td_alarm **out);

/* Post one analysed recording's JSON line and print, on standard error,
 * each warning and, when the message reached neither the broker nor the
 * command, the message itself ("diagnose: alarm: not delivered: {...}"),
 * so that no change is lost silently.  what names the subcommand
 * ("scan"; NULL for the single analysis). */
void diag_alarm_post(td_alarm *a, const char *json_line, const char *what);

/* The same for a report of one recording (its JSON line is written here,
 * as scan writes it, with verdict as the overall verdict). */
void diag_alarm_post_report(td_alarm *a, const td_report *rep, const char *verdict,
                            const char *what);

#endif
