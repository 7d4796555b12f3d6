/*
 * native_model.c — the model file of NeuroControllerNative.fmu (see native_fmu.h): defines
 * FMU_MODEL for fmukit's plumbing, and no fmi2* function.
 *
 * Maps the variable values onto the native core: checks the parameters (with the messages of
 * the pythonfmu twin, naming the FMU parameter), derives the design-time quantities in C
 * (native_design.h), configures the core, and moves inputs and outputs between the value array
 * and the core at every step. No control maths here.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "native_design.h"
#include "native_fmu.h"
#include "native_variables.h"
#include "neurofmu_core.h"

#define NN (NV_N * NV_N)
#define OUTPUT_CAPACITY (16 + 8 * NV_N + 2 * NN)
#define MAX_HISTORY ((size_t)1 << 20)

struct NativeModel {
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    neurofmu_core *core;     /* NULL until initialised */
    size_t history_capacity; /* of core */
    double parameters[NV_COUNT]; /* the values the core was configured from */
    double p3[NN], sliding_gain[NN], p4[NN], gain[NN], weight[NN];
    double dead_zone_threshold;
    FmuLog log;          /* the host's logger (set at initialization; NULL log: none) */
    double coarse_above; /* a step above it logs the coarse-step warning, once */
    double outputs[OUTPUT_CAPACITY];
    double work[NEUROFMU_DESIGN_WORKSPACE(NV_N)];
};

static int say(char *message, size_t size, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(message, size, format, args);
    va_end(args);
    return 1;
}

/* x as Python's repr(float) writes it: the shortest text that reads back as x, with ".0" for
 * integral values (so that messages read like those of the pythonfmu twin). */
static const char *python_repr(double x, char *text, size_t size) {
    if (isnan(x)) return "nan";
    if (isinf(x)) return x > 0 ? "inf" : "-inf";
    for (int digits = 1; digits <= 17; digits++) {
        snprintf(text, size, "%.*g", digits, x);
        if (strtod(text, NULL) == x) break;
    }
    if (strpbrk(text, ".en") == NULL && strlen(text) + 3 <= size) strcat(text, ".0");
    return text;
}

static NativeModel *native_model_create(const fmi2CallbackFunctions *functions) {
    if (neurofmu_core_output_layout(NV_N).count > OUTPUT_CAPACITY) return NULL;
    NativeModel *model = functions->allocateMemory(1, sizeof(NativeModel));
    if (model == NULL) return NULL;
    model->allocate = functions->allocateMemory;
    model->release = functions->freeMemory;
    model->coarse_above = INFINITY; /* set from design_step_size at initialization */
    return model;
}

static void native_model_clear(NativeModel *model) {
    if (model->core != NULL) neurofmu_core_destroy(model->core);
    model->core = NULL;
    model->history_capacity = 0;
}

static void native_model_destroy(NativeModel *model) {
    if (model == NULL) return;
    native_model_clear(model);
    model->release(model);
}

/* ---- parameters ----------------------------------------------------------------------------- */

/* The first value breaking `rule`, with the message of the pythonfmu twin
 * (fmu_controller.variables.rule_violation): 1, or 0 when every value is admissible. */
