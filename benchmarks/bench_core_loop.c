/*
 * bench_core_loop.c — a timing loop around neurofmu_core_step for benchmarks/bench_controller.py
 * (the C core alone, without the cost of a foreign call from Python per sample).
 */
#define _POSIX_C_SOURCE 200809L
#include <time.h>

#include "neurofmu_core.h"

/* Mean ns per neurofmu_core_step over count steps with fixed inputs; -1 if a step fails. */
__attribute__((visibility("default"))) double neurofmu_bench_step_ns(neurofmu_core *core,
                                                                     const double *inputs,
                                                                     double dt, double *outputs,
                                                                     long count) {
    struct timespec start, stop;
    long k;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &start);
    for (k = 0; k < count; ++k) {
        if (neurofmu_core_step(core, inputs, dt, outputs) != NEUROFMU_OK) {
            return -1.0;
        }
    }
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &stop);
    return ((double)(stop.tv_sec - start.tv_sec) * 1e9 + (double)(stop.tv_nsec - start.tv_nsec)) /
           (double)count;
}
