"""Wall time of `flexarm reproduce`: in worker processes (default) and in one process (--jobs 1)."""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from results_file import save


def wall(args: list[str]) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run(
            ["flexarm", "reproduce", "--out", out, *args],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3, help="runs per variant (median)")
    parser.add_argument("--save", action="store_true", help="write results/<date>-<host>-reproduce.json")
    args = parser.parse_args()
    wall([])  # warm the compiled-Function cache (a first run on a machine compiles for ~10 s)
    rows = {}
    for label, extra in (("worker processes (default)", []), ("one process (--jobs 1)", ["--jobs", "1"])):
        times = [wall(extra) for _ in range(args.repeat)]
        rows[label] = {"median_s": statistics.median(times), "times": times}
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    print("| flexarm reproduce | median wall [s] | runs [s] |\n|---|---|---|")
    for label, r in rows.items():
        print(f"| {label} | {r['median_s']:.1f} | {', '.join(f'{t:.1f}' for t in r['times'])} |")
    print(f"{os.cpu_count()} cores, load average {load}")
    if args.save:
        save({"rows": rows, "cores": os.cpu_count(), "load_average": load}, "reproduce")
    return 0


if __name__ == "__main__":
    sys.exit(main())
