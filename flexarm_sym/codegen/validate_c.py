"""``flexarm validate-c``: checks, as a gate, that the compiled C computes what the Python side computes.

Every check returns a dict with ``check`` (its name), ``passed`` (True, False, or None when
it cannot apply, with the ``reason``), its ``criterion`` and its measurements.
:func:`validate` runs them in order; the run passes when no check failed and at least one
applied. A check whose premise failed is not run (``passed: None``, the reason names the
failed check): nothing else can be read from a library of the wrong real type (tier 1) or
one that does not compute the model (tier 2).

The checks run for the settings of the folder: the presets (the repository's generated/),
or the user's settings a folder was written for (``flexarm codegen --config``; its
``settings_<name>.toml``), or ``--config``.

1. ``tier1_sizes``: casadi_real and casadi_int are 8 bytes, as ``casadi.external`` expects;
2. ``tier2_functions``: every exported function against the CasADi VM at seeded random
   points: bit-identical (a function within 1e-14 relative but not bit for bit is named
   ``within_1e-14_relative``, and passes as that);
3. ``tier3_rollout[name]``: the compiled RK4 rollout against cvodes at rtol 1e-10, applicable
   when the loop has a trajectory to follow over the horizon;
4. ``tier4_controller[name]``: the plain controller API (flexarm_controller.h) closed around
   the compiled plant step against the closed-loop rollout at the same step: the sampled loop
   converges to the continuous one at first order, with a bounded error constant;
5. ``sil_vs_python[name]``: the C SIL against ``flexarm_sym.simulate`` with the same settings
   sampled (sensor offset, encoder, noise from ``measurement_noise``, plant substeps);
6. ``float_vs_double[name]``: the float build's controller against the double build's in the
   SIL run, tracking and voltage;
7. ``sil_sample_period[name]``: the largest sample period that meets the tracking targets,
   with exact y, with encoders and with noise;
8. with a specialised build (``flexarm codegen --specialize``): ``specialized[name]``, it
   against the generic build, and ``spec_rollout[name]``, its C fast path (adaptive
   Dormand-Prince 5(4)) against cvodes, with ``spec_rollout_adams[name]`` (Adams-Bashforth-Moulton
   PECE) and ``spec_rollout_dop853[name]`` (Dormand-Prince 8(5,3)) beside it: every integrator
   of ``montecarlo.c_method``, at the tolerances a Monte Carlo study runs it at.
"""

from __future__ import annotations

import ctypes
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._version import __version__
from ..errors import CodegenError
from ..model.closed_loop import SIGNAL_NAMES, SLICES
from ..model.parameters import parameter_vector
from ..outputs import Record
from ..settings import PRESETS, Settings, preset, settings_hash
from . import c_build
from .codegen import (
    BUILDS,
    CFLAGS,
    N_PLANT,
    ROLLOUT_STEPS,
    TARGET_MAX_ERROR,
    TARGET_RMS_ERROR,
    exported_functions,
    folder_settings,
    hand_written_files,
)

N_POINTS = 1000
DEPLOYED_PRESET = "designed"  # the preset the C controller is validated for deployment with
# the presets the controller-level checks (tier 4, SIL, float) run on in the repository's folder
DEPLOYED_PRESETS = ("designed", "robust")
RECOMMENDED_DT = 2.5e-4  # s: README's recommended step for the designed preset

TIER3_RTOL = 1e-10
TIER3_DTS = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
TIER3_GRID = 1e-3  # s: the errors are compared on this grid (every dt divides it)
# max |y_C - y_cvodes| at the smallest dt: measured 4.9e-9 (designed) and 5.2e-9 rad (robust),
# so 1e-6 rad is a margin of ~200 that no rounding reaches and a lost order of RK4 (1.2e-7 at
# 2.5e-4 s, x16 per doubling) exceeds at once. The consistent preset's loop is stiffer (its
# filters at omega_n = 900): RK4 is not yet converged at 6.25e-5 s (2.7e-5 rad, falling 6x
# per halving), so its gate is 1e-4 rad, a margin of 3.7.
TIER3_TOLERANCE = 1e-6
TIER3_TOLERANCES = {"consistent": 1e-4}

