/*
 * fmu_model.h — the model interface of every C FMU neurofmu builds.
 *
 * fmi2_cosim.c implements every FMI 2.0 co-simulation entry point once, against this interface
 * (the pattern of the Modelica Reference-FMUs: the plumbing written once, one model file per
 * FMU). A model file defines FMU_MODEL and no fmi2* function; its variable table is generated
 * from the FMU's Python variable table by its build.
 *
 * The model's data is one block the plumbing allocates with the host's allocateMemory, zeroes
 * and fills with the start values. Every variable is a double at its offset in that block
 * (Integers and Booleans are stored exactly as doubles). The plumbing owns the FMI state
 * machine, the time, the argument checks, the parameter rules and the saved-state format;
 * the model owns the maths.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef enum { FMU_REAL = 0, FMU_INTEGER = 1, FMU_BOOLEAN = 2 } FmuType;
typedef enum { FMU_INPUT = 0, FMU_OUTPUT = 1, FMU_PARAMETER = 2, FMU_CONSTANT = 3 } FmuCausality;

/* Admissibility rules the plumbing enforces on a parameter whenever it is set or restored. */
typedef enum {
    FMU_RULE_ANY = 0,
    FMU_RULE_POSITIVE,
    FMU_RULE_NONNEGATIVE,
    FMU_RULE_FINITE,
    FMU_RULE_NOT_NAN,
    FMU_RULE_NONNEGATIVE_OR_INF
} FmuRule;

typedef struct {
    const char *name;
    fmi2ValueReference vr;
    FmuType type;
    FmuCausality causality;
    FmuRule rule;
    size_t offset; /* of the value (a double) in the model data */
    double start;
} FmuVariable;

/* Where a model reports (the plumbing forwards to the host's logger). */
typedef struct {
    void (*log)(void *context, fmi2Status status, const char *category, const char *message);
    void *context;
} FmuLog;

/* Every function returning int returns 0 on success, or 1 with the reason in message (and
 * then has changed nothing). Optional functions may be NULL. */
typedef struct {
    const char *name; /* the model identifier, used in messages */
    const char *guid;
    /* who may restore a saved state: the GUID, or a name that FMUs of one interface and one
     * model share (both controller FMUs: a state of one restores into the other) */
    const char *state_identity;
    size_t data_size;
    const FmuVariable *variables; /* sorted by value reference */
    size_t n_variables;
    /* after the start values are set, with the host's memory functions (optional) */
    int (*create)(void *data, const fmi2CallbackFunctions *functions);
    void (*destroy)(void *data); /* optional */
    /* back to "instantiated", after fmi2Reset restored the start values (optional) */
    void (*clear)(void *data);
    /* outputs from the parameters before initialization, at the start time (optional) */
    void (*preview)(void *data, double start_time);
    /* fmi2ExitInitializationMode, with every parameter within its rule */
    int (*initialize)(void *data, double start_time, const FmuLog *log, char *message,
                      size_t size);
    /* one communication step [t0, t0 + h], h > 0, with finite inputs */
    int (*step)(void *data, double t0, double h, char *message, size_t size);
    /* outputs after inputs were set between steps: direct feedthrough (optional) */
    void (*inputs_changed)(void *data, double time);
    /* the model's own state beyond the variables, as doubles (saved-state format) */
    size_t (*state_count)(const void *data);
    int (*get_state)(const void *data, double *state, size_t capacity, size_t *count);
    /* why a saved state (`proposal`: a copy of the data holding its variable values, `state`:
     * count doubles from get_state) is not admissible, checked when it is de-serialized
     * (optional: restore checks too) */
    int (*check_state)(const void *proposal, const double *state, size_t count, char *message,
                       size_t size);
    /* restore: `proposal` is a copy of the data holding the restored variable values; check
     * it and `state` (count doubles from get_state) and, when admissible, make `data` the
     * restored model (the plumbing then writes the variable values into it) */
    int (*restore)(void *data, const void *proposal, double time, const double *state,
                   size_t count, char *message, size_t size);
} FmuModel;

extern const FmuModel FMU_MODEL;

/* The value of variable `index` of the table in `data`. */
#define FMU_VALUE(data, model, index)                                                            \
    ((double *)((char *)(data) + (model)->variables[(index)].offset))

#endif /* FMU_MODEL_H */
