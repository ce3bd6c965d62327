"""Rigorous integrals of |c^T e^{A tau} b|: the exponential kernels of linear systems.

Two instruments rest on them: the dual lower bound on the start voltage (planning.py),
where lambda^T e^{A(T-s)} B is the adjoint kernel of the plant's linear part, and the
peak-to-peak bound on the tracking error (analysis/stability/tighter.py), where e1^T e^{A tau} b is the
impulse response of the compensated-error system. Each integral is bounded from above
with a Taylor remainder on every interval, so no discretisation error enters a bound;
what is left is floating-point rounding in expm and the sums (~1e-13 relative).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg


def midpoint_exponentials(A: np.ndarray, T: float, n: int) -> np.ndarray:
    """e^{A tau_j} at the n interval midpoints tau_j = (j + 1/2) T / n of [0, T].

    Parameters
    ----------
    A : numpy.ndarray
        Shape (m, m).
    T : float
        The interval's end.
    n : int
        Number of intervals.

    Returns
    -------
    numpy.ndarray
        Shape (n, m, m).
    """
    h = T / n
    step = scipy.linalg.expm(A * h)
    out = np.empty((n, *A.shape))
    out[0] = scipy.linalg.expm(A * h / 2)
    for j in range(1, n):
        out[j] = step @ out[j - 1]
    return out


def abs_integral_upper(c: np.ndarray, Phi: np.ndarray, A: np.ndarray, b: np.ndarray, T: float) -> tuple[float, float]:
    """An upper bound of int_0^T |c^T e^{A tau} b| d tau, and its midpoint-rule part.

    ``Phi`` is :func:`midpoint_exponentials` (A, T, n). On the interval of width h = T/n
    around a midpoint tau_j, f(tau) = c^T e^{A tau} b is a_j + b_j delta + r(delta) with
    a_j = f(tau_j), b_j = f'(tau_j) = c^T A e^{A tau_j} b and |r| <= M_j delta^2 / 2, where
    M_j >= sup |f''| because f''(tau_j + delta) = c^T A^2 e^{A tau_j} e^{A delta} b and
    ||e^{A delta}|| <= e^{||A|| h/2}. So the integral is at most
    sum_j [int_{-h/2}^{h/2} |a_j + b_j delta| d delta + M_j h^3 / 24], the first integral in
    closed form (h |a| if the line has no root in the interval, else |b| (h^2/4 + (a/b)^2)).

    Parameters
    ----------
    c : numpy.ndarray
        Output vector, shape (m,).
    Phi : numpy.ndarray
        :func:`midpoint_exponentials` of (A, T, n), shape (n, m, m).
    A : numpy.ndarray
        Shape (m, m).
    b : numpy.ndarray
        Input vector, shape (m,).
    T : float
        The interval's end.

    Returns
    -------
    upper : float
        The rigorous upper bound.
    midpoint : float
        The plain midpoint rule h sum_j |a_j| (an estimate, not a bound).
    """
    n = Phi.shape[0]
    h = T / n
    Phib = Phi @ b
    a = Phib @ c
    slope = (Phib @ A.T) @ c  # c^T A e^{A tau_j} b
    M = (
        np.linalg.norm(np.einsum("l,jlk->jk", c @ A @ A, Phi), axis=1)
        * np.exp(np.linalg.norm(A, 2) * h / 2)
        * np.linalg.norm(b)
    )
    root_inside = np.abs(a) < np.abs(slope) * h / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        line = np.where(root_inside, np.abs(slope) * (h * h / 4 + (a / slope) ** 2), h * np.abs(a))
    return float(line.sum() + M.sum() * h**3 / 24), h * float(np.abs(a).sum())


def l1_norm_upper(c: np.ndarray, A: np.ndarray, B: np.ndarray, horizon: float, intervals: int) -> np.ndarray:
    """Upper bounds of int_0^inf |c^T e^{A tau} b_j| d tau for each column b_j of B (A Hurwitz).

    A is first balanced, A = S A_b S^-1 with S diagonal (powers of 2, so exactly), which
    leaves c^T e^{A tau} b = (S c)^T e^{A_b tau} (S^-1 b) unchanged and keeps ||A_b|| h small
    for a high-gain observer's companion matrix (poles at -20: ||A|| = 3.3e6, ||A_b|| = 138).
    [0, horizon] by :func:`abs_integral_upper` on ``intervals`` intervals (more if needed
    for ||A_b|| h <= 1/2); the tail by a Lyapunov function: with A_b^T P + P A_b = -I,
    |e^{A_b tau} x|_P decays at least like e^{-rho tau}, rho = 1 / (2 lambda_max(P)), and
    |c^T x| <= sqrt(c^T P^-1 c) |x|_P, so the tail is at most
    sqrt(c^T P^-1 c) |e^{A_b horizon} b_j|_P / rho.

    Parameters
    ----------
    c : numpy.ndarray
        Output vector, shape (m,).
    A : numpy.ndarray
        A Hurwitz matrix, shape (m, m).
    B : numpy.ndarray
        Input columns, shape (m, k).
    horizon : float
        Where the integrals' tail begins.
    intervals : int
        Intervals on [0, horizon] (at least).

    Returns
    -------
    numpy.ndarray
        Shape (k,): the bound for each column of B.

    Raises
    ------
    ValueError
        If A is not Hurwitz (the integrals diverge).
    """
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise ValueError("l1_norm_upper: A is not Hurwitz")
    A, S = scipy.linalg.matrix_balance(np.asarray(A, float), permute=False)
    S = np.diag(S)
    c = S * np.asarray(c, float)
    B = np.asarray(B, float) / S[:, None]
    intervals = max(intervals, int(np.ceil(2 * horizon * np.linalg.norm(A, 2))))
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
    P = 0.5 * (P + P.T)
    rho = 1.0 / (2.0 * float(np.linalg.eigvalsh(P).max()))
    c_dual = float(np.sqrt(c @ np.linalg.solve(P, c)))
    Phi = midpoint_exponentials(A, horizon, intervals)
    end = scipy.linalg.expm(A * horizon)
    out = []
    for b in B.T:
        head, _ = abs_integral_upper(c, Phi, A, b, horizon)
        xe = end @ b
        out.append(head + c_dual * float(np.sqrt(xe @ P @ xe)) / rho)
    return np.array(out)
