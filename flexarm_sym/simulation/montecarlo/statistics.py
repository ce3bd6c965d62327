"""The study's statistics: the success rate and its Wilson interval, percentiles, correlations with failure."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...design import unit_chain_input_gain
from ...settings import Settings
from ..summary import SETTLE_S  # the error statistics exclude the start-up transient, as summary.json's do
from .drawing import PERTURBED, SIGN, X0
from .samples import EFFORT, METRICS, STATUSES


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n (z of the normal 97.5 % quantile).

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials.
    z : float
        The normal quantile.

    Returns
    -------
    tuple of float
        (low, high); (0, 1) for n = 0.
    """
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


B_RATIO = "b/b_nominal"
BM_RATIO = "b m/(b m)_nominal"


def input_gains(row: dict[str, Any], base: Settings) -> tuple[float, float]:
    """The drawn arm's chain input gain b and its gain from the voltage b m, against the nominal ones.

    b = Kt K / (J1 J2 N L) (:func:`~flexarm_sym.design.unit_chain_input_gain`) multiplies
    the dead zone's output u; the controller's voltage acts through b m, m the dead zone's
    mean slope (:func:`~flexarm_sym.design.input_gain_from_voltage`). Both are computed here
    and nowhere else in the study, from the row's drawn values; the nominal ones are those of
    ``base`` (the configured plant, which the controller was designed on).

    Parameters
    ----------
    row : dict
        A row of samples.csv (its drawn ``arm.*`` and ``dead_zone.*``).
    base : Settings
        The study's base settings.

    Returns
    -------
    tuple of float
        (b / b_nominal, b m / (b m)_nominal).
    """
    import dataclasses

    from ...design import input_gain_from_voltage

    def drawn(section: str, obj: Any) -> Any:
        return dataclasses.replace(
            obj, **{k.split(".", 1)[1]: row[k] for k in PERTURBED if k.startswith(section + ".")}
        )

    arm, dz = drawn("arm", base.arm), drawn("dead_zone", base.dead_zone)
    b = unit_chain_input_gain(arm) / unit_chain_input_gain(base.arm)
    bm = input_gain_from_voltage(arm, dz) / input_gain_from_voltage(base.arm, base.dead_zone)
    return b, bm


def _by_input_gain(ratio: np.ndarray | None, fail: np.ndarray, b: str = "b") -> dict[str, Any] | None:
    """Failure rate of the samples whose input gain ratio is below / at or above 1."""
    if ratio is None or not len(ratio):
        return None
    out = {}
    for label, mask in (
        (f"{b} < 0.8 {b}_nominal", ratio < 0.8),
        (f"{b} < {b}_nominal", ratio < 1),
        (f"{b} >= {b}_nominal", ratio >= 1),
    ):
        out[label] = {
            "n": int(mask.sum()),
            "failures": int(fail[mask].sum()),
            "failure_rate": float(fail[mask].mean()) if mask.any() else None,
        }
    return out


def _percentiles(rows: list[dict[str, Any]], metric: str, qs: tuple[int, ...]) -> dict[str, Any]:
    """The percentiles ``qs`` of a metric over the rows where it is a finite number, and how many."""
    vals = np.array([r[metric] for r in rows if r.get(metric) is not None and np.isfinite(r[metric])], float)
    return {f"p{q}": float(np.percentile(vals, q)) for q in qs} | {"n": int(vals.size)} if vals.size else {"n": 0}


def summarise_study(rows: list[dict[str, Any]], base: Settings) -> dict[str, Any]:
    """The study's summary.

    A row with status ``error`` (the sample raised or ran out of time) says nothing about the
    arm: it is counted in ``errors`` and left out of everything else. Over the rows with a
    verdict (``n_with_verdict``): the success rate (tracking targets met; None when no row has
    a verdict) with its Wilson interval, the percentiles of each metric, the drawn parameters
    and the two input gains against the nominal ones (:func:`input_gains`) ranked by their
    Pearson correlation with failure, and the failure rate on either side of b = b_nominal
    (and of b m = (b m)_nominal). ``effort_of_tracking_arms``: the median and 95th
    percentile of each effort column (:data:`~flexarm_sym.simulation.montecarlo.samples.EFFORT`:
    the steady max |v| and total variation of v and their ratios to u*'s, the start-up peak)
    over the arms that track, where they say what a working design costs (a lost arm's
    voltage is the limit's, not the design's).

    Parameters
    ----------
    rows : list of dict
        The samples' rows.
    base : Settings
        The study's base settings (targets, spread, seed, disturbances).

    Returns
    -------
    dict
        The keys of summary.json but for what :func:`run_study` adds.
    """
    n = len(rows)
    judged = [r for r in rows if r["status"] != "error"]
    nv = len(judged)
    ok = [r for r in judged if r["tracks"]]
    statuses = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    lo, hi = wilson_interval(len(ok), nv)
    percentiles = {m: _percentiles(judged, m, (5, 25, 50, 75, 95)) for m in METRICS}
    fail = np.array([0.0 if r["tracks"] else 1.0 for r in judged])
    columns = {name: np.array([r[name] for r in judged], float) for name in (*PERTURBED, SIGN, *X0)}
    # the one combination the controller's design rests on: the chain's input gain of the
    # drawn arm against the nominal one it was designed with (and the same through the dead zone)
    if nv:
        gains = np.array([input_gains(r, base) for r in judged], float)
        columns[B_RATIO], columns[BM_RATIO] = gains[:, 0], gains[:, 1]
    correlations = {}
    for name, x in columns.items():
        # ptp, not std: the std of a constant column is a rounding error, not a spread
        if nv > 2 and np.ptp(x) > 0 and np.ptp(fail) > 0:
            correlations[name] = float(np.corrcoef(x, fail)[0, 1])
    ranked = sorted(correlations, key=lambda k: -abs(correlations[k]))
    mc = base.montecarlo
    return {
        "n": n,
        "n_with_verdict": nv,
        "errors": statuses["error"],
        "tracks": len(ok),
        "success_rate": len(ok) / nv if nv else None,
        "success_rate_wilson_95": [lo, hi] if nv else None,
        "status_counts": statuses,
        "targets": {"rms_error_max_rad": mc.rms_target, "max_abs_error_max_rad": mc.max_target, "after_s": SETTLE_S},
        "spread": mc.spread,
        "seed": mc.seed,
        "noise_std": base.sensor.noise_std,
        "sign_flip_share": mc.sign_flip_share,
        "x0_spread": list(mc.x0_spread),
        "percentiles": percentiles,
        "effort_of_tracking_arms": {m: _percentiles(ok, m, (50, 95)) for m in EFFORT},
        "correlation_with_failure": {k: correlations[k] for k in ranked},
        "most_correlated_with_failure": next((k for k in ranked if k not in (B_RATIO, BM_RATIO)), None),
        "failure_rate_by_input_gain": _by_input_gain(columns.get(B_RATIO), fail),
        "failure_rate_by_input_gain_from_voltage": _by_input_gain(columns.get(BM_RATIO), fail, "b m"),
    }
