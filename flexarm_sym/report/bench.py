"""``flexarm bench``: one scenario, every way of simulating it, each at the same accuracy.

The scenario is the designed preset for 20 s (``--quick``: 1 s), sampled every
dt_out = 1 ms. The yardstick is cvodes at rtol 1e-12, atol 1e-14; every contender must
reach max |y - y_ref| <= 1e-6 rad on that grid, and reports the accuracy it reached
beside its time.

Tuning, the same for all: a contender has one or more *ladders* of settings, from the
cheapest (loosest tolerance, largest step) to the dearest. Each ladder is walked until
a setting meets the accuracy; that setting is then timed, warm (its accuracy run is the
warm-up), median of ``repeat`` (>= 3) runs. A contender's entry is its fastest ladder.

Contenders, each on equal terms: SciPy ``solve_ivp`` with the loop compiled (CasADi's C, as
``simulate``'s) and called on buffers with p bound (:class:`flexarm_sym.model.fastcall.Bound`),
LSODA with the compiled Jacobian and RK45; python-control
(:func:`flexarm_sym.analysis.interop.to_nlsys` compiled, with ``input_output_response``, RK45
and LSODA; an nlsys carries no Jacobian, so LSODA gets
:func:`flexarm_sym.analysis.interop.nlsys_jacobian` through ``solve_ivp_kwargs``);
numba (:mod:`flexarm_sym.report.bench_numba`, a hand-written njit loop and RK4); the project's
``simulate`` with the CasADi VM and compiled (ladders: cvodes tolerances, RK4 steps);
the generated C's ``flexarm_rollout`` (RK4, ladder of steps: the largest that meets the
accuracy); the C fast path of ``montecarlo --backend c`` (:mod:`flexarm_sym.simulation.c_backend`)
by Dormand-Prince 5(4), by Dormand-Prince 8(5,3) and by the Adams-Bashforth-Moulton PECE method of
variable order (ladder: the tolerances), each computing what every other contender computes, y
on the grid (``c_backend.trajectory(metrics=False)``); the fastest C contender within the
accuracy is ``c_fast_path``, the one the ratios are of. The Monte Carlo's own run of the Adams
method, which evaluates the signals, the limits and the metrics at every grid time as well, is
timed beside them (:data:`FAST_MC`, ``monte_carlo_run_s``; its ladder stops where the Adams row's
does, y being the same bits). Each row gives
the RHS evaluations, the Jacobian evaluations, the cost of one evaluation and the time outside
the RHS (measured around each call for the contenders
called from Python, else estimated from the cost per evaluation timed on its own).

"limit" is a bound no contender's own cost sets (:func:`independent_limit`): the fewest RHS
evaluations any method of the bench needs for the accuracy (any ladder's setting within it;
Jacobian evaluations not counted, so it is a lower bound for the implicit methods) times the
cheapest RHS evaluation of any contender (the generated C's ``flexarm_closed_loop`` or numba's
``closed_loop``, each timed inside its own loop); ``ratio_to_limit`` is the C fast path's time
over it. ``simulate_over_c`` is ``simulate``'s default path (compiled, cvodes) at the accuracy
over the C fast path. Throughput: :func:`flexarm_sym.simulation.batch.batch_rollout` of
Monte Carlo samples of the designed preset (arm parameters +-5 %, controller's model
pinned) on every core, in 20-s runs per second; the C fast path's batch by ``c_fast_path``'s
integrator at its setting (DP54 at the preset's tolerances when the RK4 rollout is the fast path).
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
from ..settings import Settings, preset, settings_hash

PRESET = "designed"  # the scenario's preset
RK4_ROLLOUT = "C rollout (flexarm_rollout)"  # the generated C's RK4 rollout, p an input
FAST = "C fast path (DP54, flexarm_mc)"  # montecarlo --backend c's integrator on the folded loop
FAST853 = "C fast path (DOP853, flexarm_mc)"  # the same loop by Dormand-Prince 8(5,3) (c_backend.library(method=))
FAST_ADAMS = "C fast path (Adams, flexarm_mc)"  # and by Adams-Bashforth-Moulton PECE, orders 1 .. 12
FAST_METHODS = {FAST: "dp54", FAST853: "dop853", FAST_ADAMS: "adams"}  # the C fast path's contenders, by method
FAST_MC = "C Monte Carlo run (Adams, flexarm_mc: y, signals, limits, metrics on the grid)"  # not a fast path contender
FAST_RHS = "C flexarm_mc_rhs (p folded but q)"
ACCURACY = 1e-6  # rad: max |y - y_ref| on the output grid every contender must reach
REFERENCE = {"simulation.rtol": 1e-12, "simulation.atol": 1e-14}
STEP_DIVISORS = (1, 2, 3, 4, 5, 6, 8)  # RK4 steps dt_out / k
RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)  # adaptive ladders; atol = rtol / 100 (the defaults' ratio)


@dataclass
class Entry:
    """One contender's result: its fastest ladder's setting that met the accuracy.

    ``inside_rhs_s`` is the time inside the right-hand side (and Jacobian) of one run:
    measured around each call for the contenders that call them from Python (an
    instrumented run of the same setting), else ``evaluations x ns_per_evaluation`` with the
    contender's cost per evaluation timed on its own (``inside_measured`` False; a cvodes
    run's Jacobian evaluations are then in ``outside_rhs_s``). ``outside_rhs_s`` is the rest
    of the run's time: the solver, the interpolation, the Python between the calls.
    """

    name: str
    seconds: float | None  # median of the timed runs; None if no setting met the accuracy
    max_abs_dy: float | None  # rad, against the reference, on the output grid (None for the limit)
    evaluations: int | None  # right-hand-side evaluations of one run
    config: str
    setting: Any = None  # the ladder's value (an rtol, a step divisor, ...)
    times: list[float] = field(default_factory=list)
    tried: list[dict] = field(default_factory=list)  # every setting tried: config, max_abs_dy
    timed: list[dict] = field(default_factory=list)  # each ladder's first setting within the accuracy: config, seconds
    jacobian_evaluations: int | None = None  # of one run (cvodes: its linear-solver setups, nlinsetups)
    ns_per_evaluation: float | None = None  # one right-hand-side evaluation as this contender calls it
    inside_rhs_s: float | None = None
    outside_rhs_s: float | None = None
    inside_measured: bool = False


@dataclass(frozen=True)
class BenchResult(Record):
    """What ``flexarm bench`` measured (:func:`run`); ``to_dict()`` is the JSON of ``flexarm bench --json``."""

    scenario: dict[str, Any]  # preset, t_final, dt_out, accuracy, reference, repeat, quick
    contenders: list[dict[str, Any]]  # each :class:`Entry` as a dict (its ladder's setting left out)
    c_fast_path: str  # the C contender the ratios are of: the faster of the DP54 fast path and the RK4 rollout
    speedup_vs_scipy: float | None  # the best SciPy contender's time / the C fast path's
    speedup_vs_scipy_method: str | None
    speedup_vs_python_control: float | None
    speedup_vs_numba: float | None
    speedup_compiled_vs_vm: float | None
    ratio_to_limit: float | None  # the C fast path's time / limit_s
    limit_evaluations: int | None  # the fewest RHS evaluations any method of the bench needs for ACCURACY
    limit_evaluations_by: str | None  # which contender and setting
    limit_ns_per_evaluation: float  # the cheapest RHS of any contender (numba's or the C's)
    limit_ns_by: str
    limit_s: float | None  # limit_evaluations x limit_ns_per_evaluation
    simulate_over_c: float | None  # simulate's default path (compiled, cvodes) / the C fast path, same accuracy
    monte_carlo_run_s: float | None  # FAST_MC's time: the Adams run with the signals and metrics on the grid
    monte_carlo_run_speedup_vs_scipy: float | None  # the best SciPy contender's time / monte_carlo_run_s
    rk4_rollout_s: float | None  # the generated C's RK4 rollout (the C contender before the fast path)
    controller_step_ns: float
    rhs_ns: float  # flexarm_closed_loop of the generated C, per call
    numba_rhs_ns: float  # bench_numba.closed_loop, per call
    fast_rhs_ns: float | None  # flexarm_mc_rhs (p folded but the drawn entries), per call
    throughput_runs_per_s: float  # the faster batch's: the C fast path's (fast_throughput) or the RK4 one
    throughput: dict[str, Any]  # the RK4 batch (batch_rollout)
    fast_throughput: dict[str, Any] | None  # the C fast path's batch (flexarm_mc_run, every core)
    machine: dict[str, Any]
    wall_s: float
    flexarm_sym_version: str
    settings_sha256: str  # of the scenario's settings (the designed preset)


@dataclass
class Run:
    """One run of a contender: y on the output grid, its evaluations and, when measured, the time inside them."""

    y: np.ndarray
    evaluations: int
    jacobian_evaluations: int = 0
    inside_s: float | None = None  # time inside the RHS and Jacobian calls (instrumented runs only)
    rhs_s: float | None = None  # of which inside the RHS


@dataclass
class Contender:
    """One way of simulating the scenario: its ladders of settings, how to run one, how to name it.

    ``run(setting, instrument) -> Run``; with ``instrument`` the contender times its
    right-hand side's calls (if it can: those called from Python), else it runs as fast as it
    can. ``describe(setting) -> str``. ``ns_per_evaluation``: its cost of one evaluation,
    timed on its own, for the contenders that cannot be instrumented.
    """

    name: str
    ladders: list[list[Any]]
    run: Callable[[Any, bool], Run]
    describe: Callable[[Any], str]
    ns_per_evaluation: float | None = None


class _Counted:
    """A function that counts its calls and, while ``timing``, the seconds spent inside them."""

    def __init__(self, fn: Callable[..., Any]):
        self.fn, self.n, self.seconds, self.timing = fn, 0, 0.0, False

    def reset(self, timing: bool) -> None:
        self.n, self.seconds, self.timing = 0, 0.0, timing

    def __call__(self, *args: Any) -> Any:
        self.n += 1
        if not self.timing:
            return self.fn(*args)
        start = time.perf_counter()
        out = self.fn(*args)
        self.seconds += time.perf_counter() - start
        return out


def _error(y: np.ndarray, y_ref: np.ndarray) -> float:
    if len(y) != len(y_ref) or not np.isfinite(y).all():
        return float("inf")
    return float(np.max(np.abs(y - y_ref)))


def tune_and_time(c: Contender, y_ref: np.ndarray, repeat: int, log: Callable[[str], None] | None = None) -> Entry:
    """Walk each ladder to the first setting within ACCURACY, time it, keep the fastest.

    Each setting is first run instrumented (it is the accuracy run and the warm-up, and gives
    the time inside the right-hand side); a setting within the accuracy is then timed
    without instrumentation, ``repeat`` times.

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
    last: tuple[Any, float, Run] | None = None
    for ladder in c.ladders:
        for setting in ladder:
            start = time.perf_counter()
            r = c.run(setting, True)
            instrumented_s = time.perf_counter() - start
            err = _error(r.y, y_ref)
            tried.append({"config": c.describe(setting), "max_abs_dy": err})
            last = (setting, err, r)
            if log:
                log(f"  {c.name}: {c.describe(setting)}: max |dy| = {err:.3g} rad")
            if err > ACCURACY:
                continue
            times = []
            for _ in range(repeat):
                start = time.perf_counter()
                c.run(setting, False)
                times.append(time.perf_counter() - start)
            seconds = statistics.median(times)
            entry = Entry(c.name, seconds, err, r.evaluations, c.describe(setting), setting, times)
            entry.jacobian_evaluations = r.jacobian_evaluations
            if r.inside_s is not None:  # measured around each call, in the instrumented run
                entry.inside_rhs_s, entry.inside_measured = r.inside_s, True
                entry.outside_rhs_s = instrumented_s - r.inside_s
                entry.ns_per_evaluation = (r.rhs_s if r.rhs_s is not None else r.inside_s) / max(1, r.evaluations) * 1e9
            elif c.ns_per_evaluation is not None:
                entry.ns_per_evaluation = c.ns_per_evaluation
                entry.inside_rhs_s = r.evaluations * c.ns_per_evaluation * 1e-9
                entry.outside_rhs_s = seconds - entry.inside_rhs_s
            timed.append(
                {
                    "config": entry.config,
                    "seconds": seconds,
                    "max_abs_dy": err,
                    "evaluations": r.evaluations,
                    "jacobian_evaluations": r.jacobian_evaluations,
                }
            )
            if best is None or best.seconds is None or seconds < best.seconds:
                best = entry
            break
    if best is None:
        if last is None:
            raise ValueError(f"{c.name}: no ladder has a setting")
        setting, err, r = last
        best = Entry(c.name, None, err, r.evaluations, c.describe(setting) + " (accuracy not reached)", setting)
        best.jacobian_evaluations = r.jacobian_evaluations
    best.tried, best.timed = tried, timed
    return best


