"""Design instruments: observer pole placement and the unit-chain quantities of the arm.

The paper assumes the chain of (3) has unit gains, which needs Kt K = J1 J2 N L. On
Table 1 the chain gains are K/(J1 N), Kt/J2 and 1/L; in the scaled coordinates
s = T x with T = diag(1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2)) the chain is
s1' = s2, s2' = f2 + s3, s3' = s4, s4' = f4 + s5, s5' = f5 + b u with the single input
gain b = Kt K / (J1 J2 N L).

The formulas themselves are written once, on plain numbers, in :mod:`flexarm_sym.formulas`;
the functions here apply them to an :class:`~flexarm_sym.settings.schema.Arm` (and
:func:`gains_from_poles` is re-exported from there).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import formulas
from .formulas import gains_from_poles

if TYPE_CHECKING:
    from .settings import Arm, DeadZone

__all__ = [
    "gains_from_poles",
    "chain_scaling",
    "unit_chain_input_gain",
    "input_gain_from_voltage",
    "premise_inductance",
]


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
    t3, t5 = formulas.chain_scaling(K=arm.K, J1=arm.J1, N=arm.N, Kt=arm.Kt, J2=arm.J2)
    return (1.0, 1.0, t3, t3, t5)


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
    return formulas.unit_chain_input_gain(Kt=arm.Kt, K=arm.K, J1=arm.J1, J2=arm.J2, N=arm.N, L=arm.L)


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
    return formulas.premise_inductance(Kt=arm.Kt, K=arm.K, J1=arm.J1, J2=arm.J2, N=arm.N)
