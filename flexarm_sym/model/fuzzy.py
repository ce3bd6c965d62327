"""The fuzzy basis phi_l(z), eq. (9)-(16) with the memberships of Section 5.

Rule l has the same Gaussian centre c_l on every input, so
phi_l = exp(s_l) / sum_k exp(s_k) with s_l = -1/2 sum_j ((z_j - c_l)/w)^2. The term
-1/2 sum_j z_j^2 / w^2 is common to every rule and cancels, leaving the softmax of
t_l = (c_l sum_j z_j - n c_l^2 / 2) / w^2: linear in z, so nothing overflows where the
paper's literal ratio of products gives 0/0.
"""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters

N_RULES = 5
# Past this, the softmax is saturated to a one-hot vector anyway; the clamp keeps
# inf inputs from producing inf - inf.
_SUM_GUARD = 1e200


def fuzzy_basis(n_inputs: int) -> ca.Function:
    """``fuzzy_basis_<n>(z[n], p) -> phi[5]``: the normalised rule strengths, eq. (9)-(16), summing to 1.

    Computed in softmax form, so that it is finite for any input.

    Parameters
    ----------
    n_inputs : int
        The number of inputs z of the fuzzy system (3, 5 or 6 in the observer).

    Returns
    -------
    casadi.Function
        ``(z[n_inputs], p) -> phi[5]``.
    """
    z, p = _sym("z", n_inputs), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    centres, width = P.vector("fuzzy.centres"), P["fuzzy.width"]
    total = ca.fmin(ca.fmax(ca.sum1(z), -_SUM_GUARD), _SUM_GUARD)
    t = [(c * total - n_inputs * c**2 / 2) / width**2 for c in centres]
    top = t[0]
    for tl in t[1:]:
        top = ca.fmax(top, tl)
    e = [ca.exp(tl - top) for tl in t]
    phi = ca.vertcat(*e) / sum(e)
    return ca.Function(f"fuzzy_basis_{n_inputs}", [z, p], [phi], ["z", "p"], ["phi"])
