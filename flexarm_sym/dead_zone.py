"""The input dead zone u = DZ(v), eq. (4)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def dead_zone() -> ca.Function:
    """``dead_zone(v, p) -> u``: m_r (v - b_r) right of b_r, m_l (v - b_l) left of b_l, else 0.

    The kinks are exact (``if_else``), not smoothed.
    """
    v, p = _sym("v"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    u = ca.if_else(v > P["dead_zone.b_r"], P["dead_zone.m_r"] * (v - P["dead_zone.b_r"]),
                   ca.if_else(v < P["dead_zone.b_l"], P["dead_zone.m_l"] * (v - P["dead_zone.b_l"]), 0))
    return ca.Function("dead_zone", [v, p], [u], ["v", "p"], ["u"])
