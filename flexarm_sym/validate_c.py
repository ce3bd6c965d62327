"""Proof in tiers that the compiled C computes what the Python side computes.

1. the library's casadi_real / casadi_int sizes are what ``casadi.external`` expects;
2. every exported function against the CasADi VM at seeded random points;
3. the compiled RK4 rollout against CasADi's cvodes at rtol 1e-10.
"""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from .closed_loop import SLICES
from .codegen import CFLAGS, ROLLOUT_STEPS, compile_shared, exported_functions
from .errors import CodegenError
from .parameters import parameter_vector
from .settings import preset

N_POINTS = 1000


def tier1_sizes(lib: Path) -> dict:
    """casadi_real must be double and casadi_int 8 bytes, or casadi.external reads garbage."""
    so = ctypes.CDLL(str(lib))
    real = so.flexarm_casadi_real_size()
    integer = so.flexarm_casadi_int_size()
    passed = real == 8 and integer == 8
    if not passed:
        raise CodegenError(f"{lib}: casadi_real is {real} bytes and casadi_int {integer}: the loader expects 8 and 8 "
                           "(a float build cannot be loaded as double; regenerate with casadi_real = double)")
    return {"passed": True, "casadi_real_size": real, "casadi_int_size": integer}


def _random_inputs(fn: ca.Function, rng, n: int):
    base = [parameter_vector(preset(name)) for name in ("paper", "designed", "consistent")]
    pts = []
    for i in range(n):
        args = []
        for k in range(fn.n_in()):
            name, size = fn.name_in(k), fn.size_in(k)
            if name == "p":
                p = base[i % 3].copy()
                p *= 1 + 0.05 * rng.standard_normal(p.shape)
                args.append(p)
            elif name in ("X", "X0"):
                x = rng.standard_normal(size)
                x[SLICES["zeta"].start] = rng.uniform(-2, 2)
                args.append(x)
            elif name == "xc":
                x = rng.standard_normal(size)
                x[SLICES["zeta"].start - SLICES["x"].stop] = rng.uniform(-2, 2)
                args.append(x)
            elif name == "dt":
                args.append(np.array(rng.uniform(1e-5, 1e-3)))
            else:
                args.append(rng.uniform(0, 20, size) if name in ("t", "t0") else rng.standard_normal(size))
        pts.append(args)
    return pts


