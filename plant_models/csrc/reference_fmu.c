/* ReferenceTrajectory FMI 2.0 co-simulation FMU, the model file (reference_fmu.h); the FMI
 * entry points are fmukit's plumbing (fmi2_cosim.c), the life cycle plant_model.c's. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "reference_fmu.h"
#include "reference_variables.h"

/* quintic smooth step 10s³ − 15s⁴ + 6s⁵ on [0, 1] and its first two derivatives */
static void smooth_step(double s, double out[3]) {
    double s2;
    if (s <= 0.0) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    if (s >= 1.0) {
        out[0] = 1.0;
        out[1] = out[2] = 0.0;
        return;
    }
    s2 = s * s;
    out[0] = s2 * s * (10.0 - 15.0 * s + 6.0 * s2);
    out[1] = 30.0 * s2 * (1.0 - 2.0 * s + s2);
    out[2] = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2);
}

/* the square wave of (36), starting at offset + amplitude, and its derivatives */
static void square_wave(const ModelData *d, double t, double out[3]) {
    double half = 0.5 * d->period;
    double k = floor(t / half);
    double local = t - k * half;
    double sign = fmod(k, 2.0) == 0.0 ? 1.0 : -1.0;
    double s[3], jump;
    if (d->transition <= 0.0 || k == 0.0 || local >= d->transition) {
        out[0] = d->offset + sign * d->amplitude;
        out[1] = out[2] = 0.0;
        return;
    }
    smooth_step(local / d->transition, s);
    jump = 2.0 * d->amplitude * sign;
    out[0] = d->offset - sign * d->amplitude + jump * s[0];
    out[1] = jump * s[1] / d->transition;
    out[2] = jump * s[2] / (d->transition * d->transition);
}

static void paper_reference(ModelData *d, double t) {
    double wave[3];
    size_t i;
    square_wave(d, t, wave);
    d->y_theta[0] = d->theta1;
    d->y_dtheta[0] = d->y_ddtheta[0] = 0.0;
    for (i = 1; i < RF_N; i++) {
        d->y_theta[i] = wave[0];
        d->y_dtheta[i] = wave[1];
        d->y_ddtheta[i] = wave[2];
    }
}

static void joint_trajectory(ModelData *d, double t) {
    double s[3] = {1.0, 0.0, 0.0};
    size_t i;
    if (d->joint_ramp > 0.0) {
        smooth_step(t / d->joint_ramp, s);
        s[1] = s[1] / d->joint_ramp;
        s[2] = s[2] / (d->joint_ramp * d->joint_ramp);
    }
    for (i = 0; i < RF_N; i++) {
        double a = d->joint_amplitude[i], w = d->joint_omega[i], p = d->joint_phase[i];
        double wave = a * sin(w * t + p), dwave = a * w * cos(w * t + p);
        d->y_theta[i] = d->joint_centre[i] + s[0] * wave;
        d->y_dtheta[i] = s[1] * wave + s[0] * dwave;
        d->y_ddtheta[i] = s[2] * wave + 2.0 * s[1] * dwave - s[0] * w * w * wave;
    }
}

static void rf_update_outputs(void *data) {
    ModelData *d = (ModelData *)data;
    double t = d->output_time;
    size_t i;
    if (d->shape == 1.0) joint_trajectory(d, t);
    else paper_reference(d, t);
    for (i = 0; i < RF_N; i++)
        d->y_value[i] = d->sine_amplitude[i] * sin(d->sine_omega[i] * t + d->sine_phase[i]) +
                        d->sine_offset[i];
}

static int rf_check(const void *data, char *message, size_t size) {
    const ModelData *d = (const ModelData *)data;
    if (d->shape != 0.0 && d->shape != 1.0) {
        if (message != NULL)
            snprintf(message, size, "shape = %.17g: must be 0 (the paper's reference (36)) or 1 "
                                    "(a joint trajectory)", d->shape);
        return 1;
    }
    if (!(d->transition < 0.5 * d->period)) {
        if (message != NULL)
            snprintf(message, size, "transition = %.17g: must be < period/2 = %.17g",
                     d->transition, 0.5 * d->period);
        return 1;
    }
    return 0;
}

static void rf_preinitial(void *data) {
    ModelData *d = (ModelData *)data;
    d->head.time = d->head.start_time;
    d->output_time = d->head.start_time;
    d->steps = 0.0;
    d->step_size = 0.0;
}

static void rf_seed(void *data) { (void)data; }

/* the next communication point: on the grid t_start + k h while the steps are equal */
static int rf_do_step(void *data, double t0, double h, char *message, size_t size) {
    ModelData *d = (ModelData *)data;
    (void)message, (void)size;
    int on_grid = d->steps >= 0.0 && (d->steps == 0.0 || h == d->step_size) &&
                  t0 == d->head.start_time + d->steps * h;
    if (on_grid) {
        d->steps += 1.0;
        d->step_size = h;
        d->output_time = d->head.start_time + d->steps * h;
    } else {
        d->steps = -1.0;
        d->output_time = t0 + h;
    }
    return 0;
}

/* saved state: the grid (steps, step size) and the time of the outputs */
static void rf_save_state(const void *data, double *state) {
    const ModelData *d = (const ModelData *)data;
    state[0] = d->steps;
    state[1] = d->step_size;
    state[2] = d->output_time;
}

static const char *rf_invalid_state(const double *state) {
    if (!(state[0] >= -1.0 && state[0] == floor(state[0]) && state[0] < 9007199254740992.0))
        return "steps";
    if (!(isfinite(state[1]) && state[1] >= 0.0)) return "step size";
    if (!isfinite(state[2])) return "output time";
    return NULL;
}

static void rf_load_state(void *data, const double *state) {
    ModelData *d = (ModelData *)data;
    d->steps = state[0];
    d->step_size = state[1];
    d->output_time = state[2];
}

const PlantModel PLANT_MODEL = {
    .derive = NULL,
    .check = rf_check,
    .preinitial = rf_preinitial,
    .seed = rf_seed,
    .sample = rf_update_outputs,
    .update_outputs = rf_update_outputs,
    .do_step = rf_do_step,
    .state_count = 3,
    .save_state = rf_save_state,
    .invalid_state = rf_invalid_state,
    .load_state = rf_load_state,
};

const FmuModel FMU_MODEL =
    PLANT_FMU_MODEL(RF_MODEL_NAME, RF_GUID, sizeof(ModelData), RF_VARIABLES, RF_N_VARIABLES);
