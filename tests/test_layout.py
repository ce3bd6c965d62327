"""The package's layout follows the pipeline: every import goes from a later stage to an earlier one.

Stages, in order (README, *Pipeline*): the foundations (errors, outputs, interrupt, the
version), settings (with the design formulas its presets are derived from), the symbolic
model, simulation, analysis, C code, reports, and the command line. A module may import
from its own stage or an earlier one, never from a later one (lazy imports inside
functions included), and nothing inside the package imports the facade ``flexarm_sym``.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

import flexarm_sym as fa

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flexarm_sym"

#: stage of each top-level module and of each subpackage (every module in it)
STAGES = {
    "flexarm_sym._version": 0,
    "flexarm_sym.errors": 0,
    "flexarm_sym.outputs": 0,
    "flexarm_sym.interrupt": 0,
    "flexarm_sym.formulas": 1,
    "flexarm_sym.settings": 1,
    "flexarm_sym.design": 1,
    "flexarm_sym.model": 2,
    "flexarm_sym.simulation": 3,
    "flexarm_sym.analysis": 4,
    "flexarm_sym.codegen": 5,
    "flexarm_sym.report": 6,
    "flexarm_sym.cli": 7,
}
FACADE = "flexarm_sym"

#: The rooms with one job each, in the packages that were split by job (docs/architecture.md
#: says which owns what): a newcomer who changes one validation rule, one bound or one Monte
#: Carlo column finds the one module here.
ROOMS = {
    "flexarm_sym.formulas": "the arm's formulas on plain numbers (a leaf)",
    "flexarm_sym.settings.schema": "the sections' fields, units and sources; Settings",
    "flexarm_sym.settings.coercion": "one value to its field's type",
    "flexarm_sym.settings.validation": "one validator per section; validate once",
    "flexarm_sym.settings.overrides": "apply_overrides, --set",
    "flexarm_sym.settings.presets": "the presets",
    "flexarm_sym.settings.files": "TOML reading and writing, the hash",
    "flexarm_sym.settings.reference": "the settings reference page",
    "flexarm_sym.analysis.stability.algebra": "Routh, Hurwitz minors, Lyapunov, Sylvester",
    "flexarm_sym.analysis.stability.theorem": "the Theorem 1 certificate",
    "flexarm_sym.analysis.stability.bounds": "Theorem 1's a-posteriori bound (minimax fits)",
    "flexarm_sym.analysis.stability.tighter": "the tighter peak-to-peak bound",
    "flexarm_sym.analysis.stability.search": "the feasibility search",
    "flexarm_sym.simulation.montecarlo.drawing": "the plants drawn",
    "flexarm_sym.simulation.montecarlo.samples": "one sample's run and row",
    "flexarm_sym.simulation.montecarlo.backends": "where samples run (one dispatch)",
    "flexarm_sym.simulation.montecarlo.files": "samples.csv, timings.csv, study.json",
    "flexarm_sym.simulation.montecarlo.statistics": "summary.json's numbers",
    "flexarm_sym.simulation.montecarlo.figures": "the study's figures",
    "flexarm_sym.simulation.montecarlo.study": "run_study",
}
SPLIT = ("flexarm_sym.settings", "flexarm_sym.analysis.stability", "flexarm_sym.simulation.montecarlo")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (ROOT / rel).with_suffix(".py").exists() or (ROOT / rel / "__init__.py").exists()


def stage(name: str) -> int | None:
    """The stage of module ``name``: its own entry, else its subpackage's; None if it has none."""
    parts = name.split(".")
    for k in range(len(parts), 1, -1):
        key = ".".join(parts[:k])
        if key in STAGES:
            return STAGES[key]
    return None


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every flexarm_sym module ``path`` imports, relative imports resolved."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == FACADE]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] != FACADE:
                continue
            for a in node.names:  # `from pkg import module` imports the module
                target = f"{source}.{a.name}"
                out.append((node.lineno, target if _is_module(target) else source))
    return out


def test_every_module_has_a_stage():
    missing = [_module_name(p) for p in _modules() if p != PACKAGE / "__init__.py" and stage(_module_name(p)) is None]
    assert not missing, f"modules without a stage in tests/test_layout.py STAGES: {missing}"


def test_imports_follow_the_pipeline():
    wrong = []
    for path in _modules():
        name = _module_name(path)
        if name == FACADE:  # the facade re-exports the public names of every stage
            continue
        mine = stage(name)
        for line, target in imports(path):
            if target == FACADE:
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports the facade flexarm_sym")
                continue
            theirs = stage(target)
            if theirs is None or theirs > mine:
                wrong.append(f"{path.relative_to(ROOT)}:{line} (stage {mine}) imports {target} (stage {theirs})")
    assert not wrong, "imports against the pipeline's order:\n" + "\n".join(wrong)


