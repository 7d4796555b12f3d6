/* The master's stepping loop in C (cosim/fast_loop.py loads it; cosim/master.py is the
 * reference it reproduces bit for bit).
 *
 * One call runs the communication steps k_begin ... k_end - 1 of a fixed-step run through the
 * FMI functions the importer (fmpy) resolved, and returns early when the run ends (an FMU call
 * failed, a signal left its bound, a stop was requested) or when the recording buffer is full.
 * Per step, Gauss–Seidel (the components in their order):
 *
 *     sources -> signals                       (the source values at t_k)
 *     for each component: setReal(inputs) · doStep(t_k, h) · getReal(routed outputs)
 *     stop requested?                          -> interrupted after k + 1 steps
 *     each source FMU: doStep(t_k, h) · getReal  (the values at t_{k+1}, staged)
 *     at a recording point: sources -> signals, the recorded-only outputs read
 *     every signal finite and within its bound? (|s|·(1/b) <= 1; between recording points
 *                                    only the signals the step changed can have left it)
 *     at a recording point: one row (t_{k+1}, signals)
 *
 * Jacobi: every component's inputs are set, then every component steps, then every output is
 * read. The time of step k is t0 + k·h, computed as the Python loop computes it.
 */
#ifdef NEUROFMU_LOOP_TIMING
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#endif
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

#if defined(_WIN32)
#define LOOP_EXPORT __declspec(dllexport)
#else
#define LOOP_EXPORT __attribute__((visibility("default")))
#endif

/* FMU_CALL(slot, call) is the call itself; the benchmark's timing build (-DNEUROFMU_LOOP_TIMING)
 * also adds the call's duration to the slot's total (slot: the component's index, then the
 * sources'), to measure the FMUs' own cost per step against the loop's. */
#ifdef NEUROFMU_LOOP_TIMING
#include <time.h>
#define TIMED_SLOTS 64
static double call_seconds[TIMED_SLOTS];
static long long call_counts[TIMED_SLOTS];
static struct timespec call_started;

static double seconds_since(const struct timespec *start) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)(now.tv_sec - start->tv_sec) + 1e-9 * (double)(now.tv_nsec - start->tv_nsec);
}

static void call_start(void) { clock_gettime(CLOCK_MONOTONIC, &call_started); }

static fmi2Status call_stop(size_t slot, fmi2Status status) {
    size_t index = slot < TIMED_SLOTS ? slot : TIMED_SLOTS - 1;
    call_seconds[index] += seconds_since(&call_started);
    call_counts[index]++;
    return status;
}
#define FMU_CALL(slot, call) (call_start(), call_stop((slot), (call)))
#else
#define FMU_CALL(slot, call) (call)
#endif
#define COMPONENT_SLOT(loop, c) ((size_t)((c) - (loop)->components))
#define SOURCE_SLOT(loop, source) ((loop)->n_components + (size_t)((source) - (loop)->sources))

/* How a call of neurofmu_loop_run ended (LoopResult.ending). */
enum {
    LOOP_DONE = 0,        /* the steps up to k_end ran */
    LOOP_BUFFER_FULL = 1, /* the row just recorded filled the buffer: hand it over, resume */
    LOOP_STOPPED = 2,     /* a stop was requested (Ctrl-C): the components of step k ran */
    LOOP_DIVERGED = 3,    /* a signal is non-finite or beyond its bound after step k */
    LOOP_FMU_FAILED = 4,  /* an FMU call returned fmi2Error or fmi2Fatal */
    LOOP_READ_FAILED = 5  /* reading the recorded-only outputs failed (Gauss–Seidel) */
};

/* The FMU call that failed (LoopResult.call). */
enum { CALL_SET_REAL = 0, CALL_DO_STEP = 1, CALL_GET_REAL = 2, CALL_GET = 3 };

/* Integer, Enumeration or Boolean outputs of one FMU, recorded as doubles. */
typedef struct {
    int boolean; /* fmi2GetBoolean (else fmi2GetInteger) */
    size_t n;
    const fmi2ValueReference *vr;
    fmi2Integer *buffer;
    size_t offset; /* first signal index */
} LoopGroup;

typedef struct {
    fmi2Component component;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    size_t n_in;
    const fmi2ValueReference *in_vr;
    const size_t *in_index; /* signal index of each input's driver */
    fmi2Real *in_buffer;
    size_t n_step;                /* Real outputs read every step ... */
    size_t n_recorded;            /* ... and those read only at recording points, after them */
    const fmi2ValueReference *out_vr; /* n_step + n_recorded */
    size_t out_offset;            /* signal index of the first Real output */
    size_t n_groups;
    const LoopGroup *groups;
} LoopComponent;

