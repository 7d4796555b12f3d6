/*
 * native_design.c — design-time quantities of NeuroControllerNative.fmu (see native_design.h).
 *
 * The rules and tolerances are those of fmu_controller.identifier_config, .controller_config,
 * .compensators and .matrix_equations; tests/fmu/test_native_design.py holds every result
 * against them.
 */
#include "native_design.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define NEUROFMU_COMP_SLIDING 3
#define NEUROFMU_COMP_LOCAL_OPTIMAL 4

/* ---- dense building blocks ------------------------------------------------------------------ */

int neurofmu_solve_linear(double *m, double *b, size_t k, size_t nrhs) {
    for (size_t col = 0; col < k; col++) {
        size_t pivot = col;
        for (size_t row = col + 1; row < k; row++)
            if (fabs(m[row * k + col]) > fabs(m[pivot * k + col])) pivot = row;
        if (!(fabs(m[pivot * k + col]) > 0.0)) return 1;
        if (pivot != col) {
            for (size_t j = 0; j < k; j++) {
                double t = m[col * k + j];
                m[col * k + j] = m[pivot * k + j];
                m[pivot * k + j] = t;
            }
            for (size_t j = 0; j < nrhs; j++) {
                double t = b[col * nrhs + j];
                b[col * nrhs + j] = b[pivot * nrhs + j];
                b[pivot * nrhs + j] = t;
            }
        }
        for (size_t row = col + 1; row < k; row++) {
            double f = m[row * k + col] / m[col * k + col];
            if (f == 0.0) continue;
            for (size_t j = col; j < k; j++) m[row * k + j] -= f * m[col * k + j];
            for (size_t j = 0; j < nrhs; j++) b[row * nrhs + j] -= f * b[col * nrhs + j];
        }
    }
    for (size_t col = k; col-- > 0;) {
        for (size_t j = 0; j < nrhs; j++) {
            double s = b[col * nrhs + j];
            for (size_t i = col + 1; i < k; i++) s -= m[col * k + i] * b[i * nrhs + j];
            b[col * nrhs + j] = s / m[col * k + col];
        }
    }
    for (size_t i = 0; i < k * nrhs; i++)
        if (!isfinite(b[i])) return 1;
    return 0;
}

int neurofmu_solve_lyapunov(const double *a, const double *q, double *p, size_t n, double *work) {
    /* Kronecker form: (AᵀP + PA)_ij = Σ_k A_ki P_kj + Σ_k P_ik A_kj, unknowns P_ij at i·n + j */
    size_t k = n * n;
    double *m = work;
    memset(m, 0, k * k * sizeof(double));
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) {
            size_t row = i * n + j;
            for (size_t l = 0; l < n; l++) {
                m[row * k + l * n + j] += a[l * n + i];
                m[row * k + i * n + l] += a[l * n + j];
            }
            p[row] = -q[row];
        }
    return neurofmu_solve_linear(m, p, k, 1);
}

static void sort_ascending(double *v, size_t n) {
    for (size_t i = 1; i < n; i++)
        for (size_t j = i; j > 0 && v[j - 1] > v[j]; j--) {
            double t = v[j];
            v[j] = v[j - 1];
            v[j - 1] = t;
        }
}

void neurofmu_symmetric_eigenvalues(const double *s, double *eigenvalues, size_t n, double *a) {
    memcpy(a, s, n * n * sizeof(double));
    for (int sweep = 0; sweep < 100; sweep++) {
        double off = 0.0, diag = 0.0;
        for (size_t i = 0; i < n; i++) {
            diag += a[i * n + i] * a[i * n + i];
            for (size_t j = i + 1; j < n; j++) off += a[i * n + j] * a[i * n + j];
        }
        if (off == 0.0 || off <= 1e-36 * diag) break;
        for (size_t p = 0; p < n; p++)
            for (size_t q = p + 1; q < n; q++) {
                double apq = a[p * n + q];
                if (apq == 0.0) continue;
                double theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), sn = t * c;
                for (size_t k = 0; k < n; k++) { /* columns p, q */
                    double kp = a[k * n + p], kq = a[k * n + q];
                    a[k * n + p] = c * kp - sn * kq;
                    a[k * n + q] = sn * kp + c * kq;
                }
                for (size_t k = 0; k < n; k++) { /* rows p, q */
                    double pk = a[p * n + k], qk = a[q * n + k];
                    a[p * n + k] = c * pk - sn * qk;
                    a[q * n + k] = sn * pk + c * qk;
                }
            }
    }
    for (size_t i = 0; i < n; i++) eigenvalues[i] = a[i * n + i];
    sort_ascending(eigenvalues, n);
}

