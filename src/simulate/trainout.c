/* Coupling and bearing outputs of a train run, see train.h. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "train.h"
#include "turbodiag/ofile.h"
#include "turbodiag/simout.h"

#define NC TD_COUPLING_NDOF
/* Semi-coupling translations traced: v1, w1 (HPR half), v2, w2 (MLPR). */
#define NSEMI TD_TRAINOUT_SEMI
static const int semi_dof[NSEMI] = {0, 1, TD_FE_NODE_DOFS, TD_FE_NODE_DOFS + 1};
static const char *const semi_name[NSEMI] = {"hpr_y", "hpr_z", "mlpr_y", "mlpr_z"};
static const char *const dir_name[3] = {"axial", "tangential", "radial"};

void td_simulate_range_init(td_simulate_range *r)
{
    r->sum = 0;
    r->lo = DBL_MAX;
    r->hi = -DBL_MAX;
    r->n = 0;
}

void td_simulate_range_add(td_simulate_range *r, double x)
{
    r->sum += x;
    r->lo = x < r->lo ? x : r->lo;
    r->hi = x > r->hi ? x : r->hi;
    r->n++;
}

double td_simulate_range_mean(const td_simulate_range *r)
{
    return r->n > 0 ? r->sum / (double)r->n : NAN;
}

double td_simulate_range_pp(const td_simulate_range *r) { return r->n > 0 ? r->hi - r->lo : NAN; }

double td_simulate_range_amp(const td_simulate_range *r)
{
    double m = td_simulate_range_mean(r);
    return r->n > 0 ? fmax(r->hi - m, m - r->lo) : NAN;
}


/* Per-packet statistics of packets.csv, one array per figure (size nz
 * each, in one allocation): a row's update then runs down contiguous
 * arrays instead of striding over a structure per packet.  The extremes
 * of the relative displacement start at +-DBL_MAX, so that the first row
 * sets them; with no row written they read as NAN (packet_pp). */
typedef struct packet_stats {
    long *contact, *loaded;
    double *force_sum, *force_max, *energy_j;
    double *lo[3], *hi[3];
} packet_stats;

struct td_simulate_trainout {
    td_simulate_train *tr;
    const td_machine *m;
    int nz;
    int decimation;
    double dt_s;
    long pushed, evaluated;
    td_coupling_state *st;          /* size nz                                */
    /* The states of the step of the next row, kept by the toothed element
     * (keep.st = st); rows whose step they are not of (an interpolated
     * sample, a caller that did not arm) evaluate the coupling again. */
    td_element_keep keep;
    long kept;                      /* rows written from the kept states      */
    packet_stats ps;
    void *ps_mem;                   /* the arrays of ps                       */
    int traced[TD_TRAINOUT_TRACED]; /* 0-based packets in coupling.csv        */
    td_simulate_range semi[NSEMI];
    td_simulate_range share;
    double energy_j;
    td_ofile *f_coupling;
    /* One coupling.csv row: time, the semi-coupling and packet columns and
     * the five of the contact, each with its comma, and '\n'. */
    char row[(2 + NSEMI + 3 * TD_TRAINOUT_TRACED + 5) * (TD_SIMOUT_NUM_MAX + 1)];
    char dir[4096];
};

void td_simulate_trainout_abort(td_simulate_trainout *to)
{
    if (to == NULL)
        return;
    if (to->tr != NULL && to->tr->nel > 0 && to->tr->el[0].kind == &td_element_toothed_kind)
        td_element_toothed_keep(&to->tr->el[0], NULL);
    td_ofile_abort(to->f_coupling);
    free(to->st);
    free(to->ps_mem);
    free(to);
}

static td_ofile *open_in(const char *dir, const char *name, td_error *err)
{
    char path[8192];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return td_ofile_open(path, err);
}

