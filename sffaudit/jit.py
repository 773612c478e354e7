"""Where numba keeps its compiled kernels: one cache folder per version of our sources.

numba's on-disk cache (`@njit(cache=True)`) is checked against the file that defines a kernel
only. A kernel that calls a helper from another file, or reads a constant imported from another
module (numba freezes global values at compile time), would keep its stale machine code after that
other file changes. Instead of patching numba's cache objects, we point numba's documented cache
setting (`NUMBA_CACHE_DIR`) at a folder named by a hash of every source compiled code can
depend on (`kernel_sources`: the modules that import numba and, transitively, every module of
ours they import): any edit there gives a fresh folder, an edit elsewhere (the CLI, the report)
keeps the compiled kernels, and identical sources (a clean clone, CI, an installed wheel) share
one. This lets compiled helpers live in one module per package and be called from any other
(`sffaudit/sff/kernels/geometry.py`, `simulator/kernels.py`).

The folder is `$NUMBA_CACHE_DIR/sffaudit-<hash>` when the user set `NUMBA_CACHE_DIR`, else
`$XDG_CACHE_HOME/sffaudit/numba/sffaudit-<hash>` (`~/.cache/...`); folders beyond the newest
`KEEP_VERSIONS` that no import touched for a week are removed. `configure()` runs once, from
`sffaudit/__init__.py`, before any of our kernels is defined.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

KEEP_VERSIONS = 4
STALE_AFTER_S = 7 * 24 * 3600.0  # a folder unused this long may go (never one in use now)
_ENV = "NUMBA_CACHE_DIR"
_USER_ENV = "SFFAUDIT_USER_NUMBA_CACHE_DIR"  # the user's own setting, kept for child processes
_ROOTS = ("sffaudit", "simulator")


_FROM = re.compile(
    rb"^[ \t]*from[ \t]+((?:sffaudit|simulator)[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M
)
_USES_NUMBA = re.compile(rb"^[ \t]*(?:from|import)[ \t]+numba\b", re.M)
_IMPORT = re.compile(rb"^[ \t]*import[ \t]+((?:sffaudit|simulator)[\w.]*)", re.M)


def _module_file(here: Path, dotted: str) -> Path | None:
    """The file of module `dotted` under `here` (`a/b.py` or `a/b/__init__.py`), or None."""
    base = here.joinpath(*dotted.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(here: Path, text: bytes) -> set[Path]:
    """Files of our modules that `text` imports: the module of every `from M import names`
    (and each name that is itself a submodule of M) and of every `import M`."""
    found: set[Path] = set()
    for match in _FROM.finditer(text):
        module = match.group(1).decode()
        names = re.findall(rb"\w+", re.sub(rb"#[^\n]*", b"", match.group(2)))
        for dotted in (module, *(f"{module}.{n.decode()}" for n in names)):
            path = _module_file(here, dotted)
            if path is not None:
                found.add(path)
    for match in _IMPORT.finditer(text):
        path = _module_file(here, match.group(1).decode())
        if path is not None:
            found.add(path)
    return found


def kernel_sources() -> list[Path]:
    """Every source numba's compiled code can depend on: the files of the `sffaudit` and
    `simulator` packages that import numba, and, transitively, every module of ours they
    import (a kernel freezes the values of globals it reads, wherever they are defined).
    Sorted; found by scanning import statements, so an edit elsewhere (the CLI, the report)
    keeps the cache."""
    here = Path(__file__).resolve().parent.parent
    todo = [
        path
        for root in _ROOTS
        for path in sorted((here / root).rglob("*.py"))
        if _USES_NUMBA.search(path.read_bytes())
    ]
    seen = set(todo)
    while todo:
        for dep in _imports(here, todo.pop().read_bytes()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return sorted(seen)


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) over the relative path and bytes of every file of
    `kernel_sources()`, in sorted order."""
    here = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for path in kernel_sources():
        h.update(str(path.relative_to(here)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _base_dir() -> Path:
    inherited = Path(os.environ.get(_ENV, ""))
    if inherited.name.startswith("sffaudit-"):  # a parent process's folder: go beside it
        return inherited.parent
    user = os.environ.get(_USER_ENV)
    if user:
        return Path(user)
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "sffaudit" / "numba"


def _prune(parent: Path, keep: Path) -> None:
    """Remove our sibling cache folders beyond the newest `KEEP_VERSIONS` that nobody has
    imported for `STALE_AFTER_S` (each import touches its folder), so that two checkouts of other
    versions running at once never delete each other's live cache."""
    try:
        dirs = [(p.stat().st_mtime, p) for p in parent.iterdir() if p.name.startswith("sffaudit-")]
    except OSError:
        return
    dirs.sort(reverse=True)
    now = time.time()
    for mtime, old in dirs[KEEP_VERSIONS:]:
        if old != keep and now - mtime > STALE_AFTER_S:
            shutil.rmtree(old, ignore_errors=True)


def cache_dir() -> Path:
    """The cache folder for this version of the sources (created; falls back to the temp dir
    when the preferred location is not writable)."""
    name = f"sffaudit-{source_hash()}"
    for base in (_base_dir(), Path(tempfile.gettempdir()) / "sffaudit-numba"):
        target = base / name
        try:
            target.mkdir(parents=True, exist_ok=True)
            os.utime(target)
        except OSError:
            continue
        _prune(base, target)
        return target
    return Path(tempfile.gettempdir())


def configure() -> Path:
    """Point numba's cache at `cache_dir()`; idempotent. Returns the folder.

    A `NUMBA_CACHE_DIR` inherited from a parent process of other sources is replaced by this
    version's folder beside it."""
    current = os.environ.get(_ENV, "")
    if current and Path(current).name == f"sffaudit-{source_hash()}":
        return Path(current)
    if current and not Path(current).name.startswith("sffaudit-"):
        os.environ.setdefault(_USER_ENV, current)
    target = cache_dir()
    os.environ[_ENV] = str(target)
    if "numba" in sys.modules:  # imported before us: let numba re-read its environment
        from numba.core import config

        config.reload_config()
    return target