void neurofmu_singular_values(const double *a, double *values, size_t n, double *u) {
    /* one-sided Jacobi (Hestenes): orthogonalise the columns; their norms are the values */
    memcpy(u, a, n * n * sizeof(double));
    for (int sweep = 0; sweep < 100; sweep++) {
        int rotated = 0;
        for (size_t p = 0; p < n; p++)
            for (size_t q = p + 1; q < n; q++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (size_t k = 0; k < n; k++) {
                    alpha += u[k * n + p] * u[k * n + p];
                    beta += u[k * n + q] * u[k * n + q];
                    gamma += u[k * n + p] * u[k * n + q];
                }
                if (!(fabs(gamma) > 1e-15 * sqrt(alpha * beta))) continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma);
                double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                for (size_t k = 0; k < n; k++) {
                    double kp = u[k * n + p], kq = u[k * n + q];
                    u[k * n + p] = c * kp - s * kq;
                    u[k * n + q] = s * kp + c * kq;
                }
            }
        if (!rotated) break;
    }
    for (size_t j = 0; j < n; j++) {
        double s = 0.0;
        for (size_t k = 0; k < n; k++) s += u[k * n + j] * u[k * n + j];
        values[j] = -sqrt(s);
    }
    sort_ascending(values, n); /* descending by magnitude */
    for (size_t j = 0; j < n; j++) values[j] = -values[j];
}

#define H(i, j) h[((i) - 1) * n + ((j) - 1)] /* 1-based access to the Hessenberg matrix */
#define SIGN(a, b) ((b) >= 0.0 ? fabs(a) : -fabs(a))

static void hessenberg(double *h, size_t n) {
    /* Gaussian elimination with pivoting to upper Hessenberg form (similarity transform) */
    for (size_t m = 2; m < n; m++) {
        double x = 0.0;
        size_t i = m;
        for (size_t j = m; j <= n; j++)
            if (fabs(H(j, m - 1)) > fabs(x)) {
                x = H(j, m - 1);
                i = j;
            }
        if (i != m) {
            for (size_t j = m - 1; j <= n; j++) {
                double t = H(i, j);
                H(i, j) = H(m, j);
                H(m, j) = t;
            }
            for (size_t j = 1; j <= n; j++) {
                double t = H(j, i);
                H(j, i) = H(j, m);
                H(j, m) = t;
            }
        }
        if (x != 0.0)
            for (i = m + 1; i <= n; i++) {
                double y = H(i, m - 1);
                if (y == 0.0) continue;
                y /= x;
                H(i, m - 1) = 0.0;
                for (size_t j = m; j <= n; j++) H(i, j) -= y * H(m, j);
                for (size_t j = 1; j <= n; j++) H(j, m) += y * H(j, i);
            }
    }
}

