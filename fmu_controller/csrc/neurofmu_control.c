/*
 * neurofmu_control.c — the control part of a sample in the native core: the robust inverse of
 * W2φ, the control law (39)–(40), the velocity-level outer loop, the compensators (43),
 * (46)–(47), (61) with the boundary layer of Remark 7, (77)/(78), the PD baseline (87) and the
 * input limits.
 *
 * Reference: fmu_controller/control_law.py (robust_inverse, singular_value_gain,
 * feedback_linearization, apply_input_limits, outer_loop_reference, pd_control),
 * fmu_controller/compensators.py and fmu_controller/controller.py (compute_control).
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "neurofmu_core_internal.h"

#define JACOBI_MAX_SWEEPS 60

/*
 * Pair k of round r of a sweep (round-robin tournament over m = n rounded up to even players,
 * m − 1 rounds of m/2 disjoint pairs, each pair once per sweep; player n, when m > n, is a bye):
 * 0 when the pair holds the bye.
 */
static NEUROFMU_INLINE int round_pair(size_t n, size_t r, size_t k, size_t *p, size_t *q) {
    size_t m = n + (n & 1), last = m - 1, a, b;
    if (k == 0) {
        a = last;
        b = r;
    } else { /* (r + k) and (r − k) modulo m − 1, without a division */
        a = r + k >= last ? r + k - last : r + k;
        b = r >= k ? r - k : r + last - k;
    }
    *p = a < b ? a : b;
    *q = a < b ? b : a;
    return *q < n;
}

/* |γ| > ε·√(αβ): columns with squared norms α, β and inner product γ are not yet orthogonal to
 * rounding (compared squared, without a square root, unless γ² could underflow) */
static NEUROFMU_INLINE int not_orthogonal(double alpha, double beta, double gamma) {
    if (fabs(gamma) > 0x1p-400) {
        return gamma * gamma > (DBL_EPSILON * DBL_EPSILON) * (alpha * beta);
    }
    return gamma != 0.0 && fabs(gamma) > DBL_EPSILON * sqrt(alpha * beta);
}

/*
 * The rotation that makes columns p and q orthogonal, from their squared norms alpha, beta and
 * inner product gamma: Rutishauser's smaller angle, tan θ = sgn(ζ)/(|ζ| + √(1 + ζ²)) with
 * ζ = (β − α)/(2γ), cos θ = (1 + tan²θ)^(−1/2). t_gamma = tan θ·γ updates the squared norms.
 * - Small angles, |u| < 2⁻⁷ with u = γ/(β − α) (most rotations after the first sweeps): the
 *   series tan θ = u − u³ + 2u⁵ − 5u⁷ (Catalan numbers) and cos θ = 1 − y/2 + 3y²/8 − 5y³/16,
 *   y = tan²θ, both exact to rounding there, with one division and no square root.
 * - Otherwise, with d = β − α: cos = w/ρ, sin = sgn(ζ)·2|γ|/ρ, w = |d| + √(d² + 4γ²),
 *   ρ = √(w² + 4γ²). The columns hold entries ≤ 1 (robust inverse scaling), so nothing
 *   overflows; a γ so small that 4γ² could underflow is scaled by a power of two (exactly).
 */
static NEUROFMU_INLINE void jacobi_rotation(double alpha, double beta, double gamma,
                                            double *cs, double *sn, double *t_gamma) {
    double d = beta - alpha, g = gamma, h, w, rho, twice_g, sign;
    if (fabs(g) < 0x1p-7 * fabs(d)) {
        double u = g / d, x = u * u, tan_theta, y;
        tan_theta = u * (1.0 - x * (1.0 - x * (2.0 - 5.0 * x)));
        y = tan_theta * tan_theta;
        *cs = 1.0 - y * (0.5 - y * (0.375 - 0.3125 * y));
        *sn = *cs * tan_theta;
        *t_gamma = tan_theta * g;
        return;
    }
    if (fabs(g) < 0x1p-400) {
        d *= 0x1p400;
        g *= 0x1p400;
    }
    sign = (g > 0.0) == (d >= 0.0) || d == 0.0 ? 1.0 : -1.0; /* sgn(ζ), ζ = d/(2γ) */
    twice_g = 2.0 * fabs(g);
    h = sqrt(d * d + twice_g * twice_g);
    w = fabs(d) + h;
    rho = sqrt(w * w + twice_g * twice_g);
    *cs = w / rho;
    *sn = sign * twice_g / rho;
    *t_gamma = sign * twice_g / w * gamma; /* tan·γ with the unscaled γ */
}

