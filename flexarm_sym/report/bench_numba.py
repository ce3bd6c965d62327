"""The closed loop written out by hand for numba: the benchmark's performance-minded contender.

Nothing here calls CasADi or the project's law modules (only the state layout,
``closed_loop.SLICES``, is shared): every equation of the 54-state loop is typed again
from ``docs/control_law.md`` and the settings (the plant reads ``arm.*`` and ``dead_zone.*``;
the controller's chain scaling and its dead zone read the nominal model,
:meth:`Settings.nominal_value`). It is therefore also one more independent check of
the law: the test suite compares :func:`closed_loop` with ``Model.closed_loop`` at random
states (to 1e-12 relative). State order as ``Model.state_names``. Because it is typed again
on purpose, its constants (:data:`N_RULES`, :data:`JOIN_DEGREE`, ``_SUM_GUARD``) and its
chain scaling are not imported from the package but pinned to it by a test
(``tests/test_bench.py::test_mirror_constants_and_chain_scaling_are_the_packages``).

:func:`parameters` turns settings into this module's own flat array (names in
:data:`NAMES`); :func:`closed_loop` is dX = f(t, X); :func:`rk4_rollout` is classical RK4
with a fixed step, what a user who wants speed writes (``cache=True``: numba compiles once
per machine, about 10 s, then loads the machine code).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..model.closed_loop import SLICES
from ..model.parameters import observer_gains

if TYPE_CHECKING:
    from ..settings import Settings

N_RULES = 5
JOIN_DEGREE = 17
_SUM_GUARD = 1e200

# The flat parameter array: (name, length), in order.
LAYOUT = [
    ("J1", 1),
    ("J2", 1),
    ("F1", 1),
    ("F2", 1),
    ("K", 1),
    ("N", 1),
    ("m", 1),
    ("g", 1),
    ("d", 1),
    ("Kt", 1),
    ("Kb", 1),
    ("R", 1),
    ("L", 1),
    ("sign", 1),  # the true arm
    ("dz", 4),  # true dead zone m_r, m_l, b_r, b_l
    ("dz_nominal", 4),  # the controller's dead zone
    ("T", 5),  # chain scaling from the nominal model
    ("k", 5),
    ("b_obs", 1),
    ("input_is_v", 1),
    ("nussbaum_direction", 1),
    ("c", 5),
    ("sigma", 3),
    ("omega_n", 1),
    ("varsigma", 1),
    ("gamma", 1),
    ("nominal_b", 1),
    ("v_max", 1),
    ("limit_compensation", 1),
    ("nussbaum_cap", 1),
    ("rate_scale", 1),
    ("evidence_z", 1),
    ("centres", 5),
    ("width", 1),
    ("tau", 1),
    ("amplitude", 1),
    ("frequency", 1),
    ("phase", 1),
    ("offset", 1),
    ("lam", 1),
    ("join_time", 1),
    ("join", JOIN_DEGREE + 1),  # c_j C(17, j): the join's Bernstein terms
    ("join_rate", JOIN_DEGREE),  # 17 (c_(j+1) - c_j) C(16, j): its derivative's
    ("transition", 6),  # a_0..a_5 of the exponential transition
    ("nominal", 13),  # the controller's model J1, J2, F1, F2, K, N, m, g, d, Kt, Kb, R, L (the identifier)
    ("identified", 1),
    ("id_scale", 1),
    ("id_evidence", 1),
]
_NOMINAL_KEYS = ("J1", "J2", "F1", "F2", "K", "N", "m", "g", "d", "Kt", "Kb", "R", "L")


def _offsets():
    out, i = {}, 0
    for name, n in LAYOUT:
        out[name] = i
        i += n
    return out, i


OFFSET, N_PARAMS = _offsets()
NAMES = [name if n == 1 else f"{name}[{j}]" for name, n in LAYOUT for j in range(n)]
# the offsets as a namedtuple: numba reads a global one as compile-time constants
_O: Any = namedtuple("Offsets", list(OFFSET))(**OFFSET)  # Any: its fields are made at run time
# where each block of the state starts (Model.state_names' order), likewise
_X: Any = namedtuple("States", list(SLICES))(**{name: s.start for name, s in SLICES.items()})


def _reference_coefficients(s) -> tuple[list[float], list[float], list[float]]:
    """The join's Bernstein coefficients c_j (times C(17, j)), those of its derivative in
    s = t / T (the degree-16 Bernstein form), and the exponential transition's a_j (the
    [design] transitions of the reference): y_r^(k)(0) = the believed arm's
    (initial.xhat: x1, x2, then at rest), k = 0..5."""
    ref = s.reference
    A, w, ph = ref.amplitude, ref.frequency, ref.phase
    base = [A * w**k * math.sin(ph + k * math.pi / 2) for k in range(6)]
    base[0] += ref.offset
    arm = [s.initial.xhat[0], s.initial.xhat[1], 0.0, 0.0, 0.0, 0.0]
    T = ref.join_time if ref.join_time > 0 else 1.0
    n = JOIN_DEGREE
    c: list[float] = []
    for k in range(6):
        # the k-th derivative at s = 0 of sum_j c_j B_j,n(s) is n!/(n-k)! sum_i (-1)^(k-i) C(k,i) c_i
        target = T**k * (arm[k] - base[k]) * math.factorial(n - k) / math.factorial(n)
        c.append(target - sum((-1) ** (k - i) * math.comb(k, i) * c[i] for i in range(k)))
    c += list(ref.join_coefficients) + [0.0] * 6
    rate = [n * (c[j + 1] - c[j]) * math.comb(n - 1, j) for j in range(n)]
    c = [cj * math.comb(n, j) for j, cj in enumerate(c)]
    lam = ref.transition_rate
    a: list[float] = []
    for k in range(6):
        # delta^(k)(0) = sum_j C(k, j) j! a_j (-lambda)^(k-j)
        known = sum(math.comb(k, j) * math.factorial(j) * a[j] * (-lam) ** (k - j) for j in range(k))
        a.append((arm[k] - base[k] - known) / math.factorial(k))
    return c, rate, a


def parameters(s: Settings) -> np.ndarray:
    """The flat parameter array of ``s``, in the order of :data:`NAMES`.

    Parameters
    ----------
    s : Settings
        The settings (the plant reads ``arm.*`` and ``dead_zone.*``, the controller the
        nominal model).

    Returns
    -------
    numpy.ndarray
        The array :func:`closed_loop` reads.
    """
    nom = s.nominal_value
    unit = s.observer.scaling == "unit_chain"
    t3 = nom("K") / (nom("J1") * nom("N")) if unit else 1.0
    t5 = nom("K") * nom("Kt") / (nom("J1") * nom("N") * nom("J2")) if unit else 1.0
    a, dz, c = s.arm, s.dead_zone, s.controller
    join, join_rate, transition = _reference_coefficients(s)
    values = {
        "J1": a.J1,
        "J2": a.J2,
        "F1": a.F1,
        "F2": a.F2,
        "K": a.K,
        "N": a.N,
        "m": a.m,
        "g": a.g,
        "d": a.d,
        "Kt": a.Kt,
        "Kb": a.Kb,
        "R": a.R,
        "L": a.L,
        "sign": a.input_gain_sign,
        "dz": [dz.m_r, dz.m_l, dz.b_r, dz.b_l],
        "dz_nominal": [nom("m_r"), nom("m_l"), nom("b_r"), nom("b_l")],
        "T": [1.0, 1.0, t3, t3, t5],
        "k": list(observer_gains(s)),
        "b_obs": s.observer.input_gain,
        "input_is_v": float(s.observer.input == "v"),
        "nussbaum_direction": float(s.observer.input_direction == "nussbaum"),
        "c": list(c.c),
        "sigma": list(c.sigma),
        "omega_n": c.omega_n,
        "varsigma": c.varsigma,
        "gamma": c.nussbaum_gain,
        "nominal_b": c.nominal_b,
        "v_max": c.v_max,
        "limit_compensation": float(c.limit_compensation),
        "nussbaum_cap": c.nussbaum_cap,
        "rate_scale": c.nussbaum_rate_scale,
        "evidence_z": float(c.nussbaum_evidence == "z5"),
        "centres": list(s.fuzzy.centres),
        "width": s.fuzzy.width,
        "tau": s.filter.tau,
        "amplitude": s.reference.amplitude,
        "frequency": s.reference.frequency,
        "phase": s.reference.phase,
        "offset": s.reference.offset,
        "lam": s.reference.transition_rate,
        "join_time": s.reference.join_time,
        "join": join,
        "join_rate": join_rate,
        "transition": transition,
    }
    values |= {
        "nominal": [nom(k) for k in _NOMINAL_KEYS],
        "identified": float(c.direction == "identified"),
        "id_scale": c.identification_scale,
        "id_evidence": c.identification_evidence,
    }
    q = np.empty(N_PARAMS)
    for name, n in LAYOUT:
        q[OFFSET[name] : OFFSET[name] + n] = values[name]
    return q


@njit(cache=True)
def _bernstein(q, start, n, s):
    """sum_j q[start + j] s^j (1 - s)^(n - j), j = 0..n, for 0 <= s < 1 (powers by products)."""
    u = 1.0 - s
    uj = 1.0
    for _ in range(n):
        uj *= u
    sj, total = 1.0, 0.0
    for j in range(n + 1):
        total += q[start + j] * sj * uj
        sj *= s
        uj /= u
    return total


@njit(cache=True)
def _reference(t, q):
    """y_r(t) and y_r'(t): the sine, plus the exponential transition or the polynomial join."""
    A, w, ph = q[_O.amplitude], q[_O.frequency], q[_O.phase]
    arg = w * t + ph
    y = A * math.sin(arg) + q[_O.offset]
    yd = A * w * math.cos(arg)
    lam = q[_O.lam]
    if lam > 0:
        poly, dpoly = 0.0, 0.0
        for j in range(6):
            aj = q[_O.transition + j]
            poly += aj * t**j
            if j > 0:
                dpoly += j * aj * t ** (j - 1)
        decay = math.exp(-lam * t)
        y += poly * decay
        yd += (dpoly - lam * poly) * decay
    Tj = q[_O.join_time]
    if Tj > 0 and t < Tj:
        y += _bernstein(q, _O.join, JOIN_DEGREE, t / Tj)
        yd += _bernstein(q, _O.join_rate, JOIN_DEGREE - 1, t / Tj) / Tj
    return y, yd


