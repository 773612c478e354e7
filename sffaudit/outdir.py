"""Publish a whole output folder at once (the audit's report folder); a leaf every part may import.

`publish_folder(out_dir, write, owned=...)` lets `write` build the new folder in a hidden sibling
(`.NAME.<hex>.staging`), carries every entry of the old folder that the writer does not own
(the input log, the user's own files) into it as hard links, fsyncs it, and swaps it with the
old folder in one `renameat2(RENAME_EXCHANGE)`. A reader, or a kill at any instant, sees the old
folder whole or the new one whole, never a mix of two audits; a failure (Ctrl-C, full disk)
removes the staging folder and leaves the old folder untouched. Owned names that the new writer
does not write (a `run.rrd` after `--no-rrd`) are not carried over, so no stale file of an older
audit survives beside the new ones. The folder is locked (`sffaudit.atomic.exclusive`) while it
is built, so two audits into one folder never both publish; leftovers of a killed run (its
staging or old folder) are removed by the next one.

Refused in one line (exit 2): an `out_dir` that is a file, that is or contains the current
folder (it is replaced whole), or where the report would replace one of the command's inputs
(`audit DIR/run.rrd -o DIR`).
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from sffaudit import atomic
from sffaudit.errors import OutputError, OutputExistsError

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
# Leftovers of `sffaudit.atomic.atomic_path` killed mid-write: never carried into a new folder.
_TMP_NAME = re.compile(r"^\..*\.[0-9a-f]{12}\.tmp")


def check_folder(out_dir: Path, owned: Iterable[str], inputs: Iterable[Path] = ()) -> Path:
    """Raise (`OutputExistsError`) if `out_dir` cannot take a new folder of the `owned` names:
    it is a file, it is or contains the current folder, or one of `inputs` is an owned name in
    it. Returns `out_dir` made absolute. Cheap: call it before the work, `publish_folder` calls it
    again."""
    out_dir = Path(os.path.abspath(out_dir))
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputExistsError(
            f"report folder {out_dir} exists and is not a folder; pass another -o."
        )
    cwd = Path.cwd()
    if out_dir == cwd or out_dir in cwd.parents:
        raise OutputExistsError(
            f"report folder {out_dir} is or contains the current folder, which would be replaced "
            "whole; pass -o with a subfolder."
        )
    owned = set(owned)
    for path in inputs:
        path = Path(os.path.abspath(path))
        if path.parent == out_dir and path.name in owned:
            raise OutputExistsError(
                f"the report's {path.name} would replace the input {path}; pass another -o."
            )
    return out_dir


def publish_folder(
    out_dir: Path,
    write: Callable[[Path], Mapping[str, Path]],
    *,
    owned: Iterable[str],
    inputs: Iterable[Path] = (),
) -> dict[str, Path]:
    """Call `write(staging_folder)` and swap the folder it fills in for `out_dir` whole.

    `write` returns name -> path of what it wrote (inside the staging folder); `owned` are every
    name a writer of this kind may write (they are never carried over from the old folder).
    Returns `write`'s mapping with each path moved to `out_dir`. Raises `OutputExistsError` (see
    `check_folder`), `OutputError` for an OS refusal (full disk) or a concurrent writer.
    """
    target, owned = Path(out_dir), set(owned)
    out_dir = check_folder(target, owned, inputs)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(atomic.os_error_line(out_dir, exc)) from None
    with atomic.exclusive(out_dir):
        _recover(out_dir)
        staging = out_dir.with_name(f".{out_dir.name}.{secrets.token_hex(6)}.staging")
        try:
            staging.mkdir()
            written = dict(write(staging))
            if out_dir.is_dir():
                _carry_over(out_dir, staging, owned | set(written))
            _fsync_tree_top(staging)
            if out_dir.is_dir():
                _exchange(staging, out_dir)  # staging now holds the old folder
                shutil.rmtree(staging, ignore_errors=True)
            else:
                os.rename(staging, out_dir)
            atomic.fsync_path(out_dir.parent)
        except BaseException as exc:
            shutil.rmtree(staging, ignore_errors=True)  # the new folder, or after the swap the old
            if isinstance(exc, OSError):
                raise OutputError(
                    atomic.os_error_line(out_dir, exc, "the previous report is unchanged")
                ) from None
            if isinstance(exc, OutputError):
                raise OutputError(
                    f"cannot write the report folder {out_dir} ({exc}); "
                    "the previous report is unchanged."
                ) from None
            raise
    return {name: target / Path(p).relative_to(staging) for name, p in written.items()}


def _recover(out_dir: Path) -> None:
    """Remove the staging folders of killed runs; put back an old folder that a killed
    fallback swap (two renames) had moved aside."""
    prefix = f".{out_dir.name}."
    for entry in out_dir.parent.iterdir():
        if not entry.name.startswith(prefix):
            continue
        if entry.name.endswith(".old") and not out_dir.exists():
            os.rename(entry, out_dir)
        elif entry.name.endswith((".staging", ".old")):
            shutil.rmtree(entry, ignore_errors=True)


def _carry_over(old: Path, new: Path, owned: set[str]) -> None:
    """Hard-link (copy where links fail) every entry of `old` not in `owned` into `new`."""
    for entry in os.scandir(old):
        if entry.name in owned or _TMP_NAME.match(entry.name):
            continue
        dst = new / entry.name
        if entry.is_symlink():
            os.symlink(os.readlink(entry.path), dst)
        elif entry.is_dir():
            shutil.copytree(entry.path, dst, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry.path, dst)


def _link_or_copy(src: str, dst: str | Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _fsync_tree_top(folder: Path) -> None:
    """fsync the regular files directly in `folder`, then the folder itself."""
    for entry in os.scandir(folder):
        if entry.is_file(follow_symlinks=False):
            atomic.fsync_path(Path(entry.path))
    atomic.fsync_path(folder)


def _exchange(a: Path, b: Path) -> None:
    """Swap folders `a` and `b` atomically (Linux renameat2 RENAME_EXCHANGE); where the call or
    the file system lacks it, two renames (a kill between them is undone by `_recover`)."""
    libc = ctypes.CDLL(None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is not None:
        if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
            return
        code = ctypes.get_errno()
        if code not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
            raise OSError(code, os.strerror(code), str(b))
    aside = b.with_name(f".{b.name}.{secrets.token_hex(6)}.old")
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)
