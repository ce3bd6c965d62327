"""Stage 5 of the pipeline, C code: the generated C, its compilation and its validation.

:mod:`.codegen` (the double and float builds, the constants header, the manifests),
:mod:`.c_build` (compiling the generated and hand-written C, the SIL program),
:mod:`.validate_c` (``flexarm validate-c``), :mod:`.c_cost` (size, stack and time per
step) and :mod:`.clib` (the generated library called through ctypes, with the timing
harness ``time_calls.c``).
"""
