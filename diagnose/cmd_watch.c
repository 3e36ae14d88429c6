/*
 * diagnose watch DIR...: folders watched with Linux inotify (no polling),
 * each recording diagnosed once it is complete, exactly once across
 * restarts, with scan's options, baselines and analysis processes
 * (scanjob.c).  docs/diagnose.md "diagnose watch" is the user's account;
 * here is why it is built the way it is.
 *
 * Complete: a recording is taken on IN_CLOSE_WRITE (a writer closed it
 * after writing) or IN_MOVED_TO (renamed into the folder), never on
 * creation or on a write.  Hidden names (".x.wav": rsync's and many
 * tools' temporaries) and names without a recording's extension
 * ("x.wav.part", "x.tmp", "x~") are never taken.  A file still open for
 * writing when its turn comes (found by the catch-up while a writer is at
 * it, or closed by one of two writers) is left for its closing event.
 *
 * Exactly once: the watches are set first, then the folders are read once
 * (the catch-up), so a recording that arrives in between is seen by one or
 * both, never by neither.  Both go through one queue, in which a path is
 * held once; an event for a path being analysed marks it to be looked at
 * again when its analysis ends (a file rewritten meanwhile is a new
 * recording).  The analysis process itself locks the file (flock), hashes
 * it and asks the history (td_history_has_content) whether these bytes
 * were diagnosed before: the history entry is the commit point, so a
 * recording is diagnosed again after a crash exactly when its entry was
 * not written.  The lock also orders two watchers of one folder, or a
 * restarted watcher and the orphaned analyses of the killed one.
 *
 * Signals: the three are blocked except inside ppoll, whose return is the
 * one place the flags are read.  SIGINT and SIGTERM stop the starting of
 * analyses; those in hand finish and are recorded (the analysis processes
 * ignore the signals: a Ctrl-C or a stop of the service reaches the whole
 * process group), then exit 8.  A second one ends them at once (SIGKILL),
 * still exit 8; what was not in the history is diagnosed after the
 * restart.  SIGHUP rereads --config (the folders given as arguments stay),
 * keeping the watches of folders still listed, so no event is lost.
 */
#define _GNU_SOURCE /* ppoll */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common.h"
#include "outputs.h"
#include "scanbase.h"
#include "scanjob.h"
#include "turbodiag/history.h"
#include "turbodiag/plant.h"
#include "turbodiag/walk.h"

static const char usage_text[] =
    "usage: diagnose watch [options] --history FILE.db DIR...\n"
    "       diagnose watch [options] --history FILE.db --config FILE [DIR...]\n"
    "Watches the folders (Linux inotify, not recursive) and diagnoses each new\n"
    "recording once it is complete: closed after writing, or renamed into the\n"
    "folder.  Hidden names (.x.wav) and names without a recording's extension\n"
    "(x.wav.part, x.tmp) are ignored.  On start it first takes the recordings\n"
    "that arrived while it was down; a recording whose content is in the\n"
    "history is never diagnosed again.  One JSON line per recording, appended.\n"
    "\n"
    "  --history FILE.db    required: every diagnosed recording is stored there,\n"
    "                       and the history is how watch knows what it has done\n"
    "  --config FILE        the folders and what each holds: [folder NAME] sections\n"
    "                       with path, machine-name, sensor, machine, baseline\n"
    "                       (docs/diagnose.md); reread on SIGHUP\n"
    "  -j N                 analyse N recordings at once (0: one per CPU; default 1)\n"
    "  --jsonl FILE         append the JSON lines there (default standard output);\n"
    "                       each line is written whole, by one locked write\n"
    "  --baseline REC|DIR   --baseline-variable NAME  --baseline-rate HZ\n"
    "  --baseline-speed-tol PCT  --machine-name NAME  --sensor NAME\n"
    "                       as for scan, for the folders given as arguments and as\n"
    "                       defaults for those of --config\n"
    "exit status: 8 after SIGINT or SIGTERM (the recordings in hand finished and\n"
    "recorded; a second signal stops them at once); 1 usage; 2 a folder that is\n"
    "not a folder; 3 a folder, --jsonl or the history that cannot be opened;\n"
    "4 a bad --config or a --history that is no history.  A recording that\n"
    "fails is reported and the watch goes on.  SIGHUP rereads --config.\n";

enum { OPT_CONFIG = 850 };

