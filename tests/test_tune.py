"""``flexarm tune`` (analysis/tune.py): the search's bookkeeping, its objective, determinism and resume.

The objective is checked against the run's own numbers recomputed here with numpy; the
determinism against a second study (another folder, other workers); resume against the
study run in one go. Quick studies (3 scenarios of 10 s, a few trials) keep this to seconds.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.analysis import tune
from flexarm_sym.errors import SettingsError
from flexarm_sym.settings import load_settings, settings_hash


@pytest.mark.parametrize("preset", ["designed", "deployable"])
def test_search_starts_at_the_settings(preset):
    """candidate(base, base_params(base)) is base itself: trial 0 of a study is the starting design."""
    base = fa.preset(preset)
    dims = tune.space(base)
    assert settings_hash(tune.candidate(base, tune.base_params(base, dims))) == settings_hash(base)


def test_space_keeps_and_refuses():
    base = fa.preset("designed")
    names = [d.name for d in tune.space(base, keep=["law", "prior"])]
    assert "law" not in names and "prior" not in names and "c" in names
    assert "identification_scale" not in names  # the identifier is off in designed
    assert "identification_scale" in [d.name for d in tune.space(fa.preset("robust"))]
    with pytest.raises(SettingsError, match="--keep 'gain'"):
        tune.space(base, keep=["gain"])


def test_scenarios_of_the_full_set():
    names = [sc.name for sc in tune.scenarios(fa.preset("robust"), quick=False, spread=0.2, n_arms=3)]
    assert names == ["nominal", "moving", "arm0", "arm1", "arm2", "reversed"]
    moving = tune.scenarios(fa.preset("designed"), quick=False, spread=0.2, n_arms=1)[1]
    assert moving.changes["initial.x"][1] == pytest.approx(fa.preset("designed").initial.x[1] + tune.MOVING_SPEED)


def test_score_is_the_targets_recomputed():
    """The score of the deployable preset's nominal scenario from its own run's e and v (numpy)."""
    from flexarm_sym.simulation.summary import reference_voltage

    s = fa.preset("deployable").replace({"simulation.t_final": 10.0})
    got = tune.scenario_score(s)
    r = fa.simulate(s)
    n = r.n_grid
    late = r.t[:n] >= 5.0
    e = r.X[:n, 0][late] - r.signals["y_r"][:n][late]
    rms, mx = math.sqrt(float(np.mean(e**2))), float(np.max(np.abs(e)))
    ratio = float(np.max(np.abs(r.signals["v"][:n][late]))) / float(np.max(np.abs(reference_voltage(s, r.t[:n][late]))))
    q = max(rms / 0.02, mx / 0.05)
    want = math.log10(1 + 9 * q) + (0 if rms <= 0.02 and mx <= 0.05 else 2) + min(0.25 * max(0.0, ratio - 2), 2)
    assert got["verdict"] == "track"
    assert got["score"] == pytest.approx(want, rel=1e-12)


def _run(out, trials, workers=1, resume=False):
    return tune.run_tune(
        fa.preset("deployable"), out, trials=trials, seed=3, workers=workers, resume=resume, quick=True, batch=2
    )


@pytest.fixture(scope="module")
def one_go(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "one"
    return _run(out, 3), out


def test_study_writes_its_files(one_go):
    r, out = one_go
    assert {p.name for p in r.files} == {"trials.csv", "best.toml", "summary.json", "convergence.png"}
    rows = (out / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and rows[0].startswith("trial,objective,law,prior")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_trials"] == 3 and summary["best_objective"] == pytest.approx(r.best_objective)
    objectives = [float(line.split(",")[1]) for line in rows[1:]]
    assert summary["best_objective"] == pytest.approx(min(objectives))
    # trial 0 is the starting settings, so the best is never worse than the baseline
    assert objectives[0] == pytest.approx(summary["baseline_objective"], rel=1e-12)
    best = load_settings(out / "best.toml")
    assert settings_hash(best) == summary["best_settings_sha256"]


def test_study_is_the_same_whatever_runs_it(one_go, tmp_path):
    """The same seed gives the same trials with two worker processes (batches, not workers)."""
    _, out = one_go
    _run(tmp_path / "two", 3, workers=2)
    assert (tmp_path / "two" / "trials.csv").read_bytes() == (out / "trials.csv").read_bytes()


def test_resume_keeps_the_finished_rows(one_go, tmp_path):
    _, out = one_go
    _run(tmp_path / "r", 2)
    first = (tmp_path / "r" / "trials.csv").read_bytes()
    _run(tmp_path / "r", 3, resume=True)
    final = (tmp_path / "r" / "trials.csv").read_bytes()
    assert final.startswith(first) and final == (out / "trials.csv").read_bytes()


def test_refuses_a_second_study_and_a_resume_of_nothing(one_go, tmp_path):
    _, out = one_go
    with pytest.raises(SettingsError, match="holds another tune study"):
        _run(out, 3)
    with pytest.raises(SettingsError, match="holds no tune study"):
        _run(tmp_path / "empty", 3, resume=True)
    with pytest.raises(SettingsError, match="--trials 0"):
        _run(tmp_path / "zero", 0)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--trials", "0", "--seed", "1"], "--trials 0"),
        (["--trials", "2", "--seed", "-1"], "--seed -1"),
        (["--trials", "2", "--seed", "1", "--keep", "gain"], "--keep 'gain'"),
        (["--trials", "2", "--seed", "1", "--workers", "0"], "--workers 0"),
        (["--trials", "2", "--seed", "1", "--spread", "1.5"], "--spread 1.5"),
    ],
)
def test_cli_bad_input_is_one_line(argv, named, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "flexarm_sym.cli", "tune", "--quick", "--out", str(tmp_path / "o"), *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in proc.stderr


def test_the_deployable_preset_is_the_committed_tunes_best():
    """The preset is what the committed study found (scripts/tune/deployable/best.toml), and its
    provenance names that study's command, trial and objective."""
    from pathlib import Path

    from flexarm_sym.settings import DEPLOYABLE_PROVENANCE

    root = Path(__file__).resolve().parents[1] / "scripts" / "tune" / "deployable"
    summary = json.loads((root / "summary.json").read_text())
    # best.toml is the file the study wrote (its hash is of that text), and the preset is the
    # settings it holds; compared as settings, not as text, since fields added to the schema
    # later (with their defaults) change the text of the same settings
    text = (root / "best.toml").read_text()
    assert hashlib.sha256(text.encode()).hexdigest() == summary["best_settings_sha256"]
    assert fa.preset("deployable") == load_settings(root / "best.toml")
    assert DEPLOYABLE_PROVENANCE["command"] == summary["command"]
    assert DEPLOYABLE_PROVENANCE["trial"] == summary["best_trial"]
    assert DEPLOYABLE_PROVENANCE["objective"] == summary["best_objective"]
    rows = (root / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + summary["n_trials"]
