/* Toothed-wheel coupling: Jacobians against finite differences, the
 * equivalent linear spring, rotational symmetry (no 1X), dissipation,
 * torque balance, friction regularisation, misalignment, fretting, packet
 * scatter, the optimised evaluation against reference loops, the
 * semi-coupling inertia and the error paths. */
#include "tdtest.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "turbodiag/coupling.h"

#define N TD_COUPLING_NDOF
#define PI 3.14159265358979323846
/* 3000 rpm, the paper's service speed. */
#define OMEGA (2.0 * PI * 50.0)

/* splitmix64: small deterministic PRNG for the random states. */
static uint64_t rng_state;
static double urand(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) / 9007199254740992.0 * 2.0 - 1.0; /* [-1, 1) */
}

static td_coupling_model *make(const td_coupling *c, double omega)
{
    td_error err;
    td_coupling_model *cm = td_coupling_alloc(c, omega, &err);
    if (!cm)
        fprintf(stderr, "alloc failed: %s\n", err.msg);
    assert_non_null(cm);
    return cm;
}

/* Random state: translations up to lat_m, tilts up to tilt_rad, and the
 * given twist on top of a random one up to twist_rad; rates up to
 * rate_m_s (angles scaled by 1/R). */
static void random_state(double q[N], double qd[N], double lat_m, double tilt_rad, double twist0,
                         double twist_rad, double rate_m_s)
{
    const double R = 0.374;
    for (int h = 0; h < 2; h++) {
        double *x = q + 5 * h, *xd = qd + 5 * h;
        x[0] = lat_m * urand();
        x[1] = lat_m * urand();
        x[2] = twist_rad * urand();
        x[3] = tilt_rad * urand();
        x[4] = tilt_rad * urand();
        xd[0] = rate_m_s * urand();
        xd[1] = rate_m_s * urand();
        xd[2] = rate_m_s / R * urand();
        xd[3] = rate_m_s / R * urand();
        xd[4] = rate_m_s / R * urand();
    }
    q[7] += twist0;
}

static int same_contacts(const td_coupling_state *a, const td_coupling_state *b, int n)
{
    for (int k = 0; k < n; k++)
        if (a[k].contact != b[k].contact || a[k].radial_contact != b[k].radial_contact)
            return 0;
    return 1;
}

/* Largest |J - J_fd| over a column, relative to the largest |J| of that
 * column (floored at 1e-9 of the largest entry of the whole matrix so that
 * an all-zero column is judged on the absolute scale).  Returns -1 when a
 * perturbation crosses a gap edge (the law has a kink there and central
 * differences are not defined): the caller draws another state. */
static double fd_error(const td_coupling_model *cm, double spin, const double q[N],
                       const double qd[N], int wrt_rate)
{
    const int nz = td_coupling_packets(cm);
    td_coupling_state *s0 = calloc((size_t)nz, sizeof *s0), *s1 = calloc((size_t)nz, sizeof *s1);
    double F[N], J[N * N], Jd[N * N], Fp[N], Fm[N], Jfd[N * N];
    td_coupling_eval(cm, 0, spin, q, qd, F, J, Jd, s0);
    const double *Ja = wrt_rate ? Jd : J;
    for (int j = 0; j < N; j++) {
        /* Steps: 1e-10 m (1e-10/R rad) keeps round-off and the curvature of
         * the friction regularisation (scale v_reg = 1e-4 m/s, reached
         * through Omega * step) far below the tolerance; 1e-8 m/s for
         * rates. */
        const double base = wrt_rate ? 1e-8 : 1e-10;
        const double h = (j % 5 < 2) ? base : base / 0.374;
        double qp[N], qm[N], qdp[N], qdm[N];
        memcpy(qp, q, sizeof qp);
        memcpy(qm, q, sizeof qm);
        memcpy(qdp, qd, sizeof qdp);
        memcpy(qdm, qd, sizeof qdm);
        if (wrt_rate) {
            qdp[j] += h;
            qdm[j] -= h;
        } else {
            qp[j] += h;
            qm[j] -= h;
        }
        td_coupling_eval(cm, 0, spin, qp, qdp, Fp, NULL, NULL, s1);
        int ok = same_contacts(s0, s1, nz);
        td_coupling_eval(cm, 0, spin, qm, qdm, Fm, NULL, NULL, s1);
        ok = ok && same_contacts(s0, s1, nz);
        if (!ok) {
            free(s0);
            free(s1);
            return -1;
        }
        for (int i = 0; i < N; i++)
            Jfd[i * N + j] = (Fp[i] - Fm[i]) / (2 * h);
    }
    double gmax = 0;
    for (int i = 0; i < N * N; i++)
        gmax = fmax(gmax, fabs(Ja[i]));
    double worst = 0;
    for (int j = 0; j < N; j++) {
        double cmax = 1e-9 * gmax, emax = 0;
        for (int i = 0; i < N; i++) {
            cmax = fmax(cmax, fabs(Ja[i * N + j]));
            emax = fmax(emax, fabs(Ja[i * N + j] - Jfd[i * N + j]));
        }
        worst = fmax(worst, emax / cmax);
    }
    free(s0);
    free(s1);
    return worst;
}

/* Column-relative tolerance of the analytic Jacobians against central
 * differences.  Measured (printed) 2e-9..1e-6: the dF/dqd columns of
 * sliding packets are limited by round-off (eps |F| / h with |F| ~ 1e7 N)
 * against the truncation error of the regularised sign (h^2 / (2 v_reg^2)
 * relative), both ~5e-7 at the chosen steps. */
#define JAC_TOL 1e-5

static void check_jacobians(const td_coupling_model *cm, double lat, double tilt, double twist0,
                            double twist, double rate, int want_contact, int want_gap)
{
    const int nz = td_coupling_packets(cm);
    td_coupling_state *st = calloc((size_t)nz, sizeof *st);
    int done = 0, tries = 0;
    double worst_q = 0, worst_qd = 0;
    while (done < 6 && tries < 60) {
        tries++;
        double q[N], qd[N], F[N];
        random_state(q, qd, lat, tilt, twist0, twist, rate);
        const double spin = PI * urand();
        td_coupling_eval(cm, 0, spin, q, qd, F, NULL, NULL, st);
        int nc = 0, ng = 0;
        for (int k = 0; k < nz; k++) {
            nc += st[k].contact != 0;
            ng += st[k].contact == 0;
        }
        if ((want_contact && nc == 0) || (want_gap && ng == 0))
            continue;
        const double eq = fd_error(cm, spin, q, qd, 0);
        const double eqd = fd_error(cm, spin, q, qd, 1);
        if (eq < 0 || eqd < 0)
            continue; /* a perturbation crossed a gap edge */
        worst_q = fmax(worst_q, eq);
        worst_qd = fmax(worst_qd, eqd);
        done++;
    }
    free(st);
    printf("  jacobian: %d states, max column-relative error dF/dq %.2e, dF/dqd %.2e\n", done,
           worst_q, worst_qd);
    assert_true(done >= 4);
    assert_true(worst_q <= JAC_TOL);
    assert_true(worst_qd <= JAC_TOL);
}

static void jacobian_inside_gap(void **state)
{
    (void)state;
    rng_state = 1;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    /* Lateral motion well inside the 90 um gap: only the oil film acts. */
    td_coupling_state st[80];
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[0] = 10e-6;
    td_coupling_eval(cm, 0, 0.3, q, qd, F, NULL, NULL, st);
    for (int k = 0; k < 80; k++)
        assert_int_equal(st[k].contact, 0);
    check_jacobians(cm, 10e-6, 2e-5, 0.0, 2e-5, 1e-2, 0, 1);
    td_coupling_free(cm);
}

static void jacobian_in_contact_with_slip(void **state)
{
    (void)state;
    rng_state = 2;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    const double tw0 = td_coupling_static_twist_rad(cm);
    /* Torque preload plus lateral motion and tilts: packets on both flanks
     * and in the gap, sliding axially (tilt) and radially (lateral). */
    check_jacobians(cm, 40e-6, 1e-4, tw0, 1e-6, 2e-2, 1, 0);
    /* Tiny motion about the preload: every packet on the loaded flank, slip
     * speeds around v_reg. */
    check_jacobians(cm, 0.05e-6, 1e-7, tw0, 1e-9, 1e-4, 1, 0);
    td_coupling_free(cm);
}

/* The faulted coupling of several tests: every seventh of the 80 packets
 * fretted (20 um more gap, friction 0.3, 40 % of its stiffness lost), with
 * a parallel and an angular misalignment.  dmg (80 entries, the caller's)
 * holds the fretted flags that c then points to. */
static void set_faults(td_coupling *c, bool dmg[80])
{
    for (int k = 0; k < 80; k++)
        dmg[k] = k % 7 == 0;
    c->fretting_packets = dmg;
    c->fretting_extra_gap_m = 20e-6;
    c->fretting_friction = 0.3;
    c->fretting_stiffness_loss = 0.4;
    c->offset_y_m = 30e-6;
    c->offset_z_m = -20e-6;
    c->angle_y_rad = 5e-5;
    c->angle_z_rad = -3e-5;
}

static void jacobian_with_faults_and_radial_stop(void **state)
{
    (void)state;
    rng_state = 3;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    bool dmg[80];
    set_faults(&c, dmg);
    td_coupling_model *cm = make(&c, OMEGA);
    td_coupling_set_radial_stop(cm, 30e-6);
    check_jacobians(cm, 40e-6, 1e-4, td_coupling_static_twist_rad(cm), 1e-6, 2e-2, 1, 1);
    td_coupling_free(cm);
}

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Eq. 4, 5 and 8 done the long way, in global coordinates: the notch
 * points P_ik = C_i + U_i + p_ik + theta_i x p_ik (small rotations),
 * d_12k = A3^T A1^T (P_2k - P_1k) with the notch frame of half 1, and the
 * forces and moments at the nodes as sums of F_2k and p_2k x F_2k (and
 * their opposites on half 1).  This checks the library's compact
 * mesh-plane formulation and all its signs. */