static const struct option long_opts[] = {DIAG_SCAN_LONG_OPTIONS,
                                          {"config", required_argument, NULL, OPT_CONFIG},
                                          {NULL, 0, NULL, 0}};

/* What the command line says besides the analysis options. */
typedef struct watch_args {
    diag_scan_args sa;           /* -j, --baseline, --jsonl and the like    */
    const char *config;          /* --config                                */
    const char *history;         /* --history, as given                     */
    int first_dir;               /* argv index of the first DIR             */
} watch_args;

/* One watched folder with its analysis settings. */
typedef struct wfolder {
    char *path;
    char *label;                 /* the [folder NAME], or the path          */
    int wd;                      /* inotify watch, -1 none                  */
    diag_scan_opts o;
    diag_baselines base;
} wfolder;

typedef struct wset {
    wfolder *f;
    size_t n;
} wset;

/* A recording waiting for an analysis process. */
typedef struct pending {
    char *path;
    char *folder;                /* the folder's path: found again after a reload */
} pending;

typedef struct wqueue {
    pending *p;
    size_t head, n, cap;         /* items p[head .. n) are waiting          */
} wqueue;

/* A slot's job: what the analysis process is doing. */
typedef struct wslot {
    diag_job job;
    char *folder;
    bool again;                  /* an event for it came during its analysis */
} wslot;

static volatile sig_atomic_t stop_sig, stop_count, reload_flag;

static void on_stop(int sig)
{
    stop_sig = sig;
    stop_count++;
}

static void on_hup(int sig)
{
    (void)sig;
    reload_flag = 1;
}

/* Parse argv into a, and the analysis options into o, over the settings of
 * the machine description machine (NULL: none).  0, or the exit status
 * after a printed message. */
static int parse_args(int argc, char **argv, const char *machine, watch_args *a,
                      diag_scan_opts *o)
{
    memset(a, 0, sizeof *a);
    memset(o, 0, sizeof *o);
    td_pipeline_config_init(&o->pcfg);
    if (machine != NULL) {
        td_error err;
        if (td_pipeline_config_apply_machine(&o->pcfg, machine, &err) != TD_OK)
            return diag_fail(&err);
    }
    diag_scan_begin(o, &a->sa);
    int c, r;
    optind = 0;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":hj:", long_opts, NULL)) != -1) {
        if ((r = diag_scan_option(o, &a->sa, c, optarg)) != 0) {
            if (r < 0)
                return td_error_exit_code(TD_EUSAGE);
            continue;
        }
        switch (c) {
        case OPT_CONFIG:
            a->config = optarg;
            break;
        case 'h':
            fputs(usage_text, stdout);
            fputs(diag_alarm_usage, stdout);
            fputs(diag_input_usage, stdout);
            return -1; /* done: exit 0 */
        case ':':
            return diag_usage_error("option %s needs a value", argv[optind - 1]);
        default:
            return diag_usage_error("watch: unknown option %s", argv[optind - 1]);
        }
    }
    a->first_dir = optind;
    if ((r = diag_scan_finish(o, &a->sa, "watch")) != 0)
        return r;
    o->once = true;
    return 0;
}

static void wset_free(wset *s)
{
    for (size_t i = 0; i < s->n; i++) {
        free(s->f[i].path);
        free(s->f[i].label);
        diag_baselines_free(&s->f[i].base);
    }
    free(s->f);
    memset(s, 0, sizeof *s);
}

/* A folder that can be watched: TD_EIO when it cannot be reached,
 * TD_EINVAL when it is no folder. */
static td_status check_folder(const char *path, td_error *err)
{
    struct stat sb;
    if (stat(path, &sb) != 0)
        return td_error_set(err, TD_EIO, "%s: cannot watch: %s", path, strerror(errno));
    if (!S_ISDIR(sb.st_mode))
        return td_error_set(err, TD_EINVAL,
                            "%s: not a folder: watch takes folders (one per machine), scan takes "
                            "files", path);
    return TD_OK;
}

/* One folder's settings: the command line's, over its machine description,
 * with its own names and baseline. */
