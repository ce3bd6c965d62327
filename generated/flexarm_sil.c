/* Hand-written (not regenerated): software in the loop. The plain controller API
 * (flexarm_controller.h) at sample period TS, around the plant (flexarm_plant_step: the true
 * arm and dead zone of p, RK4 with v held) integrated at a finer step, with y measured by an
 * encoder and optional noise. The reference comes from flexarm_reference.
 *
 *   ./flexarm_sil PARAMS T_FINAL TS [--plant-dt DT] [--counts N] [--noise SIGMA] [--seed S]
 *                 [--float] [--trace FILE] [--check-targets]
 *
 *   --plant-dt DT   largest plant step [s] (default SIL_PLANT_DT); TS is cut into equal steps
 *   --counts N      encoder counts per revolution: y_meas = q floor(y / q), q = 2 pi / N
 *                   (default 0: y_meas = y)
 *   --noise SIGMA   Gaussian noise [rad] added to y before the encoder (default 0)
 *   --seed S        seed of the noise generator (default 1)
 *   --float         the float controller (flexarm_f_ctrl_*, flexarm_f.c) instead of the double one
 *   --trace FILE    CSV t, y, y_meas, y_r, v, zeta at every sample (zeta: the Nussbaum argument
 *                   after the step)
 *   --check-targets exit 4 unless RMS and max |y - y_r| over [FLEXARM_TARGET_T_START, T_FINAL]
 *                   meet FLEXARM_TARGET_RMS_ERROR and FLEXARM_TARGET_MAX_ERROR
 *
 * Compiled with -DFLEXARM_SIL_NO_FLOAT it needs only the double build (then --float is refused).
 * The error e = y - y_r of the true y is taken at every plant step. Prints one JSON line;
 * exit 0 when the run reached T_FINAL with finite values, 3 when it became non-finite or the
 * controller failed, 2 for bad arguments, 4 for missed targets (with --check-targets). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flexarm.h"
#include "flexarm_controller.h"

#define SIL_PLANT_DT 1e-4   /* the arm's fastest mode is ~1 rad/s: RK4 at 1e-4 s is exact to ~1e-16 */
#define TWO_PI 6.283185307179586

typedef struct {
  uint64_t state;
  int has_spare;
  double spare;
} rng_t;

