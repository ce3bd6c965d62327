/* Hand-written example (shipped in the flexarm_sym package): run a scenario of the generated closed loop.
 *
 *   ./flexarm_main PARAMS T_FINAL DT > out.csv
 *
 * PARAMS holds p, one number per line, in the order of manifest.json's p_names (the files
 * params_paper.txt and params_designed.txt are written by `flexarm codegen`). Writes the CSV
 * columns t, y, y_r, v, u. Work arrays are sized once from the *_work functions; the step
 * functions themselves never allocate. Exit status 0 if the run reached T_FINAL with finite
 * states, 3 if it became non-finite, 2 for bad arguments. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "flexarm.h"
#include "flexarm_constants.h"

typedef int (*work_fn)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

static int sizes(work_fn f, casadi_int* n_arg, casadi_int* n_res, casadi_int* n_iw, casadi_int* n_w) {
  casadi_int a, r, i, w;
  if (f(&a, &r, &i, &w)) return 1;
  if (a > *n_arg) *n_arg = a;
  if (r > *n_res) *n_res = r;
  if (i > *n_iw) *n_iw = i;
  if (w > *n_w) *n_w = w;
  return 0;
}

int main(int argc, char** argv) {
  casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0, np, k, n_steps;
  const casadi_real** arg;
  casadi_real **res, *w, *p, x[FLEXARM_N_STATES], x_next[FLEXARM_N_STATES], t, dt, t_final, y, yr, v, u;
  casadi_int* iw;
  FILE* fp;
  int status = 0;
  if (argc != 4) {
    fprintf(stderr, "usage: %s PARAMS T_FINAL DT\n", argv[0]);
    return 2;
  }
  t_final = atof(argv[2]);
  dt = atof(argv[3]);
  if (!(dt > 0) || !(t_final > 0)) {
    fprintf(stderr, "flexarm_main: T_FINAL and DT must be > 0\n");
    return 2;
  }
  np = flexarm_initial_state_sparsity_in(0)[0];
  if (np != FLEXARM_N_P || flexarm_rk4_step_sparsity_in(1)[0] != FLEXARM_N_STATES) {
    fprintf(stderr, "flexarm_main: flexarm.c and flexarm_constants.h disagree: regenerate both\n");
    return 2;
  }
  p = malloc(sizeof(casadi_real) * (size_t)np);
  fp = fopen(argv[1], "r");
  if (!fp || !p) {
    fprintf(stderr, "flexarm_main: cannot read %s\n", argv[1]);
    return 2;
  }
  for (k = 0; k < np; ++k) {
    if (fscanf(fp, "%lf", &p[k]) != 1) {
      fprintf(stderr, "flexarm_main: %s has fewer than %lld numbers\n", argv[1], (long long)np);
      fclose(fp);
      return 2;
    }
  }
  fclose(fp);
  if (sizes(flexarm_initial_state_work, &n_arg, &n_res, &n_iw, &n_w) ||
      sizes(flexarm_rk4_step_work, &n_arg, &n_res, &n_iw, &n_w) ||
      sizes(flexarm_signals_work, &n_arg, &n_res, &n_iw, &n_w)) return 2;
  arg = malloc(sizeof(*arg) * (size_t)n_arg);
  res = calloc((size_t)n_res, sizeof(*res));
  iw = malloc(sizeof(*iw) * (size_t)(n_iw > 0 ? n_iw : 1));
  w = malloc(sizeof(*w) * (size_t)(n_w > 0 ? n_w : 1));
  if (!arg || !res || !iw || !w) return 2;

  arg[0] = p;
  res[0] = x;
  if (flexarm_initial_state(arg, res, iw, w, 0)) return 2;
  n_steps = (casadi_int)floor(t_final / dt + 0.5);
  printf("t,y,y_r,v,u\n");
  t = 0;
  for (k = 0; k <= n_steps; ++k) {
    casadi_int j;
    arg[0] = &t; arg[1] = x; arg[2] = p;
    for (j = 0; j < n_res; ++j) res[j] = 0;
    res[FLEXARM_SIGNAL_Y] = &y; res[FLEXARM_SIGNAL_Y_R] = &yr; res[FLEXARM_SIGNAL_V] = &v; res[FLEXARM_SIGNAL_U] = &u;
    if (flexarm_signals(arg, res, iw, w, 0)) return 2;
    printf("%.17g,%.17g,%.17g,%.17g,%.17g\n", t, y, yr, v, u);
    if (!isfinite(y) || !isfinite(v)) { status = 3; break; }
    if (k == n_steps) break;
    arg[3] = &dt;
    for (j = 0; j < n_res; ++j) res[j] = 0;
    res[0] = x_next;
    if (flexarm_rk4_step(arg, res, iw, w, 0)) return 2;
    for (j = 0; j < FLEXARM_N_STATES; ++j) x[j] = x_next[j];
    t = (casadi_real)(k + 1) * dt;
  }
  free(p); free((void*)arg); free(res); free(iw); free(w);
  return status;
}
