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

/* One time run: its inputs, the objects it builds and the buffers they
 * share across the stages of td_simulate_run (set up, model and static
 * start, integrator, run, outputs).  Everything is released by
 * job_close. */
typedef struct job {
    const td_machine *m;
    const td_simulate_opts *opts;
    job_state js;
    double t_start;
    td_rundir *rd;
    const char *out;
    td_fe_model *md;               /* owned by tr when there is one            */
    td_simulate_train *tr;      /* with a toothed coupling or film bearings */
    td_simulate_trainout *to;   /* with a toothed coupling                  */
    td_simrun *sr;
    td_simout *so;
    td_simrun_config rc;
    long seed;
    double step_rate;
    /* Probes: the sensors, then with a toothed coupling its 10 DOFs and
     * their rates, then for every run each journal relative to its
     * pedestal (y, z), whose mean over the record summary.json reports. */
    size_t ns, jofs, np;
    td_simrun_probe *probes;
    td_simout_channel *ch;
    char (*names)[TD_NAME_MAX];
    char (*files)[TD_NAME_MAX + 8];
    td_simout_run_sensor *rs;
    td_simout_run_bearing *rb;
    const char **warn;
    td_simulate_range *jr;
    double *block, *sens;
} job;

/* Stage 1: the output folder first (a refused output costs no computing),
 * then the buffers. */
static td_status job_open(job *j, td_error *err)
{
    const td_machine *m = j->m;
    const int toothed = m->coupling.kind == TD_COUPLING_TOOTHED;
    const char *inputs[1] = {m->path};
    j->rd = td_rundir_open(j->opts->out_dir, inputs, 1, err);
    if (j->rd == NULL)
        return err != NULL ? err->code : TD_EIO;
    j->out = td_rundir_path(j->rd);
    j->ns = m->nsensors;
    j->jofs = j->ns + (toothed ? 2 * TD_COUPLING_NDOF : 0);
    j->np = j->jofs + 2 * m->nbearings;
    const size_t ns = j->ns;
    j->probes = calloc(j->np, sizeof *j->probes);
    j->ch = calloc(ns, sizeof *j->ch);
    j->names = calloc(ns, sizeof *j->names);
    j->files = calloc(ns, sizeof *j->files);
    j->rs = calloc(ns, sizeof *j->rs);
    j->rb = calloc(m->nbearings ? m->nbearings : 1, sizeof *j->rb);
    j->warn = calloc(m->nwarnings ? m->nwarnings : 1, sizeof *j->warn);
    j->jr = calloc(2 * m->nbearings + 1, sizeof *j->jr);
    j->block = malloc((size_t)JOB_BLOCK * j->np * sizeof *j->block);
    j->sens = malloc((size_t)JOB_BLOCK * ns * sizeof *j->sens);
    if (!j->probes || !j->ch || !j->names || !j->files || !j->rs || !j->rb || !j->warn ||
        !j->jr || !j->block || !j->sens)
        return td_error_set(err, TD_ENOMEM, "out of memory");
    return TD_OK;
}

/* Stage 2: the model, with the force elements and their static
 * equilibrium when the machine has any (a toothed coupling, film
 * bearings), and the probes and channels of the sensors. */
