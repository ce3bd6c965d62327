"""The reference y_r(t) = amplitude sin(frequency t + phase) + offset (Section 5)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def reference() -> ca.Function:
    """``reference(t, p) -> (y_r, y_r_dot)``; the paper's y_r = sin t - 1."""
    t, p = _sym("t"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    A, w = P["reference.amplitude"], P["reference.frequency"]
    arg = w * t + P["reference.phase"]
    return ca.Function("reference", [t, p], [A * ca.sin(arg) + P["reference.offset"], A * w * ca.cos(arg)],
                       ["t", "p"], ["y_r", "y_r_dot"])
