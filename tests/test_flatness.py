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
