/*
 * simulate sweep: expand SWEEP.ini into cases and write the files that run
 * them (docs/simulate.md "simulate sweep").  GNU parallel schedules the cases
 * locally (or over --sshlogin machines) and Slurm on a cluster; this file
 * only writes their inputs, so that the three ways run the same lines.
 */
#define _POSIX_C_SOURCE 200809L
#include "turbodiag/sweep.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "machine/rawini.h"
#include "turbodiag/machine.h"
#include "turbodiag/parse.h"

extern char **environ;

typedef enum { PARAM_NUMBER = 0, PARAM_PACKETS } param_kind;

typedef struct sweep_param {
    char name[64];
    param_kind kind;
    char keys[TD_SWEEP_MAX_KEYS][256]; /* "section NAME.key" */
    size_t nkeys;
    double values[TD_SWEEP_MAX_VALUES]; /* grid values */
    size_t nvalues;
    double lo, hi;                      /* Latin hypercube range */
    int line;
} sweep_param;

struct td_sweep {
    char path[PATH_MAX];
    char dir[PATH_MAX];     /* sweep output folder, absolute */
    char machine[PATH_MAX]; /* absolute */
    char sets[64][320];     /* fixed overrides */
    size_t nsets;
    char args[1024];        /* extra simulate arguments, already quoted */
    sweep_param params[TD_SWEEP_MAX_PARAMS];
    size_t nparams;
    int lhs;
    size_t samples;
    uint64_t seed;
    size_t ncases;
    double *values; /* ncases x nparams */
};

uint64_t td_sweep_rng_next(uint64_t *state)
{
    /* splitmix64: a 64-bit state advanced by the golden-ratio increment
     * and mixed by two xor-shift-multiply rounds; it passes BigCrush and
     * gives the same stream on every platform, so a seed is a design. */
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1) from the top 53 bits. */
static double rng_uniform(uint64_t *state)
{
    return (double)(td_sweep_rng_next(state) >> 11) * 0x1.0p-53;
}

static void dirname_of(const char *path, char *out, size_t n)
{
    const char *slash = strrchr(path, '/');
    if (slash == NULL)
        snprintf(out, n, ".");
    else if (slash == path)
        snprintf(out, n, "/");
    else
        snprintf(out, n, "%.*s", (int)(slash - path), path);
}

/* rel against base folder, made absolute (no symlink resolution needed). */
static int absolute(const char *base, const char *rel, char *out, size_t n)
{
    char tmp[PATH_MAX * 2];
    if (rel[0] == '/')
        snprintf(tmp, sizeof tmp, "%s", rel);
    else if (base[0] == '/')
        snprintf(tmp, sizeof tmp, "%s/%s", base, rel);
    else {
        char cwd[PATH_MAX];
        if (getcwd(cwd, sizeof cwd) == NULL)
            return -1;
        if (strcmp(base, ".") == 0)
            snprintf(tmp, sizeof tmp, "%s/%s", cwd, rel);
        else
            snprintf(tmp, sizeof tmp, "%s/%s/%s", cwd, base, rel);
    }
    if (strlen(tmp) >= n)
        return -1;
    snprintf(out, n, "%s", tmp);
    return 0;
}

static int parse_values(const char *text, double *v, size_t *n)
{
    *n = 0;
    const char *p = text;
    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == ',')
            p++;
        if (*p == '\0')
            break;
        const char *s = p;
        while (*p != '\0' && *p != ' ' && *p != '\t' && *p != ',')
            p++;
        if (*n >= TD_SWEEP_MAX_VALUES || td_parse_double(s, (size_t)(p - s), &v[*n]) != 0)
            return -1;
        (*n)++;
    }
    return *n > 0 ? 0 : -1;
}

/* "LO:HI:STEP" (grid) or "LO:HI" (Latin hypercube). Returns parts read. */
static int parse_range(const char *text, double out[3])
{
    int k = 0;
    const char *p = text;
    for (;;) {
        const char *c = strchr(p, ':');
        size_t len = c ? (size_t)(c - p) : strlen(p);
        if (k >= 3 || td_parse_double(p, len, &out[k]) != 0)
            return -1;
        k++;
        if (c == NULL)
            break;
        p = c + 1;
    }
    return k;
}

