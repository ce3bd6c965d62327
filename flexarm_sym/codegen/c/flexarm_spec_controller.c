/* Hand-written (shipped in the flexarm_sym package): the specialised controller's plain API
 * (see flexarm_spec_controller.h). Link with flexarm_spec.c. */
#include <math.h>
#include <string.h>

#include "flexarm_spec_controller.h"

int flexarm_spec_ctrl_init(flexarm_spec_ctrl* ctx, double Ts, double y0) {
  int i;
  if (!ctx) return FLEXARM_SPEC_CTRL_EARG;
  memset(ctx, 0, sizeof(*ctx));
  ctx->status = FLEXARM_SPEC_CTRL_EARG;
  if (!(Ts > 0) || !isfinite(Ts) || !isfinite(y0)) return ctx->status;
  ctx->arg[0] = &y0;
  ctx->res[0] = ctx->xc;
  flexarm_spec_controller_initial_state(ctx->arg, ctx->res, (casadi_int*)ctx->iw, ctx->w, 0);
  for (i = 0; i < FLEXARM_SPEC_N_XC; ++i)
    if (!isfinite(ctx->xc[i])) {
      ctx->status = FLEXARM_SPEC_CTRL_ENONFINITE;
      return ctx->status;
    }
  ctx->Ts = Ts;
  ctx->status = FLEXARM_SPEC_CTRL_OK;
  return ctx->status;
}

double flexarm_spec_ctrl_step(flexarm_spec_ctrl* ctx, double y, double y_r, double y_r_dot) {
  double t, v = 0;
  int i, bad = 0;
  if (!ctx || ctx->status != FLEXARM_SPEC_CTRL_OK) return 0;
  if (!isfinite(y) || !isfinite(y_r) || !isfinite(y_r_dot)) {
    ctx->status = FLEXARM_SPEC_CTRL_ENONFINITE;
    return 0;
  }
  t = (double)ctx->k * ctx->Ts;
  ctx->arg[0] = &t;
  ctx->arg[1] = &y;
  ctx->arg[2] = &y_r;
  ctx->arg[3] = &y_r_dot;
  ctx->arg[4] = ctx->xc;
  ctx->arg[5] = &ctx->Ts;
  ctx->res[0] = &v;
  ctx->res[1] = ctx->xc_next;
  flexarm_spec_controller_step(ctx->arg, ctx->res, (casadi_int*)ctx->iw, ctx->w, 0);
  for (i = 0; i < FLEXARM_SPEC_N_XC; ++i) bad |= !isfinite(ctx->xc_next[i]);
  if (bad || !isfinite(v)) {
    ctx->status = FLEXARM_SPEC_CTRL_ENONFINITE;
    return 0;
  }
  memcpy(ctx->xc, ctx->xc_next, sizeof(ctx->xc));
  ctx->k += 1;
  return v;
}

int flexarm_spec_ctrl_status(const flexarm_spec_ctrl* ctx) { return ctx ? ctx->status : FLEXARM_SPEC_CTRL_EARG; }
