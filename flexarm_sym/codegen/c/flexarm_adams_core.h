/* Hand-written (shipped in the flexarm_sym package): a variable-step, variable-order (1..12)
 * Adams-Bashforth-Moulton PECE method, Shampine and Gordon's STEP (Computer Solution of Ordinary
 * Differential Equations, 1975; the integrator of DDEABM and of netlib's ode.f): modified divided
 * differences phi, the coefficients g of the step sizes psi computed anew when the step changes
 * and reused while it does not; the predictor of order k, one evaluation, the error estimates at
 * orders k - 2 .. k + 1 (the order lowered, kept or raised), the corrector of order k + 1 and the
 * second evaluation; the step doubled, kept or cut to r h (r in [0.5, 0.9]); the interpolating
 * polynomial of the corrector (their INTRP) as the dense output. Why this form and not CVODE's
 * Nordsieck array: docs/speed.md ("An Adams method").
 *
 * The interface is the one of the Runge-Kutta pairs (flexarm_dp54_core.h; flexarm_rk_core.h picks
 * this core when FLEXARM_RK_ADAMS is defined), with the method's history held in the caller's
 * stage array k (ADAMS_NK rows; k[0] = f(t0, y0) before adams_begin, k[ADAMS_FSAL] = f(t + h, yn)
 * of an accepted step):
 *
 *   adams_begin(k)               once a run, after k[0] = f(t0, y0): order 1, the start phase
 *   adams_attempt(...)           one PECE step of h: yn, the error norm; if it is <= 1 the step
 *                                is taken (the second evaluation, the differences updated, the
 *                                next order and step chosen), else the history is left as it was
 *   adams_next_h(err, ..., k)    the next step (capped at h_max), *reject = err > 1
 *   adams_dense(y, yn, k, h, th, o)  X at t + th h of the step just taken
 *
 * The error test: the local error of the corrector, estimated from the difference between the
 * corrector and the predictor as Shampine and Gordon do, in the RMS norm of the pairs with the
 * scale atol + rtol max(|y_i|, |p_i|) per state (p the predictor), must be <= 1 (their eps = 1).
 * After a failed test the step is halved (the order maybe lowered); at the third failure in a row
 * the method restarts: order 1 and the start phase again (the step doubled and the order raised
 * at each step until a test fails), which is how it passes the loop's kinks; from the fourth on,
 * the step is the one order 1 needs.
 *
 * Define ADAMS_N (the number of states) before including it. Everything is static. */
#ifndef FLEXARM_ADAMS_CORE_H
#define FLEXARM_ADAMS_CORE_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#ifndef ADAMS_N
#error "define ADAMS_N (the number of states) before including flexarm_adams_core.h"
#endif

/* The functions with the method's loops over the states, built twice by gcc on x86-64 with glibc
 * (an AVX2 copy and the default one, picked when the library is loaded by what the processor has):
 * the same operations on each state in the same order, so the same bits, with 4 doubles a vector
 * instruction instead of 2. Define ADAMS_NO_CLONES for one copy. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__) && !defined(ADAMS_NO_CLONES)
#define ADAMS_CLONES __attribute__((target_clones("avx2", "default")))
#define ADAMS_INLINE __attribute__((always_inline)) inline /* into each copy */
#else
#define ADAMS_CLONES
#define ADAMS_INLINE
#endif

#define ADAMS_KMAX 12
#ifndef ADAMS_ORDER_MAX
#define ADAMS_ORDER_MAX ADAMS_KMAX /* the highest order used (tests/test_adams.py caps it to measure orders) */
#endif
#define ADAMS_NB (ADAMS_KMAX + 2) /* rows of one bank of differences, phi(1) .. phi(k + 2) */

/* The method's scalars (the 1-based arrays of Shampine and Gordon, index 0 unused), kept in the
 * rows k[ADAMS_S ..] by memcpy (so that the storage's type does not matter). */