#define FAIL(line, ...)                                                                    \
    do {                                                                                   \
        char m_[700];                                                                      \
        snprintf(m_, sizeof m_, __VA_ARGS__);                                              \
        td_error_set(err, TD_EFORMAT, "%s:%d: %s", path, (line), m_);                       \
        goto fail;                                                                         \
    } while (0)

td_sweep *td_sweep_load(const char *path, td_error *err)
{
    td_machine_raw raw;
    memset(&raw, 0, sizeof raw);
    td_sweep *s = calloc(1, sizeof *s);
    if (s == NULL) {
        td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        return NULL;
    }
    if (td_machine_raw_read(path, &raw, err) != TD_OK)
        goto fail_quiet;
    snprintf(s->path, sizeof s->path, "%s", path);
    char base[PATH_MAX];
    dirname_of(path, base, sizeof base);
    int have_sweep = 0, have_machine = 0, have_out = 0;
    s->seed = 1;
    for (size_t i = 0; i < raw.nsections; i++) {
        td_machine_raw_section *sec = &raw.sections[i];
        if (strcmp(sec->kind, "sweep") == 0 && sec->name[0] == '\0') {
            have_sweep = 1;
            for (size_t j = 0; j < sec->nentries; j++) {
                td_machine_raw_entry *e = &sec->entries[j];
                if (strcmp(e->key, "machine") == 0) {
                    if (absolute(base, e->value, s->machine, sizeof s->machine) != 0)
                        FAIL(e->line, "machine path too long");
                    have_machine = 1;
                } else if (strcmp(e->key, "output") == 0) {
                    if (absolute(base, e->value, s->dir, sizeof s->dir) != 0)
                        FAIL(e->line, "output path too long");
                    have_out = 1;
                } else if (strcmp(e->key, "set") == 0) {
                    if (s->nsets >= 64 || strchr(e->value, '=') == NULL ||
                        strchr(e->value, '.') == NULL || strchr(e->value, '\'') != NULL)
                        FAIL(e->line, "set takes 'SECTION.KEY=VALUE' as --set does, at most 64, "
                                      "without quotes (got '%s')", e->value);
                    /* Through the key table, as --set goes: a misspelt key is
                     * named here at its line, not in every case's log. */
                    if (td_machine_key_of_assignment(e->value) == NULL)
                        FAIL(e->line, "set: '%s' is no machine description key "
                                      "(SECTION.KEY=VALUE as --set takes it; docs/machine.md "
                                      "lists them)", e->value);
                    snprintf(s->sets[s->nsets++], sizeof s->sets[0], "%s", e->value);
                } else if (strcmp(e->key, "duration_s") == 0 || strcmp(e->key, "warmup_s") == 0 ||
                           strcmp(e->key, "dt_s") == 0) {
                    double v;
                    if (td_parse_double(e->value, strlen(e->value), &v) != 0 || !(v >= 0))
                        FAIL(e->line, "%s takes a number of seconds >= 0 (got '%s')", e->key,
                             e->value);
                    if (s->nsets >= 64)
                        FAIL(e->line, "at most 64 fixed overrides");
                    snprintf(s->sets[s->nsets++], sizeof s->sets[0], "simulation.%s=%s", e->key,
                             e->value);
                } else if (strcmp(e->key, "design") == 0) {
                    if (strcmp(e->value, "grid") == 0)
                        s->lhs = 0;
                    else if (strcmp(e->value, "lhs") == 0)
                        s->lhs = 1;
                    else
                        FAIL(e->line, "design takes grid or lhs (got '%s')", e->value);
                } else if (strcmp(e->key, "samples") == 0) {
                    long v;
                    if (td_parse_long(e->value, strlen(e->value), 1, TD_SWEEP_MAX_CASES, &v) != 0)
                        FAIL(e->line, "samples takes a whole number from 1 to %d (got '%s')",
                             TD_SWEEP_MAX_CASES, e->value);
                    s->samples = (size_t)v;
                } else if (strcmp(e->key, "seed") == 0) {
                    long v;
                    if (td_parse_long(e->value, strlen(e->value), 0, LONG_MAX, &v) != 0)
                        FAIL(e->line, "seed takes a whole number >= 0 (got '%s')", e->value);
                    s->seed = (uint64_t)v;
                } else {
                    FAIL(e->line, "unknown [sweep] key '%s' (machine, output, set, duration_s, "
                                  "warmup_s, dt_s, design, samples, seed)", e->key);
                }
            }
        } else if (strcmp(sec->kind, "parameter") == 0) {
            if (s->nparams >= TD_SWEEP_MAX_PARAMS)
                FAIL(sec->line, "at most %d [parameter] sections", TD_SWEEP_MAX_PARAMS);
            sweep_param *p = &s->params[s->nparams++];
            p->line = sec->line;
            if (sec->name[0] == '\0' || strlen(sec->name) >= sizeof p->name ||
                strpbrk(sec->name, "\"\\ ") != NULL)
                FAIL(sec->line, "[parameter NAME] needs a name without spaces or quotes, with "
                                "its unit, e.g. [parameter offset_um]");
            for (size_t q = 0; q + 1 < s->nparams; q++)
                if (strcmp(s->params[q].name, sec->name) == 0)
                    FAIL(sec->line, "parameter %s given twice", sec->name);
            snprintf(p->name, sizeof p->name, "%s", sec->name);
            int have_vals = 0;
            for (size_t j = 0; j < sec->nentries; j++) {
                td_machine_raw_entry *e = &sec->entries[j];
                if (strcmp(e->key, "key") == 0) {
                    if (p->nkeys >= TD_SWEEP_MAX_KEYS || strchr(e->value, '.') == NULL ||
                        strpbrk(e->value, "='") != NULL || strlen(e->value) >= 256)
                        FAIL(e->line, "key takes a --set key 'SECTION.KEY' (at most %d per "
                                      "parameter; got '%s')", TD_SWEEP_MAX_KEYS, e->value);
                    snprintf(p->keys[p->nkeys++], sizeof p->keys[0], "%s", e->value);
                } else if (strcmp(e->key, "kind") == 0) {
                    if (strcmp(e->value, "number") == 0)
                        p->kind = PARAM_NUMBER;
                    else if (strcmp(e->value, "worn_packets") == 0)
                        p->kind = PARAM_PACKETS;
                    else
                        FAIL(e->line, "kind takes number or worn_packets (got '%s')", e->value);
                } else if (strcmp(e->key, "values") == 0) {
                    if (parse_values(e->value, p->values, &p->nvalues) != 0)
                        FAIL(e->line, "values takes up to %d decimal numbers (got '%s')",
                             TD_SWEEP_MAX_VALUES, e->value);
                    have_vals = 1;
                } else if (strcmp(e->key, "range") == 0) {
                    double r[3];
                    int k = parse_range(e->value, r);
                    if (k == 3) {
                        if (!(r[2] > 0) || !(r[1] >= r[0]))
                            FAIL(e->line, "range LO:HI:STEP needs LO <= HI and STEP > 0 (got '%s')",
                                 e->value);
                        double n = floor((r[1] - r[0]) / r[2] * (1 + 1e-12)) + 1;
                        if (n > TD_SWEEP_MAX_VALUES)
                            FAIL(e->line, "range '%s' gives more than %d values", e->value,
                                 TD_SWEEP_MAX_VALUES);
                        p->nvalues = (size_t)n;
                        for (size_t v = 0; v < p->nvalues; v++)
                            p->values[v] = r[0] + (double)v * r[2];
                    } else if (k == 2) {
                        if (!(r[1] > r[0]))
                            FAIL(e->line, "range LO:HI needs LO < HI (got '%s')", e->value);
                    } else {
                        FAIL(e->line, "range takes LO:HI:STEP (grid) or LO:HI (lhs) (got '%s')",
                             e->value);
                    }
                    p->lo = r[0];
                    p->hi = r[1];
                    p->nvalues = k == 3 ? p->nvalues : 0;
                    have_vals = k == 3 ? 1 : 2;
                } else {
                    FAIL(e->line, "unknown [parameter] key '%s' (key, kind, values, range)",
                         e->key);
                }
            }
            if (p->nkeys == 0)
                FAIL(sec->line, "parameter %s needs at least one key = SECTION.KEY", p->name);
            if (!have_vals)
                FAIL(sec->line, "parameter %s needs values = ... or range = ...", p->name);
            if (p->kind == PARAM_PACKETS) {
                if (p->nkeys != 1)
                    FAIL(sec->line, "a worn_packets parameter takes one key, the coupling's "
                                    "fretting_packets ('coupling NAME.fretting_packets')");
                const char *dot = strrchr(p->keys[0], '.');
                if (strcmp(dot, ".fretting_packets") != 0)
                    FAIL(sec->line, "a worn_packets parameter takes the key "
                                    "'coupling NAME.fretting_packets' (got '%s')", p->keys[0]);
                for (size_t v = 0; v < p->nvalues; v++)
                    if (p->values[v] != floor(p->values[v]) || p->values[v] < 0 ||
                        p->values[v] > 10000)
                        FAIL(sec->line, "worn_packets values are whole numbers >= 0 (got %g)",
                             p->values[v]);
            }
            p->lo = p->nvalues ? p->values[0] : p->lo;
            if (p->nvalues) {
                p->hi = p->values[0];
                for (size_t v = 0; v < p->nvalues; v++) {
                    p->lo = fmin(p->lo, p->values[v]);
                    p->hi = fmax(p->hi, p->values[v]);
                }
            }
            if (s->lhs == 0 && have_vals == 2)
                FAIL(sec->line, "parameter %s: range LO:HI (no step) is for design = lhs",
                     p->name);
            /* Each varied key is a key --set accepts (the machine
             * description's key table), and a number unless the parameter
             * is worn_packets; checked last so that the parameter's own
             * errors come first. */
            for (size_t j = 0; j < sec->nentries; j++) {
                const td_machine_raw_entry *e = &sec->entries[j];
                if (strcmp(e->key, "key") != 0)
                    continue;
                const td_machine_key *k = td_machine_key_of_assignment(e->value);
                if (k == NULL)
                    FAIL(e->line, "parameter %s: '%s' is no machine description key "
                                  "(SECTION.KEY as --set takes it; docs/machine.md lists them)",
                         p->name, e->value);
                if (p->kind == PARAM_NUMBER && k->type != TD_MKEY_REAL &&
                    k->type != TD_MKEY_INT && k->type != TD_MKEY_LONG)
                    FAIL(e->line, "parameter %s: [%s] %s takes words, not a number (kind = "
                                  "number)", p->name, k->section, k->key);
            }
        } else {
            FAIL(sec->line, "unknown section [%s%s%s] ([sweep] and [parameter NAME])", sec->kind,
                 sec->name[0] ? " " : "", sec->name);
        }
    }
    if (!have_sweep || !have_machine)
        FAIL(0, "needs a [sweep] section with machine = BASE.ini");
    if (s->nparams == 0)
        FAIL(0, "needs at least one [parameter NAME] section");
    if (!have_out) {
        char stem[PATH_MAX];
        snprintf(stem, sizeof stem, "%s", path);
        size_t n = strlen(stem);
        if (n > 4 && strcmp(stem + n - 4, ".ini") == 0)
            stem[n - 4] = '\0';
        else
            snprintf(stem + n, sizeof stem - n, ".d");
        if (absolute(".", stem, s->dir, sizeof s->dir) != 0)
            FAIL(0, "output path too long");
    }
    /* Expand. */
    if (s->lhs) {
        if (s->samples == 0)
            FAIL(0, "design = lhs needs samples = N");
        s->ncases = s->samples;
    } else {
        double n = 1;
        for (size_t p = 0; p < s->nparams; p++)
            n *= (double)s->params[p].nvalues;
        if (n > TD_SWEEP_MAX_CASES)
            FAIL(0, "the grid has %.0f cases, more than %d", n, TD_SWEEP_MAX_CASES);
        s->ncases = (size_t)n;
    }
    s->values = calloc(s->ncases * s->nparams, sizeof *s->values);
    if (s->values == NULL) {
        td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
        goto fail_quiet;
    }
    if (s->lhs) {
        /* Latin hypercube: each parameter's range cut into N equal strata,
         * one sample per stratum at a uniform position in it, the strata
         * of each parameter in an independent random order (Fisher-Yates,
         * McKay, Beckman and Conover 1979). */
        uint64_t st = s->seed;
        size_t *perm = malloc(s->ncases * sizeof *perm);
        if (perm == NULL) {
            td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
            goto fail_quiet;
        }
        for (size_t p = 0; p < s->nparams; p++) {
            sweep_param *pp = &s->params[p];
            for (size_t i = 0; i < s->ncases; i++)
                perm[i] = i;
            for (size_t i = s->ncases; i > 1; i--) {
                size_t j = (size_t)(rng_uniform(&st) * (double)i);
                size_t t = perm[i - 1];
                perm[i - 1] = perm[j];
                perm[j] = t;
            }
            for (size_t i = 0; i < s->ncases; i++) {
                double u = ((double)perm[i] + rng_uniform(&st)) / (double)s->ncases;
                double v = pp->lo + u * (pp->hi - pp->lo);
                if (pp->kind == PARAM_PACKETS)
                    v = fmin(pp->hi, fmax(pp->lo, round(v)));
                s->values[i * s->nparams + p] = v;
            }
        }
        free(perm);
    } else {
        /* Full grid, the last parameter varying fastest. */
        for (size_t i = 0; i < s->ncases; i++) {
            size_t r = i;
            for (size_t p = s->nparams; p-- > 0;) {
                size_t nv = s->params[p].nvalues;
                s->values[i * s->nparams + p] = s->params[p].values[r % nv];
                r /= nv;
            }
        }
    }
    td_machine_raw_free(&raw);
    return s;
fail:
fail_quiet:
    td_machine_raw_free(&raw);
    td_sweep_free(s);
    return NULL;
}

