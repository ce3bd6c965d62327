"""Does each run end the way the default integrator says? A converged fixed-step check.

For every run of ``flexarm reproduce`` (each preset and its Figure 11-12 gain sets) and a
few more (the designed preset with the actuator reversed, issue 9's bounded loop), this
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
from flexarm_sym.figures import SWEEP

BOUNDED = {"observer.k": [10.0, 40.0, 80.0, 80.0, 32.0], "controller.c": [1.0] * 5, "controller.sigma": [20.0] * 3,
           "controller.omega_n": 30.0, "controller.varsigma": 0.9, "controller.nussbaum_gain": 1e-3,
           "reference.offset": 0.0, "initial.x": [0.03, 0.01, 0.0, 0.0, 0.0], "simulation.t_final": 5.0}


def runs() -> list[tuple[str, fa.Settings]]:
    out = []
    for name in fa.settings.PRESETS:
        base = fa.preset(name)
        out.append((f"{name}: run", base))
        for label, c in SWEEP.items():
            if tuple(base.controller.c) != c:
                out.append((f"{name}: {label}, c = {tuple(int(v) for v in c)}", base.replace({"controller.c": list(c)})))
    out.append(("designed, actuator reversed", fa.designed_settings().replace({"arm.input_gain_sign": -1.0})))
    out.append(("issue 9's bounded loop (Table 1 arm, poles -2, 5 s)", fa.paper_settings().replace(BOUNDED)))
    return out


def _cell(r) -> str:
    return "ok" if r.success else f"{r.status} at {r.t_stop:.4g} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=1e-4, help="the coarser RK4 step [s] (default 1e-4)")
    ap.add_argument("--out", default=str(Path(__file__).with_name("status_check.md")))
    args = ap.parse_args()
    head = ["run", "default (cvodes)", f"RK4 h = {args.h:g} s", f"RK4 h = {args.h / 2:g} s",
            f"max abs dy, default vs h/2 [rad]", "confirmed"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, s in runs():
        m = fa.build_model(s)
        ref = fa.simulate(s, model=m)
        rk = [fa.simulate(s.replace({"simulation.integrator": "rk", "simulation.fixed_step": h,
                                     "simulation.max_steps": 1e8}), model=m) for h in (args.h, args.h / 2)]
        n = min(ref.n_grid, rk[1].n_grid)
        dy = float(np.max(np.abs(ref.X[:n, 0] - rk[1].X[:n, 0]))) if n else float("nan")
        same_reason = all(r.status == ref.status for r in rk)
        if ref.status == "diverged":
            limit = ref.message.split("passed ")[-1].split(" = ")[0] if "passed" in ref.message else ref.message
            same_reason &= all(limit in r.message for r in rk)
        lines.append("| " + " | ".join([label, _cell(ref), _cell(rk[0]), _cell(rk[1]), f"{dy:.2g}",
                                        "yes" if same_reason else "NO"]) + " |")
        print(lines[-1], flush=True)
    Path(args.out).write_text("# Status check: the default integrator against converged fixed-step RK4\n\n"
                              "Written by `python scripts/confirm_status.py`.\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
