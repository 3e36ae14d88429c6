/*
 * Constant-speed time response of a td_fe_model, see turbodiag/simrun.h.
 */
#include "turbodiag/simrun.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Two times closer than this fraction of a step are the same instant:
 * sample times are computed as settle + k / rate while the integrator
 * counts steps, and the two differ by rounding only. */
#define SAME_TIME_FRAC 1e-9

struct td_simrun {
    td_simrun_config cfg;
    const td_fe_model *md;
    int32_t n;
    td_sparse_csc *D;                  /* C + Omega G                             */
    const td_sparse_csc *dparts[2];    /* C and G (what D is made of), for a ramp */
    double dcoef[2];
    size_t ndparts;
    int gpart;                  /* index of G in dparts, -1 without G      */
    td_newmark *nm;
    td_simrun_probe *probes;
    size_t nprobes;
    double *q_static;
    double *q0, *v0, *a0;       /* state at the start of the current step   */
    /* The load of simrun_load(): its constant part (gravity plus the extra
     * load, size n) and the DOFs of the unbalance (ld_n of them, with their
     * cosine and sine coefficients), the only entries that change. */
    double *ld_base;
    int32_t ld_n;
    int32_t *ld_dof;
    double *ld_cos, *ld_sin;
    size_t samples_done;
    unsigned long steps_since;  /* steps counted for the progress calls    */
};

void td_simrun_config_init(td_simrun_config *cfg, double speed_rad_s, double dt_s,
                           double sample_rate_hz)
{
    memset(cfg, 0, sizeof *cfg);
    td_newmark_config nc;
    td_newmark_config_init(&nc, dt_s);
    cfg->speed_rad_s = speed_rad_s;
    cfg->dt_s = dt_s;
    cfg->sample_rate_hz = sample_rate_hz;
    cfg->static_start = 1;
    cfg->newton_tol = nc.newton_tol;
    cfg->max_iter = nc.max_iter;
    cfg->q_limit = nc.q_limit;
}

td_status td_simrun_probe_from_sensor(const td_fe_model *md, const td_sensor *s,
                                      td_simrun_probe *p, td_error *err)
{
    if (s->direction != 0 && s->direction != 1)
        return td_error_set(err, TD_EINVAL, "sensor %s: direction must be 0 (y) or 1 (z), got %d",
                            s->name, s->direction);
    p->kind = s->kind;
    p->ref_dof = -1;
    switch (s->site) {
    case TD_SITE_PEDESTAL:
        if (s->target >= md->nbearings)
            break;
        p->dof = td_fe_model_pedestal_dof(md, s->target, s->direction);
        return TD_OK;
    case TD_SITE_JOURNAL:
        if (s->target >= md->nbearings)
            break;
        p->dof = td_fe_model_journal_dof(md, s->target, s->direction);
        p->ref_dof = td_fe_model_pedestal_dof(md, s->target, s->direction);
        if (p->dof < 0)
            break;
        return TD_OK;
    case TD_SITE_NODE:
        if (s->target >= md->nrotors)
            break;
        p->dof = td_fe_model_node_dof(md, s->target, s->node, s->direction == 0 ? TD_FE_V : TD_FE_W);
        if (p->dof < 0)
            break;
        return TD_OK;
    }
    return td_error_set(err, TD_EINVAL, "sensor %s (line %d): its %s target %zu is not in the model",
                        s->name, s->line, td_machine_sensor_site_name(s->site), s->target);
}

/* Length of the ramp (0 without one). */
static double ramp_length_s(const td_simrun_config *c)
{
    if (!(c->ramp_rad_s2 > 0))
        return 0.0;
    return fabs(c->speed_end_rad_s - c->speed_rad_s) / c->ramp_rad_s2;
}

double td_simrun_speed_rad_s(const td_simrun_config *c, double t_s)
{
    double T = ramp_length_s(c), tau = t_s - c->ramp_start_s;
    if (T <= 0 || tau <= 0)
        return c->speed_rad_s;
    if (tau >= T)
        return c->speed_end_rad_s;
    double sg = c->speed_end_rad_s >= c->speed_rad_s ? 1.0 : -1.0;
    return c->speed_rad_s + sg * c->ramp_rad_s2 * tau;
}

double td_simrun_accel_rad_s2(const td_simrun_config *c, double t_s)
{
    double T = ramp_length_s(c), tau = t_s - c->ramp_start_s;
    if (T <= 0 || tau <= 0 || tau >= T)
        return 0.0;
    return c->speed_end_rad_s >= c->speed_rad_s ? c->ramp_rad_s2 : -c->ramp_rad_s2;
}