/* A signal source computed by an FMU (the reference-trajectory FMU), or a constant one (no
 * FMU: do_step NULL, the stage holds its values). */
typedef struct {
    fmi2Component component;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    size_t n;
    const fmi2ValueReference *vr;
    fmi2Real *stage; /* the values at the next communication point */
    size_t offset;   /* signal index of the first value */
} LoopSource;

typedef struct {
    size_t n_components;
    const LoopComponent *components;
    size_t n_sources;
    const LoopSource *sources;
    double *signals;
    const double *inverse_bounds; /* 1/bound, 0 for an unbounded signal */
    size_t n_signals;
    /* the signals a Gauss–Seidel step between recording points changes (the sources and the
     * outputs read at every step): the others were checked when they were last read */
    size_t n_step_signals;
    const size_t *step_signals;
    double t0, h;
    long long every; /* steps per recorded row */
    double *records; /* capacity rows of 1 + n_signals */
    size_t capacity;
    int jacobi;
    const volatile int *stop; /* set (by the SIGINT handler) to stop after the current step */
} Loop;

typedef struct {
    long long steps;  /* steps completed (the Python loop's first return value) */
    int ending;       /* LOOP_* */
    size_t component; /* index of the failed FMU (components, then sources) */
    int call;         /* CALL_* */
    int status;       /* what the failed call returned */
    size_t row;       /* rows in the buffer */
} LoopResult;

static void sources_to_signals(const Loop *loop) {
    size_t s;
    for (s = 0; s < loop->n_sources; s++) {
        const LoopSource *source = &loop->sources[s];
        memcpy(loop->signals + source->offset, source->stage, source->n * sizeof(double));
    }
}

/* Steps every source FMU over [t, t + h] into its stage; the index of a failed one or -1. */
static long step_sources(const Loop *loop, double t, int *call, int *status) {
    size_t s;
    for (s = 0; s < loop->n_sources; s++) {
        const LoopSource *source = &loop->sources[s];
        fmi2Status done;
        if (source->do_step == NULL) continue; /* a constant: its stage never changes */
        done = FMU_CALL(SOURCE_SLOT(loop, source),
                        source->do_step(source->component, t, loop->h, fmi2True));
        if (done > fmi2Discard) {
            *call = CALL_DO_STEP;
            *status = (int)done;
            return (long)s;
        }
        done = FMU_CALL(SOURCE_SLOT(loop, source),
                        source->get_real(source->component, source->vr, source->n, source->stage));
        if (done > fmi2Discard) {
            *call = CALL_GET_REAL;
            *status = (int)done;
            return (long)s;
        }
    }
    return -1;
}

static fmi2Status set_inputs(const Loop *loop, const LoopComponent *c) {
    size_t i;
    for (i = 0; i < c->n_in; i++) c->in_buffer[i] = loop->signals[c->in_index[i]];
    return FMU_CALL(COMPONENT_SLOT(loop, c),
                    c->set_real(c->component, c->in_vr, c->n_in, c->in_buffer));
}

static fmi2Status step_component(const Loop *loop, const LoopComponent *c, double t) {
    return FMU_CALL(COMPONENT_SLOT(loop, c), c->do_step(c->component, t, loop->h, fmi2True));
}

/* The Real outputs read at every step (Gauss–Seidel): those routed or bounded. */
static fmi2Status read_routed(const Loop *loop, const LoopComponent *c) {
    return FMU_CALL(COMPONENT_SLOT(loop, c), c->get_real(c->component, c->out_vr, c->n_step,
                                                         loop->signals + c->out_offset));
}

/* The non-Real outputs into the signals; the worst status of the calls (all are made). */
static fmi2Status read_groups(const Loop *loop, const LoopComponent *c) {
    fmi2Status worst = fmi2OK;
    size_t g, i;
    for (g = 0; g < c->n_groups; g++) {
        const LoopGroup *group = &c->groups[g];
        fmi2Status done = FMU_CALL(
            COMPONENT_SLOT(loop, c),
            group->boolean ? c->get_boolean(c->component, group->vr, group->n, group->buffer)
                           : c->get_integer(c->component, group->vr, group->n, group->buffer));
        if (done > worst) worst = done;
        for (i = 0; i < group->n; i++) {
            loop->signals[group->offset + i] = (double)group->buffer[i];
        }
    }
    return worst;
}

