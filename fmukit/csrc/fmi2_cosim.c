/*
 * fmi2_cosim.c — the FMI 2.0 co-simulation plumbing of every C FMU neurofmu builds, written
 * once against fmu_model.h and compiled with one model file and its generated table.
 *
 * Every entry point checks its instance, its phase and its arguments; bad input returns
 * fmi2Error with a message through the host's logger and changes nothing (fmi2SetReal and its
 * kin set all values or none); memory comes from the host's allocateMemory/freeMemory; the
 * host never crashes on our account.
 *
 * Logging: categories logStatusError, logStatusWarning, logEvents (and logAll to select them
 * all); errors and warnings always reach the host, events only when it asked. The host gets
 * the text as its printf format, so each '%' becomes the look-alike U+FF05 (hosts written with
 * ctypes print the format as it is and would show a doubled '%%').
 *
 * FMU state: a snapshot is its own serialisation. Layout (integers little-endian, doubles as
 * their IEEE-754 bits, little-endian):
 *   "NFMUSTAT"  u32 format version  u32 variable count  u64 FNV-1a hash of the state identity
 *   u32 phase  u32 message length L  L bytes message  f64 time
 *   f64 × variable count (every value, in table order)
 *   u64 K  f64 × K (the model's own state)  u64 FNV-1a hash of every byte before it.
 * Restoring checks every field, the sizes, the hashes, the types and the parameter rules; a
 * blob of another FMU build, another version or with any flipped byte is refused.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"

#define M (&FMU_MODEL)
#define INSTANCE_MAGIC 0x4e464d55u /* "NFMU" */
#define STATE_MAGIC "NFMUSTAT"
#define STATE_VERSION 2u
#define MESSAGE_SIZE 1024
#define MAX_MODEL_STATE ((uint64_t)1 << 28)

/* Phases of the FMI 2.0 co-simulation state machine (bit masks for the allowed-phase checks). */
typedef enum {
    PHASE_INSTANTIATED = 1 << 0,
    PHASE_INITIALIZATION = 1 << 1,
    PHASE_STEP_COMPLETE = 1 << 2,
    PHASE_TERMINATED = 1 << 3,
    PHASE_ERROR = 1 << 4 /* exitInitializationMode failed: only get, reset, free, state */
} Phase;

enum { CATEGORY_ERROR = 1, CATEGORY_WARNING = 2, CATEGORY_EVENTS = 4 };

typedef struct {
    unsigned magic;
    fmi2CallbackFunctions functions;
    char *name;
    int logging_on;
    unsigned categories;
    Phase phase;
    double start_time;
    double time;
    char message[MESSAGE_SIZE]; /* why the instance is in PHASE_ERROR */
    void *data;                 /* the model's data (FMU_MODEL.data_size bytes) */
    size_t *inputs;             /* table indices of the inputs (checked finite every step) */
    size_t n_inputs;
} Instance;

typedef struct {
    size_t size;
    unsigned char bytes[];
} Snapshot;

#define ANY_PHASE                                                                                 \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_STEP_COMPLETE | PHASE_TERMINATED |          \
     PHASE_ERROR)
#define BEFORE_INIT (PHASE_INSTANTIATED | PHASE_INITIALIZATION)

static double *value_at(void *data, size_t index) { return FMU_VALUE(data, M, index); }

/* ---- logging ------------------------------------------------------------------------------ */

static const char *phase_name(Phase phase) {
    switch (phase) {
    case PHASE_INSTANTIATED: return "instantiated";
    case PHASE_INITIALIZATION: return "initialization mode";
    case PHASE_STEP_COMPLETE: return "step mode";
    case PHASE_TERMINATED: return "terminated";
    case PHASE_ERROR: return "error (exitInitializationMode failed)";
    }
    return "unknown";
}

static const char *category_of(fmi2Status status) {
    return status >= fmi2Error ? "logStatusError"
           : status == fmi2Warning ? "logStatusWarning"
                                   : "logEvents";
}

/* text as a printf format that prints it: each '%' becomes U+FF05 (three bytes in UTF-8) */
static void format_safe(const char *text, char *safe, size_t size) {
    size_t out = 0;
    for (const char *p = text; *p != '\0' && out + 4 < size; p++) {
        if (*p == '%') {
            memcpy(safe + out, "\xef\xbc\x85", 3);
            out += 3;
        } else {
            safe[out++] = *p;
        }
    }
    safe[out] = '\0';
}