def independent_limit(entries: list[Entry], rhs_ns: dict[str, float]) -> dict[str, Any]:
    """The limit no contender's own cost sets: the fewest evaluations times the cheapest evaluation.

    Parameters
    ----------
    entries : list of Entry
        The contenders' results; every setting within the accuracy of every ladder
        (``Entry.timed``) counts, not only each contender's fastest.
    rhs_ns : dict of str to float
        The cost of one right-hand-side evaluation [ns] of the contenders whose RHS is not
        called from Python (the generated C's ``flexarm_closed_loop``, numba's).

    Returns
    -------
    dict
        ``limit_evaluations`` (None when no setting met the accuracy) and
        ``limit_evaluations_by`` (contender: config), ``limit_ns_per_evaluation`` and
        ``limit_ns_by``, ``limit_s`` = their product in seconds (None without evaluations).
    """
    met = [(t["evaluations"], f"{e.name}: {t['config']}") for e in entries for t in e.timed if t["evaluations"]]
    evaluations, by = min(met, default=(None, None))
    cheapest = min(rhs_ns, key=rhs_ns.__getitem__)
    ns = rhs_ns[cheapest]
    return {
        "limit_evaluations": evaluations,
        "limit_evaluations_by": by,
        "limit_ns_per_evaluation": ns,
        "limit_ns_by": cheapest,
        "limit_s": evaluations * ns * 1e-9 if evaluations else None,
    }


