/*
 * neurofmu_core.c — life cycle, design, state and the per-sample step of the native core
 * (API: neurofmu_core.h). The step is controller_step of fmu_controller/controller.py: the
 * control at t, the identifier over [t, t + dt], the history of (46), then the outputs.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "neurofmu_core_internal.h"

void neurofmu_set_message(neurofmu_core *c, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(c->message, sizeof c->message, format, args);
    va_end(args);
}

static NEUROFMU_INLINE neurofmu_output_layout output_layout(size_t n) {
    neurofmu_output_layout l;
    l.u = 0;
    l.x_hat = n;
    l.u1 = 2 * n;
    l.u2 = 3 * n;
    l.identification_error = 4 * n;
    l.tracking_error = l.identification_error + 1;
    l.dead_zone_active = l.identification_error + 2;
    l.w2_distance = l.identification_error + 3;
    l.w2phi_condition = l.identification_error + 4;
    l.w1 = l.identification_error + 5;
    l.w2 = l.w1 + n * n;
    l.fmu_count = l.w2 + n * n;
    l.position_error = l.fmu_count;
    l.qp_exitflag = l.position_error + 1;
    l.delta_star = l.qp_exitflag + 1;
    l.status_flags = l.delta_star + n;
    l.count = l.status_flags + 1;
    return l;
}

neurofmu_output_layout neurofmu_core_output_layout(size_t n) { return output_layout(n); }

/* ---- memory ------------------------------------------------------------------------------ */

/* Doubles of the scratch area: the identifier's work, or the control's work plus the QP's. */
static size_t scratch_count(size_t n, size_t m) {
    size_t identifier = NEUROFMU_IDENTIFIER_WORK(n);
    size_t control = 7 * n + n * n + (3 * n * n + 2 * n) + 6 * n + (n + m * n + 2 * m);
    return (identifier > control ? identifier : control) + 8;
}

/* Doubles of everything but the scratch. */
static size_t data_count(const neurofmu_sizes *s) {
    size_t n = s->n, nn = n * n, m = s->n_constraints;
    size_t design = 12 * nn + 5 * n + m * n + m;
    size_t state = 2 * n + 2 * nn + s->history_capacity * (n + 1);
    size_t step = (n + 2 * nn) + (5 * n + nn) + n + n; /* new state, control, zeros, x copy */
    size_t outputs = output_layout(n).count;
    return design + state + step + outputs;
}

static int valid_sizes(const neurofmu_sizes *s) {
    const size_t limit = 4096;
    return s != NULL && s->n >= 1 && s->n <= limit && s->n_constraints <= limit &&
           s->history_capacity >= 1 && s->history_capacity <= (size_t)1 << 24;
}

typedef struct {
    neurofmu_core core;
    /* the double area follows, aligned as a double */
    double data[1];
} block_t;

neurofmu_core *neurofmu_core_create(const neurofmu_sizes *sizes, neurofmu_allocate allocate,
                                    neurofmu_release release, int *status) {
    size_t doubles, n, nn, m;
    block_t *block;
    neurofmu_core *c;
    double *p;
    if (!valid_sizes(sizes) || (allocate == NULL) != (release == NULL)) {
        if (status != NULL) {
            *status = NEUROFMU_E_ARGUMENT;
        }
        return NULL;
    }
    n = sizes->n, nn = n * n, m = sizes->n_constraints;
    doubles = data_count(sizes) + scratch_count(n, m);
    block = allocate != NULL ? (block_t *)allocate(1, sizeof(block_t) + doubles * sizeof(double))
                             : (block_t *)calloc(1, sizeof(block_t) + doubles * sizeof(double));
    if (block == NULL) {
        if (status != NULL) {
            *status = NEUROFMU_E_MEMORY;
        }
        return NULL;
    }
    c = &block->core;
    c->sizes = *sizes;
    c->release = release;
    p = block->data;
#define CARVE(field, count) (c->field = p, p += (count))
    CARVE(a_matrix, nn);
    CARVE(act_a, n);
    CARVE(act_b, n);
    CARVE(act_c, n);
    CARVE(k1p, nn);
    CARVE(k2p, nn);
    CARVE(w1_0, nn);
    CARVE(w2_0, nn);
    CARVE(kp, nn);
    CARVE(kd, nn);
    CARVE(lambda_outer, nn);
    CARVE(sliding_gain, nn);
    CARVE(lo_gain, nn);
    CARVE(lo_weight, nn);
    CARVE(r4, nn);
    CARVE(a0, m * n);
    CARVE(b0, m);
    CARVE(input_bound, n);
    CARVE(u_bound, n);
    CARVE(x_hat, n);
    CARVE(w1, nn);
    CARVE(w2, nn);
    CARVE(u_prev, n);
    CARVE(history_t, sizes->history_capacity);
    CARVE(history_x, sizes->history_capacity * n);
    CARVE(step_x_hat, n);
    CARVE(step_w1, nn);
    CARVE(step_w2, nn);
    CARVE(ctl_u, n);
    CARVE(ctl_u1, n);
    CARVE(ctl_u2, n);
    CARVE(ctl_delta_star, n);
    CARVE(ctl_position_error, n);
    CARVE(ctl_inverse, nn);
    CARVE(zeros, n);
    CARVE(spare, n);
    CARVE(step_outputs, output_layout(n).count);
    CARVE(scratch, scratch_count(n, m));
#undef CARVE
    neurofmu_set_message(c, "created; not configured");
    if (status != NULL) {
        *status = NEUROFMU_OK;
    }
    return c;
}