static int rule_violation(const NativeRule *rule, const double *v, char *message, size_t size) {
    const double *x = &v[rule->vr];
    switch (rule->kind) {
    case NV_RULE_CHOICE:
        if (!(x[0] >= 0.0 && x[0] < rule->count && x[0] == floor(x[0])))
            return say(message, size, "invalid parameter %s: unknown value %.0f (choose one of: %s)",
                       rule->name, x[0], rule->choices);
        return 0;
    case NV_RULE_INTEGER_RANGE:
        if (!(x[0] >= 1.0 && x[0] <= rule->count))
            return say(message, size, "invalid parameter %s: must be an integer in [1, %d], got %.0f",
                       rule->name, rule->count, x[0]);
        return 0;
    case NV_RULE_FINITE_VECTOR:
    case NV_RULE_POSITIVE_VECTOR:
        for (unsigned i = 0; i < rule->size; i++) {
            if (!isfinite(x[i]))
                return say(message, size, "invalid parameter %s: must be finite (no NaN or inf)",
                           rule->name);
            if (rule->kind == NV_RULE_POSITIVE_VECTOR && !(x[i] > 0.0))
                return say(message, size, "invalid parameter %s: every entry must be > 0",
                           rule->name);
        }
        return 0;
    case NV_RULE_NONNEGATIVE_SCALAR:
    case NV_RULE_POSITIVE_SCALAR:
        if (!isfinite(x[0]))
            return say(message, size, "invalid parameter %s: must be finite, got %g", rule->name,
                       x[0]);
        if (rule->kind == NV_RULE_POSITIVE_SCALAR && !(x[0] > 0.0))
            return say(message, size, "invalid parameter %s: must be > 0, got %g", rule->name,
                       x[0]);
        if (rule->kind == NV_RULE_NONNEGATIVE_SCALAR && x[0] < 0.0)
            return say(message, size, "invalid parameter %s: must be >= 0, got %g", rule->name,
                       x[0]);
        return 0;
    case NV_RULE_BOUND:
        for (unsigned i = 0; i < rule->size; i++)
            if (!(x[i] >= 0.0)) /* also NaN */
                return say(message, size,
                           "invalid parameter %s: must be >= 0 (0 or inf = none), got %g at "
                           "entry %u", rule->name, x[i], i + 1);
        return 0;
    }
    return 0;
}

#define CHECK(call)                                                                               \
    do {                                                                                          \
        if (call) return 1;                                                                       \
    } while (0)

/* The rules of fmu_controller.variables.PARAMETER_RULES (NV_RULES, generated from them), in
 * their order, then this build's own: the design equations come after. */
static int check_parameters(const double *v, char *message, size_t size) {
    for (size_t i = 0; i < NV_RULE_COUNT; i++) CHECK(rule_violation(&NV_RULES[i], v, message, size));
    if (NV_M > 0 && !neurofmu_core_has_qp())
        return say(message, size, "invalid parameter n_constraints: this build has no QP solver "
                                  "for the constraints of (77)");
    return 0;
}

