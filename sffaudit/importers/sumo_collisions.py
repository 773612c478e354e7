"""SUMO's collision output (`--collision-output`): one `<collision>` per first contact."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sffaudit.importers.xmlstream import SumoInputError, XmlLimits, attr_float, attr_str, iter_xml

MAX_COLLISIONS = 1_000_000


@dataclass(frozen=True)
class SumoCollision:
    """One reported collision: time [s], SUMO ids, SUMO's type ("collision", "frontal",
    "junction", ...), lane id, and the collider's front bumper [m] (NaN when not written)."""

    time_s: float
    collider: str
    victim: str
    kind: str
    lane: str
    x_m: float
    y_m: float


def _point(raw: str | None, path: Path) -> tuple[float, float]:
    if not raw:
        return float("nan"), float("nan")
    parts = raw.split(",")
    if len(parts) < 2:
        raise SumoInputError(f"collisions file {path} has a position {raw[:40]!r} that is not x,y.")
    x = attr_float({"v": parts[0]}, "v", path, "collisions")
    y = attr_float({"v": parts[1]}, "v", path, "collisions")
    return x, y


def read_collisions(path: str | Path, limits: XmlLimits | None = None) -> list[SumoCollision]:
    """All `<collision>` records of `path`, in file order (streamed). Raises `SumoInputError`."""
    path = Path(path)
    out: list[SumoCollision] = []
    saw_root = False
    for event, tag, attrs in iter_xml(
        path, frozenset({"collisions", "collision"}), "collisions", limits
    ):
        if event == "end":
            continue
        assert attrs is not None
        if tag == "collisions":
            saw_root = True
            continue
        if len(out) >= MAX_COLLISIONS:
            raise SumoInputError(
                f"collisions file {path} holds more than {MAX_COLLISIONS} collisions."
            )
        x, y = _point(attrs.get("colliderFront"), path)
        out.append(
            SumoCollision(
                time_s=attr_float(attrs, "time", path, "collisions"),
                collider=attr_str(attrs, "collider", path, "collisions"),
                victim=attr_str(attrs, "victim", path, "collisions"),
                kind=attrs.get("type", "collision"),
                lane=attrs.get("lane", ""),
                x_m=x,
                y_m=y,
            )
        )
    if not saw_root:
        raise SumoInputError(
            f"collisions file {path} has no <collisions> element; is it SUMO collision output?"
        )
    return out
