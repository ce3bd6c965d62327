"""The Adams method of the C fast path over a sweep of tolerances, beside DOP853, on the bench's problem.

The designed loop for 20 s on the 1-ms grid (``flexarm_mc_trajectory``, the bench's contender),
rtol 1e-3 ... 1e-8 in half decades (atol = rtol / 100), against the bench's yardstick (cvodes at
rtol 1e-12, atol 1e-14): evaluations, steps, rejected steps and max |y - y_ref| of each run,
for ``method="adams"`` and ``method="dop853"``. Counts, not times: they do not depend on the load.

    python benchmarks/adams_sweep.py [--save]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from results_file import save

import flexarm_sym as fa
from flexarm_sym.report.bench import REFERENCE
from flexarm_sym.simulation import c_backend

RTOLS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8)
METHODS = ("adams", "dop853")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", action="store_true", help="write results/<date>-<host>-adams-sweep.json")
    a = ap.parse_args()
    s = fa.designed_settings().replace({"simulation.t_final": 20.0})
    ref = fa.simulate(s.replace(REFERENCE))
    y_ref = ref.X[: ref.n_grid, 0]
    rows = []
    for method in METHODS:
        lib = c_backend.library(s, method=method)
        if lib is None:
            print("no C compiler", file=sys.stderr)
            return 1
        for rtol in RTOLS:
            y, o = c_backend.trajectory(s, lib, rtol, rtol / 100)
            row = {
                "method": method,
                "rtol": rtol,
                "evaluations": int(o[c_backend.N_RHS]),
                "steps": int(o[c_backend.N_STEPS]),
                "rejected": int(o[c_backend.N_REJECT]),
                "max_abs_dy": float(np.max(np.abs(y - y_ref))),
            }
            rows.append(row)
            print(row)
    res = {"command": "python benchmarks/adams_sweep.py", "rows": rows, "load_average": os.getloadavg()}
    if a.save:
        save(res, "adams-sweep")
    return 0


if __name__ == "__main__":
    sys.exit(main())