/* (x, y) ← (c·x − s·y, s·x + c·y), entry by entry */
static NEUROFMU_INLINE void rotate(size_t n, double *restrict x, double *restrict y, double c,
                                   double s) {
    size_t i;
    for (i = 0; i < n; ++i) {
        double xi = x[i], yi = y[i];
        x[i] = c * xi - s * yi;
        y[i] = s * xi + c * yi;
    }
}

/* y ← y − f·x */
static NEUROFMU_INLINE void subtract_multiple(size_t n, double f, const double *restrict x,
                                              double *restrict y) {
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] -= f * x[i];
    }
}

/*
 * One-sided (Hestenes) Jacobi SVD of the n×n matrix a (row-major): on return the columns of
 * b = a V are orthogonal, b_j = s_j u_j, and s holds the s_j. b and v are stored column by
 * column (b[j*n + i]); v may be NULL when only the singular values are needed. The pairs of a
 * round are disjoint, so their inner products and rotations are independent (the processor
 * overlaps them).
 */
static NEUROFMU_INLINE void jacobi_svd(size_t n, const double *a, double *b, double *v,
                                       double *s) {
    size_t i, j, k, r, p, q, rounds = n + (n & 1) - 1, pairs = (n + 1) / 2;
    int sweep;
    for (j = 0; j < n; ++j) {
        for (i = 0; i < n; ++i) {
            b[j * n + i] = a[i * n + j];
            if (v != NULL) {
                v[j * n + i] = i == j ? 1.0 : 0.0;
            }
        }
    }
    for (sweep = 0; sweep < JACOBI_MAX_SWEEPS; ++sweep) {
        int rotated = 0;
        for (j = 0; j < n; ++j) { /* squared column norms, exact at the start of a sweep */
            s[j] = neurofmu_dot(n, b + j * n, b + j * n);
        }
        for (r = 0; r < rounds; ++r) {
            for (k = 0; k < pairs; ++k) {
                double alpha, beta, gamma, cs, sn, t_gamma;
                if (!round_pair(n, r, k, &p, &q)) {
                    continue;
                }
                alpha = s[p], beta = s[q], gamma = neurofmu_dot(n, b + p * n, b + q * n);
                if (!not_orthogonal(alpha, beta, gamma)) {
                    continue;
                }
                jacobi_rotation(alpha, beta, gamma, &cs, &sn, &t_gamma);
                s[p] = alpha - t_gamma; /* the rotated squared norms */
                s[q] = beta + t_gamma;
                rotate(n, b + p * n, b + q * n, cs, sn);
                if (v != NULL) {
                    rotate(n, v + p * n, v + q * n, cs, sn);
                }
                rotated = 1;
            }
        }
        if (!rotated) {
            break;
        }
    }
    for (j = 0; j < n; ++j) {
        s[j] = sqrt(neurofmu_dot(n, b + j * n, b + j * n));
    }
}

/* to = from / scale entry by entry (neurofmu_divide: one division, then products) */
static NEUROFMU_INLINE void divide_by(size_t count, const double *from, double scale,
                                      double *to) {
    size_t i;
    neurofmu_divisor divisor = neurofmu_divisor_of(scale);
    for (i = 0; i < count; ++i) {
        to[i] = neurofmu_divide(from[i], divisor);
    }
}

/* (x, y) ← (y, x), entry by entry, for entries stride apart */
static NEUROFMU_INLINE void swap(size_t n, double *x, double *y, size_t stride) {
    size_t i;
    for (i = 0; i < n; ++i) {
        double tmp = x[i * stride];
        x[i * stride] = y[i * stride];
        y[i * stride] = tmp;
    }
}

