"""How well must the deployable controller know its arm? The Monte Carlo with the nominal model identified.

``flexarm montecarlo`` draws arms within +-S and keeps the controller's nominal model
pinned to the configured arm: a controller that never learns which arm it drives. On the
bench sensor the deployable preset then tracks 2 of 200 arms at +-20 %
(``scripts/montecarlo/deployable_spread0.2``), and the linear proxy
(``scripts/robust_limit.py``) says why: near the flexible mode the arm's response at the
reference frequency is too sensitive to its parameters for a loop of this bandwidth.

This study runs the same draws (same arm, start and noise seed as the committed Monte
Carlo's sample of that index) with ``montecarlo.nominal = 'arm'``: the nominal model is the
drawn arm's own, each value times exp(eps z) (``montecarlo.nominal_error`` = eps), what an
identification of that accuracy would hand the controller, and the design constants that
follow from the nominal model follow it (``drawing.arm_as_nominal``). Everything else is
the deployable preset on the bench sensor; each sample is simulated by the package
(``fa.simulate``) and judged by its verdict, as ``flexarm montecarlo --set
montecarlo.nominal=arm --set montecarlo.nominal_error=eps`` would (the Python path: the C
fast path folds the nominal model).

It is not an identification: it asks how accurate one would have to be.

Writes ``scripts/known_arm_study.json`` and ``.md``.
Usage: ``python scripts/known_arm_study.py [--n 200] [--workers 2]`` (about 3 minutes per
accuracy on two cores).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import multiprocessing
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.simulation.montecarlo import draw, study_base
from flexarm_sym.simulation.summary import summarise

HERE = Path(__file__).resolve().parent
ACCURACIES = (0.0, 0.005, 0.01, 0.02, 0.05)  # eps: relative standard deviation of each identified value


def base_settings(n: int, eps: float) -> fa.Settings:
    """The committed deployable Monte Carlo's base (+-20 %, the bench sensor), n samples, the arm known to eps."""
    overrides = {"montecarlo.n": n, "montecarlo.spread": 0.2, "montecarlo.nominal": "arm"}
    overrides["montecarlo.nominal_error"] = eps
    return study_base(fa.preset("deployable").replace(overrides))


def run(args: tuple[int, float, int]) -> dict:
    """One sample at one accuracy: its verdict and error statistics."""
    index, eps, n = args
    base = base_settings(n, eps)
    r = fa.simulate(draw(base, index).settings)
    out = summarise(r)
    rms, peak = out["rms_error_after_5s"], out["max_abs_error_after_5s"]
    mc = base.montecarlo
    return {
        "index": index,
        "eps": eps,
        "status": r.status,
        "rms": rms,
        "max": peak,
        "tracks": bool(r.success and rms is not None and rms <= mc.rms_target and peak <= mc.max_target),
    }


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson interval of k successes in n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    tasks = [(i, eps, args.n) for eps in ACCURACIES for i in range(args.n)]
    with cf.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(run, tasks, chunksize=4))
    results = {"n": args.n, "spread": 0.2, "rows": []}
    for eps in ACCURACIES:
        mine = [r for r in rows if r["eps"] == eps]
        k = sum(r["tracks"] for r in mine)
        lo, hi = wilson(k, len(mine))
        rms = sorted(r["rms"] for r in mine if r["rms"] is not None)
        results["rows"].append(
            {
                "eps": eps,
                "tracks": k,
                "n": len(mine),
                "wilson_95": [lo, hi],
                "median_rms": float(np.median(rms)) if rms else None,
                "diverged": sum(r["status"] != "ok" for r in mine),
            }
        )
    (HERE / "known_arm_study.json").write_text(json.dumps(results, indent=2) + "\n")
    (HERE / "known_arm_study.md").write_text(report(results))
    print(report(results))


def report(r: dict) -> str:
    """The study's page."""
    lines = [
        "# How well must the deployable controller know its arm?",
        "",
        "Written by `python scripts/known_arm_study.py` (its docstring says what it does). "
        f"{r['n']} arms drawn within +-{100 * r['spread']:.0f} % as `flexarm montecarlo` draws them, the bench "
        "sensor; the nominal model set to each arm's own values, each off by a relative error of standard "
        "deviation eps:",
        "",
        "| eps | arms tracking | 95 % Wilson | median RMS e [5, 20] s | not ok (diverged, failed) |",
        "|---|---|---|---|---|",
        *[
            f"| {row['eps']:g} | {row['tracks']} of {row['n']} ({100 * row['tracks'] / row['n']:.1f} %) | "
            f"{100 * row['wilson_95'][0]:.1f}-{100 * row['wilson_95'][1]:.1f} % | "
            f"{row['median_rms']:.3g} rad | {row['diverged']} |"
            for row in r["rows"]
        ],
        "",
        "With the nominal model pinned to the configured arm instead (the committed Monte Carlo): "
        "see scripts/montecarlo/deployable_spread0.2.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
