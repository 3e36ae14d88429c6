/*
 * Static equilibrium K q = P + F(t, q, 0) by Newton's method, and the
 * finite-difference check of force-callback Jacobians (turbodiag/newmark.h).
 *
 * A time run of a rotor under gravity starts from this equilibrium, so that
 * the response holds no start-up transient from releasing the rotor at q = 0.
 */
#include "turbodiag/newmark.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Gravity sag and a bearing preload are balanced to ten digits; the solve
 * is done once per run, so a tight tolerance costs nothing. */
#define STATIC_DEFAULT_TOL 1e-10
/* Journal bearings are strongly nonlinear near the clearance; Newton from
 * q = 0 may need a few tens of iterations before it converges quadratically. */
#define STATIC_DEFAULT_MAX_ITER 50
/* Smallest backtracking share of a Newton step (ten halvings). */
#define STATIC_MIN_LAMBDA (1.0 / 1024.0)

void td_newmark_static_config_init(td_newmark_static_config *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->tol = STATIC_DEFAULT_TOL;
    cfg->max_iter = STATIC_DEFAULT_MAX_ITER;
}

static double norm2(const double *x, int32_t n)
{
    double s = 0;
    for (int32_t i = 0; i < n; i++)
        s += x[i] * x[i];
    return sqrt(s);
}

