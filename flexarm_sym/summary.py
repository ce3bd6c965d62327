"""Scalar summaries of a simulation result (``summary.json`` of ``flexarm simulate``)."""

from __future__ import annotations

import numpy as np

from .closed_loop import SLICES
from .flatness import reference_input
from .parameters import parameter_vector
from .simulation import SimulationResult

SETTLE_S = 5.0  # the error statistics "after 5 s" exclude the start-up transient


def _rms(a: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(a**2))) if a.size else None


def _max(a: np.ndarray) -> float | None:
    return float(np.max(np.abs(a))) if a.size else None


def reference_voltage(settings, t: np.ndarray) -> np.ndarray:
    """u*(t) of :func:`flexarm_sym.flatness.reference_input` on the grid t [V]."""
    if not len(t):
        return np.zeros(0)
    f = reference_input().map(len(t))
    return np.asarray(f(np.asarray(t)[None, :], np.tile(parameter_vector(settings)[:, None], len(t)))[1]).ravel()


def summarise(r: SimulationResult) -> dict:
    """Status, error statistics, actuator and Nussbaum extremes, observer errors, method, stats.

    Every statistic is taken over the output grid (``r.t[:r.n_grid]``, uniform but for a
    short last interval), never over the refined samples a stopped run adds after it.
    ``max_abs_u_reference`` is max |u*| of the reference itself (the arm's exact-tracking
    input, flatness.py): the yardstick for max_abs_v.
    """
    n = r.n_grid
    t, X = r.t[:n], r.X[:n]
    sig = {k: v[:n] for k, v in r.signals.items()}
    u_star = reference_voltage(r.settings, t)
    e = sig["y"] - sig["y_r"] if n else np.zeros(0)
    late = t >= SETTLE_S
    zeta = X[:, SLICES["zeta"].start] if n else np.zeros(0)
    est = X[:, SLICES["x"]] - sig["xh_physical"] if n else np.zeros((0, 5))
    from . import __version__
    from .settings import settings_hash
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
