"""Drawing: the plants of a study, each from ``default_rng([seed, index])`` in a fixed order."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import SettingsError
from ...settings import Settings
from ..identification import identified_nominal

PERTURBED = (
    "arm.J1",
    "arm.J2",
    "arm.F1",
    "arm.F2",
    "arm.K",
    "arm.m",
    "arm.d",
    "arm.Kt",
    "arm.Kb",
    "arm.R",
    "arm.L",
    "dead_zone.m_r",
    "dead_zone.m_l",
    "dead_zone.b_r",
    "dead_zone.b_l",
)
SIGN = "arm.input_gain_sign"
X0 = tuple(f"initial.x[{i}]" for i in range(5))


@dataclass(frozen=True)
class Sample:
    """One drawn plant: its settings and what was drawn."""

    index: int
    settings: Settings
    drawn: dict[str, float]


def _get(s: Settings, dotted: str) -> float:
    section, _, key = dotted.partition(".")
    return float(getattr(getattr(s, section), key))


def study_base(settings: Settings) -> Settings:
    """The settings every sample starts from.

    The controller's nominal model is pinned to the configured plant, so that perturbing
    ``arm.*`` and ``dead_zone.*`` leaves it alone.

    Parameters
    ----------
    settings : Settings
        The configured settings (with ``montecarlo.*``).

    Returns
    -------
    Settings
        :meth:`Settings.with_nominal_pinned` of them.
    """
    return settings.with_nominal_pinned()


def arm_as_nominal(s: Settings, rng: np.random.Generator, error: float) -> Settings:
    """``montecarlo.nominal = 'arm'``: the controller's nominal model set to the sample's own arm.

    Each drawn value (:data:`PERTURBED`) enters ``nominal.*`` times exp(error z), z ~ N(0, 1)
    from ``rng`` (a relative error of standard deviation ~error that keeps every value's
    sign), N and g as they are, Kt and Kb times the arm's input sign (a reversed actuator
    handed over as the motor wired the other way round); the design constants that follow from the nominal model
    (``controller.nominal_b`` and ``observer.input_gain``, where they equal its unit-chain
    input gain b = Kt K / (J1 J2 N L), as the designed presets set them) follow it. What an
    identification of that accuracy would hand the controller.

    Parameters
    ----------
    s : Settings
        The sample's settings (its drawn arm; the study's pinned nominal model).
    rng : numpy.random.Generator
        The sample's stream for the errors.
    error : float
        ``montecarlo.nominal_error``.

    Returns
    -------
    Settings
        The sample with its nominal model replaced.
    """
    z = rng.standard_normal(len(PERTURBED))
    values = {name.partition(".")[2]: _get(s, name) * float(np.exp(error * zk)) for name, zk in zip(PERTURBED, z)}
    values |= {key: float(getattr(s.arm, key)) for key in ("N", "g")}
    # the arm as it is: a reversed actuator is the motor wired the other way round (Kt, Kb < 0)
    values |= {key: values[key] * s.arm.input_gain_sign for key in ("Kt", "Kb")}
    return s.with_nominal_model(values)


def draw(base: Settings, index: int) -> Sample:
    """Sample ``index`` of the study on ``base`` (which :func:`study_base` returned).

    The draws come from ``default_rng([seed, index])`` in a fixed order (the parameter
    factors, the sign flip, the x(0) offsets, then the seed of the sample's sensor noise),
    so switching a disturbance on does not change the plants drawn. With
    ``montecarlo.nominal = 'identified'`` the sample's nominal model is the fit of a
    simulated probe on its arm (:func:`~flexarm_sym.simulation.identification.identified_nominal`,
    the probe's noise seeded from ``default_rng([seed, index, 2])``).

    Parameters
    ----------
    base : Settings
        The study's base settings.
    index : int
        The sample, in [0, montecarlo.n).

    Returns
    -------
    Sample
        Its settings and what was drawn.

    Raises
    ------
    SettingsError
        If ``index`` is not a sample index.
    """
    mc = base.montecarlo
    if not (isinstance(index, int) and 0 <= index < mc.n):
        raise SettingsError(f"--sample {index!r}: must be a sample index in [0, montecarlo.n = {mc.n})")
    rng = np.random.default_rng([mc.seed, index])
    factors = rng.uniform(1 - mc.spread, 1 + mc.spread, size=len(PERTURBED))
    flip = rng.uniform() < mc.sign_flip_share
    offsets = rng.uniform(-1.0, 1.0, size=5) * np.asarray(mc.x0_spread)
    noise_seed = int(rng.integers(2**63))
    changes: dict[str, Any] = {name: _get(base, name) * f for name, f in zip(PERTURBED, factors)}
    changes[SIGN] = -base.arm.input_gain_sign if flip else base.arm.input_gain_sign
    changes["initial.x"] = [float(v) for v in np.asarray(base.initial.x) + offsets]
    changes["sensor.noise_seed"] = noise_seed  # used when sensor.noise_std > 0
    s = base.replace(changes)
    if mc.nominal == "arm":  # its own stream: the plants, starts and noise seeds stay those of 'pinned'
        s = arm_as_nominal(s, np.random.default_rng([mc.seed, index, 1]), mc.nominal_error)
    elif mc.nominal == "identified":  # the probe's sensor noise from a third stream, for the same reason
        s = identified_nominal(s, int(np.random.default_rng([mc.seed, index, 2]).integers(2**63)))
    drawn = {name: float(changes[name]) for name in PERTURBED} | {SIGN: float(changes[SIGN])}
    drawn |= {name: float(v) for name, v in zip(X0, changes["initial.x"])}
    return Sample(index=index, settings=s, drawn=drawn)
