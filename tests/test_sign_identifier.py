"""The start-up sign identifier and the robust preset (issue 13, item 1)."""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.analysis.stability import certificate
from flexarm_sym.model.closed_loop import SLICES
from flexarm_sym.model.plant import plant
from flexarm_sym.model.sign_identifier import identified_direction, sign_identifier

RMS_TARGET, MAX_TARGET, V_MAX = 0.02, 0.05, 3000.0


def _late_error(r):
    n = r.n_grid
    t = r.t[:n]
    e = (r.signals["y"][:n] - (np.sin(t) - 1))[t >= 5]
    return float(np.sqrt(np.mean(e**2))), float(np.abs(e).max())


@pytest.fixture(scope="module")
def robust_runs():
    return {sign: fa.simulate(fa.preset("robust").replace({"arm.input_gain_sign": sign})) for sign in (1.0, -1.0)}


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_robust_preset_meets_the_targets_with_either_actuator_sign_under_3_kV(robust_runs, sign):
    """Issue 13's target: one setting, |v| <= 3 kV, either sign of the input gain; RMS e <= 0.02
    rad and max |e| <= 0.05 rad over [5, 20] s (cvodes, 20 s), zeta bounded, no integrator
    failure. Measured: RMS 0.0142 / 0.0143 rad and max 0.0206 rad; the identifier is confident
    at 0.42 s and holds d = the actuator's sign."""
    r = robust_runs[sign]
    assert r.status == "ok", r.message
    rms, mx = _late_error(r)
    assert rms <= RMS_TARGET and mx <= MAX_TARGET, (rms, mx)
    n = r.n_grid
    assert np.abs(r.signals["v"][:n]).max() <= V_MAX * (1 + 1e-12)
    assert np.all(r.X[:n, SLICES["zeta"].start] == 0.0)  # zeta is held: bounded by construction
    confident = np.flatnonzero(r.signals["confidence"][:n] >= 1)
    assert confident.size and r.t[confident[0]] < 1.0
    assert np.all(r.signals["direction"][:n][confident[0] :] == sign)


def test_the_designed_preset_alone_loses_the_reversed_arm():
    """Without the identifier the same loop and limit lose the reversed arm (the reason for the
    preset): the RMS error over [5, 20] s is tens of radians (measured 1.2e3 rad)."""
    r = fa.simulate(fa.designed_settings().replace({"arm.input_gain_sign": -1.0}))
    assert _late_error(r)[0] > 1.0


def test_reversed_run_agrees_with_fixed_step_rk4(robust_runs):
    """A second integrator on the run that decides: RK4 at 2.5e-4 s gives the same decision and
    the same late error (measured |dRMS| = 5e-8 rad; the bound 1e-6 rad is 20x that)."""
    s = fa.preset("robust").replace({"arm.input_gain_sign": -1.0, "simulation.integrator": "rk"})
    rk = fa.simulate(s)
    assert rk.status == "ok"
    assert rk.signals["direction"][-1] == -1.0
    assert abs(_late_error(rk)[0] - _late_error(robust_runs[-1.0])[0]) < 1e-6


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_right_predictor_is_the_arm(robust_runs, sign):
    """A consistency check, not a measurement: on the nominal arm the predictor with the
    actuator's sign is the plant itself (the plant Function and the controller's nominal model
    are separate Functions of separate p entries) integrated side by side, so they agree to
    rounding until the latch (measured 4e-16 relative to max |x|; bound 1e-12) unless the
    nominal model or the start is mapped wrongly; the other predictor is off by about a scale
    when it is rejected (2.9e-4 rad, scale 3e-4 rad; asked: half a scale). From the latch (|gap| =
    3, at 0.44 s) both predictors are held: cvodes' BDF history moves them by at most 6.9e-7
    over the rest of the run (bound 1e-5), so they stay bounded (measured max |x_+-| = 4.2,
    against the 11.8 A an unlatched wrong predictor reached)."""
    r = robust_runs[sign]
    n = r.n_grid
    x = r.X[:n, SLICES["x"]]
    ev = r.X[:n, SLICES["evidence"]]
    gap = (ev[:, 1] - ev[:, 0]) / r.settings.controller.identification_evidence
    latch = int(np.flatnonzero(np.abs(gap) >= 3)[0])
    right, wrong = (SLICES["x_plus"], SLICES["x_minus"]) if sign > 0 else (SLICES["x_minus"], SLICES["x_plus"])
    assert np.abs(r.X[:latch, right] - x[:latch]).max() <= 1e-12 * np.abs(x[:latch]).max()
    assert np.abs(r.X[:latch, wrong][:, 0] - x[:latch, 0]).max() > 0.5 * r.settings.controller.identification_scale
    for part in (right, wrong):
        assert np.abs(r.X[latch:n, part] - r.X[latch, part]).max() <= 1e-5


