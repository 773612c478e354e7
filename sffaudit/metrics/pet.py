"""Post-encroachment time (PET) at the junction conflict zones of the road map.

Conflict area of two conflicting junction connectors a and b: the overlap of their lane strips
(centre line +- half the lane width, `lane_strip`), as CommonRoad-CriMe takes the overlap of
two lanelet polygons and `sffaudit.rss.conflicts` the overlap of two lane polygons. Which
connectors conflict comes from any object with a `conflict` (L, L) bool table
(`ConflictZones`): `sffaudit.rss.conflicts.ConflictTables.of(rm).kernel` (lane polygons that
overlap; the audit's own tables) or `simulator.lanes.LaneGeometry` (centre lines within 2.6 m;
pairs merging into neighbouring lanes then have no area and are left out).

An actor occupies the area at a logged step when its box intersects it (touching counts).
Its entry time is the time of the first occupied step, its exit time the time of the first
unoccupied step after that (inf if it is still inside at the end). With A the actor that leaves
first,

    PET = t_entry(B) - t_exit(A)   [s],

the time between the first actor leaving the conflict area and the second reaching it (Allen,
Shin and Cooper 1978, as criticality-metrics.readthedocs.io and CommonRoad-CriMe define it).
PET is 0 when the two occupy the area at one and the same step, inf when either never enters.
Step resolution: the times are the logged step times, nothing is interpolated. The true entry
lies between the last free and the first occupied step and the true exit likewise, so PET errs
by less than one step either way. (CriMe 0.4.5 takes the last free step as the entry: its PET
is ours minus one step, and it reports inf where ours is 0; `tests/metrics/test_crime_pet.py`.)
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import shapely

from sffaudit.log import RoadMap


class ConflictZones(Protocol):
    """Which lanes conflict (e.g. `sffaudit.rss.conflicts.ConflictKernel`)."""

    conflict: np.ndarray  # (L, L) bool


def lane_bounds(
    road_map: RoadMap, lane: int, s0_m: float = 0.0, s1_m: float = np.inf
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left bound, centre line and right bound of `lane` between arc lengths s0_m and s1_m
    (clipped to the lane), each (P, 2) [m]: the centre-line vertices inside plus the two end
    points, offset by half the lane width along each vertex's normal (the mean of the adjacent
    segments' normals)."""
    pts, s = (
        road_map.lane_points(lane),
        road_map.s[road_map.lane_start[lane] : road_map.lane_start[lane + 1]],
    )
    s0, s1 = max(s0_m, 0.0), min(s1_m, float(s[-1]))
    inner = (s > s0) & (s < s1)
    x0, y0, _ = road_map.pose_at(np.array([lane]), np.array([s0]))
    x1, y1, _ = road_map.pose_at(np.array([lane]), np.array([s1]))
    centre = np.vstack([[x0[0], y0[0]], pts[inner], [x1[0], y1[0]]])
    seg = np.diff(centre, axis=0)
    keep = np.r_[True, np.linalg.norm(seg, axis=1) > 1e-9]
    centre = centre[keep]
    seg = np.diff(centre, axis=0)
    seg /= np.maximum(np.linalg.norm(seg, axis=1, keepdims=True), 1e-12)
    tangent = np.vstack([seg[:1], 0.5 * (seg[1:] + seg[:-1]), seg[-1:]])
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    half = 0.5 * float(road_map.width_m[lane])
    return centre + half * normal, centre, centre - half * normal


def lane_strip(road_map: RoadMap, lane: int, s0_m: float = 0.0, s1_m: float = np.inf):
    """The strip of `lane` between s0_m and s1_m as a shapely Polygon [m]."""
    left, _, right = lane_bounds(road_map, lane, s0_m, s1_m)
    return shapely.Polygon(np.vstack([left, right[::-1]]))


def conflict_area(road_map: RoadMap, zones: ConflictZones, lane_a: int, lane_b: int):
    """The conflict area of connectors lane_a and lane_b (module docstring) as a shapely
    geometry, or None when they do not conflict or their strips do not overlap."""
    a, b = int(lane_a), int(lane_b)
    if not (zones.conflict[a, b] and zones.conflict[b, a]):
        return None
    area = lane_strip(road_map, a).intersection(lane_strip(road_map, b))
    return None if area.is_empty or area.area <= 0.0 else area


def box_polygons(x, y, yaw, length, width) -> np.ndarray:
    """Oriented boxes as shapely Polygons, elementwise over equal-shape arrays [m, rad]."""
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = 0.5 * np.asarray(length), 0.5 * np.asarray(width)
    corners = []
    for sl, sw in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        corners.append(np.stack([x + c * sl * hl - s * sw * hw, y + s * sl * hl + c * sw * hw], -1))
    return shapely.polygons(np.stack(corners, axis=-2))


