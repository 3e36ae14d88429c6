/* Alarms on changed verdicts (turbodiag/alarm.h, diagnose scan --mqtt
 * --topic --on-alarm), against a real broker: mosquitto on a free local
 * port, started here with a configuration in the scratch folder and
 * stopped after, and mosquitto_sub reading what is published.  Where
 * mosquitto or mosquitto_sub is not installed the broker tests say so on
 * one line and are skipped; nothing is mocked.
 *
 * The verdicts come from the support's synthetic mesh case
 * (td_test_write_mesh_case: a coupling's mesh family around 4 kHz, 80
 * packets at 3000 r/min), without (ok) or with a line in the fretting
 * damage band (damage/mesh -6.9 dB: fretting watch). */
#define _XOPEN_SOURCE 700
#include "tdtest.h"

#include <arpa/inet.h>
#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "turbodiag/alarm.h"
#include "turbodiag/history.h"
#include "turbodiag/io.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define TURBINE "--speed-rpm 3000 --packets 80"
#define MOSQUITTO "/usr/sbin/mosquitto"
#define MOSQUITTO_SUB "/usr/bin/mosquitto_sub"
#define MOSQUITTO_PUB "/usr/bin/mosquitto_pub"

static char diagnose[4096];
/* The processes a test started (the broker, a subscriber), stopped by the
 * teardown whether the test passed or failed half-way. */
static pid_t started[2];

/* A recording of the support's mesh case (td_test_write_mesh_case: the
 * mesh family around 4 kHz, with watch a 6.25 kHz line in the damage
 * band), each of its own noise so that no two have the same content. */
static void write_rec(const char *path, int watch)
{
    static uint64_t seed = 1;
    td_test_write_mesh_case(path, watch, seed++);
}

/* A local TCP port nothing listens on now (the kernel's choice). */
static int free_port(void)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    assert_true(s >= 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = 0};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(bind(s, (struct sockaddr *)&a, sizeof a), 0);
    socklen_t len = sizeof a;
    assert_int_equal(getsockname(s, (struct sockaddr *)&a, &len), 0);
    close(s);
    return ntohs(a.sin_port);
}

static int port_open(int port)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    int ok = connect(s, (struct sockaddr *)&a, sizeof a) == 0;
    close(s);
    return ok;
}

/* Start argv[0] with its standard output (and error, with err_too) into
 * the file out. */
static pid_t spawn(const char *out, bool err_too, char *const argv[])
{
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        FILE *o = freopen(out, "w", stdout);
        if (o == NULL || (err_too && dup2(STDOUT_FILENO, STDERR_FILENO) < 0))
            _exit(127);
        execv(argv[0], argv);
        _exit(127);
    }
    return pid;
}

static bool have_broker(void)
{
    if (access(MOSQUITTO, X_OK) == 0 && access(MOSQUITTO_SUB, X_OK) == 0 &&
        access(MOSQUITTO_PUB, X_OK) == 0)
        return true;
    printf("  mosquitto, mosquitto_sub or mosquitto_pub not installed (packages mosquitto, "
           "mosquitto-clients): the broker test is skipped\n");
    return false;
}

/* Start mosquitto on a free port with a configuration in the scratch
 * folder (loopback only, anonymous, no persistence, and as the user the
 * test runs as: as root it would otherwise change to user mosquitto).
 * Returns its pid; *port is its port.  Ready once the port accepts. */