int neurofmu_eigenvalues(const double *a, double *wr, double *wi, size_t n, double *h) {
    /* Hessenberg QR with Francis double shifts (the classic EISPACK hqr scheme) */
    memcpy(h, a, n * n * sizeof(double));
    hessenberg(h, n);
    double anorm = 0.0, t = 0.0;
    for (size_t i = 1; i <= n; i++)
        for (size_t j = (i > 1 ? i - 1 : 1); j <= n; j++) anorm += fabs(H(i, j));
    long nn = (long)n;
    while (nn >= 1) {
        int its = 0;
        long l;
        do {
            for (l = nn; l >= 2; l--) {
                double s = fabs(H(l - 1, l - 1)) + fabs(H(l, l));
                if (s == 0.0) s = anorm;
                if (fabs(H(l, l - 1)) + s == s) {
                    H(l, l - 1) = 0.0;
                    break;
                }
            }
            double x = H(nn, nn);
            if (l == nn) {
                wr[nn - 1] = x + t;
                wi[nn - 1] = 0.0;
                nn--;
            } else {
                double y = H(nn - 1, nn - 1), w = H(nn, nn - 1) * H(nn - 1, nn);
                if (l == nn - 1) {
                    double p = 0.5 * (y - x), q = p * p + w, z = sqrt(fabs(q));
                    x += t;
                    if (q >= 0.0) {
                        z = p + SIGN(z, p);
                        wr[nn - 2] = wr[nn - 1] = x + z;
                        if (z != 0.0) wr[nn - 1] = x - w / z;
                        wi[nn - 2] = wi[nn - 1] = 0.0;
                    } else {
                        wr[nn - 2] = wr[nn - 1] = x + p;
                        wi[nn - 2] = -z;
                        wi[nn - 1] = z;
                    }
                    nn -= 2;
                } else {
                    if (its == 60) return 1;
                    if (its == 10 || its == 20) { /* exceptional shift */
                        t += x;
                        for (long i = 1; i <= nn; i++) H(i, i) -= x;
                        double s = fabs(H(nn, nn - 1)) + fabs(H(nn - 1, nn - 2));
                        y = x = 0.75 * s;
                        w = -0.4375 * s * s;
                    }
                    ++its;
                    long m;
                    double p = 0.0, q = 0.0, r = 0.0, z;
                    for (m = nn - 2; m >= l; m--) {
                        z = H(m, m);
                        r = x - z;
                        double s = y - z;
                        p = (r * s - w) / H(m + 1, m) + H(m, m + 1);
                        q = H(m + 1, m + 1) - z - r - s;
                        r = H(m + 2, m + 1);
                        s = fabs(p) + fabs(q) + fabs(r);
                        p /= s;
                        q /= s;
                        r /= s;
                        if (m == l) break;
                        double u = fabs(H(m, m - 1)) * (fabs(q) + fabs(r));
                        double v = fabs(p) * (fabs(H(m - 1, m - 1)) + fabs(z) + fabs(H(m + 1, m + 1)));
                        if (u + v == v) break;
                    }
                    for (long i = m + 2; i <= nn; i++) {
                        H(i, i - 2) = 0.0;
                        if (i != m + 2) H(i, i - 3) = 0.0;
                    }
                    for (long k = m; k <= nn - 1; k++) {
                        if (k != m) {
                            p = H(k, k - 1);
                            q = H(k + 1, k - 1);
                            r = 0.0;
                            if (k != nn - 1) r = H(k + 2, k - 1);
                            if ((x = fabs(p) + fabs(q) + fabs(r)) != 0.0) {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        double s = SIGN(sqrt(p * p + q * q + r * r), p);
                        if (s != 0.0) {
                            if (k == m) {
                                if (l != m) H(k, k - 1) = -H(k, k - 1);
                            } else {
                                H(k, k - 1) = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            z = r / s;
                            q /= p;
                            r /= p;
                            for (long j = k; j <= nn; j++) {
                                p = H(k, j) + q * H(k + 1, j);
                                if (k != nn - 1) {
                                    p += r * H(k + 2, j);
                                    H(k + 2, j) -= p * z;
                                }
                                H(k + 1, j) -= p * y;
                                H(k, j) -= p * x;
                            }
                            long mmin = nn < k + 3 ? nn : k + 3;
                            for (long i = l; i <= mmin; i++) {
                                p = x * H(i, k) + y * H(i, k + 1);
                                if (k != nn - 1) {
                                    p += z * H(i, k + 2);
                                    H(i, k + 2) -= p * r;
                                }
                                H(i, k + 1) -= p * q;
                                H(i, k) -= p;
                            }
                        }
                    }
                }
            }
        } while (nn >= 1 && l < nn - 1);
    }
    for (size_t i = 0; i < n; i++)
        if (!isfinite(wr[i]) || !isfinite(wi[i])) return 1;
    return 0;
}
#undef H
#undef SIGN

/* ---- validation helpers --------------------------------------------------------------------- */

typedef struct {
    size_t n;
    double *work;  /* n⁴ + n² (Lyapunov) */
    double *tmp;   /* n² scratch of the eigen/SVD routines */
    double *mat;   /* n² */
    double *mat2;  /* n² */
    double *re, *im;
    char *message;
    size_t size;
} context;

static int fail(context *c, int code, const char *format, ...) {
    if (c->message != NULL && c->size > 0) {
        va_list args;
        va_start(args, format);
        vsnprintf(c->message, c->size, format, args);
        va_end(args);
    }
    return code;
}

static double max_abs(const double *m, size_t count) {
    double s = 0.0;
    for (size_t i = 0; i < count; i++) s = fmax(s, fabs(m[i]));
    return s;
}

static int all_finite(const double *m, size_t count) {
    for (size_t i = 0; i < count; i++)
        if (!isfinite(m[i])) return 0;
    return 1;
}

static double asymmetry(const double *m, size_t n) {
    double s = 0.0;
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) s = fmax(s, fabs(m[i * n + j] - m[j * n + i]));
    return s;
}

/* λmin or λmax of the symmetric part of m */
static double symmetric_part_eigenvalue(context *c, const double *m, int largest) {
    size_t n = c->n;
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) c->mat2[i * n + j] = 0.5 * (m[i * n + j] + m[j * n + i]);
    neurofmu_symmetric_eigenvalues(c->mat2, c->re, n, c->tmp);
    return largest ? c->re[n - 1] : c->re[0];
}

static void symmetrise(double *m, size_t n) {
    for (size_t i = 0; i < n; i++)
        for (size_t j = i + 1; j < n; j++) {
            double s = 0.5 * (m[i * n + j] + m[j * n + i]);
            m[i * n + j] = m[j * n + i] = s;
        }
}

static void multiply(const double *a, const double *b, double *out, size_t n) {
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) {
            double s = 0.0;
            for (size_t k = 0; k < n; k++) s += a[i * n + k] * b[k * n + j];
            out[i * n + j] = s;
        }
}

