"""``flexarm validate-c``: checks, as a gate, that the compiled C computes what the Python side computes.

Every check returns a dict with ``check`` (its name), ``passed`` (True, False, or None when
it cannot apply, with the ``reason``), its ``criterion`` and its measurements.
:func:`validate` runs them in order; the run passes when no check failed and at least one
applied. A check whose premise failed is not run (``passed: None``, the reason names the
failed check): nothing else can be read from a library of the wrong real type (tier 1) or
one that does not compute the model (tier 2).

1. ``tier1_sizes``: casadi_real and casadi_int are 8 bytes, as ``casadi.external`` expects;
2. ``tier2_functions``: every exported function against the CasADi VM at seeded random
   points, bit-identical;
3. ``tier3_rollout`` for every preset of :data:`flexarm_sym.settings.PRESETS`: the compiled
   RK4 rollout against cvodes at rtol 1e-10, applicable when the loop has a trajectory to
   follow over the horizon;
4. ``tier4_controller``: the plain controller API (flexarm_controller.h) closed around the
   compiled plant step against the closed-loop rollout at the same step: first order in dt;
5. ``float_vs_double``: the float build's controller against the double build's in the SIL
   run over the designed 20 s;
6. ``sil_sample_period``: the SIL run with the designed preset: the largest sample period
   that meets the tracking targets, with exact y, with encoders and with noise.
"""

from __future__ import annotations

import ctypes
import math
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
from ..settings import PRESETS, preset, settings_hash
from . import c_build
from .codegen import BUILDS, CFLAGS, N_PLANT, ROLLOUT_STEPS, TARGET_MAX_ERROR, TARGET_RMS_ERROR, exported_functions

N_POINTS = 1000
DEPLOYED_PRESET = "designed"  # the preset the C controller is validated for deployment with
RECOMMENDED_DT = 2.5e-4  # s: README's recommended step for the designed preset

TIER3_RTOL = 1e-10
TIER3_DTS = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
TIER3_GRID = 1e-3  # s: the errors are compared on this grid (every dt divides it)
# 1 % of the RMS tracking target: a rollout this close to the integrator cannot move a
# tracking verdict by more than 1 %.
TIER3_TOLERANCE = 0.01 * TARGET_RMS_ERROR

