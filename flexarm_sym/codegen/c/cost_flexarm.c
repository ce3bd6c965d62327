/* Hand-written (shipped in the flexarm_sym package): time per call of the plain controller step and of the
 * closed-loop right-hand side, on this machine.
 *
 *   ./cost_flexarm PARAMS N
 *
 * Runs the controller (flexarm_ctrl_step, sample period COST_TS) around the plant for N
 * samples and times every controller call; then times N calls each of flexarm_closed_loop
 * (the 54-state RHS), flexarm_rk4_step and flexarm_controller_step (the generated step the
 * API wraps) along the same loop's states. Prints one JSON line with the median ns per call.
 * Exit 0, 2 for bad arguments, 3 if a call fails. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "flexarm.h"
#include "flexarm_controller.h"

#define COST_TS 2.5e-4   /* s: the recommended sample period of the designed preset */

static double now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int by_value(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

static double median(double* v, long n) {
  qsort(v, (size_t)n, sizeof(*v), by_value);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int main(int argc, char** argv) {
  static flexarm_ctrl ctrl;
  double p[FLEXARM_N_P], X[FLEXARM_N_STATES], X_next[FLEXARM_N_STATES], dX[FLEXARM_N_STATES];
  double x_next[FLEXARM_N_PLANT], xc_next[FLEXARM_N_CONTROLLER], t = 0, dt = COST_TS, y_r, y_r_dot, v, t0;
  double *ns, *ns_rhs, *ns_rk4, *ns_gen;
  const casadi_real* arg[16];
  casadi_real* res[32];
  casadi_int iw[1];
  casadi_real w[1];
  long n, k;
  int i;
  FILE* fp;
  if (argc != 3 || (n = atol(argv[2])) < 1 || !(fp = fopen(argv[1], "r"))) {
    fprintf(stderr, "usage: %s PARAMS N\n", argv[0]);
    return 2;
  }
  for (i = 0; i < FLEXARM_N_P; ++i)
    if (fscanf(fp, "%lf", &p[i]) != 1) return 2;
  fclose(fp);
  ns = malloc(sizeof(double) * (size_t)n);
  ns_rhs = malloc(sizeof(double) * (size_t)n);
  ns_rk4 = malloc(sizeof(double) * (size_t)n);
  ns_gen = malloc(sizeof(double) * (size_t)n);
  if (!ns || !ns_rhs || !ns_rk4 || !ns_gen) return 2;
  arg[0] = p;
  res[0] = X;
  if (flexarm_initial_state(arg, res, iw, w, 0)) return 3;
  if (flexarm_ctrl_init(&ctrl, p, dt, X[0]) != FLEXARM_CTRL_OK) return 3;
  for (k = 0; k < n; ++k) {
    t = (double)k * dt;
    arg[0] = &t;
    arg[1] = p;
    res[0] = &y_r;
    res[1] = &y_r_dot;
    if (flexarm_reference(arg, res, iw, w, 0)) return 3;
    t0 = now_ns();
    v = flexarm_ctrl_step(&ctrl, X[0], y_r, y_r_dot);
    ns[k] = now_ns() - t0;
    /* the same controller state through the generated step and the closed loop's RHS */
    for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) X[FLEXARM_N_PLANT + i] = ctrl.xc[i];
    arg[0] = &t; arg[1] = X; arg[2] = p; arg[3] = &dt;
    res[0] = dX;
    t0 = now_ns();
    if (flexarm_closed_loop(arg, res, iw, w, 0)) return 3;
    ns_rhs[k] = now_ns() - t0;
    res[0] = X_next;
    t0 = now_ns();
    if (flexarm_rk4_step(arg, res, iw, w, 0)) return 3;
    ns_rk4[k] = now_ns() - t0;
    arg[0] = &t; arg[1] = &X[0]; arg[2] = &y_r; arg[3] = &y_r_dot; arg[4] = ctrl.xc; arg[5] = p; arg[6] = &dt;
    res[0] = &v; res[1] = xc_next;
    t0 = now_ns();
    if (flexarm_controller_step(arg, res, iw, w, 0)) return 3;
    ns_gen[k] = now_ns() - t0;
    arg[0] = &t; arg[1] = X; arg[2] = &v; arg[3] = p; arg[4] = &dt;
    res[0] = x_next;
    if (flexarm_plant_step(arg, res, iw, w, 0)) return 3;
    for (i = 0; i < FLEXARM_N_PLANT; ++i) X[i] = x_next[i];
  }
  if (flexarm_ctrl_status(&ctrl) != FLEXARM_CTRL_OK) return 3;
  printf("{\"n\": %ld, \"ctrl_step_ns\": %.1f, \"controller_step_ns\": %.1f, \"closed_loop_ns\": %.1f, "
         "\"rk4_step_ns\": %.1f}\n",
         n, median(ns, n), median(ns_gen, n), median(ns_rhs, n), median(ns_rk4, n));
  free(ns); free(ns_rhs); free(ns_rk4); free(ns_gen);
  return 0;
}
