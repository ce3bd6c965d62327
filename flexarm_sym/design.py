"""Design instruments: observer pole placement and the unit-chain quantities of the arm.

The paper assumes the chain of (3) has unit gains, which needs Kt K = J1 J2 N L. On
Table 1 the chain gains are K/(J1 N), Kt/J2 and 1/L; in the scaled coordinates
s = T x with T = diag(1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2)) the chain is
s1' = s2, s2' = f2 + s3, s3' = s4, s4' = f4 + s5, s5' = f5 + b u with the single input
gain b = Kt K / (J1 J2 N L).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from .errors import DesignError

if TYPE_CHECKING:
    from .settings import Arm, DeadZone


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


def chain_scaling(arm: Arm) -> tuple[float, ...]:
    """Diagonal of T with s = T x, the unit-chain coordinates (numeric, for reports).

    Parameters
    ----------
    arm : Arm
        The arm's parameters (``settings.arm``, or the nominal model's).

    Returns
    -------
    tuple of float
        (1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2)).
    """
    t3 = arm.K / (arm.J1 * arm.N)
    return (1.0, 1.0, t3, t3, t3 * arm.Kt / arm.J2)


def unit_chain_input_gain(arm: Arm) -> float:
    """b = Kt K / (J1 J2 N L): the input gain of the unit-chain form (1 under the paper's premise).

    Parameters
    ----------
    arm : Arm
        The arm's parameters.

    Returns
    -------
    float
        b [chain units/V].
    """
    return arm.Kt * arm.K / (arm.J1 * arm.J2 * arm.N * arm.L)


def input_gain_from_voltage(arm: Arm, dead_zone: DeadZone) -> float:
    """b m: the gain from the voltage v to the chain's s5', with m the dead zone's mean slope.

    The chain's b multiplies the dead zone's output u (s5' = f5 + b u, docs/control_law.md),
    and u = m v + h with |h| bounded (eq. (17)), so the controller's v acts through b m;
    with m_r != m_l the slope depends on the sign of v, and m = (m_r + m_l) / 2 is their mean.

    Parameters
    ----------
    arm : Arm
        The arm's parameters.
    dead_zone : DeadZone
        The dead zone's parameters (only the slopes m_r, m_l are used).

    Returns
    -------
    float
        b (m_r + m_l) / 2 [chain units/V].
    """
    return unit_chain_input_gain(arm) * 0.5 * (dead_zone.m_r + dead_zone.m_l)


def premise_inductance(arm: Arm) -> float:
    """The L for which the paper's premise Kt K = J1 J2 N L holds.

    Parameters
    ----------
    arm : Arm
        The arm's parameters (its L is not used).

    Returns
    -------
    float
        L = Kt K / (J1 J2 N) [H].
    """
    return arm.Kt * arm.K / (arm.J1 * arm.J2 * arm.N)
