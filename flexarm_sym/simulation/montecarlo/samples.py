"""One sample: its simulation and its row of samples.csv (:data:`COLUMNS`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ...model.closed_loop import SLICES
from ...settings import Settings
from ..summary import SETTLE_S  # the error statistics exclude the start-up transient, as summary.json's do
from .drawing import PERTURBED, SIGN, X0, draw

METRICS = ("t_end", "rms_error", "max_abs_error", "max_abs_v", "max_abs_x5", "zeta_final")
COLUMNS = ("index", *PERTURBED, SIGN, *X0, "status", "tracks", *METRICS, "message")
STATUSES = ("ok", "diverged", "integrator_failed", "error")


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
