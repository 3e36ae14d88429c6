/* The JSON document of a diagnose run.  jansson is used only here. */
#include "turbodiag/report.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <string.h>

#include "turbodiag/fit.h"
#include "turbodiag/ofile.h"
#include "turbodiag/units.h"
#include "core/json.h"

/* Seventeen significant digits would round-trip doubles exactly, but the
 * levels are estimates good to a few digits; ten keep files readable. */
#define REPORT_REAL_DIGITS 10

/* One order line with its noise floor: snr_db = 20 log10(rms / floor). */
static json_t *order_json(const char *name, double freq_hz, double rms, double floor_rms,
                          bool at_floor, double margin_db)
{
    json_t *j = json_pack("{s:s, s:f, s:o}", "order", name, "freq_hz", freq_hz, "rms_m_s2",
                          td_json_real_or_null(rms));
    bool known = isfinite(rms) && floor_rms > 0.0;
    json_object_set_new(j, "floor_rms_m_s2", known ? json_real(floor_rms) : json_null());
    json_object_set_new(j, "snr_db", known ? td_json_real_or_null(20.0 * log10(rms / floor_rms))
                                           : json_null());
    json_object_set_new(j, "margin_db", td_json_real_or_null(margin_db));
    json_object_set_new(j, "present", isfinite(rms) ? json_boolean(!at_floor) : json_null());
    return j;
}

static json_t *analysis_json(const td_analysis_result *r)
{
    json_t *rec = json_object();
    json_object_set_new(rec, "path", td_json_string_lossy(r->path));
    json_object_set_new(rec, "format", td_json_string_lossy(r->format));
    json_object_set_new(rec, "sample_rate_hz", json_real(r->sample_rate_hz));
    json_object_set_new(rec, "samples", json_integer((json_int_t)r->samples));
    json_object_set_new(rec, "duration_s", json_real(r->duration_s));
    json_object_set_new(rec, "channel", json_integer(r->channel));
    /* What the values are and where their unit came from (option, CSV
     * header, default); a velocity or displacement was differentiated to
     * acceleration in the frequency domain for every m_s2 level. */
    json_object_set_new(rec, "quantity", json_string(td_io_quantity_name(r->quantity)));
    json_object_set_new(rec, "unit_source",
                        json_string(r->unit_source[0] ? r->unit_source : "default"));
    /* When the recording began, as the file says (BEXT, LIST, CSV time). */
    if (r->have_start_time) {
        char when[64];
        td_report_utc_text(r->start_unix_s, when, sizeof when);
        json_object_set_new(rec, "start_time_utc", json_string(when));
        json_object_set_new(rec, "start_time_source", json_string(r->start_time_source));
    }
    json_object_set_new(rec, "rms_native_si", td_json_real_or_null(r->native_rms_si));
    json_object_set_new(rec, "channels", json_integer(r->channels));
    if (r->column[0] != '\0')
        json_object_set_new(rec, "column", td_json_string_lossy(r->column));

    json_t *spec = json_pack("{s:s, s:I, s:f, s:I, s:f, s:I}", "window",
                             td_spectrum_window_name(r->window), "segment_samples",
                             (json_int_t)r->segment_samples, "resolution_hz", r->resolution_hz,
                             "averages", (json_int_t)r->averages, "overlap", r->overlap,
                             "samples_used", (json_int_t)r->samples_used);

    json_t *bands = json_array();
    for (size_t i = 0; i < r->nbands; i++) {
        const td_analysis_band_level *b = &r->bands[i];
        bool avail = isfinite(b->rms_m_s2);
        json_t *bo = json_pack("{s:s, s:f, s:f, s:o}", "name", b->name, "lo_hz", b->lo_hz,
                               "hi_hz", b->hi_hz, "rms_m_s2", td_json_real_or_null(b->rms_m_s2));
        json_object_set_new(bo, "unit",
                            json_string(b->unit == TD_BAND_HZ ? "hz"
                                        : b->unit == TD_BAND_ORDERS ? "orders" : "mesh_auto"));
        if (b->unit != TD_BAND_HZ) {
            json_object_set_new(bo, "lo_order", td_json_real_or_null(b->lo_order));
            json_object_set_new(bo, "hi_order", td_json_real_or_null(b->hi_order));
        }
        json_object_set_new(bo, "floor_rms_m_s2", td_json_real_or_null(b->floor_rms_m_s2));
        json_object_set_new(bo, "snr_db", td_json_real_or_null(b->snr_db));
        json_object_set_new(bo, "margin_db", td_json_real_or_null(b->margin_db));
        json_object_set_new(bo, "present", avail ? json_boolean(b->present) : json_null());
        json_object_set_new(bo, "line_freq_hz", td_json_real_or_null(b->line_freq_hz));
        json_object_set_new(bo, "line_rms_m_s2", td_json_real_or_null(b->line_rms_m_s2));
        json_object_set_new(bo, "line_snr_db", td_json_real_or_null(b->line_snr_db));
        json_object_set_new(bo, "line_margin_db", td_json_real_or_null(b->line_margin_db));
        json_array_append_new(bands, bo);
    }

    json_t *peaks = json_array();
    for (size_t i = 0; i < r->npeaks; i++) {
        const td_analysis_peak *p = &r->peaks[i];
        json_array_append_new(peaks, json_pack("{s:f, s:f, s:o}", "freq_hz", p->freq_hz,
                                               "rms_m_s2", p->rms_m_s2, "order",
                                               p->order[0] ? json_string(p->order) : json_null()));
    }

    const td_rules_orders *o = &r->features.orders;
    json_t *orders = json_array();
    for (size_t k = 0; k < o->nharmonics; k++) {
        char name[16];
        snprintf(name, sizeof name, "%zuX", k + 1);
        json_array_append_new(orders, order_json(name, (double)(k + 1) * o->shaft_hz,
                                                 o->harmonic_rms_m_s2[k],
                                                 o->harmonic_floor_m_s2[k],
                                                 o->harmonic_at_floor[k], o->line_margin_db));
    }
    for (size_t k = 0; k < o->nhalf; k++) {
        char name[16];
        snprintf(name, sizeof name, "%zu.5X", k);
        json_array_append_new(orders, order_json(name, ((double)k + 0.5) * o->shaft_hz,
                                                 o->half_rms_m_s2[k], o->half_floor_m_s2[k],
                                                 o->half_at_floor[k], o->line_margin_db));
    }
    for (int d = -1; d <= 1; d++) {
        char name[16];
        long ord = (long)o->mesh_teeth + d;
        snprintf(name, sizeof name, "%ldX", ord);
        json_array_append_new(orders, order_json(name, (double)ord * o->shaft_hz,
                                                 o->mesh_available ? o->mesh_rms_m_s2[d + 1] : NAN,
                                                 o->mesh_floor_m_s2[d + 1],
                                                 o->mesh_at_floor[d + 1], o->line_margin_db));
    }

    /* The speed used and where it came from ("option", "machine",
     * "metadata", "tach"; "none": no orders). */
    json_t *shaft = json_pack("{s:o, s:o, s:b, s:o, s:s}", "nominal_hz",
                              r->speed_known ? json_real(r->shaft_hz_nominal) : json_null(), "hz",
                              r->speed_known ? json_real(r->shaft_hz) : json_null(), "measured",
                              r->shaft_measured, "speed_rpm",
                              r->speed_known ? json_real(60.0 * r->shaft_hz) : json_null(),
                              "speed_source", r->speed_source[0] ? r->speed_source : "none");
    if (r->tach_speed_hz > 0.0) {
        json_object_set_new(shaft, "tach_speed_rpm", json_real(60.0 * r->tach_speed_hz));
        json_object_set_new(shaft, "tach_min_rev_speed_rpm",
                            json_real(60.0 * r->tach_speed_min_hz));
        json_object_set_new(shaft, "tach_max_rev_speed_rpm",
                            json_real(60.0 * r->tach_speed_max_hz));
        json_object_set_new(shaft, "tach_revolutions",
                            json_integer((json_int_t)r->tach_revolutions));
    }

    json_t *warnings = json_array();
    for (size_t i = 0; i < r->nwarnings; i++)
        json_array_append_new(warnings, td_json_string_lossy(r->warnings[i]));

    json_t *doc = json_pack("{s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o}", "recording",
                     rec, "spectrum", spec, "mean_m_s2", json_real(r->mean_m_s2),
                     "overall_rms_m_s2", json_real(r->overall_rms_m_s2), "peak_abs_m_s2",
                     td_json_real_or_null(r->peak_abs_m_s2), "velocity_rms_m_s",
                     td_json_real_or_null(r->velocity_rms_m_s), "shaft", shaft, "bands", bands, "orders",
                     orders, "peaks", peaks, "clipped_samples",
                     json_integer((json_int_t)r->clipped_samples), "warnings", warnings);
    return doc;
}

/* A change against the baseline: change_db only when compared, the new
 * content's level above the floor when new, and the state always. */
static json_t *change_json(const char *key, const td_rules_change *c)
{
    return json_pack("{s:s, s:o, s:s, s:o}", key, c->name, "change_db",
                     c->available ? td_json_real_or_null(c->change_db) : json_null(), "state",
                     td_rules_state_name(c->state), "new_content_db",
                     c->state == TD_RULES_NEW ? td_json_real_or_null(c->new_content_db) : json_null());
}

