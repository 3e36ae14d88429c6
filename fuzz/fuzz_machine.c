/*
 * libFuzzer target: the machine-description parser (td_machine_load, inih
 * underneath), then the rotor helpers the model builder calls on what it
 * loaded.
 */
#include "fuzz_common.h"

#include <math.h>

#include "turbodiag/machine.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_write_input("td-fuzz-machine", ".ini", data, size);
    td_error err;
    td_error_clear(&err);
    td_machine *m = td_machine_load(path, NULL, 0, &err);
    if (m == NULL) {
        fuzz_check_error(&err, path);
        return 0;
    }
    if (m->nrotors == 0 || !isfinite(m->speed_rad_s) || !(m->sim.dt_s > 0))
        abort();
    for (size_t i = 0; i < m->nrotors; i++) {
        const td_rotor *r = &m->rotors[i];
        if (r->material >= m->nmaterials)
            abort();
        size_t nodes = td_machine_rotor_nodes(r);
        if (nodes != td_machine_rotor_elements(r) + 1 || !(td_machine_rotor_length_m(r) > 0))
            abort();
        for (size_t e = 0; e + 1 < nodes; e++)
            if (td_machine_rotor_element_section(r, e) >= r->nsections)
                abort();
        for (size_t k = 0; k < r->ndisks; k++)
            if (r->disks[k].node >= nodes)
                abort();
        for (size_t k = 0; k < r->nunbalances; k++)
            if (r->unbalances[k].node >= nodes)
                abort();
        if (!isfinite(td_machine_rotor_shaft_mass_kg(r, &m->materials[r->material])))
            abort();
    }
    for (size_t i = 0; i < m->nbearings; i++)
        if (m->bearings[i].rotor >= m->nrotors ||
            m->bearings[i].node >= td_machine_rotor_nodes(&m->rotors[m->bearings[i].rotor]))
            abort();
    td_machine_free(m);
    return 0;
}
