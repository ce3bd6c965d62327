"""Stage 3 of the pipeline, simulation: the closed loop integrated by CasADi's integrators.

:func:`.simulation.simulate` (one run, with its :class:`.simulation.SimulationResult`),
:mod:`.summary` (the scalar summaries of a run), :mod:`.compiled` (the loop's Functions
compiled to C and cached), :mod:`.batch` (many RK4 rollouts at once) and
:mod:`.montecarlo` (robustness studies over drawn plants) and :mod:`.identification` (a
probe experiment on the arm and the fit of the controller's nominal model to it).
"""
