/*
 * Example 3: the damped modes of a small rotor.
 *
 *   rotor_modes MACHINE.ini [EXPECTED_HZ EXPECTED_ZETA]
 *
 * A machine description (the INI format of docs/machine.md: materials,
 * rotors made of shaft sections and disks, bearings, sensors) is loaded,
 * assembled into a finite-element model (mass M, stiffness K, damping C,
 * gyroscopic G) and its lowest damped modes are solved at standstill and
 * at the machine's running speed.  This is what `simulate --modal` does,
 * through the library alone.
 *
 * fixtures/jeffcott.ini in the source tree is a Jeffcott rotor: a 100 kg
 * disk at mid-span of a (practically) rigid shaft on two bearings of
 * 2e6 N/m and 400 N s/m each, per direction.  Its two lowest modes (one
 * per lateral direction) are those of one mass on two springs:
 *   undamped frequency  sqrt(k / M) / 2 pi = sqrt(4e6 / 100) / 2 pi = 31.83 Hz
 *   damping ratio       c / (2 sqrt(k M))  = 800 / (2 sqrt(4e8))  = 0.0200
 *   rotor_modes fixtures/jeffcott.ini 31.831 0.02
 *
 * It checks itself and exits with 1 when a check fails (2 on an error):
 *   - the modes come sorted by frequency, each with 0 < f_damped <= f_undamped;
 *   - given EXPECTED_HZ and EXPECTED_ZETA, the two lowest modes at
 *     standstill have that undamped frequency within 0.1 % and that damping
 *     ratio within 1 % (the shaft's own mass, 1e-4 of the disk's, and its
 *     flexibility, 2e5 times stiffer than the bearings, move them far less).
 *
 * Build against an installed turbodiag:
 *   cc rotor_modes.c -o rotor_modes $(pkg-config --cflags --libs turbodiag) -lm
 * (-lm for this program's own fabs.)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <turbodiag.h>

#define MAX_MODES 6

static const char *whirl_name(td_modal_whirl w)
{
    switch (w) {
    case TD_WHIRL_FORWARD: return "forward";
    case TD_WHIRL_BACKWARD: return "backward";
    case TD_WHIRL_MIXED: return "mixed";
    case TD_WHIRL_NONE: return "torsional";
    }
    return "?";
}

/* Solve and print the modes at one speed; 0 when they are consistent. */
static int solve_at(td_modal *modal, double speed_rad_s, td_modal_mode *modes, size_t *n)
{
    td_error err;
    if (td_modal_solve(modal, speed_rad_s, modes, MAX_MODES, n, &err) != TD_OK) {
        fprintf(stderr, "rotor_modes: %s\n", err.msg);
        return -1;
    }
    int ok = 1;
    printf("at %.0f rpm (%s solver):\n", td_rad_s_to_rpm(speed_rad_s),
           td_modal_method_name(td_modal_last_method(modal)));
    printf("  %-4s %12s %14s %10s %9s  %s\n", "mode", "damped_hz", "undamped_hz", "zeta",
           "log_dec", "whirl");
    for (size_t k = 0; k < *n; k++) {
        const td_modal_mode *m = &modes[k];
        printf("  %-4zu %12.4f %14.4f %10.5f %9.4f  %s\n", k + 1, m->freq_hz, m->undamped_hz,
               m->damping_ratio, m->log_dec, whirl_name(m->whirl));
        if (!(m->freq_hz > 0.0 && m->freq_hz <= m->undamped_hz * (1.0 + 1e-12)) ||
            (k > 0 && m->freq_hz < modes[k - 1].freq_hz)) {
            printf("WRONG: mode %zu is out of order or has f_damped > f_undamped\n", k + 1);
            ok = 0;
        }
    }
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc != 2 && argc != 4) {
        fprintf(stderr, "usage: rotor_modes MACHINE.ini [EXPECTED_HZ EXPECTED_ZETA]\n");
        return 2;
    }
    td_error err;

    /* 1. The machine description: every value in SI once loaded, and every
     *    error names the file and line ("jeffcott.ini:12: ..."). */
    td_machine *machine = td_machine_load(argv[1], NULL, 0, &err);
    if (machine == NULL) {
        fprintf(stderr, "rotor_modes: %s\n", err.msg);
        return 2;
    }
    /* 2. The finite-element model; it keeps no pointer to the machine. */
    td_fe_model *model = td_fe_model_build(machine, &err);
    double running_rad_s = machine->speed_rad_s;
    printf("%s: %s, %d degrees of freedom\n", argv[1], machine->name,
           model ? (int)model->n_dof : 0);
    td_machine_free(machine);
    if (model == NULL) {
        fprintf(stderr, "rotor_modes: %s\n", err.msg);
        return 2;
    }
    /* 3. The modal workspace copies the matrices: the model can go. */
    td_modal *modal = td_modal_alloc(model, &err);
    td_fe_model_free(model);
    if (modal == NULL) {
        fprintf(stderr, "rotor_modes: %s\n", err.msg);
        return 2;
    }

    td_modal_mode still[MAX_MODES], running[MAX_MODES];
    size_t nstill = 0, nrunning = 0;
    int rc_still = solve_at(modal, 0.0, still, &nstill);
    int rc_running = rc_still < 0 ? -1 : solve_at(modal, running_rad_s, running, &nrunning);
    td_modal_free(modal);
    if (rc_still < 0 || rc_running < 0)
        return 2;
    int ok = rc_still == 0 && rc_running == 0;

    /* 4. The closed form, when the caller gives it. */
    if (argc == 4) {
        double want_hz = strtod(argv[2], NULL), want_zeta = strtod(argv[3], NULL);
        if (nstill < 2) {
            printf("WRONG: fewer than two modes\n");
            ok = 0;
        }
        for (size_t k = 0; k < 2 && k < nstill; k++) {
            int f_ok = fabs(still[k].undamped_hz - want_hz) <= 1e-3 * want_hz;
            int z_ok = fabs(still[k].damping_ratio - want_zeta) <= 1e-2 * fabs(want_zeta);
            printf("mode %zu: undamped %.4f Hz (expected %.4f within 0.1 %%) %s, "
                   "zeta %.5f (expected %.5f within 1 %%) %s\n",
                   k + 1, still[k].undamped_hz, want_hz, f_ok ? "ok" : "WRONG",
                   still[k].damping_ratio, want_zeta, z_ok ? "ok" : "WRONG");
            ok &= f_ok && z_ok;
        }
    }
    printf("%s\n", ok ? "rotor_modes: all checks passed" : "rotor_modes: CHECK FAILED");
    return ok ? 0 : 1;
}
