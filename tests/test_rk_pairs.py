"""The C fast path's two embedded pairs (flexarm_rk_core.h): Dormand-Prince 5(4) and 8(5,3).

* on linear ODEs with a known solution (expm), through the very loop the specialised build runs
  (flexarm_rk_rollout.h, with a stand-in flexarm_spec_rhs): a non-stiff one, where both meet the
  tolerance on the dense output and the 8th-order pair takes far fewer steps, and a stiff one
  (|lambda| = 1e4), where both stay accurate but their step sits on the stability boundary
  (h |lambda| about 3.3 for DP54, 6.4 for DOP853 on the real axis: docs/speed.md);
* on the designed loop (montecarlo --backend c's library, ``method="dop853"``) against cvodes at
  rtol 1e-10: within the bench's 1e-6 rad at the bench's setting (rtol 1e-4, atol 1e-6) with
  fewer evaluations than DP54 needs at its (rtol 1e-6), and a study's rows with the same
  statuses and verdicts as the Python path.
"""

import subprocess

import numpy as np
import pytest
from rk_harness import HARNESS, build, rollout
from scipy.linalg import expm

import flexarm_sym as fa
from flexarm_sym.codegen.codegen import HAND_WRITTEN_DIR
from flexarm_sym.simulation import c_backend as cb
from flexarm_sym.simulation import compiled
from flexarm_sym.simulation import montecarlo as mc

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rk")
    return {m: build(folder, m, HARNESS, f) for m, f in (("dp54", []), ("dop853", ["-DFLEXARM_RK_DOP853"]))}


def run(exe, A, x0, t_final, dt_out, rtol, atol):
    rc, n_rhs, n_accept, n_reject, X = rollout(exe, A, x0, t_final, dt_out, rtol, atol)
    t = np.arange(len(X)) * dt_out
    exact = np.array([expm(A * tk) @ x0 for tk in t])
    return rc, n_rhs, n_accept, n_reject, float(np.max(np.abs(X - exact)))


NONSTIFF = np.array([[0.0, 1.0, 0.0], [-100.0, -0.2, 0.0], [0.5, 0.0, -1.0]])  # a 1.6-Hz oscillator, a decay
STIFF = np.array([[-1.0, 0.0, 0.0], [1e3, -1e4, 0.0], [0.0, 1.0, -10.0]])  # |lambda| = 1, 10, 1e4
X0 = [1.0, 0.0, 1.0]


@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_both_pairs_follow_a_non_stiff_linear_ode_on_their_dense_output(harness, rtol):
    """5 s of the oscillator against expm on a 10-ms grid: both within 100 rtol (the global error
    of a local test), and the 8th-order pair in fewer than half of DP54's steps."""
    r54 = run(harness["dp54"], NONSTIFF, X0, 5.0, 0.01, rtol, rtol / 100)
    r853 = run(harness["dop853"], NONSTIFF, X0, 5.0, 0.01, rtol, rtol / 100)
    for rc, _, _, _, err in (r54, r853):
        assert rc == 0 and err < 100 * rtol, (r54, r853)
    assert r853[2] < r54[2] / 2, (r54, r853)
    assert r853[1] < r54[1], (r54, r853)  # evaluations too, the dense output's three per step included


def test_on_a_stiff_linear_ode_both_stay_accurate_with_the_step_on_the_stability_boundary(harness):
    """|lambda| = 1e4 over 1 s at a loose tolerance: the accuracy would allow long steps, the
    explicit pairs' stability regions do not (h |lambda| <= 3.31 for DP54, 6.39 for DOP853), so
    the steps number about 1e4 / 3.3 and 1e4 / 6.4; the solution is still right."""
    r54 = run(harness["dp54"], STIFF, X0, 1.0, 0.01, 1e-4, 1e-6)
    r853 = run(harness["dop853"], STIFF, X0, 1.0, 0.01, 1e-4, 1e-6)
    for rc, _, _, _, err in (r54, r853):
        assert rc == 0 and err < 1e-3, (r54, r853)
    assert 1e4 / 3.4 < r54[2] < 2 * 1e4 / 3.3, r54
    assert 1e4 / 6.5 < r853[2] < 2 * 1e4 / 6.4, r853