static void send_log(const fmi2CallbackFunctions *f, const char *name, fmi2Status status,
                     const char *category, const char *text) {
    char safe[3 * (MESSAGE_SIZE + 256) + 1];
    if (f == NULL || f->logger == NULL) return;
    format_safe(text, safe, sizeof safe);
    f->logger(f->componentEnvironment, name != NULL ? name : M->name, status,
              category != NULL ? category : category_of(status), safe);
}

static void log_text(Instance *inst, fmi2Status status, const char *category, const char *text) {
    if (inst == NULL) return;
    unsigned bit = status >= fmi2Error ? CATEGORY_ERROR
                   : status == fmi2Warning ? CATEGORY_WARNING
                                           : CATEGORY_EVENTS;
    /* errors and warnings always reach the host; events only when it asked for them */
    if (bit == CATEGORY_EVENTS && !(inst->logging_on && (inst->categories & bit))) return;
    send_log(&inst->functions, inst->name, status, category, text);
}

static void log_status(Instance *inst, fmi2Status status, const char *category, const char *format,
                       ...) {
    char text[MESSAGE_SIZE + 256];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log_text(inst, status, category, text);
}

#define LOG_ERROR(inst, ...) log_status((inst), fmi2Error, "logStatusError", __VA_ARGS__)

static void model_log(void *context, fmi2Status status, const char *category, const char *text) {
    log_text((Instance *)context, status, category, text);
}

/* The instance behind c when it is one of ours and `function` may be called in its phase. */
static Instance *enter(fmi2Component c, const char *function, unsigned allowed) {
    Instance *inst = (Instance *)c;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) return NULL;
    if (!(inst->phase & allowed)) {
        LOG_ERROR(inst, "%s: not allowed in phase %s", function, phase_name(inst->phase));
        return NULL;
    }
    return inst;
}

/* ---- the variable table ------------------------------------------------------------------- */

/* index of value reference vr in the table (sorted by vr), or -1 */
static long find(fmi2ValueReference vr) {
    size_t low = 0, high = M->n_variables;
    if (vr < M->n_variables && M->variables[vr].vr == vr) return (long)vr;
    while (low < high) {
        size_t mid = low + (high - low) / 2;
        if (M->variables[mid].vr == vr) return (long)mid;
        if (M->variables[mid].vr < vr) low = mid + 1;
        else high = mid;
    }
    return -1;
}

static const char *rule_violation(FmuRule rule, double value) {
    switch (rule) {
    case FMU_RULE_POSITIVE:
        return (isfinite(value) && value > 0.0) ? NULL : "must be finite and > 0";
    case FMU_RULE_NONNEGATIVE:
        return (isfinite(value) && value >= 0.0) ? NULL : "must be finite and >= 0";
    case FMU_RULE_FINITE:
        return isfinite(value) ? NULL : "must be finite";
    case FMU_RULE_NOT_NAN:
        return isnan(value) ? "must not be NaN" : NULL;
    case FMU_RULE_NONNEGATIVE_OR_INF:
        return (!isnan(value) && value >= 0.0) ? NULL : "must be >= 0 (0 or inf = no limit)";
    case FMU_RULE_ANY:
        break;
    }
    return NULL;
}

/* the first parameter of `data` outside its rule (index, reason), or -1 */
static long invalid_parameter(void *data, const char **reason) {
    for (size_t i = 0; i < M->n_variables; i++) {
        if (M->variables[i].causality != FMU_PARAMETER) continue;
        *reason = rule_violation(M->variables[i].rule, *value_at(data, i));
        if (*reason != NULL) return (long)i;
    }
    return -1;
}

/* the start values and time zero (the model's own allocations in its data stay) */
static void reset_values(Instance *inst) {
    for (size_t i = 0; i < M->n_variables; i++) *value_at(inst->data, i) = M->variables[i].start;
    inst->start_time = 0.0;
    inst->time = 0.0;
    inst->message[0] = '\0';
}

