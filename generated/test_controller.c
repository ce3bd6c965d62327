/* Hand-written C test (shipped in the flexarm_sym package) of the plain controller API
 * (flexarm_controller.h).
 *
 *   ./test_controller PARAMS
 *
 * Link with -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free: every heap call made
 * while the contexts are initialised and stepped is counted and must be none. Checks:
 *   1. the API's start equals flexarm_controller_initial_state of the first measurement, and its
 *      v and state equal the generated flexarm_controller_step called by hand, with the samples
 *      of y from the plant (flexarm_plant_step) and the reference (flexarm_reference);
 *   2. two contexts (p from PARAMS, and the same with the gains c1..c5 times B_GAIN_SCALE), each
 *      around its own plant, then stepped in turn on the recorded samples, give
 *      bit for bit what each gives alone (no global state), and so does a float context;
 *   3. errors: a never-initialised (zero) context reads FLEXARM_CTRL_UNINIT and steps 0 V; null
 *      pointers, Ts <= 0 or NaN, NaN in p, a non-finite y0, a NaN sample: the right status,
 *      sticky, 0 V, and the state left alone; flexarm_ctrl_reset starts again from a new y0;
 *   4. no heap call at all.
 * Prints the number of checks passed; exit 0 when all pass, 1 otherwise, 2 for bad arguments. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flexarm.h"
#include "flexarm_controller.h"

#define TEST_TS 2.5e-4      /* s */
#define TEST_STEPS 4000     /* 1 s of the designed run */
#define B_GAIN_SCALE 1.5    /* the second context's c = 1.5 x the first's */

static long heap_calls = 0;
void* __real_malloc(size_t n);
void* __real_calloc(size_t n, size_t m);
void* __real_realloc(void* p, size_t n);
void __real_free(void* p);
void* __wrap_malloc(size_t n) { ++heap_calls; return __real_malloc(n); }
void* __wrap_calloc(size_t n, size_t m) { ++heap_calls; return __real_calloc(n, m); }
void* __wrap_realloc(void* p, size_t n) { ++heap_calls; return __real_realloc(p, n); }
void __wrap_free(void* p) { if (p) ++heap_calls; __real_free(p); }

static int passed = 0, failed = 0;

static void check(int ok, const char* what) {
  if (ok) ++passed;
  else {
    ++failed;
    fprintf(stderr, "FAILED: %s\n", what);
  }
}

static int read_params(const char* path, double* p) {
  FILE* fp = fopen(path, "r");
  int i;
  if (!fp) return 1;
  for (i = 0; i < FLEXARM_N_P; ++i)
    if (fscanf(fp, "%lf", &p[i]) != 1) {
      fclose(fp);
      return 1;
    }
  fclose(fp);
  return 0;
}

/* One sample period of the host: the reference at t, then the plant over [t, t + dt] with v held. */
static int host(double t, double dt, const double* p, double* x, double v, double* y_r, double* y_r_dot) {
  const casadi_real* arg[flexarm_plant_step_SZ_ARG];
  casadi_real* res[flexarm_reference_SZ_RES];
  casadi_int iw[1];
  casadi_real w[1], x_next[FLEXARM_N_PLANT];
  int i;
  arg[0] = &t; arg[1] = p;
  res[0] = y_r; res[1] = y_r_dot;
  if (flexarm_reference(arg, res, iw, w, 0)) return 1;
  arg[0] = &t; arg[1] = x; arg[2] = &v; arg[3] = p; arg[4] = &dt;
  res[0] = x_next;
  if (flexarm_plant_step(arg, res, iw, w, 0)) return 1;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = x_next[i];
  return 0;
}

/* x1(0) of p's closed loop (initial.x[0]): the exact first measurement of these tests. */
static double start_angle(const double* p) {
  const casadi_real* arg[1];
  casadi_real* res[1];
  casadi_int iw[1];
  casadi_real w[1], X0[FLEXARM_N_STATES];
  arg[0] = p;
  res[0] = X0;
  if (flexarm_initial_state(arg, res, iw, w, 0)) return NAN;
  return X0[0];
}

