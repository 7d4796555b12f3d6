/* The plumbing's life cycle (fmu_model.h) mapped once onto every plant's PLANT_MODEL. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "plant_model.h"

#define P (&PLANT_MODEL)

static PlantHeader *header_of(void *data) { return (PlantHeader *)data; }

static void derive(void *data) {
    if (P->derive != NULL) P->derive(data);
}

void plant_preview(void *data, double start_time) {
    header_of(data)->start_time = start_time;
    P->preinitial(data);
    derive(data);
    P->update_outputs(data);
}

int plant_initialize(void *data, double start_time, const FmuLog *log, char *message,
                     size_t size) {
    (void)log;
    if (P->check(data, message, size)) return 1;
    header_of(data)->start_time = start_time;
    P->preinitial(data);
    derive(data);
    P->seed(data);
    P->sample(data);
    return 0;
}

int plant_step(void *data, double t0, double h, char *message, size_t size) {
    if (P->do_step(data, t0, h, message, size)) return 1;
    header_of(data)->time = t0 + h;
    P->sample(data);
    return 0;
}

void plant_inputs_changed(void *data, double time) {
    (void)time;
    P->update_outputs(data); /* outputs may depend directly on the inputs */
}

size_t plant_state_count(const void *data) {
    (void)data;
    return P->state_count;
}

int plant_get_state(const void *data, double *state, size_t capacity, size_t *count) {
    *count = 0;
    if (capacity < P->state_count) return 1;
    if (P->state_count > 0) P->save_state(data, state);
    *count = P->state_count;
    return 0;
}

int plant_check_state(const void *proposal, const double *state, size_t count, char *message,
                      size_t size) {
    const char *bad;
    if (count != P->state_count) {
        snprintf(message, size, "%lu state values, expected %lu", (unsigned long)count,
                 (unsigned long)P->state_count);
        return 1;
    }
    if (P->check(proposal, message, size)) return 1;
    bad = P->state_count > 0 ? P->invalid_state(state) : NULL;
    if (bad != NULL) {
        snprintf(message, size, "invalid value of %s in the state", bad);
        return 1;
    }
    return 0;
}

int plant_restore(void *data, const void *proposal, double time, const double *state,
                  size_t count, char *message, size_t size) {
    if (plant_check_state(proposal, state, count, message, size)) return 1;
    memcpy(data, proposal, FMU_MODEL.data_size);
    header_of(data)->time = time;
    if (P->state_count > 0) P->load_state(data, state);
    derive(data);
    return 0;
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
