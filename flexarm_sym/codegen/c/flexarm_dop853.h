/* Hand-written (shipped in the flexarm_sym package): an adaptive Dormand-Prince 8(5,3) (DOP853)
 * rollout of the specialised closed loop (flexarm_spec_rhs of flexarm_spec.c: p folded in, then
 * cse), with the interface of flexarm_dp54.h: the higher-order option of the C fast path.
 *
 *     static flexarm_dop853_work wk;               (no heap; one per thread)
 *     rc = flexarm_dop853_rollout(&wk, 0, X0, t_final, dt_out, rtol, atol, h_max, out, n_out);
 *
 * X0      the closed loop's 54 states at t0 (Python: Model.initial_state)
 * out     n_out x FLEXARM_N_STATES doubles: X at t0 + k dt_out, k = 0 .. n_out - 1 (dense output)
 * rtol, atol  the error test per state: |err_i| <= atol + rtol max(|x_i|, |x_i,new|), the pair's norm
 * h_max   the largest step [s]
 * returns 0, 1 if the RHS failed, 2 if the error became non-finite, 3 if the step fell below
 *         1e-14 s. wk.n_rhs, n_accept and n_reject count the work.
 * The dense output costs 3 evaluations more per step that has a grid time (n_rhs counts them).
 * Measured on the designed loop (docs/speed.md): within 1e-6 rad of cvodes at rtol 1e-4,
 * atol 1e-6 (`spec_rollout X0 20 1e-3 1e-4 1e-6 1 dop853`). */
#ifndef FLEXARM_DOP853_H
#define FLEXARM_DOP853_H

#include "flexarm_constants.h"
#include "flexarm_spec.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  double y[FLEXARM_N_STATES], yn[FLEXARM_N_STATES], ys[FLEXARM_N_STATES], k[23][FLEXARM_N_STATES];
  const double* arg[flexarm_spec_rhs_SZ_ARG];
  double* res[flexarm_spec_rhs_SZ_RES];
  long long iw[flexarm_spec_rhs_SZ_IW > 0 ? flexarm_spec_rhs_SZ_IW : 1];
  double w[flexarm_spec_rhs_SZ_W > 0 ? flexarm_spec_rhs_SZ_W : 1];
  long n_rhs, n_accept, n_reject;
} flexarm_dop853_work;

int flexarm_dop853_rollout(flexarm_dop853_work* wk, double t0, const double* X0, double t_final, double dt_out,
                         double rtol, double atol, double h_max, double* out, long n_out);

#ifdef __cplusplus
}
#endif

#endif