void td_sweep_free(td_sweep *s)
{
    if (s == NULL)
        return;
    free(s->values);
    free(s);
}

size_t td_sweep_ncases(const td_sweep *s) { return s->ncases; }
size_t td_sweep_nparams(const td_sweep *s) { return s->nparams; }
const char *td_sweep_param_name(const td_sweep *s, size_t p) { return s->params[p].name; }
double td_sweep_case_value(const td_sweep *s, size_t i, size_t p)
{
    return s->values[i * s->nparams + p];
}
const char *td_sweep_dir(const td_sweep *s) { return s->dir; }

static void case_id(size_t i, char *out, size_t n) { snprintf(out, n, "case-%05zu", i + 1); }

int td_sweep_case_done(const td_sweep *s, size_t i)
{
    char id[32], p[PATH_MAX + 64];
    struct stat st;
    case_id(i, id, sizeof id);
    snprintf(p, sizeof p, "%s/%s/summary.json", s->dir, id);
    return stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

/* The overrides of case i, as "SECTION.KEY=VALUE" strings; returns count. */
static size_t case_overrides(const td_sweep *s, size_t i, char out[][320], size_t max)
{
    size_t n = 0;
    for (size_t k = 0; k < s->nsets && n < max; k++)
        snprintf(out[n++], 320, "%s", s->sets[k]);
    for (size_t p = 0; p < s->nparams; p++) {
        const sweep_param *pp = &s->params[p];
        double v = td_sweep_case_value(s, i, p);
        if (pp->kind == PARAM_PACKETS) {
            /* N worn packets: packets 1..N, one contiguous sector (wear
             * spreads from where it starts).  The loader needs at least
             * one packet listed, so N = 0 lists packet 1 with no damage:
             * no extra gap and the intact friction. */
            char sec[256];
            const char *dot = strrchr(pp->keys[0], '.');
            snprintf(sec, sizeof sec, "%.*s", (int)(dot - pp->keys[0]), pp->keys[0]);
            if (v >= 1) {
                if (n < max)
                    snprintf(out[n++], 320, "%s=1-%.0f", pp->keys[0], v);
            } else if (n + 3 <= max) {
                snprintf(out[n++], 320, "%s=1", pp->keys[0]);
                snprintf(out[n++], 320, "%s.fretting_extra_gap_m=0", sec);
                snprintf(out[n++], 320, "%s.fretting_friction=0", sec);
            }
        } else {
            for (size_t k = 0; k < pp->nkeys && n < max; k++)
                snprintf(out[n++], 320, "%s=%.12g", pp->keys[k], v);
        }
    }
    return n;
}

/* Write text through PATH.tmp and rename. */
static td_status write_atomic(const char *path, const char *text, size_t len, int mode,
                              td_error *err)
{
    char tmp[PATH_MAX + 8];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, mode);
    if (fd < 0)
        return td_error_set(err, TD_EIO, "%s: cannot write: %s", tmp, strerror(errno));
    size_t off = 0;
    while (off < len) {
        ssize_t w = write(fd, text + off, len - off);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            int e = errno;
            close(fd);
            unlink(tmp);
            return td_error_set(err, TD_EIO, "%s: cannot write: %s", tmp, strerror(e));
        }
        off += (size_t)w;
    }
    if (fsync(fd) != 0 || close(fd) != 0) {
        unlink(tmp);
        return td_error_set(err, TD_EIO, "%s: cannot write: %s", tmp, strerror(errno));
    }
    if (rename(tmp, path) != 0) {
        unlink(tmp);
        return td_error_set(err, TD_EIO, "%s: cannot rename into place: %s", path,
                            strerror(errno));
    }
    return TD_OK;
}

