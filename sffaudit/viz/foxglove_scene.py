"""Foxglove scene channels built from `ActorStates`, a `RoadMap` and the audit's claimed sets.

Channels (all in frame `map`, written through `RunWriter.write_message`, so only with viz on):
- `/viz/scene` (`foxglove.SceneUpdate`): one entity per actor, `vehicle/<id>`, holding its box
  (`CubePrimitive`: ego blue, collided actors red, others grey) and its label
  (`TextPrimitive`: id, kind, speed [m/s]; the ego's also its potential rho [m^2 s]); the lane
  centre lines (`LinePrimitive` strips, entity `lanes`, no lifetime) with the first update;
- `/viz/claims` (`foxglove.SceneUpdate`): one entity per actor within `claims_radius_m` of the
  ego, `claim/<id>`, the footprints of its claimed set every 0.5 s (`claim_footprints`, the
  audit's procedure) as closed rectangles in one `LinePrimitive` LINE_LIST (ego blue, the actor
  the ego's potential is largest with red, others grey);
- `/viz/ego/rho_m2s`, `/viz/ego/speed_mps` (`google.protobuf.DoubleValue`): the ego's largest
  potential with any actor [m^2 s] and its speed [m/s], for a Plot panel (`.value`);
- `/tf` (`foxglove.FrameTransform`): map -> ego at the ego's box centre.

Every actor entity has a short `lifetime`, and a despawned actor also gets a deletion. Message
timestamps are `origin_ns` + t [ns]: the recording's wall-clock start plus the run's own time.
The ego's potential is the audit's own (`sff.audit_pairs` on the step: continuous time, the
audit's default SFF parameters and the run's vehicle specs), so it equals the audit's
`ego_max_rho`; claims and potential need `specs` (the recorder passes the run's).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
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
from google.protobuf.message import Message
from google.protobuf.timestamp_pb2 import Timestamp
from google.protobuf.wrappers_pb2 import DoubleValue

from sffaudit.log import ActorFlag, ActorKind, ActorStates, RoadMap
from sffaudit.log.writer import SCENE_TOPIC, TF_TOPIC
from sffaudit.viz import scene_wire as wire
from sffaudit.viz.claim_footprints import Footprints, brake_lut, claim_footprints

MAP_FRAME = "map"
EGO_FRAME = "ego"
LANES_ENTITY = "lanes"
CLAIMS_TOPIC = "/viz/claims"
EGO_RHO_TOPIC = "/viz/ego/rho_m2s"
EGO_SPEED_TOPIC = "/viz/ego/speed_mps"
_BOX_EDGES = np.array([0, 1, 1, 2, 2, 3, 3, 0])  # LINE_LIST: 4 segments of a closed box
_KIND_NAMES = {int(k): k.name.lower().replace("_", " ") for k in ActorKind}


@dataclass(frozen=True)
class SceneStyle:
    """Colours (RGBA in [0, 1]) and sizes of the scene. `lifetime_s` [s] is how long an actor
    stays drawn without a refresh (a few steps), `height_m` [m] the drawn box height,
    `label_size_px` the label's font size [px, scale invariant], `claim_every_s` [s] the time
    between drawn footprints of a claim, `claims_radius_m` [m] how far from the ego an actor's
    claim is drawn (the SFF policy's prune radius: the actors the ego's potential can involve).
    """

    ego_rgba: tuple[float, float, float, float] = (0.10, 0.45, 0.95, 1.0)
    npc_rgba: tuple[float, float, float, float] = (0.60, 0.60, 0.62, 1.0)
    collided_rgba: tuple[float, float, float, float] = (0.90, 0.15, 0.10, 1.0)
    lane_rgba: tuple[float, float, float, float] = (0.85, 0.85, 0.85, 0.8)
    connector_rgba: tuple[float, float, float, float] = (0.95, 0.80, 0.30, 0.5)
    ego_claim_rgba: tuple[float, float, float, float] = (0.10, 0.45, 0.95, 0.9)
    binding_claim_rgba: tuple[float, float, float, float] = (0.90, 0.15, 0.10, 0.9)
    claim_rgba: tuple[float, float, float, float] = (0.55, 0.55, 0.60, 0.35)
    label_rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    lane_thickness_m: float = 0.15
    claim_thickness_m: float = 0.08
    height_m: float = 1.6
    label_size_px: float = 12.0
    lifetime_s: float = 0.15
    claim_every_s: float = 0.5
    claims_radius_m: float = 60.0


def vehicle_entity_id(actor_id: int) -> str:
    return f"vehicle/{int(actor_id)}"


def claim_entity_id(actor_id: int) -> str:
    return f"claim/{int(actor_id)}"


def _timestamp_ns(ns: int) -> Timestamp:
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _duration(t_s: float) -> Duration:
    ns = int(round(t_s * 1e9))
    return Duration(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _color(rgba: Sequence[float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _quaternion_z(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=float(np.sin(yaw_rad / 2)), w=float(np.cos(yaw_rad / 2)))


def lane_entity(road_map: RoadMap, stamp_ns: int, style: SceneStyle = SceneStyle()) -> SceneEntity:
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
    return SceneEntity(
        timestamp=_timestamp_ns(stamp_ns), frame_id=MAP_FRAME, id=LANES_ENTITY, lines=lines
    )


def actor_labels(states: ActorStates, ego_rho_m2s: float | None = None) -> list[str]:
    """One label per actor row: "id kind speed m/s"; the ego's adds its potential rho."""
    kinds = [_KIND_NAMES.get(k, str(k)) for k in states.kind.tolist()]
    labels = [
        f"{a} {k} {v:.1f} m/s"
        for a, k, v in zip(states.id.tolist(), kinds, states.speed.tolist(), strict=True)
    ]
    for row in np.flatnonzero(states.is_ego).tolist():
        rho = "" if ego_rho_m2s is None else f" rho {ego_rho_m2s:.3g} m^2 s"
        labels[row] = f"ego {labels[row]}{rho}"
    return labels


