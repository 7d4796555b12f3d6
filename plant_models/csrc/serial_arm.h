/*
 * Rigid-body dynamics of a serial chain of n revolute joints, parameterised joint by joint as a
 * URDF gives it (plant_models/urdf.py merges fixed joints and reads the numbers; this code knows
 * no robot):
 *
 *   M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ,   F_i = damping_i q̇_i + friction_i tanh(q̇_i / ε)
 *
 * Frames: body i is the child link frame of joint i. At q = 0 it sits at origin_xyz[i] with the
 * orientation R(origin_rpy[i]) = Rz(yaw) Ry(pitch) Rx(roll) in body i − 1 (the base for i = 0);
 * joint i turns it by q_i about axis[i] (in body i). Link i has its mass, centre of mass com[i]
 * and rotational inertia about the centre of mass (ixx, ixy, ixz, iyy, iyz, izz) in body i.
 * Gravity g acts along −z of the base. A payload (point mass at payload_com in body n − 1) adds to
 * the last link.
 *
 * The algorithms (Featherstone, "Rigid Body Dynamics Algorithms", 2008): the recursive
 * Newton–Euler algorithm for C q̇ + G (RNEA, ch. 5.3, on 3-vectors in body coordinates), the
 * composite-rigid-body algorithm for M (CRBA, ch. 6.2), and a Cholesky solve for q̈ (ch. 6.5).
 * No allocation: the model holds every array for up to SERIAL_ARM_MAX_JOINTS joints.
 */
#ifndef SERIAL_ARM_H
#define SERIAL_ARM_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifndef SERIAL_ARM_API
#define SERIAL_ARM_API
#endif

#define SERIAL_ARM_MAX_JOINTS 32

enum { SERIAL_ARM_OK = 0, SERIAL_ARM_E_PARAMETER = 1, SERIAL_ARM_E_SINGULAR = 2 };

/* What the URDF gives, joint by joint (arrays of n, 3n or 6n doubles, row by row). */
typedef struct {
    size_t n;
    const double *origin_xyz, *origin_rpy, *axis; /* 3n each; axis need not be unit */
    const double *mass, *com, *inertia;           /* n, 3n, 6n (ixx ixy ixz iyy iyz izz) */
    const double *damping, *friction;             /* n each, >= 0 */
    double friction_smoothing;                    /* ε of tanh(q̇/ε), > 0 */
    double gravity;                               /* along −z of the base, m/s² */
    double payload_mass;                          /* point mass on the last link, kg, >= 0 */
    const double *payload_com;                    /* 3: its position in the last body */
} serial_arm_parameters;

/* The checked model with its derived quantities. */
typedef struct {
    size_t n;
    double rotation[SERIAL_ARM_MAX_JOINTS][9]; /* R(origin_rpy), row-major */
    double position[SERIAL_ARM_MAX_JOINTS][3];
    double axis[SERIAL_ARM_MAX_JOINTS][3];     /* unit */
    double mass[SERIAL_ARM_MAX_JOINTS];
    double first_moment[SERIAL_ARM_MAX_JOINTS][3]; /* m·c about the body origin */
    double inertia[SERIAL_ARM_MAX_JOINTS][9];  /* rotational inertia about the body origin */
    double damping[SERIAL_ARM_MAX_JOINTS], friction[SERIAL_ARM_MAX_JOINTS];
    double friction_smoothing, gravity;
} serial_arm_model;

/* Check every parameter and derive the model; SERIAL_ARM_E_PARAMETER with a message naming
 * the field and the joint (1-based) otherwise. */
SERIAL_ARM_API int serial_arm_configure(serial_arm_model *model, const serial_arm_parameters *p,
                                        char *message, size_t size);

/* RNEA: τ = M q̈ + C q̇ + gravity_scale·G (no friction). */
SERIAL_ARM_API void serial_arm_inverse_dynamics(const serial_arm_model *model, const double *q,
                                                const double *qd, const double *qdd,
                                                double gravity_scale, double *tau);

/* CRBA: the joint-space inertia M(q), n×n row-major. */
SERIAL_ARM_API void serial_arm_mass_matrix(const serial_arm_model *model, const double *q,
                                           double *mass_matrix);

/* Joint friction F(q̇). */
SERIAL_ARM_API void serial_arm_friction(const serial_arm_model *model, const double *qd,
                                        double *torque);

/* q̈ = M⁻¹ (τ − C q̇ − G − F); work: SERIAL_ARM_WORK(n) doubles. SERIAL_ARM_E_SINGULAR when the
 * Cholesky factorisation of M fails (a link without mass or inertia about its axis). */
#define SERIAL_ARM_WORK(n) ((n) * (n) + 2 * (n))
SERIAL_ARM_API int serial_arm_forward_dynamics(const serial_arm_model *model, const double *q,
                                               const double *qd, const double *tau,
                                               double *qdd, double *work);

/* Kinetic plus potential energy (zero potential at z = 0 of the base), J. */
SERIAL_ARM_API double serial_arm_energy(const serial_arm_model *model, const double *q,
                                        const double *qd);

#ifdef __cplusplus
}
#endif

#endif /* SERIAL_ARM_H */
