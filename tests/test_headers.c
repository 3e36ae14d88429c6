/* The public headers as a user of the installed library sees them (issue
 * 17): include/turbodiag.h includes every header of include/turbodiag/;
 * each public header includes only other public headers and the C standard
 * library (never src/, tests/support or a dependency's header such as
 * klu.h or fftw3.h, so that turbodiag.pc needs no -I of its own beyond
 * includedir); and each compiles on its own, included twice (its guard),
 * with the build's strict C11 warnings and as C++. */
#define _GNU_SOURCE
#include "tdtest.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* From install.mk: the compiler and warnings of the build. */
#ifndef TD_TEST_CC
#define TD_TEST_CC "cc"
#endif
#ifndef TD_TEST_WARN
#define TD_TEST_WARN "-Wall -Wextra -Wpedantic -Werror"
#endif

#define MAX_HEADERS 256

static int cmp_name(const void *a, const void *b)
{
    return strcmp((const char *)a, (const char *)b);
}

/* The names (x.h) of include/turbodiag/, sorted; returns how many. */
static size_t public_headers(char names[][64])
{
    DIR *d = opendir("include/turbodiag");
    assert_non_null(d);
    size_t n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        size_t len = strlen(e->d_name);
        if (len > 2 && strcmp(e->d_name + len - 2, ".h") == 0) {
            assert_true(n < MAX_HEADERS && len < 64);
            snprintf(names[n++], 64, "%s", e->d_name);
        }
    }
    closedir(d);
    qsort(names, n, 64, cmp_name);
    assert_true(n > 0);
    return n;
}

static int is_public(char names[][64], size_t n, const char *name)
{
    for (size_t i = 0; i < n; i++)
        if (strcmp(names[i], name) == 0)
            return 1;
    return 0;
}

/* The targets of the #include lines of a file, one per call: *pos walks
 * the text; the target (between the quotes or angle brackets, the kind
 * in *quote) goes to out.  0 at the end. */
static int next_include(const char *text, size_t *pos, char *out, size_t n, char *quote)
{
    const char *p = text + *pos;
    while (*p != '\0') {
        const char *line = p;
        const char *eol = strchr(p, '\n');
        p = eol ? eol + 1 : line + strlen(line);
        while (*line == ' ' || *line == '\t')
            line++;
        if (*line != '#')
            continue;
        line++;
        while (*line == ' ' || *line == '\t')
            line++;
        if (strncmp(line, "include", 7) != 0)
            continue;
        line += 7;
        while (*line == ' ' || *line == '\t')
            line++;
        char close = *line == '<' ? '>' : *line == '"' ? '"' : 0;
        assert_true(close != 0); /* no computed includes in public headers */
        const char *end = strchr(line + 1, close);
        assert_non_null(end);
        size_t len = (size_t)(end - line - 1);
        assert_true(len < n);
        memcpy(out, line + 1, len);
        out[len] = '\0';
        *quote = *line;
        *pos = (size_t)(p - text);
        return 1;
    }
    *pos = (size_t)(p - text);
    return 0;
}

static void umbrella_includes_every_public_header(void **state)
{
    (void)state;
    static char names[MAX_HEADERS][64];
    size_t n = public_headers(names);
    char *umbrella = td_test_slurp("include/turbodiag.h", NULL);
    assert_non_null(umbrella);
    int listed[MAX_HEADERS] = {0};
    int bad = 0;
    size_t pos = 0;
    char target[256], quote;
    while (next_include(umbrella, &pos, target, sizeof target, &quote)) {
        /* Only public headers, by the installed path. */
        if (quote != '<' || strncmp(target, "turbodiag/", 10) != 0 ||
            !is_public(names, n, target + 10)) {
            fprintf(stderr, "include/turbodiag.h includes <%s>: not a public header\n", target);
            bad = 1;
            continue;
        }
        for (size_t i = 0; i < n; i++)
            if (strcmp(names[i], target + 10) == 0)
                listed[i]++;
    }
    for (size_t i = 0; i < n; i++)
        if (listed[i] != 1) {
            fprintf(stderr, "include/turbodiag.h includes turbodiag/%s %d times (want once)\n",
                    names[i], listed[i]);
            bad = 1;
        }
    free(umbrella);
    assert_int_equal(bad, 0);
}

/* The C11 standard library headers (ISO/IEC 9899:2011, 7.1.2). */
static const char *const c_headers[] = {
    "assert.h", "complex.h", "ctype.h",    "errno.h",     "fenv.h",     "float.h",
    "inttypes.h", "iso646.h", "limits.h",  "locale.h",    "math.h",     "setjmp.h",
    "signal.h",   "stdalign.h", "stdarg.h", "stdatomic.h", "stdbool.h", "stddef.h",
    "stdint.h",   "stdio.h",  "stdlib.h",  "stdnoreturn.h", "string.h", "tgmath.h",
    "threads.h",  "time.h",   "uchar.h",   "wchar.h",     "wctype.h"};

