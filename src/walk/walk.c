/* The search for recordings under folders (see walk.h): descriptor-relative
 * (openat, fstatat) so that what is examined is what is opened, every file
 * and folder once by device and inode, special files never opened. */
#define _XOPEN_SOURCE 700
#include "turbodiag/walk.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <search.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

/* A file or folder already taken: device and inode. */
typedef struct walk_key {
    dev_t dev;
    ino_t ino;
} walk_key;

struct td_walk {
    bool follow_links;
    td_walk_entry *e;
    size_t n, cap;
    td_walk_counts counts;
    void *seen;       /* tsearch tree of walk_key                         */
    walk_key **keys;  /* every key in the tree, to delete and free them   */
    size_t nkeys, capkeys;
};

static int key_cmp(const void *a, const void *b)
{
    const walk_key *x = a, *y = b;
    if (x->dev != y->dev)
        return x->dev < y->dev ? -1 : 1;
    if (x->ino != y->ino)
        return x->ino < y->ino ? -1 : 1;
    return 0;
}

/* 1 if (dev, ino) was new and is now recorded, 0 if seen before, -1 when
 * out of memory. */
static int mark_seen(td_walk *w, const struct stat *sb)
{
    walk_key probe = {sb->st_dev, sb->st_ino};
    if (tfind(&probe, &w->seen, key_cmp) != NULL)
        return 0;
    if (w->nkeys == w->capkeys) {
        size_t cap = w->capkeys ? 2 * w->capkeys : 256;
        walk_key **g = realloc(w->keys, cap * sizeof *g);
        if (g == NULL)
            return -1;
        w->keys = g;
        w->capkeys = cap;
    }
    walk_key *k = malloc(sizeof *k);
    if (k == NULL)
        return -1;
    *k = probe;
    if (tsearch(k, &w->seen, key_cmp) == NULL) {
        free(k);
        return -1;
    }
    w->keys[w->nkeys++] = k;
    return 1;
}

/* Append an entry; message is printf-formatted after the path. */
#if defined(__GNUC__)
__attribute__((format(printf, 5, 6)))
#endif
static int add_entry(td_walk *w, td_walk_kind kind, td_status code, const char *path,
                     const char *fmt, ...)
{
    if (w->n == w->cap) {
        size_t cap = w->cap ? 2 * w->cap : 64;
        td_walk_entry *g = realloc(w->e, cap * sizeof *g);
        if (g == NULL)
            return -1;
        w->e = g;
        w->cap = cap;
    }
    td_walk_entry *e = &w->e[w->n];
    memset(e, 0, sizeof *e);
    e->kind = kind;
    e->code = code;
    if ((e->path = strdup(path)) == NULL)
        return -1;
    if (fmt != NULL) {
        char what[512];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(what, sizeof what, fmt, ap);
        va_end(ap);
        size_t len = strlen(path) + strlen(what) + 3;
        if ((e->message = malloc(len)) == NULL) {
            free(e->path);
            return -1;
        }
        snprintf(e->message, len, "%s: %s", path, what);
    }
    w->n++;
    return 0;
}

static const char *kind_name(mode_t m)
{
    if (S_ISFIFO(m))
        return "a FIFO";
    if (S_ISSOCK(m))
        return "a socket";
    if (S_ISCHR(m))
        return "a character device";
    if (S_ISBLK(m))
        return "a block device";
    return "not a regular file";
}

/* A regular file: an entry unless the same file was taken already. */
static int add_file(td_walk *w, const char *path, const struct stat *sb)
{
    int fresh = mark_seen(w, sb);
    if (fresh < 0)
        return -1;
    if (fresh == 0) {
        w->counts.repeats++;
        return 0;
    }
    return add_entry(w, TD_WALK_RECORDING, TD_OK, path, NULL);
}

static int name_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static char *join(const char *dir, const char *name)
{
    size_t nd = strlen(dir), len = nd + strlen(name) + 2;
    char *p = malloc(len);
    if (p != NULL)
        snprintf(p, len, "%s%s%s", dir, (nd > 0 && dir[nd - 1] == '/') ? "" : "/", name);
    return p;
}

/* Everything under the open folder dfd (which this call closes), reached
 * as path.  -1 only when out of memory. */
