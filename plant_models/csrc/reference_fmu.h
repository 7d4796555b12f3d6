/* ReferenceTrajectory: the co-simulation's reference and excitation signals as an FMI 2.0 FMU,
 * so that the whole experiment runs in any FMI tool (a model file on fmukit's plumbing, with
 * the plant life cycle of plant_model.c: no inputs, outputs from the time alone).
 *
 *   shape 0, the paper's reference (36) of Section 4: θ1* = theta1 constant; joints 2..n a
 *     square wave of amplitude, period and offset whose switches follow a quintic smooth step
 *     lasting `transition` (0: an ideal square wave, derivatives taken as zero);
 *   shape 1, a joint trajectory: θ*_i = centre_i + s(t/ramp) amplitude_i sin(omega_i t + phase_i)
 *     with the quintic smooth step s (ramp 0: s = 1);
 *   always, the excitation value_i = sine_amplitude_i sin(sine_omega_i t + sine_phase_i)
 *     + sine_offset_i (the paper's identification input τ1 = 7 sin t).
 *
 * The expressions and their order are those of cosim/sources.py, so the FMU and the Python
 * sources agree bit for bit. A fixed-step host computes its communication points as
 * t_k = t_start + k h; the FMU follows the same grid while the steps are equal (and t0 + h
 * otherwise), so its outputs are those of the sources at the host's own times.
 */
#ifndef REFERENCE_FMU_H
#define REFERENCE_FMU_H

#include "plant_model.h"
#include "reference_size.h"

typedef struct {
    PlantHeader head;
    /* parameters (variability fixed) */
    double shape; /* an Integer variable, stored as a double */
    double theta1, amplitude, period, transition, offset;
    double joint_centre[RF_N], joint_amplitude[RF_N], joint_omega[RF_N], joint_phase[RF_N];
    double joint_ramp;
    double sine_amplitude[RF_N], sine_omega[RF_N], sine_phase[RF_N], sine_offset[RF_N];
    /* the grid of communication points: steps taken on it (-1: off it), its step, the time
     * the outputs are at */
    double steps, step_size, output_time;
    /* outputs */
    double y_theta[RF_N], y_dtheta[RF_N], y_ddtheta[RF_N], y_value[RF_N];
} ModelData;

#endif /* REFERENCE_FMU_H */
