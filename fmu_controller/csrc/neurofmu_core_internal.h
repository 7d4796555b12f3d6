/*
 * neurofmu_core_internal.h — the instance layout and the functions shared by the core's
 * source files (not part of the API: see neurofmu_core.h).
 */
#ifndef NEUROFMU_CORE_INTERNAL_H
#define NEUROFMU_CORE_INTERNAL_H

#include <math.h>

#include "neurofmu_core.h"

/* A small helper the compiler must inline (so that a constant n reaches its loops). */
#if defined(__GNUC__)
#define NEUROFMU_INLINE inline __attribute__((always_inline))
#else
#define NEUROFMU_INLINE inline
#endif
/*
 * The per-sample entry points (neurofmu_core_step, neurofmu_compute_control, the identifier and
 * the robust inverse) are compiled for each n ≤ 8 with n a constant as well as for any n: with a
 * constant the compiler lays the short loops out flat and vectorizes them. It is the same source
 * and the same operations in the same order, so every n gets the same results either way.
 * NEUROFMU_DISPATCH_N(n, kernel, ...) returns kernel(n, ...) with n a constant when it is ≤ 8.
 */
#define NEUROFMU_DISPATCH_N(n, kernel, ...)                                                    \
    switch (n) {                                                                               \
    case 1: return kernel(1, __VA_ARGS__);                                                     \
    case 2: return kernel(2, __VA_ARGS__);                                                     \
    case 3: return kernel(3, __VA_ARGS__);                                                     \
    case 4: return kernel(4, __VA_ARGS__);                                                     \
    case 5: return kernel(5, __VA_ARGS__);                                                     \
    case 6: return kernel(6, __VA_ARGS__);                                                     \
    case 7: return kernel(7, __VA_ARGS__);                                                     \
    case 8: return kernel(8, __VA_ARGS__);                                                     \
    default: return kernel(n, __VA_ARGS__);                                                    \
    }

/* Division of many entries by one scale > 0 as products: d = neurofmu_divisor_of(scale) once,
 * then neurofmu_divide(x, d) = (x·pre)·post per entry, x/scale to rounding. pre is 1, or an
 * exact power of two for a scale so small that 1/scale would overflow; post = 1/(scale·pre)
 * (for a scale up to DBL_MAX it keeps 50 significant bits). */
typedef struct {
    double pre, post;
} neurofmu_divisor;
static NEUROFMU_INLINE neurofmu_divisor neurofmu_divisor_of(double scale) {
    neurofmu_divisor d;
    d.pre = scale < 0x1p-1000 ? 0x1p1000 : 1.0;
    d.post = 1.0 / (scale * d.pre);
    return d;
}
static NEUROFMU_INLINE double neurofmu_divide(double x, neurofmu_divisor d) {
    return x * d.pre * d.post;
}

#define NEUROFMU_MESSAGE_LENGTH 256
#define NEUROFMU_MAX_SUBSTEPS 10000

struct neurofmu_core {
    neurofmu_sizes sizes;
    neurofmu_release release;
    int configured; /* configure succeeded */
    int ready;      /* a state was set (reset or set_state) */
    char message[NEUROFMU_MESSAGE_LENGTH];

    /* design (copied by configure) */
    int mode, compensator, level, inverse_method, series_parallel, learning, uses_dx,
        qp_on_input, substeps;
    double r, dead_zone_threshold, boundary_layer,
        difference_interval, inverse_threshold;
    double *a_matrix, *act_a, *act_b, *act_c, *k1p, *k2p, *w1_0, *w2_0, *kp, *kd,
        *lambda_outer, *sliding_gain, *lo_gain, *lo_weight, *r4, *a0, *b0;
    double *input_bound; /* b_i of γ (3), n */
    double *u_bound;     /* min(input_bound_i, torque_limit_i): the bound u_i is clipped to */

    /* state */
    double *x_hat, *w1, *w2, *u_prev;
    double time;
    size_t history_length;
    double *history_t, *history_x; /* capacity entries; history_x row by row */

