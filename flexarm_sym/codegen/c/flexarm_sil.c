/* Hand-written (shipped in the flexarm_sym package): software in the loop. The plain
 * controller API (flexarm_controller.h) at sample period TS around the true plant, each piece
 * the Function the Python simulation of the sampled loop runs (flexarm_sym.simulation.sampled):
 *
 *   at t_k = k TS   y_k = flexarm_sensor(x1(t_k), noise_k, p)   (sensor.y_bias, the noise, and
 *                   the encoder of sensor.resolution: y = r floor((x1 + bias + noise) / r + 1/2))
 *                   y_r, y_r' = flexarm_reference(t_k, p)
 *                   v_k = flexarm_ctrl_step(y_k, y_r, y_r')
 *   then            the plant (flexarm_plant_step: the true arm and dead zone of p, RK4 with v_k
 *                   held) over [t_k, t_k + TS] in ceil(TS / PLANT_DT) equal substeps
 *   at t = 0        x(0) = initial.x (flexarm_initial_state(p)[0:5]); the controller starts from
 *                   its first measurement: flexarm_ctrl_init(p, TS, y_0)
 *
 *   ./flexarm_sil PARAMS T_FINAL TS [--plant-dt DT] [--noise-file F] [--resolution R] [--float]
 *                 [--float-inputs] [--trace FILE] [--check-targets]
 *
 *   --plant-dt DT    largest plant substep [s] (default SIL_PLANT_DT; the Python side's is
 *                    simulation.fixed_step, and `flexarm validate-c` passes it)
 *   --noise-file F   the noise of each sample [rad], one number a line, at least
 *                    round(T_FINAL / TS) of them (Python writes flexarm_sym.simulation.sampled.
 *                    measurement_noise(settings, K)); default: no noise
 *   --resolution R   replace p's sensor.resolution by R [rad/count] (0: exact y), e.g. 2 pi / 2^20
 *   --float          the float controller (flexarm_f_ctrl_*, flexarm_f.c) instead of the double one
 *   --float-inputs   the double controller, handed y, y_r and y_r' rounded to float: what the float
 *                    build's inputs alone cost, without its arithmetic
 *   --trace FILE     CSV t, y, y_meas, y_r, v, zeta at every sample (y the true x1 at t_k, y_meas
 *                    what the controller read; zeta: the Nussbaum argument after the step)
 *   --check-targets  exit 4 unless RMS and max |y - y_r| over [FLEXARM_TARGET_T_START, T_FINAL]
 *                    meet FLEXARM_TARGET_RMS_ERROR and FLEXARM_TARGET_MAX_ERROR
 *
 * The encoder's resolution, the sensor's offset and every other setting are entries of p
 * (params_<name>.txt). Compiled with -DFLEXARM_SIL_NO_FLOAT it needs only the double build
 * (then --float is refused). The error e = y - y_r of the true y is taken at every plant
 * substep. Prints one JSON line; exit 0 when the run reached T_FINAL with finite values, 3 when
 * it became non-finite or the controller failed, 2 for bad arguments, 4 for missed targets
 * (with --check-targets). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flexarm.h"
#include "flexarm_controller.h"

#define SIL_PLANT_DT 1e-4 /* s: the plant substep when none is given */

typedef struct {
  const casadi_real* arg[16];
  casadi_real* res[16];
  casadi_int iw[1];
  casadi_real w[1];
} host_work;
/* the host's generated functions take at most 16 arguments and use no iw or w (a negative array
 * size stops the compilation otherwise) */
typedef char check_host_work[flexarm_plant_step_SZ_ARG <= 16 && flexarm_reference_SZ_ARG <= 16 &&
                                     flexarm_sensor_SZ_ARG <= 16 && flexarm_initial_state_SZ_ARG <= 16 &&
                                     flexarm_plant_step_SZ_RES <= 16 && flexarm_initial_state_SZ_RES <= 16 &&
                                     flexarm_plant_step_SZ_IW + flexarm_plant_step_SZ_W + flexarm_reference_SZ_IW +
                                             flexarm_reference_SZ_W + flexarm_sensor_SZ_IW + flexarm_sensor_SZ_W +
                                             flexarm_initial_state_SZ_IW + flexarm_initial_state_SZ_W <=
                                         0
                                 ? 1
                                 : -1];

