/*
 * simulate --unbalance-response: the machine's model, its displacement
 * sensors as probes, the sweep and the peaks of turbodiag/unbalance.h, and
 * the JSON / CSV outputs.
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/fe.h"
#include "turbodiag/modal.h"
#include "turbodiag/simout.h"
#include "turbodiag/simrun.h"
#include "turbodiag/simulate.h"
#include "turbodiag/unbalance.h"
#include "turbodiag/units.h"
#include "train.h"

/* The model the response is solved on.  Without film bearings one model
 * (and one dense workspace) serves every speed; a film bearing's eight
 * coefficients change with the speed (the journal's place in the bore),
 * so then the train is rebuilt and re-linearised at each speed asked for,
 * as --campbell does. */
typedef struct unb_model {
    const td_machine *m;
    int per_speed;
    td_simulate_train *tr;          /* owner of md with a toothed coupling  */
    td_fe_model *md;
    td_modal *mo;
} unb_model;

static void unb_model_release(unb_model *um)
{
    td_modal_free(um->mo);
    if (um->tr != NULL)
        td_simulate_train_free(um->tr);
    else
        td_fe_model_free(um->md);
    um->mo = NULL;
    um->tr = NULL;
    um->md = NULL;
}

/* Build the (linear) model of machine m at its speed_rad_s. */
static td_status unb_model_build(unb_model *um, const td_machine *m, td_error *err)
{
    if (td_simulate_train_needed(m)) {
        um->tr = td_simulate_train_alloc(m, TD_TRAIN_LINEAR, err);
        um->md = um->tr != NULL ? um->tr->md : NULL;
    } else {
        um->md = td_fe_model_build(m, err);
    }
    if (um->md == NULL)
        return err != NULL && err->code != TD_OK ? err->code : TD_EINVAL;
    um->mo = td_modal_alloc(um->md, err);
    if (um->mo == NULL) {
        unb_model_release(um);
        return err != NULL && err->code != TD_OK ? err->code : TD_EINVAL;
    }
    return TD_OK;
}

static td_status unb_solve(void *user, double speed_rad_s, double *x_re, double *x_im,
                           td_error *err)
{
    unb_model *um = user;
    if (um->per_speed) {
        td_machine at = *um->m; /* read-only shallow copy: only the speed differs */
        at.speed_rad_s = speed_rad_s;
        unb_model_release(um);
        td_status st = unb_model_build(um, &at, err);
        if (st != TD_OK) {
            td_error_prefix(err, "unbalance response at %.6g rpm: ",
                            td_rad_s_to_rpm(speed_rad_s));
            return st;
        }
    }
    td_status st = td_modal_unbalance_response(um->mo, speed_rad_s, x_re, x_im, err);
    if (st != TD_OK)
        td_error_prefix(err, "%s: unbalance response at %.6g rpm: ", um->m->path,
                        td_rad_s_to_rpm(speed_rad_s));
    return st;
}

static void describe_site(const td_machine *m, const td_sensor *s, char *buf, size_t n)
{
    switch (s->site) {
    case TD_SITE_PEDESTAL:
    case TD_SITE_JOURNAL:
        snprintf(buf, n, "%s %s", td_machine_sensor_site_name(s->site), m->bearings[s->target].name);
        return;
    case TD_SITE_NODE:
        snprintf(buf, n, "node %s %.6g", m->rotors[s->target].name, s->position_m);
        return;
    }
    snprintf(buf, n, "?");
}

td_status td_simulate_unbalance_machine(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nspeeds, td_unbalance_result **out, td_error *err)
{
    if (m == NULL)
        return td_error_set(err, TD_EUSAGE, "unbalance response: NULL machine");
    return td_simulate_unbalance_machine_range(m, lo_rad_s, hi_rad_s, nspeeds, m->speed_rad_s,
                                      m->speed_rad_s, out, err);
}

