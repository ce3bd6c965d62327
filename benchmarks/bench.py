"""flexarm bench as a script: the table on stdout, the JSON report under results/ with --save."""

import argparse
import sys

from results_file import save

from flexarm_sym.outputs import to_json
from flexarm_sym.report.bench import format_table, main_log, run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1 s of the scenario instead of 20 s")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per contender (median; >= 3)")
    parser.add_argument("--save", action="store_true", help="write results/<date>-<host>-bench.json")
    args = parser.parse_args()
    report = run(quick=args.quick, repeat=args.repeat, log=main_log if sys.stderr.isatty() else None)
    print(format_table(report))
    if args.save:
        save(to_json(report.to_dict()), "bench-quick" if args.quick else "bench")
    return 0


if __name__ == "__main__":
    sys.exit(main())
