"""The probe experiment and the fit of the nominal model (flexarm identify, montecarlo.nominal = 'identified').

Each fit is checked against something it does not compute itself: finite differences of
its prediction, a second integrator (scipy's DOP853 on eq. (2) written out here), the true
arm's frequency response, and the closed loop's own symmetry under a reversed motor.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexarm_sym as fa
from flexarm_sym.cli import main
from flexarm_sym.model.identification import IDENTIFIED, N_THETA, probe_prediction
from flexarm_sym.model.parameters import parameter_vector
from flexarm_sym.simulation.c_backend import unsupported
from flexarm_sym.simulation.identification import identify, probe_voltage, read_record, run_probe, write_record
from flexarm_sym.simulation.montecarlo import draw, study_base

DEPLOYABLE = fa.preset("deployable")


def _study(**overrides) -> fa.Settings:
    return study_base(DEPLOYABLE.replace({"montecarlo.n": 20, "montecarlo.spread": 0.2} | overrides))


def test_sensitivity_is_the_derivative_of_the_prediction():
    """The marched dy/dtheta against central differences of step 1e-4: truncation ~1e-8 of a
    column, rounding ~1e-14 rad (y's accumulated error) / 1e-4 = 1e-10 rad; so 1e-5 of the
    column plus 1e-9 rad, which still catches a wrong chain rule (off by O(1))."""
    s = DEPLOYABLE
    p = parameter_vector(s)
    _, v = probe_voltage(s)
    n = 600
    f = probe_prediction(n)
    theta = np.random.default_rng(3).normal(0, 0.1, N_THETA)
    dy = np.array(f(theta, v[:n], 1.0, p, s.probe.hold)[1])
    for j in range(N_THETA):
        e = np.zeros(N_THETA)
        e[j] = 1e-4
        up = np.array(f(theta + e, v[:n], 1.0, p, s.probe.hold)[0]).ravel()
        down = np.array(f(theta - e, v[:n], 1.0, p, s.probe.hold)[0]).ravel()
        fd = (up - down) / 2e-4
        assert np.max(np.abs(dy[:, j] - fd)) <= 1e-5 * np.max(np.abs(fd)) + 1e-9, IDENTIFIED[j] if j < 15 else "offset"


def _eq2(x, u, a):
    """Eq. (2) written out on plain numbers (the test's own), a = the arm's values."""
    spring = a["K"] * (x[0] - x[2] / a["N"])
    return [
        x[1],
        (-a["m"] * a["g"] * a["d"] * math.cos(x[0]) - a["F1"] * x[1] - spring) / a["J1"],
        x[3],
        (spring / a["N"] - a["F2"] * x[3] + a["Kt"] * x[4]) / a["J2"],
        (-a["R"] * x[4] - a["Kb"] * x[3] + u) / a["L"],
    ]


def test_prediction_agrees_with_a_second_integrator():
    """The fit's model (one RK4 step per hold of 10 ms) against DOP853 at rtol 1e-12 on the
    nominal arm scaled by theta, under the same held voltages through the dead zone. The
    plant's modes are below 1 rad/s, so RK4's error is ~(h w)^4 / 120 of the motion, about
    1e-9 rad on these 0.3 rad; 1e-8 rad is far under an encoder count (9.6e-5)."""
    s = DEPLOYABLE
    p = parameter_vector(s)
    _, v = probe_voltage(s)
    n, h = 1000, s.probe.hold
    theta = np.random.default_rng(5).normal(0, 0.1, N_THETA)
    y = np.array(probe_prediction(n)(theta, v[:n], 1.0, p, h)[0]).ravel()
    a = {k: s.nominal_value(k) for k in ("N", "g")}
    a |= {k: s.nominal_value(k) * math.exp(theta[j]) for j, k in enumerate(IDENTIFIED)}
    x = [-math.pi / 2, 0.0, -a["N"] * math.pi / 2, 0.0, 0.0]
    ref = [x[0]]
    for k in range(n - 1):
        u = (
            a["m_r"] * (v[k] - a["b_r"])
            if v[k] > a["b_r"]
            else a["m_l"] * (v[k] - a["b_l"])
            if v[k] < a["b_l"]
            else 0.0
        )
        x = solve_ivp(lambda _t, z, u=u: _eq2(z, u, a), (0, h), x, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        ref.append(x[0])
    assert np.max(np.abs(y - theta[-1] - np.array(ref))) < 1e-8
    assert np.ptp(ref) > 0.05  # the probe moves the arm


def test_an_exact_record_of_the_prior_arm_gives_the_prior_back():
    """No noise, no counts, no offset, the arm equal to the prior: the fit stays at the prior.
    The only misfit is RK4 at 10 ms against the truth's at 0.5 ms, ~1e-9 rad, weighted as if
    it were sensor noise (sigma's floor, 1e-9 rad): the values the record barely sees (the
    frictions) absorb it by ~1e-4, the rest stay within 1e-5."""
    s = DEPLOYABLE.replace({"sensor.noise_std": 0.0, "sensor.resolution": 0.0, "sensor.y_bias": 0.0})
    result = identify(s, run_probe(s))
    assert result.residual_rms < 1e-7
    assert abs(result.offset) < 1e-8
    for key in IDENTIFIED:
        rel = 1e-3 if key in ("F1", "F2") else 1e-5
        assert result.values[key] == pytest.approx(result.prior[key], rel=rel), key


def _as_arm(s: fa.Settings) -> fa.Settings:
    """The settings with the nominal model put in the plant's place (as the controller sees the arm)."""
    changes = {f"arm.{k}": s.nominal_value(k) for k in ("J1", "J2", "F1", "F2", "K", "m", "d", "Kt", "Kb", "R", "L")}
    changes |= {f"dead_zone.{k}": s.nominal_value(k) for k in ("m_r", "m_l", "b_r", "b_l")}
    return s.replace(changes | {"arm.input_gain_sign": 1.0})


#: A probe the fit never saw: other frequencies (one beyond the fitted band), other amplitudes,
#: read exactly.
VALIDATION = {
    "probe.frequencies": [0.6, 0.85, 1.2],
    "probe.amplitudes": [2.0, 4.0, 20.0],
    "sensor.noise_std": 0.0,
    "sensor.resolution": 0.0,
    "sensor.y_bias": 0.0,
}


@pytest.mark.parametrize("index", [3, 11])
def test_the_fit_predicts_a_probe_it_was_not_fitted_to(index):
    """Cross-validation, as system identification is judged: on a drawn arm (+-20 %) read by
    the bench sensor, the fitted model predicts the arm's response to another probe at least
    ten times better than the datasheet (the prior) does, and within 6 % RMS of the motion
    (measured 1.7 % and 4.1 % on these arms, the prior 25 % and 92 %; the 1.2 rad/s sine lies
    outside the fitted band, where only the structure extrapolates)."""
    sample = draw(_study(), index).settings
    fitted = identify(sample, run_probe(sample)).settings
    truth = run_probe(sample.replace(VALIDATION)).y
    motion = np.sqrt(np.mean((truth - truth[0]) ** 2))
    error_fit = np.sqrt(np.mean((run_probe(_as_arm(fitted).replace(VALIDATION)).y - truth) ** 2)) / motion
    error_prior = np.sqrt(np.mean((run_probe(_as_arm(sample).replace(VALIDATION)).y - truth) ** 2)) / motion
    assert error_fit < 0.06
    assert error_fit < 0.1 * error_prior


def test_a_reversed_motor_is_the_reversed_actuator():
    """A nominal model with Kt, Kb < 0 (the motor wired the other way round) on an arm whose
    actuator is reversed runs the designed arm's loop exactly: the same y to the last bit,
    v negated. So handing the controller a reversed motor is handing it the sign."""
    s = DEPLOYABLE.replace({"simulation.t_final": 6.0})
    reversed_arm = s.replace({"arm.input_gain_sign": -1.0}).with_nominal_pinned()
    reversed_arm = reversed_arm.with_nominal_model({"Kt": -s.arm.Kt, "Kb": -s.arm.Kb})
    assert reversed_arm.controller.nominal_b == -s.controller.nominal_b
    r1, r2 = fa.simulate(s), fa.simulate(reversed_arm)
    assert r1.status == r2.status == "ok"
    np.testing.assert_array_equal(r1.signals["y"], r2.signals["y"])
    np.testing.assert_array_equal(r1.signals["v"], -r2.signals["v"])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_probe_decides_the_actuator_direction(sign):
    """probe.signs = 'both' finds the direction, the other direction's cost above DECISIVE
    times; with 'known' a reversed actuator cannot be fitted (residual far above the sensor's)."""
    s = DEPLOYABLE.replace({"arm.input_gain_sign": sign, "arm.K": 23.0}).with_nominal_pinned()
    s = s.replace({"nominal.K": 20.0, "probe.signs": "both"})
    record = run_probe(s)
    result = identify(s, record)
    assert result.sign == sign and result.sign_cost_ratio > 10
    assert math.copysign(1, result.values["Kt"]) == math.copysign(1, result.values["Kb"]) == sign
    assert result.residual_rms < 1.1 * result.noise_rms
    if sign < 0:
        known = identify(s.replace({"probe.signs": "known"}), record)
        assert known.sign == 1 and known.residual_rms > 10 * known.noise_rms


def test_cli_identify_says_when_the_fit_does_not_explain_the_record(tmp_path, capsys):
    """The reversed arm of the test above fitted with probe.signs = 'known': a model whose
    residual is far above the sensor's is written (it is the best fit), with a note."""
    args = ["--set", "preset=deployable", "--set", "arm.input_gain_sign=-1", "--set", "arm.K=23"]
    args += ["--set", "nominal.K=20", "--out", str(tmp_path / "a")]
    for key in ("J1", "J2", "F1", "F2", "N", "m", "g", "d", "Kt", "Kb", "R", "L"):
        args += ["--set", f"nominal.{key}={getattr(DEPLOYABLE.arm, key)!r}"]
    assert main(["identify", *args]) == 0
    assert "note: the fit misses y by" in capsys.readouterr().out


def test_identified_montecarlo_keeps_the_plants_and_changes_only_the_model():
    """montecarlo.nominal = 'identified': the arm, start and noise seed of the pinned study's
    sample, a nominal model of its own (the fit), which the C fast path declines."""
    pinned = draw(_study(), 4)
    known = draw(_study(**{"montecarlo.nominal": "identified"}), 4)
    assert known.drawn == pinned.drawn and known.settings.arm == pinned.settings.arm
    assert known.settings.sensor == pinned.settings.sensor
    assert known.settings.nominal != pinned.settings.nominal
    assert known.settings.controller.nominal_b != pinned.settings.controller.nominal_b
    assert "montecarlo.nominal = 'identified'" in unsupported(known.settings)
    again = draw(_study(**{"montecarlo.nominal": "identified"}), 4)
    assert again.settings == known.settings  # deterministic: the probe's noise has its own seeded stream


def test_record_round_trip_is_exact(tmp_path):
    record = run_probe(DEPLOYABLE)
    back = read_record(write_record(record, tmp_path / "probe.csv"), DEPLOYABLE.probe.hold)
    for name in ("t", "v", "y"):
        np.testing.assert_array_equal(getattr(back, name), getattr(record, name))


def test_cli_identify_then_the_same_from_its_record(tmp_path, capsys):
    """`flexarm identify` simulates, fits and writes; fitting its own probe.csv again
    (a bench record) gives the same identified.toml byte for byte."""
    args = ["--set", "preset=deployable", "--set", "nominal.K=20", "--set", "arm.K=22"]
    assert main(["identify", *args, "--out", str(tmp_path / "a")]) == 0
    line = capsys.readouterr().out
    assert "residual RMS" in line and "identified.toml" in line
    for name in ("probe.csv", "identified.toml", "identification.json", "probe.png"):
        assert (tmp_path / "a" / name).is_file()
    record = str(tmp_path / "a" / "probe.csv")
    assert main(["identify", *args, "--record", record, "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "a" / "identified.toml").read_bytes() == (tmp_path / "b" / "identified.toml").read_bytes()
    identified = fa.load_settings(tmp_path / "a" / "identified.toml")
    assert identified.nominal.K == pytest.approx(22, rel=0.05)  # the spring it was not told of


def test_read_record_takes_a_spreadsheets_csv(tmp_path):
    """A byte-order mark, T,V,Y, spaces around fields, blank and whitespace-only lines are a
    spreadsheet's export of the same record, not a malformed one."""
    rows = [f"{0.01 * k!r} , 1.5 , {-math.pi / 2!r}" for k in range(20)]
    path = tmp_path / "bench.csv"
    text = "\ufeffT, V ,Y\r\n" + "\r\n".join(rows[:10]) + "\r\n\r\n   \r\n" + "\r\n".join(rows[10:])
    path.write_bytes(text.encode())
    record = read_record(path, 0.01)
    assert len(record.y) == 20 and record.v[3] == 1.5 and record.y[-1] == -math.pi / 2


@pytest.mark.parametrize(
    "text, needle",
    [
        ("t,v,y\n0,0,0\n0.01,0\n", "line 3 has 2 fields"),
        ("t,v,y\n0,0,0,1\n", "line 2 has 4 fields"),
        ("t;v;y\n0;0;0\n", "header t,v,y, not 't;v;y'"),
        ("t,v,y\n0,0," + "1" * 200_000 + "\n", "not a CSV file t,v,y"),
        ("t,v,y\n" + "".join(f"{0.01 * k},0,{'inf' if k == 7 else 0}\n" for k in range(20)), "y of data row 8 is inf"),
        ("t,v,y\n" + "".join(f"{0.01 * k + (1e-4 if k == 4 else 0)},0,0\n" for k in range(20)), "data row 5 has t"),
        ("t,v,y\n" + "".join(f"{0.01 * k + 3},0,0\n" for k in range(20)), "t = 0 at its first row"),
    ],
)
def test_read_record_names_the_line_and_the_fix(tmp_path, text, needle):
    path = tmp_path / "bench.csv"
    path.write_text(text)
    with pytest.raises(fa.SettingsError, match="--record") as info:
        read_record(path, 0.01)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_read_record_refuses_more_rows_than_a_fit_can_hold(tmp_path):
    from flexarm_sym.settings.validation import MAX_PROBE_SAMPLES

    path = tmp_path / "long.csv"
    path.write_text("t,v,y\n" + "0,0,0\n" * (MAX_PROBE_SAMPLES + 1))
    with pytest.raises(fa.SettingsError, match=f"more than {MAX_PROBE_SAMPLES} rows"):
        read_record(path, 0.01)


def _rest_record(n=200, v=0.0, y=-math.pi / 2):
    from flexarm_sym.simulation.identification import ProbeRecord

    return ProbeRecord(t=np.arange(n) * 0.01, v=np.full(n, v), y=np.full(n, y))


def test_identify_refuses_a_record_that_does_not_move_the_arm():
    """v = 0 (or a probe inside the dead zone): the prior came back as 'the fit', and with
    probe.signs = 'both' a direction was picked by the order of a list. Both are refused."""
    with pytest.raises(fa.SettingsError, match="does not determine the nominal model"):
        identify(DEPLOYABLE, _rest_record())
    with pytest.raises(fa.SettingsError, match="does not decide the actuator's direction"):
        identify(DEPLOYABLE.replace({"probe.signs": "both"}), _rest_record())
    inside = DEPLOYABLE.replace({"probe.amplitudes": [0.1, 0.1, 0.1]})  # |v| < b_r = 0.5 V
    with pytest.raises(fa.SettingsError, match="does not determine the nominal model.*raise probe.amplitudes"):
        identify(inside, run_probe(inside))
    # a reversed arm fitted as designed: the best 'known' fit hardly moves (Kt -> 0), b is the prior's
    flipped = study_base(DEPLOYABLE.replace({"montecarlo.sign_flip_share": 1.0, "montecarlo.n": 20}))
    arm = draw(flipped, 3).settings
    assert arm.arm.input_gain_sign == -1
    with pytest.raises(fa.SettingsError, match="is the actuator reversed\\? set probe.signs = 'both'"):
        identify(arm, run_probe(arm))
    assert identify(arm.replace({"probe.signs": "both"}), run_probe(arm)).sign == -1


def test_identify_refuses_a_record_it_cannot_fit_instead_of_a_traceback():
    """y in degrees; v so large that the model leaves the floats (was numpy's LinAlgError)."""
    with pytest.raises(fa.SettingsError, match="y must be the link angle in rad"):
        identify(DEPLOYABLE, _rest_record(y=-90.0))
    with pytest.raises(fa.SettingsError, match="left the finite range"):
        identify(DEPLOYABLE, _rest_record(v=1e300))
    huge = DEPLOYABLE.replace({"probe.amplitudes": [1e300, 1e300, 1e300]})
    with pytest.raises(fa.SettingsError, match="left the finite range"):
        identify(huge, run_probe(huge))


def test_a_reversed_model_reverses_the_users_chain_gain_too():
    """with_nominal_model on a motor reversed: controller.nominal_b and observer.input_gain
    that the user set (not the model's b) keep their size and take the model's sign; a
    nominal_b of the other sign than nominal.Kt (the controller pushing the wrong way:
    RMS(e) 1.4e3 rad on the deployable preset) is refused."""
    s = fa.preset("paper").with_nominal_pinned()
    assert s.controller.nominal_b == 1.0  # the user's (the paper's gamma), not the model's b
    reversed_model = s.with_nominal_model({"Kt": -s.nominal_value("Kt"), "Kb": -s.nominal_value("Kb")})
    assert reversed_model.controller.nominal_b == -s.controller.nominal_b
    assert reversed_model.observer.input_gain == -s.observer.input_gain
    back = reversed_model.with_nominal_model({"Kt": s.nominal_value("Kt"), "Kb": s.nominal_value("Kb")})
    assert back == s
    with pytest.raises(fa.SettingsError, match="controller.nominal_b = 0.0008: must be of the sign of nominal.Kt"):
        DEPLOYABLE.replace({"nominal.Kt": -10.0, "nominal.Kb": -0.976})


def test_cli_identify_says_which_design_constants_do_not_follow_the_fit(tmp_path, capsys):
    """preset=deployable then arm.K = 22: the preset's nominal_b is the b of K = 20, not the
    prior's (the arm's, K = 22), so it stays as set; the run says so rather than claiming the
    constants follow the fit."""
    args = ["--set", "preset=deployable", "--set", "arm.K=22", "--out", str(tmp_path / "a")]
    assert main(["identify", *args]) == 0
    out = capsys.readouterr().out
    assert "note: controller.nominal_b = 0.0008, observer.input_gain = 0.0008 kept as set" in out
    summary = json.loads((tmp_path / "a" / "identification.json").read_text())
    assert summary["kept_design_constants"] == {"controller.nominal_b": 0.0008, "observer.input_gain": 0.0008}
