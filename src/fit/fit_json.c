/*
 * The JSON of diagnose fit: reading the sweep's manifest.jsonl and writing
 * the fit result.  The only file of src/fit that uses jansson.
 */
#define _POSIX_C_SOURCE 200809L
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fit.h"
#include "turbodiag/ofile.h"

void td_fit_manifest_free(td_fit_manifest *m)
{
    if (m == NULL)
        return;
    free(m->ids);
    free(m->dirs);
    free(m->values);
    free(m->done);
    memset(m, 0, sizeof *m);
}

static td_status grow(td_fit_manifest *m, size_t cap, const char *path, td_error *err)
{
    void *a = realloc(m->ids, cap * sizeof *m->ids);
    if (a)
        m->ids = a;
    void *b = realloc(m->dirs, cap * sizeof *m->dirs);
    if (b)
        m->dirs = b;
    void *c = realloc(m->values, cap * TD_FIT_MAX_PARAMS * sizeof *m->values);
    if (c)
        m->values = c;
    void *d = realloc(m->done, cap * sizeof *m->done);
    if (d)
        m->done = d;
    if (!a || !b || !c || !d)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    return TD_OK;
}

td_status td_fit_manifest_read(const char *path, td_fit_manifest *m, td_error *err)
{
    memset(m, 0, sizeof *m);
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return td_error_set(err, TD_EIO, "%s: cannot open the sweep manifest", path);
    char base[4096];
    snprintf(base, sizeof base, "%s", path);
    char *slash = strrchr(base, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(base, sizeof base, ".");
    char line[65536];
    size_t cap = 0, lineno = 0;
    td_status st = TD_OK;
    while (st == TD_OK && fgets(line, sizeof line, f) != NULL) {
        lineno++;
        if (line[0] == '\n' || line[0] == '\0')
            continue;
        json_error_t je;
        json_t *o = json_loads(line, 0, &je);
        const char *id = NULL, *dir = NULL, *status = NULL;
        json_t *params = NULL;
        if (o == NULL || json_unpack(o, "{s:s, s:o, s:s, s:s}", "id", &id, "parameters", &params,
                                     "dir", &dir, "status", &status) != 0 ||
            !json_is_object(params)) {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%zu: expected a manifest line {\"id\", \"parameters\", \"dir\", "
                              "\"status\"} of simulate sweep%s%s",
                              path, lineno, o == NULL ? ": " : "", o == NULL ? je.text : "");
            json_decref(o);
            break;
        }
        if (m->ncases == cap) {
            cap = cap ? cap * 2 : 64;
            if ((st = grow(m, cap, path, err)) != TD_OK) {
                json_decref(o);
                break;
            }
        }
        size_t i = m->ncases;
        const char *k;
        json_t *v;
        size_t np = 0;
        json_object_foreach(params, k, v)
        {
            if (np >= TD_FIT_MAX_PARAMS || !json_is_number(v)) {
                st = td_error_set(err, TD_EFORMAT, "%s:%zu: parameter %s: expected a number "
                                                   "(at most %d parameters)",
                                  path, lineno, k, TD_FIT_MAX_PARAMS);
                break;
            }
            if (i == 0)
                snprintf(m->names[np], TD_FIT_NAME_MAX, "%s", k);
            else if (strcmp(m->names[np], k) != 0) {
                st = td_error_set(err, TD_EFORMAT, "%s:%zu: parameter %s where line 1 has %s",
                                  path, lineno, k, m->names[np]);
                break;
            }
            m->values[i * TD_FIT_MAX_PARAMS + np] = json_number_value(v);
            np++;
        }
        if (st == TD_OK && i == 0)
            m->nparams = np;
        else if (st == TD_OK && np != m->nparams)
            st = td_error_set(err, TD_EFORMAT, "%s:%zu: %zu parameters where line 1 has %zu",
                              path, lineno, np, m->nparams);
        if (st == TD_OK) {
            snprintf(m->ids[i], TD_FIT_NAME_MAX, "%s", id);
            if (dir[0] == '/')
                snprintf(m->dirs[i], sizeof m->dirs[i], "%s", dir);
            else
                snprintf(m->dirs[i], sizeof m->dirs[i], "%s/%s", base, dir);
            m->done[i] = strcmp(status, "done") == 0;
            m->ncases++;
        }
        json_decref(o);
    }
    fclose(f);
    if (st == TD_OK && m->ncases == 0)
        st = td_error_set(err, TD_ESHORT, "%s: the manifest lists no case", path);
    if (st != TD_OK)
        td_fit_manifest_free(m);
    return st;
}

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

td_status td_fit_write_json(const td_fit_result *r, const char *path, td_error *err)
{
    json_t *root = json_object();
    json_object_set_new(root, "tool", json_string("turbodiag diagnose fit"));
    json_object_set_new(root, "sensor", json_string(r->sensor));
    json_object_set_new(root, "cases", json_integer((json_int_t)r->ncases));
    json_object_set_new(root, "cases_complete", json_integer((json_int_t)r->ncomplete));
    json_object_set_new(root, "spectral_terms", json_integer((json_int_t)r->nspectral));
    json_object_set_new(root, "position_channels", json_integer((json_int_t)r->npositional));
    json_object_set_new(root, "spread_parts", json_integer((json_int_t)r->spread_parts));
    json_object_set_new(root, "distance_threshold", num(r->threshold));
    if (r->ncomplete > 0) {
        const td_fit_case *b = &r->cases[0];
        json_t *best = json_object(), *bp = json_object(), *range = json_object();
        json_object_set_new(best, "id", json_string(b->id));
        json_object_set_new(best, "distance", num(b->distance));
        json_object_set_new(best, "lsd_db", num(b->lsd_db));
        for (size_t p = 0; p < r->nparams; p++) {
            json_object_set_new(bp, r->names[p], num(b->params[p]));
            json_t *rg = json_object();
            json_object_set_new(rg, "min", num(r->lo[p]));
            json_object_set_new(rg, "max", num(r->hi[p]));
            json_object_set_new(range, r->names[p], rg);
        }
        json_object_set_new(best, "parameters", bp);
        json_object_set_new(root, "best", best);
        json_object_set_new(root, "range", range);
    } else {
        json_object_set_new(root, "best", json_null());
    }
    json_t *ranked = json_array();
    for (size_t i = 0; i < r->ncases; i++) {
        const td_fit_case *c = &r->cases[i];
        json_t *o = json_object(), *pp = json_object();
        json_object_set_new(o, "rank", json_integer((json_int_t)i + 1));
        json_object_set_new(o, "id", json_string(c->id));
        for (size_t p = 0; p < r->nparams; p++)
            json_object_set_new(pp, r->names[p], num(c->params[p]));
        json_object_set_new(o, "parameters", pp);
        json_object_set_new(o, "complete", json_boolean(c->complete));
        json_object_set_new(o, "distance", num(c->distance));
        json_object_set_new(o, "spectral", num(c->spectral));
        json_object_set_new(o, "positional", num(c->positional));
        json_object_set_new(o, "spectral_terms", json_integer((json_int_t)c->nspectral));
        json_object_set_new(o, "lsd_db", num(c->lsd_db));
        json_object_set_new(o, "in_range", json_boolean(c->in_range));
        json_array_append_new(ranked, o);
    }
    json_object_set_new(root, "ranked", ranked);
    td_ofile *of = td_ofile_open(path, err);
    if (of == NULL) {
        json_decref(root);
        return err->code;
    }
    int rc = json_dumpf(root, td_ofile_stream(of), JSON_INDENT(2) | JSON_REAL_PRECISION(10));
    json_decref(root);
    if (rc != 0 || fputc('\n', td_ofile_stream(of)) == EOF) {
        td_ofile_abort(of);
        return td_error_set(err, TD_EIO, "%s: cannot write the fit JSON", path);
    }
    return td_ofile_commit(of, err);
}
