/*
 * neurofmu_contract.c — the core's binary contract, as data: the size and every field offset
 * of the structs a binding passes (neurofmu_sizes, neurofmu_design, neurofmu_output_layout)
 * and the value of every enumeration constant. The Python binding (native_core.py) compares
 * its ctypes mirror with this table when it loads the library and refuses a mismatch, so a
 * field added, removed or reordered on one side only is an error, not silent corruption.
 */
#include <stddef.h>

#include "neurofmu_core.h"

#define SIZE(type) {"sizeof " #type, sizeof(type)}
#define FIELD(type, field) {#type "." #field, offsetof(type, field)}
#define CONSTANT(name) {#name, (size_t)(name)}

static const neurofmu_contract_entry CONTRACT[] = {
    SIZE(neurofmu_sizes),
    FIELD(neurofmu_sizes, n),
    FIELD(neurofmu_sizes, n_constraints),
    FIELD(neurofmu_sizes, history_capacity),
    SIZE(neurofmu_design),
    FIELD(neurofmu_design, mode),
    FIELD(neurofmu_design, compensator),
    FIELD(neurofmu_design, level),
    FIELD(neurofmu_design, inverse_method),
    FIELD(neurofmu_design, series_parallel),
    FIELD(neurofmu_design, learning),
    FIELD(neurofmu_design, identifier_uses_dx),
    FIELD(neurofmu_design, qp_on_input),
    FIELD(neurofmu_design, substeps),
    FIELD(neurofmu_design, r),
    FIELD(neurofmu_design, dead_zone_threshold),
    FIELD(neurofmu_design, boundary_layer),
    FIELD(neurofmu_design, difference_interval),
    FIELD(neurofmu_design, inverse_threshold),
    FIELD(neurofmu_design, a_matrix),
    FIELD(neurofmu_design, act_a),
    FIELD(neurofmu_design, act_b),
    FIELD(neurofmu_design, act_c),
    FIELD(neurofmu_design, k1p),
    FIELD(neurofmu_design, k2p),
    FIELD(neurofmu_design, w1_0),
    FIELD(neurofmu_design, w2_0),
    FIELD(neurofmu_design, kp),
    FIELD(neurofmu_design, kd),
    FIELD(neurofmu_design, lambda_outer),
    FIELD(neurofmu_design, sliding_gain),
    FIELD(neurofmu_design, local_optimal_gain),
    FIELD(neurofmu_design, local_optimal_weight),
    FIELD(neurofmu_design, r4),
    FIELD(neurofmu_design, a0),
    FIELD(neurofmu_design, b0),
    FIELD(neurofmu_design, input_bound),
    FIELD(neurofmu_design, torque_limit),
    SIZE(neurofmu_output_layout),
    FIELD(neurofmu_output_layout, u),
    FIELD(neurofmu_output_layout, x_hat),
    FIELD(neurofmu_output_layout, u1),
    FIELD(neurofmu_output_layout, u2),
    FIELD(neurofmu_output_layout, identification_error),
    FIELD(neurofmu_output_layout, tracking_error),
    FIELD(neurofmu_output_layout, dead_zone_active),
    FIELD(neurofmu_output_layout, w2_distance),
    FIELD(neurofmu_output_layout, w2phi_condition),
    FIELD(neurofmu_output_layout, w1),
    FIELD(neurofmu_output_layout, w2),
    FIELD(neurofmu_output_layout, position_error),
    FIELD(neurofmu_output_layout, qp_exitflag),
    FIELD(neurofmu_output_layout, delta_star),
    FIELD(neurofmu_output_layout, status_flags),
    FIELD(neurofmu_output_layout, count),
    FIELD(neurofmu_output_layout, fmu_count),
    CONSTANT(NEUROFMU_OK),
    CONSTANT(NEUROFMU_E_ARGUMENT),
    CONSTANT(NEUROFMU_E_DESIGN),
    CONSTANT(NEUROFMU_E_INPUT),
    CONSTANT(NEUROFMU_E_DIVERGED),
    CONSTANT(NEUROFMU_E_HISTORY),
    CONSTANT(NEUROFMU_E_STATE),
    CONSTANT(NEUROFMU_E_MEMORY),
    CONSTANT(NEUROFMU_E_UNSUPPORTED),
    CONSTANT(NEUROFMU_E_NOT_READY),
    CONSTANT(NEUROFMU_MODE_IDENTIFY),
    CONSTANT(NEUROFMU_MODE_CONTROL),
    CONSTANT(NEUROFMU_COMP_PD),
    CONSTANT(NEUROFMU_COMP_EXACT),
    CONSTANT(NEUROFMU_COMP_APPROXIMATE),
    CONSTANT(NEUROFMU_COMP_SLIDING),
    CONSTANT(NEUROFMU_COMP_LOCAL_OPTIMAL),
    CONSTANT(NEUROFMU_COMP_NONE),
    CONSTANT(NEUROFMU_LEVEL_POSITION),
    CONSTANT(NEUROFMU_LEVEL_VELOCITY),
    CONSTANT(NEUROFMU_INVERSE_CUTOFF),
    CONSTANT(NEUROFMU_INVERSE_DAMPED),
    CONSTANT(NEUROFMU_INVERSE_PSEUDO),
};

size_t neurofmu_core_contract(const neurofmu_contract_entry **entries) {
    *entries = CONTRACT;
    return sizeof CONTRACT / sizeof CONTRACT[0];
}
