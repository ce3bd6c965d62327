"""Compensation signals w_i, eq. (33), (37), (40), (43), (51)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def compensation() -> ca.Function:
    """``compensation(w[5], ab[4], alpha[4], p) -> dw[5]``.

    w_i' = -c_i w_i + w_{i+1} + (ab_i - alpha_i) for i = 1..4 and w5' = -c5 w5: w absorbs
    the filtering error ab_i - alpha_i so that r = z - w obeys the unfiltered design.
    """
    w, ab, alpha, p = _sym("w", 5), _sym("ab", 4), _sym("alpha", 4), _sym("p", n_parameters())
    c = SymbolicParameters(p).vector("controller.c")
    dw = [-c[i] * w[i] + w[i + 1] + (ab[i] - alpha[i]) for i in range(4)] + [-c[4] * w[4]]
    return ca.Function("compensation", [w, ab, alpha, p], [ca.vertcat(*dw)],
                       ["w", "ab", "alpha", "p"], ["dw"])