/* A growing string buffer. */
typedef struct sbuf {
    char *s;
    size_t len, cap;
    int oom;
} sbuf;

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void sb_printf(sbuf *b, const char *fmt, ...)
{
    va_list ap;
    for (;;) {
        size_t room = b->cap - b->len;
        va_start(ap, fmt);
        int n = vsnprintf(b->s ? b->s + b->len : NULL, room, fmt, ap);
        va_end(ap);
        if (n < 0) {
            b->oom = 1;
            return;
        }
        if ((size_t)n < room) {
            b->len += (size_t)n;
            return;
        }
        size_t nc = (b->cap + (size_t)n + 1) * 2;
        char *ns = realloc(b->s, nc);
        if (ns == NULL) {
            b->oom = 1;
            return;
        }
        b->s = ns;
        b->cap = nc;
    }
}

/* Single-quote for sh: ' becomes '\'' . */
static void sb_quote(sbuf *b, const char *t)
{
    sb_printf(b, "'");
    for (const char *p = t; *p; p++) {
        if (*p == '\'')
            sb_printf(b, "'\\''");
        else
            sb_printf(b, "%c", *p);
    }
    sb_printf(b, "'");
}

/* JSON string (the names and paths here are plain text). */
static void sb_json(sbuf *b, const char *t)
{
    sb_printf(b, "\"");
    for (const unsigned char *p = (const unsigned char *)t; *p; p++) {
        if (*p == '"' || *p == '\\')
            sb_printf(b, "\\%c", *p);
        else if (*p < 0x20)
            sb_printf(b, "\\u%04x", *p);
        else
            sb_printf(b, "%c", *p);
    }
    sb_printf(b, "\"");
}

