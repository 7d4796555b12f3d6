/* FMI 2.0 status shim of NeuroController.fmu (linux64).
 *
 * pythonfmu 0.7.0 cannot return fmi2Error from Python: a callback returning False from do_step
 * becomes fmi2Discard, every other callback's return value is ignored, and an exception becomes
 * fmi2Fatal (and destroys the instance). This library is the FMU's binary; it forwards every
 * fmi2 function to pythonfmu's library (bundled next to it as NEUROFMU_INNER_LIBRARY) and
 *
 *   - returns fmi2Error from a call during which the FMU logged a message with status
 *     fmi2Error (the facade logs exactly when it rejects a step, a parameter, a design or an
 *     FMU state), instead of pythonfmu's fmi2OK / fmi2Discard;
 *   - does the FMI logging itself: pythonfmu's logger is always fully enabled (so that errors
 *     are seen), and messages reach the host's logger only as the host asked
 *     (loggingOn of fmi2Instantiate, categories of fmi2SetDebugLogging).
 *
 *   - gives pythonfmu's library a Python interpreter when the host process has none (a C host
 *     such as fmusim): neurofmu_python_setup.c loads and starts the build's (or
 *     NEUROFMU_PYTHON's) libpython before that library is loaded, or fails fmi2Instantiate with
 *     a one-line reason through the FMI logger and on stderr;
 *
 *   - runs pythonfmu's own exit-time teardown (its exported finalizePythonInterpreter) from an
 *     atexit handler, before pythonfmu's C++ static destructors: pythonfmu 0.7.0 destroys its
 *     static std::shared_ptr<PyState> twice at process exit (the static destructor, then the
 *     finalizePythonInterpreter ELF destructor on the stale pointer), a write into freed heap
 *     memory that glibc later reports as "free(): corrupted unsorted chunks" or "corrupted
 *     double-linked list" (docs/fmu.md, "Heap corruption at exit").
 *
 * It contains no model logic. Built by fmu_controller/build.py with the system C compiler.
 */
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "neurofmu_python_setup.h"

#ifndef NEUROFMU_INNER_LIBRARY
#error "define NEUROFMU_INNER_LIBRARY (file name of pythonfmu's library in binaries/linux64)"
#endif

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------------ the inner library */

typedef struct { /* pythonfmu's entry points, with the types of fmi2FunctionTypes.h */
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} Inner;

static Inner inner;
static int inner_loaded = 0;
static void (*inner_finalize)(void) = NULL; /* pythonfmu's finalizePythonInterpreter */
static int exit_guard = 0;                  /* 1: finalize_inner_at_exit is registered */
static char inner_error[8192] = "";
static pthread_once_t inner_once = PTHREAD_ONCE_INIT;

