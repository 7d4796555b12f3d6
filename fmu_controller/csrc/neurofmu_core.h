/*
 * neurofmu_core.h — the native per-sample computation of the neurocontroller.
 *
 * One C99 implementation, for any dimension n, of one communication step of the controller of
 * Rodríguez & Yu (2012): the control u(t) of (39)–(40) with the compensator U2 of (43), (47),
 * (61), (77)/(78) or the PD law (87), then the identifier (2)/(84) with the learning law (15),
 * the dead zone (17) and the projection (16) integrated over [t, t + dt] by RK4 sub-steps.
 * The NumPy package fmu_controller is the readable reference of every equation; the tests hold
 * this core equal to it.
 *
 * Life cycle
 *   1. neurofmu_core_create(sizes, allocator)   sizes fixed here; the only allocation
 *   2. neurofmu_core_configure(core, design)     copies every parameter and design matrix
 *   3. neurofmu_core_reset(core, x0)             x̂ = x0, W1 = W1⁰, W2 = W2⁰, no history
 *      (or neurofmu_core_set_state)
 *   4. neurofmu_core_outputs(core, in, out)      outputs at t without advancing (after init)
 *      neurofmu_core_step(core, in, dt, out)     one sample; no allocation, no design solve
 *      (or neurofmu_core_bind once, then neurofmu_core_step_bound(core))
 *   5. neurofmu_core_destroy(core)
 *
 * Every function returning int returns NEUROFMU_OK or an error code; on error the instance's
 * state and the caller's output array are unchanged and neurofmu_core_message() says what was
 * wrong (so the outputs may be the very values a host reads). No global mutable state:
 * everything lives in the instance; instances are independent (one thread per instance).
 *
 * Layouts: matrices are row-major, n×n unless noted; vectors have n entries.
 */
#ifndef NEUROFMU_CORE_H
#define NEUROFMU_CORE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define NEUROFMU_CORE_API __declspec(dllexport)
#elif defined(__GNUC__)
#define NEUROFMU_CORE_API __attribute__((visibility("default")))
#else
#define NEUROFMU_CORE_API
#endif

/* ---- status codes ------------------------------------------------------------------------ */
enum {
    NEUROFMU_OK = 0,
    NEUROFMU_E_ARGUMENT = 1,    /* NULL pointer, wrong count, bad size */
    NEUROFMU_E_DESIGN = 2,      /* a design field out of range (message names it) */
    NEUROFMU_E_INPUT = 3,       /* a non-finite input or dt not finite and > 0 */
    NEUROFMU_E_DIVERGED = 4,    /* the step produced a non-finite state or output */
    NEUROFMU_E_HISTORY = 5,     /* the difference history (46) would exceed its capacity */
    NEUROFMU_E_STATE = 6,       /* neurofmu_core_set_state: invalid state vector */
    NEUROFMU_E_MEMORY = 7,      /* allocation failed (create/configure only) */
    NEUROFMU_E_UNSUPPORTED = 8, /* e.g. constraints (m > 0) in a build without the QP solver */
    NEUROFMU_E_NOT_READY = 9    /* step before configure/reset */
};

/* ---- enumerations (the values of the FMU parameters of the same name) ---------------------- */
enum { NEUROFMU_MODE_IDENTIFY = 0, NEUROFMU_MODE_CONTROL = 1 };
enum {
    NEUROFMU_COMP_PD = 0,          /* PD baseline (87) */
    NEUROFMU_COMP_EXACT = 1,       /* (A) exact (43), uses the measured dx */
    NEUROFMU_COMP_APPROXIMATE = 2, /* (B) finite difference (46)–(47) */
    NEUROFMU_COMP_SLIDING = 3,     /* (C) sliding mode (61), boundary layer of Remark 7 */
    NEUROFMU_COMP_LOCAL_OPTIMAL = 4, /* (D) (78) unconstrained, (77) constrained (m > 0) */
    NEUROFMU_COMP_NONE = 5         /* U2 = 0 */
};
enum { NEUROFMU_LEVEL_POSITION = 0, NEUROFMU_LEVEL_VELOCITY = 1 };
enum { NEUROFMU_INVERSE_CUTOFF = 0, NEUROFMU_INVERSE_DAMPED = 1, NEUROFMU_INVERSE_PSEUDO = 2 };

/* ---- sizes, fixed at creation --------------------------------------------------------------- */
typedef struct {
    size_t n;                /* dimension of x, x̂, u (≥ 1) */
    size_t n_constraints;    /* m, rows of A0, B0 of (77) (0 = none) */
    size_t history_capacity; /* samples kept for x_{t−τ} of (46) (≥ 1; see below) */
} neurofmu_sizes;

/*
 * History capacity: compensator (B) keeps the samples (t_i, x_i) that the next sample's
 * x_{t−τ} needs: one when difference_interval τ = 0, else about τ/dt + 2 for a constant dt.
 * A step that would need more returns NEUROFMU_E_HISTORY (state unchanged); the caller may then
 * create a larger instance, copy the state with get/set_state and repeat the step.
 */

