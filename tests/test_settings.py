"""Settings: the paper preset, TOML round trips, overrides and validation messages."""

import dataclasses
import math
import subprocess
import sys

import pytest

import flexarm_sym as fa
from flexarm_sym.errors import SettingsError
from flexarm_sym.settings import SECTIONS, parse_override, settings_to_dict


def test_paper_preset_holds_the_printed_values(paper):
    a = paper.arm
    assert (a.J1, a.J2, a.F1, a.F2, a.K, a.N, a.m, a.g, a.Kt, a.Kb, a.R, a.L) == (
        50,
        50,
        0.01,
        0.01,
        20,
        1,
        0.1,
        9.8,
        10,
        0.976,
        2,
        100,
    )
    assert paper.observer.k == (10, 10, 2, 2, 0.01)
    assert paper.controller.c == (60, 15, 60, 10, 10)
    assert paper.controller.sigma == (20, 20, 20)
    assert (paper.controller.omega_n, paper.controller.varsigma) == (900, 0.9)
    assert paper.initial.x == (0.03, 0.01, 0, 0, 0)
    assert paper.controller.nussbaum_gain == 1 and paper.controller.v_max == math.inf
    assert paper.reference.transition_rate == 0 and paper.observer.input_gain == 1


def test_every_field_documents_unit_and_source():
    from dataclasses import fields

    for cls in SECTIONS.values():
        for f in fields(cls):
            assert f.metadata["unit"] and f.metadata["source"] and f.metadata["doc"], f.name


@pytest.mark.parametrize("name", ["paper", "consistent", "designed"])
def test_toml_round_trip(name, tmp_path):
    s = fa.preset(name)
    path = tmp_path / "s.toml"
    fa.save_settings(s, path)
    assert fa.load_settings(path) == s


def test_round_trip_with_complex_poles(tmp_path):
    s = fa.paper_settings().replace({"observer.poles": ["-2+1j", [-2, -1], -3, -4, -5]})
    assert s.observer.k is None and s.observer.poles[0] == complex(-2, 1)
    path = tmp_path / "s.toml"
    fa.save_settings(s, path)
    assert fa.load_settings(path) == s
    assert fa.observer_gains(s) == pytest.approx([16, 100, 308, 475, 300])  # (s^2+4s+5)(s+3)(s+4)(s+5)