static void global_geometry_agrees(void **state)
{
    (void)state;
    rng_state = 11;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    const double R = c.notch_radius_m, a = c.axial_offset_m;
    const double al0 = asin(c.notch_width_m / (2 * R));
    td_coupling_state st[80];
    for (int s = 0; s < 5; s++) {
        double q[N], qd[N], F[N];
        random_state(q, qd, 40e-6, 1e-4, td_coupling_static_twist_rad(cm), 2e-6, 1e-2);
        const double spin = 2 * PI * urand();
        td_coupling_eval(cm, 0, spin, q, qd, F, NULL, NULL, st);
        double Fg[N] = {0}, fscale = 0;
        for (int k = 0; k < 80; k++) {
            const double u = 2 * PI * k / 80 + spin, psi = u + al0;
            const double ex[3] = {1, 0, 0};
            const double ey[3] = {0, cos(1.5 * PI + u), sin(1.5 * PI + u)}; /* A3(gamma_k) */
            const double ez[3] = {0, -sin(1.5 * PI + u), cos(1.5 * PI + u)};
            const double p1[3] = {a, R * cos(psi), R * sin(psi)};
            const double p2[3] = {-a, R * cos(psi), R * sin(psi)};
            const double th1[3] = {q[2], q[3], q[4]}, th2[3] = {q[7], q[8], q[9]};
            double r1[3], r2[3];
            cross3(th1, p1, r1);
            cross3(th2, p2, r2);
            const double D[3] = {r2[0] - r1[0], q[5] + r2[1] - q[0] - r1[1],
                                 q[6] + r2[2] - q[1] - r1[2]};
            const double d[3] = {D[0], D[1] * ey[1] + D[2] * ey[2], D[1] * ez[1] + D[2] * ez[2]};
            for (int i = 0; i < 3; i++)
                td_assert_near(st[k].d_m[i], d[i], 1e-15);
            double G[3], M1[3], M2[3];
            for (int i = 0; i < 3; i++)
                G[i] = st[k].force_n[0] * ex[i] + st[k].force_n[1] * ey[i] +
                       st[k].force_n[2] * ez[i];
            cross3(p2, G, M2);
            cross3(p1, G, M1);
            Fg[5] += G[1];
            Fg[6] += G[2];
            Fg[7] += M2[0];
            Fg[8] += M2[1];
            Fg[9] += M2[2];
            Fg[0] -= G[1];
            Fg[1] -= G[2];
            Fg[2] -= M1[0];
            Fg[3] -= M1[1];
            Fg[4] -= M1[2];
            fscale = fmax(fscale, fabs(st[k].force_n[1]));
        }
        for (int i = 0; i < N; i++)
            td_assert_near(F[i], Fg[i], 1e-9 * 80 * fscale);
        /* Eq. 6: the rate is the time derivative along q + qd t with the
         * shaft turning at Omega (central difference, h = 1e-7 s). */
        const double h = 1e-7;
        double qp[N], qm[N];
        td_coupling_state sp[80], sm[80];
        for (int i = 0; i < N; i++) {
            qp[i] = q[i] + h * qd[i];
            qm[i] = q[i] - h * qd[i];
        }
        td_coupling_eval(cm, 0, spin + OMEGA * h, qp, qd, F, NULL, NULL, sp);
        td_coupling_eval(cm, 0, spin - OMEGA * h, qm, qd, F, NULL, NULL, sm);
        for (int k = 0; k < 80; k++)
            for (int i = 0; i < 3; i++)
                td_assert_near(st[k].dd_m_s[i], (sp[k].d_m[i] - sm[k].d_m[i]) / (2 * h), 1e-8);
    }
    td_coupling_free(cm);
}

/* Equivalent linear spring: gap 0, no friction, no oil film.  The closed
 * form is built here from the mesh-plane relative motion, independently of
 * the library's packet loop. */
static void closed_form_stiffness(double ky, int nz, double R, double b, double a, double K[N * N])
{
    const double cos0 = cos(asin(b / (2 * R)));
    const double klat = nz * ky / 2.0;            /* sum ky sin^2 = NZ ky / 2 */
    const double ktor = nz * ky * R * R * cos0 * cos0;
    /* Ey = v2 - v1 - a gamma1 - a gamma2, Ez = w2 - w1 + a beta1 + a beta2,
     * twist = alpha2 - alpha1 (mesh plane a from each node). */
    const double gy[N] = {-1, 0, 0, 0, -a, 1, 0, 0, 0, -a};
    const double gz[N] = {0, -1, 0, a, 0, 0, 1, 0, a, 0};
    const double gt[N] = {0, 0, -1, 0, 0, 0, 0, 1, 0, 0};
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++)
            K[i * N + j] = klat * (gy[i] * gy[j] + gz[i] * gz[j]) + ktor * gt[i] * gt[j];
}

static void zero_gap_is_linear_spring(void **state)
{
    (void)state;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    c.gap_m = 0;
    c.friction = 0;
    c.c_y_n_s_m = 0;
    td_coupling_model *cm = make(&c, OMEGA);
    double K[N * N], Klib[N * N];
    closed_form_stiffness(c.k_y_n_m, c.packets, c.notch_radius_m, c.notch_width_m,
                          c.axial_offset_m, K);
    td_coupling_linear_stiffness(cm, Klib);
    double kmax = 0;
    for (int i = 0; i < N * N; i++)
        kmax = fmax(kmax, fabs(K[i]));
    double worst = 0, worst_lib = 0;
    for (int s = 0; s < 7; s++) {
        const double spin = 0.37 * s;
        double q[N] = {0}, qd[N] = {0}, F[N], J[N * N], Jd[N * N];
        td_coupling_eval(cm, 0, spin, q, qd, F, J, Jd, NULL);
        for (int i = 0; i < N * N; i++)
            worst = fmax(worst, fabs(-J[i] - K[i]) / kmax);
        /* The force is linear: F = -K q for a random q. */
        for (int i = 0; i < N; i++)
            q[i] = (i % 5 < 2 ? 1e-5 : 1e-5 / 0.374) * urand();
        td_coupling_eval(cm, 0, spin, q, qd, F, NULL, NULL, NULL);
        for (int i = 0; i < N; i++) {
            double kq = 0;
            for (int j = 0; j < N; j++)
                kq += K[i * N + j] * q[j];
            td_assert_near(F[i], -kq, 1e-10 * kmax * 1e-5);
        }
    }
    for (int i = 0; i < N * N; i++)
        worst_lib = fmax(worst_lib, fabs(Klib[i] - K[i]) / kmax);
    printf("  linear spring: max |dF/dq + K| / max K = %.2e (eval), %.2e (library K); "
           "lateral %.4e N/m, torsional %.4e N m/rad\n",
           worst, worst_lib, K[0], K[2 * N + 2]);
    assert_true(worst <= 1e-12);
    assert_true(worst_lib <= 1e-12);
    td_coupling_free(cm);
}

/* |H_m| of the m-th harmonic of x over one revolution of n samples. */
static double harmonic(const double *x, int n, int m)
{
    double re = 0, im = 0;
    for (int j = 0; j < n; j++) {
        const double th = 2 * PI * (double)m * j / n;
        re += x[j] * cos(th);
        im -= x[j] * sin(th);
    }
    return hypot(re, im) / n;
}

/* Lateral force on the driven half over one revolution at constant q:
 * the torque preload plus a lateral offset of 3 um, larger than the 0.4 um
 * preload penetration, so packets leave and re-enter contact. */
static void lateral_force_over_revolution(const td_coupling *c, double *fy, int ns)
{
    td_coupling_model *cm = make(c, OMEGA);
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = td_coupling_static_twist_rad(cm);
    q[5] = 3e-6;
    q[6] = -1e-6;
    for (int j = 0; j < ns; j++) {
        td_coupling_eval(cm, 0, 2 * PI * j / ns, q, qd, F, NULL, NULL, NULL);
        fy[j] = F[5];
    }
    td_coupling_free(cm);
}

static void symmetric_coupling_has_no_1x(void **state)
{
    (void)state;
    enum { NS = 1600 };       /* 20 samples per mesh period of 80 packets */
    double *fy = malloc(NS * sizeof *fy);
    td_coupling c;
    td_coupling_paper_defaults(&c);
    lateral_force_over_revolution(&c, fy, NS);
    const double mean = fabs(harmonic(fy, NS, 0));
    double hmax = 0;
    for (int m = 1; m < c.packets; m++)
        hmax = fmax(hmax, harmonic(fy, NS, m));
    const double hmesh = harmonic(fy, NS, c.packets);
    printf("  symmetric: mean %.4e N, max |H_1..H_79| %.2e N, |H_80| (mesh) %.4e N\n", mean,
           hmax, hmesh);
    assert_true(mean > 1e3);
    assert_true(hmax <= 1e-12 * mean);
    /* The mesh harmonic is there (packets change contact as they pass),
     * small against the mean but many orders above the others. */
    assert_true(hmesh >= 1e-6 * mean);
    assert_true(hmesh >= 1e6 * hmax);

    /* Positive control: fretting on 10 adjacent packets breaks the symmetry
     * and a 1X component appears. */
    bool dmg[80] = {false};
    for (int k = 0; k < 10; k++)
        dmg[k] = true;
    c.fretting_packets = dmg;
    c.fretting_extra_gap_m = 5e-6;
    lateral_force_over_revolution(&c, fy, NS);
    const double h1 = harmonic(fy, NS, 1);
    printf("  fretted subset: |H_1| %.4e N (mean %.4e N)\n", h1, fabs(harmonic(fy, NS, 0)));
    assert_true(h1 >= 1e-3 * fabs(harmonic(fy, NS, 0)));
    free(fy);
}

static void dissipation_is_nonnegative(void **state)
{
    (void)state;
    rng_state = 5;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    td_coupling_model *c0 = make(&c, 0.0); /* no frame rotation */
    const double tw0 = td_coupling_static_twist_rad(cm);
    td_coupling_state st[80];
    double worst_identity = 0;
    int nslip = 0;
    for (int s = 0; s < 200; s++) {
        double q[N], qd[N], F[N], F0[N];
        random_state(q, qd, 60e-6, 1e-4, tw0 * (s % 2), 3e-6, 3e-2);
        const double spin = PI * urand();
        td_coupling_eval(cm, 0, spin, q, qd, F, NULL, NULL, st);
        double total = 0;
        for (int k = 0; k < 80; k++) {
            assert_true(st[k].power_w >= 0);
            total += st[k].power_w;
            nslip += st[k].contact != 0 && st[k].slip_m_s > 1e-3;
        }
        assert_true(total >= 0);
        /* Without frame rotation the dissipative generalised forces are
         * F(q, qd) - F(q, 0) and their power -(F - F0) . qd must equal the
         * packets' dissipation. */
        const double qd0[N] = {0};
        td_coupling_eval(c0, 0, spin, q, qd, F, NULL, NULL, st);
        td_coupling_eval(c0, 0, spin, q, qd0, F0, NULL, NULL, NULL);
        double pgen = 0, ppk = 0;
        for (int i = 0; i < N; i++)
            pgen -= (F[i] - F0[i]) * qd[i];
        for (int k = 0; k < 80; k++)
            ppk += st[k].power_w;
        assert_true(pgen >= -1e-12 * fabs(ppk));
        if (ppk > 0)
            worst_identity = fmax(worst_identity, fabs(pgen - ppk) / ppk);
    }
    printf("  dissipation: 200 states, %d sliding packet contacts, "
           "max |(-dF . qd) - sum P_k| / sum P_k = %.2e\n",
           nslip, worst_identity);
    assert_true(nslip > 100);
    assert_true(worst_identity <= 1e-9);
    td_coupling_free(cm);
    td_coupling_free(c0);
}