@njit(cache=True)
def _softmax_basis(total, q, n_inputs):
    """(phi_1..phi_5): the shared-centre Gaussian rules as the softmax of
    t_l = (c_l sum_j z_j - n c_l^2 / 2) / width^2 (the common -sum z_j^2 / 2 w^2 cancels)."""
    total = min(max(total, -_SUM_GUARD), _SUM_GUARD)
    w2 = q[_O.width] ** 2
    c = _O.centres
    t0 = (q[c] * total - n_inputs * q[c] ** 2 / 2) / w2
    t1 = (q[c + 1] * total - n_inputs * q[c + 1] ** 2 / 2) / w2
    t2 = (q[c + 2] * total - n_inputs * q[c + 2] ** 2 / 2) / w2
    t3 = (q[c + 3] * total - n_inputs * q[c + 3] ** 2 / 2) / w2
    t4 = (q[c + 4] * total - n_inputs * q[c + 4] ** 2 / 2) / w2
    top = max(max(max(max(t0, t1), t2), t3), t4)
    e0, e1, e2, e3, e4 = (
        math.exp(t0 - top),
        math.exp(t1 - top),
        math.exp(t2 - top),
        math.exp(t3 - top),
        math.exp(t4 - top),
    )
    ssum = e0 + e1 + e2 + e3 + e4
    return e0 / ssum, e1 / ssum, e2 / ssum, e3 / ssum, e4 / ssum


