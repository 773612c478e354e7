"""numba's cache folder follows the sources compiled code can depend on (`sffaudit.jit`): an edit
there gives a new folder, an edit elsewhere keeps it, an inherited folder of other sources is
replaced, and pruning never removes a folder in use."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from sffaudit import jit


def test_configured_folder_is_named_by_the_source_hash():
    folder = Path(os.environ["NUMBA_CACHE_DIR"])
    assert folder.name == f"sffaudit-{jit.source_hash()}"
    assert folder.is_dir()


def test_hash_changes_with_any_source(tmp_path, monkeypatch):
    """A copy of the packages hashes equal; one changed byte in a file nobody compiles (a
    constant a kernel may freeze) gives another hash."""
    root = Path(jit.__file__).resolve().parent.parent
    for pkg in ("sffaudit", "simulator"):
        for src in (root / pkg).rglob("*.py"):
            dst = tmp_path / src.relative_to(root)
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(src.read_bytes())
    copy = tmp_path / "sffaudit" / "jit.py"
    monkeypatch.setattr(jit, "__file__", str(copy))
    same = jit.source_hash()
    names = tmp_path / "sffaudit" / "log" / "names.py"
    text = names.read_bytes()
    old, new = b"HARD_BRAKE_MPS2: float = 4.05", b"HARD_BRAKE_MPS2: float = 4.06"
    assert old in text
    names.write_bytes(text.replace(old, new))
    changed = jit.source_hash()
    cli = tmp_path / "sffaudit" / "cli" / "__init__.py"
    cli.write_bytes(cli.read_bytes() + b"\n# an edit no kernel depends on\n")
    after_cli_edit = jit.source_hash()
    monkeypatch.undo()
    assert same == jit.source_hash()
    assert changed != same
    assert after_cli_edit == changed


def test_kernel_sources_hold_every_numba_module_and_what_it_imports():
    root = Path(jit.__file__).resolve().parent.parent
    sources = {p.relative_to(root).as_posix() for p in jit.kernel_sources()}
    assert "simulator/step.py" in sources  # imports numba
    assert "simulator/driver/params.py" in sources  # constants the driver kernels freeze
    assert "sffaudit/log/names.py" in sources
    assert "sffaudit/cli/__init__.py" not in sources
    assert "sffaudit/report/html_report.py" not in sources


def test_child_with_a_foreign_inherited_folder_gets_its_own(tmp_path):
    foreign = tmp_path / "sffaudit-0000000000000000"
    foreign.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(foreign)}
    out = subprocess.run(
        [sys.executable, "-c", "import os, sffaudit; print(os.environ['NUMBA_CACHE_DIR'])"],
        env=env, capture_output=True, text=True, check=True,
    ).stdout.strip()
    assert Path(out).name == f"sffaudit-{jit.source_hash()}"
    assert Path(out).parent == tmp_path


def test_prune_keeps_recent_folders(tmp_path):
    old_s = time.time() - 2 * jit.STALE_AFTER_S
    folders = []
    for i in range(jit.KEEP_VERSIONS + 3):
        f = tmp_path / f"sffaudit-{i:016d}"
        f.mkdir()
        folders.append(f)
    stale = folders[:2]  # beyond the newest KEEP_VERSIONS and unused for long
    for f in stale:
        os.utime(f, (old_s, old_s))
    keep = folders[-1]
    jit._prune(tmp_path, keep)
    left = {p.name for p in tmp_path.iterdir()}
    assert not any(f.name in left for f in stale)
    assert all(f.name in left for f in folders[2:])  # recent ones stay, however many
