"""Does each run end the way the default integrator says? A converged fixed-step check.

For every run of ``flexarm reproduce`` (each preset and its Figure 11-12 gain sets) and a
few more (the designed and robust presets with the actuator reversed, issue 9's bounded loop), this
runs the default simulation (cvodes) and fixed-step RK4 at two steps, h and h/2, and
prints each one's status and stop time, and the largest difference in y between the
default and the finer RK4 run over the span both cover. A run that the default reports
as "diverged" is confirmed when both RK4 runs leave the same limit too; a run that ends
"ok" is confirmed when both RK4 runs reach t_final. Writes ``scripts/status_check.md``.

    python scripts/confirm_status.py [--h 1e-4] [--out scripts/status_check.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.report.figures import SWEEP

BOUNDED = Path(__file__).with_name("bounded_loop.toml")  # issue 9's bounded loop


# The paper preset's loop has zeta'(0) = 5e12: no explicit step above ~1e-12 s follows its
# first instant, so its runs are checked with RK4 at 1e-9 s over their first microseconds.
PAPER_STEP = 1e-9


def runs(h: float) -> list[tuple[str, fa.Settings, float]]:
    """(label, settings, coarser RK4 step) of every run checked."""
    out = []
    for name in fa.settings.PRESETS:
        base = fa.preset(name)
        step = PAPER_STEP if name == "paper" else h
        out.append((f"{name}: run", base, step))
        for label, c in SWEEP.items():
            if tuple(base.controller.c) != c:
                out.append(
                    (f"{name}: {label}, c = {tuple(int(v) for v in c)}", base.replace({"controller.c": list(c)}), step)
                )
    out.append(("designed, actuator reversed", fa.designed_settings().replace({"arm.input_gain_sign": -1.0}), h))
    out.append(("robust, actuator reversed", fa.preset("robust").replace({"arm.input_gain_sign": -1.0}), h))
    out.append(("issue 9's bounded loop (Table 1 arm, poles -2, 5 s)", fa.load_settings(BOUNDED), h))
    return out


def _cell(r) -> str:
    return "ok" if r.success else f"{r.status} at {r.t_stop:.4g} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--h",
        type=float,
        default=1e-4,
        help="the coarser RK4 step [s] (default 1e-4; the paper preset's runs use 1e-9)",
    )
    ap.add_argument("--out", default=str(Path(__file__).with_name("status_check.md")))
    args = ap.parse_args()
    head = [
        "run",
        "default (cvodes)",
        "RK4 at h",
        "RK4 at h/2",
        "h [s]",
        "max abs dy, default vs h/2 [rad]",
        "same outcome",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, s, h in runs(args.h):
        m = fa.build_model(s)
        ref = fa.simulate(s, model=m)
        # a run that left its limits is checked up to twice its exit time
        horizon = s.simulation.t_final if ref.success else min(s.simulation.t_final, 2 * ref.t_stop + 20 * h)
        fixed = s.replace(
            {
                "simulation.integrator": "rk",
                "simulation.max_steps": 1e9,
                "simulation.t_final": horizon,
                "simulation.dt_out": min(s.simulation.dt_out, horizon),
            }
        )
        rk = [fa.simulate(fixed.replace({"simulation.fixed_step": step}), model=m) for step in (h, h / 2)]
        n = min(ref.n_grid, rk[1].n_grid)
        dy = float(np.max(np.abs(ref.X[:n, 0] - rk[1].X[:n, 0]))) if n > 1 else float("nan")
        same = all(r.status == ref.status for r in rk)
        lines.append(
            "| "
            + " | ".join(
                [
                    label,
                    _cell(ref),
                    _cell(rk[0]),
                    _cell(rk[1]),
                    f"{h:g}",
                    "-" if np.isnan(dy) else f"{dy:.2g}",
                    "yes" if same else "NO",
                ]
            )
            + " |"
        )
        print(lines[-1], flush=True)
    Path(args.out).write_text(
        "# Status check: the default integrator against converged fixed-step RK4\n\n"
        "Written by `python scripts/confirm_status.py`.\n\n" + "\n".join(lines) + "\n"
    )


if __name__ == "__main__":
    main()
