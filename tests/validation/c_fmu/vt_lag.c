/* Test FMU of the validator: a first-order lag, tau * y' = u - y, as a C co-simulation FMU.
 *
 * The sound build (no VT_* macro) follows the FMI 2.0 co-simulation state machine: every entry
 * point checks its instance and state, refuses calls out of sequence and invalid arguments with
 * fmi2Error and a logged message, and keeps all its state in the instance. Each VT_* macro adds
 * ONE defect (or one sound-but-unusual behaviour) that the validator must report; see
 * c_test_fmus.py for the list. The step is integrated exactly: y += (u - y) (1 - exp(-h / tau)).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef VT_GUID
#error "compile with -DVT_GUID=\"{...}\""
#endif

#define VR_U 0
#define VR_TAU 1
#define VR_Y 2

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED } Phase;

typedef struct {
    double time, u, tau, y;
    double last_h; /* the size of the last step taken (0 before the first) */
    int terminated; /* the slave asked to end the run (fmi2Discard + fmi2Terminated) */
    Phase phase;
} Values;

typedef struct {
    Values v;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
#ifdef VT_LEAKS /* defect: a scratch buffer that fmi2FreeInstance forgets */
    unsigned char *scratch;
#endif
} Instance;

#ifdef VT_START_MISMATCH /* defect: the instance starts from tau = 0.2, the XML says 0.1 */
#define TAU_START 0.2
#else
#define TAU_START 0.1
#endif

/* the values of a new instance (fmi2Instantiate) and of a reset one (fmi2Reset) */
static void start_values(Values *v) {
    memset(v, 0, sizeof *v);
    v->u = 1.0;
    v->tau = TAU_START;
    v->phase = INSTANTIATED;
}

#ifdef VT_GLOBALS /* defect: the end state survives in the library, the next instance starts there */
static double carried_y = 0.0;
#endif
#ifdef VT_EXIT_CRASH /* defect: the library aborts when it is unloaded or the process exits */
static int instantiated_once = 0;
__attribute__((destructor)) static void crash_at_unload(void) {
    if (instantiated_once) abort();
}
#endif

static void log_message(const Instance *inst, fmi2Status status, const char *format, ...) {
    char text[512];
    char escaped[1024];
    size_t i, j = 0;
    va_list args;
    if (inst == NULL || inst->logger == NULL) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    for (i = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) { /* the logger formats again */
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->logger(inst->env, inst->name, status, status == fmi2OK ? "logAll" : "logStatusError",
                 escaped);
}

/* fmi2Error unless the instance is in one of the phases of `allowed` (a bit mask) */
#define ALLOWED(p) (1u << (p))
static int refuse(const Instance *inst, const char *function, unsigned allowed) {
    static const char *names[] = {"instantiated", "initialization mode", "stepping", "terminated"};
    if (allowed & ALLOWED(inst->v.phase)) return 0;
    log_message(inst, fmi2Error, "%s is not allowed when the instance is %s", function,
                names[inst->v.phase]);
    return 1;
}
#define CHECK(c, function, allowed)                                                  \
    Instance *inst = (Instance *)(c);                                               \
    if (inst == NULL) return fmi2Error;                                             \
    if (refuse(inst, function, allowed)) return fmi2Error
#define ANY (ALLOWED(INSTANTIATED) | ALLOWED(INITIALIZATION) | ALLOWED(STEPPING) | ALLOWED(TERMINATED))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean logging) {
    Instance probe;
    Instance *inst;
    memset(&probe, 0, sizeof probe);
    probe.name = (char *)name;
    (void)resources;
    (void)visible;
    (void)logging;
    if (functions == NULL || name == NULL) return NULL;
    probe.logger = functions->logger;
    probe.env = functions->componentEnvironment;
    if (type != fmi2CoSimulation) {
        log_message(&probe, fmi2Error, "only co-simulation is supported");
        return NULL;
    }
    if (guid == NULL || strcmp(guid, VT_GUID) != 0) {
        log_message(&probe, fmi2Error, "GUID %s does not match the GUID %s of this binary",
                    guid ? guid : "(null)", VT_GUID);
        return NULL;
    }
    inst = calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->name = malloc(strlen(name) + 1);
    if (inst->name == NULL) {
        free(inst);
        return NULL;
    }
    strcpy(inst->name, name);
    inst->logger = functions->logger;
    inst->env = functions->componentEnvironment;
    start_values(&inst->v);
#ifdef VT_EXIT_CRASH
    instantiated_once = 1;
#endif
#ifdef VT_LEAKS
    inst->scratch = malloc(1u << 20);
    if (inst->scratch != NULL) memset(inst->scratch, 1, 1u << 20); /* resident: touched */
#endif
#ifdef VT_INFO_CATEGORY /* defect: an information message with this (NULL or undeclared) category */
    if (inst->logger != NULL) inst->logger(inst->env, inst->name, fmi2OK, VT_INFO_CATEGORY, "instantiated");
#endif
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    free(inst->name);
    free(inst); /* with VT_LEAKS, inst->scratch is lost */
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)on;
    (void)n;
    (void)cat;
    return c == NULL ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    CHECK(c, "fmi2SetupExperiment", ALLOWED(INSTANTIATED));
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stop;
    inst->v.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c, "fmi2EnterInitializationMode", ALLOWED(INSTANTIATED));
    inst->v.phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c, "fmi2ExitInitializationMode", ALLOWED(INITIALIZATION));
