/*
 * Finite-element model of a rotor train (paper sections 1, 2 and 4,
 * appendices A and B).
 *
 * Each rotor is a chain of 2-node Timoshenko shaft elements with 5 degrees
 * of freedom per node, in the order of the paper:
 *     v      translation along y (horizontal)           [m]
 *     w      translation along z (vertical, up)          [m]
 *     alpha  rotation about x (torsion)                  [rad]
 *     beta   rotation about y                            [rad]
 *     gamma  rotation about z                            [rad]
 * All rotations are right-handed, so the slopes of the deflected centre
 * line are  dv/dx = gamma  and  dw/dx = -beta  (shear deformation aside).
 * The shaft spins at Omega > 0 about +x (from +y toward +z), and whirl in
 * that sense is "forward".
 *
 * The equation of motion of the assembled model at spin speed Omega is
 *     M q'' + (C + Omega G) q' + K q = f_gravity + Omega^2 (Fc cos(Omega t)
 *                                                         + Fs sin(Omega t))
 * where G is the gyroscopic matrix per unit speed (skew-symmetric), C holds
 * the bearing, pedestal and Rayleigh shaft damping, and Fc/Fs are the
 * unbalance vectors per unit Omega^2 (units kg m = N s^2).
 *
 * DOF numbering: rotor r's nodes come first, node after node, 5 DOFs each
 * (rotors in the order of td_machine.rotors), then 2 DOFs (y, z) for every
 * bearing whose pedestal has a mass, in bearing order.
 *
 * Building a model happens in two steps so that other modules (the toothed
 * coupling) can add their own rigid bodies and springs before the matrices
 * are compressed:
 *     td_fe_model *md = td_fe_model_begin(machine, &err);   allocates
 *     td_fe_model_add_rigid_body(md, ...); td_fe_model_add_block(md, ...);
 *     td_fe_model_finish(md, &err);                      builds M, K, C, G
 *     ... use md->M etc. ...
 *     td_fe_model_free(md);                              frees everything
 * td_fe_model_build() does begin + finish in one call.  The model does not keep
 * a pointer to the machine.
 */
#ifndef TURBODIAG_FE_H
#define TURBODIAG_FE_H

#include <stddef.h>
#include <stdint.h>
#include "turbodiag/error.h"
#include "turbodiag/machine.h"
#include "turbodiag/sparse.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Degrees of freedom per rotor node and per shaft element. */
#define TD_FE_NODE_DOFS 5
#define TD_FE_ELEM_DOFS (2 * TD_FE_NODE_DOFS)

typedef enum td_fe_dir {
    TD_FE_V = 0,                    /* y translation                         */
    TD_FE_W = 1,                    /* z translation                         */
    TD_FE_ALPHA = 2,                /* rotation about x (torsion)            */
    TD_FE_BETA = 3,                 /* rotation about y                      */
    TD_FE_GAMMA = 4                 /* rotation about z                      */
} td_fe_dir;

/* Position tolerance when a disk, unbalance or bearing is placed on a node:
 * the same 1 mm as td_machine_rotor_node_at() in machine.h. */
#define TD_FE_NODE_TOL_M 1e-3

/* One uniform (possibly hollow) circular shaft element. */
typedef struct td_fe_beam {
    double length_m;
    double outer_diameter_m;
    double inner_diameter_m;        /* 0 for a solid shaft                  */
    double density_kg_m3;
    double youngs_modulus_pa;
    double shear_modulus_pa;
} td_fe_beam;

/* Cowper's (1966) shear coefficient of a hollow circular section,
 *   kappa = 6 (1+nu) (1+m^2)^2 / ((7+6 nu)(1+m^2)^2 + (20+12 nu) m^2),
 * m = inner/outer diameter; ROSS's ShaftElement default ("cowper"). */
double td_fe_shear_coefficient(double outer_diameter_m, double inner_diameter_m,
                               double poisson);

/* Shear parameter Phi = 12 E I / (kappa G A L^2), with the Poisson ratio
 * nu = E / (2 G) - 1 taken from the two moduli. */
double td_fe_shear_parameter(const td_fe_beam *b);

/* Element matrices, row-major TD_FE_ELEM_DOFS x TD_FE_ELEM_DOFS, DOF order
 * (v1 w1 alpha1 beta1 gamma1 v2 w2 alpha2 beta2 gamma2): consistent mass
 * (translational + rotary + torsional), stiffness (bending with shear +
 * torsion G J), gyroscopic per unit speed.  Any output may be NULL.
 * TD_EINVAL if the geometry or material is not physical. */
td_status td_fe_shaft_matrices(const td_fe_beam *b,
                               double *me,  /* size 100, or NULL */
                               double *ke,  /* size 100, or NULL */
                               double *ge,  /* size 100, or NULL */
                               td_error *err);