static pid_t start_broker(int *port)
{
    *port = free_port();
    char conf[4096];
    snprintf(conf, sizeof conf, "%s", td_test_scratch_path("mosquitto.conf"));
    FILE *f = fopen(conf, "w");
    assert_non_null(f);
    struct passwd *pw = getpwuid(geteuid());
    fprintf(f, "listener %d 127.0.0.1\nallow_anonymous true\npersistence false\n", *port);
    if (pw != NULL)
        fprintf(f, "user %s\n", pw->pw_name);
    fclose(f);
    char log[4096];
    snprintf(log, sizeof log, "%s", td_test_scratch_path("mosquitto.log"));
    char prog[] = MOSQUITTO, dash_c[] = "-c";
    char *argv[] = {prog, dash_c, conf, NULL};
    pid_t pid = started[0] = spawn(log, true, argv);
    /* Up to 10 s for it to listen (it takes milliseconds). */
    for (int i = 0; i < 500 && !port_open(*port); i++) {
        struct timespec ts = {0, 20000000L};
        nanosleep(&ts, NULL);
        int ws;
        assert_int_equal(waitpid(pid, &ws, WNOHANG), 0); /* still running */
    }
    assert_true(port_open(*port));
    return pid;
}

static void stop(pid_t *pid)
{
    if (*pid <= 0)
        return;
    kill(*pid, SIGTERM);
    int ws;
    while (waitpid(*pid, &ws, 0) < 0 && errno == EINTR)
        ;
    *pid = 0;
}

static int stop_and_teardown(void **state)
{
    for (size_t i = 0; i < sizeof started / sizeof started[0]; i++)
        stop(&started[i]);
    return td_test_scratch_teardown(state);
}

/* Lines "topic payload" of a mosquitto_sub -v output, at most max. */
static size_t split_lines(char *text, char **lines, size_t max)
{
    size_t n = 0;
    for (char *p = text; p != NULL && *p != '\0' && n < max;) {
        char *nl = strchr(p, '\n');
        if (nl != NULL)
            *nl = '\0';
        lines[n++] = p;
        p = nl != NULL ? nl + 1 : NULL;
    }
    return n;
}

/* The JSON payload of a "topic payload" line whose topic is want. */
static json_t *payload(const char *line, const char *want)
{
    size_t n = strlen(want);
    assert_true(strncmp(line, want, n) == 0 && line[n] == ' ');
    json_error_t je;
    json_t *doc = json_loads(line + n + 1, 0, &je);
    assert_non_null(doc);
    return doc;
}

static const char *str(const json_t *o, const char *key)
{
    const char *s = json_string_value(json_object_get(o, key));
    assert_non_null(s);
    return s;
}

/* ok, then watch, then watch again, each a scan of its own into one
 * history: the ok is the sensor's first verdict (published), the watch
 * is published once with its content, the repeated watch is not, and a
 * subscriber that comes after still gets the watch (retained). */