double td_simrun_angle_rad(const td_simrun_config *c, double t_s)
{
    double T = ramp_length_s(c), w0 = c->speed_rad_s;
    if (T <= 0 || t_s <= c->ramp_start_s)
        return w0 * t_s;
    /* The exact integral of the piecewise-linear speed: constant, ramp
     * (mean speed times time), constant. */
    double tau = t_s - c->ramp_start_s, r = tau < T ? tau : T;
    double phi = w0 * c->ramp_start_s + 0.5 * (w0 + td_simrun_speed_rad_s(c, c->ramp_start_s + r)) * r;
    if (tau > T)
        phi += c->speed_end_rad_s * (tau - T);
    return phi;
}

/* The constant part of the load and the list of the unbalance DOFs, for
 * simrun_load(). */
static td_status load_setup(td_simrun *sr, const td_fe_model *md, const td_simrun_config *cfg)
{
    const int32_t n = sr->n;
    sr->ld_base = calloc((size_t)n, sizeof *sr->ld_base);
    if (sr->ld_base == NULL)
        return TD_ENOMEM;
    for (int32_t i = 0; i < n; i++) {
        double p = md->f_gravity_n != NULL ? md->f_gravity_n[i] : 0.0;
        if (cfg->f_extra_n != NULL)
            p += cfg->f_extra_n[i];
        sr->ld_base[i] = p;
    }
    int32_t m = 0;
    for (int32_t i = 0; i < n; i++)
        m += (md->f_unbalance_cos != NULL && md->f_unbalance_cos[i] != 0) ||
             (md->f_unbalance_sin != NULL && md->f_unbalance_sin[i] != 0);
    sr->ld_dof = malloc((size_t)(m > 0 ? m : 1) * sizeof *sr->ld_dof);
    sr->ld_cos = malloc((size_t)(m > 0 ? m : 1) * sizeof *sr->ld_cos);
    sr->ld_sin = malloc((size_t)(m > 0 ? m : 1) * sizeof *sr->ld_sin);
    if (sr->ld_dof == NULL || sr->ld_cos == NULL || sr->ld_sin == NULL)
        return TD_ENOMEM;
    m = 0;
    for (int32_t i = 0; i < n; i++) {
        const double fc = md->f_unbalance_cos != NULL ? md->f_unbalance_cos[i] : 0.0;
        const double fs = md->f_unbalance_sin != NULL ? md->f_unbalance_sin[i] : 0.0;
        if (fc != 0 || fs != 0) {
            sr->ld_dof[m] = i;
            sr->ld_cos[m] = fc;
            sr->ld_sin[m] = fs;
            m++;
        }
    }
    sr->ld_n = m;
    return TD_OK;
}

/* P(t) = f_gravity + Omega^2 (Fc cos phi + Fs sin phi)
 *        + Omega' (Fc sin phi - Fs cos phi), phi the rotor's angle. */
static int simrun_load(void *user, double t_s, double *P)
{
    const td_simrun *sr = user;
    double w = td_simrun_speed_rad_s(&sr->cfg, t_s), w2 = w * w;
    double wd = td_simrun_accel_rad_s2(&sr->cfg, t_s);
    double phi = td_simrun_angle_rad(&sr->cfg, t_s), cp = cos(phi), sp = sin(phi);
    double c = w2 * cp + wd * sp, s = w2 * sp - wd * cp;
    /* Called at every step, so only the unbalance DOFs are formed: P is
     * the same numbers as gravity + extra + c f_cos + s f_sin summed in
     * that order over every DOF (an entry with no unbalance gains c 0 +
     * s 0, which changes nothing but the sign of a zero). */
    memcpy(P, sr->ld_base, (size_t)sr->n * sizeof *P);
    for (int32_t k = 0; k < sr->ld_n; k++) {
        const int32_t i = sr->ld_dof[k];
        P[i] = (P[i] + c * sr->ld_cos[k]) + s * sr->ld_sin[k];
    }
    return 0;
}

