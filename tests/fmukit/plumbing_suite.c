/*
 * plumbing_suite.c — the FMI checks every C FMU we build must pass, whatever its model.
 *
 * Compiled (statically, with AddressSanitizer and UndefinedBehaviorSanitizer) together with one
 * FMU's own sources/ by tests/fmukit/test_plumbing_suite.py; it learns the FMU from FMU_MODEL
 * (fmu_model.h): its GUID, and which variables are inputs, outputs and parameters. Checks: the
 * instantiation arguments, the state machine, bad accessor calls, atomic sets, the parameter
 * rules, the doStep checks, save/restore and serialisation round trips (bit-identical reruns,
 * also in a new instance), corrupted states (bit flips, truncation, random bytes: all refused,
 * the instance unchanged), and that every logger call is well formed with a declared category.
 *
 * usage: plumbing_suite   (prints "N failure(s)"; exit 0 when N = 0; each failed expectation
 * prints "FAIL <line>: <what>")
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_model.h"

#define M (&FMU_MODEL)
#define MAX_OUTPUTS 4096

static int failures = 0;
static int errors_logged = 0;

#define EXPECT(condition)                                                                         \
    do {                                                                                          \
        if (!(condition)) {                                                                       \
            printf("FAIL %d: %s\n", __LINE__, #condition);                                        \
            failures++;                                                                           \
        }                                                                                         \
    } while (0)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    EXPECT(name != NULL && category != NULL && message != NULL);
    if (category != NULL)
        EXPECT(strcmp(category, "logStatusError") == 0 ||
               strcmp(category, "logStatusWarning") == 0 || strcmp(category, "logEvents") == 0);
    if (status >= fmi2Error) errors_logged++;
    if (message != NULL) fprintf(stderr, "log %d [%s]: %s\n", (int)status, category, message);
}

static fmi2CallbackFunctions functions = {logger, calloc, free, NULL, NULL};

static fmi2Component instantiate(void) {
    return fmi2Instantiate("suite", fmi2CoSimulation, M->guid, "file:///nowhere", &functions,
                           fmi2False, fmi2False);
}

/* the value reference of the first variable of `causality` and `type`, or -1 */
static long first(FmuCausality causality, FmuType type) {
    for (size_t i = 0; i < M->n_variables; i++)
        if (M->variables[i].causality == causality && M->variables[i].type == type)
            return (long)M->variables[i].vr;
    return -1;
}

static void set_inputs(fmi2Component c, double t) {
    for (size_t i = 0; i < M->n_variables; i++) {
        if (M->variables[i].causality != FMU_INPUT || M->variables[i].type != FMU_REAL) continue;
        fmi2ValueReference vr = M->variables[i].vr;
        fmi2Real v = 0.1 * sin(t + (double)i);
        EXPECT(fmi2SetReal(c, &vr, 1, &v) == fmi2OK);
    }
}

/* every Real output, in table order; returns how many */
static size_t outputs(fmi2Component c, fmi2Real *values) {
    size_t n = 0;
    for (size_t i = 0; i < M->n_variables && n < MAX_OUTPUTS; i++) {
        if (M->variables[i].causality != FMU_OUTPUT || M->variables[i].type != FMU_REAL) continue;
        fmi2ValueReference vr = M->variables[i].vr;
        EXPECT(fmi2GetReal(c, &vr, 1, &values[n]) == fmi2OK);
        n++;
    }
    return n;
}

static int same(const fmi2Real *a, const fmi2Real *b, size_t n) {
    return memcmp(a, b, n * sizeof *a) == 0;
}

static void initialize(fmi2Component c) {
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c) == fmi2OK);
    set_inputs(c, 0.0);
    EXPECT(fmi2ExitInitializationMode(c) == fmi2OK);
}

static void check_instantiation(void) {
    fmi2CallbackFunctions no_memory = {logger, NULL, NULL, NULL, NULL};
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", "", &functions, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2ModelExchange, M->guid, "", &functions, 0, 0) == NULL);
    EXPECT(fmi2Instantiate(NULL, fmi2CoSimulation, M->guid, "", &functions, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, M->guid, "", &no_memory, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, M->guid, "", NULL, 0, 0) == NULL);
    EXPECT(fmi2DoStep(NULL, 0.0, 0.1, fmi2True) == fmi2Error);
    EXPECT(fmi2GetReal(NULL, NULL, 0, NULL) == fmi2Error);
    EXPECT(fmi2Terminate(NULL) == fmi2Error);
    fmi2FreeInstance(NULL);
}

