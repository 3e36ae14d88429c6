/* The MQTT client of the alarms (src/alarm/mqtt.c, the one user of
 * libmosquitto): a URL's parts, and a connection that publishes retained
 * QoS 1 messages, each wait bounded.  Private to src/alarm. */
#ifndef TD_ALARM_MQTT_H
#define TD_ALARM_MQTT_H

#include "turbodiag/error.h"

typedef struct td_alarm_mqtt_url {
    char host[256];
    int port;                      /* 1883 when the URL gives none        */
    char user[256];                /* "" for none                          */
    char password[256];
    int have_user, have_password;
} td_alarm_mqtt_url;

/* mqtt://[user[:password]@]host[:port]; TD_EUSAGE naming what is wrong. */
td_status td_alarm_mqtt_url_parse(const char *url, td_alarm_mqtt_url *u, td_error *err);

typedef struct td_alarm_mqtt td_alarm_mqtt;

/* A client for u (copied); nothing is connected.  NULL with err set. */
td_alarm_mqtt *td_alarm_mqtt_alloc(const td_alarm_mqtt_url *u, double timeout_s, td_error *err);

/* Publish payload on topic, retained, QoS 1, and wait for its PUBACK;
 * connects first when not connected (each wait at most timeout_s).
 * TD_EIO naming the broker when it cannot be reached or does not
 * acknowledge in time; the connection is then dropped, and the next
 * publication tries again. */
td_status td_alarm_mqtt_publish(td_alarm_mqtt *m, const char *topic, const char *payload,
                                td_error *err);

/* Disconnects (NULL-safe). */
void td_alarm_mqtt_free(td_alarm_mqtt *m);

#endif