/* inverse = a⁻¹ / scale by in-place Gauss–Jordan elimination with partial (row) pivoting, the
 * row interchanges undone on the columns at the end; 0 when a pivot vanishes (inverse is then
 * scratch). work: n doubles, the pivot rows. */
static NEUROFMU_INLINE int exact_inverse(size_t n, const double *a, double scale,
                                         double *inverse, double *work) {
    size_t i, j, k;
    double *m = inverse;
    memcpy(m, a, n * n * sizeof(double));
    for (k = 0; k < n; ++k) {
        size_t pivot = k;
        double best = fabs(m[k * n + k]), inv;
        for (i = k + 1; i < n; ++i) {
            if (fabs(m[i * n + k]) > best) {
                best = fabs(m[i * n + k]);
                pivot = i;
            }
        }
        if (!(best > 0.0)) {
            return 0;
        }
        work[k] = (double)pivot;
        if (pivot != k) {
            swap(n, m + k * n, m + pivot * n, 1);
        }
        inv = 1.0 / m[k * n + k];
        m[k * n + k] = 1.0;
        for (j = 0; j < n; ++j) {
            m[k * n + j] *= inv;
        }
        for (i = 0; i < n; ++i) {
            double f = m[i * n + k];
            if (i == k) {
                continue;
            }
            m[i * n + k] = 0.0;
            subtract_multiple(n, f, m + k * n, m + i * n);
        }
    }
    for (k = n; k-- > 0;) {
        size_t pivot = (size_t)work[k];
        if (pivot != k) {
            swap(n, m + k, m + pivot, n);
        }
    }
    divide_by(n * n, m, scale, m);
    return 1;
}

/* s_max / s_min, INFINITY when numerically singular (s_min ≤ n·eps·s_max, as
 * fmu_controller.control_law.condition_number and numpy.linalg.matrix_rank) */
static NEUROFMU_INLINE double condition(size_t n, double s_max, double s_min) {
    return s_min > (double)n * DBL_EPSILON * s_max ? s_max / s_min : INFINITY;
}

static NEUROFMU_INLINE double robust_inverse(size_t n, const double *m, double threshold,
                                             int method, double *inverse, double *work) {
    /* V g(Σ) Uᵀ with g of singular_value_gain, computed on m / max|m| (no overflow) */
    size_t i, j, k;
    double scale = 0.0, s_max = 0.0, s_min = INFINITY;
    double *a = work, *b = work + n * n, *v = work + 2 * n * n, *s = work + 3 * n * n;
    double *gain = s + n;
    for (i = 0; i < n * n; ++i) {
        double e = fabs(m[i]);
        scale = e > scale ? e : scale;
    }
    if (scale == 0.0) {
        memset(inverse, 0, n * n * sizeof(double));
        return INFINITY;
    }
    divide_by(n * n, m, scale, a);
    /* cutoff with every σ ≥ ε is the exact inverse: the singular values decide, no vectors */
    if (method == NEUROFMU_INVERSE_CUTOFF) {
        jacobi_svd(n, a, b, NULL, s);
        for (j = 0; j < n; ++j) {
            s_max = s[j] > s_max ? s[j] : s_max;
            s_min = s[j] < s_min ? s[j] : s_min;
        }
        if (scale * s_min >= threshold && exact_inverse(n, a, scale, inverse, b)) {
            return condition(n, s_max, s_min);
        }
        s_max = 0.0, s_min = INFINITY;
    }
    jacobi_svd(n, a, b, v, s);
    for (j = 0; j < n; ++j) {
        s_max = s[j] > s_max ? s[j] : s_max;
        s_min = s[j] < s_min ? s[j] : s_min;
    }
    for (j = 0; j < n; ++j) {
        double sigma = scale * s[j];             /* may overflow to inf: compared only */
        double inv_sigma = (1.0 / scale) / s[j]; /* used only where σ is not small */
        double g;
        if (method == NEUROFMU_INVERSE_PSEUDO) {
            g = s[j] > threshold * s_max ? inv_sigma : 0.0;
        } else {
            int large = sigma >= threshold;
            double rel = large ? threshold * inv_sigma : sigma / threshold;
            g = large ? inv_sigma : sigma / threshold / threshold;
            if (method == NEUROFMU_INVERSE_DAMPED) {
                g = g / (1.0 + rel * rel);
            }
        }
        /* g_j u_j = g_j b_j / s_j; a zero singular value has g = 0 and contributes nothing */
        gain[j] = g > 0.0 && s[j] > 0.0 ? g / s[j] : 0.0;
    }
    for (i = 0; i < n; ++i) {
        for (k = 0; k < n; ++k) {
            double sum = 0.0;
            for (j = 0; j < n; ++j) {
                sum += v[j * n + i] * gain[j] * b[j * n + k];
            }
            inverse[i * n + k] = sum;
        }
    }
    return condition(n, s_max, s_min);
}