typedef struct {
  int k, kold, ns, phase1, ifail, bank;
  double hold, hnext, psi[ADAMS_KMAX + 3]; /* up to psi: what the dense output reads */
  double alpha[ADAMS_KMAX + 3], beta[ADAMS_KMAX + 3], sig[ADAMS_KMAX + 3];
  double v[ADAMS_KMAX + 3], w[ADAMS_KMAX + 3], g[ADAMS_KMAX + 3];
} adams_state;
#define ADAMS_DENSE_BYTES (offsetof(adams_state, psi) + sizeof(((adams_state*)0)->psi))

/* rows of the stage array k a caller provides: k[0] f(t, y), k[1] f(t + h, yn) of an accepted step
 * (the next k[0]), k[2] f of the predictor, two banks of differences (the history and the one a
 * step writes; they swap when it is accepted), then the scalars */
#define ADAMS_FSAL 1
#define ADAMS_FP 2
#define ADAMS_BANK 3
#define ADAMS_S (ADAMS_BANK + 2 * ADAMS_NB)
#define ADAMS_NK (ADAMS_S + (int)((sizeof(adams_state) + sizeof(double) * ADAMS_N - 1) / (sizeof(double) * ADAMS_N)))

/* |gamma*_j|, the error constants of the Adams-Moulton formulas (gstr of Shampine and Gordon,
 * to 16 digits), and 2^j: index j = 1 .. 13 */
static const double adams_gstr[14] = {0,
                                      0.5,
                                      0.08333333333333333,
                                      0.041666666666666664,
                                      0.02638888888888889,
                                      0.01875,
                                      0.014269179894179895,
                                      0.01136739417989418,
                                      0.00935653659611993,
                                      0.00789255401234568,
                                      0.006785849984634707,
                                      0.005924056412337663,
                                      0.005236693257950285,
                                      0.004677498407042265};
static const double adams_two[14] = {1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192};
/* 1 / i, i = 1 .. 14 (the dense output's start; the compiler rounds each as the division would) */
static const double adams_inv[15] = {0,        1.0 / 1,  1.0 / 2,  1.0 / 3,  1.0 / 4,  1.0 / 5,  1.0 / 6, 1.0 / 7,
                                     1.0 / 8,  1.0 / 9,  1.0 / 10, 1.0 / 11, 1.0 / 12, 1.0 / 13, 1.0 / 14};

/* The right-hand side: dx = f(t, x); nonzero if it failed. ctx is the caller's. */
typedef int (*adams_rhs_fn)(void* ctx, double t, const double* x, double* dx);

/* Clips the step h from t so as not to pass t_final; 1 if this is the last step. */
static int adams_clip(double t, double t_final, double* h) {
  if (t + *h >= t_final - 1e-12 * fabs(t_final)) {
    *h = t_final - t;
    return 1;
  }
  return 0;
}

/* The history of a run that starts at (t0, y0), k[0] = f(t0, y0) given: phi(1) = f, phi(2) = 0,
 * order 1, the start phase. */
static void adams_begin(double (*k)[ADAMS_N]) {
  adams_state s;
  memset(&s, 0, sizeof s);
  s.g[1] = 1;
  s.g[2] = 0.5;
  s.sig[1] = 1;
  s.k = 1;
  s.phase1 = 1;
  memcpy(k[ADAMS_BANK], k[0], sizeof(double) * ADAMS_N);
  memset(k[ADAMS_BANK + 1], 0, sizeof(double) * ADAMS_N);
  memcpy(k[ADAMS_S], &s, sizeof s);
}

/* The coefficients of a step h at order s->k (Shampine and Gordon's block 1): psi, alpha, beta,
 * sig of the changed steps and g(1 .. k + 1); nothing changes while the step has been the same for
 * more than k steps. */
