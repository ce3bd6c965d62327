"""Design study: from the paper's settings to the designed preset, one choice at a time.

Runs each step with CasADi's cvodes over 20 s and prints (and writes to
scripts/design_study.md) RMS and max |y - y_r| over [5, 20] s against the paper's
y_r = sin t - 1, the divergence time, max |v|, max |u*| (the input with which the arm
follows that step's reference exactly, flatness.py: what any close tracker must deliver)
and max |zeta|. Usage:

    python scripts/design_study.py [--out scripts/design_study.md]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.closed_loop import SLICES
from flexarm_sym.design import unit_chain_input_gain
from flexarm_sym.summary import reference_voltage

B = unit_chain_input_gain(fa.paper_settings().arm)
UNLIMITED = {"controller.v_max": math.inf, "controller.limit_compensation": False}
SIGN_ROBUST = {"controller.c": [1.5] * 5, "observer.poles": [-7.0] * 5, "controller.nussbaum_gain": 3.0,
               "controller.v_max": math.inf}
STEPS = [
    ("paper", "paper", {}),
    ("consistent (L = 0.08 H, poles -5, gamma = 1e-12)", "consistent", {}),
    ("Table 1 arm, Hurwitz poles -10, gamma = 1e-6", "paper", {"observer.poles": [-10.0] * 5,
                                                             "controller.nussbaum_gain": 1e-6}),
    ("+ unit-chain scaling, b in observer and control", "paper", {
        "observer.poles": [-10.0] * 5, "controller.nussbaum_gain": 1e-6, "observer.scaling": "unit_chain",
        "observer.input_gain": B, "controller.nominal_b": B}),
    ("+ c = 3, omega_n = 60, xh(0) = x(0)", "designed", UNLIMITED | {"reference.transition_rate": 0.0}),
    ("+ consistent_init = rate", "designed", UNLIMITED | {"reference.transition_rate": 0.0,
                                                          "controller.consistent_init": "rate"}),
    ("+ reference transition lambda = 3", "designed", UNLIMITED),
    ("+ v_max = 10 kV with limit compensation (designed preset)", "designed", {}),
    ("designed, v_max = 7 kV", "designed", {"controller.v_max": 7000.0}),
    ("designed, v_max = 10 kV without limit compensation", "designed", {"controller.limit_compensation": False}),
    ("designed, lambda = 1.5 (u* 2.7 kV), v_max = 5 kV", "designed", {"reference.transition_rate": 1.5,
                                                                     "controller.v_max": 5000.0}),
    ("designed, lambda = 1 (joins the sine too late)", "designed", UNLIMITED | {"reference.transition_rate": 1.0}),
    ("designed, unlimited, omega_n = 100", "designed", UNLIMITED | {"controller.omega_n": 100.0}),
    ("designed, unlimited, omega_n = 40", "designed", UNLIMITED | {"controller.omega_n": 40.0}),
    ("designed, actuator reversed", "designed", {"arm.input_gain_sign": -1.0}),
    ("sign-robust variant (c = 1.5, poles -7, gamma = 3, unlimited)", "designed", SIGN_ROBUST),
    ("sign-robust variant, actuator reversed", "designed", SIGN_ROBUST | {"arm.input_gain_sign": -1.0}),
    ("sign-robust, reversed, observer direction nominal (eq. 21)", "designed", SIGN_ROBUST | {
        "arm.input_gain_sign": -1.0, "observer.input_direction": "nominal"}),
    ("sign-robust, reversed, v_max = 10 kV", "designed", SIGN_ROBUST | {
        "arm.input_gain_sign": -1.0, "controller.v_max": 1e4}),
]


def row(label, name, overrides):
    s = fa.preset(name).replace(overrides)
    r = fa.simulate(s)
    e = r.signals["y"] - (np.sin(r.t) - 1) if len(r.t) else np.zeros(0)
    late = r.t >= 5
    fmt = lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"  # noqa: E731
    return [label, r.status, fmt(r.t_diverged), fmt(float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else None),
            fmt(float(np.abs(e[late]).max()) if late.any() else None),
            fmt(float(np.abs(r.signals["v"]).max()) if len(r.t) else None),
            fmt(float(np.abs(r.signals["v"][r.t > 0.1]).max()) if (r.t > 0.1).any() else None),
            fmt(float(np.abs(reference_voltage(s, r.t)).max()) if len(r.t) else None),
            fmt(float(np.abs(r.X[:, SLICES["zeta"].start]).max()) if len(r.t) else None), f"{r.wall_s:.1f}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".md")))
    args = ap.parse_args()
    head = ["step", "status", "diverged at [s]", "RMS e [5,20] s [rad]", "max abs e [5,20] s [rad]",
            "max abs v [V]", "max abs v after 0.1 s [V]", "max abs u* [V]", "max abs zeta", "wall [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, name, ov in STEPS:
        lines.append("| " + " | ".join(row(label, name, ov)) + " |")
        print(lines[-1], flush=True)
    Path(args.out).write_text("# Design study (cvodes, 20 s; e against y_r = sin t - 1)\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
