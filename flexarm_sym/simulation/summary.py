"""Scalar summaries of a simulation result (``summary.json`` of ``flexarm simulate``)."""

from __future__ import annotations

import hashlib
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..model.closed_loop import SLICES
from ..model.fastcall import SampleMap
from ..model.flatness import reference_input
from ..model.parameters import parameter_vector
from ..settings import Settings
from .compiled import compile_functions
from .simulation import SimulationResult

SETTLE_S = 5.0  # the error statistics "after 5 s" exclude the start-up transient


def _finite_or_none(v: float) -> float | None:
    # None, not NaN, in summary.json: a statistic that is not a number is not there (JSON has no NaN)
    return v if np.isfinite(v) else None


def _rms(a: np.ndarray) -> float | None:
    return _finite_or_none(float(np.sqrt(np.mean(a**2)))) if a.size else None


def _max(a: np.ndarray) -> float | None:
    return _finite_or_none(float(np.max(np.abs(a)))) if a.size else None


@cache
def _u_star(rhs: str) -> tuple[ca.Function, np.ndarray]:
    """u*(t, p) alone with its common subexpressions merged (2 200 instructions instead of
    the 14 700 of reference_input's five nested derivatives), compiled for rhs = 'compiled';
    and the indices of the p entries it depends on."""
    t, p = ca.SX.sym("t"), ca.SX.sym("p", reference_input().size1_in(1))
    u = ca.cse(reference_input()(t, p)[1])
    f = ca.Function("flexarm_u_star", [t, p], [u], ["t", "p"], ["u_star"])
    depends = np.flatnonzero([ca.depends_on(u, p[i]) for i in range(p.numel())])
    if rhs == "compiled":
        lib = compile_functions("flexarm_u_star", [f])
        f = lib[0] if lib is not None else f
    return f, depends


_U_CACHE: dict[tuple, np.ndarray] = {}


def reference_voltage(settings: Settings, t: np.ndarray) -> np.ndarray:
    """u*(t) of :func:`flexarm_sym.model.flatness.reference_input` on the grid t [V].

    Kept for the last few (p entries u* depends on, t) pairs: the runs of a gain sweep
    share their reference and their arm, so they share u*.

    Parameters
    ----------
    settings : Settings
        The settings (the arm and the reference; ``simulation.rhs`` chooses VM or compiled).
    t : numpy.ndarray
        Times [s].

    Returns
    -------
    numpy.ndarray
        u*(t), the input that makes the arm follow y_r exactly.
    """
    t = np.asarray(t, dtype=float)
    if not len(t):
        return np.zeros(0)
    f, depends = _u_star(settings.simulation.rhs)
    p = parameter_vector(settings)
    key = (p[depends].tobytes(), hashlib.sha256(t.tobytes()).hexdigest(), settings.simulation.rhs)
    if key not in _U_CACHE:
        if len(_U_CACHE) >= 8:
            _U_CACHE.pop(next(iter(_U_CACHE)))
        _U_CACHE[key] = SampleMap(f, shared=(1,))(t, p)[0]
    return _U_CACHE[key].copy()


def total_variation(a: np.ndarray) -> float:
    """The total variation sum |a_{k+1} - a_k| of a sequence (0 for fewer than two values).

    Parameters
    ----------
    a : numpy.ndarray
        The values, in order (a signal on its grid).

    Returns
    -------
    float
        The sum of the absolute differences of consecutive values.
    """
    return float(np.sum(np.abs(np.diff(a))))


def effort_against_reference(
    max_abs_v: float | None, total_variation_v: float | None, u_star: np.ndarray
) -> dict[str, Any]:
    """The flat inverse u*'s max |u*| and total variation on a window, and v's ratios to them.

    The yardsticks of :func:`steady_effort`, apart so that a caller who has max |v| and the
    total variation of v already (the C fast path of ``flexarm montecarlo``, which computes
    them on its grid) gets the same ratios from the same code.

    Parameters
    ----------
    max_abs_v : float or None
        max |v| over the window [V] (None: unknown).
    total_variation_v : float or None
        The total variation of v over the window [V] (:func:`total_variation`).
    u_star : numpy.ndarray
        u* on the window's grid [V] (:func:`reference_voltage`).

    Returns
    -------
    dict
        ``max_abs_u_reference``, ``max_ratio``, ``total_variation_u_reference``,
        ``total_variation_ratio``; a ratio is None where v's number is None or not finite,
        or u*'s is not positive.
    """
    mu = float(np.max(np.abs(u_star))) if len(u_star) else float("nan")
    tu = total_variation(u_star)

    def ratio(a: float | None, b: float) -> float | None:
        return _finite_or_none(a / b) if a is not None and np.isfinite(a) and b > 0 else None

    return {
        "max_abs_u_reference": _finite_or_none(mu),
        "max_ratio": ratio(max_abs_v, mu),
        "total_variation_u_reference": _finite_or_none(tu),
        "total_variation_ratio": ratio(total_variation_v, tu),
    }