static ADAMS_INLINE void adams_coefficients(adams_state* s, double h) {
  int K = s->k, kp1 = K + 1, kp2 = K + 2, ns, i, iq;
  if (h != s->hold) s->ns = 0;
  if (s->ns <= s->kold) s->ns += 1;
  ns = s->ns;
  if (K < ns) return;
  {
    double temp1 = h * ns;
    s->beta[ns] = 1;
    s->alpha[ns] = 1.0 / ns;
    s->sig[ns + 1] = 1;
    for (i = ns + 1; i <= K; ++i) {
      double temp2 = s->psi[i - 1];
      s->psi[i - 1] = temp1;
      s->beta[i] = s->beta[i - 1] * s->psi[i - 1] / temp2;
      temp1 = temp2 + h;
      s->alpha[i] = h / temp1;
      s->sig[i + 1] = i * s->alpha[i] * s->sig[i];
    }
    s->psi[K] = temp1;
  }
  if (ns <= 1) {
    /* v and w anew */
    for (iq = 1; iq <= K; ++iq) s->v[iq] = s->w[iq] = 1.0 / (iq * (iq + 1));
  } else {
    /* the order raised: v's diagonal, then v and w updated */
    if (K > s->kold) {
      s->v[K] = 1.0 / (K * kp1);
      for (i = 1; i <= ns - 2; ++i) s->v[K - i] -= s->alpha[i + 1] * s->v[K - i + 1];
    }
    for (iq = 1; iq <= kp1 - ns; ++iq) {
      s->v[iq] -= s->alpha[ns] * s->v[iq + 1];
      s->w[iq] = s->v[iq];
    }
    s->g[ns + 1] = s->w[1];
  }
  for (i = ns + 2; i <= kp1; ++i) {
    for (iq = 1; iq <= kp2 - i; ++iq) s->w[iq] -= s->alpha[i - 1] * s->w[iq + 1];
    s->g[i] = s->w[1];
  }
}

/* The vector loops of adams_attempt on rows of the banks, with restrict parameters, through which
 * gcc knows the rows do not overlap (it does not for restrict pointers local to a block). */
/* a = c, b = 0, p = 0 */
static ADAMS_INLINE void adams_rows_start(double* restrict a, double* restrict b, const double* restrict c, double* restrict p) {
  int l;
  for (l = 0; l < ADAMS_N; ++l) {
    a[l] = c[l];
    b[l] = 0;
    p[l] = 0;
  }
}

/* the predictor's row: ps = beta c (c itself when not scaled), p += gi ps, a = ps + d */
static ADAMS_INLINE void adams_rows_predict(double* restrict a, const double* restrict c, const double* restrict d,
                               double* restrict p, double beta, double gi, int scaled) {
  int l;
  if (scaled) {
    for (l = 0; l < ADAMS_N; ++l) {
      double ps = beta * c[l];
      p[l] += gi * ps;
      a[l] = ps + d[l];
    }
  } else {
    for (l = 0; l < ADAMS_N; ++l) {
      p[l] += gi * c[l];
      a[l] = c[l] + d[l];
    }
  }
}

/* the differences after a step: a = f1 - d1, b = a - b */
static ADAMS_INLINE void adams_rows_close(double* restrict a, double* restrict b, const double* restrict f1,
                             const double* restrict d1) {
  int l;
  for (l = 0; l < ADAMS_N; ++l) {
    a[l] = f1[l] - d1[l];
    b[l] = a[l] - b[l];
  }
}

/* a += c */
static ADAMS_INLINE void adams_rows_add(double* restrict a, const double* restrict c) {
  int l;
  for (l = 0; l < ADAMS_N; ++l) a[l] += c[l];
}

/* One PECE step of h from (t, y) (the history in k): the predictor into yn, f there into
 * k[ADAMS_FP], the error norm of the corrector into *err (maybe not finite). If *err <= 1, the
 * step is taken: the corrector into yn, f(t + h, yn) into k[ADAMS_FSAL], the differences and the
 * coefficients of the step kept, the next order and step chosen (Shampine and Gordon's block 4).
 * Else the history is as it was, the order maybe lowered and the step halved (block 3). ys is not
 * used. Nonzero if f failed. */
