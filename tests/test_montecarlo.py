"""flexarm montecarlo: reproducible draws, identical rows whatever ran them, faults as rows, resume."""

import csv
import json

import numpy as np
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


def test_nominal_arm_gives_the_controller_its_arm_with_the_drawn_error(base):
    """montecarlo.nominal = 'arm': the same plants, starts and noise seeds as 'pinned'; the
    nominal model is the drawn arm (exactly, at nominal_error 0), or off by exp(eps z) with z
    from the sample's own stream (recomputed here from numpy, independently of the code); the
    unit-chain gain the designed preset derives from it (b = Kt K / (J1 J2 N L), worked from the
    values) follows; the C fast path declines it."""
    from flexarm_sym.simulation.c_backend import unsupported

    pinned = mc.draw(mc.study_base(base), 5)
    known = mc.draw(mc.study_base(base.replace({"montecarlo.nominal": "arm"})), 5)
    assert known.drawn == pinned.drawn and known.settings.arm == pinned.settings.arm
    assert known.settings.sensor.noise_seed == pinned.settings.sensor.noise_seed
    for name in mc.PERTURBED:
        assert getattr(known.settings.nominal, name.partition(".")[2]) == mc._get(known.settings, name)
    a = known.settings.arm
    b = a.Kt * a.K / (a.J1 * a.J2 * a.N * a.L)
    assert known.settings.controller.nominal_b == pytest.approx(b, rel=1e-14)
    assert known.settings.observer.input_gain == pytest.approx(b, rel=1e-14)
    assert base.controller.nominal_b != pytest.approx(b, rel=1e-6)  # the drawn arm's gain is not the configured one
    eps = 0.01
    off = mc.draw(mc.study_base(base.replace({"montecarlo.nominal": "arm", "montecarlo.nominal_error": eps})), 5)
    z = np.random.default_rng([base.montecarlo.seed, 5, 1]).standard_normal(len(mc.PERTURBED))
    for name, zk in zip(mc.PERTURBED, z):
        ratio = getattr(off.settings.nominal, name.partition(".")[2]) / mc._get(off.settings, name)
        assert ratio == pytest.approx(np.exp(eps * zk), rel=1e-14)
    assert "montecarlo.nominal = 'arm'" in unsupported(known.settings)
    assert unsupported(pinned.settings) is None
    with pytest.raises(fa.SettingsError, match="montecarlo.nominal_error = 0.1: must be 0 unless"):
        base.replace({"montecarlo.nominal_error": 0.1})
    with pytest.raises(fa.SettingsError, match="montecarlo.nominal"):
        base.replace({"montecarlo.nominal": "learned"})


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
    # the rate and its counts from the rows themselves (none is an error row here)
    tracks = sum(r["tracks"] == "true" for r in rows)
    assert summary["n"] == summary["n_with_verdict"] == 12 and summary["errors"] == 0
    assert summary["tracks"] == tracks and summary["success_rate"] == tracks / 12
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


def test_the_effort_columns_are_simulate_summary_numbers(base):
    """Each sample's effort columns are summary.json's steady_effort and startup_peak_v of the
    same run (simulate on the sample's drawn settings, so u* is the drawn arm's): one
    definition of each number, whichever command reports it."""
    from flexarm_sym.simulation.simulation import simulate
    from flexarm_sym.simulation.summary import reference_voltage, summarise

    b = mc.study_base(base)
    row = mc.run_sample(b, 0)[0]
    s = summarise(simulate(mc.draw(b, 0).settings))
    se = s["steady_effort"]
    assert (row["steady_max_abs_v"], row["steady_max_ratio"]) == (se["max_abs_v"], se["max_ratio"])
    assert (row["steady_total_variation_v"], row["steady_total_variation_ratio"]) == (
        se["total_variation_v"],
        se["total_variation_ratio"],
    )
    assert row["startup_peak_v"] == s["startup_peak_v"] and row["steady_max_ratio"] > 0
    # the yardstick is the drawn arm's u*, not the nominal one's
    t = np.arange(int(round(6.0 / b.simulation.dt_out)) + 1) * b.simulation.dt_out
    late = t >= 5.0
    drawn_u = np.max(np.abs(reference_voltage(mc.draw(b, 0).settings, t[late])))
    nominal_u = np.max(np.abs(reference_voltage(b, t[late])))
    assert row["steady_max_ratio"] == pytest.approx(row["steady_max_abs_v"] / drawn_u, rel=1e-12)
    assert abs(drawn_u / nominal_u - 1) > 1e-3


