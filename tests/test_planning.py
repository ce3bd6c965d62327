"""The least start voltage (planning.py). The piecewise-constant optimum: its input must
really land the arm on the reference (checked with cvodes, not the RK4 of the
transcription), be converged in the number of intervals, and be bang-bang, as Pontryagin's
principle says a minimax input of this nearly linear plant is. The certified lower bound
(the dual): below that optimum, and meeting it without gravity, where the duality is exact."""

import json

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.analysis.planning import (
    linear_plant,
    minimum_peak_voltage,
    peak_input_lower_bound,
    peak_voltage_lower_bound,
)
from flexarm_sym.cli import main
from flexarm_sym.model.plant import plant


@pytest.fixture(scope="module")
def join5():
    return minimum_peak_voltage(fa.designed_settings(), 5.0, 200)


def test_optimal_input_lands_the_arm_on_the_reference(join5):
    s = fa.designed_settings()
    p = fa.parameter_vector(s)
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")
    h = join5["t_join"] / join5["intervals"]
    F = ca.integrator(
        "F", "cvodes", {"x": x, "p": u, "ode": plant()(x, u, p)}, 0.0, h, {"abstol": 1e-12, "reltol": 1e-12}
    )
    xk = np.asarray(s.initial.x, float)
    for uk in join5["u"]:
        xk = np.asarray(F(x0=xk, p=uk)["xf"]).ravel()
    # RK4 at h = 0.025 s on dynamics slower than 1 rad/s: local error ~ (h w)^5 ~ 1e-8;
    # measured 8e-9. 1e-6 is far below the 1e-2 a wrong transcription would leave.
    np.testing.assert_allclose(xk, join5["x_target"], atol=1e-6)


def test_piecewise_constant_optimum_is_converged_and_bang_bang(join5):
    coarse = minimum_peak_voltage(fa.designed_settings(), 5.0, 100)
    assert coarse["peak_voltage"] == pytest.approx(join5["peak_voltage"], rel=5e-3)  # measured 0.07 %
    at_limit = np.abs(np.abs(join5["u"]) - join5["peak_voltage"]) < 1e-3 * join5["peak_voltage"]
    assert at_limit.mean() > 0.9


def test_joining_later_needs_less_and_the_designed_start_is_above_the_optimum(join5):
    later = minimum_peak_voltage(fa.designed_settings(), 8.0, 200)["peak_voltage"]
    assert later < join5["peak_voltage"]
    # the designed preset's clip (10 kV) and the 1.2-kV exponential transition that does
    # not reach the sine by 5 s both sit above the least voltage that does
    assert 1000.0 < join5["peak_voltage"] < 1300.0 < fa.designed_settings().controller.v_max


def test_linear_plant_is_table_1():
    """x' = A x + B u + E cos(x1) with A, B, E written out from eq. (2) by hand."""
    s = fa.designed_settings()
    a = s.arm
    A, B, E = linear_plant(s)
    A_hand = np.array(
        [
            [0, 1, 0, 0, 0],
            [-a.K / a.J1, -a.F1 / a.J1, a.K / (a.J1 * a.N), 0, 0],
            [0, 0, 0, 1, 0],
            [a.K / (a.J2 * a.N), 0, -a.K / (a.J2 * a.N**2), -a.F2 / a.J2, a.Kt / a.J2],
            [0, 0, 0, -a.Kb / a.L, -a.R / a.L],
        ]
    )
    np.testing.assert_allclose(A, A_hand, rtol=1e-14, atol=0)
    np.testing.assert_allclose(B, [0, 0, 0, 0, a.input_gain_sign / a.L], rtol=1e-14, atol=0)
    np.testing.assert_allclose(E, [0, -a.m * a.g * a.d / a.J1, 0, 0, 0], rtol=1e-14, atol=0)


def test_dual_bound_meets_the_optimum_without_gravity():
    """With m = 0 the plant is linear and the L-infinity duality is exact: the dual bound
    (LP + rigorous quadrature, expm) and the primal optimum (IPOPT on RK4) are independent
    computations of one number. Measured at T = 5 s: 1196.02 V against 1196.33 V (200
    intervals; 1196.04 V with 400): 0.03 %, inside 0.2 %; the bound stays below."""
    s = fa.designed_settings().replace({"arm.m": 0.0})
    lb = peak_input_lower_bound(s, 5.0)["peak_u_lower_bound"]
    pc = minimum_peak_voltage(s, 5.0, 200)["peak_voltage"]
    assert pc * (1 - 2e-3) < lb <= pc


def test_dual_bound_with_gravity_is_below_a_landing_input(join5):
    """Gravity treated as an unknown torque of at most m g d costs the bound 1.4 % at T = 5 s
    (1136 V against 1153 V): below the peak of join5's input, which lands the arm on the
    sine (first test), and within 2 % of it."""
    lb = peak_input_lower_bound(fa.designed_settings(), 5.0)
    assert 0.98 * join5["peak_voltage"] < lb["peak_u_lower_bound"] < join5["peak_voltage"]
    assert lb["integral_correction"] < 1e-5  # the rigorous quadrature remainder (measured 1.2e-7)


