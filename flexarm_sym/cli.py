"""The ``flexarm`` command line.

Exit status: 0 success; 1 a simulated loop diverged (or validate-c found a mismatch);
2 a user's mistake (bad setting, missing file, missing compiler), one line on stderr;
3 the integrator failed while the loop's state was within its limits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .errors import CodegenError, DesignError, SettingsError, SimulationInputError
from .outputs import to_json
from .settings import Settings, apply_overrides, load_settings, paper_settings, parse_override

EXIT_STATUS = {"ok": 0, "diverged": 1, "integrator_failed": 3}


def _settings_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML settings file (preset = ... plus overrides)")
    p.add_argument("--set", dest="overrides", metavar="SECTION.KEY=VALUE", action="append", default=[],
                   help="override one setting, e.g. --set controller.omega_n=300 or --set preset=designed")


def settings_from_args(args) -> Settings:
    """The settings a command works on: --config (or --set preset=NAME), then each --set in order.

    A file names its own base preset, so --set preset=NAME together with --config is
    refused rather than silently dropping one of them.
    """
    pairs = [parse_override(text) for text in args.overrides]
    presets = [v for k, v in pairs if k == "preset"]
    if presets and args.config:
        raise SettingsError(f"--set preset={presets[-1]} with --config {args.config}: the file names its own base "
                            "preset; write preset = ... in the file, or drop --config")
    s = load_settings(args.config) if args.config else paper_settings()
    if presets:
        s = apply_overrides(s, {"preset": presets[-1]})
    rest = {k: v for k, v in pairs if k != "preset"}
    return apply_overrides(s, rest) if rest else s


def _g(v, unit: str = "") -> str:
    """A number for a one-line report, or '-' when there is none."""
    return "-" if v is None else f"{v:.3g}{unit}"


def write_run(out: Path, r, summary: dict) -> list[Path]:
    """trajectory.npz, summary.json and settings.toml of one run, each written atomically."""
    from .outputs import write_json, write_npz
    from .settings import save_settings
    npz = write_npz(out / "trajectory.npz", t=r.t, X=r.X, state_names=np.array(r.state_names), y=r.signals["y"],
                    yr=r.signals["y_r"], v=r.signals["v"], u=r.signals["u"], p=r.p, p_names=np.array(r.p_names),
                    n_grid=np.array(r.n_grid))
    save_settings(r.settings, out / "settings.toml")
    return [npz, write_json(out / "summary.json", summary), out / "settings.toml"]


def cmd_simulate(args) -> int:
    from .outputs import prepare_folder
    from .simulation import simulate
    from .summary import summarise
    s = settings_from_args(args)
    out = prepare_folder(args.out)
    r = simulate(s, verify=args.verify)
    summary = summarise(r)
    written = write_run(out, r, summary)
    if args.json:
        print(to_json(summary))
    else:
        check = ""
        if r.verification:
            check = f"; verify ({r.verification['rerun']}): max |dy| = {_g(r.verification['max_abs_dy'], ' rad')}"
        print(f"{s.preset}: {r.status}: {r.message}; RMS(e) after 5 s = {_g(summary['rms_error_after_5s'], ' rad')}, "
              f"max |v| = {_g(summary['max_abs_v'], ' V')}{check}; wrote {', '.join(str(p) for p in written)}")
    return EXIT_STATUS[r.status]


def cmd_reproduce(args) -> int:
    import time

    from .reproduce import reproduce
    presets = args.preset or None
    pairs = dict(parse_override(text) for text in args.overrides)
    if "preset" in pairs:
        raise SettingsError("reproduce runs every preset: choose them with --preset NAME, not --set preset=...")
    if args.jobs is not None and args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be >= 1 (1 runs everything in this process)")
    wall = time.perf_counter()
    report = reproduce(Path(args.out), presets, pairs, jobs=args.jobs,
                       progress=not args.json and sys.stderr.isatty())
    wall = time.perf_counter() - wall
    if args.json:
        import json
        from .settings import PRESETS
        runs = {}
        for name in presets or list(PRESETS):
            summaries = json.loads((report.parent / name / "summary.json").read_text())
            runs[name] = {label: {k: sm[k] for k in ("status", "t_end", "rms_error_after_5s", "message")}
                          for label, sm in summaries.items()}
        print(to_json({"report": str(report), "wall_s": wall, "runs": runs}))
    else:
        print(f"wrote {report} and the figures beside it ({wall:.1f} s)")
    return 0


def cmd_stability(args) -> int:
    from .stability import certificate, search_feasible
    s = settings_from_args(args)
    cert = certificate(s, q=args.q, optimise_q=args.q_opt)
    data = dict(cert.data)
    if args.search:
        data["search"] = search_feasible(s)
    if args.bound:
        from .simulation import simulate
        from .stability import ultimate_bound
        r = simulate(s)
        extra = ultimate_bound(cert, r)
        data["D"], data["bound"] = extra["D"], extra["bound"]
        data["bound_detail"] = extra | {"simulation": r.message}
    if args.json:
        print(to_json(data))
        return 0
    print(f"observer gains k = {tuple(data['observer_gains'])} (exact {data['observer_gains_exact']})")
    print(f"  Routh first column: {data['routh_first_column']}")
    print(f"  Hurwitz: {data['hurwitz']} ({data['rhp_roots']} roots with Re > 0); margin max Re = "
          f"{data['stability_margin']:.6g}")
    print(f"  Hurwitz conditions: {'; '.join(data['hurwitz_conditions'])}")
    print(f"  minors at k: {data['hurwitz_minors']}")
    print(f"Lyapunov A^T P + P A = -{data['q']:g} I: residual {data['lyapunov_residual']:.2e}, "
          f"P > 0 (Sylvester, exact): {data['P_positive_definite']}, lambda(P) in "
          f"[{data['lambda_min_P']:.6g}, {data['lambda_max_P']:.6g}], ||P|| = {data['norm_P']:.6g}")
    print("Theorem 1: C = min{" + ", ".join(f"{k}: {v:.4g}" for k, v in data["C_terms"].items()) +
          "} = " + f"{data['C']:.6g}")
    for name, pr in data["premises"].items():
        print(f"  premise {name}: {'holds' if pr['holds'] else 'FAILS'} ({pr['detail']})")
    if args.search:
        b = data["search"]["best"]
        print(f"search over Q = q I and poles all at -p: feasible = {data['search']['feasible']}; best: {b}")
    if args.bound:
        d = data["bound_detail"]
        print(f"D = {d['D']:.6g} (h_bar = {d['h_bar']:g}, eps = "
              f"{[round(f['eps'], 6) for f in d['fits'].values()]}); bound sqrt(2D/C) = {d['bound']}; "
              f"observed max |z1| over the second half = {d['observed_max_abs_z1_second_half']} ({d['simulation']})")
    print(data["message"])
    return 0


def cmd_audit(args) -> int:
    from .audit import audit, format_table
    rows = audit(settings_from_args(args))
    print(to_json(rows) if args.json else format_table(rows))
    return 0


def cmd_start_voltage(args) -> int:
    from .planning import minimum_peak_voltage, sine_voltage
    s = settings_from_args(args)
    for t_join in args.t_join:
        if not (np.isfinite(t_join) and t_join > 0):
            raise SettingsError(f"--t-join {t_join}: must be a finite time > 0 [s]")
    if args.intervals < 1:
        raise SettingsError(f"--intervals {args.intervals}: must be >= 1")
    steady = sine_voltage(s)
    rows = [{"t_join": t, "least_peak_voltage": minimum_peak_voltage(s, t, args.intervals)["peak_voltage"]}
            for t in args.t_join]
    if args.json:
        print(to_json({"steady_reference_voltage": steady, "rows": rows}))
        return 0
    print(f"least max |u| [V] that brings the arm from initial.x = {list(s.initial.x)} onto y_r by t_join "
          f"(multiple shooting, {args.intervals} intervals, IPOPT); following y_r afterwards needs {steady:.4g} V")
    print("| t_join [s] | least peak voltage [V] |\n|---|---|")
    for row in rows:
        print(f"| {row['t_join']:g} | {row['least_peak_voltage']:.4g} |")
    return 0


def cmd_plan_reference(args) -> int:
    from .planning import minimum_peak_voltage, plan_join
    s = settings_from_args(args)
    if not (np.isfinite(args.join_time) and args.join_time > 0):
        raise SettingsError(f"--join-time {args.join_time}: must be a finite time > 0 [s]")
    if args.points < 10:
        raise SettingsError(f"--points {args.points}: must be >= 10")
    plan = plan_join(s, args.join_time, args.points)
    plan["least_peak_voltage_any_input"] = minimum_peak_voltage(s, args.join_time)["peak_voltage"]
    if args.json:
        print(to_json(plan))
        return 0
    print(f"# join at T = {args.join_time:g} s: max |u*| = {plan['grid_peak_voltage']:.4g} V "
          f"(no input at all can join by then with less than {plan['least_peak_voltage_any_input']:.4g} V)")
    coeffs = ", ".join(repr(c) for c in plan["join_coefficients"])
    print(f"[reference]\ntransition_rate = 0.0\njoin_time = {args.join_time!r}\njoin_coefficients = [{coeffs}]")
    return 0


def cmd_codegen(args) -> int:
    from .codegen import check, generate
    out = Path(args.out)
    if args.check:
        stale = check(out)
        if stale:
            print(f"flexarm: error: {out} is stale: {', '.join(stale)} differ from a fresh generation; "
                  "run `flexarm codegen` and commit", file=sys.stderr)
            return 1
        print(f"{out}: up to date")
        return 0
    for path in generate(out):
        print(f"wrote {path}")
    return 0


def cmd_validate_c(args) -> int:
    from .validate_c import validate
    result = validate(Path(args.src))
    if args.json:
        print(to_json(result))
    else:
        print(f"tier 1 (real/int sizes): {result['tier1']}")
        for name, r in result["tier2"]["functions"].items():
            print(f"tier 2 {name}: bit-identical {r['bit_identical']}, max rel error {r['max_rel_error']:.3g} "
                  f"({r['n_points']} points)")
        for r in result["tier3"]:
            rows = ", ".join(f"dt={row['dt']:g}: {row['max_abs_error']:.3g}" for row in r["table"])
            print(f"tier 3 {r['preset']} over [0, {r['t_end']:.3g}] s, max |y_C - y_cvodes|: {rows} "
                  f"({'passed' if r['passed'] else 'FAILED'}; reference {r['reference']})")
        t4 = result["tier4"]
        rows = ", ".join(f"dt={row['dt']:g}: {row['max_abs_error']:.3g}" for row in t4["table"])
        print(f"tier 4 controller step around the compiled plant vs the closed-loop rollout, {t4['preset']} over "
              f"[0, {t4['t_end']:g}] s, max |dy|: {rows} ({'passed' if t4['passed'] else 'FAILED'})")
    return 0 if result["passed"] else 1


def cmd_bench(args) -> int:
    from .bench import format_table, main_log, run
    try:
        import control  # noqa: F401
        import numba  # noqa: F401
    except ImportError as exc:
        raise SettingsError(f"flexarm bench needs numba and control ({exc}): pip install -e \".[bench]\"") from None
    if args.repeat < 3:
        raise SettingsError(f"--repeat {args.repeat}: must be >= 3 (each time is the median of the runs)")
    report = run(quick=args.quick, repeat=args.repeat, src=args.src,
                 log=None if args.json or not sys.stderr.isatty() else main_log)
    print(to_json(report) if args.json else format_table(report))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flexarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="simulate the closed loop, write trajectory.npz and summary.json")
    _settings_args(p)
    p.add_argument("--out", default="out/simulate", metavar="DIR")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--verify", action="store_true",
                   help="rerun with tolerances / 10 (or half the fixed step) and report max |dy| in summary.json")
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("reproduce", help="Figures 4-12 and report.md for every preset")
    p.add_argument("--out", default="out/reproduce", metavar="DIR")
    p.add_argument("--preset", action="append", choices=["paper", "consistent", "designed"],
                   help="only this preset (repeatable; default all)")
    p.add_argument("--set", dest="overrides", metavar="SECTION.KEY=VALUE", action="append", default=[],
                   help="override a setting in every preset, e.g. --set simulation.t_final=5")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="worker processes (default: one per core; 1 runs everything in this process)")
    p.add_argument("--json", action="store_true", help="print what was written as JSON (and no progress bars)")
    p.set_defaults(func=cmd_reproduce)
    p = sub.add_parser("stability", help="the stability certificate: Hurwitz, P, Theorem 1's constants")
    _settings_args(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--q", type=float, help="Q = q I (default stability.q)")
    g.add_argument("--q-opt", action="store_true", help="choose q to maximise C")
    p.add_argument("--search", action="store_true", help="also search poles all at -p and q for C > 0")
    p.add_argument("--bound", action="store_true",
                   help="simulate, fit theta* and eps by minimax, and report D and the bound sqrt(2D/C)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_stability)
    p = sub.add_parser("audit", help="each computable claim of the paper and a verdict")
    _settings_args(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_audit)
    p = sub.add_parser("start-voltage", help="the least peak voltage with which the arm can join y_r by a time")
    _settings_args(p)
    p.add_argument("--t-join", type=float, nargs="+", default=[3.0, 4.0, 5.0, 8.0], metavar="T",
                   help="join times [s] (default 3 4 5 8)")
    p.add_argument("--intervals", type=int, default=200, help="piecewise-constant input intervals (default 200)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_start_voltage)
    p = sub.add_parser("plan-reference", help="choose the join polynomial of y_r for the least peak voltage")
    _settings_args(p)
    p.add_argument("--join-time", type=float, default=5.0, metavar="T", help="join the sine at t = T [s] (default 5)")
    p.add_argument("--points", type=int, default=400, help="grid points on [0, T] (default 400)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plan_reference)
    p = sub.add_parser("codegen", help="generate flexarm.c / flexarm.h / manifest.json")
    p.add_argument("--out", default="generated", metavar="DIR")
    p.add_argument("--check", action="store_true", help="exit 1 naming the stale files if DIR differs")
    p.set_defaults(func=cmd_codegen)
    p = sub.add_parser("bench", help="time every way of simulating the designed preset at the same accuracy")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--quick", action="store_true", help="1 s of the scenario instead of 20 s (a smoke test)")
    p.add_argument("--repeat", type=int, default=3, help="timed runs per contender, median reported (default 3)")
    p.add_argument("--src", default=None, metavar="DIR",
                   help="folder with the generated flexarm.c (default: the repository's generated/)")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("validate-c", help="compile the generated C and prove it equal to the Python side")
    p.add_argument("--src", default="generated", metavar="DIR")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_validate_c)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (SettingsError, DesignError, CodegenError, SimulationInputError) as exc:
        print(f"flexarm: error: {exc}", file=sys.stderr)
        return 2


def run() -> None:
    """The console entry point: :func:`main` with Ctrl-C answered by one line and status 130."""
    from . import interrupt
    from .simulation import interrupted
    interrupt.install()
    try:
        code = main()
    except (KeyboardInterrupt, RuntimeError) as exc:
        if not (interrupt.requested() or interrupted(exc)):
            raise
        interrupt.handled()
        print("flexarm: interrupted (Ctrl-C); stopped", file=sys.stderr)
        code = 130
    sys.exit(code)


if __name__ == "__main__":
    run()