/* (the entry points dispatch on n: NEUROFMU_DISPATCH_N) */
double neurofmu_robust_inverse(size_t n, const double *m, double threshold, int method,
                               double *inverse, double *work) {
    NEUROFMU_DISPATCH_N(n, robust_inverse, m, threshold, method, inverse, work)
}

/* x_{t−τ} and the τ actually used for (46), from the history; 0 before the first sample */
static NEUROFMU_INLINE int delayed_difference(const neurofmu_core *c, size_t n, double *x_past,
                                              double *tau_used) {
    size_t length = c->history_length, i, j;
    double t_used;
    if (length == 0) {
        return 0;
    }
    if (c->difference_interval == 0.0) { /* one sample back */
        memcpy(x_past, c->history_x + (length - 1) * n, n * sizeof(double));
        t_used = c->history_t[length - 1];
    } else { /* delayed_sample: linear between samples */
        double t_query = c->time - c->difference_interval;
        if (t_query <= c->history_t[0]) {
            memcpy(x_past, c->history_x, n * sizeof(double));
            t_used = c->history_t[0];
        } else {
            i = length - 1;
            while (i > 0 && !(c->history_t[i] <= t_query)) {
                --i;
            }
            if (i == length - 1) {
                memcpy(x_past, c->history_x + i * n, n * sizeof(double));
                t_used = c->history_t[i];
            } else {
                double t0 = c->history_t[i], t1 = c->history_t[i + 1];
                double w = (t_query - t0) / (t1 - t0);
                const double *s0 = c->history_x + i * n, *s1 = s0 + n;
                for (j = 0; j < n; ++j) {
                    x_past[j] = s0[j] + w * (s1[j] - s0[j]);
                }
                t_used = t_query;
            }
        }
    }
    *tau_used = c->time - t_used;
    return *tau_used > 0.0;
}

