/* One window of many FMI 2.0 instances in one native loop (cosim/fmi/batch_stepping.py builds it).
 *
 * For each instance b, with the same FMI calls, arguments and order as the master's Python path
 * (cosim/master/connected_system.py) takes one instance at a time:
 *   1. fmi2SetReal, fmi2SetInteger, fmi2SetBoolean of row b of the new inputs of each type,
 *      where set[3 b + type] (the master writes a type's inputs when one of them changed);
 *   2. `calls` calls of fmi2DoStep(t_k, c h) with t_k = (first[b] + k c) h, k = 0 .. calls - 1;
 *   3. fmi2GetReal of the outputs after every step (read_each: row k of b's readings), or once
 *      after the last (row 0).
 * An instance stops at its first call that returns Discard, Error or Fatal: status[b] is that
 * status, stage[b] the call (0..4 in the order above), done[b] the steps it completed; the other
 * instances go on. seconds[b] is the wall time spent in b's calls. Returns the instances that failed.
 *
 * functions: 5 per instance, in the order fmi2SetReal, fmi2SetInteger, fmi2SetBoolean,
 * fmi2DoStep, fmi2GetReal. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*set_int_fn)(void *, const unsigned int *, size_t, const int *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);

enum { SET_REAL, SET_INTEGER, SET_BOOLEAN, DO_STEP, GET_REAL };
enum { FMI2_WARNING = 1 }; /* fmi2OK 0, fmi2Warning 1: the call succeeded */

typedef struct {
    int n_reals, n_integers, n_booleans, n_outputs;
    const unsigned int *real_refs, *integer_refs, *boolean_refs, *output_refs;
} variables;

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* b's calls; the status of the first that failed (else fmi2OK), with its stage */
static int one_instance(void *component, void *const *fn, const variables *v, const unsigned char *set,
                        const double *reals, const int *integers, const int *booleans, int64_t first, int calls,
                        int64_t steps_per_call, double h, int read_each, double *readings, int *stage, int *done) {
    int status = 0, k;
    *done = 0;
    if (v->n_reals && set[SET_REAL]) {
        status = ((set_real_fn)fn[SET_REAL])(component, v->real_refs, (size_t)v->n_reals, reals);
        if (status > FMI2_WARNING) return *stage = SET_REAL, status;
    }
    if (v->n_integers && set[SET_INTEGER]) {
        status = ((set_int_fn)fn[SET_INTEGER])(component, v->integer_refs, (size_t)v->n_integers, integers);
        if (status > FMI2_WARNING) return *stage = SET_INTEGER, status;
    }
    if (v->n_booleans && set[SET_BOOLEAN]) {
        status = ((set_int_fn)fn[SET_BOOLEAN])(component, v->boolean_refs, (size_t)v->n_booleans, booleans);
        if (status > FMI2_WARNING) return *stage = SET_BOOLEAN, status;
    }
    for (k = 0; k < calls; k++) {
        /* the Python path's floats: t = steps * h and a step of c * h, integers times h */
        const double t = (double)(first + k * steps_per_call) * h, size = (double)steps_per_call * h;
        if ((status = ((do_step_fn)fn[DO_STEP])(component, t, size, 1)) > FMI2_WARNING) return *stage = DO_STEP, status;
        *done += (int)steps_per_call;
        if (read_each || k == calls - 1) {
            double *row = readings + (size_t)(read_each ? k : 0) * (size_t)v->n_outputs;
            if ((status = ((get_real_fn)fn[GET_REAL])(component, v->output_refs, (size_t)v->n_outputs, row)) >
                FMI2_WARNING)
                return *stage = GET_REAL, status;
        }
    }
    return 0;
}

int cogmech_step_instances(int n, void *const *components, void *const *functions, const unsigned char *set,
                           int n_reals, const unsigned int *real_refs, const double *reals, int n_integers,
                           const unsigned int *integer_refs, const int *integers, int n_booleans,
                           const unsigned int *boolean_refs, const int *booleans, const int64_t *first, int calls,
                           int64_t steps_per_call, double h, int read_each, int n_outputs,
                           const unsigned int *output_refs, double *readings, int *status, int *stage, int *done,
                           double *seconds) {
    const variables v = {n_reals, n_integers, n_booleans, n_outputs, real_refs, integer_refs, boolean_refs, output_refs};
    const size_t rows = (size_t)(read_each ? calls : 1) * (size_t)n_outputs;
    int b, failed = 0;
    for (b = 0; b < n; b++) {
        const double start = now();
        stage[b] = -1;
        status[b] = one_instance(components[b], functions + (size_t)5 * b, &v, set + (size_t)3 * b, reals + (size_t)b * n_reals,
                                 integers + (size_t)b * n_integers, booleans + (size_t)b * n_booleans, first[b], calls,
                                 steps_per_call, h, read_each, readings + (size_t)b * rows, &stage[b], &done[b]);
        seconds[b] = now() - start;
        failed += status[b] > FMI2_WARNING;
    }
    return failed;
}
