"""The start-up sign identifier: which sign of the input gain explains y ([design], off in the paper).

The paper finds the control direction with the Nussbaum gain, by trying: N(zeta) swings
the voltage through lobes of either sign until r5 a stops growing. Under a voltage limit
that search is too slow for this arm (``scripts/robust_basin.md``): a wrong-signed start at
3 kV pushes the armature current out of the loop's basin within a few tenths of a second,
long before r5 a says anything.

The identifier decides instead, once, from the measurement: two predictors of the arm,
the controller's nominal model driven by the applied voltage (through its nominal dead
zone) with the input's sign taken as designed (+) and reversed (-), run open loop from
the controller's initial belief (the measured y(0) and ``initial.xhat``). Each accumulates
evidence against itself while the two disagree,

    E_+- ' = g w s(y - y_+-),   w = s((y_+ - y_-) / 2),   s(e) = q / (1 + q), q = (e / scale)^2,

(scale = ``controller.identification_scale``): about the time (in s) its prediction of y
has been off by more than a scale, counted where the two predictions differ by a scale or
more (s saturates, so a predictor that has drifted far counts no faster than one that is
just wrong). With gap = (E_- - E_+) / ``controller.identification_evidence``:

* the direction is d = clip(1 + 2 gap, -1, 1): +1 (as designed) while gap >= 0, falling
  to 0 at gap = -1/2 and -1 from gap = -1 (the reversed predictor better by one evidence
  time);
* the confidence is clip(|gap| - 1, 0, 1): 0 until one predictor has lost by one evidence
  time, 1 from two (reported; the decision is taken by then);
* g = 1 while |gap| < 3 and 0 from there: a latch (the evidence states stop, and so does
  everything computed from them), so that later model error, drift of the open-loop
  predictors or sensor noise cannot undo the decision. The predictors stop with them: once
  the decision is held nothing reads them, and an open-loop predictor of the wrong sign
  would otherwise drift without bound (11.8 A in the robust preset's 60 s).

On the nominal arm the right predictor reproduces y to the integrator's tolerance, so its
evidence stays near 0 and the wrong one's decides. While d passes from +1 to -1 the
control shrinks with it (v = -d a / nominal_b), which halts the wrong-signed push on the
armature current before it turns. The predictors need ``nominal.*``, the measured y(0)
and ``initial.xhat`` close enough that the right one stays within a scale of y until the
decision: a sensor bias or a wrong belief moves the predictors' spring torque and can make
the wrong one win (``scripts/sign_identifier.md`` measures how close).
"""

from __future__ import annotations

import casadi as ca

from .parameters import SymbolicParameters
from .plant import _sym, n_parameters, plant

# Where the evidence gap puts the confidence and the latch (in evidence times): confidence
# 0 at |gap| <= 1 and 1 at |gap| >= 2; evidence held from |gap| = 3. A decision needs one
# predictor to be clearly worse (|gap| >= 2) and is taken before it is frozen (3). The latch
# is a step, not a ramp: a rate that fell continuously to 0 at 3 would only approach it.
_CONFIDENT_FROM, _HELD_FROM = 2.0, 3.0


def _gap(evidence: ca.SX, P: SymbolicParameters) -> ca.SX:
    """(E_- - E_+) in evidence times."""
    return (evidence[1] - evidence[0]) / P["controller.identification_evidence"]


def identified_direction() -> ca.Function:
    """``identified_direction(evidence[2], p) -> (d, confidence)``: the decision so far.

    d = clip(1 + 2 gap, -1, 1) and confidence = clip(|gap| - 1, 0, 1) (module docstring);
    they read the evidence only, so the control can use d before the applied voltage, which
    drives the predictors, is known.

    Returns
    -------
    casadi.Function
        ``(evidence[2], p) -> (d, confidence)``, d in [-1, 1], confidence in [0, 1].
    """
    ev, p = _sym("evidence", 2), _sym("p", n_parameters())
    gap = _gap(ev, SymbolicParameters(p))
    confidence = ca.fmin(ca.fmax(ca.fabs(gap) - (_CONFIDENT_FROM - 1), 0), 1)
    direction = ca.fmin(ca.fmax(1 + 2 * gap, -1), 1)
    return ca.Function("identified_direction", [ev, p], [direction, confidence], ["evidence", "p"], ["d", "confidence"])


def sign_identifier() -> ca.Function:
    """``sign_identifier(x_plus[5], x_minus[5], evidence[2], y, u, p) -> (dx_plus, dx_minus, devidence)``.

    ``u`` is the input the predictors are driven with (the nominal dead zone of the applied
    voltage); ``evidence = (E_+, E_-)`` in seconds; y is the measured link angle.

    Returns
    -------
    casadi.Function
        The predictors' derivatives (the nominal arm with input +u and -u) and the
        evidence's derivative (module docstring), all three latched (0) from |gap| = 3.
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
    accumulate = ca.if_else(ca.fabs(_gap(ev, P)) < _HELD_FROM, 1, 0)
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
        [accumulate * model(xp, u, p), accumulate * model(xm, -u, p), dev],
        ["x_plus", "x_minus", "evidence", "y", "u", "p"],
        ["dx_plus", "dx_minus", "devidence"],
    )
