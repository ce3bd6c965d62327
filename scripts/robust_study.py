"""Robust-actuator study (issue 13): one setting, either actuator sign, |v| <= 3 kV?

Starts from the designed preset (v_max = 3 kV with limit compensation, which turns with the
observer's input direction) and sweeps the Nussbaum design options, each off in every
preset: the adaptation gain gamma, bounded lobes (``controller.nussbaum_cap``), a bounded
zeta rate (``controller.nussbaum_rate_scale``) and the evidence it integrates
(``controller.nussbaum_evidence``: r5 as printed, or the uncompensated z5). Every setting is
run with the actuator as designed (+1) and reversed (-1), cvodes, 20 s, and the row says
whether both meet the targets (RMS e <= 0.02 rad and max |e| <= 0.05 rad over [5, 20] s
against sin t - 1). Writes ``scripts/robust_study.md``.

    python scripts/robust_study.py [--workers 2] [--out scripts/robust_study.md]
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import SLICES

GRIDS = [
    {
        "controller.nussbaum_gain": [0.3, 1.0, 3.0, 10.0],
        "controller.nussbaum_cap": [np.inf, 1.5, 2.0, 3.0],
        "controller.nussbaum_rate_scale": [0.3, 1.0, 3.0, 10.0, 30.0],
    },
    {
        "controller.nussbaum_evidence": ["z5"],
        "controller.nussbaum_gain": [0.01, 0.1, 1.0, 3.0],
        "controller.nussbaum_cap": [np.inf, 2.0],
        "controller.nussbaum_rate_scale": [1.0, 10.0, np.inf],
    },
]
RMS_TARGET, MAX_TARGET = 0.02, 0.05
# A run the loop cannot follow grinds cvodes; this budget (a third of the default) keeps the
# sweep to minutes and reports such a run as integrator_failed, never as tracking.
STEP_BUDGET = 3e5


def run(job):
    overrides, sign = job
    s = fa.designed_settings().replace(overrides | {"arm.input_gain_sign": sign, "simulation.max_steps": STEP_BUDGET})
    r = fa.simulate(s)
    n = r.n_grid
    late = r.t[:n] >= 5
    e = (r.signals["y"] - (np.sin(r.t) - 1))[:n]
    rms = float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else float("nan")
    mx = float(np.abs(e[late]).max()) if late.any() else float("nan")
    tracks = r.status == "ok" and rms <= RMS_TARGET and mx <= MAX_TARGET
    return {
        "status": r.status,
        "rms": rms,
        "max": mx,
        "zeta": float(r.X[n - 1, SLICES["zeta"].start]),
        "tracks": tracks,
    }


def _fmt(v: float) -> str:
    return "-" if np.isnan(v) else f"{v:.3g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".md")))
    args = ap.parse_args()
    settings = [dict(zip(g, vals)) for g in GRIDS for vals in itertools.product(*g.values())]
    jobs = [(ov, sign) for ov in settings for sign in (1.0, -1.0)]
    with ProcessPoolExecutor(args.workers) as ex:
        results = list(ex.map(run, jobs))
    head = [
        "evidence",
        "gamma",
        "cap",
        "rate scale s0",
        "+1: status, RMS e, max e [rad], zeta end",
        "-1: status, RMS e, max e [rad], zeta end",
        "both track",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    both = 0
    for i, ov in enumerate(settings):
        a, b = results[2 * i], results[2 * i + 1]
        both += a["tracks"] and b["tracks"]
        cells = [
            ov.get("controller.nussbaum_evidence", "r5"),
            f"{ov['controller.nussbaum_gain']:g}",
            f"{ov['controller.nussbaum_cap']:g}",
            f"{ov['controller.nussbaum_rate_scale']:g}",
        ]
        for r in (a, b):
            cells.append(
                f"{r['status']}, {_fmt(r['rms'])}, {_fmt(r['max'])}, {r['zeta']:.3g}"
                + (" (tracks)" if r["tracks"] else "")
            )
        cells.append("yes" if a["tracks"] and b["tracks"] else "no")
        lines.append("| " + " | ".join(cells) + " |")
    tracks_plus = sum(r["tracks"] for r in results[0::2])
    tracks_minus = sum(r["tracks"] for r in results[1::2])
    text = (
        "# Robust-actuator study: the designed preset at 3 kV with either actuator sign\n\n"
        "Written by `python scripts/robust_study.py`. Base: the designed preset (v_max = 3 kV, limit "
        "compensation); targets RMS e <= 0.02 rad and max |e| <= 0.05 rad over [5, 20] s; cvodes, 20 s, "
        f"at most {STEP_BUDGET:g} steps.\n\n"
        f"{len(settings)} settings: {tracks_plus} track with the actuator as designed, {tracks_minus} with it "
        f"reversed, **{both} with both**.\n\n" + "\n".join(lines) + "\n"
    )
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
