"""The robustness study of the designed preset (issue 11), committed under scripts/montecarlo/.

Six studies of ``flexarm montecarlo``: the designed preset with the plant's parameters drawn
within +-S of Table 1 (S = 0.1, 0.2, 0.3), N samples each, without sensor noise and with
1e-4 rad of it (white, held over each 1-ms sample). The noiseless studies run the default
cvodes; the noisy ones RK4 at 5e-4 s, because a noise held over each sample makes cvodes
restart every millisecond (10 s a run against 0.2 s; on the nominal run RK4 at 5e-4 s is
within 4e-7 rad of cvodes). Writes each study's files to scripts/montecarlo/<name>/, its
figures also to docs/figures/montecarlo/, and the table scripts/montecarlo/README.md.

    python scripts/montecarlo_study.py [--n 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import flexarm_sym as fa
from flexarm_sym.simulation.montecarlo import run_study

ROOT = Path(__file__).resolve().parents[1]
NOISE = {"sensor.noise_std": 1e-4, "simulation.integrator": "rk", "simulation.fixed_step": 5e-4}


def studies(n: int):
    for spread in (0.1, 0.2, 0.3):
        for noisy in (False, True):
            name = f"spread{spread:g}" + ("_noise1e-4" if noisy else "")
            s = fa.designed_settings().replace(
                {"montecarlo.n": n, "montecarlo.spread": spread, "montecarlo.seed": 1} | (NOISE if noisy else {})
            )
            yield name, spread, noisy, s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = ROOT / "scripts" / "montecarlo"
    figures = ROOT / "docs" / "figures" / "montecarlo"
    figures.mkdir(parents=True, exist_ok=True)
    rows = [
        "| study | spread | sensor noise [rad] | N | track | 95 % Wilson | diverged | integrator failed | "
        "errors | median RMS e [rad] | most correlated with failure (r) | samples/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, spread, noisy, s in studies(args.n):
        study = run_study(s, out / name, workers=args.workers, resume=(out / name / "study.json").exists())
        sm = study.summary
        for png in (out / name).glob("*.png"):
            shutil.copy(png, figures / f"{name}_{png.name}")
        rate = sm["success_rate"]  # over the samples with a verdict; None when every row is an error
        shown = "-" if rate is None else f"{100 * rate:.1f} %"
        lo, hi = sm["success_rate_wilson_95"] or (float("nan"), float("nan"))
        top = sm["most_correlated_with_failure"]
        corr = f"{top} ({sm['correlation_with_failure'][top]:+.2f})" if top else "-"
        med = sm["percentiles"]["rms_error"].get("p50")
        c = sm["status_counts"]
        rows.append(
            f"| {name} | {spread:g} | {1e-4 if noisy else 0:g} | {sm['n']} | {shown} | "
            f"{100 * lo:.1f}-{100 * hi:.1f} % | {c['diverged']} | {c['integrator_failed']} | {c['error']} | "
            f"{'-' if med is None else f'{med:.3g}'} | {corr} | {study.samples_per_s:.3g} |"
        )
        print(rows[-1], flush=True)
    (out / "README.md").write_text(
        "# Monte Carlo study of the designed preset\n\nWritten by `python scripts/montecarlo_study.py`: "
        "the plant's parameters drawn within +-S of Table 1 (the controller keeps its nominal model), "
        "20 s, tracking = reached 20 s with RMS e <= 0.02 rad and max |e| <= 0.05 rad over [5, 20] s.\n\n"
        + "\n".join(rows)
        + "\n"
    )


if __name__ == "__main__":
    main()