void neurofmu_core_destroy(neurofmu_core *c) {
    if (c == NULL) {
        return;
    }
    neurofmu_qp_destroy(c);
    if (c->release != NULL) {
        c->release(c);
    } else {
        free(c);
    }
}

neurofmu_sizes neurofmu_core_sizes(const neurofmu_core *c) {
    neurofmu_sizes none = {0, 0, 0};
    return c != NULL ? c->sizes : none;
}

const char *neurofmu_core_message(const neurofmu_core *c) {
    return c != NULL ? c->message : "no instance (NULL)";
}

/* ---- design ------------------------------------------------------------------------------ */

/* what copy_array admits in every entry */
enum { FINITE = 0, POSITIVE = 1, BOUND = 2 /* >= 0; 0 or INFINITY = none, kept as INFINITY */ };

static int copy_array(neurofmu_core *c, const char *name, const double *from, size_t count,
                      int rule, double *to) {
    static const char *const reasons[] = {"finite", "finite and > 0", ">= 0 (0 or inf = none)"};
    size_t i;
    if (count == 0) {
        return NEUROFMU_OK;
    }
    if (from == NULL) {
        neurofmu_set_message(c, "design field %s: missing (NULL)", name);
        return NEUROFMU_E_DESIGN;
    }
    for (i = 0; i < count; ++i) {
        int ok = rule == BOUND ? from[i] >= 0.0 /* NaN fails */
                               : isfinite(from[i]) && (rule == FINITE || from[i] > 0.0);
        if (!ok) {
            neurofmu_set_message(c, "design field %s[%zu] = %g: must be %s", name, i, from[i],
                                 reasons[rule]);
            return NEUROFMU_E_DESIGN;
        }
    }
    for (i = 0; i < count; ++i) to[i] = rule == BOUND && from[i] == 0.0 ? INFINITY : from[i];
    return NEUROFMU_OK;
}

static int check_scalar(neurofmu_core *c, const char *name, double value, int strictly) {
    if (!(isfinite(value) && (strictly ? value > 0.0 : value >= 0.0))) {
        neurofmu_set_message(c, "design field %s = %g: must be %s and finite", name, value,
                             strictly ? "> 0" : ">= 0");
        return NEUROFMU_E_DESIGN;
    }
    return NEUROFMU_OK;
}

static int check_choice(neurofmu_core *c, const char *name, int value, int count) {
    if (value < 0 || value >= count) {
        neurofmu_set_message(c, "design field %s = %d: must be in 0..%d", name, value, count - 1);
        return NEUROFMU_E_DESIGN;
    }
    return NEUROFMU_OK;
}