static void check_before_initialization(fmi2Component c) {
    /* an input, or for an FMU without inputs (the reference trajectory) a parameter */
    long input = first(FMU_INPUT, FMU_REAL), output = first(FMU_OUTPUT, FMU_REAL);
    long settable = input >= 0 ? input : first(FMU_PARAMETER, FMU_REAL);
    fmi2ValueReference bad = 0, in = (fmi2ValueReference)settable;
    fmi2ValueReference out = (fmi2ValueReference)output;
    fmi2Real r = 0.0, before = 0.0, after = 0.0;
    for (size_t i = 0; i < M->n_variables; i++)
        if (M->variables[i].vr >= bad) bad = M->variables[i].vr + 7;
    EXPECT(settable >= 0 && output >= 0);
    /* the state machine */
    EXPECT(fmi2DoStep(c, 0.0, 0.01, fmi2True) == fmi2Error);
    EXPECT(fmi2ExitInitializationMode(c) == fmi2Error);
    EXPECT(fmi2Terminate(c) == fmi2Error);
    /* bad accessor calls */
    EXPECT(fmi2GetReal(c, &bad, 1, &r) == fmi2Error);
    EXPECT(fmi2GetReal(c, NULL, 1, &r) == fmi2Error);
    EXPECT(fmi2GetReal(c, &out, 1, NULL) == fmi2Error);
    EXPECT(fmi2GetReal(c, NULL, 0, NULL) == fmi2OK);
    EXPECT(fmi2SetReal(c, &out, 1, &r) == fmi2Error); /* an output */
    EXPECT(fmi2GetString(c, &out, 1, NULL) == fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 1, (const fmi2String[]){"noSuchCategory"}) ==
           fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 1, NULL) == fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 0, NULL) == fmi2OK);
    /* atomic sets: one bad reference and nothing is set */
    fmi2ValueReference pair[2] = {in, out};
    fmi2Real values[2] = {0.75, 0.75};
    EXPECT(fmi2GetReal(c, &in, 1, &before) == fmi2OK);
    EXPECT(fmi2SetReal(c, pair, 2, values) == fmi2Error);
    EXPECT(fmi2GetReal(c, &in, 1, &after) == fmi2OK);
    EXPECT(after == before);
    /* the parameter rules: a parameter outside its rule is refused and keeps its value */
    for (size_t i = 0; i < M->n_variables; i++) {
        const FmuVariable *v = &M->variables[i];
        if (v->causality != FMU_PARAMETER || v->type != FMU_REAL || v->rule == FMU_RULE_ANY)
            continue;
        fmi2ValueReference vr = v->vr;
        fmi2Real nan = NAN, kept = 0.0;
        EXPECT(fmi2SetReal(c, &vr, 1, &nan) == fmi2Error);
        EXPECT(fmi2GetReal(c, &vr, 1, &kept) == fmi2OK);
        EXPECT(kept == v->start);
        break;
    }
}

/* every corruption of the serialised bytes is refused and leaves the instance as it was */
static void check_corruption(fmi2Component c, fmi2Byte *bytes, size_t size, double t) {
    fmi2FMUstate broken = NULL;
    fmi2Real before[MAX_OUTPUTS], after[MAX_OUTPUTS];
    size_t n = outputs(c, before);
    size_t lengths[] = {0, 3, 8, 16, size / 2, size - 1};
    unsigned long seed = 12345u;
    for (size_t k = 0; k < size; k += size / 97 + 1) { /* single bit flips along the blob */
        bytes[k] ^= (fmi2Byte)(1u << (k % 8));
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &broken) == fmi2Error);
        bytes[k] ^= (fmi2Byte)(1u << (k % 8));
    }
    for (size_t k = 0; k < sizeof lengths / sizeof lengths[0]; k++)
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, lengths[k], &broken) == fmi2Error);
    fmi2Byte *noise = malloc(size);
    for (int trial = 0; trial < 20; trial++) { /* random bytes, with and without our magic */
        for (size_t k = 0; k < size; k++) {
            seed = seed * 6364136223846793005ul + 1442695040888963407ul;
            noise[k] = (fmi2Byte)(seed >> 56);
        }
        if (trial % 2 == 0) memcpy(noise, bytes, 16);
        EXPECT(fmi2DeSerializeFMUstate(c, noise, size, &broken) == fmi2Error);
    }
    free(noise);
    EXPECT(broken == NULL);
    EXPECT(outputs(c, after) == n && same(before, after, n));
    (void)t;
}