static void torque_balance(void **state)
{
    (void)state;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    const double T = td_coupling_torque_n_m(cm);
    td_assert_rel(T, 0.70 * 40e6 / OMEGA, 1e-14);
    const double tw = td_coupling_static_twist_rad(cm);
    /* Independent figure: every packet pressed k_y (d2 - gap), lever arm
     * R cos(alpha0), so d2 = gap + T / (NZ k_y R cos alpha0). */
    const double Rc = 0.374 * cos(asin(15.18e-3 / (2 * 0.374)));
    td_assert_rel(tw, -(90e-6 + T / (80 * 7.47e9 * Rc)) / Rc, 1e-12);
    td_coupling_state st[80];
    td_coupling_summary sum;
    for (int s = 0; s < 5; s++) {
        double q[N] = {0}, qd[N] = {0}, F[N];
        q[2] = 1e-3; /* a common rigid torsion does not matter */
        q[7] = 1e-3 + tw;
        td_coupling_eval(cm, 0, 0.21 * s, q, qd, F, NULL, NULL, st);
        td_assert_rel(F[7], T, 1e-10);
        td_assert_rel(F[2], -T, 1e-10);
        const int lat[] = {0, 1, 3, 4, 5, 6, 8, 9};
        for (int i = 0; i < 8; i++)
            td_assert_near(F[lat[i]], 0.0, 1e-9 * T / 0.374);
        td_coupling_summarize(st, 80, &sum);
        td_assert_near(sum.loaded_share, 1.0, 0.0);
        td_assert_near(sum.power_w, 0.0, 1e-20);
        td_coupling_set_torque_pair(cm, 1);
        td_coupling_eval(cm, 0, 0.21 * s, q, qd, F, NULL, NULL, NULL);
        td_assert_near(F[2], 0.0, 1e-9 * T);
        td_assert_near(F[7], 0.0, 1e-9 * T);
        td_coupling_set_torque_pair(cm, 0);
    }
    printf("  torque: T = %.6e N m, static twist %.6e rad, packet load %.1f N\n", T, tw,
           sum.max_force_n);
    td_coupling_free(cm);

    /* With fretted packets (larger gap, lower k_y) the solved twist still
     * carries exactly T, now on fewer or weaker packets. */
    bool dmg[80] = {false};
    for (int k = 0; k < 80; k += 3)
        dmg[k] = true;
    c.fretting_packets = dmg;
    c.fretting_extra_gap_m = 0.1e-6;
    c.fretting_stiffness_loss = 0.5;
    cm = make(&c, OMEGA);
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = td_coupling_static_twist_rad(cm);
    td_coupling_eval(cm, 0, 0.0, q, qd, F, NULL, NULL, st);
    td_assert_rel(F[7], T, 1e-10);
    td_coupling_free(cm);
}

/* Dissipated energy and mean friction moment over one revolution of a
 * prescribed motion: torque preload, a relative tilt of 1e-4 rad (axial
 * slip ~1.2e-2 m/s) and a 0.2 um lateral vibration at the mesh frequency. */
static void prescribed_revolution(double v_reg, double *energy_j, double *moment_n_m)
{
    td_coupling c;
    td_coupling_paper_defaults(&c);
    c.friction_reg_m_s = v_reg;
    td_coupling_model *cm = make(&c, OMEGA);
    const double tw = td_coupling_static_twist_rad(cm);
    enum { NS = 16000 };
    const double T = 2 * PI / OMEGA, dt = T / NS, wm = 80 * OMEGA;
    const double tilt = 1e-4, a = 0.035, amp = 0.2e-6;
    td_coupling_state st[80];
    double e = 0, m = 0;
    for (int j = 0; j <= NS; j++) {
        const double t = j * dt;
        double q[N] = {0}, qd[N] = {0}, F[N];
        /* gamma2 = tilt with v2 = a tilt keeps the mesh plane centred. */
        q[9] = tilt;
        q[5] = a * tilt + amp * sin(wm * t);
        qd[5] = amp * wm * cos(wm * t);
        q[7] = tw;
        td_coupling_eval(cm, t, OMEGA * t, q, qd, F, NULL, NULL, st);
        double p = 0;
        for (int k = 0; k < 80; k++)
            p += st[k].power_w;
        const double w = (j == 0 || j == NS) ? 0.5 : 1.0; /* trapezoid */
        e += w * p * dt;
        /* Moment about y on the driven node: axial friction of a tilt about
         * z acts at right angles to the tilt (the misaligned gear-coupling
         * moment). */
        m += w * F[8] * dt / T;
    }
    *energy_j = e;
    *moment_n_m = m;
    td_coupling_free(cm);
}

static void friction_regularisation_width_does_not_matter(void **state)
{
    (void)state;
    double e1, m1, e2, m2;
    prescribed_revolution(TD_COUPLING_DEFAULT_FRICTION_REG_M_S, &e1, &m1);
    prescribed_revolution(TD_COUPLING_DEFAULT_FRICTION_REG_M_S / 2, &e2, &m2);
    printf("  v_reg %.1e -> %.1e m/s: energy per revolution %.6e -> %.6e J (%.2e), "
           "mean moment %.6e -> %.6e N m (%.2e)\n",
           TD_COUPLING_DEFAULT_FRICTION_REG_M_S, TD_COUPLING_DEFAULT_FRICTION_REG_M_S / 2, e1,
           e2, fabs(e2 - e1) / e1, m1, m2, fabs(m2 - m1) / fabs(m1));
    assert_true(e1 > 0);
    /* Stated bound: halving v_reg changes both by less than 0.5 %. */
    assert_true(fabs(e2 - e1) <= 5e-3 * e1);
    assert_true(fabs(m2 - m1) <= 5e-3 * fabs(m1));
}

static void misalignment_is_displaced_driver(void **state)
{
    (void)state;
    rng_state = 7;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *ref = make(&c, OMEGA);
    c.offset_y_m = 40e-6;
    c.offset_z_m = -25e-6;
    c.angle_y_rad = 6e-5;  /* slope dy/dx of the driver's axis: gamma1 */
    c.angle_z_rad = -4e-5; /* slope dz/dx: beta1 = -angle_z */
    td_coupling_model *mis = make(&c, OMEGA);
    for (int s = 0; s < 5; s++) {
        double q[N], qd[N], qs[N], F1[N], F2[N], J1[N * N], J2[N * N], D1[N * N], D2[N * N];
        random_state(q, qd, 30e-6, 5e-5, td_coupling_static_twist_rad(ref), 1e-6, 1e-2);
        memcpy(qs, q, sizeof qs);
        qs[0] += 40e-6;
        qs[1] += -25e-6;
        qs[4] += 6e-5;
        qs[3] += 4e-5;
        const double spin = urand();
        td_coupling_eval(mis, 0, spin, q, qd, F1, J1, D1, NULL);
        td_coupling_eval(ref, 0, spin, qs, qd, F2, J2, D2, NULL);
        double fmax_ = 0;
        for (int i = 0; i < N; i++)
            fmax_ = fmax(fmax_, fabs(F2[i]));
        for (int i = 0; i < N; i++)
            td_assert_near(F1[i], F2[i], 1e-9 * fmax_);
        for (int i = 0; i < N * N; i++) {
            td_assert_near(J1[i], J2[i], 1e-9 * fabs(J2[i]) + 1e-3);
            td_assert_near(D1[i], D2[i], 1e-9 * fabs(D2[i]) + 1e-9);
        }
    }
    td_coupling_free(ref);
    td_coupling_free(mis);
}

static void fretting_changes_packets(void **state)
{
    (void)state;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *ref = make(&c, OMEGA);
    double K0[N * N], K1[N * N];
    td_coupling_linear_stiffness(ref, K0);
    /* Stiffness loss on every packet scales the linear stiffness. */
    c.fretting_stiffness_loss = 0.25;
    td_coupling_model *weak = make(&c, OMEGA);
    td_coupling_linear_stiffness(weak, K1);
    for (int i = 0; i < N * N; i++)
        td_assert_near(K1[i], 0.75 * K0[i], 1e-12 * fabs(K0[0]));
    td_coupling_free(weak);
    /* Extra gap on every packet: the static twist grows by extra / Rc. */
    c.fretting_stiffness_loss = 0;
    c.fretting_extra_gap_m = 10e-6;
    td_coupling_model *worn = make(&c, OMEGA);
    const double Rc = 0.374 * cos(asin(15.18e-3 / (2 * 0.374)));
    td_assert_rel(td_coupling_static_twist_rad(worn) - td_coupling_static_twist_rad(ref),
                  -10e-6 / Rc, 1e-9);
    td_coupling_free(worn);
    /* Raised friction on a subset raises the dissipation only there. */
    c.fretting_extra_gap_m = 0;
    c.fretting_friction = 0.3;
    bool dmg[80] = {false};
    dmg[4] = true;
    c.fretting_packets = dmg;
    td_coupling_model *rough = make(&c, OMEGA);
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = td_coupling_static_twist_rad(ref);
    q[9] = 1e-4; /* relative tilt: axial slip on every packet */
    q[5] = 0.035 * 1e-4; /* keeps the mesh plane centred */
    td_coupling_state s0[80], s1[80];
    td_coupling_eval(ref, 0, 0.1, q, qd, F, NULL, NULL, s0);
    td_coupling_eval(rough, 0, 0.1, q, qd, F, NULL, NULL, s1);
    for (int k = 0; k < 80; k++) {
        if (k == 4)
            td_assert_rel(s1[k].power_w, 3.0 * s0[k].power_w, 1e-12);
        else
            td_assert_rel(s1[k].power_w, s0[k].power_w, 1e-12);
    }
    assert_true(s0[4].power_w > 0);
    td_coupling_free(rough);
    td_coupling_free(ref);
}

/* Packet gaps of a model, read back through td_coupling_eval: at a twist
 * that loads every packet (no lateral motion, no rates, so no oil film)
 * packet k has d(2) - gap_k = N_k / k_y with N_k = -F_y,k. */
static void packet_gaps(const td_coupling_model *cm, double ky, double reach_m, double gap[80])
{
    const double Rc = 0.374 * cos(asin(15.18e-3 / (2 * 0.374)));
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = -reach_m / Rc;
    td_coupling_state st[80];
    td_coupling_eval(cm, 0, 0.0, q, qd, F, NULL, NULL, st);
    for (int k = 0; k < 80; k++) {
        assert_int_equal(st[k].contact, 1);
        gap[k] = st[k].d_m[1] + st[k].force_n[1] / ky;
    }
}

/* pitch_scatter_m = 0 leaves the model exactly as before the scatter
 * existed: the seed is not used, every gap is gap_m (+ the fretting wear),
 * and F and both Jacobians agree bit for bit between two seeds. */
static void zero_scatter_changes_nothing(void **state)
{
    (void)state;
    rng_state = 21;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    assert_int_equal(c.scatter_seed, TD_COUPLING_DEFAULT_SCATTER_SEED);
    td_assert_near(c.pitch_scatter_m, 0.0, 0.0);
    bool dmg[80] = {false};
    for (int k = 0; k < 80; k += 5)
        dmg[k] = true;
    c.fretting_packets = dmg;
    c.fretting_extra_gap_m = 0.3e-6;
    c.fretting_friction = 0.5;
    td_coupling_model *a = make(&c, OMEGA);
    c.scatter_seed = 987654321;
    td_coupling_model *b = make(&c, OMEGA);
    double gap[80];
    packet_gaps(a, c.k_y_n_m, 100e-6, gap);
    for (int k = 0; k < 80; k++)
        td_assert_near(gap[k], 90e-6 + (dmg[k] ? 0.3e-6 : 0.0), 1e-18);
    for (int s = 0; s < 5; s++) {
        double q[N], qd[N], Fa[N], Fb[N], Ja[N * N], Jb[N * N], Da[N * N], Db[N * N];
        random_state(q, qd, 1e-6, 1e-4, td_coupling_static_twist_rad(a), 1e-7, 1e-2);
        const double spin = PI * urand();
        td_coupling_eval(a, 0, spin, q, qd, Fa, Ja, Da, NULL);
        td_coupling_eval(b, 0, spin, q, qd, Fb, Jb, Db, NULL);
        assert_memory_equal(Fa, Fb, sizeof Fa);
        assert_memory_equal(Ja, Jb, sizeof Ja);
        assert_memory_equal(Da, Db, sizeof Da);
    }
    td_coupling_free(a);
    td_coupling_free(b);
}

/* Variance of one draw: 12 uniforms minus 6 truncated at |z| <= 3, by a
 * Monte Carlo of 2e7 draws outside this test (0.9812; the untruncated sum
 * has exactly 1).  Removing the mean of 80 draws scales the expected
 * population variance by 79/80. */
#define SCATTER_DRAW_VARIANCE 0.9812

