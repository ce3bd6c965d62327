"""The feasibility search: observer poles and Q = q I for which Theorem 1's C > 0."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ...model.observer import companion_matrix
from ...settings import Settings
from .algebra import lyapunov_numeric
from .theorem import optimal_q, structural_premises

if TYPE_CHECKING:
    pass


def search_feasible(s: Settings, pole_grid: Sequence[float] = (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)) -> dict[str, Any]:
    """Search Q = q I and observer poles all at -p for C > 0 at the settings' sigma.

    P scales with q, so for each p the best q is found on a grid; if none gives C > 0 the
    sigma that would is reported: sigma_k > 1/2 + (q ||P(Q = I)||)^2 with q just above 3.
    The gains cannot mend a loop that is not the one Theorem 1 proves: when a premise of
    :func:`structural_premises` fails, ``feasible`` is False whatever the rows' C (which is
    then what the gains would give the proved loop) and ``failing_premises`` names it.

    Parameters
    ----------
    s : Settings
        The controller's c and sigma.
    pole_grid : sequence of float
        The p of the poles all at -p.

    Returns
    -------
    dict
        ``rows`` (per pole: ``pole``, ``norm_P_at_Q_I``, ``q``, ``C``, ``sigma_needed``),
        ``feasible`` (some q gives C > 0 and every structural premise holds),
        ``failing_premises`` (the structural premises that fail) and ``best`` (the row of
        largest C, or of least sigma needed when no q gives C > 0).
    """
    from ...design import gains_from_poles

    rows: list[dict[str, Any]] = []
    for pole in pole_grid:
        k = gains_from_poles([-pole] * 5)
        P1, _ = lyapunov_numeric(np.array(companion_matrix(k), dtype=float), np.eye(5))
        q, C = optimal_q(P1, s.controller.c, s.controller.sigma)
        norm1 = float(np.linalg.norm(P1, 2))
        rows.append({"pole": -pole, "norm_P_at_Q_I": norm1, "q": q, "C": C, "sigma_needed": 0.5 + (3.03 * norm1) ** 2})
    feasible = [r for r in rows if r["q"] is not None]
    best = max(feasible, key=lambda r: r["C"]) if feasible else min(rows, key=lambda r: r["sigma_needed"])
    failing = [name for name, pr in structural_premises(s).items() if not pr["holds"]]
    return {"rows": rows, "feasible": bool(feasible) and not failing, "failing_premises": failing, "best": best}
