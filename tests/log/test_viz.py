"""The Foxglove channels: written by the recorder with viz on, readable by the official mcap
reader with the mcap_protobuf decoder, carrying boxes, labels, claimed-set outlines and the ego's
potential, stamped at the recording's real start time, and ignored by sffaudit's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from sffaudit.log import RunWriter, info, read
from sffaudit.sff.claims import claimed_sets
from sffaudit.viz.claim_footprints import brake_lut, claim_footprints
from sffaudit.viz.foxglove_scene import (
    CLAIMS_TOPIC,
    EGO_RHO_TOPIC,
    EGO_SPEED_TOPIC,
    LANES_ENTITY,
    SceneBuilder,
    SceneStyle,
    actor_labels,
    scene_update,
    vehicle_entity_id,
)
from tests.log.conftest import DT_S, SyntheticRun, make_meta, make_road_map

START_NS = 1_767_000_000_123_000_000  # an arbitrary wall-clock start (late 2025)
STEPS = 60


@pytest.fixture(scope="module")
def viz_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real town recording with the viz channels, started at START_NS."""
    from sffaudit.record import record_run

    path = tmp_path_factory.mktemp("viz") / "viz.mcap"
    record_run(path, aggression="high", seed=3, steps=STEPS, n_npcs=30, viz=True,
               start_time_ns=START_NS)
    return path


def _decoded(path: Path, topics: list[str]) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list[tuple[int, object]]] = {t: [] for t in topics}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            out[channel.topic].append((message.log_time, decoded))
    return out


