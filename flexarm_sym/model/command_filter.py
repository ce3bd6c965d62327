"""Second-order command filters, eq. (26)-(27) (Lemma 2)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def command_filter() -> ca.Function:
    """``command_filter(kappa[2], alpha, p) -> (dkappa[2], ab, ab_dot)``, eq. (26)-(27) (Lemma 2).

    kappa1' = omega_n kappa2, kappa2' = -2 varsigma omega_n kappa2 - omega_n (kappa1 - alpha):
    ab = kappa1 follows alpha through omega_n^2 / (s^2 + 2 varsigma omega_n s + omega_n^2),
    and ab' = omega_n kappa2 exactly.

    Returns
    -------
    casadi.Function
        ``(kappa[2], alpha, p) -> (dkappa[2], ab, ab_dot)``.
    """
    kappa, alpha, p = _sym("kappa", 2), _sym("alpha"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    wn, varsigma = P["controller.omega_n"], P["controller.varsigma"]
    dk = ca.vertcat(wn * kappa[1], -2 * varsigma * wn * kappa[1] - wn * (kappa[0] - alpha))
    return ca.Function(
        "command_filter",
        [kappa, alpha, p],
        [dk, kappa[0], wn * kappa[1]],
        ["kappa", "alpha", "p"],
        ["dkappa", "ab", "ab_dot"],
    )
