"""The ``flexarm`` command line.

Exit status: 0 success; 1 a simulated loop diverged (or a validate-c check failed);
2 a user's mistake (bad setting, missing file, missing compiler), one line on stderr;
3 the integrator failed while the loop's state was within its limits (montecarlo: a worker
died); 4 montecarlo: some samples are error rows; 130 Ctrl-C; 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._version import __version__
from .errors import CodegenError, DesignError, SettingsError, SimulationInputError
from .outputs import to_json
from .settings import (
    JOIN_TIME_RANGE,
    PRESETS,
    Settings,
    apply_overrides,
    load_settings,
    paper_settings,
    parse_override,
)

if TYPE_CHECKING:
    from .simulation.simulation import SimulationResult

EXIT_STATUS = {"ok": 0, "diverged": 1, "integrator_failed": 3}
EXIT_SAMPLE_ERRORS = 4  # montecarlo: some samples are error rows (no verdict on their arm)
RUN_FILES = ("trajectory.npz", "summary.json", "settings.toml", ".flexarm.lock")  # what simulate writes
# Ranges of the planners' arguments: a join over more than a few periods of the 2*pi-s sine
# teaches nothing new, and these sizes keep IPOPT's problem to seconds.
MAX_JOIN_S = 100.0
MAX_INTERVALS = 5000
MAX_POINTS = 20000


def _settings_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML settings file (preset = ... plus overrides)")
    p.add_argument(
        "--set",
        dest="overrides",
        metavar="SECTION.KEY=VALUE",
        action="append",
        default=[],
        help="override one setting, e.g. --set controller.omega_n=300 or --set preset=designed",
    )


def settings_from_args(args: argparse.Namespace) -> Settings:
    """The settings a command works on: --config (or --set preset=NAME), then each --set in order.

    A file names its own base preset, so --set preset=NAME together with --config is
    refused rather than silently dropping one of them.

    Parameters
    ----------
    args : argparse.Namespace
        With ``config`` and ``overrides``.

    Returns
    -------
    Settings
        The validated settings.

    Raises
    ------
    SettingsError
        For --set preset=NAME with --config, or a bad file or setting.
    """
    if args.config is not None and not args.config.strip():
        raise SettingsError("--config '': give a TOML settings file (e.g. --config scripts/sign_robust.toml)")
    pairs = [parse_override(text) for text in args.overrides]
    presets = [v for k, v in pairs if k == "preset"]
    if presets and args.config:
        raise SettingsError(
            f"--set preset={presets[-1]} with --config {args.config}: the file names its own base "
            "preset; write preset = ... in the file, or drop --config"
        )
    s = load_settings(args.config) if args.config else paper_settings()
    if presets:
        s = apply_overrides(s, {"preset": presets[-1]})
    rest = {k: v for k, v in pairs if k != "preset"}
    return apply_overrides(s, rest) if rest else s


def _g(v, unit: str = "") -> str:
    """A number for a one-line report, or '-' when there is none."""
    return "-" if v is None else f"{v:.3g}{unit}"


def write_run(out: Path, r: SimulationResult, summary: dict[str, Any]) -> list[Path]:
    """trajectory.npz, summary.json and settings.toml of one run.

    Each is written atomically and the three under one folder lock (two runs into one
    --out leave one run's set).

    Parameters
    ----------
    out : Path
        The folder.
    r : SimulationResult
        The run.
    summary : dict
        :func:`flexarm_sym.simulation.summary.summarise` of it.

    Returns
    -------
    list of Path
        The files written.
    """
    from .outputs import folder_lock, write_json, write_npz
    from .settings import save_settings

    with folder_lock(out):
        npz = write_npz(
            out / "trajectory.npz",
            t=r.t,
            X=r.X,
            state_names=np.array(r.state_names),
            y=r.signals["y"],
            yr=r.signals["y_r"],
            v=r.signals["v"],
            u=r.signals["u"],
            p=r.p,
            p_names=np.array(r.p_names),
            n_grid=np.array(r.n_grid),
            settings_sha256=np.array(summary["settings_sha256"]),
        )
        save_settings(r.settings, out / "settings.toml")
        return [npz, write_json(out / "summary.json", summary), out / "settings.toml"]


def _warn_if_not_hurwitz(s: Settings) -> None:
    """One line on stderr when the observer gains are not Hurwitz (exact Routh table, eq. (22)).

    A warning, not an error: the paper preset's printed gains are not Hurwitz, and simulating
    them is how their divergence is shown; the exit status then says what the run did.
    """
    if s.observer.k is None:
        return  # placed poles are validated into the left half-plane
    from .analysis.stability import rational, routh

    rt = routh([1] + [rational(v) for v in s.observer.k])
    if not rt.hurwitz:
        where = f"{rt.rhp_roots} roots with Re > 0" if rt.rhp_roots else "roots on the imaginary axis"
        print(
            f"flexarm: warning: observer.k = {list(s.observer.k)} is not Hurwitz ({where}): the observer error "
            "grows; give observer.poles to place a Hurwitz set (`flexarm stability` shows the table)",
            file=sys.stderr,
        )


def cmd_simulate(args: argparse.Namespace) -> int:
    """``flexarm simulate``: one run, its files and a one-line report (or the summary as JSON).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0 reached t_final, 1 diverged, 3 the integrator failed.
    """
    from .outputs import prepare_folder
    from .simulation.simulation import simulate
    from .simulation.summary import summarise

    s = settings_from_args(args)
    least = None
    if args.start_voltage:  # before the run: a bound that cannot be had costs no run and leaves no files
        from .analysis.planning import least_start_voltage, startup_yardstick
        from .simulation.summary import SETTLE_S

        least = least_start_voltage(s, SETTLE_S)
    out = prepare_folder(args.out, files=RUN_FILES)  # before the run: a set of files is all old or all new
    r = simulate(s, verify=args.verify)
    _warn_if_not_hurwitz(s)  # after the run, so that a user error before it stays one line
    summary = summarise(r)
    if args.start_voltage:
        # a run that left its limits has no start-up to compare: its peak is the blow-up's
        peak = summary["startup_peak_v"] if r.status == "ok" else None
        summary["startup"] = startup_yardstick(s, peak, SETTLE_S, least)
    written = write_run(out, r, summary)
    if args.json:
        print(to_json(summary))
    else:
        check = ""
        if r.verification:
            check = f"; verify ({r.verification['rerun']}): max |dy| = {_g(r.verification['max_abs_dy'], ' rad')}"
            fast = r.verification.get("c_fast_path")
            if fast:
                check += f", C fast path ({fast['method']}): max |dy| = {_g(fast['max_abs_dy'], ' rad')}"
        if args.start_voltage:
            start = summary["startup"]
            ratio = start["startup_peak_over_least"]
            check += f"; start-up peak = {_g(summary['startup_peak_v'], ' V')}" + (
                f", {ratio:.2f}x the least start voltage ({start['least_start_voltage']:.0f} V)"
                if ratio is not None
                else ""
            )
        print(
            f"{s.preset}: {r.status}: {r.message}; RMS(e) after 5 s = {_g(summary['rms_error_after_5s'], ' rad')}, "
            f"max |v| = {_g(summary['max_abs_v'], ' V')}{check}; wrote {', '.join(str(p) for p in written)}"
        )
    return EXIT_STATUS[r.status]


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``flexarm reproduce``: Figures 4-12 and report.md for every preset (or those chosen).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For --set preset=... (use --preset) or --jobs < 1.
    """
    import time

    from .report.reproduce import reproduce

    presets = args.preset or None
    pairs = dict(parse_override(text) for text in args.overrides)
    if "preset" in pairs:
        raise SettingsError("reproduce runs every preset: choose them with --preset NAME, not --set preset=...")
    if args.jobs is not None and args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be >= 1 (1 runs everything in this process)")
    wall = time.perf_counter()
    report = reproduce(Path(args.out), presets, pairs, jobs=args.jobs, progress=not args.json and sys.stderr.isatty())
    wall = time.perf_counter() - wall
    if args.json:
        import json

        from .settings import PRESETS

        runs = {}
        for name in presets or list(PRESETS):
            summaries = json.loads((report.parent / name / "summary.json").read_text())
            runs[name] = {
                label: {k: sm[k] for k in ("status", "t_end", "rms_error_after_5s", "message")}
                for label, sm in summaries.items()
            }
        print(to_json({"report": str(report), "wall_s": wall, "runs": runs}))
    else:
        print(f"wrote {report} and the figures beside it ({wall:.1f} s)")
    return 0


def cmd_stability(args: argparse.Namespace) -> int:
    """``flexarm stability``: the certificate, optionally the search, the bound and the tighter bound.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.
    """
    from .analysis.stability import certificate, search_feasible

    s = settings_from_args(args)
    if args.q is not None:
        s = apply_overrides(s, {"stability.q": args.q})  # validated like the setting it stands for
    cert = certificate(s, q=args.q, optimise_q=args.q_opt)
    data = cert.to_dict()
    if args.search:
        data["search"] = search_feasible(s)
    r = None
    if args.bound or args.tighter:
        from .simulation.simulation import simulate

        r = simulate(s)
    if args.bound and r is not None:
        from .analysis.stability import ultimate_bound

        extra = ultimate_bound(cert, r)
        data["D"], data["bound"] = extra["D"], extra["bound"]
        data["bound_detail"] = extra | {"simulation": r.message}
    if args.tighter and r is not None:
        from .analysis.stability import tighter_bound

        data["tighter_bound"] = tighter_bound(r) | {"simulation": r.message}
    if args.json:
        print(to_json(data))
        return 0
    print(f"observer gains k = {tuple(data['observer_gains'])} (exact {data['observer_gains_exact']})")
    print(f"  Routh first column: {data['routh_first_column']}")
    print(
        f"  Hurwitz: {data['hurwitz']} ({data['rhp_roots']} roots with Re > 0); margin max Re = "
        f"{data['stability_margin']:.6g}"
    )
    print(f"  Hurwitz conditions: {'; '.join(data['hurwitz_conditions'])}")
    print(f"  minors at k: {data['hurwitz_minors']}")
    print(
        f"Lyapunov A^T P + P A = -{data['q']:g} I: residual {data['lyapunov_residual']:.2e}, "
        f"P > 0 (Sylvester, exact): {data['P_positive_definite']}, lambda(P) in "
        f"[{data['lambda_min_P']:.6g}, {data['lambda_max_P']:.6g}], ||P|| = {data['norm_P']:.6g}"
    )
    print(f"  P exact: {'none (singular Lyapunov equation)' if data['P_exact'] is None else data['P_exact']}")
    print(f"  Sylvester minors (exact): {data['sylvester_minors']}")
    # a term that rests on a failing premise has no number (None): print '-' for it
    print(
        "Theorem 1: C = min{"
        + ", ".join(f"{k}: {_g(v)}" for k, v in data["C_terms"].items())
        + "} = "
        + (_g(data["C"]) if data["C"] is not None else f"- (not computed: {', '.join(data['failing_premises'])} fail)")
    )
    for name, pr in data["premises"].items():
        print(f"  premise {name}: {'holds' if pr['holds'] else 'FAILS'} ({pr['detail']})")
    if args.search:
        b = data["search"]["best"]
        print(f"search over Q = q I and poles all at -p: feasible = {data['search']['feasible']}; best: {b}")
        if data["search"]["failing_premises"]:
            print(f"  no gains make Theorem 1 cover this loop: {', '.join(data['search']['failing_premises'])} fail")
    if args.bound:
        d = data["bound_detail"]
        if d["bound"] is None:
            print(
                f"no bound: {d['reason']}; observed max |z1| over the second half = "
                f"{_g(d['observed_max_abs_z1_second_half'])} ({d['simulation']})"
            )
        else:
            print(
                f"D = {d['D']:.6g} (h_bar = {d['h_bar']:g}, eps = "
                f"{[round(f['eps'], 6) for f in d['fits'].values()]}); bound sqrt(2D/C) = {d['bound']:.6g}; "
                f"observed max |z1| over the second half = {_g(d['observed_max_abs_z1_second_half'])} "
                f"({d['simulation']})"
            )
    if args.tighter:
        tb = data["tighter_bound"]
        if tb["bound"] is None:
            print(f"no peak-to-peak bound: {tb['reason']}")
        else:
            t0, t1 = tb["window"]
            print(
                f"peak-to-peak bound (a posteriori, from the magnitudes of d, q, f over [{t0:g}, {t1:g}] s): "
                f"|z1| <= {tb['bound']:.4g} rad against an observed max {tb['observed_max_abs_z1']:.4g} rad "
                f"({tb['conservatism']:.3g}x; pointwise along the run: "
                f"{'holds' if tb['pointwise_holds'] else 'FAILS'}); "
                f"from the observer's model error: {_g(tb['bound_from_model_error'], ' rad')}; "
                f"quadratic V with optimised Young weights: {tb['bound_quadratic']:.4g} rad ({tb['simulation']})"
            )
    print(data["message"])
    return 0


def cmd_audit(args: argparse.Namespace) -> int:
    """``flexarm audit``: each computable claim of the paper and a verdict, as a table or JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.
    """
    from .analysis.audit import audit, format_table

    rows = audit(settings_from_args(args))
    print(to_json([r.to_dict() for r in rows]) if args.json else format_table(rows))
    return 0


def cmd_start_voltage(args: argparse.Namespace) -> int:
    """``flexarm start-voltage``: the bounds on the least peak |u| that joins y_r by each time.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For a join time or an interval count out of range.
    """
    from .analysis.planning import minimum_peak_voltage, peak_input_lower_bound, sine_voltage

    s = settings_from_args(args)
    for t_join in args.t_join:
        if not (np.isfinite(t_join) and 0 < t_join <= MAX_JOIN_S):
            raise SettingsError(f"--t-join {t_join}: must be a time in (0, {MAX_JOIN_S:g}] [s]")
    if not 1 <= args.intervals <= MAX_INTERVALS:
        raise SettingsError(f"--intervals {args.intervals}: must be a whole number in [1, {MAX_INTERVALS}]")
    steady = sine_voltage(s)
    rows = []
    for t in args.t_join:
        pc = minimum_peak_voltage(s, t, args.intervals)["peak_voltage"]
        lb = peak_input_lower_bound(s, t)
        # least_peak_voltage keeps its meaning (the piecewise-constant optimum); the bounds are new keys
        rows.append(
            {
                "t_join": t,
                "least_peak_voltage": pc,
                "peak_u_lower_bound": lb["peak_u_lower_bound"],
                "peak_v_lower_bound": lb["peak_v_lower_bound"],
                "gap": 1.0 - lb["peak_u_lower_bound"] / pc,
            }
        )
    if args.json:
        print(to_json({"steady_reference_voltage": steady, "rows": rows}))
        return 0
    print(
        f"peak |u| [V] (u = DZ(v), the plant's input) that brings the arm from initial.x = {list(s.initial.x)} onto "
        f"y_r by t_join: a certified lower bound for every input (dual of the problem, gravity as a bounded "
        f"unknown) and the least peak over piecewise-constant inputs ({args.intervals} intervals, RK4, IPOPT: at or "
        f"above the true least peak); |v| must reach the last column. Following y_r afterwards needs {steady:.4g} V"
    )
    print(
        "| t_join [s] | lower bound on max \\|u\\| [V] | least max \\|u\\|, piecewise-constant [V] | gap | "
        "lower bound on max \\|v\\| [V] |\n|---|---|---|---|---|"
    )
    for row in rows:
        print(
            f"| {row['t_join']:g} | {row['peak_u_lower_bound']:.4g} | {row['least_peak_voltage']:.4g} | "
            f"{100 * row['gap']:.2g} % | {row['peak_v_lower_bound']:.4g} |"
        )
    return 0


def cmd_plan_reference(args: argparse.Namespace) -> int:
    """``flexarm plan-reference``: the join polynomial of least peak voltage, as TOML (or JSON).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For a join time or a point count out of range.
    """
    from .analysis.planning import minimum_peak_voltage, peak_input_lower_bound, plan_join

    s = settings_from_args(args)
    lo, hi = JOIN_TIME_RANGE  # the range of reference.join_time, which it plans
    if not (np.isfinite(args.join_time) and lo <= args.join_time <= hi):
        raise SettingsError(f"--join-time {args.join_time}: must be a time in [{lo:g}, {hi:g}] [s]")
    if not 10 <= args.points <= MAX_POINTS:
        raise SettingsError(f"--points {args.points}: must be a whole number in [10, {MAX_POINTS}]")
    plan = plan_join(s, args.join_time, args.points)
    pc = minimum_peak_voltage(s, args.join_time)["peak_voltage"]
    # kept for compatibility: the piecewise-constant optimum, an estimate from above, not a bound for any input
    plan["least_peak_voltage_any_input"] = pc
    plan["least_peak_u_piecewise_constant"] = pc
    plan["peak_u_lower_bound"] = peak_input_lower_bound(s, args.join_time)["peak_u_lower_bound"]
    if args.json:
        print(to_json(plan))
        return 0
    print(
        f"# join at T = {args.join_time:g} s: max |u*| = {plan['grid_peak_voltage']:.4g} V (no input whatever "
        f"brings the arm from initial.x onto the sine by then with peak |u| below {plan['peak_u_lower_bound']:.4g} V; "
        f"the best piecewise-constant one needs {pc:.4g} V)"
    )
    coeffs = ", ".join(repr(c) for c in plan["join_coefficients"])
    print(f"[reference]\ntransition_rate = 0.0\njoin_time = {args.join_time!r}\njoin_coefficients = [{coeffs}]")
    return 0


def cmd_codegen(args: argparse.Namespace) -> int:
    """``flexarm codegen``: write a self-contained C folder, or with --check compare one with a fresh generation.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0, or 1 when --check finds stale files.

    Raises
    ------
    SettingsError
        For --check on a folder that does not exist, an --out that cannot be written, a bad
        --config or --set, --name or --specialize without settings.
    """
    from .codegen.codegen import BUILDS, check, generate
    from .outputs import prepare_folder

    custom = args.config is not None or bool(args.overrides)
    if args.name is not None and not custom:
        raise SettingsError(f"--name {args.name}: names the user's settings; give --config FILE or --set K=V too")
    if args.specialize and not custom:
        raise SettingsError("--specialize folds one setting's p into the code: give --config FILE or --set K=V")
    settings = settings_from_args(args) if custom else None
    if custom:
        from .codegen.codegen import param_sets

        param_sets(settings, args.name)  # a bad --name before any folder is made
    if args.check and (custom or args.specialize):
        raise SettingsError("--check reads the folder's own settings (settings_<name>.toml): drop --config/--set")
    out = Path(args.out) if args.check else prepare_folder(args.out)
    if args.check and not out.is_dir():
        raise SettingsError(f"--out {str(out)!r}: no such folder to check (the committed C is in generated/)")
    reals = tuple(args.real) if args.real else tuple(BUILDS)
    if args.check:
        stale = check(out, reals)
        if stale:
            print(
                f"flexarm: error: {out} is stale: {', '.join(stale)} differ from a fresh generation; "
                "run `flexarm codegen` and commit",
                file=sys.stderr,
            )
            return 1
        print(f"{out}: up to date")
        return 0
    written = generate(out, reals, settings, args.name)
    if args.specialize:
        from .codegen.specialize import generate_specialized

        written += generate_specialized(out, settings, args.name)
    for path in written:
        print(f"wrote {path}")
    return 0


def _verdict(passed) -> str:
    return {True: "PASS", False: "FAIL", None: "N/A "}[passed]


def _check_line(c: dict) -> str:
    """One line of measurements for a validate-c check."""
    name = c["check"]
    if name == "tier1_sizes" and "casadi_real_size" in c:
        return f"casadi_real {c['casadi_real_size']} bytes, casadi_int {c['casadi_int_size']} bytes"
    if name == "tier2_functions" and "functions" in c:
        same = sum(r["bit_identical"] for r in c["functions"].values())
        worst = max(r["max_rel_error"] for r in c["functions"].values())
        return f"{same}/{len(c['functions'])} functions bit-identical, max rel error {worst:.3g}"
    if name.startswith(("tier3", "tier4")) and "table" in c:
        rows = ", ".join(f"{r['dt']:g}: {r['max_abs_error']:.3g}" for r in c["table"] if "max_abs_error" in r)
        tail = f", order {c['order']:.3g}" if "order" in c else ""
        tail += f", max |dy| / dt {c['error_constant']:.3g} rad/s" if "error_constant" in c else ""
        return f"max |dy| at dt {rows}{tail}" if rows else ""
    if name.startswith("sil_vs_python") and "max_abs_dy" in c:
        same = (
            "bit for bit" if c["bit_identical"] else f"max |dy| {c['max_abs_dy']:.3g} rad, |dv| {c['max_abs_dv']:.3g} V"
        )
        return f"C SIL against simulate, Ts = {c['Ts']:g} s, {c['samples']} samples: {same}"
    if name.startswith("specialized") and "max_rel_difference" in c:
        same = "bit for bit" if c["bit_identical"] else f"max rel difference {c['max_rel_difference']:.3g}"
        return (
            f"specialised against generic at {c['n_points']} samples: {same}; {c['kept_states']} states kept, "
            f"{c['dropped_states']} dropped"
        )
    if name.startswith("spec_rollout") and "n_rhs" in c:
        methods = {"spec_rollout_adams": "Adams-Bashforth-Moulton PECE", "spec_rollout_dop853": "Dormand-Prince 8(5,3)"}
        method = methods.get(name.split("[")[0], "Dormand-Prince 5(4)")
        return (
            f"{method} against cvodes: max |dy| {c['max_abs_error']:.3g} rad with {c['n_rhs']} RHS "
            f"evaluations ({c['n_accept']} steps, {c['n_reject']} rejected), {1e3 * c['s_per_run']:.3g} ms per run"
        )
    if name.startswith("float_vs_double") and "max_abs_dy" in c:
        d, f = c["double"], c["float"]
        return (
            f"max |y_f - y_d| {c['max_abs_dy']:.3g} rad; RMS e double {d['rms_error_after_5s']:.4g}, float "
            f"{f['rms_error_after_5s']:.4g} ({100 * c['rms_relative_difference']:.2g} %); max e double "
            f"{d['max_abs_error_after_5s']:.4g}, float {f['max_abs_error_after_5s']:.4g}; "
            f"from {c['v_window_start']:g} s "
            f"max |v| double {c['max_abs_v_double']:.4g} V, float {c['max_abs_v_float']:.4g} V, RMS |v_f - v_d| "
            f"{c['rms_v_difference']:.4g} V ({100 * c['rms_v_difference_over_max_v']:.3g} % of max |v|; float "
            f"inputs alone {c['rms_v_difference_float_inputs']:.4g} V)"
        )
    if name.startswith("sil_sample_period") and "rows" in c:
        enc = "; ".join(
            f"2^{e['bits']} counts: "
            + (
                f"{e['largest_Ts']:.3g} s"
                if e["largest_Ts"]
                else f"none (RMS e >= {min(r['rms_error_after_5s'] for r in e['rows']):.3g} rad)"
            )
            for e in c["encoders"]
        )
        noise = ", ".join(f"{n['noise']:g} rad: {'met' if n['targets_met'] else 'missed'}" for n in c["noise"])
        largest = f"{c['largest_Ts']:.3g} s" if c["largest_Ts"] else "none"
        return f"largest Ts meeting the targets: exact y {largest}; {enc}; noise at Ts = 2.5e-4 s: {noise}"
    return ""


def cmd_validate_c(args: argparse.Namespace) -> int:
    """``flexarm validate-c``: compile the generated C and run every check.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0 when every applicable check passes, 1 otherwise.

    Raises
    ------
    SettingsError
        For a --src that is not a folder, or a bad --config or --set.
    """
    from .codegen.validate_c import validate

    custom = args.config is not None or bool(args.overrides)
    src = Path(args.src)
    if not src.is_dir():
        raise SettingsError(f"--src {str(src)!r}: no such folder (write one with `flexarm codegen --out {src}`)")
    result = validate(src, settings=settings_from_args(args) if custom else None, name=args.name)
    if args.json:
        print(to_json(result.to_dict()))
    else:
        for c in result.checks:
            line = _check_line(c)
            print(f"{_verdict(c['passed'])} {c['check']}: {line}" if line else f"{_verdict(c['passed'])} {c['check']}")
            if c["passed"] is not True and c["reason"]:
                print(f"     {c['reason']}")
        print(
            f"validate-c: {result.n_passed} passed, {result.n_failed} failed, "
            f"{result.n_not_applicable} not applicable: {'PASSED' if result.passed else 'FAILED'}"
        )
    return 0 if result.passed else 1


def _progress_bar(total: int, enabled: bool, what: str, unit: str = "sample"):
    """A tqdm bar on stderr when it is a terminal and output is not JSON; else nothing."""
    if not (enabled and sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=what, unit=unit, file=sys.stderr, leave=False)


class _Progress:
    """``progress(done, total)`` for a long job, moving a bar (:func:`_progress_bar`) if there is one."""

    def __init__(self, total: int, enabled: bool, what: str, unit: str = "sample"):
        self.bar = _progress_bar(total, enabled, what, unit)
        self.done = 0

    def __call__(self, k: int, n: int) -> None:
        if self.bar is not None:
            self.bar.update(k - self.done)
            self.done = k

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _check_workers(args: argparse.Namespace) -> None:
    """--workers within [1, 256] (montecarlo, tune)."""
    if args.workers is not None and not (1 <= args.workers <= 256):
        raise SettingsError(f"--workers {args.workers}: must be a whole number in [1, 256]")


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """``flexarm montecarlo``: a robustness study (or, with --sample, one sample's row).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0; 3 when a worker died (rerun with --resume); 4 when some samples
        are error rows (they raised or ran out of time, and have no verdict).

    Raises
    ------
    SettingsError
        For --workers out of range or a bad setting.
    """
    from .simulation.montecarlo import StudyStopped, draw, run_sample, run_study, study_base

    s = settings_from_args(args)
    cli = {
        "montecarlo.n": args.n,
        "montecarlo.spread": args.spread,
        "montecarlo.seed": args.seed,
        "montecarlo.timeout_per_sample": args.timeout_per_sample,
    }
    s = apply_overrides(s, {k: v for k, v in cli.items() if v is not None})
    _check_workers(args)
    if args.sample is not None:
        if args.resume:
            raise SettingsError("--sample with --resume: --sample reruns one sample alone and writes nothing; drop one")
        base = study_base(s)
        draw(base, args.sample)  # refuses an index out of range
        rows = None
        if args.backend == "c":  # the row a C study has (else, said in one line, the Python path's)
            from .simulation.c_backend import sample_rows

            rows = sample_rows(base, [args.sample], 1)
        row, wall = next(rows)[:2] if rows is not None else run_sample(base, args.sample)
        print(to_json(row | {"wall_s": wall}))
        return 0
    progress = _Progress(s.montecarlo.n, not args.json, "montecarlo")
    try:
        study = run_study(
            s,
            args.out,
            workers=args.workers or 1,
            scheduler=args.scheduler,
            resume=args.resume,
            progress=progress,
            overwrite=args.overwrite,
            backend=args.backend,
        )
    except StudyStopped as exc:
        print(f"flexarm: {exc}", file=sys.stderr)
        return 3
    finally:
        progress.close()
    sm = study.summary
    if args.json:
        print(to_json(sm))
    else:
        targets = (
            f"RMS e <= {sm['targets']['rms_error_max_rad']:g} rad and max |e| <= "
            f"{sm['targets']['max_abs_error_max_rad']:g} rad after {sm['targets']['after_s']:g} s"
        )
        if sm["success_rate"] is None:
            rate = f"no sample has a verdict ({targets})"
        else:
            lo, hi = sm["success_rate_wilson_95"]
            rate = (
                f"{sm['tracks']} of {sm['n_with_verdict']} samples with a verdict track ({targets}): "
                f"{100 * sm['success_rate']:.1f} % (95 % Wilson {100 * lo:.1f}-{100 * hi:.1f} %)"
            )
        ran = f" on the C fast path ({sm['c_method']})" if sm.get("c_method") else ""
        print(
            f"{rate}; {sm['errors']} of {sm['n']} samples are error rows; statuses {sm['status_counts']}; "
            f"most correlated with failure: {sm['most_correlated_with_failure']}; "
            f"{study.samples_per_s:.3g} samples/s{ran}; wrote {study.out}"
        )
    if sm["errors"]:
        print(
            f"flexarm: {sm['errors']} of {sm['n']} samples raised or ran out of time (status error in samples.csv): "
            "they have no verdict; see their messages",
            file=sys.stderr,
        )
        return EXIT_SAMPLE_ERRORS
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    """``flexarm identify``: a probe on the arm (simulated, or a bench record) and the fitted nominal model.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For a bad setting or record.
    """
    import math

    from .formulas import unit_chain_input_gain
    from .outputs import folder_lock, prepare_folder, write_json
    from .report.figures import plot_probe_fit
    from .settings import save_settings, settings_hash
    from .simulation.identification import MISFIT, identify, read_record, run_probe, write_record

    s = settings_from_args(args)
    files = ("probe.csv", "identified.toml", "identification.json", "probe.png", ".flexarm.lock")
    bench = read_record(args.record, s.probe.hold) if args.record else None  # a bad record leaves no folder
    out = prepare_folder(args.out, files=files)  # before the work: the set is all old or all new
    record = bench if bench is not None else run_probe(s)
    result = identify(s, record)
    # design constants the user set (not the prior's b) stay: say so, they do not follow the fit
    fitted = result.settings
    kept = {
        key: value
        for key, value in (
            ("controller.nominal_b", fitted.controller.nominal_b),
            ("observer.input_gain", fitted.observer.input_gain),
        )
        if not math.isclose(value, result.input_gain, rel_tol=1e-12)
    }
    with folder_lock(out):
        written = [] if args.record else [write_record(record, out / "probe.csv")]
        save_settings(result.settings, out / "identified.toml")
        summary = result.to_dict() | {
            "record": str(args.record) if args.record else "simulated on arm.* with sensor.*",
            "samples": len(record.y),
            "hold_s": s.probe.hold,
            "settings_sha256": settings_hash(result.settings),
            "kept_design_constants": kept,
        }
        written += [out / "identified.toml", write_json(out / "identification.json", summary)]
        written.append(plot_probe_fit(record, result.fitted, out / "probe.png"))
    if args.json:
        print(to_json(summary))
        return 0
    if result.misfit > MISFIT:
        print(
            f"note: the fit misses y by {result.misfit:.3g} times the sensor's RMS ({result.residual_rms:.3g} rad): "
            "the model does not explain this record (a reversed actuator with probe.signs = 'known'? another arm, "
            "unmodelled dynamics?); check probe.png before using identified.toml"
        )
    if kept:
        print(
            f"note: {', '.join(f'{k} = {v:.5g}' for k, v in kept.items())} kept as set (not the prior's b, so they do "
            f"not follow the fit's b = {result.input_gain:.5g}; --set them to it to use the fitted gain)"
        )
    print(
        f"fitted the nominal model to {len(record.y)} samples ({record.t[-1] + s.probe.hold:g} s): residual RMS "
        f"{result.residual_rms:.3g} rad (the sensor alone: {result.noise_rms:.3g}); sensor offset {result.offset:.3g} "
        f"rad; input gain b = {result.input_gain:.5g} (+-{100 * result.input_gain_relative_std:.2g} %, prior "
        f"{unit_chain_input_gain(**{k: s.nominal_value(k) for k in ('Kt', 'K', 'J1', 'J2', 'N', 'L')}):.5g}); the "
        f"nominal model and the design constants that follow it are in {out / 'identified.toml'} (use it with "
        f"--config); wrote {', '.join(str(f) for f in written)}"
    )
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """``flexarm tune``: a design search against a robust objective (:mod:`flexarm_sym.analysis.tune`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For a bad option or setting, or a folder that holds another study.
    """
    from .analysis.tune import run_tune

    s = settings_from_args(args)
    _check_workers(args)
    if args.backend == "c":
        from .simulation.c_backend import unsupported

        why = unsupported(s)  # what tune varies (the design) does not change it
        if why is not None:
            print(f"flexarm: {why}: tune scores its scenarios on the Python path instead", file=sys.stderr)
    progress = _Progress(max(args.trials, 1), not args.json, "tune", unit="trial")
    try:
        r = run_tune(
            s,
            args.out,
            trials=args.trials,
            seed=args.seed,
            workers=args.workers or 1,
            scheduler=args.scheduler,
            resume=args.resume,
            quick=args.quick,
            batch=args.batch,
            keep=args.keep or (),
            spread=args.spread,
            n_arms=args.arms,
            command=" ".join(["flexarm", *sys.argv[1:]]) if sys.argv[1:2] == ["tune"] else "flexarm tune",
            progress=progress,
            overwrite=args.overwrite,
            backend=args.backend,
        )
    finally:
        progress.close()
    if args.json:
        print(
            to_json(
                {
                    "best_objective": r.best_objective,
                    "baseline_objective": r.baseline_objective,
                    "n_trials": r.n_trials,
                    "best_params": r.best_params,
                    "out": str(r.out),
                }
            )
        )
    else:
        print(
            f"best objective {r.best_objective:.4g} (starting settings {r.baseline_objective:.4g}) after "
            f"{r.n_trials} trials in {r.wall_s:.0f} s; wrote {r.out}/best.toml, trials.csv, summary.json, "
            "convergence.png"
        )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the command, the error, where to look) and status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def one_line(exc: BaseException) -> str:
    """An error's message on one line: solver and compiler texts keep their last informative line.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str
        Its message, whitespace collapsed (IPOPT's return status named).
    """
    text = str(exc)
    if "return_status is" in text:  # IPOPT through CasADi's Opti: say how it ended
        head = text.split(" (", 1)[0]
        status = text.split("return_status is", 1)[1].split()[0].strip("'\")(;")
        hint = text.rsplit("); ", 1)[1] if "); " in text else ""
        return f"{head}: IPOPT ended with {status}" + (f"; {' '.join(hint.split())}" if hint else "")
    return " ".join(text.split())