/* Check the parameters, derive the design and configure a new core of `capacity` samples. */
static int configure(NativeModel *model, const double *v, size_t capacity, neurofmu_core **out,
                     const FmuLog *log, char *message, size_t size) {
    CHECK(check_parameters(v, message, size));
    neurofmu_design_parameters p = {0};
    p.n = NV_N;
    p.compensator = (int)v[NV_VR_COMPENSATOR];
    p.sliding_p3_inverse = v[NV_VR_SLIDING_P3_INVERSE] != 0.0;
    p.pd_any_gains = v[NV_VR_PD_ANY_GAINS] != 0.0;
    p.eta = v[NV_VR_ETA];
    p.r = v[NV_VR_R];
    p.k_sliding = v[NV_VR_K_SLIDING];
    p.disturbance_bound = v[NV_VR_DISTURBANCE_BOUND];
    p.k_local_optimal = v[NV_VR_K_LOCAL_OPTIMAL];
    p.a_matrix = &v[NV_VR_A];
    p.k1p = &v[NV_VR_K1P];
    p.k2p = &v[NV_VR_K2P];
    p.q0 = &v[NV_VR_Q0];
    p.w2_0 = &v[NV_VR_W2_0];
    p.q4 = &v[NV_VR_Q4];
    p.r4 = &v[NV_VR_R4];
    p.kp = &v[NV_VR_KP];
    p.kd = &v[NV_VR_KD];
    p.lambda_outer = &v[NV_VR_LAMBDA_OUTER];
    neurofmu_design_derived derived = {0};
    derived.p3 = model->p3;
    derived.sliding_gain = model->sliding_gain;
    derived.p4 = model->p4;
    derived.local_optimal_gain = model->gain;
    derived.local_optimal_weight = model->weight;
    char reason[768];
    int status = neurofmu_design_derive(&p, model->work, &derived, reason, sizeof reason);
    if (status == NEUROFMU_DESIGN_INVALID)
        return say(message, size, "invalid %s", reason);
    if (status != NEUROFMU_DESIGN_OK)
        return say(message, size, "infeasible design: %s", reason);
    if (derived.singular_weight_warning && log != NULL) {
        char text[512], r[32];
        snprintf(text, sizeof text,
                 "configuration: r = %s >= σmin(W2⁰) = %.6g: W2 stays nonzero but may become "
                 "singular inside the projection ball; r < σmin(W2⁰) keeps it invertible",
                 python_repr(p.r, r, sizeof r), derived.sigma_min_w2_0);
        log->log(log->context, fmi2Warning, "logStatusWarning", text);
    }
    model->dead_zone_threshold = derived.dead_zone_threshold;

    neurofmu_design d;
    memset(&d, 0, sizeof d);
    d.mode = (int)v[NV_VR_MODE];
    d.compensator = p.compensator;
    d.level = (int)v[NV_VR_LEVEL];
    d.inverse_method = (int)v[NV_VR_INVERSE_METHOD];
    d.series_parallel = v[NV_VR_SERIES_PARALLEL] != 0.0;
    d.learning = v[NV_VR_LEARNING] != 0.0;
    d.identifier_uses_dx = v[NV_VR_IDENTIFIER_USES_DX] != 0.0;
    d.qp_on_input = v[NV_VR_QP_ON_INPUT] != 0.0;
    d.substeps = (int)v[NV_VR_SUBSTEPS];
    d.input_bound = &v[NV_VR_INPUT_BOUND]; /* 0 = none: the core reads it as INFINITY */
    d.torque_limit = &v[NV_VR_TORQUE_LIMIT];
    d.r = p.r;
    d.dead_zone_threshold = derived.dead_zone_threshold;
    d.boundary_layer = v[NV_VR_BOUNDARY_LAYER];
    d.difference_interval = v[NV_VR_DIFFERENCE_INTERVAL];
    d.inverse_threshold = v[NV_VR_INVERSE_THRESHOLD];
    d.a_matrix = p.a_matrix;
    d.act_a = &v[NV_VR_ACT_A];
    d.act_b = &v[NV_VR_ACT_B];
    d.act_c = &v[NV_VR_ACT_C];
    d.k1p = p.k1p;
    d.k2p = p.k2p;
    d.w1_0 = &v[NV_VR_W1_0];
    d.w2_0 = p.w2_0;
    d.kp = p.kp;
    d.kd = p.kd;
    d.lambda_outer = p.lambda_outer;
    d.sliding_gain = model->sliding_gain;
    d.local_optimal_gain = model->gain;
    d.local_optimal_weight = model->weight;
    d.r4 = p.r4;
    d.a0 = NV_M > 0 ? &v[NV_VR_A0] : NULL;
    d.b0 = NV_M > 0 ? &v[NV_VR_B0] : NULL;

    neurofmu_sizes sizes = {NV_N, NV_M, capacity};
    int created = NEUROFMU_OK;
    neurofmu_core *core = neurofmu_core_create(&sizes, model->allocate, model->release, &created);
    if (core == NULL)
        return say(message, size, "the native core could not be created (status %d)", created);
    if (neurofmu_core_configure(core, &d) != NEUROFMU_OK) {
        say(message, size, "invalid configuration: %s", neurofmu_core_message(core));
        neurofmu_core_destroy(core);
        return 1;
    }
    *out = core;
    return 0;
}

static size_t initial_capacity(const double *v) {
    return (int)v[NV_VR_COMPENSATOR] == NEUROFMU_COMP_APPROXIMATE ? 64 : 1;
}

static void adopt(NativeModel *model, neurofmu_core *core, size_t capacity, const double *v) {
    native_model_clear(model);
    model->core = core;
    model->history_capacity = capacity;
    memcpy(model->parameters, v, sizeof model->parameters);
}

static int check_inputs(const double *v, char *message, size_t size) {
    for (size_t vr = NV_VR_X; vr < NV_VR_X + NV_INPUT_COUNT; vr++)
        if (!isfinite(v[vr]))
            return say(message, size, "input %s is not finite (%s = %g)", NV_TABLE[vr].name,
                       NV_TABLE[vr].name, v[vr]);
    return 0;
}

static void publish(NativeModel *model, double *values) {
    memcpy(&values[NV_VR_U], model->outputs, NV_OUTPUT_COUNT * sizeof(double));
}

/* The paper preset's printed position-level configuration (the rule of the pythonfmu twin):
 * level 0, mode 1, a compensator other than PD, and A, W1⁰, W2⁰ at the preset's values. */
