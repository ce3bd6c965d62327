"""The C fast path's designed Adams run in instructions, without Python: an A/B harness.

Writes the fast path's library source for this tree (what ``c_backend.library(s, method=...)``
compiles: the study's Functions, the driver, the cores) and a C main that calls
``flexarm_mc_trajectory`` on the bench's run (the designed loop, 20 s, the method's rung of
benchmarks/rk_pairs_instructions.py), compiles both with the library's flags (and -g), runs the
run under ``valgrind --tool=callgrind`` and prints the total and the functions above 1 % of it
(exclusive; libm's functions by name). With ``--dump FILE`` the run's x1 on the grid and its
output slots are written to FILE (raw doubles), and ``--against FILE`` compares them bit for bit
with such a dump of another tree: the check that a change keeps the same bits.

With ``--y-only`` the run is the bench's task alone (x1 on the grid, no signals nor metrics at
the grid times: ``flexarm_mc_trajectory``'s metrics = 0); a tree from before that argument runs
the Monte Carlo's run whatever it is asked.

    python benchmarks/fast_path_instructions.py [--method adams] [--y-only] [--dump FILE] [--against FILE]
    python benchmarks/fast_path_instructions.py --save   # both runs, and whether their y is the same bits
"""

from __future__ import annotations

import argparse
import ctypes
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from results_file import save

import flexarm_sym as fa
from flexarm_sym.model.model import build_model
from flexarm_sym.model.parameters import parameter_vector
from flexarm_sym.simulation import c_backend, compiled

