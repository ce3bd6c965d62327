"""The flexarm command line: simulate and reproduce write what the README promises."""

import json

import numpy as np
import pytest

from flexarm_sym.cli import main

SUMMARY_KEYS = {"status", "message", "t_end", "rms_error", "rms_error_after_5s", "max_abs_error_after_5s",
                "max_abs_v", "max_abs_u_reference", "zeta_final", "max_abs_zeta", "max_abs_estimation_error", "integrator", "stats",
                "wall_s"}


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
