/* ArmBaseline FMI 2.0 co-simulation FMU, the model file (arm_baseline_fmu.h); the FMI entry
 * points are fmukit's plumbing (fmi2_cosim.c), the dynamics serial_arm.c's. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "arm_baseline_fmu.h"
#include "serial_arm.h"
#include "serial_arm_variables.h"

static int nominal_model(const ModelData *d, serial_arm_model *model, char *message, size_t size) {
    static const double no_payload[3] = {0.0, 0.0, 0.0};
    serial_arm_parameters p;
    p.n = SA_N;
    p.origin_xyz = d->joint_xyz;
    p.origin_rpy = d->joint_rpy;
    p.axis = d->axis;
    p.mass = d->mass;
    p.com = d->com;
    p.inertia = d->inertia;
    p.damping = d->damping;
    p.friction = d->friction;
    p.friction_smoothing = d->friction_smoothing;
    p.gravity = d->g;
    p.payload_mass = 0.0;
    p.payload_com = no_payload;
    return serial_arm_configure(model, &p, message, size);
}

/* The nominal rigid-body model, derived once (PlantModel.derive), after the data in memory. */
typedef struct {
    int valid; /* 0 while the parameters break a rule (before initialization) */
    serial_arm_model nominal;
} Cache;

static Cache *cache_of(void *data) { return (Cache *)((char *)data + sizeof(ModelData)); }

static void ab_derive(void *data) {
    Cache *cache = cache_of(data);
    cache->valid = nominal_model((const ModelData *)data, &cache->nominal, NULL, 0) ==
                   SERIAL_ARM_OK;
}

static int ab_check(const void *data, char *message, size_t size) {
    const ModelData *d = (const ModelData *)data;
    serial_arm_model model;
    char reason[256];
    if (d->law != 0 && d->law != 1) {
        if (message != NULL)
            snprintf(message, size, "law = %d: must be 0 (PD + gravity) or 1 (computed torque)",
                     (int)d->law);
        return 1;
    }
    if (nominal_model(d, &model, reason, sizeof reason) != SERIAL_ARM_OK) {
        if (message != NULL) snprintf(message, size, "invalid parameters: %s", reason);
        return 1;
    }
    return 0;
}

static void ab_update_outputs(void *data) {
    ModelData *d = (ModelData *)data;
    const Cache *cache = cache_of(data);
    const serial_arm_model *model = &cache->nominal;
    double e[SA_N], de[SA_N], zero[SA_N], a[SA_N], friction[SA_N];
    size_t i;
    if (!cache->valid) { /* parameters not yet valid */
        memset(d->y_tau, 0, sizeof d->y_tau);
        return;
    }
    for (i = 0; i < SA_N; i++) {
        e[i] = d->theta_ref[i] - d->theta[i];
        de[i] = d->dtheta_ref[i] - d->dtheta[i];
        zero[i] = 0.0;
    }
    if (d->law == 1) { /* computed torque: τ = M a + C q̇ + G + F */
        for (i = 0; i < SA_N; i++) a[i] = d->ddtheta_ref[i] + d->kd[i] * de[i] + d->kp[i] * e[i];
        serial_arm_inverse_dynamics(model, d->theta, d->dtheta, a, 1.0, d->y_tau);
        serial_arm_friction(model, d->dtheta, friction);
        for (i = 0; i < SA_N; i++) d->y_tau[i] += friction[i];
    } else { /* PD with gravity compensation: τ = G + Kp e + Kd ė */
        serial_arm_inverse_dynamics(model, d->theta, zero, zero, 1.0, d->y_tau);
        for (i = 0; i < SA_N; i++) d->y_tau[i] += d->kp[i] * e[i] + d->kd[i] * de[i];
    }
    for (i = 0; i < SA_N; i++) {
        double lim = d->torque_limit[i];
        if (lim > 0.0 && lim < INFINITY) d->y_tau[i] = fmin(fmax(d->y_tau[i], -lim), lim);
    }
}

static void ab_preinitial(void *data) {
    ModelData *d = (ModelData *)data;
    d->head.time = d->head.start_time;
}

static void ab_seed(void *data) { (void)data; }

static int ab_do_step(void *data, double t0, double h, char *message, size_t size) {
    (void)data, (void)t0, (void)h, (void)message, (void)size;
    return 0; /* no state: τ follows the inputs */
}

const PlantModel PLANT_MODEL = {
    .derive = ab_derive,
    .check = ab_check,
    .preinitial = ab_preinitial,
    .seed = ab_seed,
    .sample = ab_update_outputs,
    .update_outputs = ab_update_outputs,
    .do_step = ab_do_step,
    .state_count = 0, /* no state of its own: τ follows the inputs */
    .save_state = NULL,
    .invalid_state = NULL,
    .load_state = NULL,
};

const FmuModel FMU_MODEL = PLANT_FMU_MODEL(SA_MODEL_NAME, SA_GUID, sizeof(ModelData) + sizeof(Cache),
                                           SA_VARIABLES, SA_N_VARIABLES);
