/* A plant's folders (turbodiag/plant.h), read through the machine
 * description's INI reader, so that inih stays in rawini.c alone. */
#define _POSIX_C_SOURCE 200809L
#include "turbodiag/plant.h"

#include <stdlib.h>
#include <string.h>

#include "rawini.h"

void td_plant_free(td_plant *p)
{
    if (p == NULL)
        return;
    for (size_t i = 0; i < p->n; i++) {
        td_plant_folder *f = &p->folders[i];
        free(f->name);
        free(f->path);
        free(f->machine_name);
        free(f->sensor);
        free(f->machine);
        free(f->baseline);
    }
    free(p->folders);
    free(p);
}

/* value as a path: relative ones are taken from dir (the folder of the
 * configuration file, "" for the current one). */
static char *path_from(const char *dir, const char *value)
{
    size_t nd = strlen(dir), nv = strlen(value);
    bool rel = value[0] != '/' && nd > 0;
    char *p = malloc(nd + nv + 2);
    if (p == NULL)
        return NULL;
    if (rel) {
        memcpy(p, dir, nd);
        p[nd] = '/';
        memcpy(p + nd + 1, value, nv + 1);
    } else {
        memcpy(p, value, nv + 1);
    }
    return p;
}

/* Without trailing slashes (but "/" stays), so that "a/" and "a" are the
 * same folder for the duplicate check and in messages. */
static void trim_slashes(char *p)
{
    size_t n = strlen(p);
    while (n > 1 && p[n - 1] == '/')
        p[--n] = '\0';
}

static td_status fill_folder(const char *file, const char *dir, const td_machine_raw_section *s,
                             td_plant_folder *f, td_error *err)
{
    f->line = s->line;
    if ((f->name = strdup(s->name)) == NULL)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", file);
    for (size_t k = 0; k < s->nentries; k++) {
        const td_machine_raw_entry *e = &s->entries[k];
        char **slot = NULL;
        bool is_path = true;
        if (strcmp(e->key, "path") == 0)
            slot = &f->path;
        else if (strcmp(e->key, "machine") == 0)
            slot = &f->machine;
        else if (strcmp(e->key, "baseline") == 0)
            slot = &f->baseline;
        else if (strcmp(e->key, "machine-name") == 0)
            slot = &f->machine_name, is_path = false;
        else if (strcmp(e->key, "sensor") == 0)
            slot = &f->sensor, is_path = false;
        else
            return td_error_set(err, TD_EFORMAT,
                                "%s:%d: unknown key '%s' in [folder %s] (expected path, "
                                "machine-name, sensor, machine or baseline)",
                                file, e->line, e->key, s->name);
        if (*slot != NULL)
            return td_error_set(err, TD_EFORMAT, "%s:%d: '%s' given twice in [folder %s]", file,
                                e->line, e->key, s->name);
        if (e->value[0] == '\0')
            return td_error_set(err, TD_EFORMAT, "%s:%d: '%s' is empty in [folder %s]", file,
                                e->line, e->key, s->name);
        *slot = is_path ? path_from(dir, e->value) : strdup(e->value);
        if (*slot == NULL)
            return td_error_set(err, TD_ENOMEM, "%s: out of memory", file);
    }
    if (f->path == NULL)
        return td_error_set(err, TD_EFORMAT, "%s:%d: [folder %s] has no 'path = FOLDER'", file,
                            s->line, s->name);
    trim_slashes(f->path);
    return TD_OK;
}

td_status td_plant_read(const char *path, td_plant **out, td_error *err)
{
    *out = NULL;
    td_machine_raw raw;
    memset(&raw, 0, sizeof raw);
    td_status st = td_machine_raw_read(path, &raw, err);
    td_plant *p = st == TD_OK ? calloc(1, sizeof *p) : NULL;
    if (st == TD_OK && p == NULL)
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    if (st == TD_OK && raw.nsections > 0 &&
        (p->folders = calloc(raw.nsections, sizeof *p->folders)) == NULL)
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    /* The folder of the file, for relative paths. */
    char *dir = st == TD_OK ? strdup(path) : NULL;
    if (st == TD_OK && dir == NULL)
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    if (dir != NULL) {
        char *slash = strrchr(dir, '/');
        if (slash == NULL)
            dir[0] = '\0';
        else if (slash == dir)
            dir[1] = '\0';
        else
            *slash = '\0';
    }
    for (size_t i = 0; i < raw.nsections && st == TD_OK; i++) {
        const td_machine_raw_section *s = &raw.sections[i];
        if (strcmp(s->kind, "folder") != 0 || s->name[0] == '\0') {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%d: section [%s%s%s]: expected [folder NAME], one per folder",
                              path, s->line, s->kind, s->name[0] ? " " : "", s->name);
            break;
        }
        st = fill_folder(path, dir, s, &p->folders[p->n], err);
        p->n++; /* counted even when half filled, so that it is freed */
        for (size_t k = 0; k + 1 < p->n && st == TD_OK; k++)
            if (strcmp(p->folders[k].path, p->folders[p->n - 1].path) == 0)
                st = td_error_set(err, TD_EFORMAT,
                                  "%s:%d: folder %s is already [folder %s] (line %d)", path,
                                  s->line, p->folders[k].path, p->folders[k].name,
                                  p->folders[k].line);
    }
    if (st == TD_OK && p->n == 0)
        st = td_error_set(err, TD_EINVAL, "%s: no [folder NAME] section: nothing to watch", path);
    free(dir);
    td_machine_raw_free(&raw);
    if (st != TD_OK) {
        td_plant_free(p);
        return st;
    }
    *out = p;
    return TD_OK;
}
