/* Minimal FMI 2.0 co-simulation host in C (no Python of its own), used by tests/fmu to show how
 * NeuroController.fmu runs outside a Python process.
 *
 * usage: fmi2_minimal_host UNZIP_DIR MODEL_IDENTIFIER GUID STEPS H IN_VR=VALUE,... OUT_VR,...
 * IN_VR=VALUE sets a Real, iIN_VR=VALUE an Integer (e.g. a parameter) in initialization mode.
 * Sets the inputs (held constant), initializes, runs STEPS doStep calls and prints, per step,
 * the doStep status and the outputs with 17 significant digits. Log messages go to stderr.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef int fmi2Status;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    fprintf(stderr, "[%s] status=%d category=%s: ", name, status, category);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fprintf(stderr, "\n");
}

#define LOAD(name) \
    name##_t name = (name##_t)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, int, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean,
                                             fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                            fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2EnterInitializationMode_t)(fmi2Component);
typedef fmi2Status (*fmi2ExitInitializationMode_t)(fmi2Component);
typedef fmi2Status (*fmi2SetReal_t)(fmi2Component, const fmi2ValueReference *, size_t,
                                    const fmi2Real *);
typedef fmi2Status (*fmi2SetInteger_t)(fmi2Component, const fmi2ValueReference *, size_t,
                                       const int *);
typedef fmi2Status (*fmi2GetReal_t)(fmi2Component, const fmi2ValueReference *, size_t,
                                    fmi2Real *);
typedef fmi2Status (*fmi2DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2Terminate_t)(fmi2Component);
typedef void (*fmi2FreeInstance_t)(fmi2Component);

int main(int argc, char **argv) {
    char path[4096], uri[4096];
    fmi2ValueReference in_vr[64], out_vr[256];
    fmi2Real in_val[64], out_val[256];
    fmi2ValueReference int_vr[64];
    int int_val[64];
    size_t n_in = 0, n_out = 0, n_int = 0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    if (argc != 8) {
        fprintf(stderr, "usage: %s DIR MODEL GUID STEPS H IN_VR=V,... OUT_VR,...\n", argv[0]);
        return 2;
    }
    for (char *tok = strtok(argv[6], ","); tok && n_in < 64 && n_int < 64;
         tok = strtok(NULL, ",")) {
        if (tok[0] == 'i') {
            int_vr[n_int] = (fmi2ValueReference)strtoul(tok + 1, NULL, 10);
            int_val[n_int++] = atoi(strchr(tok, '=') + 1);
        } else {
            in_vr[n_in] = (fmi2ValueReference)strtoul(tok, NULL, 10);
            in_val[n_in++] = strtod(strchr(tok, '=') + 1, NULL);
        }
    }
    for (char *tok = strtok(argv[7], ","); tok && n_out < 256; tok = strtok(NULL, ","))
        out_vr[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2SetInteger) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2Component c = fmi2Instantiate("c_host", 1 /* fmi2CoSimulation */, argv[3], uri,
                                      &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 4;
    }
    int steps = atoi(argv[4]);
    double h = strtod(argv[5], NULL), t = 0.0;
    printf("setup %d\n", fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    printf("enter %d\n", fmi2EnterInitializationMode(c));
    fmi2SetReal(c, in_vr, n_in, in_val);
    fmi2SetInteger(c, int_vr, n_int, int_val);
    printf("exit %d\n", fmi2ExitInitializationMode(c));
    for (int k = 0; k < steps; k++) {
        fmi2Status status = fmi2DoStep(c, t, h, 1);
        t += h;
        fmi2GetReal(c, out_vr, n_out, out_val);
        printf("step %d", status);
        for (size_t i = 0; i < n_out; i++) printf(" %.17g", out_val[i]);
        printf("\n");
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
