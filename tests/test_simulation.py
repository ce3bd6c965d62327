"""Simulation: divergence as data, agreement of two integrators, initial state, Nussbaum sign."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import N_STATES, SLICES
from flexarm_sym.outputs import to_json


def _all_finite(r):
    return np.isfinite(r.t).all() and np.isfinite(r.X).all() and all(np.isfinite(v).all() for v in r.signals.values())


def test_paper_settings_diverge_honestly(paper, paper_model):
    """The paper's loop commands 7.6e6 V at t = 0 and 1.1e12 V a microsecond later: it
    leaves simulation.voltage_limit at once (and, with the limits lifted, the state
    itself becomes non-finite within 0.6 ms)."""
    r = fa.simulate(paper, model=paper_model, t_final=0.05)
    assert r.status == "diverged" and not r.success
    assert 0 < r.t_diverged <= 1e-5 and "diverged at t =" in r.message and "voltage_limit" in r.message
    assert r.t[-1] <= r.t_diverged + 1e-12
    assert _all_finite(r)
    unlimited = paper.replace(
        {"simulation.voltage_limit": np.inf, "simulation.current_limit": np.inf, "simulation.state_limit": np.inf}
    )
    r = fa.simulate(unlimited, model=paper_model, t_final=0.05)
    assert r.status == "diverged" and r.t_diverged < 1e-3 and "non-finite" in r.message and _all_finite(r)
    # the paper's cascade peaks at t = 0 (docs/control_law.md, issue section 7)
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
    s = fa.designed_settings().replace({"simulation.rtol": 1e-8, "simulation.atol": 1e-10, "controller.v_max": np.inf})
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
    assert np.all(X0[SLICES["theta2"].start : SLICES["kappa"].start] == 0) and X0[SLICES["zeta"]][0] == 0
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


def test_rate_start_where_it_changes_the_initial_state():
    """On the paper's reference (no join: alpha_i'(0) != 0) 'rate' moves every kappa2_i off 0
    and makes ab_i'(0) = alpha_i'(0); on the designed preset it would change X0 by 2e-11 only,
    so that case could not show a wrong 'rate' start."""
    base = fa.designed_settings().replace({"reference.join_time": 0.0})
    m_none = fa.build_model(base)
    s = base.replace({"controller.consistent_init": "rate"})
    m = fa.build_model(s)
    k_none, k = m_none.initial_state[SLICES["kappa"]], m.initial_state[SLICES["kappa"]]
    assert np.all(k_none[1::2] == 0) and np.all(np.abs(k[1::2]) > 1e-3)
    alpha, rate, _ = (np.asarray(a).ravel() for a in m.alpha_dot(0, m.initial_state, m.p))
    np.testing.assert_allclose(s.controller.omega_n * k[1::2], rate, rtol=1e-9)
    np.testing.assert_allclose(k[0::2], alpha, rtol=1e-12)


def test_an_initial_state_that_does_not_settle_is_refused():
    """'rate_acceleration' at omega_n = 2: the stages do not decouple and six passes leave
    ab' and alpha' 140 apart; the model refuses it instead of starting from it."""
    s = fa.designed_settings().replace({"controller.consistent_init": "rate_acceleration", "controller.omega_n": 2.0})
    with pytest.raises(fa.SettingsError, match=r"did not settle \(relative residual 4.8.*raise omega_n"):
        fa.build_model(s)
    fa.build_model(s.replace({"controller.omega_n": 10.0}))  # 2.5e-4: within the 1e-3 tolerance


def test_matched_observer_start_zeroes_z():
    s = fa.designed_settings().replace({"observer.start": "matched"})
    m = fa.build_model(s)
    z = m.evaluate_signals([0.0], m.initial_state[None, :])["z"][0]
    np.testing.assert_allclose(z[1:], 0, atol=1e-12)


def test_nussbaum_turns_negative_for_a_reversed_actuator():
    """True-model loop on the premise arm with the input gain's sign reversed: zeta must
    grow past 1, where N(zeta) < 0, for the loop to turn its feedback the right way."""
    s = fa.consistent_settings().replace(
        {
            "arm.input_gain_sign": -1.0,
            "controller.nussbaum_gain": 1e-3,
            "controller.c": [2.0] * 5,
            "controller.omega_n": 50.0,
        }
    )
    m = fa.build_model(s, true_model=True)
    r = fa.simulate(s, model=m, t_final=2.0)
    zeta = r.X[:, SLICES["zeta"].start]
    assert np.max(np.abs(zeta)) > 1.0
    assert np.any(r.signals["N"] < 0)


def test_step_budget_stops_a_run_as_an_integrator_failure():
    """Work runs out while the state is within its limits: that is the numerics', not the loop's.
    (The budget is checked between integrator calls of up to 250 output intervals.)"""
    s = fa.designed_settings().replace(
        {"simulation.t_final": 5.0, "simulation.dt_out": 0.01, "simulation.max_steps": 500}
    )
    r = fa.simulate(s)
    assert r.status == "integrator_failed" and "simulation.max_steps" in r.message and _all_finite(r)
    assert r.t_diverged is None and r.t_stop == pytest.approx(2.5) and r.t[-1] == pytest.approx(2.5)


def test_work_that_cannot_fit_the_budget_is_refused_before_it_starts():
    with pytest.raises(fa.SettingsError, match="simulation.fixed_step = 1e-12.*max_steps"):
        fa.designed_settings().replace({"simulation.integrator": "rk", "simulation.fixed_step": 1e-12})
    with pytest.raises(fa.SettingsError, match="simulation.dt_out = 1e-300"):
        fa.designed_settings().replace({"simulation.dt_out": 1e-300})
    with pytest.raises(fa.SettingsError, match="simulation.t_final = 1e"):
        fa.designed_settings().replace({"simulation.t_final": 1e308})
    with pytest.raises(fa.SimulationInputError, match="t_final"):
        fa.simulate(fa.designed_settings(), t_final=float("nan"))


# The bounded loop of issue 9 (Table 1's arm, all observer poles at -2, c = 1, omega_n = 30,
# y_r = sin t, 5 s), shipped as a settings file.
BOUNDED_FILE = Path(__file__).parents[1] / "scripts" / "bounded_loop.toml"


def test_default_integrator_follows_a_bounded_loop_and_agrees_with_rk4():
    """The default (cvodes, csparse) reaches t_final on issue 9's bounded loop, which stopped
    CasADi's default qr solver at t = 0.038 s; fixed-step RK4 at 2.5e-4 s is a second method.
    Measured agreement 3e-7 rad on y; 1e-5 rad is 1 % of the 1e-3 s-RK4 error the issue reports."""
    s = fa.load_settings(BOUNDED_FILE)
    m = fa.build_model(s)
    r = fa.simulate(s, model=m)
    assert r.status == "ok" and r.t[-1] == 5.0 and r.method["fallback_intervals"] == 0
    rk = fa.simulate(s.replace({"simulation.integrator": "rk"}), model=m)
    assert rk.status == "ok"
    assert np.abs(r.X[:, 0] - rk.X[:, 0]).max() < 1e-5


def _failing_adaptive(monkeypatch, t_fail: float):
    """Make cvodes raise on the output interval that starts at t_fail (fault injection: with the
    54-state loop CasADi's qr no longer returns NaN on any run of the project, so no setting
    makes cvodes fail inside its limits on demand)."""
    from flexarm_sym.simulation import simulation as sim_module

    original = sim_module._Stepper._adaptive

    def adaptive(self, t0, x, h, n, probe):
        if t0 <= t_fail < t0 + n * h - 1e-12:
            raise RuntimeError("injected: cvodes failed on this interval")
        return original(self, t0, x, h, n, probe)

    monkeypatch.setattr(sim_module._Stepper, "_adaptive", adaptive)


def test_an_adaptive_failure_is_an_integrator_failure_and_the_fallback_carries_the_run(monkeypatch):
    """cvodes raising on one interval with the state in range: without the fallback that is an
    integrator failure at that interval, with it RK4 carries the interval and the run finishes
    within 1e-5 rad of the uninjected run (measured 2e-8: RK4 at 2.5e-4 s over 250 intervals)."""
    s = fa.load_settings(BOUNDED_FILE).replace({"simulation.t_final": 0.2})
    m = fa.build_model(s)
    clean = fa.simulate(s, model=m)
    _failing_adaptive(monkeypatch, 0.04)
    failed = fa.simulate(s.replace({"simulation.fallback": "none"}), model=m)
    assert failed.status == "integrator_failed" and failed.t_diverged is None
    assert abs(failed.t_stop - 0.04) < 1e-9 and "with the state within its limits" in failed.message
    assert failed.solver_message == "cvodes failed on this interval" and _all_finite(failed)
    carried = fa.simulate(s, model=m)
    assert carried.status == "ok" and carried.method["fallback_intervals"] >= 1
    assert abs(carried.method["fallback_starts"][0] - 0.04) < 1e-9
    assert np.abs(carried.X[:, 0] - clean.X[:, 0]).max() < 1e-5


def _recorded_calls(monkeypatch) -> list[tuple[float, int]]:
    """(t0, intervals) of every adaptive integrator call that simulate makes from now on."""
    from flexarm_sym.simulation import simulation as sim_module

    calls: list[tuple[float, int]] = []
    inner = sim_module._Stepper._adaptive

    def adaptive(self, t0, x, h, n, probe):
        calls.append((round(t0, 9), n))
        return inner(self, t0, x, h, n, probe)

    monkeypatch.setattr(sim_module._Stepper, "_adaptive", adaptive)
    return calls


def test_an_adaptive_chunk_grows_and_a_failing_grown_chunk_is_retried_in_small_ones(monkeypatch):
    """A clean call doubles the next chunk (250, 500, 1000, ... intervals: each call restarts
    cvodes at order 1); a grown chunk that fails is done again, up to its end, in chunks of 250,
    and the one that fails then interval by interval, so the fallback still starts at the failing
    interval (2.0 s). The run agrees with the uninjected one within 1e-5 rad, the bound of the
    fallback test above (RK4 carries one interval)."""
    s = fa.load_settings(BOUNDED_FILE).replace({"simulation.t_final": 3.0})
    m = fa.build_model(s)
    with monkeypatch.context() as mp:
        calls = _recorded_calls(mp)
        clean = fa.simulate(s, model=m)
    assert clean.status == "ok" and [n for _, n in calls] == [250, 500, 1000, 1250]
    _failing_adaptive(monkeypatch, 2.0)
    calls = _recorded_calls(monkeypatch)
    carried = fa.simulate(s, model=m)
    assert carried.status == "ok" and abs(carried.method["fallback_starts"][0] - 2.0) < 1e-9
    assert calls[:7] == [(0.0, 250), (0.25, 500), (0.75, 1000), (1.75, 1250), (1.75, 250), (2.0, 250), (2.0, 1)]
    assert all(n <= 250 for _, n in calls[4:])
    assert np.abs(carried.X[:, 0] - clean.X[:, 0]).max() < 1e-5


def test_fixed_step_rk4_converges_at_fourth_order():
    """Issue 9: RK4 on the designed preset without its voltage limit over 1 s. Halving the step
    from 1e-3 s (measured 3.57e-10 rad against cvodes at rtol 1e-12, itself within 4e-14 of
    rtol 1e-13) to 5e-4 s divides the error by 15.8 (2^4 = 16). One halving more reaches the
    ~3e-11 rad floor that the five crossings of the dead band (kinks of u(v)) leave."""
    s = fa.designed_settings().replace({"controller.v_max": np.inf, "simulation.t_final": 1.0})
    m = fa.build_model(s)
    ref = fa.simulate(s.replace({"simulation.rtol": 1e-12, "simulation.atol": 1e-14}), model=m)
    errs = []
    for h in (1e-3, 5e-4):
        r = fa.simulate(s.replace({"simulation.integrator": "rk", "simulation.fixed_step": h}), model=m)
        assert r.stats["fixed_steps"] == round(1.0 / h)
        errs.append(np.abs(r.X[:, 0] - ref.X[:, 0]).max())
    assert 12 <= errs[0] / errs[1] <= 20, errs


@pytest.mark.parametrize("method", ["rk", "collocation"])
def test_every_fixed_step_is_at_most_fixed_step(method):
    """x' = -100 x over 250 output intervals of 1e-3 s: the error must follow the step, not dt_out."""
    s = fa.designed_settings().replace({"simulation.integrator": method, "simulation.t_final": 0.05})
    m = fa.build_model(s)
    X0 = m.initial_state
    counts = []
    for h in (1e-3, 2.5e-4):
        r = fa.simulate(s.replace({"simulation.fixed_step": h}), model=m, x0=X0)
        counts.append(r.stats["fixed_steps"])
    assert counts == [50, 200]


