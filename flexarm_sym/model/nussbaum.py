"""The Nussbaum gain N(zeta) = exp(zeta^2) cos(pi zeta / 2), eq. (5)-(7)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def nussbaum() -> ca.Function:
    """``nussbaum(zeta) -> N``, eq. (5): N = exp(zeta^2) cos(pi zeta / 2).

    N(0) = 1; N changes sign at zeta = +-1, +-3, ... exp(zeta^2) overflows a double past
    |zeta| = 26.6: the simulation stops at ``simulation.zeta_limit`` before that.

    Returns
    -------
    casadi.Function
        ``(zeta) -> N``.
    """
    zeta = _sym("zeta")
    return ca.Function("nussbaum", [zeta], [ca.exp(zeta**2) * ca.cos(ca.pi * zeta / 2)], ["zeta"], ["N"])


def nussbaum_gain() -> ca.Function:
    """``nussbaum_gain(zeta, p) -> N``: the gain the control applies, eq. (5) with an optional cap.

    N = exp(min(zeta^2, ln cap)) cos(pi zeta / 2), cap = ``controller.nussbaum_cap``: with
    cap = inf (the paper) this is :func:`nussbaum` exactly; a finite cap bounds the lobes
    at |N| <= cap, so that finding the control direction does not also multiply the
    voltage by exp(zeta^2) (e^4 = 55 in the middle of the first negative lobe). Lemma 1's
    proof needs unbounded lobes: with a cap the sign search is a design choice, not a theorem.

    Returns
    -------
    casadi.Function
        ``(zeta, p) -> N``.
    """
    zeta, p = _sym("zeta"), _sym("p", n_parameters())
    cap = SymbolicParameters(p)["controller.nussbaum_cap"]
    envelope = ca.exp(ca.fmin(zeta**2, ca.log(cap)))
    return ca.Function("nussbaum_gain", [zeta, p], [envelope * ca.cos(ca.pi * zeta / 2)], ["zeta", "p"], ["N"])


def control_direction() -> ca.Function:
    """``control_direction(N) -> d = N / max(|N|, 1)``: the input direction the control applies.

    v = -N(zeta) a / nominal_b acts through the input gain as if that gain had the sign
    of N; d carries that sign (and shrinks to 0 where N does, at zeta = 1, 3, ..., so it
    is continuous). It is what an observer must use for its input term when the sign of
    the input gain is the unknown the Nussbaum gain exists for (eq. (21) assumes it known).

    Returns
    -------
    casadi.Function
        ``(N) -> d``.
    """
    n = _sym("N")
    return ca.Function("control_direction", [n], [n / ca.fmax(ca.fabs(n), 1)], ["N"], ["d"])
