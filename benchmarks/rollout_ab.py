"""The generated C rollout of two revisions timed in alternation on this machine (A/B).

Whole-benchmark runs minutes apart on a virtual machine differ by more than many code
changes do (two `flexarm bench` runs of the same code: C rollout 0.084 s and 0.056 s), so a
change's cost is measured here instead: each revision's ``generated/`` is compiled with -O3
around ``rollout_ab.c`` (20 s of the designed preset, RK4 at 5e-4 s, best of 7), and the two
programs are run alternately ``--rounds`` times. Prints each round and the best of each.

    git worktree add /tmp/base <rev>
    python benchmarks/rollout_ab.py /tmp/base .   [--rounds 5]

Each revision's own package writes its p and X(0) (the designed preset), so two revisions
with different state layouts compare like for like; y at 20 s must agree.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
DUMP = (
    "import sys, numpy as np, flexarm_sym as fa; m = fa.build_model(fa.designed_settings()); "
    "np.savetxt(sys.argv[1], m.p); np.savetxt(sys.argv[2], m.initial_state)"
)


def build(tree: Path, work: Path, tag: str) -> tuple[Path, Path, Path]:
    """The driver compiled against ``tree/generated`` and the p and X(0) files of ``tree``'s package."""
    exe, p, x0 = work / f"rollout_{tag}", work / f"p_{tag}.txt", work / f"x0_{tag}.txt"
    gen = tree / "generated"
    cc = os.environ.get("CC", "gcc")
    subprocess.run(
        [cc, "-O3", f"-I{gen}", str(HERE / "rollout_ab.c"), str(gen / "flexarm.c"), "-lm", "-o", str(exe)], check=True
    )
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, "-c", DUMP, str(p), str(x0)], check=True, cwd=work, env=env)
    return exe, p, x0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="the first revision's tree (a git worktree)")
    ap.add_argument("b", type=Path, help="the second revision's tree")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        programs = {tag: build(tree.resolve(), work, tag) for tag, tree in (("a", args.a), ("b", args.b))}
        best = {"a": float("inf"), "b": float("inf")}
        ends = {}
        for k in range(args.rounds):
            row = []
            for tag, (exe, p, x0) in programs.items():
                seconds, y_end = subprocess.run([exe, p, x0], check=True, capture_output=True, text=True).stdout.split()
                best[tag] = min(best[tag], float(seconds))
                ends[tag] = float(y_end)
                row.append(f"{tag} {float(seconds) * 1e3:.1f} ms")
            print(f"round {k + 1}: " + ", ".join(row))
    print(f"best: a {best['a'] * 1e3:.1f} ms, b {best['b'] * 1e3:.1f} ms, b/a = {best['b'] / best['a']:.3f}")
    print(f"y(20 s): a {ends['a']:.9f}, b {ends['b']:.9f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