static void verdict_change_published_once_and_retained(void **state)
{
    (void)state;
    if (!have_broker())
        skip();
    int port;
    start_broker(&port);
    char ok[4096], w1[4096], w2[4096], db[4096], cmd[20000];
    snprintf(ok, sizeof ok, "%s", td_test_scratch_path("t1_ok.wav"));
    snprintf(w1, sizeof w1, "%s", td_test_scratch_path("t2_watch.wav"));
    snprintf(w2, sizeof w2, "%s", td_test_scratch_path("t3_watch.wav"));
    snprintf(db, sizeof db, "%s", td_test_scratch_path("h.db"));
    write_rec(ok, 0);
    write_rec(w1, 1);
    write_rec(w2, 1);
    const char *opts = TURBINE " --machine-name 'HP turbine' --sensor 's1+x' --topic plant/vib";
#define SCAN(rec)                                                                               \
    snprintf(cmd, sizeof cmd, "%s scan %s --history '%s' --mqtt mqtt://127.0.0.1:%d '%s'",      \
             diagnose, opts, db, port, rec)
    /* The sensor's name has a + : escaped in its topic level. */
    const char *topic = "plant/vib/HP turbine/s1%2Bx";
    char *out = NULL, *errs = NULL;
    SCAN(ok);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_null(strstr(errs, "warning"));
    free(out);
    free(errs);

    /* A subscriber from here on: it is subscribed once the retained ok
     * has reached it; after the two watch runs a last message on another
     * topic (published by mosquitto_pub after the scans ended) ends it,
     * so whatever the scans published came before. */
    char subout[4096];
    snprintf(subout, sizeof subout, "%s", td_test_scratch_path("sub.txt"));
    char p[16], prog[] = MOSQUITTO_SUB, h[] = "-h", host[] = "127.0.0.1", dp[] = "-p",
         v[] = "-v", dt[] = "-t", filter[] = "plant/vib/#", dC[] = "-C", three[] = "3",
         dW[] = "-W", sixty[] = "60";
    snprintf(p, sizeof p, "%d", port);
    char *argv[] = {prog, h, host, dp, p, v, dt, filter, dC, three, dW, sixty, NULL};
    pid_t sub = started[1] = spawn(subout, false, argv);
    for (int i = 0; i < 1000; i++) {
        size_t len = 0;
        char *t = td_test_slurp(subout, &len);
        bool got = t != NULL && strchr(t, '\n') != NULL;
        free(t);
        if (got)
            break;
        struct timespec ts = {0, 10000000L};
        nanosleep(&ts, NULL);
    }
    SCAN(w1);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_null(strstr(errs, "warning"));
    /* The JSON line is out as without alarms. */
    assert_non_null(strstr(out, "\"verdict\":\"watch\""));
    free(out);
    free(errs);
    SCAN(w2);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    free(out);
    free(errs);
    snprintf(cmd, sizeof cmd, "%s -h 127.0.0.1 -p %d -q 1 -t plant/vib/end -m end", MOSQUITTO_PUB,
             port);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    int ws;
    assert_int_equal(waitpid(sub, &ws, 0), sub);
    started[1] = 0;
    assert_true(WIFEXITED(ws) && WEXITSTATUS(ws) == 0);

    size_t len;
    char *text = td_test_slurp(subout, &len), *lines[8];
    assert_non_null(text);
    size_t n = split_lines(text, lines, 8);
    assert_int_equal(n, 3);
    json_t *m0 = payload(lines[0], topic), *m1 = payload(lines[1], topic);
    assert_string_equal(lines[2], "plant/vib/end end"); /* nothing from the repeated watch */
    assert_string_equal(str(m0, "level"), "ok");
    assert_true(json_is_null(json_object_get(m0, "previous_level")));
    /* The change: machine, sensor, fault, level, evidence, recording. */
    assert_string_equal(str(m1, "machine"), "HP turbine");
    assert_string_equal(str(m1, "sensor"), "s1+x");
    assert_string_equal(str(m1, "topic"), topic);
    assert_string_equal(str(m1, "level"), "watch");
    assert_string_equal(str(m1, "previous_level"), "ok");
    assert_string_equal(str(m1, "previous_from"), "history");
    json_t *faults = json_object_get(m1, "faults");
    assert_int_equal(json_array_size(faults), 1);
    assert_string_equal(str(json_array_get(faults, 0), "fault"), "fretting");
    assert_string_equal(str(json_array_get(faults, 0), "level"), "watch");
    json_t *flag = json_array_get(json_object_get(m1, "flags"), 0);
    assert_string_equal(str(flag, "fault"), "fretting");
    /* The evidence as the JSON line has it: damage/mesh, the 6.25 kHz line
     * (0.15) against the mesh band's three lines (0.1, 0.3, 0.1), the
     * noise 50 dB below. */
    json_t *ratio = json_object_get(json_object_get(flag, "evidence"), "damage/mesh_dB");
    assert_non_null(ratio);
    td_assert_near(json_real_value(ratio), 20 * log10(0.15 / sqrt(0.01 + 0.09 + 0.01)), 0.1);
    json_t *rec = json_object_get(m1, "recording");
    assert_string_equal(str(rec, "path"), w1);
    char cid[TD_HISTORY_ID_MAX];
    td_error err;
    assert_int_equal(td_history_content_id(w1, cid, &err), TD_OK);
    assert_string_equal(str(rec, "content_id"), cid);
    struct stat sb;
    assert_int_equal(stat(w1, &sb), 0);
    td_assert_near(json_number_value(json_object_get(rec, "recorded_at_s")), (double)sb.st_mtime,
                   0.5);
    assert_string_equal(str(rec, "time_source"), "mtime");
    json_decref(m0);
    json_decref(m1);
    free(text);

    /* A subscriber that comes now still gets the sensor's state. */
    snprintf(cmd, sizeof cmd, "%s -h 127.0.0.1 -p %d -v -t 'plant/vib/HP turbine/+' -C 1 -W 10",
             MOSQUITTO_SUB, port);
    assert_int_equal(td_test_run(cmd, &out, NULL), 0);
    json_t *late = payload(out, topic);
    assert_string_equal(str(late, "level"), "watch");
    assert_string_equal(str(json_object_get(late, "recording"), "path"), w1);
    json_decref(late);
    free(out);
    stop(&started[0]);
#undef SCAN
}

