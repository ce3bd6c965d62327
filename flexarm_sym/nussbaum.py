"""The Nussbaum gain N(zeta) = exp(zeta^2) cos(pi zeta / 2), eq. (5)-(7)."""

from __future__ import annotations

import casadi as ca

from .plant import _sym


def nussbaum() -> ca.Function:
    """``nussbaum(zeta) -> N``. N(0) = 1; N changes sign at zeta = +-1, +-3, ...

    exp(zeta^2) overflows a double past |zeta| = 26.6: the simulation stops at
    ``simulation.zeta_limit`` before that.
    """
    zeta = _sym("zeta")
    return ca.Function("nussbaum", [zeta], [ca.exp(zeta**2) * ca.cos(ca.pi * zeta / 2)], ["zeta"], ["N"])


def control_direction() -> ca.Function:
    """``control_direction(N) -> d = N / max(|N|, 1)``: the input direction the control applies.

    v = -N(zeta) a / nominal_b acts through the input gain as if that gain had the sign
    of N; d carries that sign (and shrinks to 0 where N does, at zeta = 1, 3, ..., so it
    is continuous). It is what an observer must use for its input term when the sign of
    the input gain is the unknown the Nussbaum gain exists for (eq. (21) assumes it known).
    """
    n = _sym("N")
    return ca.Function("control_direction", [n], [n / ca.fmax(ca.fabs(n), 1)], ["N"], ["d"])