def test_dop853_on_the_designed_loop_meets_the_bench_accuracy_with_fewer_evaluations(designed_20s):
    """The bench's setting of each pair (the loosest rung of its ladder within 1e-6 rad: rtol 1e-4
    for DOP853, 1e-6 for DP54, measured 2.4e-7 and 4.7e-7 rad): DOP853 with about 43 000 RHS
    evaluations against DP54's 62 353."""
    s, y_ref = designed_20s
    lib8, lib5 = cb.library(s, method="dop853"), cb.library(s)
    assert lib8 is not None and lib5 is not None and lib8.method == "dop853" and lib5.method == "dp54"
    y8, o8 = cb.trajectory(s, lib8, 1e-4, 1e-6)
    y5, o5 = cb.trajectory(s, lib5, 1e-6, 1e-8)
    assert o8[cb.STATUS] == 0 and o5[cb.STATUS] == 0
    assert np.max(np.abs(y8 - y_ref)) <= 1e-6 and np.max(np.abs(y5 - y_ref)) <= 1e-6
    assert o8[cb.N_RHS] < 0.8 * o5[cb.N_RHS], (o8[cb.N_RHS], o5[cb.N_RHS])


@pytest.mark.parametrize("method", ["dp54", "dop853", "adams"])
def test_a_study_on_each_method_has_the_python_paths_statuses_and_verdicts(method):
    """Each montecarlo.c_method, as the study picks it (sample_rows), against the Python path."""
    base = mc.study_base(
        fa.designed_settings().replace(
            {
                "montecarlo.n": 6,
                "montecarlo.spread": 0.2,
                "montecarlo.seed": 7,
                "simulation.t_final": 6.0,
                "montecarlo.c_method": method,
            }
        )
    )
    batch = cb.sample_rows(base, list(range(6)), 1)
    assert batch is not None
    rows = [r for r, _, _ in batch]
    assert cb.library(base, method=method).method == method
    python = [mc.run_sample(base, i)[0] for i in range(6)]
    assert [(r["status"], r["tracks"]) for r in rows] == [(r["status"], r["tracks"]) for r in python]


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="dp54, dop853, adams"):
        cb.library(fa.designed_settings(), method="rk4")


@pytest.mark.parametrize("method", ["dp54", "dop853", "adams"])
def test_the_driver_is_built_from_the_package_alone(method):
    """flexarm_mc.c with flexarm_rk_core.h and the three cores pasted from the package's data (what
    an installed wheel holds, tests/test_layout.py): no include of the package's headers is left."""
    code = cb._driver_source(method)
    assert '#include "flexarm_' not in code
    assert ("#define FLEXARM_RK_DOP853" in code) == (method == "dop853")
    assert ("#define FLEXARM_RK_ADAMS" in code) == (method == "adams")
    assert "static int dop853_attempt" in code and "static int dp54_attempt" in code
    assert "static int adams_attempt" in code