static td_status add_folder(wset *s, int argc, char **argv, const char *path, const char *label,
                            const td_plant_folder *pf, const char *history, int line_fd,
                            td_error *err)
{
    if (check_folder(path, err) != TD_OK)
        return err->code;
    wfolder *g = realloc(s->f, (s->n + 1) * sizeof *g);
    if (g == NULL)
        return td_error_set(err, TD_ENOMEM, "out of memory");
    s->f = g;
    wfolder *f = &s->f[s->n];
    memset(f, 0, sizeof *f);
    f->wd = -1;
    watch_args a;
    if (parse_args(argc, argv, pf != NULL ? pf->machine : NULL, &a, &f->o) > 0)
        return td_error_set(err, TD_EINVAL, "%s: its settings were refused (above)", label);
    f->o.outs.history_path = history;
    f->o.line_fd = line_fd;
    const char *baseline = a.sa.baseline;
    if (pf != NULL) {
        if (pf->machine_name != NULL)
            f->o.outs.machine_name = pf->machine_name;
        if (pf->sensor != NULL)
            f->o.outs.sensor = pf->sensor;
        if (pf->baseline != NULL)
            baseline = pf->baseline;
    }
    f->path = strdup(path);
    f->label = strdup(label);
    s->n++; /* from here freed with the set */
    if (f->path == NULL || f->label == NULL)
        return td_error_set(err, TD_ENOMEM, "out of memory");
    if (baseline != NULL) {
        td_analysis_config bcfg = diag_baseline_config(&f->o.pcfg.analysis, &a.sa.bin);
        if (diag_baselines_load(baseline, &bcfg, &f->base, err) != TD_OK) {
            td_error_prefix(err, "%s: ", label);
            return err->code;
        }
    }
    return TD_OK;
}

/* The folders: those of the command line, then those of --config (which
 * plant points into: it must outlive the set).  Two entries for one folder
 * are refused. */
static td_status build_set(int argc, char **argv, const watch_args *a, const td_plant *plant,
                           const char *history, int line_fd, wset *s, td_error *err)
{
    memset(s, 0, sizeof *s);
    td_status st = TD_OK;
    for (int i = a->first_dir; i < argc && st == TD_OK; i++)
        st = add_folder(s, argc, argv, argv[i], argv[i], NULL, history, line_fd, err);
    for (size_t i = 0; plant != NULL && i < plant->n && st == TD_OK; i++)
        st = add_folder(s, argc, argv, plant->folders[i].path, plant->folders[i].name,
                        &plant->folders[i], history, line_fd, err);
    for (size_t i = 0; i < s->n && st == TD_OK; i++)
        for (size_t k = 0; k < i && st == TD_OK; k++) {
            struct stat x, y;
            if (stat(s->f[i].path, &x) == 0 && stat(s->f[k].path, &y) == 0 &&
                x.st_dev == y.st_dev && x.st_ino == y.st_ino)
                st = td_error_set(err, TD_EINVAL, "%s and %s are the same folder, watched once",
                                  s->f[k].label, s->f[i].label);
        }
    /* The array grew by realloc while the folders were added: each
     * folder's finished pipeline config points at its own members, which
     * have moved with it (td_pipeline_config_rebind). */
    for (size_t i = 0; i < s->n && st == TD_OK; i++)
        td_pipeline_config_rebind(&s->f[i].o.pcfg);
    if (st != TD_OK)
        wset_free(s);
    return st;
}

static wfolder *folder_named(wset *s, const char *path)
{
    for (size_t i = 0; s != NULL && path != NULL && i < s->n; i++)
        if (strcmp(s->f[i].path, path) == 0)
            return &s->f[i];
    return NULL;
}

/* Could name be a complete recording?  See the top of the file. */
static bool candidate(const char *name)
{
    return name[0] != '.' && td_walk_is_recording_name(name);
}

static bool queued(const wqueue *q, const char *path)
{
    for (size_t i = q->head; i < q->n; i++)
        if (strcmp(q->p[i].path, path) == 0)
            return true;
    return false;
}

/* Queue folder/name unless it is waiting or being analysed already (then
 * it is marked to be looked at again). */
static void enqueue(wqueue *q, wslot *slots, const diag_running *run, size_t nslots,
                    const wfolder *f, const char *name)
{
    size_t n = strlen(f->path) + strlen(name) + 2;
    char *path = malloc(n);
    if (path == NULL)
        return;
    snprintf(path, n, "%s/%s", f->path, name);
    for (size_t i = 0; i < nslots; i++)
        if (run[i].pid != 0 && strcmp(slots[i].job.path, path) == 0) {
            slots[i].again = true;
            free(path);
            return;
        }
    if (queued(q, path)) {
        free(path);
        return;
    }
    if (q->head > 0 && q->head == q->n)
        q->head = q->n = 0;
    if (q->n == q->cap) {
        size_t cap = q->cap ? 2 * q->cap : 256;
        pending *g = realloc(q->p, cap * sizeof *g);
        if (g == NULL) {
            free(path);
            return;
        }
        q->p = g;
        q->cap = cap;
    }
    q->p[q->n].path = path;
    q->p[q->n].folder = strdup(f->path);
    q->n++;
}

