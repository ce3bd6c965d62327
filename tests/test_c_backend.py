"""montecarlo --backend c: the C fast path's rows against the Python path's, within stated tolerances.

Tolerances (docs/montecarlo.md, *The C fast path*):

* the sampled loop runs the same Function as simulate's sampled march but for the folding of p
  (a different rounding): every metric within 1e-9 relative, the same statuses and verdicts;
  the effort columns (montecarlo.EFFORT: v's numbers from the C grid, u*'s yardsticks from
  summary.py) within 1e-12 relative (measured: 2e-15);
* the continuous loop is another integrator (montecarlo.c_method: Adams-Bashforth-Moulton by
  default, or Dormand-Prince 5(4), against cvodes, all at rtol 1e-6, atol 1e-8): DP54, compared
  with cvodes at rtol 1e-9, RMS and max |e| within 5e-6 rad,
  max |x5| within 2e-5 relative, the steady max |v| and total variation of v (and their
  ratios to u*'s) within 5e-5 relative (measured: 1.8e-5; the default cvodes 0.9 % off in chunks
  of 250, 1.2e-4 in growing ones),
  the other metrics within 1e-6 relative (zeta, ~2e-6 at the end, within 1e-10 absolute)
  on the samples tested here (Adams: the same on e, max |x5| within 1e-4, the steady max |v|
  within 1e-4 and the total variation of v within 3e-3 relative, CONTINUOUS_TOLERANCES; DP54
  closer to that cvodes than the default cvodes is, Adams on the steady max |v| only,
  BEATS_THE_DEFAULT); against the default cvodes the same statuses and verdicts. On the 400 samples of
  the designed study (docs/montecarlo.md) the verdicts were all the same, and on the three
  samples where the two paths' max |e| differed most (up to 1.1e-3 rad) the C was within
  4e-5 rad of cvodes at rtol 1e-9 and the default cvodes within 1.1e-3.
"""

import json
import math

import numpy as np
import pytest

import flexarm_sym as fa
from flexarm_sym.cli import main
from flexarm_sym.simulation import c_backend as cb
from flexarm_sym.simulation import compiled
from flexarm_sym.simulation import montecarlo as mc

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")

SHORT = {"montecarlo.n": 6, "montecarlo.spread": 0.2, "montecarlo.seed": 7, "simulation.t_final": 6.0}


def c_rows(base, indices, threads=1):
    rows = cb.sample_rows(base, indices, threads)
    assert rows is not None
    return [r for r, _, _ in rows]


def close(a, b, rel, abs_=0.0):
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_)


@pytest.fixture(scope="module")
def designed():
    return mc.study_base(fa.designed_settings().replace(SHORT))


# Per montecarlo.c_method: (max |x5|, steady max |v| and its ratio, total variation of v and its ratio),
# relative to cvodes at rtol 1e-9 on samples 0 and 2. Measured: dp54 6.4e-6, 1.8e-5, 1.5e-5; adams
# 4.9e-5, 3.4e-5, 1.1e-3 (its dense output on the 1-ms grid is smooth to less than DP54's, and the loop's
# dv/dX of ~1e9 V/rad sums that into the total variation of v). The default cvodes of the Python path,
# in chunks that grow to 4 000 intervals (27139f4), is 4.4e-6-1.1e-4, 1.1e-4 and 7.0e-6-8.0e-5 off (it
# was 1.4e-3, 8.9e-3 and 6.8e-3 in chunks of 250): DP54 must beat it on all of them, Adams on the steady
# max |v| (and its ratio) only, BEATS_THE_DEFAULT.
CONTINUOUS_TOLERANCES = {"dp54": (2e-5, 5e-5, 5e-5), "adams": (1e-4, 1e-4, 3e-3)}
BEATS_THE_DEFAULT = {"dp54": ("max_abs_x5", *mc.EFFORT[:4]), "adams": ("steady_max_abs_v", "steady_max_ratio")}