static td_status check_config(const td_simrun_config *c, td_error *err)
{
    if (!(c->speed_rad_s >= 0) || !isfinite(c->speed_rad_s))
        return td_error_set(err, TD_EINVAL, "simulation: speed_rad_s must be >= 0 (got %g)",
                            c->speed_rad_s);
    if (!(c->dt_s > 0) || !isfinite(c->dt_s))
        return td_error_set(err, TD_EINVAL, "simulation: dt_s must be > 0 (got %g)", c->dt_s);
    if (!(c->sample_rate_hz > 0) || !isfinite(c->sample_rate_hz))
        return td_error_set(err, TD_EINVAL, "simulation: sample_rate_hz must be > 0 (got %g)",
                            c->sample_rate_hz);
    if (!(c->settle_s >= 0) || !isfinite(c->settle_s))
        return td_error_set(err, TD_EINVAL, "simulation: settle_s must be >= 0 (got %g)",
                            c->settle_s);
    if (!(c->ramp_rad_s2 >= 0) || !isfinite(c->ramp_rad_s2))
        return td_error_set(err, TD_EINVAL, "simulation: ramp_rad_s2 must be >= 0 (got %g)",
                            c->ramp_rad_s2);
    if (c->ramp_rad_s2 > 0 && (!(c->speed_end_rad_s >= 0) || !isfinite(c->speed_end_rad_s) ||
                               !(c->ramp_start_s >= 0) || !isfinite(c->ramp_start_s)))
        return td_error_set(err, TD_EINVAL,
                            "simulation: a ramp needs speed_end_rad_s >= 0 and ramp_start_s >= "
                            "0 (got %g rad/s, %g s)",
                            c->speed_end_rad_s, c->ramp_start_s);
    return TD_OK;
}

td_simrun *td_simrun_alloc(const td_simrun_config *cfg, const td_fe_model *md,
                           const td_simrun_probe *probes, size_t nprobes, td_error *err)
{
    if (check_config(cfg, err) != TD_OK)
        return NULL;
    if (md->M == NULL || md->K == NULL) {
        td_error_set(err, TD_EUSAGE, "simulation: the model is not finished (no M or K)");
        return NULL;
    }
    if (nprobes < 1) {
        td_error_set(err, TD_EINVAL, "simulation: no probes to sample");
        return NULL;
    }
    for (size_t p = 0; p < nprobes; p++)
        if (probes[p].dof < -1 || probes[p].dof >= md->n_dof || probes[p].ref_dof < -1 ||
            probes[p].ref_dof >= md->n_dof) {
            td_error_set(err, TD_EINVAL, "simulation: probe %zu reads DOF %ld/%ld of a %ld-DOF model",
                         p, (long)probes[p].dof, (long)probes[p].ref_dof, (long)md->n_dof);
            return NULL;
        }
    td_simrun *sr = calloc(1, sizeof *sr);
    if (sr == NULL) {
        td_error_set(err, TD_ENOMEM, "simulation: out of memory");
        return NULL;
    }
    sr->cfg = *cfg;
    sr->md = md;
    sr->n = md->n_dof;
    sr->nprobes = nprobes;
    sr->probes = malloc(nprobes * sizeof *sr->probes);
    sr->q_static = calloc((size_t)sr->n, sizeof *sr->q_static);
    sr->q0 = calloc((size_t)sr->n, sizeof *sr->q0);
    sr->v0 = calloc((size_t)sr->n, sizeof *sr->v0);
    sr->a0 = calloc((size_t)sr->n, sizeof *sr->a0);
    double *zero = calloc((size_t)sr->n, sizeof *zero);
    if (sr->probes == NULL || sr->q_static == NULL || zero == NULL || sr->q0 == NULL ||
        sr->v0 == NULL || sr->a0 == NULL) {
        td_error_set(err, TD_ENOMEM, "simulation: out of memory for %ld DOF", (long)sr->n);
        goto fail;
    }
    memcpy(sr->probes, probes, nprobes * sizeof *sr->probes);
    if (load_setup(sr, md, cfg) != TD_OK) {
        td_error_set(err, TD_ENOMEM, "simulation: out of memory for %ld DOF", (long)sr->n);
        goto fail;
    }

    /* D = C + Omega G on the union pattern. */
    size_t np = 0;
    sr->gpart = -1;
    if (md->C != NULL) {
        sr->dparts[np] = md->C;
        sr->dcoef[np++] = 1.0;
    }
    if (md->G != NULL) {
        sr->gpart = (int)np;
        sr->dparts[np] = md->G;
        sr->dcoef[np++] = cfg->speed_rad_s;
    }
    sr->ndparts = np;
    if (np > 0) {
        sr->D = td_sparse_csc_union_pattern(sr->dparts, np, err);
        if (sr->D == NULL)
            goto fail;
        td_sparse_csc_lincomb_into(sr->D, sr->dparts, sr->dcoef, np);
    }

    if (cfg->q_start != NULL) {
        memcpy(sr->q_static, cfg->q_start, (size_t)sr->n * sizeof *sr->q_static);
    } else if (cfg->static_start) {
        /* Gravity, the constant extra load (and the nonlinear forces at
         * rest) only: the unbalance is a rotating load with no static part. */
        td_newmark_static_config sc;
        td_newmark_static_config_init(&sc);
        sc.force = cfg->force;
        sc.force_user = cfg->force_user;
        sc.jac_pattern = cfg->jac_pattern;
        sc.cancel = cfg->cancel;
        /* That is the constant part of the load (load_setup()). */
        td_status st = td_newmark_static_solve(&sc, md->K, sr->ld_base, sr->q_static, NULL, err);
        if (st != TD_OK) {
            td_error_prefix(err, "simulation: static equilibrium: ");
            goto fail;
        }
    }

    td_newmark_config nc;
    td_newmark_config_init(&nc, cfg->dt_s);
    nc.newton_tol = cfg->newton_tol;
    nc.max_iter = cfg->max_iter;
    nc.q_limit = cfg->q_limit;
    nc.force = cfg->force;
    nc.force_user = cfg->force_user;
    nc.jac_pattern = cfg->jac_pattern;
    nc.load = simrun_load;
    nc.load_user = sr;
    nc.block_dofs = cfg->block_dofs;
    nc.block_n = cfg->block_n;
    nc.block_partner = cfg->block_partner;
    sr->nm = td_newmark_alloc(&nc, md->M, sr->D, md->K, err);
    if (sr->nm == NULL)
        goto fail;
    if (td_newmark_set_state(sr->nm, 0.0, sr->q_static, zero, err) != TD_OK)
        goto fail;
    free(zero);
    return sr;
fail:
    free(zero);
    td_simrun_free(sr);
    return NULL;
}