static int cmp_names(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The catch-up: every candidate already in the folder, in name order.
 * Links and anything but regular files are left, as scan leaves them. */
static void catch_up(wqueue *q, wslot *slots, const diag_running *run, size_t nslots,
                     const wfolder *f)
{
    DIR *d = opendir(f->path);
    if (d == NULL) {
        fprintf(stderr, "diagnose: watch: %s: cannot read the folder: %s\n", f->path,
                strerror(errno));
        return;
    }
    char **names = NULL;
    size_t n = 0, cap = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (!candidate(e->d_name))
            continue;
        struct stat sb;
        if (fstatat(dirfd(d), e->d_name, &sb, AT_SYMLINK_NOFOLLOW) != 0 || !S_ISREG(sb.st_mode))
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            char **g = realloc(names, cap * sizeof *g);
            if (g == NULL)
                break;
            names = g;
        }
        if ((names[n] = strdup(e->d_name)) != NULL)
            n++;
    }
    closedir(d);
    if (n > 0)
        qsort(names, n, sizeof *names, cmp_names);
    for (size_t i = 0; i < n; i++) {
        enqueue(q, slots, run, nslots, f, names[i]);
        free(names[i]);
    }
    free(names);
}

static const uint32_t watch_mask =
    IN_CLOSE_WRITE | IN_MOVED_TO | IN_DELETE_SELF | IN_MOVE_SELF | IN_ONLYDIR;

/* The watches of the new set: a folder kept from the old set keeps its
 * watch (its events were never interrupted); a new one gets a watch and
 * then, only then, its catch-up; an old one no longer listed loses its
 * watch. */
static td_status rewatch(int ino, wset *old, wset *nw, wqueue *q, wslot *slots,
                         const diag_running *run, size_t nslots, td_error *err)
{
    td_status st = TD_OK;
    for (size_t i = 0; i < nw->n; i++) {
        wfolder *f = &nw->f[i];
        wfolder *was = folder_named(old, f->path);
        if (was != NULL && was->wd >= 0) {
            f->wd = was->wd;
            was->wd = -1;
            continue;
        }
        f->wd = inotify_add_watch(ino, f->path, watch_mask);
        if (f->wd < 0) {
            /* The others are still watched (after a SIGHUP nothing of theirs
             * is lost); the first failure is returned. */
            if (st == TD_OK)
                st = td_error_set(err, errno == ENOTDIR ? TD_EINVAL : TD_EIO,
                                  "%s: cannot watch: %s", f->path, strerror(errno));
            continue;
        }
        catch_up(q, slots, run, nslots, f);
    }
    for (size_t i = 0; old != NULL && i < old->n; i++)
        if (old->f[i].wd >= 0) {
            /* A watch another entry of the new set took over shares the
             * descriptor: inotify gives one per inode. */
            bool shared = false;
            for (size_t k = 0; k < nw->n; k++)
                shared = shared || nw->f[k].wd == old->f[i].wd;
            if (!shared)
                inotify_rm_watch(ino, old->f[i].wd);
            fprintf(stderr, "diagnose: watch: %s: no longer watched (not in --config)\n",
                    old->f[i].label);
        }
    return st;
}

/* The parent's account of one finished analysis. */
static void handle_result(const diag_job *j, td_alarm *alarm)
{
    if (j->outcome == DIAG_JOB_KNOWN || j->outcome == DIAG_JOB_GONE)
        return; /* nothing was diagnosed, and nothing is to be said */
    char *path = diag_escaped(j->path);
    if (j->outcome == DIAG_JOB_BUSY) {
        fprintf(stderr, "diagnose: watch: %s: still open for writing: taken when it is "
                "closed\n", path != NULL ? path : "");
        free(path);
        return;
    }
    if (!j->ok) {
        char *msg = diag_escaped(j->message != NULL ? j->message : "");
        fprintf(stderr, "diagnose: watch: %s: FAILED: %s\n", path != NULL ? path : "",
                msg != NULL ? msg : "");
        free(msg);
    } else {
        fprintf(stderr, "diagnose: watch: %s: %s\n", path != NULL ? path : "", j->verdict);
        /* The recording has been diagnosed and recorded (its history
         * entry committed, its JSON line written): the alarm of a changed
         * verdict goes out now, its machine and sensor those of the line
         * (the folder's). */
        if (alarm != NULL && j->line != NULL)
            diag_alarm_post(alarm, j->line, "watch");
    }
    free(path);
}

