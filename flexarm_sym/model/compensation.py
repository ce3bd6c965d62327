"""Compensation signals w_i, eq. (33), (37), (40), (43), (51)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def compensation() -> ca.Function:
    """``compensation(w[5], ab[4], alpha[4], limit_error, p) -> dw[5]``, eq. (33), (37), (40), (43), (51).

    w_i' = -c_i w_i + w_{i+1} + (ab_i - alpha_i) for i = 1..4 and w5' = -c5 w5: w absorbs
    the filtering error ab_i - alpha_i so that r = z - w obeys the unfiltered design.

    With ``controller.limit_compensation`` the voltage limit is compensated the same way
    (command-filtered backstepping, Farrell, Polycarpou & Sharma, IEEE TAC 54(6), 2009):
    w5' = -c5 w5 + b_obs limit_error, where ``limit_error`` = u_obs(v) - u_obs(v_cmd) is the
    change the limit makes in the observer's input term (its nominal dead zone of the
    applied v against that of the commanded v, in the direction d the observer uses:
    with ``observer.input_direction = 'nussbaum'`` that is d = N/max(|N|, 1), not 1).
    z5 = xh5 - ab4 sees exactly that change, so r5 = z5 - w5 evolves as if there were no
    limit: the adaptation and the Nussbaum argument, which integrate r, do not wind up;
    the cut-off is carried by w and released at rates c_i once the limit lets go.

    Returns
    -------
    casadi.Function
        ``(w[5], ab[4], alpha[4], limit_error, p) -> dw[5]``.
    """
    w, ab, alpha, cut, p = _sym("w", 5), _sym("ab", 4), _sym("alpha", 4), _sym("limit_error"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    c = P.vector("controller.c")
    limit = ca.if_else(P["controller.limit_compensation"] > 0.5, P["observer.input_gain"] * cut, 0)
    dw = [-c[i] * w[i] + w[i + 1] + (ab[i] - alpha[i]) for i in range(4)] + [-c[4] * w[4] + limit]
    return ca.Function(
        "compensation", [w, ab, alpha, cut, p], [ca.vertcat(*dw)], ["w", "ab", "alpha", "limit_error", "p"], ["dw"]
    )
