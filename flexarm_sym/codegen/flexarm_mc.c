/* Hand-written (shipped in the flexarm_sym package): the C fast path of `flexarm montecarlo
 * --backend c`, a batch of samples on POSIX threads. flexarm_sym.simulation.c_backend appends
 * this file to CasADi's code for the study's Functions, in which every entry of p is folded but
 * q, the entries a study draws (the arm, the dead zone, the actuator's sign, x(0)):
 *
 *   continuous loop (controller.sample_period = 0), FLEXARM_MC_SAMPLED undefined:
 *     flexarm_mc_rhs(t, X[54], q) -> (dX, v_cmd)   the closed loop, and its v_cmd
 *     flexarm_mc_ref(t, q) -> y_r                  the reference
 *     flexarm_mc_vc(t, X[54], q, y_bias) -> [v, v_cmd]
 *   (flexarm_mc_out's expressions: e = x1 - y_r is formed here, at the grid times t >= settle,
 *   the only ones whose e the metrics take), integrated by the adaptive Dormand-Prince 5(4) of
 *   flexarm_dp54_core.h (the one flexarm_dp54.c uses too; or the core flexarm_rk_core.h picks),
 *   the signals and the limits taken on the dt_out grid by the dense output, and the limits also
 *   at every accepted step's end (v_cmd there from the step's last evaluation, f(t + h, yn));
 *
 *   sampled loop (FLEXARM_MC_SAMPLED defined):
 *     flexarm_mc_period(X[54], t_k, noise_k, q) -> (X_next, y_k, v_k)   one sample period
 *     flexarm_mc_out(t, X[54], q, y_bias) -> [e, v, v_cmd]
 *   marched over the K samples as flexarm_sym.simulation.sampled.march does, the limits at every
 *   sample (y_bias at sample k: y_k - x1(t_k), what the sensor added, as SampledMeasurement).
 *
 *   int flexarm_mc_run(const flexarm_mc_config* cfg, long n, const double* Q, const double* X0,
 *                      const double* noise, int n_threads, double* out)
 *
 * Q: n x nq, X0: n x 54, noise: n x K (sampled; NULL otherwise), out: n x FLEXARM_MC_N_OUT (the
 * FLEXARM_MC_* slots below). Samples are taken by the threads one at a time from a shared counter,
 * so the rows do not depend on n_threads. Returns 0, or 1 if a thread could not be started or
 * memory not allocated (then no row is valid). */
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MC_NX 54 /* even: violation sums two at a time */

typedef struct {
  double t_final, dt_out, rtol, atol, h_max, settle, ts, timeout_s;
  double lim[4]; /* simulation.voltage_limit, current_limit, zeta_limit, state_limit */
  double y_bias; /* sensor.y_bias of the continuous loop */
  long max_steps, nq, k_samples, every; /* every: dt_out / ts samples per output interval */
  long i_x5, i_zeta;
} flexarm_mc_config;

enum { MC_OK = 0, MC_DIVERGED = 1, MC_FAILED = 2, MC_TIMEOUT = 3 };
enum { R_NONE = 0, R_NONFINITE, R_ZETA, R_VOLTAGE, R_CURRENT, R_STATE, R_SIGNAL, R_STEP, R_BUDGET, R_RHS, R_INITIAL };
enum {
  FLEXARM_MC_STATUS,
  FLEXARM_MC_REASON,
  FLEXARM_MC_REASON_INDEX,
  FLEXARM_MC_REASON_VALUE,
  FLEXARM_MC_T_END,
  FLEXARM_MC_T_STOP,
  FLEXARM_MC_RMS,
  FLEXARM_MC_MAX_E,
  FLEXARM_MC_MAX_V,
  FLEXARM_MC_MAX_X5,
  FLEXARM_MC_ZETA_FINAL,
  FLEXARM_MC_N_GRID,
  FLEXARM_MC_N_LATE,
  FLEXARM_MC_N_RHS,
  FLEXARM_MC_N_STEPS,
  FLEXARM_MC_N_REJECT,
  FLEXARM_MC_WALL_S,
  FLEXARM_MC_CPU_S,
  FLEXARM_MC_MAX_V_LATE,
  FLEXARM_MC_TV_V_LATE,
  FLEXARM_MC_MAX_V_EARLY,
  FLEXARM_MC_N_OUT
};

