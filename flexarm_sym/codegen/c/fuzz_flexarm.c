/* Hand-written (shipped in the flexarm_sym package): random and extreme inputs through
 * flexarm_controller_step, flexarm_rk4_step (double) and flexarm_f_controller_step (float), for a build with
 * -fsanitize=address,undefined (`make fuzz`, and the test suite).
 *
 *   ./fuzz_flexarm PARAMS N SEED
 *
 * PARAMS is the preset of FLEXARM_RANGE_PRESET (params_designed.txt). Case i goes to the
 * controller step (i even) or the RK4 step (i odd); the float controller step gets every
 * controller case too. A case is in range (FRACTION_IN_RANGE of them) or extreme:
 *   in range  the documented ranges of flexarm_constants.h: every entry of p but the flags
 *             scaled by a log-uniform factor in [FLEXARM_RANGE_P_SCALE_MIN, _MAX], states
 *             uniform in +-FLEXARM_RANGE_STATE (zeta in +-FLEXARM_RANGE_ZETA, x1 in
 *             +-FLEXARM_RANGE_Y, x5 in +-FLEXARM_RANGE_CURRENT), y and y_r in +-FLEXARM_RANGE_Y,
 *             y_r_dot in +-FLEXARM_RANGE_Y_R_DOT, t in [0, FLEXARM_RANGE_T_MAX], dt log-uniform
 *             in [FLEXARM_RANGE_DT_MIN, FLEXARM_RANGE_DT_MAX];
 *   extreme   an in-range case with 1 to 8 entries of any input replaced by NaN, +-inf,
 *             +-DBL_MAX, +-1e300, +-1e30, a denormal, +-0, or every state scaled by 1e6.
 * Every output of both builds on an in-range case must be finite (the float controller step
 * returns the state's increment, which its API sums compensated; since it holds v over the RK4
 * stages no stage recomputes exp(zeta^2) from a stage's zeta, which overflowed float on 5 of
 * 30140 in-range cases before). PARAMS may be any preset's p (the test suite fuzzes designed
 * and robust). Prints one JSON line with the counts; exit 0 if no in-range output was
 * non-finite, 1 otherwise (the first such case on stderr), 2 for bad arguments.
 * A sanitizer report aborts the run (-fno-sanitize-recover). */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "flexarm.h"
#include "flexarm_constants.h"

#define FRACTION_IN_RANGE 0.6
#define MAX_REPLACED 8

int flexarm_f_controller_step(const float** arg, float** res, long long* iw, float* w, int mem);

typedef struct {
  uint64_t state;
} rng_t;

