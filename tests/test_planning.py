"""The least start voltage (planning.py): the optimal input must really land the arm on
the reference (checked with cvodes, not the RK4 of the transcription), be converged in
the number of intervals, and be bang-bang, as Pontryagin's principle says a minimax
input of this nearly linear plant is."""

import json

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.cli import main
from flexarm_sym.planning import minimum_peak_voltage
from flexarm_sym.plant import plant


@pytest.fixture(scope="module")
def join5():
    return minimum_peak_voltage(fa.designed_settings(), 5.0, 200)


def test_optimal_input_lands_the_arm_on_the_reference(join5):
    s = fa.designed_settings()
    p = fa.parameter_vector(s)
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")
    h = join5["t_join"] / join5["intervals"]
    F = ca.integrator("F", "cvodes", {"x": x, "p": u, "ode": plant()(x, u, p)}, 0.0, h,
                      {"abstol": 1e-12, "reltol": 1e-12})
    xk = np.asarray(s.initial.x, float)
    for uk in join5["u"]:
        xk = np.asarray(F(x0=xk, p=uk)["xf"]).ravel()
    # RK4 at h = 0.025 s on dynamics slower than 1 rad/s: local error ~ (h w)^5 ~ 1e-8;
    # measured 8e-9. 1e-6 is far below the 1e-2 a wrong transcription would leave.
    np.testing.assert_allclose(xk, join5["x_target"], atol=1e-6)


def test_bound_is_converged_and_bang_bang(join5):
    coarse = minimum_peak_voltage(fa.designed_settings(), 5.0, 100)
    assert coarse["peak_voltage"] == pytest.approx(join5["peak_voltage"], rel=5e-3)   # measured 0.07 %
    at_limit = np.abs(np.abs(join5["u"]) - join5["peak_voltage"]) < 1e-3 * join5["peak_voltage"]
    assert at_limit.mean() > 0.9


def test_joining_later_needs_less_and_the_designed_start_is_above_the_bound(join5):
    later = minimum_peak_voltage(fa.designed_settings(), 8.0, 200)["peak_voltage"]
    assert later < join5["peak_voltage"]
    # the designed preset's clip (10 kV) and the 1.2-kV exponential transition that does
    # not reach the sine by 5 s both sit above the least voltage that does
    assert 1000.0 < join5["peak_voltage"] < 1300.0 < fa.designed_settings().controller.v_max


def test_start_voltage_cli(capsys):
    assert main(["start-voltage", "--t-join", "5", "--intervals", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"steady_reference_voltage", "rows"} and 230 < out["steady_reference_voltage"] < 245
    assert out["rows"][0]["t_join"] == 5.0 and out["rows"][0]["least_peak_voltage"] > 1000
    assert main(["start-voltage", "--t-join", "0"]) == 2
    assert "--t-join" in capsys.readouterr().err


def test_planned_join_is_near_the_bound_and_the_preset_holds_the_plan():
    """The C^5 join the designed preset stores needs little more than any input at all
    (1.56 kV against the 1.15-kV bound), and re-planning on a coarser grid finds nothing
    better (the coarse plan's own peak, checked on a 10x finer grid, is not lower)."""
    from flexarm_sym.planning import plan_join
    from flexarm_sym.summary import reference_voltage
    s = fa.designed_settings()
    stored = float(np.max(np.abs(reference_voltage(s, np.linspace(0.0, 5.0, 4001)))))
    bound = minimum_peak_voltage(s, 5.0, 200)["peak_voltage"]
    coarse = plan_join(s, 5.0, points=100)
    assert bound < stored < 1.5 * bound
    assert stored <= coarse["grid_peak_voltage"] * (1 + 1e-3)
    assert coarse["grid_peak_voltage"] < 1.02 * stored        # measured 1573 V against 1563 V