static int walk_dir(td_walk *w, int dfd, const char *path)
{
    DIR *d = fdopendir(dfd);
    if (d == NULL) {
        int e = errno;
        close(dfd);
        return add_entry(w, TD_WALK_FAILED, TD_EIO, path, "cannot read the folder: %s",
                         strerror(e));
    }
    char **names = NULL;
    size_t n = 0, cap = 0;
    int rc = 0;
    struct dirent *de;
    errno = 0;
    while ((de = readdir(d)) != NULL) {
        if (de->d_name[0] == '.')
            continue; /* ., .. and hidden files (temporaries, .git) */
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            char **g = realloc(names, cap * sizeof *g);
            if (g == NULL) {
                rc = -1;
                break;
            }
            names = g;
        }
        if ((names[n] = strdup(de->d_name)) == NULL) {
            rc = -1;
            break;
        }
        n++;
        errno = 0;
    }
    if (rc == 0 && de == NULL && errno != 0)
        rc = add_entry(w, TD_WALK_FAILED, TD_EIO, path, "cannot read the folder: %s",
                       strerror(errno));
    if (n > 1)
        qsort(names, n, sizeof *names, name_cmp);
    int fd = dirfd(d);
    for (size_t i = 0; i < n && rc == 0; i++) {
        char *p = join(path, names[i]);
        if (p == NULL) {
            rc = -1;
            break;
        }
        struct stat sb;
        bool link = false;
        if (fstatat(fd, names[i], &sb, AT_SYMLINK_NOFOLLOW) != 0) {
            /* Removed since the folder was read: nothing to take. */
            if (errno != ENOENT)
                rc = add_entry(w, TD_WALK_FAILED, TD_EIO, p, "cannot examine: %s",
                               strerror(errno));
            free(p);
            continue;
        }
        if (S_ISLNK(sb.st_mode)) {
            link = true;
            if (!w->follow_links) {
                w->counts.links_not_followed++;
                free(p);
                continue;
            }
            if (fstatat(fd, names[i], &sb, 0) != 0) {
                rc = add_entry(w, TD_WALK_SKIPPED, TD_OK, p, "broken symbolic link (%s), skipped",
                               strerror(errno));
                free(p);
                continue;
            }
        }
        if (S_ISDIR(sb.st_mode)) {
            int flags = O_RDONLY | O_DIRECTORY | O_NONBLOCK | O_CLOEXEC;
            if (!w->follow_links)
                flags |= O_NOFOLLOW; /* replaced by a link since fstatat: refused */
            int cfd = openat(fd, names[i], flags);
            struct stat cs;
            if (cfd < 0 || fstat(cfd, &cs) != 0) {
                rc = add_entry(w, TD_WALK_FAILED, TD_EIO, p, "cannot open the folder: %s",
                               strerror(errno));
                if (cfd >= 0)
                    close(cfd);
            } else {
                /* The folder opened, not the one examined, is what counts. */
                int fresh = mark_seen(w, &cs);
                if (fresh < 0) {
                    close(cfd);
                    rc = -1;
                } else if (fresh == 0) {
                    close(cfd); /* a loop, or another way into a folder searched */
                    w->counts.repeats++;
                } else {
                    rc = walk_dir(w, cfd, p);
                }
            }
        } else if (S_ISREG(sb.st_mode)) {
            if (td_walk_is_recording_name(names[i]))
                rc = add_file(w, p, &sb);
        } else {
            rc = add_entry(w, TD_WALK_SKIPPED, TD_OK, p, "%s%s, not a regular file: skipped, "
                           "not opened", link ? "a link to " : "", kind_name(sb.st_mode));
        }
        free(p);
    }
    for (size_t i = 0; i < n; i++)
        free(names[i]);
    free(names);
    closedir(d);
    return rc;
}

td_walk *td_walk_alloc(const td_walk_options *opt, td_error *err)
{
    td_walk *w = calloc(1, sizeof *w);
    if (w == NULL) {
        td_error_set(err, TD_ENOMEM, "out of memory listing the recordings");
        return NULL;
    }
    w->follow_links = opt != NULL && opt->follow_links;
    return w;
}

td_status td_walk_add(td_walk *w, const char *path, td_error *err)
{
    struct stat sb;
    int rc;
    /* A path the user named is taken as meant: a link to it is followed. */
    if (stat(path, &sb) != 0) {
        rc = add_entry(w, TD_WALK_FAILED, TD_EIO, path, "cannot open: %s", strerror(errno));
    } else if (S_ISDIR(sb.st_mode)) {
        int fd = open(path, O_RDONLY | O_DIRECTORY | O_NONBLOCK | O_CLOEXEC);
        struct stat cs;
        if (fd < 0 || fstat(fd, &cs) != 0) {
            rc = add_entry(w, TD_WALK_FAILED, TD_EIO, path, "cannot open the folder: %s",
                           strerror(errno));
            if (fd >= 0)
                close(fd);
        } else {
            int fresh = mark_seen(w, &cs);
            if (fresh <= 0) {
                close(fd);
                if (fresh == 0)
                    w->counts.repeats++;
                rc = fresh;
            } else {
                rc = walk_dir(w, fd, path);
            }
        }
    } else if (S_ISREG(sb.st_mode)) {
        rc = add_file(w, path, &sb);
    } else {
        rc = add_entry(w, TD_WALK_FAILED, TD_EIO, path,
                       "%s, not a regular file: not read (a recording must be a file)",
                       kind_name(sb.st_mode));
    }
    if (rc != 0)
        return td_error_set(err, TD_ENOMEM, "out of memory listing the recordings");
    return TD_OK;
}

const td_walk_entry *td_walk_entries(const td_walk *w, size_t *n)
{
    *n = w->n;
    return w->e;
}

td_walk_counts td_walk_get_counts(const td_walk *w) { return w->counts; }

bool td_walk_is_recording_name(const char *name)
{
    static const char *const ext[] = {".wav", ".flac", ".rf64", ".w64", ".csv",
                                      ".aif", ".aiff", ".caf", ".mat"};
    size_t n = strlen(name);
    for (size_t i = 0; i < sizeof ext / sizeof ext[0]; i++) {
        size_t e = strlen(ext[i]);
        if (n > e && strcasecmp(name + n - e, ext[i]) == 0)
            return true;
    }
    return false;
}

void td_walk_free(td_walk *w)
{
    if (w == NULL)
        return;
    for (size_t i = 0; i < w->n; i++) {
        free(w->e[i].path);
        free(w->e[i].message);
    }
    free(w->e);
    for (size_t i = 0; i < w->nkeys; i++) {
        tdelete(w->keys[i], &w->seen, key_cmp);
        free(w->keys[i]);
    }
    free(w->keys);
    free(w);
}