#define BIND(name)                                                                     \
    do {                                                                               \
        *(void **)(&inner.name) = dlsym(handle, "fmi2" #name);                         \
        if (!inner.name) {                                                             \
            snprintf(inner_error, sizeof inner_error, "missing fmi2%s in %s", #name, path); \
            return;                                                                    \
        }                                                                              \
    } while (0)

/* pythonfmu 0.7.0 keeps its interpreter state in a namespace-scope
 * std::shared_ptr<PyState> pyState and also exports finalizePythonInterpreter (pyState = nullptr),
 * listed as an ELF destructor. On dlclose the ELF destructor runs first and the static
 * destructor then finds an empty pointer. At process exit the order is reversed: exit() runs the
 * C++ static destructors (registered with __cxa_atexit when the library was loaded), which free
 * the shared_ptr's control block but leave the pointer in place, and only then does _dl_fini
 * call finalizePythonInterpreter, which decrements the use count inside the freed block (and,
 * if the stale count reads 1, calls the destructor a second time). glibc keeps the freed block's
 * list links there, so the process aborts at exit whenever later exit-time frees walk that list
 * (valgrind: "Invalid read of size 4 at finalizePythonInterpreter ... inside a block of size 128
 * free'd ... by __run_exit_handlers"). The library is never unloaded in practice (its C++
 * unique symbols make it non-deletable, and this shim never dlcloses it), so every process that
 * loaded it takes the exit path.
 *
 * Fix: an atexit handler registered after the library was loaded runs before its static
 * destructors (exit handlers run last-registered first) and calls finalizePythonInterpreter
 * itself, the intended single teardown (it joins pythonfmu's interpreter thread and, in a host
 * where pythonfmu started Python, finalizes it). The static destructor and the ELF destructor
 * then both find an empty pointer. The shim pins itself (RTLD_NODELETE) so that the handler runs
 * at process exit only, never when a host such as fmpy dlcloses the shim after fmi2FreeInstance
 * (pythonfmu would otherwise tear down its state while it stays loaded). */
static void finalize_inner_at_exit(void) {
    if (inner_finalize) inner_finalize();
}

static void guard_exit(void *handle, const char *self) {
    *(void **)(&inner_finalize) = dlsym(handle, "finalizePythonInterpreter");
    if (!inner_finalize) return; /* another pythonfmu build: nothing to guard */
    if (!dlopen(self, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE)) return;
    if (atexit(finalize_inner_at_exit) == 0) exit_guard = 1;
}

/* Whether the exit guard is active (for the tests; not an FMI function). */
EXPORT int neurofmu_shim_exit_guard(void) { return exit_guard; }

static void load_inner(void) {
    Dl_info info;
    char path[4096];
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
        snprintf(inner_error, sizeof inner_error, "cannot locate the FMU binary (dladdr)");
        return;
    }
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    size_t dir = slash ? (size_t)(slash - path + 1) : 0;
    /* the FMU's folder layout: binaries/linux64/<this library> next to resources/ */
    snprintf(path + dir, sizeof path - dir, "../../resources");
    if (neurofmu_python_setup(path, inner_error, sizeof inner_error) != 0) return;
    snprintf(path + dir, sizeof path - dir, "%s", NEUROFMU_INNER_LIBRARY);
    /* never dlclose'd: pythonfmu keeps its interpreter thread alive for the process anyway */
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library: %s",
                 dlerror());
        return;
    }
    BIND(Instantiate); BIND(FreeInstance); BIND(SetDebugLogging); BIND(SetupExperiment);
    BIND(EnterInitializationMode); BIND(ExitInitializationMode); BIND(Terminate); BIND(Reset);
    BIND(GetReal); BIND(GetInteger); BIND(GetBoolean); BIND(GetString);
    BIND(SetReal); BIND(SetInteger); BIND(SetBoolean); BIND(SetString);
    BIND(GetFMUstate); BIND(SetFMUstate); BIND(FreeFMUstate); BIND(SerializedFMUstateSize);
    BIND(SerializeFMUstate); BIND(DeSerializeFMUstate); BIND(GetDirectionalDerivative);
    BIND(SetRealInputDerivatives); BIND(GetRealOutputDerivatives); BIND(DoStep);
    BIND(CancelStep); BIND(GetStatus); BIND(GetRealStatus); BIND(GetIntegerStatus);
    BIND(GetBooleanStatus); BIND(GetStringStatus);
    guard_exit(handle, info.dli_fname);
    inner_loaded = 1;
}

/* ------------------------------------------------------------------ one instance */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions mine;
    char *name;
    int logging_on;
    size_t n_categories; /* 0 = every category */
    char **categories;
    int error_logged;
} Shim;

static int category_enabled(const Shim *s, fmi2String category) {
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++) {
        if (strcmp(s->categories[i], "logAll") == 0) return 1;
        if (category && strcmp(s->categories[i], category) == 0) return 1;
    }
    return 0;
}

/* The FMI message is a printf format: pass the text itself with '%' doubled, so that hosts
 * that format it (C) and hosts that cannot see variadic arguments (ctypes, e.g. fmpy) both show
 * it. */
/* The category of a message that came without one (pythonfmu reports an escaped Python
 * exception with a NULL category): a host may build a string from it, so it never gets NULL. */
static fmi2String category_for(fmi2Status status) {
    return status >= fmi2Fatal   ? "logStatusFatal"
           : status >= fmi2Error ? "logStatusError"
           : status == fmi2Warning ? "logStatusWarning"
                                   : "logEvents";
}

/* The host receives the text as its printf format: like the C FMUs' plumbing, each '%'
 * becomes the look-alike U+FF05 (hosts written with ctypes print the format as it is). */
