/* The generated RK4 rollout timed alone: 40 calls of flexarm_rollout (1000 steps each, dt =
 * 5e-4 s, the designed preset's 20 s), best of REPEATS runs. Used by rollout_ab.py to compare
 * two revisions' generated/ on the same machine in alternation.
 *   rollout_ab P_FILE X0_FILE  (one number per line: p, then X(0); sizes from flexarm_constants.h) */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "flexarm.h"
#include "flexarm_constants.h"

#define REPEATS 7
#define CALLS 40
#define STEPS 1000

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int read_numbers(const char* path, double* out, int n) {
    FILE* f = fopen(path, "r");
    if (!f) return 1;
    for (int i = 0; i < n; i++)
        if (fscanf(f, "%lf", &out[i]) != 1) {
            fclose(f);
            return 1;
        }
    fclose(f);
    return 0;
}

int main(int argc, char** argv) {
    static double p[FLEXARM_N_P], X0[FLEXARM_N_STATES], X[FLEXARM_N_STATES];
    if (argc != 3 || read_numbers(argv[1], p, FLEXARM_N_P) || read_numbers(argv[2], X0, FLEXARM_N_STATES)) {
        fprintf(stderr, "rollout_ab: usage: rollout_ab P_FILE X0_FILE (%d and %d numbers)\n", FLEXARM_N_P,
                FLEXARM_N_STATES);
        return 2;
    }
    casadi_int n_arg, n_res, n_iw, n_w;
    flexarm_rollout_work(&n_arg, &n_res, &n_iw, &n_w);
    casadi_int* iw = malloc(sizeof(casadi_int) * (n_iw + 1));
    double* w = malloc(sizeof(double) * (n_w + 1));
    double* out = malloc(sizeof(double) * FLEXARM_N_STATES * STEPS);
    const double** arg = malloc(sizeof(double*) * (n_arg + 1));
    double** res = malloc(sizeof(double*) * (n_res + 1));
    double dt = 5e-4, best = 1e300;
    res[0] = out;
    for (int rep = 0; rep < REPEATS; rep++) {
        for (int i = 0; i < FLEXARM_N_STATES; i++) X[i] = X0[i];
        double start = now();
        for (int k = 0; k < CALLS; k++) {
            double t0 = k * STEPS * dt;
            arg[0] = &t0;
            arg[1] = X;
            arg[2] = p;
            arg[3] = &dt;
            flexarm_rollout(arg, res, iw, w, 0);
            for (int i = 0; i < FLEXARM_N_STATES; i++) X[i] = out[(STEPS - 1) * FLEXARM_N_STATES + i];
        }
        double elapsed = now() - start;
        if (elapsed < best) best = elapsed;
    }
    printf("%.6f %.9f\n", best, X[0]);
    return 0;
}
