"""Foxglove scene channel helpers: `foxglove.SceneUpdate` and `foxglove.FrameTransform` messages
built from `ActorStates` and a `RoadMap`, for the optional `/viz/scene` and `/tf` channels.

Vehicles are `CubePrimitive`s in frame `map` (ego coloured apart, collided actors red), one entity
per actor id (`vehicle/<id>`), each with a short `lifetime` so a despawned vehicle vanishes even
when no deletion is sent; explicit deletions can be added too. Lanes are `LinePrimitive` strips
in one entity (`lanes`, no lifetime), sent once, with the first scene update.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.duration_pb2 import Duration
from google.protobuf.timestamp_pb2 import Timestamp

from sffaudit.log import ActorFlag, ActorStates, RoadMap
from sffaudit.log.writer import SCENE_TOPIC, TF_TOPIC, RunWriter

MAP_FRAME = "map"
EGO_FRAME = "ego"
LANES_ENTITY = "lanes"


@dataclass(frozen=True)
class SceneStyle:
    """Colours (RGBA in [0, 1]) and sizes of the scene. `lifetime_s` [s] is how long a vehicle
    stays drawn without a refresh (a few steps), `height_m` [m] the drawn box height."""

    ego_rgba: tuple[float, float, float, float] = (0.10, 0.45, 0.95, 1.0)
    npc_rgba: tuple[float, float, float, float] = (0.60, 0.60, 0.62, 1.0)
    collided_rgba: tuple[float, float, float, float] = (0.90, 0.15, 0.10, 1.0)
    lane_rgba: tuple[float, float, float, float] = (0.85, 0.85, 0.85, 0.8)
    connector_rgba: tuple[float, float, float, float] = (0.95, 0.80, 0.30, 0.5)
    lane_thickness_m: float = 0.15
    height_m: float = 1.6
    lifetime_s: float = 0.15


def vehicle_entity_id(actor_id: int) -> str:
    return f"vehicle/{int(actor_id)}"


def _timestamp(t_s: float) -> Timestamp:
    ns = int(round(t_s * 1e9))
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _duration(t_s: float) -> Duration:
    ns = int(round(t_s * 1e9))
    return Duration(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _color(rgba: Sequence[float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _quaternion_z(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=float(np.sin(yaw_rad / 2)), w=float(np.cos(yaw_rad / 2)))


def lane_entity(road_map: RoadMap, t_s: float, style: SceneStyle = SceneStyle()) -> SceneEntity:
    """All lane centre lines as line strips (junction connectors in their own colour)."""
    identity = Pose(position=Vector3(), orientation=Quaternion(w=1.0))
    lines = [
        LinePrimitive(
            type=LinePrimitive.LINE_STRIP,
            pose=identity,
            thickness=style.lane_thickness_m,
            points=[Point3(x=float(p[0]), y=float(p[1]), z=0.0) for p in road_map.lane_points(i)],
            color=_color(style.connector_rgba if road_map.junction[i] >= 0 else style.lane_rgba),
        )
        for i in range(road_map.n_lanes)
    ]
    return SceneEntity(timestamp=_timestamp(t_s), frame_id=MAP_FRAME, id=LANES_ENTITY, lines=lines)


def scene_update(
    t_s: float,
    states: ActorStates,
    *,
    road_map: RoadMap | None = None,
    despawned_ids: Sequence[int] = (),
    style: SceneStyle = SceneStyle(),
) -> SceneUpdate:
    """One `foxglove.SceneUpdate`: a cube per actor (lifetime `style.lifetime_s`), the lanes
    when `road_map` is given (send it once), and deletions for `despawned_ids`."""
    stamp = _timestamp(t_s)
    life = _duration(style.lifetime_s)
    ego = states.is_ego
    collided = (states.flags & np.uint32(ActorFlag.COLLIDED)) != 0
    colors = {
        "ego": _color(style.ego_rgba),
        "npc": _color(style.npc_rgba),
        "hit": _color(style.collided_rgba),
    }
    z = style.height_m / 2
    entities = [
        SceneEntity(
            timestamp=stamp,
            frame_id=MAP_FRAME,
            id=vehicle_entity_id(aid),
            lifetime=life,
            cubes=[
                CubePrimitive(
                    pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=_quaternion_z(yaw)),
                    size=Vector3(x=length, y=width, z=style.height_m),
                    color=colors["hit" if hit else ("ego" if is_ego else "npc")],
                )
            ],
        )
        for aid, x, y, yaw, length, width, is_ego, hit in zip(
            states.id.tolist(),
            states.x.tolist(),
            states.y.tolist(),
            states.yaw.tolist(),
            states.length.tolist(),
            states.width.tolist(),
            ego.tolist(),
            collided.tolist(),
            strict=True,
        )
    ]
    if road_map is not None:
        entities.insert(0, lane_entity(road_map, t_s, style))
    deletions = [
        SceneEntityDeletion(
            timestamp=stamp, type=SceneEntityDeletion.MATCHING_ID, id=vehicle_entity_id(a)
        )
        for a in despawned_ids
    ]
    return SceneUpdate(deletions=deletions, entities=entities)


def ego_transform(t_s: float, states: ActorStates, ego_id: int) -> FrameTransform | None:
    """`foxglove.FrameTransform` map -> ego at the ego's box centre, or None if absent."""
    row = states.index_of(ego_id)
    if row < 0:
        return None
    return FrameTransform(
        timestamp=_timestamp(t_s),
        parent_frame_id=MAP_FRAME,
        child_frame_id=EGO_FRAME,
        translation=Vector3(x=float(states.x[row]), y=float(states.y[row]), z=0.0),
        rotation=_quaternion_z(float(states.yaw[row])),
    )


