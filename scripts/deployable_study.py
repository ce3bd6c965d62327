"""The deployable design study: each preset against the bench it will meet.

Writes ``scripts/deployable_study.md`` (the table the README and docs/deployable.md quote)
and ``scripts/deployable_study.json`` (every number of it). The bench: the controller
sampled at 1 ms (zero-order hold), a 16-bit encoder (2 pi / 65536 rad per count), 1e-4 rad
of white noise and a 1e-4 rad offset on y, |v| <= 3 kV; targets over [5, 20] s on the true
error x1 - y_r: RMS <= 0.02 rad, max <= 0.05 rad. Each preset keeps its own design and
gets this sensor (the deployable preset has it already).

Rows: the nominal arm; the arm moving at 0.05 rad/s that the controller does not know of;
the steady effort (max |v| and total variation against u*); the start-up peak against the
least start voltage (``flexarm start-voltage``'s certified lower bound); the largest sensor
noise at which three seeds track; the noise gain of the loop linearised along the run; a
1024-line quadrature encoder (4096 counts per turn); the reversed actuator (alone, with the
start-up identifier, and with the nominal model fitted to a probe first); and the Monte
Carlo at +-20 % with the sensor (the model pinned, and identified by the probe), read from
the committed studies under ``scripts/montecarlo/``
and the tune studies under ``scripts/tune/`` (run by the commands this file prints).

Usage: ``python scripts/deployable_study.py`` (about a minute on two idle cores).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import flexarm_sym as fa
from flexarm_sym.analysis import planning
from flexarm_sym.analysis.monodromy import monodromy
from flexarm_sym.analysis.noise_gain import noise_gain
from flexarm_sym.errors import SettingsError
from flexarm_sym.model.model import build_model
from flexarm_sym.settings import DEPLOYABLE_PROVENANCE
from flexarm_sym.simulation.identification import identified_nominal
from flexarm_sym.simulation.summary import SETTLE_S, reference_voltage, startup_peak_v, steady_effort

ROOT = Path(__file__).resolve().parent
PRESETS = ("designed", "robust", "deployable")
BENCH = {
    "controller.sample_period": 1e-3,
    "sensor.resolution": 2 * math.pi / 65536,
    "sensor.noise_std": 1e-4,
    "sensor.y_bias": 1e-4,
}
NOISE_LEVELS = (1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3)
NOISE_SEEDS = (0, 1, 2)
LAB_ENCODER = 2 * math.pi / 4096  # a 1024-line quadrature encoder
LAB_TARGET = 0.05  # rad: the stretch row's RMS target
MONTECARLO = {
    "deployable": ROOT / "montecarlo" / "deployable_spread0.2",
    "deployable with the start-up identifier, half the actuators reversed": ROOT
    / "montecarlo"
    / "deployable_spread0.2_flip0.5",
    "deployable, its nominal model identified by the probe first": ROOT
    / "montecarlo"
    / "deployable_spread0.2_identified",
    "deployable, identified by the probe in either direction, half the actuators reversed": ROOT
    / "montecarlo"
    / "deployable_spread0.2_flip0.5_identified",
}
# the start-up identifier as the flatness law uses it on this bench (decided in 0.44 s)
IDENTIFIER = {
    "controller.direction": "identified",
    "controller.identification_scale": 1e-4,
    "controller.identification_evidence": 1e-3,
}
TUNES = {
    "paper's structure (backstepping, fuzzy.prior none)": ROOT / "tune" / "backstepping",
    "deployable (structure searched)": ROOT / "tune" / "deployable",
}


def on_bench(name: str, extra: dict | None = None) -> fa.Settings:
    """The preset with the bench's sensor and sampling (and ``extra`` changes)."""
    return fa.preset(name).replace(BENCH | (extra or {}))


def errors(r) -> dict:
    """Status, RMS and max of x1 - y_r over [5 s, t_final], and whether the targets are met."""
    n = r.n_grid
    late = r.t[:n] >= SETTLE_S
    if r.status != "ok" or not late.any():
        return {"status": r.status, "rms": None, "max": None, "tracks": False}
    e = r.signals["y"][:n][late] - r.signals["y_r"][:n][late]
    rms, mx = float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e)))
    return {"status": r.status, "rms": rms, "max": mx, "tracks": rms <= 0.02 and mx <= 0.05}