def test_end_time_off_the_grid_is_honoured():
    s = fa.designed_settings()
    m = fa.build_model(s)
    r = fa.simulate(s, model=m, t_final=0.0105)
    assert r.success and r.t[-1] == 0.0105 and len(r.t) == 12 and "0.0105" in r.message
    # the short last interval lands where a grid that has 0.0105 on it lands (both at rtol 1e-10;
    # v crosses the dead band at 1.8 ms, and that kink costs cvodes 2e-6 relative in x5)
    tight = s.replace({"simulation.rtol": 1e-10, "simulation.atol": 1e-12})
    a = fa.simulate(tight, model=m, t_final=0.0105)
    b = fa.simulate(tight.replace({"simulation.dt_out": 5e-4}), model=m, t_final=0.0105)
    assert b.t[-1] == 0.0105 and len(b.t) == 22
    np.testing.assert_allclose(a.X[-1, :5], b.X[-1, :5], rtol=1e-5, atol=1e-12)
    short = fa.simulate(s, model=m, t_final=4e-4)
    assert short.success and list(short.t) == [0.0, 4e-4]


def test_malformed_initial_state_is_an_error_not_a_failure():
    s = fa.designed_settings()
    m = fa.build_model(s)
    with pytest.raises(fa.SimulationInputError, match=rf"shape \(5,\): must be \({N_STATES},\)"):
        fa.simulate(s, model=m, x0=np.zeros(5))
    with pytest.raises(fa.SimulationInputError, match="not finite"):
        fa.simulate(s, model=m, x0=np.full(N_STATES, np.nan))
    with pytest.raises(fa.SimulationInputError, match=f"{N_STATES} numbers"):
        fa.simulate(s, model=m, x0="zeros")
    with pytest.raises(fa.SimulationInputError, match="verify = 'yes': must be True or False"):
        fa.simulate(s, model=m, verify="yes")
    with pytest.raises(fa.SimulationInputError, match="settings = dict: must be Settings"):
        fa.simulate({"preset": "designed"})


