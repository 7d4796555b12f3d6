/* The FMI 2.0 co-simulation plumbing of the plant FMUs, written once against plant_model.h.
 *
 * Every entry point checks its arguments and the instance's state; errors are fmi2Error with
 * a message through the host's logger (category logStatusError, '%' doubled), never a crash.
 * Compiled together with one model file and its generated variable table.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "plant_model.h"

#define M (&PLANT_MODEL)

typedef struct {
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    void *data; /* the model's data: the whole FMU state */
} Instance;

static PlantHeader *header_of(void *data) { return (PlantHeader *)data; }

static void derive(void *data) {
    if (M->derive != NULL) M->derive(data);
}

int plant_too_many_substeps(double h, double h_internal, char *message, size_t size) {
    if (!(h / h_internal > PLANT_MAX_SUBSTEPS)) return 0;
    snprintf(message, size, "h_internal = %.17g needs more than %.0f sub-steps for a step of "
                            "%.17g s", h_internal, PLANT_MAX_SUBSTEPS, h);
    return 1;
}

int plant_state_failed(double bad_time, double t0, char *message, size_t size) {
    snprintf(message, size, "the state became non-finite at t = %.17g (step from %.17g); the "
                            "state is left at the start of the step", bad_time, t0);
    return 1;
}

/* ------------------------------------------------------------------------- logging */

