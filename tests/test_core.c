/* Error table, strict number parsing and atomic output files. */
#include "tdtest.h"

#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "turbodiag/error.h"
#include "turbodiag/ofile.h"
#include "turbodiag/parse.h"

static void error_set_formats_and_returns_code(void **state)
{
    (void)state;
    td_error err;
    td_error_clear(&err);
    assert_int_equal(err.code, TD_OK);
    td_status s = td_error_set(&err, TD_EINVAL, "%s:%d: bearing kzz_n_m must be > 0 (got %g)",
                               "turbine.ini", 12, -3e7);
    assert_int_equal(s, TD_EINVAL);
    assert_string_equal(err.msg, "turbine.ini:12: bearing kzz_n_m must be > 0 (got -3e+07)");
    td_error_prefix(&err, "%s: ", "run");
    assert_string_equal(err.msg, "run: turbine.ini:12: bearing kzz_n_m must be > 0 (got -3e+07)");
    assert_int_equal(err.code, TD_EINVAL);
    /* NULL error structs are allowed everywhere. */
    assert_int_equal(td_error_set(NULL, TD_EIO, "x"), TD_EIO);
    td_error_clear(NULL);
}

static void status_table_is_complete(void **state)
{
    (void)state;
    assert_int_equal(td_error_exit_code(TD_OK), 0);
    for (int c = 1; c < TD_STATUS_COUNT; c++) {
        assert_true(td_error_exit_code((td_status)c) > 0);
        assert_true(strlen(td_error_str((td_status)c)) > 0);
    }
    assert_int_equal(td_error_exit_code((td_status)999), td_error_exit_code(TD_EINTERNAL));
}

static void parse_double_is_strict(void **state)
{
    (void)state;
    double v = 0;
    assert_int_equal(td_parse_double(" 1.5e3 ", 7, &v), 0);
    td_assert_near(v, 1500.0, 0.0);
    assert_int_equal(td_parse_double("12abc", 5, &v), -1);
    assert_int_equal(td_parse_double("", 0, &v), -1);
    assert_int_equal(td_parse_double("   ", 3, &v), -1);
    assert_int_equal(td_parse_double("nan", 3, &v), -2);
    assert_int_equal(td_parse_double("-inf", 4, &v), -2);
    assert_int_equal(td_parse_double("1e999", 5, &v), -2);
    /* Only len bytes are read: "2.5" out of "2.5,7". */
    assert_int_equal(td_parse_double("2.5,7", 3, &v), 0);
    td_assert_near(v, 2.5, 0.0);
    long l = 0;
    assert_int_equal(td_parse_long("42", 2, 1, 100, &l), 0);
    assert_int_equal(l, 42);
    assert_int_equal(td_parse_long("0", 1, 1, 100, &l), -2);
    assert_int_equal(td_parse_long("4.2", 3, 1, 100, &l), -1);
}

static void ofile_commit_and_abort(void **state)
{
    (void)state;
    char dir[4096], path[4200];
    snprintf(dir, sizeof dir, "%s", td_test_tmpdir());
    snprintf(path, sizeof path, "%s/out.json", dir);
    td_error err;
    td_ofile *of = td_ofile_open(path, &err);
    assert_non_null(of);
    fputs("{}\n", td_ofile_stream(of));
    /* Until commit only the temporary exists. */
    assert_int_equal(access(path, F_OK), -1);
    assert_int_equal(td_test_count_files(dir), 1);
    assert_int_equal(td_ofile_commit(of, &err), TD_OK);
    assert_int_equal(access(path, F_OK), 0);
    assert_int_equal(td_test_count_files(dir), 1);
    unlink(path);

    of = td_ofile_open(path, &err);
    assert_non_null(of);
    fputs("partial", td_ofile_stream(of));
    td_ofile_abort(of);
    assert_int_equal(td_test_count_files(dir), 0);
    td_ofile_abort(NULL);

    char bad[4300];
    snprintf(bad, sizeof bad, "%s/no/such/dir/x", dir);
    assert_null(td_ofile_open(bad, &err));
    assert_int_equal(err.code, TD_EIO);
    assert_non_null(strstr(err.msg, bad));
    rmdir(dir);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(error_set_formats_and_returns_code),
    cmocka_unit_test(status_table_is_complete),
    cmocka_unit_test(parse_double_is_strict),
    cmocka_unit_test(ofile_commit_and_abort),
};

TD_TEST_MAIN("core", tests)
