"""Lane conflicts of a road map for RSS intersections: which lanes cross or merge, where on
each lane the conflict area lies, and the right-of-way rank of each lane.

The **conflict area** of lanes a and b is the overlap of their lane polygons (each centre line
widened to its lane width, flat ends). Two lanes conflict when that overlap has an area of at
least `MIN_OVERLAP_M2`; on lane a it spans the arc lengths [zone_in[a, b], zone_out[a, b]] [m]
that the overlap's outline projects to on a's centre line (clipped to the lane). Candidates are
the connectors of one junction, and road lanes whose centre lines cross (a map that lets roads
cross without a junction; not two directions drawn on one centre line); never a lane and its
neighbour, its successor or predecessor, and not two lanes that leave the same road (they run
side by side, or one follows the other: same-direction RSS).

**Rank** (L,) int8, the right of way between lanes that both may go: straight 2 > right 1 >
left 0 (a turning vehicle yields to straight traffic, a left turn to a right turn); junction
lanes without a turn code rank 1, road lanes -1.

Built once per road-map object by `ConflictTables.of` (shapely, under a second for the town);
`kernel` is the named tuple the world-model kernels read.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from sffaudit.log import RoadMap
from sffaudit.log.roadmap import TURN_LEFT, TURN_NONE, TURN_RIGHT, TURN_STRAIGHT

MIN_OVERLAP_M2 = 0.01  # lane polygons touching along an edge (adjacent lanes) overlap less


class ConflictKernel(NamedTuple):
    """The tables as the kernels take them: conflict (L, L) bool; zone_in, zone_out (L, L)
    [m] on the row lane; lane_length (L,) [m]; in_junction (L,) bool; rank (L,) int8;
    succ_start (L+1,) / succ (E,) int64: the successors of each lane (CSR, as `RoadMap`)."""

    conflict: np.ndarray
    zone_in: np.ndarray
    zone_out: np.ndarray
    lane_length: np.ndarray
    in_junction: np.ndarray
    rank: np.ndarray
    succ_start: np.ndarray
    succ: np.ndarray


@dataclass(frozen=True, eq=False)
class ConflictTables:
    """Conflicts, zones and ranks of one road map (see the module docstring)."""

    kernel: ConflictKernel

    @classmethod
    def of(cls, road_map: RoadMap) -> ConflictTables:
        """The tables of `road_map`, cached per road-map object (RoadMap hashes by identity)."""
        return _tables_of(road_map)

    @classmethod
    def build(cls, road_map: RoadMap) -> ConflictTables:
        rm = road_map
        n = rm.n_lanes
        conflict, zin, zout = _zones(rm)
        rank = np.full(n, -1, dtype=np.int8)
        junc = rm.junction >= 0
        rank[junc & (rm.turn == TURN_STRAIGHT)] = 2
        rank[junc & ((rm.turn == TURN_RIGHT) | (rm.turn == TURN_NONE))] = 1
        rank[junc & (rm.turn == TURN_LEFT)] = 0
        return cls(
            ConflictKernel(
                conflict,
                zin,
                zout,
                rm.lane_length_m.astype(np.float64),
                junc.astype(np.bool_),
                rank,
                rm.succ_start.astype(np.int64),
                rm.succ.astype(np.int64),
            )
        )


@functools.lru_cache(maxsize=4)
def _tables_of(road_map: RoadMap) -> ConflictTables:
    return ConflictTables.build(road_map)


def _candidate_pairs(rm: RoadMap) -> list[tuple[int, int]]:
    """Lane pairs a < b that may conflict (see the module docstring), before the geometry."""
    n = rm.n_lanes
    pred: list[set[int]] = [set() for _ in range(n)]
    for a in range(n):
        for b in rm.successors(a).tolist():
            pred[b].add(a)

    def road_of(lanes: set[int]) -> set[int]:
        out = set(lanes)
        for p in lanes:
            out.update(q for q in (int(rm.left[p]), int(rm.right[p])) if q >= 0)
        return out

    pairs = []
    for a in range(n):
        succ_a = set(rm.successors(a).tolist())
        for b in range(a + 1, n):
            if rm.junction[a] != rm.junction[b]:
                continue  # a connector with a road lane, or connectors of two junctions
            if b in (rm.left[a], rm.right[a]) or b in succ_a or a in pred[b] or b in pred[a]:
                continue
            if pred[a] and road_of(pred[a]) & pred[b]:
                continue  # both leave the same road
            pairs.append((a, b))
    return pairs


def _zones(rm: RoadMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """conflict (L, L) bool and zone_in / zone_out (L, L) [m] (see the module docstring)."""
    n = rm.n_lanes
    conflict = np.zeros((n, n), dtype=np.bool_)
    zin, zout = np.zeros((n, n)), np.zeros((n, n))
    lines = [shapely.LineString(rm.lane_points(a)) for a in range(n)]
    polys = [ln.buffer(0.5 * float(rm.width_m[a]), cap_style="flat") for a, ln in enumerate(lines)]
    tree = shapely.STRtree(polys)
    near = {(int(min(i, j)), int(max(i, j))) for i, j in tree.query(polys).T.tolist() if i != j}
    length = rm.lane_length_m
    for a, b in _candidate_pairs(rm):
        if (a, b) not in near:
            continue
        if rm.junction[a] < 0 and not lines[a].crosses(lines[b]):
            continue
        overlap = polys[a].intersection(polys[b])
        if overlap.area < MIN_OVERLAP_M2:
            continue
        pts = shapely.points(shapely.get_coordinates(overlap))  # the outline's vertices
        conflict[a, b] = conflict[b, a] = True
        for p, q in ((a, b), (b, a)):
            s = np.clip(shapely.line_locate_point(lines[p], pts), 0.0, length[p])
            zin[p, q], zout[p, q] = float(s.min()), float(s.max())
    return conflict, zin, zout