/* The offsets are a fixed function of the seed, have zero mean (so the
 * mean clearance stays gap_m), stay within TD_COUPLING_SCATTER_MAX_Z
 * sigma and have the stated spread. */
static void scatter_is_fixed_zero_mean_bounded(void **state)
{
    (void)state;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    const double sigma = 1e-6, reach = 100e-6;
    c.pitch_scatter_m = sigma;
    double g1[80], g2[80];
    double pooled = 0, zmax = 0;
    const int seeds = 100;
    for (int seed = 0; seed < seeds; seed++) {
        c.scatter_seed = seed;
        td_coupling_model *cm = make(&c, OMEGA);
        packet_gaps(cm, c.k_y_n_m, reach, g1);
        td_coupling_free(cm);
        double mean = 0, var = 0;
        for (int k = 0; k < 80; k++)
            mean += (g1[k] - c.gap_m) / 80;
        for (int k = 0; k < 80; k++) {
            const double z = (g1[k] - c.gap_m) / sigma;
            var += z * z / 80;
            zmax = fmax(zmax, fabs(z));
        }
        /* Round-off of gap_m + offset and of the read-back: ~1e-20 m. */
        td_assert_near(mean, 0.0, 1e-17);
        pooled += var / seeds;
    }
    const double want = SCATTER_DRAW_VARIANCE * 79.0 / 80.0;
    printf("  scatter: pooled variance %.4f (expected %.4f), largest |offset| %.2f sigma\n",
           pooled, want, zmax);
    /* 8000 draws: relative standard error of the variance ~1.6 %. */
    td_assert_rel(pooled, want, 0.05);
    assert_true(zmax <= TD_COUPLING_SCATTER_MAX_Z);
    assert_true(zmax > 2.0); /* the draws do spread */
    /* The same seed gives the same gaps bit for bit; another seed others. */
    c.scatter_seed = 7;
    td_coupling_model *a = make(&c, OMEGA), *b = make(&c, OMEGA);
    packet_gaps(a, c.k_y_n_m, reach, g1);
    packet_gaps(b, c.k_y_n_m, reach, g2);
    assert_memory_equal(g1, g2, sizeof g1);
    td_coupling_free(b);
    c.scatter_seed = 8;
    b = make(&c, OMEGA);
    packet_gaps(b, c.k_y_n_m, reach, g2);
    int differ = 0;
    for (int k = 0; k < 80; k++)
        differ += fabs(g1[k] - g2[k]) > 1e-3 * sigma;
    assert_true(differ >= 70);
    td_coupling_free(a);
    td_coupling_free(b);
}

/* With a scatter comparable to the 0.40 um preload penetration some
 * packets carry nothing; the static twist still carries exactly T. */
static void static_twist_accounts_for_scatter(void **state)
{
    (void)state;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *ref = make(&c, OMEGA);
    c.pitch_scatter_m = 0.3e-6;
    td_coupling_model *cm = make(&c, OMEGA);
    const double T = td_coupling_torque_n_m(cm);
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = td_coupling_static_twist_rad(cm);
    td_coupling_state st[80];
    td_coupling_summary sum;
    td_coupling_eval(cm, 0, 0.0, q, qd, F, NULL, NULL, st);
    td_coupling_summarize(st, 80, &sum);
    printf("  scatter 0.3 um: twist %.6e rad (identical packets %.6e), loaded share %.3f\n",
           q[7], td_coupling_static_twist_rad(ref), sum.loaded_share);
    td_assert_rel(F[7], T, 1e-10);
    assert_true(sum.loaded_share < 1.0 && sum.loaded_share > 0.5);
    assert_true(q[7] != td_coupling_static_twist_rad(ref));
    td_coupling_free(cm);
    td_coupling_free(ref);
}

/* The analytic Jacobians stay exact with scattered gaps (torque preload,
 * packets on both flanks, in the gap, sliding). */
static void jacobian_with_scatter(void **state)
{
    (void)state;
    rng_state = 23;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    c.pitch_scatter_m = 2e-6;
    c.scatter_seed = 3;
    td_coupling_model *cm = make(&c, OMEGA);
    check_jacobians(cm, 10e-6, 1e-4, td_coupling_static_twist_rad(cm), 1e-6, 2e-2, 1, 1);
    td_coupling_free(cm);
}

static void semi_coupling_inertia(void **state)
{
    (void)state;
    /* Paper: m = 241 kg, J_cp = 2.15e-3 m^4, J_cd = 1.075e-3 m^4 (area
     * moments).  The solid cylinder with that polar area moment has radius
     * (2 J_cp / pi)^(1/4) and I_p = m r^2 / 2 (independent formula). */
    double ip, id;
    assert_int_equal(td_coupling_mass_moments(241, 2.15e-3, 1.075e-3, 7850, &ip, &id, NULL), TD_OK);
    const double rh = pow(2 * 2.15e-3 / PI, 0.25);
    td_assert_rel(ip, 241 * rh * rh / 2, 1e-12);
    td_assert_rel(id, ip / 2, 1e-12);
    printf("  semi-coupling: hub radius %.4f m, length %.4f m, Ip %.4f kg m^2, Id %.4f kg m^2 "
           "(241 kg disk of R0 = 0.424 m: %.2f)\n",
           rh, 241 / (7850 * PI * rh * rh), ip, id, 241 * 0.424 * 0.424 / 2);
    /* Plausibility: less than a disk of the outer radius. */
    assert_true(ip < 241 * 0.424 * 0.424 / 2);
    td_error err;
    assert_int_equal(td_coupling_mass_moments(241, 0, 1e-3, 7850, &ip, &id, &err), TD_EINVAL);

    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_coupling_model *cm = make(&c, OMEGA);
    double M[25], G[25];
    for (int h = 0; h < 2; h++) {
        td_coupling_half_blocks(cm, h, M, G);
        td_assert_near(M[0], 241, 0);
        td_assert_near(M[6], 241, 0);
        td_assert_rel(M[12], c.half_polar_kg_m2, 0);
        td_assert_rel(M[18], c.half_diametral_kg_m2, 0);
        td_assert_rel(M[24], c.half_diametral_kg_m2, 0);
        /* Gyroscopic moment of a disk spinning at +Omega about x: tilting
         * about z at rate gamma' needs a moment about y of +Ip Omega
         * gamma'. */
        td_assert_rel(G[3 * 5 + 4], c.half_polar_kg_m2, 0);
        for (int i = 0; i < 5; i++)
            for (int j = 0; j < 5; j++) {
                td_assert_near(G[i * 5 + j], -G[j * 5 + i], 0);
                if (i != j)
                    td_assert_near(M[i * 5 + j], 0, 0);
            }
    }
    td_coupling_free(cm);
}

/* ---- Reference evaluation: the straightforward per-packet code that
 * td_coupling_eval used before it was optimised (kept verbatim apart from
 * the model struct), to check the optimised evaluation against. ---- */

/* Largest packet count of the reference model. */
#define REF_MAX_PACKETS 128

typedef struct ref_model {
    int nz;
    double R, Rc, Rs, x1, x2, c_y, k_z, v_reg, radial_gap, omega, torque;
    int torque_pair;
    double rmis[5];
    double ca[REF_MAX_PACKETS], sa[REF_MAX_PACKETS], cp[REF_MAX_PACKETS], sp[REF_MAX_PACKETS];
    double gap[REF_MAX_PACKETS], ky[REF_MAX_PACKETS], fric[REF_MAX_PACKETS];
} ref_model;

typedef struct ref_prow {
    int n;
    int col[4];
    double val[4];
} ref_prow;

static void ref_build_p(const ref_model *rm, ref_prow P[5])
{
    const double x1 = rm->x1, x2 = rm->x2;
    P[0] = (ref_prow){4, {0, 4, 5, 9}, {-1.0, -x1, 1.0, x2}};
    P[1] = (ref_prow){4, {1, 3, 6, 8}, {-1.0, x1, 1.0, -x2}};
    P[2] = (ref_prow){2, {2, 7, 0, 0}, {-1.0, 1.0, 0, 0}};
    P[3] = (ref_prow){2, {3, 8, 0, 0}, {-1.0, 1.0, 0, 0}};
    P[4] = (ref_prow){2, {4, 9, 0, 0}, {-1.0, 1.0, 0, 0}};
}

static void ref_apply_p(const ref_prow P[5], const double q[N], double r[5])
{
    for (int a = 0; a < 5; a++) {
        double s = 0;
        for (int t = 0; t < P[a].n; t++)
            s += P[a].val[t] * q[P[a].col[t]];
        r[a] = s;
    }
}

static void ref_congruence(const ref_prow P[5], const double A[25], double out[N * N])
{
    double B[5 * N];
    memset(B, 0, sizeof B);
    for (int a = 0; a < 5; a++)
        for (int b = 0; b < 5; b++) {
            const double ab = A[a * 5 + b];
            for (int t = 0; t < P[b].n; t++)
                B[a * N + P[b].col[t]] += ab * P[b].val[t];
        }
    memset(out, 0, sizeof(double) * N * N);
    for (int a = 0; a < 5; a++)
        for (int t = 0; t < P[a].n; t++) {
            const int i = P[a].col[t];
            const double pa = P[a].val[t];
            for (int j = 0; j < N; j++)
                out[i * N + j] += pa * B[a * N + j];
        }
}

/* The reference model of description c at speed omega.  The geometry and
 * the per-packet stiffness and friction come from c by the rules of
 * coupling.h; the gaps (which hold the seeded scatter) are read back from
 * td_coupling_eval of a probe model at standstill with the misalignment
 * removed: under a pure twist that loads every packet, d(2) - gap_k =
 * N_k / k_y,k with N_k = -F_y,k (no rates, so no oil film).  The read-back
 * carries a round-off of ~1e-20 m. */
static void ref_build(ref_model *rm, const td_coupling *c, double omega, double radial_gap,
                      int torque_pair)
{
    assert_true(c->packets <= REF_MAX_PACKETS);
    memset(rm, 0, sizeof *rm);
    const int nz = c->packets;
    rm->nz = nz;
    rm->R = c->notch_radius_m;
    const double alpha0 = asin(c->notch_width_m / (2.0 * c->notch_radius_m));
    rm->Rc = rm->R * cos(alpha0);
    rm->Rs = rm->R * sin(alpha0);
    rm->x1 = c->axial_offset_m;
    rm->x2 = -c->axial_offset_m;
    rm->c_y = c->c_y_n_s_m;
    rm->k_z = c->k_z_n_m;
    rm->v_reg = c->friction_reg_m_s;
    rm->radial_gap = radial_gap;
    rm->omega = omega;
    rm->torque = omega > 0 ? c->torque_share * c->power_w / omega : 0.0;
    rm->torque_pair = torque_pair;
    for (int k = 0; k < nz; k++) {
        const double ak = 2.0 * PI * (double)k / (double)nz;
        rm->ca[k] = cos(ak);
        rm->sa[k] = sin(ak);
        rm->cp[k] = cos(ak + alpha0);
        rm->sp[k] = sin(ak + alpha0);
        const int damaged = c->fretting_packets ? c->fretting_packets[k] : 1;
        rm->ky[k] = c->k_y_n_m * (damaged ? 1.0 - c->fretting_stiffness_loss : 1.0);
        rm->fric[k] = (damaged && c->fretting_friction > 0) ? c->fretting_friction : c->friction;
    }
    double qmis[N] = {0};
    qmis[0] = c->offset_y_m;
    qmis[1] = c->offset_z_m;
    qmis[3] = -c->angle_z_rad;
    qmis[4] = c->angle_y_rad;
    ref_prow P[5];
    ref_build_p(rm, P);
    double r[5];
    ref_apply_p(P, qmis, r); /* the driver columns of P carry the minus sign */
    for (int a = 0; a < 5; a++)
        rm->rmis[a] = r[a];

    td_coupling probe = *c;
    probe.offset_y_m = probe.offset_z_m = probe.angle_y_rad = probe.angle_z_rad = 0;
    td_coupling_model *pm = make(&probe, 0.0);
    const double reach = c->gap_m + c->fretting_extra_gap_m +
                         (TD_COUPLING_SCATTER_MAX_Z + 1) * c->pitch_scatter_m + 10e-6;
    double q[N] = {0}, qd[N] = {0}, F[N];
    q[7] = -reach / rm->Rc;
    td_coupling_state *st = calloc((size_t)nz, sizeof *st);
    td_coupling_eval(pm, 0, 0.0, q, qd, F, NULL, NULL, st);
    for (int k = 0; k < nz; k++) {
        assert_int_equal(st[k].contact, 1);
        rm->gap[k] = st[k].d_m[1] + st[k].force_n[1] / rm->ky[k];
    }
    free(st);
    td_coupling_free(pm);
}