/* splitmix64: a seeded generator with no global state */
static double uniform(rng_t* r) {
  uint64_t z = (r->state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

static double gaussian(rng_t* r) {
  double u, v;
  if (r->has_spare) {
    r->has_spare = 0;
    return r->spare;
  }
  u = uniform(r);
  v = uniform(r);
  r->spare = sqrt(-2 * log(u)) * sin(TWO_PI * v);
  r->has_spare = 1;
  return sqrt(-2 * log(u)) * cos(TWO_PI * v);
}

typedef struct {
  const casadi_real* arg[flexarm_plant_step_SZ_ARG > flexarm_reference_SZ_ARG ? flexarm_plant_step_SZ_ARG
                                                                                : flexarm_reference_SZ_ARG];
  casadi_real* res[flexarm_plant_step_SZ_RES > flexarm_reference_SZ_RES ? flexarm_plant_step_SZ_RES
                                                                          : flexarm_reference_SZ_RES];
  casadi_int iw[1];
  casadi_real w[1];
} host_work;
/* the host's generated functions use no iw or w (a negative array size stops the compilation) */
typedef char check_host_work[flexarm_plant_step_SZ_IW + flexarm_plant_step_SZ_W + flexarm_reference_SZ_IW +
                                     flexarm_reference_SZ_W + flexarm_initial_state_SZ_IW + flexarm_initial_state_SZ_W
                                 <= 0 ? 1 : -1];

static int reference(host_work* hw, double t, const double* p, double* y_r, double* y_r_dot) {
  hw->arg[0] = &t;
  hw->arg[1] = p;
  hw->res[0] = y_r;
  hw->res[1] = y_r_dot;
  return flexarm_reference(hw->arg, hw->res, hw->iw, hw->w, 0);
}

static int plant_step(host_work* hw, double t, double* x, double v, const double* p, double dt) {
  double x_next[FLEXARM_N_PLANT];
  int i;
  hw->arg[0] = &t;
  hw->arg[1] = x;
  hw->arg[2] = &v;
  hw->arg[3] = p;
  hw->arg[4] = &dt;
  hw->res[0] = x_next;
  if (flexarm_plant_step(hw->arg, hw->res, hw->iw, hw->w, 0)) return 1;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = x_next[i];
  return 0;
}

static int usage(const char* prog) {
  fprintf(stderr,
          "usage: %s PARAMS T_FINAL TS [--plant-dt DT] [--counts N] [--noise SIGMA] [--seed S] [--float] "
          "[--trace FILE] [--check-targets]\n",
          prog);
  return 2;
}

int main(int argc, char** argv) {
  static flexarm_ctrl ctrl;   /* static only to keep ~1 kB off main's stack */
#ifndef FLEXARM_SIL_NO_FLOAT
  static flexarm_f_ctrl ctrl_f;
#endif
  host_work hw;
  double p[FLEXARM_N_P], X0[FLEXARM_N_STATES], x[FLEXARM_N_PLANT], t_final, Ts, plant_dt = SIL_PLANT_DT;
  double zeta, noise = 0, counts = 0, q = 0, sum_e2 = 0, max_e = 0, max_v = 0, y_r, y_r_dot, v = 0, t = 0;
#ifndef FLEXARM_SIL_NO_FLOAT
  float pf[FLEXARM_N_P];
#endif
  long long n_samples, k, n_e = 0, seed = 1;
  int i, j, substeps, use_float = 0, check_targets = 0, status = 0, ok;
  const char* trace_path = 0;
  FILE *fp, *trace = 0;
  rng_t rng;
  const char* failure = "";

  if (argc < 4) return usage(argv[0]);
  t_final = atof(argv[2]);
  Ts = atof(argv[3]);
  for (i = 4; i < argc; ++i) {
    if (!strcmp(argv[i], "--float")) use_float = 1;
    else if (!strcmp(argv[i], "--check-targets")) check_targets = 1;
    else if (i + 1 < argc && !strcmp(argv[i], "--plant-dt")) plant_dt = atof(argv[++i]);
    else if (i + 1 < argc && !strcmp(argv[i], "--counts")) counts = atof(argv[++i]);
    else if (i + 1 < argc && !strcmp(argv[i], "--noise")) noise = atof(argv[++i]);
    else if (i + 1 < argc && !strcmp(argv[i], "--seed")) seed = atoll(argv[++i]);
    else if (i + 1 < argc && !strcmp(argv[i], "--trace")) trace_path = argv[++i];
    else return usage(argv[0]);
  }
#ifdef FLEXARM_SIL_NO_FLOAT
  if (use_float) {
    fprintf(stderr, "flexarm_sil: built without the float controller (FLEXARM_SIL_NO_FLOAT)\n");
    return 2;
  }
#endif
  if (!(t_final > 0) || !(Ts > 0) || !(plant_dt > 0) || !(counts >= 0) || !(noise >= 0)) {
    fprintf(stderr, "flexarm_sil: T_FINAL, TS and --plant-dt must be > 0, --counts and --noise >= 0\n");
    return 2;
  }
  fp = fopen(argv[1], "r");
  if (!fp) {
    fprintf(stderr, "flexarm_sil: cannot read %s\n", argv[1]);
    return 2;
  }
  for (i = 0; i < FLEXARM_N_P; ++i) {
    if (fscanf(fp, "%lf", &p[i]) != 1) {
      fprintf(stderr, "flexarm_sil: %s has fewer than %d numbers\n", argv[1], FLEXARM_N_P);
      fclose(fp);
      return 2;
    }
#ifndef FLEXARM_SIL_NO_FLOAT
    pf[i] = (float)p[i];
#endif
  }
  fclose(fp);
  if (trace_path && !(trace = fopen(trace_path, "w"))) {
    fprintf(stderr, "flexarm_sil: cannot write %s\n", trace_path);
    return 2;
  }
  rng.state = (uint64_t)seed;
  rng.has_spare = 0;
  q = counts > 0 ? TWO_PI / counts : 0;
  substeps = (int)ceil(Ts / plant_dt - 1e-9);
  n_samples = (long long)floor(t_final / Ts + 0.5);

  /* the plant starts where the Python side starts it: X0[0:5] of flexarm_initial_state */
  hw.arg[0] = p;
  hw.res[0] = X0;
  if (flexarm_initial_state(hw.arg, hw.res, hw.iw, hw.w, 0)) return 3;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = X0[i];
#ifndef FLEXARM_SIL_NO_FLOAT
  if (use_float) ok = flexarm_f_ctrl_init(&ctrl_f, pf, (float)Ts);
  else
#endif
    ok = flexarm_ctrl_init(&ctrl, p, Ts);
  if (ok != FLEXARM_CTRL_OK) {
    fprintf(stderr, "flexarm_sil: controller init failed (status %d)\n", ok);
    return 3;
  }
  if (trace) fprintf(trace, "t,y,y_meas,y_r,v,zeta\n");
  for (k = 0; k < n_samples; ++k) {
    double y_meas = x[0];
    t = (double)k * Ts;
    if (noise > 0) y_meas += noise * gaussian(&rng);
    if (q > 0) y_meas = q * floor(y_meas / q);
    if (reference(&hw, t, p, &y_r, &y_r_dot)) return 3;
#ifndef FLEXARM_SIL_NO_FLOAT
    if (use_float) {
      v = flexarm_f_ctrl_step(&ctrl_f, (float)y_meas, (float)y_r, (float)y_r_dot);
      ok = flexarm_f_ctrl_status(&ctrl_f);
      zeta = ctrl_f.xc[FLEXARM_XC_ZETA];
    } else
#endif
    {
      v = flexarm_ctrl_step(&ctrl, y_meas, y_r, y_r_dot);
      ok = flexarm_ctrl_status(&ctrl);
      zeta = ctrl.xc[FLEXARM_XC_ZETA];
    }
    if (trace) fprintf(trace, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, x[0], y_meas, y_r, v, zeta);
    if (ok != FLEXARM_CTRL_OK) {
      status = 3;
      failure = "controller failed";
      break;
    }
    if (fabs(v) > max_v) max_v = fabs(v);
    for (j = 0; j < substeps; ++j) {
      double ts = t + (double)j * (Ts / substeps), te = t + (double)(j + 1) * (Ts / substeps), e;
      if (plant_step(&hw, ts, x, v, p, Ts / substeps)) return 3;
      if (te >= FLEXARM_TARGET_T_START - 1e-12) {
        if (reference(&hw, te, p, &y_r, &y_r_dot)) return 3;
        e = fabs(x[0] - y_r);
        sum_e2 += e * e;
        n_e += 1;
        if (e > max_e || e != e) max_e = e;
      }
    }
    for (i = 0; i < FLEXARM_N_PLANT; ++i)
      if (!isfinite(x[i])) status = 3;
    if (status) {
      failure = "plant state non-finite";
      break;
    }
  }
  if (trace) fclose(trace);
  {
    double rms = n_e ? sqrt(sum_e2 / (double)n_e) : 0;
    int met = status == 0 && n_e > 0 && rms <= FLEXARM_TARGET_RMS_ERROR && max_e <= FLEXARM_TARGET_MAX_ERROR;
    printf("{\"build\": \"%s\", \"Ts\": %.17g, \"plant_dt\": %.17g, \"counts\": %.17g, \"noise\": %.17g, "
           "\"samples\": %lld, \"t_end\": %.17g, \"status\": \"%s\", \"reason\": \"%s\", "
           "\"rms_error_after_5s\": %.17g, \"max_abs_error_after_5s\": %.17g, \"max_abs_v\": %.17g, "
           "\"targets_met\": %s}\n",
           use_float ? "float" : "double", Ts, Ts / substeps, counts, noise, k, (double)k * Ts,
           status ? "failed" : "ok", failure, rms, max_e, max_v, met ? "true" : "false");
    if (status) return status;
    if (check_targets && !met) return 4;
  }
  return 0;
}