def fmt(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def verdict(e: dict, target: float = 0.02) -> str:
    if e["rms"] is None:
        return f"lost ({e['status']})"
    ok = e["rms"] <= target and (target != 0.02 or e["max"] <= 0.05)
    return f"{'met' if ok else 'missed'}: RMS {fmt(e['rms'])}, max {fmt(e['max'])} rad"


def study_preset(name: str, low: float) -> dict:
    """Every row for one preset."""
    s = on_bench(name)
    model = build_model(s)
    r = fa.simulate(s, model=model)
    n = r.n_grid
    late = r.t[:n] >= SETTLE_S
    out: dict = {"nominal": errors(r)}
    x = list(s.initial.x)
    out["moving"] = errors(fa.simulate(s.replace({"initial.x": [x[0], x[1] + 0.05, *x[2:]]})))
    if r.status == "ok":
        out["effort"] = steady_effort(r.signals["v"][:n][late], reference_voltage(s, r.t[:n][late]))
        out["startup_peak_v"] = startup_peak_v(r.t[:n], r.signals["v"][:n])
    # the noise gain is the design's along its own run with an exact sensor (a run that sits on
    # the voltage limit has gain 0 through the clip, which says nothing of the design)
    exact = fa.preset(name).replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0})
    exact_model = build_model(exact)
    run = fa.simulate(exact, model=exact_model)
    out["noise_gain"] = noise_gain(exact_model, run.t[: run.n_grid], run.X[: run.n_grid]).to_dict()
    try:  # on the bench's sampling, exact sensor: the periodic response's multipliers
        out["monodromy"] = monodromy(s)
    except SettingsError as exc:
        out["monodromy"] = {"error": str(exc)}
    out["least_start_voltage"] = low
    tolerated = 0.0
    for level in NOISE_LEVELS:
        runs = [
            errors(fa.simulate(s.replace({"sensor.noise_std": level, "sensor.noise_seed": k}))) for k in NOISE_SEEDS
        ]
        if not all(e["tracks"] for e in runs):
            break
        tolerated = level
    out["largest_noise_tracked"] = tolerated
    out["lab_encoder"] = errors(fa.simulate(s.replace({"sensor.resolution": LAB_ENCODER})))
    out["reversed"] = errors(fa.simulate(s.replace({"arm.input_gain_sign": -1.0})))
    out["reversed_identified"] = errors(fa.simulate(s.replace(IDENTIFIER | {"arm.input_gain_sign": -1.0})))
    # the datasheet's model, the actuator reversed; the probe (either direction) hands over the fit
    reversed_arm = s.with_nominal_pinned().replace({"arm.input_gain_sign": -1.0, "probe.signs": "both"})
    out["reversed_probe"] = errors(fa.simulate(identified_nominal(reversed_arm)))
    return out


def read_json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def mc_effort(sm: dict) -> str:
    """What the tracking arms of a Monte Carlo cost (its summary's effort_of_tracking_arms), or ''."""
    eff = sm.get("effort_of_tracking_arms") or {}
    m, tv, peak = (eff.get(k) or {} for k in ("steady_max_ratio", "steady_total_variation_ratio", "startup_peak_v"))
    if not m.get("n"):
        return ""
    return (
        f"; over those (median, 95th percentile): max abs(v) at t >= 5 s {m['p50']:.2f}x, {m['p95']:.2f}x the "
        f"arm's own max abs(u*), its total variation {tv['p50']:.1f}x, {tv['p95']:.1f}x u*'s; start-up peak "
        f"{peak['p50']:.0f} V, {peak['p95']:.0f} V"
    )


def table(results: dict, mc: dict, tunes: dict) -> list[str]:
    head = "| row | " + " | ".join(f"`{p}`" for p in PRESETS) + " |"
    lines = [head, "|---|" + "---|" * len(PRESETS)]

    def row(label: str, cell) -> None:
        lines.append(f"| {label} | " + " | ".join(cell(results[p]) for p in PRESETS) + " |")

    row("nominal arm, this sensor", lambda r: verdict(r["nominal"]))
    row("arm moving at 0.05 rad/s unknown to the controller", lambda r: verdict(r["moving"]))

    def effort(r) -> str:
        e = r.get("effort")
        if e is None:
            return "-"
        ok = e["max_ratio"] is not None and e["max_ratio"] <= 2
        return (
            f"{'met' if ok else 'missed'}: {e['max_abs_v']:.0f} V = {e['max_ratio']:.2f}x max abs(u*) "
            f"({e['max_abs_u_reference']:.0f} V); total variation {e['total_variation_ratio']:.1f}x u*'s"
        )

    row("steady max abs(v) <= 2 max abs(u*), t >= 5 s", effort)
    row(
        "start-up peak max abs(v), t < 5 s",
        lambda r: (
            "-"
            if "startup_peak_v" not in r
            else f"{r['startup_peak_v']:.0f} V = {r['startup_peak_v'] / r['least_start_voltage']:.2f}x the least "
            f"start voltage ({r['least_start_voltage']:.0f} V)"
        ),
    )
    row(
        "largest noise at which 3 of 3 seeds track",
        lambda r: (
            "below 1e-6 rad"
            if r["largest_noise_tracked"] == 0
            else f"{r['largest_noise_tracked']:g} rad"
            + (" (the largest tried)" if r["largest_noise_tracked"] == NOISE_LEVELS[-1] else "")
        ),
    )
    row(
        "noise gain y to v, the loop linearised along its run with an exact sensor (peak)",
        lambda r: (
            "-"
            if "noise_gain" not in r
            else f"{r['noise_gain']['max_peak_gain_V_per_rad']:.2g} V/rad at "
            f"{r['noise_gain']['peak_frequency_rad_s'][0]:.3g} rad/s"
        ),
    )
    row(
        "local certificate: spectral radius of the sampled loop over one reference period from t = 15 s, "
        "exact sensor (< 1: locally stable)",
        lambda r: (
            "no periodic response (the run is lost)"
            if "error" in r["monodromy"]
            else f"{r['monodromy']['spectral_radius']:.4g} ({r['monodromy']['rate_per_s']:.3g} /s)"
        ),
    )
    row("1024-line quadrature encoder (1.5e-3 rad), RMS <= 0.05 rad", lambda r: verdict(r["lab_encoder"], LAB_TARGET))
    row("actuator reversed", lambda r: verdict(r["reversed"]))
    row(
        "actuator reversed, start-up identifier on (scale 1e-4 rad, evidence 1e-3 s)",
        lambda r: verdict(r["reversed_identified"]),
    )
    row(
        "actuator reversed, the nominal model fitted to the probe first (`flexarm identify`, probe.signs = both)",
        lambda r: verdict(r["reversed_probe"]),
    )
    lines.append("")
    for label, sm in mc.items():
        if sm is None:
            lines.append(f"- Monte Carlo, {label}: not run (see the commands below).")
            continue
        lo, hi = sm["success_rate_wilson_95"]
        lines.append(
            f"- Monte Carlo, {label}, +-{sm['spread'] * 100:.0f} % with this sensor: {sm['tracks']} of "
            f"{sm['n']} arms track ({100 * sm['success_rate']:.1f} %, 95 % Wilson {100 * lo:.1f}-{100 * hi:.1f} %)"
            + mc_effort(sm)
            + "."
        )
    for label, sm in tunes.items():
        if sm is None:
            lines.append(f"- Tune, {label}: not run (see the commands below).")
            continue
        tracked = [k for k, v in sm["best_scenarios"].items() if v and v.get("verdict") == "track"]
        lines.append(
            f"- Tune, {label}: best objective {sm['best_objective']:.3g} after {sm['n_trials']} trials "
            f"(starting settings {sm['baseline_objective']:.3g}); its best tracks in {len(tracked)} of "
            f"{len(sm['best_scenarios'])} scenarios ({', '.join(tracked) or 'none'})."
        )
    return lines