static td_status job_model(job *j, td_error *err)
{
    const td_machine *m = j->m;
    const td_simulation *sim = &m->sim;
    if (m->coupling.kind == TD_COUPLING_TOOTHED && sim->ramp)
        return td_error_set(err, TD_EINVAL,
                            "%s: a speed ramp (speed_end_rpm, ramp_rpm_per_s) is simulated for "
                            "linear trains; this one has a toothed coupling, whose packets, "
                            "torque and film bearings are set up for one speed",
                            m->path);
    for (size_t b = 0; b < m->nbearings && sim->ramp; b++)
        if (m->bearings[b].film)
            return td_error_set(err, TD_EINVAL,
                                "%s:%d: bearing %s: a speed ramp (speed_end_rpm, "
                                "ramp_rpm_per_s) is simulated on linear bearings; model = film "
                                "is set up for one speed (its static place and film)",
                                m->path, m->bearings[b].line, m->bearings[b].name);
    job_phase(&j->js, TD_SIMULATE_STATIC, 0.0);
    if (td_simulate_train_needed(m)) {
        j->tr = td_simulate_train_alloc(m, TD_TRAIN_NONLINEAR, err);
        if (j->tr != NULL)
            j->tr->cancel = j->opts->cancel;
        if (j->tr == NULL || td_simulate_train_static(j->tr, m, err) != TD_OK)
            return err != NULL ? err->code : TD_EINVAL;
        j->tr->timing = 1;
        j->md = j->tr->md;
        size_t k = j->ns;
        for (int kind = 0; kind < 2 && j->tr->toothed; kind++)
            for (int i = 0; i < TD_COUPLING_NDOF; i++, k++) {
                j->probes[k].dof = j->tr->cdof[i];
                j->probes[k].ref_dof = -1;
                j->probes[k].kind = kind == 0 ? TD_SENSOR_DISPLACEMENT : TD_SENSOR_VELOCITY;
            }
    } else {
        j->md = td_fe_model_build(m, err);
        if (j->md == NULL)
            return err != NULL ? err->code : TD_EINVAL;
    }
    const td_fe_model *md = j->md;
    for (size_t b = 0, k = j->jofs; b < m->nbearings; b++)
        for (int d = 0; d < 2; d++, k++) {
            j->probes[k].dof = td_fe_model_journal_dof(md, b, d);
            j->probes[k].ref_dof = td_fe_model_pedestal_dof(md, b, d);
            j->probes[k].kind = TD_SENSOR_DISPLACEMENT;
            td_simulate_range_init(&j->jr[2 * b + (size_t)d]);
        }
    j->seed = noise_seed(m);
    for (size_t i = 0; i < j->ns; i++) {
        td_status st = td_simrun_probe_from_sensor(md, &m->sensors[i], &j->probes[i], err);
        if (st != TD_OK)
            return st;
        file_name(m->sensors[i].name, j->names[i], sizeof j->names[i]);
        snprintf(j->files[i], sizeof j->files[i], "%s.wav", j->names[i]);
        j->ch[i].name = j->names[i];
        j->ch[i].unit = sensor_unit_file(m->sensors[i].kind);
        /* Sensor i's stream: the machine's seed offset by i (splitmix64
         * in the seeding spreads neighbouring seeds apart). */
        j->ch[i].noise_rms_si = m->sensors[i].noise_rms_si;
        j->ch[i].noise_seed = (unsigned long long)j->seed + i;
    }
    return TD_OK;
}

/* Stage 3: the integrator and the output streams. */
static td_status job_integrator(job *j, td_error *err)
{
    const td_machine *m = j->m;
    const td_simulation *sim = &m->sim;
    td_simulate_train *tr = j->tr;
    td_simrun_config *rc = &j->rc;
    /* Sample every step and leave the band limiting and the output rate to
     * the resampler: interpolating between steps would alias whatever the
     * model carries above the output Nyquist frequency. */
    j->step_rate = 1.0 / sim->dt_s;
    td_simrun_config_init(rc, m->speed_rad_s, sim->dt_s, j->step_rate);
    rc->settle_s = sim->warmup_s;
    rc->newton_tol = sim->newton_tol;
    rc->max_iter = sim->newton_max_iter;
    if (sim->ramp) {
        /* Steady at the start speed through the warm-up, then the ramp. */
        rc->speed_rad_s = isnan(sim->speed_start_rad_s) ? m->speed_rad_s : sim->speed_start_rad_s;
        rc->speed_end_rad_s = sim->speed_end_rad_s;
        rc->ramp_rad_s2 = sim->ramp_rad_s2;
        rc->ramp_start_s = sim->warmup_s;
    }
    if (tr != NULL) {
        /* The elements (the coupling, the films) are a dense nonlinear
         * block on a constant linear train: the integrator's low-rank path
         * factors the train once and iterates on the block's forces only. */
        td_simulate_train_simrun(tr, rc);
    }
    rc->cancel = j->opts->cancel;
    if (j->opts->progress != NULL) {
        rc->progress = job_step_progress;
        rc->progress_user = &j->js;
    }
    j->sr = td_simrun_alloc(rc, j->md, j->probes, j->np, err);
    if (j->sr == NULL)
        return err != NULL ? err->code : TD_EINVAL;
    j->so = td_simout_open(j->out, j->ch, j->ns, j->step_rate, sim->output_rate_hz, err);
    if (j->so == NULL)
        return err != NULL ? err->code : TD_EIO;
    if (tr != NULL && tr->toothed) {
        /* The coupling trace at no more than the output rate (it is a
         * plot of the motion, not a signal to resample). */
        int dec = (int)ceil(j->step_rate / sim->output_rate_hz - 1e-9);
        j->to = td_simulate_trainout_open(j->out, m, tr, sim->dt_s, dec, err);
        if (j->to == NULL)
            return err != NULL ? err->code : TD_EIO;
    }
    return TD_OK;
}