#if defined(VT_GLOBALS)
    inst->v.y = carried_y;
#elif defined(VT_EXACT_OUTPUT_CHANGES) /* defect: y is declared initial="exact" start="0" */
    inst->v.y = 0.5 * inst->v.u;
#else
    inst->v.y = 0.0;
#endif
    inst->v.phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c, "fmi2Terminate", ALLOWED(STEPPING));
#ifdef VT_GLOBALS
    carried_y = inst->v.y;
#endif
    inst->v.phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c, "fmi2Reset", ANY);
    start_values(&inst->v);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    size_t i;
    CHECK(c, "fmi2GetReal", ANY);
    if (n > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_U: value[i] = inst->v.u; break;
        case VR_TAU: value[i] = inst->v.tau; break;
#ifdef VT_FEEDTHROUGH
        case VR_Y: value[i] = inst->v.u; break;
#else
        case VR_Y: value[i] = inst->v.y; break;
#endif
        default: log_message(inst, fmi2Error, "no Real with value reference %u", vr[i]); return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    size_t i;
    CHECK(c, "fmi2SetReal", ALLOWED(INSTANTIATED) | ALLOWED(INITIALIZATION) | ALLOWED(STEPPING));
    if (n > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < n; i++) {
#ifndef VT_PASS_NAN
        if (!isfinite(value[i])) {
            log_message(inst, fmi2Error, "value reference %u: %g is not finite", vr[i], value[i]);
            return fmi2Error;
        }
#endif
        switch (vr[i]) {
        case VR_U: inst->v.u = value[i]; break;
        case VR_TAU:
#ifndef VT_FIXED_APPLIED
            if (inst->v.phase == STEPPING) {
                log_message(inst, fmi2Error, "tau is a fixed parameter: it cannot change after initialization");
                return fmi2Error;
            }
#endif
            if (!(value[i] > 0.0)) {
                log_message(inst, fmi2Error, "tau = %g: must be positive", value[i]);
                return fmi2Error;
            }
#ifndef VT_PARAMETER_IGNORED /* defect: accepted with fmi2OK, never applied */
            inst->v.tau = value[i];
#endif
            break;
        default: log_message(inst, fmi2Error, "no settable Real with value reference %u", vr[i]); return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    double end;
    int discarded = 0;
    unsigned allowed = ALLOWED(STEPPING); /* the defects below widen it */
    Instance *inst = (Instance *)c;
    (void)noSetPrior;
    if (inst == NULL) return fmi2Error;
#ifdef VT_CRASH_BEFORE_INIT /* defect: dereferences the missing set-up of the run */
    if (inst->v.phase == INSTANTIATED) {
        volatile int *nothing = NULL;
        *nothing = 1;
    }
#endif
#if defined(VT_STEP_BEFORE_INIT)
    allowed |= ALLOWED(INSTANTIATED);
#endif
#if defined(VT_STEP_AFTER_TERMINATE)
    allowed |= ALLOWED(TERMINATED);
#endif
    if (refuse(inst, "fmi2DoStep", allowed)) return fmi2Error;
#ifndef VT_ANY_STEP_SIZE
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        log_message(inst, fmi2Error, "fmi2DoStep(t=%g, h=%g): h must be positive and finite", t, h);
        return fmi2Error;
    }
#endif
    if (inst->v.terminated) {
        log_message(inst, fmi2Error, "the slave has terminated the run at t=%g", inst->v.time);
        return fmi2Error;
    }
#ifdef VT_DISCARD_NEW_SIZE /* defect: claims variable step sizes, takes none but the first */
    if (inst->v.last_h > 0.0 && h != inst->v.last_h) return fmi2Discard;
#endif
    inst->v.last_h = h;
    end = t + h;
#if defined(VT_TERMINATES) || defined(VT_DISCARDS)
    /* sound: the step is computed only up to t = 0.305 s (FMI 2.0 section 4.2.2); with
       VT_TERMINATES the slave also asks to end the run (fmi2Terminated, section 4.2.3) */
    if (end > 0.305) {
        h = 0.305 - t;
        end = 0.305;
        discarded = 1;
#ifdef VT_TERMINATES
        inst->v.terminated = 1;
#endif
    }
#endif
    inst->v.y += (inst->v.u - inst->v.y) * (1.0 - exp(-h / inst->v.tau));
    inst->v.time = end;
#ifdef VT_FIXED_DRIFTS /* defect: the fixed parameter tau changes in every step */
    inst->v.tau *= 1.001;
#endif
    return discarded ? fmi2Discard : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(c, "fmi2CancelStep", 0u);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK(c, "fmi2GetStatus", ANY);
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c, "fmi2GetRealStatus", ANY);
    if (s != fmi2LastSuccessfulTime || value == NULL) return fmi2Discard;
    *value = inst->v.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK(c, "fmi2GetIntegerStatus", ANY);
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c, "fmi2GetBooleanStatus", ANY);
    if (s != fmi2Terminated || value == NULL) return fmi2Discard;
    *value = inst->v.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    CHECK(c, "fmi2GetStringStatus", ANY);
    (void)s;
    (void)value;
    return fmi2Discard;
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Values *copy;
    CHECK(c, "fmi2GetFMUstate", ANY);
    if (state == NULL) return fmi2Error;
    copy = *state != NULL ? (Values *)*state : malloc(sizeof *copy);
    if (copy == NULL) return fmi2Error;
    *copy = inst->v;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    CHECK(c, "fmi2SetFMUstate", ANY);
    if (state == NULL) return fmi2Error;
    inst->v = *(const Values *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    CHECK(c, "fmi2FreeFMUstate", ANY);
    if (state == NULL) return fmi2Error;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

#ifndef VT_NO_SERIALIZE /* defect: claims canSerializeFMUstate but exports none of these */
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    CHECK(c, "fmi2SerializedFMUstateSize", ANY);
    if (state == NULL || size == NULL) return fmi2Error;
    *size = sizeof(Values);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    CHECK(c, "fmi2SerializeFMUstate", ANY);
    if (state == NULL || bytes == NULL || size != sizeof(Values)) return fmi2Error;
    memcpy(bytes, state, sizeof(Values));
#ifdef VT_SERIALIZE_OVERRUN /* defect: a terminating zero one byte past the announced size */
    bytes[size] = 0;
#endif
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    Values *copy;
    CHECK(c, "fmi2DeSerializeFMUstate", ANY);
    if (bytes == NULL || state == NULL || size != sizeof(Values)) {
        log_message(inst, fmi2Error, "a serialized state has %u bytes", (unsigned)sizeof(Values));
        return fmi2Error;
    }
    copy = malloc(sizeof *copy);
    if (copy == NULL) return fmi2Error;
    memcpy(copy, bytes, sizeof *copy);
    *state = copy;
    return fmi2OK;
}
#endif

/* ------------------------------------------------------------------ not supported */

#define UNSUPPORTED(c, function)                                              \
    do {                                                                      \
        CHECK(c, function, ANY);                                              \
        log_message(inst, fmi2Error, "%s is not supported", function);      \
        return fmi2Error;                                                     \
    } while (0)

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2GetInteger");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2GetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2GetString");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2SetInteger");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2SetBoolean");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr;
    (void)v;
    if (n == 0) return c == NULL ? fmi2Error : fmi2OK;
    UNSUPPORTED(c, "fmi2SetString");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)dv;
    (void)dz;
    UNSUPPORTED(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    UNSUPPORTED(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    UNSUPPORTED(c, "fmi2GetRealOutputDerivatives");
}