static void ref_eval(const ref_model *cm, double spin_angle_rad, const double q[N],
                     const double qd[N], double F[N], double dFdq[N * N], double dFdqd[N * N],
                     td_coupling_state *per_packet_out)
{
    ref_prow P[5];
    ref_build_p(cm, P);
    double r[5], rd[5];
    ref_apply_p(P, q, r);
    ref_apply_p(P, qd, rd);
    for (int a = 0; a < 5; a++)
        r[a] += cm->rmis[a];

    const double cs = cos(spin_angle_rad), ss = sin(spin_angle_rad);
    const double W = cm->omega;
    const double R = cm->R, Rc = cm->Rc, Rs = cm->Rs;
    const double c = cm->c_y, vr2 = cm->v_reg * cm->v_reg;
    const double Ey = r[0], Ez = r[1], tw = r[2], db = r[3], dg = r[4];
    const double Eyd = rd[0], Ezd = rd[1], twd = rd[2], dbd = rd[3], dgd = rd[4];

    double Q[5] = {0};
    double Kr[25] = {0}, Cr[25] = {0};
    double Sss = 0, Scc = 0, Ssc = 0, Ss = 0, Sc = 0;

    for (int k = 0; k < cm->nz; k++) {
        const double su = cm->sa[k] * cs + cm->ca[k] * ss;
        const double cu = cm->ca[k] * cs - cm->sa[k] * ss;
        const double sps = cm->sp[k] * cs + cm->cp[k] * ss;
        const double cps = cm->cp[k] * cs - cm->sp[k] * ss;

        const double d1 = R * (sps * db - cps * dg);
        const double d2 = su * Ey - cu * Ez - Rc * tw;
        const double d3 = cu * Ey + su * Ez - Rs * tw;
        const double e1 = R * (cps * db + sps * dg);
        const double e2 = cu * Ey + su * Ez;
        const double e3 = -su * Ey + cu * Ez;
        const double dd1 = R * (sps * dbd - cps * dgd) + W * e1;
        const double dd2 = su * Eyd - cu * Ezd - Rc * twd + W * e2;
        const double dd3 = cu * Eyd + su * Ezd - Rs * twd + W * e3;

        double Fx = 0, Fy = -c * dd2, Fz = 0;
        double power = c * dd2 * dd2;
        int contact = 0, rcontact = 0;
        double ky2 = 0, kx2 = 0, cx1 = 0, kz2 = 0, kz3 = 0, cz3 = 0;

        const double gap = cm->gap[k];
        const double ad2 = fabs(d2);
        if (ad2 >= gap) {
            const double sg = d2 >= 0 ? 1.0 : -1.0;
            const double kk = cm->ky[k];
            const double Nk = kk * (ad2 - gap);
            contact = d2 >= 0 ? 1 : -1;
            Fy -= sg * Nk;
            ky2 = -kk;
            const double f = cm->fric[k];
            if (f > 0) {
                const double h1 = 1.0 / sqrt(dd1 * dd1 + vr2);
                const double h3 = 1.0 / sqrt(dd3 * dd3 + vr2);
                const double s1 = dd1 * h1, s3 = dd3 * h3;
                Fx = -f * Nk * s1;
                Fz = -f * Nk * s3;
                power += f * Nk * (dd1 * s1 + dd3 * s3);
                kx2 = -f * kk * sg * s1;
                kz2 = -f * kk * sg * s3;
                cx1 = -f * Nk * vr2 * h1 * h1 * h1;
                cz3 = -f * Nk * vr2 * h3 * h3 * h3;
            }
        }
        if (cm->radial_gap > 0 && fabs(d3) >= cm->radial_gap) {
            const double sg3 = d3 >= 0 ? 1.0 : -1.0;
            Fz -= cm->k_z * sg3 * (fabs(d3) - cm->radial_gap);
            kz3 = -cm->k_z;
            rcontact = 1;
        }

        Q[0] += su * Fy + cu * Fz;
        Q[1] += -cu * Fy + su * Fz;
        Q[2] += -Rc * Fy - Rs * Fz;
        Q[3] += R * sps * Fx;
        Q[4] += -R * cps * Fx;

        if (per_packet_out) {
            td_coupling_state *st = &per_packet_out[k];
            st->d_m[0] = d1;
            st->d_m[1] = d2;
            st->d_m[2] = d3;
            st->dd_m_s[0] = dd1;
            st->dd_m_s[1] = dd2;
            st->dd_m_s[2] = dd3;
            st->force_n[0] = Fx;
            st->force_n[1] = Fy;
            st->force_n[2] = Fz;
            st->contact = contact;
            st->radial_contact = rcontact;
            st->slip_m_s = sqrt(dd1 * dd1 + dd3 * dd3);
            st->power_w = power;
        }
        Sss += su * su;
        Scc += cu * cu;
        Ssc += su * cu;
        Ss += su;
        Sc += cu;
        if (!contact && !rcontact)
            continue;
        const double S2[3] = {su, -cu, -Rc};
        const double S3[3] = {cu, su, -Rs};
        double gy[3], gz[3], gx[5];
        for (int j = 0; j < 3; j++) {
            gy[j] = ky2 * S2[j];
            gz[j] = kz2 * S2[j] + kz3 * S3[j];
            gx[j] = kx2 * S2[j];
        }
        gz[0] += -W * cz3 * su;
        gz[1] += W * cz3 * cu;
        gx[3] = W * cx1 * R * cps;
        gx[4] = W * cx1 * R * sps;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                Kr[i * 5 + j] += S2[i] * gy[j] + S3[i] * gz[j];
                Cr[i * 5 + j] += cz3 * S3[i] * S3[j];
            }
        const double S13 = R * sps, S14 = -R * cps;
        for (int j = 0; j < 5; j++) {
            Kr[3 * 5 + j] += S13 * gx[j];
            Kr[4 * 5 + j] += S14 * gx[j];
        }
        Cr[3 * 5 + 3] += cx1 * S13 * S13;
        Cr[3 * 5 + 4] += cx1 * S13 * S14;
        Cr[4 * 5 + 3] += cx1 * S14 * S13;
        Cr[4 * 5 + 4] += cx1 * S14 * S14;
    }

    memset(F, 0, sizeof(double) * N);
    for (int a = 0; a < 5; a++)
        for (int t = 0; t < P[a].n; t++)
            F[P[a].col[t]] += P[a].val[t] * Q[a];
    if (cm->torque_pair) {
        F[2] += cm->torque;
        F[7] -= cm->torque;
    }

    Cr[0 * 5 + 0] += -c * Sss;
    Cr[0 * 5 + 1] += c * Ssc;
    Cr[0 * 5 + 2] += c * Rc * Ss;
    Cr[1 * 5 + 0] += c * Ssc;
    Cr[1 * 5 + 1] += -c * Scc;
    Cr[1 * 5 + 2] += -c * Rc * Sc;
    Cr[2 * 5 + 0] += c * Rc * Ss;
    Cr[2 * 5 + 1] += -c * Rc * Sc;
    Cr[2 * 5 + 2] += -c * Rc * Rc * cm->nz;
    const double cw = -c * W;
    Kr[0 * 5 + 0] += cw * Ssc;
    Kr[0 * 5 + 1] += cw * Sss;
    Kr[1 * 5 + 0] += -cw * Scc;
    Kr[1 * 5 + 1] += -cw * Ssc;
    Kr[2 * 5 + 0] += -cw * Rc * Sc;
    Kr[2 * 5 + 1] += -cw * Rc * Ss;

    ref_congruence(P, Kr, dFdq);
    ref_congruence(P, Cr, dFdqd);
}

static double max_abs(const double *x, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++)
        m = fmax(m, fabs(x[i]));
    return m;
}

/* Agreement of the optimised evaluation with the reference: every entry of
 * F, dF/dq and dF/dqd within OPT_REL_TOL of the largest entry of the same
 * reference array, and the per-packet states likewise (each field relative
 * to its largest value over the packets); contact flags identical.  The
 * optimised code sums the same terms in another order (in the frame of the
 * fixed notch angles, turned by the spin once) and shares one division
 * between the two friction directions.  Measured: F ~1e-15; dF/dq up to
 * 2e-14, dF/dqd and the friction forces of single packets up to 1.1e-13,
 * because the regularised sign amplifies the round-off of a slip speed
 * (~1e-18 m/s) by 1 / v_reg = 1e4 s/m and cx1, cz3 ~ (v^2 + v_reg^2)^-3/2
 * more still; the reference is exactly as uncertain. */
#define OPT_REL_TOL 1e-12

/* Per-case tallies, so the test can check that the random states did
 * visit every branch of the force law. */
typedef struct opt_tally {
    int loaded, reverse, gap, radial;
    double worst;               /* largest relative difference of all        */
    double worst_f, worst_j, worst_d, worst_st; /* F, dF/dq, dF/dqd, states */
} opt_tally;