/* After a failed block of steps: the element's own message when one
 * failed (naming the bearing), else the diverged state named in the
 * machine's terms. */
static td_status job_step_error(job *j, td_status st, td_error *err)
{
    if (j->tr != NULL && j->tr->fail_rc != 0)
        return td_simulate_train_error(j->tr, err);
    if (st == TD_EDIVERGED && err != NULL) {
        char what[256];
        int32_t bad = td_newmark_diverged_dof(td_simrun_integrator(j->sr));
        if (bad >= 0) {
            char old[TD_ERROR_MSG_MAX];
            memcpy(old, err->msg, sizeof old);
            snprintf(err->msg, sizeof err->msg, "%s: %s [%s]", j->m->path, old,
                     td_fe_model_dof_describe(j->md, j->m, bad, what, sizeof what));
        }
    }
    return st;
}

/* Stage 4: the run, JOB_BLOCK steps at a time between cancellation checks
 * and output writes.  With the coupling outputs a block runs in pieces
 * that each end at a coupling.csv row: the toothed element keeps the
 * per-packet states of that row's step (td_simulate_trainout_arm), and the
 * row is pushed before the next step replaces them. */
static td_status job_integrate(job *j, td_error *err)
{
    const td_machine *m = j->m;
    const td_simulation *sim = &m->sim;
    const size_t ns = j->ns, np = j->np;
    size_t total = (size_t)llround(sim->duration_s * j->step_rate);
    job_phase(&j->js, sim->warmup_s > 0 ? TD_SIMULATE_WARMUP : TD_SIMULATE_RUN, 0.0);
    for (size_t done_n = 0; done_n < total;) {
        if (job_cancelled(&j->js))
            return TD_EINTERRUPT;
        size_t n = total - done_n < JOB_BLOCK ? total - done_n : JOB_BLOCK;
        for (size_t k0 = 0; k0 < n;) {
            size_t len = n - k0;
            if (j->to != NULL) {
                size_t r = (size_t)td_simulate_trainout_until_row(j->to);
                if (r < len) {
                    len = r + 1;
                    td_simulate_trainout_arm(j->to, sim->warmup_s + (double)(done_n + k0 + r) /
                                                                       j->step_rate);
                }
            }
            td_status st = td_simrun_run(j->sr, j->block + k0 * np, len, err);
            j->js.p.t_s = td_newmark_t(td_simrun_integrator(j->sr));
            if (st == TD_EINTERRUPT)
                return st;
            if (st != TD_OK)
                return job_step_error(j, st, err);
            for (size_t k = k0; k < k0 + len; k++) {
                const double *fr = j->block + k * np;
                double t = sim->warmup_s + (double)(done_n + k) / j->step_rate;
                memcpy(j->sens + k * ns, fr, ns * sizeof *j->sens);
                for (size_t i = 0; i < ns; i++)
                    if (m->sensors[i].kind == TD_SENSOR_KEYPHASOR)
                        j->sens[k * ns + i] = keyphasor_value(&j->rc, &m->sensors[i], t,
                                                              1.0 / sim->output_rate_hz);
                for (size_t b = 0; b < 2 * m->nbearings; b++)
                    td_simulate_range_add(&j->jr[b], fr[j->jofs + b]);
                if (j->to != NULL) {
                    st = td_simulate_trainout_push(j->to, t, fr + ns, fr + ns + TD_COUPLING_NDOF,
                                                   err);
                    if (st != TD_OK)
                        return st;
                }
            }
            k0 += len;
        }
        td_status st2 = td_simout_push(j->so, j->sens, n, err);
        if (st2 != TD_OK)
            return st2;
        done_n += n;
    }
    return TD_OK;
}

/* Stage 5a: the bearings of summary.json: static journal positions
 * relative to the pedestals (what proximity probes read as the average
 * shaft position in the bearing), the record's statistics and, for a film
 * bearing, its coefficients linearised at the static place. */