def steady_effort(v: np.ndarray, u_star: np.ndarray) -> dict[str, Any] | None:
    """What holding the steady state costs the actuator, against what the arm itself needs.

    Over the window given (``summary.json``: t >= 5 s): max |v| and the total variation
    sum |v_{k+1} - v_k| of the applied voltage (:func:`total_variation`), the same of the
    flat inverse u* of the reference (the exact-tracking input), their ratios
    (:func:`effort_against_reference`), and how often each crosses zero.

    Parameters
    ----------
    v : numpy.ndarray
        The applied voltage on the window's grid [V].
    u_star : numpy.ndarray
        u* on the same grid [V].

    Returns
    -------
    dict or None
        ``max_abs_v``, ``max_abs_u_reference``, ``max_ratio``, ``total_variation_v``,
        ``total_variation_u_reference``, ``total_variation_ratio``, ``v_zero_crossings``,
        ``u_reference_zero_crossings``; None for an empty window.
    """
    if len(v) < 2:
        return None
    mv, tv = float(np.max(np.abs(v))), total_variation(v)
    ref = effort_against_reference(mv, tv, u_star)

    def crossings(a: np.ndarray) -> int:
        signs = np.sign(a[a != 0])
        return int(np.count_nonzero(signs[1:] != signs[:-1]))

    return {
        "max_abs_v": _finite_or_none(mv),
        "max_abs_u_reference": ref["max_abs_u_reference"],
        "max_ratio": ref["max_ratio"],
        "total_variation_v": _finite_or_none(tv),
        "total_variation_u_reference": ref["total_variation_u_reference"],
        "total_variation_ratio": ref["total_variation_ratio"],
        "v_zero_crossings": crossings(v),
        "u_reference_zero_crossings": crossings(u_star),
    }


def startup_peak_v(t: np.ndarray, v: np.ndarray) -> float | None:
    """The start-up peak: max |v| over the grid times before :data:`SETTLE_S`.

    Parameters
    ----------
    t : numpy.ndarray
        The grid times [s].
    v : numpy.ndarray
        The applied voltage on them [V].

    Returns
    -------
    float or None
        max |v| over t < SETTLE_S [V]; None for no such time or a value that is not finite.
    """
    return _max(np.asarray(v)[np.asarray(t) < SETTLE_S])


def summarise(r: SimulationResult) -> dict[str, Any]:
    """Status, error statistics, actuator and Nussbaum extremes, observer errors, method, stats.

    Every statistic is taken over the output grid (``r.t[:r.n_grid]``, uniform but for a
    short last interval), never over the refined samples a stopped run adds after it.
    ``max_abs_u_reference`` is max |u*| of the reference itself (the arm's exact-tracking
    input, flatness.py): the yardstick for max_abs_v.

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    dict
        The keys of ``summary.json`` (README, *Simulation*), led by ``flexarm_sym_version``
        and ``settings_sha256``.
    """
    n = r.n_grid
    t, X = r.t[:n], r.X[:n]
    sig = {k: v[:n] for k, v in r.signals.items()}
    u_star = reference_voltage(r.settings, t)
    e = sig["y"] - sig["y_r"] if n else np.zeros(0)
    late = t >= SETTLE_S
    zeta = X[:, SLICES["zeta"].start] if n else np.zeros(0)
    est = X[:, SLICES["x"]] - sig["xh_physical"] if n else np.zeros((0, 5))
    from .._version import __version__
    from ..settings import settings_hash

    return {
        "flexarm_sym_version": __version__,
        "settings_sha256": settings_hash(r.settings),
        "preset": r.settings.preset,
        "status": r.status,
        "message": r.message,
        "solver_message": r.solver_message,
        "t_end": float(r.t[-1]) if len(r.t) else 0.0,
        "t_stop": r.t_stop,
        "t_diverged": r.t_diverged,
        "n_samples": n,
        "rms_error": _rms(e),
        "rms_error_after_5s": _rms(e[late]),
        "max_abs_error_after_5s": _max(e[late]),
        "max_abs_v": _max(sig["v"]) if n else None,
        "max_abs_v_after_0.1s": _max(sig["v"][t > 0.1]) if n else None,
        "max_abs_v_cmd": _max(sig["v_cmd"]) if n else None,
        "max_abs_x5": _max(X[:, SLICES["x"].start + 4]) if n else None,
        "max_abs_u_reference": _max(u_star),
        "startup_peak_v": startup_peak_v(t, sig["v"]) if n else None,
        "steady_effort": steady_effort(sig["v"][late], u_star[late]) if n else None,
        "max_abs_u_reference_after_0.1s": _max(u_star[t > 0.1]),
        "zeta_final": float(zeta[-1]) if zeta.size else None,
        "max_abs_zeta": _max(zeta),
        "max_abs_estimation_error": [_max(est[:, i]) for i in range(5)],
        "max_abs_estimation_error_after_5s": [_max(est[late, i]) for i in range(5)],
        "integrator": r.settings.simulation.integrator,
        "method": r.method,
        "verification": r.verification,
        "stats": r.stats,
        "wall_s": r.wall_s,
    }