/* Run ctx around the plant of p for TEST_STEPS samples; record the samples and v. */
static int record(flexarm_ctrl* ctx, const double* p, double* ys, double* yrs, double* yrds, double* vs) {
  const casadi_real* arg[1];
  casadi_real* res[1];
  casadi_int iw[1];
  casadi_real w[1], X0[FLEXARM_N_STATES], x[FLEXARM_N_PLANT], y_r, y_r_dot, y_r_next, y_r_dot_next;
  int k, i;
  arg[0] = p;
  res[0] = X0;
  if (flexarm_initial_state(arg, res, iw, w, 0)) return 1;
  for (i = 0; i < FLEXARM_N_PLANT; ++i) x[i] = X0[i];
  if (host(0, 0, p, x, 0, &y_r, &y_r_dot)) return 1;
  for (k = 0; k < TEST_STEPS; ++k) {
    ys[k] = x[0]; yrs[k] = y_r; yrds[k] = y_r_dot;
    vs[k] = flexarm_ctrl_step(ctx, ys[k], y_r, y_r_dot);
    if (host(k * TEST_TS, TEST_TS, p, x, vs[k], &y_r_next, &y_r_dot_next)) return 1;
    if (host((k + 1) * TEST_TS, 0, p, x, 0, &y_r, &y_r_dot)) return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  static flexarm_ctrl a, b, a_alone, b_alone, spare;
  static flexarm_f_ctrl f, f_alone;
  static double va[TEST_STEPS], vb[TEST_STEPS], ya[TEST_STEPS], yra[TEST_STEPS], yrda[TEST_STEPS];
  static double yb[TEST_STEPS], yrb[TEST_STEPS], yrdb[TEST_STEPS];
  static float vf[TEST_STEPS];
  double pa[FLEXARM_N_P], pb[FLEXARM_N_P], bad[FLEXARM_N_P], xc[FLEXARM_N_CONTROLLER], xc_next[FLEXARM_N_CONTROLLER];
  double t, dt = TEST_TS, v_gen, y0a, y0b;
  float pf[FLEXARM_N_P];
  const casadi_real* arg[flexarm_controller_step_SZ_ARG];
  casadi_real* res[flexarm_controller_step_SZ_RES];
  casadi_int iw[1];
  casadi_real w[1];
  long heap_before;
  int k, i, same;
  if (argc != 2 || read_params(argv[1], pa)) {
    fprintf(stderr, "usage: %s PARAMS\n", argv[0]);
    return 2;
  }
  memcpy(pb, pa, sizeof(pb));
  for (i = 0; i < 5; ++i) pb[FLEXARM_P_CONTROLLER_C_0 + i] *= B_GAIN_SCALE;
  for (i = 0; i < FLEXARM_N_P; ++i) pf[i] = (float)pa[i];
  y0a = start_angle(pa);
  y0b = start_angle(pb);
  heap_before = heap_calls;

  /* 1. the API around the plant, against the generated functions called by hand on the same samples */
  check(flexarm_ctrl_status(&spare) == FLEXARM_CTRL_UNINIT && FLEXARM_CTRL_UNINIT == 0,
        "a never-initialised (zero) context reads FLEXARM_CTRL_UNINIT");
  check(flexarm_ctrl_step(&spare, 0.1, 0, 0) == 0 && flexarm_ctrl_status(&spare) == FLEXARM_CTRL_UNINIT &&
            flexarm_ctrl_time(&spare) == 0,
        "stepping it gives 0 V and leaves it uninitialised");
  check(flexarm_ctrl_reset(&spare, 0.1) == FLEXARM_CTRL_UNINIT, "reset without a p to keep");
  check(flexarm_ctrl_init(&a_alone, pa, dt, y0a) == FLEXARM_CTRL_OK, "init a");
  arg[0] = &y0a; arg[1] = pa;
  res[0] = xc;
  check(flexarm_controller_initial_state(arg, res, iw, w, 0) == 0 && !memcmp(xc, a_alone.xc, sizeof(xc)),
        "init's xc(0) equals flexarm_controller_initial_state(y0, p), bit for bit");
  check(record(&a_alone, pa, ya, yra, yrda, va) == 0, "a around the plant");
  same = 1;
  for (k = 0; k < TEST_STEPS; ++k) {
    t = k * dt;
    arg[0] = &t; arg[1] = &ya[k]; arg[2] = &yra[k]; arg[3] = &yrda[k]; arg[4] = xc; arg[5] = pa; arg[6] = &dt;
    res[0] = &v_gen; res[1] = xc_next;
    if (flexarm_controller_step(arg, res, iw, w, 0)) same = 0;
    memcpy(xc, xc_next, sizeof(xc));
    same &= va[k] == v_gen;
  }
  check(same && !memcmp(xc, a_alone.xc, sizeof(xc)), "the API's v and xc equal flexarm_controller_step's, bit for bit");
  check(flexarm_ctrl_status(&a_alone) == FLEXARM_CTRL_OK, "a stays ok");
  check(flexarm_ctrl_time(&a_alone) == TEST_STEPS * dt, "t advances by Ts per step");
  for (k = 0, same = 0; k < TEST_STEPS; ++k) same |= va[k] != 0;
  check(same, "v is not identically 0");

  /* 2. side by side, on the recorded samples */
  check(flexarm_ctrl_init(&b_alone, pb, dt, y0b) == FLEXARM_CTRL_OK, "init b");
  check(record(&b_alone, pb, yb, yrb, yrdb, vb) == 0, "b around its plant");
  check(flexarm_f_ctrl_init(&f_alone, pf, (float)dt, (float)y0a) == FLEXARM_CTRL_OK, "init f");
  for (k = 0; k < TEST_STEPS; ++k) vf[k] = flexarm_f_ctrl_step(&f_alone, (float)ya[k], (float)yra[k], (float)yrda[k]);
  check(flexarm_ctrl_init(&a, pa, dt, y0a) == FLEXARM_CTRL_OK && flexarm_ctrl_init(&b, pb, dt, y0b) == FLEXARM_CTRL_OK &&
            flexarm_f_ctrl_init(&f, pf, (float)dt, (float)y0a) == FLEXARM_CTRL_OK,
        "init a, b and f side by side");
  same = 1;
  for (k = 0; k < TEST_STEPS; ++k) {
    same &= flexarm_ctrl_step(&b, yb[k], yrb[k], yrdb[k]) == vb[k];
    same &= flexarm_f_ctrl_step(&f, (float)ya[k], (float)yra[k], (float)yrda[k]) == vf[k];
    same &= flexarm_ctrl_step(&a, ya[k], yra[k], yrda[k]) == va[k];
  }
  check(same, "a, b and f stepped in turn equal each alone, bit for bit");
  check(memcmp(va, vb, sizeof(va)) != 0, "different p give different v");
  check(memcmp(a.xc, a_alone.xc, sizeof(a.xc)) == 0 && memcmp(b.xc, b_alone.xc, sizeof(b.xc)) == 0 &&
            flexarm_ctrl_status(&b) == FLEXARM_CTRL_OK && flexarm_f_ctrl_status(&f) == FLEXARM_CTRL_OK,
        "side-by-side states equal the lone ones");

  /* 3. errors */
  check(flexarm_ctrl_init(0, pa, dt, y0a) == FLEXARM_CTRL_EARG, "init(NULL ctx)");
  check(flexarm_ctrl_init(&spare, 0, dt, y0a) == FLEXARM_CTRL_EARG, "init(NULL p)");
  check(flexarm_ctrl_init(&spare, pa, 0, y0a) == FLEXARM_CTRL_EARG, "init(Ts = 0)");
  check(flexarm_ctrl_init(&spare, pa, -dt, y0a) == FLEXARM_CTRL_EARG, "init(Ts < 0)");
  check(flexarm_ctrl_init(&spare, pa, NAN, y0a) == FLEXARM_CTRL_EARG, "init(Ts = NaN)");
  check(flexarm_ctrl_init(&spare, pa, INFINITY, y0a) == FLEXARM_CTRL_EARG, "init(Ts = inf)");
  check(flexarm_ctrl_init(&spare, pa, dt, NAN) == FLEXARM_CTRL_EARG, "init(y0 = NaN)");
  check(flexarm_ctrl_init(&spare, pa, dt, INFINITY) == FLEXARM_CTRL_EARG, "init(y0 = inf)");
  memcpy(bad, pa, sizeof(bad));
  bad[FLEXARM_P_CONTROLLER_C_0] = NAN;
  check(flexarm_ctrl_init(&spare, bad, dt, y0a) == FLEXARM_CTRL_EARG, "init(NaN in p)");
  check(flexarm_ctrl_step(&spare, 0.1, 0, 0) == 0 && flexarm_ctrl_status(&spare) == FLEXARM_CTRL_EARG,
        "a failed init makes step return 0 V");
  check(flexarm_ctrl_step(0, 0.1, 0, 0) == 0 && flexarm_ctrl_status(0) == FLEXARM_CTRL_EARG, "step(NULL)");
  check(flexarm_ctrl_init(&spare, pa, dt, y0a) == FLEXARM_CTRL_OK, "init spare");
  memcpy(xc, spare.xc, sizeof(xc));
  check(flexarm_ctrl_step(&spare, NAN, 0, 0) == 0 && flexarm_ctrl_status(&spare) == FLEXARM_CTRL_ENONFINITE,
        "a NaN sample: ENONFINITE and 0 V");
  check(memcmp(xc, spare.xc, sizeof(xc)) == 0 && flexarm_ctrl_time(&spare) == 0, "the state is left alone");
  check(flexarm_ctrl_step(&spare, 0.1, 0, 0) == 0 && flexarm_ctrl_status(&spare) == FLEXARM_CTRL_ENONFINITE,
        "the error is sticky");
  check(flexarm_ctrl_reset(&spare, y0a) == FLEXARM_CTRL_OK &&
            flexarm_ctrl_time(&spare) == 0 && flexarm_ctrl_step(&spare, ya[0], yra[0], yrda[0]) == va[0],
        "reset after an error starts again from y0: the first v equals a fresh init's");
  check(flexarm_ctrl_reset(&spare, NAN) == FLEXARM_CTRL_EARG && flexarm_ctrl_step(&spare, 0.1, 0, 0) == 0,
        "reset(NaN): EARG, 0 V");
  check(flexarm_ctrl_init(&spare, pa, dt, y0a) == FLEXARM_CTRL_OK && flexarm_ctrl_step(&spare, INFINITY, 0, 0) == 0 &&
            flexarm_ctrl_status(&spare) == FLEXARM_CTRL_ENONFINITE,
        "an infinite sample");
  check(flexarm_f_ctrl_init(&f, pf, 0, (float)y0a) == FLEXARM_CTRL_EARG, "float init(Ts = 0)");

  /* 4. no heap */
  check(heap_calls == heap_before, "no heap call from init or step");
  printf("%d checks passed, %d failed, %ld heap calls\n", passed, failed, heap_calls - heap_before);
  return failed ? 1 : 0;
}