@pytest.mark.parametrize("method", sorted(CONTINUOUS_TOLERANCES))
def test_continuous_rows_match_a_tight_cvodes_and_the_default_verdicts(designed, method):
    x5_tol, v_tol, tv_tol = CONTINUOUS_TOLERANCES[method]
    designed = designed.replace({"montecarlo.c_method": method})
    rows = c_rows(designed, list(range(6)))
    python = [mc.run_sample(designed, i)[0] for i in range(6)]
    assert [(r["status"], r["tracks"]) for r in rows] == [(r["status"], r["tracks"]) for r in python]
    assert [r["message"] for r in rows] == [r["message"] for r in python]
    tight = designed.replace({"simulation.rtol": 1e-9, "simulation.atol": 1e-11})
    for i in (0, 2):  # two samples that track: the metrics are those of a well-posed run
        assert rows[i]["tracks"]
        ref = mc.run_sample(tight, i)[0]
        assert abs(rows[i]["rms_error"] - ref["rms_error"]) < 5e-6
        assert abs(rows[i]["max_abs_error"] - ref["max_abs_error"]) < 5e-6
        assert close(rows[i]["max_abs_x5"], ref["max_abs_x5"], x5_tol)
        for key in ("t_end", "max_abs_v", "zeta_final", "startup_peak_v"):
            assert close(rows[i][key], ref[key], 1e-6, 1e-10), key  # zeta ~2e-6: atol 1e-8 bounds it
        for key in mc.EFFORT[:4]:  # the steady effort: max |v|, TV of v, their ratios
            tol = tv_tol if "total_variation" in key else v_tol
            assert close(rows[i][key], ref[key], tol), (key, rows[i][key], ref[key])
        for key in BEATS_THE_DEFAULT[method]:  # closer to the tight cvodes than the Python path is
            assert abs(rows[i][key] - ref[key]) < abs(python[i][key] - ref[key]), (key, rows[i][key], python[i][key])
        assert {k: rows[i][k] for k in mc.COLUMNS[: 1 + len(mc.PERTURBED) + 6]} == {
            k: python[i][k] for k in mc.COLUMNS[: 1 + len(mc.PERTURBED) + 6]
        }


def test_sampled_rows_match_the_python_march(tmp_path):
    base = mc.study_base(fa.preset("deployable").replace(SHORT | {"montecarlo.n": 3}))
    rows = c_rows(base, [0, 1, 2], threads=2)
    for i, row in enumerate(rows):
        ref = mc.run_sample(base, i)[0]
        assert (row["status"], row["tracks"], row["message"]) == (ref["status"], ref["tracks"], ref["message"])
        for key in mc.METRICS:
            assert close(row[key], ref[key], 1e-9, 1e-12), (i, key, row[key], ref[key])
        for key in mc.EFFORT:  # the C's grid numbers with summary.py's yardsticks: the Python path's
            assert row[key] is not None and close(row[key], ref[key], 1e-12), (i, key, row[key], ref[key])


def test_a_diverging_sample_stops_where_simulate_stops(designed):
    base = designed.replace({"simulation.current_limit": 5.0, "montecarlo.n": 2})
    row = c_rows(base, [0])[0]
    ref = mc.run_sample(base, 0)[0]
    assert row["status"] == ref["status"] == "diverged" and not row["tracks"]
    t_c = float(row["message"].split("t = ")[1].split(" s")[0])
    t_py = float(ref["message"].split("t = ")[1].split(" s")[0])
    # both locate the exit to dt_out / 1000 (1e-6 s); the integrators differ by their errors
    assert abs(t_c - t_py) < 2e-5 and abs(row["t_end"] - ref["t_end"]) < 2e-5  # measured: 4e-6 s
    # the same limit (simulate may see it first by its quadrature, "between samples")
    assert "the current |x5|" in row["message"] and "the current |x5|" in ref["message"]


def test_rows_do_not_depend_on_the_threads(designed):
    one = cb.run_batch(designed, [0, 1, 2, 3], 1, cb.library(designed))
    three = cb.run_batch(designed, [0, 1, 2, 3], 3, cb.library(designed))
    assert np.array_equal(one[:, : cb.WALL_S], three[:, : cb.WALL_S])


def test_a_study_on_the_c_backend_is_recorded_as_such_and_resumes_only_so(designed, tmp_path, capsys):
    settings = fa.designed_settings().replace(SHORT | {"montecarlo.n": 4})
    study = mc.run_study(settings, tmp_path, workers=2, backend="c")
    assert study.complete and study.summary["backend"] == "c" and study.summary["scheduler"] == "threads"
    assert [r["index"] for r in mc.read_samples(tmp_path / "samples.csv")] == [0, 1, 2, 3]
    timings = (tmp_path / "timings.csv").read_text().splitlines()
    assert len(timings) == 5 and all(float(line.split(",")[1]) > 0 for line in timings[1:])
    with pytest.raises(fa.SettingsError, match="started with --backend c, not python; resume with --backend c"):
        mc.run_study(settings, tmp_path, resume=True)  # the Python path: another study
    again = mc.run_study(settings, tmp_path, resume=True, backend="c")
    assert again.rows == study.rows
    # --sample with --backend c reruns the row this study has (not the Python path's)
    args = ["montecarlo", "--set", "preset=designed", "--set", "simulation.t_final=6", "--n", "4"]
    args += ["--spread", "0.2", "--seed", "7", "--backend", "c", "--sample", "2"]
    capsys.readouterr()
    assert main(args) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["rms_error"] == study.rows[2]["rms_error"] and row["t_end"] == study.rows[2]["t_end"]
    assert study.summary["c_method"] == fa.Settings().montecarlo.c_method == "adams"


