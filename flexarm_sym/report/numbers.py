"""The numbers the README and docs quote from committed result files, written in by a script.

A number that a committed result file holds (the bench JSON in ``benchmarks/results/``,
the Monte Carlo studies' ``scripts/montecarlo/<study>/summary.json``, the C's
``generated/cost.json``) is not typed into the Markdown by hand: the Markdown carries it
between two HTML comments, invisible in the rendered page,

    <!--n:mc.spread0.1.rate-->95.5<!--/n-->

and ``python scripts/readme_numbers.py`` rewrites what stands between them from the file
(:func:`values` names every key and its source); ``tests/test_docs.py`` fails when a page
disagrees with its files. ``docs/index.md`` is the README with its links made relative
(:func:`index_page`), written by the same script.

There is no committed result file for the fuzz counts (``make fuzz`` prints them; only a
comment in ``generated/flexarm_controller.h`` records a run), so they are not keyed here.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

#: The bench run the README and docs/speed.md quote.
BENCH_RESULT = "benchmarks/results/20261218-1933-vm-bench.json"
#: The bench run with the Adams method among the contenders (docs/speed.md, "An Adams method"; ``bench_adams.*``),
#: and the one 20 minutes before it, on a busier machine (``bench_adams_first.*``).
BENCH_ADAMS_RESULT = "benchmarks/results/20261218-1656-vm-bench.json"
BENCH_ADAMS_FIRST_RESULT = "benchmarks/results/20261218-1635-vm-bench.json"
#: The bench run after the work outside the RHS was cut (docs/speed.md, "The work outside the RHS"; ``bench_grid.*``).
BENCH_GRID_RESULT = "benchmarks/results/20261218-1731-vm-bench.json"
#: The C fast path's Monte Carlo against the Python path (benchmarks/montecarlo_c.py --save).
MC_C_RESULT = "benchmarks/results/20261218-1934-vm-montecarlo-c.json"
#: The C batch alone on 1 and 2 threads (benchmarks/montecarlo_c.py --threads-only --save).
MC_C_THREADS_RESULT = "benchmarks/results/20261218-1954-vm-montecarlo-c-threads.json"
#: Why DP54 needs the evaluations it does (benchmarks/dp54_diagnosis.py --save).
DIAG_RESULT = "benchmarks/results/20261218-1359-vm-dp54-diagnosis.json"
#: The C fast path's three integrators in instructions (benchmarks/rk_pairs_instructions.py --save).
PAIRS_RESULT = "benchmarks/results/20261218-1643-vm-rk-pairs-instructions.json"
#: The same after the work outside the RHS was cut (docs/speed.md, "The work outside the RHS"; ``pairs_grid.*``).
PAIRS_GRID_RESULT = "benchmarks/results/20261218-1729-vm-rk-pairs-instructions.json"
#: The same on branch ``fast`` (docs/speed.md, "Cutting it further"; ``pairs_fast.*``).
PAIRS_FAST_RESULT = "benchmarks/results/20261218-1911-vm-rk-pairs-instructions.json"
#: The designed Adams run commit by commit on branch ``fast`` (benchmarks/fast_path_instructions.py; ``fast_ab.*``).
FAST_AB_RESULT = "benchmarks/results/20261218-1902-vm-fast-path-ab.json"
#: The Monte Carlo's Adams run and the bench's task alone, in instructions (benchmarks/fast_path_instructions.py
#: --save; ``fpy.*``).
FAST_PATH_Y_RESULT = "benchmarks/results/20261218-1931-vm-fast-path-y.json"
#: The bench run after those commits (``bench_fast.*``).
BENCH_FAST_RESULT = "benchmarks/results/20261218-1921-vm-bench.json"
#: The Adams method and DOP853 over a sweep of tolerances (benchmarks/adams_sweep.py --save).
ADAMS_SWEEP_RESULT = "benchmarks/results/20261218-1640-vm-adams-sweep.json"
#: montecarlo with 1 and 2 workers, Python and C backends (benchmarks/montecarlo_workers.py --json).
WORKERS_RESULT = "benchmarks/results/20261218-1408-vm-montecarlo-workers.json"
#: The same on a quiet machine (the rest of it used at most 0.02 cores).
WORKERS_QUIET_RESULT = "benchmarks/results/20261218-1955-vm-montecarlo-workers.json"
#: The same before simulate's growing chunks (``workers_before.*``).
WORKERS_BEFORE_RESULT = "benchmarks/results/20261218-1432-quiet-montecarlo-workers.json"
#: The Monte Carlo studies, by folder under scripts/montecarlo/.
STUDIES = ("spread0.1", "spread0.2", "spread0.3", "spread0.1_noise1e-4", "spread0.2_noise1e-4", "spread0.3_noise1e-4")
#: The pages that carry numbers (docs/index.md follows the README; docs/settings.md is generated from the code).
PAGES = (
    "README.md",
    "docs/speed.md",
    "docs/montecarlo.md",
    "docs/c_code.md",
    "docs/presets.md",
    "docs/deployable.md",
    "docs/simulation.md",
)

MARKER = re.compile(r"<!--n:([A-Za-z0-9_.\-]+)-->(.*?)<!--/n-->", re.DOTALL)


def root() -> Path:
    """The repository's root (the folder holding README.md).

    Returns
    -------
    Path
        Two levels above this package's ``report/``.
    """
    return Path(__file__).resolve().parents[2]


def _spaced(n: float) -> str:
    """An integer with thin groups, as the docs write them: 160000 -> '160 000'."""
    return f"{int(round(n)):,}".replace(",", " ")


def _short(name: str | None) -> str:
    """A setting's name without its section ('arm.J2' -> 'J2'); '-' for none."""
    return "-" if name is None else name.split(".", 1)[-1]


def _contender(report: dict[str, Any], name: str) -> dict[str, Any]:
    for c in report["contenders"]:
        if c["name"].startswith(name):
            return c
    raise KeyError(f"{name!r}: no such contender in the bench result")


