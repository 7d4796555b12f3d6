/*
 * native_fmu.h — NeuroControllerNative.fmu: the FMI 2.0 plumbing and the model code.
 *
 * In the style of the Modelica Reference-FMUs the FMI plumbing (fmi2_plumbing.c: argument and
 * state checks, variable access by value reference, logging, FMU-state snapshots and their
 * serialisation) is written once and knows the model only through the functions declared
 * here; the model code (native_model.c) maps the variable values onto the native core
 * (fmu_controller/csrc/neurofmu_core.h) and the design-time solvers (native_design.h).
 *
 * Every variable value lives in one array of doubles indexed by value reference (Integers and
 * Booleans are stored exactly as doubles); the table NV_TABLE of the generated header
 * native_variables.h (from fmu_controller/variables.py) gives each value reference its name,
 * type, causality and start value. No global mutable state: everything is in the instance.
 */
#ifndef NEUROFMU_NATIVE_FMU_H
#define NEUROFMU_NATIVE_FMU_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef enum { NV_REAL = 0, NV_INTEGER = 1, NV_BOOLEAN = 2 } NativeType;
typedef enum { NV_INPUT = 0, NV_OUTPUT = 1, NV_PARAMETER = 2, NV_CONSTANT = 3 } NativeCausality;

typedef struct {
    const char *name;
    NativeType type;
    NativeCausality causality;
    double start;
} NativeVariable;

/* Phases of the FMI 2.0 co-simulation state machine (bit masks for the allowed-phase checks). */
typedef enum {
    PHASE_INSTANTIATED = 1 << 0,
    PHASE_INITIALIZATION = 1 << 1,
    PHASE_STEP_COMPLETE = 1 << 2,
    PHASE_TERMINATED = 1 << 3,
    PHASE_ERROR = 1 << 4 /* exitInitializationMode failed: only get, reset, free, state */
} Phase;

typedef struct NativeModel NativeModel;

/* Log sink the model reports through (the plumbing forwards to the FMI logger). */
typedef struct {
    void (*log)(void *context, fmi2Status status, const char *category, const char *message);
    void *context;
} NativeLog;

/* ---- model code (native_model.c) ---------------------------------------------------------- */

/* Allocate the model (the native core is created at initialisation); NULL on failure. */
NativeModel *native_model_create(const fmi2CallbackFunctions *functions);
void native_model_destroy(NativeModel *model);

/* Validate the parameters of `values`, derive the design, reset the core to x̂ = x and write the
 * initial outputs into `values`. 0 = OK; otherwise the reason is written into message. */
int native_model_initialize(NativeModel *model, double *values, const NativeLog *log,
                            char *message, size_t size);

/* One communication step of size h from the inputs in `values`; writes the outputs. On failure
 * nothing changes (state and outputs) and message says why. */
int native_model_step(NativeModel *model, double *values, double h, char *message, size_t size);

/* Doubles of the model's internal state (core state: x̂, W1, W2, history, ...). */
size_t native_model_state_count(const NativeModel *model);
int native_model_get_state(const NativeModel *model, double *state, size_t capacity,
                           size_t *count);

/* Re-derive the design from the parameters in `values` and restore `state` (from
 * native_model_get_state of an instance of the same FMU); all or nothing. */
int native_model_restore(NativeModel *model, const double *values, const double *state,
                         size_t count, char *message, size_t size);

/* Forget the core (back to "not initialised"), as after instantiation. */
void native_model_clear(NativeModel *model);

#endif /* NEUROFMU_NATIVE_FMU_H */
