"""examples/: each script runs as a user runs it (in an empty folder, matplotlib's Agg backend)
at its quick size (FLEXARM_EXAMPLE_QUICK=1) and writes what it says it writes."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

# example -> the files it must write (in its working folder)
OUTPUTS = {
    "design_certificate.py": ["design_certificate.md"],
    "simulate.py": ["simulate.png"],
    "own_arm_c.py": ["own_arm.toml", "own_arm_sil.png", "own_arm_c/params_own_arm.txt", "own_arm_c/trace.csv"],
    "montecarlo.py": ["montecarlo.png", "montecarlo.md", "montecarlo/samples.csv", "montecarlo/summary.json"],
    "python_control.py": ["python_control.png"],
}
PNG = b"\x89PNG\r\n\x1a\n"


def test_every_example_is_tested_and_documented():
    """Each script of examples/ is in OUTPUTS, and docs/examples.md includes it and shows its output."""
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(OUTPUTS)
    page = (ROOT / "docs" / "examples.md").read_text()
    for name in OUTPUTS:
        assert f'--8<-- "examples/{name}"' in page, f"docs/examples.md does not include examples/{name}"


@pytest.mark.parametrize("name", sorted(OUTPUTS))
def test_example_has_the_preset_switch(name):
    """One module-level PRESET = "..." near the top, which the lead switches to another preset."""
    text = (EXAMPLES / name).read_text()
    assert len(re.findall(r'^PRESET = "\w+"', text, flags=re.M)) == 1, f"{name}: no single PRESET constant"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(OUTPUTS))
def test_example_runs(name, tmp_path):
    if name == "own_arm_c.py" and shutil.which("gcc") is None:
        pytest.skip("own_arm_c.py compiles C: gcc not found")
    env = {**os.environ, "MPLBACKEND": "Agg", "FLEXARM_EXAMPLE_QUICK": "1"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    for out in OUTPUTS[name]:
        path = tmp_path / out
        assert path.is_file() and path.stat().st_size > 0, f"{name} did not write {out}"
        if out.endswith(".png"):
            assert path.read_bytes()[:8] == PNG, f"{name}: {out} is not a PNG"
        if out.endswith(".md"):
            assert path.read_text().count("\n|") >= 2, f"{name}: {out} has no table"