/* ---- inquiry, logging, life cycle --------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = enter(c, "fmi2SetDebugLogging", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (nCategories > 0 && categories == NULL) {
        LOG_ERROR(inst, "fmi2SetDebugLogging: categories is NULL");
        return fmi2Error;
    }
    unsigned selected = nCategories == 0 ? CATEGORY_ERROR | CATEGORY_WARNING | CATEGORY_EVENTS : 0;
    for (size_t i = 0; i < nCategories; i++) {
        const char *name = categories[i];
        if (name == NULL) {
            LOG_ERROR(inst, "fmi2SetDebugLogging: category %zu is NULL", i);
            return fmi2Error;
        }
        if (strcmp(name, "logStatusError") == 0) selected |= CATEGORY_ERROR;
        else if (strcmp(name, "logStatusWarning") == 0) selected |= CATEGORY_WARNING;
        else if (strcmp(name, "logEvents") == 0) selected |= CATEGORY_EVENTS;
        else if (strcmp(name, "logAll") == 0)
            selected |= CATEGORY_ERROR | CATEGORY_WARNING | CATEGORY_EVENTS;
        else {
            LOG_ERROR(inst, "fmi2SetDebugLogging: unknown log category '%s' (logStatusError, "
                            "logStatusWarning, logEvents, logAll)", name);
            return fmi2Error;
        }
    }
    inst->logging_on = loggingOn ? 1 : 0;
    inst->categories = selected;
    return fmi2OK;
}

static void instantiate_error(const fmi2CallbackFunctions *f, fmi2String name, const char *text) {
    char line[MESSAGE_SIZE];
    snprintf(line, sizeof line, "fmi2Instantiate: %s", text);
    send_log(f, name, fmi2Error, "logStatusError", line);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    char text[512];
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        instantiate_error(functions, instanceName, "allocateMemory and freeMemory are required");
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        instantiate_error(functions, instanceName, "instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        snprintf(text, sizeof text, "%s is a co-simulation FMU (fmuType must be "
                                    "fmi2CoSimulation)", M->name);
        instantiate_error(functions, instanceName, text);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, M->guid) != 0) {
        snprintf(text, sizeof text, "GUID %s does not match this FMU's modelDescription.xml (%s)",
                 fmuGUID != NULL ? fmuGUID : "(null)", M->guid);
        instantiate_error(functions, instanceName, text);
        return NULL;
    }
    size_t n_inputs = 0;
    for (size_t i = 0; i < M->n_variables; i++) n_inputs += M->variables[i].causality == FMU_INPUT;
    Instance *inst = functions->allocateMemory(1, sizeof(Instance));
    size_t length = strlen(instanceName) + 1;
    char *name = functions->allocateMemory(length, 1);
    void *data = functions->allocateMemory(1, M->data_size);
    size_t *inputs = functions->allocateMemory(n_inputs > 0 ? n_inputs : 1, sizeof(size_t));
    if (inst == NULL || name == NULL || data == NULL || inputs == NULL) {
        if (inputs != NULL) functions->freeMemory(inputs);
        if (data != NULL) functions->freeMemory(data);
        if (name != NULL) functions->freeMemory(name);
        if (inst != NULL) functions->freeMemory(inst);
        instantiate_error(functions, instanceName, "out of memory");
        return NULL;
    }
    memcpy(name, instanceName, length);
    memset(inst, 0, sizeof *inst);
    inst->functions = *functions;
    inst->name = name;
    inst->data = data;
    inst->inputs = inputs;
    for (size_t i = 0; i < M->n_variables; i++)
        if (M->variables[i].causality == FMU_INPUT) inputs[inst->n_inputs++] = i;
    memset(data, 0, M->data_size);
    reset_values(inst);
    if (M->create != NULL && M->create(data, functions) != 0) {
        functions->freeMemory(inputs);
        functions->freeMemory(data);
        functions->freeMemory(name);
        functions->freeMemory(inst);
        instantiate_error(functions, instanceName, "out of memory");
        return NULL;
    }
    inst->magic = INSTANCE_MAGIC;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->categories = CATEGORY_ERROR | CATEGORY_WARNING | CATEGORY_EVENTS;
    inst->phase = PHASE_INSTANTIATED;
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = enter(c, "fmi2FreeInstance", ANY_PHASE);
    if (inst == NULL) return;
    fmi2CallbackFreeMemory release = inst->functions.freeMemory;
    if (M->destroy != NULL) M->destroy(inst->data);
    release(inst->inputs);
    release(inst->data);
    release(inst->name);
    inst->magic = 0;
    release(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    Instance *inst = enter(c, "fmi2SetupExperiment", PHASE_INSTANTIATED);
    if (inst == NULL) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        LOG_ERROR(inst, "fmi2SetupExperiment: invalid times (start %.17g, stop %.17g)",
                  startTime, stopTime);
        return fmi2Error;
    }
    inst->start_time = startTime;
    inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = enter(c, "fmi2EnterInitializationMode", PHASE_INSTANTIATED);
    if (inst == NULL) return fmi2Error;
    inst->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = enter(c, "fmi2ExitInitializationMode", PHASE_INITIALIZATION);
    if (inst == NULL) return fmi2Error;
    FmuLog log = {model_log, inst};
    char message[MESSAGE_SIZE];
    const char *reason = NULL;
    long bad = invalid_parameter(inst->data, &reason);
    if (bad >= 0)
        snprintf(message, sizeof message, "parameter %s = %.17g is invalid: %s",
                 M->variables[bad].name, *value_at(inst->data, (size_t)bad), reason);
    if (bad >= 0 ||
        M->initialize(inst->data, inst->start_time, &log, message, sizeof message) != 0) {
        snprintf(inst->message, sizeof inst->message, "%s", message);
        inst->phase = PHASE_ERROR;
        LOG_ERROR(inst, "%s", inst->message);
        return fmi2Error;
    }
    inst->phase = PHASE_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = enter(c, "fmi2Terminate", PHASE_STEP_COMPLETE | PHASE_ERROR);
    if (inst == NULL) return fmi2Error;
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = enter(c, "fmi2Reset", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (M->clear != NULL) M->clear(inst->data);
    reset_values(inst);
    inst->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ---- variable access ---------------------------------------------------------------------- */