ADAMS_CLONES static int adams_attempt(adams_rhs_fn f, void* ctx, double t, double h, const double* restrict y,
                         double (*k)[ADAMS_N], double* ys, double* restrict yn, double rtol, double atol, double* err) {
  adams_state s; /* the stored scalars, then this step's coefficients */
  /* Every vector loop reads and writes through restrict pointers to distinct rows (adams_rows_*;
   * p, r, q are local), so that the compiler vectorises it at -O2 too (gcc's cheapest cost model
   * does not check overlaps at run time). The sums of squares stay in the order of l (the same
   * bits). */
  double(*phi)[ADAMS_N], (*phn)[ADAMS_N], *restrict fp = k[ADAMS_FP], *restrict f1 = k[ADAMS_FSAL];
  double p[ADAMS_N], r[ADAMS_N], q[ADAMS_N];
  double s2 = 0, s1 = 0, s0e = 0, erkm2 = 0, erkm1 = 0, erk, erkp1 = 0, temp5, e, hnew;
  int K, kp1, kp2, km1, km2, knew, i, l, ns;
  (void)ys;
  memcpy(&s, k[ADAMS_S], sizeof s);
  K = s.k, kp1 = K + 1, kp2 = K + 2, km1 = K - 1, km2 = K - 2;
  /* 1-based: phi[i] is phi(i) of the history, phn[i] the bank this step writes */
  phi = k + ADAMS_BANK + s.bank * ADAMS_NB - 1;
  phn = k + ADAMS_BANK + (1 - s.bank) * ADAMS_NB - 1;
  adams_coefficients(&s, h);
  ns = s.ns;
  /* predict: phi* = beta phi, the predicted differences and p = y + h sum g(i) phi*(i) */
  adams_rows_start(phn[kp2], phn[kp1], phi[kp1], p);
  for (i = K; i >= 1; --i) adams_rows_predict(phn[i], phi[i], phn[i + 1], p, s.beta[i], s.g[i], i > ns);
  for (l = 0; l < ADAMS_N; ++l) yn[l] = y[l] + h * p[l];
  if (f(ctx, t + h, yn, fp)) return 1;
  /* the error estimates at orders k - 2, k - 1 and k; p becomes fp - phi(1) */
  {
    const double* restrict d1 = phn[1];
    for (l = 0; l < ADAMS_N; ++l) {
      double ay = fabs(y[l]), ap = fabs(yn[l]), t4 = fp[l] - d1[l];
      r[l] = 1.0 / (atol + rtol * (ay > ap ? ay : ap));
      p[l] = t4;
      q[l] = (t4 * r[l]) * (t4 * r[l]);
    }
  }
  for (l = 0; l < ADAMS_N; ++l) s0e += q[l];
  if (km2 >= 0) {
    const double* restrict d = phn[K];
    for (l = 0; l < ADAMS_N; ++l) q[l] = ((d[l] + p[l]) * r[l]) * ((d[l] + p[l]) * r[l]);
    for (l = 0; l < ADAMS_N; ++l) s1 += q[l];
  }
  if (km2 > 0) {
    const double* restrict d = phn[km1];
    for (l = 0; l < ADAMS_N; ++l) q[l] = ((d[l] + p[l]) * r[l]) * ((d[l] + p[l]) * r[l]);
    for (l = 0; l < ADAMS_N; ++l) s2 += q[l];
  }
  if (km2 > 0) erkm2 = h * s.sig[km1] * adams_gstr[km2] * sqrt(s2 / ADAMS_N);
  if (km2 >= 0) erkm1 = h * s.sig[K] * adams_gstr[km1] * sqrt(s1 / ADAMS_N);
  temp5 = h * sqrt(s0e / ADAMS_N);
  e = temp5 * (s.g[K] - s.g[kp1]);
  erk = temp5 * s.sig[kp1] * adams_gstr[K];
  *err = e;
  if (!isfinite(e)) return 0;
  knew = K;
  if (km2 > 0) {
    if ((erkm1 > erkm2 ? erkm1 : erkm2) <= erk) knew = km1;
  } else if (km2 == 0) {
    if (erkm1 <= 0.5 * erk) knew = km1;
  }
  if (!(e <= 1.0)) {
    /* failed: the history stays (the stored coefficients too: only the scalars ahead of psi are
     * written back); the step halved, at the third failure in a row a restart */
    double temp2 = 0.5;
    adams_state s0;
    memcpy(&s0, k[ADAMS_S], offsetof(adams_state, psi));
    s0.phase1 = 0;
    s0.ifail += 1;
    if (s0.ifail >= 3) {
      knew = 1;
      s0.phase1 = 1; /* the restart: order 1 and the start phase */
      if (s0.ifail > 3 && 0.5 < 0.25 * erk) temp2 = sqrt(0.5 / erk);
    }
    s0.k = knew;
    s0.hnext = temp2 * h;
    memcpy(k[ADAMS_S], &s0, offsetof(adams_state, psi));
    return 0;
  }
  /* correct and evaluate */
  s.kold = K;
  s.hold = h;
  {
    double temp1 = h * s.g[kp1];
    for (l = 0; l < ADAMS_N; ++l) yn[l] += temp1 * p[l];
  }
  if (f(ctx, t + h, yn, f1)) return 1;
  /* the differences of the next step */
  adams_rows_close(phn[kp1], phn[kp2], f1, phn[1]);
  for (i = 1; i <= K; ++i) adams_rows_add(phn[i], phn[kp1]);
  /* the order of the next step: raised in the start phase, else by the estimate at k + 1 when
   * the step has been constant long enough for it */
  if (knew == km1 || K >= ADAMS_ORDER_MAX) s.phase1 = 0;
  if (s.phase1) {
    s.k = kp1;
    erk = erkp1;
  } else if (knew == km1) {
    s.k = km1;
    erk = erkm1;
  } else if (kp1 <= ns) {
    double sp = 0;
    const double* restrict d = phn[kp2];
    for (l = 0; l < ADAMS_N; ++l) {
      double ay = fabs(y[l]), an = fabs(yn[l]), rl = 1.0 / (atol + rtol * (ay > an ? ay : an));
      q[l] = (d[l] * rl) * (d[l] * rl);
    }
    for (l = 0; l < ADAMS_N; ++l) sp += q[l];
    erkp1 = h * adams_gstr[kp1] * sqrt(sp / ADAMS_N);
    if (K > 1) {
      if (erkm1 <= (erk < erkp1 ? erk : erkp1)) {
        s.k = km1;
        erk = erkm1;
      } else if (!(erkp1 >= erk || K >= ADAMS_ORDER_MAX)) {
        s.k = kp1;
        erk = erkp1;
      }
    } else if (erkp1 < 0.5 * erk && K < ADAMS_ORDER_MAX) {
      s.k = kp1;
      erk = erkp1;
    }
  }
  /* the next step: doubled, kept or cut */
  hnew = h + h;
  if (!s.phase1 && !(0.5 >= erk * adams_two[s.k + 1])) {
    hnew = h;
    if (!(0.5 >= erk)) {
      double r = pow(0.5 / erk, 1.0 / (s.k + 1));
      hnew = h * fmax(0.5, fmin(0.9, r));
    }
  }
  s.hnext = hnew;
  s.ifail = 0;
  s.bank = 1 - s.bank;
  memcpy(k[ADAMS_S], &s, sizeof s);
  return 0;
}