COMMANDS = [
    "flexarm montecarlo --set preset=deployable --n 200 --spread 0.2 --workers 2 "
    "--out scripts/montecarlo/deployable_spread0.2",
    "flexarm montecarlo --set preset=deployable --set controller.direction=identified "
    "--set controller.identification_scale=1e-4 --set controller.identification_evidence=1e-3 "
    "--set montecarlo.sign_flip_share=0.5 --n 100 --spread 0.2 --workers 1 "
    "--out scripts/montecarlo/deployable_spread0.2_flip0.5",
    "flexarm montecarlo --set preset=deployable --set montecarlo.nominal=identified --n 200 --spread 0.2 "
    "--workers 2 --out scripts/montecarlo/deployable_spread0.2_identified",
    "flexarm montecarlo --set preset=deployable --set montecarlo.nominal=identified --set probe.signs=both "
    "--set montecarlo.sign_flip_share=0.5 --n 200 --spread 0.2 --workers 2 "
    "--out scripts/montecarlo/deployable_spread0.2_flip0.5_identified",
    DEPLOYABLE_PROVENANCE["command"],
    "flexarm tune --set preset=designed --set controller.sample_period=1e-3 "
    "--set sensor.resolution=9.587379924285257e-05 --set sensor.noise_std=1e-4 --set sensor.y_bias=1e-4 "
    "--keep law --keep prior --trials 48 --seed 1 --workers 2 --out scripts/tune/backstepping",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "deployable_study.md"))
    args = ap.parse_args()
    low = planning.peak_input_lower_bound(fa.preset("designed"), 5.0)["peak_v_lower_bound"]
    results = {name: study_preset(name, low) for name in PRESETS}
    mc = {label: read_json(path / "summary.json") for label, path in MONTECARLO.items()}
    tunes = {label: read_json(path / "summary.json") for label, path in TUNES.items()}
    lines = [
        "# The deployable design study",
        "",
        "Written by `python scripts/deployable_study.py`. The bench: the controller sampled at 1 ms (zero-order "
        "hold), a 16-bit encoder (2 pi / 65536 = 9.6e-5 rad per count), 1e-4 rad of white noise and a 1e-4 rad "
        "offset on y, abs(v) <= 3 kV; 20 s of y_r = sin t - 1 (joined at 5 s); targets on the true error x1 - y_r "
        "over [5, 20] s: RMS <= 0.02 rad, max <= 0.05 rad. Each preset keeps its design and gets this sensor.",
        "",
        *table(results, mc, tunes),
        "",
        "The Monte Carlo and tune rows come from the committed studies, run by:",
        "",
        *[f"    {c}" for c in COMMANDS],
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    Path(args.out).with_suffix(".json").write_text(
        json.dumps({"bench": BENCH, "presets": results, "montecarlo": mc, "tune": tunes}, indent=1, default=str) + "\n"
    )
    print(f"wrote {args.out} and {Path(args.out).with_suffix('.json')}")


if __name__ == "__main__":
    main()