static void job_bearings(job *j)
{
    const td_machine *m = j->m;
    const td_fe_model *md = j->md;
    const double *qs = td_simrun_static_q(j->sr);
    for (size_t b = 0; b < m->nbearings; b++) {
        td_simout_run_bearing *rb = &j->rb[b];
        double pos[2];
        for (int d = 0; d < 2; d++) {
            int32_t jd = td_fe_model_journal_dof(md, b, d), p = td_fe_model_pedestal_dof(md, b, d);
            pos[d] = (jd >= 0 ? qs[jd] : NAN) - (p >= 0 ? qs[p] : 0.0);
        }
        const td_simulate_range *y = &j->jr[2 * b], *z = &j->jr[2 * b + 1];
        rb->name = m->bearings[b].name;
        rb->model = m->bearings[b].film ? "film" : "linear";
        rb->radial_clearance_m = m->bearings[b].radial_clearance_m;
        for (int k = 0; k < 4; k++) {
            rb->k_n_m[k] = m->bearings[b].k_n_m[k / 2][k % 2];
            rb->c_n_s_m[k] = m->bearings[b].c_n_s_m[k / 2][k % 2];
        }
        for (size_t i = 0; j->tr != NULL && i < j->tr->nel; i++)
            if (j->tr->el[i].kind == &td_element_film_kind && j->tr->el[i].bearing == b &&
                td_simulate_train_film_coefficients(j->tr, i, rb->k_n_m, rb->c_n_s_m) != TD_OK)
                for (int k = 0; k < 4; k++)
                    rb->k_n_m[k] = rb->c_n_s_m[k] = NAN;
        rb->static_y_m = pos[0];
        rb->static_z_m = pos[1];
        rb->mean_y_m = td_simulate_range_mean(y);
        rb->mean_z_m = td_simulate_range_mean(z);
        rb->pp_y_m = td_simulate_range_pp(y);
        rb->pp_z_m = td_simulate_range_pp(z);
        rb->amp_y_m = td_simulate_range_amp(y);
        rb->amp_z_m = td_simulate_range_amp(z);
    }
    for (size_t i = 0; i < j->ns; i++) {
        td_simout_run_sensor *rs = &j->rs[i];
        rs->name = m->sensors[i].name;
        rs->kind = td_machine_sensor_kind_name(m->sensors[i].kind);
        rs->site = td_machine_sensor_site_name(m->sensors[i].site);
        rs->unit = sensor_unit(m->sensors[i].kind);
        rs->file = j->files[i];
        rs->noise_key = td_machine_sensor_noise_key(m->sensors[i].kind);
        rs->noise_rms_si = m->sensors[i].noise_rms_si;
    }
    for (size_t i = 0; i < m->nwarnings; i++)
        j->warn[i] = m->warnings[i];
}

/* Stage 5b: the outputs, committed in order: the sensor files, the
 * coupling trace, summary.json that describes them (a summary.json never
 * names files that are missing), then the folder. */
