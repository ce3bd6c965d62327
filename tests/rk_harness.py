"""The C harness tests/test_rk_pairs.py and tests/test_adams.py share: the specialised build's
rollout loop (flexarm_rk_rollout.h) around a stand-in flexarm_spec_rhs, x' = A x plus a step of
height JUMP at t = T_JUMP in x1' (none by default), built with any of flexarm_rk_core.h's methods."""

import subprocess

import numpy as np

from flexarm_sym.codegen.codegen import HAND_WRITTEN_DIR
from flexarm_sym.simulation import compiled

# the rollout loop of the specialised build around a linear RHS (x' = A x, plus a step of height
# JUMP at t = T_JUMP), h_max from the command line
HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#define RK_N 3
#include "flexarm_rk_core.h"
static double A[RK_N][RK_N], JUMP, T_JUMP;
static int flexarm_spec_rhs(const double** arg, double** res, long long* iw, double* w, int mem) {
  int i, j;
  (void)iw, (void)w, (void)mem;
  for (i = 0; i < RK_N; ++i) {
    res[0][i] = 0;
    for (j = 0; j < RK_N; ++j) res[0][i] += A[i][j] * arg[1][j];
  }
  if (*arg[0] >= T_JUMP) res[0][0] += JUMP;
  return 0;
}
typedef struct {
  double y[RK_N], yn[RK_N], ys[RK_N], k[RK_NK][RK_N];
  const double* arg[2];
  double* res[1];
  long long iw[1];
  double w[1];
  long n_rhs, n_accept, n_reject;
} work;
#define RK_ROLLOUT rollout
#define RK_WORK work
#include "flexarm_rk_rollout.h"
int main(int argc, char** argv) {
  static work wk;
  double X0[RK_N], t_final = atof(argv[1]), dt_out = atof(argv[2]), rtol = atof(argv[3]), atol = atof(argv[4]);
  double h_max = atof(argv[5]);
  long n_out = (long)(t_final / dt_out + 0.5) + 1, k;
  double* out = malloc(sizeof(double) * RK_N * (size_t)n_out);
  int i, rc;
  if (argc != 8 + RK_N * RK_N + RK_N) return 2;
  JUMP = atof(argv[6]);
  T_JUMP = atof(argv[7]);
  for (i = 0; i < RK_N * RK_N; ++i) A[i / RK_N][i % RK_N] = atof(argv[8 + i]);
  for (i = 0; i < RK_N; ++i) X0[i] = atof(argv[8 + RK_N * RK_N + i]);
  rc = rollout(&wk, 0, X0, t_final, dt_out, rtol, atol, h_max, out, n_out);
  printf("%d %ld %ld %ld\n", rc, wk.n_rhs, wk.n_accept, wk.n_reject);
  for (k = 0; k < n_out * RK_N; ++k) printf("%.17g\n", out[k]);
  free(out);
  return 0;
}
"""

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-ffp-contract=off"]


def build(folder, name, source=HARNESS, flags=()):
    """``source`` compiled into ``folder/name`` against the package's hand-written C, warnings as errors."""
    (folder / f"{name}.c").write_text(source)
    exe = folder / name
    cmd = [compiled.find_compiler() or "cc", *CFLAGS, *flags, f"-I{HAND_WRITTEN_DIR}", str(folder / f"{name}.c")]
    subprocess.run([*cmd, "-lm", "-o", str(exe)], check=True, capture_output=True, text=True)
    return exe


def rollout(exe, A, x0, t_final, dt_out, rtol, atol, h_max=1.0, jump=0.0, t_jump=1e300):
    """One rollout by the harness ``exe``: return code, evaluations, accepted and rejected steps,
    X on the grid (one row per dt_out)."""
    numbers = [t_final, dt_out, rtol, atol, h_max, jump, t_jump, *np.ravel(A), *x0]
    lines = subprocess.run([str(exe), *(repr(float(v)) for v in numbers)], check=True, capture_output=True, text=True)
    words = lines.stdout.split()
    rc, n_rhs, n_accept, n_reject = map(int, words[:4])
    return rc, n_rhs, n_accept, n_reject, np.array(words[4:], float).reshape(-1, len(x0))
