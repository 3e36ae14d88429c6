/* Alarms on changed verdicts (turbodiag/alarm.h): the previous verdict of
 * each sensor, the message, the MQTT publication (mqtt.c) and the
 * --on-alarm command. */
#define _DEFAULT_SOURCE /* timegm, realpath */
#include "turbodiag/alarm.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "mqtt.h"
#include "turbodiag/history.h"
#include "turbodiag/report.h"
#include "turbodiag/rules.h"

extern char **environ;

/* What this object last saw of one sensor. */
typedef struct seen {
    char *machine, *sensor;
    char *state;                   /* canonical verdict, see state_text    */
    char level[16];
} seen;

struct td_alarm {
    char *prefix, *on_alarm;
    double timeout_s;
    td_alarm_mqtt *mqtt;
    td_history *history;
    long long before_id;           /* entries stored before the alloc      */
    seen *seen;
    size_t nseen, capseen;
    char *message;
};

void td_alarm_config_init(td_alarm_config *c)
{
    memset(c, 0, sizeof *c);
    c->timeout_s = TD_ALARM_TIMEOUT_S;
}

int td_alarm_topic_level(const char *name, char *dst, size_t n)
{
    static const char hex[] = "0123456789ABCDEF";
    if (name[0] == '\0')
        return snprintf(dst, n, "%%00") < (int)n ? 3 : -1; /* no name escapes to it */
    size_t k = 0;
    for (const unsigned char *p = (const unsigned char *)name; *p != '\0'; p++) {
        bool keep = *p >= 0x20 && *p < 0x7f && *p != '+' && *p != '#' && *p != '/' && *p != '%';
        if (k + (keep ? 1 : 3) >= n)
            return -1;
        if (keep) {
            dst[k++] = (char)*p;
        } else {
            dst[k++] = '%';
            dst[k++] = hex[*p >> 4];
            dst[k++] = hex[*p & 15];
        }
    }
    dst[k] = '\0';
    return (int)k;
}

/* The prefix: levels of printable text without the wildcards, not a
 * system topic, no empty level at either end. */
static td_status check_prefix(const char *p, td_error *err)
{
    size_t n = strlen(p);
    if (n == 0 || p[0] == '/' || p[n - 1] == '/' || p[0] == '$' || n > TD_ALARM_TOPIC_MAX / 2)
        return td_error_set(err, TD_EUSAGE,
                            "--topic \"%s\": expected topic levels like plant/vibration (not "
                            "empty, no / at either end, not starting with $)",
                            p);
    for (const unsigned char *c = (const unsigned char *)p; *c; c++)
        if (*c == '+' || *c == '#' || *c < 0x20 || *c == 0x7f)
            return td_error_set(err, TD_EUSAGE,
                                "--topic \"%s\": + # and control characters are not allowed "
                                "in a topic MQTT publishes to",
                                p);
    return TD_OK;
}

void td_alarm_free(td_alarm *a)
{
    if (a == NULL)
        return;
    td_alarm_mqtt_free(a->mqtt);
    td_history_close(a->history);
    for (size_t i = 0; i < a->nseen; i++) {
        free(a->seen[i].machine);
        free(a->seen[i].sensor);
        free(a->seen[i].state);
    }
    free(a->seen);
    free(a->prefix);
    free(a->on_alarm);
    free(a->message);
    free(a);
}

td_alarm *td_alarm_alloc(const td_alarm_config *c, td_error *err)
{
    if ((c->mqtt_url != NULL) != (c->topic_prefix != NULL)) {
        td_error_set(err, TD_EUSAGE, "--mqtt and --topic go together");
        return NULL;
    }
    if (c->timeout_s < 0 || !isfinite(c->timeout_s)) {
        td_error_set(err, TD_EUSAGE, "alarm timeout must be a positive number of seconds");
        return NULL;
    }
    td_alarm_mqtt_url url;
    if (c->mqtt_url != NULL && (td_alarm_mqtt_url_parse(c->mqtt_url, &url, err) != TD_OK ||
                                check_prefix(c->topic_prefix, err) != TD_OK))
        return NULL;
    td_alarm *a = calloc(1, sizeof *a);
    if (a == NULL) {
        td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
        return NULL;
    }
    a->timeout_s = c->timeout_s > 0 ? c->timeout_s : TD_ALARM_TIMEOUT_S;
    bool oom = (c->topic_prefix != NULL && (a->prefix = strdup(c->topic_prefix)) == NULL) ||
               (c->on_alarm != NULL && (a->on_alarm = strdup(c->on_alarm)) == NULL);
    if (oom) {
        td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
        td_alarm_free(a);
        return NULL;
    }
    if (c->mqtt_url != NULL && (a->mqtt = td_alarm_mqtt_alloc(&url, a->timeout_s, err)) == NULL) {
        td_alarm_free(a);
        return NULL;
    }
    if (c->history_path != NULL) {
        a->history = td_history_open(c->history_path, err);
        if (a->history == NULL || td_history_last_id(a->history, &a->before_id, err) != TD_OK) {
            td_alarm_free(a);
            return NULL;
        }
    }
    return a;
}