/* out = a⁻¹ b (a copied into c->mat); 1 when a is singular */
static int solve_matrix(context *c, const double *a, const double *b, double *out) {
    size_t n = c->n;
    memcpy(c->mat, a, n * n * sizeof(double));
    memcpy(out, b, n * n * sizeof(double));
    return neurofmu_solve_linear(c->mat, out, n, n);
}

/* the Python rule "_symmetric_positive_definite" of matrix_equations (tolerance 1e-8) */
static int equation_spd(context *c, const char *equation, const char *name, double *m) {
    size_t n = c->n;
    double scale = fmax(1.0, max_abs(m, n * n));
    if (!all_finite(m, n * n) || asymmetry(m, n) > 1e-8 * scale)
        return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                    "%s has no symmetric positive-definite solution: %s is not symmetric", equation,
                    name);
    double smallest = symmetric_part_eigenvalue(c, m, 0);
    if (!(smallest > 0.0))
        return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                    "%s has no symmetric positive-definite solution: %s is not positive definite "
                    "(smallest eigenvalue %.3g)",
                    equation, name, smallest);
    symmetrise(m, n);
    return NEUROFMU_DESIGN_OK;
}

/* the ConfigurationError rules "_require_spd" (tolerance 1e-12) */
static int parameter_spd(context *c, const char *name, const double *m) {
    size_t n = c->n;
    if (asymmetry(m, n) > 1e-12 * fmax(1.0, max_abs(m, n * n)))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter %s: must be symmetric", name);
    if (!(symmetric_part_eigenvalue(c, m, 0) > 0.0))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter %s: must be positive definite", name);
    return NEUROFMU_DESIGN_OK;
}

static int finite_matrix(context *c, const char *name, const double *m) {
    if (m == NULL) return fail(c, NEUROFMU_DESIGN_INVALID, "parameter %s: missing", name);
    if (!all_finite(m, c->n * c->n))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter %s: must be finite (no NaN or inf)",
                    name);
    return NEUROFMU_DESIGN_OK;
}

static int eigenvalues_of(context *c, const char *name, const double *m) {
    if (neurofmu_eigenvalues(m, c->re, c->im, c->n, c->tmp) != 0)
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter %s: its eigenvalues could not be computed", name);
    return NEUROFMU_DESIGN_OK;
}

#define CHECK(call)                                                                               \
    do {                                                                                          \
        int status_ = (call);                                                                     \
        if (status_ != NEUROFMU_DESIGN_OK) return status_;                                        \
    } while (0)

/* ---- the identifier (identifier_config.IdentifierConfig) ------------------------------------ */