static void public_headers_include_only_public_and_c_headers(void **state)
{
    (void)state;
    static char names[MAX_HEADERS][64];
    size_t n = public_headers(names);
    int bad = 0;
    for (size_t i = 0; i < n; i++) {
        char path[128];
        snprintf(path, sizeof path, "include/turbodiag/%s", names[i]);
        char *text = td_test_slurp(path, NULL);
        assert_non_null(text);
        size_t pos = 0;
        char target[256], quote;
        while (next_include(text, &pos, target, sizeof target, &quote)) {
            int ok = 0;
            if (strncmp(target, "turbodiag/", 10) == 0)
                ok = is_public(names, n, target + 10);
            else if (quote == '<')
                for (size_t k = 0; k < sizeof c_headers / sizeof c_headers[0]; k++)
                    ok |= strcmp(target, c_headers[k]) == 0;
            if (!ok) {
                fprintf(stderr,
                        "%s includes %c%s%c: a public header may include only "
                        "turbodiag/*.h and the C standard library\n",
                        path, quote, target, quote == '<' ? '>' : '"');
                bad = 1;
            }
        }
        free(text);
    }
    assert_int_equal(bad, 0);
}

/* Write one translation unit per header (and one for the umbrella) into
 * the scratch folder, each including its header twice and nothing else,
 * and compile them all with one compiler run; its messages name the
 * unit, hence the header. */
static void compile_alone(const char *compiler, const char *flags, const char *ext)
{
    static char names[MAX_HEADERS][64];
    size_t n = public_headers(names);
    size_t cap = 4096 + (n + 1) * 4200;
    char *cmd = malloc(cap);
    assert_non_null(cmd);
    int len = snprintf(cmd, cap, "%s %s -Iinclude -fsyntax-only", compiler, flags);
    for (size_t i = 0; i <= n; i++) {
        char unit[128], header[128];
        if (i < n) {
            snprintf(header, sizeof header, "turbodiag/%s", names[i]);
            snprintf(unit, sizeof unit, "alone_%.*s.%s", (int)(strlen(names[i]) - 2), names[i],
                     ext);
        } else {
            snprintf(header, sizeof header, "turbodiag.h");
            snprintf(unit, sizeof unit, "alone_umbrella.%s", ext);
        }
        const char *path = td_test_scratch_path(unit);
        FILE *f = fopen(path, "w");
        assert_non_null(f);
        /* A declaration of its own, so that a header of macros only
         * (version.h) does not leave an empty translation unit. */
        fprintf(f, "#include <%s>\n#include <%s>\ntypedef int td_header_alone_unit;\n", header,
                header);
        assert_int_equal(fclose(f), 0);
        len += snprintf(cmd + len, cap - (size_t)len, " '%s'", path);
        assert_true((size_t)len < cap);
    }
    char *out = NULL, *err = NULL;
    int rc = td_test_run(cmd, &out, &err);
    if (rc != 0)
        fprintf(stderr, "%s\n%s%s", cmd, out ? out : "", err ? err : "");
    free(out);
    free(err);
    free(cmd);
    assert_int_equal(rc, 0);
}

static void each_public_header_compiles_alone_in_c11(void **state)
{
    (void)state;
    compile_alone(TD_TEST_CC, "-std=c11 " TD_TEST_WARN, "c");
}

/* Every header has its extern "C" block (units.h and version.h hold only
 * macros and static inline functions, which need none). */
static void each_public_header_compiles_alone_in_cxx(void **state)
{
    (void)state;
    if (td_test_run("command -v c++", NULL, NULL) != 0) {
        fprintf(stderr, "no C++ compiler (c++): the C++ check is skipped\n");
        skip();
    }
    compile_alone("c++", "-std=c++11 -Wall -Wextra -Wpedantic -Werror", "cc");
}

/* Every function a public header X.h declares is named td_X_...
 * (tools/check_names.sh): the tree passes, and a planted header that
 * declares a function of another prefix fails with its file and line. */
static void public_functions_carry_their_module_prefix(void **state)
{
    (void)state;
    char *out = NULL, *err = NULL;
    int rc = td_test_run("sh tools/check_names.sh", &out, &err);
    if (rc != 0)
        fail_msg("check_names failed on the tree:\n%s%s", out ? out : "", err ? err : "");
    free(out);
    free(err);

    const char *dir = td_test_scratch_dir();
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "mkdir -p '%s/include/turbodiag' && "
             "printf '%%s\\n' '#include <stddef.h>' '/* td_welch_alloc(x) in a comment */' "
             "'static inline int td_spectrum_ok(void) { return td_other(); }' "
             "'size_t td_spectrum_bins(const void *w);' 'int' 'td_welch_push(double *x,' "
             "'                 size_t n);' > '%s/include/turbodiag/spectrum.h' && "
             "sh tools/check_names.sh '%s'",
             dir, dir, dir);
    rc = td_test_run(cmd, &out, &err);
    assert_int_equal(rc, 1);
    assert_non_null(out);
    assert_non_null(strstr(out, "include/turbodiag/spectrum.h:6: function td_welch_push is not "
                                "named td_spectrum_..."));
    assert_null(strstr(out, "td_welch_alloc"));
    assert_null(strstr(out, "td_other"));
    assert_null(strstr(out, "td_spectrum_bins"));
    free(out);
    free(err);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(umbrella_includes_every_public_header),
        cmocka_unit_test(public_headers_include_only_public_and_c_headers),
        cmocka_unit_test_setup_teardown(public_functions_carry_their_module_prefix,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(each_public_header_compiles_alone_in_c11,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(each_public_header_compiles_alone_in_cxx,
                                        td_test_scratch_setup, td_test_scratch_teardown),
    };
    return td_test_main("headers", tests, sizeof tests / sizeof tests[0]);
}
