/* Hand-written (shipped in the flexarm_sym package, copied by `flexarm codegen`): the sampled
 * controller behind a plain C API.
 *
 * Double build (link flexarm_controller.c and flexarm.c):
 *
 *     #include "flexarm_controller.h"
 *     static flexarm_ctrl ctx;                       (or on the stack, or in your own struct)
 *     y0 = the first measurement of the link angle, at t = 0
 *     if (flexarm_ctrl_init(&ctx, p, Ts, y0) != FLEXARM_CTRL_OK) { ... }
 *     every Ts seconds, at t_k = k Ts (the first step at t_0 = 0, with y = y0):
 *         v = flexarm_ctrl_step(&ctx, y, y_r, y_r_dot);    apply v until the next sample
 *
 * Float build: the same with flexarm_f_ctrl, flexarm_f_ctrl_init, flexarm_f_ctrl_step
 * (link flexarm_f_controller.c and flexarm_f.c); everything is float there.
 *
 * p        FLEXARM_N_P numbers in the order of manifest.json's "p_names" (params_<name>.txt,
 *          one number a line, or the static const arrays of flexarm_params.h; the FLEXARM_P_*
 *          indices of flexarm_constants.h name them). The controller reads only the entries
 *          listed under flexarm_controller_step and flexarm_controller_initial_state in
 *          manifest.json ("p_dependencies"): its own settings, its nominal model (nominal.*),
 *          its belief initial.xhat and the reference's planned start (reference.*), never the
 *          true plant (arm.*, dead_zone.*), the sensor (sensor.*) or the true start initial.x.
 * Ts       the sample period [s], > 0 and finite. Per call, v_k is computed from the state and
 *          the samples at t_k, and the state is advanced by one RK4 step of length Ts with y,
 *          the reference and v_k held over the step (model/sampled.py's controller_step, the
 *          Function the Python simulation runs with controller.sample_period = Ts).
 * y0       the measured link angle at t = 0 [rad]: the controller's start xc(0) is computed from
 *          it (flexarm_controller_initial_state: Lemma 2's start from y(0), initial.xhat and the
 *          nominal model), as a deployed controller must, knowing nothing else of the arm.
 * y        the measured link angle [rad] at t_k; y_r, y_r_dot the reference and its
 *          derivative at t_k [rad, rad/s] (flexarm_reference(t, p) computes the preset's).
 * return   v_k, the armature voltage [V] to hold over [t_k, t_k + Ts) (zero-order hold),
 *          already limited to |v| <= controller.v_max.
 *
 * Timing and memory: no heap, no global or static state (the generated functions keep none
 * either); a context holds p, the controller state xc (the 49 states of X after the plant's 5,
 * manifest.json's "controller_state_names") and work arrays whose sizes are fixed at compile
 * time (FLEXARM_CTRL_SZ_* of flexarm_constants.h; init checks them against the generated
 * *_work functions). Any number of contexts run side by side; one context is not to be used
 * by two threads at once. Cost per step: `flexarm c-cost` (cost.json: ns, .text, stack).
 *
 * The float build adds each step's state increment to xc compensated (Kahan: xc_lo holds what
 * the float sum dropped), since a float state plus an increment ~1e-4 of it keeps only the
 * increment's top bits, and the controller's high-gain loop amplifies those roundings.
 *
 * Status: a context that was never initialised (all zero bytes, e.g. static) reads
 * FLEXARM_CTRL_UNINIT, and its step returns 0 V. Errors are sticky: once a call fails, status
 * says why, every later step returns 0 V and leaves the state alone until the next init (or
 * flexarm_ctrl_reset, which starts the controller again from a new measurement with the
 * context's p and Ts: the way back after an overflow).
 *   FLEXARM_CTRL_UNINIT     never initialised (the zero state)
 *   FLEXARM_CTRL_EARG       a null pointer, Ts not > 0 and finite, a NaN in p, y0 not finite
 *   FLEXARM_CTRL_EWORK      the generated code's sizes differ from flexarm_constants.h (stale build)
 *   FLEXARM_CTRL_ENONFINITE y, y_r or y_r_dot not finite, or the state or v became non-finite
 *   FLEXARM_CTRL_ECALL      a generated function returned an error
 *
 * Documented input ranges (FLEXARM_RANGE_* of flexarm_constants.h): with p the designed preset's,
 * every entry but the switches FLEXARM_P_FLAGS scaled by a factor in [0.5, 2], |xc_i| <= 10
 * (|zeta| <= 2), |y|, |y_r| <= 6.3 rad, |y_r_dot| <= 10 rad/s and Ts in [1e-5, 1e-3] s, every
 * output of both builds is finite (`make fuzz`, 1e5 cases, seed 1: 0 non-finite in 30110
 * in-range controller cases in either build and 0 in 30007 RK4 cases, with the designed and
 * with the robust preset's p; the test suite runs it under ASan and UBSan and requires 0).
 * Outside the ranges the code still runs without undefined behaviour, but outputs may be inf
 * or NaN (then status becomes FLEXARM_CTRL_ENONFINITE: 0 V until flexarm_ctrl_reset or init).
 */
