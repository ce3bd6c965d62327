"""The C fast path's Adams-Bashforth-Moulton PECE method (flexarm_adams_core.h, ``method="adams"``).

* on a non-stiff linear ODE with a known solution (expm), through the very loop the specialised
  build runs (flexarm_rk_rollout.h, a stand-in flexarm_spec_rhs): the tolerance met on the dense
  output (the corrector's interpolating polynomial) in fewer evaluations than either pair;
* the order of convergence: with the order capped at q (ADAMS_ORDER_MAX) and the step held at
  h_max, the global error falls as h^(q + 1) (the predictor of order q, the corrector of q + 1:
  Shampine and Gordon's "order q");
* the coefficients: g(1 .. k + 1) of a variable-step history against the integrals that define
  them (Newton's form of the interpolating polynomial), the constant-step ones against the
  Adams-Bashforth coefficients, and the error constants against the exact |gamma*_j|;
* a discontinuous forcing: the error test fails in a row, the method restarts at order 1 and
  passes the jump with the solution right;
* on the designed loop against cvodes at rtol 1e-10: within the bench's 1e-6 rad at rtol 1e-5,
  with fewer than half of DOP853's evaluations at its rtol 1e-4; a study's statuses and verdicts
  are the Python path's.
"""

import re
import subprocess
from fractions import Fraction

import numpy as np
import pytest
from rk_harness import HARNESS, build, rollout
from scipy.linalg import expm

from flexarm_sym.codegen.codegen import HAND_WRITTEN_DIR
from flexarm_sym.simulation import c_backend as cb
from flexarm_sym.simulation import compiled

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")


