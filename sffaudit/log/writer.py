"""RunWriter: one run -> one MCAP file (zstd chunks, protobuf messages).

Payloads come from codec.py (wire-format encoders that write protobuf's bytes), records from
mcap_fast.McapWriter (byte-identical to mcap's own Writer, a few us per message).

Layout: header, metadata `run` (RunMeta JSON), attachment `town.json` (RoadMap JSON), then the
chunks of `/sim/state`, `/sim/lights`, `/ego/decision`, `/sim/events` (and optional viz
channels), then the last chunk, metadata `run_end` and the summary. The file is written in
place, chunk by chunk, so a hard kill leaves a prefix that `sffaudit.log.read` recovers up to its
last whole chunk; `run_end` follows the last chunk, so it never counts steps the file lacks.
Nothing in the file depends on the wall clock: same input, byte-identical file.

Ownership: the writer holds `sffaudit.atomic.exclusive` on its path from open to close, so a
second writer of the same path (two `record --force`) fails at once. SIGINT is blocked while a
step's messages are added and during the whole close, so a step is all in or all out and a close
is complete. An OS error while writing (full disk) removes the file and raises one
`OutputError` line: nothing half-written is left.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Sequence
from contextlib import AbstractContextManager, ExitStack
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from google.protobuf.descriptor import FileDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import Message as ProtoMessage

from sffaudit import atomic
from sffaudit.errors import ConfigError, OutputError
from sffaudit.interrupt import StopRequest, deferred_sigint, sigint_blocked
from sffaudit.log import codec
from sffaudit.log.mcap_fast import McapWriter
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import (
    SCHEMA_VERSION,
    ActorStates,
    Decision,
    Event,
    RunMeta,
    TrafficLights,
)

STATE_TOPIC = "/sim/state"
LIGHTS_TOPIC = "/sim/lights"
DECISION_TOPIC = "/ego/decision"
EVENTS_TOPIC = "/sim/events"
SCENE_TOPIC = "/viz/scene"
TF_TOPIC = "/tf"
RUN_METADATA = "run"
RUN_END_METADATA = "run_end"
TOWN_ATTACHMENT = "town.json"
MCAP_PROFILE = ""  # no ROS profile: plain protobuf channels
MCAP_LIBRARY = f"sffaudit-log/{SCHEMA_VERSION}"

_CORE_CHANNELS = (
    (STATE_TOPIC, "ActorStates"),
    (LIGHTS_TOPIC, "TrafficLights"),
    (DECISION_TOPIC, "Decision"),
    (EVENTS_TOPIC, "Event"),
)


def dumps_json(obj: Any, what: str) -> str:
    """Deterministic strict JSON (sorted keys, no NaN); numpy values become numbers/lists."""

    def default(o: Any) -> Any:
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, (set, frozenset)):
            return sorted(o)
        if hasattr(o, "items"):
            return dict(o.items())
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"{type(o).__name__} is not JSON serialisable")

    try:
        return json.dumps(obj, sort_keys=True, allow_nan=False, default=default)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"The {what} cannot be written as JSON ({exc}).") from None


def file_descriptor_set(message_class: Any) -> FileDescriptorSet:
    """The .proto files defining `message_class` and their dependencies, dependencies first
    (the `protobuf` schema encoding of MCAP)."""
    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds


def _ns(t_s: float) -> int:
    """Seconds -> integer nanoseconds (MCAP log_time), rounded to the nearest ns."""
    if not math.isfinite(t_s) or t_s < 0:
        raise ValueError(f"time {t_s!r} s is not a finite non-negative number")
    return int(round(t_s * 1e9))


class RunWriter:
    """Write one run to `path` as MCAP.

    `force` allows overwriting an existing file (else `OutputExistsError`). `viz` enables the
    Foxglove channels: `write_message` on `/viz/...` and `/tf` is a no-op unless `viz=True`, so
    callers can check `writer.viz` to skip building scene messages. `chunk_size` [bytes] is the
    uncompressed size at which a chunk is compressed and written (what a hard kill can lose).
    `log_time_origin_ns` [ns since the Unix epoch] is added to every MCAP log/publish time (the
    recording's wall-clock start, so viewers show real time); payload times (`t_s`) stay run
    time from 0, and the origin is kept as the `run` metadata's `log_time_origin_ns` entry.
    Use as a context manager: an exception or Ctrl-C inside `with` closes the file with
    `interrupted=True` and re-raises. Inside `with`, a first Ctrl-C is deferred
    (`sffaudit.interrupt`) and raised as `KeyboardInterrupt` at the start of the next write, so a
    step is never half written. Raises `OutputError` if another process writes `path` or the
    OS refuses a write (the file is then removed).
    """

    def __init__(
        self,
        path: str | Path,
        meta: RunMeta,
        road_map: RoadMap,
        *,
        force: bool = False,
        viz: bool = False,
        chunk_size: int = 1 << 20,
        log_time_origin_ns: int = 0,
    ) -> None:
        self.path = Path(path)
        self.log_time_origin_ns = int(log_time_origin_ns)
        if self.log_time_origin_ns < 0:
            raise ConfigError(f"log_time_origin_ns is {log_time_origin_ns}; give a time >= 0.")
        self.viz = bool(viz)
        self.steps_written = 0
        self.closed_as: str | None = None  # "complete" or "interrupted" once closed
        self._closed = False
        self._last_step: int | None = None
        self._sigint: AbstractContextManager[StopRequest] | None = None
        self._stop: StopRequest | None = None
        if meta.schema_version != SCHEMA_VERSION:
            raise ConfigError(
                f"RunMeta.schema_version is {meta.schema_version}, but this sffaudit writes "
                f"schema version {SCHEMA_VERSION}; build the meta with SCHEMA_VERSION."
            )
        meta_json = dumps_json(meta.to_dict(), "run metadata")
        town_json = dumps_json(road_map.to_json_dict(), "road map (town.json)")
        self._owner = ExitStack()  # the exclusive lock on `path`, held until close
        self._file: IO[bytes] | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._owner.enter_context(atomic.owned_output(self.path, force))
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            self._mcap = McapWriter(self._file, chunk_size=chunk_size, compression="zstd")
            self._mcap.start(profile=MCAP_PROFILE, library=MCAP_LIBRARY)
            self._mcap.add_metadata(
                RUN_METADATA,
                {"json": meta_json, "log_time_origin_ns": str(self.log_time_origin_ns)},
            )
            self._mcap.add_attachment(
                create_time=self.log_time_origin_ns,
                log_time=self.log_time_origin_ns,
                name=TOWN_ATTACHMENT,
                media_type="application/json",
                data=town_json.encode("utf-8"),
            )
            self._schemas: dict[str, int] = {}
            self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema)
            self._counts: dict[int, int] = {}  # channel id -> messages written (next sequence)
            self._core_ids = tuple(
                self._channel(topic, getattr(codec.pb, name)) for topic, name in _CORE_CHANNELS
            )
        except OSError as exc:
            self._abandon(exc)
        except BaseException:
            self._owner.close()
            raise

    # ------------------------------------------------------------------ channels
    def _channel(self, topic: str, message_class: Any) -> int:
        """Channel id of `topic`, registering its schema (once per file) and the channel."""
        name = message_class.DESCRIPTOR.full_name
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != name:
                raise ValueError(f"topic {topic} carries {known[1]}, not {name}")
            return known[0]
        schema_id = self._schemas.get(name)
        if schema_id is None:
            fds = file_descriptor_set(message_class)
            schema_id = self._mcap.register_schema(
                name=name, encoding="protobuf", data=fds.SerializeToString(deterministic=True)
            )
            self._schemas[name] = schema_id
        channel_id = self._mcap.register_channel(
            topic=topic, message_encoding="protobuf", schema_id=schema_id
        )
        self._channels[topic] = (channel_id, name)
        self._counts[channel_id] = 0
        return channel_id

    def _add(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """One message at run time `log_time_ns` (the origin is added here); publish time = log
        time, sequence = per-channel count (mod 2^32)."""
        seq = self._counts[channel_id]
        log_time_ns += self.log_time_origin_ns
        self._mcap.add_message(channel_id, log_time_ns, data, log_time_ns, seq & 0xFFFFFFFF)
        self._counts[channel_id] = seq + 1

    def message_count(self, topic: str) -> int:
        """Messages written so far on `topic` (0 if the channel does not exist)."""
        known = self._channels.get(topic)
        return 0 if known is None else self._counts[known[0]]

    # ------------------------------------------------------------------ writing
    def write_step(
        self,
        step: int,
        t_s: float,
        states: ActorStates,
        lights: TrafficLights | None = None,
        decision: Decision | None = None,
        events: Sequence[Event] = (),
    ) -> None:
        """Write one step: `/sim/state` always; lights, decision and events when given.

        Steps must increase. Raises `InvalidStateError` if a state value is NaN/inf. Every
        message of the step is encoded before the first is written, so a step that raises
        leaves nothing in the file.
        """
        self._check_open()
        self._raise_if_interrupted()
        step = int(step)
        if self._last_step is not None and step <= self._last_step:
            raise ValueError(f"step {step} does not follow step {self._last_step}")
        t_s = float(t_s)
        t_ns = _ns(t_s)
        state_ch, lights_ch, decision_ch, events_ch = self._core_ids
        state, light = codec.encode_states_and_lights(step, t_s, states, lights)
        choice = None if decision is None else codec.encode_decision(decision, t_s)
        happened = [(_ns(float(ev.t_s)), codec.encode_event(ev)) for ev in events]
        with sigint_blocked():  # a step's messages and its count: all in or none
            try:
                self._add(state_ch, t_ns, state)
                if light is not None:
                    self._add(lights_ch, t_ns, light)
                if choice is not None:
                    self._add(decision_ch, t_ns, choice)
                for ev_ns, payload in happened:
                    self._add(events_ch, ev_ns, payload)
            except OSError as exc:
                self._abandon(exc)
            self._last_step = step
            self.steps_written += 1

    def write_message(self, topic: str, message: ProtoMessage, log_time_ns: int) -> None:
        """Write any protobuf message on `topic` (e.g. `foxglove.SceneUpdate` on `/viz/scene`)
        at run time `log_time_ns` [ns from t = 0; the writer adds `log_time_origin_ns`].

        Registers its schema and channel on first use. Viz topics (`/viz/...`, `/tf`) are
        skipped unless the writer was opened with `viz=True`.
        """
        self.write_encoded(
            topic, type(message), message.SerializeToString(deterministic=True), log_time_ns
        )

    def write_encoded(
        self, topic: str, message_class: Any, data: bytes, log_time_ns: int
    ) -> None:
        """`write_message` for a message already serialized (`data`, of `message_class`)."""
        self._check_open()
        if not self.viz and (topic.startswith("/viz/") or topic == TF_TOPIC):
            return
        with sigint_blocked():
            try:
                self._add(self._channel(topic, message_class), int(log_time_ns), bytes(data))
            except OSError as exc:
                self._abandon(exc)

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"RunWriter for {self.path} is closed")

    def _raise_if_interrupted(self) -> None:
        """Raise the Ctrl-C deferred since the last write (see the class docstring)."""
        if self._stop is not None and self._stop.requested:
            self._stop.requested = False
            raise KeyboardInterrupt

    # ------------------------------------------------------------------ closing
    def _abandon(self, exc: OSError) -> None:
        """The OS refused a write: close and remove the file, release the lock, raise one line."""
        self._closed = True
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            with contextlib.suppress(OSError):
                self.path.unlink()
        self._owner.close()
        raise OutputError(
            atomic.os_error_line(self.path, exc, "the unfinished recording was removed")
        ) from None

    def close(self, interrupted: bool = False, reason: str = "") -> None:
        """Write the last chunk, metadata `run_end` and the summary, then close the file and
        release the lock. Idempotent. SIGINT is held back until the close is complete."""
        if self._closed:
            return
        self._closed = True
        assert self._file is not None
        with sigint_blocked():
            try:
                end = {
                    "steps_written": self.steps_written,
                    "interrupted": bool(interrupted),
                    "reason": str(reason),
                }
                self._mcap.flush()
                self._mcap.add_metadata(RUN_END_METADATA, {"json": dumps_json(end, "run_end")})
                self._mcap.finish()
                self._file.close()
                self.closed_as = "interrupted" if interrupted else "complete"
            except OSError as exc:
                self._abandon(exc)
            finally:
                with contextlib.suppress(OSError):
                    self._file.close()
                self._owner.close()

    def __enter__(self) -> RunWriter:
        self._sigint = deferred_sigint()
        self._stop = self._sigint.__enter__()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if exc is None:
                self.close()
            else:
                self.close(interrupted=True, reason=repr(exc))
        finally:
            if self._sigint is not None:
                self._sigint.__exit__(None, None, None)
                self._sigint = self._stop = None
