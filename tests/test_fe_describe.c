/* DOF descriptions for messages: every rotor DOF and pedestal DOF of the
 * K-60 fixture is named after its rotor, node position and direction. */
#include "tdtest.h"

#include <stdio.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/machine.h"

static void dofs_are_named(void **state)
{
    (void)state;
    td_error err;
    td_machine *m = td_machine_load("fixtures/k60.ini", NULL, 0, &err);
    assert_non_null(m);
    td_fe_model *md = td_fe_model_build(m, &err);
    assert_non_null(md);
    char buf[256];
    int32_t d = td_fe_model_node_dof(md, 1, 3, TD_FE_BETA);
    char want[256];
    snprintf(want, sizeof want, "DOF %d: rotor %s node 3 (x = %.4g m), beta (about y)", (int)d,
             m->rotors[1].name, td_fe_model_node_x_m(md, 1, 3));
    assert_string_equal(td_fe_model_dof_describe(md, m, d, buf, sizeof buf), want);
    int32_t p = td_fe_model_pedestal_dof(md, 1, 1);
    assert_true(p >= 0);
    snprintf(want, sizeof want, "DOF %d: pedestal of bearing %s, z", (int)p, m->bearings[1].name);
    assert_string_equal(td_fe_model_dof_describe(md, m, p, buf, sizeof buf), want);
    /* Every DOF gets a description beyond its bare number. */
    for (int32_t i = 0; i < md->n_dof; i++)
        assert_non_null(strchr(td_fe_model_dof_describe(md, m, i, buf, sizeof buf), ':'));
    /* Out of range: only the number. */
    snprintf(want, sizeof want, "DOF %d", (int)md->n_dof);
    assert_string_equal(td_fe_model_dof_describe(md, m, md->n_dof, buf, sizeof buf), want);
    td_fe_model_free(md);
    td_machine_free(m);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(dofs_are_named),
};

TD_TEST_MAIN("fe-describe", tests)