/* The Real outputs first ... first + count - 1 of one component, then its non-Real ones:
 * Gauss–Seidel reads those only recorded at the recording points (first = n_step), Jacobi
 * every output at every step (first = 0). The worst status of the calls (all are made). */
static fmi2Status read_outputs(const Loop *loop, const LoopComponent *c, size_t first,
                               size_t count) {
    fmi2Status worst = fmi2OK, done;
    if (count) {
        worst = FMU_CALL(COMPONENT_SLOT(loop, c),
                         c->get_real(c->component, c->out_vr + first, count,
                                     loop->signals + c->out_offset + first));
    }
    if (c->n_groups) {
        done = read_groups(loop, c);
        if (done > worst) worst = done;
    }
    return worst;
}

/* True when every signal is finite and within its bound: |s|·(1/b) <= 1 (NaN fails it, and a
 * non-finite unbounded signal gives inf·0 = NaN). */
static int within_bounds(const Loop *loop) {
    size_t i;
    for (i = 0; i < loop->n_signals; i++) {
        if (!(fabs(loop->signals[i]) * loop->inverse_bounds[i] <= 1.0)) return 0;
    }
    return 1;
}

/* within_bounds for the signals a Gauss–Seidel step between recording points changes (the
 * others held the same values at the previous step's check). */
static int step_signals_within_bounds(const Loop *loop) {
    size_t i;
    for (i = 0; i < loop->n_step_signals; i++) {
        size_t s = loop->step_signals[i];
        if (!(fabs(loop->signals[s]) * loop->inverse_bounds[s] <= 1.0)) return 0;
    }
    return 1;
}

static void record(const Loop *loop, double t, size_t row) {
    double *out = loop->records + row * (loop->n_signals + 1);
    out[0] = t;
    memcpy(out + 1, loop->signals, loop->n_signals * sizeof(double));
}

static int fail(LoopResult *result, long long steps, int ending, size_t component, int call,
                int status) {
    result->steps = steps;
    result->ending = ending;
    result->component = component;
    result->call = call;
    result->status = status;
    return ending;
}

/* After the components of step k at t: a requested stop ends the run, else the sources' FMUs
 * step over [t, t + h]; LOOP_DONE when the run goes on. */
static int stop_or_step_sources(const Loop *loop, long long k, double t, LoopResult *result) {
    int call = 0, status = 0;
    long failed;
    if (*loop->stop) return fail(result, k + 1, LOOP_STOPPED, 0, 0, 0);
    failed = step_sources(loop, t, &call, &status);
    if (failed < 0) return LOOP_DONE;
    return fail(result, k, LOOP_FMU_FAILED, loop->n_components + (size_t)failed, call, status);
}

/* One Gauss–Seidel step k; LOOP_DONE when the run goes on. */
static int gauss_seidel_step(const Loop *loop, long long k, LoopResult *result) {
    double t = loop->t0 + (double)k * loop->h;
    size_t c;
    int ending, recording;
    sources_to_signals(loop);
    for (c = 0; c < loop->n_components; c++) {
        const LoopComponent *component = &loop->components[c];
        fmi2Status done;
        if (component->n_in && set_inputs(loop, component) > fmi2Discard) {
            return fail(result, k, LOOP_FMU_FAILED, c, CALL_SET_REAL, fmi2Error);
        }
        done = step_component(loop, component, t);
        if (done > fmi2Discard) return fail(result, k, LOOP_FMU_FAILED, c, CALL_DO_STEP, done);
        if (component->n_step && read_routed(loop, component) > fmi2Discard) {
            return fail(result, k, LOOP_FMU_FAILED, c, CALL_GET_REAL, fmi2Error);
        }
    }
    ending = stop_or_step_sources(loop, k, t, result);
    if (ending != LOOP_DONE) return ending;
    recording = (k + 1) % loop->every == 0;
    if (recording) {
        sources_to_signals(loop);
        for (c = 0; c < loop->n_components; c++) {
            const LoopComponent *component = &loop->components[c];
            if ((component->n_recorded || component->n_groups) &&
                read_outputs(loop, component, component->n_step, component->n_recorded) >
                    fmi2Discard) {
                return fail(result, k + 1, LOOP_READ_FAILED, c, CALL_GET, fmi2Error);
            }
        }
    }
    /* the first step checks every signal: the initial values have not been checked */
    if (!(recording || k == 0 ? within_bounds(loop) : step_signals_within_bounds(loop))) {
        return fail(result, k + 1, LOOP_DIVERGED, 0, 0, 0);
    }
    if (recording) record(loop, loop->t0 + (double)(k + 1) * loop->h, result->row++);
    return LOOP_DONE;
}

