"""Design instruments of the designed preset, each against its defining property."""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.design import chain_scaling, gains_from_poles
from flexarm_sym.model.closed_loop import SLICES
from flexarm_sym.model.plant import chain_scaling as chain_scaling_function
from flexarm_sym.model.reference import reference


def test_pole_placement_reproduces_the_poles():
    poles = [-1.0, -2.0, complex(-3, 4), complex(-3, -4), -0.5]
    k = gains_from_poles(poles)
    roots = np.roots([1.0, *k])
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(np.array(poles)), rtol=1e-10)


def test_symbolic_chain_scaling_matches_the_numeric_one():
    s = fa.designed_settings()
    T = np.asarray(chain_scaling_function()(fa.parameter_vector(s))).ravel()
    np.testing.assert_allclose(T, chain_scaling(s.arm), rtol=1e-15)
    assert np.all(np.asarray(chain_scaling_function()(fa.parameter_vector(fa.paper_settings()))).ravel() == 1)


@pytest.mark.parametrize("lam", [1.0, 3.0])
def test_reference_transition_starts_on_the_arm_and_joins_the_sine(lam):
    s = fa.designed_settings().replace({"reference.transition_rate": lam, "reference.join_time": 0.0})
    p = fa.parameter_vector(s)
    t = ca.SX.sym("t")
    y = reference()(t, p)[0]
    derivs = [y]
    for _ in range(5):
        derivs.append(ca.jacobian(derivs[-1], t))
    at0 = [float(ca.Function("d", [t], [d])(0.0)) for d in derivs]
    assert at0[0] == pytest.approx(s.initial.x[0], abs=1e-14)
    assert at0[1] == pytest.approx(s.initial.x[1], abs=1e-13)
    np.testing.assert_allclose(at0[2:], 0.0, atol=1e-9)
    # y_r_dot is the exact derivative of y_r
    yd = reference()(t, p)[1]
    for tt in (0.3, 2.0, 7.0):
        assert float(ca.Function("e", [t], [ca.jacobian(y, t) - yd])(tt)) == pytest.approx(0.0, abs=1e-12)
    f = ca.Function("y", [t], [y])
    delta = np.array([float(f(tt)) - (np.sin(tt) - 1) for tt in np.linspace(8, 20, 25)])
    assert np.all(np.diff(np.abs(delta)) <= 1e-15)  # past its peak the transition only decays (to rounding)
    if lam == 3.0:  # the designed preset: gone by the 5-s mark
        tail = [abs(float(f(tt)) - (np.sin(tt) - 1)) for tt in np.linspace(5, 20, 61)]
        assert max(tail) < 2e-3


def _dz(v, dz):
    return np.where(v > dz.b_r, dz.m_r * (v - dz.b_r), np.where(v < dz.b_l, dz.m_l * (v - dz.b_l), 0.0))


@pytest.mark.parametrize("zeta", [None, 1.5, 2.0, 2.9])
def test_voltage_limit_and_its_compensation(zeta, rng):
    """w5' = -c5 w5 + b d (DZ(v) - DZ(v_cmd)): the change the limit makes in the observer's
    input term b d u_obs, with d = N/max(|N|, 1) its direction. At zeta ~ 0 (along a run) d = 1;
    at zeta = 1.5, 2, 2.9 d is -1 or close to it, where the compensation must turn with the
    observer's term (issue 13: scaling only the observer left the reversed loop winding up)."""
    s = fa.designed_settings().replace({"controller.v_max": 50.0, "controller.limit_compensation": True})
    m = fa.build_model(s)
    r = fa.simulate(s, model=m, t_final=0.2)
    assert np.abs(r.signals["v"]).max() <= 50.0 and np.abs(r.signals["v_cmd"]).max() > 50.0
    cut_rows = np.flatnonzero(np.abs(r.signals["v_cmd"]) > 50.0)
    for i in rng.choice(cut_rows, 20):
        X = r.X[i].copy()
        if zeta is not None:
            X[SLICES["zeta"].start] = zeta
        dX = np.asarray(m.closed_loop(r.t[i], X, m.p)).ravel()
        sig = m.evaluate_signals([r.t[i]], X[None, :])
        v, v_cmd, N = sig["v"][0], sig["v_cmd"][0], sig["N"][0]
        if abs(v_cmd) <= 50.0:
            continue
        d = N / max(abs(N), 1.0)
        cut = d * (_dz(np.array(v), s.dead_zone) - _dz(np.array(v_cmd), s.dead_zone))
        expected = -s.controller.c[4] * X[SLICES["w"]][4] + s.observer.input_gain * cut
        assert dX[SLICES["w"]][4] == pytest.approx(expected, rel=1e-12, abs=1e-12)
        if zeta == 2.0:
            assert d == pytest.approx(-1.0)


