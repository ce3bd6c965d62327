"""Exceptions of flexarm_sym, one per stage, each a subclass of a builtin.

A user's mistake (a bad setting, a missing compiler) is raised as one of these and the
CLI prints its message as a single line; a numerical failure (a diverging loop) is never
raised but returned as data in :class:`flexarm_sym.simulation.simulation.SimulationResult`.
"""


class SettingsError(ValueError):
    """A setting is malformed, out of range or unknown; the message names it and the fix."""


class DesignError(ValueError):
    """A design request cannot be met (e.g. poles that do not come in conjugate pairs)."""


class CodegenError(RuntimeError):
    """Generated C is stale, does not compile, or a compiler is missing."""


class SimulationInputError(ValueError):
    """An argument of :func:`flexarm_sym.simulate` is malformed (x0's shape, t_final)."""
