"""flexarm montecarlo: reproducible draws, identical rows whatever ran them, faults as rows, resume."""

import csv
import json

import pytest

import flexarm_sym as fa
from flexarm_sym.cli import main
from flexarm_sym.simulation import montecarlo as mc

SHORT = {"montecarlo.n": 12, "montecarlo.spread": 0.2, "montecarlo.seed": 7, "simulation.t_final": 6.0}


@pytest.fixture(scope="module")
def base():
    return fa.designed_settings().replace(SHORT)


def test_draws_depend_only_on_seed_and_index(base):
    b = mc.study_base(base)
    a3, again = mc.draw(b, 3), mc.draw(b, 3)
    assert a3.drawn == again.drawn and a3.settings == again.settings
    assert mc.draw(b, 4).drawn != a3.drawn
    for name in mc.PERTURBED:
        nominal = mc._get(b, name)
        assert abs(a3.drawn[name] / nominal - 1) <= 0.2
    # the controller keeps the configured plant as its nominal model
    assert a3.settings.nominal == b.nominal and a3.settings.nominal.K == base.arm.K
    # a disturbance switched on does not change the plants drawn
    flipped = mc.study_base(base.replace({"montecarlo.sign_flip_share": 1.0, "montecarlo.x0_spread": [0.01] * 5}))
    d = mc.draw(flipped, 3)
    assert all(d.drawn[k] == a3.drawn[k] for k in mc.PERTURBED)
    assert d.drawn["arm.input_gain_sign"] == -1.0 and d.drawn["initial.x[0]"] != base.initial.x[0]
    assert d.settings.initial.xhat == base.initial.xhat  # the controller's belief of x(0) stays
    with pytest.raises(fa.SettingsError, match="--sample 12: must be a sample index in \\[0, montecarlo.n = 12\\)"):
        mc.draw(b, 12)


def test_rows_are_byte_identical_serially_in_processes_and_on_a_dask_cluster(base, tmp_path):
    serial = mc.run_study(base, tmp_path / "serial", workers=1)
    procs = mc.run_study(base, tmp_path / "procs", workers=2)
    dask = mc.run_study(base, tmp_path / "dask", workers=2, scheduler="local")
    text = (tmp_path / "serial" / "samples.csv").read_bytes()
    assert text == (tmp_path / "procs" / "samples.csv").read_bytes() == (tmp_path / "dask" / "samples.csv").read_bytes()
    assert serial.complete and procs.complete and dask.complete and len(serial.rows) == 12
    rows = list(csv.DictReader(text.decode().splitlines()))
    assert [int(r["index"]) for r in rows] == list(range(12)) and set(rows[0]) == set(mc.COLUMNS)
    summary = json.loads((tmp_path / "serial" / "summary.json").read_text())
    k, n = summary["tracks"], summary["n"]
    lo, hi = summary["success_rate_wilson_95"]
    assert (
        n == 12 and lo <= k / n <= hi and summary["most_correlated_with_failure"] in summary["correlation_with_failure"]
    )
    assert summary["flexarm_sym_version"] == fa.__version__
    assert summary["settings_sha256"] == fa.settings.settings_hash(mc.study_base(base))
    for name in ("hist_rms_error.png", "hist_max_abs_v.png", "samples.csv", "timings.csv"):
        assert (tmp_path / "serial" / name).stat().st_size > 0


def test_one_sample_rerun_alone_gives_its_row(base, tmp_path, capsys):
    study = mc.run_study(base.replace({"montecarlo.n": 3}), tmp_path, workers=1)
    rc = main(
        [
            "montecarlo",
            "--set",
            "preset=designed",
            *[f"--set={k}={v}" for k, v in SHORT.items()],
            "--sample",
            "2",
            "--out",
            str(tmp_path / "one"),
        ]
    )
    assert rc == 0
    row = json.loads(capsys.readouterr().out)
    expected = mc.run_sample(mc.study_base(base), 2)[0]
    assert {k: row[k] for k in mc.COLUMNS} == expected
    assert study.rows[2] == mc.read_samples(tmp_path / "samples.csv")[2]


