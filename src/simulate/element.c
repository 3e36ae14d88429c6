/* Force elements of a rotor train, see element.h. */
#include "element.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/film.h"
#include "turbodiag/units.h"

#define NC TD_COUPLING_NDOF

void td_element_free(td_element *e)
{
    if (e == NULL || e->kind == NULL)
        return;
    if (e->kind->free != NULL)
        e->kind->free(e->self);
    e->self = NULL;
    e->kind = NULL;
}

/* ---- The toothed-wheel coupling ---------------------------------------- */

typedef struct toothed {
    td_coupling_model *cm;  /* borrowed */
    double omega_rad_s;
    const double *spin0_rad; /* borrowed: set by the train's static start */
    td_element_keep *keep;   /* borrowed; NULL: keep nothing               */
} toothed;

static int toothed_eval(void *self, double t_s, const double *q, const double *qd, double *F,
                        double *J, double *Jd, td_error *err)
{
    (void)err;
    const toothed *c = self;
    td_element_keep *k = c->keep;
    /* The per-packet states cost some 4000 instructions more than the
     * force alone (more than half an evaluation), so they are
     * asked for only at the step that the outputs want, and there only
     * when the Jacobians are not: the integrator asks for F alone at the
     * iterate it expects to converge (td_newmark_step), and an evaluation
     * with the Jacobians after it (the iterate missed) drops what was
     * kept, so that what is kept is always the step's last evaluation. */
    const int at = k != NULL && fabs(t_s - k->want_t_s) <= k->tol_t_s;
    const int keep = at && J == NULL && Jd == NULL;
    td_coupling_eval(c->cm, t_s, c->omega_rad_s * t_s + *c->spin0_rad, q, qd, F, J, Jd,
                     keep ? k->st : NULL);
    if (keep) {
        memcpy(k->F, F, sizeof k->F);
        k->t_s = t_s;
    } else if (at) {
        k->t_s = NAN;
    }
    return TD_ELEMENT_OK;
}

void td_element_toothed_keep(td_element *e, td_element_keep *k)
{
    ((toothed *)e->self)->keep = k;
}

static int toothed_linearise(void *self, const double *q, double *K, double *C, td_error *err)
{
    (void)q;
    (void)err;
    const toothed *c = self;
    td_coupling_linear_stiffness(c->cm, K);
    memset(C, 0, NC * NC * sizeof *C);
    return TD_ELEMENT_OK;
}

static void toothed_start_stiffness(void *self, double *K)
{
    const toothed *c = self;
    td_coupling_linear_stiffness(c->cm, K);
}

const td_element_kind td_element_toothed_kind = {
    .name = "toothed coupling",
    .eval = toothed_eval,
    .linearise = toothed_linearise,
    .linearise_needs_static = 0,
    .step_limit = NULL,
    .start_stiffness = toothed_start_stiffness,
    .place = NULL,
    .free = free,
};