TIER4_DTS = (5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
TIER4_T_END = 5.0
# The controller holds y and the reference over a step and the plant holds v: the two
# loops differ at first order in dt. Fitted order of max |dy| against dt over TIER4_DTS:
TIER4_ORDER = (0.7, 1.3)

FLOAT_T_FINAL = 20.0
FLOAT_V_WINDOW_S = 10.0  # s: v is compared on the steady sine, away from the join at 5 s
FLOAT_RMS_TOLERANCE = 0.10  # |RMS_float - RMS_double| <= 10 % of RMS_double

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
        Per function: bit_identical, max_abs_error, max_rel_error, n_points; ``passed`` when
        every function is bit-identical (or within 1e-14 relative).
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
        report[fn.name()] = {
            "passed": identical or worst_rel <= 1e-14,
            "bit_identical": identical,
            "max_abs_error": worst_abs,
            "max_rel_error": worst_rel,
            "n_points": n,
        }
    failed = [k for k, r in report.items() if not r["passed"]]
    return _check(
        "tier2_functions",
        not failed,
        "every exported function equals the CasADi VM bit for bit (or within 1e-14 relative) at seeded random points",
        f"differs from the VM: {', '.join(failed)}" if failed else "",
        functions=report,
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


def tier3_rollout(lib: Path, name: str, t_end: float | None = None, dts: Sequence[float] = TIER3_DTS) -> dict[str, Any]:
    """Compiled RK4 rollouts at several dt against cvodes at rtol 1e-10 over [0, t_end].

    Applicable when the cvodes reference reaches t_end (the loop has a trajectory within
    its limits to follow); passes when max |y_C - y_cvodes| on the TIER3_GRID grid at the
    smallest dt is at most TIER3_TOLERANCE.

    Parameters
    ----------
    lib : Path
        The double library.
    name : str
        A preset.
    t_end : float, optional
        Horizon (default: the preset's simulation.t_final).
    dts : sequence of float
        Steps, each dividing TIER3_GRID.

    Returns
    -------
    dict
        The check, with the error-versus-dt table (and, per dt, whether the first compiled
        step from X(0) is finite).
    """
    from ..model.model import build_model
    from ..simulation.simulation import simulate

    check = f"tier3_rollout[{name}]"
    base = preset(name)
    t_end = base.simulation.t_final if t_end is None else t_end
    grid = min(TIER3_GRID, t_end)
    s = base.replace({"simulation.rtol": TIER3_RTOL, "simulation.atol": TIER3_RTOL * 1e-2, "simulation.dt_out": grid})
    m = build_model(s)
    p, X0 = m.p, m.initial_state
    zeta_dot0 = float(np.asarray(m.signals(0.0, X0, p)[SIGNAL_NAMES.index("zeta_dot")]).item())
    step = ca.external("flexarm_rk4_step", str(lib))
    first_finite = {dt: bool(np.isfinite(np.asarray(step(0.0, X0, p, dt))).all()) for dt in dts}
    criterion = (
        f"max |y_C - y_cvodes| at dt = {min(dts):g} s <= {TIER3_TOLERANCE:g} rad (1 % of the RMS "
        f"tracking target), when cvodes (rtol {TIER3_RTOL:g}) reaches t = {t_end:g} s"
    )
    ref = simulate(s, t_final=t_end)
    data = {"preset": name, "t_end": t_end, "zeta_dot_0": zeta_dot0, "reference": ref.message}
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
    passed = best <= TIER3_TOLERANCE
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


def tier4_controller(
    lib: Path,
    sil: Path,
    work: Path,
    name: str = DEPLOYED_PRESET,
    t_end: float = TIER4_T_END,
    dts: Sequence[float] = TIER4_DTS,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The plain controller API closed around the compiled plant step (the SIL program with
    the plant stepped at dt, exact y), against the closed-loop RK4 rollout at the same dt.

    The sampled loop holds y and the reference in the controller and v in the plant over a
    step, so the two differ at first order: passes when the fitted order of max |dy| over
    [0, t_end] against dt lies in TIER4_ORDER.

    Parameters
    ----------
    lib, sil : Path
        The double library and the SIL executable.
    work : Path
        A folder for the p file and the traces.
    name : str
        The preset.
    t_end : float
        Horizon [s].
    dts : sequence of float
        At least three steps.
    overrides : dict, optional
        Settings overrides.

    Returns
    -------
    dict
        The check with the table of max |dy| per dt and the fitted order.
    """
    s = preset(name).replace(overrides or {})
    p = parameter_vector(s)
    params = c_build.write_params(work / f"tier4_{name}.txt", p)
    X0 = np.asarray(ca.external("flexarm_initial_state", str(lib))(p)).ravel()
    table = []
    for dt in dts:
        n = int(round(t_end / dt))
        closed = _compiled_rollout(lib, X0, p, dt, n)
        trace = work / f"tier4_{name}_{dt:g}.csv"
        out = c_build.run_sil(sil, params, t_end, dt, plant_dt=dt, trace=trace)
        y = c_build.read_trace(trace)["y"]
        m = min(len(y), len(closed))
        ok = out["status"] == "ok" and m == n and np.isfinite(closed[:m, 0]).all()
        err = float(np.max(np.abs(y[:m] - closed[:m, 0]))) if ok else math.inf
        table.append({"dt": dt, "max_abs_error": err})
    errs = [r["max_abs_error"] for r in table]
    lo, hi = TIER4_ORDER
    order = _order(dts, errs) if all(np.isfinite(errs)) and min(errs) > 0 else math.nan
    passed = lo <= order <= hi
    return _check(
        "tier4_controller",
        passed,
        f"fitted order of max |y_sampled - y_rollout| over [0, {t_end:g}] s against dt in [{lo}, {hi}] over "
        f"{len(dts)} steps",
        "" if passed else f"order {order:.3g}",
        preset=name,
        overrides=overrides or {},
        t_end=t_end,
        table=table,
        order=order,
        max_abs_error=errs[-1],
        n_points=int(round(t_end / dts[-1])),
    )


def _largest_passing(run, grid, bisections: int) -> tuple[float | None, list[dict]]:
    """Largest Ts at which ``run(Ts)['targets_met']``: every Ts of ``grid`` (ascending) is
    run, then the bracket between the last Ts that meets the targets before the first that
    misses them is bisected ``bisections`` times. None if the smallest Ts misses them."""
    rows = [run(Ts) for Ts in grid]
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
        "counts",
        "noise",
        "status",
        "rms_error_after_5s",
        "max_abs_error_after_5s",
        "max_abs_v",
        "targets_met",
    )
    return {k: out[k] for k in keys}


def sil_sample_period(sil: Path, work: Path, name: str = DEPLOYED_PRESET, t_final: float = SIL_T_FINAL) -> dict:
    """The SIL run of ``name``: the largest sample period meeting the tracking targets.

    The plant is integrated at the SIL's fine step; with exact y, then with each encoder of
    SIL_ENCODERS (and their largest Ts), and with noise SIL_NOISE at RECOMMENDED_DT. Passes
    when the targets are met at RECOMMENDED_DT with exact y (the encoder and noise rows are
    findings about the design, not checks of the code).

    Parameters
    ----------
    sil : Path
        The SIL executable.
    work : Path
        A folder for the p file.
    name : str
        The preset.
    t_final : float
        Horizon [s].

    Returns
    -------
    dict
        The check with ``largest_Ts`` (exact y), ``encoders`` and ``noise`` tables.
    """
    params = c_build.write_params(work / f"sil_{name}.txt", parameter_vector(preset(name)))

    def run(counts=0, noise=0.0):
        return lambda Ts: _sil_row(c_build.run_sil(sil, params, t_final, Ts, counts=counts, noise=noise, seed=SIL_SEED))

    largest, rows = _largest_passing(run(), SIL_TS_GRID, SIL_BISECTIONS)
    at_dt = next((r for r in rows if r["Ts"] == RECOMMENDED_DT), None) or run()(RECOMMENDED_DT)
    encoders = []
    for counts in SIL_ENCODERS:
        best, erows = _largest_passing(run(counts=counts), SIL_TS_GRID, SIL_BISECTIONS)
        encoders.append({"counts": counts, "bits": int(round(math.log2(counts))), "largest_Ts": best, "rows": erows})
    noise = [run(noise=sigma)(RECOMMENDED_DT) for sigma in SIL_NOISE]
    passed = bool(at_dt["targets_met"])
    return _check(
        "sil_sample_period",
        passed,
        f"RMS |y - y_r| <= {TARGET_RMS_ERROR:g} rad and max <= {TARGET_MAX_ERROR:g} rad over [5, "
        f"{t_final:g}] s at Ts = {RECOMMENDED_DT:g} s with exact y",
        ""
        if passed
        else f"targets missed at Ts = {RECOMMENDED_DT:g} s: RMS {at_dt['rms_error_after_5s']:.3g}, "
        f"max {at_dt['max_abs_error_after_5s']:.3g} rad",
        preset=name,
        t_final=t_final,
        largest_Ts=largest,
        rows=rows,
        encoders=encoders,
        noise=noise,
    )


def float_vs_double(
    sil: Path, work: Path, name: str = DEPLOYED_PRESET, t_final: float = FLOAT_T_FINAL, Ts: float = RECOMMENDED_DT
) -> dict:
    """The float controller against the double one, each around the same double plant.

    Parameters
    ----------
    sil : Path
        The SIL executable (both builds).
    work : Path
        A folder for the p file and the traces.
    name : str
    t_final, Ts : float

    Returns
    -------
    dict
        max |y_float - y_double| over the run, both builds' RMS and max |e| over [5, t_final],
        and their voltages over [FLOAT_V_WINDOW_S, t_final]; passes when the RMS differ by at
        most FLOAT_RMS_TOLERANCE of the double's.
    """
    params = c_build.write_params(work / f"float_{name}.txt", parameter_vector(preset(name)))
    runs, traces = {}, {}
    for real in ("double", "float"):
        trace = work / f"float_{name}_{real}.csv"
        runs[real] = c_build.run_sil(sil, params, t_final, Ts, real=real, trace=trace)
        traces[real] = c_build.read_trace(trace)
    m = min(len(traces["double"]["y"]), len(traces["float"]["y"]))
    d, f = ({k: v[:m] for k, v in traces[r].items()} for r in ("double", "float"))
    dy = float(np.max(np.abs(f["y"] - d["y"])))
    late = d["t"] >= FLOAT_V_WINDOW_S
    voltage = {
        "v_window_start": FLOAT_V_WINDOW_S,
        "rms_v_difference": float(np.sqrt(np.mean((f["v"][late] - d["v"][late]) ** 2))),
        "max_abs_v_double": float(np.max(np.abs(d["v"][late]))),
        "max_abs_v_float": float(np.max(np.abs(f["v"][late]))),
    }
    rms_d, rms_f = runs["double"]["rms_error_after_5s"], runs["float"]["rms_error_after_5s"]
    rel = abs(rms_f - rms_d) / rms_d if rms_d > 0 else math.inf
    passed = runs["double"]["status"] == runs["float"]["status"] == "ok" and rel <= FLOAT_RMS_TOLERANCE
    return _check(
        "float_vs_double",
        passed,
        f"|RMS_float - RMS_double| <= {FLOAT_RMS_TOLERANCE:g} RMS_double (|y - y_r| over [5, {t_final:g}] s, "
        f"Ts = {Ts:g} s, exact y)",
        "" if passed else f"relative RMS difference {rel:.3g} (float {runs['float']['status']})",
        preset=name,
        Ts=Ts,
        t_final=t_final,
        max_abs_dy=dy,
        rms_relative_difference=rel,
        **voltage,
        double=_sil_row(runs["double"]),
        float=_sil_row(runs["float"]),
    )


def validate(src: Path, presets: Iterable[str] | None = None, build: Path | None = None) -> ValidationReport:
    """Compile the generated C in ``src`` with the pinned flags and run every check.

    Parameters
    ----------
    src : Path
        A folder holding flexarm.c (and, for the float check, flexarm_f.c) with the
        hand-written files beside them.
    presets : iterable of str, optional
        The presets of tier 3 (default: every preset of PRESETS).
    build : Path, optional
        Where the objects, libraries and executables go and stay (default: a temporary
        folder, removed after the run).

    Returns
    -------
    ValidationReport
        ``checks`` (each check's dict, in order), ``passed`` (no check failed and one
        applied), ``n_passed``, ``n_failed``, ``n_not_applicable``, the package's version
        and the hash of each preset's settings the checks ran.

    Raises
    ------
    CodegenError
        If gcc is missing, flexarm.c is missing or does not compile.
    """
    if build is None:
        with tempfile.TemporaryDirectory() as tmp:
            return validate(src, presets, Path(tmp))
    presets = list(PRESETS) if presets is None else list(presets)
    if not (src / BUILDS["double"].source).exists():
        raise CodegenError(f"{src / BUILDS['double'].source} not found: run `flexarm codegen --out {src}`")
    missing = [
        n
        for n in (
            c_build.SIL_SOURCE,
            *c_build.API_SOURCES.values(),
            "flexarm_controller.h",
            "flexarm_controller_impl.h",
        )
        if not (src / n).exists()
    ]
    if missing:
        raise CodegenError(
            f"{src} lacks the hand-written {', '.join(missing)}: validate-c needs them beside the "
            "generated files (copy them from generated/)"
        )
    objects = c_build.libraries(src, build)
    lib = c_build.link([objects["double"]], build / "libflexarm.so", shared=True)
    later = [f"tier3_rollout[{n}]" for n in presets] + ["tier4_controller", "float_vs_double", "sil_sample_period"]
    checks = [manifest_files(src), tier1_sizes(lib)]
    if not checks[-1]["passed"]:
        checks += [_not_run(n, "tier1_sizes failed") for n in ["tier2_functions", *later]]
    else:
        checks.append(tier2_functions(lib))
        if not checks[-1]["passed"]:
            checks += [_not_run(n, "tier2_functions failed") for n in later]
        else:
            checks += [tier3_rollout(lib, name) for name in presets]
            sil = c_build.sil_executable(src, build, objects)
            checks.append(tier4_controller(lib, sil, build))
            if "float" in objects:
                checks.append(float_vs_double(sil, build))
            else:
                checks.append(
                    _check(
                        "float_vs_double",
                        None,
                        "",
                        f"no {BUILDS['float'].source} in {src}: run `flexarm codegen --real float`",
                    )
                )
            checks.append(sil_sample_period(sil, build))
    status = [c["passed"] for c in checks]
    used = dict.fromkeys([*presets, DEPLOYED_PRESET])
    return ValidationReport(
        checks=checks,
        passed=False not in status and True in status,
        n_passed=status.count(True),
        n_failed=status.count(False),
        n_not_applicable=status.count(None),
        flexarm_sym_version=__version__,
        settings_sha256={name: settings_hash(preset(name)) for name in used},
    )