static void check_run(fmi2Component c) {
    double t = 0.0, h = 0.001;
    fmi2Real saved[MAX_OUTPUTS], again[MAX_OUTPUTS], kept[MAX_OUTPUTS];
    initialize(c);
    long parameter = first(FMU_PARAMETER, FMU_REAL);
    if (parameter >= 0) { /* fixed after initialisation */
        fmi2ValueReference vr = (fmi2ValueReference)parameter;
        fmi2Real value = 1.0;
        EXPECT(fmi2SetReal(c, &vr, 1, &value) == fmi2Error);
    }
    for (int k = 0; k < 50; k++, t += h) {
        set_inputs(c, t);
        EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    }
    /* the doStep checks: each refused, nothing changes */
    size_t n = outputs(c, kept);
    EXPECT(fmi2DoStep(c, t + 1.0, h, fmi2True) == fmi2Error); /* not the FMU's time */
    EXPECT(fmi2DoStep(c, t, -h, fmi2True) == fmi2Error);
    EXPECT(fmi2DoStep(c, t, 0.0, fmi2True) == fmi2Error);
    EXPECT(fmi2DoStep(c, t, NAN, fmi2True) == fmi2Error);
    EXPECT(fmi2DoStep(c, NAN, h, fmi2True) == fmi2Error);
    long input = first(FMU_INPUT, FMU_REAL);
    if (input >= 0) { /* a non-finite input is refused, nothing changes */
        fmi2ValueReference in = (fmi2ValueReference)input;
        fmi2Real nan = NAN;
        EXPECT(fmi2SetReal(c, &in, 1, &nan) == fmi2OK);
        EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2Error);
        set_inputs(c, t);
    }
    EXPECT(outputs(c, again) == n);

    /* save, step, restore, step: bit-identical; and the same from bytes in a new instance */
    fmi2FMUstate state = NULL, copy = NULL, other = NULL;
    size_t size = 0;
    EXPECT(fmi2GetFMUstate(c, &state) == fmi2OK);
    EXPECT(fmi2GetFMUstate(c, &state) == fmi2OK); /* reuse: the old snapshot is freed */
    EXPECT(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK);
    fmi2Byte *bytes = malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size - 1) == fmi2Error);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size) == fmi2OK);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    EXPECT(outputs(c, saved) == n);
    check_corruption(c, bytes, size, t);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy) == fmi2OK);
    EXPECT(fmi2SetFMUstate(c, copy) == fmi2OK);
    set_inputs(c, t);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    EXPECT(outputs(c, again) == n && same(saved, again, n));
    fmi2Component fresh = instantiate();
    EXPECT(fresh != NULL);
    if (fresh != NULL) {
        EXPECT(fmi2DeSerializeFMUstate(fresh, bytes, size, &other) == fmi2OK);
        EXPECT(fmi2SetFMUstate(fresh, other) == fmi2OK);
        set_inputs(fresh, t);
        EXPECT(fmi2DoStep(fresh, t, h, fmi2True) == fmi2OK);
        EXPECT(outputs(fresh, again) == n && same(saved, again, n));
        EXPECT(fmi2FreeFMUstate(fresh, &other) == fmi2OK);
        fmi2FreeInstance(fresh);
    }
    EXPECT(fmi2SetFMUstate(c, NULL) == fmi2Error);
    EXPECT(fmi2FreeFMUstate(c, &state) == fmi2OK);
    EXPECT(state == NULL);
    EXPECT(fmi2FreeFMUstate(c, &copy) == fmi2OK);
    free(bytes);

    /* status inquiries and unsupported calls answer, never crash */
    fmi2Status status;
    fmi2Real last = -1.0;
    fmi2Boolean terminated = fmi2True;
    EXPECT(fmi2CancelStep(c) == fmi2Error);
    EXPECT(fmi2GetStatus(c, fmi2DoStepStatus, &status) == fmi2Discard);
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK && last == t + h);
    EXPECT(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && !terminated);
    EXPECT(fmi2GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL) == fmi2Error);
    EXPECT(fmi2Terminate(c) == fmi2OK);
    EXPECT(fmi2DoStep(c, t + h, h, fmi2True) == fmi2Error);
}

int main(void) {
    check_instantiation();
    fmi2Component c = instantiate();
    EXPECT(c != NULL);
    if (c == NULL) return 1;
    check_before_initialization(c);
    check_run(c);
    EXPECT(fmi2Reset(c) == fmi2OK); /* and the instance runs again */
    initialize(c);
    set_inputs(c, 0.0);
    EXPECT(fmi2DoStep(c, 0.0, 0.001, fmi2True) == fmi2OK);
    fmi2FreeInstance(c);
    EXPECT(errors_logged > 0); /* the refusals above were explained through the logger */
    printf("%d failure(s)\n", failures);
    return failures == 0 ? 0 : 1;
}
