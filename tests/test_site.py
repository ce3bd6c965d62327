"""The built documentation site, opened in a real browser (Debian's chromium, driven by Playwright).

For every page of the site: no console error and no failed request, every image loaded
(naturalWidth > 0), every internal link and #anchor resolves (the anchor exists on the target
page), every equation typeset by KaTeX (as many ``.katex`` nodes as ``.arithmatex`` elements,
and no raw ``$...$``, ``\\(`` or ``\\[`` left in the text outside code), and no list item of a
Markdown page swallowed into a paragraph (a line of a paragraph starting with ``- ``, as after
a displayed equation inside a list item). Each failure names its page.

The site is the one .ci/run built (``$FLEXARM_SITE_DIR``) or is built here with ``mkdocs build``.
Without chromium or Playwright the test is skipped, unless ``FLEXARM_REQUIRE_BROWSER=1`` (set by
.ci/run), which turns their absence into a failure.
"""

from __future__ import annotations

import functools
import http.server
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import unquote, urldefrag, urljoin, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("FLEXARM_CHROMIUM", "/usr/bin/chromium")
LAUNCH_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
REQUIRED = os.environ.get("FLEXARM_REQUIRE_BROWSER") == "1"


def _missing() -> str | None:
    if not Path(CHROMIUM).is_file():
        return f"no chromium at {CHROMIUM} (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (pip install playwright)"
    return None


def _require_browser() -> None:
    reason = _missing()
    if reason and REQUIRED:
        pytest.fail(f"FLEXARM_REQUIRE_BROWSER=1 but {reason}")
    if reason:
        pytest.skip(reason)


@pytest.fixture(scope="module")
def site() -> Iterator[Path]:
    """The built site: ``$FLEXARM_SITE_DIR`` or a fresh ``mkdocs build`` into a temporary folder."""
    _require_browser()
    given = os.environ.get("FLEXARM_SITE_DIR")
    if given:
        yield Path(given)
        return
    if shutil.which("mkdocs") is None and not (Path(sys.executable).parent / "mkdocs").exists():
        pytest.skip("mkdocs is not installed (pip install -e '.[docs]')")
    with tempfile.TemporaryDirectory() as tmp:
        mkdocs = [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "-d", tmp]
        env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
        subprocess.run(mkdocs, cwd=ROOT, check=True, env=env)
        yield Path(tmp)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass


@pytest.fixture(scope="module")
def server(site: Path) -> Iterator[str]:
    """The site served by http.server on 127.0.0.1, on a port the system picks."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()


# What the page reports, gathered in one evaluation: its images, its links, its ids, its equations
# and the text left outside code, KaTeX's output and the search's hidden elements.
_INSPECT = """() => {
  const visibleText = (root) => {
    const clone = root.cloneNode(true);
    const skip = 'pre, code, script, style, .katex, .md-search, .md-header, .md-nav';
    clone.querySelectorAll(skip).forEach(e => e.remove());
    return clone.textContent;
  };
  const main = document.querySelector('article') || document.body;
  return {
    images: [...document.images].map(i => ({src: i.currentSrc || i.src, ok: i.complete && i.naturalWidth > 0})),
    links: [...document.querySelectorAll('a[href]')].map(a => a.href),
    ids: [...document.querySelectorAll('[id]')].map(e => e.id)
           .concat([...document.querySelectorAll('a[name]')].map(a => a.name)),
    arithmatex: document.querySelectorAll('.arithmatex').length,
    typeset: document.querySelectorAll('.arithmatex > .katex, .arithmatex > .katex-display').length,
    katexErrors: document.querySelectorAll('.katex-error').length,
    text: visibleText(main),
    swallowed: [...main.querySelectorAll('p')].map(p => p.textContent)
                 .filter(s => /\\n\\s*[-+*] \\S/.test(s)).map(s => s.slice(0, 80)),
  };
}"""
# Loaded: every image settled, the web fonts in, and the equations typeset (or failed to).
_SETTLED = """() => document.readyState === 'complete'
  && [...document.images].every(i => i.complete)
  && document.fonts.status === 'loaded'
  && [...document.querySelectorAll('.arithmatex')].every(e => e.dataset.typeset || e.dataset.failed)"""
_RAW_MATH = re.compile(r"\\\(|\\\)|\\\[|\\\]|\$[^$\s][^$]*\$")


def _pages(site: Path) -> list[str]:
    """Every HTML page of the site (relative paths), the 404 page and the search's shim aside."""
    return sorted(
        p.relative_to(site).as_posix() for p in site.rglob("*.html") if p.name != "404.html" and "assets" not in p.parts
    )


