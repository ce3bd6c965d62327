/* Hand-written (shipped in the flexarm_sym package): the plain API of the specialised controller
 * (`flexarm codegen --specialize`: one setting's p folded into flexarm_spec.c, then cse; the
 * states that setting never changes nor reads dropped). Present in a folder only with
 * flexarm_spec.c (link flexarm_spec_controller.c and flexarm_spec.c):
 *
 *     #include "flexarm_spec_controller.h"
 *     static flexarm_spec_ctrl ctx;
 *     if (flexarm_spec_ctrl_init(&ctx, Ts, y0) != FLEXARM_SPEC_CTRL_OK) { ... }
 *     every Ts: v = flexarm_spec_ctrl_step(&ctx, y, y_r, y_r_dot);
 *
 * The same controller as flexarm_ctrl_* with that p (validate-c: within 1e-12 relative), with
 * no p to pass and no run-time size checks: every size is a compile-time constant of
 * flexarm_spec.h, checked by the compiler. Statuses as in flexarm_controller.h: the zero
 * context reads FLEXARM_SPEC_CTRL_UNINIT; errors are sticky (0 V) until the next init. */
#ifndef FLEXARM_SPEC_CONTROLLER_H
#define FLEXARM_SPEC_CONTROLLER_H

#include "flexarm_spec.h"
#include "flexarm_spec_constants.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
  FLEXARM_SPEC_CTRL_UNINIT = 0,
  FLEXARM_SPEC_CTRL_OK = 1,
  FLEXARM_SPEC_CTRL_EARG = 2,
  FLEXARM_SPEC_CTRL_ENONFINITE = 4
};

#define FLEXARM_SPEC_MAX(a, b) ((a) > (b) ? (a) : (b))
#define FLEXARM_SPEC_SZ_W \
  FLEXARM_SPEC_MAX(1, FLEXARM_SPEC_MAX(flexarm_spec_controller_step_SZ_W, flexarm_spec_controller_initial_state_SZ_W))
#define FLEXARM_SPEC_SZ_IW \
  FLEXARM_SPEC_MAX(1, FLEXARM_SPEC_MAX(flexarm_spec_controller_step_SZ_IW, flexarm_spec_controller_initial_state_SZ_IW))

typedef struct {
  double xc[FLEXARM_SPEC_N_XC];
  double xc_next[FLEXARM_SPEC_N_XC];
  double Ts;
  long long k;
  int status;
  const double* arg[FLEXARM_SPEC_MAX(flexarm_spec_controller_step_SZ_ARG, flexarm_spec_controller_initial_state_SZ_ARG)];
  double* res[FLEXARM_SPEC_MAX(flexarm_spec_controller_step_SZ_RES, flexarm_spec_controller_initial_state_SZ_RES)];
  long long iw[FLEXARM_SPEC_SZ_IW];
  double w[FLEXARM_SPEC_SZ_W];
} flexarm_spec_ctrl;

int flexarm_spec_ctrl_init(flexarm_spec_ctrl* ctx, double Ts, double y0);
double flexarm_spec_ctrl_step(flexarm_spec_ctrl* ctx, double y, double y_r, double y_r_dot);
int flexarm_spec_ctrl_status(const flexarm_spec_ctrl* ctx);

#ifdef __cplusplus
}
#endif

#endif