/* A broker that is down: the diagnosis goes on (exit 0, the JSON line,
 * the history entry), a warning names the broker and the message that was
 * not delivered is printed whole. */
static void broker_down_does_not_stop_the_diagnosis(void **state)
{
    (void)state;
    int port = free_port(); /* nothing listens there */
    char rec[4096], db[4096], cmd[12000];
    snprintf(rec, sizeof rec, "%s", td_test_scratch_path("w.wav"));
    snprintf(db, sizeof db, "%s", td_test_scratch_path("h.db"));
    write_rec(rec, 1);
    snprintf(cmd, sizeof cmd,
             "%s scan " TURBINE " --sensor s1 --history '%s' --mqtt mqtt://127.0.0.1:%d "
             "--topic plant '%s'",
             diagnose, db, port, rec);
    char *out = NULL, *errs = NULL;
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_non_null(strstr(out, "\"verdict\":\"watch\""));
    char want[128];
    snprintf(want, sizeof want, "warning: MQTT broker 127.0.0.1:%d: cannot connect", port);
    assert_non_null(strstr(errs, want));
    const char *nd = strstr(errs, "diagnose: scan: alarm not delivered: {");
    assert_non_null(nd);
    json_error_t je;
    json_t *m = json_loadb(strchr(nd, '{'), strcspn(strchr(nd, '{'), "\n"), 0, &je);
    assert_non_null(m);
    assert_string_equal(str(m, "level"), "watch");
    assert_string_equal(str(m, "topic"), "plant/%00/s1");
    json_decref(m);
    td_error err;
    td_history *h = td_history_open(db, &err);
    assert_non_null(h);
    size_t count = 0;
    assert_int_equal(td_history_count(h, &count, &err), TD_OK);
    assert_int_equal(count, 1);
    td_history_close(h);
    free(out);
    free(errs);
}

/* --on-alarm: the command gets the message on its standard input and the
 * names in its environment; a name with shell metacharacters is never
 * interpreted (nothing of it is in the command line); a failing command
 * is reported with its status; a hanging one is killed at the bound. */