td_status td_simulate_unbalance_machine_range(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                     size_t nspeeds, double min_operating_rad_s,
                                     double max_operating_rad_s, td_unbalance_result **out,
                                     td_error *err)
{
    if (out == NULL || m == NULL)
        return td_error_set(err, TD_EUSAGE, "unbalance response: NULL machine or output");
    *out = NULL;
    /* The machine's own speed may be 0 (described at standstill): then
     * there is no margin to give, which td_unbalance_api684_separation reports. */
    const int own = min_operating_rad_s == m->speed_rad_s && max_operating_rad_s == m->speed_rad_s;
    if (!own && !(min_operating_rad_s > 0.0 && max_operating_rad_s >= min_operating_rad_s &&
                  isfinite(max_operating_rad_s)))
        return td_error_set(err, TD_EINVAL,
                            "unbalance response: the operating range needs 0 < minimum <= "
                            "maximum speed (got %g to %g rpm)",
                            td_rad_s_to_rpm(min_operating_rad_s),
                            td_rad_s_to_rpm(max_operating_rad_s));
    if (nspeeds < 2 || !(lo_rad_s >= 0.0) || !(hi_rad_s > lo_rad_s) || !isfinite(hi_rad_s))
        return td_error_set(err, TD_EINVAL,
                            "unbalance response: need 0 <= low < high speed and >= 2 steps "
                            "(got %g to %g rad/s in %zu)",
                            lo_rad_s, hi_rad_s, nspeeds);
    size_t nlines = 0;
    double total_kg_m = 0.0;
    for (size_t r = 0; r < m->nrotors; r++)
        for (size_t k = 0; k < m->rotors[r].nunbalances; k++) {
            nlines++;
            total_kg_m += m->rotors[r].unbalances[k].magnitude_kg_m;
        }
    if (!(total_kg_m > 0.0))
        return td_error_set(err, TD_EINVAL,
                            "%s: no unbalance: give [rotor] unbalance = position_m kg_m "
                            "phase_deg lines (docs/machine.md); the 1X response is zero",
                            m->path);
    size_t nprobes = 0;
    for (size_t i = 0; i < m->nsensors; i++)
        nprobes += m->sensors[i].kind == TD_SENSOR_DISPLACEMENT;
    if (nprobes == 0)
        return td_error_set(err, TD_EINVAL,
                            "%s: no [sensor] of kind = displacement: the unbalance response "
                            "is reported at displacement probes (journal, pedestal or node)",
                            m->path);
    int per_speed = 0;
    for (size_t b = 0; b < m->nbearings; b++)
        per_speed |= m->bearings[b].film;
    if (per_speed && !(lo_rad_s > 0.0))
        return td_error_set(err, TD_EINVAL,
                            "%s: film bearings are linearised at each speed and a still "
                            "journal has no film: start the range above 0 rpm",
                            m->path);

    td_unbalance_result *res = calloc(1, sizeof *res);
    if (res == NULL)
        return td_error_set(err, TD_ENOMEM, "unbalance response: out of memory");
    td_status st = TD_OK;
    unb_model um = {.m = m, .per_speed = per_speed};
    td_unbalance_work *u = NULL, *shape_u = NULL;
    td_unbalance_probe *node_pr = NULL;
    td_unbalance_probe *pr = calloc(nprobes, sizeof *pr);
    td_unbalance_point *grid = calloc(nspeeds * nprobes, sizeof *grid);
    res->speeds_rad_s = calloc(nspeeds, sizeof *res->speeds_rad_s);
    res->probes = calloc(nprobes, sizeof *res->probes);
    res->lines = calloc(nlines ? nlines : 1, sizeof *res->lines);
    if (!pr || !grid || !res->speeds_rad_s || !res->probes || !res->lines) {
        st = td_error_set(err, TD_ENOMEM, "unbalance response: out of memory");
        goto done;
    }
    snprintf(res->machine_name, sizeof res->machine_name, "%s", m->name);
    snprintf(res->machine_path, sizeof res->machine_path, "%s", m->path);
    res->running_rad_s = m->speed_rad_s;
    res->min_operating_rad_s = min_operating_rad_s;
    res->max_operating_rad_s = max_operating_rad_s;
    res->nspeeds = nspeeds;
    res->nprobes = nprobes;
    res->per_speed_model = per_speed;
    for (size_t r = 0, k = 0; r < m->nrotors; r++)
        for (size_t j = 0; j < m->rotors[r].nunbalances; j++, k++) {
            const td_unbalance *ub = &m->rotors[r].unbalances[j];
            snprintf(res->lines[k].rotor, sizeof res->lines[k].rotor, "%s", m->rotors[r].name);
            res->lines[k].position_m = ub->position_m;
            res->lines[k].magnitude_kg_m = ub->magnitude_kg_m;
            res->lines[k].phase_rad = ub->phase_rad;
        }
    res->nlines = nlines;
    for (size_t s = 0; s < nspeeds; s++)
        res->speeds_rad_s[s] =
            s + 1 == nspeeds ? hi_rad_s
                             : lo_rad_s + (hi_rad_s - lo_rad_s) * (double)s / (double)(nspeeds - 1);

    /* The first model: at the machine's speed, or at the first speed of
     * the range when it is rebuilt per speed (for the DOF numbering,
     * which does not change with the speed). */
    {
        td_machine at = *m;
        if (per_speed)
            at.speed_rad_s = res->speeds_rad_s[0];
        st = unb_model_build(&um, &at, err);
        if (st != TD_OK)
            goto done;
    }
    res->n_dof = (size_t)um.md->n_dof;
    for (size_t i = 0, p = 0; i < m->nsensors; i++) {
        const td_sensor *sen = &m->sensors[i];
        if (sen->kind != TD_SENSOR_DISPLACEMENT)
            continue;
        for (int d = 0; d < 2; d++) {
            td_sensor dir = *sen;
            dir.direction = d;
            td_simrun_probe sp;
            st = td_simrun_probe_from_sensor(um.md, &dir, &sp, err);
            if (st != TD_OK) {
                td_error_prefix(err, "%s: ", m->path);
                goto done;
            }
            pr[p].dof[d] = sp.dof;
            pr[p].ref_dof[d] = sp.ref_dof;
        }
        pr[p].direction = sen->direction;
        td_unbalance_probe_result *o = &res->probes[p];
        snprintf(o->name, sizeof o->name, "%s", sen->name);
        describe_site(m, sen, o->at, sizeof o->at);
        o->site = td_machine_sensor_site_name(sen->site);
        o->direction = sen->direction;
        o->points = calloc(nspeeds, sizeof *o->points);
        o->peaks = calloc(TD_UNBALANCE_MAX_PEAKS, sizeof *o->peaks);
        if (!o->points || !o->peaks) {
            st = td_error_set(err, TD_ENOMEM, "unbalance response: out of memory");
            goto done;
        }
        p++;
    }
    u = td_unbalance_alloc(res->n_dof, pr, nprobes, unb_solve, &um, err);
    if (u == NULL) {
        st = err != NULL && err->code != TD_OK ? err->code : TD_EINVAL;
        goto done;
    }
    st = td_unbalance_sweep(u, res->speeds_rad_s, nspeeds, grid, err);
    if (st != TD_OK)
        goto done;
    td_unbalance_config cfg;
    td_unbalance_config_init(&cfg, m->speed_rad_s);
    cfg.min_operating_rad_s = min_operating_rad_s;
    cfg.max_operating_rad_s = max_operating_rad_s;
    double largest = 0.0;
    for (size_t i = 0; i < nspeeds * nprobes; i++)
        for (int d = 0; d < 2; d++)
            largest = fmax(largest, td_unbalance_amplitude_m(&grid[i], d));
    cfg.floor_m = TD_UNBALANCE_FLOOR_REL * largest;
    for (size_t p = 0; p < nprobes; p++) {
        td_unbalance_probe_result *o = &res->probes[p];
        for (size_t s = 0; s < nspeeds; s++)
            o->points[s] = grid[s * nprobes + p];
        st = td_unbalance_find_peaks(u, &cfg, res->speeds_rad_s, nspeeds, grid, p, o->peaks,
                                     TD_UNBALANCE_MAX_PEAKS, &o->npeaks, err);
        if (st != TD_OK)
            goto done;
    }
    /* The deflected shapes: every rotor node as a probe of its own, solved
     * at each peak's speed. */
    {
        size_t nn = 0;
        for (size_t r = 0; r < um.md->nrotors; r++)
            nn += um.md->rotors[r].nodes;
        res->nodes = calloc(nn ? nn : 1, sizeof *res->nodes);
        node_pr = calloc(nn ? nn : 1, sizeof *node_pr);
        if (res->nodes == NULL || node_pr == NULL) {
            st = td_error_set(err, TD_ENOMEM, "unbalance response: out of memory");
            goto done;
        }
        for (size_t r = 0, j = 0; r < um.md->nrotors; r++)
            for (size_t i = 0; i < um.md->rotors[r].nodes; i++, j++) {
                snprintf(res->nodes[j].rotor, sizeof res->nodes[j].rotor, "%s",
                         m->rotors[r].name);
                res->nodes[j].x_m = um.md->rotors[r].node_x_m[i];
                node_pr[j].dof[0] = td_fe_model_node_dof(um.md, r, i, TD_FE_V);
                node_pr[j].dof[1] = td_fe_model_node_dof(um.md, r, i, TD_FE_W);
                node_pr[j].ref_dof[0] = node_pr[j].ref_dof[1] = -1;
            }
        res->nnodes = nn;
        shape_u = td_unbalance_alloc(res->n_dof, node_pr, nn, unb_solve, &um, err);
        if (shape_u == NULL) {
            st = err != NULL && err->code != TD_OK ? err->code : TD_EINVAL;
            goto done;
        }
        for (size_t p = 0; p < nprobes; p++) {
            td_unbalance_probe_result *o = &res->probes[p];
            o->shapes = calloc(o->npeaks * nn + 1, sizeof *o->shapes);
            if (o->shapes == NULL) {
                st = td_error_set(err, TD_ENOMEM, "unbalance response: out of memory");
                goto done;
            }
            for (size_t k = 0; k < o->npeaks; k++) {
                st = td_unbalance_sweep(shape_u, &o->peaks[k].speed_rad_s, 1, o->shapes + k * nn,
                                        err);
                if (st != TD_OK)
                    goto done;
            }
        }
    }
    if (m->speed_rad_s > 0.0) {
        /* One more solve: the reading in service. */
        st = td_unbalance_sweep(u, &m->speed_rad_s, 1, grid, err);
        if (st != TD_OK)
            goto done;
        for (size_t p = 0; p < nprobes; p++) {
            res->probes[p].at_running = grid[p];
            res->probes[p].has_running = 1;
        }
    }
    res->solves = td_unbalance_solves(u) + td_unbalance_solves(shape_u);
done:
    td_unbalance_free(u);
    td_unbalance_free(shape_u);
    free(node_pr);
    unb_model_release(&um);
    free(pr);
    free(grid);
    if (st != TD_OK)
        td_unbalance_result_free(res);
    else
        *out = res;
    return st;
}

