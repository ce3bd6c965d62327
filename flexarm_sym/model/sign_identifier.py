"""The start-up sign identifier: which sign of the input gain explains y ([design], off in the paper).

The paper finds the control direction with the Nussbaum gain, by trying: N(zeta) swings
the voltage through lobes of either sign until r5 a stops growing. Under a voltage limit
that search is too slow for this arm (``scripts/robust_basin.md``): a wrong-signed start at
3 kV pushes the armature current out of the loop's basin within about 0.1 s, long before
r5 a says anything.

The identifier decides instead, once, from the measurement: two predictors of the arm,
the controller's nominal model driven by the applied voltage (through its nominal dead
zone) with the input's sign taken as designed (+) and reversed (-), run open loop from
the controller's initial belief. Each accumulates evidence against itself,

    E_+- ' = g(E) q_+- / (1 + q_+-),   q_+- = ((y - y_+-) / identification_scale)^2,

the time (in s) its prediction of y has been off by more than about one scale (q/(1+q)
saturates, so a predictor that has drifted far counts no faster than one that is just
wrong). With gap = (E_- - E_+) / identification_evidence:

* the direction is d = clip(1 + 2 gap, -1, 1): +1 (as designed) until the reversed
  predictor is the better one by half an evidence time, -1 from one;
* the confidence is clip(|gap| - 1, 0, 1): 0 until one predictor has lost by one evidence
  time, 1 from two (reported; the decision is taken by then);
* g(E) = clip(3 - |gap|, 0, 1) stops the evidence at |gap| = 3: the decision is made once
  and then held, so that later model error, drift of the open-loop predictors or sensor
  noise cannot undo it.

On the nominal arm the right predictor reproduces y to the integrator's tolerance, so its
evidence stays near 0 and the wrong one's decides. While d passes from +1 to -1 the
control shrinks with it (v = -d a / nominal_b), which halts the wrong-signed push on the
armature current before it turns. The predictors need ``nominal.*``
close enough that the right one stays within a scale of y until the decision
(``scripts/sign_identifier.md`` measures how close).
"""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters, plant

# Where the evidence gap puts the direction, the confidence and the end of accumulation
# (in evidence times): d = +1 at gap >= 0 and -1 at gap <= -1/2; confidence 0 at
# |gap| <= 1 and 1 at |gap| >= 2; evidence held from |gap| = 3. A decision needs one
# predictor to be clearly worse (|gap| >= 2) and is taken before it is frozen (3).
_CONFIDENT_FROM, _HELD_FROM = 2.0, 3.0


def sign_identifier() -> ca.Function:
    """The identifier's derivatives and outputs (module docstring).

    ``sign_identifier(x_plus[5], x_minus[5], evidence[2], y, u, p) -> (dx_plus, dx_minus,
    devidence, d, confidence)``. ``u`` is the input the predictors are driven with (the nominal dead zone of the
    applied voltage); ``evidence = (E_+, E_-)`` in seconds.

    Returns
    -------
    casadi.Function
        The predictors' derivatives (the nominal arm with input +u and -u), the evidence's
        derivative, the direction d in [-1, 1] and the confidence in [0, 1] (module docstring).
    """
    xp, xm, ev, y, u, p = (
        _sym("x_plus", 5),
        _sym("x_minus", 5),
        _sym("evidence", 2),
        _sym("y"),
        _sym("u"),
        _sym("p", n_parameters()),
    )
    P = SymbolicParameters(p)
    model = plant("nominal")
    gap = (ev[1] - ev[0]) / P["controller.identification_evidence"]
    confidence = ca.fmin(ca.fmax(ca.fabs(gap) - (_CONFIDENT_FROM - 1), 0), 1)
    direction = ca.fmin(ca.fmax(1 + 2 * gap, -1), 1)
    accumulate = ca.fmin(ca.fmax(_HELD_FROM - ca.fabs(gap), 0), 1)
    scale = P["controller.identification_scale"]

    def saturated(error):
        q = (error / scale) ** 2
        return q / (1 + q)

    # evidence counts only where the two predictions differ (by about a scale or more)
    weight = accumulate * saturated((xp[0] - xm[0]) / 2)
    dev = weight * ca.vertcat(saturated(y - xp[0]), saturated(y - xm[0]))
    return ca.Function(
        "sign_identifier",
        [xp, xm, ev, y, u, p],
        [model(xp, u, p), model(xm, -u, p), dev, direction, confidence],
        ["x_plus", "x_minus", "evidence", "y", "u", "p"],
        ["dx_plus", "dx_minus", "devidence", "d", "confidence"],
    )
