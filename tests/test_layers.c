/* The layering check (tools/check_layers.sh, tools/layers.txt,
 * docs/architecture.md): it passes on the tree, and on a copy of the tree
 * with one include planted it fails, naming file:line and the forbidden
 * include, for every way an include can point back: a simulation-side
 * file including a diagnosis header (in an existing file, a new file, a
 * public header and the simulate program), a diagnosis file including a
 * simulation header, a lower layer including a higher one, and a module's
 * private header from a higher layer.  Headers and folders the table does
 * not know fail too, so that a new module cannot slip past unclassified;
 * allowed includes (a wing including the model or base layers) pass.  The
 * same rules over the compiled objects (--objects: which td_ symbol each
 * uses from which folder) pass on this build and fail on planted ones. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* A copy of the sources (only .c and .h; no build output, no node_modules)
 * and of the table and the script in the test's scratch folder. */
static const char *copy_tree(void)
{
    static char dir[1200];
    snprintf(dir, sizeof dir, "%s/tree", td_test_scratch_dir());
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "mkdir -p '%s/tools' && "
             "find src include simulate diagnose -maxdepth 2 -name '*.[ch]' | "
             "tar cf - -T - | tar xf - -C '%s' && "
             "cp tools/layers.txt tools/check_layers.sh '%s/tools/'",
             dir, dir, dir);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    return dir;
}

/* Append one line to file rel (relative to dir; created when absent) and
 * return the line number it got. */
static int plant(const char *dir, const char *rel, const char *line)
{
    char path[2400];
    snprintf(path, sizeof path, "%s/%s", dir, rel);
    int n = 1;
    FILE *f = fopen(path, "r");
    if (f != NULL) {
        int c, last = '\n';
        while ((c = fgetc(f)) != EOF) {
            if (c == '\n')
                n++;
            last = c;
        }
        fclose(f);
        assert_int_equal(last, '\n');
    }
    f = fopen(path, "a");
    assert_non_null(f);
    fprintf(f, "%s\n", line);
    assert_int_equal(fclose(f), 0);
    return n;
}

/* Run the check on dir; its status, with stdout into *out (caller frees). */
static int check(const char *dir, char **out, char **err)
{
    char cmd[2400];
    snprintf(cmd, sizeof cmd, "sh '%s/tools/check_layers.sh' '%s'", dir, dir);
    return td_test_run(cmd, out, err);
}

/* Plant line in rel, run the check and expect it to fail naming
 * rel:line, the include and the reason. */
static void expect_forbidden(const char *rel, const char *line, const char *inc,
                             const char *reason)
{
    const char *dir = copy_tree();
    int n = plant(dir, rel, line);
    char *out = NULL, *err = NULL;
    int rc = check(dir, &out, &err);
    char want[600];
    snprintf(want, sizeof want, "%s:%d: forbidden include \"%s\"", rel, n, inc);
    if (rc != 1 || strstr(out, want) == NULL || strstr(out, reason) == NULL)
        fprintf(stderr, "status %d, wanted \"%s\" ... \"%s\"; got:\n%s%s", rc, want, reason,
                out, err);
    assert_int_equal(rc, 1);
    assert_non_null(strstr(out, want));
    assert_non_null(strstr(out, reason));
    /* Exactly the planted include is reported. */
    assert_non_null(strstr(out, "check_layers: 1 forbidden or unknown include(s)"));
    free(out);
    free(err);
}

static void tree_passes(void **state)
{
    (void)state;
    char *out = NULL, *err = NULL;
    int rc = td_test_run("sh tools/check_layers.sh", &out, &err);
    if (rc != 0)
        fprintf(stderr, "%s%s", out, err);
    assert_int_equal(rc, 0);
    assert_string_equal(out, "");
    free(out);
    free(err);
}

static void copy_passes(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    char *out = NULL;
    assert_int_equal(check(dir, &out, NULL), 0);
    free(out);
}

static void simulation_file_includes_report(void **state)
{
    (void)state;
    expect_forbidden("src/simulate/job.c", "#include \"turbodiag/report.h\"",
                     "turbodiag/report.h",
                     "layer simulation (src/simulate) may not include diagnosis (src/report), "
                     "of the other wing");
}

static void new_simulation_file_includes_rules(void **state)
{
    (void)state;
    expect_forbidden("src/newmark/planted.c", "  #  include \"turbodiag/rules.h\"",
                     "turbodiag/rules.h", "of the other wing");
}

static void simulation_header_includes_analysis(void **state)
{
    (void)state;
    expect_forbidden("include/turbodiag/simout.h", "#include \"turbodiag/analysis.h\"",
                     "turbodiag/analysis.h",
                     "layer simulation (src/simout) may not include diagnosis (src/analysis)");
}