static void on_alarm_command(void **state)
{
    (void)state;
    const char *dir = td_test_scratch_dir();
    char rec[4096], cmd[20000];
    /* A file name that would run touch if it reached a shell line. */
    snprintf(rec, sizeof rec, "%s/a;touch pwned1;b$(touch pwned2)`touch pwned3`.wav", dir);
    write_rec(rec, 1);
    snprintf(cmd, sizeof cmd,
             "cd '%s' && %s scan " TURBINE " --on-alarm 'cat > got.json; "
             "printf %%s \"$TD_ALARM_SENSOR\" > sensor.txt' '%s'",
             dir, diagnose, "a;touch pwned1;b$(touch pwned2)`touch pwned3`.wav");
    char *out = NULL, *errs = NULL;
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_null(strstr(errs, "warning"));
    assert_null(strstr(errs, "not delivered"));
    free(out);
    free(errs);
    size_t len;
    char *got = td_test_slurp(td_test_scratch_path("got.json"), &len);
    assert_non_null(got);
    json_error_t je;
    json_t *m = json_loads(got, 0, &je);
    assert_non_null(m);
    assert_string_equal(str(m, "level"), "watch");
    /* No --sensor: the sensor is the file's name without its extension. */
    assert_string_equal(str(m, "sensor"), "a;touch pwned1;b$(touch pwned2)`touch pwned3`");
    assert_string_equal(str(json_object_get(m, "recording"), "path"), rec);
    assert_true(json_is_null(json_object_get(m, "topic")));
    json_decref(m);
    free(got);
    char *env = td_test_slurp(td_test_scratch_path("sensor.txt"), &len);
    assert_non_null(env);
    assert_string_equal(env, "a;touch pwned1;b$(touch pwned2)`touch pwned3`");
    free(env);
    assert_int_equal(access(td_test_scratch_path("pwned1"), F_OK), -1);
    assert_int_equal(access(td_test_scratch_path("pwned2"), F_OK), -1);
    assert_int_equal(access(td_test_scratch_path("pwned3"), F_OK), -1);

    /* A failing command: its status, the message printed, exit unchanged. */
    char ok[4096];
    snprintf(ok, sizeof ok, "%s", td_test_scratch_path("ok.wav"));
    write_rec(ok, 0);
    snprintf(cmd, sizeof cmd, "%s scan " TURBINE " --on-alarm 'cat >/dev/null; exit 3' '%s'",
             diagnose, ok);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_non_null(strstr(errs, "the command for "));
    assert_non_null(strstr(errs, "exited with status 3"));
    assert_non_null(strstr(errs, "alarm not delivered: {"));
    free(out);
    free(errs);

    /* A command that hangs is killed at --alarm-timeout. */
    snprintf(cmd, sizeof cmd, "%s scan " TURBINE " --alarm-timeout 0.2 --on-alarm 'sleep 600' '%s'",
             diagnose, ok);
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    assert_non_null(strstr(errs, "did not finish within 0.2 s and was killed"));
    free(out);
    free(errs);
}

/* The changes themselves, through the library with JSON lines of the
 * report's form: an unknown is a level of its own, a change of the
 * raised faults at the same level is news, a repeat is not. */
static void changes_by_level_and_faults(void **state)
{
    (void)state;
    char rec[4096];
    snprintf(rec, sizeof rec, "%s", td_test_scratch_path("r.wav"));
    write_rec(rec, 0);
    td_alarm_config c;
    td_alarm_config_init(&c);
    td_error err;
    td_alarm *a = td_alarm_alloc(&c, &err);
    assert_non_null(a);
    static const struct {
        const char *verdict, *fretting, *unbalance;
        bool changed;
    } seq[] = {{"ok", "ok", "ok", true},          /* first: news          */
               {"ok", "ok", "ok", false},         /* repeat               */
               {"unknown", "not_evaluated", "not_evaluated", true}, /* not ok */
               {"unknown", "not_evaluated", "not_evaluated", false},
               {"watch", "watch", "ok", true},
               {"watch", "ok", "watch", true},    /* another fault        */
               {"watch", "ok", "watch", false},
               {"ok", "ok", "ok", true}};          /* back to normal       */
    for (size_t i = 0; i < sizeof seq / sizeof seq[0]; i++) {
        char line[2000];
        snprintf(line, sizeof line,
                 "{\"status\":\"ok\",\"sensor\":\"s1\",\"recording\":{\"path\":\"%s\"},"
                 "\"diagnosis\":{\"verdict\":\"%s\",\"flags\":[{\"fault\":\"fretting\","
                 "\"level\":\"%s\",\"evidence\":{}},{\"fault\":\"unbalance\",\"level\":\"%s\","
                 "\"evidence\":{}}]},\"verdict\":\"%s\"}\n",
                 rec, seq[i].verdict, seq[i].fretting, seq[i].unbalance, seq[i].verdict);
        td_alarm_outcome o;
        assert_int_equal(td_alarm_post(a, line, &o, &err), TD_OK);
        assert_int_equal(o.changed, seq[i].changed);
        assert_int_equal(o.message != NULL, seq[i].changed);
        assert_int_equal(o.nwarnings, 0);
        assert_string_equal(o.level, seq[i].verdict);
        if (i > 0)
            assert_string_equal(o.previous_from, "memory");
    }
    /* A failed recording's line has no verdict to compare. */
    td_alarm_outcome o;
    assert_int_equal(td_alarm_post(a, "{\"status\":\"error\",\"recording\":{\"path\":\"x\"}}", &o,
                                   &err),
                     TD_EFORMAT);
    td_alarm_free(a);
    td_alarm_free(NULL);
}