int neurofmu_core_configure(neurofmu_core *c, const neurofmu_design *d) {
    size_t i, n, nn, m;
    int status = NEUROFMU_OK;
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    if (d == NULL) {
        neurofmu_set_message(c, "configure: design is NULL");
        return NEUROFMU_E_ARGUMENT;
    }
    n = c->sizes.n, nn = n * n, m = c->sizes.n_constraints;
#define CHECK(expression)                                                                      \
    do {                                                                                       \
        status = (expression);                                                                 \
        if (status != NEUROFMU_OK) {                                                           \
            c->configured = 0;                                                                 \
            return status;                                                                     \
        }                                                                                      \
    } while (0)
    CHECK(check_choice(c, "mode", d->mode, 2));
    CHECK(check_choice(c, "compensator", d->compensator, 6));
    CHECK(check_choice(c, "level", d->level, 2));
    CHECK(check_choice(c, "inverse_method", d->inverse_method, 3));
    if (d->substeps < 1 || d->substeps > NEUROFMU_MAX_SUBSTEPS) {
        neurofmu_set_message(c, "design field substeps = %d: must be in 1..%d", d->substeps,
                             NEUROFMU_MAX_SUBSTEPS);
        c->configured = 0;
        return NEUROFMU_E_DESIGN;
    }
    CHECK(copy_array(c, "input_bound", d->input_bound, n, BOUND, c->input_bound));
    /* u_i is clipped to min(b_i, torque_limit_i): saturation (3), then the actuator */
    CHECK(copy_array(c, "torque_limit", d->torque_limit, n, BOUND, c->u_bound));
    CHECK(check_scalar(c, "r", d->r, 1));
    CHECK(check_scalar(c, "dead_zone_threshold", d->dead_zone_threshold, 0));
    CHECK(check_scalar(c, "boundary_layer", d->boundary_layer, 0));
    CHECK(check_scalar(c, "difference_interval", d->difference_interval, 0));
    CHECK(check_scalar(c, "inverse_threshold", d->inverse_threshold, 1));
    CHECK(copy_array(c, "a_matrix", d->a_matrix, nn, FINITE, c->a_matrix));
    CHECK(copy_array(c, "act_a", d->act_a, n, POSITIVE, c->act_a));
    CHECK(copy_array(c, "act_b", d->act_b, n, POSITIVE, c->act_b));
    CHECK(copy_array(c, "act_c", d->act_c, n, POSITIVE, c->act_c));
    CHECK(copy_array(c, "k1p", d->k1p, nn, FINITE, c->k1p));
    CHECK(copy_array(c, "k2p", d->k2p, nn, FINITE, c->k2p));
    CHECK(copy_array(c, "w1_0", d->w1_0, nn, FINITE, c->w1_0));
    CHECK(copy_array(c, "w2_0", d->w2_0, nn, FINITE, c->w2_0));
    CHECK(copy_array(c, "kp", d->kp, nn, FINITE, c->kp));
    CHECK(copy_array(c, "kd", d->kd, nn, FINITE, c->kd));
    CHECK(copy_array(c, "lambda_outer", d->lambda_outer, nn, FINITE, c->lambda_outer));
    CHECK(copy_array(c, "sliding_gain", d->sliding_gain, nn, FINITE, c->sliding_gain));
    CHECK(copy_array(c, "local_optimal_gain", d->local_optimal_gain, nn, FINITE, c->lo_gain));
    if (m > 0) {
        CHECK(copy_array(c, "local_optimal_weight", d->local_optimal_weight, nn, FINITE,
                         c->lo_weight));
        CHECK(copy_array(c, "r4", d->r4, nn, FINITE, c->r4));
        CHECK(copy_array(c, "a0", d->a0, m * n, FINITE, c->a0));
        CHECK(copy_array(c, "b0", d->b0, m, FINITE, c->b0));
    }
#undef CHECK
    c->mode = d->mode;
    c->compensator = d->compensator;
    c->level = d->level;
    c->inverse_method = d->inverse_method;
    c->series_parallel = d->series_parallel != 0;
    c->learning = d->learning != 0;
    c->uses_dx = d->identifier_uses_dx != 0;
    c->qp_on_input = d->qp_on_input != 0;
    c->substeps = d->substeps;
    for (i = 0; i < n; ++i) { /* apply_input_limits */
        c->u_bound[i] = c->input_bound[i] < c->u_bound[i] ? c->input_bound[i] : c->u_bound[i];
    }
    c->r = d->r;
    c->dead_zone_threshold = d->dead_zone_threshold;
    c->boundary_layer = d->boundary_layer;
    c->difference_interval = d->difference_interval;
    c->inverse_threshold = d->inverse_threshold;
    if (m > 0) {
        status = neurofmu_qp_create(c);
        if (status != NEUROFMU_OK) {
            c->configured = 0;
            return status;
        }
    }
    c->configured = 1;
    neurofmu_set_message(c, "configured");
    return NEUROFMU_OK;
}