td_simulate_trainout *td_simulate_trainout_open(const char *dir, const td_machine *m,
                                                td_simulate_train *tr, double dt_s,
                                                int decimation, td_error *err)
{
    td_simulate_trainout *to = calloc(1, sizeof *to);
    if (to == NULL) {
        td_error_set(err, TD_ENOMEM, "coupling outputs: out of memory");
        return NULL;
    }
    to->tr = tr;
    to->m = m;
    to->nz = td_coupling_packets(tr->cm);
    to->decimation = decimation > 0 ? decimation : 1;
    to->dt_s = dt_s;
    snprintf(to->dir, sizeof to->dir, "%s", dir);
    to->st = calloc((size_t)to->nz, sizeof *to->st);
    to->ps_mem = calloc((size_t)to->nz, 2 * sizeof(long) + 9 * sizeof(double));
    if (to->st == NULL || to->ps_mem == NULL) {
        td_error_set(err, TD_ENOMEM, "coupling outputs: out of memory for %d packets", to->nz);
        td_simulate_trainout_abort(to);
        return NULL;
    }
    {
        size_t nz = (size_t)to->nz;
        long *l = to->ps_mem;
        double *x = (double *)(l + 2 * nz);
        to->ps.contact = l;
        to->ps.loaded = l + nz;
        to->ps.force_sum = x;
        to->ps.force_max = x + nz;
        to->ps.energy_j = x + 2 * nz;
        for (int d = 0; d < 3; d++) {
            to->ps.lo[d] = x + (3 + 2 * (size_t)d) * nz;
            to->ps.hi[d] = x + (4 + 2 * (size_t)d) * nz;
            for (size_t k = 0; k < nz; k++) {
                to->ps.lo[d][k] = DBL_MAX;
                to->ps.hi[d][k] = -DBL_MAX;
            }
        }
    }
    for (int i = 0; i < NSEMI; i++)
        td_simulate_range_init(&to->semi[i]);
    td_simulate_range_init(&to->share);
    for (int i = 0; i < TD_TRAINOUT_TRACED; i++)
        to->traced[i] = (int)((long)i * to->nz / TD_TRAINOUT_TRACED);
    to->keep.st = to->st;
    to->keep.want_t_s = NAN;
    to->keep.tol_t_s = TD_ELEMENT_KEEP_TIME_FRAC * dt_s;
    to->keep.t_s = NAN;
    if (tr->nel > 0 && tr->el[0].kind == &td_element_toothed_kind)
        td_element_toothed_keep(&tr->el[0], &to->keep);
    to->f_coupling = open_in(dir, "coupling.csv", err);
    if (to->f_coupling == NULL) {
        td_simulate_trainout_abort(to);
        return NULL;
    }
    FILE *f = td_ofile_stream(to->f_coupling);
    fprintf(f, "time_s");
    for (int i = 0; i < NSEMI; i++)
        fprintf(f, ",%s_m", semi_name[i]);
    for (int i = 0; i < TD_TRAINOUT_TRACED; i++)
        for (int d = 0; d < 3; d++)
            fprintf(f, ",packet%d_%s_m", to->traced[i] + 1, dir_name[d]);
    fprintf(f, ",contact_share,dissipated_power_w,force_y_n,force_z_n,torque_n_m\n");
    return to;
}

long td_simulate_trainout_until_row(const td_simulate_trainout *to)
{
    long r = to->pushed % to->decimation;
    return r == 0 ? 0 : to->decimation - r;
}

void td_simulate_trainout_arm(td_simulate_trainout *to, double t_s) { to->keep.want_t_s = t_s; }

long td_simulate_trainout_kept_rows(const td_simulate_trainout *to) { return to->kept; }