static td_status job_commit(job *j, td_simulate_summary *summary, td_error *err)
{
    const td_machine *m = j->m;
    const td_simulation *sim = &m->sim;
    job_phase(&j->js, TD_SIMULATE_WRITE, j->js.p.end_s);
    job_bearings(j);
    td_simout_run_semi semis[TD_TRAINOUT_SEMI];
    size_t nsemis = 0;
    if (j->to != NULL) {
        td_simulate_range sr_semi[TD_TRAINOUT_SEMI];
        const char *sn[TD_TRAINOUT_SEMI];
        td_simulate_trainout_semi(j->to, sr_semi, sn);
        for (; nsemis < TD_TRAINOUT_SEMI; nsemis++) {
            semis[nsemis].name = sn[nsemis];
            semis[nsemis].mean_m = td_simulate_range_mean(&sr_semi[nsemis]);
            semis[nsemis].pp_m = td_simulate_range_pp(&sr_semi[nsemis]);
            semis[nsemis].amp_m = td_simulate_range_amp(&sr_semi[nsemis]);
        }
    }
    const td_newmark *nm = td_simrun_integrator(j->sr);
    td_simulate_summary sum = {
        .n_dof = j->md->n_dof,
        .steps = td_newmark_total_steps(nm),
        .newton_iterations = td_newmark_total_iterations(nm),
        .factorizations = td_newmark_total_factorizations(nm),
    };
    char path[8192];
    snprintf(path, sizeof path, "%s/summary.json", j->out);
    td_simout *so_commit = j->so;
    j->so = NULL;
    td_status st = td_simout_commit(so_commit, &sum.output_frames, err);
    if (st == TD_OK && job_cancelled(&j->js))
        st = TD_EINTERRUPT;
    if (st != TD_OK)
        return st;
    sum.wall_s = now_s() - j->t_start;
    if (j->to != NULL) {
        td_simulate_trainout_run run = {
            .wall_s = sum.wall_s,
            .simulated_s = sim->warmup_s + sim->duration_s,
            .steps = (long)sum.steps,
            .newton_iterations = (long)sum.newton_iterations,
            .factorizations = (long)sum.factorizations,
            .coupling_eval_s = td_simulate_train_eval_s(j->tr, &td_element_toothed_kind),
            .coupling_evals = j->tr->evals,
            .static_iterations = j->tr->static_iterations,
            .journal = j->jr,
        };
        td_simulate_trainout *to_commit = j->to;
        j->to = NULL;
        st = td_simulate_trainout_commit(to_commit, &run, err);
        if (st == TD_OK && job_cancelled(&j->js))
            st = TD_EINTERRUPT;
        if (st != TD_OK)
            return st;
    }
    td_simout_run rep = {
        .machine_name = m->name,
        .machine_path = m->path,
        .speed_rpm = td_rad_s_to_rpm(m->speed_rad_s),
        .dt_s = sim->dt_s,
        .duration_s = sim->duration_s,
        .warmup_s = sim->warmup_s,
        .output_rate_hz = sim->output_rate_hz,
        .sensor_noise_seed = j->seed,
        .n_dof = sum.n_dof,
        .steps = sum.steps,
        .newton_iterations = sum.newton_iterations,
        .factorizations = sum.factorizations,
        .output_frames = sum.output_frames,
        .wall_s = sum.wall_s,
        .nsensors = j->ns,
        .sensors = j->rs,
        .nbearings = m->nbearings,
        .bearings = j->rb,
        .nsemis = nsemis,
        .semis = semis,
        .nwarnings = m->nwarnings,
        .warnings = j->warn,
        .ramp = sim->ramp,
        .ramp_start_rpm = td_rad_s_to_rpm(j->rc.speed_rad_s),
        .ramp_end_rpm = td_rad_s_to_rpm(j->rc.speed_end_rad_s),
        .ramp_rpm_per_s = td_rad_s_to_rpm(j->rc.ramp_rad_s2),
        .ramp_start_s = j->rc.ramp_start_s,
    };
    st = td_simout_write_run_json(&rep, path, err);
    if (st == TD_OK) {
        /* The one switch that makes the run visible (it frees rd). */
        td_rundir *rd_commit = j->rd;
        j->rd = NULL;
        st = td_rundir_commit(rd_commit, j->opts->cancel, err);
    }
    if (st == TD_OK && summary != NULL)
        *summary = sum;
    return st;
}

/* Whatever a run leaves: the message of an interruption (the phase and
 * time it reached), the uncommitted outputs removed, everything freed. */
static td_status job_close(job *j, td_status st, td_error *err)
{
    job_state *js = &j->js;
    if (st == TD_EINTERRUPT && (js->p.phase == TD_SIMULATE_WARMUP || js->p.phase == TD_SIMULATE_RUN))
        js->p.phase = js->p.t_s < js->p.warmup_s ? TD_SIMULATE_WARMUP : TD_SIMULATE_RUN;
    if (st == TD_EINTERRUPT)
        td_error_set(err, TD_EINTERRUPT,
                     "%s: interrupted during the %s at t = %.6g s of %.6g s; %s left as it was",
                     j->m->path, td_simulate_phase_name(js->p.phase), js->p.t_s, js->p.end_s,
                     j->opts->out_dir);
    td_rundir_rename_in_message(j->rd, err);
    td_simout_abort(j->so);
    td_simulate_trainout_abort(j->to);
    td_rundir_abort(j->rd);
    td_simrun_free(j->sr);
    if (j->tr != NULL)
        td_simulate_train_free(j->tr);
    else
        td_fe_model_free(j->md);
    free(j->probes);
    free(j->sens);
    free(j->ch);
    free(j->names);
    free(j->files);
    free(j->rs);
    free(j->rb);
    free(j->warn);
    free(j->jr);
    free(j->block);
    return st;
}

