/* Hand-written (shipped in the flexarm_sym package): ns per step of the specialised controller
 * (flexarm_spec_ctrl_step) beside the generic one (flexarm_ctrl_step with the same p), each in
 * its own loop around the same plant (flexarm_plant_step at the controller's sample period).
 *
 *   ./cost_spec PARAMS N
 *
 * PARAMS is the p the specialised build was made from. Prints one JSON line with the median ns
 * per call of both and max |v_spec - v_generic| over the run; exit 0, 2 for bad arguments, 3 if
 * a call fails. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "flexarm.h"
#include "flexarm_controller.h"
#include "flexarm_spec_controller.h"

#define COST_TS 2.5e-4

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
  static flexarm_ctrl gen;
  static flexarm_spec_ctrl spec;
  double p[FLEXARM_N_P], X0[FLEXARM_N_STATES], x[FLEXARM_N_PLANT], x_next[FLEXARM_N_PLANT], t, dt = COST_TS;
  double y_r, y_r_dot, v, vg, t0, max_dv = 0, *ns_spec, *ns_gen;
  const casadi_real* arg[16];
  casadi_real* res[16];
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
  ns_spec = malloc(sizeof(double) * (size_t)n);
  ns_gen = malloc(sizeof(double) * (size_t)n);
  if (!ns_spec || !ns_gen) return 2;
  arg[0] = p;
  res[0] = X0;
  if (flexarm_initial_state(arg, res, iw, w, 0)) return 3;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = X0[i];
  if (flexarm_ctrl_init(&gen, p, dt, x[0]) != FLEXARM_CTRL_OK) return 3;
  if (flexarm_spec_ctrl_init(&spec, dt, x[0]) != FLEXARM_SPEC_CTRL_OK) return 3;
  for (k = 0; k < n; ++k) {
    t = (double)k * dt;
    arg[0] = &t;
    arg[1] = p;
    res[0] = &y_r;
    res[1] = &y_r_dot;
    if (flexarm_reference(arg, res, iw, w, 0)) return 3;
    t0 = now_ns();
    v = flexarm_spec_ctrl_step(&spec, x[0], y_r, y_r_dot);
    ns_spec[k] = now_ns() - t0;
    t0 = now_ns();
    vg = flexarm_ctrl_step(&gen, x[0], y_r, y_r_dot);
    ns_gen[k] = now_ns() - t0;
    if (fabs(v - vg) > max_dv) max_dv = fabs(v - vg);
    arg[0] = &t; arg[1] = x; arg[2] = &vg; arg[3] = p; arg[4] = &dt;
    res[0] = x_next;
    if (flexarm_plant_step(arg, res, iw, w, 0)) return 3;
    for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = x_next[i];
  }
  if (flexarm_spec_ctrl_status(&spec) != FLEXARM_SPEC_CTRL_OK || flexarm_ctrl_status(&gen) != FLEXARM_CTRL_OK)
    return 3;
  printf("{\"n\": %ld, \"spec_ctrl_step_ns\": %.1f, \"ctrl_step_ns\": %.1f, \"max_abs_dv\": %.17g}\n", n,
         median(ns_spec, n), median(ns_gen, n), max_dv);
  free(ns_spec);
  free(ns_gen);
  return 0;
}
