"""flexarm_sym: the adaptive fuzzy command-filtered controller of Zhao, Chang & Wu
(Appl. Sci. 2023, 13, 10812) for a flexible-joint arm, as CasADi Functions.

Pipeline: settings -> symbolic model (casadi.Function) -> stability certificate
-> simulation -> figures / C code -> validation report.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("flexarm_sym")
except PackageNotFoundError:     # run from a source tree that was never installed
    __version__ = "0+unknown"

from .errors import CodegenError, DesignError, SettingsError, SimulationInputError
from .model import Model, build_model
from .parameters import observer_gains, parameter_names, parameter_vector
from .settings import (Settings, consistent_settings, designed_settings, load_settings, paper_settings,
                       preset, save_settings)

__all__ = ["__version__", "CodegenError", "DesignError", "SettingsError", "SimulationInputError", "Model", "build_model", "observer_gains",
           "parameter_names", "parameter_vector", "Settings", "consistent_settings", "designed_settings",
           "load_settings", "paper_settings", "preset", "save_settings", "simulate"]


def simulate(settings, **kwargs):
    """Simulate the closed loop; see :func:`flexarm_sym.simulation.simulate`."""
    from .simulation import simulate as _simulate
    return _simulate(settings, **kwargs)
