"""``__version__``: the installed package's version, from its metadata (PEP 566).

A module of its own, below every stage of the pipeline, so that whatever records the
version in an output imports it from here and never from the package's facade.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__: str = _version("flexarm_sym")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"
