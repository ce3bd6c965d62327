"""The sampled controller and the real sensor (model/sampled.py, simulation/sampled.py).

Checked against what is independent of their code: the continuous closed loop (its
signals at a sample, its right-hand side as the step shrinks, its trajectory as Ts -> 0),
the encoder's rounding written out by hand, and the structure of the Jacobian in p.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.errors import SettingsError
from flexarm_sym.model.closed_loop import SIGNAL_NAMES, controller_functions
from flexarm_sym.model.model import build_model
from flexarm_sym.model.parameters import parameter_names
from flexarm_sym.model.reference import reference
from flexarm_sym.model.sampled import N_PLANT, controller_step, sensor
from flexarm_sym.simulation.sampled import measurement_noise

FORBIDDEN = ("arm.", "dead_zone.", "sensor.", "initial.x[")


def _read_entries(fn: ca.Function) -> set[str]:
    """The p entries any output of fn depends on structurally (Jacobian sparsity)."""
    names = parameter_names()
    ip = fn.index_in("p")
    read: set[str] = set()
    for io in range(fn.n_out()):
        cols = np.flatnonzero(np.asarray(ca.DM(fn.sparsity_jac(ip, io), 1)).sum(axis=0))
        read |= {names[int(c)] for c in cols}
    return read


@pytest.mark.parametrize("name", ["controller_initial_state", "controller_rhs", "controller_output"])
def test_controller_reads_nothing_of_the_plant_or_the_sensor(name):
    read = _read_entries(controller_functions()[name])
    bad = sorted(n for n in read if n.startswith(FORBIDDEN))
    assert not bad, f"{name} reads {bad}"
    assert any(n.startswith("nominal.") for n in read) or name == "controller_output"


def test_controller_step_reads_nothing_of_the_plant_or_the_sensor():
    read = _read_entries(controller_step())
    assert not sorted(n for n in read if n.startswith(FORBIDDEN))


@pytest.mark.parametrize("preset", ["paper", "consistent", "designed", "robust"])
def test_start_from_the_measurement_is_the_loops_start(preset):
    """With no sensor offset, xc(0) from y(0) alone equals the closed loop's Lemma-2 start
    (built from initial.x), bit for bit."""
    m = build_model(fa.preset(preset))
    xc0 = np.asarray(controller_functions()["controller_initial_state"](m.initial_state[0], m.p)).ravel()
    np.testing.assert_array_equal(xc0, m.initial_state[N_PLANT:])


def test_encoder_rounds_to_the_nearest_count():
    s = fa.preset("designed").replace({"controller.sample_period": 1e-3, "sensor.resolution": 1e-3})
    s = s.replace({"sensor.y_bias": 2e-4})
    p = build_model(s).p
    for x1, noise in [(0.0123, 0.0), (-0.5, 3e-4), (1.00029, 0.0), (2.0, -7e-4)]:
        raw = x1 + 2e-4 + noise
        assert float(sensor()(x1, noise, p)) == pytest.approx(1e-3 * math.floor(raw / 1e-3 + 0.5), abs=1e-15)
    # without an encoder the measurement is x1 + bias + noise exactly
    p0 = build_model(fa.preset("designed").replace({"sensor.y_bias": 2e-4})).p
    assert float(sensor()(0.3, 1e-5, p0)) == 0.3 + 2e-4 + 1e-5


def _sample(preset: str = "designed"):
    m = build_model(fa.preset(preset))
    rng = np.random.default_rng(3)
    X = m.initial_state + 0.01 * rng.standard_normal(m.n_states) * (1 + np.abs(m.initial_state))
    return m, 0.7, X


@pytest.mark.parametrize("preset", ["designed", "robust"])
def test_step_voltage_is_the_loops_voltage_at_the_sample(preset):
    """v_k of the step equals the continuous loop's v at (t_k, X) with y measured (bias 0)."""
    m, t, X = _sample(preset)
    y_r, y_r_dot = (float(v) for v in reference()(t, m.p))
    v, _ = controller_step()(t, X[0], y_r, y_r_dot, X[N_PLANT:], m.p, 1e-3)
    sig = m.signals(t, X, m.p)
    assert float(v) == pytest.approx(float(sig[SIGNAL_NAMES.index("v")]), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("preset", ["designed", "robust"])
def test_step_is_consistent_with_the_loops_rate(preset):
    """(xc_next - xc) / dt -> the continuous loop's controller rates as dt -> 0, first order
    (the held v differs from the loop's v(t) by O(dt) inside the step)."""
    m, t, X = _sample(preset)
    y_r, y_r_dot = (float(v) for v in reference()(t, m.p))
    rate = np.asarray(m.closed_loop(t, X, m.p)).ravel()[N_PLANT:]
    errs = []
    for dt in (1e-4, 5e-5):
        _, xn = controller_step()(t, X[0], y_r, y_r_dot, X[N_PLANT:], m.p, dt)
        errs.append(np.max(np.abs((np.asarray(xn).ravel() - X[N_PLANT:]) / dt - rate) / (1 + np.abs(rate))))
    # the reference is held over the step, the loop's is not: also first order
    assert errs[1] < 0.6 * errs[0] or errs[1] < 1e-9, errs


def test_sampled_run_converges_to_the_continuous_loop():
    """Over 2 s the sampled loop approaches cvodes' continuous one at first order in Ts
    (zero-order hold): halving Ts roughly halves the largest |dy|."""
    base = fa.preset("designed").replace({"simulation.t_final": 2.0, "simulation.dt_out": 1e-3})
    cont = fa.simulate(base.replace({"simulation.rtol": 1e-9, "simulation.atol": 1e-11}))
    assert cont.status == "ok"
    dys = []
    for ts in (2e-4, 1e-4):
        r = fa.simulate(base.replace({"controller.sample_period": ts}))
        assert r.status == "ok", r.message
        n = min(len(r.t), len(cont.t))
        np.testing.assert_allclose(r.t[:n], cont.t[:n], atol=1e-12)
        dys.append(float(np.max(np.abs(r.X[:n, 0] - cont.X[:n, 0]))))
    assert dys[1] < 0.65 * dys[0] and dys[1] < 1e-3, dys


def test_sampled_run_measures_through_the_sensor():
    """y_k - x1(t_k) - y_bias - noise_k lies within half a count; v is the held v_k."""
    r = 2 * math.pi / 65536
    s = fa.preset("designed").replace(
        {
            "simulation.t_final": 1.0,
            "controller.sample_period": 1e-3,
            "sensor.resolution": r,
            "sensor.noise_std": 1e-4,
            "sensor.y_bias": 1e-4,
            "sensor.noise_seed": 5,
        }
    )
    res = fa.simulate(s)
    assert res.status == "ok"
    noise = measurement_noise(s, 1000)
    y = res.signals["y_measured"][:1000]
    off = y - res.X[:1000, 0] - 1e-4 - noise
    assert np.max(np.abs(off)) <= r / 2 * (1 + 1e-6)
    assert np.allclose(np.round(y / r), y / r, atol=1e-6)  # whole counts
    assert res.method["integrator"] == "sampled" and res.method["controller_start"] == "measured"


def test_verify_halves_the_plant_substeps():
    s = fa.preset("designed").replace({"simulation.t_final": 1.0, "controller.sample_period": 1e-3})
    r = fa.simulate(s, verify=True)
    assert r.verification is not None and r.verification["max_abs_dy"] < 1e-9


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"sensor.resolution": 1e-4}, "sensor.resolution"),
        ({"controller.sample_period": 3e-4}, "simulation.dt_out"),
        ({"controller.sample_period": 1e-3, "simulation.t_final": 20.0005}, "simulation.t_final"),
        ({"controller.sample_period": -1e-3}, "controller.sample_period"),
        ({"controller.sample_period": 1.0}, "controller.sample_period"),
        ({"controller.sample_period": 1e-3, "sensor.resolution": float("nan")}, "sensor.resolution"),
    ],
)
def test_sampling_settings_refused_by_name(changes, named):
    with pytest.raises(SettingsError, match=named.replace(".", r"\.")):
        fa.preset("designed").replace(changes)
