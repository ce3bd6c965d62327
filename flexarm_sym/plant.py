"""The flexible-joint arm and its DC motor, eq. (1)-(2), and its unit-chain form (3).

Positive senses (link angle q1, motor angle q2 seen through the gear N)::

      motor  q2 --[ N:1 ]-- q2/N --/\\/\\/\\-- q1  link (mass m, centre of gravity at d)
                                 K
    spring torque on the link: -K (q1 - q2/N); on the motor shaft: +(K/N)(q1 - q2/N)

States x = (q1, q1', q2, q2', i), input the armature voltage u (entering as
``input_gain_sign * u``), output y = q1.
"""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters, parameter_names


def _sym(name: str, n: int = 1) -> ca.SX:
    return ca.SX.sym(name, n)


def n_parameters() -> int:
    return len(parameter_names())


def plant() -> ca.Function:
    """Right-hand side of eq. (2): ``plant(x[5], u, p) -> dx[5]``."""
    x, u, p = _sym("x", 5), _sym("u"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    J1, J2, F1, F2 = P["arm.J1"], P["arm.J2"], P["arm.F1"], P["arm.F2"]
    K, N, Kt, Kb, R, L = P["arm.K"], P["arm.N"], P["arm.Kt"], P["arm.Kb"], P["arm.R"], P["arm.L"]
    gravity = P["arm.m"] * P["arm.g"] * P["arm.d"] * ca.cos(x[0])
    spring = K * (x[0] - x[2] / N)
    dx = ca.vertcat(
        x[1],
        (-gravity - F1 * x[1] - spring) / J1,
        x[3],
        (spring / N - F2 * x[3] + Kt * x[4]) / J2,
        (-R * x[4] - Kb * x[3] + P["arm.input_gain_sign"] * u) / L,
    )
    return ca.Function("plant", [x, u, p], [dx], ["x", "u", "p"], ["dx"])


def chain_scaling() -> ca.Function:
    """Diagonal of T in s = T x: ``chain_scaling(p) -> T[5]``.

    With ``observer.scaling = 'unit_chain'`` T = (1, 1, K/(J1 N), K/(J1 N), K Kt/(J1 N J2)),
    which turns (2) into a chain whose only non-unit gain is b at the input; otherwise
    T = 1 (the paper's coordinates). The inverse map is x = s / T.
    """
    p = _sym("p", n_parameters())
    P = SymbolicParameters(p)
    on = P["observer.unit_chain"] > 0.5
    t3 = ca.if_else(on, P["arm.K"] / (P["arm.J1"] * P["arm.N"]), 1)
    t5 = ca.if_else(on, P["arm.K"] * P["arm.Kt"] / (P["arm.J1"] * P["arm.N"] * P["arm.J2"]), 1)
    return ca.Function("chain_scaling", [p], [ca.vertcat(1, 1, t3, t3, t5)], ["p"], ["T"])


def pure_feedback() -> ca.Function:
    """The pure-feedback form (3) in chain coordinates s = T x.

    ``pure_feedback(x[5], p) -> (f2, f4, f5, g)`` with s2' = f2 + s3, s4' = f4 + s5 and
    s5' = f5 + g u exactly, g = input_gain_sign T5 / L. (The paper folds g into f5 as
    (1/L - 1) u; keeping g apart makes f independent of u.)
    """
    x, p = _sym("x", 5), _sym("p", n_parameters())
    T = chain_scaling()(p)
    ds = T * plant()(x, 0, p)
    s = T * x
    P = SymbolicParameters(p)
    g = P["arm.input_gain_sign"] * T[4] / P["arm.L"]
    return ca.Function("pure_feedback", [x, p], [ds[1] - s[2], ds[3] - s[4], ds[4], g],
                       ["x", "p"], ["f2", "f4", "f5", "g"])