def test_verify_reruns_tighter_and_reports_the_difference():
    s = fa.designed_settings()
    r = fa.simulate(s, t_final=2.0, verify=True)
    v = r.verification
    assert v["status"] == "ok" and v["rerun"] == "rtol = 1e-07, atol = 1e-09" and v["compared_until"] == 2.0
    assert 0 < v["max_abs_dy"] < 1e-5
    rk = fa.simulate(
        s.replace({"simulation.integrator": "rk", "simulation.fixed_step": 1e-3}), t_final=0.5, verify=True
    )
    assert rk.verification["rerun"] == "fixed_step = 0.0005 s" and 0 < rk.verification["max_abs_dy"] < 1e-6


def test_reversed_designed_preset_ends_as_converged_rk4_says_it_does():
    """With the actuator reversed the designed preset's gamma = 1e-6 never turns N: the arm is
    lost (RMS e ~ 1e3 rad, the limit holding v at 3 kV), yet the loop's state stays within its
    limits (|v_cmd| <= 1.2e8 V). cvodes and RK4 at 1e-4 s and 5e-5 s all reach t_final and agree
    on y to 1e-3 of its range (the loop chatters at the clip, which costs every method its order)."""
    s = fa.designed_settings().replace({"arm.input_gain_sign": -1.0})
    m = fa.build_model(s)
    r = fa.simulate(s, model=m)
    late = r.t >= 5
    assert r.status == "ok" and np.sqrt(np.mean((r.signals["y"] - r.signals["y_r"])[late] ** 2)) > 100
    span = np.ptp(r.X[:, 0])
    for h in (1e-4, 5e-5):
        rk = fa.simulate(s.replace({"simulation.integrator": "rk", "simulation.fixed_step": h}), model=m)
        assert rk.status == "ok"
        assert np.abs(rk.X[:, 0] - r.X[:, 0]).max() < 1e-3 * span, (h, np.abs(rk.X[:, 0] - r.X[:, 0]).max(), span)