static NEUROFMU_INLINE int compensation(neurofmu_core *c, size_t n, const double *inputs,
                                        neurofmu_control *out, const double *sigma,
                                        const double *phi, double *work) {
    size_t i;
    const double *x = inputs + NEUROFMU_IN_X * n;
    double *u2 = out->u2, *delta = out->delta_star;
    switch (c->compensator) {
    case NEUROFMU_COMP_SLIDING: { /* (61): −k P3⁻¹ sgn(Δ*), or sat(Δ* / ε) (Remark 7) */
        double *sw = work;
        for (i = 0; i < n; ++i) {
            if (c->boundary_layer > 0.0) {
                sw[i] = neurofmu_saturate(delta[i] / c->boundary_layer, 1.0);
            } else {
                sw[i] = (double)((delta[i] > 0.0) - (delta[i] < 0.0));
            }
        }
        neurofmu_mat_vec(n, c->sliding_gain, sw, u2);
        for (i = 0; i < n; ++i) {
            u2[i] = -u2[i];
        }
        return NEUROFMU_OK;
    }
    case NEUROFMU_COMP_LOCAL_OPTIMAL:
        if (c->sizes.n_constraints == 0) { /* (78): −K Δ* */
            neurofmu_mat_vec(n, c->lo_gain, delta, u2);
            for (i = 0; i < n; ++i) {
                u2[i] = -u2[i];
            }
            return NEUROFMU_OK;
        } else { /* (77) */
            size_t m = c->sizes.n_constraints, r, k;
            double *f = work, *a = work + n, *bupper = a + m * n, *a0u1 = bupper + m;
            neurofmu_mat_vec(n, c->lo_weight, delta, f);
            for (i = 0; i < n; ++i) {
                f[i] = 2.0 * f[i];
            }
            for (r = 0; r < m; ++r) {
                double sum = 0.0;
                for (k = 0; k < n; ++k) {
                    sum += c->a0[r * n + k] * out->u1[k];
                }
                a0u1[r] = sum;
                bupper[r] = c->b0[r] - a0u1[r];
                for (k = 0; k < n; ++k) {
                    if (c->qp_on_input) { /* A0 [W2φ]⁻¹ */
                        double s = 0.0;
                        for (i = 0; i < n; ++i) {
                            s += c->a0[r * n + i] * out->w2phi_inverse[i * n + k];
                        }
                        a[r * n + k] = s;
                    } else {
                        a[r * n + k] = c->a0[r * n + k];
                    }
                }
            }
            out->qp_exitflag = neurofmu_qp_solve(c, f, a, bupper, u2);
            for (i = 0; i < n && isfinite(u2[i]); ++i) {
            }
            if (out->qp_exitflag < 0 || i < n) { /* infeasible: the unconstrained law, flag reported */
                neurofmu_mat_vec(n, c->lo_gain, delta, u2);
                for (i = 0; i < n; ++i) {
                    u2[i] = -u2[i];
                }
            }
            return NEUROFMU_OK;
        }
    case NEUROFMU_COMP_EXACT:
    case NEUROFMU_COMP_APPROXIMATE: { /* (43), (47): A(x − x̂) − (ẋ − dx̂/dt) */
        double *dx_hat = work, *tmp = work + n, *dx_used = work + 2 * n, *past = work + 3 * n;
        double *v = work + 4 * n, *diff = work + 5 * n;
        const double *dx = inputs + NEUROFMU_IN_DX * n;
        double tau_used;
        /* dx̂/dt of (2)/(84) with the previous sample's input (the algebraic loop) */
        for (i = 0; i < n; ++i) {
            v[i] = phi[i] * neurofmu_saturate(c->u_prev[i], c->input_bound[i]);
        }
        neurofmu_mat_vec(n, c->a_matrix, c->x_hat, dx_hat);
        neurofmu_mat_vec(n, c->w1, sigma, tmp);
        for (i = 0; i < n; ++i) {
            dx_hat[i] += tmp[i];
        }
        neurofmu_mat_vec(n, c->w2, v, tmp);
        for (i = 0; i < n; ++i) {
            dx_hat[i] += tmp[i];
        }
        if (c->compensator == NEUROFMU_COMP_EXACT) {
            memcpy(dx_used, dx, n * sizeof(double));
        } else if (delayed_difference(c, n, past, &tau_used)) {
            for (i = 0; i < n; ++i) {
                dx_used[i] = (x[i] - past[i]) / tau_used; /* (46) */
            }
        } else {
            memcpy(dx_used, dx_hat, n * sizeof(double));
        }
        for (i = 0; i < n; ++i) {
            diff[i] = x[i] - c->x_hat[i];
        }
        neurofmu_mat_vec(n, c->a_matrix, diff, u2);
        for (i = 0; i < n; ++i) {
            u2[i] = u2[i] - (dx_used[i] - dx_hat[i]);
        }
        return NEUROFMU_OK;
    }
    default:
        memset(u2, 0, n * sizeof(double));
        return NEUROFMU_OK;
    }
}

