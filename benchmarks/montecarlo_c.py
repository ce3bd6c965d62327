"""Monte Carlo on the C fast path (``flexarm montecarlo --backend c``) against the Python path.

Each study is a child process (start-up, the model, the library's hash and load, the figures
included; benchmarks/montecarlo_workers.py's ``run``), with the cores' worth of CPU the rest of
the machine used meanwhile (``others_cores``) beside each wall time:

- the designed preset, 400 samples (+-20 %, seed 1), two threads: once with an empty cache
  folder (the C compiled first) and once warm; and, unless ``--skip-python``, the Python path
  with two worker processes; the verdicts (status, tracks) of every row compared;
- the designed preset, 64 samples on the C path with one and with two threads, alternated
  (``--rounds``): issue 22's parallel efficiency;
- the deployable preset (the sampled loop), 64 samples, C against Python, two each.

    python benchmarks/montecarlo_c.py [--rounds 2] [--skip-python] [--save]
    python benchmarks/montecarlo_c.py --threads-only [--rounds 3] [--save]

``--threads-only`` times the C batch alone (``c_backend.run_batch`` of the 64 designed samples
in this process, after a warm-up), 1 and 2 threads alternated: the threads' own scaling, without
the start-up that dominates a 64-sample study on the C path.

``--methods`` times the designed preset's 400 samples (two threads, warm cache) with each
``montecarlo.c_method`` (dp54, dop853, adams; alternated over ``--rounds``) and the Python path
once (two worker processes), and compares every method's verdicts (index, status, tracks) with
the Python path's: the evidence for ``montecarlo.c_method``'s default. ``--save`` writes
results/<date>-<host>-montecarlo-c-methods.json.

``--save`` writes results/<date>-<host>-montecarlo-c.json, which flexarm_sym.report.numbers
quotes in the README and docs/montecarlo.md.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import io
import os
import platform
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from montecarlo_workers import _busy_jiffies, run  # noqa: E402
from results_file import save


def _verdicts(text: bytes) -> list[tuple[str, str, str]]:
    return [(r["index"], r["status"], r["tracks"]) for r in csv.DictReader(io.StringIO(text.decode()))]


def _study(
    n: int, workers: int, out: Path, backend: str, preset: str, env: dict | None = None, sets: tuple[str, ...] = ()
) -> dict:
    row = run(n, workers, out, backend=backend, preset=preset, env=env, sets=sets)
    text = row.pop("samples_csv")
    row |= {"n": n, "backend": backend, "preset": preset, "load_average": os.getloadavg()}
    row["verdicts"] = _verdicts(text)
    row["tracks"] = sum(v[2] == "true" for v in row["verdicts"])
    return row


def _line(label: str, r: dict) -> str:
    return (
        f"{label}: {r['wall_s']:.2f} s wall, {r['cpu_s']:.1f} s CPU, {r['tracks']} of {r['n']} track "
        f"(others used {r.get('others_cores', float('nan')):.2f} cores, load {r['load_average'][0]:.1f})"
    )


def threads_only(rounds: int) -> dict:
    """The C batch of 64 designed samples on 1 and 2 threads, alternated; others' load beside each."""
    import time

    import flexarm_sym as fa
    from flexarm_sym.simulation import c_backend, montecarlo

    base = montecarlo.study_base(fa.preset("designed").replace({"montecarlo.n": 64, "montecarlo.seed": 1}))
    lib = c_backend.library(base)
    c_backend.run_batch(base, list(range(4)), 2, lib)  # warm-up
    tick, rows = os.sysconf("SC_CLK_TCK"), []
    for k in range(rounds):
        for threads in (1, 2):
            before, cpu0, t0 = _busy_jiffies(), time.process_time(), time.perf_counter()
            c_backend.run_batch(base, list(range(64)), threads, lib)
            wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
            after = _busy_jiffies()
            others = max(0.0, (after[0] - before[0]) / tick - cpu) / wall if before and after else None
            rows.append({"round": k, "threads": threads, "wall_s": wall, "cpu_s": cpu, "others_cores": others})
            print(f"round {k}, {threads} thread(s): {wall:.2f} s wall, {cpu:.2f} s CPU, others {others:.2f} cores")
    ratios = [rows[i]["wall_s"] / rows[i + 1]["wall_s"] for i in range(0, len(rows), 2)]
    print("2 threads / 1: " + ", ".join(f"{r:.2f}x" for r in ratios))
    return {"rows": rows, "ratios": ratios, "load_average": os.getloadavg()}


C_METHODS = ("dp54", "dop853", "adams")


