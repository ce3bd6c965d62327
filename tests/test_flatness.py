"""The flat inverse (flatness.py) against the plant itself: driven open loop by u*(t) from
x*(0), the arm must follow y_r; a 1 % error in u* must show."""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.flatness import flat_inverse, reference_input
from flexarm_sym.model.plant import plant
from flexarm_sym.model.reference import reference
from flexarm_sym.simulation.summary import reference_voltage


def _open_loop_error(s, scale=1.0, t_final=3.0):
    """max |y - y_r| over [0, t_final] with the plant driven by scale * u*(t) from x*(0)."""
    p = fa.parameter_vector(s)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 5)
    _, u_star = reference_input()(t, p)
    ode = {"t": t, "x": x, "ode": plant()(x, scale * u_star, p)}
    grid = np.linspace(0.0, t_final, 301)
    F = ca.integrator("open_loop", "cvodes", ode, 0.0, grid[1:], {"abstol": 1e-12, "reltol": 1e-11})
    x0 = np.asarray(reference_input()(0.0, p)[0]).ravel()
    X = np.hstack([x0[:, None], np.asarray(F(x0=x0)["xf"])])
    ref = reference()  # built once: a new Function per grid point was 9 s of this test's 9.5
    y_r = np.array([float(ref(ti, p)[0]) for ti in grid])
    return float(np.max(np.abs(X[0] - y_r)))


@pytest.mark.parametrize("name,lam", [("designed", 3.0), ("designed", 0.0), ("paper", 0.0)])
def test_the_arm_follows_the_reference_with_the_flat_input(name, lam):
    s = fa.preset(name).replace({"reference.transition_rate": lam, "reference.join_time": 0.0})
    # cvodes at rtol 1e-11 over 3 s of a lightly damped arm: 1e-7 rad leaves two decades of
    # margin over the integration error and is 4 decades below the 1 % check below.
    assert _open_loop_error(s) < 1e-7
    assert _open_loop_error(s, scale=1.01) > 1e-3


def test_flat_state_inverts_the_plant_output_derivatives():
    """x* from (y, ..., y^(5)) reproduces those derivatives through the plant's own equations."""
    s = fa.designed_settings()
    p = fa.parameter_vector(s)
    rng = np.random.default_rng(3)
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")
    f = plant()(x, u, p)
    lie = [x[0]]
    for _ in range(5):
        lie.append(ca.jtimes(lie[-1], x, f))
    derivs = ca.Function("derivs", [x, u], [ca.vertcat(*lie)])
    for _ in range(20):
        Y = rng.normal(size=6)
        xs, us = flat_inverse()(Y, p)
        np.testing.assert_allclose(np.asarray(derivs(xs, us)).ravel(), Y, rtol=1e-9, atol=1e-9)


def test_steady_sine_needs_the_voltage_the_designed_run_uses():
    """For y_r = sin t - 1 the arm needs ~237 V in steady state (the designed run: <= 413 V after 5 s)."""
    s = fa.designed_settings()
    t = np.linspace(5.0, 5.0 + 2 * np.pi, 2001)
    u = reference_voltage(s, t)
    assert 230.0 < np.max(np.abs(u)) < 245.0


def test_flatness_law_acts_in_the_direction_it_is_given():
    """v = DZ^-1(d (u* + u_fb)): through a reversed actuator and the (nominal) dead zone, the
    arm receives sign * DZ(v(d = -1)) = u* + u_fb, the input the law designs for d = +1."""
    from flexarm_sym.model.closed_loop import flatness_law
    from flexarm_sym.model.dead_zone import dead_zone

    s = fa.preset("deployable").replace({"dead_zone.b_r": 0.7, "dead_zone.b_l": -0.3, "dead_zone.m_l": 0.8})
    p = fa.parameter_vector(s)
    law, dz = flatness_law(), dead_zone("nominal")
    rng = np.random.default_rng(3)
    for _ in range(20):
        t, y, xh = rng.uniform(0, 20), rng.uniform(-2, 0), rng.normal(0, 0.3, 5)
        v_plus = float(law(t, y, xh, 1.0, p)[0])
        v_minus = float(law(t, y, xh, -1.0, p)[0])
        # the dead zone's inverse and the dead zone are exact inverses off the dead band:
        # the two inputs agree to rounding (1e-9 V on voltages of 1e1-1e3 V)
        assert abs(-float(dz(v_minus, p)) - float(dz(v_plus, p))) < 1e-9 * max(1.0, abs(v_plus))


def test_reversed_arm_is_identified_under_the_flatness_law():
    """The start-up identifier decides the reversed sign on the bench sensor, and the flatness
    law then acts in it: the arm is held (no divergence) instead of lost (RMS e of 1.4e3 rad
    with the law in the nominal direction, scripts/deployable_study.md)."""
    s = fa.preset("deployable").replace(
        {
            "controller.direction": "identified",
            "controller.identification_scale": 1e-4,
            "controller.identification_evidence": 1e-3,
            "arm.input_gain_sign": -1.0,
        }
    )
    r = fa.simulate(s)
    assert r.success
    d = r.signals["direction"]
    decided = r.t[np.argmax(d <= -1.0)]
    assert d[-1] == -1.0 and decided < 1.0
    late = r.t >= 5.0
    e = r.signals["y"][late] - r.signals["y_r"][late]
    # measured 0.051 rad RMS, 0.24 max: held, though not yet to the 0.02 / 0.05 targets
    assert np.sqrt(np.mean(e**2)) < 0.1 and np.max(np.abs(e)) < 0.5
