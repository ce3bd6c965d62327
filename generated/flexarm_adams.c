/* Hand-written (shipped in the flexarm_sym package): the specialised build's rollout by the
 * variable-step, variable-order Adams-Bashforth-Moulton PECE method of flexarm_adams_core.h
 * (Shampine and Gordon's STEP and INTRP), the same loop (flexarm_rk_rollout.h) and interface as
 * flexarm_dp54.c. See flexarm_adams.h. */
#include <math.h>

#include "flexarm_adams.h"

#define FLEXARM_RK_ADAMS
#define RK_N FLEXARM_N_STATES
#include "flexarm_rk_core.h"
#define RK_ROLLOUT flexarm_adams_rollout
#define RK_WORK flexarm_adams_work
#include "flexarm_rk_rollout.h"