/* The verdict as one text: the overall level, then each raised fault
 * (watch or alert) with its level in the rules' own order, so that a
 * verdict from a JSON line and one from the history compare equal. */
static void state_text(const char *verdict, size_t n, const char (*fault)[TD_RULES_NAME_MAX],
                       const char (*level)[16], char *dst, size_t cap)
{
    size_t k = (size_t)snprintf(dst, cap, "%s", verdict);
    for (int f = 0; f < TD_RULES_FAULT_COUNT && k < cap; f++) {
        const char *name = td_rules_fault_name((td_rules_fault)f);
        for (size_t i = 0; i < n; i++)
            if (strcmp(fault[i], name) == 0 &&
                (strcmp(level[i], "watch") == 0 || strcmp(level[i], "alert") == 0))
                k += (size_t)snprintf(dst + k, cap - k, ";%s=%s", name, level[i]);
    }
}

static seen *find_seen(td_alarm *a, const char *machine, const char *sensor)
{
    for (size_t i = 0; i < a->nseen; i++)
        if (strcmp(a->seen[i].machine, machine) == 0 && strcmp(a->seen[i].sensor, sensor) == 0)
            return &a->seen[i];
    return NULL;
}

static td_status remember(td_alarm *a, const char *machine, const char *sensor, const char *state,
                          const char *level, td_error *err)
{
    seen *s = find_seen(a, machine, sensor);
    if (s == NULL) {
        if (a->nseen == a->capseen) {
            size_t cap = a->capseen ? 2 * a->capseen : 16;
            seen *g = realloc(a->seen, cap * sizeof *g);
            if (g == NULL)
                return td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
            a->seen = g;
            a->capseen = cap;
        }
        s = &a->seen[a->nseen];
        memset(s, 0, sizeof *s);
        s->machine = strdup(machine);
        s->sensor = strdup(sensor);
        if (s->machine == NULL || s->sensor == NULL) {
            free(s->machine);
            free(s->sensor);
            return td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
        }
        a->nseen++;
    }
    char *t = strdup(state);
    if (t == NULL)
        return td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
    free(s->state);
    s->state = t;
    snprintf(s->level, sizeof s->level, "%s", level);
    return TD_OK;
}

static void warn(td_alarm_outcome *out, const char *fmt, ...)
{
    if (out->nwarnings == TD_ALARM_WARNINGS_MAX)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(out->warnings[out->nwarnings], sizeof out->warnings[0], fmt, ap);
    va_end(ap);
    out->nwarnings++;
}

/* The sensor's name when the line gives none: the recording's file name
 * without its extension (each file then is its own sensor). */
static void sensor_from_path(const char *path, char *dst, size_t n)
{
    const char *base = strrchr(path, '/');
    base = base != NULL ? base + 1 : path;
    const char *dot = strrchr(base, '.');
    size_t len = dot != NULL && dot != base ? (size_t)(dot - base) : strlen(base);
    snprintf(dst, n, "%.*s", (int)len, base);
}

/* "2026-03-04 05:06:07 UTC" (td_report_utc_text) back to Unix seconds. */
static bool parse_utc(const char *text, double *t_s)
{
    struct tm tm;
    memset(&tm, 0, sizeof tm);
    if (sscanf(text, "%d-%d-%d %d:%d:%d UTC", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
               &tm.tm_min, &tm.tm_sec) != 6)
        return false;
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    *t_s = (double)timegm(&tm);
    return true;
}

