/*
 * fmi2_plumbing.c — the FMI 2.0 co-simulation functions of NeuroControllerNative.fmu.
 *
 * Written once, independent of the control maths (see native_fmu.h): every entry point checks
 * its instance, its phase and its arguments; bad input returns fmi2Error with a message
 * through the FMI logger and changes nothing; the host never crashes on our account.
 *
 * FMU state: a snapshot is its own serialisation. Layout (all integers little-endian, doubles
 * as their IEEE-754 bits, little-endian):
 *   "NFMUSTAT"  u32 format version  u32 n  u32 n_constraints  u32 variable count
 *   u64 FNV-1a hash of the GUID  u32 phase  u32 message length L  L bytes message
 *   f64 time  f64 × variable count (every value, by value reference)
 *   u64 K  f64 × K (the model's internal state)  u64 FNV-1a hash of every byte before it.
 * Restoring checks every field, the sizes, the hash and the values' types; a blob of another
 * FMU build, another version or with any flipped byte is refused with fmi2Error.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "native_fmu.h"
#include "native_variables.h"

#define INSTANCE_MAGIC 0x4e464d55u /* "NFMU" */
#define STATE_MAGIC "NFMUSTAT"
#define STATE_VERSION 1u
#define MESSAGE_SIZE 1024
#define MAX_MODEL_STATE ((uint64_t)1 << 28)

enum { CATEGORY_ERROR = 1, CATEGORY_WARNING = 2, CATEGORY_EVENTS = 4 };

typedef struct {
    unsigned magic;
    fmi2CallbackFunctions functions;
    char *name;
    int logging_on;
    unsigned categories;
    Phase phase;
    double time;
    char message[MESSAGE_SIZE]; /* why the instance is in PHASE_ERROR */
    NativeModel *model;
    double values[NV_COUNT];
} Instance;

typedef struct {
    size_t size;
    unsigned char bytes[];
} Snapshot;

#define ANY_PHASE                                                                                 \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_STEP_COMPLETE | PHASE_TERMINATED |          \
     PHASE_ERROR)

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

