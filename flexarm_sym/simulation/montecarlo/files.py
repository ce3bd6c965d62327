"""The study's files: samples.csv (one row per sample, ``repr`` floats), timings.csv, study.json."""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ...errors import SettingsError
from ...outputs import write_text
from .samples import COLUMNS, LEGACY_COLUMNS

Rows = dict[int, dict[str, Any]]  # index -> row of samples.csv
Timings = dict[int, tuple[float, float | None]]  # index -> (wall_s, cpu_s or None)

STUDY_RECORD = "study.json"
STUDY_FILES = ("samples.csv", "timings.csv", "summary.json", "hist_*.png", "scatter_failure.png")
_DERIVED = ("summary.json", "hist_*.png", "scatter_failure.png")  # rewritten, or removed, with samples.csv
_WRITE_EVERY_S = 0.5  # samples.csv is rewritten at most this often while a study runs


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def rows_to_csv(rows: Iterable[dict[str, Any]], columns: tuple[str, ...] = COLUMNS) -> str:
    """The rows as CSV text, sorted by index, floats as ``repr`` (identical whatever ran them).

    Parameters
    ----------
    rows : iterable of dict
        Rows with the keys of :data:`COLUMNS`.
    columns : tuple of str
        The file's columns: :data:`COLUMNS`, or :data:`LEGACY_COLUMNS` for a study begun
        before the effort columns.

    Returns
    -------
    str
        The CSV text, header first.
    """
    return _csv_line(columns) + "".join(row_line(row, columns) for row in sorted(rows, key=lambda r: r["index"]))