static void simulate_program_includes_diagnosis(void **state)
{
    (void)state;
    expect_forbidden("simulate/main.c", "#include <turbodiag/severity.h>",
                     "turbodiag/severity.h",
                     "layer simulate (simulate) may not include diagnosis (src/severity)");
}

static void diagnosis_file_includes_sweep(void **state)
{
    (void)state;
    expect_forbidden("src/fit/fit.c", "#include \"turbodiag/sweep.h\"", "turbodiag/sweep.h",
                     "layer diagnosis (src/fit) may not include simulation (src/sweep)");
}

static void diagnosis_header_includes_simulator(void **state)
{
    (void)state;
    expect_forbidden("include/turbodiag/report.h", "#include \"turbodiag/simulate.h\"",
                     "turbodiag/simulate.h",
                     "layer diagnosis (src/report) may not include simulation (src/simulate), "
                     "of the other wing");
}

static void core_includes_higher_layer(void **state)
{
    (void)state;
    expect_forbidden("src/parse/parse.c", "#include \"turbodiag/machine.h\"",
                     "turbodiag/machine.h",
                     "layer core (src/parse) may not include model (src/machine), a higher layer");
}

static void base_includes_model(void **state)
{
    (void)state;
    expect_forbidden("src/io/recording.c", "#include \"turbodiag/unbalance.h\"",
                     "turbodiag/unbalance.h", "layer base (src/io) may not include model (src/unbalance)");
}

static void model_includes_simulation(void **state)
{
    (void)state;
    expect_forbidden("src/machine/machine.c", "#include \"turbodiag/newmark.h\"",
                     "turbodiag/newmark.h",
                     "layer model (src/machine) may not include simulation (src/newmark)");
}

static void private_header_of_higher_module(void **state)
{
    (void)state;
    expect_forbidden("src/spectrum/band.c", "#include \"machine/rawini.h\"", "machine/rawini.h",
                     "layer base (src/spectrum) may not include model (src/machine)");
}

/* The build folder of this test binary (BUILD/tests/test_layers). */
static const char *build_dir(void)
{
    static char dir[1200];
    ssize_t n = readlink("/proc/self/exe", dir, sizeof dir - 1);
    assert_true(n > 0);
    dir[n] = '\0';
    for (int up = 0; up < 2; up++) {
        char *slash = strrchr(dir, '/');
        assert_non_null(slash);
        *slash = '\0';
    }
    return dir;
}

static void objects_pass(void **state)
{
    (void)state;
    char cmd[2400], *out = NULL, *err = NULL;
    snprintf(cmd, sizeof cmd, "sh tools/check_layers.sh --objects '%s'", build_dir());
    int rc = td_test_run(cmd, &out, &err);
    if (rc != 0)
        fprintf(stderr, "%s%s", out, err);
    assert_int_equal(rc, 0);
    assert_string_equal(out, "");
    free(out);
    free(err);
}

/* Compile a one-line C file into DIR/objs/REL.o. */
static void compile(const char *dir, const char *rel, const char *code)
{
    char src[1400], cmd[4200];
    snprintf(src, sizeof src, "%s/objs/%s.c", dir, rel);
    snprintf(cmd, sizeof cmd, "mkdir -p \"$(dirname '%s')\" && printf '%%s\\n' '%s' > '%s' && "
             "${CC:-cc} -std=c11 -c '%s' -o '%s/objs/%s.o'", src, code, src, src, dir, rel);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
}

/* A function a diagnosis object uses from the simulation wing, or the core
 * from the model, fails the object check even when no include shows it
 * (a header of a lower layer declaring what a higher one defines). */
static void objects_use_across_wings_fails(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    compile(dir, "src/simulate/def", "int td_planted_sim(void); int td_planted_sim(void) { return 1; }");
    compile(dir, "src/machine/def", "int td_planted_model(void); int td_planted_model(void) { return 2; }");
    compile(dir, "src/report/use", "int td_planted_sim(void); int td_planted_model(void); "
            "int td_planted_r(void); int td_planted_r(void) { return td_planted_sim() + td_planted_model(); }");
    compile(dir, "src/core/use", "int td_planted_model(void); "
            "int td_planted_c(void); int td_planted_c(void) { return td_planted_model(); }");
    compile(dir, "diagnose/use", "int td_planted_sim(void); "
            "int td_planted_d(void); int td_planted_d(void) { return td_planted_sim(); }");
    char cmd[4200], *out = NULL, *err = NULL;
    snprintf(cmd, sizeof cmd, "sh '%s/tools/check_layers.sh' --objects '%s/objs' '%s'", dir, dir, dir);
    int rc = td_test_run(cmd, &out, &err);
    if (rc != 1 || strstr(out, "check_layers: 2 forbidden use(s)") == NULL)
        fprintf(stderr, "status %d:\n%s%s", rc, out, err);
    assert_int_equal(rc, 1);
    assert_non_null(strstr(out, "objs/src/report/use.o: forbidden use of td_planted_sim: layer "
                                "diagnosis (src/report) may not use simulation (src/simulate), "
                                "of the other wing"));
    assert_non_null(strstr(out, "objs/src/core/use.o: forbidden use of td_planted_model: layer "
                                "core (src/core) may not use model (src/machine), a higher layer"));
    /* A wing using the model, and the diagnose program the simulator, are
     * allowed: exactly the two above are reported. */
    assert_null(strstr(out, "td_planted_r"));
    assert_null(strstr(out, "diagnose/use.o"));
    assert_non_null(strstr(out, "check_layers: 2 forbidden use(s) in the objects"));
    free(out);
    free(err);
}