static void log_text(Instance *inst, fmi2Status status, const char *category, const char *text) {
    if (inst == NULL || inst->functions.logger == NULL) return;
    unsigned bit = status >= fmi2Error ? CATEGORY_ERROR
                   : status == fmi2Warning ? CATEGORY_WARNING
                                           : CATEGORY_EVENTS;
    /* errors and warnings always reach the host; events only when it asked for them */
    if (bit == CATEGORY_EVENTS && !(inst->logging_on && (inst->categories & bit))) return;
    /* The host receives the text as its printf format (hosts written with ctypes cannot read
     * variadic arguments), so a '%' must not reach it: like the pythonfmu twin, each becomes
     * the look-alike U+FF05 (three bytes in UTF-8). */
    char safe[3 * (MESSAGE_SIZE + 256) + 1];
    size_t out = 0;
    for (const char *p = text; *p != '\0' && out + 4 < sizeof safe; p++) {
        if (*p == '%') {
            memcpy(safe + out, "\xef\xbc\x85", 3);
            out += 3;
        } else {
            safe[out++] = *p;
        }
    }
    safe[out] = '\0';
    inst->functions.logger(inst->functions.componentEnvironment, inst->name, status, category,
                           safe);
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

static void set_start_values(Instance *inst) {
    for (size_t vr = 0; vr < NV_COUNT; vr++) inst->values[vr] = NV_TABLE[vr].start;
    inst->time = 0.0;
    inst->message[0] = '\0';
}

static void instantiate_error(const fmi2CallbackFunctions *f, fmi2String name, const char *text) {
    char line[512]; /* our own constant texts: no '%' in them */
    snprintf(line, sizeof line, "fmi2Instantiate: %s", text);
    if (f != NULL && f->logger != NULL)
        f->logger(f->componentEnvironment, name != NULL ? name : "?", fmi2Error,
                  "logStatusError", line);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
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
        instantiate_error(functions, instanceName,
                          "NeuroControllerNative is a co-simulation FMU (fmuType must be "
                          "fmi2CoSimulation)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, NV_GUID) != 0) {
        instantiate_error(functions, instanceName,
                          "GUID does not match this FMU's modelDescription.xml (" NV_GUID ")");
        return NULL;
    }
    Instance *inst = functions->allocateMemory(1, sizeof(Instance));
    size_t length = strlen(instanceName) + 1;
    char *name = functions->allocateMemory(length, 1);
    NativeModel *model = native_model_create(functions);
    if (inst == NULL || name == NULL || model == NULL) {
        if (model != NULL) native_model_destroy(model);
        if (name != NULL) functions->freeMemory(name);
        if (inst != NULL) functions->freeMemory(inst);
        instantiate_error(functions, instanceName, "out of memory");
        return NULL;
    }
    memcpy(name, instanceName, length);
    inst->magic = INSTANCE_MAGIC;
    inst->functions = *functions;
    inst->name = name;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->categories = CATEGORY_ERROR | CATEGORY_WARNING | CATEGORY_EVENTS;
    inst->phase = PHASE_INSTANTIATED;
    inst->model = model;
    set_start_values(inst);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = enter(c, "fmi2FreeInstance", ANY_PHASE);
    if (inst == NULL) return;
    fmi2CallbackFreeMemory release = inst->functions.freeMemory;
    native_model_destroy(inst->model);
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
        LOG_ERROR(inst, "fmi2SetupExperiment: invalid times (start %g, stop %g)", startTime,
                  stopTime);
        return fmi2Error;
    }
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
    NativeLog log = {model_log, inst};
    char message[MESSAGE_SIZE];
    if (native_model_initialize(inst->model, inst->values, &log, message, sizeof message) != 0) {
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
    native_model_clear(inst->model);
    set_start_values(inst);
    inst->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ---- variable access ---------------------------------------------------------------------- */

#define GET_PHASES ANY_PHASE
#define SET_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_STEP_COMPLETE)

static const char *type_name(NativeType type) {
    return type == NV_REAL ? "Real" : type == NV_INTEGER ? "Integer" : "Boolean";
}

/* 1 when the nvr references are variables of `type` (logged otherwise) */
static int check_references(Instance *inst, const char *function, const fmi2ValueReference vr[],
                            size_t nvr, const void *values, NativeType type) {
    if (nvr == 0) return 1;
    if (vr == NULL || values == NULL) {
        LOG_ERROR(inst, "%s: vr or value is NULL", function);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] >= NV_COUNT || NV_TABLE[vr[i]].type != type) {
            LOG_ERROR(inst, "%s: value reference %u is not a %s variable", function,
                      (unsigned)vr[i], type_name(type));
            return 0;
        }
    return 1;
}

/* 1 when every reference may be set now (logged otherwise); nothing is set on failure */
static int check_settable(Instance *inst, const char *function, const fmi2ValueReference vr[],
                          size_t nvr) {
    for (size_t i = 0; i < nvr; i++) {
        const NativeVariable *v = &NV_TABLE[vr[i]];
        if (v->causality == NV_INPUT) continue;
        if (v->causality == NV_PARAMETER) {
            if (inst->phase & (PHASE_INSTANTIATED | PHASE_INITIALIZATION)) continue;
            LOG_ERROR(inst, "%s: parameter %s is fixed; it can only be set before "
                            "exitInitializationMode (nothing set)", function, v->name);
            return 0;
        }
        LOG_ERROR(inst, "%s: %s is not an input or parameter (nothing set)", function, v->name);
        return 0;
    }
    return 1;
}

/* The instance when `function` may now get (set = 0) or set (set = 1) the nvr references as
 * `type`; NULL (logged) otherwise */
static Instance *enter_access(fmi2Component c, const char *function, const fmi2ValueReference vr[],
                              size_t nvr, const void *values, NativeType type, int set) {
    Instance *inst = enter(c, function, set ? SET_PHASES : GET_PHASES);
    if (inst == NULL || !check_references(inst, function, vr, nvr, values, type) ||
        (set && !check_settable(inst, function, vr, nvr)))
        return NULL;
    return inst;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *inst = enter_access(c, "fmi2GetReal", vr, nvr, value, NV_REAL, 0);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = inst->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *inst = enter_access(c, "fmi2GetInteger", vr, nvr, value, NV_INTEGER, 0);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = (fmi2Integer)inst->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *inst = enter_access(c, "fmi2GetBoolean", vr, nvr, value, NV_BOOLEAN, 0);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = inst->values[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    Instance *inst = enter(c, "fmi2GetString", GET_PHASES);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2GetString: the FMU has no String variables");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *inst = enter_access(c, "fmi2SetReal", vr, nvr, value, NV_REAL, 1);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) inst->values[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *inst = enter_access(c, "fmi2SetInteger", vr, nvr, value, NV_INTEGER, 1);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) inst->values[vr[i]] = (double)value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    Instance *inst = enter_access(c, "fmi2SetBoolean", vr, nvr, value, NV_BOOLEAN, 1);
    if (inst == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) inst->values[vr[i]] = value[i] ? 1.0 : 0.0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    Instance *inst = enter(c, "fmi2SetString", SET_PHASES);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2SetString: the FMU has no String variables");
    return fmi2Error;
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

/* Serialise inst (with model_state, count doubles) into w. */
static void write_state(Instance *inst, Writer *w, const double *model_state, size_t count) {
    size_t length = strlen(inst->message);
    for (int i = 0; i < 8; i++) put_u64(w, (unsigned char)STATE_MAGIC[i], 1);
    put_u64(w, STATE_VERSION, 4);
    put_u64(w, NV_N, 4);
    put_u64(w, NV_M, 4);
    put_u64(w, NV_COUNT, 4);
    put_u64(w, fnv1a((const unsigned char *)NV_GUID, strlen(NV_GUID)), 8);
    put_u64(w, (uint64_t)inst->phase, 4);
    put_u64(w, length, 4);
    for (size_t i = 0; i < length; i++) put_u64(w, (unsigned char)inst->message[i], 1);
    put_f64(w, inst->time);
    for (size_t vr = 0; vr < NV_COUNT; vr++) put_f64(w, inst->values[vr]);
    put_u64(w, count, 8);
    for (size_t i = 0; i < count; i++) put_f64(w, model_state[i]);
    if (w->bytes != NULL) put_u64(w, fnv1a(w->bytes, w->size), 8);
    else w->size += 8;
}

static Snapshot *take_snapshot(Instance *inst) {
    size_t capacity = native_model_state_count(inst->model), count = 0;
    double *model_state = NULL;
    if (capacity > 0) {
        model_state = inst->functions.allocateMemory(capacity, sizeof(double));
        if (model_state == NULL) return NULL;
        if (native_model_get_state(inst->model, model_state, capacity, &count) != 0) {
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

/* A decoded snapshot (views into its bytes are copied into these fields). */
typedef struct {
    Phase phase;
    char message[MESSAGE_SIZE];
    double time;
    double values[NV_COUNT];
    uint64_t model_count;
    size_t model_offset; /* byte offset of the model state in the blob */
} Decoded;

/* Why `bytes` is not a snapshot of this FMU (NULL when it is); fills d. */
static const char *decode(const unsigned char *bytes, size_t size, Decoded *d) {
    Reader r = {bytes, size, 0};
    uint64_t v;
    if (bytes == NULL) return "no data";
    if (size < 8 + 8 || memcmp(bytes, STATE_MAGIC, 8) != 0)
        return "not a NeuroControllerNative FMU state";
    Reader tail = {bytes, size, size - 8};
    get_u64(&tail, &v, 8);
    if (fnv1a(bytes, size - 8) != v) return "corrupted (checksum mismatch)";
    r.at = 8;
    r.size = size - 8;
    if (!get_u64(&r, &v, 4)) return "truncated";
    if (v != STATE_VERSION) return "unsupported format version (this FMU reads version 1)";
    uint64_t n, m, count, guid;
    if (!get_u64(&r, &n, 4) || !get_u64(&r, &m, 4) || !get_u64(&r, &count, 4) ||
        !get_u64(&r, &guid, 8))
        return "truncated";
    if (n != NV_N || m != NV_M || count != NV_COUNT)
        return "saved by an FMU built for other sizes (n, n_constraints)";
    if (guid != fnv1a((const unsigned char *)NV_GUID, strlen(NV_GUID)))
        return "saved by another build of the FMU (GUID differs)";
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
    for (size_t vr = 0; vr < NV_COUNT; vr++) {
        double x;
        if (!get_f64(&r, &x)) return "truncated";
        NativeType type = NV_TABLE[vr].type;
        if (type == NV_INTEGER && !(x == floor(x) && fabs(x) <= 2147483647.0))
            return "an Integer value is not an integer";
        if (type == NV_BOOLEAN && x != 0.0 && x != 1.0) return "a Boolean value is not 0 or 1";
        if (NV_TABLE[vr].causality == NV_CONSTANT && x != NV_TABLE[vr].start)
            return "a structural constant differs";
        d->values[vr] = x;
    }
    if (!get_u64(&r, &d->model_count, 8) || d->model_count > MAX_MODEL_STATE ||
        (r.size - r.at) != d->model_count * 8)
        return "invalid size of the model state";
    if (d->phase != PHASE_STEP_COMPLETE && d->phase != PHASE_TERMINATED && d->model_count != 0)
        return "model state present before initialisation";
    if (d->phase == PHASE_STEP_COMPLETE && d->model_count == 0) return "model state missing";
    d->model_offset = r.at;
    return NULL;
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
    Decoded *d = inst->functions.allocateMemory(1, sizeof(Decoded));
    if (d == NULL) {
        LOG_ERROR(inst, "fmi2SetFMUstate: out of memory");
        return fmi2Error;
    }
    fmi2Status status = fmi2OK;
    const char *why = decode(s->bytes, s->size, d);
    if (why != NULL) {
        LOG_ERROR(inst, "fmi2SetFMUstate: invalid FMU state (%s); state unchanged", why);
        status = fmi2Error;
    } else if (d->model_count > 0) {
        double *model_state = inst->functions.allocateMemory((size_t)d->model_count, sizeof(double));
        char message[MESSAGE_SIZE];
        Reader r = {s->bytes, s->size, d->model_offset};
        for (size_t i = 0; model_state != NULL && i < d->model_count; i++)
            get_f64(&r, &model_state[i]);
        if (model_state == NULL) {
            LOG_ERROR(inst, "fmi2SetFMUstate: out of memory");
            status = fmi2Error;
        } else if (native_model_restore(inst->model, d->values, model_state,
                                        (size_t)d->model_count, message, sizeof message) != 0) {
            LOG_ERROR(inst, "fmi2SetFMUstate: invalid FMU state (%s); state unchanged", message);
            status = fmi2Error;
        }
        if (model_state != NULL) inst->functions.freeMemory(model_state);
    } else {
        native_model_clear(inst->model);
    }
    if (status == fmi2OK) {
        memcpy(inst->values, d->values, sizeof inst->values);
        memcpy(inst->message, d->message, sizeof inst->message);
        inst->time = d->time;
        inst->phase = d->phase;
        log_status(inst, fmi2OK, "logEvents", "FMU state restored (t = %.17g)", inst->time);
    }
    inst->functions.freeMemory(d);
    return status;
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
    Decoded *d = inst->functions.allocateMemory(1, sizeof(Decoded));
    if (d == NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    const char *why = decode((const unsigned char *)serializedState, size, d);
    inst->functions.freeMemory(d);
    if (why != NULL) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: not a valid serialised state (%s)", why);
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
    Instance *inst = enter(c, "fmi2DoStep", PHASE_STEP_COMPLETE | PHASE_ERROR);
    if (inst == NULL) return fmi2Error;
    if (inst->phase == PHASE_ERROR) {
        LOG_ERROR(inst, "doStep rejected: %s", inst->message);
        return fmi2Error;
    }
    if (!(communicationStepSize > 0.0 && isfinite(communicationStepSize)) ||
        !isfinite(currentCommunicationPoint)) {
        LOG_ERROR(inst, "doStep rejected: communication step size %g at t = %g must be finite "
                        "and > 0", communicationStepSize, currentCommunicationPoint);
        return fmi2Error;
    }
    char message[MESSAGE_SIZE];
    if (native_model_step(inst->model, inst->values, communicationStepSize, message,
                          sizeof message) != 0) {
        LOG_ERROR(inst, "doStep at t = %.17g rejected: %s", currentCommunicationPoint, message);
        return fmi2Error;
    }
    inst->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = enter(c, "fmi2CancelStep", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    LOG_ERROR(inst, "fmi2CancelStep: doStep never runs asynchronously");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    Instance *inst = enter(c, "fmi2GetStatus", ANY_PHASE);
    return inst == NULL ? fmi2Error : fmi2Discard; /* doStep never returns fmi2Pending */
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

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s, (void)value;
    return enter(c, "fmi2GetBooleanStatus", ANY_PHASE) == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return enter(c, "fmi2GetStringStatus", ANY_PHASE) == NULL ? fmi2Error : fmi2Discard;
}
