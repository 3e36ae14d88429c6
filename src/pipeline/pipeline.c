/*
 * The diagnose pipeline of one recording (turbodiag/pipeline.h): the
 * chain the diagnose subcommands used to write out each for itself.
 */
#include "turbodiag/pipeline.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/machine.h"
#include "turbodiag/parse.h"
#include "turbodiag/io.h"
#include "turbodiag/units.h"

void td_pipeline_config_init(td_pipeline_config *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    td_analysis_config_init(&cfg->analysis);
    /* The analysis stage's defaults are the paper's turbine; a pipeline
     * assumes no machine: the speed, the coupling and its bands come from
     * the options or the machine description (td_pipeline_config_finish
     * adds the coupling bands when a coupling is given). */
    cfg->analysis.speed_hz = 0.0;
    cfg->analysis.packets = 0;
    cfg->analysis.nbands = 0;
    td_kinematics_init(&cfg->kin);
    td_detect_config_init(&cfg->detect);
    cfg->calibration.units = "m/s2";
    cfg->calibration.scale = 1.0;
    cfg->calibration.scale_to_si = 1.0;
    td_rules_config_default(&cfg->rules);
    td_severity_config_default(&cfg->severity);
    td_baseline_config_init(&cfg->stats_cfg);
}

td_status td_pipeline_config_apply_machine(td_pipeline_config *cfg, const char *ini,
                                           td_error *err)
{
    td_machine *m = td_machine_load_for(ini, NULL, 0, TD_MACHINE_FOR_DIAGNOSIS, err);
    if (m == NULL)
        return err != NULL ? err->code : TD_EFORMAT;
    /* The machine knowledge, and the zones of its ISO part (the class's
     * default when the file names none); the [diagnose] boundaries below
     * still override them. */
    cfg->kin = m->kin;
    const char *iso = td_kinematics_iso_part(&cfg->kin);
    if (iso != NULL && td_severity_config_from_iso(&cfg->severity, iso, err) != TD_OK) {
        td_error_prefix(err, "%s: [machine] %s: ", ini,
                        cfg->kin.iso[0] != '\0' ? "iso" : "class");
        td_machine_free(m);
        return TD_EINVAL;
    }
    if (m->speed_rad_s > 0.0 && !(cfg->analysis.speed_hz > 0.0)) {
        cfg->analysis.speed_hz = m->speed_rad_s / TD_TWO_PI;
        cfg->analysis.speed_source = "machine";
    }
    /* A toothed [coupling]'s packets, or [machine] coupling_packets. */
    if (m->kin.coupling_packets >= 2) {
        cfg->analysis.packets = m->kin.coupling_packets;
        cfg->analysis.mesh_configured = true;
    }
    const td_diagnose_settings *d = &m->diagnose;
    for (size_t i = 0; i < d->nbands; i++) {
        if (td_analysis_config_set_band(&cfg->analysis, d->bands[i].name, d->bands[i].lo_hz,
                                        d->bands[i].hi_hz, err) != TD_OK) {
            td_error_prefix(err, "%s:%d: ", ini, d->bands[i].line);
            td_machine_free(m);
            return TD_EINVAL;
        }
    }
    td_rules_config *rc = &cfg->rules;
    td_severity_config *sc = &cfg->severity;
    if (isfinite(d->watch_db))
        rc->watch_db = d->watch_db;
    if (isfinite(d->alert_db))
        rc->alert_db = d->alert_db;
    if (isfinite(d->fretting_ratio_watch_db))
        rc->fretting_ratio_watch_db = d->fretting_ratio_watch_db;
    if (isfinite(d->fretting_ratio_alert_db))
        rc->fretting_ratio_alert_db = d->fretting_ratio_alert_db;
    if (isfinite(d->velocity_ab_m_s))
        sc->velocity_ab_m_s = d->velocity_ab_m_s;
    if (isfinite(d->velocity_bc_m_s))
        sc->velocity_bc_m_s = d->velocity_bc_m_s;
    if (isfinite(d->velocity_cd_m_s))
        sc->velocity_cd_m_s = d->velocity_cd_m_s;
    td_machine_free(m);
    return TD_OK;
}