static void compare_with_reference(const td_coupling *c, double omega, double radial_gap,
                                   int torque_pair, double lat, double tilt, double twist,
                                   double rate, int states, opt_tally *tl)
{
    td_coupling_model *cm = make(c, omega);
    if (radial_gap > 0)
        td_coupling_set_radial_stop(cm, radial_gap);
    td_coupling_set_torque_pair(cm, torque_pair);
    ref_model *rm = malloc(sizeof *rm);
    assert_non_null(rm);
    ref_build(rm, c, omega, radial_gap, torque_pair);
    const int nz = c->packets;
    td_coupling_state *so = calloc((size_t)nz, sizeof *so), *sr = calloc((size_t)nz, sizeof *sr);
    const double tw0 = td_coupling_static_twist_rad(cm);
    for (int s = 0; s < states; s++) {
        double q[N], qd[N], Fo[N], Fr[N], Jo[N * N], Jr[N * N], Do[N * N], Dr[N * N];
        /* Alternate the preload sign so that both flanks carry the load. */
        random_state(q, qd, lat, tilt, (s % 3 == 2) ? -tw0 : tw0, twist, rate);
        const double spin = 4 * PI * urand();
        ref_eval(rm, spin, q, qd, Fr, Jr, Dr, sr);
        /* All four combinations of the optional outputs. */
        td_coupling_eval(cm, 0, spin, q, qd, Fo, Jo, Do, so);
        double Fo2[N], Jo2[N * N], Do2[N * N];
        td_coupling_eval(cm, 0, spin, q, qd, Fo2, NULL, NULL, NULL);
        assert_memory_equal(Fo, Fo2, sizeof Fo);
        td_coupling_eval(cm, 0, spin, q, qd, Fo2, Jo2, NULL, NULL);
        assert_memory_equal(Fo, Fo2, sizeof Fo);
        assert_memory_equal(Jo, Jo2, sizeof Jo);
        td_coupling_eval(cm, 0, spin, q, qd, Fo2, NULL, Do2, NULL);
        assert_memory_equal(Do, Do2, sizeof Do);

        const double sf = max_abs(Fr, N), sj = max_abs(Jr, N * N), sd = max_abs(Dr, N * N);
        for (int i = 0; i < N; i++) {
            td_assert_near(Fo[i], Fr[i], OPT_REL_TOL * sf);
            tl->worst_f = fmax(tl->worst_f, fabs(Fo[i] - Fr[i]) / sf);
        }
        for (int i = 0; i < N * N; i++) {
            td_assert_near(Jo[i], Jr[i], OPT_REL_TOL * sj);
            td_assert_near(Do[i], Dr[i], OPT_REL_TOL * sd);
            tl->worst_j = fmax(tl->worst_j, fabs(Jo[i] - Jr[i]) / sj);
            tl->worst_d = fmax(tl->worst_d, fabs(Do[i] - Dr[i]) / sd);
        }
        double scale[13] = {0};
        for (int k = 0; k < nz; k++) {
            const double *x = sr[k].d_m;
            for (int m = 0; m < 3; m++) {
                scale[m] = fmax(scale[m], fabs(x[m]));
                scale[3 + m] = fmax(scale[3 + m], fabs(sr[k].dd_m_s[m]));
                scale[6 + m] = fmax(scale[6 + m], fabs(sr[k].force_n[m]));
            }
            scale[9] = fmax(scale[9], sr[k].slip_m_s);
            scale[10] = fmax(scale[10], sr[k].power_w);
        }
        for (int k = 0; k < nz; k++) {
            assert_int_equal(so[k].contact, sr[k].contact);
            assert_int_equal(so[k].radial_contact, sr[k].radial_contact);
            for (int m = 0; m < 3; m++) {
                td_assert_near(so[k].d_m[m], sr[k].d_m[m], OPT_REL_TOL * scale[m]);
                td_assert_near(so[k].dd_m_s[m], sr[k].dd_m_s[m], OPT_REL_TOL * scale[3 + m]);
                td_assert_near(so[k].force_n[m], sr[k].force_n[m], OPT_REL_TOL * scale[6 + m]);
            }
            td_assert_near(so[k].slip_m_s, sr[k].slip_m_s, OPT_REL_TOL * scale[9]);
            td_assert_near(so[k].power_w, sr[k].power_w, OPT_REL_TOL * scale[10]);
            for (int m = 0; m < 3; m++) {
                tl->worst_st = fmax(tl->worst_st, fabs(so[k].d_m[m] - sr[k].d_m[m]) / scale[m]);
                tl->worst_st = fmax(tl->worst_st,
                                    fabs(so[k].dd_m_s[m] - sr[k].dd_m_s[m]) / scale[3 + m]);
                tl->worst_st = fmax(tl->worst_st,
                                    fabs(so[k].force_n[m] - sr[k].force_n[m]) / scale[6 + m]);
            }
            tl->loaded += sr[k].contact > 0;
            tl->reverse += sr[k].contact < 0;
            tl->gap += sr[k].contact == 0;
            tl->radial += sr[k].radial_contact;
        }
    }
    tl->worst = fmax(fmax(tl->worst_f, tl->worst_j), fmax(tl->worst_d, tl->worst_st));
    printf("  vs reference (%d packets): largest difference F %.1e, dF/dq %.1e, dF/dqd %.1e, "
           "states %.1e of the largest entry\n",
           nz, tl->worst_f, tl->worst_j, tl->worst_d, tl->worst_st);
    free(so);
    free(sr);
    free(rm);
    td_coupling_free(cm);
}

/* The optimised td_coupling_eval against the reference code over random
 * states: the healthy coupling in service; the faulted one (fretting with
 * its own friction, misalignment, pitch scatter, radial stop, the torque
 * pair); an odd packet count with friction on the fretted packets only;
 * standstill (no torque, no turning notch frame). */
static void optimised_matches_reference(void **state)
{
    (void)state;
    rng_state = 31;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    opt_tally t1 = {0}, t2 = {0}, t3 = {0}, t4 = {0};
    compare_with_reference(&c, OMEGA, 0, 0, 40e-6, 1e-4, 1e-6, 2e-2, 40, &t1);

    bool dmg[80];
    set_faults(&c, dmg);
    c.pitch_scatter_m = 2e-6;
    c.scatter_seed = 5;
    compare_with_reference(&c, OMEGA, 30e-6, 1, 40e-6, 1e-4, 1e-6, 2e-2, 40, &t2);

    bool dmg13[13] = {false};
    dmg13[2] = dmg13[9] = true;
    c.packets = 13;
    c.fretting_packets = dmg13;
    c.friction = 0.0;
    compare_with_reference(&c, OMEGA / 3, 25e-6, 0, 60e-6, 1e-4, 1e-6, 5e-3, 40, &t3);

    td_coupling_paper_defaults(&c);
    compare_with_reference(&c, 0.0, 0, 1, 120e-6, 1e-4, 1e-6, 2e-2, 20, &t4);

    printf("  optimised vs reference: largest difference %.2e of the largest entry "
           "(%.2e, %.2e, %.2e, %.2e); packet states loaded %d, reverse %d, gap %d, radial %d\n",
           fmax(fmax(t1.worst, t2.worst), fmax(t3.worst, t4.worst)), t1.worst, t2.worst,
           t3.worst, t4.worst, t1.loaded + t2.loaded + t3.loaded + t4.loaded,
           t1.reverse + t2.reverse + t3.reverse + t4.reverse, t1.gap + t2.gap + t3.gap + t4.gap,
           t1.radial + t2.radial + t3.radial + t4.radial);
    /* Every case visits both flanks and the gap; the radial stop engages in
     * the cases that have one. */
    const opt_tally *all[4] = {&t1, &t2, &t3, &t4};
    for (int i = 0; i < 4; i++) {
        assert_true(all[i]->loaded > 0);
        assert_true(all[i]->reverse > 0);
        assert_true(all[i]->gap > 0);
    }
    assert_true(t2.radial > 0 && t3.radial > 0);
}

/* ---- Plain per-packet loop in the library's own algebra ----
 * td_coupling_eval runs its packet loop as branch-free passes over blocks
 * of packets, vectorised across the packets (and compiled for AVX2 and for
 * the baseline), with every sum over the packets still added in k order.
 * plain_eval below is the same algebra written as the obvious scalar loop,
 * one packet at a time with branches: the mesh-plane motion turned into the
 * frame of the fixed notch angles, the force law of coupling.h, the force
 * sums and the Jacobian sums of (sin^2, sin cos, cos^2, sin, cos, 1) of the
 * fixed angles, turned by the spin and mapped to the nodes by P^T ... P.
 * Every operation is the library's, in the library's order, so the two must
 * agree bit for bit; an independent formulation (ref_eval, above) checks
 * the algebra itself. */

typedef struct plain_model {
    int nz;
    double R, Rc, Rs, c0, s0, x1, x2, c_y, k_z, v_reg, radial_gap, omega, torque;
    int torque_pair;
    double rmis[5];
    double ca[REF_MAX_PACKETS], sa[REF_MAX_PACKETS];
    double gap[REF_MAX_PACKETS], ky[REF_MAX_PACKETS], fric[REF_MAX_PACKETS];
} plain_model;

/* r = P q with the library's order of terms. */
static void plain_p(const plain_model *pm, const double q[N], double r[5])
{
    r[0] = -q[0] - pm->x1 * q[4] + q[5] + pm->x2 * q[9];
    r[1] = -q[1] + pm->x1 * q[3] + q[6] - pm->x2 * q[8];
    r[2] = -q[2] + q[7];
    r[3] = -q[3] + q[8];
    r[4] = -q[4] + q[9];
}

/* y = P^T x, strided. */
static void plain_pt(const plain_model *pm, const double *x, int xs, double *y, int ys)
{
    const double a = x[0], b = x[xs], t = x[2 * xs], u = x[3 * xs], v = x[4 * xs];
    y[0] = -a;
    y[ys] = -b;
    y[2 * ys] = -t;
    y[3 * ys] = pm->x1 * b - u;
    y[4 * ys] = -pm->x1 * a - v;
    y[5 * ys] = a;
    y[6 * ys] = b;
    y[7 * ys] = t;
    y[8 * ys] = -pm->x2 * b + u;
    y[9 * ys] = pm->x2 * a + v;
}

/* out = P^T A P: rows of A P first, then its columns. */
static void plain_congruence(const plain_model *pm, const double A[25], double out[N * N])
{
    double B[5 * N];
    for (int a = 0; a < 5; a++)
        plain_pt(pm, A + a * 5, 1, B + a * N, 1);
    for (int j = 0; j < N; j++)
        plain_pt(pm, B + j, N, out + j, N);
}

/* The model of c without packet scatter (the gaps are then exact: nominal
 * plus the fretting's extra gap), by the rules of coupling.h. */
static void plain_build(plain_model *pm, const td_coupling *c, double omega, double radial_gap,
                        int torque_pair)
{
    assert_true(c->packets <= REF_MAX_PACKETS);
    assert_true(c->pitch_scatter_m == 0);
    memset(pm, 0, sizeof *pm);
    const int nz = c->packets;
    pm->nz = nz;
    pm->R = c->notch_radius_m;
    const double alpha0 = asin(c->notch_width_m / (2.0 * c->notch_radius_m));
    pm->c0 = cos(alpha0);
    pm->s0 = sin(alpha0);
    pm->Rc = pm->R * pm->c0;
    pm->Rs = pm->R * pm->s0;
    pm->x1 = c->axial_offset_m;
    pm->x2 = -c->axial_offset_m;
    pm->c_y = c->c_y_n_s_m;
    pm->k_z = c->k_z_n_m;
    pm->v_reg = c->friction_reg_m_s;
    pm->radial_gap = radial_gap > 0 ? radial_gap : 0.0;
    pm->omega = omega;
    pm->torque = omega > 0 ? c->torque_share * c->power_w / omega : 0.0;
    pm->torque_pair = torque_pair;
    for (int k = 0; k < nz; k++) {
        const double ak = 2.0 * PI * (double)k / (double)nz;
        pm->ca[k] = cos(ak);
        pm->sa[k] = sin(ak);
        const int damaged = c->fretting_packets ? c->fretting_packets[k] : 1;
        pm->gap[k] = 0.0;
        pm->gap[k] += c->gap_m + (damaged ? c->fretting_extra_gap_m : 0.0);
        pm->ky[k] = c->k_y_n_m * (damaged ? 1.0 - c->fretting_stiffness_loss : 1.0);
        pm->fric[k] = (damaged && c->fretting_friction > 0) ? c->fretting_friction : c->friction;
    }
    double qmis[N] = {0};
    qmis[0] = c->offset_y_m;
    qmis[1] = c->offset_z_m;
    qmis[3] = -c->angle_z_rad;
    qmis[4] = c->angle_y_rad;
    plain_p(pm, qmis, pm->rmis);
}

/* Sums over packets of coef (sin^2, sin cos, cos^2, sin, cos, 1). */
typedef struct plain_basis {
    double ss, sc, cc, s, c, n;
} plain_basis;