@njit(cache=True)
def _dead_zone(v, m_r, m_l, b_r, b_l):
    if v > b_r:
        return m_r * (v - b_r)
    if v < b_l:
        return m_l * (v - b_l)
    return 0.0


@njit(cache=True)
def _arm(X, i, u, q, o, dX):
    """Eq. (1)-(2) for the arm whose J1, J2, F1, F2, K, N, m, g, d, Kt, Kb, R, L stand at
    q[o:o+13] (the true arm at _O.J1, the controller's model at _O.nominal), with input u,
    at X[i:i+5] into dX[i:i+5]."""
    J1, J2, F1, F2, K, N = q[o], q[o + 1], q[o + 2], q[o + 3], q[o + 4], q[o + 5]
    mgd, Kt, Kb, R, L = q[o + 6] * q[o + 7] * q[o + 8], q[o + 9], q[o + 10], q[o + 11], q[o + 12]
    spring = K * (X[i] - X[i + 2] / N)
    dX[i] = X[i + 1]
    dX[i + 1] = (-mgd * math.cos(X[i]) - F1 * X[i + 1] - spring) / J1
    dX[i + 2] = X[i + 3]
    dX[i + 3] = (spring / N - F2 * X[i + 3] + Kt * X[i + 4]) / J2
    dX[i + 4] = (-R * X[i + 4] - Kb * X[i + 3] + u) / L


