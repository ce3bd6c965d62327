"""Time the README's two commands as a newcomer runs them: each in a fresh clone and a fresh venv.

Reads the two ``bash`` blocks of README.md that follow "Main job:" and "Tests", clones the
repository (its committed HEAD) into a temporary folder for each, runs the block there with
``bash -c`` and records its wall time, its exit status and, for the tests, pytest's own
summary line (how many passed and in how long). Writes
``benchmarks/results/readme_commands.json``; ``python scripts/readme_numbers.py`` puts its
numbers into the README.

Usage: ``python scripts/time_readme_commands.py [--only main|tests]`` (about 15 minutes on two
cores; the load of the machine is recorded beside the times).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "readme_commands.json"
BLOCK = re.compile(r"```bash\n(.*?)\n```", re.DOTALL)
PYTEST_SUMMARY = re.compile(r"((\d+) passed.*?) in ([\d.]+)s")
REPRODUCE_DONE = re.compile(r"wrote \S*report\.md.*\(([\d.]+) s\)")


def commands(readme: str) -> dict[str, str]:
    """The bash blocks that follow "Main job:" and "Tests" in the README."""
    out = {}
    for key, marker in (("main", "Main job:"), ("tests", "\nTests")):
        start = readme.index(marker)
        out[key] = BLOCK.search(readme, start).group(1).strip()
    return out


def run(command: str) -> dict:
    """The command in a fresh clone of HEAD: wall time, exit status and the end of its output."""
    with tempfile.TemporaryDirectory(prefix="flexarm_readme_") as tmp:
        clone = Path(tmp) / "flexarm_sym"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True, text=True).stdout.strip()
        env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
        env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if ".venv" not in p)
        load_before = os.getloadavg()[0]
        start = time.perf_counter()
        proc = subprocess.run(["bash", "-c", command], cwd=clone, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
        # pytest and reproduce print their summaries on stdout; pip's warnings go to stderr
        tail = proc.stdout.strip().splitlines()[-20:]
        err_tail = proc.stderr.strip().splitlines()[-20:]
    record = {
        "command": command,
        "commit": head,
        "exit_status": proc.returncode,
        "wall_s": wall,
        "load_1min_before": load_before,
        "load_1min_after": os.getloadavg()[0],
        "stdout_tail": tail,
        "stderr_tail": err_tail,
    }
    summary = [m for line in tail if (m := PYTEST_SUMMARY.search(line))]
    if summary:
        record["pytest"] = {"summary": summary[-1].group(1), "passed": int(summary[-1].group(2))}
        record["pytest"]["seconds"] = float(summary[-1].group(3))
    reproduce = [m for line in tail if (m := REPRODUCE_DONE.search(line))]
    if reproduce:
        record["reproduce_s"] = float(reproduce[-1].group(1))
    return record


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("main", "tests"))
    args = ap.parse_args()
    todo = commands((ROOT / "README.md").read_text())
    old = json.loads(OUT.read_text()) if OUT.exists() else {}
    results = {k: v for k, v in old.items() if k in todo and k != args.only} if args.only else {}
    for key, command in todo.items():
        if args.only and key != args.only:
            continue
        print(f"running the README's {key} command in a fresh clone ...", file=sys.stderr)
        results[key] = run(command)
        print(f"  exit {results[key]['exit_status']}, {results[key]['wall_s']:.0f} s", file=sys.stderr)
    results["date"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    results["cpus"] = os.cpu_count()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}", file=sys.stderr)
    return max(r["exit_status"] for k, r in results.items() if isinstance(r, dict) and "exit_status" in r)


if __name__ == "__main__":
    sys.exit(main())