td_status td_simulate_run(const td_machine *m, const td_simulate_opts *opts,
                          td_simulate_summary *summary, td_error *err)
{
    if (m->nsensors == 0)
        return td_error_set(err, TD_EINVAL, "%s: no [sensor] sections: nothing to write", m->path);
    job j = {.m = m,
             .opts = opts,
             .t_start = now_s(),
             .js = {.opts = opts,
                    .p = {.phase = TD_SIMULATE_STATIC,
                          .warmup_s = m->sim.warmup_s,
                          .end_s = m->sim.warmup_s + m->sim.duration_s}}};
    td_status st = job_open(&j, err);
    if (st == TD_OK)
        st = job_model(&j, err);
    if (st == TD_OK)
        st = job_integrator(&j, err);
    if (st == TD_OK)
        st = job_integrate(&j, err);
    if (st == TD_OK)
        st = job_commit(&j, summary, err);
    return job_close(&j, st, err);
}

static const char *whirl_name(td_modal_whirl w)
{
    switch (w) {
    case TD_WHIRL_FORWARD: return "forward";
    case TD_WHIRL_BACKWARD: return "backward";
    case TD_WHIRL_MIXED: return "mixed";
    case TD_WHIRL_NONE: return "none";
    }
    return "mixed";
}

static void to_report_mode(const td_modal_mode *in, size_t id, double mac, td_simout_mode *out)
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

/* The model for modal analysis: each force element enters as its
 * linearisation (the toothed coupling as its equivalent linear stiffness,
 * the packets in contact on the loaded flank; each film bearing as its
 * coefficients at the static place, in any train), any other train as
 * built.  *tr is set when the train owns the model; free with
 * free_modal_model(). */
static td_fe_model *modal_model(const td_machine *m, td_simulate_train **tr, td_error *err)
{
    *tr = NULL;
    if (td_simulate_train_needed(m)) {
        *tr = td_simulate_train_alloc(m, TD_TRAIN_LINEAR, err);
        return *tr != NULL ? (*tr)->md : NULL;
    }
    return td_fe_model_build(m, err);
}

static void free_modal_model(td_fe_model *md, td_simulate_train *tr)
{
    if (tr != NULL)
        td_simulate_train_free(tr);
    else
        td_fe_model_free(md);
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

static const char *mode_kind_name(const td_modal_mode *md)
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
    td_fe_model *md = modal_model(m, &tr, err);
    if (md == NULL)
        return err != NULL ? err->code : TD_EINVAL;
    td_modal *mo = td_modal_alloc_method(md, method, err);
    td_status st = mo != NULL ? TD_OK : (err != NULL ? err->code : TD_EINVAL);
    td_modal_mode *modes = calloc(want, sizeof *modes);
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
    td_fe_model *md;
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
                                td_modal_mode *modes, size_t max_modes, size_t *n, td_error *err)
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
    td_modal_campbell *cb = NULL;
    double *rpm = malloc(nsteps * sizeof *rpm);
    td_modal_mode *modes = calloc(want, sizeof *modes);
    td_modal_campbell_crossing *cx = calloc(JOB_MAX_CRITICAL, sizeof *cx);
    td_simout_critical *rc = calloc(JOB_MAX_CRITICAL, sizeof *rc);
    td_modal_campbell_onset on[JOB_MAX_ONSETS];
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
            cb = td_modal_campbell_alloc(td_modal_n_dof(w), err);
            if (cb == NULL)
                st = err != NULL ? err->code : TD_ENOMEM;
        }
        if (st == TD_OK)
            st = td_modal_campbell_add(cb, speed, w, modes, n, err);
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
        nc += td_modal_campbell_crossings(cb, orders[o], cx + nc, JOB_MAX_CRITICAL - nc);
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
    non = td_modal_campbell_onsets(cb, on, JOB_MAX_ONSETS);
    for (size_t i = 0; i < non && st == TD_OK; i++) {
        if (mopts == NULL || mopts->refine_onsets)
            st = td_modal_campbell_refine_onset(cb, &on[i], campbell_solve, &cs, want,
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
    const size_t nt = td_modal_campbell_ntracks(cb);
    rt = calloc(nsteps * (nt ? nt : 1), sizeof *rt);
    if (rt == NULL) {
        st = td_error_set(err, TD_ENOMEM, "campbell: out of memory");
        goto done;
    }
    for (size_t s = 0; s < nsteps; s++)
        for (size_t t = 0; t < nt; t++) {
            const td_modal_mode *md = td_modal_campbell_mode(cb, s, t);
            if (md != NULL)
                to_report_mode(md, t + 1, td_modal_campbell_mac(cb, s, t), &rt[s * nt + t]);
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
    td_modal_campbell_free(cb);
    free(rpm);
    free(modes);
    free(cx);
    free(rc);
    free(rt);
    return st;
}