@njit(cache=True)
def closed_loop(t: float, X: np.ndarray, q: np.ndarray, dX: np.ndarray) -> None:
    """dX = f(t, X) of the closed loop into ``dX`` (N_STATES entries), for the parameters q.

    Written with scalars, no temporary arrays: an allocation costs about as much as a
    tenth of the arithmetic here.

    Parameters
    ----------
    t : float
        Time [s].
    X : numpy.ndarray
        The state (Model.state_names' order).
    q : numpy.ndarray
        :func:`parameters`.
    dX : numpy.ndarray
        Written with the state's derivative.
    """
    y, xh0, xh1, xh2, xh3, xh4 = X[_X.x], X[_X.xh], X[_X.xh + 1], X[_X.xh + 2], X[_X.xh + 3], X[_X.xh + 4]
    zeta, xh3f, xh5f, uf = X[_X.zeta], X[_X.filtered], X[_X.filtered + 1], X[_X.filtered + 2]
    yr, yrd = _reference(t, q)
    phi2 = _softmax_basis(y + xh1 + xh3f, q, 3)
    phi4 = _softmax_basis(y + xh1 + xh2 + xh3 + xh5f, q, 5)
    phi5 = _softmax_basis(y + xh1 + xh2 + xh3 + xh4 + uf, q, 6)
    F2 = F4 = F5 = 0.0
    for j in range(N_RULES):
        F2 += X[_X.theta2 + j] * phi2[j]
        F4 += X[_X.theta4 + j] * phi4[j]
        F5 += X[_X.theta5 + j] * phi5[j]
    wn = q[_O.omega_n]
    c0, c1, c2, c3, c4 = q[_O.c], q[_O.c + 1], q[_O.c + 2], q[_O.c + 3], q[_O.c + 4]
    ab0, ab1, ab2, ab3 = X[_X.kappa], X[_X.kappa + 2], X[_X.kappa + 4], X[_X.kappa + 6]
    abd0, abd1, abd2, abd3 = wn * X[_X.kappa + 1], wn * X[_X.kappa + 3], wn * X[_X.kappa + 5], wn * X[_X.kappa + 7]
    w0, w1, w2, w3, w4 = X[_X.w], X[_X.w + 1], X[_X.w + 2], X[_X.w + 3], X[_X.w + 4]
    z0, z1, z2, z3, z4 = y - yr, xh1 - ab0, xh2 - ab1, xh3 - ab2, xh4 - ab3
    r0, r1, r2, r3, r4 = z0 - w0, z1 - w1, z2 - w2, z3 - w3, z4 - w4
    # virtual laws, eq. (32), (35), (38), (41)
    al0 = -c0 * z0 + yrd - r0 / 2
    al1 = -c1 * z1 - F2 + abd0 - r0 - r1
    al2 = -c2 * z2 + abd1 - r1 - r2 / 2
    al3 = -c3 * z3 - F4 + abd2 - r2 - r3
    # the start-up sign identifier: evidence gap, direction, confidence (in evidence times)
    identified = q[_O.identified] > 0.5
    gap = (X[_X.evidence + 1] - X[_X.evidence]) / q[_O.id_evidence]
    # the Nussbaum control, eq. (49)-(50) with v = -N(zeta) a / nominal_b; N's lobes capped
    if identified:
        nz = min(max(1.0 + 2.0 * gap, -1.0), 1.0)
    else:
        nz = math.exp(min(zeta**2, math.log(q[_O.nussbaum_cap]))) * math.cos(math.pi * zeta / 2)
    a = c4 * z4 + F5 - abd3 + r3 + 1.5 * r4
    v_cmd = -nz * a / q[_O.nominal_b]
    vmax = q[_O.v_max]
    v = min(max(v_cmd, -vmax), vmax)
    dz, dzn = _O.dz, _O.dz_nominal
    u = _dead_zone(v, q[dz], q[dz + 1], q[dz + 2], q[dz + 3])
    direction = nz / max(abs(nz), 1.0) if q[_O.nussbaum_direction] > 0.5 else 1.0
    if q[_O.input_is_v] > 0.5:
        u_obs, u_obs_cmd = direction * v, direction * v_cmd
    else:
        u_obs = direction * _dead_zone(v, q[dzn], q[dzn + 1], q[dzn + 2], q[dzn + 3])
        u_obs_cmd = direction * _dead_zone(v_cmd, q[dzn], q[dzn + 1], q[dzn + 2], q[dzn + 3])
    # the arm, eq. (1)-(2)
    _arm(X, _X.x, q[_O.sign] * u, q, _O.J1, dX)
    # the observer, eq. (21)
    b_obs = q[_O.b_obs]
    e1 = y - xh0
    dX[_X.xh] = xh1 + q[_O.k] * e1
    dX[_X.xh + 1] = F2 + xh2 + q[_O.k + 1] * e1
    dX[_X.xh + 2] = xh3 + q[_O.k + 2] * e1
    dX[_X.xh + 3] = F4 + xh4 + q[_O.k + 3] * e1
    dX[_X.xh + 4] = F5 + b_obs * u_obs + q[_O.k + 4] * e1
    # adaptation with sigma-modification, eq. (36), (42), (52)
    s2, s4, s5 = q[_O.sigma], q[_O.sigma + 1], q[_O.sigma + 2]
    for j in range(N_RULES):
        dX[_X.theta2 + j] = r1 * phi2[j] - s2 * X[_X.theta2 + j]
        dX[_X.theta4 + j] = r3 * phi4[j] - s4 * X[_X.theta4 + j]
        dX[_X.theta5 + j] = r4 * phi5[j] - s5 * X[_X.theta5 + j]
    # command filters, eq. (26)-(27)
    damping = q[_O.varsigma]
    dX[_X.kappa] = wn * X[_X.kappa + 1]
    dX[_X.kappa + 1] = -2 * damping * wn * X[_X.kappa + 1] - wn * (ab0 - al0)
    dX[_X.kappa + 2] = wn * X[_X.kappa + 3]
    dX[_X.kappa + 3] = -2 * damping * wn * X[_X.kappa + 3] - wn * (ab1 - al1)
    dX[_X.kappa + 4] = wn * X[_X.kappa + 5]
    dX[_X.kappa + 5] = -2 * damping * wn * X[_X.kappa + 5] - wn * (ab2 - al2)
    dX[_X.kappa + 6] = wn * X[_X.kappa + 7]
    dX[_X.kappa + 7] = -2 * damping * wn * X[_X.kappa + 7] - wn * (ab3 - al3)
    # compensation signals, with the voltage limit's cut-off in w5
    dX[_X.w] = -c0 * w0 + w1 + (ab0 - al0)
    dX[_X.w + 1] = -c1 * w1 + w2 + (ab1 - al1)
    dX[_X.w + 2] = -c2 * w2 + w3 + (ab2 - al2)
    dX[_X.w + 3] = -c3 * w3 + w4 + (ab3 - al3)
    # the limit's cut as the observer sees it, in the direction its input term uses
    dX[_X.w + 4] = -c4 * w4 + (b_obs * (u_obs - u_obs_cmd) if q[_O.limit_compensation] > 0.5 else 0.0)
    evidence = (z4 if q[_O.evidence_z] > 0.5 else r4) * a
    dX[_X.zeta] = 0.0 if identified else q[_O.gamma] * evidence / (1 + abs(evidence) / q[_O.rate_scale])
    tau = q[_O.tau]
    dX[_X.filtered] = (xh2 - xh3f) / tau
    dX[_X.filtered + 1] = (xh4 - xh5f) / tau
    dX[_X.filtered + 2] = (b_obs * u_obs - uf) / tau
    # the identifier's two predictors (input as designed and reversed) and their evidence
    if identified:
        u_pred = _dead_zone(v, q[dzn], q[dzn + 1], q[dzn + 2], q[dzn + 3])
        _arm(X, _X.x_plus, u_pred, q, _O.nominal, dX)
        _arm(X, _X.x_minus, -u_pred, q, _O.nominal, dX)
        held = 1.0 if abs(gap) < 3.0 else 0.0
        for i in range(_X.x_plus, _X.evidence):  # the predictors stop with the evidence (the latch)
            dX[i] *= held
        sc = q[_O.id_scale]
        ep = ((y - X[_X.x_plus]) / sc) ** 2
        em = ((y - X[_X.x_minus]) / sc) ** 2
        apart = ((X[_X.x_plus] - X[_X.x_minus]) / (2 * sc)) ** 2
        weight = held * apart / (1 + apart)
        dX[_X.evidence] = weight * ep / (1 + ep)
        dX[_X.evidence + 1] = weight * em / (1 + em)
    else:
        for i in range(_X.x_plus, _X.evidence + 2):
            dX[i] = 0.0


