/*
 * native_null_model.c — a do-nothing model behind the FMI plumbing of NeuroControllerNative.fmu.
 *
 * benchmarks/bench_native_fmu.py compiles it in place of native_model.c: the result is a C FMU
 * with exactly the controller's interface (its generated variable table, GUID and data layout)
 * on fmukit's plumbing, whose doStep does no work: the floor against which the native
 * controller's cost is measured.
 */
#include <stddef.h>

#include "native_fmu.h"
#include "native_variables.h"

static int null_initialize(void *data, double start_time, const FmuLog *log, char *message,
                           size_t size) {
    (void)data, (void)start_time, (void)log, (void)message, (void)size;
    return 0;
}

static int null_step(void *data, double t0, double h, char *message, size_t size) {
    (void)data, (void)t0, (void)h, (void)message, (void)size;
    return 0;
}

static size_t null_state_count(const void *data) {
    (void)data;
    return 0;
}

static int null_get_state(const void *data, double *state, size_t capacity, size_t *count) {
    (void)data, (void)state, (void)capacity;
    *count = 0;
    return 0;
}

static int null_restore(void *data, const void *proposal, double time, const double *state,
                        size_t count, char *message, size_t size) {
    (void)data, (void)proposal, (void)time, (void)state, (void)count, (void)message, (void)size;
    return 0;
}

const FmuModel FMU_MODEL = {
    "NeuroControllerNative", NV_GUID, NV_STATE_IDENTITY, sizeof(ControllerData), NV_TABLE, NV_COUNT,
    NULL, NULL, NULL, NULL, null_initialize, null_step, NULL,
    null_state_count, null_get_state, NULL, null_restore,
};