long flexarm_mc_n_out(void) { return FLEXARM_MC_N_OUT; }
long flexarm_mc_sizeof_config(void) { return (long)sizeof(flexarm_mc_config); }

typedef struct {
  const flexarm_mc_config* cfg;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  const double* q;
  long n_rhs;
  double* y_grid; /* when set: x1 at each grid time the run reaches (the bench's accuracy check) */
  int y_only;     /* the bench's task alone: x1 on the grid, no signals nor metrics there (see trajectory) */
  /* the continuous loop's last evaluation of flexarm_mc_rhs: at (t_last, x_last), its v_cmd */
  const double* x_last;
  double t_last, v_cmd_last;
} mc_eval;

#ifdef FLEXARM_MC_SAMPLED
/* flexarm_mc_out at (t, X) with the sensor's y_bias: [e, v, v_cmd] into o */
static int out_fn(mc_eval* ev, double t, const double* X, double y_bias, double* o) {
  ev->arg[0] = &t;
  ev->arg[1] = X;
  ev->arg[2] = ev->q;
  ev->arg[3] = &y_bias;
  ev->res[0] = o;
  return flexarm_mc_out(ev->arg, ev->res, ev->iw, ev->w, 0);
}
#endif

/* The metrics of the samples on the grid within the limits (what montecarlo._metrics takes):
 * beside RMS and max |e| over t >= settle, summary.steady_effort's max |v| and total variation
 * sum |v_{k+1} - v_k| of v over the grid times t >= settle (v_late_last: the last such v), and
 * summary.startup_peak_v's max |v| over those before it. */
typedef struct {
  double sum_e2, max_e, max_v, max_x5, zeta_last, max_v_late, tv_v_late, v_late_last, max_v_early;
  long n_grid, n_late;
} mc_acc;

static void acc_add(mc_acc* a, const flexarm_mc_config* cfg, double t, const double* X, const double* o) {
  a->n_grid += 1;
  if (t >= cfg->settle) {
    a->sum_e2 += o[0] * o[0];
    a->max_e = fmax(a->max_e, fabs(o[0]));
    a->max_v_late = fmax(a->max_v_late, fabs(o[1]));
    if (a->n_late > 0) a->tv_v_late += fabs(o[1] - a->v_late_last);
    a->v_late_last = o[1];
    a->n_late += 1;
  } else {
    a->max_v_early = fmax(a->max_v_early, fabs(o[1]));
  }
  a->max_v = fmax(a->max_v, fabs(o[1]));
  a->max_x5 = fmax(a->max_x5, fabs(X[cfg->i_x5]));
  a->zeta_last = X[cfg->i_zeta];
}

/* The limits on the states they name and on v_cmd = o[2] (zeta, the voltage, the current), the
 * first X is out of in the order of simulation._Limits (0: none), *value by how much. */
static int named_violation(const flexarm_mc_config* cfg, const double* X, const double* o, double* value) {
  if (fabs(X[cfg->i_zeta]) > cfg->lim[2]) {
    *value = fabs(X[cfg->i_zeta]);
    return R_ZETA;
  }
  if (!isfinite(o[2]) || fabs(o[2]) > cfg->lim[0]) {
    *value = isfinite(o[2]) ? fabs(o[2]) : INFINITY;
    return R_VOLTAGE;
  }
  if (fabs(X[cfg->i_x5]) > cfg->lim[1]) {
    *value = fabs(X[cfg->i_x5]);
    return R_CURRENT;
  }
  return 0;
}

/* The first limit X (and v_cmd = o[2]) is out of, in the order of simulation._Limits (0: none);
 * *index and *value say which state and by how much. */