def _identifier_at(gap, scale=1e-4, evidence=1e-3, y=0.0, x_plus0=0.0, x_minus0=0.0):
    s = fa.preset("robust").replace(
        {"controller.identification_scale": scale, "controller.identification_evidence": evidence}
    )
    m = fa.build_model(s)
    xp, xm = np.zeros(5), np.zeros(5)
    xp[0], xm[0] = x_plus0, x_minus0
    ev = np.array([0.5, 0.5 + gap * evidence])
    out = [*sign_identifier()(xp, xm, ev, y, 0.0, m.p), *identified_direction()(ev, m.p)]
    return [np.asarray(o).ravel() for o in out]  # dx_plus, dx_minus, devidence, d, confidence


@pytest.mark.parametrize(
    "gap, direction, confidence",
    [
        (0.0, 1.0, 0.0),
        (5.0, 1.0, 1.0),
        (-0.25, 0.5, 0.0),
        (-0.5, 0.0, 0.0),
        (-1.0, -1.0, 0.0),
        (-1.5, -1.0, 0.5),
        (-2.0, -1.0, 1.0),
    ],
)
def test_direction_and_confidence_from_the_evidence_gap(gap, direction, confidence):
    """d = clip(1 + 2 gap, -1, 1) and confidence = clip(|gap| - 1, 0, 1), gap in evidence times."""
    _, _, _, d, c = _identifier_at(gap)
    assert d[0] == pytest.approx(direction, abs=1e-12) and c[0] == pytest.approx(confidence, abs=1e-12)


def test_evidence_is_saturated_weighted_by_disagreement_and_latched_after_the_decision():
    """E' = g w q/(1+q), q = ((y - x1)/scale)^2, w = D/(1+D), D = ((x+1 - x-1)/(2 scale))^2,
    g = 1 while |gap| < 3 and 0 from there (a latch): by hand at one point. (rtol 1e-10: the
    gap is a difference of evidences near 0.5 divided by 1e-3, which costs about three digits.)"""
    scale = 1e-4
    y, xp0, xm0 = 3e-4, 1e-4, -2e-4
    q_plus, q_minus = ((y - xp0) / scale) ** 2, ((y - xm0) / scale) ** 2
    disagreement = ((xp0 - xm0) / (2 * scale)) ** 2
    w = disagreement / (1 + disagreement)
    for gap, held in ((0.0, 1.0), (2.5, 1.0), (-2.99, 1.0), (3.01, 0.0), (-4.0, 0.0)):
        _, _, dev, _, _ = _identifier_at(gap, scale=scale, y=y, x_plus0=xp0, x_minus0=xm0)
        want = held * w * np.array([q_plus / (1 + q_plus), q_minus / (1 + q_minus)])
        np.testing.assert_allclose(dev, want, rtol=1e-10, atol=0)


def test_the_decision_is_latched(robust_runs):
    """Once |gap| reaches 3 the evidence's derivative is 0 for good: over the rest of the
    20-s run the gap moves by less than 0.01 (measured 5e-4: cvodes' BDF history carries the
    last nonzero derivative for a few steps) and the direction stays the actuator's sign."""
    for sign, r in robust_runs.items():
        n = r.n_grid
        ev = r.X[:n, SLICES["evidence"]]
        gap = (ev[:, 1] - ev[:, 0]) / r.settings.controller.identification_evidence
        past = np.flatnonzero(np.abs(gap) >= 3)
        assert past.size and r.t[past[0]] < 1.0
        assert np.abs(gap[past[0] :] - gap[past[0]]).max() < 0.01
        assert np.all(r.signals["direction"][past[0] : n] == sign)


def test_predictors_start_from_the_measurement_and_the_belief():
    """x+(0) = x-(0) = (measured y(0), initial.xhat[1:]): the controller cannot know x(0), and
    it measures y(0) = x1(0) + sensor.y_bias."""
    s = fa.preset("robust").replace({"sensor.y_bias": 2e-5, "initial.xhat": [0.1, 0.02, 0.003, 0.004, 0.5]})
    X0 = fa.build_model(s).initial_state
    want = [0.03 + 2e-5, 0.02, 0.003, 0.004, 0.5]
    for name in ("x_plus", "x_minus"):
        np.testing.assert_allclose(X0[SLICES[name]], want, rtol=1e-15, atol=0)
    assert np.all(X0[SLICES["evidence"]] == 0)


