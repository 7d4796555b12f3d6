/* SerialArm: a serial chain of SA_N revolute joints read from a URDF (plant_models/urdf.py), as
 * an FMI 2.0 co-simulation FMU (the plumbing is fmukit's fmi2_cosim.c; the dynamics serial_arm.c).
 *
 *   M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ + d(t),
 *   F_i = damping_i q̇_i + friction_i tanh(q̇_i / friction_smoothing),
 *   d_i(t) = D sin(π t / 3) for t >= t_change (TwoLinkRobot's convention), else 0,
 *
 * with a payload (point mass on the last link) of payload_mass at payload_com before t_change
 * and payload_mass_after at payload_com_after from t_change on. τ_i is clipped to
 * ±torque_limit_i (0 or inf = no limit) before it acts. Fixed-step RK4 with h_internal.
 * SA_N is fixed at build time (serial_arm_size.h, generated).
 */
#ifndef SERIAL_ARM_FMU_H
#define SERIAL_ARM_FMU_H

#include <stdint.h>

#include "plant_model.h"
#include "serial_arm_size.h"

/* Everything that makes up the FMU state (flat arrays: joint i's k-th entry at 3 i + k, 6 i + k) */
typedef struct {
    PlantHeader head;
    /* parameters (variability fixed): the chain, as the URDF gives it */
    double joint_xyz[3 * SA_N], joint_rpy[3 * SA_N], axis[3 * SA_N];
    double mass[SA_N], com[3 * SA_N], inertia[6 * SA_N];
    double damping[SA_N], friction[SA_N], torque_limit[SA_N];
    double theta0[SA_N], dtheta0[SA_N];
    double friction_smoothing, g, t_change, D, h_internal;
    double payload_mass, payload_com[3], payload_mass_after, payload_com_after[3];
    /* inputs */
    double tau[SA_N];
    /* continuous state x = (θ, θ̇) */
    double x[2 * SA_N];
    /* outputs */
    double y_theta[SA_N], y_dtheta[SA_N], y_ddtheta[SA_N], y_energy;
} ModelData;

#endif /* SERIAL_ARM_FMU_H */
