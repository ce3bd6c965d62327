"""MkDocs hook: bundle the site's view-time scripts from npm, so that the site works offline.

The pages' mathematics is written with ``pymdownx.arithmatex`` (generic mode: ``\\(...\\)`` and
``\\[...\\]`` in elements of class ``arithmatex``) and typeset in the browser by KaTeX
(``docs/javascripts/katex-init.js``). The theme's ``offline`` plugin (so that the site also
opens from the file system) needs the ``iframe-worker`` shim for its search, which it would
otherwise load from a CDN. Nothing is loaded from a CDN: after the build this hook copies the
files of each pinned npm package below (:data:`BUNDLES`) into ``<site>/assets/<name>/``. A
package comes from, in this order:

1. ``$FLEXARM_<NAME>_DIR`` (``FLEXARM_KATEX_DIR``, ``FLEXARM_IFRAME_WORKER_DIR``), a folder
   holding its files;
2. the cache ``build/<name>-<version>/`` in the repository (``/build/`` is not committed);
3. ``npm pack <name>@<version>`` (the npm registry), its tarball checked against the pinned
   SHA-512 before it is unpacked into that cache.
"""

from __future__ import annotations

import base64
import hashlib
import os
import shutil
import subprocess
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Bundle:
    """A pinned npm package and the files of it the site needs.

    Attributes
    ----------
    name : str
        The npm package, also the folder under ``<site>/assets/``.
    version : str
        The pinned version.
    integrity : str
        Its tarball's ``sha512-<base64>`` (``npm view <name>@<version> dist.integrity``).
    files : dict of str to str
        Tarball member (under ``package/``) -> path in the bundle; a member ending in ``/``
        copies that folder.
    """

    name: str
    version: str
    integrity: str
    files: dict[str, str]

    @property
    def env(self) -> str:
        """The environment variable naming a ready folder instead."""
        return f"FLEXARM_{self.name.upper().replace('-', '_')}_DIR"

    def complete(self, folder: Path) -> bool:
        """Whether ``folder`` holds every file (and a non-empty folder for each folder) of the bundle."""
        for target in self.files.values():
            path = folder / target
            if not (path.is_dir() and any(path.iterdir()) if target.endswith("/") else path.is_file()):
                return False
        return True


KATEX = Bundle(
    "katex",
    "0.19.1",
    "sha512-jG8uKntjSEcm2EpQOh0XturpPuuC9r3Sq5HLHdsFdWZT27E672SF19QEi+of0/YeOy15lDgRhKvr5614uRrEfA==",
    {"dist/katex.min.js": "katex.min.js", "dist/katex.min.css": "katex.min.css", "dist/fonts/": "fonts/"},
)
IFRAME_WORKER = Bundle(
    "iframe-worker",
    "1.0.4",
    "sha512-roeaaI+Lg1LJNfgpCjoRe/+WzEjy9+Z08LoEvu85MCPbBjwm+qXz8Ag5U05lHa6V1CysZyGzE0SOkAtSUA5q7Q==",
    {"shim/index.js": "shim.js"},
)
# mkdocs.yml's extra_css, extra_javascript and extra.polyfills name these as assets/<name>/<file>
BUNDLES = (KATEX, IFRAME_WORKER)


def check_integrity(tarball: Path, integrity: str) -> None:
    """Raise unless ``tarball`` has the npm ``integrity`` (``sha512-<base64>``).

    Parameters
    ----------
    tarball : pathlib.Path
        The ``.tgz`` that ``npm pack`` wrote.
    integrity : str
        The expected Subresource-Integrity string.

    Raises
    ------
    ValueError
        When the digest differs (the download is not the pinned package).
    """
    algorithm, _, expected = integrity.partition("-")
    digest = base64.b64encode(hashlib.new(algorithm, tarball.read_bytes()).digest()).decode()
    if digest != expected:
        raise ValueError(f"{tarball.name}: {algorithm} is {digest}, expected {expected}")


