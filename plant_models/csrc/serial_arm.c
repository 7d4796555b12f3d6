/* Rigid-body dynamics of a serial chain of revolute joints (serial_arm.h). C99. */
#include "serial_arm.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* ---- small 3-vector and 3×3 helpers (row-major matrices) ------------------------------------ */

static void cross(const double *a, const double *b, double *out) {
    double x = a[1] * b[2] - a[2] * b[1];
    double y = a[2] * b[0] - a[0] * b[2];
    double z = a[0] * b[1] - a[1] * b[0];
    out[0] = x, out[1] = y, out[2] = z;
}

static double dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void mat_vec(const double *m, const double *v, double *out) { /* out = m v */
    double x = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    double y = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    double z = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
    out[0] = x, out[1] = y, out[2] = z;
}

static void mat_t_vec(const double *m, const double *v, double *out) { /* out = mᵀ v */
    double x = m[0] * v[0] + m[3] * v[1] + m[6] * v[2];
    double y = m[1] * v[0] + m[4] * v[1] + m[7] * v[2];
    double z = m[2] * v[0] + m[5] * v[1] + m[8] * v[2];
    out[0] = x, out[1] = y, out[2] = z;
}

static void mat_mul(const double *a, const double *b, double *out) { /* out = a b */
    double r[9];
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    memcpy(out, r, sizeof r);
}

/* out = a bᵀ */
static void mat_mul_t(const double *a, const double *b, double *out) {
    double r[9];
    int i, j;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            r[3 * i + j] = a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1] +
                           a[3 * i + 2] * b[3 * j + 2];
    memcpy(out, r, sizeof r);
}

/* URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll) */
static void rpy_matrix(const double *rpy, double *r) {
    double cr = cos(rpy[0]), sr = sin(rpy[0]), cp = cos(rpy[1]), sp = sin(rpy[1]);
    double cy = cos(rpy[2]), sy = sin(rpy[2]);
    r[0] = cy * cp, r[1] = cy * sp * sr - sy * cr, r[2] = cy * sp * cr + sy * sr;
    r[3] = sy * cp, r[4] = sy * sp * sr + cy * cr, r[5] = sy * sp * cr - cy * sr;
    r[6] = -sp, r[7] = cp * sr, r[8] = cp * cr;
}

/* Rodrigues: rotation by angle about the unit axis */
static void axis_angle(const double *axis, double angle, double *r) {
    double c = cos(angle), s = sin(angle), t = 1.0 - c;
    double x = axis[0], y = axis[1], z = axis[2];
    r[0] = t * x * x + c, r[1] = t * x * y - s * z, r[2] = t * x * z + s * y;
    r[3] = t * x * y + s * z, r[4] = t * y * y + c, r[5] = t * y * z - s * x;
    r[6] = t * x * z - s * y, r[7] = t * y * z + s * x, r[8] = t * z * z + c;
}

/* Q_i = R(origin_rpy_i) Rot(axis_i, q_i): body i's axes in body i − 1 */
static void joint_rotation(const serial_arm_model *m, size_t i, double q, double *out) {
    double turn[9];
    axis_angle(m->axis[i], q, turn);
    mat_mul(m->rotation[i], turn, out);
}

/* ---- configuration ------------------------------------------------------------------------- */

static int fail(char *message, size_t size, const char *format, ...) {
    va_list args;
    if (message != NULL && size > 0) {
        va_start(args, format);
        vsnprintf(message, size, format, args);
        va_end(args);
    }
    return SERIAL_ARM_E_PARAMETER;
}