def test_designed_preset_tracks_under_cvodes():
    """Issue 3's tracking and observer targets on Table 1's arm (cvodes, 20 s)."""
    s = fa.designed_settings()
    assert s.arm == fa.paper_settings().arm and s.simulation.integrator == "cvodes"
    r = fa.simulate(s)
    assert r.success
    late = r.t >= 5
    e = r.signals["y"][late] - (np.sin(r.t[late]) - 1)  # against the paper's reference itself
    assert np.sqrt(np.mean(e**2)) <= 0.02 and np.abs(e).max() <= 0.05
    assert np.abs(r.X[late, 0] - r.signals["xh_physical"][late, 0]).max() <= 0.01
    # |v| <= v_max = 3 kV, clipped only in the first 0.3 s (the planned reference needs
    # 1.56 kV, test_planning); from 6 s on the arm needs ~240 V and the loop uses < 400 V
    assert np.abs(r.signals["v"]).max() <= s.controller.v_max
    clipped = np.abs(r.signals["v"]) >= 0.999 * s.controller.v_max
    assert clipped.any() and r.t[clipped].max() < 0.5
    assert np.abs(r.signals["v"][r.t >= 6]).max() < 400.0


SIGN_ROBUST = {
    "controller.c": [2.2] * 5,
    "observer.poles": [-10.0] * 5,
    "controller.nussbaum_gain": 3.0,
    "controller.v_max": np.inf,
}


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
    s = fa.designed_settings().replace(
        SIGN_ROBUST | {"arm.input_gain_sign": -1.0, "observer.input_direction": "nominal"}
    )
    r = fa.simulate(s, t_final=1.5)  # it leaves |v_cmd| <= 1e10 V near 1 s (RK4 at 2e-5 s: 0.8 s)
    assert r.status == "diverged" and r.t_diverged < 1.5 and _all_finite(r)


