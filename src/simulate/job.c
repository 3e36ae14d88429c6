/* simulate's jobs: model -> analysis -> outputs, see turbodiag/simulate.h. */
#define _POSIX_C_SOURCE 200809L
#include "turbodiag/simulate.h"

#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "turbodiag/fe.h"
#include "turbodiag/modal.h"
#include "turbodiag/rundir.h"
#include "turbodiag/simout.h"
#include "turbodiag/simrun.h"
#include "turbodiag/units.h"
#include "train.h"

/* Integration steps produced per call between cancellation checks and
 * output writes: 40 ms of simulated time at dt = 1e-5 s. */
#define JOB_BLOCK 4096

static const char *sensor_unit_file(td_sensor_kind k)
{
    switch (k) {
    case TD_SENSOR_DISPLACEMENT: return "m";
    case TD_SENSOR_VELOCITY: return "m_s";
    case TD_SENSOR_ACCELERATION: return "m_s2";
    case TD_SENSOR_KEYPHASOR: return "V";
    }
    return "";
}

/* FNV-1a, 64 bits: offset basis and prime of the published algorithm. */
#define JOB_FNV_OFFSET 0xcbf29ce484222325u
#define JOB_FNV_PRIME 0x100000001b3u

/* The noise seed of a machine: the one its file gives, else a hash of its
 * name (so that two machines, say a healthy and a damaged one, draw
 * independent noise as two real recordings would, and a rerun of one
 * draws the same), kept within 0..LONG_MAX so that it can be given back as
 * sensor_noise_seed. */
static long noise_seed(const td_machine *m)
{
    if (m->sim.sensor_noise_seed >= 0)
        return m->sim.sensor_noise_seed;
    uint64_t h = JOB_FNV_OFFSET;
    for (const unsigned char *p = (const unsigned char *)m->name; *p != '\0'; p++)
        h = (h ^ *p) * JOB_FNV_PRIME;
    return (long)(h & (uint64_t)LONG_MAX);
}

static const char *sensor_unit(td_sensor_kind k)
{
    switch (k) {
    case TD_SENSOR_DISPLACEMENT: return "m";
    case TD_SENSOR_VELOCITY: return "m/s";
    case TD_SENSOR_ACCELERATION: return "m/s2";
    case TD_SENSOR_KEYPHASOR: return "V";
    }
    return "";
}

/* A sensor name as a file name: letters, digits, '.', '_' and '-' stay,
 * anything else (blanks, slashes) becomes '_'. */