td_status td_pipeline_config_set_rule(td_pipeline_config *cfg, const char *text, td_error *err)
{
    static const struct {
        const char *key;
        size_t offset;
    } keys[] = {
        {"watch_db", offsetof(td_rules_config, watch_db)},
        {"alert_db", offsetof(td_rules_config, alert_db)},
        {"ratio_steady_db", offsetof(td_rules_config, ratio_steady_db)},
        {"significance_db", offsetof(td_rules_config, significance_db)},
        {"fretting_ratio_watch_db", offsetof(td_rules_config, fretting_ratio_watch_db)},
        {"fretting_ratio_alert_db", offsetof(td_rules_config, fretting_ratio_alert_db)},
    };
    const char *eq = strchr(text, '=');
    double v;
    if (eq == NULL || td_parse_double(eq + 1, strlen(eq + 1), &v) != 0)
        return td_error_set(err, TD_EINVAL, "--rule takes KEY=VALUE with a number (got \"%s\")",
                            text);
    size_t klen = (size_t)(eq - text);
    if (klen == strlen("looseness_min_lines") && strncmp(text, "looseness_min_lines", klen) == 0) {
        if (v < 2 || v != floor(v) || v > 100)
            return td_error_set(err, TD_EINVAL,
                                "--rule looseness_min_lines needs a whole number >= 2 (got %g)",
                                v);
        cfg->rules.looseness_min_lines = (size_t)v;
        return TD_OK;
    }
    for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
        if (strlen(keys[i].key) == klen && strncmp(text, keys[i].key, klen) == 0) {
            memcpy((char *)&cfg->rules + keys[i].offset, &v, sizeof v);
            return TD_OK;
        }
    }
    return td_error_set(err, TD_EINVAL, "--rule: unknown key \"%.*s\"", (int)klen, text);
}

void td_pipeline_config_rebind(td_pipeline_config *cfg)
{
    cfg->detect.kin = &cfg->kin;
    cfg->detect.rules = &cfg->rules;
    cfg->detect.severity = &cfg->severity;
    td_detect_hooks(&cfg->hooks, &cfg->detect);
    cfg->analysis.hooks = &cfg->hooks;
}

td_status td_pipeline_config_finish(td_pipeline_config *cfg, td_error *err)
{
    td_report_calibration *cal = &cfg->calibration;
    const char *units = cal->units != NULL ? cal->units : "m/s2";
    td_io_quantity q = TD_QUANTITY_ACCELERATION;
    double to_si = 1.0;
    if (td_io_unit_parse(units, &q, &to_si, err) != TD_OK)
        return err != NULL ? err->code : TD_EINVAL;
    if (!(cal->scale > 0.0) || !isfinite(cal->scale))
        return td_error_set(err, TD_EINVAL, "scale must be finite and > 0 (got %g)", cal->scale);
    cal->scale_to_si = cal->scale * to_si;
    /* The reader converts the unit to SI (reading a CSV header's unit when
     * analysis.unit is NULL), so the analysis takes the bare scale; the
     * unit used comes back in the result and the report shows that one. */
    cfg->analysis.scale = cal->scale;
    snprintf(cfg->analysis.units, sizeof cfg->analysis.units, "%s", units);
    /* A toothed coupling brings its bands (those the user did not set). */
    if (cfg->analysis.packets >= 2 && cfg->kin.coupling_packets == 0)
        cfg->kin.coupling_packets = cfg->analysis.packets;
    if (td_analysis_config_add_coupling_bands(&cfg->analysis, err) != TD_OK)
        return err != NULL ? err->code : TD_EINVAL;
    /* The zone boundaries are the machine's when an ISO part or a class
     * names them (the front end applies them to cfg->severity). */
    cfg->detect.zone_source = td_kinematics_iso_part(&cfg->kin);
    cfg->detect.zone_known = cfg->detect.zone_known || cfg->detect.zone_source != NULL;
    td_pipeline_config_rebind(cfg);
    if (td_rules_config_check(&cfg->rules, err) != TD_OK)
        return err != NULL ? err->code : TD_EINVAL;
    return td_severity_config_check(&cfg->severity, err);
}

