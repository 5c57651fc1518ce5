/* What the benchmarks' plain C FMI hosts share (controller_window_cost.c, frame_step_cost.c):
 * a logger to stderr, the process CPU clock, and an order for qsort. Include after
 * defining _POSIX_C_SOURCE (clock_gettime). */
#ifndef COGMECH_BENCHMARKS_C_HOST_H
#define COGMECH_BENCHMARKS_C_HOST_H

#include <stdio.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment e, fmi2String i, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)s, (void)c;
    fprintf(stderr, "%s: %s\n", i, m);
}

static double cpu_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

#endif