def _tracks_from_current(i0):
    x0 = [0.03, 0.01, 0.0, 0.0, i0]
    r = fa.simulate(fa.designed_settings().replace({"initial.x": x0, "initial.xhat": x0}))
    late = r.t >= 5
    e = r.signals["y"][late] - (np.sin(r.t[late]) - 1)
    return r.status == "ok" and np.sqrt(np.mean(e**2)) <= 0.02 and np.abs(e).max() <= 0.05


def test_designed_loop_recovers_only_from_a_small_armature_current():
    """The timing argument of scripts/robust_basin.md: under 3 kV the designed loop, told its
    state, tracks from i(0) = 2.5 A and -5 A but not from 3.75 A or -7.5 A (the script's
    bisection puts the edges at 2.77-2.81 A and -5.86--5.90 A), while the reversed actuator
    has pushed i to 5.4 A by the time y(+1) and y(-1) differ by 1e-3 rad (t = 0.62 s)."""
    assert _tracks_from_current(2.5) and _tracks_from_current(-5.0)
    assert not _tracks_from_current(3.75) and not _tracks_from_current(-7.5)
    runs = [fa.simulate(fa.designed_settings().replace({"arm.input_gain_sign": s})) for s in (1.0, -1.0)]
    gap = np.abs(runs[0].signals["y"] - runs[1].signals["y"])
    k = int(np.argmax(gap > 1e-3))
    assert 0.3 < runs[0].t[k] < 1.0 and runs[1].X[k, 4] > 3.75


