"""Stage 2 of the pipeline, the symbolic model: every law of the paper as a ``casadi.Function``.

The plant (eq. 1-3), the dead zone (eq. 4), the Nussbaum gain, the fuzzy basis, the
observer (eq. 21-22), the command filters (eq. 26-27), the compensation signals, the
virtual and actual control laws, the reference, the closed loop assembled from them,
the flat inverse of the arm (:mod:`.flatness`), the parameter vector ``p`` that carries
every setting into them, and :func:`.model.build_model`, which binds one setting's numbers.
It imports only the stage before it (``settings``) and the package's foundations.
"""
