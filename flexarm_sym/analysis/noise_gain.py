"""How much the loop amplifies sensor noise: y-noise to v, linearised along the trajectory.

At points (t_k, X_k) of a run, the closed loop is linearised by CasADi's automatic
differentiation with the measurement offset as its input: A = df/dX, B = df/db, C = dv/dX,
D = dv/db, where b is ``sensor.y_bias`` (white noise on y enters exactly where the offset
does). The transfer G(s) = C (s I - A)^-1 B + D from y-noise [rad] to the applied voltage
v [V] is then a ``control.StateSpace`` (python-control), and its magnitude over a
frequency grid up to the controller's Nyquist frequency (pi / sample_period, or 1e4 rad/s
for the continuous controller) gives the peak gain and the gain at the reference's
frequency. The linearisation is of the continuous-time law (the sampled controller is its
RK4 discretisation), at the voltage the loop applies there (a clipped v has gain 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import control
import numpy as np

from ..model.closed_loop import N_STATES, SIGNAL_NAMES, build_functions
from ..model.model import Model
from ..model.plant import n_parameters


@cache
def _jacobians(law: str) -> ca.Function:
    """``(t, X, p) -> (A, B, C, D)`` with the input the entry ``sensor.y_bias`` of p."""
    from ..model.parameters import parameter_names

    f = build_functions(False, law)
    t, X, p = ca.SX.sym("t"), ca.SX.sym("X", N_STATES), ca.SX.sym("p", n_parameters())
    dX = f["closed_loop"](t, X, p)
    v = f["signals"](t, X, p)[SIGNAL_NAMES.index("v")]
    b = p[parameter_names().index("sensor.y_bias")]
    return ca.Function(
        "noise_jacobians",
        [t, X, p],
        [ca.jacobian(dX, X), ca.jacobian(dX, b), ca.jacobian(v, X), ca.jacobian(v, b)],
        ["t", "X", "p"],
        ["A", "B", "C", "D"],
    )


@dataclass(frozen=True)
class NoiseGain:
    """The y-noise to v gain of the linearised loop at a few points of a run."""

    times: list[float]  # where the loop was linearised [s]
    peak_gain: list[float]  # max over the frequency grid of |G(j w)| at each time [V/rad]
    peak_frequency: list[float]  # where that peak is [rad/s]
    gain_at_reference: list[float]  # |G(j w_r)| at reference.frequency [V/rad]
    frequencies: tuple[float, float]  # the grid's ends [rad/s]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the fields and the largest peak.

        Returns
        -------
        dict
            The fields plus ``max_peak_gain``.
        """
        return {
            "times": self.times,
            "peak_gain_V_per_rad": self.peak_gain,
            "peak_frequency_rad_s": self.peak_frequency,
            "gain_at_reference_V_per_rad": self.gain_at_reference,
            "frequency_grid_rad_s": list(self.frequencies),
            "max_peak_gain_V_per_rad": max(self.peak_gain) if self.peak_gain else None,
        }


def loop_system(model: Model, t: float, X: np.ndarray) -> control.StateSpace:
    """The loop linearised at (t, X): input the y-noise [rad], output v [V].

    Parameters
    ----------
    model : Model
        The model (its p).
    t : float
        Time [s].
    X : numpy.ndarray
        The closed-loop state there.

    Returns
    -------
    control.StateSpace
        G(s) = C (s I - A)^-1 B + D.
    """
    A, B, C, D = (np.asarray(m) for m in _jacobians(model.settings.controller.law)(t, X, model.p))
    return control.ss(A, B, C, D)


def noise_gain(model: Model, t: np.ndarray, X: np.ndarray, points: int = 4, after: float = 5.0) -> NoiseGain:
    """The noise gain at ``points`` times spread over [after, t_end] of a run (t, X).

    Parameters
    ----------
    model : Model
        The run's model.
    t : numpy.ndarray
        The run's times [s].
    X : numpy.ndarray
        Its states, shape (len(t), 54).
    points : int
        Linearisation points.
    after : float
        The window's start [s] (the steady state).

    Returns
    -------
    NoiseGain
        Peaks and gains at the reference frequency, per point.
    """
    s = model.settings
    ts = s.controller.sample_period
    w_hi = np.pi / ts if ts > 0 else 1e4
    w = np.logspace(-2, np.log10(w_hi), 400)
    w_ref = s.reference.frequency
    chosen = np.linspace(after, t[-1], points) if t[-1] > after else np.array([t[-1]])
    times, peaks, where, at_ref = [], [], [], []
    for tk in chosen:
        k = int(np.argmin(np.abs(t - tk)))
        sys_k = loop_system(model, float(t[k]), X[k])
        mag = np.abs(np.asarray(sys_k(1j * w)).ravel())
        i = int(np.argmax(mag))
        times.append(float(t[k]))
        peaks.append(float(mag[i]))
        where.append(float(w[i]))
        at_ref.append(float(np.abs(np.asarray(sys_k(1j * w_ref)).ravel()[0])) if w_ref > 0 else float(mag[0]))
    return NoiseGain(times, peaks, where, at_ref, (float(w[0]), float(w[-1])))