def _common(stamp_ns: int, lifetime_s: float | None) -> bytes:
    """The entity fields every actor entity of one update shares: timestamp, frame, lifetime."""
    out = wire.length_delimited(
        wire.field_no(SceneEntity, "timestamp"), _timestamp_ns(stamp_ns).SerializeToString()
    ) + wire.length_delimited(wire.field_no(SceneEntity, "frame_id"), MAP_FRAME.encode())
    if lifetime_s is not None:
        out += wire.length_delimited(
            wire.field_no(SceneEntity, "lifetime"), _duration(lifetime_s).SerializeToString()
        )
    return out


def _deletions(stamp_ns: int, ids: Sequence[int], name: Any) -> bytes:
    stamp = _timestamp_ns(stamp_ns)
    return SceneUpdate(
        deletions=[
            SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletion.MATCHING_ID, id=name(a))
            for a in ids
        ]
    ).SerializeToString(deterministic=True)


def _rgba(style_rgba: Sequence[float], n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(style_rgba, dtype=np.float64), (n, 4))


def scene_update(
    t_s: float,
    states: ActorStates,
    *,
    road_map: RoadMap | None = None,
    despawned_ids: Sequence[int] = (),
    labels: Sequence[str] | None = None,
    origin_ns: int = 0,
    style: SceneStyle = SceneStyle(),
) -> bytes:
    """The bytes of one `/viz/scene` `foxglove.SceneUpdate`: per actor (entity `vehicle/<id>`)
    its box and its label (`actor_labels` unless given); the lanes when `road_map` is given
    (send it once); deletions for `despawned_ids`."""
    stamp_ns = origin_ns + int(round(t_s * 1e9))
    n = states.n
    collided = (states.flags & np.uint32(ActorFlag.COLLIDED)) != 0
    rgba = np.where(
        collided[:, None], _rgba(style.collided_rgba, n),
        np.where(states.is_ego[:, None], _rgba(style.ego_rgba, n), _rgba(style.npc_rgba, n)),
    )
    size = np.stack([states.length, states.width, np.full(n, style.height_m)], axis=1)
    cubes = wire.cube_rows(
        states.x, states.y, np.full(n, style.height_m / 2), states.yaw, size, rgba
    )
    heads = wire.text_heads(
        states.x, states.y, np.full(n, style.height_m + 0.6), style.label_size_px,
        _rgba(style.label_rgba, n),
    )
    texts = wire.text_payloads(heads, actor_labels(states) if labels is None else labels)
    out = _deletions(stamp_ns, despawned_ids, vehicle_entity_id)
    if road_map is not None:
        out += wire.length_delimited(
            wire.field_no(SceneUpdate, "entities"),
            lane_entity(road_map, stamp_ns, style).SerializeToString(deterministic=True),
        )
    ids = [vehicle_entity_id(a) for a in states.id.tolist()]
    return out + wire.entity_fields(_common(stamp_ns, style.lifetime_s), ids, cubes, texts)


