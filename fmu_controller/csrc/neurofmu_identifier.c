/*
 * neurofmu_identifier.c — the dynamic neural network identifier of the native core:
 * activations (4), (5), saturation (3), the model (2)/(84), the learning law (15) with the dead
 * zone (17) and the projection (16), integrated by RK4 sub-steps.
 *
 * Reference: fmu_controller/identifier.py (advance, _rk4_substep, project_w2), the same
 * operations in the same order.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "neurofmu_core_internal.h"

/* Distances are kept ≤ r(1 − 4ε) so that rounding in a recomputed ‖W2 − W2⁰‖_F stays ≤ r. */
#define INSIDE_BALL (1.0 - 4.0 * DBL_EPSILON)
#define PROJECTION_ATTEMPTS 3

static NEUROFMU_INLINE double squared_norm(size_t count, const double *v) {
    return neurofmu_dot(count, v, v);
}

static NEUROFMU_INLINE double offset_norm(size_t count, const double *w, const double *centre,
                                          double *offset) {
    size_t i;
    for (i = 0; i < count; ++i) {
        offset[i] = w[i] - centre[i];
    }
    return sqrt(squared_norm(count, offset));
}

/* Euclidean projection onto ‖W2 − W2⁰‖_F ≤ r (discrete-time (16)): project_w2; offset: n² */
static NEUROFMU_INLINE void project_w2(const neurofmu_core *c, size_t n, double *w2,
                                       double *offset) {
    size_t i, nn = n * n;
    double limit = c->r * INSIDE_BALL;
    double distance = offset_norm(nn, w2, c->w2_0, offset);
    int attempt;
    for (attempt = 0; attempt < PROJECTION_ATTEMPTS; ++attempt) {
        double scale;
        if (distance <= limit) {
            return;
        }
        scale = limit / distance * INSIDE_BALL;
        for (i = 0; i < nn; ++i) {
            w2[i] = c->w2_0[i] + offset[i] * scale;
        }
        distance = offset_norm(nn, w2, c->w2_0, offset);
    }
    if (!(distance <= limit)) {
        memcpy(w2, c->w2_0, nn * sizeof(double));
    }
}

typedef struct {
    double *x_hat, *w1, *w2; /* n, n², n² */
} stage_t;

typedef struct {
    const double *x, *u, *dx;
    double *sigma, *phi, *v, *delta, *k1d, *k2d, *tmp; /* n each */
    int regressors_fixed; /* series-parallel: σ(x), φ(x)γ(u) computed once per step */
} plant_t;

static NEUROFMU_INLINE void regressors(const neurofmu_core *c, size_t n, plant_t *p,
                                       const double *x_hat) {
    size_t i;
    neurofmu_activations(c, n, c->series_parallel ? p->x : x_hat, p->sigma, p->phi);
    for (i = 0; i < n; ++i) {
        p->v[i] = p->phi[i] * neurofmu_saturate(p->u[i], c->input_bound[i]); /* φ γ(u) */
    }
}

/* the rates (dx̂/dt, dW1/dt, dW2/dt) at a stage state, time τ = at into the step */
static NEUROFMU_INLINE void rates(const neurofmu_core *c, size_t n, plant_t *p, const stage_t *st,
                                  double at, int learn, const stage_t *k) {
    size_t i, j;
    if (!p->regressors_fixed) {
        regressors(c, n, p, st->x_hat);
    }
    neurofmu_mat_vec(n, c->a_matrix, st->x_hat, k->x_hat);
    neurofmu_mat_vec(n, st->w1, p->sigma, p->tmp);
    for (i = 0; i < n; ++i) {
        k->x_hat[i] += p->tmp[i];
    }
    neurofmu_mat_vec(n, st->w2, p->v, p->tmp);
    for (i = 0; i < n; ++i) {
        k->x_hat[i] += p->tmp[i]; /* A x̂ + W1 σ + W2 φ γ(u), (2)/(84) */
    }
    if (!learn) {
        memset(k->w1, 0, n * n * sizeof(double));
        memset(k->w2, 0, n * n * sizeof(double));
        return;
    }
    for (i = 0; i < n; ++i) {
        p->delta[i] = st->x_hat[i] - (p->x[i] + at * p->dx[i]); /* Δ against x + τ·ẋ */
    }
    neurofmu_mat_vec(n, c->k1p, p->delta, p->k1d);
    neurofmu_mat_vec(n, c->k2p, p->delta, p->k2d);
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            k->w1[i * n + j] = -(p->k1d[i] * p->sigma[j]); /* (15) */
            k->w2[i * n + j] = -(p->k2d[i] * p->v[j]);
        }
    }
}

static NEUROFMU_INLINE void shifted(size_t count, const double *base, const double *k, double step,
                    double *out) {
    size_t i;
    for (i = 0; i < count; ++i) {
        out[i] = base[i] + step * k[i];
    }
}