static void file_name(const char *name, char *out, size_t n)
{
    size_t i = 0;
    for (; name[i] != '\0' && i + 1 < n; i++) {
        char c = name[i];
        int ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                 c == '.' || c == '_' || c == '-';
        out[i] = ok ? c : '_';
    }
    out[i] = '\0';
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* A keyphasor sample at t_s: pulse_v while the shaft angle is within the
 * pulse, with each edge smoothed over sigma_s of time (a Gaussian, as the
 * anti-aliasing filter of a recorder leaves a pulse's edges) so that the
 * written signal is band-limited: its 50 % crossings are the exact edge
 * times, and the output resampler adds no ringing that would move them.
 * The smoothing is applied in shaft angle, sigma = speed * sigma_s, which
 * is the same while the speed changes little over sigma_s. */
static double keyphasor_value(const td_simrun_config *rc, const td_sensor *s, double t_s,
                              double sigma_s)
{
    double phi = td_simrun_angle_rad(rc, t_s) - s->kp_angle_rad;
    double rel = phi - TD_TWO_PI * floor(phi / TD_TWO_PI); /* [0, 2 pi) */
    double sig = fabs(td_simrun_speed_rad_s(rc, t_s)) * sigma_s;
    if (!(sig > 0))
        return rel < s->kp_width_rad ? s->kp_pulse_v : 0.0;
    /* This revolution's pulse and its neighbours' (their tails). */
    double v = 0.0, k = 1.0 / (sqrt(2.0) * sig);
    for (int j = -1; j <= 1; j++) {
        double r = rel - TD_TWO_PI * j;
        v += 0.5 * (erf(r * k) - erf((r - s->kp_width_rad) * k));
    }
    return s->kp_pulse_v * v;
}

const char *td_simulate_phase_name(td_simulate_phase phase)
{
    switch (phase) {
    case TD_SIMULATE_STATIC: return "static start";
    case TD_SIMULATE_WARMUP: return "warm-up";
    case TD_SIMULATE_RUN: return "integration";
    case TD_SIMULATE_WRITE: return "writing";
    case TD_SIMULATE_MODAL: return "eigenvalue solve";
    }
    return "run";
}

/* Where a time run stands, for the progress callback and the message of an
 * interruption. */
typedef struct job_state {
    const td_simulate_opts *opts;
    td_simulate_progress p;
} job_state;

static void job_phase(job_state *js, td_simulate_phase phase, double t_s)
{
    js->p.phase = phase;
    js->p.t_s = t_s;
    if (js->opts->progress != NULL)
        js->opts->progress(js->opts->progress_user, &js->p);
}

static int job_cancelled(const job_state *js)
{
    return js->opts->cancel != NULL && *js->opts->cancel != 0;
}

/* td_simrun's progress hook: the warm-up, then the written part. */
static void job_step_progress(void *user, double t_s)
{
    job_state *js = user;
    job_phase(js, t_s < js->p.warmup_s ? TD_SIMULATE_WARMUP : TD_SIMULATE_RUN, t_s);
}

td_status td_simulate_run(const td_machine *m, const td_simulate_opts *opts,
                          td_simulate_summary *summary, td_error *err)
{
    const td_simulation *sim = &m->sim;
    size_t ns = m->nsensors;
    if (ns == 0)
        return td_error_set(err, TD_EINVAL, "%s: no [sensor] sections: nothing to write", m->path);
    double t_start = now_s();
    td_status st = TD_OK;
    job_state js = {.opts = opts,
                    .p = {.phase = TD_SIMULATE_STATIC,
                          .warmup_s = sim->warmup_s,
                          .end_s = sim->warmup_s + sim->duration_s}};
    /* The folder first: a refused output costs no computing. */
    const char *inputs[1] = {m->path};
    td_rundir *rd = td_rundir_open(opts->out_dir, inputs, 1, err);
    if (rd == NULL)
        return err != NULL ? err->code : TD_EIO;
    const char *out = td_rundir_path(rd);
    td_model *md = NULL;
    td_simulate_train *tr = NULL;
    td_simulate_trainout *to = NULL;
    td_simrun *sr = NULL;
    td_simout *so = NULL;
    /* Probes after the sensors: with a toothed coupling its 10 DOFs and
     * their rates; then, for every run, each journal relative to its
     * pedestal (y, z), whose mean over the record summary.json reports. */
    const int toothed = m->coupling.kind == TD_COUPLING_TOOTHED;
    size_t ncoup = toothed ? 2 * TD_COUPLING_NDOF : 0;
    size_t jofs = ns + ncoup;
    size_t np = jofs + 2 * m->nbearings;
    td_simrun_probe *probes = calloc(np, sizeof *probes);
    td_simout_channel *ch = calloc(ns, sizeof *ch);
    char(*names)[TD_NAME_MAX] = calloc(ns, sizeof *names);
    char(*files)[TD_NAME_MAX + 8] = calloc(ns, sizeof *files);
    td_simout_run_sensor *rs = calloc(ns, sizeof *rs);
    td_simout_run_bearing *rb = calloc(m->nbearings ? m->nbearings : 1, sizeof *rb);
    const char **warn = calloc(m->nwarnings ? m->nwarnings : 1, sizeof *warn);
    td_simulate_range *jr = calloc(2 * m->nbearings + 1, sizeof *jr);
    double *block = malloc((size_t)JOB_BLOCK * np * sizeof *block);
    double *sens = malloc((size_t)JOB_BLOCK * ns * sizeof *sens);
    if (!probes || !ch || !names || !files || !rs || !rb || !warn || !jr || !block || !sens) {
        st = td_error_set(err, TD_ENOMEM, "out of memory");
        goto done;
    }

    if (toothed && sim->ramp) {
        st = td_error_set(err, TD_EINVAL,
                          "%s: a speed ramp (speed_end_rpm, ramp_rpm_per_s) is simulated for "
                          "linear trains; this one has a toothed coupling, whose packets, "
                          "torque and film bearings are set up for one speed",
                          m->path);
        goto done;
    }
    job_phase(&js, TD_SIMULATE_STATIC, 0.0);
    if (toothed) {
        tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, err);
        if (tr != NULL)
            tr->cancel = opts->cancel;
        if (tr == NULL || td_simulate_train_static(tr, m, err) != TD_OK) {
            st = err != NULL ? err->code : TD_EINVAL;
            goto done;
        }
        tr->timing = 1;
        md = tr->md;
        size_t k = ns;
        for (int kind = 0; kind < 2; kind++)
            for (int i = 0; i < TD_COUPLING_NDOF; i++, k++) {
                probes[k].dof = tr->cdof[i];
                probes[k].ref_dof = -1;
                probes[k].kind = kind == 0 ? TD_SENSOR_DISPLACEMENT : TD_SENSOR_VELOCITY;
            }
    } else {
        for (size_t b = 0; b < m->nbearings; b++)
            if (m->bearings[b].film) {
                st = td_error_set(err, TD_EINVAL,
                                  "%s:%d: bearing %s: model = film is simulated in trains with "
                                  "a toothed coupling; this machine has none, give model = "
                                  "linear",
                                  m->path, m->bearings[b].line, m->bearings[b].name);
                goto done;
            }
        md = td_model_build(m, err);
        if (md == NULL) {
            st = err != NULL ? err->code : TD_EINVAL;
            goto done;
        }
    }
    for (size_t b = 0, k = jofs; b < m->nbearings; b++)
        for (int d = 0; d < 2; d++, k++) {
            probes[k].dof = td_model_journal_dof(md, b, d);
            probes[k].ref_dof = td_model_pedestal_dof(md, b, d);
            probes[k].kind = TD_SENSOR_DISPLACEMENT;
            td_simulate_range_init(&jr[2 * b + (size_t)d]);
        }
    const long seed = noise_seed(m);
    for (size_t i = 0; i < ns; i++) {
        st = td_simrun_probe_from_sensor(md, &m->sensors[i], &probes[i], err);
        if (st != TD_OK)
            goto done;
        file_name(m->sensors[i].name, names[i], sizeof names[i]);
        snprintf(files[i], sizeof files[i], "%s.wav", names[i]);
        ch[i].name = names[i];
        ch[i].unit = sensor_unit_file(m->sensors[i].kind);
        /* Sensor i's stream: the machine's seed offset by i (splitmix64
         * in the seeding spreads neighbouring seeds apart). */
        ch[i].noise_rms_si = m->sensors[i].noise_rms_si;
        ch[i].noise_seed = (unsigned long long)seed + i;
    }

    /* Sample every step and leave the band limiting and the output rate to
     * the resampler: interpolating between steps would alias whatever the
     * model carries above the output Nyquist frequency. */
    double step_rate = 1.0 / sim->dt_s;
    td_simrun_config rc;
    td_simrun_config_init(&rc, m->speed_rad_s, sim->dt_s, step_rate);
    rc.settle_s = sim->warmup_s;
    rc.newton_tol = sim->newton_tol;
    rc.max_iter = sim->newton_max_iter;
    if (sim->ramp) {
        /* Steady at the start speed through the warm-up, then the ramp. */
        rc.speed_rad_s = isnan(sim->speed_start_rad_s) ? m->speed_rad_s : sim->speed_start_rad_s;
        rc.speed_end_rad_s = sim->speed_end_rad_s;
        rc.ramp_rad_s2 = sim->ramp_rad_s2;
        rc.ramp_start_s = sim->warmup_s;
    }
    if (toothed) {
        /* The coupling is a dense 10x10 nonlinear block on a constant
         * linear train: the integrator's low-rank path factors the train
         * once and iterates on the 10 coupling forces only. */
        rc.force = td_simulate_train_force;
        rc.force_user = tr;
        rc.jac_pattern = tr->jac;
        rc.block_dofs = tr->block;
        rc.block_n = tr->nblock;
        rc.f_extra_n = tr->f_torque_n;
        rc.q_start = tr->q_static;
    }
    rc.cancel = opts->cancel;
    if (opts->progress != NULL) {
        rc.progress = job_step_progress;
        rc.progress_user = &js;
    }
    sr = td_simrun_alloc(&rc, md, probes, np, err);
    if (sr == NULL) {
        st = err != NULL ? err->code : TD_EINVAL;
        goto done;
    }
    so = td_simout_open(out, ch, ns, step_rate, sim->output_rate_hz, err);
    if (so == NULL) {
        st = err != NULL ? err->code : TD_EIO;
        goto done;
    }
    if (toothed) {
        /* The coupling trace at no more than the output rate (it is a
         * plot of the motion, not a signal to resample). */
        int dec = (int)ceil(step_rate / sim->output_rate_hz - 1e-9);
        to = td_simulate_trainout_open(out, m, tr, sim->dt_s, dec, err);
        if (to == NULL) {
            st = err != NULL ? err->code : TD_EIO;
            goto done;
        }
    }
    size_t total = (size_t)llround(sim->duration_s * step_rate);
    job_phase(&js, sim->warmup_s > 0 ? TD_SIMULATE_WARMUP : TD_SIMULATE_RUN, 0.0);
    for (size_t done_n = 0; done_n < total;) {
        if (job_cancelled(&js)) {
            st = TD_EINTERRUPT;
            goto done;
        }
        size_t n = total - done_n < JOB_BLOCK ? total - done_n : JOB_BLOCK;
        st = td_simrun_run(sr, block, n, err);
        js.p.t_s = td_newmark_t(td_simrun_integrator(sr));
        if (st == TD_EINTERRUPT)
            goto done;
        if (st != TD_OK && tr != NULL && tr->film_fail >= 0)
            st = td_simulate_train_film_error(tr, m, err);
        else if (st == TD_EDIVERGED && err != NULL) {
            /* Name the state that blew up in the machine's own terms. */
            char what[256];
            int32_t bad = td_newmark_diverged_dof(td_simrun_integrator(sr));
            if (bad >= 0) {
                char old[TD_ERROR_MSG_MAX];
                memcpy(old, err->msg, sizeof old);
                snprintf(err->msg, sizeof err->msg, "%s: %s [%s]", m->path, old,
                         td_model_dof_describe(md, m, bad, what, sizeof what));
            }
        }
        if (st != TD_OK)
            goto done;
        for (size_t k = 0; k < n; k++) {
            const double *fr = block + k * np;
            memcpy(sens + k * ns, fr, ns * sizeof *sens);
            for (size_t i = 0; i < ns; i++)
                if (m->sensors[i].kind == TD_SENSOR_KEYPHASOR)
                    sens[k * ns + i] = keyphasor_value(
                        &rc, &m->sensors[i], sim->warmup_s + (double)(done_n + k) / step_rate,
                        1.0 / sim->output_rate_hz);
            for (size_t j = 0; j < 2 * m->nbearings; j++)
                td_simulate_range_add(&jr[j], fr[jofs + j]);
            if (to != NULL) {
                double t = sim->warmup_s + (double)(done_n + k) / step_rate;
                st = td_simulate_trainout_push(to, t, fr + ns, fr + ns + TD_COUPLING_NDOF, err);
                if (st != TD_OK)
                    goto done;
            }
        }
        st = td_simout_push(so, sens, n, err);
        if (st != TD_OK)
            goto done;
        done_n += n;
    }

    job_phase(&js, TD_SIMULATE_WRITE, js.p.end_s);
    /* Static journal positions relative to the pedestals: what proximity
     * probes read as the average shaft position in the bearing. */
    const double *qs = td_simrun_static_q(sr);
    for (size_t b = 0; b < m->nbearings; b++) {
        double pos[2];
        for (int d = 0; d < 2; d++) {
            int32_t j = td_model_journal_dof(md, b, d), p = td_model_pedestal_dof(md, b, d);
            pos[d] = (j >= 0 ? qs[j] : NAN) - (p >= 0 ? qs[p] : 0.0);
        }
        const td_simulate_range *y = &jr[2 * b], *z = &jr[2 * b + 1];
        rb[b].name = m->bearings[b].name;
        rb[b].model = m->bearings[b].film ? "film" : "linear";
        rb[b].radial_clearance_m = m->bearings[b].radial_clearance_m;
        for (int k = 0; k < 4; k++) {
            rb[b].k_n_m[k] = m->bearings[b].k_n_m[k / 2][k % 2];
            rb[b].c_n_s_m[k] = m->bearings[b].c_n_s_m[k / 2][k % 2];
        }
        for (size_t i = 0; tr != NULL && i < tr->nfilm; i++)
            if (tr->film_bearing[i] == b &&
                td_simulate_train_film_coefficients(tr, i, rb[b].k_n_m, rb[b].c_n_s_m) != TD_OK)
                for (int k = 0; k < 4; k++)
                    rb[b].k_n_m[k] = rb[b].c_n_s_m[k] = NAN;
        rb[b].static_y_m = pos[0];
        rb[b].static_z_m = pos[1];
        rb[b].mean_y_m = td_simulate_range_mean(y);
        rb[b].mean_z_m = td_simulate_range_mean(z);
        rb[b].pp_y_m = td_simulate_range_pp(y);
        rb[b].pp_z_m = td_simulate_range_pp(z);
        rb[b].amp_y_m = td_simulate_range_amp(y);
        rb[b].amp_z_m = td_simulate_range_amp(z);
    }
    td_simout_run_semi semis[TD_TRAINOUT_SEMI];
    size_t nsemis = 0;
    if (to != NULL) {
        td_simulate_range sr_semi[TD_TRAINOUT_SEMI];
        const char *sn[TD_TRAINOUT_SEMI];
        td_simulate_trainout_semi(to, sr_semi, sn);
        for (; nsemis < TD_TRAINOUT_SEMI; nsemis++) {
            semis[nsemis].name = sn[nsemis];
            semis[nsemis].mean_m = td_simulate_range_mean(&sr_semi[nsemis]);
            semis[nsemis].pp_m = td_simulate_range_pp(&sr_semi[nsemis]);
            semis[nsemis].amp_m = td_simulate_range_amp(&sr_semi[nsemis]);
        }
    }
    for (size_t i = 0; i < ns; i++) {
        rs[i].name = m->sensors[i].name;
        rs[i].kind = td_sensor_kind_name(m->sensors[i].kind);
        rs[i].site = td_sensor_site_name(m->sensors[i].site);
        rs[i].unit = sensor_unit(m->sensors[i].kind);
        rs[i].file = files[i];
        rs[i].noise_key = td_sensor_noise_key(m->sensors[i].kind);
        rs[i].noise_rms_si = m->sensors[i].noise_rms_si;
    }
    for (size_t i = 0; i < m->nwarnings; i++)
        warn[i] = m->warnings[i];

    const td_newmark *nm = td_simrun_integrator(sr);
    td_simulate_summary sum = {
        .n_dof = md->n_dof,
        .steps = td_newmark_total_steps(nm),
        .newton_iterations = td_newmark_total_iterations(nm),
        .factorizations = td_newmark_total_factorizations(nm),
    };
    /* The sensor files are committed first, then the summary that
     * describes them: a summary.json never names files that are missing. */
    char path[8192];
    snprintf(path, sizeof path, "%s/summary.json", out);
    td_simout *so_commit = so;
    so = NULL;
    st = td_simout_commit(so_commit, &sum.output_frames, err);
    if (st == TD_OK && job_cancelled(&js))
        st = TD_EINTERRUPT;
    if (st != TD_OK)
        goto done;
    sum.wall_s = now_s() - t_start;
    if (to != NULL) {
        td_simulate_trainout_run run = {
            .wall_s = sum.wall_s,
            .simulated_s = sim->warmup_s + sim->duration_s,
            .steps = (long)sum.steps,
            .newton_iterations = (long)sum.newton_iterations,
            .factorizations = (long)sum.factorizations,
            .coupling_eval_s = tr->eval_s,
            .coupling_evals = tr->evals,
            .static_iterations = tr->static_iterations,
            .journal = jr,
        };
        td_simulate_trainout *to_commit = to;
        to = NULL;
        st = td_simulate_trainout_commit(to_commit, &run, err);
        if (st == TD_OK && job_cancelled(&js))
            st = TD_EINTERRUPT;
        if (st != TD_OK)
            goto done;
    }
    td_simout_run rep = {
        .machine_name = m->name,
        .machine_path = m->path,
        .speed_rpm = td_rad_s_to_rpm(m->speed_rad_s),
        .dt_s = sim->dt_s,
        .duration_s = sim->duration_s,
        .warmup_s = sim->warmup_s,
        .output_rate_hz = sim->output_rate_hz,
        .sensor_noise_seed = seed,
        .n_dof = sum.n_dof,
        .steps = sum.steps,
        .newton_iterations = sum.newton_iterations,
        .factorizations = sum.factorizations,
        .output_frames = sum.output_frames,
        .wall_s = sum.wall_s,
        .nsensors = ns,
        .sensors = rs,
        .nbearings = m->nbearings,
        .bearings = rb,
        .nsemis = nsemis,
        .semis = semis,
        .nwarnings = m->nwarnings,
        .warnings = warn,
        .ramp = sim->ramp,
        .ramp_start_rpm = td_rad_s_to_rpm(rc.speed_rad_s),
        .ramp_end_rpm = td_rad_s_to_rpm(rc.speed_end_rad_s),
        .ramp_rpm_per_s = td_rad_s_to_rpm(rc.ramp_rad_s2),
        .ramp_start_s = rc.ramp_start_s,
    };
    st = td_simout_write_run_json(&rep, path, err);
    if (st == TD_OK) {
        /* The one switch that makes the run visible (it frees rd). */
        td_rundir *rd_commit = rd;
        rd = NULL;
        st = td_rundir_commit(rd_commit, opts->cancel, err);
    }
    if (st == TD_OK && summary != NULL)
        *summary = sum;
done:
    if (st == TD_EINTERRUPT && (js.p.phase == TD_SIMULATE_WARMUP || js.p.phase == TD_SIMULATE_RUN))
        js.p.phase = js.p.t_s < js.p.warmup_s ? TD_SIMULATE_WARMUP : TD_SIMULATE_RUN;
    if (st == TD_EINTERRUPT)
        td_error_set(err, TD_EINTERRUPT,
                     "%s: interrupted during the %s at t = %.6g s of %.6g s; %s left as it was",
                     m->path, td_simulate_phase_name(js.p.phase), js.p.t_s, js.p.end_s,
                     opts->out_dir);
    td_rundir_rename_in_message(rd, err);
    td_simout_abort(so);
    td_simulate_trainout_abort(to);
    td_rundir_abort(rd);
    td_simrun_free(sr);
    if (tr != NULL)
        td_simulate_train_free(tr);
    else
        td_model_free(md);
    free(probes);
    free(sens);
    free(ch);
    free(names);
    free(files);
    free(rs);
    free(rb);
    free(warn);
    free(jr);
    free(block);
    return st;
}

static const char *whirl_name(td_whirl w)
{
    switch (w) {
    case TD_WHIRL_FORWARD: return "forward";
    case TD_WHIRL_BACKWARD: return "backward";
    case TD_WHIRL_MIXED: return "mixed";
    case TD_WHIRL_NONE: return "none";
    }
    return "mixed";
}

static void to_report_mode(const td_mode *in, size_t id, double mac, td_simout_mode *out)
{
    out->id = id;
    out->freq_hz = in->freq_hz;
    out->undamped_hz = in->undamped_hz;
    out->damping_ratio = in->damping_ratio;
    out->log_dec = in->log_dec;
    out->whirl = whirl_name(in->whirl);
    out->forward_share = in->forward_share;
    out->type = in->kind == TD_MODE_TORSIONAL ? "torsional" : "lateral";
    out->mac = mac;
    out->stable = !td_modal_unstable(in);
}

/* The model for modal analysis: the toothed coupling enters as its
 * equivalent linear stiffness (the packets in contact on the loaded flank),
 * any other train as built.  *tr is set when the train owns the model;
 * free with free_modal_model(). */
static td_model *modal_model(const td_machine *m, td_simulate_train **tr, td_error *err)
{
    *tr = NULL;
    if (m->coupling.kind == TD_COUPLING_TOOTHED) {
        *tr = td_simulate_train_alloc(m, TD_TRAIN_LINEAR, err);
        return *tr != NULL ? (*tr)->md : NULL;
    }
    return td_model_build(m, err);
}

static void free_modal_model(td_model *md, td_simulate_train *tr)
{
    if (tr != NULL)
        td_simulate_train_free(tr);
    else
        td_model_free(md);
}

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void add_warning(td_simulate_modal_summary *sum, const char *fmt, ...)
{
    if (sum->nwarnings >= TD_SIMULATE_MAX_WARNINGS)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(sum->warnings[sum->nwarnings++], TD_SIMULATE_WARNING_MAX, fmt, ap);
    va_end(ap);
}

static const char *mode_kind_name(const td_mode *md)
{
    return md->kind == TD_MODE_TORSIONAL ? "torsional" : "lateral";
}

/* A phase report and the cancellation check of the modal jobs. */
static void modal_phase(const td_simulate_opts *opts, td_simulate_phase phase)
{
    if (opts != NULL && opts->progress != NULL) {
        td_simulate_progress p = {.phase = phase};
        opts->progress(opts->progress_user, &p);
    }
}

static td_status modal_cancelled(const td_machine *m, const td_simulate_opts *opts,
                                 const char *what, td_error *err)
{
    if (opts != NULL && opts->cancel != NULL && *opts->cancel)
        return td_error_set(err, TD_EINTERRUPT, "%s: interrupted during the %s; nothing written",
                            m->path, what);
    return TD_OK;
}

td_status td_simulate_modal(const td_machine *m, double speed_rad_s,
                            const td_simulate_modal_opts *mopts, const char *path,
                            const td_simulate_opts *opts, td_simulate_modal_summary *summary,
                            td_error *err)
{
    double t0 = now_s();
    modal_phase(opts, TD_SIMULATE_MODAL);
    td_simulate_modal_summary local, *sum = summary != NULL ? summary : &local;
    memset(sum, 0, sizeof *sum);
    size_t want = mopts != NULL && mopts->nmodes > 0 ? mopts->nmodes : TD_SIMULATE_MODAL_MODES;
    td_modal_method method = mopts != NULL ? (td_modal_method)mopts->method : TD_MODAL_AUTO;
    td_simulate_train *tr = NULL;
    td_model *md = modal_model(m, &tr, err);
    if (md == NULL)
        return err != NULL ? err->code : TD_EINVAL;
    td_modal *mo = td_modal_alloc_method(md, method, err);
    td_status st = mo != NULL ? TD_OK : (err != NULL ? err->code : TD_EINVAL);
    td_mode *modes = calloc(want, sizeof *modes);
    td_simout_mode *rm = calloc(want, sizeof *rm);
    const char *wp[TD_SIMULATE_MAX_WARNINGS];
    size_t n = 0;
    if (st == TD_OK && (!modes || !rm))
        st = td_error_set(err, TD_ENOMEM, "modal: out of memory for %zu modes", want);
    if (st == TD_OK)
        st = td_modal_solve(mo, speed_rad_s, modes, want, &n, err);
    if (st == TD_OK)
        st = modal_cancelled(m, opts, "modal analysis", err);
    if (st == TD_OK) {
        const double rpm = td_rad_s_to_rpm(speed_rad_s);
        sum->method = td_modal_method_name(td_modal_last_method(mo));
        sum->modes_requested = want;
        sum->modes_found = n;
        if (n < want)
            add_warning(sum, "%zu modes asked for, the model has %zu (every oscillating root "
                             "of its %d DOFs)",
                        want, n, md->n_dof);
        for (size_t i = 0; i < n; i++) {
            to_report_mode(&modes[i], i + 1, NAN, &rm[i]);
            if (td_modal_unstable(&modes[i])) {
                sum->nunstable++;
                add_warning(sum,
                            "mode %zu (%.3f Hz, %s whirl, %s) is unstable at %.0f rpm: damping "
                            "ratio %.5f, log dec %.4f",
                            i + 1, modes[i].freq_hz, whirl_name(modes[i].whirl),
                            mode_kind_name(&modes[i]), rpm, modes[i].damping_ratio,
                            modes[i].log_dec);
            }
        }
        for (size_t i = 0; i < sum->nwarnings; i++)
            wp[i] = sum->warnings[i];
        td_simout_modal rep = {
            .machine_name = m->name,
            .speed_rpm = rpm,
            .method = sum->method,
            .modes_requested = want,
            .modes_found = n,
            .modes = rm,
            .nmodes = n,
            .warnings = wp,
            .nwarnings = sum->nwarnings,
        };
        modal_phase(opts, TD_SIMULATE_WRITE);
        st = td_simout_write_modes_json(&rep, path, err);
    }
    sum->wall_s = now_s() - t0;
    free(modes);
    free(rm);
    td_modal_free(mo);
    free_modal_model(md, tr);
    return st;
}

/* Crossings and onsets reported at most. */
#define JOB_MAX_CRITICAL 256
#define JOB_MAX_ONSETS 32
/* Onset bisection stops when the bracket is this fraction of the speed:
 * 0.3 rpm at 3000 rpm, far inside the 2 % an engineer reads it to. */
#define JOB_ONSET_REL_TOL 1e-4

static int has_film_bearing(const td_machine *m)
{
    for (size_t b = 0; b < m->nbearings; b++)
        if (m->bearings[b].film)
            return 1;
    return 0;
}

/* The solver behind the Campbell diagram.  Film bearings change with the
 * speed (the journal's place, hence its eight coefficients), so each speed
 * gets its own linearised train (the machine as described, run at that
 * speed with the same power, so the torque P / Omega of that speed);
 * otherwise one model and one workspace serve every speed. */
typedef struct campbell_solver {
    const td_machine *m;
    const td_simulate_opts *opts; /* its cancel flag is read before each solve */
    td_modal_method method;
    int per_speed;
    td_simulate_train *tr;
    td_model *md;
    td_modal *mo;
    const char *method_used;
} campbell_solver;

static void campbell_solver_drop(campbell_solver *cs)
{
    td_modal_free(cs->mo);
    if (cs->md != NULL)
        free_modal_model(cs->md, cs->tr);
    cs->mo = NULL;
    cs->md = NULL;
    cs->tr = NULL;
}

static td_status campbell_solve(void *user, double speed_rad_s, const td_modal **solved,
                                td_mode *modes, size_t max_modes, size_t *n, td_error *err)
{
    campbell_solver *cs = user;
    td_status cst = modal_cancelled(cs->m, cs->opts, "Campbell diagram", err);
    if (cst != TD_OK)
        return cst;
    if (cs->per_speed || cs->mo == NULL) {
        campbell_solver_drop(cs);
        td_machine at = *cs->m; /* read-only shallow copy: only the speed differs */
        if (cs->per_speed)
            at.speed_rad_s = speed_rad_s;
        cs->md = modal_model(&at, &cs->tr, err);
        cs->mo = cs->md != NULL ? td_modal_alloc_method(cs->md, cs->method, err) : NULL;
        if (cs->mo == NULL) {
            td_status st = err != NULL ? err->code : TD_EINVAL;
            campbell_solver_drop(cs);
            td_error_prefix(err, "campbell at %.6g rpm: ", td_rad_s_to_rpm(speed_rad_s));
            return st;
        }
    }
    td_status st = td_modal_solve(cs->mo, speed_rad_s, modes, max_modes, n, err);
    if (st != TD_OK) {
        td_error_prefix(err, "campbell at %.6g rpm: ", td_rad_s_to_rpm(speed_rad_s));
        return st;
    }
    cs->method_used = td_modal_method_name(td_modal_last_method(cs->mo));
    *solved = cs->mo;
    return TD_OK;
}

td_status td_simulate_campbell(const td_machine *m, double lo_rad_s, double hi_rad_s,
                               size_t nsteps, const td_simulate_modal_opts *mopts,
                               const char *path, const td_simulate_opts *opts,
                               td_simulate_modal_summary *summary,
                               td_error *err)
{
    double t0 = now_s();
    td_simulate_modal_summary local, *sum = summary != NULL ? summary : &local;
    memset(sum, 0, sizeof *sum);
    if (nsteps < 2 || !(lo_rad_s >= 0.0) || !(hi_rad_s > lo_rad_s))
        return td_error_set(err, TD_EINVAL,
                            "campbell: need 0 <= low < high speed and >= 2 steps (got %g to %g "
                            "rad/s in %zu)",
                            lo_rad_s, hi_rad_s, nsteps);
    const size_t want =
        mopts != NULL && mopts->nmodes > 0 ? mopts->nmodes : TD_SIMULATE_CAMPBELL_MODES;
    static const double one_x = 1.0;
    const double *orders = mopts != NULL && mopts->norders > 0 ? mopts->orders : &one_x;
    const size_t norders = mopts != NULL && mopts->norders > 0 ? mopts->norders : 1;
    campbell_solver cs = {
        .m = m,
        .opts = opts,
        .method = mopts != NULL ? (td_modal_method)mopts->method : TD_MODAL_AUTO,
        .per_speed = has_film_bearing(m),
    };
    modal_phase(opts, TD_SIMULATE_MODAL);
    td_status st = TD_OK;
    td_campbell *cb = NULL;
    double *rpm = malloc(nsteps * sizeof *rpm);
    td_mode *modes = calloc(want, sizeof *modes);
    td_campbell_crossing *cx = calloc(JOB_MAX_CRITICAL, sizeof *cx);
    td_simout_critical *rc = calloc(JOB_MAX_CRITICAL, sizeof *rc);
    td_campbell_onset on[JOB_MAX_ONSETS];
    td_simout_onset ro[JOB_MAX_ONSETS];
    td_simout_mode *rt = NULL;
    size_t nc = 0, non = 0;
    if (!rpm || !modes || !cx || !rc) {
        st = td_error_set(err, TD_ENOMEM, "campbell: out of memory");
        goto done;
    }
    sum->modes_requested = want;
    sum->modes_found = want;
    for (size_t s = 0; s < nsteps && st == TD_OK; s++) {
        double speed = lo_rad_s + (hi_rad_s - lo_rad_s) * (double)s / (double)(nsteps - 1);
        rpm[s] = td_rad_s_to_rpm(speed);
        const td_modal *w = NULL;
        size_t n = 0;
        st = campbell_solve(&cs, speed, &w, modes, want, &n, err);
        if (st == TD_OK && cb == NULL) {
            cb = td_campbell_alloc(td_modal_n_dof(w), err);
            if (cb == NULL)
                st = err != NULL ? err->code : TD_ENOMEM;
        }
        if (st == TD_OK)
            st = td_campbell_add(cb, speed, w, modes, n, err);
        if (n < sum->modes_found)
            sum->modes_found = n;
    }
    if (st != TD_OK)
        goto done;
    sum->method = cs.method_used;
    if (sum->modes_found < want)
        add_warning(sum, "%zu modes asked for per speed, at least one speed has only %zu",
                    want, sum->modes_found);
    /* Crossings of every order line by every track. */
    for (size_t o = 0; o < norders && nc < JOB_MAX_CRITICAL; o++)
        nc += td_campbell_crossings(cb, orders[o], cx + nc, JOB_MAX_CRITICAL - nc);
    for (size_t i = 0; i < nc; i++) {
        rc[i].speed_rpm = td_rad_s_to_rpm(cx[i].speed_rad_s);
        rc[i].order = cx[i].order;
        to_report_mode(&cx[i].mode, cx[i].track + 1, NAN, &rc[i].mode);
    }
    /* Crossings of several orders come out per order: one list by speed. */
    for (size_t i = 1; i < nc; i++)
        for (size_t j = i; j > 0 && rc[j].speed_rpm < rc[j - 1].speed_rpm; j--) {
            td_simout_critical t = rc[j];
            rc[j] = rc[j - 1];
            rc[j - 1] = t;
        }
    sum->ncritical = nc;
    /* Onsets of instability, bisected on the solver. */
    non = td_campbell_onsets(cb, on, JOB_MAX_ONSETS);
    for (size_t i = 0; i < non && st == TD_OK; i++) {
        if (mopts == NULL || mopts->refine_onsets)
            st = td_campbell_refine_onset(cb, &on[i], campbell_solve, &cs, want,
                                          JOB_ONSET_REL_TOL, err);
        ro[i].speed_rpm = td_rad_s_to_rpm(on[i].speed_rad_s);
        ro[i].bracket_lo_rpm = td_rad_s_to_rpm(on[i].lo_rad_s);
        ro[i].bracket_hi_rpm = td_rad_s_to_rpm(on[i].hi_rad_s);
        ro[i].method = on[i].refined                      ? "bisection"
                       : on[i].hi_rad_s > on[i].lo_rad_s ? "interpolated"
                                                          : "below_range";
        to_report_mode(&on[i].mode, on[i].track + 1, NAN, &ro[i].mode);
        const double run_rpm = td_rad_s_to_rpm(m->speed_rad_s);
        if (on[i].hi_rad_s > on[i].lo_rad_s)
            add_warning(sum,
                        "mode %zu (%.3f Hz, %s whirl, %s) becomes unstable at %.1f rpm "
                        "(damping ratio crosses zero; %s)%s",
                        on[i].track + 1, on[i].mode.freq_hz, whirl_name(on[i].mode.whirl),
                        mode_kind_name(&on[i].mode), ro[i].speed_rpm, ro[i].method,
                        ro[i].speed_rpm <= run_rpm ? ": below the running speed" : "");
        else
            add_warning(sum,
                        "mode %zu (%.3f Hz, %s whirl, %s) is unstable already at %.1f rpm, "
                        "the low end of the range (damping ratio %.5f, log dec %.4f)",
                        on[i].track + 1, on[i].mode.freq_hz, whirl_name(on[i].mode.whirl),
                        mode_kind_name(&on[i].mode), ro[i].speed_rpm,
                        on[i].mode.damping_ratio, on[i].mode.log_dec);
    }
    if (st != TD_OK)
        goto done;
    sum->nonsets = non;
    const size_t nt = td_campbell_ntracks(cb);
    rt = calloc(nsteps * (nt ? nt : 1), sizeof *rt);
    if (rt == NULL) {
        st = td_error_set(err, TD_ENOMEM, "campbell: out of memory");
        goto done;
    }
    for (size_t s = 0; s < nsteps; s++)
        for (size_t t = 0; t < nt; t++) {
            const td_mode *md = td_campbell_mode(cb, s, t);
            if (md != NULL)
                to_report_mode(md, t + 1, td_campbell_mac(cb, s, t), &rt[s * nt + t]);
            else
                rt[s * nt + t].freq_hz = NAN;
        }
    td_simout_campbell rep = {
        .nspeeds = nsteps,
        .ntracks = nt,
        .speeds_rpm = rpm,
        .table = rt,
        .crit = rc,
        .ncrit = nc,
        .onsets = ro,
        .nonsets = non,
    };
    modal_phase(opts, TD_SIMULATE_WRITE);
    st = td_simout_write_campbell_csv(&rep, path, err);
    if (st == TD_OK && mopts != NULL && mopts->html_path != NULL)
        st = td_simout_write_campbell_html(&rep, m->name, orders, norders, mopts->html_path,
                                           err);
done:
    sum->wall_s = now_s() - t0;
    campbell_solver_drop(&cs);
    td_campbell_free(cb);
    free(rpm);
    free(modes);
    free(cx);
    free(rc);
    free(rt);
    return st;
}