/* Write all of buf to fd before the deadline; SIGPIPE held and a pending
 * one taken back, so that a command that closes its input early is an
 * error here, not the end of the program. */
static int write_all(int fd, const char *buf, size_t len, double timeout_s)
{
    sigset_t pipe_set, old;
    sigemptyset(&pipe_set);
    sigaddset(&pipe_set, SIGPIPE);
    pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
    int rc = 0;
    size_t off = 0;
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    while (off < len && rc == 0) {
        struct timespec t1;
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double left = timeout_s - ((double)(t1.tv_sec - t0.tv_sec) +
                                   1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
        struct pollfd p = {.fd = fd, .events = POLLOUT};
        int pr = left > 0 ? poll(&p, 1, (int)(left * 1000.0) + 1) : 0;
        if (pr < 0 && errno == EINTR)
            continue;
        if (pr <= 0) {
            rc = pr == 0 ? ETIMEDOUT : errno;
            break;
        }
        ssize_t w = write(fd, buf + off, len - off);
        if (w < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (w < 0)
            rc = errno;
        else
            off += (size_t)w;
    }
    sigset_t pending;
    struct timespec zero = {0, 0};
    if (sigpending(&pending) == 0 && sigismember(&pending, SIGPIPE))
        sigtimedwait(&pipe_set, NULL, &zero);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    return rc;
}

/* Wait for the command's process at most timeout_s (a pidfd, so no
 * polling); kill its process group when it is not done by then. */
static int wait_command(pid_t pid, double timeout_s, bool *killed)
{
    *killed = false;
    int pfd = (int)syscall(SYS_pidfd_open, pid, 0);
    if (pfd >= 0) {
        struct pollfd p = {.fd = pfd, .events = POLLIN};
        int pr;
        while ((pr = poll(&p, 1, (int)(timeout_s * 1000.0) + 1)) < 0 && errno == EINTR)
            ;
        close(pfd);
        if (pr == 0) {
            kill(-pid, SIGKILL);
            *killed = true;
        }
    } else {
        /* A kernel without pidfd_open (before Linux 5.3): tenths of a
         * second until the bound. */
        int ws;
        for (double t = 0; t < timeout_s; t += 0.1) {
            if (waitpid(pid, &ws, WNOHANG) == pid)
                return ws;
            struct timespec ts = {0, 100000000L};
            nanosleep(&ts, NULL);
        }
        kill(-pid, SIGKILL);
        *killed = true;
    }
    int ws = 0;
    while (waitpid(pid, &ws, 0) < 0 && errno == EINTR)
        ;
    return ws;
}

/* Run the --on-alarm command: /bin/sh -c CMD, the message on its standard
 * input, its standard output sent to our standard error (never into the
 * JSON lines on our standard output), the names in its environment, in a
 * process group of its own so that a timeout ends all it started. */
static void run_command(td_alarm *a, const char *msg, const char *const vars[][2], size_t nvars,
                        const char *who, td_alarm_outcome *out)
{
    size_t nenv = 0;
    while (environ != NULL && environ[nenv] != NULL)
        nenv++;
    char **envp = calloc(nenv + nvars + 1, sizeof *envp);
    char **own = calloc(nvars, sizeof *own);
    size_t k = 0;
    for (size_t i = 0; envp != NULL && own != NULL && i < nvars; i++) {
        size_t len = strlen(vars[i][0]) + strlen(vars[i][1]) + 2;
        if ((own[i] = malloc(len)) != NULL) {
            snprintf(own[i], len, "%s=%s", vars[i][0], vars[i][1]);
            envp[k++] = own[i];
        }
    }
    for (size_t i = 0; envp != NULL && i < nenv; i++) {
        bool replaced = false;
        for (size_t j = 0; j < nvars; j++) {
            size_t n = strlen(vars[j][0]);
            replaced |= strncmp(environ[i], vars[j][0], n) == 0 && environ[i][n] == '=';
        }
        if (!replaced)
            envp[k++] = environ[i];
    }
    int p[2] = {-1, -1};
    if (envp == NULL || own == NULL || pipe(p) != 0) {
        warn(out, "--on-alarm: the command was not started for %s: %s", who,
             envp == NULL || own == NULL ? "out of memory" : strerror(errno));
        goto done;
    }
    /* Held across the fork: the child resets the caught ones before it
     * takes any, so a caller's handler never runs in it. */
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    pid_t pid = fork();
    if (pid == 0) {
        static const int sigs[] = {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGPIPE, SIGCHLD};
        for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++) {
            struct sigaction sa;
            if (sigaction(sigs[i], NULL, &sa) == 0 && sa.sa_handler != SIG_IGN)
                signal(sigs[i], SIG_DFL);
        }
        setpgid(0, 0);
        close(p[1]);
        if (dup2(p[0], STDIN_FILENO) < 0 || dup2(STDERR_FILENO, STDOUT_FILENO) < 0)
            _exit(127);
        if (p[0] != STDIN_FILENO)
            close(p[0]);
        sigprocmask(SIG_SETMASK, &old, NULL);
        char sh[] = "sh", dash_c[] = "-c";
        char *argv[] = {sh, dash_c, a->on_alarm, NULL};
        execve("/bin/sh", argv, envp);
        _exit(127);
    }
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    close(p[0]);
    if (pid < 0) {
        warn(out, "--on-alarm: the command was not started for %s: %s", who, strerror(errno));
        close(p[1]);
        goto done;
    }
    setpgid(pid, pid); /* also here: a kill right after the fork finds the group */
    out->command_run = true;
    fcntl(p[1], F_SETFL, fcntl(p[1], F_GETFL) | O_NONBLOCK);
    int wrc = write_all(p[1], msg, strlen(msg), a->timeout_s);
    if (wrc == 0)
        wrc = write_all(p[1], "\n", 1, a->timeout_s);
    close(p[1]);
    bool killed;
    int ws = wait_command(pid, a->timeout_s, &killed);
    if (killed) {
        out->command_status = -1;
        warn(out, "--on-alarm: the command for %s did not finish within %g s and was killed",
             who, a->timeout_s);
    } else if (WIFSIGNALED(ws)) {
        out->command_status = -1;
        warn(out, "--on-alarm: the command for %s was killed by signal %d", who, WTERMSIG(ws));
    } else {
        out->command_status = WEXITSTATUS(ws);
        if (out->command_status != 0)
            warn(out, "--on-alarm: the command for %s exited with status %d%s", who,
                 out->command_status, out->command_status == 127 ? " (not found?)" : "");
        else if (wrc != 0 && wrc != EPIPE)
            warn(out, "--on-alarm: the message for %s could not be written to the command: %s",
                 who, wrc == ETIMEDOUT ? "it did not read it in time" : strerror(wrc));
    }
done:
    for (size_t i = 0; own != NULL && i < nvars; i++)
        free(own[i]);
    free(own);
    free(envp);
}

td_status td_alarm_post(td_alarm *a, const char *json_line, td_alarm_outcome *out,
                        td_error *err)
{
    memset(out, 0, sizeof *out);
    out->previous_from = "none";
    free(a->message);
    a->message = NULL;
    td_report_alarm_facts *f = malloc(sizeof *f);
    if (f == NULL)
        return td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
    td_status st = td_report_alarm_facts_read(json_line, f, err);
    if (st != TD_OK) {
        free(f);
        return st;
    }
    char sensor[TD_REPORT_ALARM_TEXT_MAX];
    if (f->sensor[0] != '\0')
        snprintf(sensor, sizeof sensor, "%s", f->sensor);
    else
        sensor_from_path(f->path, sensor, sizeof sensor);
    snprintf(out->level, sizeof out->level, "%s", f->verdict);
    char now[512], before[512] = "";
    state_text(f->verdict, f->nflags, (const char(*)[TD_RULES_NAME_MAX])f->fault,
               (const char(*)[16])f->level, now, sizeof now);

    /* The content id and the stored entry (its time), and the previous
     * verdict: this object's memory, else the history. */
    char cid[TD_HISTORY_ID_MAX] = "";
    td_error lerr;
    bool have_cid = td_history_content_id(f->path, cid, &lerr) == TD_OK;
    if (!have_cid)
        warn(out, "alarm: %s", lerr.msg);
    td_history_levels self = {0};
    td_history_levels *prev = calloc(1, sizeof *prev);
    if (prev == NULL) {
        free(f);
        return td_error_set(err, TD_ENOMEM, "out of memory for the alarms");
    }
    seen *s = find_seen(a, f->machine, sensor);
    /* The history knows a sensor only by the name stored with it (the
     * line's), not one made up from a file name. */
    if (a->history != NULL && have_cid) {
        if (td_history_previous_levels(a->history, f->machine, f->sensor, f->path, cid,
                                       a->before_id, &self, prev, &lerr) != TD_OK) {
            warn(out, "alarm: previous verdict not read: %s", lerr.msg);
            prev->found = false;
        }
    }
    if (s != NULL) {
        snprintf(before, sizeof before, "%s", s->state);
        snprintf(out->previous, sizeof out->previous, "%s", s->level);
        out->previous_from = "memory";
    } else if (prev->found && f->sensor[0] != '\0') {
        state_text(prev->verdict, prev->nfaults, (const char(*)[TD_RULES_NAME_MAX])prev->fault,
                   (const char(*)[16])prev->level, before, sizeof before);
        snprintf(out->previous, sizeof out->previous, "%s", prev->verdict);
        out->previous_from = "history";
    }
    free(prev);
    out->changed = strcmp(out->previous_from, "none") == 0 || strcmp(before, now) != 0;
    st = remember(a, f->machine, sensor, now, f->verdict, err);

    if (st == TD_OK && out->changed) {
        char lm[TD_ALARM_TOPIC_MAX / 2], ls[TD_ALARM_TOPIC_MAX / 2];
        if (a->prefix != NULL) {
            if (td_alarm_topic_level(f->machine, lm, sizeof lm) < 0 ||
                td_alarm_topic_level(sensor, ls, sizeof ls) < 0 ||
                snprintf(out->topic, sizeof out->topic, "%s/%s/%s", a->prefix, lm, ls) >=
                    (int)sizeof out->topic) {
                warn(out, "alarm: the topic of machine \"%s\" sensor \"%s\" is too long: "
                     "not published", f->machine, sensor);
                out->topic[0] = '\0';
            }
        }
        /* The recording's time as the history stores it, else as the file
         * states it, else its modification time. */
        char abspath[4096];
        td_report_alarm_context ctx = {.sensor = sensor,
                                       .path = realpath(f->path, abspath) != NULL ? abspath
                                                                                : f->path,
                                       .topic = out->topic[0] ? out->topic : NULL,
                                       .previous_level = out->previous[0] ? out->previous : NULL,
                                       .previous_from = out->previous_from,
                                       .content_id = have_cid ? cid : NULL,
                                       .recorded_t_s = NAN,
                                       .time_source = NULL};
        struct stat sb;
        if (self.found) {
            ctx.recorded_t_s = self.recorded_t_s;
            ctx.time_source = self.time_source[0] ? self.time_source : NULL;
        } else if (f->have_start_time && parse_utc(f->start_time_utc, &ctx.recorded_t_s)) {
            ctx.time_source = f->start_time_source[0] ? f->start_time_source : NULL;
        } else if (stat(f->path, &sb) == 0) {
            ctx.recorded_t_s = (double)sb.st_mtime;
            ctx.time_source = "mtime";
        }
        st = td_report_alarm_message(json_line, &ctx, &a->message, err);
        if (st == TD_OK) {
            out->message = a->message;
            if (a->mqtt != NULL && out->topic[0] != '\0') {
                if (td_alarm_mqtt_publish(a->mqtt, out->topic, a->message, &lerr) == TD_OK)
                    out->published = true;
                else
                    warn(out, "%s: %s not delivered to %s", lerr.msg, ctx.path, out->topic);
            }
            if (a->on_alarm != NULL) {
                const char *const vars[][2] = {{"TD_ALARM_MACHINE", f->machine},
                                               {"TD_ALARM_SENSOR", sensor},
                                               {"TD_ALARM_LEVEL", f->verdict},
                                               {"TD_ALARM_PREVIOUS_LEVEL", out->previous},
                                               {"TD_ALARM_RECORDING", ctx.path},
                                               {"TD_ALARM_TOPIC", out->topic}};
                char who[TD_ERROR_MSG_MAX / 2];
                snprintf(who, sizeof who, "%s", ctx.path);
                run_command(a, a->message, vars, sizeof vars / sizeof vars[0], who, out);
            }
            out->delivered = (a->mqtt == NULL || out->published) &&
                             (a->on_alarm == NULL || (out->command_run && out->command_status == 0));
        }
    }
    free(f);
    return st;
}
