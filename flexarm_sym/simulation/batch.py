"""Many runs at once: fixed-step RK4 rollouts of the closed loop over a batch of settings.

For Monte Carlo studies and parameter sweeps: one compiled Function runs a whole horizon
for one parameter vector p and initial state X0 (RK4 steps folded per output sample,
accumulated over the samples: loops in C, :mod:`flexarm_sym.simulation.compiled`), and
``casadi.Function.map(n, "thread", threads)`` runs it over the batch on that many threads
at once (CasADi's threads, outside Python's lock). The VM evaluates it when no compiler
is found.

A rollout is explicit RK4 without the limits of :func:`flexarm_sym.simulate`: a sample
whose loop diverges shows as non-finite values (``BatchResult.finite``), and the step
``dt`` must be one at which RK4 follows the loop (``flexarm validate-c`` tabulates the
error against dt for the designed preset: 4.8e-8 rad at 5e-4 s).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..model.closed_loop import N_STATES, build_functions
from ..model.fastcall import Buffered
from ..model.parameters import parameter_names, parameter_vector
from ..model.rk4 import rk4
from ..settings import Settings
from .compiled import compile_functions


@dataclass
class BatchResult:
    """``y[i]``: the link angle of sample i on ``t``; ``X_final[i]``: its state at t[-1]."""

    t: np.ndarray  # (n_out + 1,)
    y: np.ndarray  # (n_samples, n_out + 1)
    X_final: np.ndarray  # (n_samples, 54)
    finite: np.ndarray  # (n_samples,) bool: the whole rollout stayed finite
    threads: int
    compiled: bool


CHUNK = 100  # output samples per call of the compiled Function (its size does not grow with the horizon)


@lru_cache(maxsize=8)
def rollout_function(steps_per_output: int, n_outputs: int = CHUNK, rhs: str = "compiled") -> tuple[ca.Function, bool]:
    """``run(tX0[43], p, dt) -> (y[1 x n_outputs], tX_final[43])``: RK4 rollouts in one Function.

    From time and state tX0, n_outputs samples of steps_per_output RK4 steps of dt each;
    y after each sample.

    Parameters
    ----------
    steps_per_output : int
        RK4 steps per output sample.
    n_outputs : int
        Output samples per call.
    rhs : {"compiled", "vm"}
        Compiled C (cached) or CasADi's VM.

    Returns
    -------
    run : casadi.Function
        The rollout.
    compiled : bool
        Whether it is compiled (False without a compiler).
    """
    f = build_functions(False)["closed_loop"]
    n_p = len(parameter_names())
    tX, p, dt = ca.SX.sym("tX", 1 + N_STATES), ca.SX.sym("p", n_p), ca.SX.sym("dt")
    x_next = rk4(lambda tt, xx: f(tt, xx, p), tX[0], tX[1:], dt)
    step = ca.Function("flexarm_batch_step", [tX, p, dt], [ca.vertcat(tX[0] + dt, x_next)])
    m_tX, m_p, m_dt = ca.MX.sym("tX", 1 + N_STATES), ca.MX.sym("p", n_p), ca.MX.sym("dt")
    sample = step.fold(steps_per_output)
    after = sample(m_tX, ca.repmat(m_p, 1, steps_per_output), ca.repmat(m_dt, 1, steps_per_output))
    interval = ca.Function("flexarm_batch_interval", [m_tX, m_p, m_dt], [after, after[1]])
    many = interval.mapaccum("flexarm_batch_samples", n_outputs, 1)
    traj, ys = many(m_tX, ca.repmat(m_p, 1, n_outputs), ca.repmat(m_dt, 1, n_outputs))
    name = f"flexarm_batch_{steps_per_output}x{n_outputs}"
    run = ca.Function(name, [m_tX, m_p, m_dt], [ys, traj[:, -1]], ["tX0", "p", "dt"], ["y", "tX_final"])
    if rhs == "compiled":
        lib = compile_functions(name, [run])
        if lib is not None:
            return lib[0], True
    return run, False


def batch_rollout(
    P: np.ndarray,
    X0: np.ndarray,
    t_final: float,
    dt: float,
    dt_out: float,
    threads: int | None = None,
    rhs: str = "compiled",
) -> BatchResult:
    """RK4 rollouts of n samples at once, on CasADi threads.

    Parameters
    ----------
    P : numpy.ndarray
        Shape (n, n_p): one parameter vector per sample (:func:`flexarm_sym.parameter_vector`).
    X0 : numpy.ndarray
        Shape (n, 54): initial states (``Model.initial_state``, or :func:`batch_inputs`).
    t_final : float
        Horizon [s], a multiple of dt_out.
    dt : float
        RK4 step [s].
    dt_out : float
        Output step [s], a multiple of dt.
    threads : int, optional
        Threads evaluating the batch (default: the machine's cores).
    rhs : {"compiled", "vm"}
        Compiled C (cached) or CasADi's VM.

    Returns
    -------
    BatchResult
        y of every sample on the output grid and the final states.

    Raises
    ------
    ValueError
        If X0 does not match P, or the steps do not divide the horizon.
    """
    P, X0 = np.atleast_2d(np.asarray(P, float)), np.atleast_2d(np.asarray(X0, float))
    n = len(P)
    if X0.shape != (n, N_STATES):
        raise ValueError(f"X0 has shape {X0.shape}: must be ({n}, {N_STATES}), one state per sample of P")
    k, n_out = round(dt_out / dt), round(t_final / dt_out)
    if not (
        k >= 1
        and math.isclose(k * dt, dt_out, rel_tol=1e-9)
        and n_out >= 1
        and math.isclose(n_out * dt_out, t_final, rel_tol=1e-9)
    ):
        raise ValueError(
            f"dt_out = {dt_out:g} s must be a multiple of dt = {dt:g} s, and t_final = {t_final:g} s "
            "a multiple of dt_out"
        )
    threads = max(1, min(threads or os.cpu_count() or 1, n))
    tX = np.c_[np.zeros(n), X0]
    ys, done, is_compiled = [X0[:, :1]], 0, True
    while done < n_out:
        m = min(CHUNK, n_out - done)
        run, is_compiled = rollout_function(k, m, rhs)
        y, tX = _batch_map(run, n, threads)(tX, P, np.full(n, dt))
        ys.append(y.reshape(n, m))
        tX = tX.reshape(n, 1 + N_STATES)
        done += m
    y = np.concatenate(ys, axis=1)
    X_final = tX[:, 1:]
    return BatchResult(
        t=dt_out * np.arange(n_out + 1),
        y=y,
        X_final=X_final,
        finite=np.isfinite(y).all(axis=1) & np.isfinite(X_final).all(axis=1),
        threads=threads,
        compiled=is_compiled,
    )


@lru_cache(maxsize=16)
def _batch_map(run: ca.Function, n: int, threads: int) -> Buffered:
    return Buffered(run.map(n, "thread", threads) if threads > 1 else run.map(n))


def batch_inputs(settings_list: Sequence[Settings]) -> tuple[np.ndarray, np.ndarray]:
    """(P, X0) of a list of Settings: their parameter vectors and initial states (Lemma 2).

    Parameters
    ----------
    settings_list : sequence of Settings
        One setting per sample.

    Returns
    -------
    P : numpy.ndarray
        Shape (n, n_p).
    X0 : numpy.ndarray
        Shape (n, 54).
    """
    P = np.array([parameter_vector(s) for s in settings_list])
    init = build_functions(False)["initial_state"]
    X0 = np.asarray(init.map(len(P))(P.T)).T
    return P, X0