void td_simrun_free(td_simrun *sr)
{
    if (sr == NULL)
        return;
    td_newmark_free(sr->nm);
    td_sparse_csc_free(sr->D);
    free(sr->probes);
    free(sr->q_static);
    free(sr->q0);
    free(sr->v0);
    free(sr->a0);
    free(sr->ld_base);
    free(sr->ld_dof);
    free(sr->ld_cos);
    free(sr->ld_sin);
    free(sr);
}

/* Probe value from a state (x = q, q', q'' as the probe's kind asks). */
static double probe_value(const td_simrun_probe *pr, const double *q, const double *v,
                          const double *a)
{
    const double *x = pr->kind == TD_SENSOR_VELOCITY       ? v
                      : pr->kind == TD_SENSOR_ACCELERATION ? a
                                                           : q;
    double val = pr->dof >= 0 ? x[pr->dof] : 0.0;
    if (pr->ref_dof >= 0)
        val -= x[pr->ref_dof];
    return val;
}

/* Value at fraction s in [0, 1] of the step from (q0, v0, a0) to (q1, v1,
 * a1): the cubic Hermite polynomial through both ends' q and q' (and its
 * derivative), and linear q'' as in the average-acceleration assumption. */
static double probe_interp(const td_simrun_probe *pr, double s, double dt,
                           const double *q0, const double *v0, const double *a0,
                           const double *q1, const double *v1, const double *a1)
{
    double p0 = probe_value(pr, q0, v0, a0), p1 = probe_value(pr, q1, v1, a1);
    if (pr->kind == TD_SENSOR_ACCELERATION)
        return (1 - s) * p0 + s * p1;
    /* Hermite data: for a displacement probe (q, q'), for a velocity probe
     * (q', q'') so that its interpolant is the same construction one
     * derivative up. */
    td_simrun_probe d = *pr;
    d.kind = pr->kind == TD_SENSOR_VELOCITY ? TD_SENSOR_ACCELERATION : TD_SENSOR_VELOCITY;
    double d0 = probe_value(&d, q0, v0, a0), d1 = probe_value(&d, q1, v1, a1);
    double s2 = s * s, s3 = s2 * s;
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * dt * d0 + (-2 * s3 + 3 * s2) * p1 +
           (s3 - s2) * dt * d1;
}

