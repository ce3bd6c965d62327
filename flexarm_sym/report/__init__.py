"""Stage 6 of the pipeline, reports: figures, the reproduction of the paper, and benchmarks.

:mod:`.figures` (Figures 4-12), :mod:`.reproduce` (``flexarm reproduce``), :mod:`.bench`
(``flexarm bench``) and :mod:`.bench_numba` (its hand-written numba contender).
"""