static int all_finite(const double *v, size_t count) {
    size_t k;
    for (k = 0; k < count; ++k)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* symmetric 3×3 from (ixx ixy ixz iyy iyz izz); positive semi-definite to rounding */
static int inertia_matrix(const double *six, double *out) {
    double scale = fabs(six[0]) + fabs(six[3]) + fabs(six[5]);
    double tol = 1e-12 * scale, minor_xy, minor_xz, minor_yz, det;
    out[0] = six[0], out[1] = six[1], out[2] = six[2];
    out[3] = six[1], out[4] = six[3], out[5] = six[4];
    out[6] = six[2], out[7] = six[4], out[8] = six[5];
    minor_xy = out[0] * out[4] - out[1] * out[1];
    minor_xz = out[0] * out[8] - out[2] * out[2];
    minor_yz = out[4] * out[8] - out[5] * out[5];
    det = out[0] * minor_yz - out[1] * (out[1] * out[8] - out[5] * out[2]) +
          out[2] * (out[1] * out[5] - out[4] * out[2]);
    return out[0] >= -tol && out[4] >= -tol && out[8] >= -tol && minor_xy >= -tol * scale &&
           minor_xz >= -tol * scale && minor_yz >= -tol * scale && det >= -tol * scale * scale;
}

/* add a body (mass, centre c, inertia about c) to (mass, first moment, inertia about the origin) */
static void add_body(serial_arm_model *m, size_t i, double mass, const double *c,
                     const double *inertia_c) {
    double cc = dot(c, c);
    int a, b;
    m->mass[i] += mass;
    for (a = 0; a < 3; ++a) {
        m->first_moment[i][a] += mass * c[a];
        for (b = 0; b < 3; ++b) /* parallel axes: I_O = I_c + m (c·c E − c cᵀ) */
            m->inertia[i][3 * a + b] +=
                inertia_c[3 * a + b] + mass * ((a == b ? cc : 0.0) - c[a] * c[b]);
    }
}

int serial_arm_configure(serial_arm_model *m, const serial_arm_parameters *p, char *message,
                         size_t size) {
    size_t i, n;
    static const double zero[9] = {0};
    if (m == NULL || p == NULL) return fail(message, size, "model or parameters is NULL");
    n = p->n;
    if (n < 1 || n > SERIAL_ARM_MAX_JOINTS)
        return fail(message, size, "n = %zu: must be in 1..%d", n, SERIAL_ARM_MAX_JOINTS);
    if (p->origin_xyz == NULL || p->origin_rpy == NULL || p->axis == NULL || p->mass == NULL ||
        p->com == NULL || p->inertia == NULL || p->damping == NULL || p->friction == NULL ||
        p->payload_com == NULL)
        return fail(message, size, "a parameter array is NULL");
    if (!(isfinite(p->friction_smoothing) && p->friction_smoothing > 0.0))
        return fail(message, size, "friction_smoothing = %g: must be finite and > 0",
                    p->friction_smoothing);
    if (!(isfinite(p->gravity) && p->gravity >= 0.0))
        return fail(message, size, "gravity = %g: must be finite and >= 0", p->gravity);
    if (!(isfinite(p->payload_mass) && p->payload_mass >= 0.0))
        return fail(message, size, "payload_mass = %g: must be finite and >= 0", p->payload_mass);
    if (!all_finite(p->payload_com, 3))
        return fail(message, size, "payload_com: must be finite");
    memset(m, 0, sizeof *m);
    m->n = n;
    m->friction_smoothing = p->friction_smoothing;
    m->gravity = p->gravity;
    for (i = 0; i < n; ++i) {
        const double *axis = p->axis + 3 * i;
        double norm = sqrt(dot(axis, axis)), inertia_c[9];
        if (!all_finite(p->origin_xyz + 3 * i, 3) || !all_finite(p->origin_rpy + 3 * i, 3))
            return fail(message, size, "joint %zu: origin must be finite", i + 1);
        if (!(isfinite(norm) && norm > 0.0))
            return fail(message, size, "joint %zu: axis must be finite and nonzero", i + 1);
        if (!(isfinite(p->mass[i]) && p->mass[i] >= 0.0))
            return fail(message, size, "link %zu: mass = %g must be finite and >= 0", i + 1,
                        p->mass[i]);
        if (!all_finite(p->com + 3 * i, 3) || !all_finite(p->inertia + 6 * i, 6))
            return fail(message, size, "link %zu: centre of mass and inertia must be finite",
                        i + 1);
        if (!inertia_matrix(p->inertia + 6 * i, inertia_c))
            return fail(message, size, "link %zu: inertia is not positive semi-definite", i + 1);
        if (!(isfinite(p->damping[i]) && p->damping[i] >= 0.0 && isfinite(p->friction[i]) &&
              p->friction[i] >= 0.0))
            return fail(message, size, "joint %zu: damping and friction must be finite and >= 0",
                        i + 1);
        rpy_matrix(p->origin_rpy + 3 * i, m->rotation[i]);
        memcpy(m->position[i], p->origin_xyz + 3 * i, 3 * sizeof(double));
        m->axis[i][0] = axis[0] / norm, m->axis[i][1] = axis[1] / norm;
        m->axis[i][2] = axis[2] / norm;
        add_body(m, i, p->mass[i], p->com + 3 * i, inertia_c);
        m->damping[i] = p->damping[i];
        m->friction[i] = p->friction[i];
    }
    add_body(m, n - 1, p->payload_mass, p->payload_com, zero);
    return SERIAL_ARM_OK;
}

/* ---- recursive Newton–Euler --------------------------------------------------------------- */

void serial_arm_inverse_dynamics(const serial_arm_model *m, const double *q, const double *qd,
                                 const double *qdd, double gravity_scale, double *tau) {
    size_t i, n = m->n;
    double rot[SERIAL_ARM_MAX_JOINTS][9];
    double force[SERIAL_ARM_MAX_JOINTS][3], moment[SERIAL_ARM_MAX_JOINTS][3];
    /* the base accelerates upwards at g: gravity on every body (Featherstone §5.3) */
    double w[3] = {0.0, 0.0, 0.0}, dw[3] = {0.0, 0.0, 0.0};
    double a[3] = {0.0, 0.0, gravity_scale * m->gravity};
    for (i = 0; i < n; ++i) {
        const double *s = m->axis[i], *p = m->position[i], *h = m->first_moment[i];
        const double *inertia = m->inertia[i];
        double t1[3], t2[3], w_new[3], dw_new[3], a_new[3], jw[3];
        int k;
        joint_rotation(m, i, q[i], rot[i]);
        /* origin acceleration: Qᵀ (a + ω̇ × p + ω × (ω × p)) */
        cross(dw, p, t1);
        cross(w, p, t2);
        cross(w, t2, t2);
        for (k = 0; k < 3; ++k) t1[k] += a[k] + t2[k];
        mat_t_vec(rot[i], t1, a_new);
        /* ω = Qᵀ ω_p + s q̇;  ω̇ = Qᵀ ω̇_p + s q̈ + (Qᵀ ω_p) × s q̇ */
        mat_t_vec(rot[i], w, t1);
        mat_t_vec(rot[i], dw, t2);
        cross(t1, s, dw_new);
        for (k = 0; k < 3; ++k) {
            dw_new[k] = t2[k] + s[k] * qdd[i] + dw_new[k] * qd[i];
            w_new[k] = t1[k] + s[k] * qd[i];
        }
        memcpy(w, w_new, sizeof w), memcpy(dw, dw_new, sizeof dw), memcpy(a, a_new, sizeof a);
        /* f = m a + ω̇ × h + ω × (ω × h);  n = J ω̇ + ω × J ω + h × a (about the body origin) */
        cross(dw, h, t1);
        cross(w, h, t2);
        cross(w, t2, t2);
        for (k = 0; k < 3; ++k) force[i][k] = m->mass[i] * a[k] + t1[k] + t2[k];
        mat_vec(inertia, dw, moment[i]);
        mat_vec(inertia, w, jw);
        cross(w, jw, t1);
        cross(h, a, t2);
        for (k = 0; k < 3; ++k) moment[i][k] += t1[k] + t2[k];
    }
    for (i = n; i-- > 0;) {
        tau[i] = dot(m->axis[i], moment[i]);
        if (i > 0) { /* the body's total wrench, in its parent's coordinates, onto the parent */
            double f[3], t[3], arm[3];
            int k;
            mat_vec(rot[i], force[i], f);
            mat_vec(rot[i], moment[i], t);
            cross(m->position[i], f, arm);
            for (k = 0; k < 3; ++k) {
                force[i - 1][k] += f[k];
                moment[i - 1][k] += t[k] + arm[k];
            }
        }
    }
}

/* ---- composite-rigid-body algorithm ------------------------------------------------------ */

void serial_arm_mass_matrix(const serial_arm_model *m, const double *q, double *out) {
    size_t i, j, n = m->n;
    double rot[SERIAL_ARM_MAX_JOINTS][9];
    double mass = 0.0, h[3] = {0.0, 0.0, 0.0}, inertia[9] = {0};
    for (i = 0; i < n; ++i) joint_rotation(m, i, q[i], rot[i]);
    for (i = n; i-- > 0;) {
        double f[3], moment[3];
        int a, b;
        if (i + 1 < n) { /* the composite of bodies i+1.. into body i's coordinates and origin */
            const double *p = m->position[i + 1];
            double hq[3], jq[9], ph = 0.0, pp = dot(p, p);
            mat_vec(rot[i + 1], h, hq);
            mat_mul(rot[i + 1], inertia, jq);
            mat_mul_t(jq, rot[i + 1], jq);
            ph = dot(p, hq);
            for (a = 0; a < 3; ++a)
                for (b = 0; b < 3; ++b)
                    inertia[3 * a + b] = jq[3 * a + b] + (a == b ? 2.0 * ph + mass * pp : 0.0) -
                                         p[a] * hq[b] - hq[a] * p[b] - mass * p[a] * p[b];
            for (a = 0; a < 3; ++a) h[a] = hq[a] + mass * p[a];
        }
        mass += m->mass[i];
        for (a = 0; a < 9; ++a) inertia[a] += m->inertia[i][a];
        for (a = 0; a < 3; ++a) h[a] += m->first_moment[i][a];
        /* unit q̈_i, no velocity, no gravity: the wrench of the composite, up the chain */
        cross(m->axis[i], h, f);
        mat_vec(inertia, m->axis[i], moment);
        out[i * n + i] = dot(m->axis[i], moment);
        for (j = i; j-- > 0;) {
            double fp[3], tp[3], arm[3];
            mat_vec(rot[j + 1], f, fp);
            mat_vec(rot[j + 1], moment, tp);
            cross(m->position[j + 1], fp, arm);
            for (a = 0; a < 3; ++a) f[a] = fp[a], moment[a] = tp[a] + arm[a];
            out[i * n + j] = out[j * n + i] = dot(m->axis[j], moment);
        }
    }
}

void serial_arm_friction(const serial_arm_model *m, const double *qd, double *torque) {
    size_t i;
    for (i = 0; i < m->n; ++i)
        torque[i] = m->damping[i] * qd[i] + m->friction[i] * tanh(qd[i] / m->friction_smoothing);
}

/* ---- forward dynamics: Cholesky solve of M q̈ = τ − C q̇ − G − F ------------------------- */

int serial_arm_forward_dynamics(const serial_arm_model *m, const double *q, const double *qd,
                                const double *tau, double *qdd, double *work) {
    size_t i, j, k, n = m->n;
    double *l = work, *rhs = work + n * n, *friction = rhs + n;
    memset(qdd, 0, n * sizeof(double));
    serial_arm_inverse_dynamics(m, q, qd, qdd, 1.0, rhs); /* C q̇ + G */
    serial_arm_friction(m, qd, friction);
    for (i = 0; i < n; ++i) rhs[i] = tau[i] - rhs[i] - friction[i];
    serial_arm_mass_matrix(m, q, l);
    for (j = 0; j < n; ++j) { /* M = L Lᵀ in the lower triangle */
        double d = l[j * n + j];
        for (k = 0; k < j; ++k) d -= l[j * n + k] * l[j * n + k];
        if (!(d > 0.0)) return SERIAL_ARM_E_SINGULAR;
        d = sqrt(d);
        l[j * n + j] = d;
        for (i = j + 1; i < n; ++i) {
            double s = l[i * n + j];
            for (k = 0; k < j; ++k) s -= l[i * n + k] * l[j * n + k];
            l[i * n + j] = s / d;
        }
    }
    for (i = 0; i < n; ++i) { /* L y = rhs */
        double s = rhs[i];
        for (k = 0; k < i; ++k) s -= l[i * n + k] * qdd[k];
        qdd[i] = s / l[i * n + i];
    }
    for (i = n; i-- > 0;) { /* Lᵀ q̈ = y */
        double s = qdd[i];
        for (k = i + 1; k < n; ++k) s -= l[k * n + i] * qdd[k];
        qdd[i] = s / l[i * n + i];
    }
    return SERIAL_ARM_OK;
}

/* ---- energy -------------------------------------------------------------------------------- */

double serial_arm_energy(const serial_arm_model *m, const double *q, const double *qd) {
    size_t i, j, n = m->n;
    double mass_matrix[SERIAL_ARM_MAX_JOINTS * SERIAL_ARM_MAX_JOINTS];
    double kinetic = 0.0, potential = 0.0;
    double world[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, origin[3] = {0.0, 0.0, 0.0};
    serial_arm_mass_matrix(m, q, mass_matrix);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) kinetic += 0.5 * qd[i] * mass_matrix[i * n + j] * qd[j];
    for (i = 0; i < n; ++i) {
        double step[3], rot[9], h[3];
        mat_vec(world, m->position[i], step);
        for (j = 0; j < 3; ++j) origin[j] += step[j];
        joint_rotation(m, i, q[i], rot);
        mat_mul(world, rot, world);
        mat_vec(world, m->first_moment[i], h); /* m·c in base axes, about the body origin */
        potential += m->gravity * (m->mass[i] * origin[2] + h[2]);
    }
    return kinetic + potential;
}
