"""Simulation of the closed loop with CasADi's integrators.

A run that diverges is a result, not an exception: :class:`SimulationResult` carries
``status = "diverged"``, the time, the reason and the trajectory up to there, with no
NaN or inf in any output array. Divergence is a non-finite state or signal, |zeta| past
``simulation.zeta_limit``, a state past ``simulation.state_limit``, or an integrator
failure; the failing output interval is refined (to dt_out / 1000) so that the
trajectory and the reported time reach close to the blow-up.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .closed_loop import SLICES
from .model import Model, build_model
from .settings import Settings

_CHUNK = 250            # output intervals per integrator call: amortises call overhead
_REFINE_LEVELS = 3      # a failing interval is cut into 10, then 10 again, ...
_STATS_KEYS = ("nsteps", "nfevals", "netfails", "nlinsetups")


@dataclass
class SimulationResult:
    """Trajectory on the output grid and what happened (scipy's OdeResult habit)."""

    t: np.ndarray
    X: np.ndarray
    signals: dict[str, np.ndarray]
    status: str                      # "ok" | "diverged"
    message: str
    stats: dict[str, Any]
    settings: Settings
    t_diverged: float | None = None
    wall_s: float = 0.0
    state_names: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "ok"


class _Budget(Exception):
    """The run used up simulation.max_steps."""


def _budget_reason(sim) -> str:
    return (f"the integrator took more than simulation.max_steps = {sim.max_steps:g} steps "
            "(the loop is too stiff or too fast to follow)")


class _Integrators:
    """Integrators of one step length h, reused across output intervals.

    Time enters through a parameter t_start, so one object serves every chunk.
    """

    def __init__(self, model: Model, sim):
        t, X, p, t0 = ca.SX.sym("t"), ca.SX.sym("X", model.n_states), ca.SX.sym("p", len(model.p)), ca.SX.sym("t0")
        self.dae = {"t": t, "x": X, "p": ca.vertcat(p, t0), "ode": model.closed_loop(t0 + t, X, p)}
        self.sim = sim
        self.cache: dict[tuple[float, int], ca.Function] = {}

    def get(self, h: float, n: int) -> ca.Function:
        key = (h, n)
        if key not in self.cache:
            self.cache[key] = ca.integrator("F", self.sim.integrator, self.dae, 0.0, [h * (i + 1) for i in range(n)],
                                            self._options(h))
        return self.cache[key]

    def _options(self, h: float) -> dict[str, Any]:
        sim = self.sim
        if sim.integrator in ("cvodes", "idas"):
            return {"abstol": sim.atol, "reltol": sim.rtol, "max_num_steps": 20000,
                    "disable_internal_warnings": True, "show_eval_warnings": False}
        # the 1e-9 keeps a float quotient such as 1e-3 / 5e-4 = 2.0000000000000004 from adding a step
        steps = max(1, math.ceil(h / sim.fixed_step - 1e-9))
        opts: dict[str, Any] = {"number_of_finite_elements": steps, "show_eval_warnings": False}
        if sim.integrator == "collocation":
            opts["rootfinder"] = "fast_newton"
        return opts


def _first_bad(X: np.ndarray, sim, names) -> tuple[int, str] | None:
    """Index of the first row that counts as diverged, and why."""
    zi = SLICES["zeta"].start
    finite = np.isfinite(X).all(axis=1)
    too_big = np.abs(np.where(np.isfinite(X), X, 0)).max(axis=1) > sim.state_limit
    zeta_out = np.abs(np.where(np.isfinite(X[:, zi]), X[:, zi], 0)) > sim.zeta_limit
    bad = ~finite | too_big | zeta_out
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    row = X[i]
    if not finite[i]:
        j = int(np.argmax(~np.isfinite(row)))
        return i, f"state {names[j]} became non-finite"
    if zeta_out[i]:
        return i, (f"the Nussbaum argument |zeta| = {abs(row[zi]):.3g} passed simulation.zeta_limit = "
                   f"{sim.zeta_limit:g} (exp(zeta^2) = {math.exp(min(row[zi] ** 2, 700)):.3g})")
    j = int(np.argmax(np.abs(row)))
    return i, f"|{names[j]}| = {abs(row[j]):.3g} passed simulation.state_limit = {sim.state_limit:g}"


def _condense(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[-1].split(": ", 1)[-1] if text else type(exc).__name__


def simulate(settings: Settings, model: Model | None = None, t_final: float | None = None,
             x0: np.ndarray | None = None) -> SimulationResult:
    """Integrate the closed loop of ``settings`` on the grid 0, dt_out, ..., t_final.

    Uses ``casadi.integrator`` with ``simulation.integrator`` and its tolerances.
    Returns a :class:`SimulationResult`; never raises for a diverging loop.
    """
    wall = time.perf_counter()
    model = model or build_model(settings)
    sim = settings.simulation
    t_final = sim.t_final if t_final is None else t_final
    h = min(sim.dt_out, t_final)
    n_total = max(1, int(round(t_final / h)))
    X0 = model.initial_state if x0 is None else np.asarray(x0, float)
    ints = _Integrators(model, sim)
    ts, Xs = [0.0], [X0.copy()]
    stats = {k: 0 for k in _STATS_KEYS} | {"n_calls": 0}
    status, message, t_div = "ok", f"reached t = {t_final:g} s", None

    def call(F, t0, x):
        if stats["nsteps"] > sim.max_steps:
            raise _Budget()
        try:
            out = np.asarray(F(x0=x, p=np.append(model.p, t0))["xf"]).T
        finally:
            stats["n_calls"] += 1
            for k in _STATS_KEYS:
                stats[k] += int(F.stats().get(k, 0) or 0)
        return out

    def march(t0, x, step, n, level):
        """Advance n intervals of length step one at a time; on trouble, cut the
        interval into 10 and march those. Returns None if all n were done, else
        (reason, t_fail)."""
        for j in range(n):
            ta = t0 + j * step
            try:
                row = call(ints.get(step, 1), ta, x)
                bad = _first_bad(row, sim, model.state_names)
                reason = bad[1] if bad else None
            except RuntimeError as exc:
                reason = f"integrator failed ({_condense(exc)})"
            if reason is not None:
                if level < _REFINE_LEVELS:
                    deeper = march(ta, x, step / 10, 10, level + 1)
                    if deeper is not None:
                        return deeper
                    x = Xs[-1]
                    continue
                return reason, ta
            ts.append(ta + step)
            Xs.append(row[0])
            x = row[0]
        return None

    k = 0
    first = _first_bad(X0[None, :], sim, model.state_names)
    if first is not None:
        status, t_div, k = "diverged", 0.0, n_total
        message = f"diverged at t = 0 s: the initial state is already out of range: {first[1]}"
    while k < n_total:
        n = min(_CHUNK, n_total - k)
        t0, x = ts[-1], Xs[-1]
        try:
            rows = call(ints.get(h, n), t0, x)
            bad = _first_bad(rows, sim, model.state_names)
        except RuntimeError:
            rows, bad = None, (0, None)
        except _Budget:
            status, t_div = "diverged", ts[-1]
            message = f"diverged at t = {t_div:.6g} s: {_budget_reason(sim)}"
            break
        if bad is None:
            ts.extend(t0 + h * (np.arange(n) + 1))
            Xs.extend(rows)
            k += n
            continue
        # Redo this chunk interval by interval to find where it goes wrong.
        try:
            failure = march(t0, x, h, n, 0)
        except _Budget:
            failure = (_budget_reason(sim), ts[-1])
        if failure is None:
            k += n
            continue
        reason, t_div = failure
        status = "diverged"
        message = f"diverged at t = {t_div:.6g} s: {reason}"
        break

    t = np.asarray(ts)
    X = np.asarray(Xs)
    signals = model.evaluate_signals(t, X)
    finite = np.ones(len(t), bool)
    for v in signals.values():
        finite &= np.isfinite(v.reshape(len(t), -1)).all(axis=1)
    if not finite.all():
        i = int(np.argmax(~finite))
        names = [n for n, v in signals.items() if not np.isfinite(v.reshape(len(t), -1)[i]).all()]
        if status == "ok" or t_div is None or t[i] < t_div:
            t_div = float(t[i])
            status = "diverged"
            message = f"diverged at t = {t_div:.6g} s: signal {', '.join(names)} became non-finite"
        t, X = t[:i], X[:i]
        signals = {kk: v[:i] for kk, v in signals.items()}
    return SimulationResult(t=t, X=X, signals=signals, status=status, message=message, stats=stats,
                            settings=settings, t_diverged=t_div, wall_s=time.perf_counter() - wall,
                            state_names=model.state_names)