def test_the_check_catches_an_import_up_the_pipeline(tmp_path):
    """The parser resolves relative imports, lazy ones and `from . import module`."""
    text = (
        "from ..simulation.simulation import simulate\n"
        "def f():\n    from ..report import figures\n    from . import plant\n"
    )
    fake = PACKAGE / "model" / "_layout_probe.py"
    try:
        fake.write_text(text)
        found = imports(fake)
    finally:
        fake.unlink()
    assert found == [
        (1, "flexarm_sym.simulation.simulation"),
        (3, "flexarm_sym.report.figures"),
        (4, "flexarm_sym.model.plant"),
    ]
    assert [stage(t) for _, t in found] == [3, 6, 2]


def room(name: str) -> str:
    """The room of module ``name``: its top-level module or subpackage (``flexarm_sym.settings``)."""
    return ".".join(name.split(".")[:2])


def test_no_import_cycle_between_rooms():
    """No room imports, directly or through others, a room that imports it back (lazy imports
    and TYPE_CHECKING ones included). The one cycle there was: settings imported design for its
    presets' formulas and design imported settings' Arm; the formulas now live in the leaf
    ``flexarm_sym.formulas``."""
    edges: dict[str, set[str]] = {}
    for path in _modules():
        name = _module_name(path)
        if name == FACADE:
            continue
        for _, target in imports(path):
            if target != FACADE and room(target) != room(name):
                edges.setdefault(room(name), set()).add(room(target))

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            here = todo.pop()
            if here == goal:
                return True
            if here not in seen:
                seen.add(here)
                todo += edges.get(here, ())
        return False

    cycles = sorted(f"{a} <-> {b}" for a in edges for b in edges[a] if reaches(b, a))
    assert cycles == []


def test_the_rooms_are_listed_and_documented():
    """Every module of a package split by job is a room of ROOMS, and docs/architecture.md names each."""
    found = {
        _module_name(p) for p in _modules() if p.name != "__init__.py" and _module_name(p).rpartition(".")[0] in SPLIT
    }
    assert found == {r for r in ROOMS if r.rpartition(".")[0] in SPLIT}
    page = (ROOT / "docs" / "architecture.md").read_text()
    assert [r for r in ROOMS if f"`{r}`" not in page] == []


def test_the_split_packages_keep_their_names():
    """flexarm_sym.settings, .analysis.stability and .simulation.montecarlo were modules: each
    re-exports the public names of its rooms, so every old import still works."""
    import importlib

    for package in SPLIT:
        pkg = importlib.import_module(package)
        rooms = [importlib.import_module(r) for r in ROOMS if r.rpartition(".")[0] == package]
        for room in rooms:
            public = [
                n
                for n, v in vars(room).items()
                if not n.startswith("_") and getattr(v, "__module__", None) == room.__name__
            ]
            assert [n for n in public if getattr(pkg, n, None) is not getattr(room, n)] == [], room.__name__


def test_the_formulas_are_a_leaf():
    """flexarm_sym.formulas takes plain numbers and imports nothing of the package but its errors."""
    assert {t for _, t in imports(PACKAGE / "formulas.py")} == {"flexarm_sym.errors"}


@pytest.mark.parametrize("name", fa.__all__)
def test_public_names(name):
    assert getattr(fa, name) is not None


def test_package_data_ships_every_c_file_and_py_typed():
    """What the code compiles or declares beside the modules is listed as package data."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    shipped = {
        f
        for pkg, patterns in config.items()
        for pattern in patterns
        for f in (ROOT / pkg.replace(".", "/")).glob(pattern)
    }
    needed = {p for p in PACKAGE.rglob("*") if p.suffix in (".c", ".h")}
    # the hand-written C folder ships whole: its Makefile, CMakeLists.txt and README.txt too
    needed |= {p for p in (PACKAGE / "codegen" / "c").iterdir() if p.is_file()}
    needed.add(PACKAGE / "py.typed")
    assert sorted(map(str, needed - shipped)) == []
    assert (PACKAGE / "py.typed").exists()


def test_the_api_reference_lists_every_public_name():
    """docs/api/top_level.md names each entry of flexarm_sym.__all__ (as `fa.<name>`)."""
    page = (ROOT / "docs" / "api" / "top_level.md").read_text()
    assert [name for name in fa.__all__ if f"`fa.{name}`" not in page] == []