td_status td_newmark_static_solve(const td_newmark_static_config *cfg, const td_sparse_csc *K, const double *P,
                          double *q, int *iterations, td_error *err)
{
    if (iterations != NULL)
        *iterations = 0;
    if (!(cfg->tol > 0) || cfg->max_iter < 1)
        return td_error_set(err, TD_EINVAL,
                            "static solve: tol must be > 0 and max_iter >= 1 (got %g, %d)",
                            cfg->tol, cfg->max_iter);
    int32_t n = K->n_rows;
    if (K->n_cols != n || n < 1)
        return td_error_set(err, TD_EINVAL, "static solve: K must be square and non-empty (got %ld x %ld)",
                            (long)K->n_rows, (long)K->n_cols);
    const td_sparse_csc *jp = cfg->force != NULL ? cfg->jac_pattern : NULL;
    if (jp != NULL && (jp->n_rows != n || jp->n_cols != n))
        return td_error_set(err, TD_EINVAL, "static solve: jac_pattern is %ld x %ld, expected %ld x %ld",
                            (long)jp->n_rows, (long)jp->n_cols, (long)n, (long)n);

    td_status s = TD_OK;
    const td_sparse_csc *mats[2] = {K, jp};
    td_sparse_csc *kt = td_sparse_csc_union_pattern(mats, jp != NULL ? 2 : 1, err);
    int32_t nj = jp != NULL ? td_sparse_csc_nnz(jp) : 0;
    size_t un = (size_t)n, ujn = nj > 0 ? (size_t)nj : 1;
    double *F = calloc(un, sizeof *F), *R = calloc(un, sizeof *R), *w = calloc(un, sizeof *w);
    double *qd = calloc(un, sizeof *qd);
    double *q_old = calloc(un, sizeof *q_old), *dq = calloc(un, sizeof *dq);
    double *jq = calloc(ujn, sizeof *jq), *jqd = calloc(ujn, sizeof *jqd);
    int32_t *jmap = calloc(ujn, sizeof *jmap);
    td_sparse_lu *lu = NULL;
    if (kt == NULL) {
        s = err != NULL ? err->code : TD_ENOMEM;
        goto done;
    }
    if (!F || !R || !w || !qd || !q_old || !dq || !jq || !jqd || !jmap) {
        s = td_error_set(err, TD_ENOMEM, "static solve: out of memory for %ld DOF", (long)n);
        goto done;
    }
    for (int32_t c = 0; jp != NULL && c < n; c++)
        for (int32_t k = jp->Ap[c]; k < jp->Ap[c + 1]; k++)
            jmap[k] = (int32_t)(td_sparse_csc_entry(kt, jp->Ai[k], c) - kt->Ax);
    lu = td_sparse_lu_alloc(kt, err);
    if (lu == NULL) {
        s = err != NULL ? err->code : TD_ENOMEM;
        goto done;
    }
    int factored = 0;
    double prev_rn = HUGE_VAL, lam_bt = 1.0;
    for (int it = 0;; it++) {
        if (cfg->cancel != NULL && *cfg->cancel) {
            s = td_error_set(err, TD_EINTERRUPT, "static solve: interrupted at iteration %d", it);
            goto done;
        }
        if (cfg->force != NULL) {
            memset(jq, 0, ujn * sizeof *jq);
            memset(jqd, 0, ujn * sizeof *jqd);
            int rc = cfg->force(cfg->force_user, cfg->t_s, q, qd, F, nj > 0 ? jq : NULL,
                                nj > 0 ? jqd : NULL);
            /* A positive code says the trial point is outside the force's
             * domain (a journal through its bore): the step is cut, halved
             * back towards the last iterate as the backtracking below
             * does, down to the same smallest share. */
            if (rc > 0 && it > 0 && lam_bt > STATIC_MIN_LAMBDA) {
                lam_bt *= 0.5;
                for (int32_t i = 0; i < n; i++)
                    q[i] = q_old[i] + lam_bt * dq[i];
                if (iterations != NULL)
                    *iterations = it + 1;
                continue;
            }
            if (rc != 0) {
                s = td_error_set(err, TD_EINVAL,
                                 "static solve: iteration %d: force callback failed (returned %d)",
                                 it, rc);
                goto done;
            }
        }
        td_sparse_csc_matvec(K, q, w);
        double scale = norm2(P, n) + norm2(F, n) + norm2(w, n);
        for (int32_t i = 0; i < n; i++)
            R[i] = P[i] + F[i] - w[i];
        double rn = norm2(R, n);
        double res = scale > 0 ? rn / scale : rn;
        if (!isfinite(res)) {
            s = td_error_set(err, TD_EDIVERGED,
                             "static solve: iteration %d: residual is not finite", it);
            goto done;
        }
        if (res <= cfg->tol)
            break;
        if (it == cfg->max_iter) {
            s = td_error_set(err, TD_ENOTCONV,
                             "static solve: Newton residual %.3g after %d iterations (tolerance %.3g)",
                             res, it, cfg->tol);
            goto done;
        }
        /* A step that did not lower the residual is halved from where it
         * started (backtracking), down to STATIC_MIN_LAMBDA, whose point is
         * then taken: friction regularised over a narrow slip band and
         * contact kinks make full Newton steps overshoot and cycle. */
        if (it > 0 && !(rn < prev_rn) && lam_bt > STATIC_MIN_LAMBDA) {
            lam_bt *= 0.5;
            for (int32_t i = 0; i < n; i++)
                q[i] = q_old[i] + lam_bt * dq[i];
            if (iterations != NULL)
                *iterations = it + 1;
            continue;
        }
        prev_rn = rn;
        lam_bt = 1.0;
        /* Tangent stiffness K - dF/dq; a linear problem factors once. */
        if (!factored || nj > 0) {
            const td_sparse_csc *one[1] = {K};
            const double coef[1] = {1.0};
            td_sparse_csc_lincomb_into(kt, one, coef, 1);
            for (int32_t k = 0; k < nj; k++)
                kt->Ax[jmap[k]] -= jq[k];
            s = td_sparse_lu_factor(lu, kt, err);
            if (s != TD_OK) {
                td_error_prefix(err, "static solve: iteration %d: tangent stiffness: ", it);
                goto done;
            }
            factored = 1;
        }
        s = td_sparse_lu_solve(lu, R, err);
        if (s != TD_OK)
            goto done;
        double lambda = 1.0;
        if (cfg->step_limit != NULL) {
            lambda = cfg->step_limit(cfg->force_user, q, R);
            if (!(lambda > 0 && lambda <= 1)) {
                s = td_error_set(err, TD_EINVAL,
                                 "static solve: iteration %d: step limit %g is not in (0, 1]", it,
                                 lambda);
                goto done;
            }
        }
        for (int32_t i = 0; i < n; i++) {
            q_old[i] = q[i];
            dq[i] = lambda * R[i];
            q[i] += dq[i];
        }
        if (iterations != NULL)
            *iterations = it + 1;
    }
done:
    td_sparse_lu_free(lu);
    td_sparse_csc_free(kt);
    free(F);
    free(R);
    free(w);
    free(qd);
    free(q_old);
    free(dq);
    free(jq);
    free(jqd);
    free(jmap);
    return s;
}

