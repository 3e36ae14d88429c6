#include "tdtrain.h"

#include "tdtest.h"

td_machine *td_test_machine_load(const char *path, const td_machine_override *ov, size_t nov)
{
    td_error err;
    td_machine *m = td_machine_load(path, ov, nov, &err);
    if (m == NULL)
        print_error("%s\n", err.msg);
    assert_non_null(m);
    return m;
}

td_simulate_train *td_test_train_static(const td_machine *m)
{
    td_error err;
    td_simulate_train *tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, &err);
    if (tr == NULL)
        print_error("%s\n", err.msg);
    assert_non_null(tr);
    td_status st = td_simulate_train_static(tr, m, &err);
    if (st != TD_OK)
        print_error("%s\n", err.msg);
    assert_int_equal(st, TD_OK);
    return tr;
}