def _internal_target(href: str, base: str) -> tuple[str, str] | None:
    """(page path relative to the site, fragment) for a link into the site, else None."""
    if not href.startswith(base):
        return None
    url, fragment = urldefrag(href)
    path = unquote(urlparse(url).path).lstrip("/")
    if path == "" or path.endswith("/"):
        path += "index.html"
    return path, unquote(fragment)


def test_every_page_in_a_browser(site: Path, server: str) -> None:
    """Every page: no console error, images loaded, internal links and anchors resolve, equations typeset."""
    from playwright.sync_api import sync_playwright

    pages = _pages(site)
    assert "control_law.html" in pages and "index.html" in pages, f"unexpected site layout: {pages[:5]}"
    problems: list[str] = []
    seen: dict[str, dict] = {}
    links: dict[str, set[tuple[str, str]]] = {}
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        browser = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=LAUNCH_ARGS, headless=True
        )
        try:
            tab = browser.new_page()
            errors: list[str] = []
            tab.on("console", lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            tab.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
            # ERR_ABORTED: a request the next navigation cancels (the theme's search worker loads lazily);
            # what a page needs is checked otherwise (images loaded, HTTP status, console errors)
            tab.on(
                "requestfailed",
                lambda r: (
                    None if r.failure == "net::ERR_ABORTED" else errors.append(f"request failed: {r.url} ({r.failure})")
                ),
            )
            tab.on("response", lambda r: errors.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None)
            # offline: every request stays on the local server (no CDN, no font service)
            local = (server, "data:", "blob:", "about:")
            tab.on("request", lambda r: None if r.url.startswith(local) else errors.append(f"external: {r.url}"))
            for page in pages:
                errors.clear()
                tab.goto(server + page, wait_until="load")
                tab.wait_for_function(_SETTLED, timeout=30_000)
                info = tab.evaluate(_INSPECT)
                seen[page] = info
                # leave the page, so that its last network and console events are in before the next one
                tab.goto("about:blank")
                problems += [f"{page}: {e}" for e in errors]
                problems += [f"{page}: image not loaded: {i['src']}" for i in info["images"] if not i["ok"]]
                if info["typeset"] != info["arithmatex"] or info["katexErrors"]:
                    problems.append(
                        f"{page}: {info['typeset']} of {info['arithmatex']} equations typeset, "
                        f"{info['katexErrors']} KaTeX errors"
                    )
                raw = _RAW_MATH.findall(info["text"])
                if raw:
                    problems.append(f"{page}: raw TeX left in the text: {raw[:3]}")
                if not page.startswith("api/"):  # the API pages render docstrings (numpydoc), not Markdown
                    problems += [f"{page}: a list item read as text: {s!r}" for s in info["swallowed"]]
                links[page] = {t for h in info["links"] if (t := _internal_target(h, server))}
        finally:
            browser.close()
    for page, targets in links.items():
        for path, fragment in sorted(targets):
            if not (site / path).is_file():
                problems.append(f"{page}: dead link to {path}")
            elif fragment and path in seen and fragment not in seen[path]["ids"]:
                problems.append(f"{page}: link to {path}#{fragment}: no such anchor")
            elif fragment and path not in seen:
                html = (site / path).read_text(errors="replace")
                if f'id="{fragment}"' not in html:
                    problems.append(f"{page}: link to {path}#{fragment}: no such anchor")
    n_links = sum(len(t) for t in links.values())
    n_eq = sum(i["typeset"] for i in seen.values())
    n_img = sum(len(i["images"]) for i in seen.values())
    print(f"site: {len(pages)} pages, {n_links} internal links, {n_img} images, {n_eq} equations checked")
    assert not problems, f"{len(problems)} problems on {len(pages)} pages:\n" + "\n".join(problems)


def test_internal_target_resolves_relative_urls() -> None:
    """The link classifier: site pages with fragments, directory URLs, and outside links."""
    base = "http://127.0.0.1:8000/"
    assert _internal_target(urljoin(base, "howto/x.html#a%20b"), base) == ("howto/x.html", "a b")
    assert _internal_target(base, base) == ("index.html", "")
    assert _internal_target("https://example.org/x.html", base) is None
    assert _RAW_MATH.findall(r"left \(x\) and $y_r$") == ["\\(", "\\)", "$y_r$"]
    assert not _RAW_MATH.findall("typeset text, a $ sign alone")
