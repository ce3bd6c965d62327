"""Write docs/bad_input.md: every case of the CLI's bad-input table and the one line it answers.

The cases are tests/test_cli.py's BAD_INPUT (each must exit 2 with one stderr line and no
traceback; the suite checks that); this runs them and records the answers.

    python scripts/bad_input_table.py
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import tempfile
from pathlib import Path

from flexarm_sym.cli import main

ROOT = Path(__file__).resolve().parents[1]


def load_cases():
    spec = importlib.util.spec_from_file_location("test_cli", ROOT / "tests" / "test_cli.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.BAD_INPUT, module.write_hostile_files


def run(args: list[str], files: dict[str, str]) -> tuple[int, str]:
    for key, value in files.items():
        args = [a.replace("{" + key + "}", value) for a in args]
    if args and args[0] in ("simulate", "reproduce", "montecarlo") and "--out" not in args:
        args = args + ["--out", files["tmp"] + "/out"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(args)
        except SystemExit as exc:
            rc = exc.code
    text = err.getvalue().strip().replace(files["tmp"], "TMP")
    return rc, text


def main_() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cases, write_hostile_files = load_cases()
        files = write_hostile_files(tmp)
        rows = ["| command | exit | the one line on stderr |", "|---|---|---|"]
        for args, _ in cases:
            rc, text = run(list(args), files)
            shown = " ".join(a if len(a) < 60 else a[:40] + "..." for a in args).replace("|", "\\|")
            # a message's "[1e-3, 100] [s]" would read as a Markdown reference link: escape the brackets
            cell = "".join(chr(92) + c if c in "|[]" else c for c in text)
            rows.append(f"| `flexarm {shown}` | {rc} | {cell} |")
    out = ROOT / "docs" / "bad_input.md"
    out.write_text(
        "# Bad input, answered\n\nWritten by `python scripts/bad_input_table.py` from the cases of "
        "`tests/test_cli.py` (each: exit status 2, one line on stderr naming the setting and what is "
        "allowed, no traceback, nothing half-written in `--out`; the suite checks every one). TMP "
        "stands for a scratch folder; `{file}`, `{dir}`, `{binary}`, `{latin1}`, `{big}`, `{empty}`, `{badstudy}`, "
        "`{badrows}` are a text file that is not TOML, a folder, a binary file, a Latin-1 file, a 2-MB "
        "file, a file that sets nothing, a study folder whose study.json is not JSON and one whose "
        "timings.csv is broken; `{deep}` and `{bom}` a settings file nested 100 000 deep and one that "
        "starts with a UTF-8 byte-order mark; `{lockdir}` and `{summarydir}` folders that hold a folder named "
        "`.flexarm.lock` or `summary.json`; `{otherstudy}` a folder that holds another study; `{cstudy}` a "
        "study begun with `--backend c`, `{ctune}` a tune study begun with `--backend c` and `{listtune}` one "
        "whose tune.json is a JSON list.\n\n" + "\n".join(rows) + "\n"
    )
    print(f"wrote {out} ({len(rows) - 2} cases)")


if __name__ == "__main__":
    main_()