static json_t *rules_json(const td_rules_result *res)
{
    json_t *changes = json_object();
    json_t *bands = json_array();
    for (size_t i = 0; i < res->nbands; i++)
        json_array_append_new(bands, change_json("name", &res->bands[i]));
    json_t *orders = json_array();
    for (size_t i = 0; i < res->norders; i++)
        json_array_append_new(orders, change_json("order", &res->orders[i]));
    json_object_set_new(changes, "bands", bands);
    json_object_set_new(changes, "orders", orders);

    json_t *flags = json_array();
    for (int f = 0; f < TD_RULES_FAULT_COUNT; f++) {
        const td_rules_flag *fl = &res->flags[f];
        if (!fl->applies)
            continue;
        json_t *ev = json_object();
        for (size_t e = 0; e < fl->nevidence; e++) {
            char key[TD_RULES_NAME_MAX + 16];
            snprintf(key, sizeof key, "%s%s%s", fl->evidence[e].name,
                     fl->evidence[e].unit[0] ? "_" : "", fl->evidence[e].unit);
            json_object_set_new(ev, key, td_json_real_or_null(fl->evidence[e].value));
        }
        json_array_append_new(
            flags, json_pack("{s:s, s:s, s:b, s:o, s:s}", "fault",
                             td_rules_fault_name(fl->fault), "level",
                             fl->evaluated ? td_rules_level_name(fl->level) : "not_evaluated",
                             "evaluated", fl->evaluated, "evidence", ev, "explanation",
                             fl->explanation));
    }
    /* The overall verdict, and when it is unknown, why: the reasons of the
     * rules that could not be evaluated are in their explanations. */
    td_rules_level overall = td_rules_overall(res);
    return json_pack("{s:b, s:s, s:o, s:o}", "baseline", res->have_baseline, "verdict",
                     td_rules_level_name(overall), "changes", changes, "flags", flags);
}

static json_t *baseline_result_json(const td_baseline_result *r)
{
    json_t *arr = json_array();
    for (size_t i = 0; i < r->nchecks; i++) {
        const td_baseline_check *c = &r->checks[i];
        json_t *o = json_object();
        json_object_set_new(o, "name", td_json_string_lossy(c->name));
        json_object_set_new(o, "kind", json_string(td_baseline_kind_name(c->kind)));
        json_object_set_new(o, "state", json_string(td_rules_state_name(c->state)));
        json_object_set_new(o, "level", json_string(td_rules_level_name(c->level)));
        json_object_set_new(o, "statistical", json_boolean(c->statistical));
        json_object_set_new(o, "level_db_re_1_m_s2", td_json_real_or_null(c->level_db));
        json_object_set_new(o, "mean_db_re_1_m_s2", td_json_real_or_null(c->mean_db));
        json_object_set_new(o, "std_db", td_json_real_or_null(c->std_db));
        json_object_set_new(o, "n", json_integer((json_int_t)c->n));
        json_object_set_new(o, "rise_db", td_json_real_or_null(c->rise_db));
        json_object_set_new(o, "z_sigma", td_json_real_or_null(c->z));
        json_object_set_new(o, "watch_limit_db_re_1_m_s2", td_json_real_or_null(c->limit_db));
        json_array_append_new(arr, o);
    }
    json_t *doc = json_object();
    json_object_set_new(doc, "runs", json_integer((json_int_t)r->runs));
    json_object_set_new(doc, "k_sigma", td_json_real_or_null(r->k_sigma));
    json_object_set_new(doc, "verdict", json_string(td_rules_level_name(r->worst)));
    json_object_set_new(doc, "features", arr);
    return doc;
}

/* The diagnose document.  With full_baseline the baseline's whole analysis
 * is included; JSON lines (scan) name its path only, to stay one line of
 * reasonable length. */
static json_t *report_doc(const td_report *rep, bool full_baseline)
{
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose"));
    if (rep->machine_name != NULL && rep->machine_name[0])
        json_object_set_new(doc, "machine", td_json_string_lossy(rep->machine_name));
    if (rep->sensor_name != NULL && rep->sensor_name[0])
        json_object_set_new(doc, "sensor", td_json_string_lossy(rep->sensor_name));
    if (rep->calibration != NULL) {
        const td_report_calibration *c = rep->calibration;
        json_t *cal = json_pack("{s:s, s:f, s:f}", "units", c->units, "scale", c->scale,
                                rep->current && rep->current->quantity == TD_QUANTITY_VELOCITY
                                    ? "scale_to_m_s"
                                    : rep->current && rep->current->quantity ==
                                                          TD_QUANTITY_DISPLACEMENT
                                          ? "scale_to_m"
                                          : "scale_to_m_s2",
                                c->scale_to_si);
        if (c->sensitivity_mv_per_g > 0.0) {
            json_object_set_new(cal, "sensitivity_mv_per_g", json_real(c->sensitivity_mv_per_g));
            json_object_set_new(cal, "full_scale_v", json_real(c->full_scale_v));
        }
        json_object_set_new(doc, "calibration", cal);
    }
    json_object_update_new(doc, analysis_json(rep->current));
    /* The unit the recording's values had after scaling, as the user named
     * it; every level in the document is in SI (m/s^2) whatever it was. */
    if (rep->calibration != NULL)
        json_object_set_new(json_object_get(doc, "recording"), "units",
                            json_string(rep->calibration->units));
    if (rep->baseline != NULL) {
        if (full_baseline)
            json_object_set_new(doc, "baseline", analysis_json(rep->baseline));
        else
            json_object_set_new(doc, "baseline_path", td_json_string_lossy(rep->baseline->path));
    }
    if (rep->rules != NULL)
        json_object_set_new(doc, "diagnosis", rules_json(rep->rules));
    if (rep->velocity_zone != NULL) {
        const td_severity_result *z = rep->velocity_zone;
        json_object_set_new(
            doc, "severity",
            json_pack("{s:{s:f, s:f, s:f, s:f, s:s, s:s}}", "housing_velocity",
                      "velocity_rms_mm_s", 1e3 * z->value, "ab_mm_s", 1e3 * z->ab, "bc_mm_s",
                      1e3 * z->bc, "cd_mm_s", 1e3 * z->cd, "zone", td_severity_zone_name(z->zone),
                      "meaning", td_severity_zone_meaning(z->zone)));
    }
    else if (td_report_unit_unknown(rep))
        json_object_set_new(doc, "severity",
                            json_pack("{s:n, s:s}", "housing_velocity", "note",
                                      "unit unknown: no ISO zone (give --units)"));
    if (rep->baseline_stats != NULL) {
        json_t *sb = baseline_result_json(rep->baseline_stats);
        /* The worse of the fault rules (fixed steps against the mean) and
         * the statistical alarms; unknown only when both are. */
        td_rules_level a = rep->rules != NULL ? td_rules_overall(rep->rules) : TD_RULES_UNKNOWN;
        td_rules_level b = rep->baseline_stats->worst;
        td_rules_level w = a == TD_RULES_UNKNOWN ? b : b == TD_RULES_UNKNOWN ? a : a > b ? a : b;
        json_object_set_new(sb, "combined_verdict", json_string(td_rules_level_name(w)));
        json_object_set_new(doc, "statistical_baseline", sb);
    }
    return doc;
}

const char *td_report_time_source_name(const char *source)
{
    static const char *const names[][2] = {{"option", "--recorded-at"},
                                           {"name", "file name"},
                                           {"bext", "BEXT chunk"},
                                           {"list", "LIST/INFO date"},
                                           {"csv", "CSV time column"},
                                           {"mtime", "file modification time"}};
    if (source == NULL || source[0] == '\0')
        return "not recorded";
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(source, names[i][0]) == 0)
            return names[i][1];
    return source;
}

int td_report_unit_unknown(const td_report *rep)
{
    return rep->current != NULL && !td_analysis_unit_stated(rep->current);
}

