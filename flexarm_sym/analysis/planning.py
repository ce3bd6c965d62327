"""The least peak input with which the arm can join its reference: a certified lower bound
and the best piecewise-constant input.

Whatever the controller, the arm must get from x(0) onto the reference. The least
max |u| that brings the plant of eq. (2) from ``initial.x`` to the flat state x*(T) of the
paper's y_r (flatness.py, transition off) at time T is the infimum U* of the optimal
control problem

    min U  s.t.  x' = f(x, u),  x(0) = x0,  x(T) = x*(T),  |u(t)| <= U,

over all measurable inputs u. u is the plant's input, the dead zone's output u = DZ(v)
(eq. 4). Two numbers bracket U*:

- :func:`peak_input_lower_bound`: a certified lower bound U_lb <= U*, from the dual of
  the problem (every input, every controller; see its docstring);
- :func:`minimum_peak_voltage`: the least peak over piecewise-constant inputs, solved by
  direct multiple shooting (one RK4 step of the plant per interval, IPOPT). Piecewise-
  constant inputs are a subset of all inputs, so this value U_pc is at or above U*: an
  estimate from above (up to the RK4 transcription: its input, re-simulated with cvodes,
  lands within 1e-6 of x*(T)), not a lower bound.

After T, following y_r exactly needs max |u*| of the sine itself. So no loop that tracks
y_r from T on can start with a smaller peak |u| than max(U_lb(T), max |u*|). For the
controller's voltage v: u != 0 only outside the dead band, where v = u/m_r + b_r (u > 0)
or v = u/m_l + b_l (u < 0), so max |v| >= min(U_lb/m_r + b_r, U_lb/m_l + |b_l|) whenever
U_lb > 0 (:func:`peak_voltage_lower_bound`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse
from scipy.optimize import linprog

from ..errors import DesignError, SettingsError
from ..model.flatness import reference_input
from ..model.parameters import parameter_names, parameter_vector
from ..model.plant import plant
from ..model.reference import JOIN_FREE
from ..model.rk4 import rk4
from ..settings import Settings
from ..simulation.summary import reference_voltage
from .kernels import abs_integral_upper, midpoint_exponentials


def _rk4_plant() -> ca.Function:
    """``rk4_plant(x, u, p, h) -> x_next``: one classical RK4 step of eq. (2), u held."""
    f = plant()
    x, u, h = ca.SX.sym("x", 5), ca.SX.sym("u"), ca.SX.sym("h")
    p = ca.SX.sym("p", f.size1_in(2))
    return ca.Function("rk4_plant", [x, u, p, h], [rk4(lambda _, xx: f(xx, u, p), 0, x, h)])


def paper_reference(settings: Settings) -> Settings:
    """``settings`` with both reference transitions off: y_r is the paper's sine itself.

    Parameters
    ----------
    settings : Settings
        The settings.

    Returns
    -------
    Settings
        A copy with ``reference.transition_rate = 0`` and ``reference.join_time = 0``.
    """
    return settings.replace({"reference.transition_rate": 0.0, "reference.join_time": 0.0})


def sine_voltage(settings: Settings, samples: int = 2001) -> float:
    """max |u*| over one period of the paper's sine [V]: what following it needs after a join.

    Parameters
    ----------
    settings : Settings
        The arm and the reference's sine.
    samples : int
        Grid points over the period.

    Returns
    -------
    float
        max |u*| [V].
    """
    period = 2 * np.pi / settings.reference.frequency
    return float(np.max(np.abs(reference_voltage(paper_reference(settings), np.linspace(0.0, period, samples)))))


def _solve(opti: ca.Opti, what: str, max_iter: int):
    """Solve with IPOPT, silently; a failure is one DesignError line naming ``what``."""
    opti.solver(
        "ipopt",
        {"print_time": False, "show_eval_warnings": False},
        {"print_level": 0, "sb": "yes", "max_iter": max_iter},
    )
    try:
        return opti.solve()
    except RuntimeError as exc:
        raise DesignError(
            f"{what}: IPOPT found no solution ({exc}); the problem is set by these arguments and by arm.*, "
            "reference.* and initial.x: check them for an extreme value"
        ) from None


def minimum_peak_voltage(settings: Settings, t_join: float, intervals: int = 200) -> dict[str, Any]:
    """U_pc(T): the least peak |u| over piecewise-constant inputs that join by T = ``t_join``.

    Not a lower bound: piecewise-constant inputs are a restriction, so U_pc >= U* (the
    infimum over all inputs), converging to it as ``intervals`` grows (0.07 % between 100
    and 200 intervals at T = 5 s); :func:`peak_input_lower_bound` gives U_lb <= U*. u is
    the dead zone's output; see the module docstring for what that implies for v.

    Parameters
    ----------
    settings
        The reference is the paper's (transition off), x0 is ``initial.x``, the arm and
        its input sign come from ``settings``.
    t_join
        The join time T [s].
    intervals
        Number of piecewise-constant input intervals (one RK4 step of the plant each).

    Returns
    -------
    dict
        ``peak_voltage`` (U_pc [V], a peak of u), ``u`` (the intervals' inputs), ``x``
        (the states at the nodes), ``t``, ``x_target``, ``t_join``, ``intervals``.

    Raises
    ------
    DesignError
        If IPOPT finds no solution.
    """
    s = paper_reference(settings)
    p = parameter_vector(s)
    x_target = np.asarray(reference_input()(t_join, p)[0]).ravel()
    step = _rk4_plant()
    h = t_join / intervals
    opti = ca.Opti()
    X = opti.variable(5, intervals + 1)
    U = opti.variable(1, intervals)
    peak = opti.variable()
    opti.minimize(peak)
    opti.subject_to(X[:, 0] == np.asarray(s.initial.x))
    opti.subject_to(X[:, -1] == x_target)
    for k in range(intervals):
        opti.subject_to(X[:, k + 1] == step(X[:, k], U[k], p, h))
    opti.subject_to(opti.bounded(-peak, U, peak))
    # a straight-line guess between the end states keeps IPOPT away from the trivial u = 0
    for i in range(5):
        opti.set_initial(X[i, :], np.linspace(s.initial.x[i], x_target[i], intervals + 1))
    opti.set_initial(peak, 1e3)
    sol = _solve(opti, f"minimum_peak_voltage(t_join = {t_join})", max_iter=500)
    t = np.linspace(0.0, t_join, intervals + 1)
    return {
        "t_join": t_join,
        "peak_voltage": float(sol.value(peak)),
        "t": t,
        "u": np.atleast_1d(sol.value(U)),
        "x": np.asarray(sol.value(X)),
        "x_target": x_target,
        "intervals": intervals,
    }


def linear_plant(settings: Settings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B, E with eq. (2) written x' = A x + B u + E cos(x1), which is exact for this arm.

    Only the gravity torque m g d cos(x1) is nonlinear: E = (0, -m g d / J1, 0, 0, 0).
    A and B are the Jacobians of f(x, u) - E cos(x1) (CasADi AD).

    Parameters
    ----------
    settings : Settings
        The arm (``arm.*``, with its input sign).

    Returns
    -------
    A : numpy.ndarray
        Shape (5, 5).
    B : numpy.ndarray
        Shape (5,).
    E : numpy.ndarray
        Shape (5,).

    Raises
    ------
    DesignError
        If f(x, u) differs from A x + B u + E cos(x1) at random states and inputs (the
        plant would no longer have this structure, and the dual bound would not apply).
    """
    p = parameter_vector(settings)
    a = settings.arm
    E = np.array([0.0, -a.m * a.g * a.d / a.J1, 0.0, 0.0, 0.0])
    x, u = ca.SX.sym("x", 5), ca.SX.sym("u")
    f = plant()(x, u, p)
    lin = f - ca.DM(E) * ca.cos(x[0])
    jac = ca.Function("linear_part", [x, u], [ca.jacobian(lin, ca.vertcat(x, u))])
    J = np.asarray(jac(np.zeros(5), 0.0))
    A, B = J[:, :5], J[:, 5]
    rng = np.random.default_rng(0)
    X, U = rng.uniform(-10, 10, (5, 50)), rng.uniform(-1e4, 1e4, 50)
    F = np.asarray(ca.Function("plant_at_p", [x, u], [f]).map(50)(X, U))
    model = A @ X + np.outer(B, U) + np.outer(E, np.cos(X[0]))
    if not np.allclose(F, model, rtol=1e-12, atol=1e-12 * np.abs(F).max()):
        raise DesignError("linear_plant: the plant is not A x + B u + E cos(x1): the dual bound does not apply")
    return A, B, E


def peak_input_lower_bound(
    settings: Settings, t_join: float, lp_intervals: int = 1000, check_intervals: int = 20000
) -> dict[str, Any]:
    """U_lb(T) <= U*(T): a certified lower bound on the least peak |u| that joins by T.

    Derivation (the dual of the module docstring's problem). By :func:`linear_plant`,
    x' = A x + B u + E cos(x1) exactly, so every input that brings x0 to x_T = x*(T) obeys

        x_T = e^{AT} x0 + int_0^T e^{A(T-s)} (B u(s) + E cos x1(s)) ds.

    For any lambda in R^5 put d = x_T - e^{AT} x0, b(s) = lambda^T e^{A(T-s)} B and
    e(s) = lambda^T e^{A(T-s)} E. Then lambda^T d = int b u + int e cos x1, and with
    |u| <= U and |cos x1| <= 1 (the gravity torque treated as an unknown disturbance
    bounded by m g d)

        U >= (lambda^T d - int |e|) / int |b|          for every lambda.

    Without gravity (E = 0) the supremum over lambda is U* itself (L-infinity minimum-norm
    control duality, Neustadt 1964); gravity adds the gap of treating cos x1 as unknown.
    lambda is chosen by a linear program (midpoint rule on ``lp_intervals`` intervals):
    max lambda^T d - int |e| s.t. int |b| <= 1. Any lambda gives a valid bound, and the
    bound is then evaluated for that lambda with rigorous upper bounds of both integrals
    on ``check_intervals`` intervals (:func:`flexarm_sym.analysis.kernels.abs_integral_upper`), so no discretisation
    error enters it. It bounds u = DZ(v); :func:`peak_voltage_lower_bound` turns it into
    a bound on v.

    Parameters
    ----------
    settings
        As for :func:`minimum_peak_voltage` (paper's reference, ``initial.x``, the arm).
    t_join
        The join time T [s].
    lp_intervals
        Grid of the linear program that chooses lambda.
    check_intervals
        Grid of the rigorous evaluation.

    Returns
    -------
    dict
        ``peak_u_lower_bound`` (U_lb [V], >= 0), ``peak_v_lower_bound`` [V], ``lambda``,
        ``lp_value`` (the program's own midpoint-rule optimum), ``integral_correction``
        (the relative share of the rigorous remainder in int |b|), ``t_join``.

    Raises
    ------
    DesignError
        If the plant is not of that structure or the linear program fails.
    """
    s = paper_reference(settings)
    p = parameter_vector(s)
    A, B, E = linear_plant(s)
    x_target = np.asarray(reference_input()(t_join, p)[0]).ravel()
    d = x_target - scipy.linalg.expm(A * t_join) @ np.asarray(s.initial.x, float)
    # the linear program: variables lambda (5), t_j >= |b(s_j)|, r_j >= |e(s_j)|
    n = lp_intervals
    h = t_join / n
    Phi = midpoint_exponentials(A, t_join, n)
    KB, KE = Phi @ B, Phi @ E
    eye = scipy.sparse.identity(n, format="csr")
    Z = scipy.sparse.csr_matrix((n, n))
    rows = [
        scipy.sparse.hstack([KB, -eye, Z]),
        scipy.sparse.hstack([-KB, -eye, Z]),
        scipy.sparse.hstack([KE, Z, -eye]),
        scipy.sparse.hstack([-KE, Z, -eye]),
        scipy.sparse.csr_matrix(np.r_[np.zeros(5), h * np.ones(n), np.zeros(n)]),
    ]
    res = linprog(
        np.r_[-d, np.zeros(n), h * np.ones(n)],
        A_ub=scipy.sparse.vstack(rows, format="csr"),
        b_ub=np.r_[np.zeros(4 * n), 1.0],
        bounds=[(None, None)] * 5 + [(0, None)] * (2 * n),
        method="highs",
    )
    if not res.success:
        raise DesignError(f"peak_input_lower_bound(t_join = {t_join}): the linear program failed ({res.message})")
    lam = res.x[:5]
    Phi = midpoint_exponentials(A, t_join, check_intervals)
    int_b, mid_b = abs_integral_upper(lam, Phi, A, B, t_join)
    int_e, _ = abs_integral_upper(lam, Phi, A, E, t_join)
    U = max(0.0, (float(lam @ d) - int_e) / int_b)
    return {
        "t_join": t_join,
        "peak_u_lower_bound": U,
        "peak_v_lower_bound": peak_voltage_lower_bound(s, U),
        "lambda": lam.tolist(),
        "lp_value": float(-res.fun),
        "integral_correction": (int_b - mid_b) / int_b,
    }


def peak_voltage_lower_bound(settings: Settings, peak_u: float) -> float:
    """A lower bound on max |v| from one on max |u|, u = DZ(v) (eq. 4).

    u != 0 only outside the dead band, where v = u/m_r + b_r (u > 0) or v = u/m_l + b_l
    (u < 0); so max |u| >= U > 0 forces max |v| >= min(U/m_r + b_r, U/m_l + |b_l|).

    Parameters
    ----------
    settings : Settings
        The dead zone (``dead_zone.*``).
    peak_u : float
        A lower bound U on max |u| [V].

    Returns
    -------
    float
        The bound on max |v| [V] (0 for U <= 0).
    """
    if peak_u <= 0:
        return 0.0
    dz = settings.dead_zone
    return min(peak_u / dz.m_r + dz.b_r, peak_u / dz.m_l + abs(dz.b_l))


def least_start_voltage(settings: Settings, t_join: float) -> float:
    """The least start voltage by ``t_join`` (:func:`peak_input_lower_bound`'s bound on v), or one line why not.

    ``flexarm simulate --start-voltage`` takes it before the run, so that a bound that cannot
    be had costs no run and leaves no files. The bound is on joining the paper's sine by
    ``t_join``: it is a yardstick for a run only if that run's reference is the sine from
    ``t_join`` on (``reference.transition_rate = 0`` and ``reference.join_time <= t_join``).

    Parameters
    ----------
    settings : Settings
        The run's settings.
    t_join : float
        The join time [s].

    Returns
    -------
    float
        The bound [V].

    Raises
    ------
    SettingsError
        If the reference does not lie on the sine from ``t_join`` on.
    DesignError
        If the bound's linear program (or the numerics before it) finds no solution.
    """
    ref = settings.reference
    if ref.transition_rate > 0 or ref.join_time > t_join:
        raise SettingsError(
            f"--start-voltage: the least start voltage is the bound on joining the sine by {t_join:g} s, and "
            f"this reference is not on it by then (reference.transition_rate = {ref.transition_rate:g}, "
            f"reference.join_time = {ref.join_time:g} s): use a join_time <= {t_join:g} s and no transition_rate"
        )
    try:
        return float(peak_input_lower_bound(settings, t_join)["peak_v_lower_bound"])
    except DesignError as exc:
        raise DesignError(f"--start-voltage: {exc}") from None
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # expm / linprog on non-finite numbers
        raise DesignError(f"--start-voltage: the least start voltage by {t_join:g} s failed ({exc})") from None


def startup_yardstick(
    settings: Settings, startup_peak_v: float | None, t_join: float, least: float | None = None
) -> dict[str, Any]:
    """A run's start-up peak against the least start voltage (``flexarm simulate --start-voltage``).

    The least start voltage is :func:`peak_input_lower_bound`'s certified bound on v: no
    input brings the arm from ``initial.x`` onto the reference's state by ``t_join`` with a
    smaller peak |v|. A run that tracks from ``t_join`` on must have joined by then, so its
    start-up peak over this bound says how much of the start is the controller's and how
    much the arm's.

    Parameters
    ----------
    settings : Settings
        The run's settings (the arm, its dead zone, ``initial.x`` and the reference).
    startup_peak_v : float or None
        The run's max |v| before ``t_join`` [V] (``summary.json``'s ``startup_peak_v``).
    t_join : float
        The join time [s] (the summary's settling time, 5 s).
    least : float, optional
        :func:`least_start_voltage` already taken (default: taken here).

    Returns
    -------
    dict
        ``join_time`` [s], ``least_start_voltage`` [V] and ``startup_peak_over_least`` (None
        without a peak: ``flexarm simulate`` passes none for a run that did not reach t_final).

    Raises
    ------
    SettingsError, DesignError
        As :func:`least_start_voltage`.
    """
    if least is None:
        least = least_start_voltage(settings, t_join)
    ratio = None if startup_peak_v is None or least <= 0 else startup_peak_v / least
    return {"join_time": t_join, "least_start_voltage": least, "startup_peak_over_least": ratio}


def plan_join(settings: Settings, join_time: float, points: int = 400) -> dict[str, Any]:
    """The join polynomial's free coefficients that minimise max |u*(t)| over [0, T].

    u* is the flat input of the reference (flatness.py), so the result is the smoothest
    (C^5) reference the arm can follow exactly with the least peak |u| that this
    polynomial family allows. The join matches the arm's y and y' at t = 0 but sets
    y''(0) .. y^(5)(0) to 0, so x*(0) differs from ``initial.x`` (in x3, x4, x5) and u* is
    not itself an input from x0: :func:`peak_input_lower_bound` is the yardstick for it,
    not a strict bound on it.

    Parameters
    ----------
    settings : Settings
        The arm, ``initial.x`` and the reference's sine.
    join_time : float
        T [s]: the reference is the sine from T on.
    points : int
        Grid points on [0, T] where max |u*| is minimised (IPOPT).

    Returns
    -------
    dict
        ``join_time``, ``join_coefficients`` (the six free coefficients, for
        ``reference.join_coefficients``), ``peak_voltage`` (the optimum on the grid) and
        ``grid_peak_voltage`` (the peak on a grid 10x finer than the one optimised on).

    Raises
    ------
    DesignError
        If IPOPT finds no solution.
    """
    s = settings.replace({"reference.transition_rate": 0.0, "reference.join_time": join_time})
    first = parameter_names().index("reference.join_coefficients[0]")
    p0 = parameter_vector(s)
    opti = ca.Opti()
    c = opti.variable(JOIN_FREE)
    peak = opti.variable()
    p = ca.vertcat(ca.DM(p0[:first]), c, ca.DM(p0[first + JOIN_FREE :]))
    grid = np.linspace(0.0, join_time, points)
    u = reference_input().map(points)(ca.DM(grid).T, ca.repmat(p, 1, points))[1]
    opti.minimize(peak)
    opti.subject_to(opti.bounded(-peak, u, peak))
    opti.set_initial(c, np.asarray(s.reference.join_coefficients))
    opti.set_initial(peak, 1e4)
    sol = _solve(opti, f"plan_join(join_time = {join_time})", max_iter=1000)
    coeffs = [float(v) for v in np.atleast_1d(sol.value(c))]
    planned = s.replace({"reference.join_coefficients": coeffs})
    fine = np.linspace(0.0, join_time, 10 * points)
    return {
        "join_time": join_time,
        "join_coefficients": coeffs,
        "peak_voltage": float(sol.value(peak)),
        "grid_peak_voltage": float(np.max(np.abs(reference_voltage(planned, fine)))),
    }
