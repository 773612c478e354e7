"""Atomic file output, a leaf every part may import: write to a temporary name beside the target,
then `os.replace`.

A failure (exception, Ctrl-C, full disk) never leaves a half-written report file and never
touches any other file in the folder; a reader sees either the old file or the new one.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yield a temporary path in `target`'s folder; on success move it onto `target`.

    The temporary file is removed if the body raises. The temporary name keeps `target`'s
    suffix so writers that choose a format from the extension (pyarrow, rerun) still work.
    """
    target = Path(target)
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
    # Mode 0o666 minus the umask, like a plain open(); mkstemp would make reports owner-only.
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text(target: Path, text: str) -> Path:
    """Write UTF-8 text atomically; returns `target`."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def write_bytes(target: Path, data: bytes) -> Path:
    """Write bytes atomically; returns `target`."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def write_with(target: Path, writer: Callable[[Path], object]) -> Path:
    """Call `writer(tmp_path)` and move the result onto `target` atomically; returns `target`."""
    with atomic_path(target) as tmp:
        writer(tmp)
    return Path(target)
