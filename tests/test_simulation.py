"""Simulation: divergence as data, agreement of two integrators, initial state, Nussbaum sign."""

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.closed_loop import SLICES


def _all_finite(r):
    return np.isfinite(r.t).all() and np.isfinite(r.X).all() and all(np.isfinite(v).all() for v in r.signals.values())


def test_paper_settings_diverge_honestly(paper, paper_model):
    r = fa.simulate(paper, model=paper_model, t_final=0.05)
    assert r.status == "diverged" and not r.success
    assert 0 < r.t_diverged < 0.01 and "diverged at t =" in r.message
    assert len(r.t) > 1 and r.t[-1] <= r.t_diverged + 1e-12
    assert _all_finite(r)
    # the paper's cascade peaks at t = 0 (CONTROL_LAW.md, issue section 7)
    sig = paper_model.evaluate_signals([0.0], paper_model.initial_state[None, :])
    assert 1e5 <= abs(sig["alpha"][0, 3]) <= 1e6


def test_zeta_limit_stops_the_run(paper):
    r = fa.simulate(paper.replace({"simulation.zeta_limit": 0.05}), t_final=0.05)
    assert r.status == "diverged" and "zeta_limit" in r.message
    assert np.abs(r.X[:, SLICES["zeta"]]).max() <= 0.05
    assert _all_finite(r)


def test_state_limit_stops_the_run(paper):
    r = fa.simulate(fa.consistent_settings().replace({"simulation.state_limit": 1e7}), t_final=0.05)
    assert r.status == "diverged" and "state_limit" in r.message
    assert np.abs(r.X).max() <= 1e7 and _all_finite(r)
    # the paper's u_f(0) = u(0) is already -7.6e6 V: an initial state out of range is reported at t = 0
    r = fa.simulate(paper.replace({"simulation.state_limit": 10.0}), t_final=0.05)
    assert r.t_diverged == 0.0 and "initial state" in r.message and len(r.t) == 1


@pytest.mark.parametrize("other", ["idas", "rk"])
def test_two_integrators_agree(other):
    """cvodes against idas (another BDF code) and fixed-step RK4 on 0.3 s of the designed loop.

    Tolerance: cvodes and idas at rtol 1e-8 agree to ~1e-6 relative on the plant state;
    RK4 with 2.5e-4 s steps has an O(h^4) error of the same order. The voltage limit is
    lifted: its kinks in the first 0.3 s cost RK4 its order (5e-4 relative with it).
    """
    s = fa.designed_settings().replace({"simulation.rtol": 1e-8, "simulation.atol": 1e-10,
                                        "controller.v_max": np.inf})
    m = fa.build_model(s)
    ref = fa.simulate(s, model=m, t_final=0.3)
    alt = fa.simulate(s.replace({"simulation.integrator": other}), model=m, t_final=0.3)
    assert ref.success and alt.success
    x_ref, x_alt = ref.X[:, :5], alt.X[:, :5]
    scale = np.abs(x_ref).max(axis=0) + 1e-3
    assert np.max(np.abs(x_ref - x_alt) / scale) < 1e-4


def test_initial_state_follows_lemma_2(paper, paper_model):
    X0 = paper_model.initial_state
    alpha = np.asarray(paper_model.alpha_dot(0, X0, paper_model.p)[0]).ravel()
    kappa = X0[SLICES["kappa"]]
    np.testing.assert_array_equal(kappa[0::2], alpha)
    assert np.all(kappa[1::2] == 0)
    assert np.all(X0[SLICES["theta2"].start:SLICES["kappa"].start] == 0) and X0[SLICES["zeta"]][0] == 0
    f = X0[SLICES["filtered"]]
    xh = X0[SLICES["xh"]]
    assert f[0] == xh[2] and f[1] == xh[4]


@pytest.mark.parametrize("mode", ["rate", "rate_acceleration"])
def test_consistent_initialisation(mode):
    """'rate': ab_i'(0) = alpha_i'(0); 'rate_acceleration' also ab_i''(0) ~= alpha_i''(0)."""
    s = fa.designed_settings().replace({"controller.consistent_init": mode})
    m = fa.build_model(s)
    X0 = m.initial_state
    alpha, rate, accel = (np.asarray(a).ravel() for a in m.alpha_dot(0, X0, m.p))
    wn, damping = s.controller.omega_n, s.controller.varsigma
    k = X0[SLICES["kappa"]]
    ab, ab_dot = k[0::2], wn * k[1::2]
    # the stages are coupled through O(1/omega_n) terms settled by a few fixed-point passes
    np.testing.assert_allclose(ab_dot, rate, rtol=1e-3, atol=1e-6)
    if mode == "rate":
        np.testing.assert_allclose(ab, alpha, rtol=1e-12, atol=1e-15)
    else:
        ab_ddot = -2 * damping * wn * ab_dot - wn**2 * (ab - alpha)
        np.testing.assert_allclose(ab_ddot, accel, rtol=1e-3, atol=1e-6)


def test_matched_observer_start_zeroes_z():
    s = fa.designed_settings().replace({"observer.start": "matched"})
    m = fa.build_model(s)
    z = m.evaluate_signals([0.0], m.initial_state[None, :])["z"][0]
    np.testing.assert_allclose(z[1:], 0, atol=1e-12)


