/*
 * The model interface of the plant FMUs, on top of fmukit's plumbing (fmu_model.h).
 *
 * A plant (twolinkrobot.c, serial_arm_fmu.c, arm_baseline_fmu.c) is a model file that defines
 * PLANT_MODEL, its maths, and FMU_MODEL = PLANT_FMU_MODEL(...); plant_model.c maps the
 * plumbing's life cycle onto these functions once for every plant. A model file defines no
 * fmi2* function. The model's data is one flat struct whose first member is a PlantHeader;
 * every variable is a double in it (the generated table gives the offsets); what the
 * parameters determine (the arm's rigid-body models) may be cached right after it.
 */
#ifndef PLANT_MODEL_H
#define PLANT_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "fmu_model.h"

/* The first member of every plant's data: the times the plumbing hands the model. */
typedef struct {
    double start_time;
    double time;
} PlantHeader;

typedef struct {
    /* recompute the cache after the data from the parameters (NULL: nothing derived); called
     * whenever the parameters may have changed: before outputs are read ahead of
     * initialization, at initialization and after a restore */
    void (*derive)(void *data);
    /* rules that bind several parameters (after each one's own rule held): 0, or 1 with a
     * message naming the parameter (message may be NULL) */
    int (*check)(const void *data, char *message, size_t size);
    /* the state from the parameters, before initialization (no noise) */
    void (*preinitial)(void *data);
    /* at initialization, with valid parameters, before the first sample */
    void (*seed)(void *data);
    /* a new communication point: draw what is random, then update_outputs */
    void (*sample)(void *data);
    /* outputs at the current state and inputs */
    void (*update_outputs)(void *data);
    /* one communication step [t0, t0 + h] with finite inputs: 0, or 1 with a message (then
     * the data is unchanged) */
    int (*do_step)(void *data, double t0, double h, char *message, size_t size);
    /* the plant's own state beyond its variables (continuous state, noise), as doubles */
    size_t state_count;
    void (*save_state)(const void *data, double *state);
    /* the first inadmissible part of a saved state, or NULL; then load it */
    const char *(*invalid_state)(const double *state);
    void (*load_state)(void *data, const double *state);
} PlantModel;

extern const PlantModel PLANT_MODEL;

/* plant_model.c: the FmuModel functions every plant shares */
void plant_preview(void *data, double start_time);
int plant_initialize(void *data, double start_time, const FmuLog *log, char *message,
                     size_t size);
int plant_step(void *data, double t0, double h, char *message, size_t size);
void plant_inputs_changed(void *data, double time);
size_t plant_state_count(const void *data);
int plant_get_state(const void *data, double *state, size_t capacity, size_t *count);
int plant_check_state(const void *proposal, const double *state, size_t count, char *message,
                      size_t size);
int plant_restore(void *data, const void *proposal, double time, const double *state,
                  size_t count, char *message, size_t size);

/* FMU_MODEL of a plant: its identifier, GUID, data size (with the cache) and variable table */
#define PLANT_FMU_MODEL(name, guid, data_size, variables, n_variables)                           \
    {(name),           (guid),         (guid),               (data_size),         (variables),    \
     (n_variables),    NULL,           NULL,                 NULL,                                \
     plant_preview,    plant_initialize, plant_step,         plant_inputs_changed,                \
     plant_state_count, plant_get_state, plant_check_state, plant_restore}

/* For the models' do_step: 1 with the message when a step of h needs more than
 * PLANT_MAX_SUBSTEPS internal steps of h_internal (a positive but absurdly small h_internal
 * would hang the host), else 0; and the message of a state that became non-finite at
 * bad_time in the step from t0 (returns 1). */
#define PLANT_MAX_SUBSTEPS 100000000.0
int plant_too_many_substeps(double h, double h_internal, char *message, size_t size);
int plant_state_failed(double bad_time, double t0, char *message, size_t size);

#endif /* PLANT_MODEL_H */