static int reference(host_work* hw, double t, const double* p, double* y_r, double* y_r_dot) {
  hw->arg[0] = &t;
  hw->arg[1] = p;
  hw->res[0] = y_r;
  hw->res[1] = y_r_dot;
  return flexarm_reference(hw->arg, hw->res, hw->iw, hw->w, 0);
}

static int sensor(host_work* hw, double x1, double noise, const double* p, double* y) {
  hw->arg[0] = &x1;
  hw->arg[1] = &noise;
  hw->arg[2] = p;
  hw->res[0] = y;
  return flexarm_sensor(hw->arg, hw->res, hw->iw, hw->w, 0);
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
          "usage: %s PARAMS T_FINAL TS [--plant-dt DT] [--noise-file F] [--resolution R] [--float] [--float-inputs] "
          "[--trace FILE] [--check-targets]\n",
          prog);
  return 2;
}

/* The first n numbers of path into a new array (NULL and a message on failure). */
static double* read_noise(const char* path, long long n) {
  FILE* fp = fopen(path, "r");
  double* values;
  long long i;
  if (!fp) {
    fprintf(stderr, "flexarm_sil: cannot read %s\n", path);
    return 0;
  }
  values = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  for (i = 0; values && i < n; ++i)
    if (fscanf(fp, "%lf", &values[i]) != 1) {
      fprintf(stderr, "flexarm_sil: %s has fewer than %lld numbers (one noise value per sample)\n", path, n);
      free(values);
      values = 0;
    }
  fclose(fp);
  return values;
}