def test_nussbaum_turns_negative_for_a_reversed_actuator():
    """True-model loop on the premise arm with the input gain's sign reversed: zeta must
    grow past 1, where N(zeta) < 0, for the loop to turn its feedback the right way."""
    s = fa.consistent_settings().replace({"arm.input_gain_sign": -1.0, "controller.nussbaum_gain": 1e-3,
                                          "controller.c": [2.0] * 5, "controller.omega_n": 50.0})
    m = fa.build_model(s, true_model=True)
    r = fa.simulate(s, model=m, t_final=2.0)
    zeta = r.X[:, SLICES["zeta"].start]
    assert np.max(np.abs(zeta)) > 1.0
    assert np.any(r.signals["N"] < 0)


def test_step_budget_stops_a_run_the_integrator_cannot_follow():
    r = fa.simulate(fa.designed_settings().replace({"simulation.max_steps": 50}), t_final=1.0)
    assert r.status == "diverged" and "simulation.max_steps" in r.message and _all_finite(r)


def test_designed_preset_tracks_under_cvodes():
    """Issue 3's tracking and observer targets on Table 1's arm (cvodes, 20 s)."""
    s = fa.designed_settings()
    assert s.arm == fa.paper_settings().arm and s.simulation.integrator == "cvodes"
    r = fa.simulate(s)
    assert r.success
    late = r.t >= 5
    e = r.signals["y"][late] - (np.sin(r.t[late]) - 1)     # against the paper's reference itself
    assert np.sqrt(np.mean(e**2)) <= 0.02 and np.abs(e).max() <= 0.05
    assert np.abs(r.X[late, 0] - r.signals["xh_physical"][late, 0]).max() <= 0.01
    # |v| <= v_max = 3 kV, clipped only in the first 0.3 s (the planned reference needs
    # 1.56 kV, test_planning); from 6 s on the arm needs ~240 V and the loop uses < 400 V
    assert np.abs(r.signals["v"]).max() <= s.controller.v_max
    clipped = np.abs(r.signals["v"]) >= 0.999 * s.controller.v_max
    assert clipped.any() and r.t[clipped].max() < 0.5
    assert np.abs(r.signals["v"][r.t >= 6]).max() < 400.0


SIGN_ROBUST = {"controller.c": [2.2] * 5, "observer.poles": [-10.0] * 5, "controller.nussbaum_gain": 3.0,
               "controller.v_max": np.inf}


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_sign_robust_variant_tracks_with_either_actuator_direction(sign):
    """One setting, both input directions, issue 3's tracking targets: the Nussbaum gain
    finds the sign (zeta ends past 1, N < 0, only when reversed). Measured RMS 0.0154 /
    0.0155 rad and max 0.022 rad over [5, 20] s, against the targets 0.02 and 0.05."""
    s = fa.designed_settings().replace(SIGN_ROBUST | {"arm.input_gain_sign": sign})
    r = fa.simulate(s)
    assert r.success, r.message
    late = r.t >= 5
    e = r.signals["y"][late] - (np.sin(r.t[late]) - 1)
    assert np.sqrt(np.mean(e**2)) <= 0.02 and np.abs(e).max() <= 0.05
    zeta_end = abs(r.X[-1, SLICES["zeta"].start])
    assert (zeta_end > 1.0) == (sign < 0)
    assert (r.signals["N"][late] < 0).all() == (sign < 0)


def test_reversed_actuator_needs_the_nussbaum_directed_observer():
    """Eq. (21) feeds u to the observer with the nominal sign: reversed, that observer is
    wrong by 2 b u and the loop diverges although the controller's gain has turned."""
    s = fa.designed_settings().replace(SIGN_ROBUST | {"arm.input_gain_sign": -1.0,
                                                      "observer.input_direction": "nominal"})
    r = fa.simulate(s, t_final=5.0)
    assert r.status == "diverged" and _all_finite(r)


def test_consistent_preset_tracks_and_its_rk4_solution_is_converged():
    """Where the paper's premise Kt K = J1 J2 N L holds, its own gains track sin t - 1
    (issue 3, item 7, measured independently: RMS 8e-4, max 1.7e-3 rad). Halving the
    RK4 step changes y by 2.2e-4 rad (4th order); 1e-3 rad bounds that with margin."""
    s = fa.consistent_settings()
    assert s.simulation.integrator == "rk"
    a = fa.simulate(s)
    b = fa.simulate(s.replace({"simulation.fixed_step": s.simulation.fixed_step / 2}))
    assert a.success and b.success
    late = a.t >= 5
    e = a.signals["y"][late] - a.signals["y_r"][late]
    assert np.sqrt(np.mean(e**2)) < 2e-3 and np.abs(e).max() < 5e-3
    assert np.abs(a.X[:, 0] - b.X[:, 0]).max() < 1e-3


def test_fixed_step_setting_is_the_rk4_step():
    """One output interval of 'rk' with fixed_step h equals ceil(dt_out / h) classical RK4 steps."""
    s = fa.designed_settings().replace({"simulation.integrator": "rk", "simulation.dt_out": 1e-3,
                                        "simulation.fixed_step": 5e-4})
    r = fa.simulate(s, t_final=1e-3)
    m = fa.build_model(s)
    f = lambda t, x: np.asarray(m.closed_loop(t, x, m.p)).ravel()  # noqa: E731
    x, h = m.initial_state.copy(), 5e-4
    for k in range(2):
        t = k * h
        k1 = f(t, x); k2 = f(t + h / 2, x + h / 2 * k1); k3 = f(t + h / 2, x + h / 2 * k2); k4 = f(t + h, x + h * k3)  # noqa: E702
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(r.X[-1], x, rtol=1e-9, atol=1e-12)


def test_shipped_sign_robust_file_is_the_tested_variant():
    from pathlib import Path
    s = fa.load_settings(Path(__file__).parents[1] / "scripts" / "sign_robust.toml")
    assert s == fa.designed_settings().replace(SIGN_ROBUST)