static NEUROFMU_INLINE int compute_control(size_t n, neurofmu_core *c, const double *inputs,
                                           neurofmu_control *out, double *work) {
    size_t i, j;
    const double *x = inputs + NEUROFMU_IN_X * n, *dx = inputs + NEUROFMU_IN_DX * n;
    const double *x_ref = inputs + NEUROFMU_IN_X_REF * n;
    const double *dx_ref = inputs + NEUROFMU_IN_DX_REF * n;
    const double *u_exc = inputs + NEUROFMU_IN_U_EXCITATION * n;
    const double *q = inputs + NEUROFMU_IN_Q * n, *q_ref = inputs + NEUROFMU_IN_Q_REF * n;
    double *x_star = work, *phi_ref = work + n, *velocity_error = work + 2 * n;
    double *sigma = work + 3 * n, *phi = work + 4 * n, *tmp = work + 5 * n;
    double *command = work + 6 * n, *w2phi = work + 7 * n;
    double *rest = w2phi + n * n;
    int status;

    out->qp_exitflag = 0;
    if (c->level == NEUROFMU_LEVEL_VELOCITY) { /* v* = θ̇* − Λ(θ − θ*), ϕ = θ̈* − Λ(θ̇ − θ̇*) */
        for (i = 0; i < n; ++i) {
            out->position_error[i] = q[i] - q_ref[i];
            velocity_error[i] = x[i] - x_ref[i];
        }
        neurofmu_mat_vec(n, c->lambda_outer, out->position_error, x_star);
        neurofmu_mat_vec(n, c->lambda_outer, velocity_error, phi_ref);
        for (i = 0; i < n; ++i) {
            x_star[i] = x_ref[i] - x_star[i];
            phi_ref[i] = dx_ref[i] - phi_ref[i];
        }
    } else {
        for (i = 0; i < n; ++i) {
            x_star[i] = x_ref[i];
            phi_ref[i] = dx_ref[i];
            out->position_error[i] = x[i] - x_ref[i];
            velocity_error[i] = dx[i] - dx_ref[i];
        }
    }
    for (i = 0; i < n; ++i) {
        out->delta_star[i] = x[i] - x_star[i]; /* Δ* (37) */
    }
    neurofmu_activations(c, n, c->series_parallel ? x : c->x_hat, sigma, phi);
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            w2phi[i * n + j] = c->w2[i * n + j] * phi[j];
        }
    }
    out->condition = neurofmu_robust_inverse(n, w2phi, c->inverse_threshold, c->inverse_method,
                                             out->w2phi_inverse, rest); /* its own kernel */
    /* U1 = [W2φ]⁻¹ [ϕ − A x* − W1 σ] (40) */
    neurofmu_mat_vec(n, c->a_matrix, x_star, tmp);
    for (i = 0; i < n; ++i) {
        command[i] = phi_ref[i] - tmp[i];
    }
    neurofmu_mat_vec(n, c->w1, sigma, tmp);
    for (i = 0; i < n; ++i) {
        command[i] = command[i] - tmp[i];
    }
    neurofmu_mat_vec(n, out->w2phi_inverse, command, out->u1);

    if (c->mode == NEUROFMU_MODE_IDENTIFY) {
        memset(out->u1, 0, n * sizeof(double));
        memset(out->u2, 0, n * sizeof(double));
        memcpy(command, u_exc, n * sizeof(double));
    } else if (c->compensator == NEUROFMU_COMP_PD) { /* (87) */
        memset(out->u1, 0, n * sizeof(double));
        memset(out->u2, 0, n * sizeof(double));
        neurofmu_mat_vec(n, c->kp, out->position_error, command);
        neurofmu_mat_vec(n, c->kd, velocity_error, tmp);
        for (i = 0; i < n; ++i) {
            command[i] = -command[i] - tmp[i];
        }
    } else {
        status = compensation(c, n, inputs, out, sigma, phi, rest);
        if (status != NEUROFMU_OK) {
            return status;
        }
        neurofmu_mat_vec(n, out->w2phi_inverse, out->u2, tmp);
        for (i = 0; i < n; ++i) {
            command[i] = out->u1[i] + tmp[i]; /* (39) */
        }
    }
    /* saturation (3) then the actuator limit: apply_input_limits */
    for (i = 0; i < n; ++i) {
        out->u[i] = neurofmu_saturate(command[i], c->u_bound[i]); /* INFINITY: u = command */
    }
    return NEUROFMU_OK;
}

int neurofmu_compute_control(neurofmu_core *c, const double *inputs, neurofmu_control *out,
                             double *work) {
    NEUROFMU_DISPATCH_N(c->sizes.n, compute_control, c, inputs, out, work)
}