def _scenario(quick: bool) -> tuple[Settings, float]:
    return preset(PRESET), (1.0 if quick else 20.0)


def _per_sample_ns(fn, grid: np.ndarray, X_traj: np.ndarray, p: np.ndarray, repeat: int = 3) -> float:
    """ns per evaluation of ``fn(t, X, p)`` over the trajectory's states, mapped (no Python per sample)."""
    from ..model.fastcall import SampleMap

    f = SampleMap(fn)
    ts = np.linspace(grid[0], grid[-1], len(X_traj))
    f(ts, X_traj, p)  # builds the map
    best = []
    for _ in range(repeat):
        start = time.perf_counter()
        f(ts, X_traj, p)
        best.append(time.perf_counter() - start)
    return statistics.median(best) / len(X_traj) * 1e9


def _contenders(
    s: Settings,
    model,
    t_final: float,
    grid: np.ndarray,
    lib,
    X_traj: np.ndarray,
    costs: dict[str, float],
    fast_libs: dict[str, Any] | None = None,
) -> list[Contender]:
    import casadi as ca
    from scipy.integrate import solve_ivp

    from ..analysis import interop
    from ..codegen import clib
    from ..model.fastcall import Bound
    from ..simulation.compiled import compile_functions
    from ..simulation.simulation import simulate
    from . import bench_numba

    rhs_ns, numba_ns = costs["C flexarm_closed_loop"], costs["numba closed_loop"]
    p, X0 = model.p, model.initial_state
    dt_out = float(grid[1] - grid[0])
    n_out = len(grid) - 1

    # SciPy: the loop compiled (CasADi's C, as simulate's), called on buffers with p bound, and its Jacobian
    t_s, X_s, p_s = ca.SX.sym("t"), ca.SX.sym("X", model.n_states), ca.SX.sym("p", len(p))
    jac_fn = ca.Function(
        "closed_loop_jacobian",
        [t_s, X_s, p_s],
        [ca.jacobian(model.closed_loop(t_s, X_s, p_s), X_s)],
        ["t", "X", "p"],
        ["J"],
    )
    lib_rhs = compile_functions("flexarm_bench_rhs", [model.closed_loop, jac_fn])
    kind = "vm" if lib_rhs is None else "compiled"
    f_fn, j_fn = (model.closed_loop, jac_fn) if lib_rhs is None else (lib_rhs[0], lib_rhs[1])
    f_bound, j_bound = Bound(f_fn, {2: p}), Bound(j_fn, {2: p})
    rhs = _Counted(lambda t, x: f_bound(t, x)[0])
    jac = _Counted(lambda t, x: j_bound(t, x)[0].T)  # a buffer's (cols, rows) is the matrix transposed
    ns_compiled = _per_sample_ns(f_fn, grid, X_traj, p)
    ns_vm = _per_sample_ns(model.closed_loop, grid, X_traj, p)

    def scipy_run(method):
        def run(rtol, instrument):
            rhs.reset(instrument)
            jac.reset(instrument)
            kw = {"jac": jac} if method == "LSODA" else {}
            sol = solve_ivp(rhs, (0.0, t_final), X0, method=method, t_eval=grid, rtol=rtol, atol=rtol / 100, **kw)
            inside = rhs.seconds + jac.seconds if instrument else None
            return Run(sol.y[0], rhs.n, jac.n, inside, rhs.seconds if instrument else None)

        return run

    # python-control: the loop as an nlsys (compiled, on buffers); an nlsys carries no Jacobian, so
    # LSODA gets it through solve_ivp_kwargs (interop.nlsys_jacobian, with python-control's interpolation)
    sys_ = interop.to_nlsys(model, rhs="compiled")
    U = interop.reference_inputs(model, grid)
    update = _Counted(sys_.updfcn)
    sys_.updfcn = update
    nl_jac = _Counted(interop.nlsys_jacobian(model, grid, U, rhs="compiled"))

    def control_run(setting, instrument):
        import control

        method, rtol = setting
        update.reset(instrument)
        nl_jac.reset(instrument)
        kw: dict[str, Any] = {"rtol": rtol, "atol": rtol / 100} | ({"jac": nl_jac} if method == "LSODA" else {})
        resp = control.input_output_response(sys_, grid, U, X0=X0, solve_ivp_method=method, solve_ivp_kwargs=kw)
        inside = update.seconds + nl_jac.seconds if instrument else None
        return Run(np.asarray(resp.outputs[0]), update.n, nl_jac.n, inside, update.seconds if instrument else None)

    q = bench_numba.parameters(s)

    def numba_run(k, instrument):
        y, _ = bench_numba.rk4_rollout(X0, q, dt_out / k, k * n_out, k)
        return Run(y, 4 * k * n_out)

    def simulate_run(rhs_kind):
        def run(setting, instrument):
            kind, value = setting
            if kind == "cvodes":
                over = {"simulation.rtol": value, "simulation.atol": value / 100}
            else:
                over = {"simulation.integrator": "rk", "simulation.fixed_step": dt_out / value}
            r = simulate(s.replace(over | {"simulation.rhs": rhs_kind, "simulation.t_final": t_final}), model=model)
            return Run(r.X[: r.n_grid, 0], int(r.stats["nfevals"]), int(r.stats.get("nlinsetups", 0) or 0))

        return run

    rollout_fn = clib.CFunction(lib, "flexarm_rollout")

    def c_run(k, instrument):
        y, _ = clib.rollout(lib, X0, p, dt_out / k, k * n_out, k, fn=rollout_fn)
        return Run(y, 4 * k * n_out)

    def simulate_describe(setting):
        kind, value = setting
        return f"cvodes rtol={value:g}" if kind == "cvodes" else f"rk fixed_step={dt_out / value:g} s"

    steps = list(STEP_DIVISORS)
    sim_ladders: list[list[Any]] = [[("cvodes", r) for r in RTOLS[:5]], [("rk", k) for k in steps]]
    control_ladders = [[("RK45", r) for r in RTOLS], [("LSODA", r) for r in RTOLS]]

    def control_describe(mr):
        return f"{mr[0]} rtol={mr[1]:g}, rhs: compiled" + (
            ", jac: compiled (solve_ivp_kwargs)" if mr[0] == "LSODA" else ""
        )

    fast: list[Contender] = []
    s_fast = s.replace({"simulation.t_final": t_final})

    def fast_runner(flib, metrics=False):
        from ..simulation import c_backend

        def fast_run(rtol, instrument):
            y, out = c_backend.trajectory(s_fast, flib, rtol, rtol / 100, metrics=metrics)
            return Run(y, int(out[c_backend.N_RHS]))

        return fast_run

    for name, flib in (fast_libs or {}).items():
        if flib is not None:
            fast.append(
                Contender(
                    name,
                    [list(RTOLS)],
                    fast_runner(flib),
                    lambda r: f"rtol={r:g}, atol={r / 100:g}, p folded but the drawn entries",
                    costs[FAST_RHS],
                )
            )
    if (fast_libs or {}).get(FAST_ADAMS) is not None:
        fast.append(
            Contender(
                FAST_MC,
                [list(RTOLS)],
                fast_runner(fast_libs[FAST_ADAMS], metrics=True),  # type: ignore[index]
                lambda r: f"rtol={r:g}, atol={r / 100:g}, p folded but the drawn entries",
                costs[FAST_RHS],
            )
        )
    return [
        Contender(
            "scipy LSODA (compiled RHS and Jacobian)",
            [list(RTOLS)],
            scipy_run("LSODA"),
            lambda r: f"rtol={r:g}, rhs: {kind}, jac: {kind}",
        ),
        Contender("scipy RK45 (compiled RHS)", [list(RTOLS)], scipy_run("RK45"), lambda r: f"rtol={r:g}, rhs: {kind}"),
        Contender("python-control nlsys", control_ladders, control_run, control_describe),
        Contender("numba RK4", [steps], numba_run, lambda k: f"dt={dt_out / k:g} s", numba_ns),
        Contender("simulate (VM)", sim_ladders, simulate_run("vm"), simulate_describe, ns_vm),
        Contender("simulate (compiled)", sim_ladders, simulate_run("compiled"), simulate_describe, ns_compiled),
        Contender(RK4_ROLLOUT, [steps], c_run, lambda k: f"dt={dt_out / k:g} s", rhs_ns),
        *fast,
    ]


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


