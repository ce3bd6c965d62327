"""The arm's design formulas on plain numbers: a leaf module (it imports only the errors).

The paper assumes the chain of (3) has unit gains, which needs Kt K = J1 J2 N L. On
Table 1 the chain gains are K/(J1 N), Kt/J2 and 1/L; in the scaled coordinates
s = T x with T = diag(1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2)) the chain is
s1' = s2, s2' = f2 + s3, s3' = s4, s4' = f4 + s5, s5' = f5 + b u with the single input
gain b = Kt K / (J1 J2 N L).

Each formula is written once, here, and takes the numbers it needs as keyword arguments:
the settings' presets and validation call it with floats, :mod:`flexarm_sym.design` with an
arm's fields, and :func:`flexarm_sym.model.plant.chain_scaling` with CasADi symbols (the
arithmetic is the same for both).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from .errors import DesignError


def gains_from_poles(poles: Iterable[complex | float | str]) -> tuple[float, ...]:
    """Observer gains k1..k5 with p(s) = prod (s - pole) = s^5 + k1 s^4 + ... + k5, eq. (22).

    Parameters
    ----------
    poles : sequence of complex
        Five poles (numbers, or strings such as ``"-4+1j"``); complex poles must come in
        conjugate pairs (the gains are real).

    Returns
    -------
    tuple of float
        k1..k5.

    Raises
    ------
    DesignError
        If a complex pole has no conjugate partner.
    """
    values = [complex(p) for p in poles]
    remaining = list(values)
    while remaining:
        p = remaining.pop(0)
        if abs(p.imag) > 0:
            match = [i for i, q in enumerate(remaining) if abs(q - p.conjugate()) <= 1e-12 * max(1.0, abs(p))]
            if not match:
                raise DesignError(
                    f"observer.poles: {p} has no conjugate partner; complex poles come in pairs (add {p.conjugate()})"
                )
            remaining.pop(match[0])
    coeffs = np.poly(values)
    return tuple(float(c) for c in np.real(coeffs[1:]))


def chain_scaling(*, K: Any, J1: Any, N: Any, Kt: Any, J2: Any) -> tuple[Any, Any]:
    """The two non-unit entries of T in s = T x: T = (1, 1, t3, t3, t5).

    Parameters
    ----------
    K, J1, N, Kt, J2 : float or casadi.SX
        Joint stiffness [N m/rad], link inertia [kg m^2], gear ratio, torque constant
        [N m/A], rotor inertia [kg m^2].

    Returns
    -------
    t3 : float or casadi.SX
        K / (J1 N).
    t5 : float or casadi.SX
        K Kt / (J1 N J2).
    """
    return K / (J1 * N), K * Kt / (J1 * N * J2)


def unit_chain_input_gain(*, Kt: float, K: float, J1: float, J2: float, N: float, L: float) -> float:
    """b = Kt K / (J1 J2 N L): the input gain of the unit-chain form (1 under the paper's premise).

    Parameters
    ----------
    Kt, K, J1, J2, N, L : float
        Torque constant [N m/A], joint stiffness [N m/rad], link and rotor inertia
        [kg m^2], gear ratio, armature inductance [H].

    Returns
    -------
    float
        b [chain units/V].
    """
    return Kt * K / (J1 * J2 * N * L)


def premise_inductance(*, Kt: float, K: float, J1: float, J2: float, N: float) -> float:
    """The L for which the paper's premise Kt K = J1 J2 N L holds.

    Parameters
    ----------
    Kt, K, J1, J2, N : float
        Torque constant [N m/A], joint stiffness [N m/rad], link and rotor inertia
        [kg m^2], gear ratio.

    Returns
    -------
    float
        L = Kt K / (J1 J2 N) [H].
    """
    return Kt * K / (J1 * J2 * N)