def _bench_values(report: dict[str, Any], path: str, prefix: str = "bench") -> dict[str, str]:
    """``<prefix>.*``: a bench run's numbers (:data:`BENCH_RESULT` as ``bench.*``, :data:`BENCH_ADAMS_RESULT`
    as ``bench_adams.*``)."""

    def g(key: str, fmt: str) -> str:
        v = report.get(key)
        return "-" if v is None else fmt.format(v)

    out = {
        f"{prefix}.file": f"`{path}`",  # a code span: the marker stands outside it (inside, it would show)
        f"{prefix}.scipy": g("speedup_vs_scipy", "{:.3g}"),
        f"{prefix}.scipy_method": str(report.get("speedup_vs_scipy_method")),
        f"{prefix}.control": g("speedup_vs_python_control", "{:.3g}"),
        f"{prefix}.numba": g("speedup_vs_numba", "{:.2f}"),
        f"{prefix}.compiled_vs_vm": g("speedup_compiled_vs_vm", "{:.2g}"),
        f"{prefix}.ratio_to_limit": g("ratio_to_limit", "{:.3g}"),
        f"{prefix}.limit_evaluations": _spaced(report["limit_evaluations"]) if report.get("limit_evaluations") else "-",
        f"{prefix}.limit_ns": g("limit_ns_per_evaluation", "{:.0f}"),
        f"{prefix}.limit_by": str(report.get("limit_evaluations_by", "-")).split(":")[0],
        f"{prefix}.limit_ms": "-" if report.get("limit_s") is None else f"{report['limit_s'] * 1e3:.2g}",
        f"{prefix}.simulate_over_c": g("simulate_over_c", "{:.3g}"),
        f"{prefix}.mc_run_ms": "-"
        if report.get("monte_carlo_run_s") is None
        else f"{report['monte_carlo_run_s'] * 1e3:.2g}",
        f"{prefix}.mc_run_scipy": g("monte_carlo_run_speedup_vs_scipy", "{:.3g}"),
        f"{prefix}.runs_per_s": g("throughput_runs_per_s", "{:.1f}"),
        f"{prefix}.c_fast_path": str(report.get("c_fast_path", "C rollout (flexarm_rollout)")),
        f"{prefix}.fast_rhs_ns": g("fast_rhs_ns", "{:.0f}"),
        f"{prefix}.fast_runs_per_s": "-"
        if not report.get("fast_throughput")
        else f"{report['fast_throughput']['runs_per_s']:.1f}",
        f"{prefix}.rhs_ns": g("rhs_ns", "{:.0f}"),
        f"{prefix}.numba_rhs_ns": g("numba_rhs_ns", "{:.0f}"),
        f"{prefix}.controller_step_ns": g("controller_step_ns", "{:.0f}"),
        f"{prefix}.load": "-"
        if report["machine"].get("load_average") is None
        else f"{report['machine']['load_average'][0]:.1f}",
        f"{prefix}.table": contender_table(report),
    }
    by: dict[str, dict[str, Any]] = {}
    for key, name in (
        ("c", "C rollout"),
        ("fast", "C fast path (DP54"),
        ("fast853", "C fast path (DOP853"),
        ("fastadams", "C fast path (Adams"),
        ("numba", "numba"),
        ("lsoda", "scipy LSODA"),
        ("rk45", "scipy RK45"),
        ("control", "python-control"),
    ):
        try:
            c = _contender(report, name)
        except KeyError:  # a result file from before the contender existed
            if key not in ("fast853", "fastadams"):
                raise
            c = {"seconds": None, "evaluations": None, "config": "-"}
        out[f"{prefix}.{key}.seconds"] = "-" if c["seconds"] is None else f"{c['seconds']:.2g}"
        out[f"{prefix}.{key}.evaluations"] = "-" if c["evaluations"] is None else _spaced(c["evaluations"])
        out[f"{prefix}.{key}.config"] = c["config"]
        jac = c.get("jacobian_evaluations")
        out[f"{prefix}.{key}.jacobians"] = "-" if jac is None else _spaced(jac)
        by[key] = c
    # simulate's default path (compiled, cvodes at its first tolerance within the accuracy)
    sim = next(t for t in _contender(report, "simulate (compiled)")["timed"] if t["config"].startswith("cvodes"))
    out[f"{prefix}.sim_cvodes.seconds"] = f"{sim['seconds']:.2g}"
    out[f"{prefix}.sim_cvodes.evaluations"] = _spaced(sim["evaluations"])
    out[f"{prefix}.sim_cvodes.jacobians"] = _spaced(sim["jacobian_evaluations"])
    # the ratios speed.md's prose quotes (none typed by hand)
    rk4 = report.get("throughput")
    out[f"{prefix}.rk4_runs_per_s"] = "-" if not rk4 else f"{rk4['runs_per_s']:.1f}"
    out[f"{prefix}.c_over_lsoda_evaluations"] = f"{by['c']['evaluations'] / by['lsoda']['evaluations']:.0f}"
    out[f"{prefix}.lsoda_over_c_s"] = f"{by['lsoda']['seconds'] / by['c']['seconds']:.2g}"
    fast, fast853 = by["fast"]["seconds"], by["fast853"]["seconds"]
    out[f"{prefix}.dp54_over_dop853_s"] = "-" if fast is None or fast853 is None else f"{fast / fast853:.2f}"
    adams = by["fastadams"]["seconds"]
    out[f"{prefix}.dop853_over_adams_s"] = "-" if fast853 is None or adams is None else f"{fast853 / adams:.2f}"
    lsoda_ev, adams_ev = by["lsoda"]["evaluations"], by["fastadams"]["evaluations"]
    out[f"{prefix}.adams_over_lsoda_evaluations"] = "-" if adams_ev is None else f"{adams_ev / lsoda_ev:.2f}"
    ft = report.get("fast_throughput") or {}
    out[f"{prefix}.fast_runs_method"] = str(ft.get("method", "dp54"))
    met: list[str] = []
    missed: list[str] = []
    for label, key, goal, higher in BENCH_TARGETS:
        value = report.get(key)
        if value is not None:
            (met if (value >= goal if higher else value <= goal) else missed).append(label)
    out[f"{prefix}.met"] = ", ".join(met) or "none"
    out[f"{prefix}.missed"] = ", ".join(missed) or "none"
    return out


