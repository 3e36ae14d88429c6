/* The MQTT client of the alarms (mqtt.h).  libmosquitto is used only here,
 * and loaded when the first client is made (src/dynlib): linked, it and
 * OpenSSL under it cost every run of the programs 3.5 ms of start
 * (docs/benchmarks.md, issue 23 item 10).
 *
 * The client runs its network loop in the caller's thread (mosquitto_loop)
 * only while it waits for the broker, each wait bounded by a deadline on
 * the monotonic clock: the connection (non-blocking TCP connect, then the
 * CONNACK) and each publication's PUBACK.  No thread, no reconnect timer:
 * a connection that fails is dropped and the next publication opens a new
 * one.  The session is clean (nothing is queued in the broker for us) and
 * the client id names the host and process, so two runs never take over
 * each other's session. */
#define _POSIX_C_SOURCE 200809L
#include "mqtt.h"

#include <mosquitto.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "dynlib/dynlib.h"

/* MQTT's keep-alive in the CONNECT packet: the broker drops a client
 * silent for 1.5 times this.  Connections live for one scan at most
 * between publications, so the broker's own default (60 s) serves. */
#define MQTT_KEEPALIVE_S 60

/* The functions of libmosquitto, with mosquitto.h's prototypes, by the
 * soname the build linked against (TD_MOSQUITTO_SONAME).  Written once by
 * td_dynlib_ensure under mq_lib's lock and read only after. */
#ifndef TD_MOSQUITTO_SONAME
#error "TD_MOSQUITTO_SONAME must name libmosquitto's soname (the Makefile passes it)"
#endif
static struct {
    __typeof__(mosquitto_connack_string) *mosquitto_connack_string;
    __typeof__(mosquitto_connect_async) *mosquitto_connect_async;
    __typeof__(mosquitto_connect_callback_set) *mosquitto_connect_callback_set;
    __typeof__(mosquitto_destroy) *mosquitto_destroy;
    __typeof__(mosquitto_disconnect) *mosquitto_disconnect;
    __typeof__(mosquitto_lib_cleanup) *mosquitto_lib_cleanup;
    __typeof__(mosquitto_lib_init) *mosquitto_lib_init;
    __typeof__(mosquitto_loop) *mosquitto_loop;
    __typeof__(mosquitto_new) *mosquitto_new;
    __typeof__(mosquitto_publish) *mosquitto_publish;
    __typeof__(mosquitto_publish_callback_set) *mosquitto_publish_callback_set;
    __typeof__(mosquitto_strerror) *mosquitto_strerror;
    __typeof__(mosquitto_username_pw_set) *mosquitto_username_pw_set;
} mq;
static const td_dynlib_symbol mq_syms[] = {
    TD_DYNLIB_SYM(mq, mosquitto_connack_string),
    TD_DYNLIB_SYM(mq, mosquitto_connect_async),
    TD_DYNLIB_SYM(mq, mosquitto_connect_callback_set),
    TD_DYNLIB_SYM(mq, mosquitto_destroy),
    TD_DYNLIB_SYM(mq, mosquitto_disconnect),
    TD_DYNLIB_SYM(mq, mosquitto_lib_cleanup),
    TD_DYNLIB_SYM(mq, mosquitto_lib_init),
    TD_DYNLIB_SYM(mq, mosquitto_loop),
    TD_DYNLIB_SYM(mq, mosquitto_new),
    TD_DYNLIB_SYM(mq, mosquitto_publish),
    TD_DYNLIB_SYM(mq, mosquitto_publish_callback_set),
    TD_DYNLIB_SYM(mq, mosquitto_strerror),
    TD_DYNLIB_SYM(mq, mosquitto_username_pw_set),
};
static td_dynlib mq_lib = TD_DYNLIB_INIT(TD_MOSQUITTO_SONAME, "MQTT alarms", "libmosquitto1", mq_syms);

struct td_alarm_mqtt {
    td_alarm_mqtt_url url;
    double timeout_s;
    struct mosquitto *mosq;
    bool connected;
    int connack;                   /* -1 while waiting for CONNACK         */
    int acked_mid;                 /* the last PUBACK's message id         */
};