td_status td_pipeline_run(const td_pipeline_config *cfg, const char *path,
                          const char *baseline_path, const td_analysis_result *baseline,
                          td_pipeline_result *out, td_error *err)
{
    memset(out, 0, sizeof *out);
    out->overall = TD_RULES_UNKNOWN;
    /* read -> condition -> spectrum -> features, for the recording and for
     * its baseline with the same settings. */
    td_status st = td_analysis_run(path, &cfg->analysis, &out->current, err);
    if (st != TD_OK) {
        memset(out, 0, sizeof *out);
        return st;
    }
    if (baseline == NULL && baseline_path != NULL) {
        st = td_analysis_run(baseline_path, &cfg->analysis, &out->baseline_own, err);
        if (st != TD_OK) {
            td_analysis_result_free(&out->current);
            memset(out, 0, sizeof *out);
            return st;
        }
        baseline = &out->baseline_own;
    }
    out->baseline = baseline;
    /* The calibration as used: the unit the reader took (an option, a CSV
     * header or the default) and its factor to SI. */
    out->calibration = cfg->calibration;
    out->calibration.units = out->current.unit;
    out->calibration.scale_to_si = out->calibration.scale * out->current.unit_to_si;
    out->report = (td_report){.current = &out->current,
                              .calibration = &out->calibration,
                              .baseline = baseline};
    if (cfg->features_only)
        return TD_OK;

    /* rules (and the statistical alarms, src/baseline) */
    if (cfg->stats != NULL && baseline != NULL) {
        td_pipeline_result_free(out);
        return td_error_set(err, TD_EINVAL,
                            "give either a baseline recording or a statistical baseline, not "
                            "both");
    }
    if (cfg->stats != NULL)
        st = td_baseline_apply(cfg->stats, &cfg->stats_cfg, &cfg->rules, &out->current.features,
                               &out->rules, &out->stats, err);
    else
        st = td_rules_evaluate(&cfg->rules, &out->current.features,
                               baseline != NULL ? &baseline->features : NULL, &out->rules, err);
    if (st != TD_OK) {
        /* A baseline that is not comparable names both recordings. */
        if (baseline != NULL)
            td_error_prefix(err, "%s against baseline %s: ", path, baseline->path);
        else if (cfg->stats != NULL && st != TD_EFORMAT && st != TD_EIO)
            td_error_prefix(err, "%s against baseline %s: ", path,
                            cfg->stats_name != NULL ? cfg->stats_name : "statistics");
        td_pipeline_result_free(out);
        return st;
    }
    /* The detectors' faults (bearings, gears, the zone) beside the spectrum
     * rules'. */
    if ((st = td_detect_judge(&cfg->detect, &out->current, baseline, &out->rules, err)) != TD_OK) {
        td_pipeline_result_free(out);
        return st;
    }
    out->report.baseline_stats = cfg->stats != NULL ? &out->stats : NULL;
    out->have_rules = true;
    out->overall = td_rules_overall(&out->rules);
    /* severity: an ISO zone judges a velocity in known units only; values
     * of no stated unit (no --units, no header unit) are analysed as m/s^2
     * but not zoned, and the run says so. */
    bool unit_known = td_analysis_unit_stated(&out->current);
    if (!unit_known && out->current.nwarnings < TD_ANALYSIS_MAX_WARNINGS)
        snprintf(out->current.warnings[out->current.nwarnings++], TD_ANALYSIS_WARNING_MAX,
                 "unit unknown (no --units and no unit in a header): values analysed as m/s2, "
                 "no ISO velocity zone judged");
    out->have_velocity_zone =
        unit_known && isfinite(out->current.velocity_rms_m_s) &&
        td_severity_velocity(&cfg->severity, out->current.velocity_rms_m_s, &out->velocity_zone,
                             NULL) == TD_OK;
    out->report.rules = &out->rules;
    out->report.velocity_zone = out->have_velocity_zone ? &out->velocity_zone : NULL;
    return TD_OK;
}

void td_pipeline_result_free(td_pipeline_result *r)
{
    if (r == NULL)
        return;
    td_analysis_result_free(&r->current);
    td_analysis_result_free(&r->baseline_own);
    memset(r, 0, sizeof *r);
}
