/* Libraries loaded on first use (src/dynlib): the symbols of a loaded
 * library resolve to the functions the linker gives the same names, and
 * each way a load fails leaves the destinations as they were, with a
 * message naming what needed the library, the library and the package. */
#include "tdtest.h"

#include <math.h>
#include <string.h>

#include "dynlib/dynlib.h"

typedef double (*unary_fn)(double);

/* libm's cos through dlsym is the cos the program links: the same value
 * for every argument tried, and a pointer that computes cos. */
static void loads_symbols_of_a_library(void **state)
{
    (void)state;
    unary_fn c = NULL, missing = (unary_fn)cos;
    const td_dynlib_symbol syms[] = {
        {"cos", false, &c, sizeof c},
        {"td_dynlib_no_such_function", true, &missing, sizeof missing},
    };
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_dynlib_load("libm.so.6", "the test", NULL, syms, 2, &err), TD_OK);
    assert_non_null(c);
    for (double x = -3.0; x <= 3.0; x += 0.25)
        assert_true(c(x) == cos(x));
    /* An optional symbol that is absent comes back as NULL. */
    assert_null(missing);
}

static void missing_library_is_named_with_its_package(void **state)
{
    (void)state;
    unary_fn c = (unary_fn)cos;
    const td_dynlib_symbol syms[] = {{"cos", false, &c, sizeof c}};
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_dynlib_load("libtd-no-such-library.so.7", "reading X files", "libx7",
                                    syms, 1, &err),
                     TD_EIO);
    assert_non_null(strstr(err.msg, "reading X files needs libtd-no-such-library.so.7"));
    assert_non_null(strstr(err.msg, "(Debian package libx7)"));
    assert_true(c == (unary_fn)cos);
}

static void missing_required_symbol_writes_nothing(void **state)
{
    (void)state;
    unary_fn c = NULL, s = NULL;
    const td_dynlib_symbol syms[] = {
        {"cos", false, &c, sizeof c},
        {"td_dynlib_no_such_function", false, &s, sizeof s},
    };
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_dynlib_load("libm.so.6", "the test", NULL, syms, 2, &err), TD_EIO);
    assert_non_null(strstr(err.msg, "td_dynlib_no_such_function"));
    assert_null(c);
    assert_null(s);
}

static void destination_of_the_wrong_size_is_refused(void **state)
{
    (void)state;
    int small = 7;
    const td_dynlib_symbol syms[] = {{"cos", false, &small, sizeof small}};
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_dynlib_load("libm.so.6", "the test", NULL, syms, 1, &err), TD_EINTERNAL);
    assert_int_equal(small, 7);
}

/* td_dynlib_ensure: the first call loads and fills the table, the later
 * ones do not load again (the table stays as filled), and a failure is
 * the same failure on every call. */
static struct {
    unary_fn cos;
} table;
static const td_dynlib_symbol table_syms[] = {TD_DYNLIB_SYM(table, cos)};

static void ensure_loads_once_and_keeps_its_outcome(void **state)
{
    (void)state;
    static td_dynlib good = TD_DYNLIB_INIT("libm.so.6", "the test", NULL, table_syms);
    static td_dynlib bad =
        TD_DYNLIB_INIT("libtd-no-such-library.so.7", "reading X files", "libx7", table_syms);
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_dynlib_ensure(&good, &err), TD_OK);
    assert_true(table.cos(0.5) == cos(0.5));
    table.cos = NULL; /* a second load would write it again */
    assert_int_equal(td_dynlib_ensure(&good, &err), TD_OK);
    assert_null(table.cos);
    for (int i = 0; i < 2; i++) {
        td_error_clear(&err);
        assert_int_equal(td_dynlib_ensure(&bad, &err), TD_EIO);
        assert_non_null(strstr(err.msg, "reading X files needs libtd-no-such-library.so.7"));
    }
    assert_null(table.cos);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(loads_symbols_of_a_library),
    cmocka_unit_test(missing_library_is_named_with_its_package),
    cmocka_unit_test(missing_required_symbol_writes_nothing),
    cmocka_unit_test(destination_of_the_wrong_size_is_refused),
    cmocka_unit_test(ensure_loads_once_and_keeps_its_outcome),
};

TD_TEST_MAIN("dynlib", tests)