td_status td_simulate_trainout_push(td_simulate_trainout *to, double t_s, const double qc[NC],
                                    const double qdc[NC], td_error *err)
{
    for (int i = 0; i < NSEMI; i++)
        td_simulate_range_add(&to->semi[i], qc[semi_dof[i]]);
    if (to->pushed++ % to->decimation != 0)
        return TD_OK;
    td_simulate_train *tr = to->tr;
    double F[NC];
    if (fabs(to->keep.t_s - t_s) <= to->keep.tol_t_s) {
        /* This row's step evaluated the coupling last at its converged
         * iterate: its states are in to->st already. */
        memcpy(F, to->keep.F, sizeof F);
        to->kept++;
    } else {
        td_coupling_eval(tr->cm, t_s, tr->omega_rad_s * t_s + tr->spin0_rad, qc, qdc, F, NULL,
                         NULL, to->st);
    }
    to->keep.t_s = NAN;
    /* The row's contact share and dissipated power (as td_coupling_summarize
     * sums them, in packet order) with the per-packet statistics, in one
     * pass over the states. */
    const double dt_s = to->dt_s, dec = (double)to->decimation;
    const td_coupling_state *st = to->st;
    /* The arrays in locals (restrict: they and the states do not overlap),
     * so that the loop keeps no pointer reloads after each store. */
    long *restrict pc = to->ps.contact, *restrict pl = to->ps.loaded;
    double *restrict fsum = to->ps.force_sum, *restrict fmx = to->ps.force_max;
    double *restrict en = to->ps.energy_j;
    double *restrict lo0 = to->ps.lo[0], *restrict lo1 = to->ps.lo[1], *restrict lo2 = to->ps.lo[2];
    double *restrict hi0 = to->ps.hi[0], *restrict hi1 = to->ps.hi[1], *restrict hi2 = to->ps.hi[2];
    long ncontact = 0;
    double power_w = 0;
    for (int k = 0; k < to->nz; k++) {
        const td_coupling_state *s = &st[k];
        const long con = s->contact != 0;
        ncontact += con;
        power_w += s->power_w;
        pc[k] += con;
        pl[k] += s->contact > 0;
        fsum[k] += s->force_n[1];
        /* fmax without its call: the same for numbers, and a NaN force
         * keeps the maximum as fmax does. */
        const double af = fabs(s->force_n[1]);
        fmx[k] = af > fmx[k] ? af : fmx[k];
        en[k] += s->power_w * dt_s * dec;
        const double x0 = s->d_m[0], x1 = s->d_m[1], x2 = s->d_m[2];
        lo0[k] = x0 < lo0[k] ? x0 : lo0[k];
        hi0[k] = x0 > hi0[k] ? x0 : hi0[k];
        lo1[k] = x1 < lo1[k] ? x1 : lo1[k];
        hi1[k] = x1 > hi1[k] ? x1 : hi1[k];
        lo2[k] = x2 < lo2[k] ? x2 : lo2[k];
        hi2[k] = x2 > hi2[k] ? x2 : hi2[k];
    }
    const double share = to->nz > 0 ? (double)ncontact / (double)to->nz : 0.0;
    to->energy_j += power_w * dt_s * dec;
    td_simulate_range_add(&to->share, share);
    to->evaluated++;
    /* One row formatted into one buffer (the characters of "%.9g", "%.6e"
     * and "%.6g", td_simout_format_*) and written at once. */
    char *p = to->row;
    p += td_simout_format_g(p, t_s, 9);
    for (int i = 0; i < NSEMI; i++) {
        *p++ = ',';
        p += td_simout_format_e(p, qc[semi_dof[i]], 6);
    }
    for (int i = 0; i < TD_TRAINOUT_TRACED; i++)
        for (int d = 0; d < 3; d++) {
            *p++ = ',';
            p += td_simout_format_e(p, to->st[to->traced[i]].d_m[d], 6);
        }
    *p++ = ',';
    p += td_simout_format_g(p, share, 6);
    const double tail[4] = {power_w, F[TD_FE_NODE_DOFS + TD_FE_V], F[TD_FE_NODE_DOFS + TD_FE_W],
                            F[TD_FE_NODE_DOFS + TD_FE_ALPHA]};
    for (int i = 0; i < 4; i++) {
        *p++ = ',';
        p += td_simout_format_e(p, tail[i], 6);
    }
    *p++ = '\n';
    size_t len = (size_t)(p - to->row);
    if (fwrite(to->row, 1, len, td_ofile_stream(to->f_coupling)) != len)
        return td_error_set(err, TD_EIO, "%s: write failed: %s",
                            td_ofile_final_path(to->f_coupling), strerror(errno));
    return TD_OK;
}