static int read_events(int ino, wset *s, wqueue *q, wslot *slots, const diag_running *run,
                       size_t nslots)
{
    /* Aligned for struct inotify_event, as inotify(7) shows. */
    char buf[65536] __attribute__((aligned(__alignof__(struct inotify_event))));
    for (;;) {
        ssize_t n = read(ino, buf, sizeof buf);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return 0;
        for (char *p = buf; p < buf + n;) {
            const struct inotify_event *ev = (const struct inotify_event *)p;
            p += sizeof *ev + ev->len;
            if (ev->mask & IN_Q_OVERFLOW) {
                /* Events were lost: every folder is read again. */
                fprintf(stderr, "diagnose: watch: the kernel's event queue overflowed: the "
                        "folders are read again\n");
                for (size_t i = 0; i < s->n; i++)
                    catch_up(q, slots, run, nslots, &s->f[i]);
                continue;
            }
            wfolder *f = NULL;
            for (size_t i = 0; i < s->n && f == NULL; i++)
                if (s->f[i].wd == ev->wd)
                    f = &s->f[i];
            if (f == NULL)
                continue;
            if (ev->mask & (IN_DELETE_SELF | IN_MOVE_SELF)) {
                fprintf(stderr, "diagnose: watch: %s: the folder was removed or moved: no "
                        "longer watched\n", f->label);
                continue;
            }
            if (ev->mask & IN_IGNORED) {
                f->wd = -1;
                continue;
            }
            if ((ev->mask & (IN_CLOSE_WRITE | IN_MOVED_TO)) && ev->len > 0 &&
                !(ev->mask & IN_ISDIR) && candidate(ev->name))
                enqueue(q, slots, run, nslots, f, ev->name);
        }
    }
}

/* Reread --config; on any error the configuration in force stays. */
static void reload(int argc, char **argv, const watch_args *a, td_plant **plant, wset *s,
                   int ino, int line_fd, wqueue *q, wslot *slots, const diag_running *run,
                   size_t nslots)
{
    td_error err;
    td_plant *np = NULL;
    wset ns;
    if (a->config != NULL && td_plant_read(a->config, &np, &err) != TD_OK) {
        fprintf(stderr, "diagnose: watch: SIGHUP: %s: the configuration in force stays\n",
                err.msg);
        return;
    }
    if (build_set(argc, argv, a, a->config != NULL ? np : *plant, a->history, line_fd, &ns,
                  &err) != TD_OK) {
        fprintf(stderr, "diagnose: watch: SIGHUP: %s: the configuration in force stays\n",
                err.msg);
        td_plant_free(np);
        return;
    }
    if (rewatch(ino, s, &ns, q, slots, run, nslots, &err) != TD_OK)
        fprintf(stderr, "diagnose: watch: SIGHUP: %s (the other folders are watched)\n",
                err.msg);
    wset_free(s);
    *s = ns;
    if (a->config != NULL) {
        td_plant_free(*plant);
        *plant = np;
    }
    fprintf(stderr, "diagnose: watch: SIGHUP: configuration reread: %zu folder%s watched\n",
            s->n, s->n == 1 ? "" : "s");
}

