/* Hand-written (shipped in the flexarm_sym package): the one Dormand-Prince 5(4) core of the
 * package (FSAL; Hairer's PI step control of DOPRI5, beta 0.04, safety 0.9, step factor in
 * [0.2, 10]; his 4th-order dense output). Two callers: flexarm_dp54.c (the specialised build's
 * rollout, `flexarm codegen --specialize`) and flexarm_mc.c (the Monte Carlo batch of
 * `flexarm montecarlo --backend c`, into which flexarm_sym.simulation.c_backend pastes this file).
 * Each keeps its own loop (the grid, the limits, what ends a run); what they share is here.
 * flexarm_dop853_core.h has the same interface for Dormand-Prince 8(5,3); flexarm_rk_core.h picks.
 *
 * Define DP54_N (the number of states) before including it. Everything is static: no symbol of
 * its own is exported. */
#ifndef FLEXARM_DP54_CORE_H
#define FLEXARM_DP54_CORE_H

#include <math.h>

#ifndef DP54_N
#error "define DP54_N (the number of states) before including flexarm_dp54_core.h"
#endif

static const double dp54_c2 = 1.0 / 5, dp54_c3 = 3.0 / 10, dp54_c4 = 4.0 / 5, dp54_c5 = 8.0 / 9;
static const double dp54_a21 = 1.0 / 5, dp54_a31 = 3.0 / 40, dp54_a32 = 9.0 / 40, dp54_a41 = 44.0 / 45,
                    dp54_a42 = -56.0 / 15, dp54_a43 = 32.0 / 9, dp54_a51 = 19372.0 / 6561, dp54_a52 = -25360.0 / 2187,
                    dp54_a53 = 64448.0 / 6561, dp54_a54 = -212.0 / 729, dp54_a61 = 9017.0 / 3168,
                    dp54_a62 = -355.0 / 33, dp54_a63 = 46732.0 / 5247, dp54_a64 = 49.0 / 176,
                    dp54_a65 = -5103.0 / 18656, dp54_a71 = 35.0 / 384, dp54_a73 = 500.0 / 1113,
                    dp54_a74 = 125.0 / 192, dp54_a75 = -2187.0 / 6784, dp54_a76 = 11.0 / 84;
static const double dp54_e1 = 71.0 / 57600, dp54_e3 = -71.0 / 16695, dp54_e4 = 71.0 / 1920,
                    dp54_e5 = -17253.0 / 339200, dp54_e6 = 22.0 / 525, dp54_e7 = -1.0 / 40;
static const double dp54_d1 = -12715105075.0 / 11282082432.0, dp54_d3 = 87487479700.0 / 32700410799.0,
                    dp54_d4 = -10690763975.0 / 1880347072.0, dp54_d5 = 701980252875.0 / 199316789632.0,
                    dp54_d6 = -1453857185.0 / 822651844.0, dp54_d7 = 69997945.0 / 29380423.0;

/* rows of the stage array k a caller provides; k[DP54_FSAL] of an accepted step is the next k[0] */
#define DP54_NK 11 /* k[0..6] the stages (k[6] = f(t + h, yn)), k[7..10] the dense output's coefficients */
#define DP54_FSAL 6

/* The right-hand side: dx = f(t, x); nonzero if it failed. ctx is the caller's. */
typedef int (*dp54_rhs_fn)(void* ctx, double t, const double* x, double* dx);

/* Clips the step h from t so as not to pass t_final; 1 if this is the last step. */
static int dp54_clip(double t, double t_final, double* h) {
  if (t + *h >= t_final - 1e-12 * fabs(t_final)) {
    *h = t_final - t;
    return 1;
  }
  return 0;
}

/* One attempt of the step h from (t, y), k[0] = f(t, y) given: the stages k[1] .. k[6] (k[6] =
 * f(t + h, yn), the next step's k[0] if accepted), yn and the RMS of the error per state scaled by
 * atol + rtol max(|y_i|, |yn_i|) into *err (maybe not finite). ys is scratch. Nonzero if f failed. */
