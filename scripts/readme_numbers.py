"""Write the numbers the README and docs quote from committed result files into them.

python scripts/readme_numbers.py          # rewrite the pages that are stale
python scripts/readme_numbers.py --check  # exit 1 if any is (what tests/test_docs.py checks)

Each number stands between <!--n:key--> and <!--/n--> (invisible in the rendered page);
the keys and their files are in flexarm_sym/report/numbers.py.
"""

import argparse
import sys

from flexarm_sym.report.numbers import update

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is stale")
    args = parser.parse_args()
    changed = update(write=not args.check)
    for rel in changed:
        print(("stale: " if args.check else "wrote ") + rel)
    sys.exit(1 if args.check and changed else 0)