static void log_text(const fmi2CallbackFunctions *host, fmi2String name, fmi2Status status,
                     fmi2String category, const char *text) {
    char safe[3 * 8192 + 1];
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 4 < sizeof safe; i++) {
        if (text[i] == '%') {
            memcpy(safe + j, "\xef\xbc\x85", 3);
            j += 3;
        } else {
            safe[j++] = text[i];
        }
    }
    safe[j] = '\0';
    host->logger(host->componentEnvironment, name ? name : "NeuroController", status,
                 category ? category : category_for(status), safe);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    char text[8192];
    /* pythonfmu passes the finished text as the "format" (no arguments follow): take it
     * literally, never format it (a '%' in a message would read arguments that are not there) */
    snprintf(text, sizeof text, "%s", message ? message : "");
    if (status >= fmi2Error) s->error_logged = 1;
    if (category == NULL) category = category_for(status);
    if (name == NULL) name = s->name;
    if (!(s->logging_on && s->host.logger && category_enabled(s, category))) return;
    log_text(&s->host, name, status, category, text);
}

static void clear_categories(Shim *s) {
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
}

/* An error message logged during the call makes the call's status fmi2Error. */
static fmi2Status finish(Shim *s, fmi2Status status) {
    return (s->error_logged && status < fmi2Error) ? fmi2Error : status;
}

#define BEGIN(c)                      \
    Shim *s = (Shim *)(c);            \
    if (!s) return fmi2Error;         \
    s->error_logged = 0

/* ------------------------------------------------------------------ the FMI 2.0 API */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources,
                                     const fmi2CallbackFunctions *callbacks,
                                     fmi2Boolean visible, fmi2Boolean logging_on) {
    pthread_once(&inner_once, load_inner);
    if (!inner_loaded) {
        /* on stderr too: a host with logging off (or no logger) still tells the user why */
        fprintf(stderr, "NeuroController.fmu: %s\n", inner_error);
        if (callbacks && callbacks->logger)
            log_text(callbacks, name, fmi2Fatal, "logStatusFatal", inner_error);
        return NULL;
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    if (callbacks) s->host = *callbacks;
    s->mine = s->host;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->name = strdup(name ? name : "");
    s->logging_on = logging_on;
    s->inner = inner.Instantiate(name, type, guid, resources, &s->mine, visible, 1);
    if (!s->inner) {
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!s) return;
    inner.FreeInstance(s->inner);
    clear_categories(s);
    free(s->name);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[]) {
    BEGIN(c);
    clear_categories(s);
    s->logging_on = on;
    if (on && n > 0 && categories) {
        s->categories = (char **)calloc(n, sizeof(char *));
        if (!s->categories) return fmi2Error;
        for (size_t i = 0; i < n; i++) s->categories[i] = strdup(categories[i] ? categories[i] : "");
        s->n_categories = n;
    }
    return fmi2OK;
}

#define FORWARD(call) \
    BEGIN(c);         \
    return finish(s, inner.call)

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    FORWARD(SetupExperiment(s->inner, tol_defined, tol, start, stop_defined, stop));
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    FORWARD(EnterInitializationMode(s->inner));
}
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    FORWARD(ExitInitializationMode(s->inner));
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(Terminate(s->inner)); }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { FORWARD(Reset(s->inner)); }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[]) {
    FORWARD(GetReal(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[]) {
    FORWARD(GetInteger(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[]) {
    FORWARD(GetBoolean(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[]) {
    FORWARD(GetString(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[]) {
    FORWARD(SetReal(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[]) {
    FORWARD(SetInteger(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[]) {
    FORWARD(SetBoolean(s->inner, vr, n, v));
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[]) {
    FORWARD(SetString(s->inner, vr, n, v));
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(GetFMUstate(s->inner, state));
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    FORWARD(SetFMUstate(s->inner, state));
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(FreeFMUstate(s->inner, state));
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(SerializedFMUstateSize(s->inner, state, size));
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                        size_t size) {
    FORWARD(SerializeFMUstate(s->inner, state, bytes, size));
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    FORWARD(DeSerializeFMUstate(s->inner, bytes, size, state));
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real dz[], fmi2Real du[]) {
    FORWARD(GetDirectionalDerivative(s->inner, u, nu, z, nz, dz, du));
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer order[],
                                              const fmi2Real v[]) {
    FORWARD(SetRealInputDerivatives(s->inner, vr, n, order, v));
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer order[],
                                               fmi2Real v[]) {
    FORWARD(GetRealOutputDerivatives(s->inner, vr, n, order, v));
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    FORWARD(DoStep(s->inner, t, h, no_prior));
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(CancelStep(s->inner)); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    FORWARD(GetStatus(s->inner, k, v));
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    FORWARD(GetRealStatus(s->inner, k, v));
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    FORWARD(GetIntegerStatus(s->inner, k, v));
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    FORWARD(GetBooleanStatus(s->inner, k, v));
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    FORWARD(GetStringStatus(s->inner, k, v));
}
