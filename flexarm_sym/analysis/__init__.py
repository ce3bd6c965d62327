"""Stage 4 of the pipeline, analysis: what can be proved or computed about the loop.

:mod:`.stability` (the exact certificate, Theorem 1's constants and bounds),
:mod:`.kernels` (rigorous L1 norms of impulse responses), :mod:`.audit` (the paper's
claims and a verdict on each), :mod:`.planning` (the reference's join and bounds on the
start-up voltage) and :mod:`.interop` (python-control).
"""
