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

The docstrings are plain text with formulas: a star after a letter or a digit is math
(theta*, U*(T)), so every star outside code and outside an emphasis written as ``*words*``
is escaped, lest Markdown read two of them as emphasis and drop both.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj|const):`~?([^`]+)`")
# kept as they are: code spans, emphasis written as *words*, and the stars of *args and
# **kwargs at the start of a line (a numpy Parameters entry)
_KEEP = re.compile(
    r"(`+)[^`]*?\1|(?<![\w*\\])\*(?=\w)[^*\n]*?(?<=[\w.)])\*(?![\w*])|^[ \t]*\*{1,2}(?=\w)", re.MULTILINE
)


def _escape_line(line: str) -> str:
    out, last = [], 0
    for m in _KEEP.finditer(line):
        out.append(line[last : m.start()].replace("*", "\\*"))
        out.append(m.group(0))
        last = m.end()
    out.append(line[last:].replace("*", "\\*"))
    return "".join(out)


def _escape_stars(text: str) -> str:
    """Escape the math stars of ``text``, leaving indented code blocks (Markdown's) as they are."""
    out: list[str] = []
    code = blank = False
    for line in text.split("\n"):
        indented = len(line) - len(line.lstrip(" ")) >= 4 and line.strip() != ""
        code = indented and (blank or code)
        blank = line.strip() == ""
        out.append(line if code else _escape_line(line))
    return "\n".join(out)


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
                text = _ROLE.sub(lambda m, obj=obj: self._link(obj, m.group(1)), obj.docstring.value)
                obj.docstring.value = _escape_stars(text)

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
