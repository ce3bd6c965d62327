/* Hand-written (shipped in the flexarm_sym package): the body of the plain controller API,
 * written once and included by flexarm_controller.c (double) and flexarm_f_controller.c
 * (float), which define
 *   REAL      the real type             CTX      the context type
 *   API(x)    the API's name for x      GEN(x)   the generated function's name for x
 *   COMPENSATED  1 when GEN(controller_step) returns the state's increment, added to the
 *                state by compensated (Kahan) summation (the float build), 0 when it returns
 *                the next state (the double build)
 * and include the matching generated header first. Not a public header. */
#include <math.h>
#include <string.h>

#include "flexarm_controller.h"

/* The context's long long iw must be the generated code's casadi_int, and REAL its casadi_real
 * (a negative array size stops the compilation otherwise). */
typedef char API(check_int_size)[sizeof(casadi_int) == sizeof(long long) ? 1 : -1];
typedef char API(check_real_size)[sizeof(casadi_real) == sizeof(REAL) ? 1 : -1];

/* 0 if a generated function's work (from its *_work function) fits the context's arrays. */
static int API(fits)(int failed, casadi_int n_arg, casadi_int n_res, casadi_int n_iw, casadi_int n_w) {
  return failed || n_arg > FLEXARM_CTRL_SZ_ARG || n_res > FLEXARM_CTRL_SZ_RES || n_iw > FLEXARM_CTRL_SZ_IW ||
         n_w > FLEXARM_CTRL_SZ_W;
}

/* 0 if input i of a generated function has n dense entries. */
static int API(has_size)(const casadi_int* sparsity, casadi_int n) {
  return !(sparsity && sparsity[0] * sparsity[1] == n && sparsity[2] == 1);
}

/* xc(0) from y0 with the context's p; t = 0. */
static int API(start)(CTX* ctx, REAL y0) {
  int i;
  if (!isfinite(y0)) {
    ctx->status = FLEXARM_CTRL_EARG;
    return ctx->status;
  }
  ctx->arg[0] = &y0;
  ctx->arg[1] = ctx->p;
  ctx->res[0] = ctx->xc;
  if (GEN(controller_initial_state)(ctx->arg, ctx->res, (casadi_int*)ctx->iw, ctx->w, 0)) {
    ctx->status = FLEXARM_CTRL_ECALL;
    return ctx->status;
  }
  for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) {
    ctx->xc_lo[i] = 0;
    if (!isfinite(ctx->xc[i])) {
      ctx->status = FLEXARM_CTRL_ENONFINITE;
      return ctx->status;
    }
  }
  ctx->k = 0;
  ctx->status = FLEXARM_CTRL_OK;
  return ctx->status;
}

int API(init)(CTX* ctx, const REAL* p, REAL Ts, REAL y0) {
  casadi_int n_arg, n_res, n_iw, n_w;
  int i, failed;
  if (!ctx) return FLEXARM_CTRL_EARG;
  memset(ctx, 0, sizeof(*ctx));
  ctx->status = FLEXARM_CTRL_EARG;
  if (!p || !(Ts > 0) || !isfinite(Ts)) return ctx->status;
  for (i = 0; i < FLEXARM_N_P; ++i)
    if (isnan(p[i])) return ctx->status;
  ctx->status = FLEXARM_CTRL_EWORK;
  /* (called directly, not through a pointer, so that the call graph bounds the stack) */
  failed = GEN(controller_initial_state_work)(&n_arg, &n_res, &n_iw, &n_w);
  if (API(fits)(failed, n_arg, n_res, n_iw, n_w)) return ctx->status;
  failed = GEN(controller_step_work)(&n_arg, &n_res, &n_iw, &n_w);
  if (API(fits)(failed, n_arg, n_res, n_iw, n_w)) return ctx->status;
  if (API(has_size)(GEN(controller_initial_state_sparsity_in)(0), 1) ||
      API(has_size)(GEN(controller_initial_state_sparsity_in)(1), FLEXARM_N_P) ||
      API(has_size)(GEN(controller_initial_state_sparsity_out)(0), FLEXARM_N_CONTROLLER) ||
      API(has_size)(GEN(controller_step_sparsity_in)(4), FLEXARM_N_CONTROLLER) ||
      API(has_size)(GEN(controller_step_sparsity_in)(5), FLEXARM_N_P) ||
      API(has_size)(GEN(controller_step_sparsity_out)(1), FLEXARM_N_CONTROLLER))
    return ctx->status;
  for (i = 0; i < FLEXARM_N_P; ++i) ctx->p[i] = p[i];
  ctx->Ts = Ts;
  ctx->has_p = 1;
  return API(start)(ctx, y0);
}

int API(reset)(CTX* ctx, REAL y0) {
  if (!ctx) return FLEXARM_CTRL_EARG;
  if (!ctx->has_p) return ctx->status;
  return API(start)(ctx, y0);
}

REAL API(step)(CTX* ctx, REAL y, REAL y_r, REAL y_r_dot) {
  REAL t, v = 0;
  int i, bad = 0;
  if (!ctx || ctx->status != FLEXARM_CTRL_OK) return 0;
  if (!isfinite(y) || !isfinite(y_r) || !isfinite(y_r_dot)) {
    ctx->status = FLEXARM_CTRL_ENONFINITE;
    return 0;
  }
  /* t only feeds the built-in reference, which the controller replaces by its inputs */
  t = (REAL)ctx->k * ctx->Ts;
  ctx->arg[0] = &t;
  ctx->arg[1] = &y;
  ctx->arg[2] = &y_r;
  ctx->arg[3] = &y_r_dot;
  ctx->arg[4] = ctx->xc;
  ctx->arg[5] = ctx->p;
  ctx->arg[6] = &ctx->Ts;
  ctx->res[0] = &v;
  ctx->res[1] = ctx->xc_next;
  /* (arg and res are set on every call: a copied context never uses the original's pointers) */
  if (GEN(controller_step)(ctx->arg, ctx->res, (casadi_int*)ctx->iw, ctx->w, 0)) {
    ctx->status = FLEXARM_CTRL_ECALL;
    return 0;
  }
  for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) bad |= !isfinite(ctx->xc_next[i]);
  if (bad || !isfinite(v)) {
    ctx->status = FLEXARM_CTRL_ENONFINITE;
    return 0;
  }
#if COMPENSATED
  /* xc_next holds the increment: Kahan's sum, xc_lo the part of it the last sums dropped
   * (compiled without -ffast-math and with -ffp-contract=off, so the roundings are kept) */
  for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) {
    REAL y_i = ctx->xc_next[i] - ctx->xc_lo[i];
    REAL s = ctx->xc[i] + y_i;
    ctx->xc_lo[i] = (s - ctx->xc[i]) - y_i;
    ctx->xc[i] = s;
  }
#else
  for (i = 0; i < FLEXARM_N_CONTROLLER; ++i) ctx->xc[i] = ctx->xc_next[i];
#endif
  ctx->k += 1;
  return v;
}

int API(status)(const CTX* ctx) { return ctx ? ctx->status : FLEXARM_CTRL_EARG; }

REAL API(time)(const CTX* ctx) { return ctx ? (REAL)ctx->k * ctx->Ts : 0; }