    /* the step's candidate state and control parts (committed only on success) */
    double *step_x_hat, *step_w1, *step_w2;
    double *ctl_u, *ctl_u1, *ctl_u2, *ctl_delta_star, *ctl_position_error, *ctl_inverse;
    double *zeros, *spare;
    double *step_outputs; /* the sample's outputs, copied to the caller's only on success */
    const double *bound_inputs, *bound_dt; /* neurofmu_core_bind (NULL: none) */
    double *bound_outputs;

    /* scratch (per step, preallocated) */
    double *scratch;
    void *qp; /* the QP solver's workspace (neurofmu_qp.c), NULL when m = 0 */
};

/* What the control part of a sample produced (compute_control of the Python reference). */
typedef struct {
    double *u, *u1, *u2, *delta_star, *position_error, *w2phi_inverse;
    double condition;
    int qp_exitflag;
} neurofmu_control;

/* shared by neurofmu_identifier.c and neurofmu_control.c: (4), (5), (3) and y = M v */
static NEUROFMU_INLINE double neurofmu_logistic(double z) {
    /* 1 / (1 + e^(−z)) without overflow */
    if (z >= 0.0) {
        return 1.0 / (1.0 + exp(-z));
    }
    {
        double e = exp(z);
        return e / (1.0 + e);
    }
}

static NEUROFMU_INLINE void neurofmu_activations(const neurofmu_core *c, size_t n, const double *z,
                                                 double *sigma, double *phi) {
    size_t i;
    for (i = 0; i < n; ++i) {
        double l = c->act_a[i] * neurofmu_logistic(c->act_b[i] * z[i]);
        sigma[i] = l - c->act_c[i]; /* (4) */
        phi[i] = l + c->act_c[i];   /* (5) */
    }
}

static NEUROFMU_INLINE double neurofmu_saturate(double value, double bound) {
    /* γ (3) per entry; NaN stays NaN (as numpy.clip) */
    return value < -bound ? -bound : (value > bound ? bound : value);
}

/* x·y over n entries, even and odd entries summed apart (two independent additions per pair
 * of entries: half the dependency chain, and the compiler can use two-lane vectors) */
static NEUROFMU_INLINE double neurofmu_dot(size_t n, const double *x, const double *y) {
    size_t i;
    double even = 0.0, odd = 0.0;
    for (i = 0; i + 1 < n; i += 2) {
        even += x[i] * y[i];
        odd += x[i + 1] * y[i + 1];
    }
    if (i < n) {
        even += x[i] * y[i];
    }
    return even + odd;
}

/* y = M v (n×n row-major), row by row */
static NEUROFMU_INLINE void neurofmu_mat_vec(size_t n, const double *m, const double *v,
                                             double *y) {
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = neurofmu_dot(n, m + i * n, v);
    }
}

/* neurofmu_identifier.c */
/* Identifier (2)/(84) + (15)–(17) over [t, t + dt]: x̂, W1, W2 given and replaced in place.
 * Returns NEUROFMU_OK or an error; work holds NEUROFMU_IDENTIFIER_WORK(n) doubles. */
#define NEUROFMU_IDENTIFIER_WORK(n) (11 * (n) + 10 * (n) * (n))
int neurofmu_identifier_advance(neurofmu_core *c, double *x_hat, double *w1, double *w2,
                                const double *x, const double *u, const double *dx, double dt,
                                double *work, int *dead_zone, double *error);

/* neurofmu_control.c */
/* compute_control: u(t) and its parts from the inputs and the current state. */
int neurofmu_compute_control(neurofmu_core *c, const double *inputs, neurofmu_control *out,
                             double *work);

/* neurofmu_qp.c: (77) min ½UᵀHU + fᵀU s.t. A U ≤ b; returns daqp's exit flag. */
int neurofmu_qp_create(neurofmu_core *c);
void neurofmu_qp_destroy(neurofmu_core *c);
int neurofmu_qp_solve(neurofmu_core *c, const double *f, const double *a, const double *bupper,
                      double *u2);

/* neurofmu_core.c */
void neurofmu_set_message(neurofmu_core *c, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

#endif /* NEUROFMU_CORE_INTERNAL_H */
