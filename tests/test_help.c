/*
 * Programs that explain themselves (issue 23 item 1): diagnose --help and
 * simulate --help list every subcommand with one line each, every --help
 * of both programs exits 0, names its own program and is free of stray
 * printf directives ("%%", "%s", "%d"...), --version answers everywhere,
 * and a word that is neither a subcommand nor a file is named as "no such
 * subcommand".  Every file these tests write is inside td_test_tmpdir().
 */
#define _XOPEN_SOURCE 700 /* realpath */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "tdtest.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/error.h"
#include "turbodiag/version.h"

/* The subcommands diagnose dispatches, kept here independently of
 * diagnose/main.c so that one missing from its help fails the test. */
static const char *const diag_subs[] = {"analyze", "scan",  "watch", "compare", "machine",
                                        "trend",   "baseline", "bode", "phase",
                                        "orbit",   "positions", "fit"};
#define N_DIAG (sizeof diag_subs / sizeof diag_subs[0])

static int run(const char *prog, const char *args, char **out, char **err)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "%s %s", td_test_bin(prog), args);
    return td_test_run(cmd, out, err);
}

/* A printf directive left in a text printed as it is: "%%", or '%'
 * followed by flags, width, precision, length and a conversion letter.
 * "10 %" and "PCT %" (a percent sign before a space) are prose, and so is
 * a strptime pattern in single quotes ('%Y%m%d_%H%M%S'), where only "%%"
 * counts. */
static const char *stray_format(const char *text)
{
    for (const char *p = strchr(text, '%'); p != NULL; p = strchr(p + 1, '%')) {
        const char *q = p + 1;
        if (*q == '%')
            return p;
        /* A quote opens after a space or bracket (not the apostrophe of
         * "file's") and closes at the next one. */
        int quoted = 0;
        for (const char *c = text; c < p; c++)
            if (*c == '\'' && (quoted || c == text || !isalnum((unsigned char)c[-1])))
                quoted = !quoted;
        if (quoted)
            continue;
        q += strspn(q, "-+ #0");
        /* "% of" or "% from": a space flag would need a conversion next. */
        if (q > p + 1 && q[-1] == ' ' && !isdigit((unsigned char)*q) && *q != '.')
            continue;
        q += strspn(q, "0123456789.*");
        q += strspn(q, "hlLqjzt");
        if (*q != '\0' && strchr("diouxXeEfFgGaAcspn", *q) != NULL &&
            !isalnum((unsigned char)q[1]))
            return p;
    }
    return NULL;
}

static void check_help(const char *prog, const char *args, const char *want_start)
{
    char *out = NULL, *err = NULL;
    int rc = run(prog, args, &out, &err);
    if (rc != 0)
        fail_msg("%s %s exits %d", prog, args, rc);
    assert_non_null(out);
    if (strncmp(out, want_start, strlen(want_start)) != 0)
        fail_msg("%s %s starts \"%.40s\", not \"%s\"", prog, args, out, want_start);
    const char *bad = stray_format(out);
    if (bad != NULL)
        fail_msg("%s %s prints a stray format directive: \"%.20s\"", prog, args, bad);
    free(out);
    free(err);
}

/* The lines of the "subcommands" section: "  NAME  summary". */
static int listed(const char *help, const char *name)
{
    const char *sec = strstr(help, "\nsubcommands");
    if (sec == NULL)
        return 0;
    for (const char *p = strchr(sec + 1, '\n'); p != NULL && p[1] == ' '; p = strchr(p + 1, '\n')) {
        const char *w = p + 1 + strspn(p + 1, " ");
        size_t n = strcspn(w, " \n");
        const char *rest = w + n + strspn(w + n, " ");
        if (n == strlen(name) && strncmp(w, name, n) == 0 && *rest != '\n' && *rest != '\0')
            return 1; /* named, with a summary after it */
    }
    return 0;
}

static void test_diagnose_help_lists_every_subcommand(void **state)
{
    (void)state;
    char *out = NULL;
    assert_int_equal(run("diagnose", "--help", &out, NULL), 0);
    assert_non_null(out);
    for (size_t i = 0; i < N_DIAG; i++)
        if (!listed(out, diag_subs[i]))
            fail_msg("diagnose --help does not list \"%s\" with a summary", diag_subs[i]);
    assert_true(listed(out, "--version"));
    free(out);
    out = NULL;
    assert_int_equal(run("simulate", "--help", &out, NULL), 0);
    assert_non_null(out);
    assert_true(listed(out, "sweep"));
    assert_true(listed(out, "--version"));
    free(out);
}

/* Every --help of both programs: exit 0, its own usage line first, no
 * stray format characters. */
