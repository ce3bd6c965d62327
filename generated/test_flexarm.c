/* Hand-written C test (shipped in the flexarm_sym package): every step function on extreme states and parameters.
 *
 *   ./test_flexarm PARAMS
 *
 * Fills X (and xc) with NaN, +-inf, +-1e300, 0 and random values, perturbs p the same way,
 * and calls closed_loop, rk4_step, controller_step, plant_step, signals, reference, sensor and
 * controller_initial_state. Built with
 * -fsanitize=address,undefined by the test suite: it must finish without a report. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "flexarm.h"
#include "flexarm_constants.h"

#define MAXW 200000
#define NX FLEXARM_N_STATES

static casadi_real w[MAXW];
static casadi_int iw[1024];

int main(int argc, char** argv) {
  const double extremes[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 0.0, 1.0};
  const int n_ext = (int)(sizeof(extremes) / sizeof(extremes[0]));
  casadi_real p0[FLEXARM_N_P], p[FLEXARM_N_P], X[NX], out[NX * 4], t = 1.0, dt = 2.5e-4, y = 0.1, yr = -1, yrd = 1, v;
  const casadi_real* arg[16];
  casadi_real* res[32];
  casadi_int np = flexarm_closed_loop_sparsity_in(2)[0], k, j, sz_arg, sz_res, sz_iw, sz_w;
  FILE* fp;
  int e, mode, calls = 0;
  if (argc != 2 || !(fp = fopen(argv[1], "r")) || np != FLEXARM_N_P) return 2;
  for (k = 0; k < np; ++k)
    if (fscanf(fp, "%lf", &p0[k]) != 1) return 2;
  fclose(fp);
  {
    int (*work[])(casadi_int*, casadi_int*, casadi_int*, casadi_int*) = {
        flexarm_closed_loop_work, flexarm_rk4_step_work, flexarm_signals_work, flexarm_plant_step_work,
        flexarm_controller_step_work, flexarm_reference_work, flexarm_sensor_work,
        flexarm_controller_initial_state_work};
    for (j = 0; j < 8; ++j) {
      work[j](&sz_arg, &sz_res, &sz_iw, &sz_w);
      if (sz_w > MAXW || sz_iw > 1024 || sz_res > 32 || sz_arg > 16) return 2;
    }
  }
  srand(7);
  for (e = 0; e < n_ext; ++e) {
    for (mode = 0; mode < 3; ++mode) {
      for (k = 0; k < np; ++k) p[k] = (mode == 2 && k % 5 == e % 5) ? extremes[e] : p0[k];
      for (j = 0; j < NX; ++j)
        X[j] = (mode == 0 || j % 3 == e % 3) ? extremes[e] : (double)rand() / RAND_MAX - 0.5;
      for (j = 0; j < 32; ++j) res[j] = 0;
      arg[0] = &t; arg[1] = X; arg[2] = p; arg[3] = &dt;
      res[0] = out;
      if (flexarm_closed_loop(arg, res, iw, w, 0)) return 1;
      if (flexarm_rk4_step(arg, res, iw, w, 0)) return 1;
      if (flexarm_signals(arg, res, iw, w, 0)) return 1;
      arg[0] = &t; arg[1] = X; arg[2] = &v; arg[3] = p; arg[4] = &dt;
      v = extremes[e];
      if (flexarm_plant_step(arg, res, iw, w, 0)) return 1;
      arg[0] = &t; arg[1] = &y; arg[2] = &yr; arg[3] = &yrd; arg[4] = X + FLEXARM_N_PLANT; arg[5] = p; arg[6] = &dt;
      res[0] = &v; res[1] = out;
      if (flexarm_controller_step(arg, res, iw, w, 0)) return 1;
      arg[0] = X; arg[1] = p;
      res[0] = out; res[1] = out + 1;
      if (flexarm_reference(arg, res, iw, w, 0)) return 1;
      arg[0] = X; arg[1] = X + 1; arg[2] = p;
      res[0] = out;
      if (flexarm_sensor(arg, res, iw, w, 0)) return 1;
      arg[0] = X; arg[1] = p;
      res[0] = out;
      if (flexarm_controller_initial_state(arg, res, iw, w, 0)) return 1;
      calls += 8;
    }
  }
  printf("%d calls\n", calls);
  return 0;
}