/* ---- the design: every parameter and every design-time derived quantity --------------------- */
typedef struct {
    /* enumerations and flags */
    int mode;                /* NEUROFMU_MODE_* */
    int compensator;         /* NEUROFMU_COMP_* */
    int level;               /* NEUROFMU_LEVEL_* */
    int inverse_method;      /* NEUROFMU_INVERSE_* */
    int series_parallel;     /* 1: σ(x), φ(x) (84); 0: σ(x̂), φ(x̂) (2) */
    int learning;            /* 0 freezes the weights */
    int identifier_uses_dx;  /* 1: learning error against x + τ·dx inside a step */
    int qp_on_input;         /* (77) on γ(u) = U1 + [W2φ]⁻¹U2 instead of U1 + U2 */
    int substeps;            /* RK4 sub-steps per step, 1 … 10000 */
    /* scalars */
    double r;                   /* projection radius (16), > 0 */
    double dead_zone_threshold; /* DERIVED: η / λmin(Q0) of (17), ≥ 0 */
    double boundary_layer;      /* ε of Remark 7, ≥ 0 (0 = sgn) */
    double difference_interval; /* τ of (46), ≥ 0 (0 = one sample) */
    double inverse_threshold;   /* ε of the robust inverse of W2φ, > 0 */
    /* matrices and vectors (read during configure only: the core keeps its own copy) */
    const double *a_matrix;     /* A of (2), Hurwitz */
    const double *act_a, *act_b, *act_c; /* (4), (5): n each, > 0 */
    const double *k1p, *k2p;    /* learning rates K1P, K2P of (15) (Remark 5) */
    const double *w1_0, *w2_0;  /* initial weights; W2⁰ is the projection centre */
    const double *kp, *kd;      /* PD gains (87) */
    const double *lambda_outer; /* Λ of the velocity-level outer loop */
    const double *sliding_gain; /* DERIVED: k P3⁻¹ (61) with P3 of (59), or k I (90) */
    const double *local_optimal_gain;   /* DERIVED: K of U2 = −K Δ* (78): R4⁻¹P4 or k I */
    const double *local_optimal_weight; /* DERIVED: P of Ψ (72) in (77): P4, or R4 K; m > 0 */
    const double *r4;           /* R4 of Ψ (72); m > 0 only (may be NULL when m = 0) */
    const double *a0;           /* A0 of (77), m×n; m > 0 only */
    const double *b0;           /* B0 of (77), m; m > 0 only */
    const double *input_bound;  /* b_i of the saturation γ (3), n entries >= 0, 0 or INFINITY
                                   = none */
    const double *torque_limit; /* |u_i| ≤ torque_limit_i, n entries >= 0, 0 or INFINITY = none */
} neurofmu_design;

/* ---- inputs and outputs: flat arrays ------------------------------------------------------- */
/* Inputs: 7n doubles, in this order (the FMU's input value references):                        */
enum {
    NEUROFMU_IN_X = 0,         /* measured x (position: θ; velocity: θ̇) */
    NEUROFMU_IN_DX = 1,        /* measured ẋ */
    NEUROFMU_IN_X_REF = 2,     /* x* */
    NEUROFMU_IN_DX_REF = 3,    /* ϕ = d(x*)/dt */
    NEUROFMU_IN_U_EXCITATION = 4, /* applied in identify mode */
    NEUROFMU_IN_Q = 5,         /* θ (velocity level) */
    NEUROFMU_IN_Q_REF = 6,     /* θ* (velocity level) */
    NEUROFMU_IN_BLOCKS = 7     /* input block k starts at k·n */
};
/*
 * Outputs: neurofmu_core_output_count(n) = 5 + 4n + 2n² + 1 + 1 + n + 1 doubles, in this order
 * (the first 5 + 4n + 2n² are the FMU's outputs in value-reference order):
 *   u[n], x_hat[n], u1[n], u2[n],
 *   identification_error, tracking_error, dead_zone_active (0.0/1.0), w2_distance,
 *   w2phi_condition (INFINITY when singular), w1[n²], w2[n²],
 *   position_error, qp_exitflag (0 = no QP solved), delta_star[n], status_flags (reserved, 0).
 * u, u1, u2, delta_star, tracking/position error are at t (held over [t, t + dt]); x_hat, w1,
 * w2, w2_distance after the step; identification_error = ‖x̂(t) − x(t)‖ and dead_zone_active
 * at t, as the learning law saw them.
 */
typedef struct {
    size_t u, x_hat, u1, u2, identification_error, tracking_error, dead_zone_active,
        w2_distance, w2phi_condition, w1, w2, position_error, qp_exitflag, delta_star,
        status_flags, count, fmu_count;
} neurofmu_output_layout;

NEUROFMU_CORE_API neurofmu_output_layout neurofmu_core_output_layout(size_t n);

