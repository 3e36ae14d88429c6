/* The installed library (issue 17): `make install PREFIX=DIR` into the
 * test's scratch folder writes the static and shared libraries (soname and
 * links), the headers, turbodiag.pc and the programs; the examples build
 * against that copy with nothing but pkg-config's flags (shared, and
 * static with `pkg-config --static`), run, and pass their own checks;
 * `make uninstall` removes exactly what install wrote.  DESTDIR stages an
 * install without changing the prefix written into turbodiag.pc.
 *
 * The sub-make gets the build's tree, compiler and flags (install.mk
 * defines them for this file), without the parent make's MAKEFLAGS, so
 * that it reuses what `make check` built. */
#define _GNU_SOURCE
#include "tdtest.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "turbodiag/version.h"

#ifndef TD_TEST_CC
#define TD_TEST_CC "cc"
#endif
#ifndef TD_TEST_SAN
#define TD_TEST_SAN ""
#endif
#ifndef TD_TEST_OPT
#define TD_TEST_OPT "-O2"
#endif
#ifndef TD_TEST_BUILD
#define TD_TEST_BUILD "build"
#endif
#ifndef TD_TEST_WARN
#define TD_TEST_WARN "-Wall -Wextra -Wpedantic -Werror"
#endif

#define CMD_MAX 16384

static const char *bin_dir(void)
{
    const char *b = getenv("BIN");
    return b != NULL && *b != '\0' ? b : "bin";
}

/* Run a command; on a status other than want print it with its output.
 * In a subshell: td_test_run() appends its redirections to the command,
 * and a bare pipeline would give its last stage the empty standard input
 * in place of the pipe. */
static void run_expect(const char *cmd, int want, char **out_keep)
{
    char *out = NULL, *err = NULL, sub[CMD_MAX + 8];
    snprintf(sub, sizeof sub, "( %s )", cmd);
    int rc = td_test_run(sub, &out, &err);
    if (rc != want)
        fprintf(stderr, "$ %s\nexit %d (want %d)\n%s%s", cmd, rc, want, out ? out : "",
                err ? err : "");
    if (out_keep != NULL)
        *out_keep = out;
    else
        free(out);
    free(err);
    assert_int_equal(rc, want);
}

/* make TARGET VARS... in the source tree with the build's settings. */
static void make_target(const char *target, const char *vars)
{
    unsetenv("MAKEFLAGS");
    unsetenv("MFLAGS");
    unsetenv("MAKELEVEL");
    char cmd[CMD_MAX];
    snprintf(cmd, sizeof cmd,
             "make -s --no-print-directory %s %s BUILD='%s' BIN='%s' CC='%s' SAN='%s' OPT='%s'",
             target, vars, TD_TEST_BUILD, bin_dir(), TD_TEST_CC, TD_TEST_SAN, TD_TEST_OPT);
    run_expect(cmd, 0, NULL);
}

static void assert_kind(const char *path, mode_t kind)
{
    struct stat st;
    int rc = lstat(path, &st);
    if (rc != 0 || (st.st_mode & S_IFMT) != kind)
        fprintf(stderr, "%s: %s\n", path, rc != 0 ? "missing" : "not of the expected kind");
    assert_int_equal(rc, 0);
    assert_int_equal(st.st_mode & S_IFMT, kind);
}

static void assert_link_to(const char *path, const char *target)
{
    char buf[4096];
    ssize_t n = readlink(path, buf, sizeof buf - 1);
    assert_true(n > 0);
    buf[n] = '\0';
    assert_string_equal(buf, target);
}

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

/* Every regular file and link under dir, relative, one per line, sorted. */
static char *files_under(const char *dir)
{
    char cmd[CMD_MAX], *out = NULL;
    snprintf(cmd, sizeof cmd, "cd '%s' && find . ! -type d | LC_ALL=C sort", dir);
    run_expect(cmd, 0, &out);
    assert_non_null(out);
    return out;
}

/* The installed headers are the tree's, byte for byte. */
static void assert_headers_installed(const char *prefix)
{
    DIR *d = opendir("include/turbodiag");
    assert_non_null(d);
    struct dirent *e;
    size_t n = 0;
    while ((e = readdir(d)) != NULL) {
        size_t len = strlen(e->d_name);
        if (len < 3 || strcmp(e->d_name + len - 2, ".h") != 0)
            continue;
        char src[4096], dst[8192];
        snprintf(src, sizeof src, "include/turbodiag/%s", e->d_name);
        snprintf(dst, sizeof dst, "%s/include/turbodiag/%s", prefix, e->d_name);
        size_t la = 0, lb = 0;
        char *a = td_test_slurp(src, &la), *b = td_test_slurp(dst, &lb);
        if (b == NULL)
            fprintf(stderr, "%s: not installed\n", dst);
        assert_non_null(a);
        assert_non_null(b);
        assert_true(la == lb && memcmp(a, b, la) == 0);
        free(a);
        free(b);
        n++;
    }
    closedir(d);
    assert_true(n > 0);
}

/* Each example and its arguments: the two brito recordings (when given)
 * are looked up in td_test_brito_dir(), then the rest. */