td_status td_alarm_mqtt_url_parse(const char *url, td_alarm_mqtt_url *u, td_error *err)
{
    memset(u, 0, sizeof *u);
    u->port = 1883;
    static const char scheme[] = "mqtt://";
    if (strncmp(url, scheme, sizeof scheme - 1) != 0)
        return td_error_set(err, TD_EUSAGE,
                            "--mqtt \"%s\": expected mqtt://[user[:password]@]host[:port] "
                            "(mqtts is not supported)",
                            url);
    const char *p = url + sizeof scheme - 1;
    const char *at = strrchr(p, '@');
    if (at != NULL) {
        const char *colon = memchr(p, ':', (size_t)(at - p));
        size_t ulen = (size_t)((colon != NULL ? colon : at) - p);
        if (ulen == 0 || ulen >= sizeof u->user)
            return td_error_set(err, TD_EUSAGE, "--mqtt: the user name before @ is %s",
                                ulen == 0 ? "empty" : "too long");
        memcpy(u->user, p, ulen);
        u->have_user = 1;
        if (colon != NULL) {
            size_t plen = (size_t)(at - colon - 1);
            if (plen >= sizeof u->password)
                return td_error_set(err, TD_EUSAGE, "--mqtt: the password is too long");
            memcpy(u->password, colon + 1, plen);
            u->have_password = 1;
        }
        p = at + 1;
    }
    const char *colon = strrchr(p, ':');
    size_t hlen = colon != NULL ? (size_t)(colon - p) : strlen(p);
    if (hlen == 0 || hlen >= sizeof u->host || memchr(p, '/', hlen) != NULL)
        return td_error_set(err, TD_EUSAGE,
                            "--mqtt \"%s\": expected a host name after mqtt:// (and no path)", url);
    memcpy(u->host, p, hlen);
    if (colon != NULL) {
        char *end = NULL;
        long port = strtol(colon + 1, &end, 10);
        if (end == colon + 1 || *end != '\0' || port < 1 || port > 65535)
            return td_error_set(err, TD_EUSAGE,
                                "--mqtt \"%s\": the port must be a number 1..65535 (got \"%s\")",
                                url, colon + 1);
        u->port = (int)port;
    }
    return TD_OK;
}

static void on_connect(struct mosquitto *mosq, void *obj, int rc)
{
    (void)mosq;
    td_alarm_mqtt *m = obj;
    m->connack = rc;
    m->connected = rc == 0;
}