static int violation(const flexarm_mc_config* cfg, const double* X, const double* o, long* index, double* value) {
  int i, imax = 0, why;
  double m = 0, sum[2] = {0, 0};
  /* first a quick pass: if sum |X_i| is finite and within the state limit, so is every state */
  for (i = 0; i < MC_NX; i += 2) {
    sum[0] += fabs(X[i]);
    sum[1] += fabs(X[i + 1]);
  }
  m = (sum[0] + sum[1]) * (1 + 1e-12);
  if (m <= cfg->lim[3] && m <= DBL_MAX) return named_violation(cfg, X, o, value);
  m = 0;
  for (i = 0; i < MC_NX; ++i)
    if (!isfinite(X[i])) {
      *index = i;
      *value = X[i];
      return R_NONFINITE;
    }
  for (i = 0; i < MC_NX; ++i)
    if (fabs(X[i]) > m) {
      m = fabs(X[i]);
      imax = i;
    }
  if ((why = named_violation(cfg, X, o, value))) return why;
  if (m > cfg->lim[3]) {
    *index = imax;
    *value = m;
    return R_STATE;
  }
  return 0;
}

static double clock_s(clockid_t which) {
  struct timespec ts;
  clock_gettime(which, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now_s(void) { return clock_s(CLOCK_MONOTONIC); }

static void finish(double* out, const mc_acc* a, int status, int reason, long index, double value, double t_end,
                   double t_stop) {
  out[FLEXARM_MC_STATUS] = status;
  out[FLEXARM_MC_REASON] = reason;
  out[FLEXARM_MC_REASON_INDEX] = (double)index;
  out[FLEXARM_MC_REASON_VALUE] = value;
  out[FLEXARM_MC_T_END] = t_end;
  out[FLEXARM_MC_T_STOP] = t_stop;
  out[FLEXARM_MC_RMS] = a->n_late ? sqrt(a->sum_e2 / (double)a->n_late) : NAN;
  out[FLEXARM_MC_MAX_E] = a->n_late ? a->max_e : NAN;
  out[FLEXARM_MC_MAX_V] = a->n_grid ? a->max_v : NAN;
  out[FLEXARM_MC_MAX_X5] = a->n_grid ? a->max_x5 : NAN;
  out[FLEXARM_MC_ZETA_FINAL] = a->n_grid ? a->zeta_last : NAN;
  out[FLEXARM_MC_N_GRID] = (double)a->n_grid;
  out[FLEXARM_MC_N_LATE] = (double)a->n_late;
  out[FLEXARM_MC_MAX_V_LATE] = a->n_late ? a->max_v_late : NAN; /* tune's and montecarlo's steady max |v| */
  out[FLEXARM_MC_TV_V_LATE] = a->n_late > 1 ? a->tv_v_late : NAN;
  out[FLEXARM_MC_MAX_V_EARLY] = a->n_grid > a->n_late ? a->max_v_early : NAN;
}

#ifndef FLEXARM_MC_SAMPLED
/* ------------------------------------------------------------------ the continuous loop */
#define N MC_NX
#define RK_N MC_NX
#include "flexarm_rk_core.h" /* pasted here, with the three cores, by flexarm_sym.simulation.c_backend (from codegen/c/) */

/* The states flexarm_mc_out reads (c_backend defines the list; all of them if it does not) */
#ifndef FLEXARM_MC_OUT_READS
#define FLEXARM_MC_OUT_READS 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, \
  27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53
#endif
static const int mc_out_reads[] = {FLEXARM_MC_OUT_READS};

typedef struct {
  double y[N], yn[N], ys[N], k[RK_NK][N], xd[N], o[3];
  int sel[N], n_sel; /* the states the grid times need when the others are known within the limits */
  rk_packed pk;      /* their history in the step (rk_dense_pack) */
} mc_dp_work;

/* wk->sel: the states flexarm_mc_out reads (not for y_only), x1 (the bench's y_grid), x5 and zeta */
static void select_states(mc_dp_work* wk, const flexarm_mc_config* cfg, int y_only) {
  char in[N];
  size_t j;
  int i;
  memset(in, 0, sizeof in);
  for (j = 0; j < sizeof mc_out_reads / sizeof mc_out_reads[0] && !y_only; ++j) in[mc_out_reads[j]] = 1;
  in[0] = in[cfg->i_x5] = in[cfg->i_zeta] = 1;
  wk->n_sel = 0;
  for (i = 0; i < N; ++i)
    if (in[i]) wk->sel[wk->n_sel++] = i;
}

static int rhs(void* ctx, double t, const double* x, double* dx) {
  mc_eval* ev = (mc_eval*)ctx;
  ev->arg[0] = &t;
  ev->arg[1] = x;
  ev->arg[2] = ev->q;
  ev->res[0] = dx;
  ev->res[1] = &ev->v_cmd_last;
  ev->n_rhs += 1;
  ev->x_last = x;
  ev->t_last = t;
  return flexarm_mc_rhs(ev->arg, ev->res, ev->iw, ev->w, 0);
}

/* The signals at time s in the state x into o: o[0] = e = x1 - y_r where the metrics take it
 * (s >= settle; NaN before), o[1] = v, o[2] = v_cmd (flexarm_mc_out's, the same expressions). */
static int signals_at(mc_eval* ev, double s, const double* x, double* o) {
  double y_r;
  ev->arg[0] = &s;
  ev->arg[1] = x;
  ev->arg[2] = ev->q;
  ev->arg[3] = &ev->cfg->y_bias;
  ev->res[0] = o + 1;
  if (flexarm_mc_vc(ev->arg, ev->res, ev->iw, ev->w, 0)) return 1;
  if (!(s >= ev->cfg->settle)) {
    o[0] = NAN;
    return 0;
  }
  ev->arg[0] = &s;
  ev->arg[1] = ev->q;
  ev->res[0] = &y_r;
  if (flexarm_mc_ref(ev->arg, ev->res, ev->iw, ev->w, 0)) return 1;
  o[0] = x[0] - y_r;
  return 0;
}

/* The limits at time s in the state x (into wk->o), 0 if within. At a step's end (x = yn, s its
 * time) the step's last evaluation was f(s, x) (every core's accepted step ends with it, and
 * nothing writes yn after it), whose v_cmd is the one the limits need (then wk->o[0], o[1] are
 * not set); elsewhere the signals are evaluated. */
static int check_state(mc_eval* ev, mc_dp_work* wk, double s, const double* x, long* index, double* value) {
  if (x == ev->x_last && s == ev->t_last)
    wk->o[2] = ev->v_cmd_last;
  else if (signals_at(ev, s, x, wk->o))
    return R_RHS;
  return violation(ev->cfg, x, wk->o, index, value);
}

/* The limits at time s in [t, t + h] of the accepted step (the dense output into wk->xd; after
 * rk_prepare_dense on that step), 0 if within. known: rk_dense_bound said every state of the
 * step's dense output is finite and within the state limit, so only wk->sel is interpolated (the
 * others in wk->xd are stale) and the limits they decide are not checked (the same answer).
 * Never inlined nor cloned (gcc would clone it for the pairs, whose known is always 0):
 * benchmarks/rk_pairs_instructions.py counts the grid's work by this function's name. */
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((noinline, noclone))
#elif defined(__GNUC__)
__attribute__((noinline))
#endif
static int check_at(mc_eval* ev, mc_dp_work* wk, double t, double h, double s, int known, long* index,
                    double* value) {
  double th = h > 0 ? (s - t) / h : 1.0;
  if (!known) {
    rk_dense(wk->y, wk->yn, wk->k, h, th, wk->xd);
    return check_state(ev, wk, s, wk->xd, index, value);
  }
  rk_dense_some(wk->y, wk->yn, wk->k, h, th, wk->xd, wk->sel, wk->n_sel, wk->pk);
  if (ev->y_only)
    wk->o[2] = 0; /* v_cmd's limit is checked at the steps' ends only (no signals on the grid) */
  else if (signals_at(ev, s, wk->xd, wk->o))
    return R_RHS;
  return named_violation(ev->cfg, wk->xd, wk->o, value);
}

static void run_continuous(mc_eval* ev, mc_dp_work* wk, const double* X0, double* out) {
  const flexarm_mc_config* cfg = ev->cfg;
  double *y = wk->y, *yn = wk->yn, t = 0, h = 1e-5, err, facold = 1e-4, hnew;
  double t_final = cfg->t_final, dt = cfg->dt_out, start = now_s(), value = 0;
  long k_out = 1, n_grid_total = (long)floor(t_final / dt + 1e-9), steps = 0, rejects = 0, index = 0, n_total;
  int last = 0, reject = 0, why;
  mc_acc a = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  n_total = n_grid_total + (t_final - (double)n_grid_total * dt > 1e-9 * dt);
  ev->n_rhs = 0;
  ev->x_last = 0;
  select_states(wk, cfg, ev->y_only);
  memcpy(y, X0, sizeof(double) * N);
  if (signals_at(ev, 0, y, wk->o)) {
    finish(out, &a, MC_FAILED, R_RHS, 0, 0, 0, 0);
    return;
  }
  if ((why = violation(cfg, y, wk->o, &index, &value))) {
    acc_add(&a, cfg, 0, y, wk->o);
    finish(out, &a, MC_DIVERGED, R_INITIAL * 100 + why, index, value, 0, 0);
    return;
  }
  acc_add(&a, cfg, 0, y, wk->o);
  if (ev->y_grid) ev->y_grid[0] = y[0];
  if (rhs(ev, t, y, wk->k[0])) goto rhs_failed;
  rk_begin(wk->k);
  while (!last) {
    last = rk_clip(t, t_final, &h);
    if (rk_attempt(rhs, ev, t, h, y, wk->k, wk->ys, yn, cfg->rtol, cfg->atol, &err)) goto rhs_failed;
    steps += 1;
    if (!isfinite(err)) {
      /* a non-finite stage: the loop is leaving its limits inside this step, or the numerics failed */
      reject = 1;
      last = 0;
      rejects += 1;
      h = h / 10;
    } else if (hnew = rk_next_h(err, h, cfg->h_max, &facold, &reject, wk->k), !reject) {
      double t_new = last ? t_final : t + h, good = t, bad = -1, end_value = 0;
      double t_first = k_out == n_total ? t_final : (double)k_out * dt; /* the step's first grid time, if any */
      long end_index = 0;
      int found = 0, end_why, known = 0;
      /* the step's end (its own yn): a spike between two grid times, reported after the grid's */
      end_why = check_state(ev, wk, t_new, yn, &end_index, &end_value);
      /* the dense output's coefficients, for a step with a grid time in it or a stop to locate */
      if (((k_out <= n_total && t_first <= t_new + 1e-12) || end_why) &&
          rk_prepare_dense(rhs, ev, t, h, y, yn, wk->k, wk->ys))
        goto rhs_failed;
      /* the states not selected need not be interpolated at the grid times if they stay within */
      if (k_out <= n_total && t_first <= t_new + 1e-12) {
        double b = rk_dense_bound(yn, wk->k, h);
        known = b <= cfg->lim[3] && b <= DBL_MAX;
        if (known) rk_dense_pack(yn, wk->k, wk->sel, wk->n_sel, wk->pk);
      }
      /* the grid times in (t, t_new]: the signals and the limits there */
      while (k_out <= n_total) {
        /* simulate's grid: k dt_out, its last time t_final itself (and t_final after it if off it) */
        double tk = k_out == n_total ? t_final : (double)k_out * dt;
        if (tk > t_new + 1e-12) break;
        if ((why = check_at(ev, wk, t, h, tk, known, &index, &value))) {
          bad = tk;
          found = why;
          break;
        }
        if (!ev->y_only) acc_add(&a, cfg, tk, wk->xd, wk->o);
        if (ev->y_grid) ev->y_grid[k_out] = wk->xd[0];
        good = tk;
        k_out += 1;
      }
      if (!found && (found = end_why)) {
        bad = t_new;
        index = end_index;
        value = end_value;
      }
      if (found) {
        /* bisection on the dense output to dt_out / 1000, as simulate's refinement */
        long idx2 = 0; /* set by violation for a state's limit only (0 for the named ones) */
        double val2;
        int w2;
        if (found == R_RHS) goto rhs_failed;
        while (bad - good > dt / 1000) {
          double mid = 0.5 * (good + bad);
          if ((w2 = check_at(ev, wk, t, h, mid, 0, &idx2, &val2))) {
            bad = mid;
            found = w2;
            index = idx2;
            value = val2;
          } else {
            good = mid;
          }
        }
        finish(out, &a, MC_DIVERGED, found == R_RHS ? R_SIGNAL : found, index, value, good, bad);
        goto done;
      }
      memcpy(y, yn, sizeof(double) * N);
      memcpy(wk->k[0], wk->k[RK_FSAL], sizeof(double) * N);
      t = t_new;
      h = hnew;
    } else {
      last = 0;
      rejects += 1;
      h = hnew;
    }
    if (h < 1e-14) {
      finish(out, &a, MC_FAILED, R_STEP, 0, h, t, t);
      goto done;
    }
    if (steps >= cfg->max_steps) {
      finish(out, &a, MC_FAILED, R_BUDGET, 0, (double)steps, t, t);
      goto done;
    }
    if ((steps & 255) == 0 && now_s() - start > cfg->timeout_s) {
      finish(out, &a, MC_TIMEOUT, 0, 0, now_s() - start, t, t);
      goto done;
    }
  }
  finish(out, &a, MC_OK, 0, 0, 0, t_final, t_final);
  goto done;
rhs_failed:
  finish(out, &a, MC_FAILED, R_RHS, 0, 0, t, t);
done:
  out[FLEXARM_MC_N_RHS] = (double)ev->n_rhs;
  out[FLEXARM_MC_N_STEPS] = (double)steps;
  out[FLEXARM_MC_N_REJECT] = (double)rejects;
}
#undef N

#else
/* ------------------------------------------------------------------ the sampled loop */
typedef struct {
  double x[MC_NX], xn[MC_NX], o[3];
} mc_dp_work;

static int period(mc_eval* ev, const double* X, double t, double noise, double* Xn, double* y, double* v) {
  ev->arg[0] = X;
  ev->arg[1] = &t;
  ev->arg[2] = &noise;
  ev->arg[3] = ev->q;
  ev->res[0] = Xn;
  ev->res[1] = y;
  ev->res[2] = v;
  ev->n_rhs += 1;
  return flexarm_mc_period(ev->arg, ev->res, ev->iw, ev->w, 0);
}

static void run_sampled(mc_eval* ev, mc_dp_work* wk, const double* X0, const double* noise, double* out) {
  const flexarm_mc_config* cfg = ev->cfg;
  long k, K = cfg->k_samples, index = 0;
  double y = NAN, y_prev = NAN, v, bias, value = 0, start = now_s(), tk = 0;
  double *x = wk->x, *xn = wk->xn, *sw;
  int why = 0;
  mc_acc a = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  ev->n_rhs = 0;
  memcpy(x, X0, sizeof(double) * MC_NX);
  for (k = 0; k <= K; ++k) {
    int on_grid = k % cfg->every == 0, finite;
    tk = (double)k * cfg->ts;
    if (k < K) {
      if (period(ev, x, tk, noise[k], xn, &y, &v)) {
        finish(out, &a, MC_FAILED, R_RHS, 0, 0, tk, tk);
        break;
      }
      bias = y - x[0];
      y_prev = y;
    } else {
      bias = (K > 0 ? y_prev : x[0]) - x[0]; /* no sample at t_K: the last one holds */
    }
    if (out_fn(ev, tk, x, bias, wk->o)) {
      finish(out, &a, MC_FAILED, R_RHS, 0, 0, tk, tk);
      break;
    }
    why = violation(cfg, x, wk->o, &index, &value);
    finite = isfinite(wk->o[0]) && isfinite(wk->o[1]);
    if (!why && !finite) why = R_SIGNAL;
    if (on_grid && finite) acc_add(&a, cfg, tk, x, wk->o);
    if (why) {
      /* the run keeps the sample out of its limits (simulate's sampled march), not past it */
      /* its signals not finite: the run ends at the sample kept before it (every dt_out / Ts-th) */
      long prev = on_grid ? k - cfg->every : (k / cfg->every) * cfg->every;
      finish(out, &a, MC_DIVERGED, why, index, value, finite ? tk : (double)(prev > 0 ? prev : 0) * cfg->ts, tk);
      break;
    }
    if (k == K) finish(out, &a, MC_OK, 0, 0, 0, tk, tk);
    if ((k & 1023) == 1023 && now_s() - start > cfg->timeout_s) {
      finish(out, &a, MC_TIMEOUT, 0, 0, now_s() - start, tk, tk);
      break;
    }
    sw = x;
    x = xn;
    xn = sw;
  }
  out[FLEXARM_MC_N_RHS] = (double)ev->n_rhs;
  out[FLEXARM_MC_N_STEPS] = (double)(k < K ? k : K);
  out[FLEXARM_MC_N_REJECT] = 0;
}
#endif

/* ------------------------------------------------------------------ the threads */
typedef struct {
  const flexarm_mc_config* cfg;
  long n, *next;
  const double *Q, *X0, *noise;
  double* out;
  int failed;
} mc_job;

/* The work arrays of the Functions (the largest of each); 1 if out of memory. */
static int eval_alloc(mc_eval* ev, const flexarm_mc_config* cfg) {
  casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0, a2, r2, i2, w2;
#ifndef FLEXARM_MC_SAMPLED
  int (*const sizes[])(casadi_int*, casadi_int*, casadi_int*, casadi_int*) = {flexarm_mc_ref_work, flexarm_mc_vc_work,
                                                                             flexarm_mc_out_work};
  flexarm_mc_rhs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
#else
  int (*const sizes[])(casadi_int*, casadi_int*, casadi_int*, casadi_int*) = {flexarm_mc_out_work};
  flexarm_mc_period_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
#endif
  size_t f;
  for (f = 0; f < sizeof sizes / sizeof sizes[0]; ++f) {
    sizes[f](&a2, &r2, &i2, &w2);
    sz_arg = sz_arg > a2 ? sz_arg : a2;
    sz_res = sz_res > r2 ? sz_res : r2;
    sz_iw = sz_iw > i2 ? sz_iw : i2;
    sz_w = sz_w > w2 ? sz_w : w2;
  }
  ev->cfg = cfg;
  ev->y_grid = 0;
  ev->y_only = 0;
  ev->n_rhs = 0;
  ev->arg = malloc(sizeof(casadi_real*) * (size_t)(sz_arg + 1));
  ev->res = malloc(sizeof(casadi_real*) * (size_t)(sz_res + 1));
  ev->iw = malloc(sizeof(casadi_int) * (size_t)(sz_iw + 1));
  ev->w = malloc(sizeof(casadi_real) * (size_t)(sz_w + 1));
  return !ev->arg || !ev->res || !ev->iw || !ev->w;
}

static void eval_free(mc_eval* ev) {
  free(ev->arg);
  free(ev->res);
  free(ev->iw);
  free(ev->w);
}

static void* worker(void* arg) {
  mc_job* job = (mc_job*)arg;
  mc_eval ev;
  mc_dp_work* wk = malloc(sizeof(mc_dp_work));
  long i;
  if (eval_alloc(&ev, job->cfg) || !wk) {
    job->failed = 1;
  } else {
    while ((i = __atomic_fetch_add(job->next, 1, __ATOMIC_RELAXED)) < job->n) {
      double wall = now_s(), cpu = clock_s(CLOCK_THREAD_CPUTIME_ID), *o = job->out + i * FLEXARM_MC_N_OUT;
      ev.q = job->Q + i * job->cfg->nq;
#ifndef FLEXARM_MC_SAMPLED
      run_continuous(&ev, wk, job->X0 + i * MC_NX, o);
#else
      run_sampled(&ev, wk, job->X0 + i * MC_NX, job->noise + i * job->cfg->k_samples, o);
#endif
      o[FLEXARM_MC_WALL_S] = now_s() - wall;
      o[FLEXARM_MC_CPU_S] = clock_s(CLOCK_THREAD_CPUTIME_ID) - cpu;
    }
  }
  free(wk);
  eval_free(&ev);
  return 0;
}

int flexarm_mc_run(const flexarm_mc_config* cfg, long n, const double* Q, const double* X0, const double* noise,
                   int n_threads, double* out) {
  pthread_t th[256];
  mc_job jobs[256];
  long next = 0;
  int j, started = 0, failed = 0;
  if (n_threads < 1) n_threads = 1;
  if (n_threads > 256) n_threads = 256;
  for (j = 0; j < n_threads; ++j) {
    jobs[j].cfg = cfg;
    jobs[j].n = n;
    jobs[j].next = &next;
    jobs[j].Q = Q;
    jobs[j].X0 = X0;
    jobs[j].noise = noise;
    jobs[j].out = out;
    jobs[j].failed = 0;
  }
  for (j = 1; j < n_threads; ++j) {
    if (pthread_create(&th[j], 0, worker, &jobs[j])) break;
    started = j;
  }
  worker(&jobs[0]); /* the calling thread works too */
  for (j = 1; j <= started; ++j) pthread_join(th[j], 0);
  for (j = 0; j <= started; ++j) failed |= jobs[j].failed;
  return failed;
}

#ifndef FLEXARM_MC_SAMPLED
/* One continuous run in the calling thread with x1 on the grid (n_total + 1 values, NaN past a
 * stop) into y_grid: the bench's contender. metrics = 1: the Monte Carlo's run (the signals, the
 * limits and the metrics at every grid time as well); 0: x1 on the grid alone, what every other
 * contender computes, with the limits on the states at the grid times and v_cmd's at the steps'
 * ends (the metrics' slots of out are then not set). Returns 0, 1 out of memory. */
int flexarm_mc_trajectory(const flexarm_mc_config* cfg, const double* q, const double* X0, double* y_grid,
                          int metrics, double* out) {
  mc_eval ev;
  mc_dp_work* wk = malloc(sizeof(mc_dp_work));
  int failed = eval_alloc(&ev, cfg) || !wk;
  if (!failed) {
    ev.q = q;
    ev.y_grid = y_grid;
    ev.y_only = !metrics;
    run_continuous(&ev, wk, X0, out);
  }
  free(wk);
  eval_free(&ev);
  return failed;
}

/* ns per call of flexarm_mc_rhs over n_calls calls on the n_X states X (54 each, cycled), timed
 * inside this loop as the bench times the generic C's and numba's RHS; negative if it failed. */
double flexarm_mc_time_rhs(const flexarm_mc_config* cfg, const double* q, const double* X, long n_X, long n_calls) {
  mc_eval ev;
  double dx[MC_NX], sink = 0, t0;
  long i;
  if (eval_alloc(&ev, cfg) || n_X < 1 || n_calls < 1) {
    eval_free(&ev);
    return -1;
  }
  ev.q = q;
  t0 = now_s();
  for (i = 0; i < n_calls; ++i) {
    if (rhs(&ev, 3.0, X + (i % n_X) * MC_NX, dx)) break;
    sink += dx[i % MC_NX];
  }
  t0 = now_s() - t0;
  eval_free(&ev);
  return i < n_calls || !isfinite(sink + 1) ? -1 : t0 / (double)n_calls * 1e9;
}
#endif
