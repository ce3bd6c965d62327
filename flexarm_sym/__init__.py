"""flexarm_sym: the adaptive fuzzy command-filtered controller of Zhao, Chang & Wu
(Appl. Sci. 2023, 13, 10812) for a flexible-joint arm, as CasADi Functions.

Pipeline: settings -> symbolic model (casadi.Function) -> stability certificate
-> simulation -> figures / C code -> validation report.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import CodegenError, DesignError, SettingsError, SimulationInputError
from .model.model import Model, build_model
from .model.parameters import observer_gains, parameter_names, parameter_vector
from .settings import (
    Settings,
    consistent_settings,
    designed_settings,
    load_settings,
    paper_settings,
    preset,
    save_settings,
)

if TYPE_CHECKING:
    import control
    from numpy.typing import ArrayLike

    from .simulation.simulation import SimulationResult

__all__ = [
    "__version__",
    "CodegenError",
    "DesignError",
    "SettingsError",
    "SimulationInputError",
    "Model",
    "build_model",
    "observer_gains",
    "parameter_names",
    "parameter_vector",
    "Settings",
    "consistent_settings",
    "designed_settings",
    "load_settings",
    "paper_settings",
    "preset",
    "save_settings",
    "simulate",
    "linearize",
    "to_nlsys",
]


def simulate(settings: Settings, **kwargs: Any) -> SimulationResult:
    """Simulate the closed loop; see :func:`flexarm_sym.simulation.simulation.simulate`.

    Parameters
    ----------
    settings : Settings
        Every number of the loop.
    **kwargs
        ``model``, ``t_final``, ``x0``, ``verify``, as for
        :func:`flexarm_sym.simulation.simulation.simulate`.

    Returns
    -------
    SimulationResult
        The trajectory and what happened.
    """
    from .simulation.simulation import simulate as _simulate

    return _simulate(settings, **kwargs)


def linearize(settings: Settings, x_op: ArrayLike, v_op: float) -> control.StateSpace:
    """The plant linearised as a ``control.StateSpace``; see :func:`flexarm_sym.analysis.interop.linearize`.

    Parameters
    ----------
    settings : Settings
        The arm's numbers.
    x_op : array_like
        The operating point's plant state (5).
    v_op : float
        The operating point's voltage (before the dead zone).

    Returns
    -------
    control.StateSpace
        The linearisation at (x_op, v_op).
    """
    from .analysis.interop import linearize as _linearize

    return _linearize(settings, x_op, v_op)


def to_nlsys(model: Model, rhs: str = "vm") -> control.NonlinearIOSystem:
    """The closed loop as a ``control.nlsys``; see :func:`flexarm_sym.analysis.interop.to_nlsys`.

    Parameters
    ----------
    model : Model
        A model of :func:`build_model`.
    rhs : {"vm", "compiled"}
        Its update in CasADi's VM or compiled to C.

    Returns
    -------
    control.NonlinearIOSystem
        The closed loop with its 54 named states, inputs (y_r, y_r_dot) and outputs (y, v).
    """
    from .analysis.interop import to_nlsys as _to_nlsys

    return _to_nlsys(model, rhs)
