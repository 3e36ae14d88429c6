/* Severity zones for housing velocity (ISO 10816-2 / 20816-2) and shaft
 * displacement (ISO 7919-2).  See include/turbodiag/severity.h. */
#include "turbodiag/severity.h"
#include "turbodiag/units.h"

#include <math.h>

void td_severity_config_default(td_severity_config *cfg)
{
    if (cfg == NULL)
        return;
    cfg->velocity_ab_m_s = 3.8e-3;
    cfg->velocity_bc_m_s = 7.5e-3;
    cfg->velocity_cd_m_s = 11.8e-3;
    cfg->shaft_ab_m_sqrt_rpm = 4800e-6;
    cfg->shaft_bc_m_sqrt_rpm = 9000e-6;
    cfg->shaft_cd_m_sqrt_rpm = 13200e-6;
}

static td_status check_triplet(double ab, double bc, double cd, const char *what, td_error *err)
{
    if (!(isfinite(ab) && isfinite(bc) && isfinite(cd)) || !(ab > 0.0))
        return td_error_set(err, TD_EINVAL,
                            "severity: %s boundaries must be finite and > 0 (got %g, %g, %g)",
                            what, ab, bc, cd);
    if (!(ab < bc && bc < cd))
        return td_error_set(err, TD_EINVAL,
                            "severity: %s boundaries must increase A/B < B/C < C/D "
                            "(got %g, %g, %g)", what, ab, bc, cd);
    return TD_OK;
}

td_status td_severity_config_check(const td_severity_config *cfg, td_error *err)
{
    if (cfg == NULL)
        return td_error_set(err, TD_EINVAL, "severity: config is NULL");
    td_status s = check_triplet(cfg->velocity_ab_m_s, cfg->velocity_bc_m_s,
                                cfg->velocity_cd_m_s, "velocity", err);
    if (s != TD_OK)
        return s;
    return check_triplet(cfg->shaft_ab_m_sqrt_rpm, cfg->shaft_bc_m_sqrt_rpm,
                         cfg->shaft_cd_m_sqrt_rpm, "shaft displacement", err);
}

/* A value equal to a boundary falls into the worse zone (see header). */
static td_severity_zone classify(double v, double ab, double bc, double cd)
{
    if (v >= cd)
        return TD_SEVERITY_D;
    if (v >= bc)
        return TD_SEVERITY_C;
    if (v >= ab)
        return TD_SEVERITY_B;
    return TD_SEVERITY_A;
}

td_status td_severity_velocity(const td_severity_config *cfg, double velocity_rms_m_s,
                               td_severity_result *out, td_error *err)
{
    td_status s = td_severity_config_check(cfg, err);
    if (s != TD_OK)
        return s;
    if (out == NULL)
        return td_error_set(err, TD_EINVAL, "severity: result is NULL");
    if (!isfinite(velocity_rms_m_s) || velocity_rms_m_s < 0.0)
        return td_error_set(err, TD_ERANGE,
                            "severity: velocity r.m.s. must be finite and >= 0 m/s (got %g)",
                            velocity_rms_m_s);
    out->value = velocity_rms_m_s;
    out->ab = cfg->velocity_ab_m_s;
    out->bc = cfg->velocity_bc_m_s;
    out->cd = cfg->velocity_cd_m_s;
    out->zone = classify(out->value, out->ab, out->bc, out->cd);
    return TD_OK;
}

td_status td_severity_shaft(const td_severity_config *cfg, double spp_m, double shaft_hz,
                            td_severity_result *out, td_error *err)
{
    td_status s = td_severity_config_check(cfg, err);
    if (s != TD_OK)
        return s;
    if (out == NULL)
        return td_error_set(err, TD_EINVAL, "severity: result is NULL");
    if (!isfinite(spp_m) || spp_m < 0.0)
        return td_error_set(err, TD_ERANGE,
                            "severity: shaft S_p-p must be finite and >= 0 m (got %g)", spp_m);
    if (!isfinite(shaft_hz) || !(shaft_hz > 0.0))
        return td_error_set(err, TD_ERANGE,
                            "severity: shaft speed must be finite and > 0 Hz (got %g)", shaft_hz);
    double root_rpm = sqrt(shaft_hz * TD_SECONDS_PER_MINUTE);
    out->value = spp_m;
    out->ab = cfg->shaft_ab_m_sqrt_rpm / root_rpm;
    out->bc = cfg->shaft_bc_m_sqrt_rpm / root_rpm;
    out->cd = cfg->shaft_cd_m_sqrt_rpm / root_rpm;
    out->zone = classify(out->value, out->ab, out->bc, out->cd);
    return TD_OK;
}

const char *td_severity_zone_name(td_severity_zone zone)
{
    switch (zone) {
    case TD_SEVERITY_A: return "A";
    case TD_SEVERITY_B: return "B";
    case TD_SEVERITY_C: return "C";
    case TD_SEVERITY_D: return "D";
    }
    return "?";
}

const char *td_severity_zone_meaning(td_severity_zone zone)
{
    switch (zone) {
    case TD_SEVERITY_A:
        return "vibration typical of a newly commissioned machine";
    case TD_SEVERITY_B:
        return "acceptable for unrestricted long-term operation";
    case TD_SEVERITY_C:
        return "not suitable for long-term continuous operation; run only until a remedy can be applied";
    case TD_SEVERITY_D:
        return "severe enough to cause damage to the machine";
    }
    return "unknown zone";
}