static int check_identifier(context *c, const neurofmu_design_parameters *p,
                            neurofmu_design_derived *out) {
    size_t n = c->n;
    CHECK(finite_matrix(c, "A", p->a_matrix));
    CHECK(eigenvalues_of(c, "A", p->a_matrix));
    double abscissa = -INFINITY;
    for (size_t i = 0; i < n; i++) abscissa = fmax(abscissa, c->re[i]);
    if (!(abscissa < 0.0))
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter A: must be Hurwitz (stable), max Re λ = %.6g", abscissa);
    const char *rates[2] = {"K1P", "K2P"};
    const double *rate[2] = {p->k1p, p->k2p};
    for (int r = 0; r < 2; r++) {
        CHECK(finite_matrix(c, rates[r], rate[r]));
        CHECK(eigenvalues_of(c, rates[r], rate[r]));
        double scale = 0.0, imag = 0.0;
        int positive = 1;
        for (size_t i = 0; i < n; i++) {
            scale = fmax(scale, hypot(c->re[i], c->im[i]));
            imag = fmax(imag, fabs(c->im[i]));
            positive = positive && c->re[i] > 0.0;
        }
        if (imag > 1e-10 * scale || !positive)
            return fail(c, NEUROFMU_DESIGN_INVALID,
                        "parameter %s: must be positive definite (a product K·P of symmetric "
                        "positive-definite matrices, Remark 5: real positive eigenvalues)",
                        rates[r]);
    }
    if (!(p->eta >= 0.0 && isfinite(p->eta)))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter eta: must be finite and >= 0, got %g",
                    p->eta);
    CHECK(finite_matrix(c, "Q0", p->q0));
    if (asymmetry(p->q0, n) > 1e-12 * fmax(1.0, max_abs(p->q0, n * n)))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter Q0: must be symmetric");
    double lambda_min_q0 = symmetric_part_eigenvalue(c, p->q0, 0);
    if (!(lambda_min_q0 > 0.0))
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter Q0: must be positive definite, smallest eigenvalue %.6g",
                    lambda_min_q0);
    out->dead_zone_threshold = p->eta / lambda_min_q0;
    CHECK(finite_matrix(c, "W2_0", p->w2_0));
    double norm = 0.0;
    for (size_t i = 0; i < n * n; i++) norm += p->w2_0[i] * p->w2_0[i];
    norm = sqrt(norm);
    if (!(p->r > 0.0 && isfinite(p->r)))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter r: must be finite and > 0, got %g",
                    p->r);
    if (!(p->r < norm))
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter r: must be < ‖W2⁰‖_F = %.6g so that W2 ≠ 0 (16), got %g", norm,
                    p->r);
    neurofmu_singular_values(p->w2_0, c->re, n, c->tmp);
    out->sigma_min_w2_0 = c->re[n - 1];
    out->singular_weight_warning = p->r >= out->sigma_min_w2_0;
    return NEUROFMU_DESIGN_OK;
}

/* ---- the controller (controller_config.ControllerConfig) ------------------------------------ */

static int check_controller(context *c, const neurofmu_design_parameters *p) {
    size_t n = c->n;
    const char *psd[2] = {"kp", "kd"};
    const double *psd_m[2] = {p->kp, p->kd};
    for (int i = 0; i < 2; i++) {
        CHECK(finite_matrix(c, psd[i], psd_m[i]));
        if (!p->pd_any_gains && !(symmetric_part_eigenvalue(c, psd_m[i], 0) >= 0.0))
            return fail(c, NEUROFMU_DESIGN_INVALID,
                        "parameter %s: must be positive semi-definite (symmetric part)", psd[i]);
    }
    CHECK(finite_matrix(c, "q4", p->q4));
    CHECK(parameter_spd(c, "q4", p->q4));
    CHECK(finite_matrix(c, "r4", p->r4));
    CHECK(parameter_spd(c, "r4", p->r4));
    CHECK(finite_matrix(c, "lambda_outer", p->lambda_outer));
    CHECK(eigenvalues_of(c, "lambda_outer", p->lambda_outer));
    for (size_t i = 0; i < n; i++)
        if (!(c->re[i] > 0.0))
            return fail(c, NEUROFMU_DESIGN_INVALID,
                        "parameter lambda_outer: eigenvalues must have positive real part");
    if (!(p->k_sliding > 0.0 && isfinite(p->k_sliding)))
        return fail(c, NEUROFMU_DESIGN_INVALID, "parameter k_sliding: must be > 0 and finite, got %g",
                    p->k_sliding);
    if (!(p->disturbance_bound >= 0.0 && isfinite(p->disturbance_bound)))
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter disturbance_bound: must be finite and >= 0, got %g",
                    p->disturbance_bound);
    double k = p->k_local_optimal;
    if (!isnan(k) && k >= 0.0 && (k == 0.0 || isinf(k)))
        return fail(c, NEUROFMU_DESIGN_INVALID,
                    "parameter k_local_optimal: must be > 0 and finite (or negative/NaN for the "
                    "LQ gain), got %g",
                    k);
    return NEUROFMU_DESIGN_OK;
}