static NEUROFMU_INLINE void shift_stage(size_t n, const stage_t *base, const stage_t *k, double step,
                        const stage_t *out) {
    shifted(n, base->x_hat, k->x_hat, step, out->x_hat);
    shifted(n * n, base->w1, k->w1, step, out->w1);
    shifted(n * n, base->w2, k->w2, step, out->w2);
}

/* acc = acc + weight·k over the whole stage vector (x̂, W1, W2 are contiguous in both) */
static NEUROFMU_INLINE void accumulate(size_t count, double *acc, const double *k, double weight) {
    size_t i;
    for (i = 0; i < count; ++i) {
        acc[i] = acc[i] + weight * k[i];
    }
}

static NEUROFMU_INLINE int all_finite(size_t count, const double *v) {
    size_t i;
    for (i = 0; i < count; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/*
 * One RK4 sub-step in series-parallel form (84). σ(x) and v = φ(x)γ(u) are constant over the
 * step, so the weight rates of (15) are rank one and W1σ + W2v = y obeys
 * ẏ = −s (‖σ‖² K1P + ‖v‖² K2P) Δ. RK4 of the full system (x̂, W1, W2) then equals RK4 of
 * (x̂, y) followed by W1 −= K1P E σᵀ, W2 −= K2P E vᵀ with E = h/6 (Δ1 + 2Δ2 + 2Δ3 + Δ4), the
 * weighted stage errors: the same numbers to rounding, in O(n²) instead of O(n²) per stage
 * with 2n² stage weights.
 */
static NEUROFMU_INLINE void series_parallel_substep(const neurofmu_core *c, size_t n,
                                                    const plant_t *p, double *x_hat, double *w1,
                                                    double *w2, const double *mm, double tau,
                                                    double h, int learn, double *work) {
    size_t i, j;
    double *y = work, *d = work + n, *z = work + 2 * n, *e = work + 3 * n, *sum = work + 4 * n;
    double *big_e = work + 5 * n, *stage = work + 6 * n, *stage_y = work + 7 * n;
    double half = 0.5 * h, sixth = h / 6.0;
    int k;
    neurofmu_mat_vec(n, w1, p->sigma, y);
    neurofmu_mat_vec(n, w2, p->v, z);
    for (i = 0; i < n; ++i) {
        y[i] += z[i];
        e[i] = x_hat[i] - (p->x[i] + tau * p->dx[i]);
        big_e[i] = e[i];
    }
    /* stage 1 */
    neurofmu_mat_vec(n, c->a_matrix, x_hat, d);
    for (i = 0; i < n; ++i) {
        d[i] += y[i];
        sum[i] = d[i];
    }
    for (k = 0; k < 3; ++k) { /* stages 2, 3 at τ + h/2 and the state of stage 4 at τ + h */
        double step = k < 2 ? half : h, at = tau + step;
        if (learn) {
            neurofmu_mat_vec(n, mm, e, z); /* −z */
        }
        for (i = 0; i < n; ++i) {
            stage[i] = x_hat[i] + step * d[i];
            stage_y[i] = y[i] - (learn ? step * z[i] : 0.0);
            e[i] = stage[i] - (p->x[i] + at * p->dx[i]);
        }
        neurofmu_mat_vec(n, c->a_matrix, stage, d);
        for (i = 0; i < n; ++i) {
            d[i] += stage_y[i];
        }
        if (k < 2) {
            for (i = 0; i < n; ++i) {
                big_e[i] += 2.0 * e[i];
                sum[i] += 2.0 * d[i];
            }
        }
    }
    for (i = 0; i < n; ++i) {
        x_hat[i] += sixth * (sum[i] + d[i]);
    }
    if (!learn) {
        return;
    }
    for (i = 0; i < n; ++i) {
        big_e[i] = sixth * (big_e[i] + e[i]);
    }
    neurofmu_mat_vec(n, c->k1p, big_e, z);
    neurofmu_mat_vec(n, c->k2p, big_e, d);
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            w1[i * n + j] -= z[i] * p->sigma[j];
            w2[i * n + j] -= d[i] * p->v[j];
        }
    }
}