/* ---- state -------------------------------------------------------------------------------- */

int neurofmu_core_reset(neurofmu_core *c, const double *x0) {
    size_t i, n, nn;
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    if (!c->configured) {
        neurofmu_set_message(c, "reset: not configured");
        return NEUROFMU_E_NOT_READY;
    }
    if (x0 == NULL) {
        neurofmu_set_message(c, "reset: x0 is NULL");
        return NEUROFMU_E_ARGUMENT;
    }
    n = c->sizes.n, nn = n * n;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x0[i])) {
            neurofmu_set_message(c, "x0 must be a finite vector of length %zu", n);
            return NEUROFMU_E_INPUT;
        }
    }
    memcpy(c->x_hat, x0, n * sizeof(double));
    memcpy(c->w1, c->w1_0, nn * sizeof(double));
    memcpy(c->w2, c->w2_0, nn * sizeof(double));
    memset(c->u_prev, 0, n * sizeof(double));
    c->time = 0.0;
    c->history_length = 0;
    c->ready = 1;
    return NEUROFMU_OK;
}

size_t neurofmu_core_state_capacity(const neurofmu_core *c) {
    size_t n;
    if (c == NULL) {
        return 0;
    }
    n = c->sizes.n;
    return 2 * n + 2 * n * n + 2 + c->sizes.history_capacity * (n + 1);
}

size_t neurofmu_core_state_count(const neurofmu_core *c) {
    size_t n;
    if (c == NULL) {
        return 0;
    }
    n = c->sizes.n;
    return 2 * n + 2 * n * n + 2 + c->history_length * (n + 1);
}