/* P3 of (59), the sliding gain of (61)/(90) and the gain rule (64) */
static int sliding_design(context *c, const neurofmu_design_parameters *p,
                          neurofmu_design_derived *out) {
    size_t n = c->n;
    static const char *const equation = "Lyapunov (59)";
    double *identity = c->mat2;
    for (size_t i = 0; i < n * n; i++) identity[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
    if (neurofmu_solve_lyapunov(p->a_matrix, identity, out->p3, n, c->work) != 0)
        return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                    "%s has no symmetric positive-definite solution: the Kronecker system is "
                    "singular",
                    equation);
    CHECK(equation_spd(c, equation, "P", out->p3));
    double residual = 0.0;
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) {
            double s = (i == j) ? 1.0 : 0.0;
            for (size_t l = 0; l < n; l++)
                s += p->a_matrix[l * n + i] * out->p3[l * n + j] +
                     out->p3[i * n + l] * p->a_matrix[l * n + j];
            residual = fmax(residual, fabs(s));
        }
    if (!(residual <= 1e-8 * 2.0))
        return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                    "%s has no symmetric positive-definite solution: the computed solution is "
                    "inaccurate (residual %.3g)",
                    equation, residual);
    if (p->sliding_p3_inverse) {
        for (size_t i = 0; i < n * n; i++) identity[i] = (i % (n + 1) == 0) ? p->k_sliding : 0.0;
        memcpy(c->tmp, identity, n * n * sizeof(double));
        if (solve_matrix(c, out->p3, c->tmp, out->sliding_gain) != 0)
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE, "%s: P3 is singular", equation);
    } else {
        for (size_t i = 0; i < n * n; i++)
            out->sliding_gain[i] = (i % (n + 1) == 0) ? p->k_sliding : 0.0;
    }
    if (p->compensator == NEUROFMU_COMP_SLIDING && p->sliding_p3_inverse &&
        p->disturbance_bound > 0.0) {
        double bound = symmetric_part_eigenvalue(c, out->p3, 1) * p->disturbance_bound;
        if (!(p->k_sliding > bound))
            return fail(c, NEUROFMU_DESIGN_INVALID,
                        "parameter k_sliding: k = %g does not satisfy (64) k > λmax(P3)·d̄ = %.6g",
                        p->k_sliding, bound);
    }
    return NEUROFMU_DESIGN_OK;
}

