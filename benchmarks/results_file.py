"""Where a benchmark writes its result: ``results/<date>-<host>-<kind>.json`` beside these scripts."""

from __future__ import annotations

import datetime
import json
import platform
from pathlib import Path
from typing import Any


def save(record: Any, kind: str) -> Path:
    """Write ``record`` (JSON-able, or a JSON text already) as results/<YYYYmmdd-HHMM>-<host>-<kind>.json.

    Parameters
    ----------
    record : dict or list or str
        The result; a str is written as it is (a Record's own JSON).
    kind : str
        The file's last part, e.g. ``"bench"``.

    Returns
    -------
    Path
        The file written (its name is also printed).
    """
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M")
    path = Path(__file__).parent / "results" / f"{stamp}-{platform.node()}-{kind}.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text((record if isinstance(record, str) else json.dumps(record, indent=2)) + "\n")
    print(f"wrote {path}")
    return path