static void case_command(const td_sweep *s, size_t i, const char *sim, sbuf *b)
{
    char id[32], dir[PATH_MAX + 40], tmp[PATH_MAX + 48], summ[PATH_MAX + 64];
    char (*ov)[320] = malloc(96 * sizeof *ov);
    case_id(i, id, sizeof id);
    snprintf(dir, sizeof dir, "%s/%s", s->dir, id);
    snprintf(tmp, sizeof tmp, "%s.tmp", dir);
    snprintf(summ, sizeof summ, "%s/summary.json", dir);
    /* Idempotent: a complete case is left alone; otherwise the case is
     * written to CASE.tmp and renamed only when simulate succeeded. */
    sb_printf(b, "test -f ");
    sb_quote(b, summ);
    sb_printf(b, " || { rm -rf ");
    sb_quote(b, tmp);
    sb_printf(b, " && ");
    sb_quote(b, sim);
    if (ov == NULL) {
        b->oom = 1;
        return;
    }
    size_t n = case_overrides(s, i, ov, 96);
    for (size_t k = 0; k < n; k++) {
        sb_printf(b, " --set ");
        sb_quote(b, ov[k]);
    }
    free(ov);
    sb_printf(b, " -o ");
    sb_quote(b, tmp);
    sb_printf(b, " ");
    sb_quote(b, s->machine);
    sb_printf(b, " && mv -T ");
    sb_quote(b, tmp);
    sb_printf(b, " ");
    sb_quote(b, dir);
    sb_printf(b, "; }\n");
}

