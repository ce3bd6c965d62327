"""Design study: from the paper's settings to the designed preset, one choice at a time.

Runs each step with the default integrator (cvodes) over 20 s and prints (and writes to
scripts/design_study.md) RMS and max |y - y_r| over [5, 20] s against the paper's
y_r = sin t - 1, the divergence time, max |v|, max |u*| (the input with which the arm
follows that step's reference exactly, flatness.py: what any close tracker must deliver)
and max |zeta|; then, for a few join times, the peak |u| with which the arm can join y_r
at all (planning.py): a certified lower bound for every input, and the least peak over
piecewise-constant inputs (an estimate from above). Usage:

    python scripts/design_study.py [--out scripts/design_study.md]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.analysis.planning import minimum_peak_voltage, peak_input_lower_bound
from flexarm_sym.design import unit_chain_input_gain
from flexarm_sym.model.closed_loop import SLICES
from flexarm_sym.simulation.summary import reference_voltage

B = unit_chain_input_gain(fa.paper_settings().arm)
UNLIMITED = {"controller.v_max": math.inf, "controller.limit_compensation": False}
# the steps before the planned reference: c = 3, poles -10, no join
EARLY = UNLIMITED | {"reference.join_time": 0.0, "controller.c": [3.0] * 5, "observer.poles": [-10.0] * 5}
EXPONENTIAL = EARLY | {"reference.transition_rate": 3.0}
SIGN_ROBUST = str(Path(__file__).with_name("sign_robust.toml"))  # the shipped variant, not a copy of it
STEPS = [
    ("paper", "paper", {}),
    ("consistent (L = 0.08 H, poles -5, gamma = 1e-12; the preset, cvodes)", "consistent", {}),
    (
        "  same, cvodes with CasADi's qr solver and no fallback",
        "consistent",
        {"simulation.linear_solver": "qr", "simulation.fallback": "none"},
    ),
    ("  same, RK4 at 1.25e-4 s", "consistent", {"simulation.integrator": "rk", "simulation.fixed_step": 1.25e-4}),
    ("  same, RK4 at 6.25e-5 s", "consistent", {"simulation.integrator": "rk", "simulation.fixed_step": 6.25e-5}),
    ("  consistent, c = 40 (Figure 11's e4)", "consistent", {"controller.c": [40.0] * 5}),
    (
        "  same, simulation.voltage_limit lifted",
        "consistent",
        {"controller.c": [40.0] * 5, "simulation.voltage_limit": math.inf},
    ),
    (
        "Table 1 arm, Hurwitz poles -10, gamma = 1e-6",
        "paper",
        {"observer.poles": [-10.0] * 5, "controller.nussbaum_gain": 1e-6},
    ),
    (
        "+ unit-chain scaling, b in observer and control",
        "paper",
        {
            "observer.poles": [-10.0] * 5,
            "controller.nussbaum_gain": 1e-6,
            "observer.scaling": "unit_chain",
            "observer.input_gain": B,
            "controller.nominal_b": B,
        },
    ),
    ("+ c = 3, omega_n = 60, xh(0) = x(0)", "designed", EARLY),
    ("+ consistent_init = rate", "designed", EARLY | {"controller.consistent_init": "rate"}),
    ("+ exponential transition lambda = 3", "designed", EXPONENTIAL),
    (
        "+ v_max = 10 kV with limit compensation",
        "designed",
        EXPONENTIAL | {"controller.v_max": 1e4, "controller.limit_compensation": True},
    ),
    (
        "  same, v_max = 7 kV",
        "designed",
        EXPONENTIAL | {"controller.v_max": 7e3, "controller.limit_compensation": True},
    ),
    ("  same, 10 kV without limit compensation", "designed", EXPONENTIAL | {"controller.v_max": 1e4}),
    ("  lambda = 1 (joins the sine too late)", "designed", EARLY | {"reference.transition_rate": 1.0}),
    (
        "  lambda = 1.5, v_max = 5 kV",
        "designed",
        EARLY | {"reference.transition_rate": 1.5, "controller.v_max": 5e3, "controller.limit_compensation": True},
    ),
    (
        "+ planned join at 5 s instead (unlimited)",
        "designed",
        UNLIMITED | {"controller.c": [3.0] * 5, "observer.poles": [-10.0] * 5},
    ),
    (
        "  same, v_max = 5 kV",
        "designed",
        {"controller.c": [3.0] * 5, "observer.poles": [-10.0] * 5, "controller.v_max": 5e3},
    ),
    ("  same, v_max = 3 kV", "designed", {"controller.c": [3.0] * 5, "observer.poles": [-10.0] * 5}),
    ("+ c = 2, observer poles -20, v_max = 3 kV (designed preset)", "designed", {}),
    ("designed, v_max = 2.5 kV", "designed", {"controller.v_max": 2500.0}),
    ("designed, v_max = 2 kV", "designed", {"controller.v_max": 2000.0}),
    ("designed, unlimited", "designed", UNLIMITED),
    ("designed, omega_n = 50", "designed", {"controller.omega_n": 50.0}),
    ("designed, omega_n = 70", "designed", {"controller.omega_n": 70.0}),
    ("designed, actuator reversed", "designed", {"arm.input_gain_sign": -1.0}),
    (
        "designed, actuator reversed, gamma = 3",
        "designed",
        {"arm.input_gain_sign": -1.0, "controller.nussbaum_gain": 3.0},
    ),
    ("designed, gamma = 3 (zeta crosses the negative lobe)", "designed", {"controller.nussbaum_gain": 3.0}),
    ("sign-robust variant (c = 2.2, poles -10, gamma = 3, unlimited)", SIGN_ROBUST, {}),
    ("sign-robust variant, actuator reversed", SIGN_ROBUST, {"arm.input_gain_sign": -1.0}),
    (
        "sign-robust, reversed, observer direction nominal (eq. 21)",
        SIGN_ROBUST,
        {"arm.input_gain_sign": -1.0, "observer.input_direction": "nominal"},
    ),
    ("sign-robust, reversed, v_max = 30 kV", SIGN_ROBUST, {"arm.input_gain_sign": -1.0, "controller.v_max": 3e4}),
    ("robust preset (sign identifier, v_max = 3 kV)", "robust", {}),
    ("robust preset, actuator reversed", "robust", {"arm.input_gain_sign": -1.0}),
]


def row(label, name, overrides):
    """One table row; ``name`` is a preset or a settings file."""
    s = (fa.load_settings(name) if name.endswith(".toml") else fa.preset(name)).replace(overrides)
    r = fa.simulate(s)
    e = r.signals["y"] - (np.sin(r.t) - 1) if len(r.t) else np.zeros(0)
    late = r.t >= 5
    fmt = lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"  # noqa: E731
    return [
        label,
        r.status,
        fmt(r.t_stop),
        fmt(float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else None),
        fmt(float(np.abs(e[late]).max()) if late.any() else None),
        fmt(float(np.abs(r.signals["v"]).max()) if len(r.t) else None),
        fmt(float(np.abs(r.signals["v"][r.t > 0.1]).max()) if (r.t > 0.1).any() else None),
        fmt(float(np.abs(reference_voltage(s, r.t)).max()) if len(r.t) else None),
        fmt(float(np.abs(r.X[:, SLICES["zeta"].start]).max()) if len(r.t) else None),
        f"{r.wall_s:.1f}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".md")))
    args = ap.parse_args()
    head = [
        "step",
        "status",
        "stopped at [s]",
        "RMS e [5,20] s [rad]",
        "max abs e [5,20] s [rad]",
        "max abs v [V]",
        "max abs v after 0.1 s [V]",
        "max abs u* [V]",
        "max abs zeta",
        "wall [s]",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rows = []
    for label, name, ov in STEPS:
        cells = row(label, name, ov)
        rows.append(dict(zip(head, cells, strict=True)) | {"preset_or_file": name})
        lines.append("| " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    bound = [
        "| join by t [s] | lower bound on max \\|u\\| [V] | least max \\|u\\|, piecewise-constant [V] |",
        "|---|---|---|",
    ]
    for t_join in (3.0, 4.0, 5.0, 8.0, 10.0):
        lb = peak_input_lower_bound(fa.designed_settings(), t_join)["peak_u_lower_bound"]
        bound.append(
            f"| {t_join:g} | {lb:.4g} | {minimum_peak_voltage(fa.designed_settings(), t_join)['peak_voltage']:.4g} |"
        )
        print(bound[-1], flush=True)
    # the table's cells as the page writes them, for the numbers the README quotes (report/numbers.py)
    Path(args.out).with_suffix(".json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    Path(args.out).write_text(
        "# Design study (20 s; e against y_r = sin t - 1)\n\n" + "\n".join(lines) + "\n\n"
        "## Peak \\|u\\| that brings the arm from x(0) onto y_r = sin t - 1 by t (flexarm start-voltage)\n\n"
        + "\n".join(bound)
        + "\n"
    )


if __name__ == "__main__":
    main()