def test_file_overrides_its_preset(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('preset = "designed"\n[controller]\nomega_n = 123.0\n[observer]\nk = [1, 2, 3, 4, 5]\n')
    s = fa.load_settings(path)
    assert s.preset == "designed" and s.controller.omega_n == 123
    assert s.observer.k == (1, 2, 3, 4, 5) and s.observer.poles is None
    assert s.arm == fa.designed_settings().arm


def test_parse_override_reads_toml_values():
    assert parse_override("controller.c=[1,2,3,4,5]") == ("controller.c", [1, 2, 3, 4, 5])
    assert parse_override("observer.input=v") == ("observer.input", "v")
    assert parse_override("controller.v_max=inf") == ("controller.v_max", math.inf)
    assert parse_override("controller.limit_compensation=true") == ("controller.limit_compensation", True)


@pytest.mark.parametrize(
    "overrides,message",
    [
        ({"arm.J1": -1}, r"arm\.J1 = -1\.0: must be a finite number > 0"),
        ({"arm.L": 0}, r"arm\.L"),
        ({"controller.varsigma": 1.5}, r"controller\.varsigma = 1\.5: must be in \(0, 1\]"),
        ({"controller.omega_n": 0}, r"controller\.omega_n"),
        ({"dead_zone.b_l": 0.1}, r"dead_zone\.b_l = 0\.1: must be < 0"),
        ({"dead_zone.b_r": -0.1}, r"dead_zone\.b_r"),
        ({"dead_zone.m_l": 0}, r"dead_zone\.m_l"),
        ({"filter.tau": 0}, r"filter\.tau"),
        ({"controller.sigma": [1, 0, 1]}, r"controller\.sigma\[1\]"),
        ({"controller.c": [1, 1, 1, 1, -1]}, r"controller\.c\[4\]"),
        ({"controller.c": [1, 1]}, r"controller\.c has 2 entries: must have exactly 5"),
        ({"controller.nussbaum_gain": 0}, r"controller\.nussbaum_gain"),
        ({"initial.x": [0, float("nan"), 0, 0, 0]}, r"initial\.x\[1\]"),
        ({"observer.input": "w"}, r"observer\.input = 'w': must be one of 'u', 'v'"),
        ({"observer.k": [1, 2, 3, 4, 5], "observer.poles": [-1] * 5}, r"both given"),
        ({"observer.poles": ["-1+1j", -1, -1, -1, -1]}, r"no conjugate partner"),
        ({"observer.poles": ["1+x", -1, -1, -1, -1]}, r"complex pole is written like"),
        ({"arm.input_gain_sign": 2}, r"arm\.input_gain_sign = 2\.0: must be \+1 or -1"),
        ({"arm.J1": "heavy"}, r"arm\.J1 = 'heavy': must be a number"),
        ({"controler.c": [1] * 5}, r"unknown section 'controler'.*did you mean 'controller'"),
        ({"controller.omegan": 3}, r"unknown setting 'controller\.omegan'.*did you mean 'omega_n'"),
        ({"preset": "papr"}, r"preset = 'papr': unknown.*did you mean 'paper'"),
        ({"simulation.integrator": "euler"}, r"simulation\.integrator"),
    ],
)
def test_validation_names_the_setting(overrides, message, paper):
    with pytest.raises(fa.SettingsError, match=message):
        paper.replace(overrides)


def test_bad_toml_file_is_a_settings_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[arm\nJ1 = 3")
    with pytest.raises(fa.SettingsError, match="not valid TOML"):
        fa.load_settings(path)
    path.write_text("[arms]\nJ1 = 3\n")
    with pytest.raises(fa.SettingsError, match=r"unknown section \[arms\].*did you mean 'arm'"):
        fa.load_settings(path)
    with pytest.raises(fa.SettingsError, match="not found"):
        fa.load_settings(tmp_path / "missing.toml")


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["simulate", "--set", "controller.varsigma=2"], "controller.varsigma"),
        (["simulate", "--set", "arm.J1"], "section.key=value"),
        (["simulate", "--set", "observer.k=[1,2]"], "observer.k has 2 entries"),
        (["simulate", "--config", "/nonexistent.toml"], "not found"),
    ],
)
def test_cli_bad_setting_is_one_line_and_exit_2(argv, fragment):
    proc = subprocess.run([sys.executable, "-m", "flexarm_sym.cli", *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in proc.stderr


def test_settings_dict_omits_unset_gains(paper):
    d = settings_to_dict(paper.replace({"observer.poles": [-1] * 5}))
    assert "k" not in d["observer"] and d["observer"]["poles"] == [-1.0] * 5


def _counting_validators(monkeypatch):
    """Wrap every validator of settings.validation.VALIDATORS to record the sections it reads."""
    from flexarm_sym.settings import validation

    ran: list[tuple[str, ...]] = []

    def wrap(reads, check):
        def counted(s):
            ran.append(reads)
            check(s)

        return reads, counted

    monkeypatch.setattr(validation, "VALIDATORS", tuple(wrap(r, c) for r, c in validation.VALIDATORS))
    return ran


def test_a_validated_settings_is_not_validated_again(monkeypatch):
    """Validate once at the boundary: a preset (validated) passes validate, build_model and
    simulate's entry without a validator running; a copy made by dataclasses.replace (a new,
    unchecked object) is checked again in full."""
    from flexarm_sym.settings import validate
    from flexarm_sym.settings.validation import VALIDATORS, is_validated

    s = fa.preset("designed")
    assert is_validated(s)
    ran = _counting_validators(monkeypatch)
    assert validate(s) is s
    assert ran == []
    copy = dataclasses.replace(s, preset="designed")
    assert not is_validated(copy)
    validate(copy)
    assert len(ran) == len(VALIDATORS) and is_validated(copy)


def test_replace_runs_only_the_validators_of_the_changed_sections(monkeypatch):
    """--verify's tighter rerun changes simulation.* only: the simulation's validator and the
    sampling's (which reads the simulation's grid) run, no other."""
    from flexarm_sym.simulation.simulation import verification_settings

    s = fa.preset("deployable")
    ran = _counting_validators(monkeypatch)
    tight, _ = verification_settings(s)
    assert ran == [("simulation",), ("controller", "sensor", "simulation")]
    assert tight == dataclasses.replace(s).replace(
        {"simulation.rtol": s.simulation.rtol / 10, "simulation.atol": s.simulation.atol / 10}
        | {"simulation.fixed_step": s.simulation.fixed_step / 2, "simulation.max_steps": 2 * s.simulation.max_steps}
    )


@pytest.mark.parametrize(
    "overrides",
    [
        {"simulation.dt_out": 1.5e-3},  # not a multiple of the deployable preset's sample period
        {"controller.sample_period": 0.0},  # the encoder then needs a sampled controller
        {"sensor.noise_std": -1.0},
        {"arm.J1": 0.0, "simulation.rtol": 2.0},  # the first in validation order is reported
        {"observer.poles": [1.0] * 5},
        {"simulation.t_final": 1e9},
        {"stability.Q": [[1.0 if i == j else 2.0 for j in range(5)] for i in range(5)]},
    ],
    ids=repr,
)
def test_replace_on_a_validated_base_says_what_full_validation_says(overrides):
    """The validators a change cannot fail pass again on the validated base, so skipping them
    gives the error a full validation of the same settings gives."""
    from flexarm_sym.settings import validate

    base = fa.preset("deployable")
    with pytest.raises(SettingsError) as partial:
        base.replace(overrides)
    with pytest.raises(SettingsError) as full:
        dataclasses.replace(base).replace(overrides)  # an unvalidated base: validated in full
    assert str(partial.value) == str(full.value)
    # and the full path is validate's own message on the assembled settings
    with pytest.raises(SettingsError) as direct:
        validate(dataclasses.replace(base, **_sections_of(base, overrides)))
    assert str(direct.value) == str(partial.value)


def _sections_of(base, overrides):
    from flexarm_sym.settings.coercion import _coerce

    out: dict = {}
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        out.setdefault(section, {})[key] = _coerce(section, key, value)
    return {k: dataclasses.replace(getattr(base, k), **v) for k, v in out.items()}