/* The step after an attempt of h with the finite error norm err (adams_attempt chose it):
 * capped at h_max; *reject set if err > 1. */
static double adams_next_h(double err, double h, double h_max, double* facold, int* reject,
                           double (*k)[ADAMS_N]) {
  double hnew;
  (void)h, (void)facold;
  memcpy(&hnew, (const char*)k[ADAMS_S] + offsetof(adams_state, hnext), sizeof hnew);
  *reject = !(err <= 1.0);
  return hnew > h_max ? h_max : hnew;
}

/* Nothing to prepare: the dense output is the corrector's polynomial, from the history. */
static int adams_prepare_dense(adams_rhs_fn f, void* ctx, double t, double h, const double* y, const double* yn,
                               double (*k)[ADAMS_N], double* ys) {
  (void)f, (void)ctx, (void)t, (void)h, (void)y, (void)yn, (void)k, (void)ys;
  return 0;
}

/* The coefficients g(1 .. ki) of the interpolating polynomial of order ki = kold + 1 at t + th h
 * of the step h just taken (Shampine and Gordon's INTRP, from the step's end); its phi into *phi. */
static ADAMS_INLINE int adams_dense_g(double (*k)[ADAMS_N], double h, double th, double* g, double (**phi)[ADAMS_N]) {
  adams_state s;
  double w[ADAMS_KMAX + 3], hi = (th - 1) * h, term = 0;
  int ki, i, j;
  memcpy(&s, k[ADAMS_S], ADAMS_DENSE_BYTES);
  *phi = k + ADAMS_BANK + s.bank * ADAMS_NB - 1;
  ki = s.kold + 1;
  for (i = 1; i <= ki; ++i) w[i] = adams_inv[i];
  g[1] = 1;
  for (j = 2; j <= ki; ++j) {
    double psijm1 = s.psi[j - 1], gamma = (hi + term) / psijm1, eta = hi / psijm1;
    int m = ki + 1 - j;
    /* w(i) = gamma w(i) - eta w(i + 1), i = 1 .. m, each from the old w(i + 1): two at a time */
    for (i = 1; i < m; i += 2) {
      double a = gamma * w[i] - eta * w[i + 1], b = gamma * w[i + 1] - eta * w[i + 2];
      w[i] = a;
      w[i + 1] = b;
    }
    if (i == m) w[i] = gamma * w[i] - eta * w[i + 1];
    g[j] = w[1];
    term = psijm1;
  }
  return ki;
}

