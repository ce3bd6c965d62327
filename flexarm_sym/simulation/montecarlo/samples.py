"""One sample: its simulation and its row of samples.csv (:data:`COLUMNS`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ...model.closed_loop import SLICES
from ...settings import Settings
from ..summary import (
    SETTLE_S,  # the error statistics exclude the start-up transient, as summary.json's do
    reference_voltage,
    startup_peak_v,
    steady_effort,
)
from .drawing import PERTURBED, SIGN, X0, draw

#: What it costs the actuator (summary.json's ``steady_effort`` over t >= SETTLE_S and its
#: ``startup_peak_v``, by the same functions): max |v|, its ratio to max |u*| of the sample's
#: own (drawn) arm, the total variation of v and its ratio to u*'s, and max |v| before SETTLE_S.
EFFORT = (
    "steady_max_abs_v",
    "steady_max_ratio",
    "steady_total_variation_v",
    "steady_total_variation_ratio",
    "startup_peak_v",
)
#: The ratios among :data:`EFFORT` (the study's summary gives their percentiles over the tracking arms).
EFFORT_RATIOS = ("steady_max_ratio", "steady_total_variation_ratio")
METRICS = ("t_end", "rms_error", "max_abs_error", "max_abs_v", "max_abs_x5", "zeta_final", *EFFORT)
COLUMNS = ("index", *PERTURBED, SIGN, *X0, "status", "tracks", *METRICS, "message")
#: The columns of a samples.csv written before :data:`EFFORT` was added: still read, and a
#: study begun with them is resumed with them (its kept rows unchanged byte for byte).
LEGACY_COLUMNS = tuple(c for c in COLUMNS if c not in EFFORT)
STATUSES = ("ok", "diverged", "integrator_failed", "error")


def effort_metrics(steady: dict[str, Any] | None, startup_peak: float | None) -> dict[str, Any]:
    """The :data:`EFFORT` columns from a ``steady_effort`` dict and the start-up peak.

    Parameters
    ----------
    steady : dict or None
        :func:`~flexarm_sym.simulation.summary.steady_effort` of v and u* over the grid
        times t >= SETTLE_S (the C fast path: v's max and total variation from its grid,
        :func:`~flexarm_sym.simulation.summary.effort_against_reference` for the rest); None
        for fewer than two such times.
    startup_peak : float or None
        :func:`~flexarm_sym.simulation.summary.startup_peak_v`: max |v| over t < SETTLE_S [V].

    Returns
    -------
    dict
        The :data:`EFFORT` columns (the steady ones None where ``steady`` is).
    """
    s = steady or {}
    return {
        "steady_max_abs_v": s.get("max_abs_v"),
        "steady_max_ratio": s.get("max_ratio"),
        "steady_total_variation_v": s.get("total_variation_v"),
        "steady_total_variation_ratio": s.get("total_variation_ratio"),
        "startup_peak_v": startup_peak,
    }


def _metrics(r, mc) -> dict[str, Any]:
    n = r.n_grid
    t = r.t[:n]
    e = r.signals["y"][:n] - r.signals["y_r"][:n]
    late = t >= SETTLE_S
    out: dict[str, Any] = {
        "t_end": float(r.t[-1]) if len(r.t) else 0.0,
        "rms_error": float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else None,
        "max_abs_error": float(np.max(np.abs(e[late]))) if late.any() else None,
        "max_abs_v": float(np.max(np.abs(r.signals["v"][:n]))) if n else None,
        "max_abs_x5": float(np.max(np.abs(r.X[:n, SLICES["x"].start + 4]))) if n else None,
        "zeta_final": float(r.X[n - 1, SLICES["zeta"].start]) if n else None,
    }
    v = r.signals["v"][:n]
    # u* of this sample's true arm (r.settings is the drawn one) on the run's own grid
    out |= effort_metrics(steady_effort(v[late], reference_voltage(r.settings, t[late])), startup_peak_v(t, v))
    out["tracks"] = bool(
        r.success
        and out["rms_error"] is not None
        and out["rms_error"] <= mc.rms_target
        and out["max_abs_error"] <= mc.max_target
    )
    return out


def run_sample(base: Settings, index: int) -> tuple[dict[str, Any], float]:
    """Draw and simulate sample ``index``.

    Never raises for a sample that fails: an exception or a timeout
    (``montecarlo.timeout_per_sample``) is a row with status ``error`` and its message.

    Parameters
    ----------
    base : Settings
        The study's base settings.
    index : int
        The sample.

    Returns
    -------
    row : dict
        Its row of samples.csv (:data:`COLUMNS`).
    wall_s : float
        Its wall time [s].
    """
    from ... import interrupt
    from ..simulation import simulate

    wall = time.perf_counter()
    sample = draw(base, index)
    row: dict[str, Any] = {"index": index} | sample.drawn
    try:
        with interrupt.deadline(base.montecarlo.timeout_per_sample):
            r = simulate(sample.settings)
        row |= {"status": r.status, "message": r.message} | _metrics(r, base.montecarlo)
    except (Exception, TimeoutError) as exc:  # a sample's failure is data, never a lost sample
        text = str(exc).strip().splitlines()
        row |= {"status": "error", "tracks": False, "message": f"{type(exc).__name__}: {text[-1] if text else ''}"}
        row |= {k: None for k in METRICS}
    return row, time.perf_counter() - wall


def _timed_sample(base: Settings, index: int) -> tuple[dict[str, Any], float, float]:
    """:func:`run_sample` and the CPU time it took in its process [s] (beside the wall time)."""
    cpu = time.process_time()
    row, wall = run_sample(base, index)
    return row, wall, time.process_time() - cpu
