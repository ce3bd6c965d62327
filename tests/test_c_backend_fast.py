"""The C fast path's cheaper signals and Adams copies against the paths they replace: the same bits.

* CasADi's fmax and fmin helpers computed inline (c_backend.inline_min_max) give libm's result for
  every pair of special values;
* the continuous loop's split signals (flexarm_mc_vc: v, v_cmd; flexarm_mc_ref: y_r, e = x1 - y_r
  formed in C) and the RHS's own v_cmd (the step ends' limit check) are flexarm_mc_out's, bit for
  bit, in the compiled library;
* the Adams core's AVX2 copies (target_clones) give the default copy's run, bit for bit.
"""

import ctypes
import platform
import subprocess

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.simulation import c_backend as cb
from flexarm_sym.simulation import compiled

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")

VALUES = "0.0, -0.0, 1.0, -1.0, 2.5, -2.5, 1e-310, -1e-310, 1e300, -1e300, INFINITY, -INFINITY, NAN, -NAN"


def test_the_inline_min_and_max_are_libms_for_every_pair(tmp_path):
    code = cb.inline_min_max("".join(f"{old}\n" for old in cb.MIN_MAX_INLINE))
    assert "fmax(x, y)" not in code and "fmin(x, y)" not in code  # both replaced
    mx, mn = (line.split("return ")[1].split(";")[0] for line in code.splitlines())
    src = tmp_path / "mm.c"
    src.write_text(f"""#include <math.h>
#include <stdio.h>
#include <string.h>
static double mx(double x, double y) {{ return {mx}; }}
static double mn(double x, double y) {{ return {mn}; }}
int main(void) {{
  volatile double v[] = {{{VALUES}}};
  int n = sizeof v / sizeof v[0], i, j, bad = 0;
  for (i = 0; i < n; ++i)
    for (j = 0; j < n; ++j) {{
      double r[4] = {{fmax(v[i], v[j]), mx(v[i], v[j]), fmin(v[i], v[j]), mn(v[i], v[j])}};
      bad += isnan(r[0]) ? !isnan(r[1]) : memcmp(&r[0], &r[1], 8) != 0;
      bad += isnan(r[2]) ? !isnan(r[3]) : memcmp(&r[2], &r[3], 8) != 0;
    }}
  printf("%d\\n", bad);
  return 0;
}}
""")
    exe = tmp_path / "mm"
    # -fno-builtin: libm's fmax and fmin themselves, as CasADi's helpers call them at -O2
    cmd = [*(compiled.find_compiler() or "cc").split(), "-O2", "-fno-builtin", str(src), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    assert subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.strip() == "0"


def test_the_study_code_has_both_helpers_inline():
    s = fa.designed_settings()
    fns = cb.study_functions(s, cb.build_model(s))
    code = cb.inline_min_max(compiled.source("flexarm_mc", fns))
    assert code.count("inline (flexarm_sym)") == 2  # this CasADi's helpers are the ones replaced


def _call(lib, name, args, n_out):
    """flexarm_mc_<name>(args) -> its outputs, through the compiled library's CasADi entry point."""
    fn = getattr(lib.cdll, name)
    fn.restype = ctypes.c_int
    arrays = [np.ascontiguousarray(np.atleast_1d(np.asarray(a, dtype=float))) for a in args]
    outs = [np.zeros(k) for k in n_out]
    arg = (ctypes.c_void_p * 16)(*[a.ctypes.data for a in arrays])
    res = (ctypes.c_void_p * 16)(*[o.ctypes.data for o in outs])
    iw, w = np.zeros(4096, dtype=np.int64), np.zeros(65536)
    assert fn(arg, res, iw.ctypes.data, w.ctypes.data, 0) == 0
    return outs


@pytest.mark.parametrize("bias", [0.0, 1e-4])
def test_the_split_signals_and_the_rhs_v_cmd_are_flexarm_mc_outs_bits(bias):
    s = fa.designed_settings().replace({"sensor.y_bias": bias})
    lib = cb.library(s, method="adams")
    assert lib is not None and [f.name() for f in lib.functions] == [
        "flexarm_mc_rhs",
        "flexarm_mc_ref",
        "flexarm_mc_vc",
        "flexarm_mc_out",
    ]
    q = cb.parameter_vector(s)[list(lib.free)]
    x0 = np.asarray(lib.model.initial_state_function(cb.parameter_vector(s))).ravel()
    rng = np.random.default_rng(5)
    for k in range(200):
        X = x0 * (1 + 0.5 * rng.normal(size=x0.size)) + 0.1 * rng.normal(size=x0.size)
        t = float(rng.uniform(0, 20)) if k else 5.0
        dx, v_cmd = _call(lib, "flexarm_mc_rhs", [t, X, q], [cb.N_STATES, 1])
        (out,) = _call(lib, "flexarm_mc_out", [t, X, q, bias], [3])
        (vc,) = _call(lib, "flexarm_mc_vc", [t, X, q, bias], [2])
        (y_r,) = _call(lib, "flexarm_mc_ref", [t, q], [1])
        assert np.array_equal(v_cmd, out[2:]) and np.array_equal(vc, out[1:])
        assert np.array_equal(X[0] - y_r, out[:1])
        assert np.all(np.isfinite(dx))


@pytest.mark.skipif(platform.machine() != "x86_64", reason="the clones are built on x86-64 only")
def test_the_adams_clones_give_the_default_copys_bits():
    s = fa.designed_settings().replace({"simulation.t_final": 20.0})
    cloned = cb.library(s, method="adams")
    single = cb._build_library(s, (), "adams", "#define ADAMS_NO_CLONES 1\n")
    assert cloned is not None and single is not None and cloned.path != single.path
    for extra in ({}, {"simulation.current_limit": 5.0}, {"simulation.state_limit": 15.0}):
        run = s.replace(extra)
        (y1, o1), (y2, o2) = (cb.trajectory(run, lib, 1e-5, 1e-7) for lib in (cloned, single))
        assert np.array_equal(y1, y2, equal_nan=True)
        assert np.array_equal(o1[: cb.WALL_S], o2[: cb.WALL_S], equal_nan=True)


@pytest.mark.parametrize("method", ["adams", "dp54"])
def test_y_alone_is_the_monte_carlo_runs_y_bit_for_bit_and_still_stops_at_a_limit(method):
    """The bench's task (trajectory(metrics=False): x1 on the grid, no signals there) takes the same
    steps as the Monte Carlo's run, so its y is that run's, bit for bit; its limits are the
    states' at the grid times and v_cmd's at the steps' ends, so a run that leaves |v_cmd| <= 1e10 V
    (the designed preset with the paper's gains, 2.18 s) stops at the voltage limit as well, within
    1 ms (simulate's grid step) of the full run's stop."""
    from flexarm_sym.report.figures import SWEEP

    for over, t_final in (({}, 4.0), ({"controller.c": list(SWEEP["e1"])}, 3.0)):
        s = fa.designed_settings().replace(over | {"simulation.t_final": t_final})
        lib = cb.library(s, method=method)
        y_all, full = cb.trajectory(s, lib, metrics=True)
        y_only, alone = cb.trajectory(s, lib, metrics=False)
        np.testing.assert_array_equal(y_only[np.isfinite(y_all)], y_all[np.isfinite(y_all)])
        assert alone[cb.N_RHS] <= full[cb.N_RHS] and alone[cb.STATUS] == full[cb.STATUS]
        assert alone[cb.REASON] == full[cb.REASON] and abs(alone[cb.T_STOP] - full[cb.T_STOP]) <= 1e-3
        if over:
            assert cb._STATUS[int(full[cb.STATUS])] == "diverged" and 2.1 < full[cb.T_STOP] < 2.3
