/*
 * native_null_model.c — a do-nothing model behind the FMI plumbing of NeuroControllerNative.fmu.
 *
 * benchmarks/bench_native_fmu.py compiles it in place of native_model.c: the result is a C FMU
 * with exactly the controller's interface whose doStep does no work, the floor against which
 * the native controller's cost is measured.
 */
#include <stddef.h>

#include "native_fmu.h"

struct NativeModel {
    fmi2CallbackFreeMemory release;
};

NativeModel *native_model_create(const fmi2CallbackFunctions *functions) {
    NativeModel *model = functions->allocateMemory(1, sizeof(NativeModel));
    if (model != NULL) model->release = functions->freeMemory;
    return model;
}

void native_model_destroy(NativeModel *model) {
    if (model != NULL) model->release(model);
}

int native_model_initialize(NativeModel *model, double *values, const NativeLog *log,
                            char *message, size_t size) {
    (void)model, (void)values, (void)log, (void)message, (void)size;
    return 0;
}

int native_model_step(NativeModel *model, double *values, double h, char *message, size_t size) {
    (void)model, (void)values, (void)h, (void)message, (void)size;
    return 0;
}

size_t native_model_state_count(const NativeModel *model) {
    (void)model;
    return 0;
}

int native_model_get_state(const NativeModel *model, double *state, size_t capacity,
                           size_t *count) {
    (void)model, (void)state, (void)capacity;
    *count = 0;
    return 0;
}

int native_model_restore(NativeModel *model, const double *values, const double *state,
                         size_t count, char *message, size_t size) {
    (void)model, (void)values, (void)state, (void)count, (void)message, (void)size;
    return 0;
}

void native_model_clear(NativeModel *model) { (void)model; }
