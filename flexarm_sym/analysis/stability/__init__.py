"""The stability certificate: Hurwitz gains, the Lyapunov matrix P, Theorem 1's constants.

Exact where exactness is possible: the observer gains, Q, sigma and c are turned into
rationals (from their decimal representation, 0.01 -> 1/100), and the Routh table, the
Hurwitz minors, P of A^T P + P A = -Q, Sylvester's criterion and every premise of
Theorem 1 are decided over the rationals with sympy (no float and no ``nsimplify`` in
between: nsimplify turns large rationals into radicals). Exact numbers are printed as
fractions p/q. scipy gives the numerical twins, and the certificate reports both.

Theorem 1's C, D and the bound are numbers only when every premise they rest on holds
(:data:`PREMISE_NAMES`); otherwise the certificate names the premises that fail and
gives None in their place.

Where each job lives (every public name is re-exported here):

- :mod:`~flexarm_sym.analysis.stability.algebra`: the exact algebra (Routh, Hurwitz
  minors, Lyapunov, Sylvester);
- :mod:`~flexarm_sym.analysis.stability.theorem`: the Theorem 1 certificate, its premises
  and constants;
- :mod:`~flexarm_sym.analysis.stability.bounds`: Theorem 1's a-posteriori bound from the
  minimax fits along a run;
- :mod:`~flexarm_sym.analysis.stability.tighter`: the tighter peak-to-peak bound from the
  loop's exact error structure;
- :mod:`~flexarm_sym.analysis.stability.search`: the search for gains with C > 0.
"""

from __future__ import annotations

from .algebra import (
    K_SYMBOLS,
    RouthResult,
    S,
    characteristic_polynomial,
    exact_gains_from_poles,
    exact_str,
    hurwitz_minors,
    lyapunov_exact,
    lyapunov_numeric,
    positive_definite,
    rational,
    routh,
    sylvester,
)
from .bounds import (
    approximation_errors,
    dead_zone_residual_bound,
    minimax_fit,
    ultimate_bound,
)
from .search import (
    search_feasible,
)
from .theorem import (
    PREMISE_NAMES,
    SIGMA_INDICES,
    STRUCTURAL_PREMISES,
    Certificate,
    Premise,
    certificate,
    optimal_q,
    structural_premises,
    theorem_constants,
    theorem_premises,
)
from .tighter import (
    LAW_DAMPING,
    driving_terms,
    error_system,
    tighter_bound,
)

__all__ = [
    "S",
    "K_SYMBOLS",
    "rational",
    "characteristic_polynomial",
    "exact_str",
    "exact_gains_from_poles",
    "RouthResult",
    "routh",
    "hurwitz_minors",
    "lyapunov_numeric",
    "lyapunov_exact",
    "sylvester",
    "positive_definite",
    "Premise",
    "Certificate",
    "SIGMA_INDICES",
    "PREMISE_NAMES",
    "STRUCTURAL_PREMISES",
    "structural_premises",
    "theorem_premises",
    "theorem_constants",
    "optimal_q",
    "certificate",
    "dead_zone_residual_bound",
    "minimax_fit",
    "approximation_errors",
    "ultimate_bound",
    "LAW_DAMPING",
    "error_system",
    "driving_terms",
    "tighter_bound",
    "search_feasible",
]
