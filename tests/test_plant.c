/* A plant's folders (turbodiag/plant.h, diagnose watch --config): the keys
 * read, relative paths taken from the file's folder, absolute ones kept,
 * and each refusal with its FILE:LINE. */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/plant.h"

static const char *write_cfg(const char *text)
{
    const char *p = td_test_scratch_path("plant.ini");
    td_test_write_bytes(p, text, strlen(text));
    return p;
}

static void reads_folders_and_resolves_paths(void **state)
{
    (void)state;
    const char *p = write_cfg("; two machines\n"
                              "[folder pump1]\n"
                              "path = rec/pump1/\n"
                              "machine-name = pump-1\n"
                              "sensor = DE\n"
                              "machine = pump1.ini\n"
                              "baseline = /srv/base/pump1\n"
                              "\n"
                              "[folder fan]\n"
                              "path = /srv/fan\n");
    td_plant *pl = NULL;
    td_error err;
    assert_int_equal(td_plant_read(p, &pl, &err), TD_OK);
    assert_int_equal(pl->n, 2);
    char want[4400];
    snprintf(want, sizeof want, "%s/rec/pump1", td_test_scratch_dir());
    assert_string_equal(pl->folders[0].path, want); /* trailing slash dropped */
    assert_string_equal(pl->folders[0].name, "pump1");
    assert_string_equal(pl->folders[0].machine_name, "pump-1");
    assert_string_equal(pl->folders[0].sensor, "DE");
    snprintf(want, sizeof want, "%s/pump1.ini", td_test_scratch_dir());
    assert_string_equal(pl->folders[0].machine, want);
    assert_string_equal(pl->folders[0].baseline, "/srv/base/pump1");
    assert_int_equal(pl->folders[0].line, 2);
    assert_string_equal(pl->folders[1].path, "/srv/fan");
    assert_null(pl->folders[1].machine_name);
    assert_null(pl->folders[1].sensor);
    assert_null(pl->folders[1].machine);
    assert_null(pl->folders[1].baseline);
    td_plant_free(pl);
    td_plant_free(NULL);
}

static void refusal(const char *text, td_status code, const char *msg)
{
    const char *p = write_cfg(text);
    td_plant *pl = (td_plant *)1;
    td_error err;
    assert_int_equal(td_plant_read(p, &pl, &err), code);
    assert_null(pl);
    if (strstr(err.msg, msg) == NULL)
        fail_msg("expected \"%s\" in \"%s\"", msg, err.msg);
}

static void refusals_name_the_line(void **state)
{
    (void)state;
    refusal("[folder a]\npath = x\ncolour = red\n", TD_EFORMAT,
            "plant.ini:3: unknown key 'colour' in [folder a]");
    refusal("[folder a]\nsensor = DE\n", TD_EFORMAT, "plant.ini:1: [folder a] has no 'path");
    refusal("[folder a]\npath = x\n[folder b]\npath = x/\n", TD_EFORMAT,
            "plant.ini:3: folder");
    refusal("[folder a]\npath = x\npath = y\n", TD_EFORMAT, "plant.ini:3: 'path' given twice");
    refusal("[folder a]\npath =\n", TD_EFORMAT, "plant.ini:2: 'path' is empty");
    refusal("[machine]\npath = x\n", TD_EFORMAT, "plant.ini:1: section [machine]: expected "
                                                 "[folder NAME]");
    refusal("[folder]\npath = x\n", TD_EFORMAT, "expected [folder NAME]");
    refusal("; nothing\n", TD_EINVAL, "no [folder NAME] section");
    td_plant *pl = NULL;
    td_error err;
    assert_int_equal(td_plant_read(td_test_scratch_path("absent.ini"), &pl, &err), TD_EIO);
}

/* The example of contrib/ reads (tests run from the top of the tree). */
static void contrib_example_reads(void **state)
{
    (void)state;
    td_plant *pl = NULL;
    td_error err;
    assert_int_equal(td_plant_read("contrib/watch.ini", &pl, &err), TD_OK);
    assert_int_equal(pl->n, 2);
    assert_string_equal(pl->folders[0].path, "/srv/vibration/feed-pump-1");
    assert_string_equal(pl->folders[1].sensor, "B2");
    td_plant_free(pl);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(reads_folders_and_resolves_paths, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(refusals_name_the_line, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test(contrib_example_reads),
    };
    return td_test_main("plant", tests, sizeof tests / sizeof tests[0]);
}