#define SET_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_STEP_COMPLETE)

static const char *type_name(FmuType type) {
    return type == FMU_REAL ? "Real" : type == FMU_INTEGER ? "Integer" : "Boolean";
}

/* 1 when the arrays of an nvr-element get or set are there (logged otherwise) */
static int arguments_ok(Instance *inst, const char *function, const fmi2ValueReference vr[],
                        size_t nvr, const void *values) {
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        LOG_ERROR(inst, "%s: vr or value is NULL", function);
        return 0;
    }
    return 1;
}

/* the table index of vr when it is a variable of `type`, else -1 (logged) */
static long lookup(Instance *inst, const char *function, fmi2ValueReference vr, FmuType type) {
    long k = find(vr);
    if (k < 0 || M->variables[k].type != type) {
        LOG_ERROR(inst, "%s: value reference %u is not a %s variable", function, (unsigned)vr,
                  type_name(type));
        return -1;
    }
    return k;
}

/* 1 when `value` may be given to variable k now (logged otherwise; nothing is set) */
static int settable(Instance *inst, const char *function, long k, double value) {
    const FmuVariable *v = &M->variables[k];
    const char *reason;
    if (v->causality == FMU_INPUT) return 1;
    if (v->causality != FMU_PARAMETER) {
        LOG_ERROR(inst, "%s: %s is %s and cannot be set (nothing set)", function, v->name,
                  v->causality == FMU_OUTPUT ? "an output" : "a constant");
        return 0;
    }
    if (!(inst->phase & BEFORE_INIT)) {
        LOG_ERROR(inst, "%s: parameter %s is fixed; it can only be set before "
                        "exitInitializationMode (nothing set)", function, v->name);
        return 0;
    }
    reason = rule_violation(v->rule, value);
    if (reason != NULL) {
        LOG_ERROR(inst, "%s: %s = %.17g is invalid: %s (nothing set)", function, v->name, value,
                  reason);
        return 0;
    }
    return 1;
}

/* outputs before initialization follow the parameters; in step mode the inputs */
static void refresh_outputs(Instance *inst) {
    if ((inst->phase & BEFORE_INIT) && M->preview != NULL) M->preview(inst->data, inst->start_time);
}