def claims_update(
    t_s: float,
    footprints: Footprints,
    *,
    ego_id: int,
    binding_id: int = -1,
    despawned_ids: Sequence[int] = (),
    origin_ns: int = 0,
    style: SceneStyle = SceneStyle(),
) -> bytes:
    """The bytes of one `/viz/claims` `foxglove.SceneUpdate`: per actor (entity `claim/<id>`)
    its sampled claim footprints as closed rectangles, one LINE_LIST `LinePrimitive` of 8
    points per footprint at z = 0.05 m (ego / binding actor / others in their colours)."""
    stamp_ns = origin_ns + int(round(t_s * 1e9))
    valid = footprints.valid()
    seg = footprints.corners[:, :, _BOX_EDGES, :][valid].reshape(-1, 2)  # (M * 8, 2)
    points = wire.points_rows(np.concatenate([seg, np.full((seg.shape[0], 1), 0.05)], axis=1))
    identity = Pose(position=Vector3(), orientation=Quaternion(w=1.0))
    heads = {
        role: LinePrimitive(
            type=LinePrimitive.LINE_LIST, pose=identity, thickness=style.claim_thickness_m,
            color=_color(rgba),
        ).SerializeToString(deterministic=True)
        for role, rgba in (
            ("ego", style.ego_claim_rgba), ("bind", style.binding_claim_rgba),
            ("other", style.claim_rgba),
        )
    }
    ids = footprints.ids.tolist()
    roles = [heads["ego" if a == ego_id else "bind" if a == binding_id else "other"] for a in ids]
    return _deletions(stamp_ns, despawned_ids, claim_entity_id) + wire.line_list_fields(
        _common(stamp_ns, style.lifetime_s), [claim_entity_id(a) for a in ids], roles, points,
        footprints.count * 8,
    )


def ego_transform(
    t_s: float, states: ActorStates, ego_id: int, origin_ns: int = 0
) -> FrameTransform | None:
    """`foxglove.FrameTransform` map -> ego at the ego's box centre, or None if absent."""
    row = states.index_of(ego_id)
    if row < 0:
        return None
    return FrameTransform(
        timestamp=_timestamp_ns(origin_ns + int(round(t_s * 1e9))),
        parent_frame_id=MAP_FRAME,
        child_frame_id=EGO_FRAME,
        translation=Vector3(x=float(states.x[row]), y=float(states.y[row]), z=0.0),
        rotation=_quaternion_z(float(states.yaw[row])),
    )