static const struct example {
    const char *name;
    const char *recording, *baseline;
    const char *rest;
} examples[] = {
    {"spectrum_bands", NULL, NULL, ""},
    {"diagnose_recording", "brito_test16_misalignment_s1.wav", "brito_test17_healthy_s1.wav",
     "1238 misalignment"},
    /* Jeffcott rotor: sqrt(k / M) / 2 pi with k = 4e6 N/m, M = 100 kg, and
     * zeta = c / (2 sqrt(k M)) with c = 800 N s/m (fixtures/jeffcott.ini). */
    {"rotor_modes", NULL, NULL, "fixtures/jeffcott.ini 31.831 0.0200"},
};

static void example_args(const struct example *ex, char *buf, size_t n)
{
    if (ex->recording != NULL)
        snprintf(buf, n, "'%s/%s' '%s/%s' %s", td_test_brito_dir(), ex->recording,
                 td_test_brito_dir(), ex->baseline, ex->rest);
    else
        snprintf(buf, n, "%s", ex->rest);
}

/* Build one example, shared (-lturbodiag resolves to libturbodiag.so) or
 * static (the archive, and every library it needs from --static), and run
 * it: exit 0 and its own "all checks passed". */
static void build_and_run(const struct example *ex, const char *prefix, int is_static)
{
    const char *dir = td_test_scratch_dir();
    char pc[4200], exe[4200], cmd[CMD_MAX], args[8400];
    snprintf(pc, sizeof pc, "PKG_CONFIG_PATH='%s/lib/pkgconfig' pkg-config", prefix);
    snprintf(exe, sizeof exe, "%s/%s%s", dir, ex->name, is_static ? "_static" : "");
    /* -lm: the examples' own sin, log and fabs. */
    if (is_static)
        snprintf(cmd, sizeof cmd,
                 "%s %s -std=c11 %s examples/%s.c -o '%s' $(%s --cflags turbodiag) "
                 "-Wl,--as-needed '%s/lib/libturbodiag.a' $(%s --static --libs turbodiag) -lm",
                 TD_TEST_CC, TD_TEST_SAN, TD_TEST_WARN, ex->name, exe, pc, prefix, pc);
    else
        snprintf(cmd, sizeof cmd,
                 "%s %s -std=c11 %s examples/%s.c -o '%s' $(%s --cflags --libs turbodiag) -lm",
                 TD_TEST_CC, TD_TEST_SAN, TD_TEST_WARN, ex->name, exe, pc);
    run_expect(cmd, 0, NULL);

    /* The shared build loads libturbodiag.so.0 (the soname), the static
     * one does not need it at all. */
    char *dyn = NULL;
    snprintf(cmd, sizeof cmd, "readelf -d '%s'", exe);
    run_expect(cmd, 0, &dyn);
    assert_non_null(dyn);
    int needs = strstr(dyn, "Shared library: [libturbodiag.so.0]") != NULL;
    if (needs == is_static)
        fprintf(stderr, "%s:\n%s", exe, dyn);
    free(dyn);
    assert_int_equal(needs, !is_static);

    example_args(ex, args, sizeof args);
    char *out = NULL;
    if (is_static)
        snprintf(cmd, sizeof cmd, "env -u LD_LIBRARY_PATH '%s' %s", exe, args);
    else
        snprintf(cmd, sizeof cmd, "LD_LIBRARY_PATH='%s/lib' '%s' %s", prefix, exe, args);
    run_expect(cmd, 0, &out);
    assert_non_null(out);
    if (strstr(out, "all checks passed") == NULL)
        fprintf(stderr, "%s", out);
    assert_non_null(strstr(out, "all checks passed"));
    free(out);
}

