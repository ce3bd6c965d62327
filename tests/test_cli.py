"""The flexarm command line: simulate and reproduce write what the README promises."""

import json

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.cli import main

SUMMARY_KEYS = {"status", "message", "solver_message", "t_end", "t_stop", "rms_error", "rms_error_after_5s",
                "max_abs_error_after_5s", "max_abs_v", "max_abs_v_cmd", "max_abs_x5", "max_abs_u_reference",
                "zeta_final", "max_abs_zeta", "max_abs_estimation_error", "integrator", "method", "verification",
                "stats", "wall_s", "n_samples"}


def test_simulate_writes_trajectory_and_summary(tmp_path, capsys):
    rc = main(["simulate", "--set", "preset=designed", "--set", "simulation.t_final=0.2", "--out", str(tmp_path),
               "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert SUMMARY_KEYS <= set(summary) and summary["status"] == "ok" and summary["t_end"] == pytest.approx(0.2)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    data = np.load(tmp_path / "trajectory.npz")
    n = len(data["t"])
    assert data["X"].shape == (n, 42) and data["state_names"].shape == (42,)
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
    # the paper's sine from its start: the arm would need ~232 V to follow it exactly (test_flatness)
    assert 200 < summary["run"]["max_abs_u_reference"] < 260


def test_exit_status_tells_divergence_from_integrator_failure(tmp_path, capsys):
    """0 ok, 1 diverged (the loop left its limits), 3 integrator failed (state within limits)."""
    bounded = ["--set", "observer.k=[10,40,80,80,32]", "--set", "controller.c=[1,1,1,1,1]",
               "--set", "controller.omega_n=30.0", "--set", "controller.nussbaum_gain=1e-3",
               "--set", "reference.offset=0.0", "--set", "simulation.t_final=0.2", "--set", "simulation.linear_solver='qr'"]
    assert main(["simulate", *bounded, "--out", str(tmp_path / "a")]) == 0
    rc = main(["simulate", *bounded, "--set", "simulation.fallback='none'", "--out", str(tmp_path / "b")])
    assert rc == 3 and "integrator failed at t =" in capsys.readouterr().out
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["status"] == "integrator_failed" and summary["solver_message"] and 0.03 < summary["t_stop"] < 0.05


def test_verify_reports_the_difference_to_a_tighter_run(tmp_path, capsys):
    rc = main(["simulate", "--set", "preset=designed", "--set", "simulation.t_final=0.5", "--verify", "--json",
               "--out", str(tmp_path)])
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
