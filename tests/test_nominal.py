"""The controller's nominal model: the controller never reads the true plant (issue 11)."""

import casadi as ca
import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.model.closed_loop import SLICES, build_functions

TRUE_PLANT = {
    "arm.J1": 61.0,
    "arm.J2": 42.0,
    "arm.F1": 0.02,
    "arm.F2": 0.005,
    "arm.K": 17.0,
    "arm.N": 1.2,
    "arm.m": 0.13,
    "arm.d": 0.4,
    "arm.Kt": 11.5,
    "arm.Kb": 0.8,
    "arm.R": 2.4,
    "arm.L": 90.0,
    "dead_zone.m_r": 1.3,
    "dead_zone.m_l": 0.7,
    "dead_zone.b_r": 0.9,
    "dead_zone.b_l": -0.2,
}
CONTROLLER_SIGNALS = ("v_cmd", "v", "u_obs", "alpha", "ab_dot", "z", "r", "a", "N", "zeta_dot", "F", "xh_physical", "T")


@pytest.mark.parametrize("name", ["designed", "paper", "consistent"])
def test_controller_output_ignores_the_true_plant_at_a_fixed_state(name, rng):
    """Same controller state and measured y, a different arm and dead zone: every controller
    signal and the controller's own state derivative are bit-identical; the plant's are not."""
    nominal = fa.preset(name).with_nominal_pinned()
    perturbed = nominal.replace(TRUE_PLANT)
    a, b = fa.build_model(nominal), fa.build_model(perturbed)
    assert not np.array_equal(a.p, b.p)
    ctrl = slice(SLICES["x"].stop, None)
    for _ in range(50):
        X = rng.normal(size=a.n_states)
        X[SLICES["zeta"].start] = rng.uniform(-2, 2)
        t = rng.uniform(0, 20)
        sa, sb = a.evaluate_signals([t], X[None, :]), b.evaluate_signals([t], X[None, :])
        for key in CONTROLLER_SIGNALS:
            np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)
        da, db = (np.asarray(m.closed_loop(t, X, m.p)).ravel() for m in (a, b))
        np.testing.assert_array_equal(da[ctrl], db[ctrl])
        assert not np.array_equal(da[:5], db[:5])


def test_controller_depends_structurally_on_no_true_plant_entry():
    """The Jacobian of the controller's part of the loop with respect to p has no column for
    arm.* or dead_zone.* (structural sparsity, not a numerical accident)."""
    f = build_functions(False)
    t, X, p = ca.SX.sym("t"), ca.SX.sym("X", SLICES["evidence"].stop), ca.SX.sym("p", len(fa.parameter_names()))
    dX = f["closed_loop"](t, X, p)
    sig = f["signals"].call({"t": t, "X": X, "p": p})
    ctrl = ca.vertcat(dX[SLICES["x"].stop :], sig["v"], sig["v_cmd"])
    used = set(ca.jacobian(ctrl, p).sparsity().get_col())
    names = fa.parameter_names()
    touched = sorted(names[j] for j in used if names[j].startswith(("arm.", "dead_zone.")))
    assert touched == []
    assert {"nominal.b_r", "nominal.m_l", "controller.c[0]"} <= {names[j] for j in used}
    # the chain scaling T enters where the controller maps physical values into chain units
    x0 = f["initial_state"](p)
    init_used = {names[j] for j in set(ca.jacobian(x0[SLICES["x"].stop :], p).sparsity().get_col())}
    assert "nominal.K" in init_used and not any(n.startswith(("arm.", "dead_zone.")) for n in init_used)
    plant_used = {names[j] for j in set(ca.jacobian(dX[:5], p).sparsity().get_col())}
    assert {"arm.J1", "arm.L", "dead_zone.b_r"} <= plant_used


def test_unset_nominal_values_follow_the_arm_and_pinning_writes_them_out():
    s = fa.designed_settings()
    assert s.nominal.K is None and s.nominal_value("K") == s.arm.K == 20.0
    moved = s.replace({"arm.K": 25.0})
    assert moved.nominal_value("K") == 25.0  # a preset's controller is designed on its arm
    pinned = s.with_nominal_pinned().replace({"arm.K": 25.0})
    assert pinned.nominal.K == 20.0 and pinned.nominal_value("b_l") == -0.5
    names = fa.parameter_names()
    p = fa.parameter_vector(pinned)
    assert p[names.index("nominal.K")] == 20.0 and p[names.index("arm.K")] == 25.0
    with pytest.raises(fa.SettingsError, match="nominal.b_l = 0.3: must be < 0"):
        s.replace({"nominal.b_l": 0.3})
    with pytest.raises(fa.SettingsError, match="nominal.K = -1.0: must be a finite number > 0, or unset for arm.K"):
        s.replace({"nominal.K": -1.0})


def test_pinned_settings_round_trip_through_toml(tmp_path):
    s = fa.designed_settings().with_nominal_pinned().replace({"arm.K": 22.0})
    fa.save_settings(s, tmp_path / "s.toml")
    assert fa.load_settings(tmp_path / "s.toml") == s
