/* Hand-written (not regenerated): the sampled controller behind a plain C API.
 *
 * Double build (link flexarm_controller.c and flexarm.c):
 *
 *     #include "flexarm_controller.h"
 *     static flexarm_ctrl ctx;                       (or on the stack, or in your own struct)
 *     if (flexarm_ctrl_init(&ctx, p, Ts) != FLEXARM_CTRL_OK) { ... }
 *     every Ts seconds, at t_k = k Ts:
 *         v = flexarm_ctrl_step(&ctx, y, y_r, y_r_dot);    apply v until the next sample
 *
 * Float build: the same with flexarm_f_ctrl, flexarm_f_ctrl_init, flexarm_f_ctrl_step
 * (link flexarm_f_controller.c and flexarm_f.c); everything is float there.
 *
 * p        FLEXARM_N_P numbers in the order of manifest.json's "p_names" (params_<preset>.txt,
 *          one number a line; the FLEXARM_P_* indices of flexarm_constants.h name them).
 *          The controller reads only the entries listed under flexarm_controller_step and
 *          flexarm_initial_state in manifest.json ("p_dependencies"): its own settings and its
 *          nominal model (nominal.*), never the true plant (arm.*, dead_zone.*).
 * Ts       the sample period [s], > 0 and finite. The controller state is advanced by one RK4
 *          step of length Ts per call with y and the reference held over the step; validate-c
 *          reports the largest Ts at which the designed preset still meets the tracking targets.
 * y        the measured link angle q1 [rad] at t_k; y_r, y_r_dot the reference and its
 *          derivative at t_k [rad, rad/s] (flexarm_reference(t, p) computes the preset's).
 * return   v_k, the armature voltage [V] to hold over [t_k, t_k + Ts) (zero-order hold),
 *          already limited to |v| <= controller.v_max.
 *
 * Timing and memory: no heap, no global or static state (the generated functions keep none
 * either); a context holds p, the controller state xc (the 37 states of X after the plant's 5,
 * manifest.json's "controller_state_names") and work arrays whose sizes are fixed at compile
 * time (FLEXARM_CTRL_SZ_* of flexarm_constants.h; init checks them against the generated
 * *_work functions). Any number of contexts run side by side; one context is not to be used
 * by two threads at once. Cost per step: README, section "C code" (ns, .text, stack).
 *
 * Errors are sticky: once a call fails, status says why, every later step returns 0 V and
 * leaves the state alone until the next init.
 *   FLEXARM_CTRL_EARG       a null pointer, Ts not > 0 and finite, or a NaN in p
 *   FLEXARM_CTRL_EWORK      the generated code's sizes differ from flexarm_constants.h (stale build)
 *   FLEXARM_CTRL_ENONFINITE y, y_r or y_r_dot not finite, or the state or v became non-finite
 *   FLEXARM_CTRL_ECALL      a generated function returned an error
 *
 * Documented input ranges (FLEXARM_RANGE_* of flexarm_constants.h): with p the designed preset's,
 * every entry but the switches FLEXARM_P_FLAGS scaled by a factor in [0.5, 2], |xc_i| <= 10
 * (|zeta| <= 2), |y|, |y_r| <= 6.3 rad, |y_r_dot| <= 10 rad/s and Ts in [1e-5, 1e-3] s, every
 * output of the double build is finite (`make fuzz`, 1e5 cases, seed 1: 0 non-finite in 59931
 * in-range cases). The float build overflows on a few (7 of 30047: FLT_MAX = 3.4e38, which the
 * next zeta passes).
 * Outside the ranges the code still runs without undefined behaviour, but outputs may be inf
 * or NaN (then status becomes FLEXARM_CTRL_ENONFINITE).
 */
#ifndef FLEXARM_CONTROLLER_H
#define FLEXARM_CONTROLLER_H

#include "flexarm_constants.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
  FLEXARM_CTRL_OK = 0,
  FLEXARM_CTRL_EARG = 1,
  FLEXARM_CTRL_EWORK = 2,
  FLEXARM_CTRL_ENONFINITE = 3,
  FLEXARM_CTRL_ECALL = 4
};

/* One context type per real type; casadi_int of the generated code is long long. */
#define FLEXARM_CTRL_STRUCT(real)              \
  struct {                                     \
    real p[FLEXARM_N_P];                       \
    real xc[FLEXARM_N_CONTROLLER];             \
    real xc_next[FLEXARM_N_CONTROLLER];        \
    real Ts;                                   \
    long long k;      /* samples taken */      \
    int status;                                \
    const real* arg[FLEXARM_CTRL_SZ_ARG];      \
    real* res[FLEXARM_CTRL_SZ_RES];            \
    long long iw[FLEXARM_CTRL_SZ_IW];          \
    real w[FLEXARM_CTRL_SZ_W];                 \
  }

typedef FLEXARM_CTRL_STRUCT(double) flexarm_ctrl;
typedef FLEXARM_CTRL_STRUCT(float) flexarm_f_ctrl;

/* Copy p, compute the controller's initial state from p as the Python side does
 * (flexarm_initial_state: xc(0) = X0[FLEXARM_N_PLANT:]) and set t = 0. Returns a status. */
int flexarm_ctrl_init(flexarm_ctrl* ctx, const double* p, double Ts);
/* v_k from the state at t_k and the samples; then advance the state to t_{k+1}. */
double flexarm_ctrl_step(flexarm_ctrl* ctx, double y, double y_r, double y_r_dot);
int flexarm_ctrl_status(const flexarm_ctrl* ctx);
/* t_k = k Ts of the next step. */
double flexarm_ctrl_time(const flexarm_ctrl* ctx);

int flexarm_f_ctrl_init(flexarm_f_ctrl* ctx, const float* p, float Ts);
float flexarm_f_ctrl_step(flexarm_f_ctrl* ctx, float y, float y_r, float y_r_dot);
int flexarm_f_ctrl_status(const flexarm_f_ctrl* ctx);
float flexarm_f_ctrl_time(const flexarm_f_ctrl* ctx);

#ifdef __cplusplus
}
#endif

#endif
