/* Hand-written (shipped in the flexarm_sym package): Dormand-Prince 8(5,3), Hairer's DOP853, beside
 * the Dormand-Prince 5(4) of flexarm_dp54_core.h with the same interface (flexarm_rk_core.h picks
 * one). 12 stages, FSAL (13 evaluations a step, one of them the next step's first); the error
 * estimate of DOP853 (the 5th- and 3rd-order differences combined, err5^2 / sqrt(err5^2 + 0.01
 * err3^2)); Hairer's step control for it (safety 0.9, the step factor in [1/3, 6], no PI term);
 * its 7th-order dense output, which costs 3 more evaluations per step that needs it
 * (dop853_prepare_dense). Coefficients: Hairer's dop853.f, as scipy's dop853_coefficients gives
 * them to 17 digits.
 *
 * Why it is here (docs/speed.md, "Why DP54 needs so many evaluations"): on the designed loop
 * DP54's step is limited by accuracy (h |lambda|_max ~ 0.18 against a stability bound of 3.3,
 * 13 rejections in 20 s, all at the dead zone's kinks), so a higher order takes longer steps.
 *
 * Define DOP853_N (the number of states) before including it. Everything is static. */
#ifndef FLEXARM_DOP853_CORE_H
#define FLEXARM_DOP853_CORE_H

#include <math.h>

#ifndef DOP853_N
#error "define DOP853_N (the number of states) before including flexarm_dop853_core.h"
#endif

/* rows of the stage array k a caller provides: k[0..11] the stages, k[12] = f(t + h, yn) (the
 * next step's k[0]), k[13..15] the dense output's extra stages, k[16..22] its coefficients */
#define DOP853_NK 23
#define DOP853_FSAL 12

/* The right-hand side: dx = f(t, x); nonzero if it failed. ctx is the caller's. */
typedef int (*dop853_rhs_fn)(void* ctx, double t, const double* x, double* dx);

/* Clips the step h from t so as not to pass t_final; 1 if this is the last step. */
static int dop853_clip(double t, double t_final, double* h) {
  if (t + *h >= t_final - 1e-12 * fabs(t_final)) {
    *h = t_final - t;
    return 1;
  }
  return 0;
}

/* One attempt of the step h from (t, y), k[0] = f(t, y) given: the stages k[1] .. k[12] (k[12] =
 * f(t + h, yn)), yn (8th order) and DOP853's error norm, scaled per state by atol + rtol
 * max(|y_i|, |yn_i|), into *err (maybe not finite). ys is scratch. Nonzero if f failed. */