/* Peak-to-peak relative displacement of packet k in direction d (NAN
 * before the first row, as td_simulate_range_pp). */
static double packet_pp(const td_simulate_trainout *to, int d, int k)
{
    return to->evaluated > 0 ? to->ps.hi[d][k] - to->ps.lo[d][k] : NAN;
}

static td_status write_packets(td_simulate_trainout *to, td_ofile *of)
{
    FILE *f = td_ofile_stream(of);
    const td_coupling *c = &to->m->coupling;
    fprintf(f, "packet,angle_deg,damaged,contact_share,loaded_share,mean_force_n,max_force_n");
    for (int d = 0; d < 3; d++)
        fprintf(f, ",%s_min_m,%s_max_m,%s_pp_m", dir_name[d], dir_name[d], dir_name[d]);
    fprintf(f, ",dissipated_energy_j\n");
    int fretted = c->fretting_extra_gap_m > 0 || c->fretting_friction > 0 ||
                  c->fretting_stiffness_loss > 0;
    double ne = to->evaluated > 0 ? (double)to->evaluated : NAN;
    const packet_stats *p = &to->ps;
    for (int k = 0; k < to->nz; k++) {
        int dam = fretted && (c->fretting_packets == NULL || c->fretting_packets[k]);
        fprintf(f, "%d,%.6g,%d,%.6g,%.6g,%.6e,%.6e", k + 1, 360.0 * k / to->nz, dam,
                (double)p->contact[k] / ne, (double)p->loaded[k] / ne, p->force_sum[k] / ne,
                p->force_max[k]);
        for (int d = 0; d < 3; d++)
            fprintf(f, ",%.6e,%.6e,%.6e", p->lo[d][k], p->hi[d][k], packet_pp(to, d, k));
        fprintf(f, ",%.6e\n", p->energy_j[k]);
    }
    return TD_OK;
}

static td_status write_bearings(td_simulate_trainout *to, const td_simulate_range *journal,
                                td_ofile *of)
{
    FILE *f = td_ofile_stream(of);
    const double *qs = to->tr->q_static;
    const td_fe_model *md = to->tr->md;
    fprintf(f, "bearing,static_y_m,static_z_m,mean_y_m,mean_z_m,pp_y_m,pp_z_m,amp_y_m,amp_z_m\n");
    for (size_t b = 0; b < to->m->nbearings; b++) {
        double s[2];
        for (int d = 0; d < 2; d++) {
            int32_t j = td_fe_model_journal_dof(md, b, d), p = td_fe_model_pedestal_dof(md, b, d);
            s[d] = (j >= 0 ? qs[j] : NAN) - (p >= 0 ? qs[p] : 0.0);
        }
        const td_simulate_range *y = &journal[2 * b], *z = &journal[2 * b + 1];
        fprintf(f, "%s,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e\n", to->m->bearings[b].name, s[0],
                s[1], td_simulate_range_mean(y), td_simulate_range_mean(z),
                td_simulate_range_pp(y), td_simulate_range_pp(z), td_simulate_range_amp(y),
                td_simulate_range_amp(z));
    }
    return TD_OK;
}

static void kv(FILE *f, const char *key, double v, const char *unit)
{
    fprintf(f, "%s,%.9g,%s\n", key, v, unit);
}