static void test_every_help_is_clean(void **state)
{
    (void)state;
    check_help("diagnose", "--help", "usage: diagnose ");
    check_help("diagnose", "-h", "usage: diagnose ");
    for (size_t i = 0; i < N_DIAG; i++) {
        char args[64], want[64];
        snprintf(args, sizeof args, "%s --help", diag_subs[i]);
        /* analyze is the default analysis: its usage is diagnose's own. */
        snprintf(want, sizeof want, "usage: diagnose %s", strcmp(diag_subs[i], "analyze") == 0
                                                              ? ""
                                                              : diag_subs[i]);
        check_help("diagnose", args, want);
    }
    check_help("simulate", "--help", "usage: simulate ");
    check_help("simulate", "sweep --help", "usage: simulate sweep ");
}

/* The detector itself: it finds what it must and passes prose. */
static void test_stray_format_detector(void **state)
{
    (void)state;
    assert_non_null(stray_format("within 10 %% of it"));
    assert_non_null(stray_format("name %s here"));
    assert_non_null(stray_format("value %.3g\n"));
    assert_null(stray_format("more than PCT % from the median"));
    assert_null(stray_format("within 10 % of it, 12.5 %)"));
    assert_null(stray_format("e.g. '%Y%m%d_%H%M%S' for a name"));
    assert_non_null(stray_format("e.g. '%%Y%%m' for a name"));
    assert_non_null(stray_format("it's %d here")); /* an apostrophe opens no quote for good */
}

static void test_version_everywhere(void **state)
{
    (void)state;
    char want[64];
    for (size_t i = 0; i <= N_DIAG; i++) {
        char args[64], *out = NULL;
        snprintf(args, sizeof args, "%s --version", i < N_DIAG ? diag_subs[i] : "");
        assert_int_equal(run("diagnose", args, &out, NULL), 0);
        snprintf(want, sizeof want, "diagnose (turbodiag) %s\n", TD_VERSION);
        assert_non_null(out);
        assert_string_equal(out, want);
        free(out);
    }
    const char *sim_args[] = {"--version", "sweep --version"};
    for (size_t i = 0; i < 2; i++) {
        char *out = NULL;
        assert_int_equal(run("simulate", sim_args[i], &out, NULL), 0);
        snprintf(want, sizeof want, "simulate (turbodiag) %s\n", TD_VERSION);
        assert_non_null(out);
        assert_string_equal(out, want);
        free(out);
    }
}

static void expect_no_subcommand(const char *prog, const char *args, const char *word)
{
    char *out = NULL, *err = NULL, want[128];
    assert_int_equal(run(prog, args, &out, &err), td_error_exit_code(TD_EUSAGE));
    snprintf(want, sizeof want, "%s: no such subcommand '%s'", prog, word);
    assert_non_null(err);
    if (strstr(err, want) == NULL)
        fail_msg("%s %s says \"%s\", not \"%s\"", prog, args, err, want);
    assert_true(out == NULL || out[0] == '\0');
    free(out);
    free(err);
}

static void test_unknown_subcommand_is_named(void **state)
{
    (void)state;
    expect_no_subcommand("diagnose", "envelope x", "envelope");
    expect_no_subcommand("diagnose", "envelope", "envelope");
    expect_no_subcommand("simulate", "campbel k60.ini", "campbel");
}

/* A missing file is a missing file; an existing file whose name reads as
 * a word is analysed, not taken for a subcommand. */
static void test_missing_file_and_word_named_file(void **state)
{
    (void)state;
    char args[1024], *out = NULL, *err = NULL;
    char dir[512]; /* td_test_run reuses td_test_tmpdir's storage */
    snprintf(dir, sizeof dir, "%s", td_test_tmpdir());
    snprintf(args, sizeof args, "%s/absent.wav", dir);
    assert_int_equal(run("diagnose", args, &out, &err), td_error_exit_code(TD_EIO));
    assert_non_null(err);
    assert_non_null(strstr(err, "absent.wav"));
    assert_non_null(strstr(err, "No such file"));
    assert_null(strstr(err, "subcommand"));
    free(out);
    free(err);

    char wav[1024], word[1024];
    snprintf(wav, sizeof wav, "%s/envelope.wav", dir);
    snprintf(word, sizeof word, "%s/envelope", dir);
    td_test_write_mesh_case(wav, 0, 7);
    assert_int_equal(rename(wav, word), 0);
    char *prog = realpath(td_test_bin("diagnose"), NULL);
    assert_non_null(prog);
    snprintf(args, sizeof args, "cd '%s' && '%s' envelope --speed-rpm 3000", dir, prog);
    free(prog);
    out = err = NULL;
    int rc = td_test_run(args, &out, &err);
    if (rc != 0)
        fail_msg("diagnose envelope (a file) exits %d: %s", rc, err != NULL ? err : "");
    assert_non_null(strstr(out, "\"sample_rate_hz\""));
    free(out);
    free(err);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(test_diagnose_help_lists_every_subcommand),
    cmocka_unit_test(test_every_help_is_clean),
    cmocka_unit_test(test_stray_format_detector),
    cmocka_unit_test(test_version_everywhere),
    cmocka_unit_test(test_unknown_subcommand_is_named),
    cmocka_unit_test(test_missing_file_and_word_named_file),
};

TD_TEST_MAIN("help", tests)
