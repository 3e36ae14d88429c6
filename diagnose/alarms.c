/* The alarm options and messages shared by scan and the single analysis
 * (alarms.h); the library does the work (turbodiag/alarm.h). */
#define _POSIX_C_SOURCE 200809L
#include "alarms.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common.h"
#include "turbodiag/report.h"

const char diag_alarm_usage[] =
    "  --mqtt URL           publish each changed verdict on MQTT, retained, QoS 1:\n"
    "                       mqtt://[user[:password]@]host[:port] (port 1883)\n"
    "  --topic PREFIX       the topics: PREFIX/<machine>/<sensor> (docs/diagnose.md)\n"
    "  --on-alarm CMD       run CMD (/bin/sh -c) for each changed verdict, the JSON\n"
    "                       message on its standard input\n"
    "  --alarm-timeout S    bound on each wait for the broker and on CMD (default 5)\n";

int diag_alarm_option(td_alarm_config *c, int opt, const char *arg)
{
    switch (opt) {
    case DIAG_OPT_MQTT:
        c->mqtt_url = arg;
        return 1;
    case DIAG_OPT_TOPIC:
        c->topic_prefix = arg;
        return 1;
    case DIAG_OPT_ON_ALARM:
        if (arg[0] == '\0')
            return diag_usage_error("--on-alarm needs a command"), -1;
        c->on_alarm = arg;
        return 1;
    case DIAG_OPT_ALARM_TIMEOUT:
        return diag_opt_number("alarm-timeout", arg, 0.01, 3600, &c->timeout_s) != 0 ? -1 : 1;
    default:
        return 0;
    }
}

bool diag_alarm_wanted(const td_alarm_config *c)
{
    return c->mqtt_url != NULL || c->topic_prefix != NULL || c->on_alarm != NULL;
}

int diag_alarm_open(td_alarm_config *c, const char *history_path, td_alarm **out)
{
    *out = NULL;
    if (!diag_alarm_wanted(c))
        return 0;
    c->history_path = history_path;
    td_error err;
    td_error_clear(&err);
    if ((*out = td_alarm_alloc(c, &err)) == NULL)
        return err.code == TD_EUSAGE ? diag_usage_error("%s", err.msg) : diag_fail(&err);
    return 0;
}

/* Print text with its control characters escaped (names come from files). */
static void print_escaped(const char *prefix, const char *text)
{
    size_t n = td_report_escape_text(NULL, 0, text) + 1;
    char *e = malloc(n);
    if (e != NULL)
        td_report_escape_text(e, n, text);
    fprintf(stderr, "%s%s\n", prefix, e != NULL ? e : "(out of memory)");
    free(e);
}

void diag_alarm_post(td_alarm *a, const char *json_line, const char *what)
{
    td_alarm_outcome out;
    td_error err;
    td_error_clear(&err);
    char prefix[64];
    if (td_alarm_post(a, json_line, &out, &err) != TD_OK) {
        snprintf(prefix, sizeof prefix, "diagnose: %s%salarm: warning: ", what ? what : "",
                 what ? ": " : "");
        print_escaped(prefix, err.msg);
        return;
    }
    snprintf(prefix, sizeof prefix, "diagnose: %s%swarning: ", what ? what : "", what ? ": " : "");
    for (size_t i = 0; i < out.nwarnings; i++)
        print_escaped(prefix, out.warnings[i]);
    if (out.changed && out.message != NULL && !out.delivered) {
        snprintf(prefix, sizeof prefix, "diagnose: %s%salarm not delivered: ", what ? what : "",
                 what ? ": " : "");
        print_escaped(prefix, out.message);
    }
}

void diag_alarm_post_report(td_alarm *a, const td_report *rep, const char *verdict,
                            const char *what)
{
    char *line = NULL;
    size_t len = 0;
    FILE *mem = open_memstream(&line, &len);
    td_error err;
    td_error_clear(&err);
    td_status st = mem != NULL ? td_report_write_json_line(rep, verdict, mem, &err)
                               : td_error_set(&err, TD_ENOMEM, "out of memory");
    if (mem != NULL)
        fclose(mem);
    if (st == TD_OK) {
        diag_alarm_post(a, line, what);
    } else {
        char prefix[64];
        snprintf(prefix, sizeof prefix, "diagnose: %s%salarm: warning: ", what ? what : "",
                 what ? ": " : "");
        print_escaped(prefix, err.msg);
    }
    free(line);
}
