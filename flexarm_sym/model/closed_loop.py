"""The closed loop: plant, dead zone, observer, filters, laws and adaptation as one Function.

State order (docs/control_law.md, "State order", 54 states)::

    x(5) | xh(5) | theta2(5) | theta4(5) | theta5(5) | kappa(8) | w(5) | zeta | xh3_f, xh5_f, u_f
    | x_plus(5) | x_minus(5) | evidence(2)

The last twelve are the start-up sign identifier's ([design]; held at their start unless
``controller.direction = 'identified'``).

x is the plant in physical units; xh is the observer's estimate in chain coordinates
s = T x (T = 1 unless ``observer.scaling = 'unit_chain'``).
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from .command_filter import command_filter
from .compensation import compensation
from .control_law import adaptation_laws, control, virtual_laws
from .dead_zone import dead_zone
from .flatness import reference_input
from .fuzzy import N_RULES, fuzzy_basis
from .nussbaum import control_direction, nussbaum_gain
from .observer import observer
from .parameters import SymbolicParameters
from .plant import _sym, chain_scaling, n_parameters, plant, pure_feedback
from .reference import reference
from .sign_identifier import identified_direction, sign_identifier

LAYOUT: list[tuple[str, int]] = [
    ("x", 5),
    ("xh", 5),
    ("theta2", N_RULES),
    ("theta4", N_RULES),
    ("theta5", N_RULES),
    ("kappa", 8),
    ("w", 5),
    ("zeta", 1),
    ("filtered", 3),
    ("x_plus", 5),
    ("x_minus", 5),
    ("evidence", 2),
]


def _slices() -> dict[str, slice]:
    out, start = {}, 0
    for name, n in LAYOUT:
        out[name] = slice(start, start + n)
        start += n
    return out


SLICES = _slices()
N_STATES = SLICES["evidence"].stop


def state_names() -> list[str]:
    """The 54 state names in order (``Model.state_names``, the rows of ``SLICES``).

    Returns
    -------
    list of str
        x1..x5, xh1..xh5, theta2_1..5, theta4_1..5, theta5_1..5, kappa1_1, kappa2_1, ...,
        kappa1_4, kappa2_4, w1..w5, zeta, xh3_f, xh5_f, u_f, x_plus1..5, x_minus1..5,
        evidence_plus, evidence_minus.
    """
    names = [f"x{i}" for i in range(1, 6)] + [f"xh{i}" for i in range(1, 6)]
    for k in (2, 4, 5):
        names += [f"theta{k}_{j}" for j in range(1, N_RULES + 1)]
    for i in range(1, 5):
        names += [f"kappa1_{i}", f"kappa2_{i}"]
    names += [f"w{i}" for i in range(1, 6)] + ["zeta", "xh3_f", "xh5_f", "u_f"]
    names += [f"x_plus{i}" for i in range(1, 6)] + [f"x_minus{i}" for i in range(1, 6)]
    return names + ["evidence_plus", "evidence_minus"]


SIGNAL_NAMES = [
    "y",
    "y_measured",
    "y_r",
    "y_r_dot",
    "v_cmd",
    "v",
    "u",
    "u_obs",
    "alpha",
    "ab",
    "ab_dot",
    "z",
    "r",
    "a",
    "N",
    "zeta_dot",
    "F",
    "xh_physical",
    "T",
    "limit_error",
    "direction",
    "confidence",
]


def _loop(
    t,
    X,
    p,
    true_model: bool,
    reference_values=None,
    plant_model: str = "arm",
    sensor_bias: bool | None = None,
    held=None,
    law: str | None = None,
) -> tuple[ca.SX, dict[str, ca.SX]]:
    """dX and every named signal, as expressions of (t, X, p).

    ``reference_values = (y_r, y_r_dot)`` replaces the built-in reference generator (the
    deployable controller receives the reference as inputs). ``sensor_bias`` says whether
    the controller measures x1 + ``sensor.y_bias`` (True) or X's x1 itself (False); the
    default (None) is True with the built-in reference and False with ``reference_values``
    (the deployable controller's X holds the measurement). ``plant_model = "nominal"``
    closes the loop around the controller's own model of the arm instead of the true one
    (the loop as the controller believes it; only the plant's part of dX changes).
    ``held = (v, limit_error)``: the sampled controller's voltage
    and limit cut of its last sample, which drive everything between samples (zero-order
    hold) in place of the ones the continuous law would compute at t.
    ``law``: None, both laws with ``controller.law``'s flag choosing (the generic Function of
    the C code); ``"backstepping"`` or ``"flatness"``, the expressions of that law alone (the
    other's flag is then ignored), so that a loop does not pay for the law it does not run.
    """
    P = SymbolicParameters(p)
    part = {name: X[sl] for name, sl in SLICES.items()}
    x, xh, kappa, w, zeta = part["x"], part["xh"], part["kappa"], part["w"], part["zeta"]
    xh3_f, xh5_f, u_f = part["filtered"][0], part["filtered"][1], part["filtered"][2]
    T = chain_scaling()(p)
    # what the controller measures: x1 through the sensor (its offset; the simulation adds its
    # noise there too); the deployable controller is handed the measurement itself
    biased = reference_values is None if sensor_bias is None else sensor_bias
    y = x[0] + P["sensor.y_bias"] if biased else x[0]
    y_r, y_r_dot = reference()(t, p) if reference_values is None else reference_values

    if true_model:
        # Observer replaced by the plant state and each fuzzy term by the true f_k of (3).
        est = T * x
        f2, f4, f5, _ = pure_feedback(plant_model)(x, p)
        F = ca.vertcat(f2, f4, f5)
        phi2 = phi4 = phi5 = ca.DM.zeros(N_RULES)
    else:
        est = xh
        phi2 = fuzzy_basis(3)(ca.vertcat(y, xh[1], xh3_f), p)
        phi4 = fuzzy_basis(5)(ca.vertcat(y, xh[1], xh[2], xh[3], xh5_f), p)
        phi5 = fuzzy_basis(6)(ca.vertcat(y, xh[1], xh[2], xh[3], xh[4], u_f), p)
        F = ca.vertcat(ca.dot(part["theta2"], phi2), ca.dot(part["theta4"], phi4), ca.dot(part["theta5"], phi5))
        # fuzzy.prior = 'nominal': the nominal arm's f_k at the estimate carries f_k, the
        # fuzzy systems only what the nominal model misses
        f2n, f4n, f5n, _ = pure_feedback("nominal")(xh / T, p)
        F = F + ca.if_else(P["fuzzy.prior_nominal"] > 0.5, ca.vertcat(f2n, f4n, f5n), ca.DM.zeros(3))

    filt = command_filter()
    kap = [kappa[2 * i : 2 * i + 2] for i in range(4)]
    ab = ca.vertcat(*[k[0] for k in kap])
    ab_dot = P["controller.omega_n"] * ca.vertcat(*[k[1] for k in kap])
    flat = {None: P["controller.law_flatness"] > 0.5, "backstepping": ca.SX(0), "flatness": ca.SX(1)}[law]
    z = ca.vertcat(y - y_r, est[1] - ab[0], est[2] - ab[1], est[3] - ab[2], est[4] - ab[3])
    r = z - w
    alpha = virtual_laws()(z, r, y_r_dot, F, ab_dot, p)
    identified = P["controller.direction_identified"] > 0.5
    xp, xm, evidence = part["x_plus"], part["x_minus"], part["evidence"]
    d_identified, confidence = identified_direction()(evidence, p)
    # the flatness law has no Nussbaum search: it acts in the nominal direction, or in the one
    # the start-up identifier decides
    d_flat = ca.if_else(identified, d_identified, 1)
    v_flat, e_flat = (0, ca.SX.zeros(5)) if law == "backstepping" else flatness_law()(t, y, est, d_flat, p)
    # the flatness law adapts the fuzzy weights on its own errors (nothing is filtered there)
    r = ca.if_else(flat, e_flat, r)
    n_zeta = ca.if_else(identified, d_identified, nussbaum_gain()(zeta, p))
    a, v_cmd, zeta_dot = control()(z[4], r[3], r[4], F[2], ab_dot[3], n_zeta, p)
    # with the identifier the direction is decided, not searched: zeta is held (and with the
    # flatness law, which assumes the nominal direction)
    zeta_dot = ca.if_else(ca.logic_or(identified, flat), 0, zeta_dot)
    v_cmd = ca.if_else(flat, v_flat, v_cmd)
    if true_model:
        v = u = v_cmd
    else:
        v_max = P["controller.v_max"]
        v = ca.fmin(ca.fmax(v_cmd, -v_max), v_max) if held is None else held[0]
        u = dead_zone("dead_zone" if plant_model == "arm" else "nominal")(v, p)
    # The observer's input term assumes the input gain's sign; with input_direction =
    # 'nussbaum' it takes the sign the control currently acts with instead.
    direction = ca.if_else(P["observer.nussbaum_direction"] > 0.5, control_direction()(n_zeta), 1)

    def observed(volts):
        """The observer's u of eq. (21) for an applied voltage: what the controller believes
        the dead zone makes of it (its nominal model; it cannot see the true actuator's output),
        in the direction it believes the input acts."""
        if true_model:
            return volts
        return direction * ca.if_else(P["observer.input_is_v"] > 0.5, volts, dead_zone("nominal")(volts, p))

    u_obs = observed(v)

    dx = plant(plant_model)(x, u, p)
    dxh = observer()(xh, y, F, u_obs, p)
    dth2, dth4, dth5 = adaptation_laws()(r, phi2, phi4, phi5, part["theta2"], part["theta4"], part["theta5"], p)
    dkappa = ca.if_else(flat, ca.DM.zeros(8), ca.vertcat(*[filt(kap[i], alpha[i], p)[0] for i in range(4)]))
    # the limit's cut as the observer sees it (its term b d u_obs), which w5 must absorb
    limit_error = u_obs - observed(v_cmd) if held is None else held[1]
    dw = ca.if_else(flat, ca.DM.zeros(5), compensation()(w, ab, alpha, limit_error, p))
    tau = P["filter.tau"]
    # u_f is filtered in chain units (b_obs u_obs), the units of the rest of phi5's inputs
    u_chain = P["observer.input_gain"] * u_obs
    dfilt = ca.vertcat((xh[2] - xh3_f) / tau, (xh[4] - xh5_f) / tau, (u_chain - u_f) / tau)
    # the predictors are driven by what the nominal model makes of the applied v
    u_predicted = v if true_model else dead_zone("nominal")(v, p)
    dxp, dxm, devidence = sign_identifier()(xp, xm, evidence, y, u_predicted, p)
    d_ident = ca.if_else(
        identified, ca.vertcat(dxp, dxm, devidence), ca.DM.zeros(SLICES["evidence"].stop - SLICES["x_plus"].start)
    )
    dX = ca.vertcat(dx, dxh, dth2, dth4, dth5, dkappa, dw, zeta_dot, dfilt, d_ident)
    signals = dict(
        y=x[0],
        y_measured=y,
        y_r=y_r,
        y_r_dot=y_r_dot,
        v_cmd=v_cmd,
        v=v,
        u=u,
        u_obs=u_obs,
        alpha=alpha,
        ab=ab,
        ab_dot=ab_dot,
        z=z,
        r=r,
        a=a,
        N=n_zeta,
        zeta_dot=zeta_dot,
        F=F,
        xh_physical=xh / T,
        T=T,
        limit_error=limit_error,
        direction=control_direction()(n_zeta),  # = d_identified when identified (|d| <= 1)
        confidence=confidence,
    )
    return dX, signals


@cache
def flatness_law() -> ca.Function:
    """``controller.law = 'flatness'``: ``flatness_law(t, y, xh[5], d, p) -> (v_cmd, e[5])``.

    A two-degree-of-freedom law on the controller's nominal model, in place of the
    backstepping of eq. (32)-(50):

    * feedforward: u*(t), the input after the dead zone with which the nominal arm follows
      the planned reference exactly (its flat inverse, :mod:`flexarm_sym.model.flatness`),
      and its state x*(t), in chain coordinates s* = T x*;
    * feedback on the observer's error e = (y - y_r, xh2 - s*2, ..., xh5 - s*5):
      u_fb = -(k5 e1 + k4 e2 + k3 e3 + k2 e4 + k1 e5) / nominal_b, with s^5 + k1 s^4 + ...
      + k5 = (s + c1) ... (s + c5), so that the chain e^(5) = b u_fb has its poles at -c_i;
    * v_cmd = DZ^-1(d (u* + u_fb)) by the nominal dead zone's inverse (u / m_r + b_r for
      u > 0, u / m_l + b_l for u < 0, 0 at 0), d the input direction the controller acts in:
      1 (as designed), or the start-up identifier's decision (``controller.direction =
      'identified'``), so that an arm whose input gain turned out negative receives
      sign * DZ(v) = u* + u_fb.

    The planned reference comes from the controller's own generator (``reference.*``: it
    needs y_r's first five derivatives). The observer (21) and the fuzzy adaptation
    (36), (42), (52) run as in the paper, on r = e.

    Returns
    -------
    casadi.Function
        ``(t, y, xh[5], d, p) -> (v_cmd, e[5])``.
    """
    t, y, xh, d, p = _sym("t"), _sym("y"), _sym("xh", 5), _sym("d"), _sym("p", n_parameters())
    P = SymbolicParameters(p)
    x_star, u_star = reference_input("nominal")(t, p)
    s_star = chain_scaling()(p) * x_star
    e = ca.vertcat(y - s_star[0], xh[1:] - s_star[1:])
    c = P.vector("controller.c")
    zero = ca.SX(0)
    coeffs = [ca.SX(1)]  # of prod (s + c_i), highest power first
    for ci in [c[i] for i in range(5)]:
        coeffs = [a + ci * b for a, b in zip([*coeffs, zero], [zero, *coeffs])]
    k = coeffs[1:]  # k1..k5
    u = d * (u_star - sum(k[4 - j] * e[j] for j in range(5)) / P["controller.nominal_b"])
    m_r, m_l, b_r, b_l = (P[f"nominal.{key}"] for key in ("m_r", "m_l", "b_r", "b_l"))
    v = ca.if_else(u > 0, u / m_r + b_r, ca.if_else(u < 0, u / m_l + b_l, 0))
    return ca.Function("flatness_law", [t, y, xh, d, p], [v, e], ["t", "y", "xh", "d", "p"], ["v_cmd", "e"])


def _along(e: ca.SX, t: ca.SX, X: ca.SX, dX: ca.SX) -> tuple[ca.SX, ca.SX]:
    """e' and e'' along the flow X' = dX (automatic differentiation; e may depend on t)."""
    rate = ca.jtimes(e, X, dX) + ca.jacobian(e, t)
    return rate, ca.jtimes(rate, X, dX) + ca.jacobian(rate, t)


@cache
def build_functions(true_model: bool = False, law: str | None = None) -> dict[str, ca.Function]:
    """The model's Functions; they depend on no setting (p carries all of them).

    ``closed_loop(t, X, p) -> dX``; ``signals(t, X, p) -> y, y_r, ...``;
    ``alpha_dot(t, X, p) -> d alpha/dt`` along the closed loop (automatic
    differentiation); ``initial_state(p) -> X0`` and ``initial_residual(p)``, how far X0's
    filter states are from the fixed point of Lemma 2's passes; ``monitor(t, X, p) -> v_cmd``, the
    one signal (besides the state) that the simulation's divergence limits look at.

    Parameters
    ----------
    true_model : bool
        The test mode of docs/control_law.md (:func:`flexarm_sym.model.model.build_model`): the
        observer replaced by the plant state, each fuzzy term by the true f_k, no dead zone
        and no voltage limit.
    law : {None, "backstepping", "flatness"}
        None: both control laws, ``controller.law`` choosing (the generic Functions); a name:
        that law's expressions alone (:func:`_loop`), equal to the generic ones for a p of
        that law.

    Returns
    -------
    dict of str to casadi.Function
        ``closed_loop``, ``signals``, ``alpha_dot``, ``initial_state``, ``initial_residual``
        and ``monitor`` (built once per process, mode and law).
    """
    suffix = ("_true_model" if true_model else "") + ("" if law is None else f"_{law}")
    t, X, p = _sym("t"), _sym("X", N_STATES), _sym("p", n_parameters())
    dX, sig = _loop(t, X, p, true_model, law=law)
    # ca.cse merges the subexpressions the laws share (1276 -> 974 instructions for dX,
    # bit-identical results)
    closed = ca.Function("closed_loop" + suffix, [t, X, p], [ca.cse(dX)], ["t", "X", "p"], ["dX"])
    signals = ca.Function(
        "signals" + suffix, [t, X, p], ca.cse([sig[k] for k in SIGNAL_NAMES]), ["t", "X", "p"], SIGNAL_NAMES
    )
    alpha = sig["alpha"]

    def alpha_along(name: str, flow: ca.SX) -> ca.Function:
        """alpha and its first two derivatives along the loop's flow ``flow``."""
        rate, accel = _along(alpha, t, X, flow)
        return ca.Function(
            name + suffix, [t, X, p], [alpha, rate, accel], ["t", "X", "p"], ["alpha", "alpha_dot", "alpha_ddot"]
        )

    alpha_dot_f = alpha_along("alpha_dot", dX)
    # The controller starts its filters from the loop as it believes it: its nominal model
    # of the arm (alpha does not depend on the plant model; its derivatives do).
    belief = alpha_along("alpha_dot_nominal", _loop(t, X, p, true_model, plant_model="nominal", law=law)[0])
    init, init_residual = _initial_state(p, signals, belief, suffix)
    monitor = ca.Function("monitor" + suffix, [t, X, p], [ca.cse(sig["v_cmd"])], ["t", "X", "p"], ["v_cmd"])
    return {
        "closed_loop": closed,
        "signals": signals,
        "alpha_dot": alpha_dot_f,
        "initial_state": init,
        "initial_residual": init_residual,
        "monitor": monitor,
    }


_INIT_PASSES = 6  # fixed-point passes; the coupling between stages is O(1/omega_n)


def _initial_state(
    p: ca.SX, signals: ca.Function, alpha_dot: ca.Function, suffix: str
) -> tuple[ca.Function, ca.Function]:
    """X(0) from p: the plant's ``initial.x`` and the controller's start from y(0) = x1(0) + y_bias.

    The controller part is :func:`_controller_start`'s, with the measured y(0) the sensor
    gives of ``initial.x`` (its offset; the continuous simulation adds no noise at t = 0).
    """
    P = SymbolicParameters(p)
    x0 = P.vector("initial.x")
    y0 = x0[0] + P["sensor.y_bias"]
    # the plant as the controller believes it starts: its angle, then initial.xhat
    believed = [x0[0]] + [P.vector("initial.xhat")[i] for i in range(1, 5)]
    controller, residual = _controller_start(p, y0, believed, [x0[i] for i in range(5)], signals, alpha_dot)
    return (
        ca.Function(
            "initial_state" + suffix, [p], [ca.vertcat(*[x0[i] for i in range(5)], *controller)], ["p"], ["X0"]
        ),
        ca.Function("initial_residual" + suffix, [p], [residual], ["p"], ["residual"]),
    )


def _controller_start(
    p: ca.SX, y0: ca.SX, believed: list, plant_in_signals: list, signals: ca.Function, alpha_dot: ca.Function
) -> tuple[list, ca.SX]:
    """The controller's states at t = 0, stage by stage i = 1..4 (Lemma 2: kappa1_i(0) = alpha_i(0), kappa2_i(0) = 0).

    The controller computes them from what it has: the measured y(0) = ``y0``, its belief
    ``initial.xhat`` of the rest and its nominal model (``alpha_dot`` is the derivative along
    the loop closed around ``nominal.*``, evaluated with the plant part ``believed``; the
    signals with the plant part ``plant_in_signals``).

    ``controller.consistent_init``:

    * ``"none"`` (the paper): kappa1_i = alpha_i, kappa2_i = 0;
    * ``"rate"``: also kappa2_i = alpha_i'/omega_n, so ab_i' starts at alpha_i'. The
      filter's own ab_i'' = -2 varsigma omega_n alpha_i' then feeds alpha_{i+1}', and the
      cascade peaks by a factor 2 varsigma omega_n per stage;
    * ``"rate_acceleration"``: kappa1_i = alpha_i - (alpha_i'' + 2 varsigma omega_n
      alpha_i')/omega_n^2 and kappa2_i = alpha_i'/omega_n, so that ab_i' = alpha_i' and
      ab_i'' = alpha_i'': the filter starts on its steady trajectory and nothing peaks.

    alpha_i' and alpha_i'' are derivatives along that believed loop by automatic
    differentiation. With ``observer.start = 'matched'`` xh1(0) = y(0) and
    xh_{i+1}(0) = ab_i(0), so z2..z5 start at 0. Later stages feed back into earlier
    derivatives only through O(1/omega_n) terms, so a few fixed-point passes settle it.
    Filtered states start equal to their inputs; the identifier's predictors start from y(0)
    and the belief.

    Returns
    -------
    controller : list of casadi.SX
        The 49 controller states (X after the plant's 5).
    residual : casadi.SX
        How far the result is from the fixed point it stands for: the largest relative gap
        between the filter states one more pass would set and those it has.
    """
    P = SymbolicParameters(p)
    T = chain_scaling()(p)
    n_plant = SLICES["x"].stop
    X = [ca.SX(0)] * N_STATES
    xhs, ks, fs = SLICES["xh"].start, SLICES["kappa"].start, SLICES["filtered"].start
    xhat0 = P.vector("initial.xhat")
    matched = P["observer.start_matched"] > 0.5
    mode = P["controller.consistent_init"]
    wn, damping = P["controller.omega_n"], P["controller.varsigma"]
    for i in range(5):
        X[i] = plant_in_signals[i]
        X[xhs + i] = T[i] * xhat0[i]
    X[xhs] = ca.if_else(matched, y0, X[xhs])

    def sync_filters():
        X[fs], X[fs + 1] = X[xhs + 2], X[xhs + 4]

    sync_filters()

    def filter_start(i: int) -> tuple[ca.SX, ca.SX]:
        """(kappa1_i(0), kappa2_i(0)) that the mode asks for, from alpha and its derivatives at X."""
        alpha, rate, accel = alpha_dot(0, ca.vertcat(*believed, *X[n_plant:]), p)
        offset = ca.if_else(mode > 1.5, (accel[i] + 2 * damping * wn * rate[i]) / wn**2, 0)
        return alpha[i] - offset, ca.if_else(mode > 0.5, rate[i] / wn, 0)

    for _ in range(_INIT_PASSES):
        for i in range(4):
            X[ks + 2 * i], X[ks + 2 * i + 1] = filter_start(i)
            X[xhs + i + 1] = ca.if_else(matched, X[ks + 2 * i], X[xhs + i + 1])
            sync_filters()
    for name in ("x_plus", "x_minus"):
        start = SLICES[name].start
        for i, value in enumerate([y0] + [xhat0[i] for i in range(1, 5)]):
            X[start + i] = value
    X[fs + 2] = P["observer.input_gain"] * signals(0, ca.vertcat(*X), p)[SIGNAL_NAMES.index("u_obs")]
    gaps = []
    for i in range(4):
        for have, want in zip((X[ks + 2 * i], X[ks + 2 * i + 1]), filter_start(i)):
            gaps.append(ca.fabs(have - want) / (1 + ca.fabs(want)))
    residual = gaps[0]
    for g in gaps[1:]:
        residual = ca.fmax(residual, g)
    return X[n_plant:], residual


@cache
def controller_functions(law: str | None = None) -> dict[str, ca.Function]:
    """The deployable controller's Functions: what runs on the target, from what it measures.

    ``controller_initial_state(y0, p) -> xc0``: the 49 controller states at t = 0 from the
    measured y(0) alone (:func:`_controller_start` with the believed arm [y0, initial.xhat[1:]];
    Lemma 2's filter start). ``controller_rhs(t, y, y_r, y_r_dot, xc, v, limit_error, p) -> dxc``:
    the controller's ODE between samples with the measurement and the reference held and the
    applied voltage ``v`` and limit cut held (zero-order hold). ``controller_output(t, y, y_r,
    y_r_dot, xc, p) -> v, limit_error``: the voltage of eq. (49) at a sample, clipped to
    ``controller.v_max``, and the observer's view of the cut.

    None of them reads the true plant (``arm.*``, ``dead_zone.*``), the sensor (``sensor.*``)
    or ``initial.x``: tests/test_sampled.py checks it by the Jacobian's structure.

    Parameters
    ----------
    law : {None, "backstepping", "flatness"}
        Both laws (the generic Functions of the C code) or one (:func:`build_functions`).

    Returns
    -------
    dict of str to casadi.Function
        ``controller_initial_state``, ``controller_rhs`` and ``controller_output``.
    """
    n_plant = SLICES["x"].stop
    n_c = N_STATES - n_plant
    t, p = _sym("t"), _sym("p", n_parameters())
    y, yr, yrd, v, cut = _sym("y"), _sym("y_r"), _sym("y_r_dot"), _sym("v"), _sym("limit_error")
    xc = _sym("xc", n_c)
    Xc = ca.vertcat(y, ca.SX.zeros(4), xc)
    _, sig = _loop(t, Xc, p, False, reference_values=(yr, yrd), law=law)
    output = ca.Function(
        "controller_output",
        [t, y, yr, yrd, xc, p],
        [sig["v"], sig["limit_error"]],
        ["t", "y", "y_r", "y_r_dot", "xc", "p"],
        ["v", "limit_error"],
    )
    dX, _ = _loop(t, Xc, p, False, reference_values=(yr, yrd), held=(v, cut), law=law)
    rhs = ca.Function(
        "controller_rhs",
        [t, y, yr, yrd, xc, v, cut, p],
        [ca.cse(dX[n_plant:])],
        ["t", "y", "y_r", "y_r_dot", "xc", "v", "limit_error", "p"],
        ["dxc"],
    )
    # the start: the loop as the controller sees it (X[0] is the measurement)
    X = _sym("X", N_STATES)
    _, msig = _loop(t, X, p, False, sensor_bias=False, law=law)
    signals = ca.Function("signals_measured", [t, X, p], [msig[k] for k in SIGNAL_NAMES], ["t", "X", "p"], SIGNAL_NAMES)
    flow = _loop(t, X, p, False, plant_model="nominal", sensor_bias=False, law=law)[0]
    rate, accel = _along(msig["alpha"], t, X, flow)
    belief = ca.Function(
        "alpha_dot_measured",
        [t, X, p],
        [msig["alpha"], rate, accel],
        ["t", "X", "p"],
        ["alpha", "alpha_dot", "alpha_ddot"],
    )
    y0 = _sym("y0")
    P = SymbolicParameters(p)
    believed = [y0] + [P.vector("initial.xhat")[i] for i in range(1, 5)]
    start, _ = _controller_start(p, y0, believed, believed, signals, belief)
    init = ca.Function("controller_initial_state", [y0, p], [ca.vertcat(*start)], ["y0", "p"], ["xc0"])
    return {"controller_initial_state": init, "controller_rhs": rhs, "controller_output": output}
