/* Hand-written (shipped in the flexarm_sym package): the C fast path of a specialised build
 * (`flexarm codegen --specialize`). Dormand-Prince 5(4) (FSAL; Hairer's PI step control of
 * DOPRI5, beta 0.04, safety 0.9, step factor in [0.2, 10]) on the closed loop's right-hand side
 * with p folded in (flexarm_spec_rhs), from t0 to t_final, writing X at every t0 + k dt_out by the
 * method's dense output (4th order, Hairer's coefficients). A step whose error estimate exceeds
 * the tolerance is rejected and retried smaller: that is how the dead zone's and the voltage
 * limit's kinks are passed (n_reject counts them). See flexarm_dp54.h; the method itself is
 * flexarm_dp54_core.h (shared with the Monte Carlo batch of `flexarm montecarlo --backend c`). */
#include <math.h>
#include <string.h>

#include "flexarm_dp54.h"

#define DP54_N FLEXARM_N_STATES
#include "flexarm_dp54_core.h"
#define N FLEXARM_N_STATES

static int rhs(void* ctx, double t, const double* x, double* dx) {
  flexarm_dp54_work* wk = (flexarm_dp54_work*)ctx;
  wk->arg[0] = &t;
  wk->arg[1] = x;
  wk->res[0] = dx;
  wk->n_rhs += 1;
  return flexarm_spec_rhs(wk->arg, wk->res, wk->iw, wk->w, 0);
}

int flexarm_dp54_rollout(flexarm_dp54_work* wk, double t0, const double* X0, double t_final, double dt_out,
                         double rtol, double atol, double h_max, double* out, long n_out) {
  double *y = wk->y, *yn = wk->yn, t = t0, h = 1e-5, err, facold = 1e-4, hnew;
  long k_out = 0;
  int last = 0, reject = 0;
  memcpy(y, X0, sizeof(double) * N);
  wk->n_rhs = wk->n_accept = wk->n_reject = 0;
  if (rhs(wk, t, y, wk->k[0])) return 1;
  if (n_out > 0) {
    memcpy(out, y, sizeof(double) * N);
    k_out = 1;
  }
  while (!last) {
    last = dp54_clip(t, t_final, &h);
    if (dp54_attempt(rhs, wk, t, h, y, wk->k, wk->ys, yn, rtol, atol, &err)) return 1;
    if (!isfinite(err)) return 2;
    hnew = dp54_next_h(err, h, h_max, &facold, &reject);
    if (!reject) {
      double t_new = t + h;
      wk->n_accept += 1;
      /* dense output at every grid time in (t, t_new] */
      while (k_out < n_out && (double)k_out * dt_out + t0 <= t_new + 1e-12) {
        dp54_dense(y, yn, wk->k, h, ((double)k_out * dt_out + t0 - t) / h, out + k_out * N);
        k_out += 1;
      }
      memcpy(y, yn, sizeof(double) * N);
      memcpy(wk->k[0], wk->k[6], sizeof(double) * N);
      t = t_new;
    } else {
      last = 0;
      wk->n_reject += 1;
    }
    h = hnew;
    if (h < 1e-14) return 3;
  }
  return 0;
}
