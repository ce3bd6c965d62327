/* Hand-written: times calls of one generated CasADi function (flexarm_sym.codegen.clib).
 *
 * Compiled into the same shared library as generated/flexarm.c, so that a single ctypes
 * call measures many C calls: per-call cost without the ~1 us of a call from Python.
 * The states cycle through n_samples given points (a trajectory), so that the branches
 * of the dead zone, the clip and the fuzzy basis are taken as they are in a run.
 */
#define _POSIX_C_SOURCE 199309L
#include <time.h>

typedef int (*casadi_function)(const double **arg, double **res, long long int *iw, double *w, int mem);

/* Nanoseconds per call of f over n_calls calls. arg[vary] advances by stride doubles per
 * call through n_samples points (vary < 0: every call on the same arguments). */
double flexarm_time_calls(casadi_function f, const double **arg, double **res, long long int *iw, double *w,
                          int vary, const double *samples, long long int stride, long long int n_samples,
                          long long int n_calls) {
    struct timespec start, stop;
    long long int k;
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (k = 0; k < n_calls; ++k) {
        if (vary >= 0) arg[vary] = samples + (k % n_samples) * stride;
        f(arg, res, iw, w, 0);
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    return ((double)(stop.tv_sec - start.tv_sec) * 1e9 + (double)(stop.tv_nsec - start.tv_nsec)) / (double)n_calls;
}