STEP_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#define RK_N 3
#include "flexarm_rk_core.h"
static double A[RK_N][RK_N];
static int rhs(void* ctx, double t, const double* x, double* dx) {
  int i, j;
  (void)ctx;
  for (i = 0; i < RK_N; ++i) {
    dx[i] = 0;
    for (j = 0; j < RK_N; ++j) dx[i] += A[i][j] * x[j];
  }
  dx[2] += cos(3 * t); /* non-autonomous: the stages' nodes c_i count too */
  return 0;
}
int main(int argc, char** argv) {
  static double k[RK_NK][RK_N];
  double y[RK_N], yn[RK_N], ys[RK_N], o[RK_N], h = atof(argv[1]), rtol = atof(argv[2]), atol = atof(argv[3]), err;
  const double th[4] = {0.1, 0.37, 0.5, 0.9};
  int i, j;
  (void)rk_clip, (void)rk_next_h;
  if (argc != 4 + RK_N * RK_N + RK_N) return 2;
  for (i = 0; i < RK_N * RK_N; ++i) A[i / RK_N][i % RK_N] = atof(argv[4 + i]);
  for (i = 0; i < RK_N; ++i) y[i] = atof(argv[4 + RK_N * RK_N + i]);
  rhs(NULL, 0, y, k[0]);
  if (rk_attempt(rhs, NULL, 0, h, y, k, ys, yn, rtol, atol, &err)) return 3;
  if (rk_prepare_dense(rhs, NULL, 0, h, y, yn, k, ys)) return 3;
  printf("%.17g\n", err);
  for (i = 0; i < RK_N; ++i) printf("%.17g\n", yn[i]);
  for (j = 0; j < 4; ++j) {
    rk_dense(y, yn, k, h, th[j], o);
    for (i = 0; i < RK_N; ++i) printf("%.17g\n", o[i]);
  }
  return 0;
}
"""


def test_one_dop853_step_is_scipys_step_error_norm_and_dense_output(tmp_path):
    """One step of flexarm_dop853_core.h against SciPy's DOP853 (the reference the coefficients
    come from: rk_step on its tables, its _estimate_error_norm, its Dop853DenseOutput) on a
    linear ODE with a forcing term: the 8th-order solution, the error norm that combines the 5th- and 3rd-order
    estimates and the 7th-order dense output at four points agree to rounding. The end-to-end
    tests above cannot see a wrong 3rd-order estimate (it only enters the denominator) nor a
    slightly wrong dense coefficient; this one does."""
    from scipy.integrate._ivp import dop853_coefficients as dc
    from scipy.integrate._ivp.rk import DOP853, Dop853DenseOutput, rk_step

    (tmp_path / "step.c").write_text(STEP_HARNESS)
    exe = tmp_path / "step"
    cmd = [compiled.find_compiler() or "cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-DFLEXARM_RK_DOP853"]
    cmd += ["-ffp-contract=off", f"-I{HAND_WRITTEN_DIR}", str(tmp_path / "step.c"), "-lm", "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    A, y0 = NONSTIFF, np.array(X0)
    for h, rtol, atol in ((0.05, 1e-6, 1e-8), (0.2, 1e-3, 1e-5)):
        args = [str(exe), *(repr(float(v)) for v in (h, rtol, atol, *np.ravel(A), *y0))]
        out = np.array(subprocess.run(args, check=True, capture_output=True, text=True).stdout.split(), float)
        err, yn, dense = out[0], out[1:4], out[4:].reshape(4, 3)

        def fun(t, x):
            return A @ x + np.array([0.0, 0.0, np.cos(3 * t)])

        K = np.zeros((dc.N_STAGES_EXTENDED, 3))
        y_new, f_new = rk_step(fun, 0.0, y0, fun(0.0, y0), h, dc.A[:12, :12], dc.B, dc.C[:12], K[:13])
        solver = DOP853(fun, 0.0, y0, 1.0)
        scale = atol + np.maximum(np.abs(y0), np.abs(y_new)) * rtol
        ref_err = solver._estimate_error_norm(K[:13], h, scale)
        for s in range(13, 16):
            K[s] = fun(dc.C[s] * h, y0 + h * K[:s].T @ dc.A[s, :s])
        F = np.empty((dc.INTERPOLATOR_POWER, 3))
        delta = y_new - y0
        F[0], F[1], F[2] = delta, h * K[0] - delta, 2 * delta - h * (f_new + K[0])
        F[3:] = h * dc.D @ K
        ref_dense = Dop853DenseOutput(0.0, h, y0, F)(h * np.array([0.1, 0.37, 0.5, 0.9])).T
        assert np.allclose(yn, y_new, rtol=1e-14, atol=1e-15), (yn, y_new)
        assert err == pytest.approx(ref_err, rel=1e-12), (err, ref_err)
        assert np.allclose(dense, ref_dense, rtol=1e-13, atol=1e-15), (dense, ref_dense)