def test_a_study_begun_before_the_effort_columns_resumes_in_its_own_columns(base, tmp_path):
    """A samples.csv without the effort columns (an older version's) is still read (the effort
    values None), and --resume completes its study in those columns: the kept rows byte for
    byte, the new ones without effort values, no mixed file."""
    short = base.replace({"montecarlo.n": 3})
    full = mc.run_study(short, tmp_path / "full", workers=1)
    assert full.summary["effort_of_tracking_arms"]["steady_max_ratio"]["n"] == full.summary["tracks"]
    ok = [r for r in full.rows if r["tracks"]]
    ratios = [r["steady_max_ratio"] for r in ok]
    assert full.summary["effort_of_tracking_arms"]["steady_max_ratio"]["p50"] == pytest.approx(np.median(ratios))
    old = tmp_path / "old"
    old.mkdir()
    (old / "study.json").write_text(json.dumps(mc._config(mc.study_base(short), mc.LEGACY_COLUMNS)))
    kept = mc.rows_to_csv(full.rows[:2], mc.LEGACY_COLUMNS)
    (old / "samples.csv").write_text(kept)
    assert all(r[k] is None for r in mc.read_samples(old / "samples.csv") for k in mc.EFFORT)
    resumed = mc.run_study(short, old, workers=1, resume=True)
    text = (old / "samples.csv").read_text()
    assert resumed.complete and text.startswith(kept) and text == mc.rows_to_csv(full.rows, mc.LEGACY_COLUMNS)
    assert json.loads((old / "study.json").read_text())["columns"] == list(mc.LEGACY_COLUMNS)
    assert resumed.summary["percentiles"]["startup_peak_v"] == {"n": 0}
    assert resumed.summary["tracks"] == full.summary["tracks"]


def _committed(name="spread0.2"):
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "scripts" / "montecarlo" / name
    return folder, list(csv.DictReader((folder / "samples.csv").read_text().splitlines()))


def test_correlations_and_the_input_gain_split_match_an_independent_computation(tmp_path):
    """The committed study at +-20 % (1000 samples): the correlations with failure and the
    b/b_nominal split, computed here from samples.csv with numpy and scipy alone, against
    summarise_study; and the README's numbers (44 % of the arms with b below the nominal fail,
    0.6 % of the others)."""
    import numpy as np
    from scipy import stats

    folder, raw = _committed()
    config = tmp_path / "study.toml"
    config.write_text(json.loads((folder / "study.json").read_text())["settings_toml"])
    base = mc.study_base(fa.load_settings(config))
    summary = mc.summarise_study(mc.read_samples(folder / "samples.csv"), base)
    col = {k: np.array([float(r[k]) for r in raw]) for k in mc.PERTURBED}
    fail = np.array([r["tracks"] != "true" for r in raw], float)
    assert all(r["status"] != "error" for r in raw) and summary["n_with_verdict"] == 1000
    # b = Kt K / (J1 J2 N L) in numbers: Table 1 gives Kt K = 200, J1 J2 N L = 250 000
    assert (base.arm.Kt, base.arm.K, base.arm.J1, base.arm.J2, base.arm.N, base.arm.L) == (10, 20, 50, 50, 1, 100)
    b = col["arm.Kt"] * col["arm.K"] / (col["arm.J1"] * col["arm.J2"] * 1.0 * col["arm.L"]) / (200 / 250_000)
    bm = b * (col["dead_zone.m_r"] + col["dead_zone.m_l"]) / 2  # the nominal slopes are 1
    expected = {name: stats.pearsonr(x, fail)[0] for name, x in col.items()}
    expected |= {"b/b_nominal": stats.pearsonr(b, fail)[0], "b m/(b m)_nominal": stats.pearsonr(bm, fail)[0]}
    got = summary["correlation_with_failure"]
    assert set(got) == set(expected)
    for name, r in expected.items():
        assert got[name] == pytest.approx(r, abs=1e-12), name
    drawn = sorted(mc.PERTURBED, key=lambda k: -abs(expected[k]))
    assert summary["most_correlated_with_failure"] == drawn[0] == "arm.Kt"
    split = summary["failure_rate_by_input_gain"]
    for label, mask in (("b < b_nominal", b < 1), ("b >= b_nominal", b >= 1), ("b < 0.8 b_nominal", b < 0.8)):
        assert split[label]["n"] == int(mask.sum()) and split[label]["failures"] == int(fail[mask].sum()), label
    # the README's sentence, from the file alone
    assert (int(fail[b < 1].sum()), int((b < 1).sum())) == (212, 479) and round(100 * fail[b < 1].mean()) == 44
    assert (int(fail[b >= 1].sum()), int((b >= 1).sum())) == (3, 521) and round(100 * fail[b >= 1].mean(), 1) == 0.6


