"""Every public function and class of the package has a numpydoc docstring and full type hints.

Public: a module-level name (and a method of a public class) not starting with ``_``, in a
module not starting with ``_``. A function with parameters documents them under
``Parameters``, one that returns something under ``Returns`` (or ``Yields``), one that
raises directly under ``Raises``; a class documents its constructor's parameters in its
own docstring (numpydoc's convention); a property needs a docstring and a return type.
The API reference (docs/api/, ``mkdocs build --strict``) renders these sections.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "flexarm_sym"


def _raises(fn: ast.FunctionDef) -> bool:
    """Whether ``fn``'s own body (not a nested function's) raises an exception."""
    stack: list[ast.AST] = list(fn.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Raise) and node.exc is not None:
            return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def _is_property(fn: ast.FunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id in ("property", "cached_property") for d in fn.decorator_list)


def _function_problems(fn: ast.FunctionDef, method: bool) -> list[str]:
    doc = ast.get_docstring(fn) or ""
    out = [] if doc else ["no docstring"]
    if fn.returns is None:
        out.append("no return annotation")
    if _is_property(fn):
        return out
    a = fn.args
    params = a.posonlyargs + a.args + a.kwonlyargs
    if method and params and params[0].arg in ("self", "cls"):
        params = params[1:]
    params += [p for p in (a.vararg, a.kwarg) if p is not None]
    unannotated = [p.arg for p in params if p.annotation is None]
    if unannotated:
        out.append(f"unannotated {unannotated}")
    if params and "\nParameters\n" not in f"\n{doc}":
        out.append("no Parameters section")
    returns_none = isinstance(fn.returns, ast.Constant) and fn.returns.value is None
    if not returns_none and "\nReturns\n" not in doc and "\nYields\n" not in doc:
        out.append("no Returns section")
    if _raises(fn) and "\nRaises\n" not in doc:
        out.append("no Raises section")
    return out


def problems(path: Path) -> list[str]:
    """What the public API of the module at ``path`` lacks, one line per function or class."""
    out = []
    tree = ast.parse(path.read_text())
    where = path.relative_to(PACKAGE.parent)

    def note(node: ast.AST, name: str, found: list[str]) -> None:
        if found:
            out.append(f"{where}:{node.lineno} {name}: {', '.join(found)}")

    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            note(node, node.name, _function_problems(node, method=False))
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            cdoc = ast.get_docstring(node) or ""
            note(node, node.name, [] if cdoc else ["no docstring"])
            for sub in node.body:
                if not isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                if sub.name == "__init__":
                    params = sub.args.args[1:] + sub.args.kwonlyargs
                    found = [f"unannotated {[p.arg for p in params if p.annotation is None]}"] * any(
                        p.annotation is None for p in params
                    )
                    if params and "\nParameters\n" not in f"\n{cdoc}":
                        found.append("the class's docstring has no Parameters section")
                    note(sub, f"{node.name}.__init__", found)
                elif not sub.name.startswith("_") or sub.name == "__call__":
                    note(sub, f"{node.name}.{sub.name}", _function_problems(sub, method=True))
    return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if not p.name.startswith("_") or p.name == "__init__.py")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_public_api_is_documented_and_typed(path):
    found = problems(path)
    assert not found, "\n".join(found)
