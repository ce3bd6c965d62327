"""``flexarm bench``: one scenario, every way of simulating it, each at the same accuracy.

The scenario is the designed preset for 20 s (``--quick``: 1 s), sampled every
dt_out = 1 ms. The yardstick is cvodes at rtol 1e-12, atol 1e-14; every contender must
reach max |y - y_ref| <= 1e-6 rad on that grid, and reports the accuracy it reached
beside its time.

Tuning, the same for all: a contender has one or more *ladders* of settings, from the
cheapest (loosest tolerance, largest step) to the dearest. Each ladder is walked until
a setting meets the accuracy; that setting is then timed, warm (its accuracy run is the
warm-up), median of ``repeat`` (>= 3) runs. A contender's entry is its fastest ladder.

Contenders: SciPy ``solve_ivp`` with the CasADi Function called from Python as its
right-hand side (LSODA with the CasADi Jacobian, and RK45: what most users write);
python-control (:func:`flexarm_sym.analysis.interop.to_nlsys` with ``input_output_response``, its
default RK45 and LSODA);
numba (:mod:`flexarm_sym.report.bench_numba`, a hand-written njit loop and RK4); the project's
``simulate`` with the CasADi VM and compiled (ladders: cvodes tolerances, RK4 steps);
the generated C's ``flexarm_rollout`` (RK4, ladder of steps: the largest that meets the
accuracy). "limit" is that rollout's evaluations times the measured cost of one compiled
``flexarm_closed_loop``. Throughput: :func:`flexarm_sym.simulation.batch.batch_rollout` of
Monte Carlo samples of the designed preset (arm parameters +-5 %, controller's model
pinned) on every core, in 20-s runs per second.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..outputs import Record
from ..settings import Settings, designed_settings, settings_hash

ACCURACY = 1e-6  # rad: max |y - y_ref| on the output grid every contender must reach
REFERENCE = {"simulation.rtol": 1e-12, "simulation.atol": 1e-14}
STEP_DIVISORS = (1, 2, 3, 4, 5, 6, 8)  # RK4 steps dt_out / k
RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)  # adaptive ladders; atol = rtol / 100 (the defaults' ratio)


@dataclass
class Entry:
    """One contender's result: its fastest ladder's setting that met the accuracy."""

    name: str
    seconds: float | None  # median of the timed runs; None if no setting met the accuracy
    max_abs_dy: float  # rad, against the reference, on the output grid
    evaluations: int | None  # right-hand-side evaluations of one run
    config: str
    setting: Any = None  # the ladder's value (an rtol, a step divisor, ...)
    times: list[float] = field(default_factory=list)
    tried: list[dict] = field(default_factory=list)  # every setting tried: config, max_abs_dy
    timed: list[dict] = field(default_factory=list)  # each ladder's first setting within the accuracy: config, seconds


@dataclass(frozen=True)
class BenchResult(Record):
    """What ``flexarm bench`` measured (:func:`run`); ``to_dict()`` is the JSON of ``flexarm bench --json``."""

    scenario: dict[str, Any]  # preset, t_final, dt_out, accuracy, reference, repeat, quick
    contenders: list[dict[str, Any]]  # each :class:`Entry` as a dict (its ladder's setting left out)
    speedup_vs_scipy: float | None  # the best SciPy contender's time / the C rollout's
    speedup_vs_scipy_method: str | None
    speedup_vs_python_control: float | None
    speedup_vs_numba: float | None
    speedup_compiled_vs_vm: float | None
    ratio_to_limit: float | None  # the C rollout's time / its evaluations times one evaluation
    controller_step_ns: float
    rhs_ns: float
    throughput_runs_per_s: float
    throughput: dict[str, Any]
    machine: dict[str, Any]
    wall_s: float
    flexarm_sym_version: str
    settings_sha256: str  # of the scenario's settings (the designed preset)


@dataclass
class Contender:
    """One way of simulating the scenario: its ladders of settings, how to run one, how to name it.

    ``run(setting) -> (y on the output grid, right-hand-side evaluations)``;
    ``describe(setting) -> str``.
    """

    name: str
    ladders: list[list[Any]]
    run: Callable[[Any], tuple[np.ndarray, int]]  # setting -> (y on the grid, evaluations)
    describe: Callable[[Any], str]


def _error(y: np.ndarray, y_ref: np.ndarray) -> float:
    if len(y) != len(y_ref) or not np.isfinite(y).all():
        return float("inf")
    return float(np.max(np.abs(y - y_ref)))


def tune_and_time(c: Contender, y_ref: np.ndarray, repeat: int, log: Callable[[str], None] | None = None) -> Entry:
    """Walk each ladder to the first setting within ACCURACY, time it, keep the fastest.

    Parameters
    ----------
    c : Contender
        The contender.
    y_ref : numpy.ndarray
        The reference's y on the output grid.
    repeat : int
        Timed runs of each setting within the accuracy (the median is reported).
    log : callable, optional
        ``log(text)`` for progress.

    Returns
    -------
    Entry
        The fastest ladder's setting within the accuracy, or the last one tried (seconds
        None) if no setting met it; with every setting tried and timed.

    Raises
    ------
    ValueError
        If the contender has no setting at all.
    """
    best: Entry | None = None
    tried: list[dict] = []
    timed: list[dict] = []
    last: tuple[Any, float, int] | None = None
    for ladder in c.ladders:
        for setting in ladder:
            y, evals = c.run(setting)
            err = _error(y, y_ref)
            tried.append({"config": c.describe(setting), "max_abs_dy": err})
            last = (setting, err, evals)
            if log:
                log(f"  {c.name}: {c.describe(setting)}: max |dy| = {err:.3g} rad")
            if err > ACCURACY:
                continue
            times = []
            for _ in range(repeat):
                start = time.perf_counter()
                c.run(setting)
                times.append(time.perf_counter() - start)
            seconds = statistics.median(times)
            entry = Entry(c.name, seconds, err, evals, c.describe(setting), setting, times)
            timed.append({"config": entry.config, "seconds": seconds, "max_abs_dy": err, "evaluations": evals})
            if best is None or best.seconds is None or seconds < best.seconds:
                best = entry
            break
    if best is None:
        if last is None:
            raise ValueError(f"{c.name}: no ladder has a setting")
        setting, err, evals = last
        best = Entry(c.name, None, err, evals, c.describe(setting) + " (accuracy not reached)", setting)
    best.tried, best.timed = tried, timed
    return best


def _scenario(quick: bool) -> tuple[Settings, float]:
    return designed_settings(), (1.0 if quick else 20.0)


def _contenders(s: Settings, model, t_final: float, grid: np.ndarray, src) -> tuple[list[Contender], dict]:
    import casadi as ca
    from scipy.integrate import solve_ivp

    from ..analysis import interop
    from ..codegen import clib
    from ..simulation.simulation import simulate
    from . import bench_numba

    p, X0 = model.p, model.initial_state
    dt_out = float(grid[1] - grid[0])
    n_out = len(grid) - 1

    # SciPy: the CasADi Function called from Python, as most users write it
    t_s, X_s = ca.SX.sym("t"), ca.SX.sym("X", model.n_states)
    jac_f = ca.Function("closed_loop_jacobian", [t_s, X_s], [ca.jacobian(model.closed_loop(t_s, X_s, p), X_s)])

    def rhs(t, x):
        return np.asarray(model.closed_loop(t, x, p)).ravel()

    def jac(t, x):
        return np.asarray(jac_f(t, x))

    def scipy_run(method):
        def run(rtol):
            kw = {"jac": jac} if method == "LSODA" else {}
            sol = solve_ivp(rhs, (0.0, t_final), X0, method=method, t_eval=grid, rtol=rtol, atol=rtol / 100, **kw)
            return sol.y[0], int(sol.nfev)

        return run

    # python-control: the loop as an nlsys; its default solver (RK45) and LSODA (python-control
    # passes no Jacobian: LSODA differences it), evaluations counted
    sys_ = interop.to_nlsys(model)
    counted = {"n": 0}
    update = sys_.updfcn

    def counting(t, x, u, params):
        counted["n"] += 1
        return update(t, x, u, params)

    sys_.updfcn = counting
    U = interop.reference_inputs(model, grid)

    def control_run(setting):
        import control

        method, rtol = setting
        counted["n"] = 0
        resp = control.input_output_response(
            sys_, grid, U, X0=X0, solve_ivp_method=method, solve_ivp_kwargs={"rtol": rtol, "atol": rtol / 100}
        )
        return np.asarray(resp.outputs[0]), counted["n"]

    q = bench_numba.parameters(s)

    def numba_run(k):
        y, _ = bench_numba.rk4_rollout(X0, q, dt_out / k, k * n_out, k)
        return y, 4 * k * n_out

    def simulate_run(rhs_kind):
        def run(setting):
            kind, value = setting
            if kind == "cvodes":
                over = {"simulation.rtol": value, "simulation.atol": value / 100}
            else:
                over = {"simulation.integrator": "rk", "simulation.fixed_step": dt_out / value}
            r = simulate(s.replace(over | {"simulation.rhs": rhs_kind, "simulation.t_final": t_final}), model=model)
            return r.X[: r.n_grid, 0], int(r.stats["nfevals"])

        return run

    lib = clib.build(src)
    rollout_fn = clib.CFunction(lib, "flexarm_rollout")

    def c_run(k):
        y, _ = clib.rollout(lib, X0, p, dt_out / k, k * n_out, k, fn=rollout_fn)
        return y, 4 * k * n_out

    def simulate_describe(setting):
        kind, value = setting
        return f"cvodes rtol={value:g}" if kind == "cvodes" else f"rk fixed_step={dt_out / value:g} s"

    steps = list(STEP_DIVISORS)
    sim_ladders: list[list[Any]] = [[("cvodes", r) for r in RTOLS[:5]], [("rk", k) for k in steps]]
    control_ladders = [[("RK45", r) for r in RTOLS], [("LSODA", r) for r in RTOLS]]
    contenders = [
        Contender("scipy LSODA (CasADi Jacobian)", [list(RTOLS)], scipy_run("LSODA"), lambda r: f"rtol={r:g}"),
        Contender("scipy RK45", [list(RTOLS)], scipy_run("RK45"), lambda r: f"rtol={r:g}"),
        Contender("python-control nlsys", control_ladders, control_run, lambda mr: f"{mr[0]} rtol={mr[1]:g}"),
        Contender("numba RK4", [steps], numba_run, lambda k: f"dt={dt_out / k:g} s"),
        Contender("simulate (VM)", sim_ladders, simulate_run("vm"), simulate_describe),
        Contender("simulate (compiled)", sim_ladders, simulate_run("compiled"), simulate_describe),
        Contender("C rollout (flexarm_rollout)", [steps], c_run, lambda k: f"dt={dt_out / k:g} s"),
    ]
    return contenders, {"lib": lib}


def _call_costs(lib, model, X_traj: np.ndarray, n_calls: int) -> tuple[float, float]:
    """ns per call of flexarm_closed_loop and of flexarm_controller_step (one RK4 step of the
    controller), median of 3, on states along the reference trajectory."""
    from ..codegen import clib
    from ..model.closed_loop import SLICES

    n_x = SLICES["x"].stop
    rhs = [
        clib.time_calls(lib, "flexarm_closed_loop", [np.array([3.0]), X_traj[0], model.p], 1, X_traj, n_calls)
        for _ in range(3)
    ]
    inputs = [
        np.array([3.0]),
        X_traj[0, :1],
        np.array([-0.9]),
        np.array([0.5]),
        X_traj[0, n_x:],
        model.p,
        np.array([5e-4]),
    ]
    ctrl = [clib.time_calls(lib, "flexarm_controller_step", inputs, 4, X_traj[:, n_x:], n_calls) for _ in range(3)]
    return statistics.median(rhs), statistics.median(ctrl)


def _throughput(s: Settings, t_final: float, dt: float, dt_out: float, n_samples: int, repeat: int) -> dict:
    from ..simulation.batch import batch_inputs, batch_rollout

    rng = np.random.default_rng(20231019)
    pinned = s.with_nominal_pinned()
    keys = ("J1", "J2", "F1", "F2", "K", "Kt", "Kb", "R", "L")
    samples = [
        pinned.replace({f"arm.{k}": getattr(s.arm, k) * (1 + 0.05 * rng.uniform(-1, 1)) for k in keys})
        for _ in range(n_samples)
    ]
    P, X0 = batch_inputs(samples)
    first = batch_rollout(P, X0, t_final, dt, dt_out)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        batch_rollout(P, X0, t_final, dt, dt_out)
        times.append(time.perf_counter() - start)
    wall = statistics.median(times)
    # runs per second of the 20-s scenario: a shorter (quick) horizon is scaled to 20 s
    return {
        "runs_per_s": n_samples / wall * (t_final / 20.0),
        "samples": n_samples,
        "threads": first.threads,
        "seconds": wall,
        "times": times,
        "dt": dt,
        "compiled": first.compiled,
        "finite": int(first.finite.sum()),
    }


def machine() -> dict:
    """What the numbers were measured on.

    Returns
    -------
    dict
        ``cpu``, ``cores``, ``platform``, ``load_average`` and the ``versions`` of Python,
        numpy, scipy, casadi, numba and control.
    """
    import casadi
    import numpy
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # not in casadi's stubs
    }
    for name in ("numba", "control"):
        try:
            versions[name] = __import__(name).__version__
        except ImportError:
            versions[name] = None
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "load_average": load,
        "versions": versions,
    }


def run(
    quick: bool = False,
    repeat: int = 3,
    src: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> BenchResult:
    """The whole benchmark (see the module docstring).

    Parameters
    ----------
    quick : bool
        1 s of the scenario instead of 20 s (a smoke test).
    repeat : int
        Timed runs per contender, median reported (>= 3 unless quick).
    src : str or Path, optional
        The folder with the generated flexarm.c (default the repository's generated/).
    log : callable, optional
        ``log(text)`` for progress.

    Returns
    -------
    BenchResult
        Every contender's entry, the speed-ups, per-call costs, the batch's throughput and
        the machine; ``to_dict()`` is the JSON of ``flexarm bench --json``.

    Raises
    ------
    ValueError
        If ``repeat`` < 3 for a full run.
    RuntimeError
        If the reference run fails.
    """
    from ..model.model import build_model
    from ..simulation.simulation import simulate

    if repeat < 3 and not quick:
        raise ValueError("repeat must be >= 3 (the median of at least three runs)")
    wall = time.perf_counter()
    before = machine()
    s, t_final = _scenario(quick)
    model = build_model(s)
    ref = simulate(s.replace(REFERENCE | {"simulation.t_final": t_final}), model=model)
    if ref.status != "ok":
        raise RuntimeError(f"the reference run failed: {ref.message}")
    grid, y_ref = ref.t[: ref.n_grid], ref.X[: ref.n_grid, 0]
    contenders, extra = _contenders(s, model, t_final, grid, src)
    entries = []
    for c in contenders:
        if log:
            log(f"{c.name} ...")
        entries.append(tune_and_time(c, y_ref, repeat, log))
    by = {e.name: e for e in entries}
    c_roll = by["C rollout (flexarm_rollout)"]
    rhs_ns, ctrl_ns = _call_costs(
        extra["lib"], model, ref.X[: ref.n_grid : max(1, ref.n_grid // 1000)], 20_000 if quick else 200_000
    )
    limit_s = c_roll.evaluations * rhs_ns * 1e-9 if c_roll.evaluations else None
    entries.append(
        Entry(
            "limit (rollout evaluations x compiled evaluation)",
            limit_s,
            c_roll.max_abs_dy,
            c_roll.evaluations,
            f"{c_roll.evaluations} x {rhs_ns:.0f} ns",
        )
    )
    dt_out = float(grid[1] - grid[0])
    # the batch runs at the rollout's step (the largest RK4 step within the accuracy)
    dt_c = dt_out / (c_roll.setting if c_roll.seconds is not None else STEP_DIVISORS[-1])
    throughput = _throughput(s, t_final, dt_c, dt_out, 4 if quick else 16, repeat)

    def ratio(a: str, b: str) -> float | None:
        x, y = by[a].seconds, by[b].seconds
        return x / y if x is not None and y else None

    timed_scipy = [by[n] for n in ("scipy LSODA (CasADi Jacobian)", "scipy RK45") if by[n].seconds is not None]
    scipy_best = min(timed_scipy, key=lambda e: e.seconds or 0.0, default=None)  # seconds is not None here
    c_s = c_roll.seconds
    return BenchResult(
        scenario={
            "preset": "designed",
            "t_final": t_final,
            "dt_out": float(grid[1] - grid[0]),
            "accuracy": ACCURACY,
            "reference": "cvodes rtol 1e-12 atol 1e-14",
            "repeat": repeat,
            "quick": quick,
        },
        contenders=[{k: v for k, v in asdict(e).items() if k != "setting"} for e in entries],
        speedup_vs_scipy=scipy_best.seconds / c_s if scipy_best and scipy_best.seconds and c_s else None,
        speedup_vs_scipy_method=scipy_best.name if scipy_best else None,
        speedup_vs_python_control=ratio("python-control nlsys", "C rollout (flexarm_rollout)"),
        speedup_vs_numba=ratio("numba RK4", "C rollout (flexarm_rollout)"),
        speedup_compiled_vs_vm=ratio("simulate (VM)", "simulate (compiled)"),
        ratio_to_limit=c_s / limit_s if c_s and limit_s else None,
        controller_step_ns=ctrl_ns,
        rhs_ns=rhs_ns,
        throughput_runs_per_s=throughput["runs_per_s"],
        throughput=throughput,
        machine=before | {"load_average_after": machine()["load_average"]},
        wall_s=time.perf_counter() - wall,
        flexarm_sym_version=__version__,
        settings_sha256=settings_hash(s),
    )


def format_table(report: BenchResult) -> str:
    """The report as the README's Markdown table plus the ratios.

    Parameters
    ----------
    report : BenchResult
        :func:`run`'s result.

    Returns
    -------
    str
        The table and two lines of ratios and machine.
    """
    rows = ["| contender | setting | seconds | max abs dy [rad] | evaluations |", "|---|---|---|---|---|"]
    for e in report.contenders:
        sec = "-" if e["seconds"] is None else f"{e['seconds']:.4g}"
        ev = "-" if e["evaluations"] is None else f"{e['evaluations']:,}".replace(",", " ")
        rows.append(f"| {e['name']} | {e['config']} | {sec} | {e['max_abs_dy']:.2g} | {ev} |")

    def g(key: str, fmt: str = "{:.3g}") -> str:
        v = report[key]
        return "-" if v is None else fmt.format(v)

    m = report.machine
    rows += [
        "",
        f"C rollout vs {report.speedup_vs_scipy_method}: {g('speedup_vs_scipy')}x; "
        f"vs python-control: {g('speedup_vs_python_control')}x; vs numba: {g('speedup_vs_numba')}x; "
        f"simulate compiled vs VM: {g('speedup_compiled_vs_vm')}x; rollout / limit: {g('ratio_to_limit')}; "
        f"flexarm_closed_loop {g('rhs_ns', '{:.0f}')} ns, flexarm_controller_step "
        f"{g('controller_step_ns', '{:.0f}')} ns; batch: {g('throughput_runs_per_s', '{:.1f}')} designed 20-s "
        f"runs/s on {report.throughput['threads']} threads",
        f"machine: {m['cpu']}, {m['cores']} cores, load average {m['load_average']} -> "
        f"{m['load_average_after']}; {report.scenario['t_final']:g} s of the designed preset, median of "
        f"{report.scenario['repeat']}",
    ]
    return "\n".join(rows)


def main_log(text: str) -> None:
    """Progress to stderr, flushed (the ``log`` of :func:`run` on a terminal).

    Parameters
    ----------
    text : str
        One line.
    """
    print(text, file=sys.stderr, flush=True)
