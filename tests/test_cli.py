"""The flexarm command line: simulate and reproduce write what the README promises."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.cli import main
from flexarm_sym.model.closed_loop import N_STATES

ROOT = Path(__file__).resolve().parents[1]

SUMMARY_KEYS = {
    "status",
    "message",
    "solver_message",
    "t_end",
    "t_stop",
    "rms_error",
    "rms_error_after_5s",
    "max_abs_error_after_5s",
    "max_abs_v",
    "max_abs_v_cmd",
    "max_abs_x5",
    "max_abs_u_reference",
    "zeta_final",
    "max_abs_zeta",
    "max_abs_estimation_error",
    "integrator",
    "method",
    "verification",
    "stats",
    "wall_s",
    "n_samples",
}


def test_simulate_writes_trajectory_and_summary(tmp_path, capsys):
    rc = main(
        ["simulate", "--set", "preset=designed", "--set", "simulation.t_final=0.2", "--out", str(tmp_path), "--json"]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert SUMMARY_KEYS <= set(summary) and summary["status"] == "ok" and summary["t_end"] == pytest.approx(0.2)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    data = np.load(tmp_path / "trajectory.npz")
    n = len(data["t"])
    assert data["X"].shape == (n, N_STATES) and data["state_names"].shape == (N_STATES,)
    for key in ("y", "yr", "v", "u"):
        assert data[key].shape == (n,)
    # the settings in effect, round-trippable, and the p they gave
    s = fa.load_settings(tmp_path / "settings.toml")
    assert s == fa.designed_settings().replace({"simulation.t_final": 0.2})
    np.testing.assert_array_equal(data["p"], fa.parameter_vector(s))
    assert list(data["p_names"]) == fa.parameter_names()


def test_simulate_paper_reports_divergence_with_exit_1(tmp_path, capsys):
    rc = main(["simulate", "--set", "simulation.t_final=0.02", "--out", str(tmp_path)])
    assert rc == 1
    assert "diverged at t =" in capsys.readouterr().out


def test_reproduce_writes_figures_and_report(tmp_path):
    rc = main(["reproduce", "--out", str(tmp_path), "--preset", "paper", "--set", "simulation.t_final=0.01"])
    assert rc == 0
    names = [f"fig{i:02d}.png" for i in range(4, 13)]
    for name in names:
        assert (tmp_path / "paper" / name).stat().st_size > 5000
    report = (tmp_path / "report.md").read_text()
    assert all(f"paper/{name}" in report for name in names) and "diverged at t =" in report
    assert "max abs u* of y_r [V]" in report
    summary = json.loads((tmp_path / "paper" / "summary.json").read_text())
    # every run records the version and its settings' hash, in summary.json and in the report
    assert summary["run"]["flexarm_sym_version"] == fa.__version__ and f"flexarm_sym {fa.__version__}" in report
    run_settings = fa.load_settings(tmp_path / "paper" / "settings.toml")
    assert summary["run"]["settings_sha256"] == fa.settings.settings_hash(run_settings)
    assert f"| paper | run | `{summary['run']['settings_sha256']}` |" in report
    assert f"| paper | e2 | `{summary['e2']['settings_sha256']}` |" in report
    # the paper's sine from its start: the arm would need ~232 V to follow it exactly (test_flatness)
    assert 200 < summary["run"]["max_abs_u_reference"] < 260


def test_exit_status_tells_divergence_from_integrator_failure(tmp_path, capsys):
    """0 ok, 1 diverged (the loop left its limits), 3 integrator failed (state within limits:
    here the step budget runs out at 2.5 s)."""
    short = ["--set", "preset=designed", "--set", "simulation.t_final=5", "--set", "simulation.dt_out=0.01"]
    assert main(["simulate", *short, "--out", str(tmp_path / "a")]) == 0
    rc = main(["simulate", *short, "--set", "simulation.max_steps=500", "--out", str(tmp_path / "b")])
    assert rc == 3 and "integrator failed at t =" in capsys.readouterr().out
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["status"] == "integrator_failed" and "simulation.max_steps" in summary["message"]
    assert summary["t_stop"] == 2.5
    assert (
        main(["simulate", "--set", "preset=paper", "--set", "simulation.t_final=0.01", "--out", str(tmp_path / "c")])
        == 1
    )


def test_verify_reports_the_difference_to_a_tighter_run(tmp_path, capsys):
    rc = main(
        [
            "simulate",
            "--set",
            "preset=designed",
            "--set",
            "simulation.t_final=0.5",
            "--verify",
            "--json",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    v = json.loads(capsys.readouterr().out)["verification"]
    assert v["rerun"] == "rtol = 1e-07, atol = 1e-09" and v["status"] == "ok" and 0 < v["max_abs_dy"] < 1e-5


def test_config_with_a_preset_override_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('preset = "designed"\n[controller]\nomega_n = 50.0\n')
    rc = main(["simulate", "--config", str(cfg), "--set", "preset=paper", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--set preset=paper with --config" in err[0]
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- bad input
# Each case: the arguments and a piece of the one stderr line it must give (exit status 2,
# no traceback, nothing half-written in --out). {tmp} is a scratch folder; {file}, {dir},
# {binary}, {latin1}, {big}, {empty}, {badstudy}, {badrows} are a plain file, a folder, a binary file, a Latin-1 file,
# a 2-MB file, a file that sets nothing, a study folder whose study.json is not JSON and one whose
# timings.csv is broken in it; {deep}, {bom} a settings file nested 100 000 deep and one that starts
# with a byte-order mark; {lockdir}, {summarydir} folders holding a folder named .flexarm.lock or
# summary.json; {otherstudy} a folder that holds another study.
BAD_INPUT = [
    (["simulate", "--config", "{dir}"], "is a folder"),
    (["simulate", "--config", "{binary}"], "is binary"),
    (["simulate", "--config", "{latin1}"], "is not UTF-8"),
    (["simulate", "--config", "{big}"], "larger than"),
    (["simulate", "--config", "/dev/zero"], "not a settings file"),
    (["simulate", "--config", "{tmp}/missing.toml"], "not found"),
    (["simulate", "--config", "{file}"], "not valid TOML"),
    (["simulate", "--set", "preset=[1,2]"], "preset = [1, 2]: must be a name"),
    (["simulate", "--set", "preset=3"], "preset = 3: must be a name"),
    (["simulate", "--set", "preset={a=1}"], "must be a name"),
    (["simulate", "--set", "preset=nope"], "preset = 'nope': unknown; known: paper, consistent, designed"),
    (["simulate", "--set", "preset=designd"], "did you mean 'designed'?"),
    (["simulate", "--set", "arm.J1=" + "9" * 400], "too large for a double"),
    (["simulate", "--set", "arm.J1=1e400"], "arm.J1 = inf"),
    (["simulate", "--set", "arm.J1=-3"], "arm.J1 = -3.0: must be a finite number > 0"),
    (["simulate", "--set", "arm.J1=true"], "arm.J1 = True: must be a number"),
    (["simulate", "--set", "arm.J1="], "arm.J1 = '': must be a number"),
    (["simulate", "--set", "arm.J1=[1,2]"], "must be a number"),
    (["simulate", "--set", "arm.Kb=nan"], "arm.Kb = nan"),
    (["simulate", "--set", "arm.input_gain_sign=2"], "+1 or -1"),
    (["simulate", "--set", "arm.unknown=1"], "unknown setting 'arm.unknown'"),
    (["simulate", "--set", "unknown.x=1"], "unknown section 'unknown'"),
    (["simulate", "--set", "arm.J1"], "write it as section.key=value"),
    (["simulate", "--set", "=3"], "write it as section.key=value"),
    (["simulate", "--set", "dead_zone.b_r=-1"], "dead_zone.b_r"),
    (["simulate", "--set", "dead_zone.b_l=1"], "dead_zone.b_l"),
    (["simulate", "--set", "nominal.K=0"], "nominal.K = 0.0"),
    (["simulate", "--set", "nominal.b_l=1"], "nominal.b_l = 1.0"),
    (["simulate", "--set", "observer.poles=[nan,-1,-1,-1,-1]"], "observer.poles[0]"),
    (["simulate", "--set", "observer.poles=[inf,-1,-1,-1,-1]"], "observer.poles[0]"),
    (["simulate", "--set", "observer.poles=[-1e80,-1e80,-1e80,-1e80,-1e80]"], "placed gains k1..k5 are finite"),
    (["simulate", "--set", 'observer.poles=[-1,-1,-1,-1,"-2+1j"]'], "no conjugate partner"),
    (["simulate", "--set", 'observer.poles=["a","b","c","d","e"]'], "observer.poles[0] = 'a'"),
    (["simulate", "--set", "observer.poles=[-1,-1]"], "observer.poles has 2 entries"),
    (["simulate", "--set", "observer.poles=[-1,-2,-3,-4,5]"], "observer.poles[4] = (5+0j): must be in the open left"),
    (["simulate", "--set", "observer.poles=[0,-2,-3,-4,-5]"], "give observer.k"),
    (["simulate", "--set", "observer.poles=[-1+1j,-1-1j,-3,-4,-5]"], "a complex pole as a quoted string"),
    (["simulate", "--config", "{empty}"], "sets nothing: give a base preset"),
    (["simulate", "--config", ""], "--config '': give a TOML settings file"),
    (["simulate", "--set", "reference.join_time=1e-300"], "0 (off) or a time in [0.001, 100]"),
    (
        ["simulate", "--set", "preset=designed", "--set", "reference.amplitude=1e308"],
        "initial closed-loop state is not",
    ),
    (["stability", "--q", "1e308"], "stability.q = 1e+308: P of A^T P + P A = -Q is beyond double"),
    (["stability", "--set", "preset=designed", "--q", "1e200"], "give a smaller q"),
    (["plan-reference", "--join-time", "1e-4"], "--join-time 0.0001: must be a time in [0.001, 100]"),
    (["montecarlo", "--resume", "--out", "{badrows}"], "samples.csv or timings.csv that is not a study's"),
    (["c-cost", "--out", ""], "--out '': give a file name"),
    (["c-cost", "--out", "{dir}"], "is a folder: give a file name"),
    (["c-cost", "--out", "{file}/cost.json"], "its folder"),
    (["codegen", "--check", "--out", "{tmp}/nowhere"], "no such folder to check"),
    (["codegen", "--out", "{tmp}/c", "--config", "{tmp}/missing.toml"], "settings file"),
    (["codegen", "--out", "{tmp}/c", "--set", "arm.J1=-3"], "arm.J1 = -3.0: must be a finite number > 0"),
    (["codegen", "--out", "{tmp}/c", "--set", "arm.J1"], "write it as section.key=value"),
    (["codegen", "--out", "{tmp}/c", "--name", "x"], "--name x: names the user's settings"),
    (["codegen", "--out", "{tmp}/c", "--specialize"], "--specialize folds one setting's p"),
    (["codegen", "--out", "{tmp}/c", "--set", "preset=designed", "--name", "bad!name"], "--name 'bad!name'"),
    (["codegen", "--out", "{file}/sub", "--set", "preset=designed"], "cannot create the folder"),
    (["codegen", "--check", "--out", "{dir}", "--set", "preset=designed"], "--check reads the folder's own"),
    (["validate-c", "--src", "{tmp}/nowhere"], "--src '"),
    (["validate-c", "--src", "{dir}"], "flexarm.c not found"),
    (["validate-c", "--src", "{dir}", "--config", "{tmp}/missing.toml"], "settings file"),
    (["validate-c", "--src", "{dir}", "--set", "arm.J1=-3"], "arm.J1 = -3.0"),
    (["c-cost", "--src", "{dir}"], "no flexarm.c there"),
    (["montecarlo", "--sample", "0", "--resume"], "--sample with --resume"),
    (["montecarlo", "--scheduler", "garbage"], "--scheduler 'garbage': give 'local'"),
    (["montecarlo", "--resume", "--out", "{badstudy}"], "is not a study's record"),
    (["bench", "--quick", "--repeat", "1000000000"], "--repeat 1000000000: must be in [3, 100]"),
    (["simulate", "--set", "observer.k=[1,2,3,4,5]", "--set", "observer.poles=[-1,-1,-1,-1,-1]"], "both given"),
    (["simulate", "--set", "observer.k=[1,2,3,4,nan]"], "observer.k[4]"),
    (["simulate", "--set", "observer.input=w"], "observer.input = 'w'"),
    (["simulate", "--set", "observer.input_gain=0"], "observer.input_gain"),
    (["simulate", "--set", "controller.c=[1,2,3]"], "controller.c has 3 entries"),
    (["simulate", "--set", 'controller.c="abc"'], "must be a list of 5 values"),
    (["simulate", "--set", "controller.c=[1,2,3,4,-5]"], "controller.c[4]"),
    (["simulate", "--set", "controller.sigma=[1,1,0]"], "controller.sigma[2]"),
    (["simulate", "--set", "controller.omega_n=0"], "controller.omega_n"),
    (["simulate", "--set", "controller.varsigma=1.5"], "controller.varsigma"),
    (["simulate", "--set", "controller.nussbaum_gain=-1"], "controller.nussbaum_gain"),
    (["simulate", "--set", "controller.v_max=-inf"], "controller.v_max"),
    (["simulate", "--set", "controller.limit_compensation=1"], "must be true or false"),
    (["simulate", "--set", "controller.consistent_init=fast"], "controller.consistent_init"),
    (["simulate", "--set", "controller.direction=guess"], "controller.direction"),
    (
        ["simulate", "--set", "preset=robust", "--set", "controller.identification_scale=0"],
        "controller.identification_scale",
    ),
    (["simulate", "--set", "controller.identification_scale=nan"], "controller.identification_scale"),
    (["simulate", "--set", "controller.identification_evidence=-1e-3"], "controller.identification_evidence"),
    (["simulate", "--set", "controller.identification_evidence=inf"], "controller.identification_evidence"),
    (["simulate", "--set", "controller.identification_scale=1e-170"], "controller.identification_scale"),
    (["simulate", "--set", "fuzzy.width=0"], "fuzzy.width"),
    (["simulate", "--set", "fuzzy.centres=[1,2]"], "fuzzy.centres has 2 entries"),
    (["simulate", "--set", "filter.tau=-1"], "filter.tau"),
    (["simulate", "--set", "reference.frequency=inf"], "reference.frequency"),
    (["simulate", "--set", "reference.join_time=-1"], "reference.join_time"),
    (["simulate", "--set", "reference.join_coefficients=[1,2]"], "has 2 entries"),
    (["simulate", "--set", "reference.join_time=5", "--set", "reference.transition_rate=1"], "choose one transition"),
    (["simulate", "--set", "initial.x=[nan,0,0,0,0]"], "initial.x[0] = nan"),
    (["simulate", "--set", "initial.xhat=[0,0]"], "initial.xhat has 2 entries"),
    (["simulate", "--set", "simulation.t_final=0"], "simulation.t_final = 0.0"),
    (["simulate", "--set", "simulation.t_final=1e308"], "simulation.t_final = 1e+308"),
    (["simulate", "--set", "simulation.dt_out=1e-300"], "simulation.dt_out = 1e-300"),
    (["simulate", "--set", "simulation.dt_out=50"], "simulation.dt_out"),
    (["simulate", "--set", "simulation.integrator=euler"], "simulation.integrator = 'euler'"),
    (
        ["simulate", "--set", "simulation.integrator='rk'", "--set", "simulation.fixed_step=1e-12"],
        "simulation.fixed_step = 1e-12",
    ),
    (["simulate", "--set", "simulation.rtol=0"], "simulation.rtol"),
    (["simulate", "--set", "simulation.atol=2"], "simulation.atol"),
    (["simulate", "--set", "simulation.zeta_limit=30"], "simulation.zeta_limit"),
    (["simulate", "--set", "simulation.voltage_limit=nan"], "simulation.voltage_limit"),
    (["simulate", "--set", "simulation.state_limit=-1"], "simulation.state_limit"),
    (["simulate", "--set", "simulation.max_steps=1e300"], "simulation.max_steps"),
    (["simulate", "--set", "simulation.linear_solver=lu"], "simulation.linear_solver"),
    (["simulate", "--set", "simulation.fallback=euler"], "simulation.fallback"),
    (["simulate", "--set", "stability.Q=[[1,2],[3,4]]"], "5x5 matrix"),
    (["simulate", "--set", "stability.q=nan"], "stability.q"),
    (["simulate", "--set", "montecarlo.n=1.5"], "montecarlo.n = 1.5: must be a whole number"),
    (["simulate", "--set", "montecarlo.seed=-1"], "montecarlo.seed"),
    (["simulate", "--set", "montecarlo.x0_spread=[1,2]"], "montecarlo.x0_spread has 2 entries"),
    (["simulate", "--out", "{file}"], "is a file"),
    (["simulate", "--out", ""], "give a folder name"),
    (["simulate", "--out", "/proc/flexarm/x"], "cannot create the folder"),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (["bogus"], "invalid choice: 'bogus'"),
    ([], "required: command"),
    (["stability", "--q", "nan"], "stability.q = nan"),
    (["stability", "--q", "inf"], "stability.q = inf"),
    (["stability", "--q", "-1"], "stability.q = -1.0"),
    (["stability", "--q", "0"], "stability.q = 0.0"),
    (["stability", "--q", "x"], "argument --q: invalid float value"),
    (["audit", "--set", "stability.Q=[[1,2],[3,4]]"], "5x5 matrix"),
    (["start-voltage", "--t-join", "nan"], "--t-join nan"),
    (["start-voltage", "--t-join", "1e9"], "--t-join 1000000000.0"),
    (["start-voltage", "--t-join", "-1"], "--t-join -1.0"),
    (["start-voltage", "--intervals", "0"], "--intervals 0"),
    (["start-voltage", "--intervals", "100000000"], "--intervals 100000000"),
    (["start-voltage", "--t-join", "1e-9"], "IPOPT ended with"),
    (["plan-reference", "--points", "5"], "--points 5"),
    (["plan-reference", "--join-time", "0"], "--join-time 0.0"),
    (["plan-reference", "--join-time", "1e6"], "--join-time 1000000.0"),
    (["reproduce", "--preset", "nope"], "invalid choice: 'nope'"),
    (["reproduce", "--set", "preset=designed"], "--preset NAME"),
    (["reproduce", "--out", "{file}"], "is a file"),
    (["reproduce", "--set", "simulation.t_final=-1"], "simulation.t_final = -1.0"),
    (["codegen", "--out", "{file}"], "is a file"),
    (["codegen", "--out", ""], "give a folder name"),
    (["montecarlo", "--n", "0"], "montecarlo.n = 0"),
    (["montecarlo", "--n", "1e9"], "argument --n: invalid int value"),
    (["montecarlo", "--spread", "nan"], "montecarlo.spread = nan"),
    (["montecarlo", "--spread", "1"], "montecarlo.spread = 1.0"),
    (["montecarlo", "--workers", "0"], "--workers 0"),
    (["montecarlo", "--sample", "-1"], "--sample -1"),
    (["montecarlo", "--sample", "99999999999999999999"], "--sample 99999999999999999999"),
    (["montecarlo", "--timeout-per-sample", "0"], "montecarlo.timeout_per_sample = 0.0"),
    (["montecarlo", "--resume", "--out", "{tmp}/fresh"], "holds no study.json"),
    (["montecarlo", "--out", "{file}"], "is a file"),
    (["simulate", "--config", "{deep}"], "nested too deeply"),
    (["simulate", "--set", "arm.J1=" + "[" * 2000 + "]" * 2000], "nested too deeply"),
    (["simulate", "--config", "{bom}"], "byte-order mark (BOM)"),
    (["simulate", "--out", "{tmp}/" + "a" * 300], "longer than the file system allows"),
    (["c-cost", "--out", "{tmp}/" + "a" * 300 + "/cost.json"], "longer than the file system allows"),
    (["codegen", "--check", "--out", "{tmp}/" + "a" * 300], "longer than the file system allows"),
    (["validate-c", "--src", "{tmp}/" + "a" * 300], "longer than the file system allows"),
    (["simulate", "--out", "{lockdir}"], ".flexarm.lock' is a folder"),
    (["simulate", "--out", "{summarydir}"], "summary.json' is a folder"),
    (["montecarlo", "--out", "{otherstudy}"], "holds another study (study.json"),
    (["montecarlo", "--resume", "--overwrite"], "--resume with --overwrite"),
    (["montecarlo", "--set", "montecarlo.c_method=rk4"], "montecarlo.c_method = 'rk4': must be one of 'adams'"),
    (["montecarlo", "--resume", "--out", "{cstudy}"], "started with --backend c, not python; resume with --backend c"),
    (["tune", "--trials", "1", "--seed", "1", "--resume", "--out", "{ctune}"], "was started with --backend c"),
    (["tune", "--trials", "1", "--seed", "1", "--resume", "--out", "{listtune}"], "is not the JSON a tune writes"),
    (["identify", "--record", "{tmp}/missing.csv"], "missing.csv': No such file"),
    (["identify", "--record", "{file}"], "the first line must be the header t,v,y"),
    (["identify", "--record", "{binary}"], "not a text CSV file"),
    (["identify", "--record", "{badtimes}"], "the times must be k probe.hold = k 0.01 s"),
    (["identify", "--record", "{nanrecord}"], "every value must be finite"),
    (["identify", "--record", "{wordrecord}"], "every row must be three numbers t,v,y"),
    (["identify", "--set", "probe.amplitudes=[1]"], "probe.amplitudes = [1.0]: must be one per probe.frequencies (3)"),
    (["identify", "--set", "probe.frequencies=[]"], "probe.frequencies = []: must be a list of 1 to 32 numbers"),
    (["identify", "--set", "probe.hold=0"], "probe.hold = 0.0: must be in [1e-4, 1]"),
    (
        ["identify", "--set", "probe.frequencies=[400, 1, 2]"],
        "probe.frequencies[0] = 400.0: must be in (0, pi / probe.hold",
    ),
    (["identify", "--set", "probe.signs=maybe"], "probe.signs = 'maybe': must be one of 'known', 'both'"),
    (
        ["identify", "--set", "probe.amplitudes=[0, 0, 0]"],
        "probe.amplitudes = [0.0, 0.0, 0.0]: must be at least one > 0",
    ),
    (["identify", "--set", "nominal.Kt=0"], "nominal.Kt = 0.0: must be finite and non-zero"),
    (["identify", "--set", "nominal.Kb=-1"], "nominal.Kb = -1.0: must be finite, with the sign of nominal.Kt"),
    (["identify", "--out", "{file}"], "is a file"),
    (["montecarlo", "--set", "montecarlo.nominal=learned"], "must be one of 'pinned', 'arm', 'identified'"),
    (["identify", "--record", "{raggedrecord}"], "line 4 has 2 fields; every row must be three numbers t,v,y"),
    (["identify", "--record", "{bigfield}"], "not a CSV file t,v,y (field larger than field limit"),
    (["identify", "--record", "{stillrecord}"], "the probe record does not determine the nominal model"),
    (
        ["identify", "--set", "probe.signs=both", "--record", "{stillrecord}"],
        "probe.signs = 'both': the record does not decide the actuator's direction",
    ),
    (["identify", "--record", "{degreerecord}"], "y must be the link angle in rad"),
    (["identify", "--record", "{hugevrecord}"], "the fit of the nominal model left the finite range"),
    (["identify", "--set", "probe.hold=1e-4"], "probe.duration = 20.0: must be at most 100000 probe.hold"),
    (
        ["simulate", "--set", "nominal.Kt=-10", "--set", "nominal.Kb=-0.976"],
        "controller.nominal_b = 1.0: must be of the sign of nominal.Kt = -10.0",
    ),
]


def write_hostile_files(folder):
    """The files the BAD_INPUT cases name, written into ``folder``: {placeholder: path}
    (scripts/bad_input_table.py writes the same ones)."""
    folder = Path(folder)
    (folder / "dir").mkdir()
    (folder / "file").write_text("not = [toml")
    (folder / "binary.toml").write_bytes(b"\x00\x01\x02\xff")
    (folder / "latin1.toml").write_bytes(b'preset = "designed"\n[arm]\nJ1 = "\xe9"\n')
    (folder / "big.toml").write_bytes(b"# " + b"x" * (2 << 20))
    (folder / "empty.toml").write_text("# nothing but a comment\n")
    (folder / "badstudy").mkdir()
    (folder / "badstudy" / "study.json").write_text("{not json")
    # the record of the study `montecarlo` would run with no settings, with a broken timings.csv
    from flexarm_sym.simulation import montecarlo as mc

    (folder / "badrows").mkdir()
    config = mc._config(mc.study_base(fa.paper_settings()))
    (folder / "badrows" / "study.json").write_text(json.dumps(config))
    (folder / "badrows" / "timings.csv").write_text("index,wall_s\n0;0.5\n")
    (folder / "deep.toml").write_text('preset = "designed"\n[arm]\nJ1 = ' + "[" * 100_000 + "]" * 100_000 + "\n")
    (folder / "bom.toml").write_bytes(b'\xef\xbb\xbfpreset = "designed"\n')
    (folder / "lockdir" / ".flexarm.lock").mkdir(parents=True)
    (folder / "summarydir" / "summary.json").mkdir(parents=True)
    (folder / "otherstudy").mkdir()
    (folder / "otherstudy" / "study.json").write_text(json.dumps({"settings_toml": "", "columns": []}))
    # a study begun with --backend c, and tune studies begun with --backend c / with a tune.json that is a list
    (folder / "cstudy").mkdir()
    (folder / "cstudy" / "study.json").write_text(json.dumps(config | {"backend": "c"}))
    for name, record in (("ctune", {"backend": "c"}), ("listtune", [1, 2])):
        (folder / name).mkdir()
        (folder / name / "tune.json").write_text(json.dumps(record))
        (folder / name / "study.db").write_bytes(b"")
    names = {"dir": "dir", "file": "file", "binary": "binary.toml", "latin1": "latin1.toml", "big": "big.toml"}
    names |= {"empty": "empty.toml", "badstudy": "badstudy", "badrows": "badrows", "deep": "deep.toml"}
    names |= {"bom": "bom.toml", "lockdir": "lockdir", "summarydir": "summarydir", "otherstudy": "otherstudy"}
    names |= {"cstudy": "cstudy", "ctune": "ctune", "listtune": "listtune"}
    # probe records (flexarm identify --record): times off the probe.hold grid, a NaN, a word
    (folder / "badtimes.csv").write_text("t,v,y\n" + "".join(f"{0.02 * k},0,0\n" for k in range(20)))
    (folder / "nanrecord.csv").write_text(
        "t,v,y\n" + "".join(f"{0.01 * k},0,{'nan' if k == 5 else 0}\n" for k in range(20))
    )
    (folder / "wordrecord.csv").write_text("t,v,y\n0,0,zero\n")
    names |= {"badtimes": "badtimes.csv", "nanrecord": "nanrecord.csv", "wordrecord": "wordrecord.csv"}
    # a row short of a field, a field over csv's limit, an arm at rest (v = 0: nothing to fit, no
    # direction to decide), y in degrees, v in microvolts
    rest = [f"{0.01 * k!r},0,{-math.pi / 2!r}\n" for k in range(200)]
    (folder / "raggedrecord.csv").write_text("t,v,y\n" + "".join(rest[:2]) + "0.02,0\n" + "".join(rest[3:]))
    (folder / "bigfield.csv").write_text("t,v,y\n0,0," + "1" * 200_000 + "\n")
    (folder / "stillrecord.csv").write_text("t,v,y\n" + "".join(rest))
    (folder / "degreerecord.csv").write_text("t,v,y\n" + "".join(f"{0.01 * k!r},1,-90\n" for k in range(200)))
    (folder / "hugevrecord.csv").write_text("t,v,y\n" + "".join(r.replace(",0,", ",1e300,") for r in rest))
    names |= {"raggedrecord": "raggedrecord.csv", "bigfield": "bigfield.csv", "stillrecord": "stillrecord.csv"}
    names |= {"degreerecord": "degreerecord.csv", "hugevrecord": "hugevrecord.csv"}
    return {"tmp": str(folder)} | {key: str(folder / name) for key, name in names.items()}


@pytest.fixture
def hostile_files(tmp_path):
    return write_hostile_files(tmp_path)


@pytest.mark.parametrize("args, needle", BAD_INPUT, ids=[" ".join(a)[:60] for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(args, needle, hostile_files, capsys):
    for key, value in hostile_files.items():
        args = [a.replace("{" + key + "}", value) for a in args]
    out = str(Path(hostile_files["tmp"]) / "out")
    if args and args[0] in ("simulate", "reproduce", "montecarlo", "identify") and "--out" not in args:
        args += ["--out", out]
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse's own errors exit from inside parse_args
        rc = exc.code
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1 and needle in lines[0], (args, rc, lines)
    assert "Traceback" not in captured.err
    folder = Path(out)
    assert not folder.exists() or not any(p.name.endswith(".tmp") for p in folder.iterdir())


def test_the_bad_input_table_is_large():
    assert len(BAD_INPUT) >= 60


def _files_without_wall_times(folder):
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            data = path.read_bytes()
            if path.name == "summary.json":
                summaries = json.loads(data)
                for sm in summaries.values():
                    sm.pop("wall_s")
                data = json.dumps(summaries, sort_keys=True).encode()
            out[str(path.relative_to(folder))] = data
    return out


def test_parallel_reproduce_writes_what_the_serial_one_writes(tmp_path, capsys):
    """Two worker processes against one process: the same files, byte for byte, but for the
    wall times in summary.json; no progress bars when stderr is not a terminal."""
    common = ["--preset", "paper", "--preset", "designed", "--set", "simulation.t_final=0.3"]
    assert main(["reproduce", "--out", str(tmp_path / "serial"), "--jobs", "1", *common]) == 0
    assert "wrote" in capsys.readouterr().out
    assert main(["reproduce", "--out", str(tmp_path / "parallel"), "--jobs", "2", "--json", *common]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    printed = json.loads(captured.out)
    assert set(printed["runs"]) == {"paper", "designed"} and printed["runs"]["designed"]["run"]["status"] == "ok"
    serial, parallel = _files_without_wall_times(tmp_path / "serial"), _files_without_wall_times(tmp_path / "parallel")
    # per preset 9 figures, summary.json, settings.toml and settings_eK.toml for each gain set that is
    # not the preset's own (paper: e2-e4; designed: e1-e4); and report.md
    assert list(serial) == list(parallel) and len(serial) == (9 + 2 + 3) + (9 + 2 + 4) + 1
    for name in serial:
        assert serial[name] == parallel[name], name


def test_reproduce_refuses_zero_jobs(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--jobs", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--jobs 0" in err[0]


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out == f"flexarm_sym {fa.__version__}\n"


def test_simulate_warns_once_of_a_non_hurwitz_observer(tmp_path, capsys):
    """The paper's printed gains (2 roots with Re > 0, `flexarm stability`) still simulate, so
    that their divergence is shown (exit 1), with one warning line; Hurwitz gains give none."""
    common = ["--set", "simulation.t_final=0.01"]
    assert main(["simulate", "--set", "preset=paper", *common, "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "observer.k" in err[0] and "2 roots with Re > 0" in err[0]
    assert main(["simulate", "--set", "preset=designed", *common, "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err == ""


def test_an_unreachable_scheduler_leaves_nothing_written(tmp_path, capsys):
    """The backend is reached before study.json or samples.csv is written (one line, exit 2)."""
    out = tmp_path / "study"
    rc = main(["montecarlo", "--set", "montecarlo.n=2", "--scheduler", "tcp://127.0.0.1:1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot connect" in err[0]
    assert not out.exists() or not [p for p in out.iterdir() if p.name != ".flexarm.lock"]  # the study's lock only


# --------------------------------------------------------------------------- streams, signals, processes
# Each runs the console entry point in a child process, as a shell, a pipe or a daemon would.


def _flexarm(*args):
    import sys

    return [sys.executable, "-c", "from flexarm_sym.cli import run; run()", *args]


DESIGNED_SHORT = ["--set", "preset=designed", "--set", "simulation.t_final=0.1"]


def _is_run_folder(folder):
    return json.loads((folder / "summary.json").read_text())["status"] == "ok" and (folder / "trajectory.npz").exists()


def test_a_lost_stdout_does_not_change_the_exit_status(tmp_path):
    """`flexarm simulate ... | true`, `flexarm stability --json | true` and stdout on a full
    device used to exit 1 ("diverged") after a traceback, though the run succeeded."""
    import os
    import subprocess

    read, write = os.pipe()
    os.close(read)  # the reader is gone: every write is EPIPE
    try:
        for args in [["simulate", *DESIGNED_SHORT, "--out", str(tmp_path / "a")], ["stability", "--json"]]:
            proc = subprocess.run(_flexarm(*args), stdout=write, stderr=subprocess.PIPE, text=True)
            assert proc.returncode == 0 and "Traceback" not in proc.stderr and proc.stderr == "", proc.stderr
    finally:
        os.close(write)
    assert _is_run_folder(tmp_path / "a")
    if os.path.exists("/dev/full"):
        with open("/dev/full", "w") as full:
            proc = subprocess.run(
                _flexarm("simulate", *DESIGNED_SHORT, "--out", str(tmp_path / "b")),
                stdout=full,
                stderr=subprocess.PIPE,
                text=True,
            )
        err = proc.stderr.strip().splitlines()
        assert proc.returncode == 0 and len(err) == 1 and "stdout lost (No space left on device)" in err[0]
        assert _is_run_folder(tmp_path / "b")


def test_a_closed_stderr_or_an_ascii_terminal_gives_the_run_s_own_status(tmp_path):
    """`2>&-` used to make every run exit 120, good or bad; PYTHONIOENCODING=ascii and a
    non-ASCII --out gave a UnicodeEncodeError traceback and exit 1 after a good run."""
    import os
    import subprocess

    closed = ["sh", "-c", 'exec "$@" 2>&-', "sh"]
    good = subprocess.run(closed + _flexarm("simulate", *DESIGNED_SHORT, "--out", str(tmp_path / "a")))
    bad = subprocess.run(closed + _flexarm("simulate", "--set", "arm.J1=-1", "--out", str(tmp_path / "b")))
    assert (good.returncode, bad.returncode) == (0, 2) and _is_run_folder(tmp_path / "a")
    out = tmp_path / "r\u00e9sultat"
    proc = subprocess.run(
        _flexarm("simulate", *DESIGNED_SHORT, "--out", str(out)),
        capture_output=True,
        env={**os.environ, "PYTHONIOENCODING": "ascii"},
    )
    assert proc.returncode == 0 and b"Traceback" not in proc.stderr and b"r\\xe9sultat" in proc.stdout
    assert _is_run_folder(out)


def _children(pid):
    """The pids whose parent is ``pid`` (from /proc)."""
    import os

    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(entry))
    return kids


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie holds no memory
    except OSError:
        return False


def _wait_for(condition, limit_s=60.0):
    """Poll ``condition`` until it holds (a bound against a hang, not a timed assert)."""
    import time

    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


def _study_with_workers(tmp_path):
    import subprocess

    out = tmp_path / "study"
    args = ["montecarlo", "--set", "preset=designed", "--set", "simulation.t_final=1", "--n", "400"]
    proc = subprocess.Popen(
        _flexarm(*args, "--workers", "2", "--out", str(out)),
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        start_new_session=True,  # its own process group, as a shell's job
    )
    # both workers started (beside multiprocessing's resource tracker) and at least one row written
    started = _wait_for(lambda: len(_children(proc.pid)) >= 3 and (out / "samples.csv").exists(), 300.0)
    if not started:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"the study did not start: status {proc.returncode}, stderr {err.decode()[-2000:]}")
    return proc, out, _children(proc.pid)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_sigterm_stops_a_study_like_ctrl_c_and_leaves_no_worker(tmp_path):
    """SIGTERM (timeout, systemd, docker stop) used to exit 143 at once with nothing said and
    leave the two workers and the resource tracker running as orphans."""
    import signal

    from flexarm_sym.simulation import montecarlo as mc

    proc, out, kids = _study_with_workers(tmp_path)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    lines = err.decode().strip().splitlines()
    assert proc.returncode == 143 and lines == ["flexarm: terminated (SIGTERM); stopped"]
    assert _wait_for(lambda: not any(_alive(k) for k in kids)), [k for k in kids if _alive(k)]
    rows = mc.read_samples(out / "samples.csv")  # valid, and resumable
    assert 0 < len(rows) < 400 and [r["index"] for r in rows] == sorted(r["index"] for r in rows)
    assert not (out / "summary.json").exists()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_ctrl_c_to_the_process_group_stops_a_study_with_workers(tmp_path):
    """A terminal's Ctrl-C reaches the workers too: they leave it to the main process, which
    writes the completed rows, ends them and exits 130 with one line."""
    import os
    import signal

    from flexarm_sym.simulation import montecarlo as mc

    proc, out, kids = _study_with_workers(tmp_path)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and err.decode().strip().splitlines() == ["flexarm: interrupted (Ctrl-C); stopped"]
    assert _wait_for(lambda: not any(_alive(k) for k in kids)), [k for k in kids if _alive(k)]
    assert 0 < len(mc.read_samples(out / "samples.csv")) < 400


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_workers_exit_when_the_main_process_is_killed(tmp_path):
    """kill -9 of the main process alone (the OOM killer) used to leave the workers running."""
    import signal

    proc, out, kids = _study_with_workers(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert _wait_for(lambda: not any(_alive(k) for k in kids)), [k for k in kids if _alive(k)]


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_second_study_into_a_running_one_s_folder_is_refused(tmp_path, capsys):
    """Two `flexarm montecarlo` into one --out used to both exit 0 and print "wrote DIR", the
    first study lost. The second now gets exit 2 naming the first one's pid."""
    import signal

    proc, out, _ = _study_with_workers(tmp_path)
    try:
        rc = main(["montecarlo", "--set", "preset=designed", "--n", "3", "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and f"another flexarm run (pid {proc.pid})" in err[0], err
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    assert json.loads((out / "study.json").read_text())["settings_toml"].count("n = 400") == 1


def test_a_folder_in_the_place_of_an_output_file_leaves_the_old_set(tmp_path, capsys):
    """A folder named summary.json in --out used to end the run with IsADirectoryError after
    trajectory.npz and settings.toml were written: half a set. It is now refused before the run."""
    out = tmp_path / "run"
    (out / "summary.json").mkdir(parents=True)
    assert main(["simulate", *DESIGNED_SHORT, "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert "summary.json' is a folder" in capsys.readouterr().err