/* Set the nvr values (as doubles) of `type`, all or nothing. */
static fmi2Status set_values(fmi2Component c, const char *function, const fmi2ValueReference vr[],
                             size_t nvr, const void *values, FmuType type,
                             double (*value_of)(const void *, size_t)) {
    int inputs = 0;
    Instance *inst = enter(c, function, SET_PHASES);
    if (inst == NULL || !arguments_ok(inst, function, vr, nvr, values)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) { /* every value checked before any is set */
        long k = lookup(inst, function, vr[i], type);
        if (k < 0 || !settable(inst, function, k, value_of(values, i))) return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        long k = find(vr[i]);
        *value_at(inst->data, (size_t)k) = value_of(values, i);
        inputs |= M->variables[k].causality == FMU_INPUT;
    }
    if (inputs && inst->phase == PHASE_STEP_COMPLETE && M->inputs_changed != NULL)
        M->inputs_changed(inst->data, inst->time);
    return fmi2OK;
}

static double real_of(const void *values, size_t i) { return ((const fmi2Real *)values)[i]; }
static double integer_of(const void *values, size_t i) {
    return (double)((const fmi2Integer *)values)[i];
}
static double boolean_of(const void *values, size_t i) {
    return ((const fmi2Boolean *)values)[i] ? 1.0 : 0.0;
}

static void store_real(void *values, size_t i, double x) { ((fmi2Real *)values)[i] = x; }
static void store_integer(void *values, size_t i, double x) {
    ((fmi2Integer *)values)[i] = (fmi2Integer)x;
}
static void store_boolean(void *values, size_t i, double x) {
    ((fmi2Boolean *)values)[i] = x != 0.0 ? fmi2True : fmi2False;
}

/* Get the nvr values of `type` (outputs brought up to date first), one lookup each. */
static fmi2Status get_values(fmi2Component c, const char *function, const fmi2ValueReference vr[],
                             size_t nvr, void *values, FmuType type,
                             void (*store)(void *, size_t, double)) {
    Instance *inst = enter(c, function, ANY_PHASE);
    if (inst == NULL || !arguments_ok(inst, function, vr, nvr, values)) return fmi2Error;
    refresh_outputs(inst);
    for (size_t i = 0; i < nvr; i++) {
        long k = lookup(inst, function, vr[i], type);
        if (k < 0) return fmi2Error;
        store(values, i, *value_at(inst->data, (size_t)k));
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", vr, nvr, value, FMU_REAL, store_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", vr, nvr, value, FMU_INTEGER, store_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", vr, nvr, value, FMU_BOOLEAN, store_boolean);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", vr, nvr, value, FMU_REAL, real_of);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", vr, nvr, value, FMU_INTEGER, integer_of);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", vr, nvr, value, FMU_BOOLEAN, boolean_of);
}

/* no String variables: only an empty call succeeds */
static fmi2Status no_strings(fmi2Component c, const char *function, size_t nvr, unsigned phases) {
    Instance *inst = enter(c, function, phases);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "%s: %s has no String variables", function, M->name);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr, (void)value;
    return no_strings(c, "fmi2GetString", nvr, ANY_PHASE);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr, (void)value;
    return no_strings(c, "fmi2SetString", nvr, SET_PHASES);
}

/* ---- FMU state ---------------------------------------------------------------------------- */

static uint64_t fnv1a(const unsigned char *bytes, size_t size) {
    uint64_t hash = 0xcbf29ce484222325u;
    for (size_t i = 0; i < size; i++) {
        hash ^= bytes[i];
        hash *= 0x100000001b3u;
    }
    return hash;
}

typedef struct {
    unsigned char *bytes; /* NULL: only count */
    size_t size;
} Writer;

static void put_u64(Writer *w, uint64_t v, int width) {
    for (int i = 0; i < width; i++)
        if (w->bytes != NULL) w->bytes[w->size + i] = (unsigned char)(v >> (8 * i));
    w->size += (size_t)width;
}

static void put_f64(Writer *w, double d) {
    uint64_t bits;
    memcpy(&bits, &d, sizeof bits);
    put_u64(w, bits, 8);
}

static void write_state(Instance *inst, Writer *w, const double *model_state, size_t count) {
    size_t length = strlen(inst->message);
    for (int i = 0; i < 8; i++) put_u64(w, (unsigned char)STATE_MAGIC[i], 1);
    put_u64(w, STATE_VERSION, 4);
    put_u64(w, M->n_variables, 4);
    put_u64(w, fnv1a((const unsigned char *)M->state_identity, strlen(M->state_identity)), 8);
    put_u64(w, (uint64_t)inst->phase, 4);
    put_u64(w, length, 4);
    for (size_t i = 0; i < length; i++) put_u64(w, (unsigned char)inst->message[i], 1);
    put_f64(w, inst->time);
    for (size_t i = 0; i < M->n_variables; i++) put_f64(w, *value_at(inst->data, i));
    put_u64(w, count, 8);
    for (size_t i = 0; i < count; i++) put_f64(w, model_state[i]);
    if (w->bytes != NULL) put_u64(w, fnv1a(w->bytes, w->size), 8);
    else w->size += 8;
}