#: Issue 22's targets: (label, bench key, goal, whether higher is better).
BENCH_TARGETS = (
    ("SciPy (>= 30x)", "speedup_vs_scipy", 30.0, True),
    ("python-control (>= 100x)", "speedup_vs_python_control", 100.0, True),
    ("numba (>= 1.5x)", "speedup_vs_numba", 1.5, True),
    ("the limit (<= 2x)", "ratio_to_limit", 2.0, False),
    ("simulate over C (<= 3)", "simulate_over_c", 3.0, False),
    ("200 runs/s", "throughput_runs_per_s", 200.0, True),
)


def contender_table(report: dict[str, Any]) -> str:
    """The bench's contenders as a Markdown table (docs/speed.md's).

    Parameters
    ----------
    report : dict
        A bench result (``flexarm bench --json``).

    Returns
    -------
    str
        The table: setting, seconds, max |dy|, RHS and Jacobian evaluations, ns per
        evaluation, seconds outside the RHS ('est.' where estimated from the cost per evaluation).
    """

    def num(v: Any, fmt: str) -> str:
        return "-" if v is None or (isinstance(v, float) and v != v) else fmt.format(v)

    rows = [
        "| contender | setting that meets 1e-6 rad | seconds | max abs dy [rad] | evaluations "
        "| Jacobian evaluations | ns per evaluation | seconds outside the RHS |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in report["contenders"]:
        ev = "-" if c.get("evaluations") is None else _spaced(c["evaluations"])
        jev = "-" if c.get("jacobian_evaluations") is None else _spaced(c["jacobian_evaluations"])
        outside = num(c.get("outside_rhs_s"), "{:.2g}")
        if outside != "-" and not c.get("inside_measured"):
            outside += " (est.)"
        rows.append(
            f"| {c['name']} | {c['config']} | {num(c['seconds'], '{:.2g}')} | {num(c['max_abs_dy'], '{:.1e}')} "
            f"| {ev} | {jev} | {num(c.get('ns_per_evaluation'), '{:.0f}')} | {outside} |"
        )
    return "\n".join(rows)


def _study_values(summary: dict[str, Any], study: str) -> dict[str, str]:
    k = f"mc.{study}"
    out = {
        f"{k}.n": _spaced(summary["n"]),
        f"{k}.tracks": _spaced(summary["tracks"]),
        f"{k}.rate": f"{100 * summary['success_rate']:.1f}",
        f"{k}.most_correlated": _short(summary.get("most_correlated_with_failure")),
    }
    by_gain = summary.get("failure_rate_by_input_gain") or {}
    for tag, group in (("b_below", "b < b_nominal"), ("b_above", "b >= b_nominal"), ("b_below08", "b < 0.8 b_nominal")):
        if group in by_gain:
            g = by_gain[group]
            out[f"{k}.fail_{tag}"] = f"{100 * g['failure_rate']:.{1 if tag == 'b_above' else 0}f}"
            out[f"{k}.{tag}.n"] = _spaced(g["n"])
            out[f"{k}.{tag}.failed"] = _spaced(g["failure_rate"] * g["n"])
    r = (summary.get("correlation_with_failure") or {}).get("b/b_nominal")
    if r is not None:
        out[f"{k}.r_b"] = f"{r:.2f}"
    return out


def _cost_values(cost: dict[str, Any]) -> dict[str, str]:
    rows = [
        "| | .text step | stack step | .text init | stack init | ns per step | RHS (ns) | full-loop RK4 step (ns) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for level, lv in cost["levels"].items():
        step, init, timing = lv["flexarm_ctrl_step"], lv["flexarm_ctrl_init"], lv["timing"]
        rows.append(
            f"| {level} | {step['text_bytes']} B | {step['stack_bytes']} B | {init['text_bytes']} B "
            f"| {init['stack_bytes']} B | {timing['ctrl_step_ns']:.0f} | {timing['closed_loop_ns']:.0f} "
            f"| {timing['rk4_step_ns']:.0f} |"
        )
    out = {"cost.table": "\n".join(rows)}
    for level, tag in (("-Os", "Os"), ("-O2", "O2")):
        step = cost["levels"][level]["flexarm_ctrl_step"]
        timing = cost["levels"][level]["timing"]
        out[f"cost.text_kB.{tag}"] = f"{step['text_bytes'] / 1000:.1f}"
        out[f"cost.stack_kB.{tag}"] = f"{step['stack_bytes'] / 1000:.1f}"
        out[f"cost.step_us.{tag}"] = f"{timing['ctrl_step_ns'] / 1000:.1f}"
        out[f"cost.rhs_us.{tag}"] = f"{timing['closed_loop_ns'] / 1000:.2f}"
    return out


#: The deployable design study (scripts/deployable_study.py).
DEPLOYABLE_STUDY = "scripts/deployable_study.json"


def _deployable_values(study: dict[str, Any]) -> dict[str, str]:
    """``dep.<preset>.*``: each preset's rows on the bench; ``dep.mc.*`` and ``dep.tune.*``."""
    out: dict[str, str] = {}

    def g(v: Any, fmt: str) -> str:
        return "-" if v is None else fmt.format(v)

    for name, r in study["presets"].items():
        k = f"dep.{name}"
        for row in ("nominal", "moving", "lab_encoder", "reversed", "reversed_identified", "reversed_probe"):
            if row not in r:
                continue
            out[f"{k}.{row}.rms"] = g(r[row]["rms"], "{:.2g}")
            out[f"{k}.{row}.max"] = g(r[row]["max"], "{:.2g}")
        effort = r.get("effort") or {}
        out[f"{k}.steady_v"] = g(effort.get("max_abs_v"), "{:.0f}")
        out[f"{k}.steady_ratio"] = g(effort.get("max_ratio"), "{:.2f}")
        out[f"{k}.startup_peak"] = g(r.get("startup_peak_v"), "{:.0f}")
        out[f"{k}.noise_tolerated"] = g(r.get("largest_noise_tracked") or None, "{:g}")
        gain = (r.get("noise_gain") or {}).get("max_peak_gain_V_per_rad")
        out[f"{k}.noise_gain"] = g(gain, "{:.1e}")
        mono = r.get("monodromy") or {}
        out[f"{k}.rho"] = g(mono.get("spectral_radius"), "{:.2g}")
        out[f"{k}.rho_rate"] = g(mono.get("rate_per_s"), "{:.2f}")
    out["dep.least_start_voltage"] = g(study["presets"]["deployable"]["least_start_voltage"], "{:.0f}")
    for label, sm in (study.get("montecarlo") or {}).items():
        if sm is None:
            continue
        tag = _monte_carlo_tag(label)
        if tag is not None:
            out[f"{tag}.n"] = _spaced(sm["n"])
            out[f"{tag}.tracks"] = _spaced(sm["tracks"])
            out[f"{tag}.rate"] = f"{100 * sm['success_rate']:.1f}"
    for label, sm in (study.get("tune") or {}).items():
        if sm is None:
            continue
        tag = "paper" if label.startswith("paper") else "deployable"
        out[f"dep.tune.{tag}.trials"] = str(sm["n_trials"])
        out[f"dep.tune.{tag}.tracks_in"] = str(sm["best_tracks_in"])
        out[f"dep.tune.{tag}.scenarios"] = str(len(sm["best_scenarios"]))
    return out


def _monte_carlo_tag(label: str) -> str | None:
    """The key prefix of a deployable study's Monte Carlo (its label in scripts/deployable_study.py)."""
    reversed_ = "reversed" in label
    if "probe" in label:
        return "dep.mc_probe_flip" if reversed_ else "dep.mc_probe"
    if reversed_:
        return "dep.mc_flip"
    return "dep.mc" if label == "deployable" else None


#: The linear proxy's search of the deployable structure (scripts/robust_limit.py).
ROBUST_LIMIT = "scripts/robust_limit.json"
#: The Monte Carlo with the nominal model set to each arm's own values (scripts/known_arm_study.py).
KNOWN_ARM = "scripts/known_arm_study.json"
#: The same through the CLI, montecarlo.nominal = 'arm' (scripts/montecarlo/<this>/study.json has the command).
KNOWN_ARM_STUDY = "deployable_spread0.2_known"


#: The probe and the fit on an arm the datasheet gets wrong (scripts/identify_study.py).
IDENTIFY_STUDY = "scripts/identify_study.json"


def _identify_values(study: dict[str, Any]) -> dict[str, str]:
    """``id.<case>.*``: the run with the datasheet's model and with the fit, and the fit itself."""
    out = {}
    for label, c in study["cases"].items():
        tag = "id.designed" if label == "as designed" else "id.reversed"
        for run in ("datasheet", "identified"):
            out[f"{tag}.{run}.rms"] = f"{c[run]['rms']:.2g}"
            out[f"{tag}.{run}.max"] = f"{c[run]['max']:.2g}"
        fit = c["fit"]
        out[f"{tag}.residual"] = f"{fit['residual_rms_rad']:.3g}"
        out[f"{tag}.noise"] = f"{fit['sensor_noise_rms_rad']:.3g}"
        out[f"{tag}.sign_ratio"] = f"{fit['sign_cost_ratio']:.0f}"
        out[f"{tag}.wall"] = f"{fit['wall_s']:.1f}"
        out[f"{tag}.peak_v"] = f"{c['probe_peak_v']:.1f}"
        out[f"{tag}.motion"] = f"{c['probe_motion_rad']:.2f}"
    return out


def _known_arm_values(study: dict[str, Any]) -> dict[str, str]:
    """``ka.<eps>.*``: arms tracking (count and percent, the Wilson interval) at each accuracy eps."""
    out = {"ka.n": str(study["n"])}
    for row in study["rows"]:
        tag = f"ka.{row['eps']:g}"
        out[f"{tag}.tracks"] = str(row["tracks"])
        out[f"{tag}.rate"] = f"{100 * row['tracks'] / row['n']:.1f}"
        out[f"{tag}.wilson"] = f"{100 * row['wilson_95'][0]:.1f}-{100 * row['wilson_95'][1]:.1f}"
    return out


def _robust_limit_values(study: dict[str, Any]) -> dict[str, str]:
    """``rl.*``: the proxy's agreement with the Monte Carlo, the shares it finds, the trade-off."""
    v = study["validation"]
    out = {"rl.agree": f"{100 * v['agree']:.1f}", "rl.n": str(v["n"]), "rl.test": str(study["settings"]["test"])}
    for tag, key in (("preset", "preset"), ("flat", "flatness"), ("im", "flatness_internal_model")):
        out[f"rl.{tag}.stable"] = f"{100 * study[key]['stable']:.0f}"
        out[f"rl.{tag}.tracks"] = f"{100 * study[key]['tracks']:.0f}"
    lo, hi = study["arms"]["input_gain_ratio_p2.5_p97.5"]
    out["rl.gain_range"] = f"{lo:.1f}-{hi:.1f}"
    lo, hi = study["arms"]["flexible_mode_rad_s_min_max"]
    out["rl.mode_range"] = f"{lo:.2f}-{hi:.2f}"
    out["rl.slowest"] = f"{study['arms']['preset_nominal_slowest_pole']:.2f}"
    out["rl.turned"] = f"{100 * study['arms']['response_turned_share']:.1f}"
    out["rl.turned_above"] = str(study["arms"]["turned_with_mode_above_reference"])
    out["rl.turned_n"] = str(round(study["arms"]["response_turned_share"] * study["settings"]["test"]))
    out["rl.nominal_mode"] = f"{study['arms']['nominal_mode_rad_s']:.2f}"
    for tag in ("lqg_link", "lqg_link_motor"):
        for key in ("stable", "tracks"):
            out[f"rl.{tag}.{key}"] = f"{100 * study[tag][key]:.0f}"
        for key, share in study[tag]["misses"].items():
            out[f"rl.{tag}.{key}"] = f"{100 * share:.0f}"
        out[f"rl.{tag}.noise_v"] = f"{study[tag]['median_noise_v']:.2g}"
    out["rl.best_tradeoff"] = f"{100 * study['tradeoff_best_tracks']:.0f}"
    for t in study["tradeoff"]:
        tag = f"rl.w{t['bandwidth']:g}{'.im' if t['internal_model'] else ''}"
        out[f"{tag}.tracks"] = f"{100 * t['tracks_without_noise_limit']:.0f}"
        out[f"{tag}.noise_v"] = f"{t['median_noise_v']:.2g}"
    return out


#: The design study's table (scripts/design_study.py), cell by cell as its page writes them.
DESIGN_STUDY = "scripts/design_study.json"
#: The rows the README's preset table quotes, by key.
DESIGN_ROWS = {
    "paper": "paper",
    "consistent": "consistent (",
    "designed": "+ c = 2, observer poles -20",
    "designed_omega50": "designed, omega_n = 50",
    "designed_omega70": "designed, omega_n = 70",
    "sign_robust": "sign-robust variant (",
    "sign_robust_reversed": "sign-robust variant, actuator reversed",
    "sign_robust_30kv": "sign-robust, reversed, v_max = 30 kV",
    "robust": "robust preset (",
    "robust_reversed": "robust preset, actuator reversed",
}
#: The cells of a design-study row that ``ds.<row>.<cell>`` names.
DESIGN_CELLS = {
    "stop": "stopped at [s]",
    "rms": "RMS e [5,20] s [rad]",
    "max_e": "max abs e [5,20] s [rad]",
    "v": "max abs v [V]",
    "v_late": "max abs v after 0.1 s [V]",
    "u": "max abs u* [V]",
}


def _design_study_values(study: dict[str, Any]) -> dict[str, str]:
    """``ds.<row>.<cell>``: the cells :data:`DESIGN_CELLS` of the rows :data:`DESIGN_ROWS` names.

    A row is the first whose step starts with the row's text (the study's own wording).
    """
    out: dict[str, str] = {}
    for key, start in DESIGN_ROWS.items():
        row = next(r for r in study["rows"] if r["step"].startswith(start))
        out |= {f"ds.{key}.{cell}": row[column] for cell, column in DESIGN_CELLS.items()}
    for key in ("designed_omega50", "designed_omega70"):  # against the designed preset's RMS e
        change = float(out[f"ds.{key}.rms"]) / float(out["ds.designed.rms"]) - 1
        out[f"ds.{key}.rms_change"] = f"{100 * change:+.0f}"
    return out


#: The README's two commands timed in fresh clones (scripts/time_readme_commands.py).
README_COMMANDS = "benchmarks/results/readme_commands.json"


def _readme_command_values(timed: dict[str, Any]) -> dict[str, str]:
    """``t.*``: the main job's and the tests' wall times, reproduce's own, pytest's count and time."""
    main, tests = timed["main"], timed["tests"]
    return {
        "t.main": f"{main['wall_s']:.0f}",
        "t.rep": f"{main['reproduce_s']:.0f}",
        "t.tests": f"{tests['wall_s'] / 60:.0f}",
        "t.n": str(tests["pytest"]["passed"]),
        "t.py": f"{tests['pytest']['seconds'] / 60:.1f}",
    }


def values(base: Path | None = None) -> dict[str, str]:
    """Every key a page may carry, with its value as the page writes it, read from the result files.

    Parameters
    ----------
    base : Path, optional
        The repository's root (default :func:`root`).

    Returns
    -------
    dict of str to str
        ``bench.*`` from :data:`BENCH_RESULT` (``bench_adams.*`` from :data:`BENCH_ADAMS_RESULT`),
        ``mc.<study>.*`` from each study's
        summary.json (:data:`STUDIES`), ``cost.*`` from generated/cost.json.
    """
    base = root() if base is None else base

    def load(rel: str) -> Any:
        return json.loads((base / rel).read_text())

    out = _bench_values(load(BENCH_RESULT), BENCH_RESULT)
    out |= _bench_values(load(BENCH_ADAMS_RESULT), BENCH_ADAMS_RESULT, "bench_adams")
    out |= _bench_values(load(BENCH_GRID_RESULT), BENCH_GRID_RESULT, "bench_grid")
    out |= _bench_values(load(BENCH_ADAMS_FIRST_RESULT), BENCH_ADAMS_FIRST_RESULT, "bench_adams_first")
    for study in STUDIES:
        out |= _study_values(load(f"scripts/montecarlo/{study}/summary.json"), study)
    out |= _cost_values(load("generated/cost.json"))
    out |= _deployable_values(load(DEPLOYABLE_STUDY))
    out |= _robust_limit_values(load(ROBUST_LIMIT))
    out |= _known_arm_values(load(KNOWN_ARM))
    out |= _identify_values(load(IDENTIFY_STUDY))
    out |= _study_values(load(f"scripts/montecarlo/{KNOWN_ARM_STUDY}/summary.json"), "known")
    out |= _design_study_values(load(DESIGN_STUDY))
    if (base / README_COMMANDS).exists():  # written by a timing run of a commit (the numbers come after it)
        out |= _readme_command_values(load(README_COMMANDS))
    out |= _mc_c_values(load(MC_C_RESULT), MC_C_RESULT)
    out |= _diag_values(load(DIAG_RESULT), DIAG_RESULT)
    out |= _pairs_values(load(PAIRS_RESULT), PAIRS_RESULT)
    out |= _pairs_values(load(PAIRS_GRID_RESULT), PAIRS_GRID_RESULT, "pairs_grid")
    before, after = ({r["method"]: r for r in load(f)["rows"]}["adams"] for f in (PAIRS_RESULT, PAIRS_GRID_RESULT))
    outside = [r["instructions_run_continuous"] - r["instructions_flexarm_mc_rhs"] for r in (before, after)]
    out["pairs_grid.adams.outside"] = f"{outside[1] / 1e6:.0f}"
    out["pairs.adams.outside"] = f"{outside[0] / 1e6:.0f}"
    out["pairs_grid.adams.cut_pct"] = (
        f"{100 * (1 - after['instructions_run_continuous'] / before['instructions_run_continuous']):.0f}"
    )
    out["pairs_grid.adams.outside_cut_pct"] = f"{100 * (1 - outside[1] / outside[0]):.0f}"
    out |= _pairs_values(load(PAIRS_FAST_RESULT), PAIRS_FAST_RESULT, "pairs_fast")
    out |= _fast_ab_values(load(FAST_AB_RESULT), FAST_AB_RESULT)
    fpy = load(FAST_PATH_Y_RESULT)
    out |= {f"fpy.{k}": f"{fpy[k]['instructions'] / 1e6:.1f}" for k in ("full", "y_only")}
    out["fpy.same_y"] = "yes" if fpy["same_y_bits"] else "no"
    out |= _bench_values(load(BENCH_FAST_RESULT), BENCH_FAST_RESULT, "bench_fast")
    out |= _adams_sweep_values(load(ADAMS_SWEEP_RESULT), ADAMS_SWEEP_RESULT)
    out |= _workers_values(load(WORKERS_RESULT), WORKERS_RESULT)
    out |= _workers_values(load(WORKERS_QUIET_RESULT), WORKERS_QUIET_RESULT, "workers_quiet")
    out |= _workers_values(load(WORKERS_BEFORE_RESULT), WORKERS_BEFORE_RESULT, "workers_before")
    threads = load(MC_C_THREADS_RESULT)
    out |= {
        "mcc.threads.file": f"`{MC_C_THREADS_RESULT}`",
        "mcc.threads.ratios": ", ".join(f"{r:.2f}x" for r in threads["ratios"]),
        "mcc.threads.others": ", ".join(
            "-" if r["others_cores"] is None else f"{r['others_cores']:.1f}" for r in threads["rows"]
        ),
    }
    return out


def _diag_values(d: dict[str, Any], path: str) -> dict[str, str]:
    """``diag.*``: DP54's steps, rejections and the loop's eigenvalues (benchmarks/dp54_diagnosis.py)."""
    errs = d["largest_error_component_group_accepted_rejected"]
    accepted = sum(v[0] for v in errs.values())
    eigs = d["largest_eigenvalues_mid_run"]["re_im"]
    shown: list[str] = []
    for re_, im in eigs:
        z = f"{re_:.0f}" if im == 0 else f"{re_:.0f} ± {abs(im):.0f}i"
        if z not in shown:
            shown.append(z)
    rows = ["| pair | rtol | evaluations | steps | rejected | max abs dy [rad] |", "|---|---|---|---|---|---|"]
    for r in d.get("sweep", []):
        rows.append(
            f"| {r['method'].upper()} | {r['rtol']:g} | {_spaced(r['evaluations'])} | {_spaced(r['steps'])} "
            f"| {r['rejected']} | {r['max_abs_dy']:.2g} |"
        )
    at = next(r for r in d["sweep"] if r["method"] == "dp54" and r["rtol"] == 1e-6)
    ls = d["lsoda"]
    return {
        "diag.dy02": f"{at['abs_dy_at']['0.2']:.1g}",
        "diag.dy05": f"{at['abs_dy_at']['0.5']:.1g}",
        "diag.dy2": f"{at['abs_dy_at']['2']:.1g}",
        "diag.t_max": f"{at['t_of_max_dy']:.2f}",
        "diag.lsoda.evaluations": _spaced(ls["evaluations"]),
        "diag.lsoda.jacobians": _spaced(ls["jacobians"]),
        "diag.lsoda.bdf_pct": f"{100 * ls['bdf_fraction_of_grid']:.0f}",
        "diag.lsoda.switch": f"{ls['first_switch_t']:.2f}",
        "diag.lsoda.h_ms": f"{1e3 * ls['h_median']:.1f}",
        "diag.lsoda.order": f"{ls['order_median']:.0f}",
        "diag.file": f"`{path}`",
        "diag.command": f"`{d['command']}`",
        "diag.load": f"{d['load_average'][0]:.1f}",
        "diag.evaluations": _spaced(d["evaluations"]),
        "diag.accepted": _spaced(d["accepted"]),
        "diag.rejected": str(d["rejected"]),
        "diag.rejected_at_kink": str(d["rejections_at_a_kink"]),
        "diag.kinks": str(d["kink_crossings"]),
        "diag.rejected_pct": f"{100 * d['rejected_fraction_of_evaluations']:.2f}",
        "diag.h_ms": f"{1e3 * d['h_median']:.2f}",
        "diag.h_p10_ms": f"{1e3 * d['h_p10']:.2f}",
        "diag.h_p90_ms": f"{1e3 * d['h_p90']:.2f}",
        "diag.lambda_max": f"{d['abs_lambda_max_max']:.0f}",
        "diag.h_lambda": f"{d['h_abs_lambda_median']:.2f}",
        "diag.h_lambda_p90": f"{d['h_abs_lambda_p90']:.2f}",
        "diag.bound": f"{d['dp5_real_axis_bound']:.2f}",
        "diag.margin": f"{d['dp5_real_axis_bound'] / d['h_abs_lambda_p90']:.0f}",
        "diag.R_fastest": f"{d['abs_R_of_fastest_mode_median']:.2f}",
        "diag.kappa_pct": f"{100 * errs.get('kappa', [0, 0])[0] / accepted:.0f}",
        "diag.filtered_pct": f"{100 * errs.get('filtered', [0, 0])[0] / accepted:.0f}",
        "diag.eigs": ", ".join(shown),
        "diag.sweep": "\n".join(rows),
    }


def _pairs_values(d: dict[str, Any], path: str, prefix: str = "pairs") -> dict[str, str]:
    """``<prefix>.*``: the C fast path's pairs in instructions (benchmarks/rk_pairs_instructions.py)."""
    by = {r["method"]: r for r in d["rows"]}
    out = {f"{prefix}.file": f"`{path}`"}
    for m, r in by.items():
        total = r["instructions_run_continuous"]
        out[f"{prefix}.{m}.total"] = f"{total / 1e6:.0f}"
        out[f"{prefix}.{m}.rhs"] = f"{r['instructions_flexarm_mc_rhs'] / 1e6:.0f}"
        out[f"{prefix}.{m}.grid"] = f"{r['instructions_check_at'] / 1e6:.0f}"
        rest = total - r["instructions_flexarm_mc_rhs"] - r["instructions_check_at"]
        out[f"{prefix}.{m}.rest"] = f"{rest / 1e6:.0f}"
    out[f"{prefix}.ratio"] = (
        f"{by['dp54']['instructions_run_continuous'] / by['dop853']['instructions_run_continuous']:.2f}"
    )
    if "adams" in by:
        total = by["adams"]["instructions_run_continuous"]
        out[f"{prefix}.dop853_over_adams"] = f"{by['dop853']['instructions_run_continuous'] / total:.2f}"
        out[f"{prefix}.adams.evaluations"] = _spaced(by["adams"]["evaluations"])
        out[f"{prefix}.adams.steps"] = _spaced(by["adams"]["steps"])
        out[f"{prefix}.adams.rejected"] = str(by["adams"]["rejected"])
    return out


def _fast_ab_values(d: dict[str, Any], path: str) -> dict[str, str]:
    """``fast_ab.*``: the designed Adams run's instructions after each change of branch ``fast``, and
    the pairs' before and after (benchmarks/fast_path_instructions.py on each commit's tree)."""
    rows = d["rows"]
    out = {"fast_ab.file": f"`{path}`", "fast_ab.evaluations": _spaced(rows[0]["evaluations"])}
    for r in rows:
        out[f"fast_ab.{r['change']}"] = f"{r['instructions'] / 1e6:.1f}"
    base, final = rows[0]["instructions"], rows[-1]["instructions"]
    out["fast_ab.cut_pct"] = f"{100 * (1 - final / base):.0f}"
    out["fast_ab.same_bits"] = "yes" if all(r["same_bits"] for r in rows) else "no"
    for m, r in d["pairs"].items():
        out[f"fast_ab.{m}.before"] = f"{r['before'] / 1e6:.0f}"
        out[f"fast_ab.{m}.after"] = f"{r['after'] / 1e6:.0f}"
        out[f"fast_ab.{m}.cut_pct"] = f"{100 * (1 - r['after'] / r['before']):.0f}"
    return out


def _adams_sweep_values(d: dict[str, Any], path: str) -> dict[str, str]:
    """``adams.*``: the Adams method beside DOP853 over rtol (benchmarks/adams_sweep.py)."""
    names = {"adams": "Adams", "dop853": "DOP853"}
    rows = ["| method | rtol | evaluations | steps | rejected | max abs dy [rad] |", "|---|---|---|---|---|---|"]
    for r in d["rows"]:
        rows.append(
            f"| {names.get(r['method'], r['method'])} | {r['rtol']:g} | {_spaced(r['evaluations'])} "
            f"| {_spaced(r['steps'])} | {r['rejected']} | {r['max_abs_dy']:.2g} |"
        )
    met = [r for r in d["rows"] if r["method"] == "adams" and r["max_abs_dy"] <= 1e-6]
    # the bench's ladder has a rung a decade (rtol 1e-4, 1e-5, ...); the sweep also the half decades
    rung = [r for r in met if abs(math.log10(r["rtol"]) - round(math.log10(r["rtol"]))) < 1e-9]
    loosest = max(met, key=lambda r: r["rtol"]) if met else None
    return {
        "adams.file": f"`{path}`",
        "adams.sweep": "\n".join(rows),
        "adams.loosest_rung": f"{max(r['rtol'] for r in rung):g}" if rung else "-",
        "adams.loosest_rtol": "-" if loosest is None else f"{loosest['rtol']:g}",
        "adams.loosest_evaluations": "-" if loosest is None else _spaced(loosest["evaluations"]),
    }


def _workers_values(d: dict[str, Any], path: str, prefix: str = "workers") -> dict[str, str]:
    """``<prefix>.*``: 2 workers over 1 on 64 samples, with what the rest of the machine used.

    ``fixed1`` / ``fixed2``: the part of each run that is not its samples' share (wall time
    less 64 mean sample wall times over the workers): the start-up and the last sample's tail.
    """
    out = {f"{prefix}.file": f"`{path}`", f"{prefix}.command": f"`{d['command']}`"}
    for key in ("python", "c"):
        rows = d[key]
        pairs = [(rows[i], rows[i + 1]) for i in range(0, len(rows) - 1, 2)]
        tag = f"{prefix}.{key}"
        out[f"{tag}.ratios"] = ", ".join(f"{a['wall_s'] / b['wall_s']:.2f}x" for a, b in pairs)
        out[f"{tag}.others"] = ", ".join(f"{a['others_cores']:.1f}/{b['others_cores']:.1f}" for a, b in pairs)
        out[f"{tag}.wall1"] = ", ".join(f"{a['wall_s']:.1f}" for a, _ in pairs)
        out[f"{tag}.wall2"] = ", ".join(f"{b['wall_s']:.1f}" for _, b in pairs)
        out[f"{tag}.sample_wall1"] = f"{min(a['sample_wall_s'] for a, _ in pairs):.3g}"
        out[f"{tag}.sample_wall2"] = f"{min(b['sample_wall_s'] for _, b in pairs):.3g}"
        out[f"{tag}.sample_cpu"] = f"{min(a['sample_cpu_s'] for a, _ in pairs):.3g}"
        out[f"{tag}.samples_s"] = f"{64 * min(a['sample_cpu_s'] for a, _ in pairs):.1f}"
        fixed_all = []
        for n, i in ((1, 0), (2, 1)):
            fixed = [r[i]["wall_s"] - 64 * r[i]["sample_wall_s"] / n for r in pairs]
            out[f"{tag}.fixed{n}"] = ", ".join(f"{f:.1f}" for f in fixed)
            fixed_all += fixed
        # the ratio two workers can reach when the fixed part stays: (F + 64 s) / (F + 32 s)
        f, sample = sum(fixed_all) / len(fixed_all), min(a["sample_wall_s"] for a, _ in pairs)
        out[f"{tag}.cap"] = f"{(f + 64 * sample) / (f + 32 * sample):.2f}"
    return out


def _mc_c_values(report: dict[str, Any], path: str) -> dict[str, str]:
    """``mcc.*``: the C fast path's Monte Carlo timings (benchmarks/montecarlo_c.py)."""

    def others(r: dict[str, Any]) -> str:
        return "-" if r.get("others_cores") is None else f"{r['others_cores']:.1f}"

    d400, dep = report["designed_400"], report["deployable_64"]
    pairs = report["designed_64_threads"]
    out = {
        "mcc.file": f"`{path}`",
        "mcc.d400.c_cold_s": f"{d400['c_cold']['wall_s']:.1f}",
        "mcc.d400.c_warm_s": f"{d400['c_warm']['wall_s']:.1f}",
        "mcc.d400.c_others": others(d400["c_warm"]),
        "mcc.d400.tracks": str(d400["c_warm"]["tracks"]),
        "mcc.d64.ratios": ", ".join(f"{p['ratio']:.2f}x" for p in pairs),
        "mcc.d64.others": ", ".join(f"{others(p['one'])}/{others(p['two'])}" for p in pairs),
        "mcc.dep64.c_s": f"{dep['c']['wall_s']:.1f}",
        "mcc.dep64.python_s": f"{dep['python']['wall_s']:.1f}",
        "mcc.dep64.speedup": f"{dep['speedup']:.1f}",
        "mcc.dep64.same": "the same" if dep["same_verdicts"] else "NOT the same",
        "mcc.dep64.others": f"{others(dep['c'])}/{others(dep['python'])}",
    }
    if "python" in d400:
        out |= {
            "mcc.d400.python_s": f"{d400['python']['wall_s']:.0f}",
            "mcc.d400.python_others": others(d400["python"]),
            "mcc.d400.speedup": f"{d400['speedup']:.1f}",
            "mcc.d400.same": "the same" if d400["same_verdicts"] else "NOT the same",
        }
    return out


def render(text: str, vals: dict[str, str]) -> str:
    """``text`` with what stands between each marker pair replaced by its key's value.

    A multi-line value (a table) is set off by blank lines, so that Markdown reads it as a block.

    Parameters
    ----------
    text : str
        A page.
    vals : dict of str to str
        :func:`values`.

    Returns
    -------
    str
        The page with current numbers.

    Raises
    ------
    KeyError
        If a marker names a key that :func:`values` does not have.
    """

    def sub(m: re.Match[str]) -> str:
        key = m.group(1)
        if key not in vals:
            raise KeyError(f"<!--n:{key}-->: no such number (see flexarm_sym.report.numbers.values)")
        value = vals[key]
        if "\n" in value:
            value = f"\n\n{value}\n\n"
        return f"<!--n:{key}-->{value}<!--/n-->"

    return MARKER.sub(sub, text)


def keys_used(text: str) -> list[str]:
    """The keys of the markers in ``text``, in order.

    Parameters
    ----------
    text : str
        A page.

    Returns
    -------
    list of str
        Each marker's key.
    """
    return [m.group(1) for m in MARKER.finditer(text)]


def index_page(readme: str) -> str:
    """docs/index.md: the README with its links made relative to docs/.

    Parameters
    ----------
    readme : str
        README.md's text.

    Returns
    -------
    str
        The site's front page.
    """
    return readme.replace("docs/", "")


def update(base: Path | None = None, write: bool = True) -> list[str]:
    """Render every page of :data:`PAGES` (and docs/index.md from the README); write those that changed.

    Parameters
    ----------
    base : Path, optional
        The repository's root (default :func:`root`).
    write : bool
        Write the changed pages (False: only say which would change).

    Returns
    -------
    list of str
        The pages (relative paths) that differ from their files.
    """
    base = root() if base is None else base
    vals = values(base)
    changed = []
    readme = None
    for rel in PAGES:
        path = base / rel
        old = path.read_text()
        new = render(old, vals)
        if rel == "README.md":
            readme = new
        if new != old:
            changed.append(rel)
            if write:
                path.write_text(new)
    if readme is not None:
        index = base / "docs" / "index.md"
        if index.read_text() != index_page(readme):
            changed.append("docs/index.md")
            if write:
                index.write_text(index_page(readme))
    return changed
