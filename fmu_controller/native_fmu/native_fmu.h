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

#endif /* NEUROFMU_NATIVE_FMU_H */