def test_channels_and_schemas(viz_log: Path) -> None:
    with viz_log.open("rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    assert schemas["/viz/scene"] == schemas[CLAIMS_TOPIC] == "foxglove.SceneUpdate"
    assert schemas["/tf"] == "foxglove.FrameTransform"
    assert schemas[EGO_RHO_TOPIC] == schemas[EGO_SPEED_TOPIC] == "google.protobuf.DoubleValue"
    # log time starts at the recording's start, the payloads keep t = 0
    assert summary.statistics.message_start_time == START_NS
    log = read(viz_log)
    assert log.complete and log.recovered_steps == STEPS
    assert float(log.states.t_s[0]) == 0.0
    assert info(viz_log)["channels"]["/viz/scene"]["messages"] == STEPS


def test_scene_boxes_and_labels(viz_log: Path) -> None:
    log = read(viz_log)
    got = _decoded(viz_log, ["/viz/scene", "/tf"])
    scenes, tfs = got["/viz/scene"], got["/tf"]
    assert len(scenes) == len(tfs) == STEPS
    first = scenes[0][1]
    assert first.entities[0].id == LANES_ENTITY
    assert len(first.entities[0].lines) == log.road_map.n_lanes
    assert all(LANES_ENTITY not in [e.id for e in s.entities] for _, s in scenes[1:])
    ego = int(log.meta.ego_id)
    for k, (t_ns, scene) in enumerate(scenes):
        assert t_ns == START_NS + round(k * log.meta.dt_s * 1e9)
        st = log.states.at(k)
        vehicles = {e.id: e for e in scene.entities if e.id != LANES_ENTITY}
        assert sorted(vehicles) == sorted(vehicle_entity_id(a) for a in st.id)
        stamp = scene.entities[-1].timestamp
        assert stamp.seconds * 10**9 + stamp.nanos == t_ns
        for row in (0, st.n - 1, st.index_of(ego)):
            e = vehicles[vehicle_entity_id(int(st.id[row]))]
            assert e.lifetime.nanos > 0 and len(e.cubes) == 1 and len(e.texts) == 1
            assert e.cubes[0].pose.position.x == pytest.approx(float(st.x[row]))
            assert e.cubes[0].size.x == pytest.approx(float(st.length[row]))
            text = e.texts[0].text
            assert text.split()[0 if row != st.index_of(ego) else 1] == str(int(st.id[row]))
            assert f"{float(st.speed[row]):.1f} m/s" in text
    ego_text = next(e for e in scenes[5][1].entities if e.id == vehicle_entity_id(ego)).texts[0]
    assert ego_text.text.startswith("ego ") and "rho" in ego_text.text
    assert (tfs[5][1].parent_frame_id, tfs[5][1].child_frame_id) == ("map", "ego")


def test_claims_are_the_audit_procedure_footprints(viz_log: Path) -> None:
    """The claim outlines are rectangles whose centres lie on the audit's claimed sets
    (`sff.claimed_sets`, an independent path: the absolute slice grid)."""
    log = read(viz_log)
    claims = _decoded(viz_log, [CLAIMS_TOPIC])[CLAIMS_TOPIC]
    assert len(claims) == STEPS
    k = 20
    upd = claims[k][1]
    st = log.states.at(k)
    ego = int(log.meta.ego_id)
    ids = [e.id for e in upd.entities]
    e = st.index_of(ego)
    near = np.hypot(st.x - st.x[e], st.y - st.y[e]) <= SceneStyle().claims_radius_m
    assert sorted(ids) == sorted(f"claim/{a}" for a in st.id[near])
    entity = upd.entities[ids.index(f"claim/{ego}")]
    line = entity.lines[0]
    pts = np.array([[p.x, p.y] for p in line.points])
    assert pts.shape[0] % 8 == 0 and pts.shape[0] >= 8
    boxes = pts.reshape(-1, 8, 2)[:, ::2]  # (B, 4, 2) corners
    # closed rectangles: segment j of a box runs from corner j to corner j + 1 (mod 4)
    assert np.allclose(pts.reshape(-1, 8, 2)[:, 1::2], np.roll(boxes, -1, axis=1))
    from sffaudit.audit.result import AuditConfig
    from sffaudit.audit.run import sff_config_for

    config = sff_config_for(AuditConfig())
    lut = brake_lut(log.meta.specs)
    row = st.index_of(ego)
    ref = claimed_sets(
        st.take([row]), log.road_map, config, brake_mps2=lut[st.kind[[row]].astype(int)],
        wheelbase_m=np.ones(1), t0_s=float(log.states.t_s[k]),
    )
    # the first box is the claim at t0 (the current box grown by the margin); the last one sits
    # where the claim ends (at rest); both match the reference's first and last own slices
    centre = boxes.mean(axis=1)
    assert np.allclose(centre[0], [ref.rows.x[0], ref.rows.y[0]], atol=1e-9)
    last = ref.own_slices(0) - 1
    assert np.linalg.norm(centre[-1] - ref.center[0, last]) < 0.5 + 1e-6
    half = np.linalg.norm(boxes[0, 0] - boxes[0, 1]) / 2
    assert half == pytest.approx(float(ref.half_len[0]))


def test_ego_channels_follow_the_ego(viz_log: Path) -> None:
    """One potential and one speed value per step; the speed is the ego's logged speed (the
    potential itself is checked against the audit in tests/report/test_viz_potential.py)."""
    log = read(viz_log)
    got = _decoded(viz_log, [EGO_RHO_TOPIC, EGO_SPEED_TOPIC])
    speed = np.array([m.value for _, m in got[EGO_SPEED_TOPIC]])
    rho = np.array([m.value for _, m in got[EGO_RHO_TOPIC]])
    col = log.states.column(int(log.meta.ego_id))
    assert rho.shape == speed.shape == (STEPS,) and np.all(rho >= 0)
    np.testing.assert_array_equal(speed, log.states.speed[:, col])
    assert [t for t, _ in got[EGO_RHO_TOPIC]] == [t for t, _ in got[EGO_SPEED_TOPIC]]


def test_scene_wire_bytes_parse_to_protobufs_own_message(small_run: SyntheticRun) -> None:
    """The numpy-built bytes decode to exactly the message protobuf's objects would make."""
    st = small_run.states[30]
    style = SceneStyle(lifetime_s=0.5)
    upd = SceneUpdate.FromString(scene_update(1.5, st, despawned_ids=[99], style=style))
    labels = actor_labels(st)
    assert [e.id for e in upd.entities] == [vehicle_entity_id(a) for a in st.id]
    assert [d.id for d in upd.deletions] == [vehicle_entity_id(99)]
    for row, e in enumerate(upd.entities):
        assert e.lifetime.nanos == 500_000_000 and e.frame_id == "map"
        assert (e.timestamp.seconds, e.timestamp.nanos) == (1, 500_000_000)
        yaw = float(st.yaw[row])
        rgba = style.ego_rgba if st.is_ego[row] else style.npc_rgba
        cube = CubePrimitive(
            pose=Pose(
                position=Vector3(x=float(st.x[row]), y=float(st.y[row]), z=style.height_m / 2),
                orientation=Quaternion(z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))),
            ),
            size=Vector3(x=float(st.length[row]), y=float(st.width[row]), z=style.height_m),
            color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
        )
        text = TextPrimitive(
            pose=Pose(position=Vector3(x=float(st.x[row]), y=float(st.y[row]),
                                       z=style.height_m + 0.6), orientation=Quaternion(w=1.0)),
            billboard=True, font_size=style.label_size_px, scale_invariant=True,
            color=Color(r=1.0, g=1.0, b=1.0, a=1.0), text=labels[row],
        )
        assert e.cubes[0] == cube
        assert e.texts[0] == text