def test_consistent_preset_tracks_under_the_default_integrator():
    """Where the paper's premise Kt K = J1 J2 N L holds, its own gains track sin t - 1
    (issue 3, item 7, measured independently: RMS 8e-4, max 1.7e-3 rad), now under the
    default cvodes; RK4 at 1.25e-4 s is the independent second method."""
    s = fa.consistent_settings()
    assert s.simulation.integrator == "cvodes"
    m = fa.build_model(s)
    a = fa.simulate(s, model=m)
    assert a.success and a.method["fallback_intervals"] == 0
    late = a.t >= 5
    e = a.signals["y"][late] - a.signals["y_r"][late]
    assert np.sqrt(np.mean(e**2)) < 2e-3 and np.abs(e).max() < 5e-3
    b = fa.simulate(s.replace({"simulation.integrator": "rk", "simulation.fixed_step": 1.25e-4}), model=m)
    assert b.success and np.abs(a.X[:, 0] - b.X[:, 0]).max() < 1e-3


def test_fixed_step_setting_is_the_rk4_step():
    """One output interval of 'rk' with fixed_step h equals ceil(dt_out / h) classical RK4 steps."""
    s = fa.designed_settings().replace(
        {"simulation.integrator": "rk", "simulation.dt_out": 1e-3, "simulation.fixed_step": 5e-4}
    )
    r = fa.simulate(s, t_final=1e-3)
    m = fa.build_model(s)
    f = lambda t, x: np.asarray(m.closed_loop(t, x, m.p)).ravel()  # noqa: E731
    x, h = m.initial_state.copy(), 5e-4
    for k in range(2):
        t = k * h
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)  # noqa: E702
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(r.X[-1], x, rtol=1e-9, atol=1e-12)


def test_shipped_sign_robust_file_is_the_tested_variant():
    from pathlib import Path

    s = fa.load_settings(Path(__file__).parents[1] / "scripts" / "sign_robust.toml")
    assert s == fa.designed_settings().replace(SIGN_ROBUST)


def test_sensor_bias_shifts_what_the_loop_tracks():
    """The controller measures x1 + y_bias and tracks that: the arm settles y_bias lower (the
    observer starts on the measured y(0): from x(0) itself, a 1e-3 rad offset alone makes the
    designed preset's high-gain observer peak into its 3-kV limit and lose the arm, RMS 66 rad)."""
    base = fa.designed_settings()
    shifts = []
    for bias in (0.0, 0.01):
        r = fa.simulate(base.replace({"sensor.y_bias": bias, "initial.xhat": [0.03 + bias, 0.01, 0.0, 0.0, 0.0]}))
        late = r.t >= 8
        assert r.success
        shifts.append(np.mean(r.signals["y"][late] - r.signals["y_r"][late]))
        np.testing.assert_allclose(r.signals["y_measured"] - r.signals["y"], bias, atol=1e-15)
    assert abs(shifts[1] - shifts[0] + 0.01) < 1e-3


def test_sensor_noise_is_held_over_each_sample_and_seeded():
    """White noise of sensor.noise_std, one value per output interval: what the controller
    measures differs from x1 by a piecewise-constant sequence of that spread; the same seed
    gives the same run, another seed another; cvodes (one call per sample) and RK4 (one p per
    interval inside a chunk) follow the same noisy loop (1e-6 rad of noise, which it tracks)."""
    base = fa.designed_settings().replace(
        {"sensor.noise_std": 1e-6, "sensor.noise_seed": 11, "simulation.t_final": 2.0}
    )
    m = fa.build_model(base)
    a = fa.simulate(base, model=m)
    n = a.n_grid
    noise = (a.signals["y_measured"] - a.signals["y"])[: n - 1]  # the sample held from each t_k
    assert 0.8e-6 < noise.std() < 1.2e-6 and abs(noise.mean()) < 1e-7
    assert a.method["sensor_noise"] == {"std": 1e-6, "seed": 11, "held_over_s": 1e-3}
    again = fa.simulate(base, model=m)
    np.testing.assert_array_equal(a.X, again.X)
    other = fa.simulate(base.replace({"sensor.noise_seed": 12}), model=m)
    assert not np.array_equal(a.X, other.X)
    # measured: 1.9e-8 rad at rtol 1e-8 (halving the RK4 step changes y by 2e-8)
    tight = fa.simulate(base.replace({"simulation.rtol": 1e-8, "simulation.atol": 1e-10}), model=m)
    rk = fa.simulate(base.replace({"simulation.integrator": "rk", "simulation.fixed_step": 2.5e-4}), model=m)
    assert tight.success and rk.success and np.abs(tight.X[:n, 0] - rk.X[:n, 0]).max() < 1e-7