td_status td_sweep_write_manifest(const td_sweep *s, int failed, size_t *ndone, td_error *err)
{
    sbuf b = {0};
    size_t done = 0;
    for (size_t i = 0; i < s->ncases; i++) {
        char id[32];
        case_id(i, id, sizeof id);
        int d = td_sweep_case_done(s, i);
        done += (size_t)d;
        sb_printf(&b, "{\"case\": %zu, \"id\": \"%s\", \"parameters\": {", i + 1, id);
        for (size_t p = 0; p < s->nparams; p++) {
            sb_printf(&b, "%s", p ? ", " : "");
            sb_json(&b, s->params[p].name);
            sb_printf(&b, ": %.12g", td_sweep_case_value(s, i, p));
        }
        sb_printf(&b, "}, \"dir\": \"%s\", \"status\": \"%s\"}\n", id,
                  d ? "done" : failed ? "failed" : "pending");
    }
    td_status st = TD_OK;
    if (b.oom)
        st = td_error_set(err, TD_ENOMEM, "%s: out of memory", s->dir);
    else {
        char mp[PATH_MAX + 32];
        snprintf(mp, sizeof mp, "%s/manifest.jsonl", s->dir);
        st = write_atomic(mp, b.s ? b.s : "", b.len, 0666, err);
    }
    free(b.s);
    if (ndone)
        *ndone = done;
    return st;
}