/* Λ4 of (76), P4 of (70), K = R4⁻¹P4 of (78) and the weight P of Ψ (72) */
static int local_optimal_design(context *c, const neurofmu_design_parameters *p,
                                neurofmu_design_derived *out) {
    size_t n = c->n;
    double k = p->k_local_optimal;
    out->has_p4 = 0;
    if (!isnan(k) && k > 0.0) {
        for (size_t i = 0; i < n * n; i++) out->local_optimal_gain[i] = (i % (n + 1) == 0) ? k : 0.0;
    } else if (p->compensator == NEUROFMU_COMP_LOCAL_OPTIMAL) {
        /* Λ4 = A Q4⁻¹ Aᵀ (76): Q4 symmetric positive definite, A not singular */
        double *lambda4 = c->work, *at = c->work + n * n, *q4inv_at = c->work + 2 * n * n;
        memcpy(c->mat, p->q4, n * n * sizeof(double));
        CHECK(equation_spd(c, "Λ4 (76)", "Q4", c->mat));
        neurofmu_singular_values(p->a_matrix, c->re, n, c->tmp);
        if (!(c->re[n - 1] > 0.0) || c->re[0] / c->re[n - 1] > 1e12)
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                        "Λ4 (76) has no symmetric positive-definite solution: A is singular");
        for (size_t i = 0; i < n; i++)
            for (size_t j = 0; j < n; j++) at[i * n + j] = p->a_matrix[j * n + i];
        if (solve_matrix(c, p->q4, at, q4inv_at) != 0)
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE, "Λ4 (76): Q4 is singular");
        multiply(p->a_matrix, q4inv_at, lambda4, n);
        symmetrise(lambda4, n);
        /* P4 = −Q4 A⁻¹, the unique solution of (70) with that Λ4: P4 = −(A⁻ᵀ Q4)ᵀ */
        double *solved = c->work + 3 * n * n;
        if (solve_matrix(c, at, p->q4, solved) != 0) /* Aᵀ X = Q4 → X = A⁻ᵀQ4 */
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE, "Riccati (70): A is singular");
        for (size_t i = 0; i < n; i++)
            for (size_t j = 0; j < n; j++) out->p4[i * n + j] = -solved[j * n + i];
        CHECK(equation_spd(c, "Riccati (70)", "P4 = -Q4 A^-1 (boundary of (13))", out->p4));
        /* residual of (70): AᵀP4 + P4A + P4Λ4P4 + Q4 */
        double *pl = c->work + n * n, *plp = c->work + 2 * n * n;
        multiply(out->p4, lambda4, pl, n);
        multiply(pl, out->p4, plp, n);
        double residual = 0.0;
        for (size_t i = 0; i < n; i++)
            for (size_t j = 0; j < n; j++) {
                double s = plp[i * n + j] + p->q4[i * n + j];
                for (size_t l = 0; l < n; l++)
                    s += p->a_matrix[l * n + i] * out->p4[l * n + j] +
                         out->p4[i * n + l] * p->a_matrix[l * n + j];
                residual = fmax(residual, fabs(s));
            }
        if (!(residual <= 1e-8 * fmax(1.0, max_abs(p->q4, n * n))))
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE,
                        "Riccati (70) has no symmetric positive-definite solution: the solution "
                        "is not positive definite or inaccurate (%.3g)",
                        residual);
        if (solve_matrix(c, p->r4, out->p4, out->local_optimal_gain) != 0)
            return fail(c, NEUROFMU_DESIGN_INFEASIBLE, "(78): R4 is singular");
        out->has_p4 = 1;
    } else {
        memset(out->local_optimal_gain, 0, n * n * sizeof(double));
    }
    if (out->has_p4)
        memcpy(out->local_optimal_weight, out->p4, n * n * sizeof(double));
    else
        multiply(p->r4, out->local_optimal_gain, out->local_optimal_weight, n);
    return NEUROFMU_DESIGN_OK;
}

/* the Kronecker matrix of (59), also used as four n×n scratch matrices by (70) */
static size_t large_block(size_t n) { return NEUROFMU_DESIGN_WORKSPACE(n) - 3 * n * n - 2 * n; }

size_t neurofmu_design_workspace_size(size_t n) { return NEUROFMU_DESIGN_WORKSPACE(n); }

int neurofmu_design_derive(const neurofmu_design_parameters *p, double *work,
                           neurofmu_design_derived *out, char *message, size_t size) {
    if (message != NULL && size > 0) message[0] = '\0';
    context c = {0};
    c.message = message;
    c.size = size;
    if (p == NULL || work == NULL || out == NULL || p->n == 0 || out->p3 == NULL ||
        out->sliding_gain == NULL || out->p4 == NULL || out->local_optimal_gain == NULL ||
        out->local_optimal_weight == NULL)
        return fail(&c, NEUROFMU_DESIGN_INVALID, "design: missing argument");
    size_t n = p->n, k = n * n;
    c.n = n;
    c.work = work;
    c.tmp = work + large_block(n); /* k */
    c.mat = c.tmp + k;           /* k */
    c.mat2 = c.mat + k;          /* k */
    c.re = c.mat2 + k;           /* n */
    c.im = c.re + n;             /* n */
    out->has_p4 = 0;
    out->singular_weight_warning = 0;
    CHECK(check_identifier(&c, p, out));
    CHECK(check_controller(&c, p));
    CHECK(sliding_design(&c, p, out));
    CHECK(local_optimal_design(&c, p, out));
    return NEUROFMU_DESIGN_OK;
}