static int dop853_attempt(dop853_rhs_fn f, void* ctx, double t, double h, const double* y, double (*k)[DOP853_N],
                          double* ys, double* yn, double rtol, double atol, double* err) {
  double err5 = 0, err3 = 0, deno;
  int i;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.05260015195876773 * k[0][i]);
  if (f(ctx, t + 0.05260015195876773 * h, ys, k[1])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.0197250569845379 * k[0][i] + 0.0591751709536137 * k[1][i]);
  if (f(ctx, t + 0.0789002279381516 * h, ys, k[2])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.02958758547680685 * k[0][i] + 0.08876275643042054 * k[2][i]);
  if (f(ctx, t + 0.1183503419072274 * h, ys, k[3])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.2413651341592667 * k[0][i] + -0.8845494793282861 * k[2][i] + 0.924834003261792 * k[3][i]);
  if (f(ctx, t + 0.2816496580927726 * h, ys, k[4])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.037037037037037035 * k[0][i] + 0.17082860872947386 * k[3][i] + 0.12546768756682242 * k[4][i]);
  if (f(ctx, t + 0.3333333333333333 * h, ys, k[5])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.037109375 * k[0][i] + 0.17025221101954405 * k[3][i] + 0.06021653898045596 * k[4][i] + -0.017578125 * k[5][i]);
  if (f(ctx, t + 0.25 * h, ys, k[6])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.03709200011850479 * k[0][i] + 0.17038392571223998 * k[3][i] + 0.10726203044637328 * k[4][i] + -0.015319437748624402 * k[5][i] + 0.008273789163814023 * k[6][i]);
  if (f(ctx, t + 0.3076923076923077 * h, ys, k[7])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.6241109587160757 * k[0][i] + -3.3608926294469414 * k[3][i] + -0.868219346841726 * k[4][i] + 27.59209969944671 * k[5][i] + 20.154067550477894 * k[6][i] + -43.48988418106996 * k[7][i]);
  if (f(ctx, t + 0.6512820512820513 * h, ys, k[8])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.47766253643826434 * k[0][i] + -2.4881146199716677 * k[3][i] + -0.590290826836843 * k[4][i] + 21.230051448181193 * k[5][i] + 15.279233632882423 * k[6][i] + -33.28821096898486 * k[7][i] + -0.020331201708508627 * k[8][i]);
  if (f(ctx, t + 0.6 * h, ys, k[9])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (-0.9371424300859873 * k[0][i] + 5.186372428844064 * k[3][i] + 1.0914373489967295 * k[4][i] + -8.149787010746927 * k[5][i] + -18.52006565999696 * k[6][i] + 22.739487099350505 * k[7][i] + 2.4936055526796523 * k[8][i] + -3.0467644718982196 * k[9][i]);
  if (f(ctx, t + 0.8571428571428571 * h, ys, k[10])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (2.273310147516538 * k[0][i] + -10.53449546673725 * k[3][i] + -2.0008720582248625 * k[4][i] + -17.9589318631188 * k[5][i] + 27.94888452941996 * k[6][i] + -2.8589982771350235 * k[7][i] + -8.87285693353063 * k[8][i] + 12.360567175794303 * k[9][i] + 0.6433927460157636 * k[10][i]);
  if (f(ctx, t + 1.0 * h, ys, k[11])) return 1;
  for (i = 0; i < DOP853_N; ++i) yn[i] = y[i] + h * (0.054293734116568765 * k[0][i] + 4.450312892752409 * k[5][i] + 1.8915178993145003 * k[6][i] + -5.801203960010585 * k[7][i] + 0.3111643669578199 * k[8][i] + -0.1521609496625161 * k[9][i] + 0.20136540080403034 * k[10][i] + 0.04471061572777259 * k[11][i]);
  if (f(ctx, t + h, yn, k[12])) return 1;
  for (i = 0; i < DOP853_N; ++i) {
    double ay = fabs(y[i]), ayn = fabs(yn[i]), sk = atol + rtol * (ay > ayn ? ay : ayn); /* fmax is a call */
    double e5 = (0.01312004499419488 * k[0][i] + -1.2251564463762044 * k[5][i] + -0.4957589496572502 * k[6][i] + 1.6643771824549864 * k[7][i] + -0.35032884874997366 * k[8][i] + 0.3341791187130175 * k[9][i] + 0.08192320648511571 * k[10][i] + -0.022355307863886294 * k[11][i]) / sk;
    double e3 = (-0.18980075407240762 * k[0][i] + 4.450312892752409 * k[5][i] + 1.8915178993145003 * k[6][i] + -5.801203960010585 * k[7][i] + -0.4226823213237919 * k[8][i] + -0.1521609496625161 * k[9][i] + 0.20136540080403034 * k[10][i] + 0.02265179219836082 * k[11][i]) / sk;
    err5 += e5 * e5;
    err3 += e3 * e3;
  }
  deno = err5 + 0.01 * err3;
  if (deno <= 0) deno = 1;
  *err = fabs(h) * err5 / sqrt(deno * DOP853_N);
  return 0;
}

/* The step after an attempt of h with the finite error norm err: accepted if err <= 1 (then
 * *facold is updated, the step capped at h_max and, after a rejection, not grown), else rejected
 * (*reject set). Returns the next h. k (the stages) is not used. Hairer's DOP853 defaults: fac =
 * err^(1/8) / 0.9 in [1/6, 3]. */
static double dop853_next_h(double err, double h, double h_max, double* facold, int* reject,
                            double (*k)[DOP853_N]) {
  double fac11 = pow(err, 1.0 / 8), fac, hnew;
  (void)k; /* the interface of flexarm_rk_core.h (the Adams method reads its history there) */
  if (err <= 1.0) {
    fac = fmax(1.0 / 6, fmin(1.0 / 0.333, fac11 / 0.9));
    hnew = h / fac;
    *facold = fmax(err, 1e-4);
    if (fabs(hnew) > h_max) hnew = h_max;
    if (*reject) hnew = fmin(hnew, h);
    *reject = 0;
  } else {
    hnew = h / fmin(1.0 / 0.333, fac11 / 0.9);
    *reject = 1;
  }
  return hnew;
}

/* After an accepted step h from (t, y) to yn (k[0] .. k[12] of its attempt): the dense output's
 * three extra stages (k[13..15]) and its coefficients (k[16..22]), once per step, so that each
 * grid time costs seven products per state. Call it before dop853_dense on that step; nonzero if
 * f failed. ys is scratch. */
static int dop853_prepare_dense(dop853_rhs_fn f, void* ctx, double t, double h, const double* y, const double* yn,
                                double (*k)[DOP853_N], double* ys) {
  int i;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.056167502283047954 * k[0][i] + 0.25350021021662483 * k[6][i] + -0.2462390374708025 * k[7][i] + -0.12419142326381637 * k[8][i] + 0.15329179827876568 * k[9][i] + 0.00820105229563469 * k[10][i] + 0.007567897660545699 * k[11][i] + -0.008298 * k[12][i]);
  if (f(ctx, t + 0.1 * h, ys, k[13])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (0.03183464816350214 * k[0][i] + 0.028300909672366776 * k[5][i] + 0.053541988307438566 * k[6][i] + -0.05492374857139099 * k[7][i] + -0.00010834732869724932 * k[10][i] + 0.0003825710908356584 * k[11][i] + -0.00034046500868740456 * k[12][i] + 0.1413124436746325 * k[13][i]);
  if (f(ctx, t + 0.2 * h, ys, k[14])) return 1;
  for (i = 0; i < DOP853_N; ++i) ys[i] = y[i] + h * (-0.42889630158379194 * k[0][i] + -4.697621415361164 * k[5][i] + 7.683421196062599 * k[6][i] + 4.06898981839711 * k[7][i] + 0.3567271874552811 * k[8][i] + -0.0013990241651590145 * k[12][i] + 2.9475147891527724 * k[13][i] + -9.15095847217987 * k[14][i]);
  if (f(ctx, t + 0.7777777777777778 * h, ys, k[15])) return 1;
  for (i = 0; i < DOP853_N; ++i) {
    k[16][i] = h * (-8.428938276109013 * k[0][i] + 0.5667149535193777 * k[5][i] + -3.0689499459498917 * k[6][i] + 2.38466765651207 * k[7][i] + 2.117034582445028 * k[8][i] + -0.871391583777973 * k[9][i] + 2.2404374302607883 * k[10][i] + 0.6315787787694688 * k[11][i] + -0.08899033645133331 * k[12][i] + 18.148505520854727 * k[13][i] + -9.194632392478356 * k[14][i] + -4.436036387594894 * k[15][i]);
    k[17][i] = h * (10.427508642579134 * k[0][i] + 242.28349177525817 * k[5][i] + 165.20045171727028 * k[6][i] + -374.5467547226902 * k[7][i] + -22.113666853125306 * k[8][i] + 7.733432668472264 * k[9][i] + -30.674084731089398 * k[10][i] + -9.332130526430229 * k[11][i] + 15.697238121770845 * k[12][i] + -31.139403219565178 * k[13][i] + -9.35292435884448 * k[14][i] + 35.81684148639408 * k[15][i]);
    k[18][i] = h * (19.985053242002433 * k[0][i] + -387.0373087493518 * k[5][i] + -189.17813819516758 * k[6][i] + 527.8081592054236 * k[7][i] + -11.57390253995963 * k[8][i] + 6.8812326946963 * k[9][i] + -1.0006050966910838 * k[10][i] + 0.7777137798053443 * k[11][i] + -2.778205752353508 * k[12][i] + -60.19669523126412 * k[13][i] + 84.32040550667716 * k[14][i] + 11.99229113618279 * k[15][i]);
    k[19][i] = h * (-25.69393346270375 * k[0][i] + -154.18974869023643 * k[5][i] + -231.5293791760455 * k[6][i] + 357.6391179106141 * k[7][i] + 93.40532418362432 * k[8][i] + -37.45832313645163 * k[9][i] + 104.0996495089623 * k[10][i] + 29.8402934266605 * k[11][i] + -43.53345659001114 * k[12][i] + 96.32455395918828 * k[13][i] + -39.17726167561544 * k[14][i] + -149.72683625798564 * k[15][i]);
    k[20][i] = yn[i] - y[i];
    k[21][i] = h * k[0][i] - k[20][i];
    k[22][i] = 2 * k[20][i] - h * (k[12][i] + k[0][i]);
  }
  return 0;
}

/* X at t + th h of the accepted step h from y to yn (after dop853_prepare_dense) into o. */
static void dop853_dense(const double* y, const double* yn, double (*k)[DOP853_N], double h, double th, double* o) {
  double th1 = 1 - th;
  int i;
  (void)yn, (void)h;
  for (i = 0; i < DOP853_N; ++i)
    o[i] = y[i] + th * (k[20][i] + th1 * (k[21][i] + th * (k[22][i] + th1 * (k[16][i] +
                                                                           th * (k[17][i] + th1 * (k[18][i] + th * k[19][i]))))));
}

#endif