td_status td_report_write_json(const td_report *rep, const char *path, td_error *err)
{
    json_t *doc = report_doc(rep, true);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- diagnose positions / orbit ------------------------------------------ */


static json_t *evidence_json(const td_rules_evidence *ev, size_t n)
{
    json_t *o = json_object();
    for (size_t e = 0; e < n; e++) {
        char key[TD_RULES_NAME_MAX + 16];
        snprintf(key, sizeof key, "%s%s%s", ev[e].name, ev[e].unit[0] ? "_" : "", ev[e].unit);
        json_object_set_new(o, key, td_json_real_or_null(ev[e].value));
    }
    return o;
}

td_status td_report_write_positions_json(const char *source_path, const td_positions *data,
                                         const td_positions_config *cfg,
                                         const td_positions_result *res, const char *path,
                                         td_error *err)
{
    json_t *bearings = json_array();
    for (size_t i = 0; i < res->nbearings; i++) {
        const td_positions_bearing *b = &res->bearings[i];
        json_t *jb = json_object();
        json_object_set_new(jb, "name", td_json_string_lossy(b->name));
        json_object_set_new(jb, "readings", json_integer((json_int_t)b->nused));
        json_object_set_new(jb, "baseline_t_s", td_json_real_or_null(b->t0_s));
        json_object_set_new(jb, "latest_t_s", td_json_real_or_null(b->t1_s));
        json_object_set_new(jb, "baseline_x_um", td_json_real_or_null(TD_UM_PER_M * b->x0_m));
        json_object_set_new(jb, "baseline_y_um", td_json_real_or_null(TD_UM_PER_M * b->y0_m));
        json_object_set_new(jb, "latest_x_um", td_json_real_or_null(TD_UM_PER_M * b->x1_m));
        json_object_set_new(jb, "latest_y_um", td_json_real_or_null(TD_UM_PER_M * b->y1_m));
        json_object_set_new(jb, "change_x_um", td_json_real_or_null(TD_UM_PER_M * b->dx_m));
        json_object_set_new(jb, "change_y_um", td_json_real_or_null(TD_UM_PER_M * b->dy_m));
        json_object_set_new(jb, "change_um", td_json_real_or_null(TD_UM_PER_M * b->moved_m));
        json_object_set_new(jb, "residual_x_um", td_json_real_or_null(TD_UM_PER_M * b->res_dx_m));
        json_object_set_new(jb, "residual_y_um", td_json_real_or_null(TD_UM_PER_M * b->res_dy_m));
        json_object_set_new(jb, "residual_um", td_json_real_or_null(TD_UM_PER_M * b->res_m));
        double per_month = TD_UM_PER_M * TD_POSITIONS_MONTH_S;
        json_object_set_new(jb, "drift_x_um_per_month",
                            b->have_drift ? td_json_real_or_null(per_month * b->drift_x_m_s) : json_null());
        json_object_set_new(jb, "drift_y_um_per_month",
                            b->have_drift ? td_json_real_or_null(per_month * b->drift_y_m_s) : json_null());
        json_object_set_new(jb, "drift_um_per_month",
                            b->have_drift ? td_json_real_or_null(per_month * b->drift_m_s) : json_null());
        json_object_set_new(jb, "eccentricity_of_clearance", td_json_real_or_null(b->eccentricity));
        if (b->beyond_clearance)
            json_object_set_new(jb, "beyond_clearance", json_true());
        json_array_append_new(bearings, jb);
    }
    json_t *flags = json_array();
    for (size_t i = 0; i < res->nflags; i++) {
        const td_positions_flag *f = &res->flags[i];
        json_array_append_new(flags, json_pack("{s:o, s:s, s:o, s:o}", "fault",
                                               td_json_string_lossy(f->what), "level",
                                               td_rules_level_name(f->level), "evidence",
                                               evidence_json(f->evidence, f->nevidence),
                                               "explanation", td_json_string_lossy(f->explanation)));
    }
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose positions"));
    json_object_set_new(doc, "source", json_pack("{s:o, s:I, s:I, s:b}", "path",
                                                 td_json_string_lossy(source_path), "bearings",
                                                 (json_int_t)data->nbearings, "readings",
                                                 (json_int_t)data->nreadings, "dates",
                                                 data->time_is_date));
    json_object_set_new(doc, "clearance_um", td_json_real_or_null(TD_UM_PER_M * cfg->clearance_m));
    json_object_set_new(doc, "bearings", bearings);
    json_object_set_new(doc, "common_mode",
                        json_pack("{s:o, s:o, s:o}", "x_um", td_json_real_or_null(TD_UM_PER_M * res->common_dx_m),
                                  "y_um", td_json_real_or_null(TD_UM_PER_M * res->common_dy_m), "um",
                                  td_json_real_or_null(TD_UM_PER_M * res->common_m)));
    if (res->have_coupling) {
        json_object_set_new(
            doc, "coupling",
            json_pack("{s:o, s:o, s:o, s:o, s:o, s:o, s:o}", "bearing_a",
                      td_json_string_lossy(res->bearings[res->coupling_a].name), "bearing_b",
                      td_json_string_lossy(res->bearings[res->coupling_b].name), "differential_x_um",
                      td_json_real_or_null(TD_UM_PER_M * res->coupling_dx_m), "differential_y_um",
                      td_json_real_or_null(TD_UM_PER_M * res->coupling_dy_m), "differential_um",
                      td_json_real_or_null(TD_UM_PER_M * res->coupling_m), "fraction_of_clearance",
                      td_json_real_or_null(res->coupling_fraction), "drift_um_per_month",
                      td_json_real_or_null(TD_UM_PER_M * TD_POSITIONS_MONTH_S * res->coupling_drift_m_s)));
    }
    json_object_set_new(doc, "flags", flags);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

td_status td_report_write_orbit_json(const td_report_orbit *o, const char *path, td_error *err)
{
    const td_orbit_result *r = o->res;
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose orbit"));
    json_object_set_new(doc, "recording",
                        json_pack("{s:o, s:o, s:o, s:I}", "path", td_json_string_lossy(o->source_path),
                                  "channels", td_json_string_lossy(o->channels), "sample_rate_hz",
                                  td_json_real_or_null(o->sample_rate_hz), "samples",
                                  (json_int_t)o->samples));
    json_object_set_new(doc, "probes",
                        json_pack("{s:o, s:o, s:s}", "x_angle_deg",
                                  td_json_real_or_null(o->cfg->probe_x_angle_rad * TD_DEG_PER_RAD),
                                  "y_angle_deg",
                                  td_json_real_or_null(o->cfg->probe_y_angle_rad * TD_DEG_PER_RAD),
                                  "rotation", o->cfg->rotation_ccw ? "ccw" : "cw"));
    json_object_set_new(doc, "mean_h_um", td_json_real_or_null(TD_UM_PER_M * r->mean_h_m));
    json_object_set_new(doc, "mean_v_um", td_json_real_or_null(TD_UM_PER_M * r->mean_v_m));
    json_object_set_new(doc, "s_max_um", td_json_real_or_null(TD_UM_PER_M * r->s_max_m));
    json_object_set_new(doc, "s_pp_um", td_json_real_or_null(TD_UM_PER_M * r->s_pp_m));
    json_object_set_new(doc, "s_pp_direction_deg",
                        td_json_real_or_null(r->s_pp_direction_rad * TD_DEG_PER_RAD));
    if (o->shaft_hz > 0.0)
        json_object_set_new(doc, "shaft_hz", td_json_real_or_null(o->shaft_hz));
    if (r->have_ellipse) {
        const td_orbit_ellipse *e = &r->x1;
        json_object_set_new(
            doc, "ellipse_1x",
            json_pack("{s:o, s:o, s:o, s:s, s:o, s:o}", "semi_major_um",
                      td_json_real_or_null(TD_UM_PER_M * e->semi_major_m), "semi_minor_um",
                      td_json_real_or_null(TD_UM_PER_M * e->semi_minor_m), "inclination_deg",
                      td_json_real_or_null(e->inclination_rad * TD_DEG_PER_RAD),
                      "precession", td_orbit_precession_name(e->precession), "forward_um",
                      td_json_real_or_null(TD_UM_PER_M * e->forward_m), "backward_um",
                      td_json_real_or_null(TD_UM_PER_M * e->backward_m)));
    }
    if (o->zone != NULL)
        json_object_set_new(
            doc, "severity",
            json_pack("{s:o, s:o, s:o, s:o, s:s, s:s}", "s_pp_um",
                      td_json_real_or_null(TD_UM_PER_M * o->zone->value), "ab_um",
                      td_json_real_or_null(TD_UM_PER_M * o->zone->ab), "bc_um",
                      td_json_real_or_null(TD_UM_PER_M * o->zone->bc), "cd_um",
                      td_json_real_or_null(TD_UM_PER_M * o->zone->cd), "zone",
                      td_severity_zone_name(o->zone->zone), "meaning",
                      td_severity_zone_meaning(o->zone->zone)));
    json_t *h = json_array(), *v = json_array();
    for (size_t i = 0; i < r->nplot; i++) {
        json_array_append_new(h, td_json_real_or_null(TD_UM_PER_M * r->plot_h_m[i]));
        json_array_append_new(v, td_json_real_or_null(TD_UM_PER_M * r->plot_v_m[i]));
    }
    json_object_set_new(doc, "points", json_pack("{s:o, s:o}", "h_um", h, "v_um", v));
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- issue 6: comparison, scan lines, trend (appended) ------------------ */

/* The document of td_report_write_json() as a jansson value. */
/* One compact line (JSON Lines) to a stream. */
static td_status dump_line(json_t *doc, FILE *out, td_error *err)
{
    size_t flags = JSON_COMPACT | JSON_REAL_PRECISION(REPORT_REAL_DIGITS) | JSON_ENSURE_ASCII;
    td_status st = TD_OK;
    if (doc == NULL)
        return td_error_set(err, TD_EINTERNAL, "JSON line could not be built");
    if (json_dumpf(doc, out, flags) != 0 || fputc('\n', out) == EOF)
        st = td_error_set(err, TD_EIO, "JSON line: write failed");
    json_decref(doc);
    return st;
}

td_status td_report_write_json_line(const td_report *rep, const char *verdict, FILE *out,
                                    td_error *err)
{
    json_t *doc = report_doc(rep, false);
    json_object_set_new(doc, "status", json_string("ok"));
    json_object_set_new(doc, "verdict", json_string(verdict));
    return dump_line(doc, out, err);
}

td_status td_report_write_json_error_line(const char *recording_path, const td_error *failure,
                                          FILE *out, td_error *err)
{
    json_t *doc = json_pack("{s:s, s:o, s:s, s:s, s:i, s:s}", "tool", "turbodiag diagnose",
                            "recording", json_pack("{s:o}", "path", td_json_string_lossy(recording_path)),
                            "status", "error", "error_code", td_error_str(failure->code),
                            "exit_status", td_error_exit_code(failure->code), "error",
                            failure->msg);
    if (doc == NULL) /* a message that is not UTF-8 */
        doc = json_pack("{s:s, s:o, s:s, s:i}", "tool", "turbodiag diagnose", "recording",
                        json_pack("{s:o}", "path", td_json_string_lossy(recording_path)), "status",
                        "error", "exit_status", td_error_exit_code(failure->code));
    return dump_line(doc, out, err);
}

td_status td_report_write_compare_json(const td_compare_result *c, const char *path_a,
                                       const char *path_b, const char *path, td_error *err)
{
    json_t *bands = json_array();
    for (size_t i = 0; i < c->nbands; i++) {
        const td_compare_band *b = &c->bands[i];
        json_array_append_new(
            bands, json_pack("{s:s, s:f, s:f, s:o, s:o, s:o}", "name", b->name, "lo_hz", b->lo_hz,
                             "hi_hz", b->hi_hz, "rms_a_m_s2", td_json_real_or_null(b->rms_a_m_s2),
                             "rms_b_m_s2", td_json_real_or_null(b->rms_b_m_s2), "diff_db",
                             td_json_real_or_null(b->diff_db)));
    }
    json_t *lines = json_array();
    for (size_t i = 0; i < c->nlines; i++) {
        const td_compare_line *l = &c->lines[i];
        json_array_append_new(
            lines, json_pack("{s:b, s:o, s:o, s:o, s:o, s:o, s:o, s:o}", "matched",
                             l->in_a && l->in_b, "freq_a_hz", td_json_real_or_null(l->freq_a_hz),
                             "freq_b_hz", td_json_real_or_null(l->freq_b_hz), "rms_a_m_s2",
                             td_json_real_or_null(l->rms_a_m_s2), "rms_b_m_s2",
                             td_json_real_or_null(l->rms_b_m_s2), "dfreq_hz", td_json_real_or_null(l->dfreq_hz),
                             "diff_db", td_json_real_or_null(l->diff_db), "order",
                             l->order[0] ? json_string(l->order) : json_null()));
    }
    json_t *doc = json_pack(
        "{s:s, s:o, s:o, s:{s:f, s:I, s:f}, s:{s:f, s:f, s:o, s:I}, s:o, s:{s:f, s:f, s:I, s:o}}",
        "tool", "turbodiag diagnose compare", "a_path", td_json_string_lossy(path_a), "b_path",
        td_json_string_lossy(path_b), "grid", "df_hz", c->df_hz, "bins", (json_int_t)c->bins,
        "max_hz", (double)(c->bins - 1) * c->df_hz, "log_spectral_distance", "lo_hz",
        c->lsd_lo_hz, "hi_hz", c->lsd_hi_hz, "lsd_db", td_json_real_or_null(c->lsd_db), "cells",
        (json_int_t)c->lsd_cells, "bands", bands, "lines", "tol_bins", c->line_tol_bins,
        "tol_rel", c->line_tol_rel, "matched", (json_int_t)c->nmatched, "list", lines);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

td_status td_report_write_trend_json(const td_history_trend *t, const char *path, td_error *err)
{
    json_t *recs = json_array();
    for (size_t i = 0; i < t->nrecords; i++) {
        const td_history_record *r = &t->records[i];
        json_array_append_new(recs, json_pack("{s:o, s:o, s:o, s:f, s:o, s:s}", "path",
                                              td_json_string_lossy(r->path), "machine",
                                              td_json_string_lossy(r->machine), "sensor",
                                              td_json_string_lossy(r->sensor), "recorded_at_s",
                                              r->recorded_t_s, "time_source",
                                              r->time_source[0] ? json_string(r->time_source)
                                                                : json_null(),
                                              "verdict", r->verdict));
    }
    json_t *series = json_array();
    for (size_t i = 0; i < t->nseries; i++) {
        const td_history_series *s = &t->series[i];
        json_t *pts = json_array();
        for (size_t j = 0; j < s->n; j++) {
            /* Each level names its recording (an index into "recordings"). */
            json_t *pt = json_pack("{s:f, s:o}", "recorded_at_s", s->t_s[j], "rms_m_s2",
                                   td_json_real_or_null(s->rms_m_s2[j]));
            if (s->record != NULL && s->record[j] < t->nrecords)
                json_object_set_new(pt, "recording", json_integer((json_int_t)s->record[j]));
            json_array_append_new(pts, pt);
        }
        json_array_append_new(
            series, json_pack("{s:o, s:o, s:s, s:s, s:o, s:o, s:o}", "machine",
                              td_json_string_lossy(s->machine), "sensor", td_json_string_lossy(s->sensor), "name",
                              s->name, "kind", s->is_order ? "order" : "band", "change_db",
                              td_json_real_or_null(s->change_db), "drift_db_per_month",
                              s->have_drift ? td_json_real_or_null(s->drift_db_per_month) : json_null(),
                              "points", pts));
    }
    json_t *doc = json_pack("{s:s, s:o, s:o}", "tool", "turbodiag diagnose trend", "recordings",
                            recs, "series", series);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- diagnose bode ------------------------------------------------------ */

static json_t *bode_peak_json(const td_order_peak *pk)
{
    json_t *o = json_object();
    json_object_set_new(o, "speed_rpm", td_json_real_or_null(td_rad_s_to_rpm(pk->speed_rad_s)));
    json_object_set_new(o, "amplitude_1x", td_json_real_or_null(pk->amp));
    json_object_set_new(o, "phase_lag_deg", td_json_real_or_null(pk->phase_rad * TD_DEG_PER_RAD));
    json_object_set_new(o, "half_power_lo_rpm", td_json_real_or_null(td_rad_s_to_rpm(pk->lo_rad_s)));
    json_object_set_new(o, "half_power_hi_rpm", td_json_real_or_null(td_rad_s_to_rpm(pk->hi_rad_s)));
    json_object_set_new(o, "amplification_factor", td_json_real_or_null(pk->amplification_factor));
    json_object_set_new(o, "phase_lag_lo_deg", td_json_real_or_null(pk->phase_lo_rad * TD_DEG_PER_RAD));
    json_object_set_new(o, "phase_lag_hi_deg", td_json_real_or_null(pk->phase_hi_rad * TD_DEG_PER_RAD));
    json_object_set_new(o, "phase_change_deg", td_json_real_or_null(pk->phase_change_rad * TD_DEG_PER_RAD));
    json_object_set_new(o, "span_lo_rpm", td_json_real_or_null(td_rad_s_to_rpm(pk->span_lo_rad_s)));
    json_object_set_new(o, "span_hi_rpm", td_json_real_or_null(td_rad_s_to_rpm(pk->span_hi_rad_s)));
    return o;
}

td_status td_report_write_bode_json(const td_report_bode *b, const char *path, td_error *err)
{
    json_t *probes = json_array();
    for (size_t i = 0; i < b->nprobes; i++) {
        const td_report_bode_probe *p = &b->probes[i];
        json_t *pts = json_array();
        for (size_t k = 0; k < p->npoints; k++) {
            const td_order_point *q = &p->points[k];
            json_t *o = json_object();
            json_object_set_new(o, "t_s", td_json_real_or_null(q->t_s));
            json_object_set_new(o, "speed_rpm", td_json_real_or_null(td_rad_s_to_rpm(q->speed_rad_s)));
            json_object_set_new(o, "amplitude_1x", td_json_real_or_null(q->amp[0]));
            json_object_set_new(o, "phase_lag_1x_deg", td_json_real_or_null(q->phase_rad[0] * TD_DEG_PER_RAD));
            json_object_set_new(o, "amplitude_2x", td_json_real_or_null(q->amp[1]));
            json_object_set_new(o, "phase_lag_2x_deg", td_json_real_or_null(q->phase_rad[1] * TD_DEG_PER_RAD));
            json_array_append_new(pts, o);
        }
        json_t *peaks = json_array();
        for (size_t k = 0; k < p->npeaks; k++)
            json_array_append_new(peaks, bode_peak_json(&p->peaks[k]));
        json_t *jp = json_object();
        json_object_set_new(jp, "probe", td_json_string_lossy(p->name));
        json_object_set_new(jp, "unit", td_json_string_lossy(p->unit != NULL ? p->unit : ""));
        json_object_set_new(jp, "revolutions", json_integer((json_int_t)p->npoints));
        json_object_set_new(jp, "peaks", peaks);
        json_object_set_new(jp, "points", pts);
        json_array_append_new(probes, jp);
    }
    json_t *kp = json_object();
    json_object_set_new(kp, "channel", td_json_string_lossy(b->keyphasor));
    json_object_set_new(kp, "pulses_per_rev", json_integer(b->pulses_per_rev));
    json_object_set_new(kp, "pulses", json_integer((json_int_t)b->npulses));
    json_object_set_new(kp, "sample_rate_hz", td_json_real_or_null(b->sample_rate_hz));
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose bode"));
    json_object_set_new(doc, "method",
                        json_string("computed order tracking: shaft angle from the pulses, "
                                    "signal resampled to uniform angle, DFT per revolution"));
    json_object_set_new(doc, "samples_per_rev", json_integer(b->samples_per_rev));
    json_object_set_new(doc, "keyphasor", kp);
    json_t *range = json_object();
    json_object_set_new(range, "lo_rpm", td_json_real_or_null(td_rad_s_to_rpm(b->speed_lo_rad_s)));
    json_object_set_new(range, "hi_rpm", td_json_real_or_null(td_rad_s_to_rpm(b->speed_hi_rad_s)));
    json_object_set_new(range, "min_span_fraction", json_real(TD_ORDER_MIN_SWEEP_FRACTION));
    json_object_set_new(range, "swept", json_boolean(b->swept));
    json_object_set_new(doc, "speed_range", range);
    if (!b->swept)
        json_object_set_new(doc, "note", json_string("steady speed: no run-up"));
    json_object_set_new(doc, "probes", probes);
    if (b->predicted != NULL) {
        const td_unbalance_result *u = b->predicted;
        json_t *pp = json_array();
        for (size_t i = 0; i < u->nprobes; i++) {
            json_t *pk = json_array();
            for (size_t k = 0; k < u->probes[i].npeaks; k++) {
                const td_unbalance_peak *q = &u->probes[i].peaks[k];
                json_array_append_new(
                    pk, json_pack("{s:o, s:o, s:o, s:o}", "speed_rpm",
                                  td_json_real_or_null(td_rad_s_to_rpm(q->speed_rad_s)), "amplitude_m",
                                  td_json_real_or_null(q->amplitude_m), "phase_lag_deg",
                                  td_json_real_or_null(q->phase_lag_rad * TD_DEG_PER_RAD),
                                  "amplification_factor", td_json_real_or_null(q->amplification_factor)));
            }
            json_array_append_new(pp, json_pack("{s:o, s:o, s:o}", "sensor",
                                                td_json_string_lossy(u->probes[i].name), "at",
                                                td_json_string_lossy(u->probes[i].at), "peaks", pk));
        }
        json_object_set_new(
            doc, "predicted",
            json_pack("{s:s, s:o, s:o, s:o, s:o}", "method",
                      "steady unbalance response (simulate --unbalance-response)", "machine",
                      td_json_string_lossy(u->machine_path), "speed_lo_rpm",
                      td_json_real_or_null(u->nspeeds ? td_rad_s_to_rpm(u->speeds_rad_s[0]) : NAN),
                      "speed_hi_rpm",
                      td_json_real_or_null(u->nspeeds ? td_rad_s_to_rpm(u->speeds_rad_s[u->nspeeds - 1])
                                              : NAN),
                      "probes", pp));
    }
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- diagnose phase ---------------------------------------------------- */

td_status td_report_write_phase_json(const td_phase_result *r, const char *const *names,
                                     const char *keyphasor, const char *path, td_error *err)
{
    json_t *chans = json_array();
    for (size_t c = 0; c < r->nchannels; c++) {
        json_t *orders = json_array();
        for (size_t o = 0; o < r->norders; o++) {
            const td_phase_line *L = &r->lines[c][o];
            json_t *j = json_object();
            char name[16];
            snprintf(name, sizeof name, "%dX", L->order);
            json_object_set_new(j, "order", json_string(name));
            json_object_set_new(j, "freq_hz", td_json_real_or_null(L->freq_hz));
            json_object_set_new(j, "amplitude_rms", td_json_real_or_null(L->amplitude_rms));
            json_object_set_new(j, "floor_rms", td_json_real_or_null(L->floor_rms));
            json_object_set_new(j, "snr_db", td_json_real_or_null(L->snr_db));
            json_object_set_new(j, "present", json_boolean(L->present));
            json_object_set_new(j, "phase_deg", L->rel_valid ? td_json_real_or_null(L->rel_phase_deg)
                                                             : json_null());
            json_object_set_new(j, "coherence", td_json_real_or_null(L->coherence));
            json_object_set_new(j, "phase_std_deg", td_json_real_or_null(L->rel_phase_std_deg));
            json_object_set_new(j, "phase_valid", json_boolean(L->rel_valid));
            if (!L->rel_valid)
                json_object_set_new(j, "phase_why", td_json_string_lossy(L->rel_why));
            if (r->have_keyphasor) {
                json_object_set_new(j, "keyphasor_phase_deg",
                                    L->kp_valid ? td_json_real_or_null(L->kp_phase_deg) : json_null());
                json_object_set_new(j, "keyphasor_amplitude_rms",
                                    td_json_real_or_null(L->kp_amplitude_rms));
                json_object_set_new(j, "keyphasor_consistency", td_json_real_or_null(L->kp_consistency));
                json_object_set_new(j, "keyphasor_phase_valid", json_boolean(L->kp_valid));
                if (!L->kp_valid)
                    json_object_set_new(j, "keyphasor_phase_why", td_json_string_lossy(L->kp_why));
            }
            json_array_append_new(orders, j);
        }
        json_t *jc = json_object();
        json_object_set_new(jc, "channel", td_json_string_lossy(names[c]));
        json_object_set_new(jc, "reference", json_boolean(c == 0));
        json_object_set_new(jc, "orders", orders);
        json_array_append_new(chans, jc);
    }
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose phase"));
    json_object_set_new(
        doc, "convention",
        json_string("phase lag in degrees: the angle the shaft turns from the reference (the "
                    "keyphasor pulse, or the reference channel's order-k peak) to the "
                    "channel's positive peak, times k; phase_deg is relative to the first "
                    "channel, in (-180, 180], keyphasor_phase_deg in [0, 360)"));
    json_object_set_new(doc, "method",
                        json_string("Welch cross-spectrum at the order line with its "
                                    "magnitude-squared coherence; keyphasor: vector average of "
                                    "the per-revolution order vectors"));
    json_object_set_new(doc, "sample_rate_hz", td_json_real_or_null(r->sample_rate_hz));
    json_object_set_new(doc, "samples", json_integer((json_int_t)r->samples));
    json_object_set_new(doc, "resolution_hz", td_json_real_or_null(r->resolution_hz));
    json_object_set_new(doc, "averages", json_integer((json_int_t)r->averages));
    json_object_set_new(doc, "independent_segments",
                        json_integer((json_int_t)r->independent_segments));
    json_object_set_new(doc, "shaft_hz", td_json_real_or_null(r->shaft_hz));
    json_object_set_new(doc, "speed_rpm", td_json_real_or_null(r->shaft_hz * 60.0));
    json_object_set_new(doc, "speed_source",
                        json_string(td_phase_speed_source_name(r->speed_source)));
    if (r->have_keyphasor) {
        json_t *kp = json_object();
        json_object_set_new(kp, "channel", td_json_string_lossy(keyphasor != NULL ? keyphasor : ""));
        json_object_set_new(kp, "pulses_per_rev", json_integer(r->pulses_per_rev));
        json_object_set_new(kp, "pulses", json_integer((json_int_t)r->npulses));
        json_object_set_new(kp, "revolutions", json_integer((json_int_t)r->revolutions));
        json_object_set_new(doc, "keyphasor", kp);
    }
    json_object_set_new(doc, "channels", chans);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- statistical baseline file ----------------------------------------- */

td_status td_report_write_baseline_stats(const td_baseline_stats *s, const char *const *names,
                                         size_t nnames, const char *path, td_error *err)
{
    json_t *feats = json_array();
    for (size_t i = 0; i < s->nfeatures; i++) {
        const td_baseline_feature *b = &s->features[i];
        json_t *o = json_object();
        json_object_set_new(o, "name", td_json_string_lossy(b->name));
        json_object_set_new(o, "kind", json_string(td_baseline_kind_name(b->kind)));
        json_object_set_new(o, "index", json_integer((json_int_t)b->index));
        if (b->kind == TD_BASELINE_BAND) {
            json_object_set_new(o, "lo_hz", td_json_real_or_null(b->lo_hz));
            json_object_set_new(o, "hi_hz", td_json_real_or_null(b->hi_hz));
            json_object_set_new(o, "margin_db", td_json_real_or_null(b->margin_db));
        }
        json_object_set_new(o, "n", json_integer((json_int_t)b->n));
        json_object_set_new(o, "n_at_floor", json_integer((json_int_t)b->n_at_floor));
        json_object_set_new(o, "mean_db_re_1_m_s2", b->n ? td_json_real_or_null(b->mean_db) : json_null());
        json_object_set_new(o, "std_db", b->n ? td_json_real_or_null(b->std_db) : json_null());
        json_object_set_new(o, "min_db_re_1_m_s2", b->n ? td_json_real_or_null(b->min_db) : json_null());
        json_object_set_new(o, "max_db_re_1_m_s2", b->n ? td_json_real_or_null(b->max_db) : json_null());
        json_object_set_new(o, "n_floor", json_integer((json_int_t)b->n_floor));
        json_object_set_new(o, "floor_mean_db_re_1_m_s2", td_json_real_or_null(b->floor_mean_db));
        json_array_append_new(feats, o);
    }
    json_t *recs = json_array();
    for (size_t i = 0; names != NULL && i < nnames; i++)
        json_array_append_new(recs, td_json_string_lossy(names[i]));
    json_t *doc = json_object();
    json_object_set_new(doc, "format", json_string("turbodiag-baseline-stats"));
    json_object_set_new(doc, "version", json_integer(1));
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose baseline"));
    json_object_set_new(doc, "levels",
                        json_string("mean and sample standard deviation over the runs of "
                                    "20 log10(rms / 1 m/s^2)"));
    json_object_set_new(doc, "runs", json_integer((json_int_t)s->runs));
    json_object_set_new(doc, "units", json_string(s->units));
    json_object_set_new(doc, "sample_rate_hz", td_json_real_or_null(s->sample_rate_hz));
    json_object_set_new(doc, "shaft_hz_mean", td_json_real_or_null(s->shaft_hz_mean));
    json_object_set_new(doc, "shaft_hz_std", td_json_real_or_null(td_baseline_shaft_hz_std(s)));
    json_object_set_new(doc, "shaft_measured", json_boolean(s->shaft_measured));
    json_object_set_new(doc, "mesh_teeth", json_integer((json_int_t)s->mesh_teeth));
    json_object_set_new(doc, "mesh_available", json_boolean(s->mesh_available));
    json_object_set_new(doc, "line_margin_db", td_json_real_or_null(s->line_margin_db));
    json_object_set_new(doc, "nharmonics", json_integer((json_int_t)s->nharmonics));
    json_object_set_new(doc, "nhalf", json_integer((json_int_t)s->nhalf));
    json_object_set_new(doc, "recordings", recs);
    json_object_set_new(doc, "features", feats);
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* Number at key (NAN for null when nullable); -1 with the message. */
static int get_real(const json_t *o, const char *key, bool nullable, double *v, const char *path,
                    const char *where, td_error *err)
{
    json_t *j = json_object_get(o, key);
    if (j != NULL && json_is_number(j)) {
        *v = json_number_value(j);
        return 0;
    }
    if (nullable && (j == NULL || json_is_null(j))) {
        *v = NAN;
        return 0;
    }
    td_error_set(err, TD_EFORMAT, "%s: %s\"%s\" must be a number%s", path, where, key,
                 nullable ? " or null" : "");
    return -1;
}

static int get_count(const json_t *o, const char *key, size_t max, size_t *v, const char *path,
                     const char *where, td_error *err)
{
    json_t *j = json_object_get(o, key);
    if (j == NULL || !json_is_integer(j) || json_integer_value(j) < 0 ||
        (json_int_t)max < json_integer_value(j)) {
        td_error_set(err, TD_EFORMAT, "%s: %s\"%s\" must be a whole number 0..%zu", path, where,
                     key, max);
        return -1;
    }
    *v = (size_t)json_integer_value(j);
    return 0;
}

td_status td_report_read_baseline_stats(const char *path, td_baseline_stats *s, td_error *err)
{
    td_baseline_stats_init(s);
    json_error_t je;
    json_t *doc = json_load_file(path, JSON_REJECT_DUPLICATES, &je);
    if (doc == NULL) {
        if (je.line <= 0)
            return td_error_set(err, TD_EIO, "%s: cannot read: %s", path, je.text);
        return td_error_set(err, TD_EFORMAT, "%s:%d: not valid JSON: %s", path, je.line, je.text);
    }
    td_status st = TD_EFORMAT;
    const char *fmt = json_string_value(json_object_get(doc, "format"));
    if (!json_is_object(doc) || fmt == NULL || strcmp(fmt, "turbodiag-baseline-stats") != 0) {
        td_error_set(err, TD_EFORMAT,
                     "%s: not a statistical baseline (expected \"format\": "
                     "\"turbodiag-baseline-stats\", as diagnose baseline writes)",
                     path);
        goto done;
    }
    json_t *ver = json_object_get(doc, "version");
    if (!json_is_integer(ver) || json_integer_value(ver) != 1) {
        td_error_set(err, TD_EFORMAT, "%s: \"version\" must be 1", path);
        goto done;
    }
    size_t runs, teeth, nh, nhalf;
    double sd;
    if (get_count(doc, "runs", 1000000, &runs, path, "", err))
        goto done;
    if (runs < 1) {
        td_error_set(err, TD_EFORMAT, "%s: \"runs\" must be >= 1", path);
        goto done;
    }
    if (get_real(doc, "sample_rate_hz", false, &s->sample_rate_hz, path, "", err) ||
        get_real(doc, "shaft_hz_mean", false, &s->shaft_hz_mean, path, "", err) ||
        get_real(doc, "shaft_hz_std", false, &sd, path, "", err) ||
        get_real(doc, "line_margin_db", false, &s->line_margin_db, path, "", err) ||
        get_count(doc, "mesh_teeth", 100000, &teeth, path, "", err) ||
        get_count(doc, "nharmonics", TD_RULES_MAX_HARMONICS, &nh, path, "", err) ||
        get_count(doc, "nhalf", TD_RULES_MAX_HALF, &nhalf, path, "", err))
        goto done;
    s->runs = runs;
    s->shaft_hz_m2 = sd * sd * (double)(runs - 1);
    s->mesh_teeth = (unsigned)teeth;
    s->nharmonics = nh;
    s->nhalf = nhalf;
    const char *units = json_string_value(json_object_get(doc, "units"));
    if (units == NULL || strlen(units) >= sizeof s->units) {
        td_error_set(err, TD_EFORMAT, "%s: \"units\" must be a short string (m/s2 or g)", path);
        goto done;
    }
    snprintf(s->units, sizeof s->units, "%s", units);
    s->shaft_measured = json_is_true(json_object_get(doc, "shaft_measured"));
    s->mesh_available = json_is_true(json_object_get(doc, "mesh_available"));
    json_t *feats = json_object_get(doc, "features");
    if (!json_is_array(feats) || json_array_size(feats) > TD_BASELINE_MAX_FEATURES) {
        td_error_set(err, TD_EFORMAT, "%s: \"features\" must be an array of at most %d", path,
                     TD_BASELINE_MAX_FEATURES);
        goto done;
    }
    for (size_t i = 0; i < json_array_size(feats); i++) {
        json_t *o = json_array_get(feats, i);
        td_baseline_feature *b = &s->features[i];
        char where[64];
        snprintf(where, sizeof where, "features[%zu]: ", i);
        const char *name = json_string_value(json_object_get(o, "name"));
        const char *kind = json_string_value(json_object_get(o, "kind"));
        if (!json_is_object(o) || name == NULL || strlen(name) >= sizeof b->name || kind == NULL) {
            td_error_set(err, TD_EFORMAT, "%s: %sneeds \"name\" and \"kind\" strings", path,
                         where);
            goto done;
        }
        snprintf(b->name, sizeof b->name, "%s", name);
        int k;
        for (k = 0; k < 4; k++)
            if (strcmp(kind, td_baseline_kind_name((td_baseline_kind)k)) == 0)
                break;
        if (k == 4) {
            td_error_set(err, TD_EFORMAT,
                         "%s: %s\"kind\" must be band, harmonic, half or mesh (got \"%s\")",
                         path, where, kind);
            goto done;
        }
        b->kind = (td_baseline_kind)k;
        size_t lim = b->kind == TD_BASELINE_BAND       ? TD_RULES_MAX_BANDS - 1
                     : b->kind == TD_BASELINE_HARMONIC ? TD_RULES_MAX_HARMONICS - 1
                     : b->kind == TD_BASELINE_HALF     ? TD_RULES_MAX_HALF - 1
                                                       : 2;
        if (get_count(o, "index", lim, &b->index, path, where, err) ||
            get_count(o, "n", runs, &b->n, path, where, err) ||
            get_count(o, "n_at_floor", b->n, &b->n_at_floor, path, where, err) ||
            get_count(o, "n_floor", b->n, &b->n_floor, path, where, err) ||
            get_real(o, "mean_db_re_1_m_s2", b->n == 0, &b->mean_db, path, where, err) ||
            get_real(o, "std_db", b->n == 0, &b->std_db, path, where, err) ||
            get_real(o, "min_db_re_1_m_s2", true, &b->min_db, path, where, err) ||
            get_real(o, "max_db_re_1_m_s2", true, &b->max_db, path, where, err) ||
            get_real(o, "floor_mean_db_re_1_m_s2", true, &b->floor_mean_db, path, where, err))
            goto done;
        if (b->n > 0 && !(b->std_db >= 0.0 && isfinite(b->std_db) && isfinite(b->mean_db))) {
            td_error_set(err, TD_EFORMAT, "%s: %s\"std_db\" must be finite and >= 0 (got %g)",
                         path, where, b->std_db);
            goto done;
        }
        if (b->n == 0)
            b->mean_db = b->std_db = 0.0;
        b->m2_db2 = b->std_db * b->std_db * (double)(b->n > 0 ? b->n - 1 : 0);
        if (b->kind == TD_BASELINE_BAND) {
            if (get_real(o, "lo_hz", false, &b->lo_hz, path, where, err) ||
                get_real(o, "hi_hz", false, &b->hi_hz, path, where, err) ||
                get_real(o, "margin_db", true, &b->margin_db, path, where, err))
                goto done;
            if (isnan(b->margin_db))
                b->margin_db = 0.0;
            s->nbands++;
        }
        s->nfeatures++;
    }
    st = TD_OK;
done:
    json_decref(doc);
    return st;
}

/* ---- diagnose machine ----------------------------------------------------- */

static json_t *flag_json(const td_rules_flag *fl, const char *const *sensors)
{
    json_t *names = json_array();
    for (size_t i = 0; sensors != NULL && sensors[i] != NULL; i++)
        json_array_append_new(names, td_json_string_lossy(sensors[i]));
    return json_pack("{s:s, s:s, s:b, s:o, s:o, s:s}", "fault", td_rules_fault_name(fl->fault),
                     "level", fl->evaluated ? td_rules_level_name(fl->level) : "not_evaluated",
                     "evaluated", fl->evaluated, "sensors", names, "evidence",
                     evidence_json(fl->evidence, fl->nevidence), "explanation",
                     fl->explanation);
}

td_status td_report_write_machine_json(const td_report_machine *m, const char *path,
                                       td_error *err)
{
    json_t *doc = json_object();
    json_object_set_new(doc, "tool", json_string("turbodiag diagnose machine"));
    json_object_set_new(doc, "machine",
                        m->machine_path != NULL ? td_json_string_lossy(m->machine_path) : json_null());
    json_t *cb = json_array();
    for (int i = 0; i < 2; i++)
        if (m->coupling_bearings[i] != NULL)
            json_array_append_new(cb, td_json_string_lossy(m->coupling_bearings[i]));
    json_object_set_new(doc, "coupling_bearings", cb);
    json_t *sensors = json_array();
    for (size_t i = 0; i < m->nsensors; i++) {
        const td_report_machine_sensor *s = &m->sensors[i];
        json_t *o = json_pack("{s:o, s:s, s:o, s:o, s:o, s:i, s:b}", "name", td_json_string_lossy(s->name),
                              "kind", s->kind, "bearing", td_json_string_lossy(s->bearing), "direction",
                              td_json_string_lossy(s->direction), "recording", td_json_string_lossy(s->path),
                              "channel", s->channel, "analysed", s->analysed);
        if (s->baseline_path != NULL) {
            json_object_set_new(o, "baseline_recording", td_json_string_lossy(s->baseline_path));
            json_object_set_new(o, "baseline_channel", json_integer(s->baseline_channel));
        }
        if (!s->analysed)
            json_object_set_new(o, "reason", td_json_string_lossy(s->reason != NULL ? s->reason : ""));
        else if (s->report != NULL)
            json_object_set_new(o, "result", report_doc(s->report, false));
        json_array_append_new(sensors, o);
    }
    json_object_set_new(doc, "sensors", sensors);
    json_t *phases = json_array();
    for (size_t i = 0; i < m->nphases; i++) {
        const td_report_machine_phase *p = &m->phases[i];
        json_t *o = json_pack("{s:o, s:o, s:i, s:b}", "a", td_json_string_lossy(p->a), "b",
                              td_json_string_lossy(p->b), "order", p->order, "measured", p->measured);
        if (p->measured) {
            json_object_set_new(o, "phase_deg", td_json_real_or_null(p->phase_deg));
            json_object_set_new(o, "sigma_deg", td_json_real_or_null(p->sigma_deg));
            json_object_set_new(o, "coherence", td_json_real_or_null(p->coherence));
            json_object_set_new(o, "baseline_phase_deg", td_json_real_or_null(p->baseline_phase_deg));
        } else {
            json_object_set_new(o, "reason", td_json_string_lossy(p->reason != NULL ? p->reason : ""));
        }
        json_array_append_new(phases, o);
    }
    json_object_set_new(doc, "phases", phases);
    json_t *flags = json_array();
    for (int f = 0; f < TD_RULES_FAULT_COUNT; f++)
        if (m->verdict->flags[f].applies)
            json_array_append_new(flags, flag_json(&m->verdict->flags[f], m->flag_sensors[f]));
    json_object_set_new(doc, "machine_verdict",
                        json_pack("{s:s, s:o}", "level",
                                  td_rules_level_name(td_rules_overall(m->verdict)), "flags",
                                  flags));
    td_status st = td_json_dump_doc(doc, path, REPORT_REAL_DIGITS, err);
    json_decref(doc);
    return st;
}

/* ---- diagnose fit (src/fit): the sweep's manifest.jsonl read and the fit
 * result written here, so that jansson stays in this one file. ---------- */

static json_t *fit_num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

void td_fit_manifest_free(td_fit_manifest *m)
{
    if (m == NULL)
        return;
    free(m->ids);
    for (size_t i = 0; m->dirs != NULL && i < m->ncases; i++)
        free(m->dirs[i]);
    free(m->dirs);
    free(m->values);
    free(m->done);
    memset(m, 0, sizeof *m);
}

static td_status fit_manifest_grow(td_fit_manifest *m, size_t cap, const char *path, td_error *err)
{
    void *a = realloc(m->ids, cap * sizeof *m->ids);
    if (a)
        m->ids = a;
    void *b = realloc(m->dirs, cap * sizeof *m->dirs);
    if (b)
        m->dirs = b;
    void *c = realloc(m->values, cap * TD_FIT_MAX_PARAMS * sizeof *m->values);
    if (c)
        m->values = c;
    void *d = realloc(m->done, cap * sizeof *m->done);
    if (d)
        m->done = d;
    if (!a || !b || !c || !d)
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    return TD_OK;
}

/* One line of at most cap - 1 bytes into buf (the newline dropped), its
 * length in *len.  0 at the end of the file, 1 for a line, -1 for a line
 * longer than that (read no further than the bound), -2 for a read error.
 * Unlike fgets it keeps NUL bytes countable. */
static int manifest_line(FILE *f, char *buf, size_t cap, size_t *len)
{
    size_t n = 0;
    int c;
    while ((c = getc(f)) != EOF && c != '\n') {
        if (n + 1 >= cap)
            return -1;
        buf[n++] = (char)c;
    }
    buf[n] = '\0';
    *len = n;
    if (c == EOF && ferror(f))
        return -2;
    return c == EOF && n == 0 ? 0 : 1;
}

td_status td_fit_manifest_read(const char *path, td_fit_manifest *m, td_error *err)
{
    memset(m, 0, sizeof *m);
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return td_error_set(err, TD_EIO, "%s: cannot open the sweep manifest: %s", path,
                            strerror(errno));
    char base[4096];
    snprintf(base, sizeof base, "%s", path);
    char *slash = strrchr(base, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(base, sizeof base, ".");
    char *line = malloc(TD_FIT_MANIFEST_LINE_MAX);
    if (line == NULL) {
        fclose(f);
        return td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
    }
    size_t cap = 0, lineno = 0, len = 0;
    td_status st = TD_OK;
    int got;
    while (st == TD_OK && (got = manifest_line(f, line, TD_FIT_MANIFEST_LINE_MAX, &len)) != 0) {
        lineno++;
        if (got == -2) {
            st = td_error_set(err, TD_EIO, "%s:%zu: read error: %s", path, lineno,
                              strerror(errno));
            break;
        }
        if (got == -1) {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%zu: line longer than %d bytes: not a manifest of simulate "
                              "sweep",
                              path, lineno, TD_FIT_MANIFEST_LINE_MAX - 1);
            break;
        }
        if (len > 0 && line[len - 1] == '\r')
            line[--len] = '\0';
        if (len == 0)
            continue;
        const char *nul = memchr(line, '\0', len);
        if (nul != NULL) {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%zu: line holds a NUL byte (at byte %zu): not a manifest of "
                              "simulate sweep, or a damaged one",
                              path, lineno, (size_t)(nul - line) + 1);
            break;
        }
        if (m->ncases == TD_FIT_MAX_CASES) {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%zu: more than %d cases, the most a sweep has; refusing the "
                              "rest rather than reading without bound",
                              path, lineno, TD_FIT_MAX_CASES);
            break;
        }
        json_error_t je;
        json_t *o = json_loadb(line, len, 0, &je);
        const char *id = NULL, *dir = NULL, *status = NULL;
        json_t *params = NULL;
        if (o == NULL || json_unpack(o, "{s:s, s:o, s:s, s:s}", "id", &id, "parameters", &params,
                                     "dir", &dir, "status", &status) != 0 ||
            !json_is_object(params)) {
            st = td_error_set(err, TD_EFORMAT,
                              "%s:%zu: expected a manifest line {\"id\", \"parameters\", \"dir\", "
                              "\"status\"} of simulate sweep%s%s",
                              path, lineno, o == NULL ? ": " : "", o == NULL ? je.text : "");
            json_decref(o);
            break;
        }
        if (strlen(id) >= TD_FIT_NAME_MAX || id[0] == '\0' || dir[0] == '\0') {
            st = td_error_set(err, TD_EFORMAT,
                              id[0] == '\0' || dir[0] == '\0'
                                  ? "%s:%zu: empty case id or dir"
                                  : "%s:%zu: case id is longer than %d bytes",
                              path, lineno, TD_FIT_NAME_MAX - 1);
            json_decref(o);
            break;
        }
        if (m->ncases == cap) {
            cap = cap ? cap * 2 : 64;
            if (cap > TD_FIT_MAX_CASES)
                cap = TD_FIT_MAX_CASES;
            if ((st = fit_manifest_grow(m, cap, path, err)) != TD_OK) {
                json_decref(o);
                break;
            }
        }
        size_t i = m->ncases;
        const char *k;
        json_t *v;
        size_t np = 0;
        json_object_foreach(params, k, v)
        {
            if (np >= TD_FIT_MAX_PARAMS || !json_is_number(v) ||
                !isfinite(json_number_value(v)) || strlen(k) >= TD_FIT_NAME_MAX) {
                st = td_error_set(err, TD_EFORMAT, "%s:%zu: parameter %s: expected a number "
                                                   "(at most %d parameters, names shorter "
                                                   "than %d bytes)",
                                  path, lineno, k, TD_FIT_MAX_PARAMS, TD_FIT_NAME_MAX);
                break;
            }
            if (i == 0)
                snprintf(m->names[np], TD_FIT_NAME_MAX, "%s", k);
            else if (strcmp(m->names[np], k) != 0) {
                st = td_error_set(err, TD_EFORMAT, "%s:%zu: parameter %s where line 1 has %s",
                                  path, lineno, k, m->names[np]);
                break;
            }
            m->values[i * TD_FIT_MAX_PARAMS + np] = json_number_value(v);
            np++;
        }
        if (st == TD_OK && i == 0)
            m->nparams = np;
        else if (st == TD_OK && np != m->nparams)
            st = td_error_set(err, TD_EFORMAT, "%s:%zu: %zu parameters where line 1 has %zu",
                              path, lineno, np, m->nparams);
        if (st == TD_OK) {
            snprintf(m->ids[i], TD_FIT_NAME_MAX, "%s", id);
            size_t dl = strlen(dir) + (dir[0] == '/' ? 0 : strlen(base) + 1) + 1;
            m->dirs[i] = malloc(dl);
            if (m->dirs[i] == NULL)
                st = td_error_set(err, TD_ENOMEM, "%s: out of memory", path);
            else if (dir[0] == '/')
                snprintf(m->dirs[i], dl, "%s", dir);
            else
                snprintf(m->dirs[i], dl, "%s/%s", base, dir);
            m->done[i] = strcmp(status, "done") == 0;
            if (st == TD_OK)
                m->ncases++;
        }
        json_decref(o);
    }
    free(line);
    fclose(f);
    if (st == TD_OK && m->ncases == 0)
        st = td_error_set(err, TD_ESHORT, "%s: the manifest lists no case", path);
    if (st != TD_OK)
        td_fit_manifest_free(m);
    return st;
}


td_status td_fit_write_json(const td_fit_result *r, const char *path, td_error *err)
{
    json_t *root = json_object();
    json_object_set_new(root, "tool", json_string("turbodiag diagnose fit"));
    json_object_set_new(root, "sensor", json_string(r->sensor));
    json_object_set_new(root, "cases", json_integer((json_int_t)r->ncases));
    json_object_set_new(root, "cases_complete", json_integer((json_int_t)r->ncomplete));
    json_object_set_new(root, "spectral_terms", json_integer((json_int_t)r->nspectral));
    json_object_set_new(root, "position_channels", json_integer((json_int_t)r->npositional));
    json_object_set_new(root, "spread_parts", json_integer((json_int_t)r->spread_parts));
    json_object_set_new(root, "distance_threshold", fit_num(r->threshold));
    if (r->ncomplete > 0) {
        const td_fit_case *b = &r->cases[0];
        json_t *best = json_object(), *bp = json_object(), *range = json_object();
        json_object_set_new(best, "id", json_string(b->id));
        json_object_set_new(best, "distance", fit_num(b->distance));
        json_object_set_new(best, "lsd_db", fit_num(b->lsd_db));
        for (size_t p = 0; p < r->nparams; p++) {
            json_object_set_new(bp, r->names[p], fit_num(b->params[p]));
            json_t *rg = json_object();
            json_object_set_new(rg, "min", fit_num(r->lo[p]));
            json_object_set_new(rg, "max", fit_num(r->hi[p]));
            json_object_set_new(range, r->names[p], rg);
        }
        json_object_set_new(best, "parameters", bp);
        json_object_set_new(root, "best", best);
        json_object_set_new(root, "range", range);
    } else {
        json_object_set_new(root, "best", json_null());
    }
    json_t *ranked = json_array();
    for (size_t i = 0; i < r->ncases; i++) {
        const td_fit_case *c = &r->cases[i];
        json_t *o = json_object(), *pp = json_object();
        json_object_set_new(o, "rank", json_integer((json_int_t)i + 1));
        json_object_set_new(o, "id", json_string(c->id));
        for (size_t p = 0; p < r->nparams; p++)
            json_object_set_new(pp, r->names[p], fit_num(c->params[p]));
        json_object_set_new(o, "parameters", pp);
        json_object_set_new(o, "complete", json_boolean(c->complete));
        json_object_set_new(o, "distance", fit_num(c->distance));
        json_object_set_new(o, "spectral", fit_num(c->spectral));
        json_object_set_new(o, "positional", fit_num(c->positional));
        json_object_set_new(o, "spectral_terms", json_integer((json_int_t)c->nspectral));
        json_object_set_new(o, "lsd_db", fit_num(c->lsd_db));
        json_object_set_new(o, "in_range", json_boolean(c->in_range));
        json_array_append_new(ranked, o);
    }
    json_object_set_new(root, "ranked", ranked);
    td_status st = td_json_dump_doc(root, path, REPORT_REAL_DIGITS, err);
    json_decref(root);
    return st;
}

/* ---- issue 25: alarms (turbodiag/alarm.h) ------------------------------- */

/* A string member of o into dst[n], "" when absent or not a string. */
static void copy_member(char *dst, size_t n, const json_t *o, const char *key)
{
    const char *v = json_string_value(json_object_get(o, key));
    snprintf(dst, n, "%s", v != NULL ? v : "");
}

/* The parsed line and its diagnosis, or NULL with err set. */
static json_t *alarm_line(const char *json_line, json_t **diag, td_error *err)
{
    json_error_t je;
    json_t *doc = json_loads(json_line, 0, &je);
    if (doc == NULL) {
        td_error_set(err, TD_EFORMAT, "alarm: the recording's JSON line is not JSON (column %d: %s)",
                     je.column, je.text);
        return NULL;
    }
    const char *status = json_string_value(json_object_get(doc, "status"));
    *diag = json_object_get(doc, "diagnosis");
    if (status == NULL || strcmp(status, "ok") != 0 || !json_is_object(*diag) ||
        !json_is_array(json_object_get(*diag, "flags")) ||
        !json_is_string(json_object_get(*diag, "verdict")) ||
        !json_is_object(json_object_get(doc, "recording"))) {
        td_error_set(err, TD_EFORMAT,
                     "alarm: the JSON line is not that of an analysed recording (status \"ok\", "
                     "recording, diagnosis.verdict and diagnosis.flags expected)");
        json_decref(doc);
        return NULL;
    }
    return doc;
}

td_status td_report_alarm_facts_read(const char *json_line, td_report_alarm_facts *f,
                                     td_error *err)
{
    memset(f, 0, sizeof *f);
    json_t *diag = NULL;
    json_t *doc = alarm_line(json_line, &diag, err);
    if (doc == NULL)
        return err->code;
    const json_t *rec = json_object_get(doc, "recording");
    copy_member(f->machine, sizeof f->machine, doc, "machine");
    copy_member(f->sensor, sizeof f->sensor, doc, "sensor");
    copy_member(f->path, sizeof f->path, rec, "path");
    copy_member(f->verdict, sizeof f->verdict, diag, "verdict");
    f->have_start_time = json_is_string(json_object_get(rec, "start_time_utc"));
    copy_member(f->start_time_utc, sizeof f->start_time_utc, rec, "start_time_utc");
    copy_member(f->start_time_source, sizeof f->start_time_source, rec, "start_time_source");
    size_t i;
    const json_t *fl;
    json_array_foreach(json_object_get(diag, "flags"), i, fl)
    {
        if (f->nflags == TD_RULES_FAULT_COUNT)
            break;
        copy_member(f->fault[f->nflags], sizeof f->fault[0], fl, "fault");
        copy_member(f->level[f->nflags], sizeof f->level[0], fl, "level");
        f->nflags++;
    }
    json_decref(doc);
    return TD_OK;
}

static json_t *string_or_null(const char *s)
{
    return s != NULL ? td_json_string_lossy(s) : json_null();
}

td_status td_report_alarm_message(const char *json_line, const td_report_alarm_context *c,
                                  char **msg, td_error *err)
{
    *msg = NULL;
    json_t *diag = NULL;
    json_t *line = alarm_line(json_line, &diag, err);
    if (line == NULL)
        return err->code;
    const json_t *rec = json_object_get(line, "recording");
    /* The faults the verdict names: the rules at watch or alert. */
    json_t *raised = json_array();
    size_t i;
    json_t *fl;
    json_array_foreach(json_object_get(diag, "flags"), i, fl)
    {
        const char *lv = json_string_value(json_object_get(fl, "level"));
        if (lv != NULL && (strcmp(lv, "watch") == 0 || strcmp(lv, "alert") == 0))
            json_array_append_new(raised, json_pack("{s:O, s:s}", "fault",
                                                    json_object_get(fl, "fault"), "level", lv));
    }
    json_t *recording = json_object();
    if (c->path != NULL)
        json_object_set_new(recording, "path", td_json_string_lossy(c->path));
    else
        json_object_set(recording, "path", json_object_get(rec, "path"));
    json_object_set_new(recording, "content_id", string_or_null(c->content_id));
    json_object_set_new(recording, "recorded_at_s", td_json_real_or_null(c->recorded_t_s));
    if (isfinite(c->recorded_t_s)) {
        char when[64];
        td_report_utc_text(c->recorded_t_s, when, sizeof when);
        json_object_set_new(recording, "recorded_at_utc", json_string(when));
    } else {
        json_object_set_new(recording, "recorded_at_utc", json_null());
    }
    json_object_set_new(recording, "time_source", string_or_null(c->time_source));
    json_t *m = json_object();
    json_object_set_new(m, "tool", json_string("turbodiag diagnose"));
    json_object_set_new(m, "message", json_string("verdict changed"));
    json_t *machine = json_object_get(line, "machine");
    json_object_set_new(m, "machine", machine != NULL ? json_incref(machine) : json_string(""));
    json_object_set_new(m, "sensor", string_or_null(c->sensor != NULL ? c->sensor : ""));
    json_object_set_new(m, "topic", string_or_null(c->topic));
    json_object_set(m, "level", json_object_get(diag, "verdict"));
    json_object_set_new(m, "previous_level", string_or_null(c->previous_level));
    json_object_set_new(m, "previous_from", json_string(c->previous_from != NULL ? c->previous_from
                                                                                 : "none"));
    json_object_set_new(m, "faults", raised);
    json_object_set(m, "flags", json_object_get(diag, "flags"));
    json_object_set_new(m, "recording", recording);
    json_t *sev = json_object_get(line, "severity");
    if (sev != NULL)
        json_object_set(m, "severity", sev);
    json_decref(line);
    *msg = json_dumps(m, JSON_COMPACT | JSON_REAL_PRECISION(REPORT_REAL_DIGITS) | JSON_ENSURE_ASCII);
    json_decref(m);
    if (*msg == NULL)
        return td_error_set(err, TD_ENOMEM, "alarm: the message could not be written");
    return TD_OK;
}
