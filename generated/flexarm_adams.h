/* Hand-written (shipped in the flexarm_sym package): an Adams-Bashforth-Moulton PECE rollout
 * (variable step, orders 1 .. 12: Shampine and Gordon's STEP, flexarm_adams_core.h) of the
 * specialised closed loop (flexarm_spec_rhs of flexarm_spec.c), with the interface of
 * flexarm_dp54.h: the multistep option of the C fast path.
 *
 *     static flexarm_adams_work wk;                (no heap; one per thread)
 *     rc = flexarm_adams_rollout(&wk, 0, X0, t_final, dt_out, rtol, atol, h_max, out, n_out);
 *
 * X0      the closed loop's 54 states at t0 (Python: Model.initial_state)
 * out     n_out x FLEXARM_N_STATES doubles: X at t0 + k dt_out, k = 0 .. n_out - 1 (the
 *         interpolating polynomial of the corrector)
 * rtol, atol  the error test per state: the corrector's local error estimate scaled by
 *         atol + rtol max(|x_i|, |p_i|) (p the predictor), RMS over i, <= 1
 * h_max   the largest step [s]
 * returns 0, 1 if the RHS failed, 2 if the error became non-finite, 3 if the step fell below
 *         1e-14 s. wk.n_rhs (two a step, one a rejected step), n_accept and n_reject count the work.
 * Measured on the designed loop: docs/speed.md (`spec_rollout X0 20 1e-3 RTOL ATOL 1 adams`). */
#ifndef FLEXARM_ADAMS_H
#define FLEXARM_ADAMS_H

#include "flexarm_constants.h"
#include "flexarm_spec.h"

#ifdef __cplusplus
extern "C" {
#endif

/* at least the rows flexarm_adams_core.h asks for (ADAMS_NK: 3, two banks of 14 differences and
 * its scalars, 34 at 54 states; flexarm_rk_rollout.h checks) */
typedef struct {
  double y[FLEXARM_N_STATES], yn[FLEXARM_N_STATES], ys[FLEXARM_N_STATES], k[36][FLEXARM_N_STATES];
  const double* arg[flexarm_spec_rhs_SZ_ARG];
  double* res[flexarm_spec_rhs_SZ_RES];
  long long iw[flexarm_spec_rhs_SZ_IW > 0 ? flexarm_spec_rhs_SZ_IW : 1];
  double w[flexarm_spec_rhs_SZ_W > 0 ? flexarm_spec_rhs_SZ_W : 1];
  long n_rhs, n_accept, n_reject;
} flexarm_adams_work;

int flexarm_adams_rollout(flexarm_adams_work* wk, double t0, const double* X0, double t_final, double dt_out,
                          double rtol, double atol, double h_max, double* out, long n_out);

#ifdef __cplusplus
}
#endif

#endif