def methods(rounds: int) -> dict:
    """The designed 400 with each C method (alternated over ``rounds``) and the Python path once; verdicts compared."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        for m in C_METHODS:  # warm-up: each method's library compiled into the cache, not timed
            _study(8, 2, t / f"warm_{m}", "c", "designed", sets=(f"montecarlo.c_method={m}",))
        py = _study(400, 2, t / "py", "python", "designed")
        print(_line("designed 400, Python, 2 workers", py), flush=True)
        runs: dict[str, list[dict]] = {m: [] for m in C_METHODS}
        for k in range(rounds):
            for m in C_METHODS:
                r = _study(400, 2, t / f"{m}_{k}", "c", "designed", sets=(f"montecarlo.c_method={m}",))
                r["same_verdicts_as_python"] = r["verdicts"] == py["verdicts"]
                r["verdicts_differing"] = [a for a, b in zip(r["verdicts"], py["verdicts"]) if a != b]
                runs[m].append(r)
                print(_line(f"designed 400, C {m}, 2 threads (round {k})", r), flush=True)
    for r in [py, *(r for rs in runs.values() for r in rs)]:
        r.pop("verdicts")
    best = {m: min(r["wall_s"] for r in rs) for m, rs in runs.items()}
    print("fastest wall: " + ", ".join(f"{m} {w:.2f} s" for m, w in best.items()))
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": f"python benchmarks/montecarlo_c.py --methods --rounds {rounds}",
        "study": "flexarm montecarlo --set preset=designed --n 400 --spread 0.2 --seed 1 --workers 2 --backend c",
        "python": py,
        "c": runs,
        "best_wall_s": best,
        "python_over_best": {m: py["wall_s"] / w for m, w in best.items()},
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="alternated 1- and 2-thread pairs")
    ap.add_argument("--skip-python", action="store_true", help="skip the Python path's 400 designed samples")
    ap.add_argument("--threads-only", action="store_true", help="only the C batch on 1 and 2 threads")
    ap.add_argument("--save", action="store_true")
    ap.add_argument("--methods", action="store_true", help="the designed 400 with each montecarlo.c_method")
    args = ap.parse_args()
    for wanted, study, kind in ((args.methods, methods, "methods"), (args.threads_only, threads_only, "threads")):
        if wanted:
            report = study(args.rounds)
            if args.save:
                save(report, f"montecarlo-c-{kind}")
            return
    report: dict = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "cache").mkdir(mode=0o700)
        cold = _study(400, 2, t / "cold", "c", "designed", env={"FLEXARM_CACHE_DIR": str(t / "cache")})
        warm = _study(400, 2, t / "warm", "c", "designed")
        print(_line("designed 400, C, 2 threads, empty cache", cold), flush=True)
        print(_line("designed 400, C, 2 threads, warm", warm), flush=True)
        report["designed_400"] = {"c_cold": cold, "c_warm": warm}
        if not args.skip_python:
            py = _study(400, 2, t / "py", "python", "designed")
            print(_line("designed 400, Python, 2 workers", py), flush=True)
            report["designed_400"]["python"] = py
            report["designed_400"]["same_verdicts"] = py["verdicts"] == warm["verdicts"]
            report["designed_400"]["speedup"] = py["wall_s"] / warm["wall_s"]
        pairs = []
        for k in range(args.rounds):
            one = _study(64, 1, t / f"w1r{k}", "c", "designed")
            two = _study(64, 2, t / f"w2r{k}", "c", "designed")
            pairs.append({"one": one, "two": two, "ratio": one["wall_s"] / two["wall_s"]})
            print(_line(f"designed 64, C, 1 thread (round {k})", one), flush=True)
            print(_line(f"designed 64, C, 2 threads (round {k})", two) + f": {pairs[-1]['ratio']:.2f}x", flush=True)
        report["designed_64_threads"] = pairs
        dep_c = _study(64, 2, t / "dep_c", "c", "deployable")
        dep_py = _study(64, 2, t / "dep_py", "python", "deployable")
        print(_line("deployable 64, C, 2 threads", dep_c), flush=True)
        print(_line("deployable 64, Python, 2 workers", dep_py), flush=True)
        report["deployable_64"] = {
            "c": dep_c,
            "python": dep_py,
            "same_verdicts": dep_c["verdicts"] == dep_py["verdicts"],
            "speedup": dep_py["wall_s"] / dep_c["wall_s"],
        }
    runs = [*report["designed_400"].values(), *report["deployable_64"].values()]
    runs += [x for pair in report["designed_64_threads"] for x in (pair["one"], pair["two"])]
    for r in runs:
        if isinstance(r, dict):
            r.pop("verdicts", None)  # compared above; the file keeps the counts
    report["machine"] = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}
    if args.save:
        save(report, "montecarlo-c")


if __name__ == "__main__":
    main()