RTOL = {"dp54": 1e-6, "dop853": 1e-4, "adams": 1e-5}  # each method's rung (rk_pairs_instructions.SETTINGS)
MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
int flexarm_mc_trajectory(%(signature)s);
int main(int argc, char** argv) {
  static char cfg[%(ncfg)d];
  static double q[%(nq)d], X0[54], out[64], y[%(ny)d];
  FILE* f = fopen(argv[1], "rb");
  if (!f || fread(cfg, 1, sizeof cfg, f) != sizeof cfg || fread(q, 8, %(nq)d, f) != %(nq)d || fread(X0, 8, 54, f) != 54)
    return 2;
  fclose(f);
  if (flexarm_mc_trajectory(%(call)s)) return 3;
  out[%(wall)d] = out[%(cpu)d] = 0; /* the times: not compared */
  if (argc > 2) {
    f = fopen(argv[2], "wb");
    fwrite(y, 8, %(ny)d, f);
    fwrite(out, 8, %(nout)d, f);
    fclose(f);
  }
  printf("%%.0f %%.0f %%.0f\n", out[%(n_rhs)d], out[%(n_steps)d], out[%(n_reject)d]);
  return 0;
}
"""


def build(method: str, folder: Path, y_only: bool = False) -> tuple[Path, Path, int]:
    """The harness's executable, its inputs file and the length of the grid."""
    s = fa.designed_settings().replace({"simulation.t_final": 20.0})
    model = build_model(s)
    fns = c_backend.study_functions(s, model, ())
    head = "#define _POSIX_C_SOURCE 200809L\n"
    head += f"#define FLEXARM_MC_OUT_READS {', '.join(map(str, c_backend.out_reads(fns[-1])))}\n"
    inline = getattr(c_backend, "inline_min_max", lambda c: c)  # (a tree before it: as it was)
    code = head + inline(compiled.source("flexarm_mc", fns)) + "\n" + c_backend._driver_source(method)
    (folder / "mc.c").write_text(code)

    class Lib:  # what _config reads of a StudyLibrary
        free = tuple(c_backend._free_indices(model.p_names))

    cfg = c_backend._config(s, Lib(), RTOL[method], RTOL[method] / 100)  # type: ignore[arg-type]
    p = parameter_vector(s)
    q = np.ascontiguousarray(p[list(Lib.free)])
    X0 = np.asarray(model.initial_state_function(p), float).ravel()
    inputs = folder / "inputs.bin"
    inputs.write_bytes(bytes(cfg) + q.tobytes() + X0.tobytes())
    ny = len(c_backend.grid_times(s))
    takes_metrics = "int metrics" in code
    base = "const void* cfg, const double* q, const double* X0, double* y_grid"
    (folder / "main.c").write_text(
        MAIN
        % {
            "signature": base + (", int metrics" if takes_metrics else "") + ", double* out",
            "call": "cfg, q, X0, y, " + (f"{int(not y_only)}, " if takes_metrics else "") + "out",
            "ncfg": ctypes.sizeof(cfg),
            "nq": len(q),
            "ny": ny,
            "nout": c_backend.N_OUT,
            "n_rhs": c_backend.N_RHS,
            "n_steps": c_backend.N_STEPS,
            "n_reject": c_backend.N_REJECT,
            "wall": c_backend.WALL_S,
            "cpu": c_backend.CPU_S,
        }
    )
    exe = folder / "run"
    cc = (compiled.find_compiler() or "cc").split()
    flags = [f for f in compiled.CFLAGS if f not in ("-shared", "-fPIC")]
    cmd = [*cc, *flags, "-g", "-pthread", str(folder / "main.c"), str(folder / "mc.c"), "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return exe, inputs, ny


def count(method: str, y_only: bool, dump: Path | None = None, against: Path | None = None) -> dict[str, Any]:
    """One run of the harness: its evaluations, steps and instructions, by function above 1 %."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        exe, inputs, ny = build(method, folder, y_only)
        dump = dump or folder / "dump.bin"
        n_rhs, steps, rejected = map(
            int,
            subprocess.run(
                [str(exe), str(inputs), str(dump)], capture_output=True, text=True, check=True
            ).stdout.split(),
        )
        out = folder / "cg.out"
        subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(inputs)],
            capture_output=True,
            check=True,
        )
        text = subprocess.run(
            ["callgrind_annotate", "--auto=no", str(out)], capture_output=True, text=True, check=True
        ).stdout
        total = int(re.search(r"^\s*([\d,]+) .*PROGRAM TOTALS", text, re.MULTILINE)[1].replace(",", ""))  # type: ignore[index]
        rows = []
        for m in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+(\S+)", text, re.MULTILINE):
            n, where = int(m[1].replace(",", "")), m[2]
            if n >= total / 100 and "PROGRAM" not in where:
                rows.append((where.split(":")[-1], n))
        res: dict[str, Any] = {"method": method, "y_only": y_only, "evaluations": n_rhs, "steps": steps}
        res |= {"rejected": rejected, "instructions": total, "functions": dict(rows)}
        res["y_grid"] = dump.read_bytes()[: 8 * ny]  # x1 on the grid (raw doubles), dropped before JSON
        if against is not None:
            res["same_bits_as"] = {"file": str(against), "same": against.read_bytes() == dump.read_bytes()}
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="adams", choices=sorted(RTOL))
    ap.add_argument("--y-only", action="store_true", help="x1 on the grid alone (the bench's task), no metrics")
    ap.add_argument("--dump", type=Path, help="write x1 on the grid and the output slots here")
    ap.add_argument("--against", type=Path, help="compare them bit for bit with this dump")
    ap.add_argument("--json", action="store_true", help="print the counts as JSON")
    ap.add_argument(
        "--save",
        action="store_true",
        help="count both runs (the Monte Carlo's and --y-only) and write results/<date>-<host>-fast-path-y.json",
    )
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed", file=sys.stderr)
        return 1
    if a.save:
        full, alone = count(a.method, False), count(a.method, True)
        record = {"method": a.method, "same_y_bits": full.pop("y_grid") == alone.pop("y_grid")}
        record |= {"full": full, "y_only": alone}
        print(
            f"{full['instructions'] / 1e6:.1f}M (the Monte Carlo's run), {alone['instructions'] / 1e6:.1f}M (y alone), "
            f"the same y: {record['same_y_bits']}"
        )
        save(record, "fast-path-y")
        return 0 if record["same_y_bits"] else 1
    res = count(a.method, a.y_only, a.dump, a.against)
    res.pop("y_grid")
    same = res.get("same_bits_as", {}).get("same")
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(
            f"{a.method}: {res['evaluations']} evaluations, {res['steps']} steps ({res['rejected']} rejected), "
            f"{res['instructions'] / 1e6:.2f}M instructions"
        )
        for where, n in res["functions"].items():
            print(f"  {n / 1e6:8.2f}M  {where}")
        if same is not None:
            print("the same bits as", a.against, "(x1 on the grid, every slot)" if same else "DIFFER")
    return 0 if same in (None, True) else 1


if __name__ == "__main__":
    sys.exit(main())
