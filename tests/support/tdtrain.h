/*
 * Test support for the train tests (test_train_film, test_elements): a
 * machine description loaded with its overrides, and a nonlinear train at
 * its static equilibrium, each failing the test with the library's message
 * when it cannot be made.  The caller frees what it gets
 * (td_machine_free, td_simulate_train_free).
 */
#ifndef TD_TESTS_TDTRAIN_H
#define TD_TESTS_TDTRAIN_H

#include <stddef.h>

#include "simulate/train.h"
#include "turbodiag/machine.h"

td_machine *td_test_machine_load(const char *path, const td_machine_override *ov, size_t nov);
td_simulate_train *td_test_train_static(const td_machine *m);

#endif