def test_voltage_bound_from_the_dead_zone():
    """|u| >= U forces |v| >= min(U/m_r + b_r, U/m_l + |b_l|) (worked by hand)."""
    s = fa.designed_settings().replace(
        {"dead_zone.m_r": 2.0, "dead_zone.b_r": 0.5, "dead_zone.m_l": 1.0, "dead_zone.b_l": -0.7}
    )
    assert peak_voltage_lower_bound(s, 100.0) == pytest.approx(50.5)
    assert peak_voltage_lower_bound(s.replace({"dead_zone.m_r": 0.5}), 100.0) == pytest.approx(100.7)
    assert peak_voltage_lower_bound(s, 0.0) == 0.0


def test_start_voltage_cli(capsys):
    assert main(["start-voltage", "--t-join", "5", "--intervals", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"steady_reference_voltage", "rows"} and 230 < out["steady_reference_voltage"] < 245
    row = out["rows"][0]
    assert row["t_join"] == 5.0 and row["least_peak_voltage"] > 1000
    assert 1000 < row["peak_u_lower_bound"] < row["least_peak_voltage"] and 0 < row["gap"] < 0.05
    assert row["peak_v_lower_bound"] == pytest.approx(row["peak_u_lower_bound"] + 0.5)
    assert main(["start-voltage", "--t-join", "0"]) == 2
    assert "--t-join" in capsys.readouterr().err


def test_planned_join_is_near_the_optimum_and_the_preset_holds_the_plan():
    """The C^5 join the designed preset stores needs little more than the best
    piecewise-constant input (1.56 kV against 1.15 kV), and re-planning on a coarser grid
    finds nothing better (the coarse plan's own peak, checked on a 10x finer grid, is not lower)."""
    from flexarm_sym.analysis.planning import plan_join
    from flexarm_sym.simulation.summary import reference_voltage

    s = fa.designed_settings()
    stored = float(np.max(np.abs(reference_voltage(s, np.linspace(0.0, 5.0, 4001)))))
    best = minimum_peak_voltage(s, 5.0, 200)["peak_voltage"]
    coarse = plan_join(s, 5.0, points=100)
    assert best < stored < 1.5 * best
    assert stored <= coarse["grid_peak_voltage"] * (1 + 1e-3)
    assert coarse["grid_peak_voltage"] < 1.02 * stored  # measured 1573 V against 1563 V


def test_simulate_reports_the_start_up_peak_against_the_least_start_voltage(join5, tmp_path, capsys):
    """``simulate --start-voltage``: the least start voltage is a lower bound, so it lies below
    the v that the best piecewise-constant input (the primal, ``join5``) needs; the designed
    preset tracks from 5 s on, so it joined by then and its start-up peak cannot be below it."""
    out = tmp_path / "run"
    assert main(["simulate", "--set", "preset=designed", "--start-voltage", "--json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    start = summary["startup"]
    primal_v = peak_voltage_lower_bound(fa.designed_settings(), join5["peak_voltage"])
    assert start["join_time"] == 5.0 and 0.95 * primal_v < start["least_start_voltage"] <= primal_v
    assert summary["rms_error_after_5s"] <= 0.02 and summary["startup_peak_v"] >= start["least_start_voltage"]
    assert start["startup_peak_over_least"] == pytest.approx(summary["startup_peak_v"] / start["least_start_voltage"])
    assert json.loads((out / "summary.json").read_text())["startup"] == start
    assert main(["simulate", "--set", "preset=designed", "--start-voltage", "--out", str(out)]) == 0
    assert "x the least start voltage (" in capsys.readouterr().out


@pytest.mark.parametrize(
    "overrides, message",
    [
        # no coupling to the link: the program is unbounded (HiGHS), found before any run
        (["arm.K=1e-9"], "--start-voltage: peak_input_lower_bound(t_join = 5.0): the linear program failed"),
        # a reference that joins the sine after 5 s: the bound by 5 s is no yardstick for the run
        (["reference.join_time=8"], "--start-voltage: the least start voltage is the bound on joining the sine"),
    ],
)
def test_simulate_start_voltage_without_a_bound_is_one_line_before_the_run(
    overrides, message, tmp_path, capsys, monkeypatch
):
    """Where the least start voltage cannot be had (or would not bound this run's start), the
    command says so in one line and exits 2 before the run: no simulation, no run files."""
    import flexarm_sym.simulation.simulation as simulation

    def no_run(*args, **kwargs):
        raise AssertionError("simulate ran before the bound was checked")

    monkeypatch.setattr(simulation, "simulate", no_run)
    args = ["simulate", "--set", "preset=designed", "--start-voltage", "--out", str(tmp_path / "run")]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flexarm: error: ") and message in err, err
    assert not any((tmp_path / "run" / name).exists() for name in ("summary.json", "trajectory.npz", "settings.toml"))


def test_simulate_start_voltage_of_a_diverged_run_has_no_ratio(tmp_path, capsys):
    """The paper preset leaves its limits at 1e-6 s: its 'start-up peak' is the blow-up's, so
    the summary keeps the bound and gives no ratio (exit 1, the diverged status)."""
    out = tmp_path / "run"
    assert main(["simulate", "--set", "preset=paper", "--start-voltage", "--json", "--out", str(out)]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "diverged" and summary["startup_peak_v"] > 1e6
    assert summary["startup"]["least_start_voltage"] > 0 and summary["startup"]["startup_peak_over_least"] is None