int neurofmu_core_get_state(const neurofmu_core *c, double *state, size_t capacity,
                            size_t *count) {
    size_t n, nn, need, length;
    double *p;
    if (c == NULL || state == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    need = neurofmu_core_state_count(c);
    if (count != NULL) {
        *count = need;
    }
    if (capacity < need) {
        return NEUROFMU_E_ARGUMENT;
    }
    n = c->sizes.n, nn = n * n, length = c->history_length;
    p = state;
    memcpy(p, c->x_hat, n * sizeof(double)), p += n;
    memcpy(p, c->w1, nn * sizeof(double)), p += nn;
    memcpy(p, c->w2, nn * sizeof(double)), p += nn;
    memcpy(p, c->u_prev, n * sizeof(double)), p += n;
    *p++ = c->time;
    *p++ = (double)length;
    memcpy(p, c->history_t, length * sizeof(double)), p += length;
    memcpy(p, c->history_x, length * n * sizeof(double));
    return NEUROFMU_OK;
}

int neurofmu_core_set_state(neurofmu_core *c, const double *state, size_t count) {
    size_t n, nn, fixed, i, length;
    double raw_length;
    const double *p;
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    if (state == NULL) {
        neurofmu_set_message(c, "set_state: state is NULL");
        return NEUROFMU_E_ARGUMENT;
    }
    n = c->sizes.n, nn = n * n;
    fixed = 2 * n + 2 * nn + 2;
    if (count < fixed) {
        neurofmu_set_message(c, "set_state: %zu values, at least %zu expected", count, fixed);
        return NEUROFMU_E_STATE;
    }
    raw_length = state[fixed - 1];
    if (!(raw_length >= 0.0 && raw_length <= (double)c->sizes.history_capacity) ||
        raw_length != floor(raw_length)) {
        neurofmu_set_message(c, "set_state: history length %g not an integer in 0..%zu",
                             raw_length, c->sizes.history_capacity);
        return NEUROFMU_E_HISTORY;
    }
    length = (size_t)raw_length;
    if (count != fixed + length * (n + 1)) {
        neurofmu_set_message(c, "set_state: %zu values, %zu expected for a history of %zu",
                             count, fixed + length * (n + 1), length);
        return NEUROFMU_E_STATE;
    }
    for (i = 0; i < count; ++i) {
        if (!isfinite(state[i])) {
            neurofmu_set_message(c, "set_state: value %zu is not finite", i);
            return NEUROFMU_E_STATE;
        }
    }
    p = state + fixed;
    for (i = 1; i < length; ++i) {
        if (!(p[i] > p[i - 1])) {
            neurofmu_set_message(c, "set_state: history_t must be strictly increasing");
            return NEUROFMU_E_STATE;
        }
    }
    p = state;
    memcpy(c->x_hat, p, n * sizeof(double)), p += n;
    memcpy(c->w1, p, nn * sizeof(double)), p += nn;
    memcpy(c->w2, p, nn * sizeof(double)), p += nn;
    memcpy(c->u_prev, p, n * sizeof(double)), p += n;
    c->time = *p++;
    ++p;
    c->history_length = length;
    memcpy(c->history_t, p, length * sizeof(double)), p += length;
    memcpy(c->history_x, p, length * n * sizeof(double));
    c->ready = 1;
    return NEUROFMU_OK;
}

/* ---- the sample -------------------------------------------------------------------------- */

static const char *const INPUT_NAMES[NEUROFMU_IN_BLOCKS] = {"x", "dx", "x_ref", "dx_ref",
                                                            "u_excitation", "q", "q_ref"};

/* c is not NULL (checked by the entry points, which read n from it) */
static NEUROFMU_INLINE int check_call(neurofmu_core *c, size_t n, const double *inputs,
                                      const double *outputs) {
    size_t i;
    if (inputs == NULL || outputs == NULL) {
        neurofmu_set_message(c, "inputs or outputs is NULL");
        return NEUROFMU_E_ARGUMENT;
    }
    if (!c->configured || !c->ready) {
        neurofmu_set_message(c, "not %s", c->configured ? "initialised (reset or set_state)"
                                                         : "configured");
        return NEUROFMU_E_NOT_READY;
    }
    for (i = 0; i < NEUROFMU_IN_BLOCKS * n; ++i) {
        if (!isfinite(inputs[i])) {
            neurofmu_set_message(c, "input %s[%zu] is not finite (%g)", INPUT_NAMES[i / n],
                                 i % n + 1, inputs[i]);
            return NEUROFMU_E_INPUT;
        }
    }
    return NEUROFMU_OK;
}

static neurofmu_control control_buffers(neurofmu_core *c) {
    neurofmu_control ctl;
    ctl.u = c->ctl_u;
    ctl.u1 = c->ctl_u1;
    ctl.u2 = c->ctl_u2;
    ctl.delta_star = c->ctl_delta_star;
    ctl.position_error = c->ctl_position_error;
    ctl.w2phi_inverse = c->ctl_inverse;
    ctl.condition = 0.0;
    ctl.qp_exitflag = 0;
    return ctl;
}

/* ‖a − b‖ (b may be NULL for ‖a‖), scaled so that it overflows only when the result does */
static NEUROFMU_INLINE double distance(size_t count, const double *a, const double *b) {
    double scale = 0.0, s = 0.0;
    neurofmu_divisor divisor;
    size_t i;
    for (i = 0; i < count; ++i) {
        double e = fabs(b != NULL ? a[i] - b[i] : a[i]);
        scale = e > scale ? e : scale;
    }
    if (scale == 0.0 || !isfinite(scale)) {
        return scale;
    }
    divisor = neurofmu_divisor_of(scale);
    for (i = 0; i < count; ++i) {
        double e = neurofmu_divide(b != NULL ? a[i] - b[i] : a[i], divisor);
        s += e * e;
    }
    return scale * sqrt(s);
}

static NEUROFMU_INLINE void write_outputs(const neurofmu_core *c, size_t n,
                                          const neurofmu_control *ctl, const double *x_hat,
                                          const double *w1, const double *w2, int dead_zone,
                                          double error, double *out) {
    size_t nn = n * n;
    neurofmu_output_layout l = output_layout(n);
    memcpy(out + l.u, ctl->u, n * sizeof(double));
    memcpy(out + l.x_hat, x_hat, n * sizeof(double));
    memcpy(out + l.u1, ctl->u1, n * sizeof(double));
    memcpy(out + l.u2, ctl->u2, n * sizeof(double));
    out[l.identification_error] = error;
    out[l.tracking_error] = distance(n, ctl->delta_star, NULL);
    out[l.dead_zone_active] = dead_zone ? 1.0 : 0.0;
    out[l.w2_distance] = distance(nn, w2, c->w2_0);
    out[l.w2phi_condition] = ctl->condition;
    memcpy(out + l.w1, w1, nn * sizeof(double));
    memcpy(out + l.w2, w2, nn * sizeof(double));
    out[l.position_error] = distance(n, ctl->position_error, NULL);
    out[l.qp_exitflag] = (double)ctl->qp_exitflag;
    memcpy(out + l.delta_star, ctl->delta_star, n * sizeof(double));
    out[l.status_flags] = 0.0;
}

/* the name of output entry i (for messages) */
static const char *output_name(size_t i, size_t n) {
    static const char *const vectors[] = {"u", "x_hat", "u1", "u2"};
    static const char *const scalars[] = {"identification_error", "tracking_error",
                                          "dead_zone_active", "w2_distance", "w2phi_condition"};
    neurofmu_output_layout l = output_layout(n);
    if (i < l.identification_error) {
        return vectors[i / n];
    }
    if (i < l.w1) {
        return scalars[i - l.identification_error];
    }
    if (i < l.w2) {
        return "w1";
    }
    if (i < l.fmu_count) {
        return "w2";
    }
    return i == l.position_error ? "position_error" : i == l.qp_exitflag ? "qp_exitflag"
                                                                         : "delta_star";
}

/* every output finite except w2phi_condition, which may be +inf (a singular W2φ) */
static NEUROFMU_INLINE int check_outputs(neurofmu_core *c, size_t n, const double *out) {
    size_t i;
    neurofmu_output_layout l = output_layout(n);
    for (i = 0; i < l.count; ++i) {
        if (i == l.w2phi_condition ? isnan(out[i]) : !isfinite(out[i])) {
            neurofmu_set_message(c, "output %s would not be finite; step rejected",
                                 output_name(i, n));
            return NEUROFMU_E_DIVERGED;
        }
    }
    return NEUROFMU_OK;
}
/* Check the staged outputs and copy them to the caller's array only when they pass: a rejected
 * sample leaves the caller's outputs as they were (they may be the values a host reads). */
static NEUROFMU_INLINE int publish_outputs(neurofmu_core *c, size_t n, double *outputs) {
    int status = check_outputs(c, n, c->step_outputs);
    if (status == NEUROFMU_OK) {
        memcpy(outputs, c->step_outputs, output_layout(n).count * sizeof(double));
    }
    return status;
}

static NEUROFMU_INLINE int core_outputs(size_t n, neurofmu_core *c, const double *inputs,
                                        double *outputs) {
    size_t i;
    neurofmu_control ctl;
    double d2 = 0.0;
    int status = check_call(c, n, inputs, outputs);
    if (status != NEUROFMU_OK) {
        return status;
    }
    ctl = control_buffers(c);
    status = neurofmu_compute_control(c, inputs, &ctl, c->scratch);
    if (status != NEUROFMU_OK) {
        return status;
    }
    for (i = 0; i < n; ++i) {
        double e = c->x_hat[i] - inputs[NEUROFMU_IN_X * n + i];
        d2 += e * e;
    }
    write_outputs(c, n, &ctl, c->x_hat, c->w1, c->w2, d2 <= c->dead_zone_threshold, sqrt(d2),
                  c->step_outputs);
    return publish_outputs(c, n, outputs);
}

int neurofmu_core_outputs(neurofmu_core *c, const double *inputs, double *outputs) {
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    NEUROFMU_DISPATCH_N(c->sizes.n, core_outputs, c, inputs, outputs)
}

static NEUROFMU_INLINE int core_step(size_t n, neurofmu_core *c, const double *inputs, double dt,
                                     double *outputs) {
    size_t nn = n * n, keep = 0, new_length = 0;
    const double *x;
    neurofmu_control ctl;
    int status, dead_zone = 0, approximate;
    double error = 0.0;
    status = check_call(c, n, inputs, outputs);
    if (status != NEUROFMU_OK) {
        return status;
    }
    if (!(isfinite(dt) && dt > 0.0)) {
        neurofmu_set_message(c, "dt must be finite and > 0, got %g", dt);
        return NEUROFMU_E_INPUT;
    }
    x = inputs + NEUROFMU_IN_X * n;
    approximate = c->compensator == NEUROFMU_COMP_APPROXIMATE;
    if (approximate) { /* the samples (46) needs next time: _next_history */
        size_t total = c->history_length + 1; /* the history and the sample (t, x) */
        keep = total - 1;
        if (c->difference_interval > 0.0) {
            double next_query = c->time + dt - c->difference_interval;
            while (keep > 0 &&
                   (keep < c->history_length ? c->history_t[keep] : c->time) > next_query) {
                --keep;
            }
        }
        new_length = total - keep;
        if (new_length > c->sizes.history_capacity) {
            neurofmu_set_message(c,
                                 "the difference history (46) needs %zu samples, capacity %zu "
                                 "(difference_interval / dt too large)",
                                 new_length, c->sizes.history_capacity);
            return NEUROFMU_E_HISTORY;
        }
    }
    ctl = control_buffers(c);
    status = neurofmu_compute_control(c, inputs, &ctl, c->scratch);
    if (status != NEUROFMU_OK) {
        return status;
    }
    memcpy(c->step_x_hat, c->x_hat, n * sizeof(double));
    memcpy(c->step_w1, c->w1, nn * sizeof(double));
    memcpy(c->step_w2, c->w2, nn * sizeof(double));
    status = neurofmu_identifier_advance(
        c, c->step_x_hat, c->step_w1, c->step_w2, x, ctl.u,
        c->uses_dx ? inputs + NEUROFMU_IN_DX * n : c->zeros, dt, c->scratch, &dead_zone, &error);
    if (status != NEUROFMU_OK) {
        return status;
    }
    write_outputs(c, n, &ctl, c->step_x_hat, c->step_w1, c->step_w2, dead_zone, error,
                  c->step_outputs);
    status = publish_outputs(c, n, outputs);
    if (status != NEUROFMU_OK) {
        return status;
    }
    /* commit */
    memcpy(c->x_hat, c->step_x_hat, n * sizeof(double));
    memcpy(c->w1, c->step_w1, nn * sizeof(double));
    memcpy(c->w2, c->step_w2, nn * sizeof(double));
    memcpy(c->u_prev, ctl.u, n * sizeof(double));
    if (approximate) {
        size_t old = c->history_length;
        if (keep > 0 && keep < old) {
            memmove(c->history_t, c->history_t + keep, (old - keep) * sizeof(double));
            memmove(c->history_x, c->history_x + keep * n, (old - keep) * n * sizeof(double));
        }
        c->history_t[new_length - 1] = c->time;
        memcpy(c->history_x + (new_length - 1) * n, x, n * sizeof(double));
        c->history_length = new_length;
    }
    c->time += dt;
    return NEUROFMU_OK;
}

int neurofmu_core_step(neurofmu_core *c, const double *inputs, double dt, double *outputs) {
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    NEUROFMU_DISPATCH_N(c->sizes.n, core_step, c, inputs, dt, outputs)
}

int neurofmu_core_bind(neurofmu_core *c, const double *inputs, const double *dt,
                       double *outputs) {
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    if (inputs == NULL || dt == NULL || outputs == NULL) {
        neurofmu_set_message(c, "inputs, dt or outputs is NULL");
        return NEUROFMU_E_ARGUMENT;
    }
    c->bound_inputs = inputs, c->bound_dt = dt, c->bound_outputs = outputs;
    return NEUROFMU_OK;
}

int neurofmu_core_step_bound(neurofmu_core *c) {
    if (c == NULL) {
        return NEUROFMU_E_ARGUMENT;
    }
    if (c->bound_inputs == NULL) {
        neurofmu_set_message(c, "no arrays bound (neurofmu_core_bind)");
        return NEUROFMU_E_NOT_READY;
    }
    return neurofmu_core_step(c, c->bound_inputs, *c->bound_dt, c->bound_outputs);
}
