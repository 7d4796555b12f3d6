/*
 * neurofmu_qp.c — the QP of the constrained local optimal compensator (77), solved by daqp
 * (compiled in when NEUROFMU_WITH_DAQP is defined and daqp's C sources are on the include
 * path; without it, configure rejects m > 0 with NEUROFMU_E_UNSUPPORTED).
 *
 *   min ½ Uᵀ(2R4)U + (2PΔ*)ᵀU   subject to   A U ≤ B0 − A0 U1
 *
 * with A = A0 (printed (77)) or A0 [W2φ]⁻¹ (qp_on_input). The workspace is set up once in
 * configure (the only allocation); every step updates f, A, the bounds and a cold working set
 * and solves, as daqp.solve of the Python reference does from scratch.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "neurofmu_core_internal.h"

#ifdef NEUROFMU_WITH_DAQP
#include "api.h"
#include "utils.h"

typedef struct {
    DAQPWorkspace work;
    DAQPProblem problem;
    double *h, *f, *a, *bupper, *blower, *x, *lam;
    int *sense;
} qp_t;

int neurofmu_core_has_qp(void) { return 1; }

static void qp_free(qp_t *q) {
    if (q->work.settings != NULL || q->work.M != NULL) {
        free_daqp_workspace(&q->work);
        free_daqp_ldp(&q->work);
    }
    free(q->h);
    free(q->sense);
    free(q);
}

int neurofmu_qp_create(neurofmu_core *c) {
    size_t n = c->sizes.n, m = c->sizes.n_constraints, i;
    double setup_time = 0.0;
    int flag;
    qp_t *q;
    neurofmu_qp_destroy(c);
    q = (qp_t *)calloc(1, sizeof(qp_t));
    if (q == NULL) {
        return NEUROFMU_E_MEMORY;
    }
    q->h = (double *)calloc(n * n + n + m * n + 2 * m + n + m + 1, sizeof(double));
    q->sense = (int *)calloc(m + 1, sizeof(int));
    if (q->h == NULL || q->sense == NULL) {
        free(q->h);
        free(q->sense);
        free(q);
        return NEUROFMU_E_MEMORY;
    }
    q->f = q->h + n * n;
    q->a = q->f + n;
    q->bupper = q->a + m * n;
    q->blower = q->bupper + m;
    q->x = q->blower + m;
    q->lam = q->x + n;
    for (i = 0; i < n * n; ++i) {
        q->h[i] = 2.0 * c->r4[i];
    }
    memcpy(q->a, c->a0, m * n * sizeof(double));
    for (i = 0; i < m; ++i) {
        q->bupper[i] = c->b0[i];
        q->blower[i] = -1e30;
    }
    q->problem.n = (int)n;
    q->problem.m = (int)m;
    q->problem.ms = 0;
    q->problem.H = q->h;
    q->problem.f = q->f;
    q->problem.A = q->a;
    q->problem.bupper = q->bupper;
    q->problem.blower = q->blower;
    q->problem.sense = q->sense;
    q->problem.break_points = NULL;
    q->problem.nh = 0;
    q->problem.problem_type = 0;
    flag = setup_daqp_main(&q->problem, &q->work, &setup_time, DAQP_UPDATE_unconstrained);
    if (flag < 0) {
        qp_free(q);
        neurofmu_set_message(c, "the QP of (77) could not be set up (daqp flag %d: is R4 "
                                "positive definite?)", flag);
        return NEUROFMU_E_DESIGN;
    }
    c->qp = q;
    return NEUROFMU_OK;
}

void neurofmu_qp_destroy(neurofmu_core *c) {
    if (c->qp != NULL) {
        qp_free((qp_t *)c->qp);
        c->qp = NULL;
    }
}

int neurofmu_qp_solve(neurofmu_core *c, const double *f, const double *a, const double *bupper,
                      double *u2) {
    qp_t *q = (qp_t *)c->qp;
    size_t n = c->sizes.n, m = c->sizes.n_constraints;
    DAQPResult result;
    int flag, mask = DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense |
                     DAQP_UPDATE_unconstrained;
    memcpy(q->f, f, n * sizeof(double));
    memcpy(q->bupper, bupper, m * sizeof(double));
    memset(q->sense, 0, m * sizeof(int)); /* a cold start, as a one-shot solve */
    if (c->qp_on_input) {
        memcpy(q->a, a, m * n * sizeof(double));
        mask |= DAQP_UPDATE_M;
    }
    flag = daqp_update_ldp(mask, &q->work, &q->problem);
    if (flag < 0) {
        return flag;
    }
    memset(&result, 0, sizeof result);
    result.x = q->x;
    result.lam = q->lam;
    daqp_solve(&result, &q->work);
    memcpy(u2, q->x, n * sizeof(double));
    return result.exitflag;
}

#else /* no QP solver in this build */

int neurofmu_core_has_qp(void) { return 0; }

int neurofmu_qp_create(neurofmu_core *c) {
    neurofmu_set_message(c, "constraints (77) with m = %zu need the QP solver daqp, which this "
                            "build of the native core does not include",
                         c->sizes.n_constraints);
    return NEUROFMU_E_UNSUPPORTED;
}

void neurofmu_qp_destroy(neurofmu_core *c) { (void)c; }

int neurofmu_qp_solve(neurofmu_core *c, const double *f, const double *a, const double *bupper,
                      double *u2) {
    (void)c, (void)f, (void)a, (void)bupper, (void)u2;
    return -1;
}

#endif
