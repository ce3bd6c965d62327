#!/usr/bin/env bash
# CI: the user's path from a wheel to a C project for their own arm (issue 21 item 5). Builds
# the wheel, installs it into a fresh virtual environment, and in an empty folder outside the
# repository writes the C for a non-preset arm (the designed controller on an arm with
# J1 = 40 and K = 18), builds and tests it with make, validates it against the Python model
# runs reproduce and a Monte Carlo study on the C fast path, and fits the nominal model of a
# bench arm to a probe (flexarm identify) and simulates with it. Run by .ci/run; each step's time goes to stderr.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
step() {
    local start=$SECONDS
    echo "+ $*" >&2
    "$@"
    echo "  ($((SECONDS - start)) s)" >&2
}
step python -m pip wheel --quiet --no-deps -w "$work/dist" "$repo"
step python -m venv "$work/venv"
step "$work/venv/bin/python" -m pip install --quiet "$work"/dist/flexarm_sym-*.whl
mkdir "$work/user"
cd "$work/user"
cat > myarm.toml <<'TOML'
preset = "designed"

[arm]
J1 = 40.0
K = 18.0
TOML
flexarm="$work/venv/bin/flexarm"
step "$flexarm" codegen --config myarm.toml --name myarm --specialize --out gen
step make -C gen -s test
step "$flexarm" validate-c --src gen
step "$flexarm" reproduce --out rep
test -s rep/report.md
# the C fast path's driver (codegen/flexarm_mc.c) is package data: a study on it from the wheel
step "$flexarm" montecarlo --config myarm.toml --n 4 --workers 2 --backend c --set simulation.t_final=6 --out mc
grep -q '"backend": "c"' mc/summary.json
# the bench workflow from the wheel: fit the nominal model to a (simulated) probe, refit its record, use it
cat > bench.toml <<'TOML'
preset = "deployable"

[arm]
K = 24.0

[nominal]
K = 20.0
TOML
step "$flexarm" identify --config bench.toml --out id
step "$flexarm" identify --config bench.toml --record id/probe.csv --out id2
cmp id/identified.toml id2/identified.toml
step "$flexarm" simulate --config id/identified.toml --set simulation.t_final=6 --out run
echo "user path: wheel, codegen --config, make test, validate-c --src, reproduce, montecarlo --backend c, identify: passed" >&2
