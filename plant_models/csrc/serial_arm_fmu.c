/* SerialArm FMI 2.0 co-simulation FMU, the model file (serial_arm_fmu.h); the FMI entry points
 * are fmukit's plumbing. Build: cc -std=c99 -O2 -shared -fPIC -I. serial_arm_fmu.c serial_arm.c
 * plant_model.c fmi2_cosim.c -lm with the generated serial_arm_size.h and
 * serial_arm_variables.h beside it.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "serial_arm.h"
#include "serial_arm_fmu.h"
#include "serial_arm_variables.h"

#define SA_PI 3.14159265358979323846

/* What the parameters determine, derived once (PlantModel.derive), after the data in memory:
 * the rigid-body models before and from t_change on (they differ in the payload). */
typedef struct {
    int valid; /* 0 while the parameters break a rule (before initialization) */
    serial_arm_model phase[2];
} Cache;

static Cache *cache_of(void *data) { return (Cache *)((char *)data + sizeof(ModelData)); }

/* the rigid-body model of one side of t_change (the payload differs) */
static int phase_model(const ModelData *d, int after, serial_arm_model *model, char *message,
                       size_t size) {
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
    p.payload_mass = after ? d->payload_mass_after : d->payload_mass;
    p.payload_com = after ? d->payload_com_after : d->payload_com;
    return serial_arm_configure(model, &p, message, size);
}

static void applied_torque(const ModelData *d, double *tau) {
    size_t i;
    for (i = 0; i < SA_N; i++) {
        double lim = d->torque_limit[i];
        tau[i] = d->tau[i];
        if (lim > 0.0 && lim < INFINITY) tau[i] = fmin(fmax(tau[i], -lim), lim);
    }
}

/* q̈ at time t: the rigid body under τ + d(t) (friction inside serial_arm_forward_dynamics) */
static int accel(const serial_arm_model *model, const ModelData *d, int after, double t,
                 const double *x, const double *tau, double *qdd) {
    double total[SA_N], work[SERIAL_ARM_WORK(SA_N)];
    double dist = after ? d->D * sin(SA_PI * t / 3.0) : 0.0;
    size_t i;
    for (i = 0; i < SA_N; i++) total[i] = tau[i] + dist;
    return serial_arm_forward_dynamics(model, x, x + SA_N, total, qdd, work);
}

