"""flexarm_sym: the adaptive fuzzy command-filtered controller of Zhao, Chang & Wu
(Appl. Sci. 2023, 13, 10812) for a flexible-joint arm, as CasADi Functions.

Pipeline: settings -> symbolic model (casadi.Function) -> stability certificate
-> simulation -> figures / C code -> validation report.
"""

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


def simulate(settings, **kwargs):
    """Simulate the closed loop; see :func:`flexarm_sym.simulation.simulate`."""
    from .simulation.simulation import simulate as _simulate

    return _simulate(settings, **kwargs)


def linearize(settings, x_op, v_op):
    """The plant linearised as a ``control.StateSpace``; see :func:`flexarm_sym.analysis.interop.linearize`."""
    from .analysis.interop import linearize as _linearize

    return _linearize(settings, x_op, v_op)


def to_nlsys(model):
    """The closed loop as a ``control.nlsys``; see :func:`flexarm_sym.analysis.interop.to_nlsys`."""
    from .analysis.interop import to_nlsys as _to_nlsys

    return _to_nlsys(model)
