/*
 * bin/diagnose: dispatch to the subcommands.  Each lives in its own file
 * and handles its arguments, messages and exit codes (docs/diagnose.md "diagnose").
 */
#define _POSIX_C_SOURCE 200809L
#include <ctype.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "common.h"
#include "turbodiag/version.h"

typedef int (*diag_cmd)(int argc, char **argv);

/* Every subcommand with its one line of diagnose --help, git-style. */
static const struct {
    const char *name;
    diag_cmd run;
    const char *summary;
} commands[] = {
    {"analyze", diag_cmd_analyze, "one recording's spectrum analysis (the default: diagnose FILE)"},
    {"scan", diag_cmd_scan, "every recording under files and folders, one line each"},
    {"watch", diag_cmd_watch, "folders watched (inotify): each new recording diagnosed once"},
    {"compare", diag_cmd_compare, "a simulated against a measured spectrum, band by band"},
    {"machine", diag_cmd_machine, "every sensor of a machine, weighed into one verdict"},
    {"trend", diag_cmd_trend, "band levels over time from a condition history"},
    {"baseline", diag_cmd_baseline, "a statistical baseline from healthy recordings"},
    {"bode", diag_cmd_bode, "1X/2X order tracking through a run-up or coast-down"},
    {"phase", diag_cmd_phase, "phase of the shaft orders across synchronous channels"},
    {"orbit", diag_cmd_orbit, "a bearing's orbit from its two proximity probes"},
    {"positions", diag_cmd_positions, "shaft-position trends from average probe positions"},
    {"fit", diag_cmd_fit, "rank the cases of a simulate sweep against a recording"},
};
#define N_COMMANDS (sizeof commands / sizeof commands[0])

void diag_print_subcommands(FILE *f)
{
    fputs("\nsubcommands (diagnose SUBCOMMAND --help for each):\n", f);
    for (size_t i = 0; i < N_COMMANDS; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fputs("  --version  the version of turbodiag\n", f);
}

/* A name a user would type as a subcommand: a letter, then letters,
 * digits, '-' or '_' (no '.', no '/': those make it a path). */
static int looks_like_word(const char *s)
{
    if (!isalpha((unsigned char)s[0]))
        return 0;
    for (; *s != '\0'; s++)
        if (!isalnum((unsigned char)*s) && *s != '-' && *s != '_')
            return 0;
    return 1;
}

int main(int argc, char **argv)
{
    /* --version anywhere before "--", in every subcommand. */
    for (int i = 1; i < argc && strcmp(argv[i], "--") != 0; i++)
        if (strcmp(argv[i], "--version") == 0) {
            printf("diagnose (turbodiag) %s\n", TD_VERSION);
            return 0;
        }
    /* Every subcommand, from its first byte read to its last written. */
    diag_catch_signals();
    if (argc >= 2) {
        for (size_t i = 0; i < N_COMMANDS; i++)
            if (strcmp(argv[1], commands[i].name) == 0) {
                /* "analyze" is the default analysis: its help is diagnose --help. */
                if (strcmp(commands[i].name, "analyze") != 0)
                    diag_set_subcommand(commands[i].name);
                return commands[i].run(argc - 1, argv + 1);
            }
        /* A first argument that is neither a subcommand nor an existing
         * file, and reads as a word, was meant as a subcommand: say so
         * rather than "give exactly one RECORDING" or "cannot open". */
        struct stat st;
        if (looks_like_word(argv[1]) && stat(argv[1], &st) != 0)
            return diag_usage_error("no such subcommand '%s' (and no file of that name); "
                                    "the subcommands are listed by diagnose --help",
                                    argv[1]);
    }
    /* Without a subcommand name, the arguments are those of analyze. */
    return diag_cmd_analyze(argc, argv);
}