@njit(cache=True)
def rk4_rollout(X0: np.ndarray, q: np.ndarray, dt: float, n_steps: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Classical RK4 with step dt from X0 at t = 0.

    Parameters
    ----------
    X0 : numpy.ndarray
        The initial state.
    q : numpy.ndarray
        :func:`parameters`.
    dt : float
        The step [s].
    n_steps : int
        Steps in all.
    stride : int
        y is kept every ``stride`` steps.

    Returns
    -------
    y : numpy.ndarray
        y at every stride-th step, including t = 0.
    X : numpy.ndarray
        The final state.
    """
    n = X0.shape[0]
    X = X0.copy()
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ys = np.empty(n_steps // stride + 1)
    ys[0] = X[_X.x]
    for step in range(n_steps):
        t = step * dt
        closed_loop(t, X, q, k1)
        for i in range(n):
            tmp[i] = X[i] + dt / 2 * k1[i]
        closed_loop(t + dt / 2, tmp, q, k2)
        for i in range(n):
            tmp[i] = X[i] + dt / 2 * k2[i]
        closed_loop(t + dt / 2, tmp, q, k3)
        for i in range(n):
            tmp[i] = X[i] + dt * k3[i]
        closed_loop(t + dt, tmp, q, k4)
        for i in range(n):
            X[i] = X[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
        if (step + 1) % stride == 0:
            ys[(step + 1) // stride] = X[_X.x]
    return ys, X


@njit(cache=True)
def time_closed_loop(t: float, X_traj: np.ndarray, q: np.ndarray, n_calls: int) -> float:
    """Call :func:`closed_loop` ``n_calls`` times at t on the rows of X_traj in turn (the bench times it).

    Parameters
    ----------
    t : float
        Time [s].
    X_traj : numpy.ndarray
        States, one per row.
    q : numpy.ndarray
        :func:`parameters`.
    n_calls : int
        Calls in all.

    Returns
    -------
    float
        The sum of the first derivative over the calls (so that no call is optimised away).
    """
    dX = np.empty(X_traj.shape[1])
    total = 0.0
    for i in range(n_calls):
        closed_loop(t, X_traj[i % X_traj.shape[0]], q, dX)
        total += dX[0]
    return total