class SceneBuilder:
    """Per-run builder of the viz messages, for a recorder that writes them step by step.

    `messages(step, t_s, states)` returns `[(topic, message), ...]` for one step (see the module
    doc): lanes with the first update only, deletions for actors gone since the last call, the
    ego (the row flagged `ActorFlag.EGO`) as the `ego` frame. With `specs` (the run's vehicle
    specs by kind, `RunMeta.specs`) it also draws the claimed sets and the ego's potential,
    computed with `config` (default: the audit's `sff_config_for(AuditConfig())`). `origin_ns`:
    the wall-clock time of t = 0 [ns since the epoch]. One builder per file.
    """

    def __init__(
        self,
        road_map: RoadMap,
        style: SceneStyle = SceneStyle(),
        *,
        specs: Mapping[int, Any] | None = None,
        config: Any = None,
        origin_ns: int = 0,
    ) -> None:
        self.road_map = road_map
        self.style = style
        self.origin_ns = int(origin_ns)
        self.specs = specs
        self._lanes_sent = False
        self._previous_ids: frozenset[int] = frozenset()
        self.config = config
        self.lanes = None
        self.brake_by_kind = brake_lut(specs if specs is not None else {})
        if specs is not None:
            from sffaudit.audit.result import AuditConfig
            from sffaudit.audit.run import sff_config_for
            from sffaudit.sff import build_lane_table

            self.config = config if config is not None else sff_config_for(AuditConfig())
            self.lanes = build_lane_table(
                road_map, self.config.lane_step_m, self.config.path_lanes
            )
            from sffaudit.audit.sff_replay import spec_tables

            kinds = np.array([int(k) for k in ActorKind])
            self._brake_table, self._wheel_table = spec_tables(specs, kinds)

    def ego_potential(
        self, step: int, t_s: float, states: ActorStates, ego_row: int
    ) -> tuple[float, int]:
        """The ego's largest rho with any actor [m^2 s] at this step and that actor's id (-1 if
        rho = 0): `sff.audit_pairs` on this one step, exactly the audit's `ego_max_rho` and
        `ego_rho_actor`."""
        from sffaudit.log.types import StateSeries
        from sffaudit.sff import audit_pairs, procedure_rows
        from sffaudit.sff.kernels.pairs import REACH_SLACK_M

        # Only the actors the audit's broad phase can pair with the ego (centres within both
        # padded reach radii, the same test `audit_pairs` applies): the ego's pairs are the
        # audit's, bit for bit, without integrating the pairs that do not involve the ego.
        rows, _ = procedure_rows(
            states, self.lanes, self.config,
            brake_mps2=self.brake_by_kind[states.kind.astype(np.int64)], t0_s=t_s,
        )
        reach = rows.reach_m + REACH_SLACK_M
        near = np.hypot(states.x - states.x[ego_row], states.y - states.y[ego_row])
        keep = np.flatnonzero(near <= reach[ego_row] + reach)
        ego = int(states.id[ego_row])
        states = states.take(keep)
        one = StateSeries(
            steps=np.array([int(step)]), t_s=np.array([float(t_s)]), ids=states.id,
            valid=np.ones((1, states.n), dtype=bool),
            **{f: getattr(states, f)[None, :] for f in ActorStates.field_names() if f != "id"},
        )
        res = audit_pairs(
            one, self.lanes, self.config, brake_mps2_by_kind=self._brake_table,
            wheelbase_by_kind=self._wheel_table, with_force=False,
        )
        a, b, rho = res.columns["a_id"], res.columns["b_id"], res.columns["rho"]
        mine = np.flatnonzero((a == ego) | (b == ego))
        if mine.size == 0:
            return 0.0, -1
        top = mine[int(np.argmax(rho[mine]))]
        return float(rho[top]), int(b[top] if a[top] == ego else a[top])

    def messages(
        self, step: int, t_s: float, states: ActorStates
    ) -> list[tuple[str, type[Message], bytes]]:
        """(topic, message class, serialized message) of every viz channel for one step."""
        now = frozenset(states.id.tolist())
        gone = sorted(self._previous_ids - now)
        ego_rows = np.flatnonzero(states.is_ego)
        ego_id = int(states.id[ego_rows[0]]) if ego_rows.size else -1
        rho, binding = None, -1
        if self.specs is not None and ego_rows.size:
            rho, binding = self.ego_potential(step, t_s, states, int(ego_rows[0]))
        update = scene_update(
            t_s, states, road_map=None if self._lanes_sent else self.road_map,
            despawned_ids=gone, labels=actor_labels(states, rho), origin_ns=self.origin_ns,
            style=self.style,
        )
        self._lanes_sent = True
        self._previous_ids = now
        out: list[tuple[str, type[Message], bytes]] = [(SCENE_TOPIC, SceneUpdate, update)]
        if self.specs is not None:
            near = states
            if ego_rows.size:
                e = int(ego_rows[0])
                d2 = (states.x - states.x[e]) ** 2 + (states.y - states.y[e]) ** 2
                near = states.take(np.flatnonzero(d2 <= self.style.claims_radius_m**2))
            feet = claim_footprints(
                near, self.lanes, self.config, brake_by_kind=self.brake_by_kind, t0_s=t_s,
                every_s=self.style.claim_every_s,
            )
            claims = claims_update(
                t_s, feet, ego_id=ego_id, binding_id=binding, despawned_ids=gone,
                origin_ns=self.origin_ns, style=self.style,
            )
            out.append((CLAIMS_TOPIC, SceneUpdate, claims))
        if ego_rows.size:
            row = int(ego_rows[0])
            values = [(EGO_SPEED_TOPIC, float(states.speed[row]))]
            if rho is not None:
                values.insert(0, (EGO_RHO_TOPIC, rho))
            out += [(t, DoubleValue, DoubleValue(value=v).SerializeToString()) for t, v in values]
            tf = ego_transform(t_s, states, ego_id, self.origin_ns)
            if tf is not None:
                out.append((TF_TOPIC, FrameTransform, tf.SerializeToString(deterministic=True)))
        return out
