/* TwoLinkRobot: planar two-link arm of Rodriguez & Yu (2012), Section 4, eq. (79),
 * as an FMI 2.0 co-simulation FMU.
 *
 *   M(theta) ddtheta + C(theta, dtheta) dtheta + G(theta) + F(dtheta) = tau + d(t)
 *
 * Links are solid cylinders (mass m, length l, radius r, centre of mass at l/2, inertia
 * m (3 r^2 + l^2) / 12 about the centre), theta1 from the horizontal, theta2 relative to link 1,
 * gravity along -y. F = v dtheta + k tanh(dtheta / eps) before t_change; from t_change on the
 * links have m_after, l_after, F = 0 and d_i = D sin(pi t / 3).
 *
 * The Python twin of these equations is plant_models/dynamics.py (same expressions, same
 * order). The variable table twolinkrobot_variables.h is generated from
 * plant_models/variables.py by plant_models/build.py.
 */
#ifndef TWOLINKROBOT_H
#define TWOLINKROBOT_H

#include <stddef.h>
#include <stdint.h>

#include "plant_model.h"

/* The model data: every variable (a double), the continuous state, the noise generator. */
typedef struct {
    PlantHeader head; /* start time, time (plant_model.h) */
    /* parameters (variability fixed) */
    double m[2], l[2], r[2], v[2], k[2];
    double eps, g;
    double theta0[2], dtheta0[2];
    double t_change;
    double m_after[2], l_after[2];
    double D, h_internal, torque_limit, noise_std;
    double noise_seed; /* an Integer variable, stored as a double */
    /* inputs */
    double tau[2];
    /* continuous state x = (theta1, theta2, dtheta1, dtheta2) */
    double x[4];
    /* sensor-noise generator (SplitMix64) and the sample of the current communication point */
    uint64_t rng;
    double noise[6];
    /* outputs */
    double y_theta[2], y_dtheta[2], y_ddtheta[2], y_energy;
} ModelData;

#endif /* TWOLINKROBOT_H */