static void plain_basis_add(plain_basis *b, double coef, double s, double c)
{
    const double ts = coef * s, tc = coef * c;
    b->ss += ts * s;
    b->sc += ts * c;
    b->cc += tc * c;
    b->s += ts;
    b->c += tc;
    b->n += coef;
}

/* The sums of b for the angles turned by phi, (cf, sf) = cos and sin phi. */
static plain_basis plain_turn(const plain_basis *b, double cf, double sf)
{
    plain_basis o;
    o.ss = cf * cf * b->ss + 2 * cf * sf * b->sc + sf * sf * b->cc;
    o.sc = (cf * cf - sf * sf) * b->sc + cf * sf * (b->cc - b->ss);
    o.cc = cf * cf * b->cc - 2 * cf * sf * b->sc + sf * sf * b->ss;
    o.s = cf * b->s + sf * b->c;
    o.c = cf * b->c - sf * b->s;
    o.n = b->n;
    return o;
}

static void plain_eval(const plain_model *pm, double spin, const double q[N], const double qd[N],
                       double F[N], double dFdq[N * N], double dFdqd[N * N],
                       td_coupling_state *st)
{
    double r[5], rd[5];
    plain_p(pm, q, r);
    plain_p(pm, qd, rd);
    for (int a = 0; a < 5; a++)
        r[a] += pm->rmis[a];
    const double cs = cos(spin), ss = sin(spin), c0 = pm->c0, s0 = pm->s0;
    const double cps0 = cs * c0 - ss * s0, sps0 = ss * c0 + cs * s0;
    const double W = pm->omega, R = pm->R, Rc = pm->Rc, Rs = pm->Rs;
    const double Ey = r[0], Ez = r[1], tw = r[2], db = r[3], dg = r[4];
    const double Eyd = rd[0], Ezd = rd[1], twd = rd[2], dbd = rd[3], dgd = rd[4];
    /* d and d' of packet k: sin(alpha_k) al + cos(alpha_k) be + ga, with
     * (al, be) = (cf X - sf Y, sf X + cf Y) for su X + cu Y turned by the
     * spin (cf, sf). */
#define PLAIN_FRAME(X, Y, cf, sf, al, be)                                                        \
    const double al = (cf) * (X) - (sf) * (Y), be = (sf) * (X) + (cf) * (Y)
    PLAIN_FRAME(R * db, -R * dg, cps0, sps0, a1, b1);
    PLAIN_FRAME(Ey, -Ez, cs, ss, a2, b2);
    PLAIN_FRAME(Ez, Ey, cs, ss, a3, b3);
    PLAIN_FRAME(R * (dbd + W * dg), R * (W * db - dgd), cps0, sps0, a4, b4);
    PLAIN_FRAME(Eyd + W * Ez, W * Ey - Ezd, cs, ss, a5, b5);
    PLAIN_FRAME(Ezd - W * Ey, Eyd + W * Ez, cs, ss, a6, b6);
#undef PLAIN_FRAME
    const double g2 = -Rc * tw, g3 = -Rs * tw, g5 = -Rc * twd, g6 = -Rs * twd;
    const double c = pm->c_y, vr2 = pm->v_reg * pm->v_reg;

    double P1 = 0, P2 = 0, Q2 = 0, Pxs = 0, Pxc = 0;
    plain_basis by = {0}, bb = {0}, bz = {0}, bd = {0}, bx = {0}, ba = {0};
    for (int k = 0; k < pm->nz; k++) {
        const double sk = pm->sa[k], ck = pm->ca[k];
        const double d1 = sk * a1 + ck * b1;
        const double d2 = sk * a2 + ck * b2 + g2;
        const double d3 = sk * a3 + ck * b3 + g3;
        const double dd1 = sk * a4 + ck * b4;
        const double dd2 = sk * a5 + ck * b5 + g5;
        const double dd3 = sk * a6 + ck * b6 + g6;
        double Fx = 0, Fy = -c * dd2, Fz = 0;
        double power = c * dd2 * dd2;
        int contact = 0, rcontact = 0;
        if (fabs(d2) >= pm->gap[k]) {
            const double sg = d2 >= 0 ? 1.0 : -1.0;
            const double kk = pm->ky[k], f = pm->fric[k];
            const double Nk = kk * (fabs(d2) - pm->gap[k]);
            contact = d2 >= 0 ? 1 : -1;
            Fy -= sg * Nk;
            plain_basis_add(&by, -kk, sk, ck);
            if (f > 0) {
                /* v / sqrt(v^2 + v_reg^2) in both directions with one
                 * division, as the library has it. */
                const double r1 = sqrt(dd1 * dd1 + vr2), r3 = sqrt(dd3 * dd3 + vr2);
                const double p13 = 1.0 / (r1 * r3);
                const double h1 = r3 * p13, h3 = r1 * p13;
                const double s1 = dd1 * h1, s3 = dd3 * h3;
                const double fN = f * Nk;
                Fx = -fN * s1;
                Fz = -fN * s3;
                power += fN * (dd1 * s1 + dd3 * s3);
                const double fks = -f * kk * sg, fNv = -fN * vr2;
                plain_basis_add(&bb, fks * s3, sk, ck);
                plain_basis_add(&bd, fNv * h3 * h3 * h3, sk, ck);
                plain_basis_add(&bx, fks * s1, sk, ck);
                plain_basis_add(&ba, fNv * h1 * h1 * h1, sk, ck);
            }
        }
        if (pm->radial_gap > 0 && fabs(d3) >= pm->radial_gap) {
            const double sg3 = d3 >= 0 ? 1.0 : -1.0;
            Fz -= pm->k_z * sg3 * (fabs(d3) - pm->radial_gap);
            rcontact = 1;
            plain_basis_add(&bz, -pm->k_z, sk, ck);
        }
        P1 += sk * Fy + ck * Fz;
        P2 += ck * Fy - sk * Fz;
        Q2 += -Rc * Fy - Rs * Fz;
        Pxs += sk * Fx;
        Pxc += ck * Fx;
        st[k] = (td_coupling_state){{d1, d2, d3}, {dd1, dd2, dd3}, {Fx, Fy, Fz}, contact,
                                    rcontact, sqrt(dd1 * dd1 + dd3 * dd3), power};
    }
    const double Q[5] = {cs * P1 + ss * P2, ss * P1 - cs * P2, Q2,
                         R * (cps0 * Pxs + sps0 * Pxc), -R * (cps0 * Pxc - sps0 * Pxs)};
    plain_pt(pm, Q, 1, F, 1);
    if (pm->torque_pair) {
        F[2] += pm->torque;
        F[7] -= pm->torque;
    }

    /* dF/dr and dF/dr' from the sums, turned by the spin (coupling.c,
     * jac_assemble, term by term). */
    const double R2 = R * R;
    const plain_basis y = plain_turn(&by, cs, ss), b = plain_turn(&bb, cs, ss);
    const plain_basis z = plain_turn(&bz, cs, ss), d = plain_turn(&bd, cs, ss);
    const plain_basis x = plain_turn(&bx, cs, ss);
    const plain_basis a = plain_turn(&ba, cs * c0 - ss * s0, ss * c0 + cs * s0);
    const double x_ps = c0 * x.ss + s0 * x.sc, x_pc = c0 * x.sc + s0 * x.cc;
    const double x_p = c0 * x.s + s0 * x.c;
    const double x_qs = c0 * x.sc - s0 * x.ss, x_qc = c0 * x.cc - s0 * x.sc;
    const double x_q = c0 * x.c - s0 * x.s;
    double Kr[25] = {0}, Cr[25] = {0};
    Kr[0] = y.ss + b.sc + z.cc - W * d.sc;
    Kr[1] = -y.sc - b.cc + z.sc + W * d.cc;
    Kr[2] = -Rc * y.s - Rc * b.c - Rs * z.c;
    Kr[5] = -y.sc + b.ss + z.sc - W * d.ss;
    Kr[6] = y.cc - b.sc + z.ss + W * d.sc;
    Kr[7] = Rc * y.c - Rc * b.s - Rs * z.s;
    Kr[10] = -Rc * y.s - Rs * b.s - Rs * z.c + Rs * W * d.s;
    Kr[11] = Rc * y.c + Rs * b.c - Rs * z.s - Rs * W * d.c;
    Kr[12] = Rc * Rc * y.n + Rs * Rc * b.n + Rs * Rs * z.n;
    Kr[15] = R * x_ps;
    Kr[16] = -R * x_pc;
    Kr[17] = -R * Rc * x_p;
    Kr[18] = W * R2 * a.sc;
    Kr[19] = W * R2 * a.ss;
    Kr[20] = -R * x_qs;
    Kr[21] = R * x_qc;
    Kr[22] = R * Rc * x_q;
    Kr[23] = -W * R2 * a.cc;
    Kr[24] = -W * R2 * a.sc;
    Cr[0] = d.cc;
    Cr[1] = Cr[5] = d.sc;
    Cr[2] = Cr[10] = -Rs * d.c;
    Cr[6] = d.ss;
    Cr[7] = Cr[11] = -Rs * d.s;
    Cr[12] = Rs * Rs * d.n;
    Cr[18] = R2 * a.ss;
    Cr[19] = Cr[23] = -R2 * a.sc;
    Cr[24] = R2 * a.cc;
    /* The oil film's share in closed form (sums over equally spaced
     * notches). */
    const double half = 0.5 * pm->nz;
    Cr[0] += -c * half;
    Cr[6] += -c * half;
    Cr[12] += -c * Rc * Rc * pm->nz;
    const double cw = -c * W;
    Kr[1] += cw * half;
    Kr[5] += -cw * half;
    plain_congruence(pm, Kr, dFdq);
    plain_congruence(pm, Cr, dFdqd);
}

/* Packet-state tallies of the exact comparison. */
typedef struct exact_tally {
    int loaded, reverse, gap, radial, sliding, frictionless;
} exact_tally;

