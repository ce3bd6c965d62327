"""Monte Carlo parallel efficiency: ``flexarm montecarlo`` with 1 and 2 workers, in alternation.

Each round runs the same study (designed preset, +-20 %, seed 1, N samples) as a child
process with ``--workers 1`` and then ``--workers 2`` and records, for each run:

- the wall time, and the CPU time of the run's whole process tree (the child and its
  workers, from ``os.wait4``);
- the CPU the rest of the machine used meanwhile (busy time in ``/proc/stat`` less the
  run's own), as a share of the cores: on a shared machine this, not the code, decides how
  far two workers can go;
- the mean wall and CPU time of a sample (``timings.csv``): a sample whose wall time
  exceeds its CPU time waited for a core.

samples.csv must be byte-identical between the two runs of a round. Prints a table and,
with ``--json``, the rows.

    python benchmarks/montecarlo_workers.py [--n 64] [--rounds 2] [--tree DIR] [--json]
    python benchmarks/montecarlo_workers.py --save   # both backends, into results/

``--backend c`` times the C fast path (``--workers`` threads in one process).
``--tree DIR`` runs the package of another checkout (``git worktree add /tmp/base <rev>``)
through PYTHONPATH, for an A/B of two revisions; a revision whose timings.csv has no cpu_s
column reports no sample CPU time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_file import save


def _busy_jiffies() -> tuple[int, int] | None:
    """(busy, total) jiffies of all cores from /proc/stat, or None off Linux."""
    try:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
    except OSError:
        return None
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return sum(v) - idle, sum(v)


def run(
    n: int,
    workers: int,
    out: Path,
    tree: str | None = None,
    backend: str = "python",
    preset: str = "designed",
    env: dict | None = None,
    sets: tuple[str, ...] = (),
) -> dict:
    """One study as a child process; its wall and CPU times and the machine's other load (``sets``: more --set)."""
    cmd = [sys.executable, "-c", "from flexarm_sym.cli import run; run()", "montecarlo", "--set", f"preset={preset}"]
    for item in sets:
        cmd += ["--set", item]
    cmd += ["--n", str(n), "--spread", "0.2", "--seed", "1", "--workers", str(workers), "--out", str(out), "--json"]
    cmd += ["--backend", backend]
    tick = os.sysconf("SC_CLK_TCK")
    before = _busy_jiffies()
    wall = time.perf_counter()
    env = dict(os.environ, **(env or {}), **({"PYTHONPATH": tree} if tree else {}))
    # run from the study's parent folder: a checkout in the working directory would shadow --tree
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=out.parent)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - wall
    after = _busy_jiffies()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"flexarm montecarlo --workers {workers} failed: {proc.stderr.read().decode()}")
    cpu = usage.ru_utime + usage.ru_stime
    lines = (out / "timings.csv").read_text().splitlines()[1:]
    walls = [float(line.split(",")[1]) for line in lines]
    cpus = [float(line.split(",")[2]) for line in lines if len(line.split(",")) > 2]
    row = {
        "workers": workers,
        "wall_s": wall,
        "cpu_s": cpu,
        "sample_wall_s": statistics.mean(walls),
        "sample_cpu_s": statistics.mean(cpus) if cpus else float("nan"),
        "samples_csv": (out / "samples.csv").read_bytes(),
    }
    if before and after:
        cores = os.cpu_count() or 1
        busy = (after[0] - before[0]) / tick
        row["others_cores"] = max(0.0, busy - cpu) / wall  # cores' worth of CPU used by other processes
        row["cores"] = cores
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--tree", help="the checkout whose package to run (default: the installed one)")
    ap.add_argument("--backend", choices=("python", "c"), default="python", help="montecarlo --backend")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--save", action="store_true", help="both backends, written to results/<date>-<host>-montecarlo-workers.json"
    )
    args = ap.parse_args()
    if args.save:
        record: dict = {"command": "python benchmarks/montecarlo_workers.py --n N --rounds R --json [--backend c]"}
        record |= {"n": args.n, "rounds": args.rounds}
        for backend in ("python", "c"):
            record[backend] = rounds(args.n, args.rounds, args.tree, backend)
        save(record, "montecarlo-workers")
        return
    rows = rounds(args.n, args.rounds, args.tree, args.backend)
    if args.json:
        print(json.dumps(rows, indent=2))


def rounds(n: int, n_rounds: int, tree: str | None, backend: str) -> list[dict]:
    """``n_rounds`` pairs of studies, 1 then 2 workers, each row as :func:`run` gives it; a line each."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n_rounds):
            one = run(n, 1, Path(tmp) / f"r{k}w1", tree, backend)
            two = run(n, 2, Path(tmp) / f"r{k}w2", tree, backend)
            same = one.pop("samples_csv") == two.pop("samples_csv")
            for r in (one, two):
                r["round"] = k
                rows.append(r)
            print(
                f"round {k}: 1 worker {one['wall_s']:.2f} s (sample {one['sample_wall_s']:.3f} s wall, "
                f"{one['sample_cpu_s']:.3f} s CPU; others used {one.get('others_cores', float('nan')):.2f} cores), "
                f"2 workers {two['wall_s']:.2f} s (sample {two['sample_wall_s']:.3f} s wall, "
                f"{two['sample_cpu_s']:.3f} s CPU; others {two.get('others_cores', float('nan')):.2f} cores): "
                f"{one['wall_s'] / two['wall_s']:.2f}x; CPU of the whole run {one['cpu_s']:.1f} / "
                f"{two['cpu_s']:.1f} s; "
                f"samples.csv {'identical' if same else 'DIFFERS'}",
                flush=True,
            )
            if not same:
                raise SystemExit("samples.csv differs between 1 and 2 workers")
    return rows


if __name__ == "__main__":
    main()