#ifndef FLEXARM_CONTROLLER_H
#define FLEXARM_CONTROLLER_H

#include "flexarm_constants.h"

#ifdef __cplusplus
extern "C" {
#endif

enum {
  FLEXARM_CTRL_UNINIT = 0, /* the zero state: a context that was never initialised */
  FLEXARM_CTRL_OK = 1,
  FLEXARM_CTRL_EARG = 2,
  FLEXARM_CTRL_EWORK = 3,
  FLEXARM_CTRL_ENONFINITE = 4,
  FLEXARM_CTRL_ECALL = 5
};

/* One context type per real type; casadi_int of the generated code is long long. */
#define FLEXARM_CTRL_STRUCT(real)                                                 \
  struct {                                                                        \
    real p[FLEXARM_N_P];                                                          \
    real xc[FLEXARM_N_CONTROLLER];                                                \
    real xc_lo[FLEXARM_N_CONTROLLER]; /* float: the compensation; double: 0 */    \
    real xc_next[FLEXARM_N_CONTROLLER];                                           \
    real Ts;                                                                      \
    long long k;      /* samples taken */                                         \
    int status;                                                                   \
    int has_p;        /* p and Ts were accepted by an init (reset may use them) */ \
    const real* arg[FLEXARM_CTRL_SZ_ARG];                                         \
    real* res[FLEXARM_CTRL_SZ_RES];                                               \
    long long iw[FLEXARM_CTRL_SZ_IW];                                             \
    real w[FLEXARM_CTRL_SZ_W];                                                    \
  }

typedef FLEXARM_CTRL_STRUCT(double) flexarm_ctrl;
typedef FLEXARM_CTRL_STRUCT(float) flexarm_f_ctrl;

/* Copy p and Ts, compute the controller's initial state from the measured y0
 * (flexarm_controller_initial_state) and set t = 0. Returns the status. */
int flexarm_ctrl_init(flexarm_ctrl* ctx, const double* p, double Ts, double y0);
/* Start again from a new measurement y0 at t = 0 with the context's p and Ts (after an error,
 * e.g. an overflow): init without the copy. Returns the status (FLEXARM_CTRL_UNINIT if the
 * context never had a successful init, so there is no p to keep). */
int flexarm_ctrl_reset(flexarm_ctrl* ctx, double y0);
/* v_k from the state at t_k and the samples; then advance the state to t_{k+1}. */
double flexarm_ctrl_step(flexarm_ctrl* ctx, double y, double y_r, double y_r_dot);
int flexarm_ctrl_status(const flexarm_ctrl* ctx);
/* t_k = k Ts of the next step. */
double flexarm_ctrl_time(const flexarm_ctrl* ctx);

int flexarm_f_ctrl_init(flexarm_f_ctrl* ctx, const float* p, float Ts, float y0);
int flexarm_f_ctrl_reset(flexarm_f_ctrl* ctx, float y0);
float flexarm_f_ctrl_step(flexarm_f_ctrl* ctx, float y, float y_r, float y_r_dot);
int flexarm_f_ctrl_status(const flexarm_f_ctrl* ctx);
float flexarm_f_ctrl_time(const flexarm_f_ctrl* ctx);

#ifdef __cplusplus
}
#endif

#endif
