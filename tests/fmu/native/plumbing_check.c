/*
 * plumbing_check.c — drives the FMI functions of NeuroControllerNative.fmu through hostile and
 * ordinary calls; compiled with the FMU's own sources/ (statically, so AddressSanitizer and
 * UndefinedBehaviorSanitizer see every access) by tests/fmu/test_native_sanitized.py.
 *
 * usage: plumbing_check   (exit 0 when every call returned the expected status; each failed
 * expectation prints "FAIL <line>: <what>")
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "native_variables.h"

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
    (void)name;
    (void)category;
    if (status >= fmi2Error) errors_logged++;
    va_list args;
    va_start(args, message);
    char text[2048];
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    fprintf(stderr, "log %d: %s\n", (int)status, text);
}

static fmi2Component instantiate(const fmi2CallbackFunctions *f) {
    return fmi2Instantiate("check", fmi2CoSimulation, NV_GUID, "file:///nowhere", f, fmi2False,
                           fmi2False);
}

static void set_inputs(fmi2Component c, double t) {
    fmi2ValueReference vr[4] = {NV_VR_X, NV_VR_X + 1, NV_VR_X_REF, NV_VR_U_EXCITATION};
    fmi2Real v[4] = {0.1 * sin(t), 0.05 * cos(t), 0.2, 0.5 * sin(3 * t)};
    EXPECT(fmi2SetReal(c, vr, 4, v) == fmi2OK);
}

int main(void) {
    fmi2CallbackFunctions f = {logger, calloc, free, NULL, NULL};
    fmi2CallbackFunctions no_memory = {logger, NULL, NULL, NULL, NULL};

    /* instantiation arguments */
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", "", &f, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2ModelExchange, NV_GUID, "", &f, 0, 0) == NULL);
    EXPECT(fmi2Instantiate(NULL, fmi2CoSimulation, NV_GUID, "", &f, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, NV_GUID, "", &no_memory, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, NV_GUID, "", NULL, 0, 0) == NULL);

    /* NULL instance: an error, never a crash */
    EXPECT(fmi2DoStep(NULL, 0.0, 0.1, fmi2True) == fmi2Error);
    EXPECT(fmi2GetReal(NULL, NULL, 0, NULL) == fmi2Error);
    fmi2FreeInstance(NULL);

    fmi2Component c = instantiate(&f);
    EXPECT(c != NULL);
    if (c == NULL) return 1;

    /* phase checks */
    EXPECT(fmi2DoStep(c, 0.0, 0.01, fmi2True) == fmi2Error);
    EXPECT(fmi2ExitInitializationMode(c) == fmi2Error);

    /* argument checks of the accessors */
    fmi2ValueReference bad = NV_COUNT + 7, real_vr = NV_VR_U, int_vr = NV_VR_MODE;
    fmi2Real r = 0.0;
    fmi2Integer i = 0;
    fmi2Boolean b = 0;
    EXPECT(fmi2GetReal(c, &bad, 1, &r) == fmi2Error);
    EXPECT(fmi2GetReal(c, &int_vr, 1, &r) == fmi2Error);
    EXPECT(fmi2GetInteger(c, &real_vr, 1, &i) == fmi2Error);
    EXPECT(fmi2GetReal(c, NULL, 1, &r) == fmi2Error);
    EXPECT(fmi2GetReal(c, &real_vr, 1, NULL) == fmi2Error);
    EXPECT(fmi2GetReal(c, NULL, 0, NULL) == fmi2OK);
    EXPECT(fmi2GetBoolean(c, &real_vr, 1, &b) == fmi2Error);
    EXPECT(fmi2SetReal(c, &real_vr, 1, &r) == fmi2Error); /* an output */
    EXPECT(fmi2GetString(c, &real_vr, 1, NULL) == fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 1, (const fmi2String[]){"noSuchCategory"}) ==
           fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 1, NULL) == fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 0, NULL) == fmi2OK);

    /* a bad parameter: exitInitializationMode fails, doStep is refused, reset recovers */
    fmi2ValueReference comp_vr = NV_VR_COMPENSATOR;
    fmi2Integer comp = 9;
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c) == fmi2OK);
    EXPECT(fmi2SetInteger(c, &comp_vr, 1, &comp) == fmi2OK);
    int before = errors_logged;
    EXPECT(fmi2ExitInitializationMode(c) == fmi2Error);
    EXPECT(errors_logged > before);
    EXPECT(fmi2DoStep(c, 0.0, 0.01, fmi2True) == fmi2Error);
    EXPECT(fmi2Reset(c) == fmi2OK);

    /* a good run in identify mode */
    fmi2ValueReference mode_vr = NV_VR_MODE;
    fmi2Integer identify = 0;
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c) == fmi2OK);
    EXPECT(fmi2SetInteger(c, &mode_vr, 1, &identify) == fmi2OK);
    set_inputs(c, 0.0);
    EXPECT(fmi2ExitInitializationMode(c) == fmi2OK);
    EXPECT(fmi2SetInteger(c, &mode_vr, 1, &identify) == fmi2Error); /* fixed after init */
    double t = 0.0, h = 0.001;
    for (int k = 0; k < 50; k++, t += h) {
        set_inputs(c, t);
        EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    }
    EXPECT(fmi2DoStep(c, t, -h, fmi2True) == fmi2Error);
    EXPECT(fmi2DoStep(c, t, NAN, fmi2True) == fmi2Error);
    fmi2ValueReference x_vr = NV_VR_X;
    fmi2Real nan_input = NAN, kept = 0.0, after = 0.0;
    EXPECT(fmi2GetReal(c, &real_vr, 1, &kept) == fmi2OK);
    EXPECT(fmi2SetReal(c, &x_vr, 1, &nan_input) == fmi2OK);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2Error); /* non-finite input: nothing changes */
    EXPECT(fmi2GetReal(c, &real_vr, 1, &after) == fmi2OK);
    EXPECT(after == kept);
    set_inputs(c, t);

    /* FMU state: get, serialise, corrupt, restore */
    fmi2FMUstate state = NULL, copy = NULL, broken = NULL;
    size_t size = 0;
    EXPECT(fmi2GetFMUstate(c, &state) == fmi2OK);
    EXPECT(fmi2GetFMUstate(c, &state) == fmi2OK); /* reuse: the old snapshot is freed */
    EXPECT(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK);
    fmi2Byte *bytes = malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size - 1) == fmi2Error);
    EXPECT(fmi2SerializeFMUstate(c, state, bytes, size) == fmi2OK);
    fmi2Real u_saved[2];
    fmi2ValueReference u_vr[2] = {NV_VR_U, NV_VR_U + 1};
    set_inputs(c, t);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    EXPECT(fmi2GetReal(c, u_vr, 2, u_saved) == fmi2OK);
    for (size_t k = 0; k < size; k += size / 7 + 1) { /* any flipped byte is refused */
        bytes[k] ^= 0x20;
        EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &broken) == fmi2Error);
        bytes[k] ^= 0x20;
    }
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size / 2, &broken) == fmi2Error); /* truncated */
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, 3, &broken) == fmi2Error);
    EXPECT(broken == NULL);
    EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy) == fmi2OK);
    EXPECT(fmi2SetFMUstate(c, copy) == fmi2OK);
    set_inputs(c, t);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2OK);
    fmi2Real u_again[2];
    EXPECT(fmi2GetReal(c, u_vr, 2, u_again) == fmi2OK);
    EXPECT(u_again[0] == u_saved[0] && u_again[1] == u_saved[1]); /* bit-identical rerun */
    EXPECT(fmi2SetFMUstate(c, NULL) == fmi2Error);
    EXPECT(fmi2FreeFMUstate(c, &state) == fmi2OK);
    EXPECT(state == NULL);
    EXPECT(fmi2FreeFMUstate(c, &copy) == fmi2OK);
    free(bytes);

    /* unsupported calls answer, never crash */
    EXPECT(fmi2CancelStep(c) == fmi2Error);
    fmi2Status status;
    EXPECT(fmi2GetStatus(c, fmi2DoStepStatus, &status) == fmi2Discard);
    fmi2Real last = -1.0;
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK);
    EXPECT(fmi2GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL) == fmi2Error);

    EXPECT(fmi2Terminate(c) == fmi2OK);
    EXPECT(fmi2DoStep(c, t, h, fmi2True) == fmi2Error);
    fmi2FreeInstance(c);
    printf("%d failure(s)\n", failures);
    return failures == 0 ? 0 : 1;
}