/* Tell the front end where the job stands (see td_simulate_opts). */
static void job_report_phase(const td_simulate_opts *opts, td_simulate_phase phase)
{
    if (opts != NULL && opts->progress != NULL) {
        td_simulate_progress p = {.phase = phase};
        opts->progress(opts->progress_user, &p);
    }
}

td_status td_simulate_unbalance(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                size_t nspeeds, const char *json_path, const char *csv_path,
                                const td_simulate_opts *opts, td_error *err)
{
    if (m == NULL)
        return td_error_set(err, TD_EUSAGE, "unbalance response: NULL machine");
    return td_simulate_unbalance_range(m, lo_rad_s, hi_rad_s, nspeeds, m->speed_rad_s,
                                       m->speed_rad_s, json_path, csv_path, opts, err);
}

td_status td_simulate_unbalance_range(const td_machine *m, double lo_rad_s, double hi_rad_s,
                                      size_t nspeeds, double min_operating_rad_s,
                                      double max_operating_rad_s, const char *json_path,
                                      const char *csv_path, const td_simulate_opts *opts,
                                      td_error *err)
{
    /* Both documents on standard output would be one unreadable stream. */
    if (json_path != NULL && csv_path != NULL && strcmp(json_path, "-") == 0 &&
        strcmp(csv_path, "-") == 0)
        return td_error_set(err, TD_EUSAGE,
                            "--json - and --csv - cannot both write to standard output; give "
                            "one of them a file");
    td_unbalance_result *res = NULL;
    job_report_phase(opts, TD_SIMULATE_MODAL);
    td_status st = td_simulate_unbalance_machine_range(m, lo_rad_s, hi_rad_s, nspeeds, min_operating_rad_s,
                                              max_operating_rad_s, &res, err);
    if (st != TD_OK)
        return st;
    if (opts != NULL && opts->cancel != NULL && *opts->cancel) {
        td_unbalance_result_free(res);
        return td_error_set(err, TD_EINTERRUPT,
                            "%s: interrupted during the unbalance response; nothing written",
                            m->path);
    }
    job_report_phase(opts, TD_SIMULATE_WRITE);
    if (json_path != NULL || csv_path == NULL)
        st = td_simout_write_unbalance_json(res, json_path, err);
    if (st == TD_OK && csv_path != NULL)
        st = td_simout_write_unbalance_csv(res, csv_path, err);
    td_unbalance_result_free(res);
    return st;
}
