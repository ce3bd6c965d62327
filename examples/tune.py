"""Search a design with ``flexarm tune`` from Python: start from a preset, score each candidate
on scenarios (the nominal arm with its sensor, an arm that starts moving, arms drawn within
+-20 %), and keep the best. Writes tune/ (best.toml, trials.csv, summary.json,
convergence.png) and tune.md, a table of the best trial's scenarios.

    python examples/tune.py            # about 3 minutes on two cores (16 trials x 8 scenarios)
"""

import json
import os
from pathlib import Path

import flexarm_sym as fa
from flexarm_sym.analysis.tune import run_tune

PRESET = "deployable"  # any preset name: the search starts at its settings
QUICK = os.environ.get("FLEXARM_EXAMPLE_QUICK") == "1"  # the test suite's small run


def main() -> None:
    out = Path("tune")
    # the same seed gives the same trials, whatever runs them; resume=True continues a stopped study
    result = run_tune(
        fa.preset(PRESET),
        out,
        trials=3 if QUICK else 16,
        seed=1,
        workers=1 if QUICK else 2,
        quick=QUICK,  # quick: the nominal arm and two drawn arms over 10 s
        batch=2 if QUICK else 8,
        resume=(out / "study.db").exists(),
    )
    print(
        f"best objective {result.best_objective:.3g} (start: {result.baseline_objective:.3g}), {result.n_trials} trials"
    )

    best = fa.load_settings(out / "best.toml")  # loadable by every command: flexarm simulate --config tune/best.toml
    print(
        f"best: law {best.controller.law}, observer poles {best.observer.poles[0].real:.3g}, "
        f"c {best.controller.c[0]:.3g}"
    )
    scen = json.loads((out / "summary.json").read_text())["best_scenarios"]
    lines = ["| scenario | verdict | RMS e after 5 s [rad] |", "|---|---|---|"]
    for name, row in scen.items():
        rms = row.get("rms_error")
        lines.append(f"| {name} | {row['verdict']} | {'-' if rms is None else f'{rms:.3g}'} |")
    Path("tune.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":  # the worker processes import this file: only the main one runs the study
    main()