static void compare_exactly(const td_coupling *c, double omega, double radial_gap,
                            int torque_pair, double lat, double tilt, double twist, double rate,
                            int states, exact_tally *tl)
{
    td_coupling_model *cm = make(c, omega);
    if (radial_gap > 0)
        td_coupling_set_radial_stop(cm, radial_gap);
    td_coupling_set_torque_pair(cm, torque_pair);
    plain_model *pm = malloc(sizeof *pm);
    assert_non_null(pm);
    plain_build(pm, c, omega, radial_gap, torque_pair);
    const int nz = c->packets;
    td_coupling_state *so = calloc((size_t)nz, sizeof *so), *sp = calloc((size_t)nz, sizeof *sp);
    assert_true(so != NULL && sp != NULL);
    const double tw0 = td_coupling_static_twist_rad(cm);
    for (int s = 0; s < states; s++) {
        double q[N], qd[N], Fo[N], Fp[N], Jo[N * N], Jp[N * N], Do[N * N], Dp[N * N];
        /* Preload on the loaded flank, on the reverse flank, and none. */
        random_state(q, qd, lat, tilt, s % 3 == 0 ? tw0 : s % 3 == 1 ? -tw0 : 0.0, twist, rate);
        if (s % 5 == 4)
            memset(qd, 0, sizeof qd); /* at rest: no slip, the friction's sign is 0 */
        const double spin = 4 * PI * urand();
        plain_eval(pm, spin, q, qd, Fp, Jp, Dp, sp);
        td_coupling_eval(cm, 0, spin, q, qd, Fo, Jo, Do, so);
        /* Exact: memcmp, so that even the sign of a zero counts. */
        assert_memory_equal(Fo, Fp, sizeof Fo);
        assert_memory_equal(Jo, Jp, sizeof Jo);
        assert_memory_equal(Do, Dp, sizeof Do);
        for (int k = 0; k < nz; k++) {
            assert_memory_equal(so[k].d_m, sp[k].d_m, sizeof so[k].d_m);
            assert_memory_equal(so[k].dd_m_s, sp[k].dd_m_s, sizeof so[k].dd_m_s);
            assert_memory_equal(so[k].force_n, sp[k].force_n, sizeof so[k].force_n);
            assert_int_equal(so[k].contact, sp[k].contact);
            assert_int_equal(so[k].radial_contact, sp[k].radial_contact);
            assert_memory_equal(&so[k].slip_m_s, &sp[k].slip_m_s, sizeof(double));
            assert_memory_equal(&so[k].power_w, &sp[k].power_w, sizeof(double));
            tl->loaded += sp[k].contact > 0;
            tl->reverse += sp[k].contact < 0;
            tl->gap += sp[k].contact == 0;
            tl->radial += sp[k].radial_contact;
            tl->sliding += sp[k].contact != 0 && sp[k].force_n[0] != 0;
            tl->frictionless += sp[k].contact != 0 && sp[k].force_n[0] == 0;
        }
        /* The force-only call and the single Jacobians give the same bits. */
        double F2[N], J2[N * N];
        td_coupling_eval(cm, 0, spin, q, qd, F2, NULL, NULL, NULL);
        assert_memory_equal(F2, Fp, sizeof F2);
        td_coupling_eval(cm, 0, spin, q, qd, F2, J2, NULL, NULL);
        assert_memory_equal(J2, Jp, sizeof J2);
        td_coupling_eval(cm, 0, spin, q, qd, F2, NULL, J2, NULL);
        assert_memory_equal(J2, Dp, sizeof J2);
    }
    free(so);
    free(sp);
    free(pm);
    td_coupling_free(cm);
}

/* The vectorised evaluation against the plain per-packet loop, exactly
 * (every bit of F, dF/dq, dF/dqd and the per-packet states), over random
 * states that put packets in the gap, on both flanks, sliding, at rest, on
 * the radial stop and without friction: the healthy coupling in service;
 * a faulted one (fretted packets with their own friction, gap and
 * stiffness, misalignment, radial stop, torque pair); 37 packets (blocks of
 * the packet loop not full, a remainder for the vector loops) with friction
 * on the fretted packets only; a zero gap (contact exactly at d(2) = 0);
 * standstill. */
static void vectorised_matches_plain_loop_exactly(void **state)
{
    (void)state;
    rng_state = 77;
    td_coupling c;
    td_coupling_paper_defaults(&c);
    exact_tally t[5];
    memset(t, 0, sizeof t);
    compare_exactly(&c, OMEGA, 0, 0, 40e-6, 1e-4, 1e-6, 2e-2, 60, &t[0]);

    bool dmg[80];
    set_faults(&c, dmg);
    compare_exactly(&c, OMEGA, 30e-6, 1, 40e-6, 1e-4, 1e-6, 2e-2, 60, &t[1]);

    bool dmg37[37] = {false};
    dmg37[2] = dmg37[9] = dmg37[33] = true;
    c.packets = 37;
    c.fretting_packets = dmg37;
    c.friction = 0.0;
    compare_exactly(&c, OMEGA / 3, 25e-6, 0, 60e-6, 1e-4, 1e-6, 5e-3, 60, &t[2]);

    td_coupling_paper_defaults(&c);
    c.gap_m = 0;
    compare_exactly(&c, OMEGA, 0, 0, 20e-6, 1e-4, 1e-6, 2e-2, 30, &t[3]);

    td_coupling_paper_defaults(&c);
    compare_exactly(&c, 0.0, 0, 1, 120e-6, 1e-4, 1e-6, 2e-2, 30, &t[4]);

    exact_tally all = {0};
    for (int i = 0; i < 5; i++) {
        all.loaded += t[i].loaded;
        all.reverse += t[i].reverse;
        all.gap += t[i].gap;
        all.radial += t[i].radial;
        all.sliding += t[i].sliding;
        all.frictionless += t[i].frictionless;
    }
    printf("  vectorised vs plain loop: identical bits; packet states loaded %d, reverse %d, "
           "gap %d, radial stop %d, sliding %d, in contact without friction force %d\n",
           all.loaded, all.reverse, all.gap, all.radial, all.sliding, all.frictionless);
    /* The random states did reach every branch of the force law. */
    for (int i = 0; i < 5; i++) {
        assert_true(t[i].loaded > 0);
        assert_true(t[i].reverse > 0);
        assert_true(t[i].sliding > 0 || i == 2);
    }
    assert_true(t[0].gap > 0 && t[1].gap > 0 && t[2].gap > 0);
    assert_true(t[1].radial > 0 && t[2].radial > 0);
    assert_true(t[2].frictionless > 0);
}

typedef struct bad_case {
    const char *key;
    void (*mutate)(td_coupling *c);
} bad_case;

static void m_kind(td_coupling *c) { c->kind = TD_COUPLING_LINK; }
static void m_packets(td_coupling *c) { c->packets = 2; }
static void m_mass(td_coupling *c) { c->half_mass_kg = -1; }
static void m_polar(td_coupling *c) { c->half_polar_kg_m2 = NAN; }
static void m_diam(td_coupling *c) { c->half_diametral_kg_m2 = -2; }
static void m_radius(td_coupling *c) { c->notch_radius_m = 0; }
static void m_outer(td_coupling *c) { c->outer_radius_m = 0.3; }
static void m_axial(td_coupling *c) { c->axial_offset_m = -0.01; }
static void m_width(td_coupling *c) { c->notch_width_m = 1.0; }
static void m_gap(td_coupling *c) { c->gap_m = -1e-6; }
static void m_ky(td_coupling *c) { c->k_y_n_m = 0; }
static void m_kz(td_coupling *c) { c->k_z_n_m = -1; }
static void m_cy(td_coupling *c) { c->c_y_n_s_m = -5; }
static void m_fric(td_coupling *c) { c->friction = -0.1; }
static void m_vreg(td_coupling *c) { c->friction_reg_m_s = 0; }
static void m_power(td_coupling *c) { c->power_w = -1; }
static void m_share(td_coupling *c) { c->torque_share = 1.5; }
static void m_offset(td_coupling *c) { c->offset_y_m = INFINITY; }
static void m_angle(td_coupling *c) { c->angle_z_rad = NAN; }
static void m_xgap(td_coupling *c) { c->fretting_extra_gap_m = -1e-6; }
static void m_xfric(td_coupling *c) { c->fretting_friction = -1; }
static void m_loss(td_coupling *c) { c->fretting_stiffness_loss = 1.0; }
static void m_scatter(td_coupling *c) { c->pitch_scatter_m = -1e-9; }
static void m_scatter_big(td_coupling *c) { c->pitch_scatter_m = 16e-6; } /* > 90 um / 6 */
static void m_seed(td_coupling *c) { c->scatter_seed = -1; }

static void invalid_descriptions_are_refused(void **state)
{
    (void)state;
    const bad_case cases[] = {
        {"kind", m_kind},
        {"packets", m_packets},
        {"half_mass_kg", m_mass},
        {"half_polar_kg_m2", m_polar},
        {"half_diametral_kg_m2", m_diam},
        {"notch_radius_m", m_radius},
        {"outer_radius_m", m_outer},
        {"axial_offset_m", m_axial},
        {"notch_width_m", m_width},
        {"gap_m", m_gap},
        {"k_y_n_m", m_ky},
        {"k_z_n_m", m_kz},
        {"c_y_n_s_m", m_cy},
        {"friction must", m_fric},
        {"friction_reg_m_s", m_vreg},
        {"power_w", m_power},
        {"torque_share", m_share},
        {"offset_y_m", m_offset},
        {"angle_z_rad", m_angle},
        {"fretting_extra_gap_m", m_xgap},
        {"fretting_friction", m_xfric},
        {"fretting_stiffness_loss", m_loss},
        {"pitch_scatter_m", m_scatter},
        {"gap_m / 6", m_scatter_big},
        {"scatter_seed", m_seed},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        td_coupling c;
        td_coupling_paper_defaults(&c);
        c.line = 42;
        cases[i].mutate(&c);
        td_error err;
        td_error_clear(&err);
        td_coupling_model *cm = td_coupling_alloc(&c, OMEGA, &err);
        assert_null(cm);
        assert_int_equal(err.code, TD_EINVAL);
        if (!strstr(err.msg, cases[i].key) || !strstr(err.msg, "line 42"))
            fail_msg("case %s: message '%s'", cases[i].key, err.msg);
    }
    td_coupling c;
    td_coupling_paper_defaults(&c);
    td_error err;
    assert_null(td_coupling_alloc(&c, -1.0, &err));
    assert_int_equal(err.code, TD_EINVAL);
    assert_non_null(strstr(err.msg, "speed"));
    assert_null(td_coupling_alloc(NULL, OMEGA, &err));
    assert_int_equal(err.code, TD_EINVAL);
    td_coupling_model *cm = make(&c, OMEGA);
    assert_int_equal(td_coupling_set_speed(cm, NAN, &err), TD_EINVAL);
    /* Run-up: half the speed, twice the torque. */
    assert_int_equal(td_coupling_set_speed(cm, OMEGA / 2, &err), TD_OK);
    td_assert_rel(td_coupling_torque_n_m(cm), 2 * 0.7 * 40e6 / OMEGA, 1e-14);
    assert_int_equal(td_coupling_set_speed(cm, 0.0, &err), TD_OK);
    td_assert_near(td_coupling_torque_n_m(cm), 0.0, 0.0);
    td_assert_near(td_coupling_static_twist_rad(cm), 0.0, 0.0);
    /* The friction regularisation for continuation: > 0, read back. */
    assert_int_equal(td_coupling_set_friction_reg(cm, 0.0, &err), TD_EINVAL);
    assert_non_null(strstr(err.msg, "must be > 0 m/s (got 0)"));
    assert_int_equal(td_coupling_set_friction_reg(cm, 1e-2, &err), TD_OK);
    td_assert_near(td_coupling_friction_reg_m_s(cm), 1e-2, 0.0);
    td_coupling_free(cm);
    td_coupling_free(NULL);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(jacobian_inside_gap),
    cmocka_unit_test(jacobian_in_contact_with_slip),
    cmocka_unit_test(jacobian_with_faults_and_radial_stop),
    cmocka_unit_test(global_geometry_agrees),
    cmocka_unit_test(zero_gap_is_linear_spring),
    cmocka_unit_test(symmetric_coupling_has_no_1x),
    cmocka_unit_test(dissipation_is_nonnegative),
    cmocka_unit_test(torque_balance),
    cmocka_unit_test(friction_regularisation_width_does_not_matter),
    cmocka_unit_test(misalignment_is_displaced_driver),
    cmocka_unit_test(fretting_changes_packets),
    cmocka_unit_test(zero_scatter_changes_nothing),
    cmocka_unit_test(scatter_is_fixed_zero_mean_bounded),
    cmocka_unit_test(static_twist_accounts_for_scatter),
    cmocka_unit_test(jacobian_with_scatter),
    cmocka_unit_test(optimised_matches_reference),
    cmocka_unit_test(vectorised_matches_plain_loop_exactly),
    cmocka_unit_test(semi_coupling_inertia),
    cmocka_unit_test(invalid_descriptions_are_refused),
};
TD_TEST_MAIN("coupling", tests)