static Snapshot *take_snapshot(Instance *inst) {
    size_t capacity = M->state_count(inst->data), count = 0;
    double *model_state = NULL;
    if (capacity > 0) {
        model_state = inst->functions.allocateMemory(capacity, sizeof(double));
        if (model_state == NULL) return NULL;
        if (M->get_state(inst->data, model_state, capacity, &count) != 0) {
            inst->functions.freeMemory(model_state);
            return NULL;
        }
    }
    Writer counter = {NULL, 0};
    write_state(inst, &counter, model_state, count);
    Snapshot *s = inst->functions.allocateMemory(1, sizeof(Snapshot) + counter.size);
    if (s != NULL) {
        Writer w = {s->bytes, 0};
        write_state(inst, &w, model_state, count);
        s->size = w.size;
    }
    if (model_state != NULL) inst->functions.freeMemory(model_state);
    return s;
}

typedef struct {
    const unsigned char *bytes;
    size_t size, at;
} Reader;

static int get_u64(Reader *r, uint64_t *v, int width) {
    if (r->size - r->at < (size_t)width) return 0;
    uint64_t out = 0;
    for (int i = 0; i < width; i++) out |= (uint64_t)r->bytes[r->at + i] << (8 * i);
    r->at += (size_t)width;
    *v = out;
    return 1;
}

static int get_f64(Reader *r, double *d) {
    uint64_t bits;
    if (!get_u64(r, &bits, 8)) return 0;
    memcpy(d, &bits, sizeof bits);
    return 1;
}

/* A decoded snapshot: the variable values go into `proposal` (a copy of the model data). */
typedef struct {
    Phase phase;
    char reason[256]; /* why a value is refused */
    char message[MESSAGE_SIZE];
    double time;
    uint64_t model_count;
    size_t model_offset; /* byte offset of the model state in the blob */
} Decoded;

/* Why `bytes` is not a snapshot of this FMU (NULL when it is); fills d and the proposal. */
static const char *decode(const unsigned char *bytes, size_t size, Decoded *d, void *proposal) {
    Reader r = {bytes, size, 0};
    uint64_t v, count, guid;
    if (bytes == NULL) return "no data";
    if (size < 8 + 8 || memcmp(bytes, STATE_MAGIC, 8) != 0) return "not a neurofmu FMU state";
    Reader tail = {bytes, size, size - 8};
    get_u64(&tail, &v, 8);
    if (fnv1a(bytes, size - 8) != v) return "corrupted (checksum mismatch)";
    r.at = 8;
    r.size = size - 8;
    if (!get_u64(&r, &v, 4)) return "truncated";
    if (v != STATE_VERSION) return "unsupported format version (this FMU reads version 2)";
    if (!get_u64(&r, &count, 4) || !get_u64(&r, &guid, 8)) return "truncated";
    if (count != M->n_variables) return "saved by an FMU with other variables";
    if (guid != fnv1a((const unsigned char *)M->state_identity, strlen(M->state_identity)))
        return "saved by another FMU or another build of it (state identity differs)";
    if (!get_u64(&r, &v, 4)) return "truncated";
    if (v != PHASE_INSTANTIATED && v != PHASE_INITIALIZATION && v != PHASE_STEP_COMPLETE &&
        v != PHASE_TERMINATED && v != PHASE_ERROR)
        return "unknown phase";
    d->phase = (Phase)v;
    if (!get_u64(&r, &v, 4)) return "truncated";
    if (v >= MESSAGE_SIZE || r.size - r.at < v) return "invalid message length";
    memcpy(d->message, bytes + r.at, (size_t)v);
    d->message[v] = '\0';
    r.at += (size_t)v;
    if (!get_f64(&r, &d->time) || !isfinite(d->time)) return "invalid time";
    for (size_t i = 0; i < M->n_variables; i++) {
        const FmuVariable *var = &M->variables[i];
        double x;
        if (!get_f64(&r, &x)) return "truncated";
        if (var->type == FMU_INTEGER && !(x == floor(x) && fabs(x) <= 2147483647.0))
            return "an Integer value is not an integer";
        if (var->type == FMU_BOOLEAN && x != 0.0 && x != 1.0) return "a Boolean value is not 0 or 1";
        if (var->causality == FMU_CONSTANT && x != var->start) return "a constant differs";
        if (var->causality == FMU_PARAMETER && rule_violation(var->rule, x) != NULL) {
            snprintf(d->reason, sizeof d->reason, "parameter %s = %.17g is invalid: %s",
                     var->name, x, rule_violation(var->rule, x));
            return d->reason;
        }
        *value_at(proposal, i) = x;
    }
    if (!get_u64(&r, &d->model_count, 8) || d->model_count > MAX_MODEL_STATE ||
        (r.size - r.at) != d->model_count * 8)
        return "invalid size of the model state";
    d->model_offset = r.at;
    return NULL;
}

