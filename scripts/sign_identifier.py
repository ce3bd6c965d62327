"""The robust preset and the start-up sign identifier (issue 13): the study behind its values.

Every run: y_r = sin t - 1 (joined at 5 s), cvodes, 20 s, targets RMS e <= 0.02 rad and
max |e| <= 0.05 rad over [5, 20] s, with the actuator as designed (+1) and reversed (-1).

1. **The robust preset**: status, RMS and max e, the start-up peak max |v| beside the least
   start voltage (certified lower bound and the piecewise-constant optimum, the join at 5 s),
   when the identifier is confident, the direction it holds, zeta, and the armature current's
   largest |x5| before the decision.
2. **Margins**: the identifier's scale against its evidence time, each with both signs.
3. **What it needs**: the controller's nominal model off the true arm (one parameter at a
   time, nominal.* pinned at Table 1's values), and sensor noise; beside each, the designed
   preset (no identifier, actuator as designed) under the same change.

Writes ``scripts/sign_identifier.md`` and the figure ``docs/figures/robust_start.png``.

    python scripts/sign_identifier.py [--out scripts/sign_identifier.md]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import flexarm_sym as fa  # noqa: E402
from flexarm_sym.analysis import planning  # noqa: E402

RMS_TARGET, MAX_TARGET = 0.02, 0.05
SIGNS = (1.0, -1.0)
SCALES = (3e-5, 5e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3)
EVIDENCE_TIMES = (3e-4, 1e-3, 3e-3)
MISMATCH = ("K", "L", "J2", "Kt", "J1")
MISMATCH_SIZES = (0.05, -0.05, 0.1, -0.1)
NOISE = (1e-7, 1e-6, 1e-5)
BIAS = (1e-5, 1e-4, 3e-4)


def run(overrides: dict, sign: float):
    """The robust preset with ``overrides`` and the actuator's sign."""
    return fa.simulate(fa.preset("robust").replace(overrides | {"arm.input_gain_sign": sign}))


def verdict(r) -> dict:
    """Late RMS and max of e, whether the targets are met, the peak |v|, the decision time, the
    direction held and |x5| before the decision."""
    n = r.n_grid
    t, sig = r.t[:n], {k: v[:n] for k, v in r.signals.items()}
    late = t >= 5
    e = sig["y"] - (np.sin(t) - 1)
    rms = float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else math.nan
    mx = float(np.abs(e[late]).max()) if late.any() else math.nan
    confident = np.flatnonzero(sig["confidence"] >= 1)
    t_decided = float(t[confident[0]]) if confident.size else math.nan
    before = t <= (t_decided if confident.size else t[-1])
    return {
        "status": r.status,
        "rms": rms,
        "max": mx,
        "tracks": r.status == "ok" and rms <= RMS_TARGET and mx <= MAX_TARGET,
        "peak_v": float(np.abs(sig["v"]).max()),
        "t_decided": t_decided,
        "direction": float(sig["direction"][-1]),
        "x5_before": float(np.abs(r.X[:n, 4][before]).max()),
    }


def fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3g}"