def occupancy(boxes: np.ndarray, valid: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """(K, T) bool: box k at step t (boxes (K, T) shapely Polygons, valid (K, T)) intersects
    areas[k] ((K,) shapely geometries)."""
    return valid & shapely.intersects(boxes, np.asarray(areas, dtype=object)[:, None])


def entry_exit(occ: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, T) occupancy at step times t_s (T,) [s] -> entry and exit times (K,) [s]: the first
    occupied step and the first free step after it (inf where absent)."""
    K, T = occ.shape
    has = occ.any(axis=1)
    first = np.argmax(occ, axis=1)
    after = np.arange(T)[None, :] > first[:, None]
    out = ~occ & after
    has_out = out.any(axis=1)
    leave = np.argmax(out, axis=1)
    t_in = np.where(has, t_s[first], np.inf)
    t_out = np.where(has & has_out, t_s[leave], np.inf)
    return t_in, t_out


def pet_from_occupancy(
    occ_a: np.ndarray, occ_b: np.ndarray, t_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """PET of K pairs from their (K, T) occupancies of one conflict area each, at step times
    t_s (T,) [s]. Returns (pet_s (K,), first (K,) int: 0 when A left first, 1 when B did, -1
    where PET is 0 or inf)."""
    a_in, a_out = entry_exit(occ_a, t_s)
    b_in, b_out = entry_exit(occ_b, t_s)
    a_first = a_out <= b_in
    b_first = b_out <= a_in
    never = ~np.isfinite(a_in) | ~np.isfinite(b_in)
    pet = np.where(a_first, b_in - a_out, np.where(b_first, a_in - b_out, 0.0))
    pet = np.where(never, np.inf, pet)
    first = np.where(never | ~(a_first | b_first), -1, np.where(a_first, 0, 1))
    return pet, first


def track(series, rows: np.ndarray, col: int) -> dict:
    """One actor of a `StateSeries` at log rows `rows` (T,) int as `pair_pet` takes it: x, y,
    yaw, length, width, lane, valid, each (T,)."""
    return {k: getattr(series, k)[rows, col]
            for k in ("x", "y", "yaw", "length", "width", "lane", "valid")}  # fmt: skip


def pair_pet(
    road_map: RoadMap, zones: ConflictZones, t_s: np.ndarray, a: dict, b: dict
) -> list[dict]:
    """PET of two actors at every conflict area of the connectors they drove through.

    a, b: one actor each, arrays over the same T steps: x, y, yaw, length, width [m, rad],
    lane (T,) int (the lane index of each step, -1 unknown), valid (T,) bool. Returns one dict
    per conflicting connector pair (lane_a, lane_b, pet_s, first)."""
    lanes_a = np.unique(a["lane"][a["valid"] & (a["lane"] >= 0)])
    lanes_b = np.unique(b["lane"][b["valid"] & (b["lane"] >= 0)])
    lanes_a = lanes_a[road_map.junction[lanes_a] >= 0]
    lanes_b = lanes_b[road_map.junction[lanes_b] >= 0]
    la, lb = np.meshgrid(lanes_a, lanes_b, indexing="ij")
    la, lb = la.ravel(), lb.ravel()
    hit = zones.conflict[la, lb] & zones.conflict[lb, la] if la.size else np.zeros(0, bool)
    la, lb = la[hit], lb[hit]
    areas = [conflict_area(road_map, zones, i, j) for i, j in zip(la, lb, strict=True)]
    keep = np.array([g is not None for g in areas], dtype=bool)
    if not keep.any():
        return []
    la, lb = la[keep], lb[keep]
    areas_arr = np.array([g for g in areas if g is not None], dtype=object)
    boxes_a = box_polygons(a["x"], a["y"], a["yaw"], a["length"], a["width"])
    boxes_b = box_polygons(b["x"], b["y"], b["yaw"], b["length"], b["width"])
    K = la.size
    occ_a = occupancy(np.tile(boxes_a, (K, 1)), np.tile(a["valid"], (K, 1)), areas_arr)
    occ_b = occupancy(np.tile(boxes_b, (K, 1)), np.tile(b["valid"], (K, 1)), areas_arr)
    pet, first = pet_from_occupancy(occ_a, occ_b, np.asarray(t_s, dtype=float))
    return [
        {"lane_a": int(i), "lane_b": int(j), "pet_s": float(p), "first": int(f)}
        for i, j, p, f in zip(la, lb, pet, first, strict=True)
    ]