def test_c_method_picks_the_integrator_and_a_dask_cluster_runs_the_same_rows(tmp_path):
    """montecarlo.c_method = 'adams': the rows are those of the Adams library run directly (not the
    DP54 rows: another integrator's errors differ in their last digits), summary.json says which method
    ran; on a Dask LocalCluster of two workers (two tasks of DASK_CHUNK = 8 and 2 samples) samples.csv
    is byte for byte the in-process one (the same C on the same inputs)."""
    settings = fa.designed_settings().replace(SHORT | {"montecarlo.n": 10, "montecarlo.c_method": "adams"})
    here = mc.run_study(settings, tmp_path / "threads", workers=2, backend="c")
    assert here.complete and here.summary["backend"] == "c" and here.summary["c_method"] == "adams"
    base = mc.study_base(settings)
    direct = [r for r, _, _ in cb._rows(base, list(range(10)), 1, cb.library(base, method="adams"))]
    dp54 = [r for r, _, _ in cb._rows(base, list(range(10)), 1, cb.library(base, method="dp54"))]
    written = here.rows
    assert [r["rms_error"] for r in written] == [r["rms_error"] for r in direct]
    assert [r["rms_error"] for r in direct] != [r["rms_error"] for r in dp54]
    assert [(r["status"], r["tracks"]) for r in direct] == [(r["status"], r["tracks"]) for r in dp54]
    assert cb.DASK_CHUNK < 10  # two tasks, one on each worker
    on_dask = mc.run_study(settings, tmp_path / "dask", workers=2, scheduler="local", backend="c")
    assert on_dask.complete and on_dask.summary["scheduler"] == "local"
    assert on_dask.summary["backend"] == "c" and on_dask.summary["c_method"] == "adams"
    text = (tmp_path / "threads" / "samples.csv").read_bytes()
    assert (tmp_path / "dask" / "samples.csv").read_bytes() == text
    assert len((tmp_path / "dask" / "timings.csv").read_text().splitlines()) == 11


def test_without_a_compiler_or_support_it_says_so_and_the_python_path_runs(designed, tmp_path, monkeypatch, capsys):
    noisy = designed.replace({"sensor.noise_std": 1e-4})
    assert cb.sample_rows(noisy, [0], 1) is None
    assert "sensor noise" in capsys.readouterr().err
    monkeypatch.setattr(cb, "_LIBRARIES", {})
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    settings = fa.designed_settings().replace(SHORT | {"montecarlo.n": 1})
    study = mc.run_study(settings, tmp_path, backend="c")
    err = capsys.readouterr().err.strip().splitlines()
    # one line each (the Python path may add its own, once, if this process has not compiled its loop yet)
    assert err[:2] == [
        "flexarm: no C compiler found ($CC, gcc or cc) for --backend c",
        "flexarm: montecarlo runs on the Python path instead",
    ]
    assert all("VM instead" in line for line in err[2:])
    assert study.summary["backend"] == "python" and study.complete


def test_a_dask_worker_without_a_compiler_says_so_in_one_line(designed, monkeypatch):
    """c_on_dask's tasks on a worker that cannot build the library (run here, in process: the
    worker's code path) stop the study with one SettingsError naming the host and the fix."""
    from flexarm_sym.simulation.montecarlo.backends import c_on_dask, in_process

    monkeypatch.setattr(cb, "_LIBRARIES", {})
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    backend = c_on_dask(in_process(), designed, [0, 1], cb.DASK_CHUNK)
    assert backend.kind == "dask" and backend.engine == "c"
    with pytest.raises(fa.SettingsError, match="could not be built on the Dask worker on .*give that worker a C"):
        list(backend.as_completed([None, None]))


def test_tune_scores_on_the_c_path_are_the_python_paths():
    """tune --backend c: one library serves every trial (the design's entries of p are free); the
    sampled loop's scores agree to 1e-9, the continuous loop's to the integrators' difference."""
    from flexarm_sym.analysis import tune

    for name, tol in (("deployable", 1e-9), ("designed", 1e-3)):
        base = fa.preset(name)
        params = tune.base_params(base, tune.space(base))
        other = {k: v * 1.1 if isinstance(v, float) else v for k, v in params.items()}
        for p in (params, other):
            for sc in tune.scenarios(base, True, 0.2, 2):
                s = tune.scenario_settings(tune.candidate(base, p), sc, 0.2, 10.0)
                c, py = tune.scenario_score(s, "c"), tune.scenario_score(s, "python")
                assert c["verdict"] == py["verdict"], (name, sc.name)
                assert c["score"] == pytest.approx(py["score"], rel=tol, abs=tol), (name, sc.name)
        assert len({k for k in cb._LIBRARIES if k[0] == base.controller.law and k[3]}) >= 1


