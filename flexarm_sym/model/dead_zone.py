"""The input dead zone u = DZ(v), eq. (4)."""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters


def dead_zone(model: str = "dead_zone") -> ca.Function:
    """``dead_zone(v, p) -> u``, eq. (4): m_r (v - b_r) right of b_r, m_l (v - b_l) left of b_l, else 0.

    The kinks are exact (``if_else``), not smoothed.

    Parameters
    ----------
    model : {"dead_zone", "nominal"}
        ``"dead_zone"`` is the true actuator (what the plant receives); ``"nominal"`` is the
        dead zone the controller assumes (the observer's u = DZ(v) of eq. (21)).

    Returns
    -------
    casadi.Function
        ``(v, p) -> u``.

    Raises
    ------
    ValueError
        If ``model`` is neither ``"dead_zone"`` nor ``"nominal"``.
    """
    if model not in ("dead_zone", "nominal"):
        raise ValueError(f"dead_zone(model={model!r}): 'dead_zone' or 'nominal'")
    v, p = _sym("v"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    m_r, m_l, b_r, b_l = (P[f"{model}.{k}"] for k in ("m_r", "m_l", "b_r", "b_l"))
    u = ca.if_else(v > b_r, m_r * (v - b_r), ca.if_else(v < b_l, m_l * (v - b_l), 0))
    name = "dead_zone" if model == "dead_zone" else "nominal_dead_zone"
    return ca.Function(name, [v, p], [u], ["v", "p"], ["u"])
