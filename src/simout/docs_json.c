/*
 * The JSON documents of a simulate run (turbodiag/simout.h): the summary
 * of a time run, the modes of --modal and the unbalance response.  With
 * src/report/json.c (the diagnosis documents) the only users of jansson:
 * one per wing, so that the simulator needs nothing of the diagnosis side.
 */
#include "turbodiag/simout.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "turbodiag/ofile.h"
#include "turbodiag/units.h"
#include "core/json.h"

/* Ten significant digits, as the diagnosis documents (src/report/json.c):
 * the figures are good to a few digits and the files stay readable. */
#define SIMOUT_REAL_DIGITS 10

td_status td_simout_write_run_json(const td_simout_run *sim, const char *path, td_error *err)
{
    json_t *sensors = json_array();
    for (size_t i = 0; i < sim->nsensors; i++) {
        const td_simout_run_sensor *se = &sim->sensors[i];
        json_t *so = json_pack("{s:o, s:s, s:s, s:s, s:o}", "name", td_json_string_lossy(se->name),
                               "kind", se->kind, "site", se->site, "unit", se->unit, "file",
                               td_json_string_lossy(se->file));
        if (se->noise_key != NULL)
            json_object_set_new(so, se->noise_key, td_json_real_or_null(se->noise_rms_si));
        json_array_append_new(sensors, so);
    }
    json_t *bearings = json_array();
    for (size_t i = 0; i < sim->nbearings; i++) {
        const td_simout_run_bearing *b = &sim->bearings[i];
        /* The mean journal eccentricity as a share of the clearance: where
         * the journal runs in its bearing (> 1 only with linear bearings,
         * whose coefficients do not know the clearance). */
        double ecc = b->radial_clearance_m > 0
                         ? hypot(b->mean_y_m, b->mean_z_m) / b->radial_clearance_m
                         : NAN;
        static const char *const kn[4] = {"kyy_n_m", "kyz_n_m", "kzy_n_m", "kzz_n_m"};
        static const char *const cn[4] = {"cyy_n_s_m", "cyz_n_s_m", "czy_n_s_m", "czz_n_s_m"};
        json_t *coef = json_object();
        for (int k = 0; k < 4; k++) {
            json_object_set_new(coef, kn[k], td_json_real_or_null(b->k_n_m[k]));
            json_object_set_new(coef, cn[k], td_json_real_or_null(b->c_n_s_m[k]));
        }
        json_array_append_new(
            bearings,
            json_pack("{s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o}",
                      "coefficients_at_static", coef, "name",
                      td_json_string_lossy(b->name), "model", td_json_string_lossy(b->model ? b->model : ""),
                      "radial_clearance_m", td_json_real_or_null(b->radial_clearance_m),
                      "mean_eccentricity_ratio", td_json_real_or_null(ecc),
                      "static_journal_y_m", td_json_real_or_null(b->static_y_m),
                      "static_journal_z_m", td_json_real_or_null(b->static_z_m), "mean_journal_y_m",
                      td_json_real_or_null(b->mean_y_m), "mean_journal_z_m", td_json_real_or_null(b->mean_z_m),
                      "pp_journal_y_m", td_json_real_or_null(b->pp_y_m), "pp_journal_z_m",
                      td_json_real_or_null(b->pp_z_m), "amp_journal_y_m", td_json_real_or_null(b->amp_y_m),
                      "amp_journal_z_m", td_json_real_or_null(b->amp_z_m)));
    }
    /* Semi-coupling figures under the keys train.csv gives them. */
    json_t *coupling = NULL;
    if (sim->nsemis > 0) {
        coupling = json_object();
        char key[128];
        for (size_t i = 0; i < sim->nsemis; i++) {
            const td_simout_run_semi *c = &sim->semis[i];
            snprintf(key, sizeof key, "semi_%s_mean_m", c->name);
            json_object_set_new(coupling, key, td_json_real_or_null(c->mean_m));
            snprintf(key, sizeof key, "semi_%s_pp_m", c->name);
            json_object_set_new(coupling, key, td_json_real_or_null(c->pp_m));
            snprintf(key, sizeof key, "semi_%s_amp_m", c->name);
            json_object_set_new(coupling, key, td_json_real_or_null(c->amp_m));
        }
    }
    json_t *warnings = json_array();
    for (size_t i = 0; i < sim->nwarnings; i++)
        json_array_append_new(warnings, td_json_string_lossy(sim->warnings[i]));
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag simulate"));
    json_object_set_new(doc, "machine",
                        json_pack("{s:o, s:o}", "name", td_json_string_lossy(sim->machine_name), "path",
                                  td_json_string_lossy(sim->machine_path)));
    json_object_set_new(doc, "parameters",
                        json_pack("{s:o, s:o, s:o, s:o, s:o, s:I}", "speed_rpm",
                                  td_json_real_or_null(sim->speed_rpm), "dt_s", td_json_real_or_null(sim->dt_s),
                                  "duration_s", td_json_real_or_null(sim->duration_s), "warmup_s",
                                  td_json_real_or_null(sim->warmup_s), "output_rate_hz",
                                  td_json_real_or_null(sim->output_rate_hz), "sensor_noise_seed",
                                  (json_int_t)sim->sensor_noise_seed));
    if (sim->ramp)
        json_object_set_new(
            json_object_get(doc, "parameters"), "ramp",
            json_pack("{s:o, s:o, s:o, s:o}", "speed_start_rpm", td_json_real_or_null(sim->ramp_start_rpm),
                      "speed_end_rpm", td_json_real_or_null(sim->ramp_end_rpm), "ramp_rpm_per_s",
                      td_json_real_or_null(sim->ramp_rpm_per_s), "ramp_start_s",
                      td_json_real_or_null(sim->ramp_start_s)));
    json_object_set_new(
        doc, "run",
        json_pack("{s:I, s:I, s:I, s:I, s:o, s:I, s:o}", "dof", (json_int_t)sim->n_dof, "steps",
                  (json_int_t)sim->steps, "newton_iterations", (json_int_t)sim->newton_iterations,
                  "factorizations", (json_int_t)sim->factorizations, "newton_iterations_per_step",
                  td_json_real_or_null(sim->steps ? (double)sim->newton_iterations / (double)sim->steps
                                          : NAN),
                  "output_frames", (json_int_t)sim->output_frames, "wall_s",
                  td_json_real_or_null(sim->wall_s)));
    json_object_set_new(doc, "sensors", sensors);
    json_object_set_new(doc, "bearings", bearings);
    if (coupling != NULL)
        json_object_set_new(doc, "coupling", coupling);
    json_object_set_new(doc, "warnings", warnings);
    td_status st = td_json_dump_doc(doc, path, SIMOUT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

static json_t *mode_json(const td_simout_mode *m)
{
    return json_pack("{s:I, s:o, s:o, s:o, s:o, s:s, s:o, s:s, s:b}", "mode", (json_int_t)m->id,
                     "freq_hz", td_json_real_or_null(m->freq_hz), "undamped_hz",
                     td_json_real_or_null(m->undamped_hz), "damping_ratio",
                     td_json_real_or_null(m->damping_ratio), "log_dec", td_json_real_or_null(m->log_dec),
                     "whirl", m->whirl, "forward_share", td_json_real_or_null(m->forward_share), "type",
                     m->type, "stable", m->damping_ratio > 0);
}

td_status td_simout_write_modes_json(const td_simout_modal *r, const char *path, td_error *err)
{
    json_t *arr = json_array(), *unstable = json_array(), *warn = json_array();
    for (size_t i = 0; i < r->nmodes; i++) {
        json_array_append_new(arr, mode_json(&r->modes[i]));
        if (!r->modes[i].stable)
            json_array_append_new(unstable, mode_json(&r->modes[i]));
    }
    for (size_t i = 0; i < r->nwarnings; i++)
        json_array_append_new(warn, td_json_string_lossy(r->warnings[i]));
    json_t *doc = json_pack("{s:s, s:o, s:o, s:s, s:I, s:I, s:o, s:o, s:o}", "tool",
                            "turbodiag simulate --modal", "machine",
                            td_json_string_lossy(r->machine_name), "speed_rpm",
                            td_json_real_or_null(r->speed_rpm), "method", r->method, "modes_requested",
                            (json_int_t)r->modes_requested, "modes_found",
                            (json_int_t)r->modes_found, "modes", arr, "unstable_modes", unstable,
                            "warnings", warn);
    td_status st = td_json_dump_doc(doc, path, SIMOUT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- simulate --unbalance-response --------------------------------------- */

static const char *whirl_word(const td_unbalance_ellipse *e)
{
    if (!(e->major_m > 0.0))
        return "none";
    return e->whirl > 0 ? "forward" : e->whirl < 0 ? "backward" : "straight";
}

static const char *api_side_word(td_unbalance_api684_side s)
{
    switch (s) {
    case TD_API684_BELOW: return "below_operating_speed";
    case TD_API684_ABOVE: return "above_operating_speed";
    case TD_API684_INSIDE: return "within_operating_speed";
    case TD_API684_NO_SPEED: return "no_operating_speed";
    }
    return "within_operating_speed";
}

static json_t *unb_direction_json(const td_unbalance_point *p, int d)
{
    return json_pack("{s:o, s:o}", "amplitude_m", td_json_real_or_null(td_unbalance_amplitude_m(p, d)),
                     "phase_deg", td_json_real_or_null(TD_DEG_PER_RAD * td_unbalance_phase_lag_rad(p, d)));
}

static json_t *unb_point_json(const td_unbalance_point *p)
{
    td_unbalance_ellipse e;
    td_unbalance_ellipse_of(p, &e);
    return json_pack("{s:o, s:o, s:o, s:o, s:o, s:o, s:s}", "speed_rpm",
                     td_json_real_or_null(td_rad_s_to_rpm(p->speed_rad_s)), "y", unb_direction_json(p, 0),
                     "z", unb_direction_json(p, 1), "major_semi_axis_m", td_json_real_or_null(e.major_m),
                     "minor_semi_axis_m", td_json_real_or_null(e.minor_m), "major_angle_deg",
                     td_json_real_or_null(TD_DEG_PER_RAD * e.major_angle_rad), "whirl",
                     whirl_word(&e));
}

/* The deflected shape at a peak: the orbit's major semi-axis at every
 * rotor node, and where it is largest. */
static void unb_shape_json(json_t *o, const td_unbalance_result *r, const td_unbalance_point *pts)
{
    json_t *shape = json_array();
    size_t best = 0;
    double best_m = -1.0;
    for (size_t j = 0; j < r->nnodes; j++) {
        td_unbalance_ellipse e;
        td_unbalance_ellipse_of(&pts[j], &e);
        if (e.major_m > best_m) {
            best_m = e.major_m;
            best = j;
        }
        json_array_append_new(shape, json_pack("{s:o, s:o, s:o}", "rotor",
                                               td_json_string_lossy(r->nodes[j].rotor), "x_m",
                                               td_json_real_or_null(r->nodes[j].x_m), "major_semi_axis_m",
                                               td_json_real_or_null(e.major_m)));
    }
    if (r->nnodes > 0)
        json_object_set_new(o, "largest_deflection",
                            json_pack("{s:o, s:o, s:o}", "rotor",
                                      td_json_string_lossy(r->nodes[best].rotor), "x_m",
                                      td_json_real_or_null(r->nodes[best].x_m), "major_semi_axis_m",
                                      td_json_real_or_null(best_m)));
    json_object_set_new(o, "deflected_shape", shape);
}

static json_t *unb_peak_json(const td_unbalance_peak *k)
{
    json_t *o = json_object();
    json_object_set_new(o, "speed_rpm", td_json_real_or_null(td_rad_s_to_rpm(k->speed_rad_s)));
    json_object_set_new(o, "amplitude_m", td_json_real_or_null(k->amplitude_m));
    json_object_set_new(o, "phase_deg", td_json_real_or_null(TD_DEG_PER_RAD * k->phase_lag_rad));
    json_object_set_new(o, "half_power_low_rpm",
                        td_json_real_or_null(td_rad_s_to_rpm(k->half_power_lo_rad_s)));
    json_object_set_new(o, "half_power_high_rpm",
                        td_json_real_or_null(td_rad_s_to_rpm(k->half_power_hi_rad_s)));
    json_object_set_new(o, "amplification_factor", td_json_real_or_null(k->amplification_factor));
    json_object_set_new(o, "separation_margin_pct",
                        td_json_real_or_null(k->margin.separation_margin_pct));
    json_object_set_new(o, "required_margin_pct", td_json_real_or_null(k->margin.required_margin_pct));
    json_object_set_new(o, "meets_api", k->margin.meets < 0 ? json_null()
                                                           : json_boolean(k->margin.meets));
    json_object_set_new(o, "side", json_string(api_side_word(k->margin.side)));
    json_object_set_new(o, "ellipse", unb_point_json(&k->at));
    return o;
}

td_status td_simout_write_unbalance_json(const td_unbalance_result *r, const char *path,
                                         td_error *err)
{
    json_t *lines = json_array();
    for (size_t i = 0; i < r->nlines; i++)
        json_array_append_new(
            lines, json_pack("{s:o, s:o, s:o, s:o}", "rotor", td_json_string_lossy(r->lines[i].rotor),
                             "position_m", td_json_real_or_null(r->lines[i].position_m), "kg_m",
                             td_json_real_or_null(r->lines[i].magnitude_kg_m), "phase_deg",
                             td_json_real_or_null(TD_DEG_PER_RAD * r->lines[i].phase_rad)));
    json_t *probes = json_array();
    for (size_t p = 0; p < r->nprobes; p++) {
        const td_unbalance_probe_result *pr = &r->probes[p];
        json_t *resp = json_array();
        for (size_t s = 0; s < r->nspeeds; s++)
            json_array_append_new(resp, unb_point_json(&pr->points[s]));
        json_t *peaks = json_array();
        for (size_t k = 0; k < pr->npeaks; k++) {
            json_t *jk = unb_peak_json(&pr->peaks[k]);
            if (pr->shapes != NULL)
                unb_shape_json(jk, r, pr->shapes + k * r->nnodes);
            json_array_append_new(peaks, jk);
        }
        json_array_append_new(
            probes,
            json_pack("{s:o, s:o, s:s, s:s, s:o, s:o, s:o}", "name", td_json_string_lossy(pr->name), "at",
                      td_json_string_lossy(pr->at), "site", pr->site, "direction",
                      pr->direction == 0 ? "y" : "z", "at_running_speed",
                      pr->has_running ? unb_point_json(&pr->at_running) : json_null(),
                      "response", resp, "peaks", peaks));
    }
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag simulate --unbalance-response"));
    json_object_set_new(doc, "machine", td_json_string_lossy(r->machine_name));
    json_object_set_new(doc, "machine_path", td_json_string_lossy(r->machine_path));
    json_object_set_new(doc, "running_speed_rpm", td_json_real_or_null(td_rad_s_to_rpm(r->running_rad_s)));
    json_object_set_new(doc, "min_operating_speed_rpm",
                        td_json_real_or_null(td_rad_s_to_rpm(r->min_operating_rad_s)));
    json_object_set_new(doc, "max_continuous_speed_rpm",
                        td_json_real_or_null(td_rad_s_to_rpm(r->max_operating_rad_s)));
    json_object_set_new(doc, "speeds",
                        json_integer((json_int_t)r->nspeeds));
    json_object_set_new(doc, "n_dof", json_integer((json_int_t)r->n_dof));
    json_object_set_new(doc, "solves", json_integer((json_int_t)r->solves));
    json_object_set_new(doc, "bearings_relinearised_per_speed",
                        json_boolean(r->per_speed_model));
    json_object_set_new(doc, "amplitude", json_string("zero to peak"));
    json_object_set_new(doc, "phase",
                        json_string("lag in degrees of rotation from the rotor's angle "
                                    "reference (unbalance phase 0, on +y at t = 0) to the "
                                    "positive peak of the reading, 0..360"));
    json_object_set_new(doc, "margins",
                        json_string("API 617 7th ed. ch. 1 2.6.2.10 / API 684: AF by the "
                                    "half-power method; SM required 0 for AF < 2.5, else "
                                    "min(16, 17 (1 - 1/(AF - 1.5))) below and min(26, 10 + "
                                    "17 (1 - 1/(AF - 1.5))) above the operating speed"));
    json_object_set_new(doc, "unbalance", lines);
    json_object_set_new(doc, "probes", probes);
    td_status st = td_json_dump_doc(doc, path, SIMOUT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}
