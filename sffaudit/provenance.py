"""Provenance of a run or report: package versions and the git commit of this code.

Both are fixed for a given installation and checkout, so logs stay byte-identical for the same
seed and code.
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


@cache
def git_commit() -> str:
    """HEAD of the checkout this package runs from, with '+dirty' if it has local changes;
    'unknown' outside a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
