/* Hand-written (shipped in the flexarm_sym package): the C fast path of a specialised build
 * (`flexarm codegen --specialize`). Dormand-Prince 5(4) (FSAL; Hairer's PI step control of
 * DOPRI5, beta 0.04, safety 0.9, step factor in [0.2, 10]) on the closed loop's right-hand side
 * with p folded in (flexarm_spec_rhs), from t0 to t_final, writing X at every t0 + k dt_out by the
 * method's dense output (4th order, Hairer's coefficients). A step whose error estimate exceeds
 * the tolerance is rejected and retried smaller: that is how the dead zone's and the voltage
 * limit's kinks are passed (n_reject counts them). See flexarm_dp54.h. */
#include <math.h>
#include <string.h>

#include "flexarm_dp54.h"

#define N FLEXARM_N_STATES
static const double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
static const double a21 = 1.0 / 5, a31 = 3.0 / 40, a32 = 9.0 / 40, a41 = 44.0 / 45, a42 = -56.0 / 15,
                    a43 = 32.0 / 9, a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                    a54 = -212.0 / 729, a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247,
                    a64 = 49.0 / 176, a65 = -5103.0 / 18656, a71 = 35.0 / 384, a73 = 500.0 / 1113,
                    a74 = 125.0 / 192, a75 = -2187.0 / 6784, a76 = 11.0 / 84;
static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                    e6 = 22.0 / 525, e7 = -1.0 / 40;
static const double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                    d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                    d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;

static int rhs(flexarm_dp54_work* wk, double t, const double* x, double* dx) {
  wk->arg[0] = &t;
  wk->arg[1] = x;
  wk->res[0] = dx;
  wk->n_rhs += 1;
  return flexarm_spec_rhs(wk->arg, wk->res, wk->iw, wk->w, 0);
}

int flexarm_dp54_rollout(flexarm_dp54_work* wk, double t0, const double* X0, double t_final, double dt_out,
                         double rtol, double atol, double h_max, double* out, long n_out) {
  double *y = wk->y, *yn = wk->yn, *ys = wk->ys, *k1 = wk->k[0], *k2 = wk->k[1], *k3 = wk->k[2], *k4 = wk->k[3],
         *k5 = wk->k[4], *k6 = wk->k[5], *k7 = wk->k[6];
  double t = t0, h = 1e-5, err, fac, fac11, facold = 1e-4, beta = 0.04, expo1 = 0.2 - 0.04 * 0.75, hnew;
  long k_out = 0;
  int i, last = 0, reject = 0;
  memcpy(y, X0, sizeof(double) * N);
  wk->n_rhs = wk->n_accept = wk->n_reject = 0;
  if (rhs(wk, t, y, k1)) return 1;
  if (n_out > 0) {
    memcpy(out, y, sizeof(double) * N);
    k_out = 1;
  }
  while (!last) {
    if (t + h >= t_final - 1e-12 * fabs(t_final)) {
      h = t_final - t;
      last = 1;
    }
    for (i = 0; i < N; ++i) ys[i] = y[i] + h * a21 * k1[i];
    if (rhs(wk, t + c2 * h, ys, k2)) return 1;
    for (i = 0; i < N; ++i) ys[i] = y[i] + h * (a31 * k1[i] + a32 * k2[i]);
    if (rhs(wk, t + c3 * h, ys, k3)) return 1;
    for (i = 0; i < N; ++i) ys[i] = y[i] + h * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
    if (rhs(wk, t + c4 * h, ys, k4)) return 1;
    for (i = 0; i < N; ++i) ys[i] = y[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
    if (rhs(wk, t + c5 * h, ys, k5)) return 1;
    for (i = 0; i < N; ++i)
      ys[i] = y[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i]);
    if (rhs(wk, t + h, ys, k6)) return 1;
    for (i = 0; i < N; ++i)
      yn[i] = y[i] + h * (a71 * k1[i] + a73 * k3[i] + a74 * k4[i] + a75 * k5[i] + a76 * k6[i]);
    if (rhs(wk, t + h, yn, k7)) return 1;
    err = 0;
    for (i = 0; i < N; ++i) {
      double sk = atol + rtol * fmax(fabs(y[i]), fabs(yn[i]));
      double e = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]) / sk;
      err += e * e;
    }
    err = sqrt(err / N);
    if (!isfinite(err)) return 2;
    fac11 = pow(err, expo1);
    fac = fac11 / pow(facold, beta);
    fac = fmax(1.0 / 10, fmin(1.0 / 0.2, fac / 0.9));
    hnew = h / fac;
    if (err <= 1.0) {
      double t_new = t + h;
      facold = fmax(err, 1e-4);
      wk->n_accept += 1;
      /* dense output at every grid time in (t, t_new] */
      while (k_out < n_out && (double)k_out * dt_out + t0 <= t_new + 1e-12) {
        double th = ((double)k_out * dt_out + t0 - t) / h, th1 = 1 - th, *o = out + k_out * N;
        for (i = 0; i < N; ++i) {
          double ydiff = yn[i] - y[i], bspl = h * k1[i] - ydiff;
          double r4 = ydiff - h * k7[i] - bspl;
          double r5 = h * (d1 * k1[i] + d3 * k3[i] + d4 * k4[i] + d5 * k5[i] + d6 * k6[i] + d7 * k7[i]);
          o[i] = y[i] + th * (ydiff + th1 * (bspl + th * (r4 + th1 * r5)));
        }
        k_out += 1;
      }
      memcpy(y, yn, sizeof(double) * N);
      memcpy(k1, k7, sizeof(double) * N);
      t = t_new;
      if (fabs(hnew) > h_max) hnew = h_max;
      if (reject) hnew = fmin(hnew, h);
      reject = 0;
      h = hnew;
    } else {
      hnew = h / fmin(1.0 / 0.2, fac11 / 0.9);
      reject = 1;
      last = 0;
      wk->n_reject += 1;
      h = hnew;
    }
    if (h < 1e-14) return 3;
  }
  return 0;
}
