"""The reference y_r(t) = amplitude sin(frequency t + phase) + offset (Section 5)."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters

TRANSITION_ORDER = 5  # the chain is fifth order: v sees y_r up to its fifth derivative


JOIN_DEGREE = 17  # Bernstein degree of the join polynomial
JOIN_FREE = JOIN_DEGREE - 11  # 6 coefficients fixed at each end (C^5 at t = 0 and t = T)


def _arm_and_base_derivatives(P):
    """d^k/dt^k at t = 0 of the sine (k = 0..5) and of the arm as the controller believes it
    starts (``initial.xhat``: x1, x2, then at rest); the true ``initial.x`` is the plant's."""
    A, w, phase = P["reference.amplitude"], P["reference.frequency"], P["reference.phase"]
    x0 = P.vector("initial.xhat")
    base_k = [A * w**k * ca.sin(phase + k * ca.pi / 2) for k in range(TRANSITION_ORDER + 1)]
    base_k[0] += P["reference.offset"]
    arm_k = [x0[0], x0[1]] + [0] * (TRANSITION_ORDER - 1)
    return arm_k, base_k


def join_offset(t: Any, p: Any) -> Any:
    """delta(t) of the polynomial join: y_r = sine + delta, delta = 0 for t >= T.

    delta(t) = sum_j c_j B_j,17(t / T) (Bernstein basis) on [0, T]. c_0..c_5 make
    (y_r, y_r', ..., y_r^(5)) at t = 0 equal (x1(0), x2(0), 0, 0, 0, 0): y_r matches the
    arm's y and y' only; its y''(0) .. y^(5)(0) are set to 0, not to the arm's (which is
    not at rest: under gravity and the spring its y''(0) = -0.0218 rad/s^2 at Section 5's
    x(0)). c_12..c_17 = 0 make delta and its first five derivatives vanish at T, so y_r is
    C^5 and is the paper's sine from T on; c_6..c_11 are free
    (``reference.join_coefficients``; planning.plan_join chooses them).

    Parameters
    ----------
    t : casadi.SX or casadi.MX
        Time [s], a symbol.
    p : casadi.SX or casadi.MX
        The parameter vector (:func:`flexarm_sym.model.parameters.parameter_names`).

    Returns
    -------
    casadi.SX or casadi.MX
        delta(t), an expression of t and p.
    """
    P = SymbolicParameters(p)
    arm_k, base_k = _arm_and_base_derivatives(P)
    T_raw = P["reference.join_time"]
    T = ca.if_else(T_raw > 0, T_raw, 1)
    n = JOIN_DEGREE
    c: list[Any] = []  # numbers and casadi expressions
    for k in range(TRANSITION_ORDER + 1):
        # d^k/ds^k at s = 0 of sum c_j B_j,n(s) = n!/(n-k)! sum_i (-1)^(k-i) C(k,i) c_i
        target = T**k * (arm_k[k] - base_k[k]) * math.factorial(n - k) / math.factorial(n)
        c.append(target - sum((-1) ** (k - i) * math.comb(k, i) * c[i] for i in range(k)))
    c += list(P.vector("reference.join_coefficients"))
    c += [0] * (TRANSITION_ORDER + 1)
    s = ca.fmin(t / T, 1)  # t >= 0; no fmax, whose derivative at a tie (t = 0) is halved
    poly = sum(c[j] * math.comb(n, j) * s**j * (1 - s) ** (n - j) for j in range(n + 1))
    return ca.if_else(ca.logic_and(T_raw > 0, t < T), poly, 0)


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
    With ``reference.join_time`` T > 0 the offset is instead the polynomial of
    :func:`join_offset`, zero from T on (it too matches y(0), y'(0) of the arm and sets
    the higher derivatives at t = 0 to 0).

    Returns
    -------
    casadi.Function
        ``(t, p) -> (y_r, y_r_dot)``.
    """
    t, p = _sym("t"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    A, w, phase = P["reference.amplitude"], P["reference.frequency"], P["reference.phase"]
    lam = P["reference.transition_rate"]
    arm_k, base_k = _arm_and_base_derivatives(P)
    a: list[Any] = []
    for k in range(TRANSITION_ORDER + 1):
        # delta^(k)(0) = sum_j C(k, j) j! a_j (-lambda)^(k-j)
        known = sum(math.comb(k, j) * math.factorial(j) * a[j] * (-lam) ** (k - j) for j in range(k))
        a.append((arm_k[k] - base_k[k] - known) / math.factorial(k))
    poly = sum(a[j] * t**j for j in range(TRANSITION_ORDER + 1))
    dpoly = sum(j * a[j] * t ** (j - 1) for j in range(1, TRANSITION_ORDER + 1))
    decay = ca.exp(-lam * t)
    on = lam > 0
    arg = w * t + phase
    join = join_offset(t, p)
    y_r = A * ca.sin(arg) + P["reference.offset"] + ca.if_else(on, poly * decay, 0) + join
    y_r_dot = A * w * ca.cos(arg) + ca.if_else(on, (dpoly - lam * poly) * decay, 0) + ca.jacobian(join, t)
    return ca.Function("reference", [t, p], [y_r, y_r_dot], ["t", "p"], ["y_r", "y_r_dot"])