static int printed_configuration(const double *v) {
    if (!NV_PRESET_PAPER || v[NV_VR_LEVEL] != 0.0 || v[NV_VR_MODE] != 1.0 ||
        v[NV_VR_COMPENSATOR] == 0.0)
        return 0;
    const size_t groups[3] = {NV_VR_A, NV_VR_W1_0, NV_VR_W2_0};
    for (int g = 0; g < 3; g++)
        for (size_t vr = groups[g]; vr < groups[g] + NN; vr++)
            if (v[vr] != NV_TABLE[vr].start) return 0;
    return 1;
}

/* ---- the FMI-facing functions --------------------------------------------------------------- */

static const char *choice_name(int value, const char *const names[], int count) {
    return value >= 0 && value < count ? names[value] : "?";
}

static int native_model_initialize(NativeModel *model, double *values, const FmuLog *log,
                            char *message, size_t size) {
    static const char *const compensators[] = {"PD", "EXACT", "APPROXIMATE", "SLIDING",
                                               "LOCAL_OPTIMAL", "NONE"};
    static const char *const modes[] = {"IDENTIFY", "CONTROL"};
    static const char *const levels[] = {"POSITION", "VELOCITY"};
    size_t capacity = initial_capacity(values);
    neurofmu_core *core = NULL;
    CHECK(configure(model, values, capacity, &core, log, message, size));
    if (check_inputs(values, message, size)) {
        neurofmu_core_destroy(core);
        return 1;
    }
    if (neurofmu_core_reset(core, &values[NV_VR_X]) != NEUROFMU_OK ||
        neurofmu_core_outputs(core, &values[NV_VR_X], model->outputs) != NEUROFMU_OK) {
        say(message, size, "exitInitializationMode failed: %s", neurofmu_core_message(core));
        neurofmu_core_destroy(core);
        return 1;
    }
    adopt(model, core, capacity, values);
    publish(model, values);
    if (log != NULL) model->log = *log;
    double design = values[NV_VR_DESIGN_STEP_SIZE];
    model->coarse_above = design > 0.0 ? design * (1.0 + 1e-9) : INFINITY;
    if (log != NULL && printed_configuration(values))
        log->log(log->context, fmi2Warning, "logStatusWarning", NV_PRINTED_CONFIGURATION_WARNING);
    if (log != NULL) {
        char text[256];
        snprintf(text, sizeof text,
                 "initialized: n = %d, compensator = %s, mode = %s, level = %s, dead-zone "
                 "threshold ‖Δ‖² ≤ %.6g",
                 (int)NV_N, choice_name((int)values[NV_VR_COMPENSATOR], compensators, 6),
                 choice_name((int)values[NV_VR_MODE], modes, 2),
                 choice_name((int)values[NV_VR_LEVEL], levels, 2), model->dead_zone_threshold);
        log->log(log->context, fmi2OK, "logEvents", text);
    }
    return 0;
}

/* Move the core into an instance with a longer history of (46); 0 = OK. */
static int grow_history(NativeModel *model, char *message, size_t size) {
    size_t capacity = 4 * model->history_capacity;
    if (capacity > MAX_HISTORY)
        return say(message, size, "the difference history of (46) would exceed %zu samples "
                                  "(difference_interval much longer than the step)", MAX_HISTORY);
    size_t count = neurofmu_core_state_count(model->core), got = 0;
    double *state = model->allocate(count, sizeof(double));
    if (state == NULL) return say(message, size, "out of memory");
    neurofmu_core *core = NULL;
    int failed = neurofmu_core_get_state(model->core, state, count, &got) != NEUROFMU_OK ||
                 configure(model, model->parameters, capacity, &core, NULL, message, size);
    if (!failed && neurofmu_core_set_state(core, state, got) != NEUROFMU_OK)
        failed = say(message, size, "%s", neurofmu_core_message(core));
    model->release(state);
    if (failed) {
        if (core != NULL) neurofmu_core_destroy(core);
        return 1;
    }
    double parameters[NV_COUNT];
    memcpy(parameters, model->parameters, sizeof parameters);
    adopt(model, core, capacity, parameters);
    return 0;
}