/* Through a ramp, the gyroscopic part of D follows the speed at the end
 * of the step about to be taken (the time Newmark's equilibrium is written
 * at).  D is refactored once the speed has moved by more than
 * GYRO_SPEED_TOL of the ramp's top speed since its last factorization:
 * the gyroscopic moments are then never off by more than 1e-4 of their
 * value at the top speed, two orders below the 0.8 % period error the
 * step size is chosen for (TD_STEPS_PER_PERIOD_MIN), while a slow ramp
 * refactors every few hundred steps instead of every step. */
#define GYRO_SPEED_TOL 1e-4

static td_status follow_speed(td_simrun *sr, double t_next, td_error *err)
{
    if (sr->gpart < 0 || !(sr->cfg.ramp_rad_s2 > 0))
        return TD_OK;
    double w = td_simrun_speed_rad_s(&sr->cfg, t_next);
    double top = fmax(fabs(sr->cfg.speed_rad_s), fabs(sr->cfg.speed_end_rad_s));
    /* The end speed itself is always taken exactly, so that the hold after
     * the ramp runs at it. */
    int at_end = w == sr->cfg.speed_end_rad_s;
    if (w == sr->dcoef[sr->gpart] ||
        (!at_end && fabs(w - sr->dcoef[sr->gpart]) <= GYRO_SPEED_TOL * top))
        return TD_OK;
    sr->dcoef[sr->gpart] = w;
    td_sparse_csc_lincomb_into(sr->D, sr->dparts, sr->dcoef, sr->ndparts);
    return td_newmark_matrices_changed(sr->nm, err);
}

td_status td_simrun_run(td_simrun *sr, double *out, size_t nsamples, td_error *err)
{
    const double dt = sr->cfg.dt_s, eps_t = SAME_TIME_FRAC * dt;
    size_t bytes = (size_t)sr->n * sizeof(double);
    for (size_t k = 0; k < nsamples; k++) {
        double ts = td_simrun_sample_time(sr, sr->samples_done);
        double t = td_newmark_t(sr->nm);
        while (t < ts - eps_t) {
            /* Keep the start of the step that reaches the sample time. */
            if (t + dt >= ts - eps_t) {
                memcpy(sr->q0, td_newmark_q(sr->nm), bytes);
                memcpy(sr->v0, td_newmark_qd(sr->nm), bytes);
                memcpy(sr->a0, td_newmark_qdd(sr->nm), bytes);
            }
            if (sr->cfg.cancel != NULL && *sr->cfg.cancel)
                return td_error_set(err, TD_EINTERRUPT, "simulation: interrupted at t = %.9g s",
                                    t);
            td_status st = follow_speed(sr, t + dt, err);
            if (st == TD_OK)
                st = td_newmark_step(sr->nm, err);
            if (sr->cfg.progress != NULL && ++sr->steps_since % TD_SIMRUN_PROGRESS_STEPS == 0)
                sr->cfg.progress(sr->cfg.progress_user, td_newmark_t(sr->nm));
            if (st != TD_OK) {
                td_error_prefix(err, "simulation at %g rad/s: ", sr->cfg.speed_rad_s);
                return st;
            }
            t = td_newmark_t(sr->nm);
        }
        const double *q1 = td_newmark_q(sr->nm), *v1 = td_newmark_qd(sr->nm),
                     *a1 = td_newmark_qdd(sr->nm);
        /* Where the sample lies strictly inside the last step (t - dt, t]. */
        double s = 1.0 - (t - ts) / dt;
        int exact = fabs(t - ts) <= eps_t;
        for (size_t p = 0; p < sr->nprobes; p++) {
            const td_simrun_probe *pr = &sr->probes[p];
            out[k * sr->nprobes + p] =
                exact ? probe_value(pr, q1, v1, a1)
                      : probe_interp(pr, s, dt, sr->q0, sr->v0, sr->a0, q1, v1, a1);
        }
        sr->samples_done++;
    }
    return TD_OK;
}

const double *td_simrun_static_q(const td_simrun *sr) { return sr->q_static; }
size_t td_simrun_samples_done(const td_simrun *sr) { return sr->samples_done; }
double td_simrun_sample_time(const td_simrun *sr, size_t k)
{
    return sr->cfg.settle_s + (double)k / sr->cfg.sample_rate_hz;
}
const td_newmark *td_simrun_integrator(const td_simrun *sr) { return sr->nm; }
void td_simrun_load(const td_simrun *sr, double t_s, double *P)
{
    /* The callback never fails; the cast drops the const its signature
     * lacks (it only reads). */
    (void)simrun_load((void *)(uintptr_t)sr, t_s, P);
}