/* Topic levels: + # / % and control bytes escaped, "" as %00, and no two
 * names alike after escaping. */
static void topic_levels_escaped(void **state)
{
    (void)state;
    char b[64];
    assert_int_equal(td_alarm_topic_level("pump 1", b, sizeof b), 6);
    assert_string_equal(b, "pump 1");
    td_alarm_topic_level("a+b#c/d%e\n", b, sizeof b);
    assert_string_equal(b, "a%2Bb%23c%2Fd%25e%0A");
    td_alarm_topic_level("", b, sizeof b);
    assert_string_equal(b, "%00");
    td_alarm_topic_level("%00", b, sizeof b);
    assert_string_equal(b, "%2500");
    td_alarm_topic_level("S\xc3\xbc" "d", b, sizeof b);
    assert_string_equal(b, "S%C3%BCd");
    assert_int_equal(td_alarm_topic_level("abcdef", b, 4), -1);
}

/* The messages an --on-alarm command appended to got, one a line: n of
 * them, each {file name or NULL, level, previous level or NULL, where the
 * previous came from}. */
static void check_messages(const char *got, const char *const want[][4], size_t n)
{
    size_t len;
    char *text = td_test_slurp(got, &len), *lines[8];
    assert_non_null(text);
    assert_int_equal(split_lines(text, lines, 8), n);
    for (size_t i = 0; i < n; i++) {
        json_error_t je;
        json_t *m = json_loads(lines[i], 0, &je);
        assert_non_null(m);
        assert_string_equal(str(m, "sensor"), "s1");
        const char *p = str(json_object_get(m, "recording"), "path");
        if (want[i][0] != NULL)
            assert_string_equal(strrchr(p, '/') + 1, want[i][0]);
        assert_string_equal(str(m, "level"), want[i][1]);
        if (want[i][2] == NULL)
            assert_true(json_is_null(json_object_get(m, "previous_level")));
        else
            assert_string_equal(str(m, "previous_level"), want[i][2]);
        assert_string_equal(str(m, "previous_from"), want[i][3]);
        json_decref(m);
    }
    free(text);
}

/* The single-recording diagnose takes the same options: with a history,
 * ok, watch, watch, ok give three alarms (first, change, back to normal),
 * the repeated watch none. */
static void single_recording_diagnose(void **state)
{
    (void)state;
    static const int dmg[] = {0, 1, 1, 0};
    static const char *const want[][4] = {{"r0.wav", "ok", NULL, "none"},
                                          {"r1.wav", "watch", "ok", "history"},
                                          {"r3.wav", "ok", "watch", "history"}};
    char db[4096], got[4096], cmd[20000];
    snprintf(db, sizeof db, "%s", td_test_scratch_path("h.db"));
    snprintf(got, sizeof got, "%s", td_test_scratch_path("got.jsonl"));
    for (size_t i = 0; i < 4; i++) {
        char rec[64];
        snprintf(rec, sizeof rec, "r%zu.wav", i);
        char path[4096];
        snprintf(path, sizeof path, "%s", td_test_scratch_path(rec));
        write_rec(path, dmg[i]);
        snprintf(cmd, sizeof cmd,
                 "%s " TURBINE " --sensor s1 --history '%s' --on-alarm 'cat >> \"$OUT\"' '%s'",
                 diagnose, db, path);
        char *out = NULL, *errs = NULL;
        setenv("OUT", got, 1);
        assert_int_equal(td_test_run(cmd, &out, &errs), 0);
        assert_null(strstr(errs, "not delivered"));
        free(out);
        free(errs);
    }
    unsetenv("OUT");
    check_messages(got, want, 3);
}