td_status td_sweep_prepare(td_sweep *s, const char *sim, size_t *pending, td_error *err)
{
    if (mkdir(s->dir, 0777) != 0 && errno != EEXIST)
        return td_error_set(err, TD_EIO, "%s: cannot create the sweep folder: %s", s->dir,
                            strerror(errno));
    struct stat st;
    if (stat(s->dir, &st) != 0 || !S_ISDIR(st.st_mode))
        return td_error_set(err, TD_EIO, "%s: not a folder", s->dir);
    sbuf all = {0}, pend = {0};
    size_t np = 0;
    for (size_t i = 0; i < s->ncases; i++) {
        case_command(s, i, sim, &all);
        if (!td_sweep_case_done(s, i)) {
            case_command(s, i, sim, &pend);
            np++;
        }
    }
    sbuf sb = {0};
    char cmds[PATH_MAX + 32];
    snprintf(cmds, sizeof cmds, "%s/commands.txt", s->dir);
    sb_printf(&sb,
              "#!/bin/bash\n"
              "# Slurm job array written by `simulate sweep`: task i runs line i of\n"
              "# commands.txt, the same line GNU parallel runs locally.  A complete case\n"
              "# is skipped, so a requeued or repeated task is harmless.\n"
              "#SBATCH --job-name=turbodiag-sweep\n"
              "#SBATCH --array=1-%zu\n"
              "#SBATCH --ntasks=1\n"
              "#SBATCH --cpus-per-task=1\n"
              "#SBATCH --output=",
              s->ncases);
    sb_printf(&sb, "%s/slurm-%%A_%%a.out\n", s->dir);
    sb_printf(&sb, "set -eu\nline=$(sed -n \"${SLURM_ARRAY_TASK_ID}p\" ");
    sb_quote(&sb, cmds);
    sb_printf(&sb, ")\ntest -n \"$line\"\nexec bash -c \"$line\"\n");
    td_status rc = TD_OK;
    if (all.oom || pend.oom || sb.oom) {
        rc = td_error_set(err, TD_ENOMEM, "%s: out of memory", s->dir);
    } else {
        char pp[PATH_MAX + 32], sp[PATH_MAX + 32];
        snprintf(pp, sizeof pp, "%s/pending.txt", s->dir);
        snprintf(sp, sizeof sp, "%s/sweep.sbatch", s->dir);
        /* Temporaries of cases a killed run left behind go first. */
        for (size_t i = 0; i < s->ncases && rc == TD_OK; i++) {
            char id[32], tmp[PATH_MAX + 48];
            case_id(i, id, sizeof id);
            snprintf(tmp, sizeof tmp, "%s/%s.tmp", s->dir, id);
            if (lstat(tmp, &st) == 0) {
                pid_t pid = fork();
                if (pid == 0) {
                    execlp("rm", "rm", "-rf", "--", tmp, (char *)NULL);
                    _exit(127);
                }
                int ws = 0;
                if (pid < 0 || waitpid(pid, &ws, 0) < 0 || !WIFEXITED(ws) ||
                    WEXITSTATUS(ws) != 0)
                    rc = td_error_set(err, TD_EIO, "%s: cannot remove an unfinished case", tmp);
            }
        }
        if (rc == TD_OK)
            rc = write_atomic(cmds, all.s ? all.s : "", all.len, 0666, err);
        if (rc == TD_OK)
            rc = write_atomic(pp, pend.s ? pend.s : "", pend.len, 0666, err);
        if (rc == TD_OK)
            rc = write_atomic(sp, sb.s, sb.len, 0777, err);
        if (rc == TD_OK)
            rc = td_sweep_write_manifest(s, 0, NULL, err);
    }
    free(all.s);
    free(pend.s);
    free(sb.s);
    if (pending)
        *pending = np;
    return rc;
}

