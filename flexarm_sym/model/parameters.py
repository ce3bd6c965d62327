"""The parameter vector p: settings turned into numbers, and its symbolic twin.

Every CasADi Function of the model takes p as one input, so a single Function (and a
single generated C file) serves every setting: no physical value is ever folded into an
expression. Choices written as strings in the settings enter p as 0/1 flags. The true
plant (``arm.*``, ``dead_zone.*``) and the controller's nominal model (``nominal.*``,
an unset entry written out as the true value) are separate entries, so that the
controller's Functions can be shown not to depend on the true plant.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..design import gains_from_poles
from ..settings import NOMINAL_SOURCE, Settings

_SCALARS = [
    ("arm", ["J1", "J2", "F1", "F2", "K", "N", "m", "g", "d", "Kt", "Kb", "R", "L", "input_gain_sign"]),
    ("dead_zone", ["m_r", "m_l", "b_r", "b_l"]),
]
# The entries of p that are switches (a sign, 0/1 flags, a choice's index), not quantities:
# scaling them means nothing, and the C fuzz test and the dependency check leave them alone.
FLAGS = (
    "arm.input_gain_sign",
    "observer.input_is_v",
    "observer.nussbaum_direction",
    "observer.unit_chain",
    "observer.start_matched",
    "controller.limit_compensation",
    "controller.nussbaum_evidence_z",
    "controller.consistent_init",
    "controller.direction_identified",
    "fuzzy.prior_nominal",
    "controller.law_flatness",
)
_VECTORS = {
    "observer.k": 5,
    "controller.c": 5,
    "controller.sigma": 3,
    "fuzzy.centres": 5,
    "reference.join_coefficients": 6,
    "initial.x": 5,
    "initial.xhat": 5,
}


def observer_gains(s: Settings) -> tuple[float, ...]:
    """The observer gains in force: ``observer.k``, or placed from ``observer.poles`` (eq. 22).

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    tuple of float
        k1..k5.
    """
    if s.observer.k is not None:
        return s.observer.k
    assert s.observer.poles is not None, "validated settings give observer.k or observer.poles"
    return gains_from_poles(s.observer.poles)


def _entries(s: Settings):
    for section, keys in _SCALARS:
        for key in keys:
            yield f"{section}.{key}", float(getattr(getattr(s, section), key))
    yield "sensor.y_bias", s.sensor.y_bias
    yield "sensor.resolution", s.sensor.resolution
    for key in NOMINAL_SOURCE:
        yield f"nominal.{key}", s.nominal_value(key)
    o, c = s.observer, s.controller
    for i, k in enumerate(observer_gains(s)):
        yield f"observer.k[{i}]", k
    yield "observer.input_is_v", float(o.input == "v")
    yield "observer.input_gain", o.input_gain
    yield "observer.nussbaum_direction", float(o.input_direction == "nussbaum")
    yield "observer.unit_chain", float(o.scaling == "unit_chain")
    yield "observer.start_matched", float(o.start == "matched")
    for i, v in enumerate(c.c):
        yield f"controller.c[{i}]", v
    for i, v in enumerate(c.sigma):
        yield f"controller.sigma[{i}]", v
    for key in ("omega_n", "varsigma", "nussbaum_gain", "nominal_b", "nussbaum_cap", "nussbaum_rate_scale", "v_max"):
        yield f"controller.{key}", float(getattr(c, key))
    yield "controller.limit_compensation", float(c.limit_compensation)
    yield "controller.nussbaum_evidence_z", float(c.nussbaum_evidence == "z5")
    yield "controller.consistent_init", float(("none", "rate", "rate_acceleration").index(c.consistent_init))
    yield "controller.direction_identified", float(c.direction == "identified")
    yield "controller.law_flatness", float(c.law == "flatness")
    for key in ("identification_scale", "identification_evidence"):
        yield f"controller.{key}", float(getattr(c, key))
    for i, v in enumerate(s.fuzzy.centres):
        yield f"fuzzy.centres[{i}]", v
    yield "fuzzy.width", s.fuzzy.width
    yield "fuzzy.prior_nominal", float(s.fuzzy.prior == "nominal")
    yield "filter.tau", s.filter.tau
    for key in ("amplitude", "frequency", "phase", "offset", "transition_rate", "join_time"):
        yield f"reference.{key}", getattr(s.reference, key)
    for i, v in enumerate(s.reference.join_coefficients):
        yield f"reference.join_coefficients[{i}]", v
    for i, v in enumerate(s.initial.x):
        yield f"initial.x[{i}]", v
    for i, v in enumerate(s.initial.xhat):
        yield f"initial.xhat[{i}]", v


def parameter_names() -> list[str]:
    """Names of p's entries, in order (the same for every setting).

    Returns
    -------
    list of str
        ``arm.J1``, ..., ``observer.k[0]``, ...; string choices enter as 0/1 flags such as
        ``observer.unit_chain``.
    """
    return [name for name, _ in _entries(Settings())]


def parameter_vector(s: Settings) -> np.ndarray:
    """p for the settings ``s``, in the order of :func:`parameter_names`.

    Parameters
    ----------
    s : Settings
        The settings.

    Returns
    -------
    numpy.ndarray
        p, float64, one entry per name.
    """
    return np.array([v for _, v in _entries(s)], dtype=float)


class SymbolicParameters:
    """Named access to the entries of a symbolic p: ``P["arm.J1"]``, ``P.vector("controller.c")``.

    Parameters
    ----------
    p : casadi.SX or casadi.MX
        The symbolic parameter vector, in the order of :func:`parameter_names`.
    """

    def __init__(self, p: ca.SX):
        self.p = p
        self.index = {name: i for i, name in enumerate(parameter_names())}

    def __getitem__(self, name: str) -> ca.SX:
        return self.p[self.index[name]]

    def vector(self, name: str) -> list[ca.SX]:
        """The entries of a vector setting, such as ``controller.c``.

        Parameters
        ----------
        name : str
            The setting's name without its index.

        Returns
        -------
        list of casadi.SX
            ``p[name[0]]``, ``p[name[1]]``, ...
        """
        return [self.p[self.index[f"{name}[{i}]"]] for i in range(_VECTORS[name])]
