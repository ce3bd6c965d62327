"""A griffe extension for the API reference: the docstrings' Sphinx roles as links.

The package's docstrings name other objects as ``:func:`simulate```, ``:class:`Model```,
``:mod:`flexarm_sym.simulation.compiled```. mkdocstrings renders Markdown, not Sphinx
roles, so this extension rewrites each role, once the package is loaded, into a
cross-reference (``[`simulate`][flexarm_sym.simulation.simulation.simulate]``) when the name
resolves to an object the reference renders (public, documented), and into inline code
otherwise (a private helper, an attribute without a docstring), so that ``mkdocs build
--strict`` never meets a dangling link. A name resolves as written (absolute), relative to
the package for a leading dot, or within the object, its parent and its module (following
imports to where the object is defined).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj|const):`~?([^`]+)`")


def _walk(obj: griffe.Object):
    yield obj
    for member in obj.members.values():
        if isinstance(member, griffe.Alias):
            continue
        yield from _walk(member)


class SphinxRoles(griffe.Extension):
    """Rewrite ``:role:`name``` in every docstring of a loaded package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        for obj in _walk(pkg):
            if obj.docstring is not None:
                obj.docstring.value = _ROLE.sub(lambda m, obj=obj: self._link(obj, m.group(1)), obj.docstring.value)

    def _link(self, obj: griffe.Object, name: str) -> str:
        shown = name.lstrip(".")
        target = self._resolve(obj, name)
        return f"[`{shown}`][{target}]" if target else f"`{shown}`"

    def _resolve(self, obj: griffe.Object, name: str) -> str | None:
        collection = obj.modules_collection
        module = obj.module
        if name.startswith("."):
            package = module if module.is_package else module.parent
            candidates = [f"{package.path}{name}"] if package is not None else []
        else:
            scopes = [obj, obj.parent, module]
            candidates = [name] + [f"{s.path}.{name}" for s in scopes if s is not None]
        for path in candidates:
            try:
                found = collection[path]
            except (KeyError, ValueError):
                continue
            while isinstance(found, griffe.Alias):
                try:
                    found = found.final_target
                except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                    found = None
                    break
            if found is not None and self._rendered(found):
                return found.path
        return None

    @staticmethod
    def _rendered(obj: griffe.Object) -> bool:
        """Whether the API reference shows ``obj`` (public all the way down, documented)."""
        if any(part.startswith("_") for part in obj.path.split(".")[1:]):
            return False
        if obj.is_module:
            return True
        return obj.docstring is not None and (obj.is_function or obj.is_class or obj.is_attribute)
