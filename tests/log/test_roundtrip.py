"""Write a run, read it back: same arrays, decisions, events, metadata and map; same input gives
a byte-identical file."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from sffaudit.log import LightState, codec, info, read
from sffaudit.log.proto import sffaudit_pb2 as pb
from sffaudit.log.types import ActorStates
from tests.log.conftest import (
    DT_S,
    SyntheticRun,
    make_meta,
    make_road_map,
    synthetic_run,
    write_run,
)


def expected_dense(run: SyntheticRun) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(N,) sorted ids, (T, N) valid mask and (T, N) columns built the slow, obvious way."""
    ids = np.unique(np.concatenate([s.id for s in run.states]))
    t, n = run.n_steps, ids.shape[0]
    valid = np.zeros((t, n), dtype=bool)
    cols = {f: np.zeros((t, n)) for f in ActorStates.field_names() if f != "id"}
    for k, s in enumerate(run.states):
        for row in range(s.n):
            j = int(np.flatnonzero(ids == s.id[row])[0])
            valid[k, j] = True
            for f in cols:
                cols[f][k, j] = getattr(s, f)[row]
    return ids, valid, cols


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, small_run: SyntheticRun) -> Path:
    return write_run(tmp_path_factory.mktemp("rt") / "run.mcap", small_run, chunk_size=8192)


def test_states_round_trip(written: Path, small_run: SyntheticRun) -> None:
    log = read(written)
    ids, valid, cols = expected_dense(small_run)
    st = log.states
    np.testing.assert_array_equal(st.ids, ids)
    np.testing.assert_array_equal(st.valid, valid)
    assert not valid.all() and valid.any(axis=0).all(), "fixture must spawn and despawn actors"
    np.testing.assert_array_equal(st.steps, np.arange(small_run.n_steps))
    np.testing.assert_allclose(st.t_s, np.arange(small_run.n_steps) * DT_S, rtol=0, atol=0)
    for f, want in cols.items():
        got = getattr(st, f)
        assert got.shape == valid.shape, f
        np.testing.assert_array_equal(got, want.astype(got.dtype), err_msg=f)
    assert st.kind.dtype == np.int8 and st.lane.dtype == np.int32 and st.flags.dtype == np.uint32
    assert st.lane.min() == -1
    # a row read back equals the written ActorStates up to row order
    k = 17
    back, orig = st.at(k), small_run.states[k]
    order = np.argsort(orig.id)
    for f in ActorStates.field_names():
        np.testing.assert_array_equal(getattr(back, f), getattr(orig, f)[order], err_msg=f)


def test_status_meta_map_lights(written: Path, small_run: SyntheticRun) -> None:
    log = read(written)
    assert log.complete and not log.truncated and not log.interrupted
    assert log.recovered_steps == small_run.n_steps
    assert log.end == {"steps_written": small_run.n_steps, "interrupted": False, "reason": ""}
    assert log.meta == make_meta(small_run.n_steps)
    assert log.ego_id == 0
    assert log.road_map.to_json_dict() == make_road_map().to_json_dict()
    assert log.sha256 == hashlib.sha256(written.read_bytes()).hexdigest()
    np.testing.assert_array_equal(log.light_ids, [0, 1])
    want = np.stack([lt.state for lt in small_run.lights])
    np.testing.assert_array_equal(log.lights, want)
    assert log.lights.dtype == np.int8
    assert set(np.unique(log.lights)) <= {int(s) for s in LightState}


def test_decisions_round_trip(written: Path, small_run: SyntheticRun) -> None:
    df = read(written).decisions
    assert len(df) == small_run.n_steps
    assert list(df.columns[: len(codec.DECISION_COLUMNS)]) == list(codec.DECISION_COLUMNS)
    assert {"term.v_target_mps", "term.gap_m", "term.only_every_third"} <= set(df.columns)
    for d, (_, row) in zip(small_run.decisions, df.iterrows(), strict=True):
        assert row["step"] == d.step and row["policy"] == d.policy
        assert row["t_s"] == d.step * DT_S
        for f in ("nominal_accel_mps2", "nominal_steer_rad", "accel_mps2", "steer_rad", "rho"):
            assert row[f] == getattr(d, f), f
        assert row["binding_actor"] == d.binding_actor and row["margin"] == d.margin
        assert (row["force_px"], row["force_py"], row["force_yaw"], row["force_v"]) == d.force
        assert row["rationale"] == d.rationale
        for key in ("v_target_mps", "gap_m", "only_every_third"):
            got = row[f"term.{key}"]
            assert got == d.terms[key] if key in d.terms else math.isnan(got)
    log = read(written)
    assert log.decision_at(5)["rationale"] == "step 5: keep lane"
    assert log.decision_at(10_000) is None


def test_events_round_trip(written: Path, small_run: SyntheticRun) -> None:
    df = read(written).events
    want = [e for evs in small_run.events for e in evs]
    assert len(df) == len(want) > 0
    assert list(df.columns) == list(codec.EVENT_COLUMNS)
    for e, (_, row) in zip(want, df.iterrows(), strict=True):
        assert (row["step"], row["t_s"], row["kind"], row["actor"], row["other"]) == (
            e.step,
            e.t_s,
            e.kind.value,
            e.actor,
            e.other,
        )
        assert (row["x"], row["y"], row["detail"]) == (e.x, e.y, e.detail)


def test_same_input_gives_identical_bytes(tmp_path: Path, small_run: SyntheticRun) -> None:
    a = write_run(tmp_path / "a.mcap", small_run, chunk_size=8192)
    b = write_run(tmp_path / "b.mcap", small_run, chunk_size=8192)
    assert a.read_bytes() == b.read_bytes()
    other = write_run(tmp_path / "c.mcap", synthetic_run(120, 9, seed=4), chunk_size=8192)
    assert other.read_bytes() != a.read_bytes()


def test_info_uses_summary(written: Path, small_run: SyntheticRun) -> None:
    d = info(written)
    assert d["complete"] and not d["truncated"] and not d["interrupted"]
    assert d["steps"] == small_run.n_steps
    assert d["channels"]["/sim/state"] == {
        "schema": "sffaudit.ActorStates",
        "messages": small_run.n_steps,
    }
    assert d["channels"]["/sim/lights"]["schema"] == "sffaudit.TrafficLights"
    assert d["channels"]["/ego/decision"]["messages"] == small_run.n_steps
    n_events = sum(len(e) for e in small_run.events)
    assert d["channels"]["/sim/events"] == {"schema": "sffaudit.Event", "messages": n_events}
    assert d["duration_s"] == pytest.approx((small_run.n_steps - 1) * DT_S)
    assert (d["scenario"], d["aggression"], d["policy"], d["seed"]) == (
        "test-town",
        "high",
        "sff",
        7,
    )


def test_decoders_accept_messages_without_counts(small_run: SyntheticRun) -> None:
    """A foreign writer that omits `n` still decodes (per-message path) to the same columns."""
    fast = [codec.encode_states(k, k * DT_S, s) for k, s in enumerate(small_run.states)]
    slow = []
    for payload in fast:
        m = pb.ActorStates.FromString(payload)
        m.ClearField("n")
        slow.append(m.SerializeToString())
    a, b = codec.decode_states(fast, "x"), codec.decode_states(slow, "x")
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_empty_run(tmp_path: Path) -> None:
    run = SyntheticRun([], [], [], [])
    log = read(write_run(tmp_path / "empty.mcap", run))
    assert log.complete and log.recovered_steps == 0
    assert log.states.valid.shape == (0, 0) and len(log.decisions) == 0
