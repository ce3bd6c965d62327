"""The probe and the fit on an arm the datasheet gets wrong: what `flexarm identify` buys on the bench.

The deployable preset on its bench (1 kHz, 16-bit encoder, 1e-4 rad of noise and offset),
its nominal model the datasheet's (Table 1), driving an arm whose spring is 20 % stiffer
and whose link is 10 % heavier (K = 24 N m/rad, J1 = 55 kg m^2), once with its actuator as
designed and once reversed. For each: the run with the datasheet's model; the probe
(``probe.*``: 20 s of three sines around the flexible mode, read by the bench sensor) and
the fit (``flexarm_sym.simulation.identification``, with ``probe.signs = 'both'`` so the fit
decides the direction); and the run with the fitted model. The same as

    flexarm identify --set preset=deployable --set nominal.K=20 --set nominal.J1=50 \\
        --set arm.K=24 --set arm.J1=55 --set probe.signs=both --out DIR
    flexarm simulate --config DIR/identified.toml

Writes ``scripts/identify_study.json`` and ``.md``. Usage: ``python scripts/identify_study.py``
(about 20 s).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import flexarm_sym as fa
from flexarm_sym.formulas import unit_chain_input_gain
from flexarm_sym.simulation.identification import identify, run_probe
from flexarm_sym.simulation.summary import summarise

HERE = Path(__file__).resolve().parent
DATASHEET = {"nominal.K": 20.0, "nominal.J1": 50.0}
ARM = {"arm.K": 24.0, "arm.J1": 55.0}


def verdict(s: fa.Settings) -> dict:
    """The run's status and its error over [5, 20] s."""
    r = fa.simulate(s)
    out = summarise(r)
    rms, peak = out["rms_error_after_5s"], out["max_abs_error_after_5s"]
    tracks = bool(r.success and rms is not None and rms <= 0.02 and peak <= 0.05)
    return {"status": r.status, "rms": rms, "max": peak, "tracks": tracks}


def case(sign: float) -> dict:
    """One actuator direction: the datasheet's run, the fit, the fitted model's run."""
    s = fa.preset("deployable").replace(DATASHEET | ARM | {"arm.input_gain_sign": sign, "probe.signs": "both"})
    start = time.perf_counter()
    record = run_probe(s)
    fit = identify(s, record)
    wall = time.perf_counter() - start
    gain_keys = ("Kt", "K", "J1", "J2", "N", "L")
    return {
        "sign": sign,
        "datasheet": verdict(s),
        "identified": verdict(fit.settings),
        "fit": fit.to_dict() | {"wall_s": wall},
        "input_gain_true": sign * unit_chain_input_gain(**{k: getattr(s.arm, k) for k in gain_keys}),
        "probe_peak_v": float(abs(record.v).max()),
        "probe_motion_rad": float(record.y.max() - record.y.min()),
    }


def main() -> None:
    cases = {"as designed": case(1.0), "reversed": case(-1.0)}
    (HERE / "identify_study.json").write_text(
        json.dumps({"datasheet": DATASHEET, "arm": ARM, "cases": cases}, indent=1) + "\n"
    )
    lines = [
        "# The probe and the fit on an arm the datasheet gets wrong",
        "",
        "Written by `python scripts/identify_study.py`. The deployable preset on its bench; the datasheet says "
        "K = 20 N m/rad, J1 = 50 kg m^2, the arm has K = 24, J1 = 55. Targets over [5, 20] s: RMS e <= 0.02 rad, "
        "max <= 0.05 rad.",
        "",
        "| actuator | with the datasheet's model | fit: residual (sensor alone), direction, b (true) "
        "| with the fitted model |",
        "|---|---|---|---|",
    ]

    def run(v: dict) -> str:
        if v["rms"] is None:
            return f"lost ({v['status']})"
        return f"{'met' if v['tracks'] else 'missed'}: RMS {v['rms']:.3g}, max {v['max']:.3g} rad"

    for label, c in cases.items():
        f = c["fit"]
        lines.append(
            f"| {label} | {run(c['datasheet'])} | {f['residual_rms_rad']:.3g} rad ({f['sensor_noise_rms_rad']:.3g}), "
            f"{f['input_sign']:+.0f} (the other {f['sign_cost_ratio']:.3g}x the cost), b = {f['input_gain_b']:.4g} "
            f"({c['input_gain_true']:.4g}), {f['wall_s']:.2g} s | {run(c['identified'])} |"
        )
    lines.append("")
    (HERE / "identify_study.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