/* scan -j 2 over four recordings of one sensor (ok watch watch ok) into
 * an empty history: the alarms in the order of the recordings whatever
 * order the analyses finish in, each compared with the one before it (this
 * run's memory), the first with nothing (the entries the run writes
 * meanwhile are never a previous verdict). */
static void scan_in_parallel_alarms_in_order(void **state)
{
    (void)state;
    static const int dmg[] = {0, 1, 1, 0};
    static const char *const want[][4] = {{"t0.wav", "ok", NULL, "none"},
                                          {"t1.wav", "watch", "ok", "memory"},
                                          {"t3.wav", "ok", "watch", "memory"}};
    char dir[4096], db[4096], got[4096], cmd[20000];
    snprintf(dir, sizeof dir, "%s", td_test_scratch_path("recs"));
    assert_int_equal(mkdir(dir, 0700), 0);
    for (size_t i = 0; i < 4; i++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/t%zu.wav", dir, i);
        write_rec(path, dmg[i]);
    }
    snprintf(db, sizeof db, "%s", td_test_scratch_path("h.db"));
    snprintf(got, sizeof got, "%s", td_test_scratch_path("got.jsonl"));
    snprintf(cmd, sizeof cmd,
             "%s scan -j 2 " TURBINE " --sensor s1 --history '%s' --on-alarm 'cat >> \"$OUT\"' "
             "'%s'",
             diagnose, db, dir);
    setenv("OUT", got, 1);
    char *out = NULL, *errs = NULL;
    assert_int_equal(td_test_run(cmd, &out, &errs), 0);
    unsetenv("OUT");
    assert_null(strstr(errs, "not delivered"));
    free(out);
    free(errs);
    check_messages(got, want, 3);
}

/* td_history_previous_levels: the latest-recorded entry of the machine
 * and sensor up to before_id, the recording itself excepted, and the
 * recording's own entry; other sensors never count. */
static void history_previous_levels(void **state)
{
    (void)state;
    char db[4096], a[4096], b[4096], c[4096], o[4096], cmd[20000];
    snprintf(db, sizeof db, "%s", td_test_scratch_path("h.db"));
    snprintf(a, sizeof a, "%s", td_test_scratch_path("a.wav"));
    snprintf(b, sizeof b, "%s", td_test_scratch_path("b.wav"));
    snprintf(c, sizeof c, "%s", td_test_scratch_path("c.wav"));
    snprintf(o, sizeof o, "%s", td_test_scratch_path("o.wav"));
    write_rec(a, 0);
    write_rec(b, 1);
    write_rec(c, 1);
    write_rec(o, 1);
    /* Stored out of time order: b (t=2000, watch) before a (t=1000, ok);
     * o is another sensor's, recorded last. */
    const char *const runs[][3] = {{b, "2000", "s1"}, {a, "1000", "s1"}, {o, "3000", "s2"}};
    for (size_t i = 0; i < 3; i++) {
        snprintf(cmd, sizeof cmd,
                 "%s " TURBINE " --machine-name M --sensor %s --recorded-at %s --history '%s' '%s'",
                 diagnose, runs[i][2], runs[i][1], db, runs[i][0]);
        assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    }
    td_error err;
    td_history *h = td_history_open(db, &err);
    assert_non_null(h);
    long long last = 0;
    assert_int_equal(td_history_last_id(h, &last, &err), TD_OK);
    assert_int_equal(last, 3);
    char cid[TD_HISTORY_ID_MAX];
    td_history_levels self, prev;
    /* c is not stored: its previous is b, recorded latest. */
    assert_int_equal(td_history_content_id(c, cid, &err), TD_OK);
    assert_int_equal(td_history_previous_levels(h, "M", "s1", c, cid, last, &self, &prev, &err),
                     TD_OK);
    assert_false(self.found);
    assert_true(prev.found);
    assert_string_equal(prev.path, b);
    assert_string_equal(prev.verdict, "watch");
    td_assert_near(prev.recorded_t_s, 2000.0, 0);
    assert_string_equal(prev.time_source, "option");
    bool fretting_watch = false;
    for (size_t i = 0; i < prev.nfaults; i++)
        fretting_watch |= strcmp(prev.fault[i], "fretting") == 0 &&
                          strcmp(prev.level[i], "watch") == 0;
    assert_true(fretting_watch);
    /* Entries after before_id do not count: only b (id 1) is before. */
    assert_int_equal(td_history_previous_levels(h, "M", "s1", c, cid, 1, NULL, &prev, &err), TD_OK);
    assert_string_equal(prev.path, b);
    assert_int_equal(td_history_previous_levels(h, "M", "s1", c, cid, 0, NULL, &prev, &err), TD_OK);
    assert_false(prev.found);
    /* b itself: its own entry, and a before it (b is excepted). */
    assert_int_equal(td_history_content_id(b, cid, &err), TD_OK);
    assert_int_equal(td_history_previous_levels(h, "M", "s1", b, cid, last, &self, &prev, &err),
                     TD_OK);
    assert_true(self.found);
    td_assert_near(self.recorded_t_s, 2000.0, 0);
    assert_string_equal(prev.path, a);
    assert_string_equal(prev.verdict, "ok");
    /* Another machine: nothing. */
    assert_int_equal(td_history_previous_levels(h, "N", "s1", b, cid, last, NULL, &prev, &err),
                     TD_OK);
    assert_false(prev.found);
    td_history_close(h);
}