/* one RK4 step of the state x = (θ, θ̇) with τ held; 1 when M(q) is singular */
static int rk4(const serial_arm_model *model, const ModelData *d, int after, double *x,
               const double *tau, double t, double h) {
    double k[4][2 * SA_N], y[2 * SA_N];
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    size_t i;
    int s;
    for (s = 0; s < 4; s++) {
        for (i = 0; i < 2 * SA_N; i++) y[i] = s == 0 ? x[i] : x[i] + c[s] * h * k[s - 1][i];
        memcpy(k[s], y + SA_N, SA_N * sizeof(double));
        if (accel(model, d, after, t + c[s] * h, y, tau, k[s] + SA_N)) return 1;
    }
    for (i = 0; i < 2 * SA_N; i++)
        x[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    return 0;
}

/* [t0, t1] inside one phase, the last sub-step landing on t1; 1 with *bad_time on failure */
static int segment(const serial_arm_model *model, const ModelData *d, int after, double *x,
                   const double *tau, double t0, double t1, double *bad_time) {
    long long n, i;
    double count;
    size_t j;
    if (t1 <= t0) return 0;
    count = ceil((t1 - t0) / d->h_internal - 1e-9);
    n = count < 1.0 ? 1 : (long long)count;
    for (i = 0; i < n; i++) {
        double ta = t0 + (double)i * d->h_internal;
        double tb = (i == n - 1) ? t1 : t0 + (double)(i + 1) * d->h_internal;
        int bad = rk4(model, d, after, x, tau, ta, tb - ta);
        for (j = 0; j < 2 * SA_N && !bad; j++) bad = !isfinite(x[j]);
        if (bad) {
            *bad_time = tb;
            return 1;
        }
    }
    return 0;
}

/* ---- the model interface ------------------------------------------------------------------ */

static int sa_check(const void *data, char *message, size_t size) {
    const ModelData *d = (const ModelData *)data;
    serial_arm_model model;
    char reason[256];
    int after;
    for (after = 0; after < 2; after++) {
        if (phase_model(d, after, &model, reason, sizeof reason) != SERIAL_ARM_OK) {
            if (message != NULL) snprintf(message, size, "invalid parameters: %s", reason);
            return 1;
        }
    }
    return 0;
}

static void sa_preinitial(void *data) {
    ModelData *d = (ModelData *)data;
    d->head.time = d->head.start_time;
    memcpy(d->x, d->theta0, sizeof d->theta0);
    memcpy(d->x + SA_N, d->dtheta0, sizeof d->dtheta0);
}

static void sa_seed(void *data) { (void)data; /* nothing random */ }

static void sa_derive(void *data) {
    const ModelData *d = (const ModelData *)data;
    Cache *cache = cache_of(data);
    cache->valid = phase_model(d, 0, &cache->phase[0], NULL, 0) == SERIAL_ARM_OK &&
                   phase_model(d, 1, &cache->phase[1], NULL, 0) == SERIAL_ARM_OK;
}

static void sa_update_outputs(void *data) {
    ModelData *d = (ModelData *)data;
    const Cache *cache = cache_of(data);
    double tau[SA_N];
    int after = d->head.time >= d->t_change;
    memcpy(d->y_theta, d->x, sizeof d->y_theta);
    memcpy(d->y_dtheta, d->x + SA_N, sizeof d->y_dtheta);
    if (!cache->valid) { /* parameters not yet valid */
        memset(d->y_ddtheta, 0, sizeof d->y_ddtheta);
        d->y_energy = 0.0;
        return;
    }
    applied_torque(d, tau);
    if (accel(&cache->phase[after], d, after, d->head.time, d->x, tau, d->y_ddtheta))
        memset(d->y_ddtheta, 0, sizeof d->y_ddtheta);
    d->y_energy = serial_arm_energy(&cache->phase[after], d->x, d->x + SA_N);
}

static void sa_sample(void *data) { sa_update_outputs(data); }

static int sa_do_step(void *data, double t0, double h, char *message, size_t size) {
    ModelData *d = (ModelData *)data;
    const Cache *cache = cache_of(data);
    const serial_arm_model *before = &cache->phase[0], *after = &cache->phase[1];
    double x[2 * SA_N], tau[SA_N], t1 = t0 + h, bad_time = 0.0;
    int failed;
    if (plant_too_many_substeps(h, d->h_internal, message, size)) return 1;
    applied_torque(d, tau); /* valid parameters: the cache is derived (initialized, restored) */
    memcpy(x, d->x, sizeof x);
    if (t0 < d->t_change && d->t_change < t1) { /* the payload changes inside this step */
        failed = segment(before, d, 0, x, tau, t0, d->t_change, &bad_time) ||
                 segment(after, d, 1, x, tau, d->t_change, t1, &bad_time);
    } else if (t0 >= d->t_change) {
        failed = segment(after, d, 1, x, tau, t0, t1, &bad_time);
    } else {
        failed = segment(before, d, 0, x, tau, t0, t1, &bad_time);
    }
    if (failed) return plant_state_failed(bad_time, t0, message, size);
    memcpy(d->x, x, sizeof x);
    return 0;
}

/* saved state: x = (θ, θ̇) */
static void sa_save_state(const void *data, double *state) {
    memcpy(state, ((const ModelData *)data)->x, 2 * SA_N * sizeof(double));
}

static const char *sa_invalid_state(const double *state) {
    size_t i;
    for (i = 0; i < 2 * SA_N; i++)
        if (!isfinite(state[i])) return "state x";
    return NULL;
}

static void sa_load_state(void *data, const double *state) {
    memcpy(((ModelData *)data)->x, state, 2 * SA_N * sizeof(double));
}

const PlantModel PLANT_MODEL = {
    .derive = sa_derive,
    .check = sa_check,
    .preinitial = sa_preinitial,
    .seed = sa_seed,
    .sample = sa_sample,
    .update_outputs = sa_update_outputs,
    .do_step = sa_do_step,
    .state_count = 2 * SA_N,
    .save_state = sa_save_state,
    .invalid_state = sa_invalid_state,
    .load_state = sa_load_state,
};

const FmuModel FMU_MODEL = PLANT_FMU_MODEL(SA_MODEL_NAME, SA_GUID, sizeof(ModelData) + sizeof(Cache),
                                           SA_VARIABLES, SA_N_VARIABLES);
