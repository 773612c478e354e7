"""Protobuf wire bytes of Foxglove scene entities, built from numpy columns in one pass.

Building a `SceneUpdate` of 51 boxes, labels and claim outlines through protobuf's Python
objects costs several milliseconds a step; the fixed-size parts here (every double written,
so each nested message has one size for all rows) are numpy byte blocks, and only the strings
(entity ids, labels) are joined per row. The bytes parse (protobuf, mcap_protobuf) to the
same messages protobuf would build; tests/log/test_viz.py checks them against protobuf's own.
Field numbers come from the generated descriptors, never typed in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from sffaudit.log.wire.decision import varint  # the log's own varint encoder


def field_no(message_class: Any, name: str) -> int:
    return int(message_class.DESCRIPTOR.fields_by_name[name].number)


_LD_KEYS = [varint((f << 3) | 2) for f in range(64)]
_SHORT = [bytes((n,)) for n in range(128)]


def length_delimited(field: int, payload: bytes) -> bytes:
    """One length-delimited field (a nested message, string or bytes); field < 64."""
    n = len(payload)
    return _LD_KEYS[field] + (_SHORT[n] if n < 128 else varint(n)) + payload


def doubles(message_class: Any, cols: Mapping[str, np.ndarray]) -> np.ndarray:
    """(N, 9 K) uint8: rows of a message holding the K double fields `cols` (each (N,))."""
    parts = []
    for name, col in cols.items():
        c = np.ascontiguousarray(col, dtype="<f8")
        key = np.full((c.shape[0], 1), (field_no(message_class, name) << 3) | 1, np.uint8)
        parts += [key, c.view(np.uint8).reshape(-1, 8)]
    return np.concatenate(parts, axis=1)


def nested(message_class: Any, name: str, block: np.ndarray) -> np.ndarray:
    """(N, B + h) uint8: field `name` of `message_class` holding the rows of `block` (N, B)."""
    head = varint((field_no(message_class, name) << 3) | 2) + varint(block.shape[1])
    h = np.frombuffer(head, np.uint8)
    return np.concatenate([np.broadcast_to(h, (block.shape[0], h.size)), block], axis=1)


def flag(message_class: Any, name: str, n: int) -> np.ndarray:
    """(N, 2) uint8: a bool field set to true."""
    return np.tile(np.array([field_no(message_class, name) << 3, 1], np.uint8), (n, 1))


def pose_block(x: np.ndarray, y: np.ndarray, z: np.ndarray, yaw: np.ndarray | None) -> np.ndarray:
    """Rows of `foxglove.Pose`: position (x, y, z) [m], orientation about z by yaw [rad]
    (identity when None)."""
    pos = nested(Pose, "position", doubles(Vector3, {"x": x, "y": y, "z": z}))
    if yaw is None:
        yaw = np.zeros_like(x)
    zeros = np.zeros_like(x)
    q = {"x": zeros, "y": zeros, "z": np.sin(yaw / 2), "w": np.cos(yaw / 2)}
    return np.concatenate([pos, nested(Pose, "orientation", doubles(Quaternion, q))], axis=1)


def color_block(rgba: np.ndarray) -> np.ndarray:
    """Rows of `foxglove.Color` from (N, 4) RGBA in [0, 1]."""
    return doubles(Color, {"r": rgba[:, 0], "g": rgba[:, 1], "b": rgba[:, 2], "a": rgba[:, 3]})


class RowTemplate:
    """Fixed-size message rows whose per-row values are all doubles: `block_fn(**cols)` (numpy
    columns -> (N, B) uint8 rows) is built once with one distinct sentinel value per name to
    find each double's byte offset; `rows(**cols)` then tiles that row and writes the columns
    through a structured view (a dozen assignments instead of a few dozen concatenations)."""

    def __init__(self, block_fn: Any, names: Sequence[str]) -> None:
        marks = {n: float.fromhex(f"0x1.{i + 1:013x}p-1000") for i, n in enumerate(names)}
        row = block_fn(**{n: np.array([v]) for n, v in marks.items()})[0]
        raw = row.tobytes()
        offsets = [raw.index(np.float64(marks[n]).tobytes()) for n in names]
        self.template = row
        self.dtype = np.dtype(
            {
                "names": list(names),
                "formats": ["<f8"] * len(names),
                "offsets": offsets,
                "itemsize": row.shape[0],
            }
        )

    def rows(self, **cols: np.ndarray) -> np.ndarray:
        n = len(next(iter(cols.values())))
        buf = np.tile(self.template, (n, 1))
        rec = buf.view(self.dtype).reshape(n)
        for name, col in cols.items():
            rec[name] = col
        return buf


def _text_block(**c: np.ndarray) -> np.ndarray:
    n = c["x"].shape[0]
    return np.concatenate(
        [
            nested(TextPrimitive, "pose", pose_block(c["x"], c["y"], c["z"], None)),
            flag(TextPrimitive, "billboard", n),
            doubles(TextPrimitive, {"font_size": c["font"]}),
            flag(TextPrimitive, "scale_invariant", n),
            nested(
                TextPrimitive,
                "color",
                color_block(np.stack([c["r"], c["g"], c["b"], c["a"]], axis=1)),
            ),
        ],
        axis=1,
    )


class _CubeTemplate(RowTemplate):
    """Cube rows with the orientation about z: the template marks qz, qw directly."""

    def __init__(self) -> None:
        def block(**c: np.ndarray) -> np.ndarray:
            cube = np.concatenate(
                [
                    nested(
                        CubePrimitive,
                        "pose",
                        np.concatenate(
                            [
                                nested(
                                    Pose,
                                    "position",
                                    doubles(Vector3, {"x": c["x"], "y": c["y"], "z": c["z"]}),
                                ),
                                nested(
                                    Pose,
                                    "orientation",
                                    doubles(
                                        Quaternion,
                                        {
                                            "x": np.zeros_like(c["x"]),
                                            "y": np.zeros_like(c["x"]),
                                            "z": c["qz"],
                                            "w": c["qw"],
                                        },
                                    ),
                                ),
                            ],
                            axis=1,
                        ),
                    ),
                    nested(
                        CubePrimitive,
                        "size",
                        doubles(Vector3, {"x": c["sx"], "y": c["sy"], "z": c["sz"]}),
                    ),
                    nested(
                        CubePrimitive,
                        "color",
                        color_block(np.stack([c["r"], c["g"], c["b"], c["a"]], axis=1)),
                    ),
                ],
                axis=1,
            )
            return nested(SceneEntity, "cubes", cube)

        super().__init__(block, ["x", "y", "z", "qz", "qw", "sx", "sy", "sz", "r", "g", "b", "a"])


_TEMPLATES: dict[str, RowTemplate] = {}


def _template(name: str) -> RowTemplate:
    """The cube or text row template, built on first use."""
    if name not in _TEMPLATES:
        _TEMPLATES[name] = (
            _CubeTemplate()
            if name == "cube"
            else RowTemplate(_text_block, ["x", "y", "z", "font", "r", "g", "b", "a"])
        )
    return _TEMPLATES[name]


def cube_rows(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    yaw: np.ndarray,
    size: np.ndarray,
    rgba: np.ndarray,
) -> np.ndarray:
    """(N, B) uint8 rows of the SceneEntity field `cubes`: one box per row at (x, y, z) [m]
    turned by yaw [rad] about z, size (N, 3) [m], colour (N, 4) RGBA."""
    return _template("cube").rows(
        x=x,
        y=y,
        z=z,
        qz=np.sin(yaw / 2),
        qw=np.cos(yaw / 2),
        sx=size[:, 0],
        sy=size[:, 1],
        sz=size[:, 2],
        r=rgba[:, 0],
        g=rgba[:, 1],
        b=rgba[:, 2],
        a=rgba[:, 3],
    )


def text_heads(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, font_px: float, rgba: np.ndarray
) -> np.ndarray:
    """(N, B) uint8 rows of a `TextPrimitive` without its text: pose at (x, y, z) [m],
    billboard, scale-invariant font size [px], colour (N, 4) RGBA."""
    return _template("text").rows(
        x=x,
        y=y,
        z=z,
        font=np.full(x.shape[0], float(font_px)),
        r=rgba[:, 0],
        g=rgba[:, 1],
        b=rgba[:, 2],
        a=rgba[:, 3],
    )


_F_POINTS = field_no(LinePrimitive, "points")
_F_TEXT = field_no(TextPrimitive, "text")
_F_ID = field_no(SceneEntity, "id")
_F_TEXTS = field_no(SceneEntity, "texts")
_F_LINES = field_no(SceneEntity, "lines")
_F_ENTITIES = field_no(SceneUpdate, "entities")


def points_rows(xyz: np.ndarray) -> np.ndarray:
    """(P, B) uint8: each row one element of the LinePrimitive field `points` (x, y, z) [m]."""
    return nested(
        LinePrimitive, "points", doubles(Point3, {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
    )


def entity_fields(
    common: bytes, ids: Sequence[str], rows: np.ndarray, texts: Sequence[bytes] | None = None
) -> bytes:
    """SceneUpdate `entities` fields: per row, an entity of the `common` fields (timestamp,
    frame, lifetime), id `ids[i]`, the fixed bytes `rows[i]` and, when given, `texts[i]` (the
    bytes of one TextPrimitive)."""
    b = rows.shape[1]
    flat = np.ascontiguousarray(rows).tobytes()
    out = []
    for i, name in enumerate(ids):
        body = common + length_delimited(_F_ID, name.encode()) + flat[i * b : (i + 1) * b]
        if texts is not None:
            body += length_delimited(_F_TEXTS, texts[i])
        out.append(length_delimited(_F_ENTITIES, body))
    return b"".join(out)


def text_payloads(heads: np.ndarray, labels: Sequence[str]) -> list[bytes]:
    """The bytes of one TextPrimitive per row: its fixed head and its label."""
    b = heads.shape[1]
    flat = np.ascontiguousarray(heads).tobytes()
    return [
        flat[i * b : (i + 1) * b] + length_delimited(_F_TEXT, s.encode())
        for i, s in enumerate(labels)
    ]


def line_list_fields(
    common: bytes,
    ids: Sequence[str],
    heads: Sequence[bytes],
    points: np.ndarray,
    count: np.ndarray,
) -> bytes:
    """SceneUpdate `entities` fields: per entity i one LINE_LIST LinePrimitive of the header
    bytes `heads[i]` (type, pose, thickness, colour) and the next count[i] rows of `points`
    (`points_rows`)."""
    b = points.shape[1]
    flat = np.ascontiguousarray(points).tobytes()
    ends = np.cumsum(count) * b
    starts = ends - count * b
    out = []
    for name, head, lo, hi in zip(ids, heads, starts.tolist(), ends.tolist(), strict=True):
        line = length_delimited(_F_LINES, head + flat[lo:hi])
        body = common + length_delimited(_F_ID, name.encode()) + line
        out.append(length_delimited(_F_ENTITIES, body))
    return b"".join(out)
