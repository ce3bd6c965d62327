/* Hand-written (shipped in the flexarm_sym package): the specialised build's adaptive rollout
 * loop, written once for the three integrators of flexarm_rk_core.h. Included by flexarm_dp54.c,
 * flexarm_dop853.c and flexarm_adams.c, each after defining RK_ROLLOUT (the function's name) and RK_WORK (its work
 * struct: y, yn, ys, k[RK_NK], arg, res, iw, w, n_rhs, n_accept, n_reject) and including
 * flexarm_rk_core.h with RK_N = FLEXARM_N_STATES. From t0 to t_final, X at every t0 + k dt_out
 * by the integrator's dense output; a step whose error estimate exceeds the tolerance is rejected and
 * retried smaller (that is how the dead zone's and the voltage limit's kinks are passed). */
#include <string.h>

/* the work struct holds the pair's stages */
typedef char rk_rollout_work_fits[sizeof(((RK_WORK*)0)->k) / sizeof(((RK_WORK*)0)->k[0]) >= RK_NK ? 1 : -1];

static int rk_rollout_rhs(void* ctx, double t, const double* x, double* dx) {
  RK_WORK* wk = (RK_WORK*)ctx;
  wk->arg[0] = &t;
  wk->arg[1] = x;
  wk->res[0] = dx;
  wk->n_rhs += 1;
  return flexarm_spec_rhs(wk->arg, wk->res, wk->iw, wk->w, 0);
}

int RK_ROLLOUT(RK_WORK* wk, double t0, const double* X0, double t_final, double dt_out, double rtol, double atol,
               double h_max, double* out, long n_out) {
  double *y = wk->y, *yn = wk->yn, t = t0, h = 1e-5, err, facold = 1e-4, hnew;
  long k_out = 0;
  int last = 0, reject = 0;
  memcpy(y, X0, sizeof(double) * RK_N);
  wk->n_rhs = wk->n_accept = wk->n_reject = 0;
  if (rk_rollout_rhs(wk, t, y, wk->k[0])) return 1;
  rk_begin(wk->k);
  if (n_out > 0) {
    memcpy(out, y, sizeof(double) * RK_N);
    k_out = 1;
  }
  while (!last) {
    last = rk_clip(t, t_final, &h);
    if (rk_attempt(rk_rollout_rhs, wk, t, h, y, wk->k, wk->ys, yn, rtol, atol, &err)) return 1;
    if (!isfinite(err)) return 2;
    hnew = rk_next_h(err, h, h_max, &facold, &reject, wk->k);
    if (!reject) {
      double t_new = t + h;
      wk->n_accept += 1;
      /* dense output at every grid time in (t, t_new] */
      if (k_out < n_out && (double)k_out * dt_out + t0 <= t_new + 1e-12 &&
          rk_prepare_dense(rk_rollout_rhs, wk, t, h, y, yn, wk->k, wk->ys))
        return 1;
      while (k_out < n_out && (double)k_out * dt_out + t0 <= t_new + 1e-12) {
        rk_dense(y, yn, wk->k, h, ((double)k_out * dt_out + t0 - t) / h, out + k_out * RK_N);
        k_out += 1;
      }
      memcpy(y, yn, sizeof(double) * RK_N);
      memcpy(wk->k[0], wk->k[RK_FSAL], sizeof(double) * RK_N);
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
