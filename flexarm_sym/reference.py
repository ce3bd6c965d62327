"""The reference y_r(t) = amplitude sin(frequency t + phase) + offset (Section 5)."""

from __future__ import annotations

import math

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


TRANSITION_ORDER = 5   # the chain is fifth order: v sees y_r up to its fifth derivative


def reference() -> ca.Function:
    """``reference(t, p) -> (y_r, y_r_dot)``; the paper's y_r = sin t - 1.

    With ``reference.transition_rate`` lambda > 0 the reference starts where the arm
    is and joins the sine smoothly: y_r = base(t) + delta(t) with
    delta = exp(-lambda t) sum_{j<=5} a_j t^j, the a_j chosen so that y_r(0) = x1(0),
    y_r'(0) = x2(0) and y_r^(k)(0) = 0 for k = 2..5 (the arm starts from rest). Every
    virtual law then starts near its steady value, and the command filters, which
    start at rest, are consistent with it. (Section 5's x(0) sits 1.03 rad off y_r(0);
    the paper's reference, lambda = 0, asks the fifth-order cascade for that step at
    once.) delta and its derivative decay like t^5 exp(-lambda t).
    """
    t, p = _sym("t"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    A, w, phase = P["reference.amplitude"], P["reference.frequency"], P["reference.phase"]
    lam = P["reference.transition_rate"]
    x0 = P.vector("initial.x")
    # k-th derivative of the sine at t = 0, and the arm's: x1(0), x2(0), then rest.
    base_k = [A * w**k * ca.sin(phase + k * ca.pi / 2) for k in range(TRANSITION_ORDER + 1)]
    base_k[0] += P["reference.offset"]
    arm_k = [x0[0], x0[1]] + [0] * (TRANSITION_ORDER - 1)
    a = []
    for k in range(TRANSITION_ORDER + 1):
        # delta^(k)(0) = sum_j C(k, j) j! a_j (-lambda)^(k-j)
        known = sum(math.comb(k, j) * math.factorial(j) * a[j] * (-lam) ** (k - j) for j in range(k))
        a.append((arm_k[k] - base_k[k] - known) / math.factorial(k))
    poly = sum(a[j] * t**j for j in range(TRANSITION_ORDER + 1))
    dpoly = sum(j * a[j] * t ** (j - 1) for j in range(1, TRANSITION_ORDER + 1))
    decay = ca.exp(-lam * t)
    on = lam > 0
    arg = w * t + phase
    y_r = A * ca.sin(arg) + P["reference.offset"] + ca.if_else(on, poly * decay, 0)
    y_r_dot = A * w * ca.cos(arg) + ca.if_else(on, (dpoly - lam * poly) * decay, 0)
    return ca.Function("reference", [t, p], [y_r, y_r_dot], ["t", "p"], ["y_r", "y_r_dot"])