/* X at t + th h of the step h just taken from y to yn into o: the interpolating polynomial of
 * order kold + 1 through the history (Shampine and Gordon's INTRP, from the step's end). */
ADAMS_CLONES static void adams_dense(const double* y, const double* yn, double (*k)[ADAMS_N], double h, double th, double* o) {
  double g[ADAMS_KMAX + 3], sum[ADAMS_N], hi = (th - 1) * h;
  double(*phi)[ADAMS_N];
  int ki = adams_dense_g(k, h, th, g, &phi), i, l;
  (void)y;
  /* summed in a local array, which the compiler knows phi does not overlap (so it vectorises) */
  for (l = 0; l < ADAMS_N; ++l) sum[l] = g[ki] * phi[ki][l];
  for (i = ki - 1; i >= 1; --i)
    for (l = 0; l < ADAMS_N; ++l) sum[l] += g[i] * phi[i][l];
  for (l = 0; l < ADAMS_N; ++l) o[l] = yn[l] + hi * sum[l];
}

/* The packed history of the step just taken for adams_dense_some: the components idx[0 .. n - 1]
 * of yn (row 0) and of phi(1 .. kold + 1) (rows 1 ..) side by side, n padded to a multiple of 4
 * (with idx[n - 1]) so that adams_dense_some's loops go by blocks of 4 (which gcc -O2 vectorises). */
#define ADAMS_NPAD ((ADAMS_N + 3) / 4 * 4)
typedef double adams_packed[ADAMS_KMAX + 2][ADAMS_NPAD];

ADAMS_CLONES static inline void adams_dense_pack(const double* yn, double (*k)[ADAMS_N], const int* idx, int n, adams_packed pk) {
  adams_state s;
  double(*phi)[ADAMS_N];
  int ki, i, j;
  memcpy(&s, k[ADAMS_S], ADAMS_DENSE_BYTES);
  phi = k + ADAMS_BANK + s.bank * ADAMS_NB - 1;
  ki = s.kold + 1;
  for (j = 0; j < (n + 3) / 4 * 4; ++j) {
    int l = idx[j < n ? j : n - 1];
    pk[0][j] = yn[l];
    for (i = 1; i <= ki; ++i) pk[i][j] = phi[i][l];
  }
}