def test_resume_completes_an_interrupted_study_without_redoing_rows(base, tmp_path):
    full = mc.run_study(base, tmp_path / "full", workers=1)
    part = tmp_path / "part"
    mc.run_study(base.replace({}), part, workers=1)
    lines = (part / "samples.csv").read_text().splitlines(keepends=True)
    (part / "samples.csv").write_text("".join(lines[:6]))  # as if stopped after 5 rows
    before = (part / "timings.csv").read_text().splitlines()[1:6]
    resumed = mc.run_study(base, part, workers=1, resume=True)
    assert resumed.complete
    assert (part / "samples.csv").read_bytes() == (tmp_path / "full" / "samples.csv").read_bytes()
    assert (part / "timings.csv").read_text().splitlines()[1:6] == before  # the 5 kept rows were not redone
    assert full.summary["tracks"] == resumed.summary["tracks"]
    with pytest.raises(fa.SettingsError, match="--resume: the settings differ"):
        mc.run_study(base.replace({"montecarlo.seed": 8}), part, resume=True)


def test_a_failing_or_slow_sample_is_an_error_row_never_a_lost_one(base, tmp_path, monkeypatch):
    import flexarm_sym.simulation.simulation as simulation

    real = simulation.simulate

    def flaky(settings, **kw):
        if settings.arm.J1 == mc.draw(mc.study_base(base), 4).settings.arm.J1:
            raise ValueError("boom")
        return real(settings, **kw)

    monkeypatch.setattr(simulation, "simulate", flaky)
    study = mc.run_study(base.replace({"montecarlo.n": 6}), tmp_path / "a", workers=1)
    bad = [r for r in study.rows if r["status"] == "error"]
    assert [r["index"] for r in bad] == [4] and bad[0]["message"] == "ValueError: boom" and len(study.rows) == 6
    monkeypatch.setattr(simulation, "simulate", real)
    slow = mc.run_study(base.replace({"montecarlo.n": 2, "montecarlo.timeout_per_sample": 1e-3}), tmp_path / "b")
    assert all(r["status"] == "error" and r["message"].startswith("TimeoutError") for r in slow.rows)


def test_cli_answers_bad_study_arguments_in_one_line(tmp_path, capsys):
    for args, needle in (
        (["--n", "0"], "montecarlo.n = 0"),
        (["--spread", "1.5"], "montecarlo.spread = 1.5"),
        (["--workers", "0"], "--workers 0"),
        (["--sample", "-1"], "--sample -1"),
        (["--resume"], "--resume"),
    ):
        rc = main(["montecarlo", "--set", "preset=designed", *args, "--out", str(tmp_path / "x")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and needle in err[0], (args, err)


def test_quick_variant_of_the_committed_study_gives_its_first_fifty_rows(tmp_path):
    """The committed study (scripts/montecarlo/spread0.2, 1000 samples of the designed preset at
    ±20 %, 20 s) rerun on its first 50 samples: a sample is drawn from (seed, index) alone, so
    each must get the committed verdict (44 track, 6 do not). The verdicts are compared, not
    the bytes: another machine's libm may move the last digits. Among these 50 no verdict is
    near the 0.02-rad threshold (the tracking ones reach at most 0.0155 rad, the failing ones at
    least 30 rad), so rounding cannot flip one. The tracking samples' RMS e is compared to 1e-5 rad:
    a last-bit change elsewhere can move cvodes's steps, and the error that leaves is the solver's
    own, 2.9e-7 rad on the designed run (--verify, docs/simulation.md); 1e-5 is 30 times that."""
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "scripts" / "montecarlo" / "spread0.2"
    config = tmp_path / "study.toml"
    config.write_text(json.loads((folder / "study.json").read_text())["settings_toml"])
    settings = fa.load_settings(config).replace({"montecarlo.n": 50})
    study = mc.run_study(settings, tmp_path / "quick", workers=2)
    committed = mc.read_samples(folder / "samples.csv")[:50]
    assert study.complete and [r["index"] for r in study.rows] == [r["index"] for r in committed]
    for new, old in zip(study.rows, committed):
        assert (new["status"], new["tracks"]) == (old["status"], old["tracks"]), new["index"]
        if old["tracks"]:
            assert new["rms_error"] == pytest.approx(old["rms_error"], abs=1e-5)
    assert sum(r["tracks"] for r in study.rows) == 44