td_status td_element_toothed_init(td_element *e, td_coupling_model *cm, const int32_t cdof[NC],
                                  double omega_rad_s, const double *spin0_rad, td_error *err)
{
    memset(e, 0, sizeof *e);
    toothed *c = malloc(sizeof *c);
    if (c == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    c->cm = cm;
    c->omega_rad_s = omega_rad_s;
    c->spin0_rad = spin0_rad;
    c->keep = NULL;
    e->kind = &td_element_toothed_kind;
    e->self = c;
    e->ndof = NC;
    memcpy(e->dof, cdof, NC * sizeof *cdof);
    return TD_OK;
}

/* ---- The oil-film bearing ---------------------------------------------- */

typedef struct film {
    td_film *film;          /* owned */
    double omega_rad_s;
    int ped;                /* 1: DOFs 2, 3 are the pedestal's */
    double hmin_m;          /* smallest film thickness at the last call */
    double clearance_m;
    double start_k_n_m;     /* provisional isotropic stiffness */
    const char *path;       /* borrowed */
    int line;
    char name[TD_NAME_MAX];
} film;

/* The journal relative to its pedestal (or the ground). */
static void film_relative(const film *f, const double *q, double x[2])
{
    for (int k = 0; k < 2; k++)
        x[k] = q[k] - (f->ped ? q[2 + k] : 0.0);
}

/* A film's 2x2 matrix A, acting on the journal relative to its pedestal,
 * spread over the journal (y, z) and pedestal (y, z) DOFs: +A on
 * journal-journal and pedestal-pedestal, -A across; nd = 4 with a pedestal,
 * 2 without.  blk is nd x nd row-major.  One pattern for the Jacobian, the
 * linearisation and the provisional spring. */
static void film_block(const double A[4], int nd, double *blk)
{
    for (int r = 0; r < nd; r++)
        for (int c = 0; c < nd; c++) {
            double v = A[(r % 2) * 2 + c % 2];
            blk[r * nd + c] = (r < 2) == (c < 2) ? v : -v;
        }
}

static int film_eval(void *self, double t_s, const double *q, const double *qd, double *F,
                     double *J, double *Jd, td_error *err)
{
    film *f = self;
    const int nd = f->ped ? 4 : 2;
    double x[2], xd[2], Ff[2], A[4], Ad[4];
    film_relative(f, q, x);
    film_relative(f, qd, xd);
    if (!(isfinite(x[0]) && isfinite(x[1]) && isfinite(xd[0]) && isfinite(xd[1]))) {
        td_error_set(err, TD_EDIVERGED,
                     "%s:%d: bearing %s: the journal state is not finite at t = %.6g s "
                     "(y %g m, z %g m): the motion diverged before the oil film",
                     f->path, f->line, f->name, t_s, x[0], x[1]);
        return TD_ELEMENT_FATAL;
    }
    const int jac = J != NULL || Jd != NULL;
    td_status st = td_film_eval(f->film, f->omega_rad_s, x, xd, Ff, jac ? A : NULL,
                                jac ? Ad : NULL, &f->hmin_m);
    if (st == TD_ERANGE) {
        td_error_set(err, TD_EDIVERGED,
                     "%s:%d: bearing %s: the journal reached the bore at t = %.6g s (radial "
                     "clearance %g m): the oil film cannot carry the load; check the load, "
                     "viscosity_pa_s and the clearance",
                     f->path, f->line, f->name, t_s, f->clearance_m);
        return TD_ELEMENT_RETRY;
    }
    if (st != TD_OK) {
        td_error_set(err, st, "%s:%d: bearing %s: the oil film cannot be evaluated at t = %.6g s",
                     f->path, f->line, f->name, t_s);
        return TD_ELEMENT_FATAL;
    }
    for (int k = 0; k < 2; k++) {
        F[k] = Ff[k];
        if (f->ped)
            F[2 + k] = -Ff[k];
    }
    if (J != NULL)
        film_block(A, nd, J);
    if (Jd != NULL)
        film_block(Ad, nd, Jd);
    return TD_ELEMENT_OK;
}

td_status td_element_film_coefficients(const td_element *e, const double *q, double K[4],
                                       double C[4])
{
    const film *f = e->self;
    double x[2], v[2] = {0, 0}, F[2], J[4], Jd[4];
    film_relative(f, q, x);
    td_status st = td_film_eval(f->film, f->omega_rad_s, x, v, F, J, Jd, NULL);
    for (int k = 0; k < 4 && st == TD_OK; k++) {
        K[k] = -J[k];
        C[k] = -Jd[k];
    }
    return st;
}

static int film_linearise(void *self, const double *q, double *K, double *C, td_error *err)
{
    const film *f = self;
    if (q == NULL) {
        td_error_set(err, TD_EINTERNAL, "%s:%d: bearing %s: the film is linearised at a static state",
                     f->path, f->line, f->name);
        return TD_ELEMENT_FATAL;
    }
    td_element e = {.kind = &td_element_film_kind, .self = self};
    double k[4], c[4];
    if (td_element_film_coefficients(&e, q, k, c) != TD_OK) {
        td_error_set(err, TD_ERANGE,
                     "%s:%d: bearing %s: the journal is outside its bore at the static state",
                     f->path, f->line, f->name);
        return TD_ELEMENT_RETRY;
    }
    const int nd = f->ped ? 4 : 2;
    film_block(k, nd, K);
    film_block(c, nd, C);
    return TD_ELEMENT_OK;
}

/* Share of the smallest film thickness that one static Newton step may
 * close, so that no iterate puts a journal through its bore (the film
 * force grows without bound towards the wall and the linear model of a
 * Newton step overshoots there). */
#define FILM_STEP_SHARE 0.5

static double film_step_limit(void *self, const double *q, const double *dq)
{
    (void)q;
    const film *f = self;
    double d[2];
    film_relative(f, dq, d);
    double step = hypot(d[0], d[1]), lim = FILM_STEP_SHARE * f->hmin_m;
    return step > lim ? lim / step : 1.0;
}

static void film_start_stiffness(void *self, double *K)
{
    const film *f = self;
    const double A[4] = {f->start_k_n_m, 0, 0, f->start_k_n_m};
    film_block(A, f->ped ? 4 : 2, K);
}

static int film_place(void *self, double *q, td_error *err)
{
    const film *f = self;
    double x[2], W[2];
    film_relative(f, q, x);
    for (int k = 0; k < 2; k++)
        W[k] = f->start_k_n_m * x[k];
    if (td_film_equilibrium(f->film, f->omega_rad_s, W, x, err) != TD_OK) {
        td_error_prefix(err, "%s:%d: bearing %s: ", f->path, f->line, f->name);
        return TD_ELEMENT_FATAL;
    }
    for (int k = 0; k < 2; k++)
        q[k] = x[k] + (f->ped ? q[2 + k] : 0.0);
    return TD_ELEMENT_OK;
}

static void film_free(void *self)
{
    film *f = self;
    if (f == NULL)
        return;
    td_film_free(f->film);
    free(f);
}

const td_element_kind td_element_film_kind = {
    .name = "film bearing",
    .eval = film_eval,
    .linearise = film_linearise,
    .linearise_needs_static = 1,
    .step_limit = film_step_limit,
    .start_stiffness = film_start_stiffness,
    .place = film_place,
    .free = film_free,
};

/* Provisional isotropic stiffness of a film for the linear starting
 * solution: the cross-coupled stiffness of the film at the bore centre,
 * pi mu Omega R L^3 / (4 c^3), the film's stiffness scale at low load. */
static double film_start_k(const td_bearing *b, double omega)
{
    const double c = b->radial_clearance_m, L = b->length_m;
    return TD_PI * b->viscosity_pa_s * omega * 0.5 * b->diameter_m * L * L * L / (4.0 * c * c * c);
}

td_status td_element_film_init(td_element *e, const td_machine *m, size_t b, int32_t jdof[2],
                               const int32_t pdof[2], double omega_rad_s, td_error *err)
{
    memset(e, 0, sizeof *e);
    const td_bearing *br = &m->bearings[b];
    film *f = calloc(1, sizeof *f);
    if (f == NULL)
        return td_error_set(err, TD_ENOMEM, "train: out of memory");
    td_film_config fc;
    td_film_config_init(&fc);
    fc.radius_m = 0.5 * br->diameter_m;
    fc.length_m = br->length_m;
    fc.clearance_m = br->radial_clearance_m;
    fc.preload = br->preload;
    fc.viscosity_pa_s = br->viscosity_pa_s;
    fc.nodes = (int)br->film_nodes;
    f->film = td_film_alloc(&fc, err);
    if (f->film == NULL) {
        free(f);
        td_error_prefix(err, "%s:%d: bearing %s: ", m->path, br->line, br->name);
        return err != NULL ? err->code : TD_EINVAL;
    }
    f->omega_rad_s = omega_rad_s;
    f->ped = pdof[0] >= 0;
    f->clearance_m = br->radial_clearance_m;
    f->start_k_n_m = film_start_k(br, omega_rad_s);
    f->path = m->path;
    f->line = br->line;
    snprintf(f->name, sizeof f->name, "%s", br->name);
    e->kind = &td_element_film_kind;
    e->self = f;
    e->bearing = b;
    e->ndof = f->ped ? 4 : 2;
    e->dof[0] = jdof[0];
    e->dof[1] = jdof[1];
    if (f->ped) {
        e->dof[2] = pdof[0];
        e->dof[3] = pdof[1];
        e->relative = 1;
    }
    return TD_OK;
}

double td_element_film_hmin_m(const td_element *e) { return ((const film *)e->self)->hmin_m; }

double td_element_film_clearance_m(const td_element *e)
{
    return ((const film *)e->self)->clearance_m;
}

const struct td_film *td_element_film(const td_element *e)
{
    return ((const film *)e->self)->film;
}