/* One Jacobian compared column by column with central differences. */
static void compare_jacobian(const td_sparse_csc *jp, const double *jvals, const double *fd, int32_t n,
                             double *max_rel, int32_t *wi, int32_t *wj)
{
    /* fd is dense column-major; entries outside the pattern have analytic
     * value 0.  Errors are relative to the largest entry of this Jacobian. */
    double scale = 0;
    for (size_t e = 0; e < (size_t)n * (size_t)n; e++)
        scale = fmax(scale, fabs(fd[e]));
    for (int32_t k = 0; jp != NULL && k < td_sparse_csc_nnz(jp); k++)
        scale = fmax(scale, fabs(jvals[k]));
    if (scale == 0)
        return;
    for (int32_t c = 0; c < n; c++) {
        int32_t k = jp != NULL ? jp->Ap[c] : 0, kend = jp != NULL ? jp->Ap[c + 1] : 0;
        for (int32_t r = 0; r < n; r++) {
            double an = 0;
            if (k < kend && jp->Ai[k] == r)
                an = jvals[k++];
            double e = fabs(an - fd[(size_t)c * (size_t)n + (size_t)r]) / scale;
            if (e > *max_rel) {
                *max_rel = e;
                *wi = r;
                *wj = c;
            }
        }
    }
}

td_status td_newmark_check_jacobian(const td_newmark_config *cfg, int32_t n, double t_s,
                                    const double *q, const double *qd, double *max_rel_err,
                                    int32_t *worst_i, int32_t *worst_j, td_error *err)
{
    *max_rel_err = 0;
    if (cfg->force == NULL || n < 1)
        return td_error_set(err, TD_EINVAL, "jacobian check: needs a force callback and n >= 1");
    const td_sparse_csc *jp = cfg->jac_pattern;
    int32_t nj = jp != NULL ? td_sparse_csc_nnz(jp) : 0;
    size_t un = (size_t)n, ujn = nj > 0 ? (size_t)nj : 1;
    double *jq = calloc(ujn, sizeof *jq), *jqd = calloc(ujn, sizeof *jqd);
    double *fdq = calloc(un * un, sizeof *fdq), *fdqd = calloc(un * un, sizeof *fdqd);
    double *x = malloc(un * sizeof *x), *xd = malloc(un * sizeof *xd);
    double *fp = malloc(un * sizeof *fp), *fm = malloc(un * sizeof *fm);
    td_status s = TD_OK;
    if (!jq || !jqd || !fdq || !fdqd || !x || !xd || !fp || !fm) {
        s = td_error_set(err, TD_ENOMEM, "jacobian check: out of memory for %ld DOF", (long)n);
        goto done;
    }
    if (cfg->force(cfg->force_user, t_s, q, qd, fp, nj > 0 ? jq : NULL, nj > 0 ? jqd : NULL)) {
        s = td_error_set(err, TD_EINVAL, "jacobian check: force callback failed");
        goto done;
    }
    memcpy(x, q, un * sizeof *x);
    memcpy(xd, qd, un * sizeof *xd);
    for (int pass = 0; pass < 2; pass++) {
        double *var = pass == 0 ? x : xd, *fd = pass == 0 ? fdq : fdqd;
        for (int32_t c = 0; c < n; c++) {
            /* Central differences balance truncation (h^2) against
             * cancellation (eps/h): h ~ eps^(1/3) relative to the value. */
            double v0 = var[c];
            double h = cbrt(DBL_EPSILON) * fmax(fabs(v0), 1.0);
            var[c] = v0 + h;
            int rc = cfg->force(cfg->force_user, t_s, x, xd, fp, NULL, NULL);
            var[c] = v0 - h;
            rc |= cfg->force(cfg->force_user, t_s, x, xd, fm, NULL, NULL);
            var[c] = v0;
            if (rc != 0) {
                s = td_error_set(err, TD_EINVAL, "jacobian check: force callback failed");
                goto done;
            }
            for (int32_t r = 0; r < n; r++)
                fd[(size_t)c * un + (size_t)r] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    int32_t wi = -1, wj = -1;
    compare_jacobian(jp, jq, fdq, n, max_rel_err, &wi, &wj);
    compare_jacobian(jp, jqd, fdqd, n, max_rel_err, &wi, &wj);
    if (worst_i != NULL)
        *worst_i = wi;
    if (worst_j != NULL)
        *worst_j = wj;
done:
    free(jq);
    free(jqd);
    free(fdq);
    free(fdqd);
    free(x);
    free(xd);
    free(fp);
    free(fm);
    return s;
}
