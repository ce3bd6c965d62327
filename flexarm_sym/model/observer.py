"""The fuzzy adaptive state observer, eq. (21)-(22)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def observer() -> ca.Function:
    """Eq. (21): ``observer(xh[5], y, F[3], u_obs, p) -> dxh[5]``.

    F = (theta2'phi2, theta4'phi4, theta5'phi5). The input enters xh5 as
    ``observer.input_gain * u_obs`` (the paper: gain 1). In matrix form
    xh' = A xh + k y + F_bar + C1 b u_obs with A the companion matrix of the gains.
    """
    xh, y, F, u_obs, p = _sym("xh", 5), _sym("y"), _sym("F", 3), _sym("u_obs"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    k = P.vector("observer.k")
    e1 = y - xh[0]
    dxh = ca.vertcat(
        xh[1] + k[0] * e1,
        F[0] + xh[2] + k[1] * e1,
        xh[3] + k[2] * e1,
        F[1] + xh[4] + k[3] * e1,
        F[2] + P["observer.input_gain"] * u_obs + k[4] * e1,
    )
    return ca.Function("observer", [xh, y, F, u_obs, p], [dxh], ["xh", "y", "F", "u_obs", "p"], ["dxh"])


def companion_matrix(k):
    """A of eq. (22) for gains k (numbers or symbols); its char. polynomial is s^5 + k1 s^4 + ... + k5."""
    return [[-k[0], 1, 0, 0, 0], [-k[1], 0, 1, 0, 0], [-k[2], 0, 0, 1, 0], [-k[3], 0, 0, 0, 1], [-k[4], 0, 0, 0, 0]]
