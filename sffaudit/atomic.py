"""Atomic file output and exclusive ownership of an output path; a leaf every part may import.

`atomic_path` writes to a temporary name beside the target, fsyncs it and `os.replace`s it on;
a failure (exception, Ctrl-C, full disk) never leaves a half-written file and never touches any
other file in the folder: a reader sees either the old file or the new one. `exclusive` holds an
`fcntl.flock` on a lock file beside an output for as long as one writer owns it, so two writers
of one path (two `record --force`, two imports, two audits into one folder) never both proceed:
the second fails at once in one line. `owned_output` adds the "exists and no --force" check under
that lock. OS errors (ENOSPC, EACCES, ...) become one `OutputError` line naming the path.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path

from sffaudit.errors import OutputError, OutputExistsError
from sffaudit.interrupt import sigint_blocked

LOCK_SUFFIX = ".lock"


def os_error_line(path: Path, exc: OSError, kept: str = "nothing half-written was kept") -> str:
    """One line for an OS refusal while writing `path`: the path, the OS's reason, what is left."""
    reason = exc.strerror or errno.errorcode.get(exc.errno or 0, "") or str(exc)
    return f"cannot write {path}: {reason}; {kept}."


def make_parent(target: Path) -> Path:
    """Create `target`'s folder (and its parents) if missing; an OS refusal (a parent that is a
    file, a full disk, no permission) is one `OutputError` line naming `target`."""
    try:
        Path(target).parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(os_error_line(Path(target), exc, "nothing was written")) from None
    return Path(target)


def fsync_path(path: Path) -> None:
    """Flush a written file (or a folder's entries) to the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yield a temporary path in `target`'s folder; on success fsync it and move it onto `target`.

    The temporary file is removed if the body raises. The temporary name keeps `target`'s
    suffix so writers that choose a format from the extension (pyarrow, rerun) still work. An
    `OSError` (disk full, permission) becomes an `OutputError` line.
    """
    target = Path(target)
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
    try:
        # Mode 0o666 minus the umask, like a plain open(); mkstemp would make reports owner-only.
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        yield tmp
        fsync_path(tmp)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            line = os_error_line(target, exc, "the previous file is unchanged")
            raise OutputError(line) from None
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


def lock_path(target: Path) -> Path:
    """The lock file that guards `target`: a hidden sibling, `.NAME.lock`."""
    target = Path(target)
    return target.with_name(f".{target.name}{LOCK_SUFFIX}")


@contextlib.contextmanager
def exclusive(target: Path) -> Iterator[None]:
    """Own `target` for the block: an exclusive, non-blocking `flock` on `lock_path(target)`.

    Raises `OutputError` at once if another process holds it. The lock file is removed when the
    block ends (a SIGKILL leaves it behind, unlocked: the next writer takes it over). A lock file
    unlinked by its previous owner between our open and our lock is detected (inode check) and
    opened again, so two writers can never both hold the lock of one path.
    """
    lock = lock_path(Path(target))
    if not lock.parent.is_dir():
        raise OutputError(f"cannot write {target}: its folder {lock.parent} does not exist.")
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputError(os_error_line(Path(target), exc)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(
                f"{target} is being written by another process (lock {lock}); wait for it to "
                "finish or choose another path."
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # we locked a file its owner had already unlinked: take the new one
    try:
        yield
    finally:
        with sigint_blocked():  # a Ctrl-C here must not leave the lock file behind
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)


@contextlib.contextmanager
def owned_output(target: Path, force: bool = False) -> Iterator[Path]:
    """`exclusive(target)` plus the checks every writer of one output path needs: `target` must
    not be a folder, and must not exist unless `force` (else `OutputExistsError`). Yields
    `target`; the lock is held until the block ends."""
    target = Path(target)
    if str(target) in ("", "."):
        raise OutputError("the output path is empty; give a file name with -o.")
    with exclusive(target):
        if target.is_dir():
            raise OutputExistsError(f"{target} is a folder; give a file path for the output.")
        if target.exists() and not force:
            raise OutputExistsError(
                f"{target} already exists; pass --force to overwrite it or choose another path."
            )
        yield target


@contextlib.contextmanager
def partial_output(target: Path, force: bool = False) -> Iterator[Path]:
    """Own `target` (`owned_output`) and yield a fresh hidden partial path beside it; when the
    block succeeds the partial is fsynced and moved onto `target`, otherwise it is removed (also
    after Ctrl-C or a full disk), so a failed writer leaves neither a partial nor a changed
    `target`. For writers that publish only a complete file (`import`)."""
    with owned_output(target, force) as out, atomic_path(out) as tmp:
        yield tmp
