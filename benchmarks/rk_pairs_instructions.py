"""The C fast path's three integrators at the bench's settings, in instructions (machine-independent).

One 20-s run of the designed loop by ``flexarm_mc_trajectory`` (the bench's contender) with
Dormand-Prince 5(4) at rtol 1e-6, Dormand-Prince 8(5,3) at rtol 1e-4 and the Adams-Bashforth-
Moulton PECE method at rtol 1e-5 (each one's loosest rung of the bench's ladder within 1e-6
rad), each in a child process under
``valgrind --tool=callgrind``: the instructions of the whole run (``run_continuous``), of the
right-hand side (``flexarm_mc_rhs``, libm included) and of the grid-time work (``check_at``:
dense output, signals, limits at the grid times; the step ends' check is outside it), which a
shared machine's load cannot move.

    python benchmarks/rk_pairs_instructions.py [--save]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from results_file import save

SETTINGS = {"dp54": 1e-6, "dop853": 1e-4, "adams": 1e-5}
CHILD = """
import sys
import flexarm_sym as fa
from flexarm_sym.simulation import c_backend
s = fa.designed_settings().replace({"simulation.t_final": 20.0})
lib = c_backend.library(s, method=sys.argv[1])
r = float(sys.argv[2])
y, o = c_backend.trajectory(s, lib, r, r / 100)
print(int(o[c_backend.N_RHS]), int(o[c_backend.N_STEPS]), int(o[c_backend.N_REJECT]))
"""
FUNCTIONS = ("run_continuous", "flexarm_mc_rhs", "check_at")


def measure(method: str, rtol: float, folder: Path) -> dict:
    """One run under callgrind: evaluations, steps and the inclusive instructions of FUNCTIONS."""
    # compile (and cache) the library outside valgrind first
    warm = subprocess.run([sys.executable, "-c", CHILD, method, repr(rtol)], capture_output=True, text=True, check=True)
    out = folder / f"{method}.callgrind"
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-c", CHILD]
    subprocess.run([*cmd, method, repr(rtol)], capture_output=True, text=True, check=True)
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    counts = {}
    for name in FUNCTIONS:
        m = re.search(r"^\s*([\d,]+) .*:" + name + r" \[", text, re.MULTILINE)
        counts[name] = int(m.group(1).replace(",", "")) if m else None
    n_rhs, steps, rejected = map(int, warm.stdout.split())
    return {"method": method, "rtol": rtol, "evaluations": n_rhs, "steps": steps, "rejected": rejected} | {
        f"instructions_{k}": v for k, v in counts.items()
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", action="store_true", help="write results/<date>-<host>-rk-pairs-instructions.json")
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(m, r, Path(tmp)) for m, r in SETTINGS.items()]
    for r in rows:
        print(r)
    res = {"command": "python benchmarks/rk_pairs_instructions.py", "rows": rows, "load_average": os.getloadavg()}
    if a.save:
        save(res, "rk-pairs-instructions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
