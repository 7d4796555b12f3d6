/* ArmBaseline: the model-based reference controllers of a serial arm, built from the same URDF as
 * the plant (the nominal model: the URDF's links, no payload, no disturbance), as an FMI 2.0
 * co-simulation FMU on fmukit's plumbing (fmi2_cosim.c):
 *
 *   law = 0, PD with gravity compensation:  τ = G(q) + Kp (q* − q) + Kd (q̇* − q̇)
 *   law = 1, computed torque:               τ = M(q) (q̈* + Kd (q̇* − q̇) + Kp (q* − q))
 *                                               + C(q, q̇) q̇ + G(q) + F(q̇)
 *
 * (one RNEA call each), then clipped to ±torque_limit_i. τ is an algebraic function of the
 * inputs at the communication point, held over the step. SA_N from serial_arm_size.h.
 */
#ifndef ARM_BASELINE_FMU_H
#define ARM_BASELINE_FMU_H

#include <stdint.h>

#include "plant_model.h"
#include "serial_arm_size.h"

typedef struct {
    PlantHeader head;
    /* parameters: the nominal chain, the gains, the limits, the law */
    double joint_xyz[3 * SA_N], joint_rpy[3 * SA_N], axis[3 * SA_N];
    double mass[SA_N], com[3 * SA_N], inertia[6 * SA_N];
    double damping[SA_N], friction[SA_N], torque_limit[SA_N];
    double kp[SA_N], kd[SA_N];
    double friction_smoothing, g;
    double law; /* an Integer variable, stored as a double */
    /* inputs */
    double theta[SA_N], dtheta[SA_N], theta_ref[SA_N], dtheta_ref[SA_N], ddtheta_ref[SA_N];
    /* outputs */
    double y_tau[SA_N];
} ModelData;

#endif /* ARM_BASELINE_FMU_H */
