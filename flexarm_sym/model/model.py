"""``build_model(settings)``: the symbolic closed loop with the numbers of one setting."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import SettingsError
from ..settings import Settings, validate
from .closed_loop import N_STATES, SIGNAL_NAMES, SLICES, build_functions, state_names
from .fastcall import SampleMap
from .parameters import parameter_names, parameter_vector

# Lemma 2's start is a fixed point reached by a few passes; a start further from it than
# this (relative) is not the start the setting asks for. Measured: 0 for 'none' and 'rate'
# (one pass settles them), 8.6e-7 for 'rate_acceleration' on the designed preset
# (omega_n = 60), 2.5e-4 at omega_n = 10, 4.8 at omega_n = 2 (ab' and alpha' 140 apart).
INITIAL_RESIDUAL_TOL = 1e-3


@dataclass(frozen=True)
class Model:
    """The closed-loop Functions (shared by every setting) and this setting's p and X(0).

    Made by :func:`build_model`; frozen. The Functions take ``(t, X, p)`` in that order and
    hold no number of a setting: ``p`` (names ``p_names``) carries them all.
    """

    settings: Settings
    closed_loop: ca.Function  # (t[1], X[54], p[n_p]) -> dX[54]
    signals: ca.Function  # (t, X, p) -> named signals (SIGNAL_NAMES)
    alpha_dot: ca.Function  # (t, X, p) -> (alpha[4], alpha_dot[4], alpha_ddot[4])
    initial_state_function: ca.Function  # (p) -> X0[54]
    monitor: ca.Function  # (t, X, p) -> v_cmd, for the divergence limits
    p: np.ndarray
    p_names: list[str]
    state_names: list[str]
    initial_state: np.ndarray
    slices: dict[str, slice]
    signal_names: list[str]
    true_model: bool = False

    @property
    def n_states(self) -> int:
        """The number of closed-loop states (54)."""
        return N_STATES

    def evaluate_signals(
        self, t: np.ndarray, X: np.ndarray, signals: ca.Function | None = None, p_rows: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Signals along a trajectory: arrays of shape (n,) or (n, k).

        Parameters
        ----------
        t : numpy.ndarray
            Times, shape (n,).
        X : numpy.ndarray
            States, shape (n, n_states).
        signals : casadi.Function, optional
            Evaluates the signals instead of :attr:`signals` (the same Function compiled, for
            one); it must have the same inputs and outputs.
        p_rows : numpy.ndarray, optional
            Shape (n, n_p): each sample its own p (the measurement's noise), instead of
            :attr:`p` for all.

        Returns
        -------
        dict of str to numpy.ndarray
            Each signal of :attr:`signal_names`, shaped (n,) or (n, k).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.atleast_2d(np.asarray(X, dtype=float))
        fn = self.signals if signals is None else signals
        if p_rows is None:
            values = SampleMap(fn)(t, X, self.p)
        else:
            values = SampleMap(fn, shared=())(t, X, np.asarray(p_rows, dtype=float))
        return dict(zip(self.signal_names, values))


def build_model(settings: Settings, true_model: bool = False) -> Model:
    """The model for ``settings``: the shared Functions, this setting's p and its X(0) (Lemma 2).

    Parameters
    ----------
    settings : Settings
        The settings (validated here, unless they already were).
    true_model : bool
        The test mode of docs/control_law.md: the observer is replaced by the plant state, each
        fuzzy term by the true f_k of the pure-feedback form (3), and there is no dead zone
        or voltage limit.

    Returns
    -------
    Model
        The model.

    Raises
    ------
    SettingsError
        If the settings are invalid, or the command filters' consistent start does not
        settle (``controller.consistent_init`` at too low an ``omega_n``).
    """
    validate(settings)
    f = build_functions(true_model, settings.controller.law)
    p = parameter_vector(settings)
    x0 = np.asarray(f["initial_state"](p)).ravel()
    residual = float(f["initial_residual"](p))
    if not residual <= INITIAL_RESIDUAL_TOL:
        c = settings.controller
        raise SettingsError(
            f"controller.consistent_init = {c.consistent_init!r}: the command filters' start did not settle "
            f"(relative residual {residual:.3g} after the fixed-point passes, tolerance {INITIAL_RESIDUAL_TOL:g}): "
            f"the stages do not decouple at controller.omega_n = {c.omega_n:g}; raise omega_n or use 'none'"
        )
    return Model(
        settings=settings,
        closed_loop=f["closed_loop"],
        signals=f["signals"],
        alpha_dot=f["alpha_dot"],
        initial_state_function=f["initial_state"],
        monitor=f["monitor"],
        p=p,
        p_names=parameter_names(),
        state_names=state_names(),
        initial_state=x0,
        slices=dict(SLICES),
        signal_names=list(SIGNAL_NAMES),
        true_model=true_model,
    )