static td_status write_train(td_simulate_trainout *to, const td_simulate_trainout_run *run,
                             td_ofile *of)
{
    FILE *f = td_ofile_stream(of);
    td_simulate_train *tr = to->tr;
    fprintf(f, "key,value,unit\n");
    kv(f, "wall_s", run->wall_s, "s");
    kv(f, "simulated_s", run->simulated_s, "s");
    kv(f, "wall_per_simulated_s", run->simulated_s > 0 ? run->wall_s / run->simulated_s : NAN,
       "s/s");
    kv(f, "steps", (double)run->steps, "count");
    kv(f, "newton_iterations_per_step",
       run->steps > 0 ? (double)run->newton_iterations / (double)run->steps : NAN, "count");
    kv(f, "factorizations", (double)run->factorizations, "count");
    kv(f, "coupling_evals", (double)run->coupling_evals, "count");
    kv(f, "coupling_eval_us",
       run->coupling_evals > 0 ? 1e6 * run->coupling_eval_s / (double)run->coupling_evals : NAN,
       "us");
    kv(f, "coupling_eval_share", run->wall_s > 0 ? run->coupling_eval_s / run->wall_s : NAN, "1");
    kv(f, "static_iterations", run->static_iterations, "count");
    kv(f, "coupling_torque_n_m", td_coupling_torque_n_m(tr->cm), "N m");
    int32_t a1 = tr->cdof[TD_FE_ALPHA], a2 = tr->cdof[TD_FE_NODE_DOFS + TD_FE_ALPHA];
    kv(f, "static_twist_rad", tr->q_static[a2] - tr->q_static[a1], "rad");
    kv(f, "coupling_rows_kept_share",
       to->evaluated > 0 ? (double)to->kept / (double)to->evaluated : NAN, "1");
    kv(f, "mean_contact_share", td_simulate_range_mean(&to->share), "1");
    kv(f, "min_contact_share", to->share.n > 0 ? to->share.lo : NAN, "1");
    kv(f, "max_contact_share", to->share.n > 0 ? to->share.hi : NAN, "1");
    kv(f, "dissipated_energy_j", to->energy_j, "J");
    char key[64];
    for (int i = 0; i < NSEMI; i++) {
        snprintf(key, sizeof key, "semi_%s_mean_m", semi_name[i]);
        kv(f, key, td_simulate_range_mean(&to->semi[i]), "m");
        snprintf(key, sizeof key, "semi_%s_pp_m", semi_name[i]);
        kv(f, key, td_simulate_range_pp(&to->semi[i]), "m");
        snprintf(key, sizeof key, "semi_%s_amp_m", semi_name[i]);
        kv(f, key, td_simulate_range_amp(&to->semi[i]), "m");
    }
    for (int d = 0; d < 3; d++) {
        snprintf(key, sizeof key, "packet1_%s_pp_m", dir_name[d]);
        kv(f, key, packet_pp(to, d, 0), "m");
        double mx = 0;
        for (int k = 0; k < to->nz; k++)
            mx = fmax(mx, packet_pp(to, d, k));
        snprintf(key, sizeof key, "max_packet_%s_pp_m", dir_name[d]);
        kv(f, key, mx, "m");
    }
    return TD_OK;
}

void td_simulate_trainout_semi(const td_simulate_trainout *to,
                                td_simulate_range semi[TD_TRAINOUT_SEMI],
                                const char *names[TD_TRAINOUT_SEMI])
{
    for (int i = 0; i < NSEMI; i++) {
        semi[i] = to->semi[i];
        names[i] = semi_name[i];
    }
}

td_status td_simulate_trainout_commit(td_simulate_trainout *to,
                                      const td_simulate_trainout_run *run, td_error *err)
{
    static const char *const names[3] = {"packets.csv", "bearings.csv", "train.csv"};
    td_ofile *of[3] = {NULL, NULL, NULL};
    td_status st = TD_OK;
    for (int i = 0; i < 3 && st == TD_OK; i++) {
        of[i] = open_in(to->dir, names[i], err);
        if (of[i] == NULL)
            st = err != NULL ? err->code : TD_EIO;
    }
    if (st == TD_OK)
        st = write_packets(to, of[0]);
    if (st == TD_OK)
        st = write_bearings(to, run->journal, of[1]);
    if (st == TD_OK)
        st = write_train(to, run, of[2]);
    td_ofile *fc = to->f_coupling;
    to->f_coupling = NULL;
    if (st == TD_OK)
        st = td_ofile_commit(fc, err);
    else
        td_ofile_abort(fc);
    for (int i = 0; i < 3; i++) {
        if (st == TD_OK)
            st = td_ofile_commit(of[i], err);
        else
            td_ofile_abort(of[i]);
        of[i] = NULL;
    }
    td_simulate_trainout_abort(to);
    return st;
}