static uint64_t next(rng_t* r) {
  uint64_t z = (r->state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

static double uniform(rng_t* r, double lo, double hi) {
  return lo + (hi - lo) * ((double)(next(r) >> 11) / 9007199254740992.0);
}

static double log_uniform(rng_t* r, double lo, double hi) { return exp(uniform(r, log(lo), log(hi))); }

/* A case: every input of both step functions. */
typedef struct {
  double t, y, y_r, y_r_dot, dt, X[FLEXARM_N_STATES], p[FLEXARM_N_P];
} case_t;

static void in_range(rng_t* r, const double* p0, case_t* c) {
  static const int flags[FLEXARM_N_P_FLAGS] = FLEXARM_P_FLAGS;
  int i, j, is_flag;
  c->t = uniform(r, 0, FLEXARM_RANGE_T_MAX);
  c->y = uniform(r, -FLEXARM_RANGE_Y, FLEXARM_RANGE_Y);
  c->y_r = uniform(r, -FLEXARM_RANGE_Y, FLEXARM_RANGE_Y);
  c->y_r_dot = uniform(r, -FLEXARM_RANGE_Y_R_DOT, FLEXARM_RANGE_Y_R_DOT);
  c->dt = log_uniform(r, FLEXARM_RANGE_DT_MIN, FLEXARM_RANGE_DT_MAX);
  for (i = 0; i < FLEXARM_N_STATES; ++i) c->X[i] = uniform(r, -FLEXARM_RANGE_STATE, FLEXARM_RANGE_STATE);
  c->X[FLEXARM_X_ZETA] = uniform(r, -FLEXARM_RANGE_ZETA, FLEXARM_RANGE_ZETA);
  c->X[FLEXARM_X_X] = uniform(r, -FLEXARM_RANGE_Y, FLEXARM_RANGE_Y);
  c->X[FLEXARM_X_X + 4] = uniform(r, -FLEXARM_RANGE_CURRENT, FLEXARM_RANGE_CURRENT);
  for (i = 0; i < FLEXARM_N_P; ++i) {
    is_flag = 0;
    for (j = 0; j < FLEXARM_N_P_FLAGS; ++j) is_flag |= flags[j] == i;
    c->p[i] = is_flag ? p0[i] : p0[i] * log_uniform(r, FLEXARM_RANGE_P_SCALE_MIN, FLEXARM_RANGE_P_SCALE_MAX);
  }
}

static void make_extreme(rng_t* r, case_t* c) {
  const double values[] = {NAN, INFINITY, -INFINITY, DBL_MAX, -DBL_MAX, 1e300, -1e300, 1e30, -1e30,
                           DBL_MIN / 4, -0.0, 0.0};
  const int n_values = (int)(sizeof(values) / sizeof(values[0]));
  double* scalars[] = {&c->t, &c->y, &c->y_r, &c->y_r_dot, &c->dt};
  int k, n = 1 + (int)(next(r) % MAX_REPLACED), i;
  if (next(r) % 8 == 0) {
    for (i = 0; i < FLEXARM_N_STATES; ++i) c->X[i] *= 1e6;
    return;
  }
  for (k = 0; k < n; ++k) {
    double v = values[next(r) % (uint64_t)n_values];
    uint64_t where = next(r) % 3;
    if (where == 0) *scalars[next(r) % 5] = v;
    else if (where == 1) c->X[next(r) % FLEXARM_N_STATES] = v;
    else c->p[next(r) % FLEXARM_N_P] = v;
  }
}

static int all_finite(const double* v, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

int main(int argc, char** argv) {
  static casadi_real w[1];
  static casadi_int iw[1];
  double p0[FLEXARM_N_P], out[FLEXARM_N_STATES], v;
  float tf, yf, yrf, yrdf, dtf, vf, xcf[FLEXARM_N_CONTROLLER], pf[FLEXARM_N_P], outf[FLEXARM_N_CONTROLLER];
  const casadi_real* arg[8];
  casadi_real* res[4];
  const float* argf[8];
  float* resf[4];
  float wf[1];
  long long iwf[1];
  long n, i, counts[2][2] = {{0, 0}, {0, 0}}, nonfinite[2][2] = {{0, 0}, {0, 0}}, nonfinite_f[2] = {0, 0};
  long float_cases[2] = {0, 0};
  int j, extreme, which, fin;
  rng_t rng;
  case_t c;
  FILE* fp;
  if (argc != 4 || (n = atol(argv[2])) < 1 || !(fp = fopen(argv[1], "r"))) {
    fprintf(stderr, "usage: %s PARAMS N SEED\n", argv[0]);
    return 2;
  }
  for (j = 0; j < FLEXARM_N_P; ++j)
    if (fscanf(fp, "%lf", &p0[j]) != 1) return 2;
  fclose(fp);
  if (flexarm_controller_step_SZ_ARG > 8 || flexarm_rk4_step_SZ_ARG > 8 || flexarm_controller_step_SZ_RES > 4 ||
      flexarm_controller_step_SZ_W > 1 || flexarm_rk4_step_SZ_W > 1 || flexarm_rk4_step_SZ_IW > 1 ||
      flexarm_controller_step_SZ_IW > 1)
    return 2;
  rng.state = (uint64_t)atoll(argv[3]);
  for (i = 0; i < n; ++i) {
    in_range(&rng, p0, &c);
    extreme = uniform(&rng, 0, 1) >= FRACTION_IN_RANGE;
    if (extreme) make_extreme(&rng, &c);
    which = (int)(i % 2);
    if (which == 0) {
      arg[0] = &c.t; arg[1] = &c.y; arg[2] = &c.y_r; arg[3] = &c.y_r_dot; arg[4] = c.X + FLEXARM_N_PLANT;
      arg[5] = c.p; arg[6] = &c.dt;
      res[0] = &v; res[1] = out;
      if (flexarm_controller_step(arg, res, iw, w, 0)) return 2;
      fin = isfinite(v) && all_finite(out, FLEXARM_N_CONTROLLER);
      /* the float build on the same case */
      tf = (float)c.t; yf = (float)c.y; yrf = (float)c.y_r; yrdf = (float)c.y_r_dot; dtf = (float)c.dt;
      for (j = 0; j < FLEXARM_N_CONTROLLER; ++j) xcf[j] = (float)c.X[FLEXARM_N_PLANT + j];
      for (j = 0; j < FLEXARM_N_P; ++j) pf[j] = (float)c.p[j];
      argf[0] = &tf; argf[1] = &yf; argf[2] = &yrf; argf[3] = &yrdf; argf[4] = xcf; argf[5] = pf; argf[6] = &dtf;
      resf[0] = &vf; resf[1] = outf;
      if (flexarm_f_controller_step(argf, resf, iwf, wf, 0)) return 2;
      float_cases[extreme] += 1;
      if (!isfinite(vf)) nonfinite_f[extreme] += 1;
      else
        for (j = 0; j < FLEXARM_N_CONTROLLER; ++j)
          if (!isfinite(outf[j])) {
            nonfinite_f[extreme] += 1;
            break;
          }
    } else {
      arg[0] = &c.t; arg[1] = c.X; arg[2] = c.p; arg[3] = &c.dt;
      res[0] = out;
      if (flexarm_rk4_step(arg, res, iw, w, 0)) return 2;
      fin = all_finite(out, FLEXARM_N_STATES);
    }
    counts[which][extreme] += 1;
    if (!fin) {
      if (!extreme && nonfinite[which][0] == 0)
        fprintf(stderr, "case %ld (%s, in range): non-finite output; t %.17g y %.17g y_r %.17g y_r' %.17g dt %.17g "
                        "zeta %.17g\n", i, which ? "rk4_step" : "controller_step", c.t, c.y, c.y_r, c.y_r_dot, c.dt,
                c.X[FLEXARM_X_ZETA]);
      nonfinite[which][extreme] += 1;
    }
  }
  printf("{\"cases\": %ld, \"seed\": %s, \"controller_step\": {\"in_range\": %ld, \"nonfinite_in_range\": %ld, "
         "\"extreme\": %ld, \"nonfinite_extreme\": %ld}, \"rk4_step\": {\"in_range\": %ld, \"nonfinite_in_range\": "
         "%ld, \"extreme\": %ld, \"nonfinite_extreme\": %ld}, \"f_controller_step\": {\"in_range\": %ld, "
         "\"nonfinite_in_range\": %ld, \"extreme\": %ld, \"nonfinite_extreme\": %ld}}\n",
         n, argv[3], counts[0][0], nonfinite[0][0], counts[0][1], nonfinite[0][1], counts[1][0], nonfinite[1][0],
         counts[1][1], nonfinite[1][1], float_cases[0], nonfinite_f[0], float_cases[1], nonfinite_f[1]);
  return nonfinite[0][0] || nonfinite[1][0] || nonfinite_f[0] ? 1 : 0;
}
