"""Driver of the kill-at-every-write test (run as `python -m tests.robustness._outputs_kill DIR`).

Records and audits two short logs (A, B), publishes report A into DIR/out the way `sffaudit
audit` does (`sffaudit.outdir.publish_folder` around `write_report`), and remembers the hashes
of the old (A) and new (B) report. Then, for every file-system mutation that publishing B over A
makes (each open for writing, fsync, link, mkdir, rename, replace, unlink, rmdir and the folder
swap: counted in a dry run), a forked child publishes B and sends itself SIGKILL or SIGINT at
that mutation. After each child the folder must hold the old report or the new one whole, the
unrelated files beside it intact; after SIGINT nothing else may remain; after SIGKILL only a
staging folder and a lock file, which the next publish removes (checked once per kind of
leftover). Prints one JSON line.
"""

from __future__ import annotations

import builtins
import hashlib
import io
import json
import os
import shutil
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sffaudit import outdir
from sffaudit.audit import AuditConfig, audit
from sffaudit.log import read
from sffaudit.record import record_run
from sffaudit.report import REPORT_FILES, write_report

UNRELATED = {"notes.txt": b"my own notes\n", "log_a.mcap": b""}  # log_a: the input, filled in
RRD = "run.rrd"  # rerun stamps a recording id: compared as "the old bytes" or "not the old"


def hashes(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def classify(folder: Path, old: dict[str, str], new: dict[str, str]) -> str:
    """'old' or 'new' when `folder` holds that report whole with the unrelated files, else a
    description of the mix."""
    if not folder.is_dir():
        return "missing"
    got = hashes(folder)
    entries = sorted(p.name for p in folder.iterdir())
    if entries != sorted(got):
        return f"subfolders {entries}"
    if got == old:
        return "old"
    rest = {k: v for k, v in got.items() if k != RRD}
    if rest == {k: v for k, v in new.items() if k != RRD} and got.get(RRD) not in (None, old[RRD]):
        return "new"
    return f"mixed {sorted(k for k in got if got[k] != old.get(k))}"


class Tripwire:
    """Counts file-system mutations; at the `at`-th one sends `sig` to this process."""

    def __init__(self, at: int | None, sig: int | None) -> None:
        self.n, self.at, self.sig, self.where = 0, at, sig, ""

    def hit(self, what: str) -> None:
        self.n += 1
        if self.n == self.at and self.sig is not None:
            self.where = what
            os.kill(os.getpid(), self.sig)

    def install(self) -> None:
        def wrap(fn: Callable[..., Any], name: str, writes: Callable[..., bool]) -> Callable:
            def inner(*a: Any, **k: Any) -> Any:
                if writes(*a, **k):
                    self.hit(name)
                return fn(*a, **k)

            return inner

        always = lambda *a, **k: True  # noqa: E731
        for name in ("fsync", "link", "symlink", "mkdir", "rename", "replace", "unlink", "rmdir"):
            setattr(os, name, wrap(getattr(os, name), name, always))
        write_flags = os.O_WRONLY | os.O_RDWR | os.O_CREAT
        os.open = wrap(os.open, "open", lambda p, flags, *a, **k: bool(flags & write_flags))
        mode_writes = lambda f, mode="r", *a, **k: any(c in mode for c in "wax+")  # noqa: E731
        builtins.open = io.open = wrap(io.open, "open", mode_writes)
        outdir._exchange = wrap(outdir._exchange, "exchange", always)


def publish(out: Path, result: Any, log: Path) -> None:
    outdir.publish_folder(
        out, lambda d: write_report(result, d, rrd=True), owned=REPORT_FILES, inputs=[log]
    )


def reset(out: Path, pristine: Path) -> None:
    shutil.rmtree(out, ignore_errors=True)
    for leftover in out.parent.glob(f".{out.name}.*"):
        shutil.rmtree(leftover) if leftover.is_dir() else leftover.unlink()
    shutil.copytree(pristine, out)


def child(out: Path, result: Any, log: Path, at: int | None, sig: int | None) -> None:
    """In a forked child: publish with the tripwire set; exit 0 done, 130 interrupted."""
    wire = Tripwire(at, sig)
    wire.install()
    try:
        publish(out, result, log)
    except KeyboardInterrupt:
        os._exit(130)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent
        sys.stderr.write(f"child failed: {exc!r}\n")
        os._exit(3)
    sys.stdout.flush()
    os._exit(0 if at is None or wire.n < at else 4)


def run_child(*args: Any) -> int:
    pid = os.fork()
    if pid == 0:
        child(*args)
    _, status = os.waitpid(pid, 0)
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


def count_points(out: Path, result: Any, log: Path) -> int:
    """Mutations of one uninterrupted publish (a child with the tripwire counting only)."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_fd)
        wire = Tripwire(None, None)
        wire.install()
        publish(out, result, log)
        os.write(write_fd, str(wire.n).encode())
        os._exit(0)
    os.close(write_fd)
    os.waitpid(pid, 0)
    return int(os.read(read_fd, 64).decode())


def main(work: Path) -> dict[str, Any]:
    logs = {}
    for name, seed in (("a", 1), ("b", 2)):
        logs[name] = work / f"log_{name}.mcap"
        record_run(logs[name], seed=seed, steps=100, n_npcs=8, force=True)
    res_a, res_b = (audit(read(logs[k]), AuditConfig()) for k in ("a", "b"))
    out = work / "out"
    out.mkdir()
    shutil.copy(logs["a"], out / "log_a.mcap")  # the input beside its report, as `demo` does
    (out / "notes.txt").write_bytes(UNRELATED["notes.txt"])
    publish(out, res_a, out / "log_a.mcap")
    old = hashes(out)
    pristine = work / "pristine"
    shutil.copytree(out, pristine)
    newdir = work / "new"
    shutil.copytree(pristine, newdir)
    publish(newdir, res_b, newdir / "log_a.mcap")
    new = hashes(newdir)
    assert classify(newdir, old, new) == "new" and classify(out, old, new) == "old"
    points = count_points(out, res_b, out / "log_a.mcap")
    reset(out, pristine)
    outcomes: list[dict[str, Any]] = []
    seen: set[tuple[str, ...]] = set()  # leftover kinds whose clean-up was checked (once each)
    for sig in (signal.SIGKILL, signal.SIGINT):
        for at in range(1, points + 1):
            reset(out, pristine)
            code = run_child(out, res_b, out / "log_a.mcap", at, sig)
            state = classify(out, old, new)
            left = sorted(p.name for p in work.iterdir() if p.name.startswith(".out."))
            healed = True
            kinds = tuple(sorted({name.rsplit(".", 1)[-1] for name in left}))
            if left and kinds not in seen:  # a SIGKILL's leftovers: the next publish clears them
                seen.add(kinds)
                run_child(out, res_b, out / "log_a.mcap", None, None)
                healed = classify(out, old, new) == "new" and not any(
                    p.name.startswith(".out.") for p in work.iterdir()
                )
            outcomes.append(
                {"sig": signal.Signals(sig).name, "at": at, "code": code, "state": state,
                 "left": left, "healed": healed}
            )
    return {"points": points, "outcomes": outcomes}


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
