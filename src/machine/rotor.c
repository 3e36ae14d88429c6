/* Rotor geometry queries: nodes, elements and shaft mass from the sections. */
#include <math.h>

#include "turbodiag/machine.h"
#include "turbodiag/units.h"


size_t td_machine_rotor_elements(const td_rotor *r)
{
    size_t n = 0;
    for (size_t i = 0; i < r->nsections; i++)
        n += (size_t)r->sections[i].elements;
    return n;
}

size_t td_machine_rotor_nodes(const td_rotor *r)
{
    return r->nsections == 0 ? 0 : td_machine_rotor_elements(r) + 1;
}

double td_machine_rotor_length_m(const td_rotor *r)
{
    double len = 0.0;
    for (size_t i = 0; i < r->nsections; i++)
        len += r->sections[i].length_m;
    return len;
}

double td_machine_rotor_node_x_m(const td_rotor *r, size_t node)
{
    /* Node k of a section with n equal elements sits at start + k L / n;
     * the node shared by two sections is computed from the earlier one so
     * that every caller sees the same number for it. */
    double start = 0.0;
    size_t first = 0;
    for (size_t i = 0; i < r->nsections; i++) {
        const td_section *s = &r->sections[i];
        size_t ne = (size_t)s->elements;
        if (node <= first + ne)
            return start + (double)(node - first) * (s->length_m / (double)ne);
        start += s->length_m;
        first += ne;
    }
    return start;
}

long td_machine_rotor_node_at(const td_rotor *r, double x_m, double *below, double *above)
{
    size_t n = td_machine_rotor_nodes(r);
    long best = -1;
    double best_d = INFINITY, lo = NAN, hi = NAN;
    for (size_t i = 0; i < n; i++) {
        double xi = td_machine_rotor_node_x_m(r, i);
        double d = fabs(xi - x_m);
        if (d < best_d) {
            best_d = d;
            best = (long)i;
        }
        if (xi < x_m && (isnan(lo) || xi > lo))
            lo = xi;
        if (xi > x_m && (isnan(hi) || xi < hi))
            hi = xi;
    }
    if (best >= 0 && best_d <= TD_NODE_TOL_M)
        return best;
    if (below != NULL)
        *below = lo;
    if (above != NULL)
        *above = hi;
    return -1;
}

size_t td_machine_rotor_element_section(const td_rotor *r, size_t element)
{
    size_t first = 0;
    for (size_t i = 0; i < r->nsections; i++) {
        first += (size_t)r->sections[i].elements;
        if (element < first)
            return i;
    }
    return r->nsections;
}

double td_machine_rotor_shaft_mass_kg(const td_rotor *r, const td_material *mat)
{
    double m = 0.0;
    for (size_t i = 0; i < r->nsections; i++) {
        const td_section *s = &r->sections[i];
        double area = TD_PI / 4.0 *
                      (s->outer_diameter_m * s->outer_diameter_m -
                       s->inner_diameter_m * s->inner_diameter_m);
        m += mat->density_kg_m3 * area * s->length_m;
    }
    return m;
}