def test_result_is_frozen_and_to_dict_is_json():
    r = fa.simulate(fa.designed_settings(), t_final=0.01)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = "ok"
    d = json.loads(to_json(r.to_dict()))
    assert d["status"] == r["status"] == "ok" and np.array_equal(np.array(d["X"]), r.X)
    assert d["settings"]["preset"] == "designed" and d["success"] is True and d["t_diverged"] is None


def test_a_stop_message_shows_the_value_past_its_limit(paper, paper_model):
    """A stop located to dt_out / 1000 can report a value just past its limit: the message prints
    it with the digits that tell it from the limit (not "|v_cmd| = 1e+10 V passed
    simulation.voltage_limit = 1e+10 V"), and with 3 where they suffice (the paper's run)."""
    from flexarm_sym.simulation.simulation import _past

    assert _past(1.0000001e10, 1e10) == "1.0000001e+10" and _past(20.004, 20.0) == "20.004"
    assert _past(1.1e12, 1e10) == "1.1e+12" and _past(float(np.nextafter(1.0, 2.0)), 1.0) == "1.0000000000000002"
    r = fa.simulate(paper, model=paper_model, t_final=0.05)
    assert "|v_cmd| = 1.1e+12 V passed simulation.voltage_limit = 1e+10 V" in r.message


def test_a_grown_chunk_stays_within_what_max_steps_has_left(monkeypatch):
    """A chunk grows only while max_steps has room for its intervals' step budget: a run that
    uses up max_steps stops where chunks of 250 stop it (before, growing chunks took it to 3 043
    steps of its 2 000 and 17.5 s)."""
    from flexarm_sym.simulation import simulation as sim_module

    s = fa.preset("designed").replace({"simulation.dt_out": 0.01, "simulation.max_steps": 2000})
    m = fa.build_model(s)
    grown = fa.simulate(s, model=m)
    monkeypatch.setattr(sim_module, "_CHUNK_MAX", sim_module._CHUNK)
    fixed = fa.simulate(s, model=m)
    assert grown.status == fixed.status == "integrator_failed" and "max_steps = 2000" in grown.message
    assert grown.stats["nsteps"] == fixed.stats["nsteps"] and grown.t_stop == fixed.t_stop


def test_the_fallback_carries_no_more_than_its_intervals_after_a_grown_chunk():
    """After the RK4 fallback carried a refined interval (fallback_left = _CHUNK intervals to go),
    the next call on the fallback covers at most those intervals, not a grown chunk's 500-4 000."""
    from types import SimpleNamespace

    from flexarm_sym.simulation import simulation as sm

    calls, flagged = [], []

    class Stepper:
        one_interval_per_call, adaptive, has_fallback = False, True, True
        sim = SimpleNamespace(integrator="cvodes", max_steps=2_000_000)
        stats = {"nsteps": 0}

        def step(self, ta, x, h, n, fallback=False, probe=False):
            calls.append((round(ta, 9), n, fallback, h))
            if not fallback and h < 1e-3 and abs(ta - 0.4) < h / 2:
                raise RuntimeError("cvodes failed here")
            return np.zeros((n, 1)), np.zeros((n, 4))

    class Limits:
        def first_violation(self, t, rows, excess):
            # a grown chunk over t = 0.4 flags it once (an excursion its refinement does not find)
            if len(t) >= 500 and not flagged and t[0] < 0.4 < t[-1]:
                flagged.append(True)
                return int(np.argmin(np.abs(t - 0.4 - 1e-3))), "a limit between samples"
            return None

    march = sm._March(Stepper(), Limits())
    pts, tail, stop = march.advance(0.0, np.zeros(1), 1e-3, 2000)
    assert stop is None and len(pts) == 2000 and flagged and march.fallback_intervals == 1
    carried = [n for _, n, fallback, h in calls if fallback and h == 1e-3]
    assert carried and max(carried) <= sm._CHUNK, calls
