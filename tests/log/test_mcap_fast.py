"""McapWriter writes byte for byte what mcap's own Writer writes for the same calls, and a whole
RunWriter file equals the one written the old way (mcap's Writer, protobuf encoders)."""

from __future__ import annotations

import io
import random
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sffaudit.log import codec, writer
from sffaudit.log.mcap_fast import McapWriter
from sffaudit.log.proto import sffaudit_pb2 as pb
from tests.log.conftest import DT_S, SyntheticRun, make_meta, make_road_map, write_run

COMPRESSIONS = [(CompressionType.ZSTD, "zstd"), (CompressionType.NONE, "")]


def drive(w: Any, seed: int) -> None:
    """One random sequence of the calls RunWriter makes: schemas and channels registered
    before and between messages, metadata between chunks, a channel that never gets a
    message, times out of order, empty and large payloads."""
    rng = random.Random(seed)
    w.start(profile="", library=f"test/{seed}")
    w.add_metadata("run", {"json": "{}" * rng.randint(0, 50), "k": "é"})
    w.add_attachment(
        create_time=0, log_time=7, name="town.json", media_type="application/json", data=b"x" * 99
    )
    s1 = w.register_schema(name="A", encoding="protobuf", data=b"abc")
    ch = [w.register_channel(topic=t, message_encoding="protobuf", schema_id=s1) for t in "ab"]
    w.register_channel(topic="/silent", message_encoding="protobuf", schema_id=s1)
    n = rng.choice([0, 1, rng.randint(2, 1500)])
    for k in range(n):
        if k == n // 2:
            s2 = w.register_schema(name="B", encoding="protobuf", data=rng.randbytes(3000))
            ch.append(
                w.register_channel(
                    topic="/c", message_encoding="cdr", schema_id=s2, metadata={"q": "1"}
                )
            )
        if k == n // 3:
            w.add_metadata("mid", {})
        t = rng.randint(0, 10**12)
        w.add_message(
            channel_id=rng.choice(ch),
            log_time=t,
            data=rng.randbytes(rng.choice([0, rng.randint(1, 400), 5000])),
            publish_time=t + rng.randint(0, 9),
            sequence=k & 0xFFFFFFFF,
        )
    w.add_metadata("run_end", {"json": '{"steps_written": 1}'})
    w.finish()


@pytest.mark.parametrize("chunk_size", [1, 700, 8192, 1 << 20])
@pytest.mark.parametrize(("theirs", "ours"), COMPRESSIONS)
def test_same_calls_same_bytes(chunk_size: int, theirs: CompressionType, ours: str) -> None:
    for seed in range(12):
        a, b = io.BytesIO(), io.BytesIO()
        drive(Writer(a, chunk_size=chunk_size, compression=theirs), seed)
        drive(McapWriter(b, chunk_size=chunk_size, compression=ours), seed)
        assert a.getvalue() == b.getvalue(), (seed, chunk_size)


def test_mcap_reader_reads_it() -> None:
    buf = io.BytesIO()
    drive(McapWriter(buf, chunk_size=4096), seed=3)
    buf.seek(0)
    reader = make_reader(buf)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    messages = list(reader.iter_messages(log_time_order=False))
    assert len(messages) == summary.statistics.message_count > 0
    assert {c.topic for c in summary.channels.values()} >= {"a", "b", "/silent"}
    assert [m.name for m in reader.iter_metadata()][:1] == ["run"]
    assert [a.name for a in reader.iter_attachments()] == ["town.json"]


def test_runwriter_file_equals_the_old_way(
    tmp_path: Path, small_run: SyntheticRun, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The file RunWriter writes now equals the one mcap's Writer and the protobuf encoders
    wrote before, viz channel included."""

    def run(path: Path) -> Path:
        write_run(path, small_run, chunk_size=4096, viz=True)
        return path

    def with_viz(path: Path) -> Path:
        meta, road_map = make_meta(small_run.n_steps), make_road_map()
        with writer.RunWriter(path, meta, road_map, chunk_size=4096, viz=True) as w:
            for k in range(small_run.n_steps):
                w.write_step(k, k * DT_S, small_run.states[k], small_run.lights[k])
                w.write_message("/viz/marker", pb.Event(step=k, kind="spawn"), int(k * 5e7))
        return path

    new, new_viz = run(tmp_path / "new.mcap"), with_viz(tmp_path / "new_viz.mcap")
    monkeypatch.setattr(
        writer,
        "McapWriter",
        lambda f, chunk_size, compression: Writer(
            f, chunk_size=chunk_size, compression=CompressionType.ZSTD
        ),
    )
    monkeypatch.setattr(
        codec,
        "encode_states_and_lights",
        lambda step, t_s, states, lights: (
            codec.encode_states_pb(step, t_s, states),
            None if lights is None else codec.encode_lights_pb(step, t_s, lights),
        ),
    )
    monkeypatch.setattr(codec, "encode_states", codec.encode_states_pb)
    monkeypatch.setattr(codec, "encode_lights", codec.encode_lights_pb)
    monkeypatch.setattr(codec, "encode_decision", codec.encode_decision_pb)
    old, old_viz = run(tmp_path / "old.mcap"), with_viz(tmp_path / "old_viz.mcap")
    assert new.read_bytes() == old.read_bytes()
    assert new_viz.read_bytes() == old_viz.read_bytes()