def cmd_c_cost(args: argparse.Namespace) -> int:
    """``flexarm c-cost``: .text, worst-case stack and ns per step at -Os and -O2.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        For a --src without flexarm.c, or an --out that cannot be written.
    """
    import tempfile

    from .codegen.c_cost import cost
    from .outputs import prepare_file, write_text

    target = prepare_file(args.out) if args.out is not None else None  # before minutes of measuring
    src = Path(args.src)
    if not (src / "flexarm.c").is_file():
        raise SettingsError(f"--src {str(src)!r}: no flexarm.c there (write a folder with `flexarm codegen --out DIR`)")
    with tempfile.TemporaryDirectory() as tmp:
        result = cost(src, Path(tmp))
    if target is not None:
        write_text(target, to_json(result) + "\n")
    if args.json:
        print(to_json(result))
    else:
        print(f"{result['cpu']} ({result['machine']}), {result['gcc']}")
        for opt, r in result["levels"].items():
            tm = r["timing"]
            parts = [
                f"{root}: .text {r[root]['text_bytes']} B, stack {r[root]['stack_bytes']} B"
                for root in result["entry_points"]
            ]
            print(
                f"{opt}: " + "; ".join(parts) + f"; ns per call: ctrl_step {tm['ctrl_step_ns']:.0f}, "
                f"closed_loop (RHS) {tm['closed_loop_ns']:.0f}, rk4_step {tm['rk4_step_ns']:.0f}"
            )
            if "specialized" in r:
                sp = r["specialized"]
                print(
                    f"{opt} specialised: flexarm_spec_ctrl_step .text {sp['flexarm_spec_ctrl_step']['text_bytes']} B, "
                    f"stack {sp['flexarm_spec_ctrl_step']['stack_bytes']} B; ns per step "
                    f"{sp['timing']['spec_ctrl_step_ns']:.0f} against the generic {sp['timing']['ctrl_step_ns']:.0f} "
                    f"in the same run (max |dv| {sp['timing']['max_abs_dv']:.3g} V)"
                )
                ro = sp["rollout"]
                print(
                    f"{opt} C fast path (Dormand-Prince 5(4), rtol {ro['rtol']:g}): {1e3 * ro['s_per_run']:.3g} ms per "
                    f"{ro['t_final']:g}-s run, {ro['n_rhs']} RHS evaluations ({ro['ns_per_rhs']:.0f} ns each)"
                )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """``flexarm bench``: every way of simulating the designed preset, timed at the same accuracy.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0.

    Raises
    ------
    SettingsError
        Without numba and control, or for --repeat < 3.
    """
    from .report.bench import format_table, main_log, run

    try:
        import control  # noqa: F401
        import numba  # noqa: F401
    except ImportError as exc:
        raise SettingsError(f'flexarm bench needs numba and control ({exc}): pip install -e ".[bench]"') from None
    if not 3 <= args.repeat <= 100:
        raise SettingsError(f"--repeat {args.repeat}: must be in [3, 100] (each time is the median of the runs)")
    report = run(
        quick=args.quick,
        repeat=args.repeat,
        src=args.src,
        log=None if args.json or not sys.stderr.isatty() else main_log,
    )
    print(to_json(report.to_dict()) if args.json else format_table(report))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``flexarm`` argument parser with every subcommand.

    Returns
    -------
    argparse.ArgumentParser
        Usage errors are one line and exit status 2.
    """
    parser = _Parser(prog="flexarm", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"flexarm_sym {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("simulate", help="simulate the closed loop, write trajectory.npz and summary.json")
    _settings_args(p)
    p.add_argument("--out", default="out/simulate", metavar="DIR")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--verify",
        action="store_true",
        help="rerun with tolerances / 10 (or half the fixed step) and report max |dy| in summary.json",
    )
    p.add_argument(
        "--start-voltage",
        action="store_true",
        help="add the least start voltage by 5 s (flexarm start-voltage's bound) and the start-up peak over it",
    )
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("reproduce", help="Figures 4-12 and report.md for every preset")
    p.add_argument("--out", default="out/reproduce", metavar="DIR")
    p.add_argument(
        "--preset", action="append", choices=list(PRESETS), help="only this preset (repeatable; default all)"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        metavar="SECTION.KEY=VALUE",
        action="append",
        default=[],
        help="override a setting in every preset, e.g. --set simulation.t_final=5",
    )
    p.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="worker processes (default: one per core; 1 runs everything in this process)",
    )
    p.add_argument("--json", action="store_true", help="print what was written as JSON (and no progress bars)")
    p.set_defaults(func=cmd_reproduce)
    p = sub.add_parser("stability", help="the stability certificate: Hurwitz, P, Theorem 1's constants")
    _settings_args(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--q", type=float, help="Q = q I (default stability.q)")
    g.add_argument("--q-opt", action="store_true", help="choose q to maximise C")
    p.add_argument("--search", action="store_true", help="also search poles all at -p and q for C > 0")
    p.add_argument(
        "--bound",
        action="store_true",
        help="simulate, fit theta* and eps by minimax, and report D and the bound sqrt(2D/C)",
    )
    p.add_argument(
        "--tighter",
        action="store_true",
        help="simulate and report the a-posteriori peak-to-peak bound on |z1| (stability.tighter_bound)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_stability)
    p = sub.add_parser("audit", help="each computable claim of the paper and a verdict")
    _settings_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_audit)
    p = sub.add_parser(
        "start-voltage",
        help="bounds on the least peak |u| (dead-zone output) with which the arm "
        "can join y_r by a time: a certified lower bound and the piecewise-constant optimum",
    )
    _settings_args(p)
    p.add_argument(
        "--t-join",
        type=float,
        nargs="+",
        default=[3.0, 4.0, 5.0, 8.0],
        metavar="T",
        help="join times [s] (default 3 4 5 8)",
    )
    p.add_argument(
        "--intervals", type=int, default=200, help="intervals of the piecewise-constant optimum (default 200)"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_start_voltage)
    p = sub.add_parser("plan-reference", help="choose the join polynomial of y_r for the least peak voltage")
    _settings_args(p)
    p.add_argument("--join-time", type=float, default=5.0, metavar="T", help="join the sine at t = T [s] (default 5)")
    p.add_argument("--points", type=int, default=400, help="grid points on [0, T] (default 400)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plan_reference)
    p = sub.add_parser("montecarlo", help="a robustness study: plants drawn within +-S of the configured arm")
    _settings_args(p)
    p.add_argument("--n", type=int, help="number of samples (montecarlo.n)")
    p.add_argument("--spread", type=float, metavar="S", help="relative half-width of the draws (montecarlo.spread)")
    p.add_argument("--seed", type=int, metavar="K", help="seed (montecarlo.seed)")
    p.add_argument("--workers", type=int, metavar="W", help="parallel workers (default 1)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on Dask: 'local' starts a LocalCluster of W workers, tcp://host:port uses a running one",
    )
    p.add_argument(
        "--backend",
        choices=("python", "c"),
        default="python",
        help="c: the C fast path (integrator: montecarlo.c_method) on W threads in this process, or with "
        "--scheduler on the Dask workers, where the settings allow (docs/montecarlo.md)",
    )
    p.add_argument("--out", default="out/montecarlo", metavar="DIR")
    p.add_argument("--resume", action="store_true", help="complete the study in DIR without redoing its rows")
    p.add_argument(
        "--overwrite", action="store_true", help="remove the files of the study already in DIR and start afresh"
    )
    p.add_argument("--sample", type=int, metavar="I", help="run sample I alone and print its row")
    p.add_argument(
        "--timeout-per-sample",
        type=float,
        metavar="SECONDS",
        help="a sample still running after this is an error row (montecarlo.timeout_per_sample)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_montecarlo)
    p = sub.add_parser(
        "identify",
        help="fit the controller's nominal model to a probe on the arm (simulated, or --record from a bench)",
    )
    _settings_args(p)
    p.add_argument(
        "--record",
        metavar="CSV",
        help="a bench record (columns t,v,y: s, V, rad, every probe.hold); default: simulate the probe on arm.*",
    )
    p.add_argument("--out", default="out/identify", metavar="DIR")
    p.add_argument("--json", action="store_true", help="print identification.json")
    p.set_defaults(func=cmd_identify)
    p = sub.add_parser("tune", help="search the design against a robust objective (optuna CMA-ES); write best.toml")
    _settings_args(p)
    p.add_argument(
        "--trials", type=int, required=True, metavar="N", help="trials in all (a resumed study runs up to N)"
    )
    p.add_argument("--seed", type=int, required=True, metavar="S", help="the sampler's seed (same seed, same trials)")
    p.add_argument("--workers", type=int, metavar="W", help="parallel workers (default 1)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on Dask: 'local' starts a LocalCluster of W workers, tcp://host:port uses a running one",
    )
    p.add_argument(
        "--backend",
        choices=("python", "c"),
        default="python",
        help="c: each scenario on the C fast path where the settings allow (docs/montecarlo.md)",
    )
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true", help="continue the study in DIR (same settings and options)")
    p.add_argument("--overwrite", action="store_true", help="replace the tune study DIR holds (its files first)")
    p.add_argument("--quick", action="store_true", help="a small scenario set over 10 s (nominal and two arms)")
    p.add_argument("--batch", type=int, default=8, help="trials asked before their results are told (default 8)")
    p.add_argument("--keep", action="append", metavar="NAME", help="hold this searched parameter (repeatable)")
    p.add_argument("--spread", type=float, default=0.2, metavar="S", help="half-width of the drawn arms (default 0.2)")
    p.add_argument("--arms", type=int, default=6, help="drawn arms among the scenarios (default 6)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_tune)
    p = sub.add_parser(
        "codegen",
        help="write a self-contained C folder: the generated builds (flexarm.c, flexarm_f.c), the controller API, "
        "the SIL, tests, Makefile and CMakeLists.txt, and p for the presets or for --config / --set",
    )
    _settings_args(p)
    p.add_argument("--out", default="generated", metavar="DIR")
    p.add_argument("--name", metavar="NAME", help="the name of the --config/--set setting (default: custom)")
    p.add_argument(
        "--specialize",
        action="store_true",
        help="also write flexarm_spec.c: the controller with this setting's p folded in (then cse)",
    )
    p.add_argument(
        "--real",
        action="append",
        choices=["double", "float"],
        help="only this build (repeatable; default both): double = flexarm.c, float = flexarm_f.c",
    )
    p.add_argument("--check", action="store_true", help="exit 1 naming the stale files if DIR differs")
    p.set_defaults(func=cmd_codegen)
    p = sub.add_parser("bench", help="time every way of simulating the designed preset at the same accuracy")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--quick", action="store_true", help="1 s of the scenario instead of 20 s (a smoke test)")
    p.add_argument("--repeat", type=int, default=3, help="timed runs per contender, median reported (default 3)")
    p.add_argument(
        "--src",
        default=None,
        metavar="DIR",
        help="folder with the generated flexarm.c (default: the repository's generated/)",
    )
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser(
        "validate-c",
        help="compile the generated C and check it against the Python side "
        "(exit 0 when every applicable check passes, 1 otherwise)",
    )
    p.add_argument("--src", default="generated", metavar="DIR")
    _settings_args(p)
    p.add_argument("--name", metavar="NAME", help="the name of the --config/--set setting in the check names")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_validate_c)
    p = sub.add_parser("c-cost", help="the controller's .text, worst-case stack and ns per step at -Os and -O2")
    p.add_argument("--src", default="generated", metavar="DIR")
    p.add_argument("--out", metavar="FILE", help="also write the result as JSON (e.g. generated/cost.json)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_c_cost)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``flexarm`` on ``argv``: a user's mistake is one line on stderr and status 2.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The command's exit status (module docstring).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (SettingsError, DesignError, CodegenError, SimulationInputError) as exc:
        print(f"flexarm: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        import errno

        if exc.errno != errno.ENAMETOOLONG:
            raise
        # a path argument with a component over the file system's limit, wherever it is first used
        print(
            f"flexarm: error: {exc.filename!r}: a name in it is longer than the file system allows: shorten it",
            file=sys.stderr,
        )
        return 2


def _standard_streams() -> None:
    """Make stdin, stdout and stderr safe to use whatever the caller did to them.

    A closed descriptor 0, 1 or 2 (``2>&-``, some daemons) is opened on /dev/null, so that
    no file the run opens takes its number and receives its messages; a text stream that
    cannot encode a character (``PYTHONIOENCODING=ascii`` and a non-ASCII ``--out``) writes
    it as a backslash escape; stdout and stderr become :class:`_Resilient` streams.
    """
    import io
    import os

    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        if stream is None:  # Python found the descriptor closed at start-up
            stream = io.TextIOWrapper(open(fd, "wb", buffering=0, closefd=False), write_through=True)
        if isinstance(stream, io.TextIOWrapper):
            stream.reconfigure(errors="backslashreplace")
        setattr(sys, name, _Resilient(stream, fd))


class _Resilient:
    """A standard stream whose write and flush never raise.

    Once the stream fails (a closed pipe, ``| true``; a full device), what is written to it
    is lost, its descriptor is pointed at /dev/null (so that the interpreter's last flush
    fails no more), and the run goes on: its exit status says what the run did, not what
    became of its output. A failure other than a closed pipe is said once on stderr.
    """

    def __init__(self, stream, fd: int):
        self._stream = stream
        self._fd = fd
        self.lost: OSError | None = None

    def _fail(self, exc: OSError) -> None:
        import errno
        import os

        first = self.lost is None
        self.lost = exc
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._fd)
            os.close(null)
        except OSError:
            pass
        if first and exc.errno != errno.EPIPE and self._fd == 1:
            print(f"flexarm: warning: stdout lost ({exc.strerror or exc}); the files are written", file=sys.stderr)

    def write(self, text: str) -> int:
        if self.lost is None:
            try:
                return self._stream.write(text)
            except OSError as exc:
                self._fail(exc)
        return len(text)

    def flush(self) -> None:
        if self.lost is None:
            try:
                self._stream.flush()
            except OSError as exc:
                self._fail(exc)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def run() -> None:
    """The console entry point: :func:`main` with Ctrl-C (or SIGTERM) answered by one line.

    Exit status 130 for Ctrl-C, 143 for SIGTERM; a lost stdout or stderr does not change
    the status (:class:`_Resilient`).
    """
    import warnings

    from . import interrupt
    from .simulation.simulation import interrupted

    _standard_streams()
    interrupt.install()
    # numpy/scipy RuntimeWarnings (overflow on an absurd setting, a perturbed Lyapunov solve)
    # are not the user's business: the command reports what came of the computation
    warnings.simplefilter("ignore", RuntimeWarning)
    try:
        code = main()
    except (KeyboardInterrupt, RuntimeError) as exc:
        if not (interrupt.requested() or interrupted(exc)):
            raise
        interrupt.handled()
        print(interrupt.stop_message(), file=sys.stderr)
        code = interrupt.exit_status()
    sys.stdout.flush()
    sys.exit(code)


if __name__ == "__main__":
    run()