int diag_cmd_watch(int argc, char **argv)
{
    watch_args a;
    diag_scan_opts top;
    int rc = parse_args(argc, argv, NULL, &a, &top);
    if (rc != 0)
        return rc < 0 ? 0 : rc; /* < 0: --help was printed */
    a.history = top.outs.history_path;
    if (top.outs.history_path == NULL)
        return diag_usage_error("watch needs --history FILE.db: the history is how it knows "
                                "which recordings it has diagnosed, across restarts");
    if (a.first_dir >= argc && a.config == NULL)
        return diag_usage_error("watch needs at least one folder, or --config FILE");
    if (a.sa.jsonl != NULL && strcmp(a.sa.jsonl, "-") == 0)
        a.sa.jsonl = NULL;
    {
        const td_ofile_role outputs[] = {{a.sa.jsonl, "--jsonl"},
                                         {top.outs.history_path, "--history"}};
        td_ofile_role inputs[] = {{a.config, "--config"}, {a.sa.baseline, "--baseline"}};
        int prc = diag_check_paths(outputs, 2, inputs, 2);
        for (int i = a.first_dir; i < argc && prc == 0; i++) {
            inputs[0] = (td_ofile_role){argv[i], "folder"};
            prc = diag_check_paths(outputs, 2, inputs, 1);
        }
        if (prc != 0)
            return prc;
    }
    td_error err;
    /* The history first: a wrong one fails at once, before any folder. */
    td_history *h = td_history_open(top.outs.history_path, &err);
    if (h == NULL)
        return diag_fail(&err);
    td_history_close(h);
    td_plant *plant = NULL;
    if (a.config != NULL && td_plant_read(a.config, &plant, &err) != TD_OK)
        return diag_fail(&err);
    int line_fd = STDOUT_FILENO;
    if (a.sa.jsonl != NULL &&
        (line_fd = open(a.sa.jsonl, O_WRONLY | O_APPEND | O_CREAT | O_NOCTTY | O_CLOEXEC, 0666)) <
            0) {
        td_error_set(&err, TD_EIO, "--jsonl %s: cannot open for appending: %s", a.sa.jsonl,
                     strerror(errno));
        td_plant_free(plant);
        return diag_fail(&err);
    }
    wset s;
    if (build_set(argc, argv, &a, plant, top.outs.history_path, line_fd, &s, &err) != TD_OK) {
        td_plant_free(plant);
        if (line_fd != STDOUT_FILENO)
            close(line_fd);
        return diag_fail(&err);
    }

    /* The alarms, once the history exists: its entries are the previous
     * verdicts of the recordings that arrive (turbodiag/alarm.h). */
    td_alarm *alarm = NULL;
    int arc = diag_alarm_open(&a.sa.alarm, top.outs.history_path, &alarm);
    if (arc != 0) {
        wset_free(&s);
        td_plant_free(plant);
        if (line_fd != STDOUT_FILENO)
            close(line_fd);
        return arc;
    }

    /* The signals: blocked from here except inside ppoll. */
    sigset_t entry_mask, during_poll;
    diag_hold_signals(&entry_mask);
    during_poll = entry_mask;
    for (int i = 0; i < 3; i++)
        sigdelset(&during_poll, diag_job_signals[i]);
    diag_jobs_catch_signals((void (*const[3])(int)){on_stop, on_stop, on_hup});

    size_t nslots = (size_t)a.sa.jobs_max;
    diag_running *run = calloc(nslots, sizeof *run);
    wslot *slots = calloc(nslots, sizeof *slots);
    int ino = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
    wqueue q = {0};
    int status = 0;
    if (run == NULL || slots == NULL || ino < 0) {
        td_error_set(&err, ino < 0 ? TD_EIO : TD_ENOMEM, "cannot start watching: %s",
                     ino < 0 ? strerror(errno) : "out of memory");
        status = diag_fail(&err);
    } else {
        diag_jobs.run = run;
        diag_jobs.nrun = nslots;
        diag_jobs.parent_fd[0] = ino;
        /* Watches first, then the catch-up of each folder (rewatch). */
        if (rewatch(ino, NULL, &s, &q, slots, run, nslots, &err) != TD_OK)
            status = diag_fail(&err);
        else
            fprintf(stderr, "diagnose: watch: %zu folder%s watched, %zu recording%s found on "
                    "start\n", s.n, s.n == 1 ? "" : "s", q.n - q.head,
                    q.n - q.head == 1 ? "" : "s");
    }

    size_t active = 0;
    bool told = false;
    while (status == 0) {
        if (stop_count > 0 && !told && active > 0) {
            fprintf(stderr, "diagnose: watch: %s: finishing the %zu recording%s in hand (a "
                    "second signal stops %s at once)\n",
                    stop_sig == SIGINT ? "SIGINT" : "SIGTERM", active, active == 1 ? "" : "s",
                    active == 1 ? "it" : "them");
            told = true;
        }
        if (stop_count > 1) {
            /* The second stop: the analyses in hand end now. */
            for (size_t i = 0; i < nslots; i++)
                if (run[i].pid != 0)
                    kill(run[i].pid, SIGKILL);
        }
        if (stop_count > 0 && active == 0)
            break;
        if (reload_flag && stop_count == 0) {
            reload_flag = 0;
            reload(argc, argv, &a, &plant, &s, ino, line_fd, &q, slots, run, nslots);
            /* The alarms start again from the history, which now holds
             * every verdict this watcher published (the memory of the
             * previous configuration's sensors is dropped with it). */
            if (alarm != NULL) {
                td_alarm *fresh = td_alarm_alloc(&a.sa.alarm, &err);
                if (fresh != NULL) {
                    td_alarm_free(alarm);
                    alarm = fresh;
                } else {
                    fprintf(stderr, "diagnose: watch: SIGHUP: alarms: %s (the alarms in force "
                            "stay)\n", err.msg);
                }
            }
        }
        while (stop_count == 0 && active < nslots && q.head < q.n) {
            pending p = q.p[q.head++];
            wfolder *f = folder_named(&s, p.folder);
            size_t slot = 0;
            while (run[slot].pid != 0)
                slot++;
            if (f == NULL) { /* its folder left the configuration */
                free(p.path);
                free(p.folder);
                continue;
            }
            diag_job_clear(&slots[slot].job);
            free(slots[slot].folder);
            slots[slot] = (wslot){.job = {.path = p.path}, .folder = p.folder};
            if (diag_job_start(&f->o, p.path, diag_baselines_for(&f->base, p.path), slot,
                               &run[slot]) != 0) {
                char m[160];
                snprintf(m, sizeof m, "no analysis process: %s", strerror(errno));
                diag_job_fail(&slots[slot].job, TD_EINTERNAL, m);
                handle_result(&slots[slot].job, alarm);
            } else {
                active++;
            }
        }
        struct pollfd pfd[4097];
        size_t map[4097], np = 0;
        pfd[np++] = (struct pollfd){.fd = ino, .events = POLLIN};
        for (size_t i = 0; i < nslots; i++)
            if (run[i].pid != 0) {
                pfd[np] = (struct pollfd){.fd = run[i].fd, .events = POLLIN};
                map[np++] = i;
            }
        if (ppoll(pfd, (nfds_t)np, NULL, &during_poll) < 0) {
            if (errno == EINTR)
                continue;
            td_error_set(&err, TD_EIO, "waiting for events: %s", strerror(errno));
            status = diag_fail(&err);
            break;
        }
        if (pfd[0].revents & POLLIN)
            read_events(ino, &s, &q, slots, run, nslots);
        for (size_t k = 1; k < np; k++) {
            if (!(pfd[k].revents & (POLLIN | POLLHUP | POLLERR)))
                continue;
            size_t i = map[k];
            if (!diag_job_drain(&run[i]))
                continue;
            close(run[i].fd);
            int ws = diag_job_reap(&run[i]);
            diag_job_finish(&slots[i].job, &run[i], ws);
            active--;
            wfolder *f = folder_named(&s, slots[i].folder);
            handle_result(&slots[i].job, alarm);
            if (slots[i].again && f != NULL) {
                const char *slash = strrchr(slots[i].job.path, '/');
                enqueue(&q, slots, run, nslots, f, slash != NULL ? slash + 1 : slots[i].job.path);
            }
        }
    }
    if (status == 0)
        fprintf(stderr, "diagnose: watch: %s: the recordings in hand %s; stopped\n",
                stop_sig == SIGINT ? "SIGINT" : "SIGTERM",
                stop_count > 1 ? "were stopped (not recorded: diagnosed after a restart)"
                               : "were finished and recorded");
    diag_jobs.run = NULL;
    diag_jobs.nrun = 0;
    diag_jobs.parent_fd[0] = -1;
    for (size_t i = q.head; i < q.n; i++) {
        free(q.p[i].path);
        free(q.p[i].folder);
    }
    free(q.p);
    for (size_t i = 0; slots != NULL && i < nslots; i++) {
        diag_job_clear(&slots[i].job);
        free(slots[i].folder);
    }
    free(slots);
    free(run);
    if (ino >= 0)
        close(ino);
    wset_free(&s);
    td_plant_free(plant);
    td_alarm_free(alarm);
    if (line_fd != STDOUT_FILENO)
        close(line_fd);
    sigprocmask(SIG_SETMASK, &entry_mask, NULL);
    return status != 0 ? status : td_error_exit_code(TD_EINTERRUPT);
}
