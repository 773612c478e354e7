"""Provenance of a run or report: package versions and the version of this code.

Both are fixed for a given installation and checkout, so logs stay byte-identical for the same
seed and code. From a git checkout the code version is the commit (`git_commit`); from an
installed release (a wheel, `pip install .`) it says so: "release 0.1.0 (installed, no git
checkout)".
"""

from __future__ import annotations

import subprocess
from functools import cache
from importlib import metadata
from pathlib import Path

_PACKAGES = ("sffaudit", "numpy", "shapely", "torch", "mcap", "protobuf")


@cache
def package_versions() -> dict[str, str]:
    """Versions of the packages a log's numbers depend on; "missing" when not installed."""
    out: dict[str, str] = {}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def _git(here: Path, *args: str) -> str | None:
    """stdout of `git ARGS` run in `here`, or None when git fails or is absent."""
    try:
        done = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def _release() -> str:
    """The code version when this package is not a git checkout: its release number, and
    whether it is an installed copy (in site-packages) or a bare source tree."""
    try:
        version = metadata.version("sffaudit")
    except metadata.PackageNotFoundError:
        version = "unknown"
    parts = Path(__file__).resolve().parts
    where = "installed" if {"site-packages", "dist-packages"} & set(parts) else "source tree"
    return f"release {version} ({where}, no git checkout)"


@cache
def git_commit() -> str:
    """HEAD of the git checkout this package runs from, with '+dirty' if it has local changes;
    outside a checkout of this project, e.g. `release 0.1.0 (installed, no git checkout)`.

    A checkout counts only when its top level is the folder holding this package, so a copy
    installed into a virtual environment that happens to live inside some git work tree is
    not given that tree's commit."""
    here = Path(__file__).resolve().parent
    top = _git(here, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != here.parent:
        return _release()
    head = _git(here, "rev-parse", "HEAD")
    if not head:
        return _release()
    dirty = _git(here, "status", "--porcelain", "--untracked-files=no")
    return head + ("+dirty" if dirty else "")


@cache
def source_digest() -> str:
    """SHA-256 (hex, first 16) of every Python source of this package, by relative path: a
    code version that also tells two dirty checkouts (or two installed copies) apart."""
    import hashlib

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@cache
def machine() -> dict[str, object]:
    """The machine a run executes on: `cpu_model` (Linux /proc/cpuinfo's "model name", else
    `platform.processor()`, else "unknown") and `cpu_cores` (logical CPUs, `os.cpu_count`)."""
    import os
    import platform

    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu_model": model or platform.processor() or "unknown", "cpu_cores": os.cpu_count()}