def test_observer_input_direction_follows_the_nussbaum_gain():
    """With input_direction = 'nussbaum' the observer's input term is d(N) b u_obs,
    d = N / max(|N|, 1): unchanged at zeta = 0 (N = 1), reversed at zeta = 2 (N = -e^4)."""
    from flexarm_sym.model.nussbaum import control_direction

    assert [float(control_direction()(n)) for n in (1.0, 0.5, 0.0, -0.25, -54.6)] == [1.0, 0.5, 0.0, -0.25, -1.0]
    nominal = fa.designed_settings().replace({"observer.input_direction": "nominal"})
    directed = fa.designed_settings()
    assert directed.observer.input_direction == "nussbaum"
    rng = np.random.default_rng(5)
    X = rng.normal(size=len(fa.build_model(nominal).state_names))
    xh5, u_f = SLICES["xh"].start + 4, SLICES["filtered"].start + 2
    for zeta, sign in ((0.0, 1.0), (2.0, -1.0)):
        X[SLICES["zeta"].start] = zeta
        outs = []
        for s in (nominal, directed):
            m = fa.build_model(s)
            outs.append(
                (np.asarray(m.closed_loop(0.3, X, m.p)).ravel(), float(m.evaluate_signals([0.3], X[None, :])["u"][0]))
            )
        (d_nom, u), (d_dir, _) = outs
        b = nominal.observer.input_gain
        assert d_dir[xh5] - d_nom[xh5] == pytest.approx((sign - 1.0) * b * u, rel=1e-9, abs=1e-12)
        tau = nominal.filter.tau
        assert d_dir[u_f] - d_nom[u_f] == pytest.approx((sign - 1.0) * b * u / tau, rel=1e-9, abs=1e-12)
        # the limit compensation turns with the observer's term (test_voltage_limit_and_its_compensation)
        w5 = SLICES["w"].start + 4
        others = np.ones(len(X), bool)
        others[[xh5, u_f, w5]] = False
        np.testing.assert_array_equal(d_dir[others], d_nom[others])


def test_reference_join_matches_the_arm_at_zero_and_is_the_sine_from_the_join_time():
    """reference.join_time = T: y_r^(k)(0) = (x1(0), x2(0), 0, 0, 0, 0) and y_r = sin t - 1 from T on,
    with y_r C^5 across T (the derivatives just before and after T agree)."""
    from flexarm_sym.model.flatness import reference_derivatives

    s = fa.designed_settings()
    assert s.reference.join_time == 5.0
    p = fa.parameter_vector(s)
    Y = lambda t: np.asarray(reference_derivatives()(t, p)).ravel()  # noqa: E731
    np.testing.assert_allclose(Y(0.0), [s.initial.x[0], s.initial.x[1], 0, 0, 0, 0], atol=1e-12)
    for t in (5.0, 7.3, 19.0):
        sine = [np.sin(t + k * np.pi / 2) for k in range(6)]
        sine[0] -= 1
        np.testing.assert_allclose(Y(t), sine, atol=1e-12)
    np.testing.assert_allclose(Y(5.0 - 1e-7), Y(5.0), atol=1e-5)
    with pytest.raises(fa.SettingsError, match="choose one transition"):
        s.replace({"reference.transition_rate": 1.0})