def _numba_cost(s: Settings, X_traj: np.ndarray, n_calls: int) -> float:
    """ns per call of bench_numba.closed_loop on the trajectory's states, timed inside one njit loop, median of 3."""
    from . import bench_numba

    q = bench_numba.parameters(s)
    bench_numba.time_closed_loop(3.0, X_traj, q, 10)  # compiled or loaded
    times = []
    for _ in range(3):
        start = time.perf_counter()
        bench_numba.time_closed_loop(3.0, X_traj, q, n_calls)
        times.append(time.perf_counter() - start)
    return statistics.median(times) / n_calls * 1e9


def _throughput(samples: list[Settings], t_final: float, dt: float, dt_out: float, repeat: int) -> dict:
    """The RK4 batch (:func:`flexarm_sym.simulation.batch.batch_rollout`) of ``samples``, in 20-s runs/s."""
    from ..simulation.batch import batch_inputs, batch_rollout

    n_samples = len(samples)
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


def _fast_throughput(samples: list[Settings], fast_lib, repeat: int, rtol: float | None = None) -> dict[str, Any]:
    """The C fast path's batch (flexarm_mc_run on every core) of the throughput's samples, in 20-s runs/s,
    at ``rtol`` (atol = rtol / 100; default the samples' tolerances)."""
    from ..simulation import c_backend

    if rtol is not None:
        samples = [x.replace({"simulation.rtol": rtol, "simulation.atol": rtol / 100}) for x in samples]
    threads = os.cpu_count() or 1
    first = c_backend.run_settings(samples, threads, fast_lib)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        c_backend.run_settings(samples, threads, fast_lib)
        times.append(time.perf_counter() - start)
    wall = statistics.median(times)
    t_final = samples[0].simulation.t_final
    return {
        "runs_per_s": len(samples) / wall * (t_final / 20.0),
        "samples": len(samples),
        "threads": threads,
        "seconds": wall,
        "times": times,
        "ok": int(np.sum(first[:, c_backend.STATUS] == 0)),
        "evaluations_per_run": float(np.mean(first[:, c_backend.N_RHS])),
        "method": fast_lib.method,
        "rtol": samples[0].simulation.rtol,
    }


