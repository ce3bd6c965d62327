/* Hand-written (shipped in the flexarm_sym package): the C fast path of a specialised build
 * (`flexarm codegen --specialize`). Dormand-Prince 5(4) (FSAL; Hairer's PI step control of
 * DOPRI5, beta 0.04, safety 0.9, step factor in [0.2, 10]) on the closed loop's right-hand side
 * with p folded in (flexarm_spec_rhs), from t0 to t_final, writing X at every t0 + k dt_out by the
 * method's dense output (4th order, Hairer's coefficients). A step whose error estimate exceeds
 * the tolerance is rejected and retried smaller: that is how the dead zone's and the voltage
 * limit's kinks are passed (n_reject counts them). See flexarm_dp54.h; the method itself is
 * flexarm_dp54_core.h (shared with the Monte Carlo batch of `flexarm montecarlo --backend c`),
 * the loop flexarm_rk_rollout.h (shared with flexarm_dop853.c). */
#include <math.h>

#include "flexarm_dp54.h"

#define RK_N FLEXARM_N_STATES
#include "flexarm_rk_core.h"
#define RK_ROLLOUT flexarm_dp54_rollout
#define RK_WORK flexarm_dp54_work
#include "flexarm_rk_rollout.h"