/* The coarse-step warning of the pythonfmu twin, once per instance. */
static void warn_coarse_step(NativeModel *model, double h, double design) {
    char text[1024], hs[32], ds[32];
    snprintf(text, sizeof text, NV_COARSE_STEP_FORMAT, python_repr(h, hs, sizeof hs),
             python_repr(design, ds, sizeof ds));
    if (model->log.log != NULL)
        model->log.log(model->log.context, fmi2Warning, "logStatusWarning", text);
    model->coarse_above = INFINITY;
}

static int native_model_step(NativeModel *model, double *values, double h, char *message, size_t size) {
    if (model->core == NULL) return say(message, size, "the FMU is not initialised");
    if (h > model->coarse_above) warn_coarse_step(model, h, values[NV_VR_DESIGN_STEP_SIZE]);
    int status; /* the core checks the inputs and names a non-finite one */
    while ((status = neurofmu_core_step(model->core, &values[NV_VR_X], h, model->outputs)) ==
           NEUROFMU_E_HISTORY)
        CHECK(grow_history(model, message, size));
    if (status != NEUROFMU_OK) return say(message, size, "%s", neurofmu_core_message(model->core));
    publish(model, values);
    return 0;
}

static size_t native_model_state_count(const NativeModel *model) {
    return model->core == NULL ? 0 : neurofmu_core_state_count(model->core);
}

static int native_model_get_state(const NativeModel *model, double *state, size_t capacity,
                           size_t *count) {
    *count = 0;
    if (model->core == NULL) return 0;
    return neurofmu_core_get_state(model->core, state, capacity, count) != NEUROFMU_OK;
}

static int native_model_restore(NativeModel *model, const double *values, const double *state,
                         size_t count, char *message, size_t size) {
    /* history length L sits after x̂, W1, W2, u_prev and the time (neurofmu_core.h) */
    size_t at = 2 * NV_N + 2 * NN + 1;
    if (count <= at || !(state[at] >= 0.0 && state[at] <= (double)MAX_HISTORY))
        return say(message, size, "the controller state is malformed");
    size_t capacity = initial_capacity(values);
    while (capacity < (size_t)state[at]) capacity *= 4;
    neurofmu_core *core = NULL;
    CHECK(configure(model, values, capacity, &core, NULL, message, size));
    if (neurofmu_core_set_state(core, state, count) != NEUROFMU_OK) {
        say(message, size, "%s", neurofmu_core_message(core));
        neurofmu_core_destroy(core);
        return 1;
    }
    adopt(model, core, capacity, values);
    return 0;
}

/* ---- the model interface (fmu_model.h) ------------------------------------------------------ */

static NativeModel *model_of(const void *data) { return ((const ControllerData *)data)->model; }

static int nc_create(void *data, const fmi2CallbackFunctions *functions) {
    ControllerData *d = (ControllerData *)data;
    d->model = native_model_create(functions);
    return d->model == NULL;
}

static void nc_destroy(void *data) { native_model_destroy(model_of(data)); }

static void nc_clear(void *data) { native_model_clear(model_of(data)); }

static int nc_initialize(void *data, double start_time, const FmuLog *log, char *message,
                         size_t size) {
    (void)start_time;
    ControllerData *d = (ControllerData *)data;
    return native_model_initialize(d->model, d->values, log, message, size);
}

static int nc_step(void *data, double t0, double h, char *message, size_t size) {
    (void)t0;
    ControllerData *d = (ControllerData *)data;
    return native_model_step(d->model, d->values, h, message, size);
}

static size_t nc_state_count(const void *data) { return native_model_state_count(model_of(data)); }

static int nc_get_state(const void *data, double *state, size_t capacity, size_t *count) {
    return native_model_get_state(model_of(data), state, capacity, count);
}

static int nc_restore(void *data, const void *proposal, double time, const double *state,
                      size_t count, char *message, size_t size) {
    (void)time;
    return native_model_restore(model_of(data), ((const ControllerData *)proposal)->values, state,
                                count, message, size);
}

const FmuModel FMU_MODEL = {
    "NeuroControllerNative", NV_GUID, NV_STATE_IDENTITY, sizeof(ControllerData), NV_TABLE, NV_COUNT,
    nc_create, nc_destroy, nc_clear, NULL, nc_initialize, nc_step, NULL,
    nc_state_count, nc_get_state, NULL, nc_restore,
};