def _csv_line(cells: Iterable[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def row_line(row: dict[str, Any], columns: tuple[str, ...] = COLUMNS) -> str:
    """One row of samples.csv as its line of CSV text (what :func:`rows_to_csv` joins).

    A running study renders each row once and joins the lines at every rewrite of
    samples.csv, instead of formatting every row again (30 ms per rewrite at 1000 rows).

    Parameters
    ----------
    row : dict
        A row with the keys of :data:`COLUMNS`.
    columns : tuple of str
        The file's columns (:func:`rows_to_csv`).

    Returns
    -------
    str
        Its CSV line, newline included.
    """
    return _csv_line(_cell(row.get(c)) for c in columns)


def _parse(column: str, text: str) -> Any:
    if column in ("index",):
        return int(text)
    if column in ("status", "message"):
        return text
    if column == "tracks":
        return text == "true"
    return None if text == "" else float(text)


def read_samples(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a samples.csv written by :func:`rows_to_csv`.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    list of dict
        The rows, values parsed back (index int, tracks bool, numbers float or None), with
        every key of :data:`COLUMNS`: a file of :data:`LEGACY_COLUMNS` (written before the
        effort columns) gives None for those.

    Raises
    ------
    SettingsError
        If the file's columns are neither :data:`COLUMNS` nor :data:`LEGACY_COLUMNS`.
    """
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) not in (COLUMNS, LEGACY_COLUMNS):
            raise SettingsError(f"{path}: not a samples.csv of this version (columns differ)")
        return [{c: _parse(c, row[c]) if c in row else None for c in COLUMNS} for row in reader]


def study_columns(out: Path) -> tuple[str, ...]:
    """The columns the study in ``out`` writes: :data:`LEGACY_COLUMNS` if its study.json records
    them (a study begun before the effort columns, resumed as it began), else :data:`COLUMNS`.

    Parameters
    ----------
    out : Path
        The study's folder.

    Returns
    -------
    tuple of str
        Its samples.csv's columns (what :func:`read_study` then checks the record against).
    """
    try:
        previous = json.loads((out / STUDY_RECORD).read_text())
    except (ValueError, OSError):
        return COLUMNS  # read_study says what is wrong with it
    legacy = isinstance(previous, dict) and previous.get("columns") == list(LEGACY_COLUMNS)
    return LEGACY_COLUMNS if legacy else COLUMNS


def _flat_toml(text: Any) -> dict[tuple[str, ...], Any] | None:
    """The settings of a study.json's settings_toml by (section, key), or None if it is not TOML."""
    import tomllib

    try:
        data = tomllib.loads(text)
    except (TypeError, tomllib.TOMLDecodeError):
        return None
    flat: dict[tuple[str, ...], Any] = {}
    for name, value in data.items():
        if isinstance(value, dict):
            flat |= {(name, key): v for key, v in value.items()}
        else:
            flat[(name,)] = value
    return flat


def _begun_before_settings(previous: Any, config: dict[str, Any], out: Path) -> bool:
    """Whether ``previous`` is ``config`` as an older version wrote it: the same record but for
    settings that version did not have, each at the value that version ran (its default; DP54
    for ``montecarlo.c_method`` on the C fast path, the only integrator it had).

    Raises
    ------
    SettingsError
        For a C study begun before ``montecarlo.c_method``, resumed with another method.
    """
    from ...settings import preset, settings_to_toml

    if not isinstance(previous, dict) or set(previous) != set(config):
        return False
    if any(previous[k] != config[k] for k in config if k != "settings_toml"):
        return False
    old, new = _flat_toml(previous["settings_toml"]), _flat_toml(config["settings_toml"])
    if old is None or new is None or old.keys() - new.keys() or any(old[k] != new[k] for k in old):
        return False
    name = new.get(("preset",))
    try:
        defaults = _flat_toml(settings_to_toml(preset(str(name)))) or {}
    except (SettingsError, TypeError, KeyError):
        return False
    for key in new.keys() - old.keys():
        continuous = new.get(("controller", "sample_period")) == 0  # the sampled loop marches RK4 whatever it is
        if key == ("montecarlo", "c_method") and config.get("backend") == "c" and continuous:
            if new[key] != "dp54":
                raise SettingsError(
                    f"--resume: the study in {out} was begun before montecarlo.c_method, its rows by the C fast "
                    "path's DP54: resume with --set montecarlo.c_method=dp54, or use a new --out"
                )
        elif key not in defaults or new[key] != defaults[key]:
            return False
    return True


def read_study(out: Path, config: dict[str, Any]) -> tuple[Rows, Timings]:
    """The rows and timings of the study in ``out`` to resume, checked against ``config``.

    Parameters
    ----------
    out : Path
        The study's folder.
    config : dict
        The record (study.json) of the study about to run.

    Returns
    -------
    rows : dict
        Index to row, from samples.csv (empty without one).
    timings : dict
        Index to (wall_s, cpu_s or None), from timings.csv (empty without one).

    Raises
    ------
    SettingsError
        If ``out`` holds no study.json, one of other settings, or files that are not a study's.
    """
    rows: Rows = {}
    timings: Timings = {}
    if not (out / STUDY_RECORD).exists():
        raise SettingsError(f"--resume: {out} holds no study.json (nothing to resume)")
    try:
        previous = json.loads((out / STUDY_RECORD).read_text())
    except (ValueError, OSError) as exc:
        raise SettingsError(
            f"--resume: {out / STUDY_RECORD} is not a study's record ({exc}); use a new --out"
        ) from None
    was, now = (d.get("backend", "python") if isinstance(d, dict) else None for d in (previous, config))
    if was != now and was in ("python", "c"):
        raise SettingsError(
            f"--resume: the study in {out} was started with --backend {was}, not {now}; "
            f"resume with --backend {was}, or use a new --out"
        )
    if previous != config and not _begun_before_settings(previous, config, out):
        raise SettingsError(
            f"--resume: the settings differ from those of the study in {out}; "
            "resume with the same --config/--set, or use a new --out"
        )
    try:
        if (out / "samples.csv").exists():
            rows = {r["index"]: r for r in read_samples(out / "samples.csv")}
        if (out / "timings.csv").exists():
            for line in (out / "timings.csv").read_text().splitlines()[1:]:
                index, wall_text, *cpu = line.split(",")  # a study of an older version has no cpu_s
                if len(cpu) > 1:
                    raise ValueError(f"{line!r} has {2 + len(cpu)} columns")
                timings[int(index)] = (float(wall_text), float(cpu[0]) if cpu and cpu[0] else None)
    except (ValueError, KeyError, TypeError, OSError) as exc:
        raise SettingsError(
            f"--resume: {out} holds a samples.csv or timings.csv that is not a study's ({exc}); use a new --out"
        ) from None
    return rows, timings


class _SampleFiles:
    """samples.csv and timings.csv of a running study, rewritten atomically at most every
    ``_WRITE_EVERY_S`` (each row rendered once: :func:`row_line`), in ``columns``."""

    def __init__(self, out: Path, rows: Rows, timings: Timings, columns: tuple[str, ...] = COLUMNS) -> None:
        self.out, self.rows, self.timings, self.columns = out, rows, timings, columns
        self.last_write = 0.0
        self.lines = {i: row_line(r, columns) for i, r in rows.items()}  # each row rendered once

    def flush(self, force: bool = False) -> None:
        if force or time.perf_counter() - self.last_write > _WRITE_EVERY_S:
            for i in self.rows.keys() - self.lines.keys():
                self.lines[i] = row_line(self.rows[i], self.columns)
            write_text(
                self.out / "samples.csv", _csv_line(self.columns) + "".join(self.lines[i] for i in sorted(self.lines))
            )
            write_text(
                self.out / "timings.csv",
                "index,wall_s,cpu_s\n"
                + "".join(f"{i},{w!r},{'' if c is None else repr(c)}\n" for i, (w, c) in sorted(self.timings.items())),
            )
            self.last_write = time.perf_counter()
