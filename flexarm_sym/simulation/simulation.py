"""Simulation of the closed loop with CasADi's integrators.

Every run ends in one of three states (:attr:`SimulationResult.status`):

* ``"ok"``: it reached t_final;
* ``"diverged"``: the loop's own state left its limits: a non-finite state or signal,
  |zeta| past ``simulation.zeta_limit``, the commanded voltage |v_cmd| past
  ``simulation.voltage_limit``, the current |x5| past ``simulation.current_limit``, or
  any |X_i| past ``simulation.state_limit``;
* ``"integrator_failed"``: the numerics gave up while the state was still within those
  limits (the method and its fallback both failed on an interval refined to dt_out/1000,
  or ``simulation.max_steps`` was used up).

A run that stops early is a result, not an exception: the trajectory up to the last
state within the limits, the time, the reason and the solver's message, with no NaN or
inf in any output array. The output interval where a run leaves its limits is cut into
tenths three times, so the reported time is within dt_out/1000 of the exit.

How the default gets through this non-smooth loop (dead-zone kinks, the clip, the
shared-centre fuzzy basis), chosen by measurement (README, *Simulation*): cvodes with the
sparse LU ``csparse`` as the linear solver of its Newton iteration, because CasADi's
default ``qr`` returns NaN on this loop's Newton matrix (casadi issue #2717), which is
what stopped the default on bounded loops; and, as a safety net
(``simulation.fallback = "rk"``), an interval on which cvodes still fails, with the state
within its limits, is integrated by RK4 at ``simulation.fixed_step`` together with the
rest of its chunk, after which cvodes resumes. ``result.method`` records what was used.

Fixed-step methods ('rk', 'collocation', the fallback) take uniform steps of at most
``simulation.fixed_step`` inside every output interval: a step Function folded over the
interval, mapped over the chunk (CasADi's own fixed-step integrators, given an output
grid, spread ``number_of_finite_elements`` over the whole grid instead).

Speed: ``simulation.rhs = "compiled"`` (the default) evaluates the loop's Functions (the
DAE and the Jacobian cvodes's Newton iteration needs, the RK4 step, the limits' monitor,
the signals) as C compiled once per machine (:mod:`flexarm_sym.simulation.compiled`), with the same
results as ``"vm"`` (CasADi's virtual machine) to 1e-12; without a C compiler it says so
once on stderr and uses the VM. Every Function is called on numpy buffers
(:mod:`flexarm_sym.model.fastcall`), and the integrators are built once per process. An
interval of a chunk that needs more than 500 adaptive steps sends the chunk through one
interval at a time, so that a loop that has left its limits stops there instead of being
followed in blow-up to the chunk's end.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .. import interrupt
from ..errors import SimulationInputError
from ..model.closed_loop import SLICES
from ..model.fastcall import Buffered, SampleMap
from ..model.model import Model, build_model
from ..model.rk4 import rk4
from ..outputs import Record
from ..settings import Settings, check_simulation_size, settings_to_dict, validate
from . import sampled
from .compiled import compile_functions

STATUSES = ("ok", "diverged", "integrator_failed")
_CHUNK = 250  # output intervals per integrator call: amortises call overhead
# An adaptive method's chunk doubles after each clean call, up to this: every call restarts
# cvodes at order 1 with a small step, and on the designed 20-s run 80 calls of 250 intervals
# took 10 369 steps where 10 calls of 2 000 took 3 817. A grown chunk that fails is done again
# in chunks of _CHUNK up to its end.
_CHUNK_MAX = 4000
_REFINE_LEVELS = 3  # a failing interval is cut into 10, then 10 again, ...
_REFINE_FACTOR = 10
_ADAPTIVE_STEPS_PER_CALL = 20000  # cvodes/idas give up on one output interval after this many steps
# ... but on an interval of a chunk after this many: a loop that has left its limits in a
# chunk is otherwise followed, in blow-up, to the chunk's end (measured: 185 000 steps, 4.6 s,
# for the designed preset with the paper's gains, 3 400 steps per 1-ms interval), while the
# bounded runs of every preset take at most 254 (one interval per call, the hardest case).
# A chunk that needs more is gone through one interval at a time, as after any failure, each
# interval with the full budget, so that the limits stop the run at the interval where it
# left them. (Refined intervals, at most 10 per call, keep the full budget.)
_CHUNK_STEPS_PER_INTERVAL = 500
# ... and on an interval of a grown chunk (more than _CHUNK intervals) after this many: a run
# that leaves its limits in a 4 000-interval chunk was otherwise followed in blow-up for 422 172
# steps (the designed preset with the paper's gains, 2.18 s: 11 417 steps in all with 100, 21 318
# with 200), while no bounded run of the presets needs more than 100 on an interval past its
# first chunk (with 20 the consistent preset's grown chunks failed 97 times). The grown chunk is
# then done again in chunks of _CHUNK, with their budget.
_GROWN_STEPS_PER_INTERVAL = 100
_STATS_KEYS = ("nsteps", "nfevals", "netfails", "nlinsetups")


@dataclass(frozen=True)
class SimulationResult(Record):
    """Trajectory on the output grid and what happened (scipy's OdeResult habit).

    ``t[:n_grid]`` is the output grid 0, dt_out, ..., (and t_final); a run that left
    its limits may add a few refined samples after it, approaching the exit. Frozen:
    :func:`dataclasses.replace` makes a changed copy.
    """

    t: np.ndarray
    X: np.ndarray
    signals: dict[str, np.ndarray]
    status: str  # one of STATUSES
    message: str
    stats: dict[str, Any]
    settings: Settings
    t_stop: float | None = None  # diverged: first time out of limits; integrator_failed: last good time
    solver_message: str | None = None
    method: dict[str, Any] = field(default_factory=dict)
    verification: dict[str, Any] | None = None
    n_grid: int = 0
    wall_s: float = 0.0
    state_names: list[str] = field(default_factory=list)
    p: np.ndarray = field(default_factory=lambda: np.zeros(0))
    p_names: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Whether the run reached t_final (status ``"ok"``)."""
        return self.status == "ok"

    @property
    def t_diverged(self) -> float | None:
        """The time the loop left its limits, or None if it did not."""
        return self.t_stop if self.status == "diverged" else None

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready: arrays as nested lists, the settings as their sections' dicts.

        Returns
        -------
        dict
            The field names as keys, plus ``success`` and ``t_diverged``.
        """
        out = super().to_dict()
        out |= {
            "t": self.t.tolist(),
            "X": self.X.tolist(),
            "signals": {k: v.tolist() for k, v in self.signals.items()},
            "settings": settings_to_dict(self.settings),
            "p": self.p.tolist(),
            "success": self.success,
            "t_diverged": self.t_diverged,
        }
        return out


@dataclass
class _Stop:
    status: str
    t: float
    reason: str
    solver_message: str | None = None


class _Budget(Exception):
    """The run used up simulation.max_steps."""


def interrupted(exc: BaseException) -> bool:
    """Whether a CasADi error is a Ctrl-C.

    CasADi turns SIGINT inside a call into an error ("... KeyboardInterrupt"), which must
    stop the run, not count as a solver failure.

    Parameters
    ----------
    exc : BaseException
        The exception a CasADi call raised.

    Returns
    -------
    bool
        True for a KeyboardInterrupt or an error whose message says it was one.
    """
    return isinstance(exc, KeyboardInterrupt) or "KeyboardInterrupt" in str(exc)


def _condense(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[-1].split(": ", 1)[-1] if text else type(exc).__name__


LIMITS = ("voltage_limit", "current_limit", "zeta_limit", "state_limit")


def _increments(q: np.ndarray) -> np.ndarray:
    """Per-interval increments (n, 4) of quadratures given cumulatively (4, n); inf - inf counts as grown."""
    with np.errstate(invalid="ignore"):
        d = np.diff(np.c_[np.zeros(len(q)), q], axis=1).T
    return np.where(np.isnan(d), np.inf, d)


@dataclass
class LoopFunctions:
    """The Functions a simulation evaluates, built once per model and kind of evaluation.

    The DAE's parameter is ``[p, t0, limits]``: time enters through t0 (one Function
    serves every chunk) and the four limits (simulation.voltage_limit, current_limit,
    zeta_limit, state_limit) through the last entries, so that nothing of a setting is
    folded into the expressions and one compiled library serves every setting. Beside the
    state, the DAE integrates four quadratures, the excess of |v_cmd|, |x5|, |zeta| and
    max |X_i| over their limits: a quadrature that grows on an interval shows that the
    loop left its limits inside it, even where the samples at the interval's ends are back
    within them (a spike between output points), for every method alike.
    """

    dae: dict  # SX: t, x, p = [p, t0, limits], ode, quad
    oracle: Any  # what cvodes/idas integrate: the SX dae, or its compiled Function
    substep: ca.Function  # (tXq, [p, limits], h) -> tXq after one RK4 step of h; t in tXq[0]
    monitor: ca.Function  # (t, X, p) -> v_cmd
    signals: ca.Function  # (t, X, p) -> the model's signals
    rhs: str  # what is used: "compiled" or "vm"
    n_p: int


_LOOPS: dict[tuple, tuple[LoopFunctions, tuple]] = {}


def _limits(sim) -> np.ndarray:
    return np.array([float(getattr(sim, key)) for key in LIMITS])


def loop_functions(model: Model, rhs: str = "vm") -> LoopFunctions:
    """The simulation's Functions for ``model``, built once per model and kind of evaluation.

    Parameters
    ----------
    model : Model
        The model.
    rhs : {"vm", "compiled"}
        CasADi's virtual machine, or compiled C (cached on disk by
        :mod:`flexarm_sym.simulation.compiled`; the VM's if there is no compiler).

    Returns
    -------
    LoopFunctions
        The DAE with its quadratures, the RK4 substep, the monitor and the signals.
    """
    key = (id(model.closed_loop), id(model.monitor), id(model.signals), rhs)
    if key in _LOOPS:
        return _LOOPS[key][0]
    n_x, n_p, n_q = model.n_states, len(model.p), len(LIMITS)
    t, X, p, t0, lim = (
        ca.SX.sym("t"),
        ca.SX.sym("X", n_x),
        ca.SX.sym("p", n_p),
        ca.SX.sym("t0"),
        ca.SX.sym("limits", n_q),
    )
    # one graph for dX and v_cmd, common subexpressions shared (ca.cse: 975 instructions
    # against 1276 + 95 for the two Functions called apart)
    both = ca.cse(ca.vertcat(model.closed_loop(t0 + t, X, p), model.monitor(t0 + t, X, p)))
    ode, v_cmd = both[:n_x], both[n_x]
    over = [
        ca.fabs(v_cmd) - lim[0],
        ca.fabs(X[SLICES["x"].start + 4]) - lim[1],
        ca.fabs(X[SLICES["zeta"].start]) - lim[2],
        ca.mmax(ca.fabs(X)) - lim[3],
    ]
    quad = ca.vertcat(*[ca.fmax(0, e) for e in over])
    pq = ca.vertcat(p, t0, lim)
    dae = {"t": t, "x": X, "p": pq, "ode": ode, "quad": quad}
    rhs_f = ca.Function("rhs", [t, X, pq], [ode, quad])

    tXq, pl, h = ca.SX.sym("tXq", 1 + n_x + n_q), ca.SX.sym("pl", n_p + n_q), ca.SX.sym("h")

    def f(tt, zz):
        dx, dq = rhs_f(0, zz[:n_x], ca.vertcat(pl[:n_p], tt, pl[n_p:]))
        return ca.vertcat(dx, dq)

    suffix = model.closed_loop.name().replace("closed_loop", "")
    substep = ca.Function(
        "substep" + suffix,
        [tXq, pl, h],
        [ca.vertcat(tXq[0] + h, rk4(f, tXq[0], tXq[1:], h))],
        ["tXq", "pl", "h"],
        ["tXq_next"],
    )
    loop = LoopFunctions(
        dae=dae, oracle=dae, substep=substep, monitor=model.monitor, signals=model.signals, rhs="vm", n_p=n_p
    )
    if rhs == "compiled":
        z, u = ca.SX.sym("z", 0), ca.SX.sym("u", 0)
        dae_f = ca.Function(
            "dae" + suffix, [t, X, z, pq, u], [ode, ca.SX(0, 1), quad, ca.SX(0, 1)], ca.dyn_in(), ca.dyn_out()
        )
        # the Jacobian is cvodes's Newton matrix (and idas's); casadi.external finds it as jac_<name>
        parts = [dae_f, dae_f.jacobian(), substep, model.monitor, model.signals]
        lib = compile_functions(
            "flexarm_loop" + suffix,
            parts,
            load=[dae_f.name(), substep.name(), model.monitor.name(), model.signals.name()],
        )
        if lib is not None:
            loop = LoopFunctions(
                dae=dae, oracle=lib[0], substep=lib[1], monitor=lib[2], signals=lib[3], rhs="compiled", n_p=n_p
            )
    _LOOPS[key] = (loop, (model.closed_loop, model.monitor, model.signals))  # keep the keys' objects alive
    return loop


class _Kept(OrderedDict):
    """The last ``size`` built integrators or chunks, by key (each holds solver memory)."""

    def __init__(self, size: int):
        super().__init__()
        self.size = size

    def keep(self, key, value):
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)
        return value


_INTEGRATORS = _Kept(64)
_CHUNKS = _Kept(64)


class Measurement:
    """p as the controller's measurement makes it over time.

    The sensor's white noise (``sensor.noise_std``), one value held over each output
    interval (the sample period dt_out), added to the entry ``sensor.y_bias`` of p.
    Without noise, p itself.

    Parameters
    ----------
    model : Model
        The model (its p and p_names).
    settings : Settings
        The settings (``sensor`` and ``simulation.dt_out``).
    t_final : float
        The horizon [s]: one noise value per output interval up to it.
    """

    def __init__(self, model: Model, settings: Settings, t_final: float):
        sensor, sim = settings.sensor, settings.simulation
        self.p, self.dt = model.p, sim.dt_out
        self.index = model.p_names.index("sensor.y_bias")
        self.noise = None
        if sensor.noise_std > 0:
            rng = np.random.default_rng(sensor.noise_seed)
            self.noise = rng.normal(0.0, sensor.noise_std, size=output_intervals(t_final, sim.dt_out))

    def at(self, t: float) -> np.ndarray:
        """p on the sample period that holds at t (the one that starts there, at a grid point).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        numpy.ndarray
            p with that period's noise added to ``sensor.y_bias``.
        """
        if self.noise is None:
            return self.p
        k = min(int(math.floor(t / self.dt + 1e-9)), len(self.noise) - 1)
        p = self.p.copy()
        p[self.index] += self.noise[k]
        return p

    def rows(self, t: np.ndarray) -> np.ndarray:
        """p at each time of t (every row p itself without noise).

        Parameters
        ----------
        t : numpy.ndarray
            Times [s], shape (n,).

        Returns
        -------
        numpy.ndarray
            Shape (n, n_p).
        """
        if self.noise is None:
            return np.broadcast_to(self.p, (len(t), len(self.p)))
        k = np.minimum(np.floor(np.asarray(t) / self.dt + 1e-9).astype(int), len(self.noise) - 1)
        P = np.repeat(self.p[None, :], len(t), axis=0)
        P[:, self.index] += self.noise[k]
        return P


class _Stepper:
    """Advances the closed loop over n equal output intervals and counts the work.

    See :class:`LoopFunctions` for the DAE and its quadratures. The integrators and the
    fixed-step chunks are built once per process and shape, and called on numpy buffers.
    With sensor noise every call covers one sample period, over which the noise is held.
    """

    def __init__(self, model: Model, sim, measurement: Measurement):
        self.model, self.sim, self.measurement = model, sim, measurement
        # an adaptive call takes one p; a fixed-step chunk takes one per interval
        self.one_interval_per_call = measurement.noise is not None and sim.integrator in ("cvodes", "idas")
        self.loop = loop_functions(model, sim.rhs)
        self.limits = _limits(sim)
        self.adaptive = sim.integrator in ("cvodes", "idas")
        self.has_fallback = self.adaptive and sim.fallback == "rk"
        self.stats: dict[str, Any] = {k: 0 for k in _STATS_KEYS} | {"n_calls": 0, "fixed_steps": 0}

    def step(self, t0: float, x: np.ndarray, h: float, n: int, fallback: bool = False, probe: bool = False):
        """(states at t0 + h, ..., t0 + n h, shape (n, n_states); each interval's excess over
        the limits, shape (n, 4)). Raises RuntimeError if the method fails; ``probe``: an
        adaptive method gives up after _CHUNK_STEPS_PER_INTERVAL steps on an interval."""
        if self.stats["nsteps"] >= self.sim.max_steps:
            raise _Budget()
        try:
            if self.adaptive and not fallback:
                return self._adaptive(t0, x, h, n, probe)
            return self._fixed("rk" if fallback else self.sim.integrator, t0, x, h, n)
        finally:
            interrupt.check()

    def _adaptive(self, t0, x, h, n, probe):
        sim = self.sim
        budget = _ADAPTIVE_STEPS_PER_CALL
        if probe:
            budget = _GROWN_STEPS_PER_INTERVAL if n > _CHUNK else _CHUNK_STEPS_PER_INTERVAL
        key = (id(self.loop), sim.integrator, h, n, sim.atol, sim.rtol, sim.linear_solver, budget)
        if key not in _INTEGRATORS:
            opts = {
                "abstol": sim.atol,
                "reltol": sim.rtol,
                "max_num_steps": budget,
                "linear_solver": sim.linear_solver,
                "disable_internal_warnings": True,
                "show_eval_warnings": False,
            }
            F = ca.integrator("F", sim.integrator, self.loop.oracle, 0.0, [h * (i + 1) for i in range(n)], opts)
            _INTEGRATORS.keep(key, Buffered(F, inputs=[0, 2], outputs=[0, 2]))  # x0, p -> xf, qf (never the adjoints)
        F = _INTEGRATORS[key]
        _INTEGRATORS.move_to_end(key)
        out, stats, error = F.call_with_stats(x, np.r_[self.measurement.at(t0), t0, self.limits])
        self.stats["n_calls"] += 1
        for k in _STATS_KEYS:
            self.stats[k] += int(stats.get(k, 0) or 0)
        if error is not None:
            raise error
        xf, qf = out
        return xf.reshape(n, -1), _increments(qf.reshape(n, -1).T)

    def _fixed(self, method: str, t0, x, h, n):
        # the 1e-9 keeps a float quotient such as 1e-3 / 5e-4 = 2.0000000000000004 from adding a step
        nsub = max(1, math.ceil(h / self.sim.fixed_step - 1e-9))
        if self.stats["nsteps"] + nsub * n > self.sim.max_steps:
            raise _Budget()
        start = np.r_[t0, x, np.zeros(len(LIMITS))]
        if self.measurement.noise is None:
            out = self._chunk(method, h / nsub, nsub, n)(start, np.r_[self.model.p, self.limits], h / nsub)[0]
        else:
            pl = np.c_[self.measurement.rows(t0 + h * np.arange(n)), np.broadcast_to(self.limits, (n, len(LIMITS)))]
            out = self._chunk(method, h / nsub, nsub, n, per_interval_p=True)(start, pl, h / nsub)[0]
        out = out.reshape(n, -1)
        self.stats["n_calls"] += 1
        self.stats["nsteps"] += nsub * n
        self.stats["fixed_steps"] += nsub * n
        self.stats["nfevals"] += (4 if method == "rk" else 1) * nsub * n
        n_x = self.model.n_states
        # a non-finite state is the limits' business, not an error
        return out[:, 1 : 1 + n_x], _increments(out[:, 1 + n_x :].T)

    def _chunk(self, method: str, h_sub: float, nsub: int, n: int, per_interval_p: bool = False) -> Buffered:
        """``chunk(tXq, [p, limits], h_sub) -> tXq`` after each of n intervals of nsub uniform steps.

        The shared inputs are replicated inside the graph (``repmat``), not by the caller:
        a DM replicated at every call costs more than the steps. With ``per_interval_p`` the
        second input has one column per interval (p as the sensor's noise makes it).
        """
        key = (id(self.loop), method, nsub, n, h_sub if method == "collocation" else None, per_interval_p)
        if key in _CHUNKS:
            return _CHUNKS[key]
        step = self.loop.substep if method == "rk" else self._collocation_step(h_sub)
        tXq, pl, hh = ca.MX.sym("tXq", step.size1_in(0)), ca.MX.sym("pl", step.size1_in(1)), ca.MX.sym("h")
        inner = step.fold(nsub)
        interval = ca.Function("interval", [tXq, pl, hh], [inner(tXq, ca.repmat(pl, 1, nsub), ca.repmat(hh, 1, nsub))])
        many = interval.mapaccum(n)
        pls = ca.MX.sym("pls", step.size1_in(1), n) if per_interval_p else pl
        chunk = ca.Function(
            "chunk",
            [tXq, pls, hh],
            [many(tXq, pls if per_interval_p else ca.repmat(pl, 1, n), ca.repmat(hh, 1, n))],
            ["tXq", "pl", "h"],
            ["traj"],
        )
        return _CHUNKS.keep(key, Buffered(chunk))

    def _collocation_step(self, h_sub: float) -> ca.Function:
        """One collocation step of h_sub in the substep's signature (h_sub is built in)."""
        n_x, n_q, n_p = self.model.n_states, len(LIMITS), self.loop.n_p
        step = ca.integrator(
            "step",
            "collocation",
            self.loop.dae,
            0.0,
            h_sub,
            {"number_of_finite_elements": 1, "rootfinder": "fast_newton", "show_eval_warnings": False},
        )
        tXq, pl, hh = ca.MX.sym("tXq", 1 + n_x + n_q), ca.MX.sym("pl", n_p + n_q), ca.MX.sym("h")
        out = step(x0=tXq[1 : 1 + n_x], p=ca.vertcat(pl[:n_p], tXq[0], pl[n_p:]))
        return ca.Function(
            "collocation_step", [tXq, pl, hh], [ca.vertcat(tXq[0] + h_sub, out["xf"], tXq[1 + n_x :] + out["qf"])]
        )


def _past(value: float, limit: float) -> str:
    """``value`` (> ``limit``) to 3 significant digits, or to as many more as tell it from ``limit``.

    A stop is located to dt_out / 1000 (the refinement), so the value it reports is often just
    past the limit: 3 digits alone could print "1e+10 V passed ... = 1e+10 V".
    """
    for digits in range(3, 18):
        text = f"{value:.{digits}g}"
        if text != f"{limit:.{digits}g}":
            return text
    return repr(value)


class _Limits:
    """The loop's limits: which sample (or interval) of a trajectory first leaves them, and why."""

    def __init__(self, model: Model, sim, loop: LoopFunctions, measurement: Measurement | SampledMeasurement):
        self.model, self.sim, self.measurement = model, sim, measurement
        self.zi, self.x5 = SLICES["zeta"].start, SLICES["x"].start + 4
        self.monitor = SampleMap(loop.monitor)
        self.monitor_rows = SampleMap(loop.monitor, shared=())

    def first_violation(self, t: np.ndarray, X: np.ndarray, excess: np.ndarray | None = None) -> tuple[int, str] | None:
        """Row of the first sample out of limits, or of the first interval (ending at t[i]) whose
        quadratures show an excursion between its end samples."""
        sim, names = self.sim, self.model.state_names
        finite = np.isfinite(X).all(axis=1)
        Xf = np.where(np.isfinite(X), X, 0.0)
        with np.errstate(all="ignore"):
            if self.measurement.noise is None:
                v_cmd = self.monitor(t, Xf, self.model.p)[0]
            else:
                v_cmd = self.monitor_rows(t, Xf, self.measurement.rows(t))[0]
        v_abs = np.where(np.isfinite(v_cmd), np.abs(v_cmd), np.inf)
        checks: list[tuple[np.ndarray, Callable[[int], str]]] = [
            (~finite, lambda i: f"state {names[int(np.argmax(~np.isfinite(X[i])))]} became non-finite"),
            (
                np.abs(Xf[:, self.zi]) > sim.zeta_limit,
                lambda i: (
                    f"the Nussbaum argument |zeta| = {_past(abs(X[i, self.zi]), sim.zeta_limit)} passed "
                    "simulation.zeta_limit = "
                    f"{sim.zeta_limit:g} (exp(zeta^2) = {math.exp(min(X[i, self.zi] ** 2, 700)):.3g})"
                ),
            ),
            (
                v_abs > sim.voltage_limit,
                lambda i: (
                    f"the commanded voltage |v_cmd| = {_past(v_abs[i], sim.voltage_limit)} V passed "
                    "simulation.voltage_limit = "
                    f"{sim.voltage_limit:g} V"
                ),
            ),
            (
                np.abs(Xf[:, self.x5]) > sim.current_limit,
                lambda i: (
                    f"the current |x5| = {_past(abs(X[i, self.x5]), sim.current_limit)} A passed "
                    "simulation.current_limit = "
                    f"{sim.current_limit:g} A"
                ),
            ),
            (
                np.abs(Xf).max(axis=1) > sim.state_limit,
                lambda i: (
                    f"|{names[int(np.argmax(np.abs(Xf[i])))]}| = {_past(np.abs(Xf[i]).max(), sim.state_limit)} passed "
                    f"simulation.state_limit = {sim.state_limit:g}"
                ),
            ),
        ]
        if excess is not None:
            between = {
                "voltage_limit": ("the commanded voltage |v_cmd|", " V"),
                "current_limit": ("the current |x5|", " A"),
                "zeta_limit": ("the Nussbaum argument |zeta|", ""),
                "state_limit": ("a state", ""),
            }
            for j, key in enumerate(LIMITS):
                what, unit = between[key]

                def between_samples(i: int, key: str = key, what: str = what, unit: str = unit) -> str:
                    return f"{what} passed simulation.{key} = {getattr(sim, key):g}{unit} between samples"

                checks.append((excess[:, j] > 0, between_samples))
        first = [(int(np.argmax(mask)), k) for k, (mask, _) in enumerate(checks) if mask.any()]
        if not first:
            return None
        i, k = min(first)
        return i, checks[k][1](i)


class _March:
    """Advances the loop interval by interval, refining where it fails, and keeps the points."""

    def __init__(self, stepper: _Stepper, limits: _Limits):
        self.stepper, self.limits = stepper, limits
        self.fallback_left = 0  # intervals still to be done by the fallback
        self.fallback_starts: list[float] = []
        self.fallback_intervals = 0

    def advance(self, t0: float, x0: np.ndarray, h: float, m: int, level: int = 0):
        """Advance m intervals of length h from (t0, x0).

        Returns (points, tail, stop): the accepted points (t, x) at t0 + h, ..., the refined
        points past the last of them that approach where the run stopped, and the stop (or None).
        """
        pts: list[tuple[float, np.ndarray]] = []
        j, single_until, size, grow_from = 0, 0, _CHUNK, 0
        while j < m:
            x = pts[-1][1] if pts else x0
            n = 1 if j < single_until or self.stepper.one_interval_per_call else min(size, m - j)
            ta = t0 + j * h
            use_fallback = self.fallback_left > 0
            if use_fallback:  # the fallback carries its intervals, not a grown chunk's
                n = min(n, self.fallback_left)
            error = reason = None
            try:
                rows, excess = self.stepper.step(ta, x, h, n, fallback=use_fallback, probe=level == 0 and n > 1)
                bad = self.limits.first_violation(ta + h * np.arange(1, n + 1), rows, excess)
            except _Budget:
                return pts, [], self._budget_stop(ta)
            except RuntimeError as exc:
                if interrupted(exc):
                    raise KeyboardInterrupt from None
                if n > _CHUNK:  # somewhere in a grown chunk: again, up to its end, in chunks of _CHUNK
                    size, grow_from = _CHUNK, j + n
                    continue
                if n > 1:  # somewhere in this chunk: go through it one interval at a time
                    single_until = j + n
                    continue
                rows, bad, error = None, None, _condense(exc)
            if rows is not None:
                good = n if bad is None else bad[0]
                if bad is None and n == size and j >= grow_from and self.stepper.adaptive and not use_fallback:
                    # a grown chunk's intervals may take _GROWN_STEPS_PER_INTERVAL steps each: no more than
                    # max_steps has left
                    left = self.stepper.sim.max_steps - self.stepper.stats["nsteps"]
                    size = min(2 * size, _CHUNK_MAX, max(_CHUNK, left // _GROWN_STEPS_PER_INTERVAL))
                pts.extend((t0 + (j + q + 1) * h, rows[q]) for q in range(good))
                j += good
                if use_fallback:
                    self.fallback_left = max(0, self.fallback_left - good)
                if bad is None:
                    continue
                reason = bad[1]
                x = pts[-1][1] if pts else x0
            ta = t0 + j * h
            # interval j is the trouble: the method raised (error) or ended out of limits (reason)
            if error is not None and self.stepper.has_fallback and not use_fallback:
                try:
                    row, excess = self.stepper.step(ta, x, h, 1, fallback=True)
                    bad = self.limits.first_violation(np.array([ta + h]), row, excess)
                except _Budget:
                    return pts, [], self._budget_stop(ta)
                except RuntimeError as exc:
                    if interrupted(exc):
                        raise KeyboardInterrupt from None
                    bad, error = None, f"{error}; RK4 fallback: {_condense(exc)}"
                else:
                    if bad is None:
                        pts.append((ta + h, row[0]))
                        j += 1
                        self.fallback_left = _CHUNK
                        self.fallback_intervals += 1
                        if len(self.fallback_starts) < 10:
                            self.fallback_starts.append(ta)
                        continue
                    reason = bad[1]
            if level < _REFINE_LEVELS:
                sub, tail, stop = self.advance(ta, x, h / _REFINE_FACTOR, _REFINE_FACTOR, level + 1)
                if stop is None:
                    pts.append((ta + h, sub[-1][1]))
                    j += 1
                    continue
                return pts, sub + tail, stop
            if reason is not None:
                return pts, [], _Stop("diverged", ta + h, reason, error)
            return pts, [], _Stop("integrator_failed", ta, self._failure_reason(error), error)
        return pts, [], None

    def _failure_reason(self, error: str | None) -> str:
        sim = self.stepper.sim
        what = f"{sim.integrator} failed ({error})"
        if self.stepper.adaptive and not self.stepper.has_fallback:
            what += " and simulation.fallback = 'none'"
        return what + " with the state within its limits"

    def _budget_stop(self, t: float) -> _Stop:
        sim = self.stepper.sim
        return _Stop(
            "integrator_failed",
            t,
            f"the integrators took more than simulation.max_steps = {sim.max_steps:g} steps with the state "
            "within its limits (raise max_steps, or check the loop with integrator = 'rk')",
        )


def _check_inputs(model: Model, sim, t_final: float, x0) -> np.ndarray:
    """Step 1 of :func:`simulate`: t_final a finite time > 0 within the step budget, and X(0):
    the model's (Lemma 2, finite) or ``x0`` checked for shape and finiteness."""
    if (
        isinstance(t_final, bool)
        or not isinstance(t_final, (int, float))
        or not (math.isfinite(t_final) and t_final > 0)
    ):
        raise SimulationInputError(f"t_final = {t_final!r}: must be a finite time > 0 [s]")
    if float(t_final) != sim.t_final:  # the settings' own horizon was checked when they were validated
        check_simulation_size(sim, float(t_final))
    if x0 is None:
        X0 = model.initial_state.copy()
        if not np.isfinite(X0).all():
            # the settings overflow Lemma 2's start: a bad input, not a loop that diverged
            name = model.state_names[int(np.argmax(~np.isfinite(X0)))]
            raise SimulationInputError(
                f"the initial closed-loop state is not finite ({name}): the settings overflow its computation "
                "from initial.x, initial.xhat, the reference and the gains; bring the extreme values back to scale"
            )
        return X0
    try:
        X0 = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise SimulationInputError(
            f"x0: must be an array of {model.n_states} numbers, got {type(x0).__name__}"
        ) from None
    if X0.shape != (model.n_states,):
        raise SimulationInputError(
            f"x0 has shape {X0.shape}: must be ({model.n_states},), the closed-loop state "
            "in the order of Model.state_names"
        )
    if not np.isfinite(X0).all():
        raise SimulationInputError(
            f"x0[{int(np.argmax(~np.isfinite(X0)))}] is not finite: every entry of x0 must be finite"
        )
    return X0


def _grid_segments(t_final: float, dt_out: float) -> list[tuple[float, float, int]]:
    """(t_start, h, count) of the output grid 0, dt_out, ..., and t_final if it is not on it."""
    n = int(math.floor(t_final / dt_out + 1e-9))
    rest = t_final - n * dt_out
    segments = [(0.0, dt_out, n)] if n else []
    if rest > 1e-9 * dt_out:
        segments.append((n * dt_out, rest, 1))
    return segments


def output_intervals(t_final: float, dt_out: float) -> int:
    """How many output intervals the grid of :func:`simulate` has over [0, t_final].

    Parameters
    ----------
    t_final : float
        The horizon [s].
    dt_out : float
        The output interval [s].

    Returns
    -------
    int
        floor(t_final / dt_out), plus one for a shorter last interval off the grid.
    """
    return sum(count for _, _, count in _grid_segments(t_final, dt_out))


@dataclass(frozen=True)
class _Trajectory:
    """What the march over the output grid gave: the samples, where it stopped, the work done."""

    t: np.ndarray
    X: np.ndarray
    n_grid: int  # samples on the output grid; refined samples past it approach the stop
    stop: _Stop | None
    stats: dict[str, Any]
    method: dict[str, Any]


def _integrate(model: Model, sim, t_final: float, X0: np.ndarray, measurement: Measurement) -> _Trajectory:
    """Step 3 of :func:`simulate`: march the loop over the output grid until t_final or its limits.

    A start already out of the limits stops at t = 0. The grid times are built from
    integers (0.1 + 0.2 never shows as 0.30000000000000004), the last one is t_final
    exactly, and the refined samples of a stopped run follow the grid's.
    """
    stepper = _Stepper(model, sim, measurement)
    limits = _Limits(model, sim, stepper.loop, measurement)
    march = _March(stepper, limits)
    ts, Xs, tail, stop = [0.0], [X0], [], None
    first = limits.first_violation(np.zeros(1), X0[None, :])
    if first is not None:
        stop = _Stop("diverged", 0.0, f"the initial state is already out of range: {first[1]}")
    for t_start, h, count in _grid_segments(t_final, sim.dt_out) if stop is None else []:
        pts, tail, stop = march.advance(t_start, Xs[-1], h, count)
        ts.extend(t_start + h * (q + 1) for q in range(len(pts)))
        Xs.extend(x for _, x in pts)
        if stop is not None:
            break
    if stop is None and len(ts) > 1:
        ts[-1] = t_final
    n_grid = len(ts)
    ts.extend(t for t, _ in tail)
    Xs.extend(x for _, x in tail)
    return _Trajectory(np.asarray(ts), np.asarray(Xs), n_grid, stop, stepper.stats, _method(sim, stepper, march))


class SampledMeasurement:
    """p as a sampled controller's measurement makes it: ``sensor.y_bias`` set, at each sample
    t_k, so that x1 + y_bias is the y_k the controller read (offset, noise and counts), which
    makes the model's signals there the controller's own (v = v_k); a time between samples
    takes the sample before it.

    Parameters
    ----------
    model : Model
        The model (its p).
    t : numpy.ndarray
        The sample times k Ts.
    X : numpy.ndarray
        The state at them.
    y : numpy.ndarray
        The measurement at each (NaN at the last time, where no sample is taken).
    ts : float
        The sample period [s].
    """

    def __init__(self, model: Model, t: np.ndarray, X: np.ndarray, y: np.ndarray, ts: float):
        self.p, self.ts = model.p, ts
        self.index = model.p_names.index("sensor.y_bias")
        y = np.where(np.isfinite(y), y, np.r_[y[:1], y[:-1]])  # no sample at t_K: the last one holds
        self.noise = y - X[:, 0]  # what the sensor added to x1 at each sample (the summary's 'noise')

    def rows(self, t: np.ndarray) -> np.ndarray:
        """p at each time of t, shape (n, n_p).

        Parameters
        ----------
        t : numpy.ndarray
            Times [s] on or between the samples.

        Returns
        -------
        numpy.ndarray
            Shape (n, n_p).
        """
        k = np.minimum(np.floor(np.asarray(t) / self.ts + 1e-9).astype(int), len(self.noise) - 1)
        P = np.repeat(self.p[None, :], len(t), axis=0)
        P[:, self.index] = self.noise[k]
        return P


def _integrate_sampled(
    model: Model, settings: Settings, t_final: float, x0: np.ndarray | None
) -> tuple[_Trajectory, SampledMeasurement]:
    """Step 3 of :func:`simulate` for a sampled controller (:mod:`flexarm_sym.simulation.sampled`):
    the samples, reported on the output grid (every dt_out / Ts-th sample), cut at the first
    sample out of the limits."""
    sim = settings.simulation
    ts = settings.controller.sample_period
    t, X, y, v, info = sampled.march(model, settings, t_final, x0, sim.rhs)
    measurement = SampledMeasurement(model, t, X, y, ts)
    stop = None
    first = _Limits(model, sim, loop_functions(model, sim.rhs), measurement).first_violation(t, X)
    n = len(t)
    if first is not None:
        stop = _Stop("diverged", float(t[first[0]]), first[1])
        n = first[0] + 1
    elif len(t) < int(round(t_final / ts)) + 1:  # pragma: no cover - the march stops only at a violation
        stop = _Stop("diverged", float(t[-1]), "the sampled loop left its limits")
    every = int(round(sim.dt_out / ts))
    keep = np.arange(0, n, every)
    if stop is not None and keep[-1] != n - 1:
        keep = np.r_[keep, n - 1]
    n_grid = int(np.sum(keep % every == 0))
    method = {
        "integrator": "sampled",
        "rhs": info["rhs"],
        "sample_period": ts,
        "plant": "rk4",
        "plant_substeps": info["substeps"],
        "fixed_step": ts / info["substeps"],
        "sensor": {
            "resolution": settings.sensor.resolution,
            "y_bias": settings.sensor.y_bias,
            "noise_std": settings.sensor.noise_std,
            "noise_seed": settings.sensor.noise_seed,
        },
        "controller_start": "measured" if x0 is None else "given",
    }
    stats = {"samples": int(n - 1), "plant_steps": int((n - 1) * info["substeps"])}
    run = _Trajectory(t[keep], X[keep], n_grid, stop, stats, method)
    return run, measurement


def _method(sim, stepper: _Stepper, march: _March) -> dict[str, Any]:
    """What integrated the run (``SimulationResult.method``): the integrator, the RHS, its options
    and, for an adaptive method, how often and from when the fallback carried it."""
    method: dict[str, Any] = {"integrator": sim.integrator, "rhs": stepper.loop.rhs}
    if stepper.adaptive:
        method |= {
            "linear_solver": sim.linear_solver,
            "rtol": sim.rtol,
            "atol": sim.atol,
            "fallback": sim.fallback,
            "fallback_intervals": march.fallback_intervals,
            "fallback_starts": march.fallback_starts,
        }
    else:
        method["fixed_step"] = sim.fixed_step
    return method


def _evaluate_signals(
    model: Model, settings: Settings, run: _Trajectory, measurement: Measurement | SampledMeasurement
) -> tuple[_Trajectory, dict[str, np.ndarray]]:
    """Step 4 of :func:`simulate`: the model's signals along the run, with p as the sensor made it
    at each sample; the run is cut before the first sample whose signals are not finite."""
    sim = settings.simulation
    signals = model.evaluate_signals(
        run.t,
        run.X,
        signals=loop_functions(model, sim.rhs).signals,
        p_rows=None if measurement.noise is None else measurement.rows(run.t),
    )
    method = run.method
    if measurement.noise is not None and not isinstance(measurement, SampledMeasurement):
        method = method | {
            "sensor_noise": {
                "std": settings.sensor.noise_std,
                "seed": settings.sensor.noise_seed,
                "held_over_s": sim.dt_out,
            }
        }
    t, X, signals, n_grid, stop = _drop_nonfinite_signals(run.t, run.X, signals, run.n_grid, run.stop)
    return _Trajectory(t, X, n_grid, stop, run.stats, method), signals


def _outcome(stop: _Stop | None, t_final: float) -> tuple[str, str]:
    """Step 5 of :func:`simulate`: the run's status (one of :data:`STATUSES`) and its message."""
    if stop is None:
        return "ok", f"reached t = {t_final:g} s"
    word = "diverged" if stop.status == "diverged" else "integrator failed"
    return stop.status, f"{word} at t = {stop.t:.6g} s: {stop.reason}"


def _drop_nonfinite_signals(t, X, signals, n_grid, stop):
    """Part of step 4 of :func:`simulate`: cut the run before the first sample whose signals are
    not finite (it then diverged there)."""
    finite = np.ones(len(t), bool)
    for v in signals.values():
        finite &= np.isfinite(v.reshape(len(t), -1)).all(axis=1)
    if finite.all():
        return t, X, signals, n_grid, stop
    i = int(np.argmax(~finite))
    names = [n for n, v in signals.items() if not np.isfinite(v.reshape(len(t), -1)[i]).all()]
    if stop is None or stop.t > t[i]:
        stop = _Stop("diverged", float(t[i]), f"signal {', '.join(names)} became non-finite")
    return t[:i], X[:i], {k: v[:i] for k, v in signals.items()}, min(n_grid, i), stop


def verification_settings(settings: Settings) -> tuple[Settings, str]:
    """The settings of a tighter rerun: tolerances / 10 (adaptive) or half the step (fixed).

    Parameters
    ----------
    settings : Settings
        The run's settings.

    Returns
    -------
    settings : Settings
        The tighter settings (``simulation.max_steps`` doubled).
    what : str
        What changed, for ``verification["rerun"]``.
    """
    sim = settings.simulation
    if sim.integrator in ("cvodes", "idas"):
        tighter = {"rtol": sim.rtol / 10, "atol": sim.atol / 10, "fixed_step": sim.fixed_step / 2}
        what = f"rtol = {tighter['rtol']:g}, atol = {tighter['atol']:g}"
    else:
        tighter = {"fixed_step": sim.fixed_step / 2}
        what = f"fixed_step = {tighter['fixed_step']:g} s"
    tighter["max_steps"] = 2 * sim.max_steps
    return settings.replace({f"simulation.{k}": v for k, v in tighter.items()}), what


def _verify(settings: Settings, model: Model, t_final: float, X0: np.ndarray, run: _Trajectory) -> dict[str, Any]:
    """Step 6 of :func:`simulate` (``verify=True``): rerun with :func:`verification_settings` and
    compare y on the output grid the two runs share (``SimulationResult.verification``)."""
    tight, what = verification_settings(settings)
    other = simulate(tight, model=model, t_final=t_final, x0=X0)  # p does not hold simulation settings
    n = min(run.n_grid, other.n_grid)
    dy = float(np.max(np.abs(run.X[:n, 0] - other.X[:n, 0]))) if n else None
    from .c_backend import verify_against  # the C fast path against this, the reference path

    return {
        "rerun": what,
        "status": other.status,
        "message": other.message,
        "compared_until": float(run.t[n - 1]) if n else None,
        "max_abs_dy": dy,
        "c_fast_path": verify_against(
            settings.replace({"simulation.t_final": t_final}), run.t[: run.n_grid], run.X[: run.n_grid, 0], X0
        ),
    }


def simulate(
    settings: Settings,
    model: Model | None = None,
    t_final: float | None = None,
    x0: np.ndarray | None = None,
    verify: bool = False,
) -> SimulationResult:
    """Integrate the closed loop of ``settings`` on the grid 0, dt_out, ..., t_final.

    The steps: (1) check ``t_final`` and ``x0``; (2) the measurement, p with the sensor's
    noise held over each sample period (:class:`Measurement`); (3) the march over the
    output grid, refining where it fails or leaves the limits (:func:`_integrate`); (4)
    the signals along the run, cut at the first non-finite one (:func:`_evaluate_signals`);
    (5) the status and message (:func:`_outcome`); (6) with ``verify``, a tighter rerun
    (:func:`_verify`).

    Parameters
    ----------
    settings : Settings
        Every number of the loop; ``settings.simulation`` chooses the method.
    model : Model, optional
        A model built from ``settings`` (built here if not given).
    t_final : float, optional
        Horizon [s]; default ``simulation.t_final``. A t_final off the dt_out grid adds
        one shorter last interval.
    x0 : array of 42, optional
        Initial closed-loop state; default the model's (Lemma 2).
    verify : bool
        Also rerun with tolerances / 10 (or half the fixed step) and report the largest
        difference in y in ``result.verification``; and, where it serves the settings (the
        continuous loop without noise), the C fast path's difference from this run
        (``verification["c_fast_path"]``, :func:`flexarm_sym.simulation.c_backend.verify_against`).

    Returns
    -------
    SimulationResult
        Never raises for a loop that diverges or an integrator that fails: see ``status``.

    Raises
    ------
    SimulationInputError
        ``settings`` not Settings, ``verify`` not a bool, ``t_final`` or ``x0`` malformed.
    SettingsError
        Invalid settings (validated here, once per Settings object), or the output grid or
        the fixed-step work exceeds ``simulation.max_steps``.
    """
    wall = time.perf_counter()
    if not isinstance(settings, Settings):
        raise SimulationInputError(
            f"settings = {type(settings).__name__}: must be Settings (fa.preset(name), fa.load_settings(path))"
        )
    if not isinstance(verify, (bool, np.bool_)):
        raise SimulationInputError(f"verify = {verify!r}: must be True or False")
    validate(settings)  # the boundary: once per Settings object (replace and presets give validated ones)
    model = model or build_model(settings)
    sim = settings.simulation
    t_final = sim.t_final if t_final is None else t_final
    X0 = _check_inputs(model, sim, t_final, x0)  # 1. the inputs
    t_final = float(t_final)
    measurement: Measurement | SampledMeasurement
    if settings.controller.sample_period > 0:  # 2-3. the sampled controller: its own march
        run, measurement = _integrate_sampled(model, settings, t_final, None if x0 is None else X0)
        X0 = run.X[0]
    else:
        measurement = Measurement(model, settings, t_final)  # 2. p as the sensor makes it
        run = _integrate(model, sim, t_final, X0, measurement)  # 3. the march over the grid
    run, signals = _evaluate_signals(model, settings, run, measurement)  # 4. the signals along it
    status, message = _outcome(run.stop, t_final)  # 5. how it ended
    verification = _verify(settings, model, t_final, X0, run) if verify else None  # 6. a tighter rerun
    stop = run.stop
    return SimulationResult(
        t=run.t,
        X=run.X,
        signals=signals,
        status=status,
        message=message,
        stats=run.stats,
        settings=settings,
        t_stop=None if stop is None else stop.t,
        solver_message=None if stop is None else stop.solver_message,
        method=run.method,
        verification=verification,
        n_grid=run.n_grid,
        wall_s=time.perf_counter() - wall,
        state_names=model.state_names,
        p=model.p.copy(),
        p_names=list(model.p_names),
    )