td_status td_sweep_run_parallel(const td_sweep *s, unsigned jobs, int bar, int *exit_status,
                                td_error *err)
{
    char pp[PATH_MAX + 32], jl[PATH_MAX + 32], jobs_s[32];
    snprintf(pp, sizeof pp, "%s/pending.txt", s->dir);
    snprintf(jl, sizeof jl, "%s/joblog.txt", s->dir);
    snprintf(jobs_s, sizeof jobs_s, "%u", jobs);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, pp, O_RDONLY, 0);
    /* --will-cite silences the citation notice; --halt never keeps every
     * other case running when one fails (its exit status counts them). */
    char a0[] = "parallel", a1[] = "--will-cite", a2[] = "-j", a4[] = "--joblog",
         a6[] = "--halt", a7[] = "never", a8[] = "--bar";
    char *argv[] = {a0, a1, a2, jobs_s, a4, jl, a6, a7, bar ? a8 : NULL, NULL};
    pid_t pid;
    int rc = posix_spawnp(&pid, "parallel", &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0)
        return td_error_set(err, TD_EIO, "cannot start GNU parallel (apt-get install parallel): %s",
                            strerror(rc));
    int ws = 0;
    while (waitpid(pid, &ws, 0) < 0) {
        if (errno != EINTR)
            return td_error_set(err, TD_EIO, "waiting for GNU parallel: %s", strerror(errno));
    }
    if (WIFSIGNALED(ws))
        return td_error_set(err, TD_EINTERRUPT, "GNU parallel was killed by signal %d",
                            WTERMSIG(ws));
    *exit_status = WEXITSTATUS(ws);
    return TD_OK;
}
