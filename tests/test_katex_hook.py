"""docs/hooks/katex.py, the build step that bundles KaTeX (and the search shim) into the site."""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import io
import sys
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("katex_hook", ROOT / "docs" / "hooks" / "katex.py")
assert _spec is not None and _spec.loader is not None
hook = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = hook  # dataclasses look their module up
_spec.loader.exec_module(hook)


def _tarball(path: Path, members: dict[str, bytes]) -> Path:
    with tarfile.open(path, "w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return path


def _integrity(path: Path) -> str:
    return "sha512-" + base64.b64encode(hashlib.sha512(path.read_bytes()).digest()).decode()


KATEX_MEMBERS = {
    "package/dist/katex.min.js": b"var katex;",
    "package/dist/katex.min.css": b".katex{}",
    "package/dist/fonts/KaTeX_Main-Regular.woff2": b"font",
    "package/dist/fonts/sub/ignored.woff2": b"nested",
    "package/dist/katex.js": b"not needed",
    "package/README.md": b"readme",
}


def test_unpack_takes_only_the_bundle(tmp_path):
    tgz = _tarball(tmp_path / "katex.tgz", KATEX_MEMBERS)
    out = hook.unpack(hook.KATEX, tgz, tmp_path / "cache" / "katex")
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == ["fonts/KaTeX_Main-Regular.woff2", "katex.min.css", "katex.min.js"]
    assert hook.KATEX.complete(out)
    # unpacking again replaces the folder, leaving no temporary folder beside it
    hook.unpack(hook.KATEX, tgz, out)
    assert [p.name for p in out.parent.iterdir()] == ["katex"]


def test_unpack_refuses_an_incomplete_tarball(tmp_path):
    tgz = _tarball(tmp_path / "k.tgz", {"package/dist/katex.min.js": b"x"})
    with pytest.raises(ValueError, match="lacks"):
        hook.unpack(hook.KATEX, tgz, tmp_path / "katex")
    assert not (tmp_path / "katex").exists()
    assert list(tmp_path.iterdir()) == [tgz]


def test_integrity_is_checked(tmp_path):
    tgz = _tarball(tmp_path / "k.tgz", KATEX_MEMBERS)
    hook.check_integrity(tgz, _integrity(tgz))
    with pytest.raises(ValueError, match="sha512"):
        hook.check_integrity(tgz, hook.KATEX.integrity)


def test_fetch_checks_the_download(tmp_path, monkeypatch):
    """fetch() runs npm pack, refuses a tarball that is not the pinned one, unpacks the pinned one."""
    tgz = _tarball(tmp_path / "katex-0.0.0.tgz", KATEX_MEMBERS)

    def fake_npm(cmd, check, stdout):
        assert cmd[:2] == ["npm", "pack"] and cmd[3] == f"katex@{hook.KATEX.version}"
        dest = Path(cmd[cmd.index("--pack-destination") + 1])
        (dest / tgz.name).write_bytes(tgz.read_bytes())

    monkeypatch.setattr(hook.subprocess, "run", fake_npm)
    with pytest.raises(ValueError, match="expected"):
        hook.fetch(hook.KATEX, tmp_path / "cache")
    pinned = hook.Bundle("katex", hook.KATEX.version, _integrity(tgz), hook.KATEX.files)
    assert pinned.complete(hook.fetch(pinned, tmp_path / "cache"))


def test_environment_folder_and_copy(tmp_path, monkeypatch):
    src = hook.unpack(hook.KATEX, _tarball(tmp_path / "k.tgz", KATEX_MEMBERS), tmp_path / "ready")
    monkeypatch.setenv("FLEXARM_KATEX_DIR", str(src))
    assert hook.source_dir(hook.KATEX) == src
    site = tmp_path / "site"
    target = hook.copy_into(site, hook.KATEX, src)
    assert target == site / "assets" / "katex"
    assert (target / "fonts" / "KaTeX_Main-Regular.woff2").read_bytes() == b"font"
    monkeypatch.setenv("FLEXARM_KATEX_DIR", str(tmp_path / "empty"))
    with pytest.raises(FileNotFoundError, match="FLEXARM_KATEX_DIR"):
        hook.source_dir(hook.KATEX)


def test_mkdocs_yml_names_the_bundled_files():
    """mkdocs.yml loads exactly what the hook bundles, from the site itself (no CDN)."""
    yaml = pytest.importorskip("yaml")

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    assert "docs/hooks/katex.py" in config["hooks"]
    assert config["theme"]["font"] is False
    bundled = {f"assets/{b.name}/{f}" for b in hook.BUNDLES for f in b.files.values() if not f.endswith("/")}
    loaded = set(config["extra_css"]) | set(config["extra_javascript"]) | set(config["extra"]["polyfills"])
    assert bundled <= loaded
    for url in loaded:
        assert "://" not in url, url
        assert url in bundled or (ROOT / "docs" / url).is_file(), url


def test_fetch_without_npm_says_what_to_do(tmp_path, monkeypatch):
    def no_npm(*args, **kwargs):
        raise FileNotFoundError("npm")

    monkeypatch.setattr(hook.subprocess, "run", no_npm)
    with pytest.raises(FileNotFoundError, match="FLEXARM_KATEX_DIR"):
        hook.fetch(hook.KATEX, tmp_path / "cache")