def test_error_rows_are_no_verdict_and_the_command_says_so(base, tmp_path, capsys):
    """Samples that time out have no verdict: the rate is over the samples with one (None when
    none has), the errors are counted beside it, and the command exits 4."""
    rows = [
        {"index": 0, "status": "ok", "tracks": True},
        {"index": 1, "status": "error", "tracks": False},
        {"index": 2, "status": "diverged", "tracks": False},
        {"index": 3, "status": "ok", "tracks": True},
    ]
    filled = [
        r | {k: 1.0 for k in (*mc.PERTURBED, mc.SIGN, *mc.X0)} | {m: None for m in mc.METRICS} | {"message": ""}
        for r in rows
    ]
    sm = mc.summarise_study(filled, mc.study_base(base))
    assert (sm["n"], sm["n_with_verdict"], sm["errors"], sm["tracks"]) == (4, 3, 1, 2)
    assert sm["success_rate"] == 2 / 3 and sm["success_rate_wilson_95"] == list(mc.wilson_interval(2, 3))
    none = mc.summarise_study([r for r in filled if r["status"] == "error"], mc.study_base(base))
    assert none["success_rate"] is None and none["success_rate_wilson_95"] is None and none["errors"] == 1
    rc = main(
        [
            "montecarlo",
            "--set",
            "preset=designed",
            "--n",
            "2",
            "--timeout-per-sample",
            "1e-3",
            "--out",
            str(tmp_path / "t"),
        ]
    )
    captured = capsys.readouterr()
    assert rc == 4 and "no sample has a verdict" in captured.out and "2 of 2 samples are error rows" in captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "2 of 2 samples raised or ran out of time" in err[0]
    assert json.loads((tmp_path / "t" / "summary.json").read_text())["success_rate"] is None


def test_a_study_folder_holds_one_study(base, tmp_path, capsys, monkeypatch):
    """A second writer is refused while a study holds the folder; a new study into a folder
    that holds another is refused unless --overwrite, which leaves nothing of the old one; an
    interrupted study leaves no summary.json or figure of an older samples.csv."""
    from flexarm_sym.outputs import folder_lock

    short = base.replace({"montecarlo.n": 2, "simulation.t_final": 0.5})
    out = tmp_path / "study"
    mc.run_study(short, out)
    assert (out / "summary.json").exists() and (out / "hist_rms_error.png").exists()
    with folder_lock(out):  # as if another study were running into it
        with pytest.raises(fa.SettingsError, match="another flexarm run \\(pid \\d+\\) is writing into this folder"):
            mc.run_study(short, out, resume=True)
    other = short.replace({"montecarlo.seed": 99})
    args = ["montecarlo", "--set", "preset=designed", "--n", "2", "--seed", "99", "--out", str(out)]
    args += ["--set", "simulation.t_final=0.5", "--set", "montecarlo.spread=0.2"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another study (study.json" in err[0] and "--overwrite" in err[0]
    before = (out / "samples.csv").read_bytes()
    assert mc.read_samples(out / "samples.csv")[0]["arm.J1"] == mc.draw(mc.study_base(short), 0).drawn["arm.J1"]

    real = mc.run_sample

    def stop_after_one(b, i):
        if i == 1:
            raise KeyboardInterrupt
        return real(b, i)

    monkeypatch.setattr(mc.samples, "run_sample", stop_after_one)  # where _timed_sample looks it up
    with pytest.raises(KeyboardInterrupt):
        mc.run_study(other, out, overwrite=True)
    # the new study's record and rows, and nothing of the old study's
    assert json.loads((out / "study.json").read_text()) == mc._config(mc.study_base(other))
    assert (out / "samples.csv").read_bytes() != before and len(mc.read_samples(out / "samples.csv")) == 1
    assert not (out / "summary.json").exists() and not list(out.glob("*.png"))
    monkeypatch.setattr(mc.samples, "run_sample", real)
    done = mc.run_study(other, out, resume=True)
    assert done.complete and json.loads((out / "summary.json").read_text())["seed"] == 99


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
    judged = [r for r in study.rows if r["status"] != "error"]
    assert study.summary["errors"] == 1 and study.summary["n_with_verdict"] == 5
    assert study.summary["success_rate"] == sum(r["tracks"] for r in judged) / 5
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


def _as_begun_before(folder, line):
    """study.json as a version without the setting written ``line`` in settings.toml wrote it."""
    record = json.loads((folder / "study.json").read_text())
    assert record["settings_toml"].count(f"\n{line}\n") == 1
    record["settings_toml"] = record["settings_toml"].replace(f"\n{line}\n", "\n")
    (folder / "study.json").write_text(json.dumps(record))


def test_a_study_begun_before_a_setting_was_added_resumes_with_its_default(base, tmp_path):
    """A study.json written before montecarlo.c_method existed (its settings without it) resumes
    with the same settings, the new one at its default; a setting that differs is still refused."""
    short = base.replace({"montecarlo.n": 2})
    study = mc.run_study(short, tmp_path, workers=1)
    _as_begun_before(tmp_path, 'c_method = "adams"')
    again = mc.run_study(short, tmp_path, workers=1, resume=True)
    assert again.complete and again.rows == study.rows
    assert 'c_method = "adams"' in json.loads((tmp_path / "study.json").read_text())["settings_toml"]
    _as_begun_before(tmp_path, 'c_method = "adams"')
    with pytest.raises(fa.SettingsError, match="the settings differ"):
        mc.run_study(short.replace({"montecarlo.spread": 0.1}), tmp_path, workers=1, resume=True)
    with pytest.raises(fa.SettingsError, match="the settings differ"):
        mc.run_study(short.replace({"montecarlo.c_method": "dop853"}), tmp_path, workers=1, resume=True)
