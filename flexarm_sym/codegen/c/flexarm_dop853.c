/* Hand-written (shipped in the flexarm_sym package): the specialised build's rollout by
 * Dormand-Prince 8(5,3) (Hairer's DOP853, flexarm_dop853_core.h), the same loop
 * (flexarm_rk_rollout.h) and interface as flexarm_dp54.c. See flexarm_dop853.h. */
#include <math.h>

#include "flexarm_dop853.h"

#define FLEXARM_RK_DOP853
#define RK_N FLEXARM_N_STATES
#include "flexarm_rk_core.h"
#define RK_ROLLOUT flexarm_dop853_rollout
#define RK_WORK flexarm_dop853_work
#include "flexarm_rk_rollout.h"