def tier2_functions(lib: Path, seed: int = 20231019, n_points: int = N_POINTS) -> dict:
    """Each exported function, compiled and in the VM, at seeded random points."""
    rng = np.random.default_rng(seed)
    report = {}
    for fn in exported_functions():
        ext = ca.external(fn.name(), str(lib))
        n = max(5, n_points // 100) if fn.name() == "flexarm_rollout" else n_points
        worst_abs = worst_rel = 0.0
        identical = True
        for args in _random_inputs(fn, rng, n):
            a = [np.asarray(v) for v in fn.call(args)]
            b = [np.asarray(v) for v in ext.call(args)]
            for u, w in zip(a, b):
                same = (u == w) | (np.isnan(u) & np.isnan(w))
                identical &= bool(same.all())
                fin = np.isfinite(u) & np.isfinite(w)
                if fin.any():
                    d = np.abs(u[fin] - w[fin])
                    worst_abs = max(worst_abs, float(d.max()))
                    worst_rel = max(worst_rel, float((d / np.maximum(np.abs(u[fin]), 1e-300)).max()))
        report[fn.name()] = {"passed": identical or worst_rel <= 1e-14, "bit_identical": identical,
                             "max_abs_error": worst_abs, "max_rel_error": worst_rel, "n_points": n}
    return {"passed": all(r["passed"] for r in report.values()), "functions": report, "cflags": CFLAGS}


def _compiled_rollout(lib: Path, X0, p, dt: float, n_steps: int) -> np.ndarray:
    rollout = ca.external("flexarm_rollout", str(lib))
    X, t0, rows = np.asarray(X0, float), 0.0, [np.asarray(X0, float)]
    while len(rows) <= n_steps and np.isfinite(X).all():
        out = np.asarray(rollout(t0, X, p, dt))
        rows.extend(out.T)
        X = out[:, -1]
        t0 += ROLLOUT_STEPS * dt
    return np.asarray(rows[: n_steps + 1])


def tier3_rollout(lib: Path, name: str = "designed", t_end: float = 20.0,
                  dts=(1e-3, 5e-4, 2.5e-4, 1.25e-4)) -> dict:
    """Compiled RK4 rollouts at several dt against cvodes at rtol 1e-10 over [0, t_end].

    Reports max |y_C - y_cvodes| per dt (the error-versus-dt table) and passes when the
    smallest dt is within 1e-6. The reference ends early if cvodes itself gives up.
    """
    from .simulation import simulate
    s = preset(name).replace({"simulation.rtol": 1e-10, "simulation.atol": 1e-12,
                              "simulation.dt_out": min(dts)})
    ref = simulate(s, t_final=t_end)
    p = parameter_vector(s)
    table = []
    for dt in dts:
        n = int(round(ref.t[-1] / dt))
        stride = int(round(dt / min(dts)))
        traj = _compiled_rollout(lib, ref.X[0], p, dt, n)
        y_ref = ref.X[::stride, 0][: len(traj)]
        y_c = traj[: len(y_ref), 0]
        err = float(np.max(np.abs(y_c - y_ref))) if np.isfinite(y_c).all() else float("inf")
        table.append({"dt": dt, "max_abs_error": err, "n_points": len(y_c)})
    best = table[-1]["max_abs_error"]
    return {"passed": best <= 1e-6, "preset": name, "t_end": float(ref.t[-1]), "table": table,
            "max_abs_error": best, "max_rel_error": best / max(float(np.abs(ref.X[:, 0]).max()), 1e-300),
            "n_points": table[-1]["n_points"], "reference": ref.message}


def tier4_controller(lib: Path, name: str = "designed", t_end: float = 5.0, dts=(1e-3, 5e-4, 2.5e-4),
                     overrides: dict | None = None) -> dict:
    """The deployable controller step closed around the compiled plant step, against the rollout.

    The controller holds y and the reference over a step (it only has samples), so the two
    agree to O(dt): the table shows the error shrinking with dt. (While the voltage limit
    is active the clipped v switches inside a step and the order drops.)
    """
    from .reference import reference
    s = preset(name).replace(overrides or {})
    p = parameter_vector(s)
    ctrl = ca.external("flexarm_controller_step", str(lib))
    plant_step = ca.external("flexarm_plant_step", str(lib))
    init = ca.external("flexarm_initial_state", str(lib))
    ref_f = reference()
    n_x = SLICES["x"].stop
    table = []
    for dt in dts:
        n = int(round(t_end / dt))
        X0 = np.asarray(init(p)).ravel()
        closed = _compiled_rollout(lib, X0, p, dt, n)
        x, xc, err = X0[:n_x].copy(), X0[n_x:].copy(), 0.0
        for k in range(n):
            t = k * dt
            yr, yrd = (float(v) for v in ref_f(t, p))
            v, xc_next = ctrl(t, x[0], yr, yrd, xc, p, dt)
            x = np.asarray(plant_step(t, x, v, p, dt)).ravel()
            xc = np.asarray(xc_next).ravel()
            err = max(err, abs(x[0] - closed[k + 1, 0]))
        table.append({"dt": dt, "max_abs_error": float(err)})
    errs = [r["max_abs_error"] for r in table]
    return {"passed": all(np.isfinite(errs)) and errs[-1] < errs[0], "preset": name, "overrides": overrides or {},
            "t_end": t_end, "table": table,
            "max_abs_error": errs[-1], "n_points": int(round(t_end / dts[-1]))}


def validate(src: Path, tier3_presets=(("designed", 20.0), ("paper", 0.002))) -> dict:
    """Compile ``src/flexarm.c`` with the pinned flags and run the tiers."""
    with tempfile.TemporaryDirectory() as tmp:
        lib = compile_shared(src, Path(tmp))
        result = {"tier1": tier1_sizes(lib), "tier2": tier2_functions(lib)}
        result["tier3"] = [tier3_rollout(lib, name, t_end) for name, t_end in tier3_presets]
        result["tier4"] = tier4_controller(lib)
    result["passed"] = (result["tier1"]["passed"] and result["tier2"]["passed"]
                        and all(r["passed"] for r in result["tier3"]) and result["tier4"]["passed"])
    return result
