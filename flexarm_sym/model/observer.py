"""The fuzzy adaptive state observer, eq. (21)-(22)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def observer() -> ca.Function:
    """Eq. (21): ``observer(xh[5], y, F[3], u_obs, p) -> dxh[5]``.

    F = (theta2'phi2, theta4'phi4, theta5'phi5). The input enters xh5 as
    ``observer.input_gain * u_obs`` (the paper: gain 1). In matrix form
    xh' = A xh + k y + F_bar + C1 b u_obs with A the companion matrix of the gains.

    Returns
    -------
    casadi.Function
        ``(xh[5], y, F[3], u_obs, p) -> dxh[5]``.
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


def companion_matrix(k: Sequence[Any] | np.ndarray) -> list[list[Any]]:
    """A of eq. (22) for the gains k; its characteristic polynomial is s^5 + k1 s^4 + ... + k5.

    Parameters
    ----------
    k : sequence of 5
        The observer gains k1..k5: numbers, sympy numbers or symbols.

    Returns
    -------
    list of list
        The 5 x 5 matrix, row by row, its entries of the type of k's (and 0, 1).
    """
    return [[-k[0], 1, 0, 0, 0], [-k[1], 0, 1, 0, 0], [-k[2], 0, 0, 1, 0], [-k[3], 0, 0, 0, 1], [-k[4], 0, 0, 0, 0]]