/* Consistent nodal load of the element's own weight (gravity g along -z). */
void td_fe_shaft_gravity(const td_fe_beam *b, double gravity_m_s2,
                         double fe[TD_FE_ELEM_DOFS]);

/* Which matrix td_fe_model_add_block() adds to. */
typedef enum td_fe_model_matrix {
    TD_MODEL_M,
    TD_MODEL_K,
    TD_MODEL_C,
    TD_MODEL_G                      /* per unit spin speed                   */
} td_fe_model_matrix;

typedef struct td_fe_model_rotor {
    int32_t first_dof;              /* DOF of node 0, direction v            */
    size_t nodes;                   /* elements + 1                          */
    double *node_x_m;               /* size nodes, from the first node       */
    double shaft_mass_kg;           /* rho A L summed over the elements      */
} td_fe_model_rotor;

typedef struct td_fe_model_assembly td_fe_model_assembly;

typedef struct td_fe_model {
    int32_t n_dof;
    size_t nrotors;
    td_fe_model_rotor *rotors;         /* size nrotors                          */
    size_t nbearings;
    size_t *bearing_rotor;          /* size nbearings                        */
    size_t *bearing_node;           /* size nbearings, node on its rotor     */
    int32_t *pedestal_dof;          /* size nbearings, y DOF (z = +1), or -1
                                       when the bearing is tied to ground    */
    /* Assembled matrices, n_dof x n_dof; NULL until td_fe_model_finish(). */
    td_sparse_csc *M, *K, *C, *G;
    double *f_gravity_n;            /* size n_dof, static load               */
    double *f_unbalance_cos;        /* size n_dof, kg m, see header comment  */
    double *f_unbalance_sin;        /* size n_dof, kg m                      */
    double rigid_mass_kg;           /* disks and rigid bodies added          */
    double pedestal_mass_kg;        /* sum over pedestals                    */
    td_fe_model_assembly *assembly;    /* triplets while open, NULL after finish */
} td_fe_model;

/* Begin a model: shaft elements, disks, bearings, pedestals, the linear
 * link coupling (TD_COUPLING_LINK), Rayleigh shaft damping, gravity and
 * unbalance.  A toothed coupling is left to its own module.  NULL on
 * failure, err naming the file:line of the offending entry. */
td_fe_model *td_fe_model_begin(const td_machine *m, td_error *err);

/* Add a rigid body (disk, semi-coupling) at a rotor node: mass on v and w,
 * polar inertia on alpha and in G, diametral inertia on beta and gamma, and
 * its weight (gravity_m_s2 along -z, 0 for none).  Only while open. */
td_status td_fe_model_add_rigid_body(td_fe_model *md, size_t rotor, size_t node, double mass_kg,
                                  double polar_kg_m2, double diametral_kg_m2,
                                  double gravity_m_s2, td_error *err);

/* Add a dense block (row-major n x n) on the given DOFs to one matrix.
 * Only while open. */
td_status td_fe_model_add_block(td_fe_model *md, td_fe_model_matrix which,
                             const int32_t dofs[], /* size n */
                             int n, const double *blk, /* size n*n */
                             td_error *err);

/* Compress the matrices into CSC; the model is closed afterwards. */
td_status td_fe_model_finish(td_fe_model *md, td_error *err);

/* td_fe_model_begin + td_fe_model_finish. */
td_fe_model *td_fe_model_build(const td_machine *m, td_error *err);

void td_fe_model_free(td_fe_model *md);

/* Describe a global DOF for messages, using the machine's names, e.g.
 * "rotor HPR node 12 (x = 1.4 m) beta" or "pedestal of bearing B2, z".
 * Writes into buf (size n), always NUL-terminated; returns buf. */
const char *td_fe_model_dof_describe(const td_fe_model *md, const td_machine *m, int32_t dof, char *buf,
                                  size_t n);

/* DOF of rotor r, node i, direction d; -1 if out of range. */
int32_t td_fe_model_node_dof(const td_fe_model *md, size_t rotor, size_t node, td_fe_dir d);
/* Pedestal DOF of a bearing, direction 0 = y, 1 = z; -1 if none. */
int32_t td_fe_model_pedestal_dof(const td_fe_model *md, size_t bearing, int direction);
/* Journal (rotor node) DOF of a bearing, direction 0 = y, 1 = z; -1 if none. */
int32_t td_fe_model_journal_dof(const td_fe_model *md, size_t bearing, int direction);
/* Axial position of a node from its rotor's first node (NaN if none). */
double td_fe_model_node_x_m(const td_fe_model *md, size_t rotor, size_t node);
/* Node of a rotor at x within TD_FE_NODE_TOL_M, or -1. */
long td_fe_model_node_at(const td_fe_model *md, size_t rotor, double x_m);

#ifdef __cplusplus
}
#endif
#endif
