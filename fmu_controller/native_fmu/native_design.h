/*
 * native_design.h — design-time quantities of NeuroControllerNative.fmu.
 *
 * At fmi2ExitInitializationMode the native FMU validates its parameters exactly as the Python
 * configuration (fmu_controller.controller_config, .identifier_config) does and derives the
 * quantities the per-sample core needs:
 *   - the dead-zone threshold η / λmin(Q0) of (17);
 *   - P3 of the Lyapunov equation (59) AᵀP3 + P3A = −I, the sliding gain k·P3⁻¹ of (61) (or
 *     k·I, the printed (90)) and the gain check (64) k > λmax(P3)·d̄;
 *   - Λ4 of (76), P4 of (70) (with that Λ4 the unique solution is P4 = −Q4A⁻¹, a design on
 *     the boundary of the frequency condition (13)), its residual, the LQ gain K = R4⁻¹P4 of
 *     (78) and the weight P of Ψ (72) used by (77).
 * Small dense solvers only: Gaussian elimination with partial pivoting, the Kronecker form of
 * the Lyapunov equation, cyclic Jacobi for symmetric eigenvalues, one-sided Jacobi for singular
 * values, Hessenberg QR (Francis double shift) for general eigenvalues. No allocation: the
 * caller passes a workspace of neurofmu_design_workspace_size(n) doubles.
 * Matrices are row-major n×n.
 */
#ifndef NEUROFMU_NATIVE_DESIGN_H
#define NEUROFMU_NATIVE_DESIGN_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

enum {
    NEUROFMU_DESIGN_OK = 0,
    NEUROFMU_DESIGN_INVALID = 1,   /* a parameter breaks its rule (message names it) */
    NEUROFMU_DESIGN_INFEASIBLE = 2 /* a design equation has no admissible solution */
};

typedef struct {
    size_t n;
    int compensator;         /* NEUROFMU_COMP_* of neurofmu_core.h */
    int sliding_p3_inverse;  /* 1: k P3⁻¹ (61); 0: k I (90) */
    int pd_any_gains;        /* 1: accept PD gains that are not positive semi-definite */
    double eta, r, k_sliding, disturbance_bound;
    double k_local_optimal;  /* negative or NaN: the LQ gain R4⁻¹P4 */
    const double *a_matrix, *k1p, *k2p, *q0, *w2_0, *q4, *r4, *kp, *kd, *lambda_outer;
} neurofmu_design_parameters;

typedef struct {
    double dead_zone_threshold;     /* η / λmin(Q0) */
    double sigma_min_w2_0;          /* σmin(W2⁰): r ≥ it earns a warning (W2 may be singular) */
    int singular_weight_warning;    /* r ≥ σmin(W2⁰) */
    int has_p4;                     /* P4 was solved (LQ gain of the local optimal law) */
    double *p3;                     /* n×n each, written by the caller's storage */
    double *sliding_gain;
    double *p4;
    double *local_optimal_gain;
    double *local_optimal_weight;
} neurofmu_design_derived;

/* Doubles of workspace neurofmu_design_derive needs for dimension n (a constant expression). */
#define NEUROFMU_DESIGN_WORKSPACE(n)                                                              \
    (((n) * (n) * (n) * (n) > 4 * (n) * (n) ? (n) * (n) * (n) * (n) : 4 * (n) * (n)) +            \
     3 * (n) * (n) + 2 * (n))
/* The same as a function. */
size_t neurofmu_design_workspace_size(size_t n);

/* Validate p and fill out; on failure write a one-line reason into message (size bytes). */
int neurofmu_design_derive(const neurofmu_design_parameters *p, double *work,
                           neurofmu_design_derived *out, char *message, size_t size);

/* Building blocks (exported for the tests that hold them against NumPy/SciPy). */
/* Solve M x = b (M k×k, destroyed; b overwritten by x); 0 = OK, 1 = singular. */
int neurofmu_solve_linear(double *m, double *b, size_t k, size_t nrhs);
/* Solve AᵀP + PA = −Q for P (work: n⁴ + n² doubles); 0 = OK, 1 = singular. */
int neurofmu_solve_lyapunov(const double *a, const double *q, double *p, size_t n, double *work);
/* Eigenvalues of a symmetric matrix, ascending (work: n² doubles). */
void neurofmu_symmetric_eigenvalues(const double *s, double *eigenvalues, size_t n, double *work);
/* Singular values, descending (work: n² doubles). */
void neurofmu_singular_values(const double *a, double *values, size_t n, double *work);
/* Eigenvalues (re, im) of a general matrix (work: n² doubles); 0 = OK, 1 = no convergence. */
int neurofmu_eigenvalues(const double *a, double *re, double *im, size_t n, double *work);

#ifdef __cplusplus
}
#endif

#endif /* NEUROFMU_NATIVE_DESIGN_H */