TIER4_DTS = (5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
TIER4_T_END = 5.0
# The controller holds y, the reference and v over a step and the plant holds v: the sampled
# loop converges to the continuous one at first order in dt (second without the voltage
# limit's kinks). Passes when the fitted order of max |dy| against dt is at least
# TIER4_MIN_ORDER and max |dy| <= TIER4_CONSTANT dt at every dt: the error constant, measured
# 2.9-3.9 rad/s (designed) and 2.9-3.9 rad/s (robust) over TIER4_DTS, with a margin of ~2.5.
TIER4_MIN_ORDER = 0.7
TIER4_CONSTANT = 10.0  # rad/s

SIL_PYTHON_T_FINAL = 5.0  # s
SIL_PYTHON_TS = 1e-3  # s
# The C SIL and the Python march evaluate the same Functions in the same order in double (the C
# with -ffp-contract=off): measured bit for bit (0 rad) on designed with a 2^20-count encoder and
# 1e-7 rad noise. A compiler that contracts a*b+c into an FMA in either changes the last bit of
# a step; the loop's sensitivity (dv/dy ~ 1e9 V/rad) then carries it to ~1e-12 rad within 5 s,
# so 1e-9 rad is the gate.
SIL_PYTHON_TOLERANCE = 1e-9  # rad

FLOAT_T_FINAL = 20.0
FLOAT_V_WINDOW_S = 10.0  # s: v is compared on the steady sine, away from the join at 5 s
FLOAT_RMS_TOLERANCE = 0.10  # |RMS_float - RMS_double| <= 10 % of RMS_double
# The voltage: RMS |v_float - v_double| over [FLOAT_V_WINDOW_S, t_final] against what float
# inputs alone cost (the double controller handed y, y_r, y_r' rounded to float: measured 36 V
# on designed, 15 % of its max |v| of 246 V, since the loop's dv/dy is ~1e9 V/rad and float's
# y is good to 6e-8 rad). Passes when the float build costs at most FLOAT_V_FACTOR times that
# (measured 43 V, 1.2 times; 1434 V before the compensated state sum, 40 times).
FLOAT_V_FACTOR = 2.0
FLOAT_V_TARGET = 0.10  # the target, RMS dv <= 10 % of max |v_double|: reported, not gated

SIL_T_FINAL = 20.0
SIL_TS_GRID = (2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3, 8e-3)
SIL_BISECTIONS = 5  # halvings of the bracket around the largest Ts (3 % of it)
SIL_ENCODERS = (2**24, 2**20, 2**16)  # counts per revolution
SIL_NOISE = (1e-7, 1e-6, 1e-5)  # rad, standard deviation, exact encoder, at RECOMMENDED_DT
SIL_SEED = 1


@dataclass(frozen=True)
class ValidationReport(Record):
    """What ``flexarm validate-c`` found (:func:`validate`): each check and the verdict.

    ``to_dict()`` is the JSON of ``flexarm validate-c --json``.
    """

    checks: list[dict[str, Any]]  # each check's dict, in order: check, passed (True/False/None), criterion, reason, ...
    passed: bool  # no check failed and at least one applied
    n_passed: int
    n_failed: int
    n_not_applicable: int
    flexarm_sym_version: str
    settings_sha256: dict[str, str]  # the settings of each preset the checks ran, by name


def _check(name: str, passed, criterion: str, reason: str = "", **data) -> dict:
    return {"check": name, "passed": passed, "criterion": criterion, "reason": reason, **data}


def _not_run(name: str, why: str, **data) -> dict:
    return _check(name, None, "", f"not run: {why}", **data)


def manifest_files(src: Path) -> dict:
    """The C in ``src`` is what its manifests describe: each file's SHA-256 in manifest.json
    (and manifest_f.json when the float build is there) matches the file.

    A C file edited after generation (a changed constant) fails here by name, before the
    tiers below measure what the edit does.

    Parameters
    ----------
    src : Path
        The folder of generated code.

    Returns
    -------
    dict
        The check: ``passed``, ``differ`` (the files whose digest differs or that are missing).
    """
    import hashlib
    import json

    criterion = "every file a manifest lists has the SHA-256 it records"
    differ: list[str] = []
    for build in BUILDS.values():
        path = src / build.manifest
        if build.manifest != BUILDS["double"].manifest and not path.exists():
            continue  # no float build here: float_vs_double says so
        try:
            listed = json.loads(path.read_text())["sha256"]
            items = list(listed.items())
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            return _check(
                "manifest", False, criterion, f"{path} is missing or not a manifest ({exc}): run `flexarm codegen`"
            )
        for name, digest in items:
            file = src / name
            if not file.exists() or hashlib.sha256(file.read_bytes()).hexdigest() != digest:
                differ.append(name)
    reason = (
        f"{', '.join(differ)} differ from the manifest: the C was changed after generation (regenerate with "
        f"`flexarm codegen --out {src}`)"
        if differ
        else ""
    )
    return _check("manifest", not differ, criterion, reason, differ=differ)


def tier1_sizes(lib: Path) -> dict:
    """casadi_real and casadi_int must be 8 bytes, or casadi.external reads garbage.

    Parameters
    ----------
    lib : Path
        A shared library compiled from flexarm.c.

    Returns
    -------
    dict
        ``passed`` False for any other size (e.g. a float build loaded as double).
    """
    so = ctypes.CDLL(str(lib))
    real, integer = so.flexarm_casadi_real_size(), so.flexarm_casadi_int_size()
    passed = real == 8 and integer == 8
    reason = (
        ""
        if passed
        else (
            f"casadi_real is {real} bytes and casadi_int {integer}: casadi.external expects 8 "
            "and 8 (a float build cannot be loaded as double)"
        )
    )
    return _check(
        "tier1_sizes",
        passed,
        "sizeof(casadi_real) == sizeof(casadi_int) == 8",
        reason,
        casadi_real_size=real,
        casadi_int_size=integer,
    )


def _random_inputs(fn: ca.Function, rng, n: int):
    base = [parameter_vector(preset(name)) for name in PRESETS]
    pts = []
    for i in range(n):
        args = []
        for k in range(fn.n_in()):
            name, size = fn.name_in(k), fn.size_in(k)
            if name == "p":
                p = base[i % len(base)].copy()
                p *= 1 + 0.05 * rng.standard_normal(p.shape)
                args.append(p)
            elif name in ("X", "X0", "xc"):
                x = rng.standard_normal(size[0])
                shift = N_PLANT if name == "xc" else 0
                x[SLICES["zeta"].start - shift] = rng.uniform(-2, 2)
                # the sign identifier's evidence within a few evidence times of undecided, where
                # its scale and evidence time act (random O(1) evidence is always decided and held)
                x[SLICES["evidence"].start - shift : SLICES["evidence"].stop - shift] = rng.uniform(0, 2e-3, 2)
                args.append(x)
            elif name == "dt":
                args.append(np.array(rng.uniform(1e-5, 1e-3)))
            else:
                args.append(rng.uniform(0, 20, size) if name in ("t", "t0") else rng.standard_normal(size))
        pts.append(args)
    return pts


def tier2_functions(lib: Path, seed: int = 20231019, n_points: int = N_POINTS) -> dict:
    """Each exported function, compiled and in the VM, at seeded random points.

    Parameters
    ----------
    lib : Path
        The double library.
    seed, n_points : int
        The points (the rollout gets n_points // 100, at least 5).

    Returns
    -------
    dict
        Per function: ``agreement`` (``bit_identical``, ``within_1e-14_relative`` or
        ``differs``), bit_identical, max_abs_error, max_rel_error, n_points; ``passed`` when
        no function differs.
    """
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
        agreement = "bit_identical" if identical else "within_1e-14_relative" if worst_rel <= 1e-14 else "differs"
        report[fn.name()] = {
            "passed": agreement != "differs",
            "agreement": agreement,
            "bit_identical": identical,
            "max_abs_error": worst_abs,
            "max_rel_error": worst_rel,
            "n_points": n,
        }
    failed = [k for k, r in report.items() if not r["passed"]]
    rounding = [k for k, r in report.items() if r["agreement"] == "within_1e-14_relative"]
    return _check(
        "tier2_functions",
        not failed,
        "every exported function equals the CasADi VM at seeded random points: bit for bit, or, named "
        "within_1e-14_relative, to 1e-14 relative (a rounding difference, not bit-identity)",
        f"differs from the VM: {', '.join(failed)}" if failed else "",
        functions=report,
        within_rounding=rounding,
        cflags=CFLAGS,
    )


def _compiled_rollout(lib: Path, X0, p, dt: float, n_steps: int) -> np.ndarray:
    rollout = ca.external("flexarm_rollout", str(lib))
    X, t0, rows = np.asarray(X0, float), 0.0, [np.asarray(X0, float)]
    while len(rows) <= n_steps and np.isfinite(X).all():
        out = np.asarray(rollout(t0, X, p, dt))
        rows.extend(out.T)
        X = out[:, -1]
        t0 += ROLLOUT_STEPS * dt
    return np.asarray(rows[: n_steps + 1])


def _order(dts, errs) -> float:
    """Least-squares slope of log(err) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


def _continuous(settings: Settings) -> Settings:
    """The settings' continuous loop without noise (tiers 3 and 4 and the fast path compare the
    closed-loop RHS, which has no sampling, no encoder and no noise; the sensor's offset stays,
    being an entry of p the RHS reads)."""
    return settings.replace({"controller.sample_period": 0.0, "sensor.resolution": 0.0, "sensor.noise_std": 0.0})


def tier3_rollout(
    lib: Path,
    name: str,
    t_end: float | None = None,
    dts: Sequence[float] = TIER3_DTS,
    settings: Settings | None = None,
) -> dict[str, Any]:
    """Compiled RK4 rollouts at several dt against cvodes at rtol 1e-10 over [0, t_end].

    Applicable when the cvodes reference reaches t_end (the loop has a trajectory within
    its limits to follow); passes when max |y_C - y_cvodes| on the TIER3_GRID grid at the
    smallest dt is at most the tolerance (TIER3_TOLERANCES[name], else TIER3_TOLERANCE).

    Parameters
    ----------
    lib : Path
        The double library.
    name : str
        A preset, or the name of ``settings``.
    t_end : float, optional
        Horizon (default: the settings' simulation.t_final).
    dts : sequence of float
        Steps, each dividing TIER3_GRID.
    settings : Settings, optional
        The settings (default: the preset ``name``); their continuous loop is compared.

    Returns
    -------
    dict
        The check, with the error-versus-dt table (and, per dt, whether the first compiled
        step from X(0) is finite).
    """
    from ..model.model import build_model
    from ..simulation.simulation import simulate

    check = f"tier3_rollout[{name}]"
    base = _continuous(preset(name) if settings is None else settings)
    t_end = base.simulation.t_final if t_end is None else t_end
    grid = min(TIER3_GRID, t_end)
    tolerance = TIER3_TOLERANCES.get(name, TIER3_TOLERANCE) if settings is None else TIER3_TOLERANCE
    s = base.replace({"simulation.rtol": TIER3_RTOL, "simulation.atol": TIER3_RTOL * 1e-2, "simulation.dt_out": grid})
    m = build_model(s)
    p, X0 = m.p, m.initial_state
    zeta_dot0 = float(np.asarray(m.signals(0.0, X0, p)[SIGNAL_NAMES.index("zeta_dot")]).item())
    step = ca.external("flexarm_rk4_step", str(lib))
    first_finite = {dt: bool(np.isfinite(np.asarray(step(0.0, X0, p, dt))).all()) for dt in dts}
    criterion = (
        f"max |y_C - y_cvodes| at dt = {min(dts):g} s <= {tolerance:g} rad, when cvodes (rtol {TIER3_RTOL:g}) "
        f"reaches t = {t_end:g} s"
    )
    ref = simulate(s, t_final=t_end)
    data = {"preset": name, "t_end": t_end, "zeta_dot_0": zeta_dot0, "reference": ref.message, "tolerance": tolerance}
    if ref.status != "ok":
        finite = [f"{dt:g}" for dt, ok in first_finite.items() if ok]
        return _check(
            check,
            None,
            criterion,
            f"no trajectory to follow: the loop itself {ref.message}; zeta'(0) = {zeta_dot0:.3g}, so an "
            f"RK4 stage of dt/2 moves zeta by {min(dts) / 2 * abs(zeta_dot0):.3g} at the smallest dt; "
            f"the compiled first step is finite at dt = {', '.join(finite) or 'none'} of "
            f"{', '.join(f'{dt:g}' for dt in dts)}",
            table=[{"dt": dt, "first_step_finite": first_finite[dt]} for dt in dts],
            **data,
        )
    table = []
    for dt in dts:
        n = int(round(ref.t[ref.n_grid - 1] / dt))
        stride = int(round(grid / dt))
        traj = _compiled_rollout(lib, X0, p, dt, n)[::stride, 0]
        y_ref = ref.X[: ref.n_grid, 0][: len(traj)]
        y_c = traj[: len(y_ref)]
        err = float(np.max(np.abs(y_c - y_ref))) if np.isfinite(y_c).all() and len(y_c) == len(y_ref) else math.inf
        table.append({"dt": dt, "max_abs_error": err, "first_step_finite": first_finite[dt]})
    best = table[-1]["max_abs_error"]
    passed = best <= tolerance
    return _check(
        check,
        passed,
        criterion,
        "" if passed else f"max |y_C - y_cvodes| = {best:.3g} rad at dt = {min(dts):g} s",
        table=table,
        max_abs_error=best,
        n_points=len(y_ref),
        **data,
    )


def _settings(name: str, settings: Settings | None) -> Settings:
    return preset(name) if settings is None else settings


def tier4_controller(
    lib: Path,
    sil: Path,
    work: Path,
    name: str = DEPLOYED_PRESET,
    t_end: float = TIER4_T_END,
    dts: Sequence[float] = TIER4_DTS,
    overrides: dict[str, Any] | None = None,
    settings: Settings | None = None,
    controller_overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The plain controller API closed around the compiled plant step (the SIL program with
    the plant stepped at dt, exact y), against the closed-loop RK4 rollout at the same dt.

    The sampled loop holds y, the reference and v over a step, so the two differ at first
    order: passes when the fitted order of max |dy| over [0, t_end] against dt is at least
    TIER4_MIN_ORDER and max |dy| <= TIER4_CONSTANT dt at every dt.

    Parameters
    ----------
    lib, sil : Path
        The double library and the SIL executable.
    work : Path
        A folder for the p file and the traces.
    name : str
        The preset (or the name of ``settings``).
    t_end : float
        Horizon [s].
    dts : sequence of float
        At least three steps.
    overrides : dict, optional
        Settings overrides (both loops).
    settings : Settings, optional
        Instead of the preset ``name``.
    controller_overrides : dict, optional
        Overrides of the SIL's p only (a controller that is not the loop's: the check must fail).

    Returns
    -------
    dict
        The check with the table of max |dy| and max |dy| / dt per dt, and the fitted order.
    """
    s = _continuous(_settings(name, settings)).replace(overrides or {})
    p = parameter_vector(s)
    params = c_build.write_params(work / f"tier4_{name}.txt", parameter_vector(s.replace(controller_overrides or {})))
    X0 = np.asarray(ca.external("flexarm_initial_state", str(lib))(p)).ravel()
    check = f"tier4_controller[{name}]"
    criterion = (
        f"fitted order of max |y_sampled - y_rollout| over [0, {t_end:g}] s against dt >= {TIER4_MIN_ORDER} and "
        f"max |dy| <= {TIER4_CONSTANT:g} rad/s x dt at each of {len(dts)} steps"
    )
    table = []
    for dt in dts:
        n = int(round(t_end / dt))
        closed = _compiled_rollout(lib, X0, p, dt, n)
        if len(closed) < n + 1 or not np.isfinite(closed[:, 0]).all():
            return _check(
                check,
                None,
                criterion,
                f"no trajectory to follow: the closed-loop RK4 rollout at dt = {dt:g} s is not finite over "
                f"[0, {t_end:g}] s",
                preset=name,
            )
        trace = work / f"tier4_{name}_{dt:g}.csv"
        out = c_build.run_sil(sil, params, t_end, dt, plant_dt=dt, resolution=0.0, trace=trace)
        y = c_build.read_trace(trace)["y"]
        m = min(len(y), len(closed))
        ok = out["status"] == "ok" and m == n
        err = float(np.max(np.abs(y[:m] - closed[:m, 0]))) if ok else math.inf
        table.append({"dt": dt, "max_abs_error": err, "error_over_dt": err / dt})
    errs = [r["max_abs_error"] for r in table]
    order = _order(dts, errs) if all(np.isfinite(errs)) and min(errs) > 0 else math.nan
    constant = max(r["error_over_dt"] for r in table)
    passed = bool(order >= TIER4_MIN_ORDER and constant <= TIER4_CONSTANT)
    return _check(
        check,
        passed,
        criterion,
        "" if passed else f"order {order:.3g}, max |dy| / dt = {constant:.3g} rad/s",
        preset=name,
        overrides=overrides or {},
        t_end=t_end,
        table=table,
        order=order,
        error_constant=constant,
        max_abs_error=errs[-1],
        n_points=int(round(t_end / dts[-1])),
    )


def sil_vs_python(
    sil: Path,
    work: Path,
    name: str = DEPLOYED_PRESET,
    settings: Settings | None = None,
    t_final: float = SIL_PYTHON_T_FINAL,
) -> dict[str, Any]:
    """The C SIL against :func:`flexarm_sym.simulate` with the same settings, sampled.

    Both run the settings' sensor (``sensor.y_bias``, ``sensor.resolution``, the noise of
    :func:`flexarm_sym.simulation.sampled.measurement_noise`, handed to the SIL as a file),
    the controller from its first measurement and the plant by ``plant_substeps`` RK4
    substeps. Sample period: ``controller.sample_period`` if the settings have one, else
    SIL_PYTHON_TS; a setting without noise gets none.

    Parameters
    ----------
    sil, work : Path
        The SIL executable and a scratch folder.
    name : str
        The preset (or the name of ``settings``).
    settings : Settings, optional
        Instead of the preset.
    t_final : float
        Horizon [s].

    Returns
    -------
    dict
        The check: max |y_C - y_Python| of the true angle at the samples, max |v_C - v_Python|.
    """
    from ..simulation.sampled import march, measurement_noise, plant_substeps

    base = _settings(name, settings)
    ts = base.controller.sample_period or SIL_PYTHON_TS
    s = base.replace({"controller.sample_period": ts, "simulation.t_final": t_final, "simulation.dt_out": ts})
    check = f"sil_vs_python[{name}]"
    criterion = (
        f"max |y_C - y_Python| at the samples <= {SIL_PYTHON_TOLERANCE:g} rad over [0, {t_final:g}] s at Ts = "
        f"{ts:g} s (same sensor, noise, start and plant substeps)"
    )
    from ..model.model import build_model

    model = build_model(s)
    k = int(round(t_final / ts))
    t, X, y_py, v_py, info = march(model, s, t_final, None, "vm")
    params = c_build.write_params(work / f"silpy_{name}.txt", model.p)
    noise = c_build.write_noise(work / f"silpy_{name}_noise.txt", measurement_noise(s, k))
    trace = work / f"silpy_{name}.csv"
    out = c_build.run_sil(sil, params, t_final, ts, plant_dt=s.simulation.fixed_step, noise_file=noise, trace=trace)
    tr = c_build.read_trace(trace)
    n = min(len(tr["y"]), len(X) - 1)
    dy = float(np.max(np.abs(tr["y"][:n] - X[:n, 0]))) if n else math.inf
    dv = float(np.max(np.abs(tr["v"][:n] - v_py[:n]))) if n else math.inf
    dym = float(np.max(np.abs(tr["y_meas"][:n] - y_py[:n]))) if n else math.inf
    agree = bool(dy <= SIL_PYTHON_TOLERANCE)
    passed: bool | None = agree and n == k
    reason = "" if passed else f"max |dy| = {dy:.3g} rad over {n} of {k} samples"
    finite = np.isfinite(X[:-1]).all(axis=1) & np.isfinite(v_py[: len(X) - 1])
    py_stop = int(np.argmin(finite)) if not finite.all() else len(X) - 1
    if agree and py_stop < k:  # the loop itself left its limits: nothing to follow past there
        passed = None
        reason = (
            f"no trajectory to follow: the loop becomes non-finite at sample {py_stop} of {k} in Python and the C "
            f"SIL stops at sample {n}; up to there they agree (max |dy| {dy:.3g} rad)"
        )
    return _check(
        check,
        passed,
        criterion,
        reason,
        preset=name,
        Ts=ts,
        t_final=t_final,
        substeps=plant_substeps(s),
        sil_substeps=out.get("substeps"),
        noise_std=s.sensor.noise_std,
        resolution=s.sensor.resolution,
        max_abs_dy=dy,
        max_abs_dv=dv,
        max_abs_dy_measured=dym,
        bit_identical=bool(dy == 0 and dv == 0 and dym == 0),
        samples=n,
        status_c=out["status"],
    )


def sil_deployable(sil: Path, work: Path, t_final: float = SIL_T_FINAL) -> dict[str, Any]:
    """The deployable preset on its bench in the C SIL: its own sensor at its own Ts.

    ``controller.sample_period`` = 1 ms, the 16-bit encoder, 1e-4 rad of noise (the Python
    side's :func:`flexarm_sym.simulation.sampled.measurement_noise`, as a file) and the 1e-4
    rad offset, over 20 s; passes when the tracking targets are met (RMS and max of the true
    error x1 - y_r over [5 s, t_final]) both from the preset's start and when the arm starts
    moving at 0.05 rad/s more than the controller believes.

    Parameters
    ----------
    sil, work : Path
        The SIL executable and a scratch folder.
    t_final : float
        Horizon [s].

    Returns
    -------
    dict
        The check, with each run's row.
    """
    from ..simulation.sampled import measurement_noise

    s = preset("deployable").replace({"simulation.t_final": t_final})
    ts = s.controller.sample_period
    x = list(s.initial.x)
    moving = s.replace({"initial.x": [x[0], x[1] + 0.05, *x[2:]]})
    noise = c_build.write_noise(work / "sil_deployable_noise.txt", measurement_noise(s, int(round(t_final / ts))))
    rows: dict[str, dict[str, Any]] = {}
    for label, st in (("start", s), ("moving 0.05 rad/s", moving)):
        params = c_build.write_params(work / f"sil_deployable_{len(rows)}.txt", parameter_vector(st))
        out = c_build.run_sil(sil, params, t_final, ts, plant_dt=st.simulation.fixed_step, noise_file=noise)
        rows[label] = _sil_row(out)
    passed = all(r["targets_met"] for r in rows.values())
    missed = [k for k, r in rows.items() if not r["targets_met"]]
    return _check(
        "sil_deployable",
        passed,
        f"the deployable preset in the C SIL at Ts = {ts:g} s with its encoder ({s.sensor.resolution:.3g} rad), "
        f"noise ({s.sensor.noise_std:g} rad) and offset ({s.sensor.y_bias:g} rad) meets RMS <= {TARGET_RMS_ERROR:g} "
        f"and max <= {TARGET_MAX_ERROR:g} rad after 5 s, from its start and moving",
        "" if passed else f"missed: {', '.join(missed)}",
        runs=rows,
    )


def _largest_passing(run, grid, bisections: int) -> tuple[float | None, list[dict]]:
    """Largest Ts at which ``run(Ts)['targets_met']``: every Ts of ``grid`` (ascending) is
    run, then the bracket between the last Ts that meets the targets before the first that
    misses them is bisected ``bisections`` times. None if the smallest Ts misses them."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
        rows = list(pool.map(run, grid))  # each run is its own process
    met = [r["targets_met"] for r in rows]
    first_miss = met.index(False) if False in met else len(met)
    best = grid[first_miss - 1] if first_miss > 0 else None
    if best is not None and first_miss < len(grid):
        lo, hi = best, grid[first_miss]
        for _ in range(bisections):
            mid = (lo + hi) / 2
            row = run(mid)
            rows.append(row)
            lo, hi = (mid, hi) if row["targets_met"] else (lo, mid)
        best = lo
    return best, sorted(rows, key=lambda r: r["Ts"])


def _sil_row(out: dict) -> dict:
    keys = (
        "Ts",
        "resolution",
        "status",
        "rms_error_after_5s",
        "max_abs_error_after_5s",
        "max_abs_v",
        "targets_met",
    )
    return {k: out[k] for k in keys}


def sil_sample_period(
    sil: Path,
    work: Path,
    name: str = DEPLOYED_PRESET,
    t_final: float = SIL_T_FINAL,
    settings: Settings | None = None,
) -> dict:
    """The SIL run of ``name``: the largest sample period meeting the tracking targets.

    The plant is integrated by the settings' ``plant_substeps`` (substeps of at most
    ``simulation.fixed_step``); with exact y, then with each encoder of SIL_ENCODERS (and
    their largest Ts), and with noise SIL_NOISE at RECOMMENDED_DT (the noise of
    ``measurement_noise`` with seed SIL_SEED). Passes when the targets are met at
    RECOMMENDED_DT with exact y (the encoder and noise rows are findings about the design,
    not checks of the code); for the user's settings a miss there is a finding too (not
    applicable, with the numbers: the targets are the project's, not the setting's).

    Parameters
    ----------
    sil : Path
        The SIL executable.
    work : Path
        A folder for the p file.
    name : str
        The preset (or the name of ``settings``).
    t_final : float
        Horizon [s].
    settings : Settings, optional
        Instead of the preset.

    Returns
    -------
    dict
        The check with ``largest_Ts`` (exact y), ``encoders`` and ``noise`` tables.
    """
    from ..simulation.sampled import measurement_noise

    s = _settings(name, settings).replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0, "sensor.y_bias": 0.0})
    params = c_build.write_params(work / f"sil_{name}.txt", parameter_vector(s))
    plant_dt = s.simulation.fixed_step

    def run(resolution=0.0, noise=None):
        return lambda Ts: _sil_row(
            c_build.run_sil(sil, params, t_final, Ts, plant_dt=plant_dt, resolution=resolution, noise_file=noise)
        )

    largest, rows = _largest_passing(run(), SIL_TS_GRID, SIL_BISECTIONS)
    at_dt = next((r for r in rows if r["Ts"] == RECOMMENDED_DT), None) or run()(RECOMMENDED_DT)
    encoders = []
    for counts in SIL_ENCODERS:
        best, erows = _largest_passing(run(resolution=2 * math.pi / counts), SIL_TS_GRID, SIL_BISECTIONS)
        encoders.append({"counts": counts, "bits": int(round(math.log2(counts))), "largest_Ts": best, "rows": erows})
    noise = []
    k = int(round(t_final / RECOMMENDED_DT))
    for sigma in SIL_NOISE:
        sn = s.replace({"sensor.noise_std": sigma, "sensor.noise_seed": SIL_SEED})
        file = c_build.write_noise(work / f"sil_{name}_noise_{sigma:g}.txt", measurement_noise(sn, k))
        noise.append(run(noise=file)(RECOMMENDED_DT) | {"noise": sigma})
    met = bool(at_dt["targets_met"])
    passed: bool | None = met if (met or settings is None) else None
    return _check(
        f"sil_sample_period[{name}]",
        passed,
        f"RMS |y - y_r| <= {TARGET_RMS_ERROR:g} rad and max <= {TARGET_MAX_ERROR:g} rad over [5, "
        f"{t_final:g}] s at Ts = {RECOMMENDED_DT:g} s with exact y",
        ""
        if met
        else (
            f"targets missed at Ts = {RECOMMENDED_DT:g} s: RMS {at_dt['rms_error_after_5s']:.3g}, "
            f"max {at_dt['max_abs_error_after_5s']:.3g} rad"
            if at_dt["status"] == "ok"
            else f"the run at Ts = {RECOMMENDED_DT:g} s fails (the loop leaves its limits before 5 s)"
        )
        + ("" if settings is None else " (a finding about this setting, not the code: the targets are the project's)"),
        preset=name,
        t_final=t_final,
        plant_dt=plant_dt,
        largest_Ts=largest,
        rows=rows,
        encoders=encoders,
        noise=noise,
    )


def float_vs_double(
    sil: Path,
    work: Path,
    name: str = DEPLOYED_PRESET,
    t_final: float = FLOAT_T_FINAL,
    Ts: float = RECOMMENDED_DT,
    settings: Settings | None = None,
) -> dict:
    """The float controller against the double one, each around the same double plant.

    Parameters
    ----------
    sil : Path
        The SIL executable (both builds).
    work : Path
        A folder for the p file and the traces.
    name : str
        The preset (or the name of ``settings``).
    t_final, Ts : float
    settings : Settings, optional
        Instead of the preset.

    Returns
    -------
    dict
        max |y_float - y_double| over the run, both builds' RMS and max |e| over [5, t_final],
        and the voltages over [FLOAT_V_WINDOW_S, t_final]: RMS |v_f - v_d| and RMS |v_fi - v_d|
        (v_fi: the double controller handed float-rounded inputs); passes when the RMS e differ
        by at most FLOAT_RMS_TOLERANCE of the double's and RMS |v_f - v_d| <= FLOAT_V_FACTOR
        RMS |v_fi - v_d|.
    """
    s = _settings(name, settings).replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0})
    params = c_build.write_params(work / f"float_{name}.txt", parameter_vector(s))
    runs, traces = {}, {}
    for real, rounded in (("double", False), ("float", False), ("float_inputs", True)):
        trace = work / f"float_{name}_{real}.csv"
        runs[real] = c_build.run_sil(
            sil,
            params,
            t_final,
            Ts,
            plant_dt=s.simulation.fixed_step,
            real="float" if real == "float" else "double",
            float_inputs=rounded,
            trace=trace,
        )
        traces[real] = c_build.read_trace(trace)
    m = min(len(t["y"]) for t in traces.values())
    d, f, fin = ({k: v[:m] for k, v in traces[r].items()} for r in ("double", "float", "float_inputs"))
    dy = float(np.max(np.abs(f["y"] - d["y"])))
    late = d["t"] >= FLOAT_V_WINDOW_S
    if not late.any():
        return _check(f"float_vs_double[{name}]", None, "", f"the run ends before {FLOAT_V_WINDOW_S:g} s")
    rms_dv = float(np.sqrt(np.mean((f["v"][late] - d["v"][late]) ** 2)))
    rms_dv_inputs = float(np.sqrt(np.mean((fin["v"][late] - d["v"][late]) ** 2)))
    max_v = float(np.max(np.abs(d["v"][late])))
    voltage = {
        "v_window_start": FLOAT_V_WINDOW_S,
        "rms_v_difference": rms_dv,
        "rms_v_difference_float_inputs": rms_dv_inputs,
        "max_abs_v_double": max_v,
        "max_abs_v_float": float(np.max(np.abs(f["v"][late]))),
        "rms_v_difference_over_max_v": rms_dv / max_v if max_v > 0 else math.inf,
        "v_target_met": bool(rms_dv <= FLOAT_V_TARGET * max_v),
    }
    rms_d, rms_f = runs["double"]["rms_error_after_5s"], runs["float"]["rms_error_after_5s"]
    rel = abs(rms_f - rms_d) / rms_d if rms_d > 0 else math.inf
    v_ok = rms_dv <= FLOAT_V_FACTOR * rms_dv_inputs
    passed = runs["double"]["status"] == runs["float"]["status"] == "ok" and rel <= FLOAT_RMS_TOLERANCE and v_ok
    return _check(
        f"float_vs_double[{name}]",
        bool(passed),
        f"|RMS_float - RMS_double| <= {FLOAT_RMS_TOLERANCE:g} RMS_double (|y - y_r| over [5, {t_final:g}] s, "
        f"Ts = {Ts:g} s, exact y) and RMS |v_f - v_d| over [{FLOAT_V_WINDOW_S:g}, {t_final:g}] s <= "
        f"{FLOAT_V_FACTOR:g} x what float-rounded inputs alone cost the double build",
        ""
        if passed
        else f"relative RMS difference {rel:.3g}, RMS dv {rms_dv:.3g} V against {rms_dv_inputs:.3g} V from the "
        f"inputs (float {runs['float']['status']})",
        preset=name,
        Ts=Ts,
        t_final=t_final,
        max_abs_dy=dy,
        rms_relative_difference=rel,
        **voltage,
        double=_sil_row(runs["double"]),
        float=_sil_row(runs["float"]),
    )


SPEC_RTOL = 1e-12  # the specialised build against the generic one: |d| <= SPEC_RTOL max(|generic|, 1)
SPEC_T_END = 2.0  # s: the points are the samples of the setting's sampled loop over [0, SPEC_T_END]
SPEC_POINTS = 200


def specialized_vs_generic(src: Path, build: Path, lib: Path, settings: Settings, name: str) -> dict[str, Any]:
    """The specialised build (``flexarm codegen --specialize``) against the generic one.

    At SPEC_POINTS samples of the setting's own sampled loop (the Python march at
    RECOMMENDED_DT over [0, SPEC_T_END]), the compiled ``flexarm_spec_controller_step`` against
    the compiled generic ``flexarm_controller_step`` with the setting's p, and the two starts
    from the same y0; the dropped states are checked to be ones the generic step leaves as they
    are.

    Parameters
    ----------
    src, build : Path
        The folder and the scratch folder.
    lib : Path
        The generic double library.
    settings : Settings
        The setting the specialised build was made for.
    name : str
        Its name.

    Returns
    -------
    dict
        The check: max relative difference of v, xc_next and xc0; ``bit_identical``.
    """
    import json

    from ..model.model import build_model
    from ..simulation.sampled import march

    check = f"specialized[{name}]"
    criterion = (
        f"|spec - generic| <= {SPEC_RTOL:g} max(|generic|, 1) for v, xc_next and xc0 at {SPEC_POINTS} samples of "
        f"the setting's sampled loop; the dropped states constant in the generic step"
    )
    manifest = json.loads((src / "manifest_spec.json").read_text())
    if manifest.get("settings_sha256") != settings_hash(settings):
        return _check(
            check, False, criterion, "flexarm_spec.c was made for other settings (manifest_spec.json's settings_sha256)"
        )
    kept = list(manifest["kept_states"])
    obj = c_build.compile_objects(src, build / "spec", ["flexarm_spec.c"])
    spec_lib = c_build.link(obj, build / "spec" / "libflexarm_spec.so", shared=True)
    spec_step = ca.external("flexarm_spec_controller_step", str(spec_lib))
    spec_init = ca.external("flexarm_spec_controller_initial_state", str(spec_lib))
    gen_step = ca.external("flexarm_controller_step", str(lib))
    gen_init = ca.external("flexarm_controller_initial_state", str(lib))
    ref = ca.external("flexarm_reference", str(lib))
    s = settings.replace({"controller.sample_period": RECOMMENDED_DT, "simulation.dt_out": RECOMMENDED_DT})
    model = build_model(s)
    p = model.p
    t, X, y, _, _ = march(model, s, SPEC_T_END, None, "vm")
    rows = np.unique(np.linspace(0, len(X) - 2, SPEC_POINTS).astype(int))
    worst, identical, dropped_moved = 0.0, True, False
    dropped = [j for j in range(X.shape[1] - N_PLANT) if j not in kept]

    def compare(a, b):
        nonlocal worst, identical
        a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
        identical &= bool(np.array_equal(a, b))
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0))))

    for k in rows:
        xc = X[k, N_PLANT:]
        yr, yrd = (float(v) for v in ref(t[k], p))
        vg, xg = gen_step(t[k], y[k], yr, yrd, xc, p, RECOMMENDED_DT)
        vs, xs = spec_step(t[k], y[k], yr, yrd, xc[kept], RECOMMENDED_DT)
        xg = np.asarray(xg).ravel()
        compare(vg, vs)
        compare(xg[kept], xs)
        dropped_moved |= bool(np.any(xg[dropped] != xc[dropped]))
    compare(np.asarray(gen_init(y[0], p)).ravel()[kept], spec_init(y[0]))
    passed = worst <= SPEC_RTOL and not dropped_moved
    return _check(
        check,
        bool(passed),
        criterion,
        "" if passed else f"max relative difference {worst:.3g}" + (", a dropped state moves" if dropped_moved else ""),
        max_rel_difference=worst,
        bit_identical=identical,
        n_points=len(rows),
        kept_states=len(kept),
        dropped_states=len(dropped),
    )


# The C fast path (flexarm_dp54.h on flexarm_spec_rhs): Dormand-Prince 5(4) at these tolerances
# against cvodes at TIER3_RTOL on a 1-ms grid. Measured on designed: 4.7e-7 rad with 62353 RHS
# evaluations (RK4 needs 160000 for 1e-6 rad); the gate is the bench's accuracy, 1e-6 rad.
DP_RTOL, DP_ATOL = 1e-6, 1e-8
DP_TOLERANCE = 1e-6  # rad
DP_REPEAT = 5  # timed runs, median reported
# The methods validate gates, each at DP_RTOL, DP_ATOL (simulation.rtol and atol's defaults: what
# `flexarm montecarlo --backend c` runs every montecarlo.c_method at) against DP_TOLERANCE: the C
# cores (flexarm_*_core.h) are the ones flexarm_mc.c pastes in, so this gates the Monte Carlo's
# integrators too. Measured by spec_rollouts (cvodes at TIER3_RTOL): designed dp54 4.7e-7 rad with
# 62 353 evaluations, adams 4.9e-8 with 9 407, dop853 6.0e-8 with 85 921; the tests' arm (J1 = 40)
# 2.7e-8, 4.0e-8, 6.2e-8: margins of 2.1 (dp54), 20 (adams) and 16 (dop853) at least. A method that
# lost an order or a coefficient fails it at once (adams at rtol 1e-3 is already 3.6e-5 rad off,
# benchmarks/results/*-adams-sweep.json).
SPEC_METHODS = ("dp54", "adams", "dop853")


def _spec_check_name(name: str, method: str) -> str:
    return f"spec_rollout[{name}]" if method == "dp54" else f"spec_rollout_{method}[{name}]"


def spec_rollout(
    src: Path, build: Path, settings: Settings, name: str, method: str = "dp54", rtol: float = DP_RTOL
) -> dict[str, Any]:
    """The C fast path of a specialised build: the adaptive rollout of ``flexarm_spec_rhs``
    (``spec_rollout``) by ``method`` against cvodes at rtol TIER3_RTOL.

    Parameters
    ----------
    src, build : Path
        The folder (with flexarm_spec.c) and a scratch folder.
    settings : Settings
        The setting the specialised build was made for (its continuous loop is rolled out).
    name : str
        Its name.
    method : str
        ``"dp54"`` (flexarm_dp54.h), ``"dop853"`` (flexarm_dop853.h) or ``"adams"``
        (flexarm_adams.h): :data:`SPEC_METHODS`, each of which ``validate`` runs.
    rtol : float
        The rollout's rtol (atol = rtol / 100).

    Returns
    -------
    dict
        The check: max |y_method - y_cvodes|, RHS evaluations, accepted and rejected steps,
        seconds per run (median of DP_REPEAT, this machine).

    Raises
    ------
    CodegenError
        If the C does not compile or the program rejects its arguments.
    """
    return spec_rollouts(src, build, settings, name, (method,), rtol)[0]


def spec_rollouts(
    src: Path,
    build: Path,
    settings: Settings,
    name: str,
    methods: Sequence[str] = SPEC_METHODS,
    rtol: float = DP_RTOL,
) -> list[dict[str, Any]]:
    """:func:`spec_rollout` of each of ``methods``, on one cvodes reference and one build.

    Parameters
    ----------
    src, build : Path
        The folder (with flexarm_spec.c) and a scratch folder.
    settings : Settings
        The setting the specialised build was made for.
    name : str
        Its name.
    methods : sequence of str
        Of :data:`SPEC_METHODS`; default all of them.
    rtol : float
        Every rollout's rtol (atol = rtol / 100; DP_ATOL at DP_RTOL).

    Returns
    -------
    list of dict
        One check per method, in the order of ``methods``: ``spec_rollout[name]`` for dp54,
        ``spec_rollout_<method>[name]`` for the others.

    Raises
    ------
    CodegenError
        If a method is unknown, the C does not compile or the program rejects its arguments.
    """
    import json
    import subprocess

    from ..model.model import build_model
    from ..simulation.simulation import simulate

    unknown = [m for m in methods if m not in SPEC_METHODS]
    if unknown:
        raise CodegenError(f"spec_rollout: method {unknown[0]!r} is not one of {', '.join(SPEC_METHODS)}")
    atol = DP_ATOL if rtol == DP_RTOL else rtol / 100
    base = _continuous(settings)
    t_end = base.simulation.t_final

    def criterion(method: str) -> str:
        return (
            f"max |y_{method.upper()} - y_cvodes| on a {TIER3_GRID:g}-s grid over [0, {t_end:g}] s "
            f"<= {DP_TOLERANCE:g} rad at rtol {rtol:g}, atol {atol:g} (cvodes at rtol {TIER3_RTOL:g})"
        )

    s = base.replace(
        {"simulation.rtol": TIER3_RTOL, "simulation.atol": TIER3_RTOL * 1e-2, "simulation.dt_out": TIER3_GRID}
    )
    ref = simulate(s)
    if ref.status != "ok":
        why = f"no trajectory to follow: the loop itself {ref.message}"
        return [_check(_spec_check_name(name, m), None, criterion(m), why) for m in methods]
    objs = c_build.compile_objects(
        src,
        build / "dp54",
        ["flexarm_spec.c", "flexarm_dp54.c", "flexarm_dop853.c", "flexarm_adams.c", "spec_rollout.c"],
    )
    exe = c_build.link(objs, build / "dp54" / "spec_rollout")
    x0 = build / "dp54" / "X0.txt"
    c_build.write_params(x0, build_model(s).initial_state)
    y_ref = ref.X[: ref.n_grid, 0]
    checks = []
    for method in methods:
        cmd = [str(exe), str(x0), repr(float(t_end)), repr(TIER3_GRID), repr(rtol), repr(atol), str(DP_REPEAT), method]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        if proc.returncode not in (0, 3) or not proc.stderr.strip():
            raise CodegenError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr.strip()[:300]}")
        stats = json.loads(proc.stderr.strip().splitlines()[-1])
        y = np.array([float(v) for v in proc.stdout.split()])
        n = min(len(y), len(y_ref))
        err = float(np.max(np.abs(y[:n] - y_ref[:n]))) if stats["rc"] == 0 and n == len(y_ref) else math.inf
        passed = err <= DP_TOLERANCE
        checks.append(
            _check(
                _spec_check_name(name, method),
                bool(passed),
                criterion(method),
                "" if passed else f"max |dy| = {err:.3g} rad (return code {stats['rc']})",
                max_abs_error=err,
                **stats,
            )
        )
    return checks


def validate(
    src: Path,
    presets: Iterable[str] | None = None,
    build: Path | None = None,
    settings: Settings | None = None,
    name: str | None = None,
) -> ValidationReport:
    """Compile the C in ``src`` with the pinned flags and run every check.

    Parameters
    ----------
    src : Path
        A folder written by ``flexarm codegen``: flexarm.c (and, for the float check,
        flexarm_f.c) with the hand-written files beside them.
    presets : iterable of str, optional
        The presets of tier 3 (default: every preset of PRESETS); for a folder of the presets.
    build : Path, optional
        Where the objects, libraries and executables go and stay (default: a temporary
        folder, removed after the run).
    settings : Settings, optional
        Run the checks for these settings instead (``--config``); default: the settings the
        folder was written for (its settings_<name>.toml), else the presets.
    name : str, optional
        Their name in the check names (default: the folder's, else ``"custom"``).

    Returns
    -------
    ValidationReport
        ``checks`` (each check's dict, in order), ``passed`` (no check failed and one
        applied), ``n_passed``, ``n_failed``, ``n_not_applicable``, the package's version
        and the hash of each setting the checks ran.

    Raises
    ------
    CodegenError
        If gcc is missing, flexarm.c is missing or does not compile.
    """
    if build is None:
        with tempfile.TemporaryDirectory() as tmp:
            return validate(src, presets, Path(tmp), settings, name)
    if not (src / BUILDS["double"].source).exists():
        raise CodegenError(f"{src / BUILDS['double'].source} not found: run `flexarm codegen --out {src}`")
    missing = [n for n in hand_written_files() if n.endswith((".c", ".h")) and not (src / n).exists()]
    if missing:
        raise CodegenError(
            f"{src} lacks the hand-written {', '.join(missing)}: regenerate the folder with "
            f"`flexarm codegen --out {src}` (it writes them beside the generated code)"
        )
    if settings is None:
        settings, folder_name = folder_settings(src)
        name = name or folder_name
    cases: list[tuple[str, Settings | None]]
    if settings is not None:
        cases = [(name or "custom", settings)]
        tier3_cases, deployed = cases, cases
    else:
        tier3_cases = [(n, None) for n in (list(PRESETS) if presets is None else list(presets))]
        deployed = [(n, None) for n in DEPLOYED_PRESETS]
    objects = c_build.libraries(src, build)
    lib = c_build.link([objects["double"]], build / "libflexarm.so", shared=True)
    later = [f"tier3_rollout[{n}]" for n, _ in tier3_cases]
    for n, _ in deployed:
        later += [f"tier4_controller[{n}]", f"sil_vs_python[{n}]", f"float_vs_double[{n}]", f"sil_sample_period[{n}]"]
    checks = [manifest_files(src), tier1_sizes(lib)]
    if not checks[-1]["passed"]:
        checks += [_not_run(n, "tier1_sizes failed") for n in ["tier2_functions", *later]]
    else:
        checks.append(tier2_functions(lib))
        if not checks[-1]["passed"]:
            checks += [_not_run(n, "tier2_functions failed") for n in later]
        else:
            checks += [tier3_rollout(lib, n, settings=st) for n, st in tier3_cases]
            sil = c_build.sil_executable(src, build, objects)
            for n, st in deployed:
                checks.append(tier4_controller(lib, sil, build, n, settings=st))
                checks.append(sil_vs_python(sil, build, n, settings=st))
                if "float" in objects:
                    checks.append(float_vs_double(sil, build, n, settings=st))
                else:
                    checks.append(
                        _check(
                            f"float_vs_double[{n}]",
                            None,
                            "",
                            f"no {BUILDS['float'].source} in {src}: run `flexarm codegen --real float`",
                        )
                    )
                checks.append(sil_sample_period(sil, build, n, settings=st))
            if settings is None and "deployable" in PRESETS:
                checks.append(sil_deployable(sil, build))
            if (src / "flexarm_spec.c").exists():
                if settings is None:
                    checks.append(
                        _check("specialized", None, "", "flexarm_spec.c without the settings it was made for")
                    )
                else:
                    checks.append(specialized_vs_generic(src, build, lib, settings, name or "custom"))
                    checks += spec_rollouts(src, build, settings, name or "custom")
    status = [c["passed"] for c in checks]
    if settings is not None:
        hashes = {name or "custom": settings_hash(settings)}
    else:
        used = dict.fromkeys([*(n for n, _ in tier3_cases), *(n for n, _ in deployed)])
        hashes = {n: settings_hash(preset(n)) for n in used}
    return ValidationReport(
        checks=checks,
        passed=False not in status and True in status,
        n_passed=status.count(True),
        n_failed=status.count(False),
        n_not_applicable=status.count(None),
        flexarm_sym_version=__version__,
        settings_sha256=hashes,
    )
