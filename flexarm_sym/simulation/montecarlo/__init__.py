"""``flexarm montecarlo``: how the loop does on the arms it will meet, not only the nominal one.

Each sample i draws the true plant's physical parameters (:data:`PERTURBED`) independently
and uniformly within +-``montecarlo.spread`` of their configured values, and the optional
disturbances (a reversed actuator in a share of samples, a different true x(0), white
sensor noise on y of ``sensor.noise_std``), all from ``numpy.random.default_rng([seed, i])``, in a fixed order, so
that any sample can be re-run alone and the rows do not depend on how many workers ran
them or in which order. The controller keeps its nominal model: the configured values
are pinned first (:meth:`~flexarm_sym.settings.Settings.with_nominal_pinned`), so only the
plant varies and the adaptive laws, the observer and the Nussbaum gain are what is tested.

Execution: local processes (``workers``), or a Dask cluster (``scheduler = "local"`` starts
a ``LocalCluster``, ``"tcp://host:port"`` uses a running one). ``samples.csv`` holds one
row per sample, sorted by index and written with ``repr`` floats, so it is identical byte
for byte whatever ran it; the wall time of each sample, which is not, goes to
``timings.csv``. Files are rewritten atomically as rows complete, so an interrupted run
leaves a valid ``samples.csv``; ``resume`` completes it without redoing its rows.

Where each job lives (every name is re-exported here):

- :mod:`~flexarm_sym.simulation.montecarlo.drawing`: the plants drawn (:func:`draw`);
- :mod:`~flexarm_sym.simulation.montecarlo.samples`: one sample's run and row (:data:`COLUMNS`);
- :mod:`~flexarm_sym.simulation.montecarlo.backends`: where the samples run (one dispatch,
  :func:`~flexarm_sym.simulation.montecarlo.backends.study_backend`);
- :mod:`~flexarm_sym.simulation.montecarlo.files`: samples.csv, timings.csv, study.json;
- :mod:`~flexarm_sym.simulation.montecarlo.statistics`: the summary's numbers;
- :mod:`~flexarm_sym.simulation.montecarlo.figures`: the figures;
- :mod:`~flexarm_sym.simulation.montecarlo.study`: :func:`run_study`, which uses them all.
"""

from __future__ import annotations

from .backends import (
    Backend,
    c_fast_path,
    c_on_dask,
    dask,
    in_process,
    processes,
    study_backend,
)
from .backends import _executor as _executor
from .drawing import (
    PERTURBED,
    SIGN,
    X0,
    Sample,
    arm_as_nominal,
    draw,
    study_base,
)
from .drawing import _get as _get
from .figures import (
    save_figures,
)
from .files import (
    STUDY_FILES,
    STUDY_RECORD,
    read_samples,
    read_study,
    row_line,
    rows_to_csv,
    study_columns,
)
from .samples import (
    COLUMNS,
    EFFORT,
    EFFORT_RATIOS,
    LEGACY_COLUMNS,
    METRICS,
    STATUSES,
    effort_metrics,
    run_sample,
)
from .statistics import (
    B_RATIO,
    BM_RATIO,
    input_gains,
    summarise_study,
    wilson_interval,
)
from .study import (
    Study,
    StudyStopped,
    run_study,
)
from .study import _config as _config

__all__ = [
    "arm_as_nominal",
    "PERTURBED",
    "SIGN",
    "X0",
    "METRICS",
    "COLUMNS",
    "EFFORT",
    "EFFORT_RATIOS",
    "LEGACY_COLUMNS",
    "STATUSES",
    "effort_metrics",
    "Sample",
    "study_base",
    "draw",
    "run_sample",
    "rows_to_csv",
    "row_line",
    "read_samples",
    "wilson_interval",
    "B_RATIO",
    "BM_RATIO",
    "input_gains",
    "summarise_study",
    "save_figures",
    "StudyStopped",
    "Study",
    "STUDY_RECORD",
    "STUDY_FILES",
    "run_study",
    "Backend",
    "in_process",
    "processes",
    "dask",
    "study_backend",
    "c_fast_path",
    "c_on_dask",
    "read_study",
    "study_columns",
]