static void allowed_includes_pass(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    /* Each wing may include the model, base and core layers. */
    plant(dir, "src/simulate/job.c", "#include \"turbodiag/spectrum.h\"");
    plant(dir, "src/report/json.c", "#include \"turbodiag/modal.h\"");
    plant(dir, "src/sweep/sweep.c", "#include \"spectrum/window.h\"");
    plant(dir, "diagnose/main.c", "#include \"turbodiag/unbalance.h\"");
    /* The diagnose program sits above both wings (bode --machine asks the
     * simulator for the unbalance response). */
    plant(dir, "diagnose/main.c", "#include \"turbodiag/simulate.h\"");
    plant(dir, "simulate/main.c", "#include \"turbodiag/simout.h\"");
    char *out = NULL;
    int rc = check(dir, &out, NULL);
    if (rc != 0)
        fprintf(stderr, "%s", out);
    assert_int_equal(rc, 0);
    free(out);
}

static void unknown_header_fails(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    int n = plant(dir, "src/rules/rules.c", "#include \"turbodiag/nosuch.h\"");
    char *out = NULL;
    assert_int_equal(check(dir, &out, NULL), 1);
    char want[200];
    snprintf(want, sizeof want,
             "src/rules/rules.c:%d: include \"turbodiag/nosuch.h\": header not in the layer table",
             n);
    assert_non_null(strstr(out, want));
    free(out);
}

static void unlisted_folder_fails(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    char cmd[2400];
    snprintf(cmd, sizeof cmd, "mkdir '%s/src/newmod'", dir);
    assert_int_equal(td_test_run(cmd, NULL, NULL), 0);
    plant(dir, "src/newmod/newmod.c", "#include \"turbodiag/error.h\"");
    char *out = NULL;
    assert_int_equal(check(dir, &out, NULL), 1);
    assert_non_null(strstr(out, "src/newmod/newmod.c:1: folder src/newmod not in the layer table"));
    free(out);
}

static void missing_local_header_fails(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    int n = plant(dir, "src/sweep/sweep.c", "#include \"rawini.h\"");
    char *out = NULL;
    assert_int_equal(check(dir, &out, NULL), 1);
    char want[200];
    snprintf(want, sizeof want, "src/sweep/sweep.c:%d: include \"rawini.h\": no such header in src/sweep/",
             n);
    assert_non_null(strstr(out, want));
    free(out);
}

static void bad_table_is_status_2(void **state)
{
    (void)state;
    const char *dir = copy_tree();
    int n = plant(dir, "tools/layers.txt", "folder src/core nosuchlayer");
    char *out = NULL, *err = NULL;
    assert_int_equal(check(dir, &out, &err), 2);
    char want[200];
    snprintf(want, sizeof want, "layers.txt:%d: folder src/core in unknown layer nosuchlayer", n);
    assert_non_null(strstr(err, want));
    free(out);
    free(err);
    char cmd[2400];
    snprintf(cmd, sizeof cmd, "sh '%s/tools/check_layers.sh' '%s' '%s/none.txt'", dir, dir, dir);
    assert_int_equal(td_test_run(cmd, NULL, &err), 2);
    assert_non_null(strstr(err, "cannot read the layer table"));
    free(err);
}

#define S(f) cmocka_unit_test_setup_teardown(f, td_test_scratch_setup, td_test_scratch_teardown)

int main(void)
{
    const struct CMUnitTest t[] = {
        cmocka_unit_test(tree_passes),
        S(copy_passes),
        S(simulation_file_includes_report),
        S(new_simulation_file_includes_rules),
        S(simulation_header_includes_analysis),
        S(simulate_program_includes_diagnosis),
        S(diagnosis_file_includes_sweep),
        S(diagnosis_header_includes_simulator),
        S(core_includes_higher_layer),
        S(base_includes_model),
        S(model_includes_simulation),
        S(private_header_of_higher_module),
        S(allowed_includes_pass),
        cmocka_unit_test(objects_pass),
        S(objects_use_across_wings_fails),
        S(unknown_header_fails),
        S(unlisted_folder_fails),
        S(missing_local_header_fails),
        S(bad_table_is_status_2),
    };
    return td_test_main("layers", t, sizeof t / sizeof t[0]);
}