def unpack(bundle: Bundle, tarball: Path, dest: Path) -> Path:
    """Unpack the files of ``bundle`` from its npm ``tarball`` into ``dest`` (replaced as a whole).

    Parameters
    ----------
    bundle : Bundle
        What to take from the tarball.
    tarball : pathlib.Path
        The npm tarball (members under ``package/``).
    dest : pathlib.Path
        The folder to fill.

    Returns
    -------
    pathlib.Path
        ``dest``.

    Raises
    ------
    ValueError
        When the tarball lacks a file of the bundle.
    """
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest.parent, prefix=dest.name + "."))
    with tarfile.open(tarball, "r:gz") as tar:
        for member in tar.getmembers():
            name = member.name.removeprefix("package/")
            if not member.isfile() or name == member.name:
                continue
            for source, target in bundle.files.items():
                in_folder = source.endswith("/") and name.startswith(source) and "/" not in name[len(source) :]
                if name == source or in_folder:
                    out = tmp / (target + name[len(source) :] if source.endswith("/") else target)
                    out.parent.mkdir(parents=True, exist_ok=True)
                    data = tar.extractfile(member)
                    assert data is not None
                    out.write_bytes(data.read())
    if not bundle.complete(tmp):
        shutil.rmtree(tmp)
        raise ValueError(f"{tarball.name} lacks some of {sorted(bundle.files)}")
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)
    return dest


def fetch(bundle: Bundle, dest: Path) -> Path:
    """``npm pack <name>@<version>``, check its integrity and unpack it into ``dest``.

    Parameters
    ----------
    bundle : Bundle
        The package.
    dest : pathlib.Path
        The cache folder.

    Returns
    -------
    pathlib.Path
        ``dest``.

    Raises
    ------
    FileNotFoundError
        When npm is not installed.
    """
    with tempfile.TemporaryDirectory() as tmp:
        try:
            subprocess.run(
                ["npm", "pack", "--silent", f"{bundle.name}@{bundle.version}", "--pack-destination", tmp],
                check=True,
                stdout=subprocess.DEVNULL,
            )
        except FileNotFoundError:
            raise FileNotFoundError(
                f"npm not found: the site bundles {bundle.name}@{bundle.version} from the npm registry "
                f"(apt-get install npm), or set {bundle.env} to a folder holding {sorted(bundle.files.values())}"
            ) from None
        (tarball,) = Path(tmp).glob("*.tgz")
        check_integrity(tarball, bundle.integrity)
        return unpack(bundle, tarball, dest)


def source_dir(bundle: Bundle) -> Path:
    """The folder holding ``bundle``'s files, fetched into the cache when needed.

    Parameters
    ----------
    bundle : Bundle
        The package.

    Returns
    -------
    pathlib.Path
        A folder for which ``bundle.complete`` holds.

    Raises
    ------
    FileNotFoundError
        When the folder the environment names is incomplete.
    """
    given = os.environ.get(bundle.env)
    if given:
        if not bundle.complete(Path(given)):
            raise FileNotFoundError(f"{bundle.env}={given} lacks some of {sorted(bundle.files.values())}")
        return Path(given)
    cache = ROOT / "build" / f"{bundle.name}-{bundle.version}"
    return cache if bundle.complete(cache) else fetch(bundle, cache)


def copy_into(site_dir: Path, bundle: Bundle, source: Path) -> Path:
    """Copy ``bundle``'s files from ``source`` to ``site_dir/assets/<name>``.

    Parameters
    ----------
    site_dir : pathlib.Path
        The built site.
    bundle : Bundle
        The package.
    source : pathlib.Path
        A complete folder of it.

    Returns
    -------
    pathlib.Path
        The folder written.
    """
    target = site_dir / "assets" / bundle.name
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for name in bundle.files.values():
        if name.endswith("/"):
            shutil.copytree(source / name, target / name)
        else:
            shutil.copy2(source / name, target / name)
    return target


def on_post_build(config: Any, **kwargs: Any) -> None:
    """MkDocs event: bundle every package of :data:`BUNDLES` into the site just built."""
    for bundle in BUNDLES:
        copy_into(Path(config["site_dir"]), bundle, source_dir(bundle))