int main(int argc, char** argv) {
  static flexarm_ctrl ctrl; /* static only to keep ~1 kB off main's stack */
#ifndef FLEXARM_SIL_NO_FLOAT
  static flexarm_f_ctrl ctrl_f;
  float pf[FLEXARM_N_P];
#endif
  host_work hw;
  double p[FLEXARM_N_P], X0[FLEXARM_N_STATES], x[FLEXARM_N_PLANT], t_final, Ts, plant_dt = SIL_PLANT_DT;
  double resolution = -1, zeta, sum_e2 = 0, max_e = 0, max_v = 0, y_r, y_r_dot, v = 0, t = 0, y_meas = 0, h, *noise = 0;
  long long n_samples, k, n_e = 0;
  int i, j, substeps, use_float = 0, float_inputs = 0, check_targets = 0, status = 0, ok;
  const char *trace_path = 0, *noise_path = 0;
  FILE *fp, *trace = 0;
  const char* failure = "";

  if (argc < 4) return usage(argv[0]);
  t_final = atof(argv[2]);
  Ts = atof(argv[3]);
  for (i = 4; i < argc; ++i) {
    if (!strcmp(argv[i], "--float")) use_float = 1;
    else if (!strcmp(argv[i], "--float-inputs")) float_inputs = 1;
    else if (!strcmp(argv[i], "--check-targets")) check_targets = 1;
    else if (i + 1 < argc && !strcmp(argv[i], "--plant-dt")) plant_dt = atof(argv[++i]);
    else if (i + 1 < argc && !strcmp(argv[i], "--noise-file")) noise_path = argv[++i];
    else if (i + 1 < argc && !strcmp(argv[i], "--resolution")) {
      resolution = atof(argv[++i]);
      if (!(resolution >= 0)) return usage(argv[0]);
    }
    else if (i + 1 < argc && !strcmp(argv[i], "--trace")) trace_path = argv[++i];
    else return usage(argv[0]);
  }
#ifdef FLEXARM_SIL_NO_FLOAT
  if (use_float) {
    fprintf(stderr, "flexarm_sil: built without the float controller (FLEXARM_SIL_NO_FLOAT)\n");
    return 2;
  }
#endif
  if (!(t_final > 0) || !(Ts > 0) || !(plant_dt > 0) || (use_float && float_inputs)) {
    fprintf(stderr, "flexarm_sil: T_FINAL, TS and --plant-dt must be > 0; --float and --float-inputs exclude "
                    "each other\n");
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
  if (resolution >= 0) p[FLEXARM_P_SENSOR_RESOLUTION] = resolution;
#ifndef FLEXARM_SIL_NO_FLOAT
  pf[FLEXARM_P_SENSOR_RESOLUTION] = (float)p[FLEXARM_P_SENSOR_RESOLUTION];
#endif
  n_samples = (long long)floor(t_final / Ts + 0.5);
  if (noise_path && !(noise = read_noise(noise_path, n_samples))) return 2;
  if (trace_path && !(trace = fopen(trace_path, "w"))) {
    fprintf(stderr, "flexarm_sil: cannot write %s\n", trace_path);
    free(noise);
    return 2;
  }
  /* plant_substeps of the Python side: max(1, ceil(Ts / fixed_step - 1e-9)) */
  substeps = (int)ceil(Ts / plant_dt - 1e-9);
  if (substeps < 1) substeps = 1;
  h = Ts / substeps;

  /* the plant starts at initial.x, the controller from its first measurement */
  hw.arg[0] = p;
  hw.res[0] = X0;
  if (flexarm_initial_state(hw.arg, hw.res, hw.iw, hw.w, 0)) return 3;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = X0[i];
  if (sensor(&hw, x[0], noise ? noise[0] : 0.0, p, &y_meas)) return 3;
  if (float_inputs) y_meas = (double)(float)y_meas;
#ifndef FLEXARM_SIL_NO_FLOAT
  if (use_float) ok = flexarm_f_ctrl_init(&ctrl_f, pf, (float)Ts, (float)y_meas);
  else
#endif
    ok = flexarm_ctrl_init(&ctrl, p, Ts, y_meas);
  if (ok != FLEXARM_CTRL_OK) {
    fprintf(stderr, "flexarm_sil: controller init failed (status %d)\n", ok);
    free(noise);
    return 3;
  }
  if (trace) fprintf(trace, "t,y,y_meas,y_r,v,zeta\n");
  for (k = 0; k < n_samples; ++k) {
    t = (double)k * Ts;
    if (sensor(&hw, x[0], noise ? noise[k] : 0.0, p, &y_meas)) return 3;
    if (reference(&hw, t, p, &y_r, &y_r_dot)) return 3;
#ifndef FLEXARM_SIL_NO_FLOAT
    if (use_float) {
      v = flexarm_f_ctrl_step(&ctrl_f, (float)y_meas, (float)y_r, (float)y_r_dot);
      ok = flexarm_f_ctrl_status(&ctrl_f);
      zeta = ctrl_f.xc[FLEXARM_XC_ZETA];
    } else
#endif
    {
      if (float_inputs) v = flexarm_ctrl_step(&ctrl, (float)y_meas, (float)y_r, (float)y_r_dot);
      else v = flexarm_ctrl_step(&ctrl, y_meas, y_r, y_r_dot);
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
      double ts = t + (double)j * h, te = t + (double)(j + 1) * h, e;
      if (plant_step(&hw, ts, x, v, p, h)) return 3;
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
  free(noise);
  {
    double rms = n_e ? sqrt(sum_e2 / (double)n_e) : 0;
    int met = status == 0 && n_e > 0 && rms <= FLEXARM_TARGET_RMS_ERROR && max_e <= FLEXARM_TARGET_MAX_ERROR;
    printf("{\"build\": \"%s\", \"Ts\": %.17g, \"plant_dt\": %.17g, \"substeps\": %d, \"resolution\": %.17g, "
           "\"y_bias\": %.17g, \"noise_from_file\": %s, \"float_inputs\": %s, \"samples\": %lld, \"t_end\": %.17g, "
           "\"status\": \"%s\", \"reason\": \"%s\", \"rms_error_after_5s\": %.17g, "
           "\"max_abs_error_after_5s\": %.17g, \"max_abs_v\": %.17g, \"targets_met\": %s}\n",
           use_float ? "float" : "double", Ts, h, substeps, p[FLEXARM_P_SENSOR_RESOLUTION], p[FLEXARM_P_SENSOR_Y_BIAS],
           noise_path ? "true" : "false",
           float_inputs ? "true" : "false", k, (double)k * Ts, status ? "failed" : "ok", failure, rms, max_e, max_v,
           met ? "true" : "false");
    if (status) return status;
    if (check_targets && !met) return 4;
  }
  return 0;
}
