/*
 * Units of vibration recordings: the names plants write in CSV headers and
 * on command lines, the quantity each stands for, and its factor to SI.
 */
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <strings.h>

#include "io/recording_impl.h"
#include "turbodiag/units.h"

/* Metres per inch (exact, international inch of 1959). */
#define M_PER_INCH 0.0254

static const struct {
    const char *name;
    td_io_quantity q;
    double to_si;
} unit_table[] = {
    {"m/s2", TD_QUANTITY_ACCELERATION, 1.0},
    {"m/s^2", TD_QUANTITY_ACCELERATION, 1.0},
    {"m/s\xc2\xb2", TD_QUANTITY_ACCELERATION, 1.0}, /* m/s with a superscript two */
    {"m/s/s", TD_QUANTITY_ACCELERATION, 1.0},
    {"mps2", TD_QUANTITY_ACCELERATION, 1.0},
    {"g", TD_QUANTITY_ACCELERATION, TD_STANDARD_GRAVITY_M_S2},
    {"m/s", TD_QUANTITY_VELOCITY, 1.0},
    {"mm/s", TD_QUANTITY_VELOCITY, 1e-3},
    {"in/s", TD_QUANTITY_VELOCITY, M_PER_INCH},
    {"ips", TD_QUANTITY_VELOCITY, M_PER_INCH},
    {"m", TD_QUANTITY_DISPLACEMENT, 1.0},
    {"mm", TD_QUANTITY_DISPLACEMENT, 1e-3},
    {"um", TD_QUANTITY_DISPLACEMENT, 1e-6},
    {"\xc2\xb5m", TD_QUANTITY_DISPLACEMENT, 1e-6}, /* micro sign */
    {"\xce\xbcm", TD_QUANTITY_DISPLACEMENT, 1e-6}, /* Greek mu */
    {"micron", TD_QUANTITY_DISPLACEMENT, 1e-6},
    {"microns", TD_QUANTITY_DISPLACEMENT, 1e-6},
    {"mil", TD_QUANTITY_DISPLACEMENT, 1e-3 * M_PER_INCH},
    {"mils", TD_QUANTITY_DISPLACEMENT, 1e-3 * M_PER_INCH},
};

const char *td_io_quantity_name(td_io_quantity q)
{
    switch (q) {
    case TD_QUANTITY_ACCELERATION:
        return "acceleration";
    case TD_QUANTITY_VELOCITY:
        return "velocity";
    case TD_QUANTITY_DISPLACEMENT:
        return "displacement";
    default:
        return "unknown";
    }
}

const char *td_io_quantity_si_unit(td_io_quantity q)
{
    switch (q) {
    case TD_QUANTITY_ACCELERATION:
        return "m/s2";
    case TD_QUANTITY_VELOCITY:
        return "m/s";
    case TD_QUANTITY_DISPLACEMENT:
        return "m";
    default:
        return "";
    }
}

int td_io_unit_lookup(const char *name, size_t len, td_io_quantity *q, double *to_si)
{
    for (size_t i = 0; i < sizeof unit_table / sizeof unit_table[0]; i++) {
        const char *u = unit_table[i].name;
        if (strlen(u) != len)
            continue;
        /* "G" is a common spelling of g, but "M" is not a metre. */
        int same = strncmp(name, u, len) == 0 ||
                   (strncasecmp(name, u, len) == 0 && strncmp(u, "m", 1) != 0);
        if (same) {
            *q = unit_table[i].q;
            *to_si = unit_table[i].to_si;
            return 0;
        }
    }
    return -1;
}

td_status td_io_unit_parse(const char *name, td_io_quantity *q, double *to_si, td_error *err)
{
    if (name && td_io_unit_lookup(name, strlen(name), q, to_si) == 0)
        return TD_OK;
    return td_error_set(err, TD_EUSAGE,
                        "unit \"%s\" not understood: give acceleration in m/s2 or g, velocity in "
                        "m/s, mm/s or in/s, displacement in m, mm, um or mil",
                        name ? name : "(null)");
}

int td_io_unit_parse_time(const char *name, size_t len, double *to_s)
{
    static const struct {
        const char *n;
        double f;
    } t[] = {{"s", 1.0}, {"sec", 1.0}, {"seconds", 1.0}, {"ms", 1e-3}, {"msec", 1e-3},
             {"us", 1e-6}, {"\xc2\xb5s", 1e-6}, {"\xce\xbcs", 1e-6}, {"usec", 1e-6}};
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++)
        if (strlen(t[i].n) == len && strncasecmp(name, t[i].n, len) == 0) {
            *to_s = t[i].f;
            return 0;
        }
    return -1;
}