def test_footprints_vectorised_match_per_actor(small_run: SyntheticRun) -> None:
    """claim_footprints over all actors equals the same call actor by actor."""
    from sffaudit.sff import SffConfig

    st = small_run.states[40]
    road, cfg, lut = make_road_map(), SffConfig(), np.full(5, 6.0)
    allf = claim_footprints(st, road, cfg, brake_by_kind=lut, t0_s=2.0)
    assert allf.count.min() >= 1 and allf.corners.shape[0] == st.n
    for i in range(st.n):
        one = claim_footprints(st.take([i]), road, cfg, brake_by_kind=lut, t0_s=2.0)
        c = int(one.count[0])
        assert c == int(allf.count[i])
        assert np.allclose(one.corners[0, :c], allf.corners[i, :c])


def test_viz_off_writes_no_scene(tmp_path: Path, small_run: SyntheticRun) -> None:
    road = make_road_map()
    builder = SceneBuilder(road)
    path = tmp_path / "plain.mcap"
    with RunWriter(path, make_meta(), road, viz=False) as w:
        for k in range(5):
            w.write_step(k, k * DT_S, small_run.states[k])
            for topic, cls, data in builder.messages(k, k * DT_S, small_run.states[k]):
                w.write_encoded(topic, cls, data, round(k * DT_S * 1e9))
    assert "/viz/scene" not in info(path)["channels"]


def test_foxglove_layout_names_only_what_a_recording_carries(viz_log: Path) -> None:
    """docs/foxglove-layout.json: a 3D panel on /viz/scene in frame map, plots of the ego's
    potential and speed, the decisions raw; every topic and field it names exists in a
    `record --viz` log."""
    import json

    from google.protobuf.wrappers_pb2 import DoubleValue

    from sffaudit.log.proto import sffaudit_pb2

    layout = json.loads((Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert three_d["followTf"] == "map" and "/viz/scene" in three_d["topics"]
    raw = next(v for k, v in panels.items() if k.startswith("RawMessages!"))
    assert raw["topicPath"] == "/ego/decision"
    channels = info(viz_log)["channels"]
    classes = {"google.protobuf.DoubleValue": DoubleValue,
               "sffaudit.Decision": sffaudit_pb2.Decision}
    plotted = [p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]]
    assert any(p.startswith(EGO_RHO_TOPIC) for p in plotted)
    assert any(p.startswith(EGO_SPEED_TOPIC) for p in plotted)
    for path in plotted:
        topic, field = path.split(".", 1)
        assert topic in channels, path
        fields = classes[channels[topic]["schema"]].DESCRIPTOR.fields_by_name
        assert field in fields, path
    for topic in [*three_d["topics"], raw["topicPath"]]:
        assert topic in channels, topic
    # the layout's tree names only panels it configures
    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])  # type: ignore[index]

    assert sorted(leaves(layout["layout"])) == sorted(panels)


def test_time_origin_plain_recordings_are_reproducible_viz_ones_real(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A plain recording starts its log time at 0, so two recordings of one seed are the same
    bytes; a --viz recording starts at the wall clock (Foxglove shows when it was recorded),
    unless SOURCE_DATE_EPOCH fixes it."""
    import time

    from sffaudit.record import record_run, recording_origin_ns

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for p in (a, b):
        record_run(p, seed=5, steps=20, n_npcs=10)
    assert a.read_bytes() == b.read_bytes()
    assert recording_origin_ns() == 0
    before = time.time_ns()
    assert before - 1e9 <= recording_origin_ns(wall_clock=True) <= time.time_ns()
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert recording_origin_ns(wall_clock=True) == 1_700_000_000 * 10**9
