"""python-control interop: the linearised plant and the closed loop as an nlsys."""

import control
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.analysis import interop


@pytest.fixture(scope="module")
def designed():
    s = fa.designed_settings()
    return s, fa.build_model(s)


def _central_differences(settings, x_op, v_op, h=1e-6):
    """A and B by central differences of the plant's right-hand side (error O(h^2 f''') ~ 1e-12)."""
    f, _ = interop._plant_functions()
    p = fa.parameter_vector(settings)

    def rhs(x, v):
        return np.asarray(f(x, v, p)).ravel()

    A = np.column_stack([(rhs(x_op + h * e, v_op) - rhs(x_op - h * e, v_op)) / (2 * h) for e in np.eye(5)])
    B = ((rhs(x_op, v_op + h) - rhs(x_op, v_op - h)) / (2 * h))[:, None]
    return A, B


@pytest.mark.parametrize("v_op", [5.0, -3.0, 0.2])
def test_linearize_matches_finite_differences_and_python_control(designed, v_op):
    """CasADi's A, B against central differences (to 1e-7 of the largest entry) and against
    python-control's own linearize of the plant's nlsys (forward differences of 1e-6: to 1e-5).
    Inside the dead band (v_op = 0.2 V) the input does not reach the plant: B = 0."""
    s, _ = designed
    x_op = np.array([0.3, 0.1, 0.31, 0.05, 0.2])
    lin = fa.linearize(s, x_op, v_op)
    assert isinstance(lin, control.StateSpace) and lin.input_labels == ["v"] and lin.output_labels == ["y"]
    assert lin.state_labels == ["x1", "x2", "x3", "x4", "x5"]
    np.testing.assert_array_equal(lin.C, [[1, 0, 0, 0, 0]])
    np.testing.assert_array_equal(lin.D, [[0]])
    A, B = _central_differences(s, x_op, v_op)
    scale = np.abs(A).max()
    np.testing.assert_allclose(lin.A, A, atol=1e-7 * scale)
    np.testing.assert_allclose(lin.B, B, atol=1e-7 * max(np.abs(B).max(), 1e-3))
    theirs = control.linearize(interop.plant_nlsys(s), x_op, [v_op])
    np.testing.assert_allclose(lin.A, theirs.A, atol=1e-5 * scale)
    np.testing.assert_allclose(lin.B, theirs.B, atol=1e-5 * max(np.abs(B).max(), 1e-3))
    # the input gain is the dead zone's slope over L (Table 1: 1 / 100 H), or nothing in the band
    assert lin.B[4, 0] == pytest.approx(0.0 if v_op == 0.2 else s.dead_zone.m_r / s.arm.L, abs=1e-15)


def test_closed_loop_nlsys_follows_simulate(designed):
    """2 s of the designed preset: input_output_response (RK45 at rtol 1e-8, the reference
    given on the 1-ms grid and interpolated linearly by python-control) against simulate
    (cvodes at rtol 1e-10). Measured: 1.8e-8 rad in y; 1e-6 rad allows for the interpolation.
    The nlsys's reference inputs are the model's own reference on the grid, to the last bit."""
    s, m = designed
    sys_ = fa.to_nlsys(m)
    assert sys_.state_labels == m.state_names and sys_.input_labels == ["y_r", "y_r_dot"]
    assert sys_.output_labels == ["y", "v"]
    T = np.arange(2001) * 1e-3
    resp = control.input_output_response(
        sys_,
        T,
        interop.reference_inputs(m, T),
        X0=m.initial_state,
        solve_ivp_method="RK45",
        solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10},
    )
    r = fa.simulate(s.replace({"simulation.rtol": 1e-10, "simulation.atol": 1e-12}), model=m, t_final=2.0)
    assert r.success
    np.testing.assert_allclose(resp.outputs[0], r.signals["y"], rtol=0, atol=1e-6)
    # v = -N(zeta) a / b with b = 8e-4 amplifies the interpolated reference's error 1250-fold:
    # measured 5.4 V against |v| up to 3 kV; 0.5 % of the clip (15 V) is allowed
    np.testing.assert_allclose(resp.outputs[1], r.signals["v"], rtol=0, atol=5e-3 * s.controller.v_max)
    np.testing.assert_allclose(interop.reference_inputs(m, T)[0], r.signals["y_r"], rtol=0, atol=1e-15)


@pytest.mark.parametrize("bias", [0.0, 1e-3])
def test_nlsys_update_is_the_model_closed_loop_with_a_sensor_bias(bias, rng):
    """to_nlsys's update, given the model's own reference at t, against Model.closed_loop (which
    measures x1 + sensor.y_bias) at 200 random states and times, to 1e-12 of max(1, |dX_i|): the same
    law through two Functions (rounding only). The nlsys used to measure x1 alone: with a bias of 1e-3
    it differed by 25 % (relative)."""
    s = fa.designed_settings().replace({"sensor.y_bias": bias})
    m = fa.build_model(s)
    sys_ = fa.to_nlsys(m)
    zeta = m.state_names.index("zeta")
    for _ in range(200):
        X = rng.standard_normal(m.n_states) * rng.choice([0.01, 1.0, 10.0])
        X[zeta] = rng.uniform(-2, 2)  # exp(zeta^2) stays representable
        t = rng.uniform(0, 20)
        u = interop.reference_inputs(m, np.array([t]))[:, 0]
        ref = np.asarray(m.closed_loop(t, X, m.p)).ravel()
        dX = sys_.updfcn(t, X, u, {})
        assert np.all(np.abs(dX - ref) <= 1e-12 * np.maximum(1.0, np.abs(ref))), (t, np.argmax(np.abs(dX - ref)))


@pytest.mark.parametrize("rhs", ["vm", "compiled"])
def test_nlsys_jacobian_is_the_update_differenced(designed, rhs):
    """nlsys_jacobian at t = 0.5005 s (half-way between grid points, where python-control's
    linear interpolation gives u = (U[:, 500] + U[:, 501]) / 2) against central differences of
    the nlsys's update with that u, h = 1e-6: truncation O(h^2) and rounding ~1e-10 |f| / |J|;
    measured 1e-12 of max |J|, 1e-7 allowed."""
    _, m = designed
    T = np.arange(2001) * 1e-3
    U = interop.reference_inputs(m, T)
    sys_, jac = fa.to_nlsys(m, rhs=rhs), interop.nlsys_jacobian(m, T, U, rhs=rhs)
    x, t, h = m.initial_state + 0.01, 0.5005, 1e-6
    u = (U[:, 500] + U[:, 501]) / 2
    J = jac(t, x)
    fd = np.column_stack(
        [(sys_.updfcn(t, x + h * e, u, {}) - sys_.updfcn(t, x - h * e, u, {})) / (2 * h) for e in np.eye(54)]
    )
    assert J.shape == (54, 54)
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-7 * np.abs(J).max())
