/*
 * native_fmu.h — NeuroControllerNative.fmu: the model file on the FMU kit's plumbing.
 *
 * The FMI 2.0 entry points are fmukit's fmi2_cosim.c, written once for every C FMU against
 * fmu_model.h; native_model.c defines FMU_MODEL: it maps the variable values onto the native
 * core (fmu_controller/csrc/neurofmu_core.h) and the design-time solvers (native_design.h).
 *
 * The model data is a ControllerData (native_variables.h, generated from
 * fmu_controller/variables.py): every variable value in one array of doubles indexed by value
 * reference (Integers and Booleans stored exactly as doubles), then the model. No global
 * mutable state: everything is in the instance.
 */
#ifndef NEUROFMU_NATIVE_FMU_H
#define NEUROFMU_NATIVE_FMU_H

#include "fmu_model.h"

typedef struct NativeModel NativeModel;

/* The parameter rules of fmu_controller.variables.PARAMETER_RULES (the generated NV_RULES). */
typedef enum {
    NV_RULE_CHOICE,
    NV_RULE_INTEGER_RANGE,
    NV_RULE_FINITE_VECTOR,
    NV_RULE_POSITIVE_VECTOR,
    NV_RULE_NONNEGATIVE_SCALAR,
    NV_RULE_POSITIVE_SCALAR,
    NV_RULE_BOUND
} NativeRuleKind;

typedef struct {
    const char *name;    /* the parameter group */
    unsigned vr, size;   /* its first value reference and its number of values */
    NativeRuleKind kind;
    int count;           /* choices, or the upper end of the integer range */
    const char *choices; /* the allowed values of a choice, for the message */
} NativeRule;

#endif /* NEUROFMU_NATIVE_FMU_H */
