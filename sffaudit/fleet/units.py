"""A fleet's work units: which logs, under which names, keyed by what, and the audit of one.

A unit is one log. Its key is the SHA-256 of (the log's SHA-256, the audit configuration, the
code version: git commit and a digest of the package's sources), so a finished unit is reused
only when nothing that determines its result changed. A unit's output is the folder
`OUT/logs/<name>/` holding the per-log report and, written last, `fleet_unit.json` (the unit's
key and its rows for the fleet tables). The folder is published whole (`sffaudit.outdir`, as
for a single audit), so a unit killed halfway leaves no folder that looks finished, and a
folder without a matching `fleet_unit.json` is never trusted.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import resource
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sffaudit.errors import InputFileError, SffauditError
from sffaudit.fleet.rows import unit_rows

UNIT_FILE = "fleet_unit.json"
LOGS_DIR = "logs"
LOG_SUFFIXES = (".mcap",)


@dataclass(frozen=True)
class FleetUnit:
    """One log to audit. name: its folder under OUT/logs (the file stem, made unique with the
    first 8 hex digits of its SHA-256 when two logs share a stem); path: the log; sha256: of
    its bytes; key: the unit key (module docstring); out_dir: OUT/logs/<name>; config: the
    `AuditConfig` fields; rrd: write run.rrd."""

    name: str
    path: str
    sha256: str
    key: str
    out_dir: str
    config: dict[str, Any]
    rrd: bool = True


def is_glob(text: str) -> bool:
    """Does `text` hold a glob wildcard (`*`, `?`, `[`)?"""
    return any(ch in text for ch in "*?[")


def discover(paths: Iterable[str | Path]) -> list[Path]:
    """The logs named by `paths`: a file is itself, a folder every `*.mcap` below it (sorted), a
    glob its matches. Duplicates (by resolved path) are dropped, the order kept. Raises
    `InputFileError` for a path that does not exist or a glob/folder that names no log."""
    found: list[Path] = []
    for raw in paths:
        text = str(raw)
        if is_glob(text) and not Path(text).exists():
            matches = sorted(Path(m) for m in glob.glob(text, recursive=True))
            logs = [m for m in matches if m.is_file() and m.suffix in LOG_SUFFIXES]
            if not logs:
                raise InputFileError(f"{text}: the pattern matches no .mcap log.")
            found.extend(logs)
        elif Path(text).is_dir():
            logs = sorted(p for p in Path(text).rglob("*") if p.suffix in LOG_SUFFIXES)
            logs = [p for p in logs if p.is_file()]
            if not logs:
                raise InputFileError(f"{text}: the folder holds no .mcap log.")
            found.extend(logs)
        elif Path(text).is_file():
            found.append(Path(text))
        else:
            raise InputFileError(f"{text}: no such file or folder.")
    seen: set[Path] = set()
    unique = []
    for p in found:
        r = p.resolve()
        if r not in seen:
            seen.add(r)
            unique.append(p)
    return unique


def file_sha256(path: Path, chunk_bytes: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk_bytes):
            h.update(block)
    return h.hexdigest()


def code_version() -> str:
    """The code version a unit key holds: git commit (or release) and the source digest."""
    from sffaudit.provenance import git_commit, source_digest

    return f"{git_commit()} src {source_digest()}"


def unit_key(log_sha256: str, config: dict[str, Any], code: str) -> str:
    text = json.dumps({"log": log_sha256, "config": config, "code": code}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def plan(logs: list[Path], out: Path, config: Any, *, rrd: bool = True) -> list[FleetUnit]:
    """One unit per log, with unique names and keys (`config`: an `AuditConfig`)."""
    cfg = dataclasses.asdict(config)
    code = code_version()
    shas = [file_sha256(p) for p in logs]
    stems = [p.stem for p in logs]
    units = []
    taken: set[str] = set()
    for p, sha, stem in zip(logs, shas, stems, strict=True):
        name = stem if stems.count(stem) == 1 else f"{stem}-{sha[:8]}"
        base, k = name, 2
        while name in taken:  # two copies of one log: same stem and content
            name, k = f"{base}-{k}", k + 1
        taken.add(name)
        units.append(
            FleetUnit(
                name=name,
                path=str(p),
                sha256=sha,
                key=unit_key(sha, cfg, code),
                out_dir=str(out / LOGS_DIR / name),
                config=cfg,
                rrd=rrd,
            )
        )
    return units


def finished(unit: FleetUnit) -> dict[str, Any] | None:
    """The recorded result of `unit` if its folder holds a complete unit with the same key."""
    marker = Path(unit.out_dir) / UNIT_FILE
    try:
        done = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(done, dict) or done.get("key") != unit.key or done.get("status") != "ok":
        return None
    return done


def _peak_rss_mb() -> float:
    """This process's peak resident set size [MB] (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def audit_unit(unit: FleetUnit) -> dict[str, Any]:
    """Audit one log into its folder (or reuse a finished unit); returns the unit's record:
    key, name, status "ok" | "failed", reason (one line, for a failed unit), rows (the fleet
    table rows, `fleet.rows.unit_rows`), resumed, wall_s and cpu_s [s], peak_rss_mb [MB]."""
    done = finished(unit)
    if done is not None:
        return {**done, "resumed": True, "peak_rss_mb": _peak_rss_mb()}
    from sffaudit.audit import AuditConfig, audit
    from sffaudit.log import read
    from sffaudit.outdir import publish_folder
    from sffaudit.report import REPORT_FILES, write_report

    t0, c0 = time.perf_counter(), time.process_time()
    record: dict[str, Any] = {"key": unit.key, "name": unit.name, "path": unit.path}

    def write(staging: Path) -> dict[str, Path]:
        """The log's report, then (last) the unit's record: the folder is published whole."""
        paths = write_report(result, staging, rrd=unit.rrd)
        record.update(status="ok", reason="", rows=unit_rows(result, unit.name))
        record.update(wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
        (staging / UNIT_FILE).write_text(json.dumps(_jsonable(record)), encoding="utf-8")
        return {**paths, UNIT_FILE: staging / UNIT_FILE}

    try:
        log = read(unit.path)
        result = audit(log, AuditConfig(**unit.config))
        publish_folder(
            Path(unit.out_dir), write, owned=(*REPORT_FILES, UNIT_FILE), inputs=[Path(unit.path)]
        )
    except SffauditError as exc:
        record.update(status="failed", reason=str(exc).splitlines()[0] if str(exc) else "error")
    except Exception as exc:  # one bad log must not end the fleet: recorded, shown, retried
        record.update(status="failed", reason=f"{type(exc).__name__}: {exc}".splitlines()[0])
    record.setdefault("wall_s", time.perf_counter() - t0)
    record.setdefault("cpu_s", time.process_time() - c0)
    return {**record, "resumed": False, "peak_rss_mb": _peak_rss_mb()}


def _jsonable(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars plain Python."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
