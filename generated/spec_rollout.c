/* Hand-written (shipped in the flexarm_sym package): the specialised closed loop rolled out by
 * the adaptive Dormand-Prince 5(4) of flexarm_dp54.h, Dormand-Prince 8(5,3) of flexarm_dop853.h or
 * the Adams-Bashforth-Moulton PECE method of flexarm_adams.h.
 *
 *   ./spec_rollout X0_FILE T_FINAL DT_OUT RTOL ATOL [REPEAT [dp54|dop853|adams]]
 *
 * X0_FILE holds the 54 states at t = 0, one a line. Prints y = x1 at every k DT_OUT, one a line,
 * and on stderr one JSON line: the return code, RHS evaluations, accepted and rejected steps and
 * the median wall time of REPEAT runs (default 1). Exit 0, 2 for bad arguments, 3 if the rollout
 * failed. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "flexarm_adams.h"
#include "flexarm_dop853.h"
#include "flexarm_dp54.h"

static int by_value(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int main(int argc, char** argv) {
  static flexarm_dp54_work wk;
  static flexarm_dop853_work wk8;
  static flexarm_adams_work wka;
  double X0[FLEXARM_N_STATES], t_final, dt_out, rtol, atol, *out, times[101];
  long n_out, k;
  long n_rhs, n_accept, n_reject;
  int i, rc = -1, rep, reps, method; /* 0 dp54, 1 dop853, 2 adams */
  struct timespec a, b;
  FILE* fp;
  if (argc < 6 || !(fp = fopen(argv[1], "r"))) {
    fprintf(stderr, "usage: %s X0_FILE T_FINAL DT_OUT RTOL ATOL [REPEAT [dp54|dop853|adams]]\n", argv[0]);
    return 2;
  }
  for (i = 0; i < FLEXARM_N_STATES; ++i)
    if (fscanf(fp, "%lf", &X0[i]) != 1) {
      fclose(fp);
      return 2;
    }
  fclose(fp);
  t_final = atof(argv[2]);
  dt_out = atof(argv[3]);
  rtol = atof(argv[4]);
  atol = atof(argv[5]);
  reps = argc > 6 ? atoi(argv[6]) : 1;
  method = argc <= 7 || !strcmp(argv[7], "dp54") ? 0 : !strcmp(argv[7], "dop853") ? 1 : !strcmp(argv[7], "adams") ? 2 : -1;
  if (method < 0) return 2;
  if (!(t_final > 0) || !(dt_out > 0) || !(rtol > 0) || !(atol > 0) || reps < 1 || reps > 101) return 2;
  n_out = (long)(t_final / dt_out + 0.5) + 1;
  out = malloc(sizeof(double) * FLEXARM_N_STATES * (size_t)n_out);
  if (!out) return 2;
  for (rep = 0; rep < reps; ++rep) {
    clock_gettime(CLOCK_MONOTONIC, &a);
    rc = method == 1   ? flexarm_dop853_rollout(&wk8, 0, X0, t_final, dt_out, rtol, atol, 1e-2, out, n_out)
         : method == 2 ? flexarm_adams_rollout(&wka, 0, X0, t_final, dt_out, rtol, atol, 1e-2, out, n_out)
                       : flexarm_dp54_rollout(&wk, 0, X0, t_final, dt_out, rtol, atol, 1e-2, out, n_out);
    clock_gettime(CLOCK_MONOTONIC, &b);
    times[rep] = (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
  }
  qsort(times, (size_t)reps, sizeof(double), by_value);
  n_rhs = method == 1 ? wk8.n_rhs : method == 2 ? wka.n_rhs : wk.n_rhs;
  n_accept = method == 1 ? wk8.n_accept : method == 2 ? wka.n_accept : wk.n_accept;
  n_reject = method == 1 ? wk8.n_reject : method == 2 ? wka.n_reject : wk.n_reject;
  fprintf(stderr, "{\"rc\": %d, \"n_rhs\": %ld, \"n_accept\": %ld, \"n_reject\": %ld, \"s_per_run\": %.9g}\n", rc,
          n_rhs, n_accept, n_reject, times[reps / 2]);
  for (k = 0; k < n_out; ++k) printf("%.17g\n", out[k * FLEXARM_N_STATES]);
  free(out);
  return rc ? 3 : 0;
}
