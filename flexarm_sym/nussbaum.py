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