# the core alone: its coefficients for a given history, and its error constants
COEFFICIENTS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#define ADAMS_N 1
#include "flexarm_adams_core.h"
int main(int argc, char** argv) {
  adams_state s;
  double h;
  int i, K;
  (void)adams_clip, (void)adams_begin, (void)adams_attempt, (void)adams_next_h, (void)adams_prepare_dense;
  (void)adams_dense;
  if (argc < 3) return 2;
  K = atoi(argv[1]);
  h = atof(argv[2]);
  if (argc != 3 + K - 1 || K < 1 || K > ADAMS_KMAX) return 2;
  memset(&s, 0, sizeof s);
  s.g[1] = 1, s.g[2] = 0.5, s.sig[1] = 1;
  s.k = K, s.kold = K, s.hold = -1; /* a step other than the last: everything anew */
  for (i = 1; i < K; ++i) s.psi[i] = atof(argv[2 + i]); /* t_n - t_(n-i) */
  adams_coefficients(&s, h);
  for (i = 1; i <= K + 1; ++i) printf("%.17g\n", s.g[i]);
  for (i = 1; i <= 13; ++i) printf("%.17g\n", adams_gstr[i]);
  return 0;
}
"""


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    folder = tmp_path_factory.mktemp("adams")
    exes = {m: build(folder, m, HARNESS, f) for m, f in (("dp54", []), ("dop853", ["-DFLEXARM_RK_DOP853"]))}
    exes["adams"] = build(folder, "adams", HARNESS, ["-DFLEXARM_RK_ADAMS"])
    for q in (1, 2, 3, 4):
        exes[f"adams{q}"] = build(folder, f"adams{q}", HARNESS, ["-DFLEXARM_RK_ADAMS", f"-DADAMS_ORDER_MAX={q}"])
    exes["coefficients"] = build(folder, "coefficients", COEFFICIENTS)
    return exes


NONSTIFF = np.array([[0.0, 1.0, 0.0], [-100.0, -0.2, 0.0], [0.5, 0.0, -1.0]])  # a 1.6-Hz oscillator, a decay
X0 = [1.0, 0.0, 1.0]


def exact(t):
    return np.array([expm(NONSTIFF * tk) @ X0 for tk in t])


@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_adams_follows_a_non_stiff_linear_ode_on_its_dense_output(harness, rtol):
    """5 s of the oscillator on a 10-ms grid against expm: within 100 rtol, the bound the pairs'
    test uses (a local error test per step, ~500 steps: measured 58 rtol at 1e-6, 38 at 1e-9), in
    fewer evaluations than DOP853 (measured 457 against 799 at 1e-6) and DP54."""
    t = np.arange(501) * 0.01
    res = {m: rollout(harness[m], NONSTIFF, X0, 5.0, 0.01, rtol, rtol / 100) for m in ("adams", "dop853", "dp54")}
    rc, n_rhs, n_accept, _, X = res["adams"]
    assert rc == 0 and X.shape == (501, 3)
    assert np.max(np.abs(X - exact(t))) < 100 * rtol
    assert n_rhs <= 2 * n_accept + 2 * res["adams"][3] + 1  # two evaluations a step (PECE), at most
    assert n_rhs < res["dop853"][1] and n_rhs < res["dp54"][1], {m: r[:4] for m, r in res.items()}


@pytest.mark.parametrize("q", [1, 2, 3, 4])
def test_the_order_of_convergence_is_q_plus_one(harness, q):
    """The order capped at q, the tolerance loose (rtol = atol = 1: no step is rejected) and the
    step held at h_max = 4, 2, 1 ms (the start's doubling steps from 1e-5 s aside): the error at
    t = 2 s falls by 2^(q + 1) per halving, within 0.3 (measured 2.02, 2.99, 4.05, 4.97)."""
    errors = []
    for h_max in (0.004, 0.002, 0.001):
        rc, _, n_accept, n_reject, X = rollout(harness[f"adams{q}"], NONSTIFF, X0, 2.0, 2.0, 1.0, 1.0, h_max)
        assert rc == 0 and n_reject == 0 and 2.0 / h_max <= n_accept <= 2.0 / h_max + 20
        errors.append(np.max(np.abs(X[-1] - exact([2.0])[0])))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - (q + 1)) < 0.3), (errors, orders)


def _gamma(star: bool) -> list[Fraction]:
    """The Adams-Bashforth (gamma_j) or Adams-Moulton (gamma*_j) coefficients of the backward
    differences, j = 0 .. 13, from their generating functions' recurrences."""
    g = [Fraction(1)]
    for j in range(1, 14):
        g.append((0 if star else 1) - sum(g[j - m] / (m + 1) for m in range(1, j + 1)))
    return g


def _g_exact(h: float, psi: list[float]) -> list[float]:
    """g(i) = (1/h) int_0^h c_i(s) ds, i = 1 .. K + 1, with t_n = 0, t_(n-j) = -psi(j) and
    c_i(s) = prod_{j=0}^{i-2} (s - t_(n-j)) / prod_{j=1}^{i-1} (h - t_(n+1-j)) (Shampine and
    Gordon's predictor in Newton's form; g(K + 1) is the corrector's)."""
    nodes = [0.0] + [-p for p in psi]  # t_n, t_(n-1), ...
    out = []
    for i in range(1, len(psi) + 3):
        poly = np.polynomial.Polynomial([1.0])
        for j in range(i - 1):
            poly = poly * np.polynomial.Polynomial([-nodes[j], 1.0]) / (h - ([h] + nodes)[j + 1])
        integral = poly.integ()
        out.append((integral(h) - integral(0.0)) / h)
    return out


def _coefficients(exe, K: int, h: float, psi: list[float]) -> tuple[np.ndarray, np.ndarray]:
    words = subprocess.run([str(exe), str(K), repr(h), *map(repr, psi)], check=True, capture_output=True, text=True)
    v = np.array(words.stdout.split(), float)
    return v[: K + 1], v[K + 1 :]


@pytest.mark.parametrize("K", [1, 2, 3, 5, 8, 12])
def test_the_variable_step_coefficients_are_the_integrals_that_define_them(harness, K):
    """g(1 .. K + 1) for a history of uneven steps (ratios 0.5 .. 2) against the integrals of
    Newton's basis, to 1e-12 relative (rounding of a dozen products and sums): a wrong alpha,
    beta, v or w would be off by far more."""
    rng = np.random.default_rng(K)
    steps = 1e-3 * rng.uniform(0.5, 2.0, K)
    h, psi = float(steps[0]), list(np.cumsum(steps[1:]))  # psi(i) = t_n - t_(n-i)
    g, _ = _coefficients(harness["coefficients"], K, h, [float(p) for p in psi][: K - 1])
    np.testing.assert_allclose(g, _g_exact(h, psi[: K - 1]), rtol=1e-12, atol=0)


def test_the_constant_step_coefficients_are_adams_bashforths_and_the_error_constants_exact(harness):
    """At a constant step h, g(i) = gamma_(i-1) (1, 1/2, 5/12, 3/8, 251/720, ...); the table of
    |gamma*_j| (j = 1 .. 13: 1/2, 1/12, 1/24, 19/720, ...) is the exact one to 1e-15."""
    h = 0.01
    g, gstr = _coefficients(harness["coefficients"], 12, h, [h * i for i in range(1, 12)])
    gamma, gamma_star = _gamma(False), _gamma(True)
    np.testing.assert_allclose(g, [float(x) for x in gamma[:13]], rtol=1e-13)
    np.testing.assert_allclose(gstr, [abs(float(x)) for x in gamma_star[1:14]], rtol=1e-15)
    assert gstr[3] == pytest.approx(19 / 720) and g[4] == pytest.approx(251 / 720)


def test_a_jump_in_the_forcing_restarts_the_method_and_is_passed_accurately(harness):
    """x1' = -x1 + 5 u(t - 1.2345) (x2, x3 at rest): f jumps by 5 inside a step, the error test
    fails in a row (halving the step does not cure an O(h) jump), the third failure restarts at
    order 1 and the start phase (doubling back); the solution on the grid stays within 1e-5 of
    the exact one (rtol 1e-7, atol 1e-9) and the pass costs fewer than 150 evaluations more than
    the same run without the jump. Measured: 22 rejections (a trace of the core showed four
    restarts on the way to the jump, the step from 0.05 s down to 1.5e-7 s), 253 evaluations
    against 145, 8.8e-8 from the exact solution."""
    A = np.diag([-1.0, -1.0, -1.0])
    t0, jump = 1.2345, 5.0
    x0 = [1.0, 0.0, 0.0]
    rc, n_rhs, n_accept, n_reject, X = rollout(harness["adams"], A, x0, 3.0, 0.01, 1e-7, 1e-9, 0.05, jump, t0)
    t = np.arange(301) * 0.01
    x1 = np.exp(-t) + np.where(t >= t0, jump * (1 - np.exp(-(t - t0))), 0.0)
    assert rc == 0
    assert np.max(np.abs(X[:, 0] - x1)) < 1e-5
    assert n_reject >= 3  # at the jump, in a row
    _, n_smooth, _, n_reject_smooth, _ = rollout(harness["adams"], A, x0, 3.0, 0.01, 1e-7, 1e-9, 0.05)
    assert n_rhs - n_smooth < 150, (n_rhs, n_smooth, n_reject, n_reject_smooth)


def test_the_header_declares_no_coefficient_by_hand_that_the_test_does_not_check():
    """The only coefficient table of flexarm_adams_core.h is adams_gstr (checked above): the
    method's other coefficients are computed from the steps (adams_two holds 2^j, adams_inv 1 / i)."""
    text = (HAND_WRITTEN_DIR / "flexarm_adams_core.h").read_text()
    tables = re.findall(r"static const double (\w+)\[", text)
    assert tables == ["adams_gstr", "adams_two", "adams_inv"]
    two = re.search(r"adams_two\[14\] = \{([^}]*)\}", text)
    assert two is not None and [float(x) for x in two[1].split(",")] == [2.0**i for i in range(14)]
    inv = re.search(r"adams_inv\[15\] = \{([^}]*)\}", text)
    assert inv is not None
    entries = [x.strip() for x in inv[1].split(",")]
    assert entries == ["0"] + [f"1.0 / {i}" for i in range(1, 15)]


def test_adams_on_the_designed_loop_meets_the_bench_accuracy_with_a_fifth_of_dop853s_evaluations(designed_20s):
    """The bench's rung for the Adams method (rtol 1e-5, atol 1e-7: the loosest within 1e-6 rad;
    measured 6.2e-7 rad from cvodes at rtol 1e-10, and 2.9e-6 at rtol 1e-4) with about 8 100
    evaluations against DOP853's 42 883 at its rung (rtol 1e-4)."""
    s, y_ref = designed_20s
    lib, lib8 = cb.library(s, method="adams"), cb.library(s, method="dop853")
    assert lib is not None and lib8 is not None and lib.method == "adams"
    y, o = cb.trajectory(s, lib, 1e-5, 1e-7)
    y8, o8 = cb.trajectory(s, lib8, 1e-4, 1e-6)
    assert o[cb.STATUS] == 0 and o8[cb.STATUS] == 0
    assert np.max(np.abs(y - y_ref)) <= 1e-6
    assert o[cb.N_RHS] < 0.5 * o8[cb.N_RHS], (o[cb.N_RHS], o8[cb.N_RHS])
    # evaluations, steps and rejections are counted as for the pairs: two a step, one a rejection
    assert o[cb.N_RHS] == 1 + 2 * (o[cb.N_STEPS] - o[cb.N_REJECT]) + o[cb.N_REJECT]


def test_the_grid_times_interpolate_only_the_states_the_signals_read_with_the_same_answers(designed_20s):
    """At a grid time the C fast path interpolates only the states flexarm_mc_out reads (and x1,
    x5, zeta) when rk_dense_bound says every state is within the state limit (Adams; 17 of 54 on
    the designed loop), else all of them. A state limit of 15 (|X_i| <= 11.8 on the designed run;
    the bound, a sum over the states, exceeds it at about a fifth of the grid times, where the sum
    of |X_i| does) takes the full path there, where 1e12 takes the short one: the same bits,
    running or stopped at a limit."""
    s, _ = designed_20s
    lib = cb.library(s, method="adams")
    assert lib is not None
    out = lib.functions[-1]
    reads = cb.out_reads(out)
    assert 0 < len(reads) < cb.N_STATES
    rng = np.random.default_rng(3)
    X, q = rng.normal(size=cb.N_STATES), np.zeros(out.size1_in(2))
    other = X.copy()
    other[[i for i in range(cb.N_STATES) if i not in reads]] = rng.normal(size=cb.N_STATES - len(reads))
    assert np.array_equal(np.array(out(1.5, X, q, 0.0)), np.array(out(1.5, other, q, 0.0)))
    for extra in ({}, {"simulation.current_limit": 5.0}):
        (y1, o1), (y2, o2) = (
            cb.trajectory(s.replace(extra | {"simulation.state_limit": lim}), lib, 1e-5, 1e-7) for lim in (1e12, 15.0)
        )
        assert o1[cb.STATUS] == o2[cb.STATUS] == (1 if extra else 0)
        assert np.array_equal(y1, y2, equal_nan=True)
        assert np.array_equal(o1[: cb.WALL_S], o2[: cb.WALL_S], equal_nan=True)