static void log_message(const Instance *inst, fmi2Status status, const char *category,
                        const char *format, ...) {
    char text[1024];
    char escaped[2048];
    size_t i, j = 0;
    va_list args;
    if (inst == NULL || inst->logger == NULL) return;
    if (status == fmi2OK && !inst->logging_on) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* the message is passed as the logger's format string: escape '%' */
    for (i = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->logger(inst->env, inst->instance_name, status, category, escaped);
}

#define LOG_ERROR(inst, ...) log_message((inst), fmi2Error, "logStatusError", __VA_ARGS__)

/* ------------------------------------------------------------------------- variable table */

static double *real_ptr(void *data, size_t index) {
    return (double *)((char *)data + M->reals[index].offset);
}

static int32_t *integer_ptr(void *data, size_t index) {
    return (int32_t *)((char *)data + M->integers[index].offset);
}

/* index of the Integer variable of value reference vr, or -1 */
static long integer_index(fmi2ValueReference vr) {
    size_t i;
    for (i = 0; i < M->n_integers; i++)
        if (M->integers[i].value_reference == vr) return (long)i;
    return -1;
}

static const char *rule_violation(int rule, double value) {
    switch (rule) {
    case PLANT_RULE_POSITIVE:
        return (isfinite(value) && value > 0.0) ? NULL : "must be finite and > 0";
    case PLANT_RULE_NONNEGATIVE:
        return (isfinite(value) && value >= 0.0) ? NULL : "must be finite and >= 0";
    case PLANT_RULE_FINITE:
        return isfinite(value) ? NULL : "must be finite";
    case PLANT_RULE_NOT_NAN:
        return isnan(value) ? "must not be NaN" : NULL;
    case PLANT_RULE_NONNEGATIVE_OR_INF:
        return (!isnan(value) && value >= 0.0) ? NULL : "must be >= 0 (0 or inf = no limit)";
    default:
        return NULL;
    }
}

static void set_defaults(void *data) {
    size_t i;
    PlantHeader *h = header_of(data);
    memset(data, 0, M->data_size);
    for (i = 0; i < M->n_reals; i++) *real_ptr(data, i) = M->reals[i].start;
    for (i = 0; i < M->n_integers; i++) *integer_ptr(data, i) = M->integers[i].start;
    h->mode = PLANT_INSTANTIATED;
    h->start_time = 0.0;
    h->time = 0.0;
    M->preinitial(data);
}

/* first parameter that violates its rule, or -1 */
static long invalid_parameter(void *data, const char **reason) {
    size_t i;
    for (i = 0; i < M->n_reals; i++) {
        if (M->reals[i].causality != PLANT_PARAMETER) continue;
        *reason = rule_violation(M->reals[i].rule, *real_ptr(data, i));
        if (*reason != NULL) return (long)i;
    }
    return -1;
}

/* ------------------------------------------------------------------------- FMI: general */

#define INSTANCE_OR_ERROR(c)                                                                      \
    Instance *inst = (Instance *)(c);                                                             \
    if (inst == NULL) return fmi2Error

static PlantHeader *head(const Instance *inst) { return header_of(inst->data); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    INSTANCE_OR_ERROR(c);
    (void)nCategories;
    (void)categories;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    Instance probe;
    const char *name = instanceName ? instanceName : M->name;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    probe.instance_name = (char *)name;
    probe.logger = functions ? functions->logger : NULL;
    probe.env = functions ? functions->componentEnvironment : NULL;
    if (fmuType != fmi2CoSimulation) {
        LOG_ERROR(&probe, "fmi2Instantiate: %s supports co-simulation only", M->name);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, M->guid) != 0) {
        LOG_ERROR(&probe, "fmi2Instantiate: GUID %s does not match %s", fmuGUID ? fmuGUID : "(null)",
                  M->guid);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->instance_name = (char *)malloc(strlen(name) + 1);
    inst->data = calloc(1, M->data_size + M->cache_size); /* the data, then its cache */
    if (inst->instance_name == NULL || inst->data == NULL) {
        free(inst->instance_name);
        free(inst->data);
        free(inst);
        return NULL;
    }
    strcpy(inst->instance_name, name);
    inst->logger = probe.logger;
    inst->env = probe.env;
    inst->logging_on = loggingOn ? 1 : 0;
    set_defaults(inst->data);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    free(inst->instance_name);
    free(inst->data);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    INSTANCE_OR_ERROR(c);
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (head(inst)->mode != PLANT_INSTANTIATED) {
        LOG_ERROR(inst, "fmi2SetupExperiment: only allowed before initialization");
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        LOG_ERROR(inst, "fmi2SetupExperiment: startTime = %.17g is not finite", startTime);
        return fmi2Error;
    }
    head(inst)->start_time = startTime;
    head(inst)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INSTANCE_OR_ERROR(c);
    if (head(inst)->mode != PLANT_INSTANTIATED) {
        LOG_ERROR(inst, "fmi2EnterInitializationMode: not in the instantiated state");
        return fmi2Error;
    }
    head(inst)->mode = PLANT_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    const char *reason = NULL;
    char message[512];
    long bad;
    INSTANCE_OR_ERROR(c);
    if (head(inst)->mode != PLANT_INITIALIZATION) {
        LOG_ERROR(inst, "fmi2ExitInitializationMode: not in initialization mode");
        return fmi2Error;
    }
    bad = invalid_parameter(inst->data, &reason);
    if (bad >= 0) {
        LOG_ERROR(inst, "fmi2ExitInitializationMode: parameter %s = %.17g is invalid: %s",
                  M->reals[bad].name, *real_ptr(inst->data, (size_t)bad), reason);
        return fmi2Error;
    }
    if (M->check(inst->data, message, sizeof message)) {
        LOG_ERROR(inst, "fmi2ExitInitializationMode: %s", message);
        return fmi2Error;
    }
    M->preinitial(inst->data);
    derive(inst->data);
    M->seed(inst->data);
    M->sample(inst->data);
    head(inst)->mode = PLANT_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    INSTANCE_OR_ERROR(c);
    head(inst)->mode = PLANT_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    INSTANCE_OR_ERROR(c);
    set_defaults(inst->data);
    return fmi2OK;
}

/* ------------------------------------------------------------------------- FMI: get/set */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    size_t i;
    INSTANCE_OR_ERROR(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    if (head(inst)->mode == PLANT_INSTANTIATED || head(inst)->mode == PLANT_INITIALIZATION) {
        M->preinitial(inst->data);
        derive(inst->data);
        M->update_outputs(inst->data);
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= M->n_reals) {
            LOG_ERROR(inst, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        value[i] = *real_ptr(inst->data, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    size_t i;
    fmi2Status status = fmi2OK;
    int inputs_changed = 0;
    INSTANCE_OR_ERROR(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const PlantReal *var;
        const char *reason;
        if (vr[i] >= M->n_reals) {
            LOG_ERROR(inst, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
            status = fmi2Error;
            continue;
        }
        var = &M->reals[vr[i]];
        if (var->causality == PLANT_OUTPUT) {
            LOG_ERROR(inst, "fmi2SetReal: %s is an output and cannot be set", var->name);
            status = fmi2Error;
            continue;
        }
        if (var->causality == PLANT_PARAMETER) {
            if (head(inst)->mode != PLANT_INSTANTIATED && head(inst)->mode != PLANT_INITIALIZATION) {
                LOG_ERROR(inst, "fmi2SetReal: %s is a fixed parameter and cannot be changed "
                                "after initialization", var->name);
                status = fmi2Error;
                continue;
            }
            reason = rule_violation(var->rule, value[i]);
            if (reason != NULL) {
                LOG_ERROR(inst, "fmi2SetReal: %s = %.17g is invalid: %s", var->name, value[i],
                          reason);
                status = fmi2Error;
                continue;
            }
        } else {
            inputs_changed = 1;
        }
        *real_ptr(inst->data, vr[i]) = value[i];
    }
    /* outputs may depend directly on the inputs (direct feedthrough) */
    if (inputs_changed && head(inst)->mode == PLANT_STEP) M->update_outputs(inst->data);
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    size_t i;
    INSTANCE_OR_ERROR(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        long k = integer_index(vr[i]);
        if (k < 0) {
            LOG_ERROR(inst, "fmi2GetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        value[i] = (fmi2Integer)*integer_ptr(inst->data, (size_t)k);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    size_t i;
    INSTANCE_OR_ERROR(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        long k = integer_index(vr[i]);
        if (k < 0) {
            LOG_ERROR(inst, "fmi2SetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (head(inst)->mode != PLANT_INSTANTIATED && head(inst)->mode != PLANT_INITIALIZATION) {
            LOG_ERROR(inst, "fmi2SetInteger: %s is a fixed parameter and cannot be "
                            "changed after initialization", M->integers[k].name);
            return fmi2Error;
        }
        *integer_ptr(inst->data, (size_t)k) = (int32_t)value[i];
    }
    return fmi2OK;
}

/* the model has no variables of this type: only an empty call succeeds */
static fmi2Status no_variables(Instance *inst, size_t nvr, const char *function,
                               const char *type) {
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "%s: %s has no %s variables", function, M->name, type);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)value;
    return no_variables(inst, nvr, "fmi2GetBoolean", "Boolean");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)value;
    return no_variables(inst, nvr, "fmi2SetBoolean", "Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)value;
    return no_variables(inst, nvr, "fmi2GetString", "String");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)value;
    return no_variables(inst, nvr, "fmi2SetString", "String");
}

/* ------------------------------------------------------------------------- FMI: FMU state */

typedef struct {
    uint32_t magic, version, size, checksum;
} StateHeader;

static uint32_t fnv1a(const unsigned char *bytes, size_t n) {
    uint32_t hash = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) {
        hash ^= bytes[i];
        hash *= 16777619u;
    }
    return hash;
}

/* name of the first inadmissible field of a deserialized state, or NULL */
static const char *invalid_state(void *data) {
    const char *reason = NULL;
    long bad = invalid_parameter(data, &reason);
    const PlantHeader *h = header_of(data);
    if (bad >= 0) return M->reals[bad].name;
    if (h->mode < PLANT_INSTANTIATED || h->mode > PLANT_TERMINATED) return "mode";
    if (!isfinite(h->time)) return "time";
    if (!isfinite(h->start_time)) return "start_time";
    if (M->check(data, NULL, 0)) return "parameters (their joint rules)";
    return M->invalid_state(data);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE_OR_ERROR(c);
    if (FMUstate == NULL) return fmi2Error;
    if (*FMUstate == NULL) {
        *FMUstate = malloc(M->data_size);
        if (*FMUstate == NULL) {
            LOG_ERROR(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(*FMUstate, inst->data, M->data_size);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    INSTANCE_OR_ERROR(c);
    if (FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2SetFMUstate: the FMU state is NULL");
        return fmi2Error;
    }
    memcpy(inst->data, FMUstate, M->data_size);
    derive(inst->data); /* the restored state may carry other parameters */
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    if (FMUstate == NULL) return fmi2OK;
    free(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    (void)FMUstate;
    if (size == NULL) return fmi2Error;
    *size = sizeof(StateHeader) + M->data_size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    StateHeader header;
    INSTANCE_OR_ERROR(c);
    if (FMUstate == NULL || serializedState == NULL) {
        LOG_ERROR(inst, "fmi2SerializeFMUstate: NULL state or buffer");
        return fmi2Error;
    }
    if (size < sizeof header + M->data_size) {
        LOG_ERROR(inst, "fmi2SerializeFMUstate: buffer of %lu bytes is smaller than %lu",
                  (unsigned long)size, (unsigned long)(sizeof header + M->data_size));
        return fmi2Error;
    }
    header.magic = M->state_magic;
    header.version = M->state_version;
    header.size = (uint32_t)M->data_size;
    header.checksum = fnv1a((const unsigned char *)FMUstate, M->data_size);
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUstate, M->data_size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    StateHeader header;
    void *data;
    const char *bad;
    INSTANCE_OR_ERROR(c);
    if (serializedState == NULL || FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: NULL buffer or state");
        return fmi2Error;
    }
    if (size != sizeof header + M->data_size) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: %lu bytes, expected %lu", (unsigned long)size,
                  (unsigned long)(sizeof header + M->data_size));
        return fmi2Error;
    }
    memcpy(&header, serializedState, sizeof header);
    if (header.magic != M->state_magic || header.version != M->state_version ||
        header.size != M->data_size) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: not a %s state of version %u", M->name,
                  (unsigned)M->state_version);
        return fmi2Error;
    }
    data = malloc(M->data_size);
    if (data == NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(data, serializedState + sizeof header, M->data_size);
    if (fnv1a((const unsigned char *)data, M->data_size) != header.checksum) {
        free(data);
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: checksum mismatch (corrupted state)");
        return fmi2Error;
    }
    bad = invalid_state(data);
    if (bad != NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: invalid value of %s in the state", bad);
        free(data);
        return fmi2Error;
    }
    if (*FMUstate == NULL) {
        *FMUstate = data;
    } else { /* the host hands back a state this FMU allocated: reuse it */
        memcpy(*FMUstate, data, M->data_size);
        free(data);
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    INSTANCE_OR_ERROR(c);
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    LOG_ERROR(inst, "fmi2GetDirectionalDerivative: not provided");
    return fmi2Error;
}

/* ------------------------------------------------------------------------- FMI: co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2SetRealInputDerivatives: inputs are held constant (not interpolated)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    INSTANCE_OR_ERROR(c);
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2GetRealOutputDerivatives: not provided");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorCommunicationPoint) {
    PlantHeader *h;
    double t0, step;
    char message[512];
    size_t i;
    INSTANCE_OR_ERROR(c);
    (void)noSetFMUStatePriorCommunicationPoint;
    h = head(inst);
    t0 = currentCommunicationPoint;
    step = communicationStepSize;
    if (h->mode != PLANT_STEP) {
        LOG_ERROR(inst, "fmi2DoStep: the FMU is not initialized (call fmi2ExitInitializationMode)");
        return fmi2Error;
    }
    if (!isfinite(t0) || !isfinite(step) || !(step > 0.0)) { /* FMI 2.0 4.2.2: h must be > 0.0 */
        LOG_ERROR(inst, "fmi2DoStep: invalid communication step [%.17g, +%.17g]", t0, step);
        return fmi2Error;
    }
    if (fabs(t0 - h->time) > 1e-9 * fmax(1.0, fabs(t0))) {
        LOG_ERROR(inst, "fmi2DoStep: currentCommunicationPoint = %.17g does not match the FMU "
                        "time %.17g", t0, h->time);
        return fmi2Error;
    }
    for (i = 0; i < M->n_reals; i++) {
        double u = *real_ptr(inst->data, i);
        if (M->reals[i].causality == PLANT_INPUT && !isfinite(u)) {
            LOG_ERROR(inst, "fmi2DoStep: input %s = %.17g is not finite at t = %.17g",
                      M->reals[i].name, u, t0);
            return fmi2Error;
        }
    }
    if (M->do_step(inst->data, t0, step, message, sizeof message)) {
        LOG_ERROR(inst, "fmi2DoStep: %s", message);
        return fmi2Error;
    }
    h->time = t0 + step;
    M->sample(inst->data);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    INSTANCE_OR_ERROR(c);
    LOG_ERROR(inst, "fmi2CancelStep: fmi2DoStep is synchronous; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    if (value == NULL) return fmi2Error;
    if (s == fmi2DoStepStatus) {
        *value = fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE_OR_ERROR(c);
    if (value == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = head(inst)->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    if (value == NULL) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    INSTANCE_OR_ERROR(c);
    (void)inst;
    (void)s;
    (void)value;
    return fmi2Discard;
}