/* Bad URLs and prefixes are usage errors, before anything is analysed. */
static void bad_options_are_usage_errors(void **state)
{
    (void)state;
    char rec[4096], cmd[12000];
    snprintf(rec, sizeof rec, "%s", td_test_scratch_path("r.wav"));
    write_rec(rec, 0);
    static const struct {
        const char *opts, *says;
    } bad[] = {{"--mqtt http://h --topic p", "expected mqtt://"},
               {"--mqtt mqtt://h:0 --topic p", "port must be a number 1..65535"},
               {"--mqtt mqtt:// --topic p", "expected a host name"},
               {"--mqtt mqtt://h", "--mqtt and --topic go together"},
               {"--mqtt mqtt://h --topic 'a/#'", "+ # and control characters"},
               {"--mqtt mqtt://h --topic '$SYS/x'", "not starting with $"},
               {"--on-alarm ''", "--on-alarm needs a command"},
               {"--on-alarm true --alarm-timeout 0", "alarm-timeout"}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        snprintf(cmd, sizeof cmd, "%s scan " TURBINE " %s '%s'", diagnose, bad[i].opts, rec);
        char *out = NULL, *errs = NULL;
        assert_int_equal(td_test_run(cmd, &out, &errs), 1);
        if (strstr(errs, bad[i].says) == NULL)
            fail_msg("%s: \"%s\" not in: %s", bad[i].opts, bad[i].says, errs);
        assert_string_equal(out, "");
        free(out);
        free(errs);
    }
}

int main(void)
{
    if (realpath(td_test_bin("diagnose"), diagnose) == NULL) {
        fprintf(stderr, "test_alarm: %s not built\n", td_test_bin("diagnose"));
        return 2;
    }
    const struct CMUnitTest t[] = {
        cmocka_unit_test_setup_teardown(verdict_change_published_once_and_retained,
                                        td_test_scratch_setup, stop_and_teardown),
        cmocka_unit_test_setup_teardown(broker_down_does_not_stop_the_diagnosis,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(on_alarm_command, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(changes_by_level_and_faults, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(topic_levels_escaped, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(single_recording_diagnose, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(scan_in_parallel_alarms_in_order, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(history_previous_levels, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(bad_options_are_usage_errors, td_test_scratch_setup,
                                        td_test_scratch_teardown),
    };
    return td_test_main("alarm", t, sizeof t / sizeof t[0]);
}