/* The components idx[0 .. n - 1] of adams_dense's o from the packed history pk of the step
 * (adams_dense_pack with the same idx and n): each by the same arithmetic, so the same bits; the
 * other components are not written. */
ADAMS_CLONES static inline void adams_dense_some(const double* y, const double* yn, double (*k)[ADAMS_N], double h, double th,
                                    double* o, const int* idx, int n, adams_packed pk) {
  double g[ADAMS_KMAX + 3], sum[ADAMS_NPAD], hi = (th - 1) * h;
  double(*phi)[ADAMS_N];
  int ki = adams_dense_g(k, h, th, g, &phi), i, j, jj, nb = (n + 3) / 4 * 4;
  (void)y, (void)yn;
  for (j = 0; j < nb; j += 4) {
    double a[4]; /* four sums at a time, in registers */
    for (jj = 0; jj < 4; ++jj) a[jj] = g[ki] * pk[ki][j + jj];
    for (i = ki - 1; i >= 1; --i)
      for (jj = 0; jj < 4; ++jj) a[jj] += g[i] * pk[i][j + jj];
    for (jj = 0; jj < 4; ++jj) sum[j + jj] = pk[0][j + jj] + hi * a[jj];
  }
  for (j = 0; j < n; ++j) o[idx[j]] = sum[j];
}

/* A bound on max_i |X_i| over the dense output of the step h just taken, at every th in
 * [0, 1 + 1e-12 / h] (t + th h up to 1e-12 past the step's end): the sum over i of
 * |yn_i| + H sum_j G_j |phi_j,i|, with |hi| <= H = max(h, 1e-12) (1 + 1e-9) and |g_j| <= G_j
 * (adams_dense_g's recursion with |gamma| <= (H + term) / psi(j - 1), |eta| <= H / psi(j - 1), so
 * G_j <= 2^j), summed row by row (sum_j G_j sum_i |phi_j,i|: nonnegative terms in any order);
 * 1 + 1e-6 of it, above the rounding of adams_dense's sums and of its own. Not finite if a
 * difference or yn is not. */
ADAMS_CLONES static inline double adams_dense_bound(const double* yn, double (*k)[ADAMS_N], double h) {
  adams_state s;
  double w[ADAMS_KMAX + 3], H = (h > 1e-12 ? h : 1e-12) * (1 + 1e-9), term = 0, m[2] = {0, 0}, sum = 0;
  double(*phi)[ADAMS_N];
  int ki, i, j, l;
  memcpy(&s, k[ADAMS_S], ADAMS_DENSE_BYTES);
  phi = k + ADAMS_BANK + s.bank * ADAMS_NB - 1;
  ki = s.kold + 1;
  for (i = 1; i <= ki; ++i) w[i] = adams_inv[i];
  for (j = 1; j <= ki; ++j) {
    /* G_j (G_1 = 1), then sum_i |phi_j,i| two at a time (which gcc vectorises) */
    const double* restrict row = phi[j];
    double a[2] = {0, 0};
    if (j > 1) {
      double psijm1 = s.psi[j - 1], gamma = (H + term) / psijm1, eta = H / psijm1;
      for (i = 1; i <= ki + 1 - j; ++i) w[i] = gamma * w[i] + eta * w[i + 1];
      term = psijm1;
    }
    for (l = 0; l + 1 < ADAMS_N; l += 2) {
      a[0] += fabs(row[l]);
      a[1] += fabs(row[l + 1]);
    }
    if (ADAMS_N % 2) a[0] += fabs(row[ADAMS_N - 1]);
    sum += (j > 1 ? w[1] : 1.0) * (a[0] + a[1]);
  }
  for (l = 0; l + 1 < ADAMS_N; l += 2) {
    m[0] += fabs(yn[l]);
    m[1] += fabs(yn[l + 1]);
  }
  if (ADAMS_N % 2) m[0] += fabs(yn[ADAMS_N - 1]);
  return (m[0] + m[1] + H * sum) * (1 + 1e-6);
}

#endif
