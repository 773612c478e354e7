"""info(path): what a recording holds, cheaply (from the MCAP summary section when present);
`rounded` and `summary_rows` turn it into clean JSON and a human-readable table."""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from sffaudit.errors import InputFileError, LogFormatError
from sffaudit.log import reader, validate
from sffaudit.log.types import RunMeta
from sffaudit.log.writer import RUN_END_METADATA, RUN_METADATA, STATE_TOPIC


def scenario_name(source: str, scenario: Mapping[str, Any]) -> str:
    """A short name of the scenario a log records: its "name" when it has one, else a
    description (our town with its preset and N NPCs, or the SUMO files a drive came from; a
    town log without a preset predates presets and was made in the `classic` town)."""
    if scenario.get("name"):
        return str(scenario["name"])
    if source == "sumo" or "fcd" in scenario:
        return f"SUMO drive {scenario.get('fcd', '?')} on {scenario.get('net', '?')}"
    if "town" in scenario:
        preset = scenario.get("preset") or "classic"
        return f"sffaudit town ({preset}), {scenario.get('n_npcs', '?')} NPCs"
    return source or "unknown"


def _level_name(aggression: Any) -> Any:
    """The aggression level's name (the scenario stores the level with its parameters)."""
    if isinstance(aggression, Mapping):
        return aggression.get("name")
    return aggression


def rounded(value: Any, digits: int = 12) -> Any:
    """`value` with every float rounded to `digits` significant digits (0.009000000000000001
    becomes 0.009) and non-finite floats as None, so that it dumps as clean JSON."""
    if isinstance(value, float):
        return float(f"{value:.{digits}g}") if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [rounded(v, digits) for v in value]
    return value


def summary_rows(described: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(field, value) rows of an `info` description for people: sizes in MB, durations in s,
    the run's state in words."""
    d = described
    end = d.get("end") or {}
    if d.get("interrupted") and "steps_claimed" in end:  # a close that miscounts its steps
        state = f"interrupted ({end.get('reason')})"
    elif d.get("interrupted"):
        state = "interrupted (closed cleanly)"
    elif d.get("truncated"):
        state = "truncated (read up to its last whole chunk)"
    else:
        state = "complete" if d.get("complete") else "incomplete (no run_end record)"
    aggression = d.get("aggression")
    return [
        ("file", str(d.get("path"))),
        ("size", f"{d.get('size_bytes', 0) / 1e6:.1f} MB"),
        ("source", str(d.get("source"))),
        ("scenario", str(d.get("scenario"))),
        ("aggression", str(_level_name(aggression)) if aggression is not None else "-"),
        ("policy", str(d.get("policy"))),
        ("seed", str(d.get("seed"))),
        ("steps", f"{d.get('steps', 0):,}"),
        ("duration", f"{d.get('duration_s', 0.0):.2f} s (dt {d.get('dt_s', 0.0):g} s)"),
        ("ego id", str(d.get("ego_id"))),
        ("state", state),
        ("code version", str(d.get("git_commit"))),
        ("schema version", str(d.get("schema_version"))),
    ]


def _describe(
    path: Path,
    meta: RunMeta,
    channels: dict[str, dict[str, Any]],
    duration_s: float,
    end: dict[str, Any] | None,
    complete: bool,
    truncated: bool,
) -> dict[str, Any]:
    scenario = dict(meta.scenario)
    return {
        "path": str(path),
        "size_bytes": path.stat().st_size,
        "schema_version": meta.schema_version,
        "source": meta.source,
        "channels": channels,
        "steps": channels.get(STATE_TOPIC, {}).get("messages", 0),
        "duration_s": duration_s,
        "dt_s": meta.dt_s,
        "scenario": scenario_name(meta.source, scenario),
        "aggression": scenario.get("aggression"),
        "policy": meta.policy,
        "seed": meta.seed,
        "ego_id": meta.ego_id,
        "git_commit": meta.git_commit,
        "complete": complete,
        "truncated": truncated,
        "interrupted": bool(end.get("interrupted", False)) if end else False,
        "end": end,
    }


def _from_summary(path: Path) -> dict[str, Any] | None:
    """The description from the summary section, or None if the file has no readable one."""
    size = path.stat().st_size
    with path.open("rb") as f:
        try:
            mcap = SeekingReader(f, record_size_limit=size)
            summary = mcap.get_summary()
            if summary is None or summary.statistics is None:
                return None
            metadata = {m.name: dict(m.metadata) for m in mcap.iter_metadata()}
        except (McapError, ValueError, OSError, EOFError, struct.error, KeyError, IndexError):
            # a damaged summary: fall back to the full record walk, which names the problem
            return None
    if RUN_METADATA not in metadata:
        return None
    where = str(path)
    meta_dict = reader.json_record(metadata[RUN_METADATA].get("json"), f"{where}: run metadata")
    if not isinstance(meta_dict, dict):
        raise LogFormatError(f"{where}: the 'run' metadata is not a JSON object.")
    try:
        meta = RunMeta.from_dict(meta_dict)
    except TypeError as exc:
        raise LogFormatError(f"{where}: the 'run' metadata lacks fields ({exc}).") from None
    end = None
    if RUN_END_METADATA in metadata:
        end = reader.json_record(metadata[RUN_END_METADATA].get("json"), f"{where}: run_end")
        validate.check_run_end(end, where)
    stats = summary.statistics
    channels = {
        ch.topic: {
            "schema": summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "",
            "messages": int(stats.channel_message_counts.get(cid, 0)),
        }
        for cid, ch in sorted(summary.channels.items())
    }
    duration = (
        (stats.message_end_time - stats.message_start_time) / 1e9 if stats.message_count else 0.0
    )
    steps = int(channels.get(STATE_TOPIC, {}).get("messages", 0))
    end, mismatch = validate.reconcile_run_end(end, steps)
    return _describe(path, meta, channels, duration, end, end is not None and not mismatch, False)


def info(path: str | Path) -> dict[str, Any]:
    """Describe a recording: channels (schema name, message count), steps, duration [s],
    scenario name and aggression, policy, seed, complete/truncated/interrupted.

    Uses the summary section when the file has one; a truncated file is read in full (up to
    its last whole chunk) instead. Raises `InputFileError` / `LogFormatError` like `read`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path} does not exist or is not a file; give an .mcap recording.")
    described = _from_summary(path)
    if described is not None:
        return described
    run = reader.read(path, allow_truncated=True)
    channels = {topic: dict(c) for topic, c in sorted(run.channels.items())}
    return _describe(
        path, run.meta, channels, reader.duration_s(run), run.end, run.complete, run.truncated
    )