def _throughputs(
    s: Settings,
    t_final: float,
    dt_out: float,
    c_roll: Entry,
    fast: Entry,
    fast_libs: dict[str, Any],
    quick: bool,
    repeat: int,
):
    """The RK4 batch (at the rollout's step: the largest RK4 step within the accuracy) and the C fast
    path's batch (None without its library) of the same Monte Carlo samples: by ``fast``'s integrator
    at its setting when it is one of flexarm_mc's, else by DP54 at the samples' tolerances."""
    dt_c = dt_out / (c_roll.setting if c_roll.seconds is not None else STEP_DIVISORS[-1])
    samples = _throughput_samples(s.replace({"simulation.t_final": t_final}), 4 if quick else 16)
    throughput = _throughput(samples, t_final, dt_c, dt_out, repeat)
    lib, rtol = fast_libs.get(fast.name), fast.setting
    if lib is None:
        lib, rtol = fast_libs.get(FAST), None
    return throughput, (_fast_throughput(samples, lib, repeat, rtol) if lib is not None else None)


def _throughput_samples(s: Settings, n_samples: int) -> list[Settings]:
    """Monte Carlo samples of the designed preset: arm parameters +-5 %, the controller's model pinned."""
    rng = np.random.default_rng(20231019)
    pinned = s.with_nominal_pinned()
    keys = ("J1", "J2", "F1", "F2", "K", "Kt", "Kb", "R", "L")
    return [
        pinned.replace({f"arm.{k}": getattr(s.arm, k) * (1 + 0.05 * rng.uniform(-1, 1)) for k in keys})
        for _ in range(n_samples)
    ]