static NEUROFMU_INLINE int identifier_advance(size_t n, neurofmu_core *c, double *x_hat,
                                              double *w1, double *w2, const double *x,
                                              const double *u, const double *dx, double dt,
                                              double *work, int *dead_zone, double *error) {
    size_t i, nn = n * n, block = n + 2 * nn;
    double h, sixth;
    double *base = work, *k = work + block, *acc = work + 2 * block, *stage = work + 3 * block;
    double *vectors = work + 4 * block;
    stage_t st_base, st_k, st_stage;
    plant_t p;
    int s;
    double d2, check, *mm;

    check = squared_norm(n, x) + squared_norm(n, u) + squared_norm(n, dx);
    if (!(isfinite(dt) && dt > 0.0)) {
        neurofmu_set_message(c, "dt must be finite and > 0, got %g", dt);
        return NEUROFMU_E_INPUT;
    }
    if (!isfinite(check)) {
        neurofmu_set_message(c, "x, u and dx must be finite");
        return NEUROFMU_E_INPUT;
    }
    /* the state at t, contiguous: base = (x̂, W1, W2) */
    memcpy(base, x_hat, n * sizeof(double));
    memcpy(base + n, w1, nn * sizeof(double));
    memcpy(base + n + nn, w2, nn * sizeof(double));
    st_base.x_hat = base, st_base.w1 = base + n, st_base.w2 = base + n + nn;
    st_k.x_hat = k, st_k.w1 = k + n, st_k.w2 = k + n + nn;
    st_stage.x_hat = stage, st_stage.w1 = stage + n, st_stage.w2 = stage + n + nn;
    p.x = x, p.u = u, p.dx = dx;
    p.sigma = vectors, p.phi = vectors + n, p.v = vectors + 2 * n, p.delta = vectors + 3 * n;
    p.k1d = vectors + 4 * n, p.k2d = vectors + 5 * n, p.tmp = vectors + 6 * n;
    p.regressors_fixed = 0;
    mm = vectors + 7 * n + nn; /* M = ‖σ‖² K1P + ‖v‖² K2P of the series-parallel kernel */
    if (c->series_parallel) {
        double ss, vv;
        regressors(c, n, &p, NULL);
        p.regressors_fixed = 1;
        ss = squared_norm(n, p.sigma);
        vv = squared_norm(n, p.v);
        for (i = 0; i < nn; ++i) {
            mm[i] = ss * c->k1p[i] + vv * c->k2p[i];
        }
    }

    d2 = 0.0;
    for (i = 0; i < n; ++i) {
        double e = x_hat[i] - x[i];
        d2 += e * e;
    }
    *dead_zone = d2 <= c->dead_zone_threshold; /* (17) at t */
    *error = sqrt(d2); /* as numpy.linalg.norm: overflows beyond ~1e154 */

    h = dt / (double)c->substeps;
    sixth = h / 6.0;
    for (s = 0; s < c->substeps; ++s) {
        double tau = (double)s * h;
        int learn = 0;
        if (c->learning) {
            double e2 = 0.0;
            for (i = 0; i < n; ++i) {
                double e = base[i] - (x[i] + tau * dx[i]);
                e2 += e * e;
            }
            learn = !(e2 <= c->dead_zone_threshold); /* s of (17), held over the sub-step */
        }
        if (c->series_parallel) {
            series_parallel_substep(c, n, &p, st_base.x_hat, st_base.w1, st_base.w2, mm, tau, h,
                                    learn, k); /* k, acc, stage: 3(n + 2n²) ≥ 8n */
            project_w2(c, n, st_base.w2, vectors + 7 * n); /* (16) after every sub-step */
            continue;
        }
        /* classical RK4: acc = k1 + 2k2 + 2k3 + k4 in the reference's order */
        rates(c, n, &p, &st_base, tau, learn, &st_k);
        memcpy(acc, k, block * sizeof(double));
        shift_stage(n, &st_base, &st_k, 0.5 * h, &st_stage);
        rates(c, n, &p, &st_stage, tau + 0.5 * h, learn, &st_k);
        accumulate(block, acc, k, 2.0);
        shift_stage(n, &st_base, &st_k, 0.5 * h, &st_stage);
        rates(c, n, &p, &st_stage, tau + 0.5 * h, learn, &st_k);
        accumulate(block, acc, k, 2.0);
        shift_stage(n, &st_base, &st_k, h, &st_stage);
        rates(c, n, &p, &st_stage, tau + h, learn, &st_k);
        accumulate(block, acc, k, 1.0);
        for (i = 0; i < block; ++i) {
            base[i] = base[i] + sixth * acc[i];
        }
        project_w2(c, n, st_base.w2, vectors + 7 * n); /* (16) after every sub-step */
    }
    if (!all_finite(block, base)) {
        neurofmu_set_message(c,
                             "identifier step produced a non-finite state: learning rates too "
                             "large for the step (increase substeps or reduce K1P, K2P)");
        return NEUROFMU_E_DIVERGED;
    }
    memcpy(x_hat, base, n * sizeof(double));
    memcpy(w1, base + n, nn * sizeof(double));
    memcpy(w2, base + n + nn, nn * sizeof(double));
    return NEUROFMU_OK;
}

int neurofmu_identifier_advance(neurofmu_core *c, double *x_hat, double *w1, double *w2,
                                const double *x, const double *u, const double *dx, double dt,
                                double *work, int *dead_zone, double *error) {
    NEUROFMU_DISPATCH_N(c->sizes.n, identifier_advance, c, x_hat, w1, w2, x, u, dx, dt, work,
                        dead_zone, error)
}