def test_evidence_compares_the_predictions_with_the_measured_y():
    """In the loop the evidence reads y = x1 + sensor.y_bias (what the controller measures),
    and it depends on the plant's state through x1 only."""
    bias = 3e-4
    s = fa.preset("robust").replace({"sensor.y_bias": bias})
    m = fa.build_model(s)
    X = m.initial_state.copy()
    X[SLICES["x_plus"].start] += 2e-4  # the predictions apart, so that the evidence counts
    dX = np.asarray(m.closed_loop(0.0, X, m.p)).ravel()
    y = X[0] + bias
    scale = s.controller.identification_scale

    def sat(e):
        return (e / scale) ** 2 / (1 + (e / scale) ** 2)

    xp1, xm1 = X[SLICES["x_plus"].start], X[SLICES["x_minus"].start]
    want = sat((xp1 - xm1) / 2) * np.array([sat(y - xp1), sat(y - xm1)])
    np.testing.assert_allclose(dX[SLICES["evidence"]], want, rtol=1e-12, atol=0)
    Xs = ca.SX.sym("X", m.n_states)
    ident = m.closed_loop(0.0, Xs, m.p)[SLICES["x_plus"].start : SLICES["evidence"].stop]
    plant_columns = set(ca.jacobian(ident, Xs[SLICES["x"]]).sparsity().get_col())
    assert plant_columns == {0}


def test_predictors_are_the_nominal_arm_with_either_input_sign():
    """The predictors' derivatives are the nominal plant's with +u and -u (the plant Function
    with arm.input_gain_sign = +-1 and the true arm equal to the nominal one)."""
    rng = np.random.default_rng(3)
    for sign in (1.0, -1.0):
        m = fa.build_model(fa.preset("robust").replace({"arm.input_gain_sign": sign}))
        for _ in range(20):
            x, u = rng.standard_normal(5), rng.uniform(-3000, 3000)
            dxp, dxm, _ = sign_identifier()(x, x, np.zeros(2), 0.0, u, m.p)
            arm = np.asarray(plant("arm")(x, u, m.p)).ravel()
            np.testing.assert_allclose(np.asarray(dxp if sign > 0 else dxm).ravel(), arm, rtol=1e-14, atol=1e-14)


def test_identifier_states_are_held_unless_it_is_on():
    """With controller.direction = 'nussbaum' (every preset but robust) the twelve states'
    derivatives are exactly 0 at random states: they stay at their start. (They still enter
    the adaptive integrators' error norm, which averages over all 54 states.)"""
    rng = np.random.default_rng(4)
    m = fa.build_model(fa.designed_settings())
    ident = slice(SLICES["x_plus"].start, SLICES["evidence"].stop)
    for _ in range(50):
        X = m.initial_state + 0.1 * rng.standard_normal(m.n_states)
        dX = np.asarray(m.closed_loop(rng.uniform(0, 20), X, m.p)).ravel()
        assert np.all(dX[ident] == 0.0)


def test_the_controller_step_reads_the_identifier_from_the_nominal_model_only():
    """The identifier is part of the controller: its derivatives depend structurally on no
    arm.* or dead_zone.* entry of p (the controller cannot know the true arm)."""
    s = fa.preset("robust")
    m = fa.build_model(s)
    X, p = ca.SX.sym("X", m.n_states), ca.SX.sym("p", len(m.p))
    dX = m.closed_loop(ca.SX.sym("t"), X, p)
    ident = dX[SLICES["x_plus"].start : SLICES["evidence"].stop]
    # x (the plant) enters only through y = x1, which the controller measures
    used = ca.jacobian(ident, p).sparsity()
    cols = {j for j in range(len(m.p)) if used.colind()[j + 1] > used.colind()[j]}
    names = {m.p_names[j] for j in cols}
    assert names and not {n for n in names if n.startswith(("arm.", "dead_zone."))}, names


def test_the_certificate_tells_the_robust_preset_apart():
    """Theorem 1's proof finds the direction with the Nussbaum gain (Lemma 1): the certificate
    names that premise as failing for the robust preset and as holding for the designed one."""
    robust = certificate(fa.preset("robust"))
    designed = certificate(fa.designed_settings())
    assert "direction by N(zeta)" in robust.failing_premises and robust.C is None
    assert designed.premises["direction by N(zeta)"]["holds"]
    assert "direction by N(zeta)" not in designed.failing_premises