def write_scene_step(
    writer: RunWriter,
    t_s: float,
    states: ActorStates,
    road_map: RoadMap,
    ego_id: int,
    *,
    despawned_ids: Sequence[int] = (),
    style: SceneStyle = SceneStyle(),
) -> None:
    """Write `/viz/scene` (lanes with the first update) and `/tf` for one step; a no-op
    unless the writer was opened with `viz=True`."""
    if not writer.viz:
        return
    t_ns = int(round(t_s * 1e9))
    first = writer.message_count(SCENE_TOPIC) == 0
    update = scene_update(
        t_s,
        states,
        road_map=road_map if first else None,
        despawned_ids=despawned_ids,
        style=style,
    )
    writer.write_message(SCENE_TOPIC, update, t_ns)
    tf = ego_transform(t_s, states, ego_id)
    if tf is not None:
        writer.write_message(TF_TOPIC, tf, t_ns)


class SceneBuilder:
    """Per-run builder of the viz messages, for a recorder that writes them step by step.

    `messages(step, t_s, states)` returns `[("/viz/scene", SceneUpdate), ("/tf", FrameTransform)]`
    for one step: lanes with the first update only, deletions for actors gone since the last
    call, the ego (the row flagged `ActorFlag.EGO`) as the `ego` frame. One builder per file.
    """

    def __init__(self, road_map: RoadMap, style: SceneStyle = SceneStyle()) -> None:
        self.road_map = road_map
        self.style = style
        self._lanes_sent = False
        self._previous_ids: frozenset[int] = frozenset()

    def messages(
        self, step: int, t_s: float, states: ActorStates
    ) -> list[tuple[str, SceneUpdate | FrameTransform]]:
        now = frozenset(states.id.tolist())
        update = scene_update(
            t_s,
            states,
            road_map=None if self._lanes_sent else self.road_map,
            despawned_ids=sorted(self._previous_ids - now),
            style=self.style,
        )
        self._lanes_sent = True
        self._previous_ids = now
        out: list[tuple[str, SceneUpdate | FrameTransform]] = [(SCENE_TOPIC, update)]
        ego_rows = np.flatnonzero(states.is_ego)
        if ego_rows.size:
            tf = ego_transform(t_s, states, int(states.id[ego_rows[0]]))
            if tf is not None:
                out.append((TF_TOPIC, tf))
        return out