def preset_section(lines: list[str]) -> dict:
    s = fa.preset("robust")
    low = planning.peak_input_lower_bound(s, 5.0)["peak_v_lower_bound"]
    pc = planning.peak_voltage_lower_bound(s, planning.minimum_peak_voltage(s, 5.0)["peak_voltage"])
    lines += [
        "## The robust preset",
        "",
        "| actuator | status | RMS e [rad] | max e [rad] | targets | decided at [s] | direction held | "
        "max abs(x5) before [A] | start-up peak max abs(v) [V] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    runs = {}
    for sign in SIGNS:
        r = run({}, sign)
        v = verdict(r)
        runs[sign] = r
        lines.append(
            f"| {'as designed' if sign > 0 else 'reversed'} | {v['status']} | {fmt(v['rms'])} | {fmt(v['max'])} | "
            f"{'met' if v['tracks'] else 'missed'} | {fmt(v['t_decided'])} | {v['direction']:+.0f} | "
            f"{fmt(v['x5_before'])} | {v['peak_v']:.0f} |"
        )
    peak = max(float(np.abs(r.signals["v"][: r.n_grid]).max()) for r in runs.values())
    lines += [
        "",
        f"The least start voltage for the join at 5 s: max abs(v) of at least {low:.0f} V for every input "
        f"(certified lower bound, `flexarm start-voltage`), {pc:.0f} V over piecewise-constant inputs. "
        f"The preset's start-up peak is {peak:.0f} V, {peak / low:.2f}x the lower bound: "
        "it is the designed preset's limit, which the designed loop needs "
        "(it loses the arm at 2 kV; the design study).",
        "",
    ]
    return runs


def margins_section(lines: list[str]) -> None:
    lines += [
        "## Margins: the identifier's scale against its evidence time",
        "",
        "Each cell: the outcome with the actuator as designed / reversed (T = both targets met, f = missed), "
        "and when the identifier was confident (reversed run). The preset is scale 3e-4 rad, evidence 1e-3 s.",
        "",
        "| evidence [s] | " + " | ".join(f"scale {s:g} rad" for s in SCALES) + " |",
        "|---|" + "---|" * len(SCALES),
    ]
    tracked = [0, 0]
    for evidence in EVIDENCE_TIMES:
        cells = []
        for scale in SCALES:
            vs = [
                verdict(
                    run(
                        {"controller.identification_scale": scale, "controller.identification_evidence": evidence}, sign
                    )
                )
                for sign in SIGNS
            ]
            words = " / ".join("T" if v["tracks"] else "f" for v in vs)
            tracked = [k + v["tracks"] for k, v in zip(tracked, vs)]
            cells.append(f"{words} ({fmt(vs[1]['t_decided'])} s)")
        lines.append(f"| {evidence:g} | " + " | ".join(cells) + " |")
    n = len(EVIDENCE_TIMES) * len(SCALES)
    lines += ["", f"Of these {n} settings {tracked[0]} track as designed and {tracked[1]} reversed.", ""]


def needs_section(lines: list[str]) -> None:
    base = fa.preset("robust").with_nominal_pinned()
    designed = fa.preset("designed").with_nominal_pinned()
    lines += [
        "## What it needs",
        "",
        "The controller's nominal model off the arm (nominal.* pinned at Table 1's values, one arm parameter "
        "changed), sensor noise and bias, and a wrong initial belief:",
        "",
        "| change | robust, as designed | robust, reversed | designed preset, as designed |",
        "|---|---|---|---|",
    ]
    cases = []
    for key in MISMATCH:
        for rel in MISMATCH_SIZES:
            cases.append((f"arm.{key} {rel:+.0%}", {f"arm.{key}": getattr(base.arm, key) * (1 + rel)}))
    missed = {"robust": 0, "designed": 0}
    n_parameter_cases = len(cases)
    cases += [(f"sensor noise {sd:g} rad", {"sensor.noise_std": sd}) for sd in NOISE]
    cases += [(f"sensor bias {b:g} rad", {"sensor.y_bias": b}) for b in BIAS]
    belief = list(base.initial.xhat)
    belief[1] = 0.0
    cases.append((f"belief initial.xhat q1' = 0 (arm: {base.initial.x[1]:g} rad/s)", {"initial.xhat": belief}))
    for index, (label, over) in enumerate(cases):
        cells = []
        for sign in SIGNS:
            v = verdict(fa.simulate(base.replace(over | {"arm.input_gain_sign": sign})))
            cells.append(
                f"{'tracks' if v['tracks'] else 'fails'} (RMS {fmt(v['rms'])}, direction {v['direction']:+.0f})"
            )
            missed["robust"] += index < n_parameter_cases and not v["tracks"]
        v = verdict(fa.simulate(designed.replace(over)))
        missed["designed"] += index < n_parameter_cases and not v["tracks"]
        cells.append(f"{'tracks' if v['tracks'] else 'fails'} (RMS {fmt(v['rms'])})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Of the {n_parameter_cases} parameter changes the robust preset misses the targets in "
        f"{missed['robust']} of {2 * n_parameter_cases} runs (both signs), the designed preset in "
        f"{missed['designed']} of {n_parameter_cases} (its actuator as designed); the noise the designed "
        "loop tolerates, the robust preset tolerates too. The identifier assumes a nominal model, a "
        "true y(0) and a true belief: with an arm 10 % off in one parameter the wrong-signed start can "
        "leave too far out for the loop, and the direction can dip on the way to the right sign; a "
        "sensor bias or a wrong initial.xhat gives the predictors a spring torque or a motion the arm "
        "does not have, which can make the wrong one win.",
        "",
    ]


def figure(runs: dict, path: Path) -> None:
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex="col")
    for col, t_end in enumerate((1.0, 20.0)):
        for sign, r in runs.items():
            n = r.n_grid
            t = r.t[:n]
            keep = t <= t_end
            label = "as designed" if sign > 0 else "reversed"
            sig = {k: v[:n][keep] for k, v in r.signals.items()}
            axes[0, col].plot(t[keep], sig["y"], label=f"y, actuator {label}")
            axes[1, col].plot(t[keep], sig["v"], label=label)
            axes[2, col].plot(t[keep], sig["direction"], label=f"direction, {label}")
            axes[2, col].plot(t[keep], sig["confidence"], "--", label=f"confidence, {label}")
        first = next(iter(runs.values()))
        n = first.n_grid
        keep = first.t[:n] <= t_end
        axes[0, col].plot(first.t[:n][keep], first.signals["y_r"][:n][keep], "k:", label="y_r")
        axes[0, col].set_ylabel("angle [rad]")
        axes[1, col].set_ylabel("v [V]")
        axes[2, col].set_ylabel("identifier")
        axes[2, col].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    axes[2, 0].legend(fontsize=7)
    fig.suptitle("robust preset: the sign identifier decides, then the designed loop tracks")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="scripts/sign_identifier.md")
    ap.add_argument("--figure", default="docs/figures/robust_start.png")
    args = ap.parse_args()
    lines = [
        "# The robust preset: the start-up sign identifier",
        "",
        "Written by `python scripts/sign_identifier.py` (robust preset: the designed preset with "
        "controller.direction = 'identified', identification_scale 3e-4 rad, identification_evidence 1e-3 s, "
        "v_max 3 kV; cvodes, 20 s; targets over [5, 20] s: RMS e <= 0.02 rad, max <= 0.05 rad).",
        "",
    ]
    runs = preset_section(lines)
    margins_section(lines)
    needs_section(lines)
    Path(args.out).write_text("\n".join(lines))
    figure(runs, Path(args.figure))
    print(f"wrote {args.out} and {args.figure}")


if __name__ == "__main__":
    main()