/* Decode a blob and, with `apply`, make it the instance's state: 0, or 1 with why not in
 * message (the instance unchanged). */
static int load(Instance *inst, const unsigned char *bytes, size_t size, int apply,
                char *message, size_t message_size) {
    const char *why = NULL;
    Decoded *d = inst->functions.allocateMemory(1, sizeof(Decoded));
    void *proposal = inst->functions.allocateMemory(1, M->data_size);
    double *model_state = NULL;
    if (d == NULL || proposal == NULL) why = "out of memory";
    if (why == NULL) {
        memcpy(proposal, inst->data, M->data_size);
        why = decode(bytes, size, d, proposal);
    }
    if (why == NULL && d->model_count > 0) {
        Reader r = {bytes, size, d->model_offset};
        model_state = inst->functions.allocateMemory((size_t)d->model_count, sizeof(double));
        if (model_state == NULL) why = "out of memory";
        for (size_t i = 0; model_state != NULL && i < d->model_count; i++)
            get_f64(&r, &model_state[i]);
    }
    int initialized = why == NULL && (d->phase == PHASE_STEP_COMPLETE ||
                                      d->phase == PHASE_TERMINATED);
    if (why == NULL && !initialized && d->model_count != 0)
        why = "model state present before initialisation";
    if (why == NULL && initialized && M->check_state != NULL &&
        M->check_state(proposal, model_state, (size_t)d->model_count, message, message_size))
        why = message;
    if (why == NULL && apply) {
        if (!initialized) {
            if (M->clear != NULL) M->clear(inst->data);
        } else if (M->restore(inst->data, proposal, d->time, model_state,
                              (size_t)d->model_count, message, message_size) != 0) {
            why = message;
        }
        if (why == NULL) {
            for (size_t i = 0; i < M->n_variables; i++)
                *value_at(inst->data, i) = *value_at(proposal, i);
            memcpy(inst->message, d->message, sizeof inst->message);
            inst->time = d->time;
            inst->phase = d->phase;
        }
    }
    if (model_state != NULL) inst->functions.freeMemory(model_state);
    if (proposal != NULL) inst->functions.freeMemory(proposal);
    if (why != NULL && why != message) snprintf(message, message_size, "%s", why);
    if (d != NULL) inst->functions.freeMemory(d);
    return why != NULL;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = enter(c, "fmi2GetFMUstate", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    Snapshot *s = take_snapshot(inst);
    if (s == NULL) {
        LOG_ERROR(inst, "fmi2GetFMUstate: the snapshot could not be taken (out of memory)");
        return fmi2Error;
    }
    if (*FMUstate != NULL) inst->functions.freeMemory(*FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = enter(c, "fmi2SetFMUstate", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2SetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    const Snapshot *s = FMUstate;
    char message[MESSAGE_SIZE];
    if (load(inst, s->bytes, s->size, 1, message, sizeof message) != 0) {
        LOG_ERROR(inst, "fmi2SetFMUstate: invalid FMU state (%s); state unchanged", message);
        return fmi2Error;
    }
    log_status(inst, fmi2OK, "logEvents", "FMU state restored (t = %.17g)", inst->time);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = enter(c, "fmi2FreeFMUstate", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2FreeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (*FMUstate != NULL) inst->functions.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = enter(c, "fmi2SerializedFMUstateSize", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (FMUstate == NULL || size == NULL) {
        LOG_ERROR(inst, "fmi2SerializedFMUstateSize: FMUstate or size is NULL");
        return fmi2Error;
    }
    *size = ((const Snapshot *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    Instance *inst = enter(c, "fmi2SerializeFMUstate", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    const Snapshot *s = FMUstate;
    if (s == NULL || serializedState == NULL || size < s->size) {
        LOG_ERROR(inst, "fmi2SerializeFMUstate: no state, no buffer or buffer too small (%zu < %zu)",
                  size, s == NULL ? (size_t)0 : s->size);
        return fmi2Error;
    }
    memcpy(serializedState, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = enter(c, "fmi2DeSerializeFMUstate", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
        return fmi2Error;
    }
    char message[MESSAGE_SIZE];
    if (load(inst, (const unsigned char *)serializedState, size, 0, message, sizeof message)) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: not a valid serialised state (%s)", message);
        return fmi2Error;
    }
    Snapshot *s = inst->functions.allocateMemory(1, sizeof(Snapshot) + size);
    if (s == NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    s->size = size;
    memcpy(s->bytes, serializedState, size);
    if (*FMUstate != NULL) inst->functions.freeMemory(*FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    Instance *inst = enter(c, "fmi2GetDirectionalDerivative", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    LOG_ERROR(inst, "fmi2GetDirectionalDerivative: not provided "
                    "(providesDirectionalDerivative=\"false\")");
    return fmi2Error;
}

/* ---- co-simulation ------------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    Instance *inst = enter(c, "fmi2SetRealInputDerivatives", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=\"false\")");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    Instance *inst = enter(c, "fmi2GetRealOutputDerivatives", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    double t0 = currentCommunicationPoint, h = communicationStepSize;
    Instance *inst = enter(c, "fmi2DoStep", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (inst->phase & (BEFORE_INIT | PHASE_TERMINATED)) {
        LOG_ERROR(inst, "fmi2DoStep: the FMU is %s", inst->phase == PHASE_TERMINATED
                            ? "terminated"
                            : "not initialized (call fmi2ExitInitializationMode first)");
        return fmi2Error;
    }
    if (inst->phase == PHASE_ERROR) {
        LOG_ERROR(inst, "fmi2DoStep: rejected: %s", inst->message);
        return fmi2Error;
    }
    if (!(h > 0.0 && isfinite(h)) || !isfinite(t0)) { /* FMI 2.0 4.2.2: h must be > 0.0 */
        LOG_ERROR(inst, "fmi2DoStep: invalid communication step [%.17g, +%.17g] (finite, h > 0)",
                  t0, h);
        return fmi2Error;
    }
    if (fabs(t0 - inst->time) > 1e-9 * fmax(1.0, fabs(t0))) {
        LOG_ERROR(inst, "fmi2DoStep: currentCommunicationPoint = %.17g does not match the FMU "
                        "time %.17g", t0, inst->time);
        return fmi2Error;
    }
    for (size_t j = 0; j < inst->n_inputs; j++) {
        size_t i = inst->inputs[j];
        double u = *value_at(inst->data, i);
        if (!isfinite(u)) {
            LOG_ERROR(inst, "fmi2DoStep: input %s is not finite (%.17g) at t = %.17g",
                      M->variables[i].name, u, t0);
            return fmi2Error;
        }
    }
    char message[MESSAGE_SIZE];
    if (M->step(inst->data, t0, h, message, sizeof message) != 0) {
        LOG_ERROR(inst, "fmi2DoStep: %s; the step from t0 = %.17g is rejected", message, t0);
        return fmi2Error;
    }
    inst->time = t0 + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = enter(c, "fmi2CancelStep", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    LOG_ERROR(inst, "fmi2CancelStep: fmi2DoStep never runs asynchronously");
    return fmi2Error;
}

/* fmi2DoStep never returns fmi2Pending, so there is no asynchronous status to report */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return enter(c, "fmi2GetStatus", ANY_PHASE) == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = enter(c, "fmi2GetRealStatus", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = inst->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return enter(c, "fmi2GetIntegerStatus", ANY_PHASE) == NULL ? fmi2Error : fmi2Discard;
}

/* the FMU never ends a simulation on its own: fmi2Terminated is false */
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = enter(c, "fmi2GetBooleanStatus", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return enter(c, "fmi2GetStringStatus", ANY_PHASE) == NULL ? fmi2Error : fmi2Discard;
}
