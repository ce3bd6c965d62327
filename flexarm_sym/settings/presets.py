"""The presets: each a function returning a complete, validated :class:`~flexarm_sym.settings.Settings`."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import SettingsError
from ..formulas import premise_inductance, unit_chain_input_gain
from .coercion import _did_you_mean
from .overrides import apply_overrides
from .schema import Settings
from .validation import validate


def paper_settings() -> Settings:
    """The paper's printed values (Table 1, Section 5) and the [default]s of docs/control_law.md.

    Returns
    -------
    Settings
        The ``paper`` preset.
    """
    return validate(Settings())


def consistent_settings() -> Settings:
    """Table 1 with L chosen so that the paper's premise Kt K = J1 J2 N L holds.

    L = Kt K / (J1 J2 N) = 0.08 H makes the unit-chain input gain 1; observer poles
    all at -5 (Hurwitz) and gamma = 1e-12 slow the Nussbaum argument: the paper's law
    where its theorem's assumptions are true. Simulated with the default cvodes (its
    stall at 0.85 s was CasADi's qr linear solver, see ``simulation.linear_solver``).

    Returns
    -------
    Settings
        The ``consistent`` preset.
    """
    s = Settings(preset="consistent")
    a = s.arm
    return apply_overrides(
        s,
        {
            "arm.L": premise_inductance(Kt=a.Kt, K=a.K, J1=a.J1, J2=a.J2, N=a.N),
            "observer.poles": [-5.0] * 5,
            "controller.nussbaum_gain": 1e-12,
        },
    )


def designed_settings() -> Settings:
    """Table 1's real arm (L = 100 H) with the paper's structure made to track.

    See ``scripts/design_study.py`` and the README for how each value was chosen.

    Returns
    -------
    Settings
        The ``designed`` preset.
    """
    s = Settings(preset="designed")
    a = s.arm
    b = unit_chain_input_gain(Kt=a.Kt, K=a.K, J1=a.J1, J2=a.J2, N=a.N, L=a.L)
    return apply_overrides(s, DESIGNED_OVERRIDES | {"observer.input_gain": b, "controller.nominal_b": b})


# The join coefficients are the output of `flexarm plan-reference --join-time 5` on this
# preset (planning.plan_join: least max |u*| = 1.56 kV; tests/test_planning.py re-plans).
DESIGNED_JOIN_COEFFICIENTS = (
    -0.16110172175778503,
    -0.0765097433447914,
    -0.14483719348665114,
    0.11614319580548507,
    -0.07035801996028625,
    0.05794879926843653,
)

DESIGNED_OVERRIDES: dict[str, Any] = {
    "observer.poles": [-20.0] * 5,
    "observer.scaling": "unit_chain",
    "observer.input_direction": "nussbaum",
    "initial.xhat": [0.03, 0.01, 0.0, 0.0, 0.0],
    "controller.c": [2.0] * 5,
    "controller.omega_n": 60.0,
    "controller.nussbaum_gain": 1e-6,
    "controller.v_max": 3000.0,
    "controller.limit_compensation": True,
    "reference.join_time": 5.0,
    "reference.join_coefficients": list(DESIGNED_JOIN_COEFFICIENTS),
}


def robust_settings() -> Settings:
    """The designed preset for an actuator whose sign is not known: the start-up sign identifier.

    ``controller.direction = 'identified'``: two nominal-model predictors of y (input as
    designed and reversed) decide the sign in the first half second, under the designed 3 kV
    limit (:mod:`flexarm_sym.model.sign_identifier`).
    See ``scripts/sign_identifier.py`` for how the values were chosen.

    Returns
    -------
    Settings
        The ``robust`` preset.
    """
    base = designed_settings()
    return apply_overrides(dataclasses.replace(base, preset="robust"), ROBUST_OVERRIDES)


ROBUST_OVERRIDES: dict[str, Any] = {
    "controller.direction": "identified",
    "controller.identification_scale": 3e-4,
    "controller.identification_evidence": 1e-3,
}


def deployable_settings() -> Settings:
    """The designed arm and reference for the bench it will meet: a sampled controller, a real encoder.

    The controller runs at 1 kHz on a 16-bit encoder (2 pi / 65536 rad per count) with
    1e-4 rad of white noise and a 1e-4 rad offset on y, under the designed 3 kV limit. Its
    structure is ``controller.law = 'flatness'`` with ``fuzzy.prior = 'nominal'``
    (docs/deployable.md); its gains were found by ``flexarm tune`` (provenance in
    :data:`DEPLOYABLE_PROVENANCE`). The paper's backstepping tracks on this bench at no
    setting the tune tried (``scripts/tune/backstepping``, ``scripts/deployable_study.md``).

    Returns
    -------
    Settings
        The ``deployable`` preset.
    """
    base = designed_settings()
    return apply_overrides(dataclasses.replace(base, preset="deployable"), DEPLOYABLE_OVERRIDES)


# Found by flexarm tune (trial 30 of 48, objective 3.777 against
# 4.765 for the hand-set start, scripts/tune/deployable_start.toml); the study is
# scripts/tune/deployable/ (summary.json, trials.csv), and tests/test_tune.py checks that this
# preset is its best.toml.
DEPLOYABLE_PROVENANCE: dict[str, Any] = {
    "command": (
        "flexarm tune --config scripts/tune/deployable_start.toml --trials 48 --seed 1 --workers 2 "
        "--out scripts/tune/deployable"
    ),
    "objective": 3.777302411234469,
    "baseline_objective": 4.7645833066448695,
    "trial": 30,
    "date": "2026-12-18",
}
DEPLOYABLE_OVERRIDES: dict[str, Any] = {
    "controller.law": "flatness",
    "fuzzy.prior": "nominal",
    "observer.poles": [-3.4411845873079496] * 5,
    "controller.c": [1.5410838727748195] * 5,
    "controller.sigma": [35.213673842577805] * 3,
    "controller.omega_n": 48.743675155660945,  # the command filters are held by the flatness law
    "controller.varsigma": 0.8137142072162029,
    "filter.tau": 0.003622173309134952,
    "fuzzy.width": 1.1146311092565082,
    "controller.sample_period": 1e-3,
    "sensor.resolution": 2 * math.pi / 65536,
    "sensor.noise_std": 1e-4,
    "sensor.y_bias": 1e-4,
}

PRESETS = {
    "paper": paper_settings,
    "consistent": consistent_settings,
    "designed": designed_settings,
    "robust": robust_settings,
    "deployable": deployable_settings,
}


def preset(name: str) -> Settings:
    """Return the named preset.

    Parameters
    ----------
    name : str
        ``"paper"``, ``"consistent"``, ``"designed"`` or ``"robust"`` (the keys of ``PRESETS``).

    Returns
    -------
    Settings
        The preset's settings.

    Raises
    ------
    SettingsError
        For an unknown name (with a "did you mean").
    """
    if name not in PRESETS:
        raise SettingsError(f"preset = {name!r}: unknown; {_did_you_mean(name, list(PRESETS))}")
    return PRESETS[name]()