static void on_publish(struct mosquitto *mosq, void *obj, int mid)
{
    (void)mosq;
    ((td_alarm_mqtt *)obj)->acked_mid = mid;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

td_alarm_mqtt *td_alarm_mqtt_alloc(const td_alarm_mqtt_url *u, double timeout_s, td_error *err)
{
    if (td_dynlib_ensure(&mq_lib, err) != TD_OK)
        return NULL;
    td_alarm_mqtt *m = calloc(1, sizeof *m);
    if (m == NULL) {
        td_error_set(err, TD_ENOMEM, "out of memory for the MQTT client");
        return NULL;
    }
    m->url = *u;
    m->timeout_s = timeout_s;
    mq.mosquitto_lib_init();
    return m;
}

static void drop(td_alarm_mqtt *m)
{
    if (m->mosq != NULL) {
        if (m->connected) {
            mq.mosquitto_disconnect(m->mosq);
            mq.mosquitto_loop(m->mosq, 0, 1); /* the DISCONNECT goes out */
        }
        mq.mosquitto_destroy(m->mosq);
    }
    m->mosq = NULL;
    m->connected = false;
}

/* What a wait waits for. */
typedef enum { WAIT_CONNACK, WAIT_PUBACK } wait_kind;

/* Run the network loop until the CONNACK (or the PUBACK of message mid)
 * arrives, at most timeout_s: MOSQ_ERR_SUCCESS, the loop's error, or
 * MOSQ_ERR_KEEPALIVE with *timed_out set. */
static int wait_for(td_alarm_mqtt *m, wait_kind k, int mid, bool *timed_out)
{
    double deadline = now_s() + m->timeout_s;
    *timed_out = false;
    for (;;) {
        if (k == WAIT_CONNACK ? m->connack >= 0 : m->acked_mid == mid)
            return MOSQ_ERR_SUCCESS;
        double left = deadline - now_s();
        if (left <= 0) {
            *timed_out = true;
            return MOSQ_ERR_KEEPALIVE;
        }
        int rc = mq.mosquitto_loop(m->mosq, (int)(left * 1000.0) + 1, 1);
        if (rc != MOSQ_ERR_SUCCESS)
            return rc;
    }
}

static td_status broker_error(td_alarm_mqtt *m, td_error *err, const char *what, int rc,
                              bool timed_out)
{
    td_status st = td_error_set(err, TD_EIO, "MQTT broker %s:%d: %s: %s", m->url.host,
                                m->url.port, what,
                                timed_out ? "no answer in time" : mq.mosquitto_strerror(rc));
    drop(m);
    return st;
}

static td_status connect_broker(td_alarm_mqtt *m, td_error *err)
{
    char id[64], host[40] = "";
    gethostname(host, sizeof host - 1);
    snprintf(id, sizeof id, "turbodiag-%.30s-%ld", host, (long)getpid());
    m->mosq = mq.mosquitto_new(id, true, m);
    if (m->mosq == NULL)
        return td_error_set(err, TD_ENOMEM, "MQTT: no client (out of memory)");
    mq.mosquitto_connect_callback_set(m->mosq, on_connect);
    mq.mosquitto_publish_callback_set(m->mosq, on_publish);
    if (m->url.have_user &&
        mq.mosquitto_username_pw_set(m->mosq, m->url.user,
                                  m->url.have_password ? m->url.password : NULL) != MOSQ_ERR_SUCCESS)
        return broker_error(m, err, "user name", MOSQ_ERR_INVAL, false);
    m->connack = -1;
    /* Non-blocking: the TCP connection completes inside the bounded loop
     * (a name lookup still blocks for the resolver's own time). */
    int rc = mq.mosquitto_connect_async(m->mosq, m->url.host, m->url.port, MQTT_KEEPALIVE_S);
    if (rc != MOSQ_ERR_SUCCESS)
        return broker_error(m, err, "cannot connect", rc, false);
    bool timed_out;
    if ((rc = wait_for(m, WAIT_CONNACK, 0, &timed_out)) != MOSQ_ERR_SUCCESS)
        return broker_error(m, err, "cannot connect", rc, timed_out);
    if (!m->connected) {
        td_status st = td_error_set(err, TD_EIO, "MQTT broker %s:%d: connection refused: %s",
                                    m->url.host, m->url.port,
                                    mq.mosquitto_connack_string(m->connack));
        drop(m);
        return st;
    }
    return TD_OK;
}

td_status td_alarm_mqtt_publish(td_alarm_mqtt *m, const char *topic, const char *payload,
                                td_error *err)
{
    if (!m->connected) {
        drop(m);
        td_status st = connect_broker(m, err);
        if (st != TD_OK)
            return st;
    }
    int mid = 0;
    m->acked_mid = -1;
    size_t len = strlen(payload);
    if (len > 268435455u) /* MQTT's largest packet */
        return td_error_set(err, TD_EINVAL, "MQTT: message of %zu bytes is too long", len);
    int rc = mq.mosquitto_publish(m->mosq, &mid, topic, (int)len, payload, 1, true);
    if (rc != MOSQ_ERR_SUCCESS)
        return broker_error(m, err, "cannot publish", rc, false);
    bool timed_out;
    if ((rc = wait_for(m, WAIT_PUBACK, mid, &timed_out)) != MOSQ_ERR_SUCCESS)
        return broker_error(m, err, timed_out ? "no PUBACK for the message" : "connection lost "
                            "before the PUBACK", rc, timed_out);
    return TD_OK;
}

void td_alarm_mqtt_free(td_alarm_mqtt *m)
{
    if (m == NULL)
        return;
    drop(m);
    mq.mosquitto_lib_cleanup();
    free(m);
}