static void install_builds_examples_through_pkg_config_and_uninstalls(void **state)
{
    (void)state;
    const char *prefix = td_test_scratch_path("prefix");
    char path[8192], vars[8192];
    /* Someone else's files in the standard folders: uninstall leaves them. */
    assert_int_equal(mkdir(prefix, 0755), 0);
    snprintf(path, sizeof path, "%s/lib", prefix);
    assert_int_equal(mkdir(path, 0755), 0);
    snprintf(path, sizeof path, "%s/lib/other.txt", prefix);
    write_text(path, "not turbodiag's\n");
    snprintf(path, sizeof path, "%s/bin", prefix);
    assert_int_equal(mkdir(path, 0755), 0);
    snprintf(path, sizeof path, "%s/bin/other", prefix);
    write_text(path, "not turbodiag's\n");

    snprintf(vars, sizeof vars, "PREFIX='%s'", prefix);
    make_target("install", vars);

    /* The files, their kinds and the links. */
    static const char *const files[] = {"lib/libturbodiag.a", "lib/pkgconfig/turbodiag.pc",
                                        "include/turbodiag.h", "bin/simulate", "bin/diagnose"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(path, sizeof path, "%s/%s", prefix, files[i]);
        assert_kind(path, S_IFREG);
    }
    snprintf(path, sizeof path, "%s/bin/diagnose", prefix);
    assert_int_equal(access(path, X_OK), 0);
    snprintf(path, sizeof path, "%s/lib/libturbodiag.so.%s", prefix, TD_VERSION);
    assert_kind(path, S_IFREG);
    char real[64];
    snprintf(real, sizeof real, "libturbodiag.so.%s", TD_VERSION);
    snprintf(path, sizeof path, "%s/lib/libturbodiag.so.0", prefix);
    assert_kind(path, S_IFLNK);
    assert_link_to(path, real);
    snprintf(path, sizeof path, "%s/lib/libturbodiag.so", prefix);
    assert_kind(path, S_IFLNK);
    assert_link_to(path, "libturbodiag.so.0");
    assert_headers_installed(prefix);

    /* The soname, and a shared library that exports only td_ names (under
     * ASan each exported global also has its __odr_asan.td_... indicator). */
    char cmd[CMD_MAX], *out = NULL;
    snprintf(cmd, sizeof cmd, "readelf -d '%s/lib/libturbodiag.so'", prefix);
    run_expect(cmd, 0, &out);
    assert_non_null(strstr(out, "Library soname: [libturbodiag.so.0]"));
    free(out);
    snprintf(cmd, sizeof cmd,
             "nm -D --defined-only '%s/lib/libturbodiag.so' | "
             "awk 'NF == 3 && $3 !~ /^td_/ && $3 !~ /^__odr_asan[.]td_/'",
             prefix);
    run_expect(cmd, 0, &out);
    if (*out != '\0')
        fprintf(stderr, "exported outside the td_ namespace:\n%s", out);
    assert_string_equal(out, "");
    free(out);

    /* pkg-config reads the installed file. */
    snprintf(cmd, sizeof cmd,
             "PKG_CONFIG_PATH='%s/lib/pkgconfig' pkg-config --modversion turbodiag", prefix);
    run_expect(cmd, 0, &out);
    char want[64];
    snprintf(want, sizeof want, "%s\n", TD_VERSION);
    assert_string_equal(out, want);
    free(out);

    /* The examples, shared and static. */
    for (size_t i = 0; i < sizeof examples / sizeof examples[0]; i++) {
        build_and_run(&examples[i], prefix, 0);
        build_and_run(&examples[i], prefix, 1);
    }

    /* An example whose check fails says so in its exit status: the
     * unbalance recording is not a misalignment. */
    char args[8400];
    snprintf(args, sizeof args,
             "LD_LIBRARY_PATH='%s/lib' '%s/diagnose_recording' "
             "%s/brito_test20_imbalance_s1.wav %s/brito_test17_healthy_s1.wav 1238 misalignment",
             prefix, td_test_scratch_dir(), td_test_brito_dir(), td_test_brito_dir());
    run_expect(args, 1, NULL);

    /* Uninstall: only the other files remain, and the folders. */
    make_target("uninstall", vars);
    char *left = files_under(prefix);
    assert_string_equal(left, "./bin/other\n./lib/other.txt\n");
    free(left);
    snprintf(path, sizeof path, "%s/include/turbodiag", prefix);
    assert_int_equal(access(path, F_OK), -1);
}

/* DESTDIR stages the tree: the files land under DESTDIR/PREFIX, the .pc
 * names PREFIX alone, and uninstall with the same DESTDIR empties it. */
static void destdir_stages_under_the_prefix(void **state)
{
    (void)state;
    const char *stage = td_test_scratch_path("stage");
    assert_int_equal(mkdir(stage, 0755), 0);
    char vars[8192], path[8192];
    snprintf(vars, sizeof vars, "DESTDIR='%s' PREFIX=/opt/turbodiag", stage);
    make_target("install", vars);
    snprintf(path, sizeof path, "%s/opt/turbodiag/lib/pkgconfig/turbodiag.pc", stage);
    char *pc = td_test_slurp(path, NULL);
    assert_non_null(pc);
    assert_non_null(strstr(pc, "prefix=/opt/turbodiag\n"));
    assert_non_null(strstr(pc, "libdir=${prefix}/lib\n"));
    assert_non_null(strstr(pc, "Libs: -L${libdir} -lturbodiag\n"));
    assert_null(strstr(pc, stage));
    free(pc);
    char *all = files_under(stage);
    for (char *line = all; *line != '\0';) {
        char *eol = strchr(line, '\n');
        assert_non_null(eol);
        if (strncmp(line, "./opt/turbodiag/", 16) != 0)
            fprintf(stderr, "outside the prefix: %.*s\n", (int)(eol - line), line);
        assert_int_equal(strncmp(line, "./opt/turbodiag/", 16), 0);
        line = eol + 1;
    }
    assert_true(strlen(all) > 0);
    free(all);
    make_target("uninstall", vars);
    all = files_under(stage);
    assert_string_equal(all, "");
    free(all);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(install_builds_examples_through_pkg_config_and_uninstalls,
                                        td_test_scratch_setup, td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(destdir_stages_under_the_prefix, td_test_scratch_setup,
                                        td_test_scratch_teardown),
    };
    return td_test_main("install", tests, sizeof tests / sizeof tests[0]);
}