def test_a_tune_study_on_the_c_path_records_it(tmp_path):
    from flexarm_sym.analysis.tune import run_tune

    base = fa.preset("deployable")
    r = run_tune(base, tmp_path, trials=2, seed=1, quick=True, batch=2, backend="c")
    assert r.n_trials == 2
    assert '"backend": "c"' in (tmp_path / "tune.json").read_text()
    with pytest.raises(fa.SettingsError, match="started with --backend c, not python; resume with --backend c"):
        run_tune(base, tmp_path, trials=3, seed=1, quick=True, batch=2, resume=True)  # the Python path


def test_a_sample_past_its_timeout_is_an_error_row(designed):
    base = designed.replace({"montecarlo.timeout_per_sample": 1e-9})
    row = c_rows(base, [0])[0]
    assert row["status"] == "error" and not row["tracks"] and row["message"].startswith("TimeoutError: ")
    assert all(row[k] is None for k in mc.METRICS)


def test_simulate_verify_compares_the_c_fast_path_with_cvodes():
    s = fa.designed_settings()
    r = fa.simulate(s, t_final=2.0, verify=True)
    fast = r.verification["c_fast_path"]
    assert fast["status"] == "ok" and fast["compared_until"] == 2.0 and 0 < fast["max_abs_dy"] < 1e-5
    assert fast["method"] == s.montecarlo.c_method == "adams"
    dp = fa.simulate(s.replace({"montecarlo.c_method": "dp54"}), t_final=2.0, verify=True).verification["c_fast_path"]
    assert dp["method"] == "dp54" and dp["evaluations"] > fast["evaluations"] and 0 < dp["max_abs_dy"] < 1e-5
    assert fa.simulate(fa.preset("deployable"), t_final=0.1, verify=True).verification["c_fast_path"] is None


def test_resuming_a_complete_c_study_keeps_its_backend_and_method_in_the_summary(tmp_path):
    """--resume of a C study with nothing left to run rewrites summary.json: it still says the rows
    ran on the C fast path, and by which montecarlo.c_method (not backend 'python', no c_method)."""
    settings = fa.designed_settings().replace(SHORT | {"montecarlo.n": 2, "montecarlo.c_method": "dp54"})
    study = mc.run_study(settings, tmp_path, backend="c")
    assert study.summary["backend"] == "c" and study.summary["c_method"] == "dp54"
    again = mc.run_study(settings, tmp_path, resume=True, backend="c")
    assert again.rows == study.rows
    written = json.loads((tmp_path / "summary.json").read_text())
    for summary in (again.summary, written):
        assert summary["backend"] == "c" and summary["c_method"] == "dp54" and summary["scheduler"] == "threads"


def test_a_c_study_begun_before_c_method_resumes_only_on_dp54(tmp_path):
    """A C study whose study.json predates montecarlo.c_method ran DP54 (the only C integrator
    then): its resume with the default (adams) is refused in one line naming the fix, and with
    montecarlo.c_method = 'dp54' completes."""
    settings = fa.designed_settings().replace(SHORT | {"montecarlo.n": 2, "montecarlo.c_method": "dp54"})
    study = mc.run_study(settings, tmp_path, backend="c")
    record = json.loads((tmp_path / "study.json").read_text())
    record["settings_toml"] = record["settings_toml"].replace('\nc_method = "dp54"\n', "\n")
    (tmp_path / "study.json").write_text(json.dumps(record))
    default = settings.replace({"montecarlo.c_method": "adams"})
    with pytest.raises(fa.SettingsError, match=r"begun before montecarlo.c_method.*--set montecarlo.c_method=dp54"):
        mc.run_study(default, tmp_path, resume=True, backend="c")
    again = mc.run_study(settings, tmp_path, resume=True, backend="c")
    assert again.complete and again.rows == study.rows and again.summary["c_method"] == "dp54"


def test_the_c_paths_stop_messages_print_a_value_as_simulate_does():
    """A value just past its limit is printed with the digits that tell it from the limit, as
    simulate's messages print it (simulation._past), so the two paths' messages stay the same."""
    from flexarm_sym.simulation.simulation import _past

    s = fa.designed_settings()
    names = fa.build_model(s).state_names
    for code, value, limit in (
        (cb._VOLTAGE, 1.0000002e10, s.simulation.voltage_limit),
        (cb._CURRENT, 1.00004e9, s.simulation.current_limit),
        (cb._ZETA, 20.0001, s.simulation.zeta_limit),
        (cb._STATE, 1.0003e12, s.simulation.state_limit),
        (cb._VOLTAGE, 1.1e12, s.simulation.voltage_limit),
    ):
        text = cb._reason(code, 0, value, s, names)
        assert f"= {_past(value, limit)} " in text and _past(value, limit) != f"{limit:g}", text
