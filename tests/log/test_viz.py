"""The Foxglove scene channels: written through RunWriter(viz=True), readable by the plain mcap
reader with the protobuf decoder, and ignored by sffaudit's own reader."""

from __future__ import annotations

from pathlib import Path

from conftest import DT_S, SyntheticRun, make_meta, make_road_map
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from sffaudit.log import RunWriter, info, read
from sffaudit.viz.foxglove_scene import (
    LANES_ENTITY,
    SceneBuilder,
    SceneStyle,
    scene_update,
    vehicle_entity_id,
    write_scene_step,
)


def _write(path: Path, run: SyntheticRun, viz: bool, steps: int = 40) -> Path:
    road = make_road_map()
    with RunWriter(path, make_meta(), road, viz=viz) as w:
        prev: set[int] = set()
        for k in range(steps):
            s = run.states[k]
            now = set(s.id.tolist())
            w.write_step(k, k * DT_S, s, run.lights[k])
            write_scene_step(w, k * DT_S, s, road, ego_id=0, despawned_ids=sorted(prev - now))
            prev = now
    return path


def test_viz_channels_decode(tmp_path: Path, small_run: SyntheticRun) -> None:
    path = _write(tmp_path / "viz.mcap", small_run, viz=True, steps=120)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
        assert schemas["/viz/scene"] == "foxglove.SceneUpdate"
        assert schemas["/tf"] == "foxglove.FrameTransform"
        scenes, tfs = [], []
        for _, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/viz/scene", "/tf"]
        ):
            (scenes if channel.topic == "/viz/scene" else tfs).append((message.log_time, decoded))
    assert len(scenes) == len(tfs) == 120
    first = scenes[0][1]
    ids = [e.id for e in first.entities]
    assert ids[0] == LANES_ENTITY and len(first.entities[0].lines) == make_road_map().n_lanes
    assert all(LANES_ENTITY not in [e.id for e in s.entities] for _, s in scenes[1:])
    for k, (t_ns, scene) in enumerate(scenes):
        assert t_ns == round(k * DT_S * 1e9)
        vehicles = [e for e in scene.entities if e.id != LANES_ENTITY]
        st = small_run.states[k]
        assert sorted(e.id for e in vehicles) == sorted(vehicle_entity_id(a) for a in st.id)
        assert all(e.lifetime.nanos > 0 and len(e.cubes) == 1 for e in vehicles)
    # despawned vehicles get a deletion as well as their lifetime
    deleted = [d.id for _, s in scenes for d in s.deletions]
    assert deleted, "the fixture despawns actors"
    # ego coloured apart, and the tf follows the ego
    ego = next(e for e in scenes[5][1].entities if e.id == vehicle_entity_id(0))
    other = next(e for e in scenes[5][1].entities if e.id not in (LANES_ENTITY, ego.id))
    assert ego.cubes[0].color != other.cubes[0].color
    st = small_run.states[5]
    tf = tfs[5][1]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "ego")
    assert tf.translation.x == st.x[st.index_of(0)]
    # sffaudit's reader ignores the extra channels; info lists them
    log = read(path)
    assert log.complete and log.recovered_steps == 120
    assert info(path)["channels"]["/viz/scene"]["messages"] == 120


def test_viz_off_writes_no_scene(tmp_path: Path, small_run: SyntheticRun) -> None:
    path = _write(tmp_path / "plain.mcap", small_run, viz=False, steps=5)
    assert "/viz/scene" not in info(path)["channels"]


def test_scene_update_is_plain_function(small_run: SyntheticRun) -> None:
    st = small_run.states[30]
    upd = scene_update(1.5, st, style=SceneStyle(lifetime_s=0.5))
    assert len(upd.entities) == st.n
    assert upd.entities[0].lifetime.nanos == 500_000_000
    assert upd.entities[0].timestamp.seconds == 1 and upd.entities[0].timestamp.nanos == 500_000_000


def test_scene_builder_matches_recorder_use(tmp_path: Path, small_run: SyntheticRun) -> None:
    """The way record.py drives it: builder.messages(...) -> writer.write_message(...)."""
    road = make_road_map()
    builder = SceneBuilder(road)
    path = tmp_path / "builder.mcap"
    with RunWriter(path, make_meta(), road, viz=True) as w:
        for k in range(120):
            t_s = k * DT_S
            w.write_step(k, t_s, small_run.states[k])
            for topic, message in builder.messages(k, t_s, small_run.states[k]):
                w.write_message(topic, message, round(t_s * 1e9))
    channels = info(path)["channels"]
    assert channels["/viz/scene"] == {"schema": "foxglove.SceneUpdate", "messages": 120}
    assert channels["/tf"] == {"schema": "foxglove.FrameTransform", "messages": 120}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        scenes = [d for *_, d in reader.iter_decoded_messages(topics=["/viz/scene"])]
    assert scenes[0].entities[0].id == LANES_ENTITY
    assert sum(len(s.deletions) for s in scenes) > 0
