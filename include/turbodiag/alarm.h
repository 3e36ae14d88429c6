/*
 * Alarms where plants look (issue 25): each analysed recording's verdict
 * is compared with the sensor's previous one, and a verdict that changed
 * is published on MQTT (libmosquitto, used only in src/alarm/mqtt.c) as a
 * retained QoS 1 message on PREFIX/<machine>/<sensor>, and/or given on its
 * standard input to a command (--on-alarm).  docs/diagnose.md "Alarms"
 * states the message, the topics and the change semantics.
 *
 * The previous verdict of a sensor is, in this order: the one this object
 * last saw for it (td_alarm_post of an earlier recording of the same
 * machine and sensor), else, with a history, the entry of that machine and
 * sensor with the latest recording time among those stored before
 * td_alarm_alloc (td_history_previous_levels), else none: the first
 * verdict of a sensor nothing is known of is news, and published.  A
 * verdict is its overall level (ok, watch, alert, unknown: an unknown is
 * not an ok) and the faults raised with their levels; it changed when
 * either differs.
 *
 * Delivery never fails the diagnosis: a broker that cannot be reached in
 * time, a refused publication, a command that fails or hangs are warnings
 * in the td_alarm_outcome (with the message that was not delivered), for
 * the program to print.  The library prints nothing.
 *
 * Usage, FFTW-like: td_alarm_alloc once (after the history exists, so that
 * only earlier entries count), td_alarm_post once per analysed recording
 * in the order the recordings are reported, td_alarm_free (NULL-safe).
 * One object is used by one thread.
 */
#ifndef TURBODIAG_ALARM_H
#define TURBODIAG_ALARM_H

#include <stdbool.h>
#include <stddef.h>

#include "turbodiag/error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The bound on each wait for the broker (TCP connection and CONNACK; each
 * PUBACK) and on an --on-alarm command, when the config gives none.  A
 * broker on the plant's network answers in milliseconds; five seconds is
 * far beyond a working one and keeps a scan moving when it is down. */
#define TD_ALARM_TIMEOUT_S 5.0
/* The most warnings one post reports (connection, publication, command). */
#define TD_ALARM_WARNINGS_MAX 4
#define TD_ALARM_TOPIC_MAX 2048

typedef struct td_alarm_config {
    /* mqtt://[user[:password]@]host[:port] (port 1883 by default); NULL:
     * no MQTT.  topic_prefix is required with it: one or more topic levels
     * without + or # (and not starting with $). */
    const char *mqtt_url;
    const char *topic_prefix;
    /* A command line run by /bin/sh -c for each changed verdict, the
     * message on its standard input; NULL: none.  Nothing of a recording
     * is put into the command line: names reach it only in the message and
     * in the environment (TD_ALARM_MACHINE, TD_ALARM_SENSOR, TD_ALARM_LEVEL,
     * TD_ALARM_PREVIOUS_LEVEL, TD_ALARM_RECORDING, TD_ALARM_TOPIC). */
    const char *on_alarm;
    /* The history the recordings are appended to (it must exist when the
     * object is allocated); NULL: the previous verdicts are only those
     * this object sees. */
    const char *history_path;
    double timeout_s;              /* 0: TD_ALARM_TIMEOUT_S                */
} td_alarm_config;

void td_alarm_config_init(td_alarm_config *c);

typedef struct td_alarm td_alarm;

/* Check the config (URL, prefix) and read what the history holds now.
 * Nothing is connected yet: the broker is reached at the first change, so
 * that a run without one needs no broker.  NULL with err set (TD_EUSAGE
 * for a bad URL or prefix, the history's status otherwise). */
td_alarm *td_alarm_alloc(const td_alarm_config *c, td_error *err);

/* What one post did; filled by td_alarm_post. */
typedef struct td_alarm_outcome {
    bool changed;                  /* the verdict differs: alarms sent     */
    char level[16];                /* the overall level now                */
    char previous[16];             /* before; "" when none was known       */
    const char *previous_from;     /* "memory", "history" or "none"        */
    char topic[TD_ALARM_TOPIC_MAX]; /* "" without MQTT                     */
    bool published;                /* the broker acknowledged it (PUBACK)  */
    bool command_run;              /* --on-alarm was started               */
    int command_status;            /* its exit status; -1: killed (timeout
                                      or signal, said in a warning)        */
    bool delivered;                /* changed, and every channel took it:
                                      the PUBACK came, the command exited 0 */
    /* The message (valid until the next post or td_alarm_free); NULL when
     * nothing changed. */
    const char *message;
    size_t nwarnings;
    char warnings[TD_ALARM_WARNINGS_MAX][TD_ERROR_MSG_MAX];
} td_alarm_outcome;

/* Post one analysed recording: json_line is its line as
 * td_report_write_json_line wrote it (status "ok"), with or without the
 * newline.  TD_OK whenever the line was understood, whatever the delivery
 * (see the outcome's warnings); TD_EFORMAT for a line that is no analysed
 * recording's (a failed recording has no verdict to compare), TD_ENOMEM. */
td_status td_alarm_post(td_alarm *a, const char *json_line, td_alarm_outcome *out,
                        td_error *err);

void td_alarm_free(td_alarm *a);

/* The topic level of a machine or sensor name into dst[n]: the name with
 * every byte that MQTT topics reserve or that could be misread (+ # / %,
 * control bytes, bytes above 0x7e) written %XX, and "" as "%00" (no name
 * ever escapes to it).  Returns the length, or -1 when it does not fit. */
int td_alarm_topic_level(const char *name, char *dst, size_t n);

#ifdef __cplusplus
}
#endif
#endif