def _reference(s: Settings, model, t_final: float):
    """The yardstick run (cvodes at :data:`REFERENCE`) and a thousand states along it."""
    from ..simulation.simulation import simulate

    ref = simulate(s.replace(REFERENCE | {"simulation.t_final": t_final}), model=model)
    if ref.status != "ok":
        raise RuntimeError(f"the reference run failed: {ref.message}")
    return ref, ref.X[: ref.n_grid : max(1, ref.n_grid // 1000)]


def _rhs_costs(s: Settings, lib, fast_lib, model, X_traj: np.ndarray, n_calls: int) -> tuple[dict[str, float], float]:
    """Each C or numba RHS's ns per evaluation, timed inside its own loop, and the controller step's ns."""
    rhs_ns, ctrl_ns = _call_costs(lib, model, X_traj, n_calls)
    costs = {"C flexarm_closed_loop": rhs_ns, "numba closed_loop": _numba_cost(s, X_traj, n_calls)}
    if fast_lib is not None:
        from ..simulation import c_backend

        costs[FAST_RHS] = statistics.median(c_backend.rhs_ns(s, fast_lib, X_traj, n_calls) for _ in range(3))
    return costs, ctrl_ns


def _fast_path(by: dict[str, Entry]) -> Entry:
    """The C fast path: the fastest of the C contenders that met the accuracy (the three integrators
    of flexarm_mc, the RK4 rollout; the RK4 rollout when none met it)."""
    met = [by[n] for n in (*FAST_METHODS, RK4_ROLLOUT) if n in by and by[n].seconds is not None]
    return min(met, key=lambda e: e.seconds or 0.0) if met else by[RK4_ROLLOUT]


def _ratios(by: dict[str, Entry], c: Entry, limit_s: float | None) -> dict[str, Any]:
    """The speed-ups of the C fast path ``c`` and its ratios to the limit and to ``simulate``."""

    def over_c(name: str) -> float | None:
        x = by[name].seconds
        return x / c.seconds if x is not None and c.seconds else None

    scipy_names = ("scipy LSODA (compiled RHS and Jacobian)", "scipy RK45 (compiled RHS)")
    timed_scipy = [by[n] for n in scipy_names if by[n].seconds is not None]
    scipy_best = min(timed_scipy, key=lambda e: e.seconds or 0.0, default=None)  # seconds is not None here
    vm, compiled = by["simulate (VM)"].seconds, by["simulate (compiled)"].seconds
    # simulate's default path: compiled, cvodes, at its first tolerance within the accuracy
    default = [x["seconds"] for x in by["simulate (compiled)"].timed if x["config"].startswith("cvodes")]
    mc_run = by[FAST_MC].seconds if FAST_MC in by else None
    return {
        "c_fast_path": c.name,
        "speedup_vs_scipy": over_c(scipy_best.name) if scipy_best else None,
        "speedup_vs_scipy_method": scipy_best.name if scipy_best else None,
        "speedup_vs_python_control": over_c("python-control nlsys"),
        "speedup_vs_numba": over_c("numba RK4"),
        "speedup_compiled_vs_vm": vm / compiled if vm is not None and compiled else None,
        "ratio_to_limit": c.seconds / limit_s if c.seconds and limit_s else None,
        "simulate_over_c": default[0] / c.seconds if default and c.seconds else None,
        "monte_carlo_run_s": mc_run,
        "monte_carlo_run_speedup_vs_scipy": scipy_best.seconds / mc_run
        if scipy_best and scipy_best.seconds and mc_run
        else None,
        "rk4_rollout_s": by[RK4_ROLLOUT].seconds,
    }


def _scenario_record(t_final: float, dt_out: float, repeat: int, quick: bool) -> dict[str, Any]:
    return {
        "preset": PRESET,
        "t_final": t_final,
        "dt_out": dt_out,
        "accuracy": ACCURACY,
        "reference": "cvodes rtol 1e-12 atol 1e-14",
        "repeat": repeat,
        "quick": quick,
    }


def _limit_entry(lim: dict[str, Any]) -> Entry:
    return Entry(
        "limit (fewest evaluations x cheapest evaluation)",
        lim["limit_s"],
        None,
        lim["limit_evaluations"],
        f"{lim['limit_evaluations']} ({lim['limit_evaluations_by']}) x {lim['limit_ns_per_evaluation']:.0f} ns "
        f"({lim['limit_ns_by']})",
    )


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
    from ..codegen import clib
    from ..model.model import build_model
    from ..simulation import c_backend

    if repeat < 3 and not quick:
        raise ValueError("repeat must be >= 3 (the median of at least three runs)")
    wall = time.perf_counter()
    before = machine()
    s, t_final = _scenario(quick)
    model = build_model(s)
    ref, X_traj = _reference(s, model, t_final)
    grid, y_ref = ref.t[: ref.n_grid], ref.X[: ref.n_grid, 0]
    lib, fast_lib = clib.build(src), c_backend.library(s)
    fast_libs = {FAST: fast_lib} | {
        name: c_backend.library(s, method=m) if fast_lib is not None else None
        for name, m in FAST_METHODS.items()
        if name != FAST
    }
    costs, ctrl_ns = _rhs_costs(s, lib, fast_lib, model, X_traj, 20_000 if quick else 200_000)
    entries = []
    for c in _contenders(s, model, t_final, grid, lib, X_traj, costs, fast_libs):
        if log:
            log(f"{c.name} ...")
        entries.append(tune_and_time(c, y_ref, repeat, log))
    by = {e.name: e for e in entries}
    lim = independent_limit(entries, costs)
    entries.append(_limit_entry(lim))
    dt_out = float(grid[1] - grid[0])
    c_fast = _fast_path(by)
    throughput, fast = _throughputs(s, t_final, dt_out, by[RK4_ROLLOUT], c_fast, fast_libs, quick, repeat)
    best = max([throughput] + ([fast] if fast else []), key=lambda x: x["runs_per_s"])
    return BenchResult(
        scenario=_scenario_record(t_final, dt_out, repeat, quick),
        contenders=[{k: v for k, v in asdict(e).items() if k != "setting"} for e in entries],
        **_ratios(by, c_fast, lim["limit_s"]),
        **lim,
        controller_step_ns=ctrl_ns,
        rhs_ns=costs["C flexarm_closed_loop"],
        numba_rhs_ns=costs["numba closed_loop"],
        fast_rhs_ns=costs.get(FAST_RHS),
        throughput_runs_per_s=best["runs_per_s"],
        throughput=throughput,
        fast_throughput=fast,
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
    rows = [
        "| contender | setting | seconds | max abs dy [rad] | evaluations | Jacobian evaluations "
        "| ns per evaluation | seconds outside the RHS |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def num(v: Any, fmt: str) -> str:
        return "-" if v is None or (isinstance(v, float) and v != v) else fmt.format(v)

    for e in report.contenders:
        ev = num(e["evaluations"], "{:,}").replace(",", " ")
        jev = num(e.get("jacobian_evaluations"), "{:,}").replace(",", " ")
        est = "" if e.get("inside_measured") or e.get("outside_rhs_s") is None else " (est.)"
        rows.append(
            f"| {e['name']} | {e['config']} | {num(e['seconds'], '{:.4g}')} | {num(e['max_abs_dy'], '{:.2g}')} "
            f"| {ev} | {jev} | {num(e.get('ns_per_evaluation'), '{:.0f}')} "
            f"| {num(e.get('outside_rhs_s'), '{:.3g}')}{est} |"
        )

    def g(key: str, fmt: str = "{:.3g}") -> str:
        v = report[key]
        return "-" if v is None else fmt.format(v)

    m = report.machine
    rows += [
        "",
        f"{report.c_fast_path} vs {report.speedup_vs_scipy_method}: {g('speedup_vs_scipy')}x; "
        f"vs python-control: {g('speedup_vs_python_control')}x; vs numba: {g('speedup_vs_numba')}x; "
        f"simulate compiled vs VM: {g('speedup_compiled_vs_vm')}x; simulate (default) / C: {g('simulate_over_c')}; "
        f"the Monte Carlo run {g('monte_carlo_run_s')} s, {g('monte_carlo_run_speedup_vs_scipy')}x SciPy; "
        f"C / limit: {g('ratio_to_limit')} (limit {g('limit_s')} s = {report.limit_evaluations} evaluations "
        f"x {g('limit_ns_per_evaluation', '{:.0f}')} ns); "
        f"flexarm_closed_loop {g('rhs_ns', '{:.0f}')} ns, flexarm_controller_step "
        f"{g('controller_step_ns', '{:.0f}')} ns, flexarm_mc_rhs {g('fast_rhs_ns', '{:.0f}')} ns; batch: "
        f"{g('throughput_runs_per_s', '{:.1f}')} designed 20-s runs/s on {report.throughput['threads']} threads",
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