/* ---- the binary contract (neurofmu_contract.c) --------------------------------------------- */
/* One entry per struct size ("sizeof neurofmu_design"), field offset ("neurofmu_design.r") and
 * enumeration constant ("NEUROFMU_COMP_EXACT"): a binding checks its mirror against these. */
typedef struct {
    const char *name;
    size_t value;
} neurofmu_contract_entry;

NEUROFMU_CORE_API size_t neurofmu_core_contract(const neurofmu_contract_entry **entries);

/* ---- the instance ------------------------------------------------------------------------- */
typedef struct neurofmu_core neurofmu_core;

/* allocate(nobj, size) zero-initialised (calloc-like) and release(p); NULL, NULL = calloc/free.
 * The signatures are those of FMI 2.0's allocateMemory/freeMemory callbacks. */
typedef void *(*neurofmu_allocate)(size_t nobj, size_t size);
typedef void (*neurofmu_release)(void *pointer);

/* NULL on bad sizes or failed allocation (*status says which, when status is not NULL). */
NEUROFMU_CORE_API neurofmu_core *neurofmu_core_create(const neurofmu_sizes *sizes,
                                                      neurofmu_allocate allocate,
                                                      neurofmu_release release, int *status);
NEUROFMU_CORE_API void neurofmu_core_destroy(neurofmu_core *core);

NEUROFMU_CORE_API neurofmu_sizes neurofmu_core_sizes(const neurofmu_core *core);
NEUROFMU_CORE_API const char *neurofmu_core_message(const neurofmu_core *core);
/* 1 when the library was built with the QP solver of (77) (daqp), else 0. */
NEUROFMU_CORE_API int neurofmu_core_has_qp(void);

/* Copy and check every design field (ranges only: Hurwitz A, definiteness, feasibility of the
 * design equations are the caller's job, see fmu_controller.controller_config). */
NEUROFMU_CORE_API int neurofmu_core_configure(neurofmu_core *core, const neurofmu_design *d);

/* x̂ = x0, W1 = W1⁰, W2 = W2⁰, u_prev = 0, time = 0, empty history. */
NEUROFMU_CORE_API int neurofmu_core_reset(neurofmu_core *core, const double *x0);

/* One sample: u(t) from inputs (7n), identifier over [t, t + dt]; outputs (output_count). */
NEUROFMU_CORE_API int neurofmu_core_step(neurofmu_core *core, const double *inputs, double dt,
                                         double *outputs);

/* Bound arrays, for callers whose cost per foreign call grows with its argument count (ctypes):
 * neurofmu_core_bind records the caller's inputs (7n doubles), step size (one double) and
 * outputs (output_count doubles), which must stay valid until rebound or destroyed; then
 * neurofmu_core_step_bound(core) is neurofmu_core_step(core, inputs, *dt, outputs).
 * NEUROFMU_E_NOT_READY when nothing is bound. */
NEUROFMU_CORE_API int neurofmu_core_bind(neurofmu_core *core, const double *inputs,
                                         const double *dt, double *outputs);
NEUROFMU_CORE_API int neurofmu_core_step_bound(neurofmu_core *core);

/* The outputs at the current state without advancing (valid after initialisation). */
NEUROFMU_CORE_API int neurofmu_core_outputs(neurofmu_core *core, const double *inputs,
                                            double *outputs);

/* ---- the robust inverse of W2φ (a pure function, for tests and other callers) -------------
 * V g(Σ) Uᵀ of the n×n row-major m with the gain g of the method (cutoff, damped, pseudo:
 * fmu_controller.control_law.robust_inverse); writes inverse (n²), returns cond(m) = s_max/s_min
 * (INFINITY when singular). work: NEUROFMU_INVERSE_WORK(n) doubles. */
#define NEUROFMU_INVERSE_WORK(n) (3 * (n) * (n) + 2 * (n))
NEUROFMU_CORE_API double neurofmu_robust_inverse(size_t n, const double *m, double threshold,
                                                 int method, double *inverse, double *work);

/* ---- state: flat doubles --------------------------------------------------------------------
 *   x_hat[n], w1[n²], w2[n²], u_prev[n], time, history_length L, history_t[L], history_x[L·n]
 * (history_x row by row, oldest first). Counts: 2n + 2n² + 2 + L(n + 1); at most
 * neurofmu_core_state_capacity(core). set_state checks finiteness, L ≤ capacity, strictly
 * increasing history_t and the count; an invalid vector changes nothing. */
NEUROFMU_CORE_API size_t neurofmu_core_state_capacity(const neurofmu_core *core);
NEUROFMU_CORE_API size_t neurofmu_core_state_count(const neurofmu_core *core);
NEUROFMU_CORE_API int neurofmu_core_get_state(const neurofmu_core *core, double *state,
                                              size_t capacity, size_t *count);
NEUROFMU_CORE_API int neurofmu_core_set_state(neurofmu_core *core, const double *state,
                                              size_t count);

#ifdef __cplusplus
}
#endif

#endif /* NEUROFMU_CORE_H */