static int dp54_attempt(dp54_rhs_fn f, void* ctx, double t, double h, const double* y, double (*k)[DP54_N],
                        double* ys, double* yn, double rtol, double atol, double* err) {
  double *k1 = k[0], *k2 = k[1], *k3 = k[2], *k4 = k[3], *k5 = k[4], *k6 = k[5], *k7 = k[6], sum = 0;
  int i;
  for (i = 0; i < DP54_N; ++i) ys[i] = y[i] + h * dp54_a21 * k1[i];
  if (f(ctx, t + dp54_c2 * h, ys, k2)) return 1;
  for (i = 0; i < DP54_N; ++i) ys[i] = y[i] + h * (dp54_a31 * k1[i] + dp54_a32 * k2[i]);
  if (f(ctx, t + dp54_c3 * h, ys, k3)) return 1;
  for (i = 0; i < DP54_N; ++i) ys[i] = y[i] + h * (dp54_a41 * k1[i] + dp54_a42 * k2[i] + dp54_a43 * k3[i]);
  if (f(ctx, t + dp54_c4 * h, ys, k4)) return 1;
  for (i = 0; i < DP54_N; ++i)
    ys[i] = y[i] + h * (dp54_a51 * k1[i] + dp54_a52 * k2[i] + dp54_a53 * k3[i] + dp54_a54 * k4[i]);
  if (f(ctx, t + dp54_c5 * h, ys, k5)) return 1;
  for (i = 0; i < DP54_N; ++i)
    ys[i] = y[i] + h * (dp54_a61 * k1[i] + dp54_a62 * k2[i] + dp54_a63 * k3[i] + dp54_a64 * k4[i] + dp54_a65 * k5[i]);
  if (f(ctx, t + h, ys, k6)) return 1;
  for (i = 0; i < DP54_N; ++i)
    yn[i] = y[i] + h * (dp54_a71 * k1[i] + dp54_a73 * k3[i] + dp54_a74 * k4[i] + dp54_a75 * k5[i] + dp54_a76 * k6[i]);
  if (f(ctx, t + h, yn, k7)) return 1;
  for (i = 0; i < DP54_N; ++i) {
    double ay = fabs(y[i]), ayn = fabs(yn[i]), sk = atol + rtol * (ay > ayn ? ay : ayn); /* fmax is a call */
    double e = h * (dp54_e1 * k1[i] + dp54_e3 * k3[i] + dp54_e4 * k4[i] + dp54_e5 * k5[i] + dp54_e6 * k6[i] +
                    dp54_e7 * k7[i]) /
               sk;
    sum += e * e;
  }
  *err = sqrt(sum / DP54_N);
  return 0;
}

/* The step after an attempt of h with the finite error norm err: accepted if err <= 1 (then
 * *facold is updated, the step capped at h_max and, after a rejection, not grown), else rejected
 * (*reject set). Returns the next h. k (the stages) is not used. */
static double dp54_next_h(double err, double h, double h_max, double* facold, int* reject,
                          double (*k)[DP54_N]) {
  double fac11 = pow(err, 0.2 - 0.04 * 0.75), fac, hnew;
  (void)k; /* the interface of flexarm_rk_core.h (the Adams method reads its history there) */
  if (err <= 1.0) {
    fac = fac11 / pow(*facold, 0.04);
    fac = fmax(1.0 / 10, fmin(1.0 / 0.2, fac / 0.9));
    hnew = h / fac;
    *facold = fmax(err, 1e-4);
    if (fabs(hnew) > h_max) hnew = h_max;
    if (*reject) hnew = fmin(hnew, h);
    *reject = 0;
  } else {
    hnew = h / fmin(1.0 / 0.2, fac11 / 0.9);
    *reject = 1;
  }
  return hnew;
}

/* The dense output's coefficients after an accepted step h from y (k[0], k[2] .. k[6]) to yn,
 * into k[7..10] (Hairer's rcont; no evaluation: DOP853's needs three, flexarm_dop853_core.h).
 * Once per step, so that each grid time costs four products per state. Returns 0. */
static int dp54_prepare_dense(dp54_rhs_fn f, void* ctx, double t, double h, const double* y, const double* yn,
                              double (*k)[DP54_N], double* ys) {
  const double *k1 = k[0], *k3 = k[2], *k4 = k[3], *k5 = k[4], *k6 = k[5], *k7 = k[6];
  int i;
  (void)f, (void)ctx, (void)t, (void)ys;
  for (i = 0; i < DP54_N; ++i) {
    double ydiff = yn[i] - y[i], bspl = h * k1[i] - ydiff;
    k[7][i] = ydiff;
    k[8][i] = bspl;
    k[9][i] = ydiff - h * k7[i] - bspl;
    k[10][i] = h * (dp54_d1 * k1[i] + dp54_d3 * k3[i] + dp54_d4 * k4[i] + dp54_d5 * k5[i] + dp54_d6 * k6[i] +
                    dp54_d7 * k7[i]);
  }
  return 0;
}

/* X at t + th h of the accepted step h from y to yn (after dp54_prepare_dense) into o. */
static void dp54_dense(const double* y, const double* yn, double (*k)[DP54_N], double h, double th, double* o) {
  double th1 = 1 - th;
  int i;
  (void)yn, (void)h;
  for (i = 0; i < DP54_N; ++i) o[i] = y[i] + th * (k[7][i] + th1 * (k[8][i] + th * (k[9][i] + th1 * k[10][i])));
}

#endif
