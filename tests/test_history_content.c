/* td_history_has_content (diagnose watch's question "were these bytes
 * diagnosed before?"): false on an empty history, true once an entry of
 * the bytes is stored under any path, false for other bytes of the same
 * size and for the same path with new bytes; an unreadable history is an
 * error, never "not known". */
#define _POSIX_C_SOURCE 200809L
#include "tdtest.h"

#include <math.h>
#include <sqlite3.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/history.h"

static void write_text(const char *path, const char *text)
{
    td_test_write_bytes(path, text, strlen(text));
}

static void store(td_history *h, const char *rec)
{
    td_analysis_result r;
    memset(&r, 0, sizeof r);
    snprintf(r.path, sizeof r.path, "%s", rec);
    r.sample_rate_hz = 25600.0;
    r.duration_s = 1.0;
    r.overall_rms_m_s2 = 0.3;
    r.velocity_rms_m_s = NAN;
    r.shaft_hz = NAN;
    td_history_entry e = {.path = rec, .machine = "m", .sensor = "s", .recorded_t_s = 1.0,
                          .result = &r};
    td_error err;
    assert_int_equal(td_history_append(h, &e, NULL, &err), TD_OK);
}

static bool known(td_history *h, const char *rec)
{
    char id[TD_HISTORY_ID_MAX];
    td_error err;
    assert_int_equal(td_history_content_id(rec, id, &err), TD_OK);
    bool k = true;
    assert_int_equal(td_history_has_content(h, id, &k, &err), TD_OK);
    return k;
}

static void known_by_content_under_any_path(void **state)
{
    (void)state;
    const char *a = td_test_scratch_path("a.wav");
    const char *copy = td_test_scratch_path("copy.wav");
    const char *other = td_test_scratch_path("other.wav");
    const char *db = td_test_scratch_path("h.db");
    write_text(a, "recording bytes A");
    write_text(copy, "recording bytes A");  /* the same bytes elsewhere */
    write_text(other, "recording bytes B"); /* same size, other bytes */
    td_error err;
    td_history *h = td_history_open(db, &err);
    assert_non_null(h);
    assert_false(known(h, a));
    store(h, a);
    assert_true(known(h, a));
    assert_true(known(h, copy));
    assert_false(known(h, other));
    /* The same path with a new measurement in it: not known. */
    write_text(a, "recording bytes C");
    assert_false(known(h, a));
    td_history_close(h);
    /* Read back by another handle (what a restarted watcher does). */
    h = td_history_open_readonly(db, &err);
    assert_non_null(h);
    assert_true(known(h, copy));
    td_history_close(h);
}

/* An id never stored: not known, TD_OK.  A history that cannot answer
 * (its table renamed under the open handle by another connection) is an
 * error naming the file, with *known false, never "not known". */
static void unknown_id_and_unreadable_history(void **state)
{
    (void)state;
    const char *db = td_test_scratch_path("h.db");
    td_error err;
    td_history *h = td_history_open(db, &err);
    assert_non_null(h);
    bool k = true;
    assert_int_equal(td_history_has_content(h, "fnv1a64:0000000000000000:1", &k, &err), TD_OK);
    assert_false(k);
    sqlite3 *other = NULL;
    assert_int_equal(sqlite3_open(db, &other), SQLITE_OK);
    assert_int_equal(sqlite3_exec(other, "ALTER TABLE recordings RENAME TO gone", NULL, NULL, NULL),
                     SQLITE_OK);
    sqlite3_close(other);
    k = true;
    assert_int_not_equal(td_history_has_content(h, "fnv1a64:0000000000000000:1", &k, &err), TD_OK);
    assert_false(k);
    assert_non_null(strstr(err.msg, "h.db"));
    td_history_close(h);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(known_by_content_under_any_path, td_test_scratch_setup,
                                        td_test_scratch_teardown),
        cmocka_unit_test_setup_teardown(unknown_id_and_unreadable_history, td_test_scratch_setup,
                                        td_test_scratch_teardown),
    };
    return td_test_main("history_content", tests, sizeof tests / sizeof tests[0]);
}