/* One Jacobi step k; LOOP_DONE when the run goes on. */
static int jacobi_step(const Loop *loop, long long k, LoopResult *result) {
    double t = loop->t0 + (double)k * loop->h;
    size_t c;
    int ending;
    sources_to_signals(loop);
    for (c = 0; c < loop->n_components; c++) {
        const LoopComponent *component = &loop->components[c];
        if (component->n_in && set_inputs(loop, component) > fmi2Discard) {
            return fail(result, k, LOOP_FMU_FAILED, c, CALL_SET_REAL, fmi2Error);
        }
    }
    for (c = 0; c < loop->n_components; c++) {
        fmi2Status done = step_component(loop, &loop->components[c], t);
        if (done > fmi2Discard) return fail(result, k, LOOP_FMU_FAILED, c, CALL_DO_STEP, done);
    }
    for (c = 0; c < loop->n_components; c++) {
        const LoopComponent *component = &loop->components[c];
        if (read_outputs(loop, component, 0, component->n_step + component->n_recorded) >
            fmi2Discard) {
            return fail(result, k, LOOP_FMU_FAILED, c, CALL_GET_REAL, fmi2Error);
        }
    }
    ending = stop_or_step_sources(loop, k, t, result);
    if (ending != LOOP_DONE) return ending;
    if ((k + 1) % loop->every == 0) sources_to_signals(loop);
    if (!within_bounds(loop)) return fail(result, k + 1, LOOP_DIVERGED, 0, 0, 0);
    if ((k + 1) % loop->every == 0) {
        record(loop, loop->t0 + (double)(k + 1) * loop->h, result->row++);
    }
    return LOOP_DONE;
}

/* Runs the steps k_begin ... k_end - 1 from result->row rows in the buffer; returns (and
 * stores in result->ending) how the call ended, with result->steps the steps completed. */
LOOP_EXPORT int neurofmu_loop_run(const Loop *loop, long long k_begin, long long k_end,
                                  LoopResult *result) {
    long long k;
    for (k = k_begin; k < k_end; k++) {
        int ending =
            loop->jacobi ? jacobi_step(loop, k, result) : gauss_seidel_step(loop, k, result);
        if (ending != LOOP_DONE) return ending;
        if (result->row == loop->capacity) {
            result->steps = k + 1;
            result->ending = LOOP_BUFFER_FULL;
            return LOOP_BUFFER_FULL;
        }
    }
    result->steps = k_end;
    result->ending = LOOP_DONE;
    return LOOP_DONE;
}

#ifdef NEUROFMU_LOOP_TIMING
/* The timing build's seconds inside the FMU calls of a slot since the last reset. */
LOOP_EXPORT double neurofmu_loop_call_seconds(size_t slot) {
    return slot < TIMED_SLOTS ? call_seconds[slot] : 0.0;
}

/* The timing build's number of FMU calls of a slot since the last reset. */
LOOP_EXPORT long long neurofmu_loop_call_count(size_t slot) {
    return slot < TIMED_SLOTS ? call_counts[slot] : 0;
}

LOOP_EXPORT void neurofmu_loop_reset_timing(void) {
    memset(call_seconds, 0, sizeof call_seconds);
    memset(call_counts, 0, sizeof call_counts);
}

/* What timing one empty call costs: the seconds it records (*inside, over-counted in the FMU's
 * share) and the seconds it takes in all (*whole, added to the run). */
LOOP_EXPORT void neurofmu_loop_timing_overhead(double *inside, double *whole) {
    const int n = 100000;
    struct timespec start;
    int i;
    neurofmu_loop_reset_timing();
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (i = 0; i < n; i++) (void)FMU_CALL(TIMED_SLOTS - 1, fmi2OK);
    *whole = seconds_since(&start) / n;
    *inside = call_seconds[TIMED_SLOTS - 1] / n;
    neurofmu_loop_reset_timing();
}
#endif

/* sizeof of the structures, for the loader's check of its ctypes layout */
LOOP_EXPORT size_t neurofmu_loop_sizeof(int which) {
    switch (which) {
        case 0: return sizeof(Loop);
        case 1: return sizeof(LoopComponent);
        case 2: return sizeof(LoopSource);
        case 3: return sizeof(LoopGroup);
        case 4: return sizeof(LoopResult);
        default: return 0;
    }
}
