"""The road map: lanes as centre-line polylines with arc length, plus junction connectors,
stop lines and signal groups. One type for the simulator, the town.json attachment, the SUMO
importer and the audit.

Lanes are stored struct-of-arrays. Lane `l` owns vertices `points[lane_start[l]:lane_start[l+1]]`
and their cumulative arc length `s` (restarting at 0 for each lane). Successors are CSR:
`succ[succ_start[l]:succ_start[l+1]]`. Lanes inside a junction (connectors) have
`junction[l] >= 0`; road lanes have -1. `left[l]`/`right[l]` are the same-direction neighbour
lanes (-1 if none). A stop line sits at arc length `stop_s[i]` of lane `stop_lane[i]` and obeys
signal group `stop_signal[i]` (-1 = unsignalised). Signal group `g` belongs to junction
`signal_junction[g]`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from sffaudit.errors import LogFormatError

_BLOCK_CELLS = 1 << 21  # (points x segments) cells per block of `RoadMap.project`

ROADMAP_FORMAT = "sffaudit.roadmap/1"

# Turn codes of a lane.
TURN_NONE, TURN_STRAIGHT, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class RoadMap:
    """Lane graph and geometry. Shapes: L lanes, P vertices, E successor edges, S stop lines,
    G signal groups, J junctions."""

    points: np.ndarray  # (P, 2) float64 [m]
    lane_start: np.ndarray  # (L+1,) int64 offsets into points
    width_m: np.ndarray  # (L,) float64
    speed_limit_mps: np.ndarray  # (L,) float64
    left: np.ndarray  # (L,) int32
    right: np.ndarray  # (L,) int32
    succ_start: np.ndarray  # (L+1,) int64
    succ: np.ndarray  # (E,) int32
    junction: np.ndarray  # (L,) int32, -1 for road lanes
    turn: np.ndarray  # (L,) int8 TURN_* code
    stop_lane: np.ndarray  # (S,) int32
    stop_s: np.ndarray  # (S,) float64 [m]
    stop_signal: np.ndarray  # (S,) int32
    signal_junction: np.ndarray  # (G,) int32
    junction_center: np.ndarray  # (J, 2) float64 [m]
    junction_radius_m: np.ndarray  # (J,) float64, radius of a disc covering the junction
    name: str = "town"
    extra: Mapping[str, Any] = field(default_factory=dict)

    # ----------------------------------------------------------------- derived geometry
    @property
    def n_lanes(self) -> int:
        return int(self.lane_start.shape[0] - 1)

    @cached_property
    def s(self) -> np.ndarray:
        """(P,) cumulative arc length of each vertex along its own lane [m]."""
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        start = self.lane_start[:-1]
        counts = np.diff(self.lane_start)
        return cum - np.repeat(cum[start], counts)

    @cached_property
    def lane_length_m(self) -> np.ndarray:
        """(L,) length of each lane [m]."""
        return self.s[self.lane_start[1:] - 1].copy()

    @cached_property
    def _segments(self) -> dict[str, np.ndarray]:
        """All lane segments packed: a (Sg,2), d (Sg,2) direction*length, lane (Sg,), s0 (Sg,)."""
        p = self.points
        idx = np.arange(p.shape[0] - 1)
        last_of_lane = np.zeros(p.shape[0], dtype=bool)
        last_of_lane[self.lane_start[1:] - 1] = True
        keep = idx[~last_of_lane[:-1]]
        lane_of_vertex = np.repeat(np.arange(self.n_lanes), np.diff(self.lane_start))
        a = p[keep]
        d = p[keep + 1] - a
        return {
            "a": a,
            "d": d,
            "len": np.linalg.norm(d, axis=1),
            "lane": lane_of_vertex[keep].astype(np.int32),
            "s0": self.s[keep],
            "vertex": keep,
        }

    def successors(self, lane: int) -> np.ndarray:
        """Successor lanes of `lane` (int32 array)."""
        return self.succ[self.succ_start[lane] : self.succ_start[lane + 1]]

    def lane_points(self, lane: int) -> np.ndarray:
        """(P_l, 2) centre-line vertices of `lane`."""
        return self.points[self.lane_start[lane] : self.lane_start[lane + 1]]

    # ----------------------------------------------------------------- queries
    def pose_at(
        self, lane: np.ndarray, s_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centre-line point and heading at arc length `s_m` of `lane`, vectorised.

        lane: (M,) int, s_m: (M,) float [m], clipped to [0, length]. Returns x, y [m] and
        heading [rad], each (M,).
        """
        lane = np.asarray(lane, dtype=np.int64)
        s_m = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, self.lane_length_m[lane])
        lo = self.lane_start[lane]
        hi = self.lane_start[lane + 1] - 1  # last vertex index
        # Vertex i with s[i] <= s_m < s[i+1] inside the lane: searchsorted on a per-lane basis
        # by offsetting each lane's arc length with a large per-lane base.
        base = self._s_global
        g = base[lo] + s_m
        i = np.searchsorted(base, g, side="right") - 1
        i = np.clip(i, lo, hi - 1)
        p0, p1 = self.points[i], self.points[i + 1]
        seg = p1 - p0
        seg_len = np.maximum(np.linalg.norm(seg, axis=1), 1e-12)
        f = (s_m - self.s[i]) / seg_len
        xy = p0 + seg * f[:, None]
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        return xy[:, 0], xy[:, 1], heading

    @cached_property
    def _s_global(self) -> np.ndarray:
        """(P,) monotone arc length: each lane's s plus a base that separates lanes."""
        counts = np.diff(self.lane_start)
        lane_of_vertex = np.repeat(np.arange(self.n_lanes), counts)
        bases = np.concatenate([[0.0], np.cumsum(self.lane_length_m + 1.0)])[:-1]
        return self.s + bases[lane_of_vertex]

    @property
    def s_global(self) -> np.ndarray:
        """(P,) read-only view of the monotone search table of `pose_at`: each vertex's arc length
        along its lane plus a per-lane base (the lane lengths before it, 1 m apart), so one
        `searchsorted` finds the segment of (lane, s) for every lane at once. For kernels that
        redo `pose_at` (pass `s_global[lane_start[lane]] + s_m` as the search key)."""
        view = self._s_global.view()
        view.flags.writeable = False
        return view

    def project(
        self,
        xy: np.ndarray,
        yaw_rad: np.ndarray | None = None,
        max_heading_error_rad: float = np.pi / 3,
        lanes: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Project points onto the nearest lane centre line, vectorised over points and segments.

        xy: (M, 2) [m]; yaw_rad: optional (M,) headings — lanes whose direction differs by more
        than `max_heading_error_rad` are skipped; lanes: optional (M,) int — restrict each point
        to that lane (-1 = any). Returns lane (M,) int32 (-1 if none qualifies), s (M,) [m],
        lateral offset d (M,) [m] (left of the lane positive), lane heading (M,) [rad].
        Cost O(M * segments) time, memory bounded (points go in blocks); use for queries, not
        per-step inner loops.
        """
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        m = xy.shape[0]
        yaw = None if yaw_rad is None else np.broadcast_to(np.asarray(yaw_rad, float), (m,))
        restrict = None if lanes is None else np.broadcast_to(np.asarray(lanes), (m,))
        # Points in blocks so the (block, segments) temporaries stay near _BLOCK_CELLS cells
        # (about 16 MB each) however many points come: a log of off-map actors asks for all.
        block = max(1, _BLOCK_CELLS // max(1, self._segments["len"].shape[0]))
        if m <= block:
            return self._project_block(xy, yaw, max_heading_error_rad, restrict)
        parts = [
            self._project_block(
                xy[i : i + block],
                None if yaw is None else yaw[i : i + block],
                max_heading_error_rad,
                None if restrict is None else restrict[i : i + block],
            )
            for i in range(0, m, block)
        ]
        lane, s, lateral, heading = (np.concatenate(p) for p in zip(*parts, strict=True))
        return lane.astype(np.int32), s, lateral, heading

    def _project_block(
        self,
        xy: np.ndarray,
        yaw_rad: np.ndarray | None,
        max_heading_error_rad: float,
        lanes: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`project` of one block of points, xy (B, 2): every (point, segment) pair at once."""
        sg = self._segments
        rel = xy[:, None, :] - sg["a"][None, :, :]  # (M, Sg, 2)
        L2 = np.maximum(sg["len"] ** 2, 1e-12)
        f = np.clip(np.einsum("msk,sk->ms", rel, sg["d"]) / L2, 0.0, 1.0)
        foot = sg["a"][None] + f[..., None] * sg["d"][None]
        dist2 = np.sum((xy[:, None, :] - foot) ** 2, axis=-1)
        seg_heading = np.arctan2(sg["d"][:, 1], sg["d"][:, 0])
        if yaw_rad is not None:
            err = np.abs(_wrap(np.asarray(yaw_rad)[:, None] - seg_heading[None, :]))
            dist2 = np.where(err <= max_heading_error_rad, dist2, np.inf)
        if lanes is not None:
            lanes = np.asarray(lanes)
            restrict = lanes[:, None] >= 0
            dist2 = np.where(restrict & (sg["lane"][None] != lanes[:, None]), np.inf, dist2)
        j = np.argmin(dist2, axis=1)
        rows = np.arange(xy.shape[0])
        ok = np.isfinite(dist2[rows, j])
        lane = np.where(ok, sg["lane"][j], -1).astype(np.int32)
        s = sg["s0"][j] + f[rows, j] * sg["len"][j]
        d_vec = sg["d"][j]
        cross = d_vec[:, 0] * rel[rows, j, 1] - d_vec[:, 1] * rel[rows, j, 0]
        lateral = cross / np.maximum(sg["len"][j], 1e-12)
        return lane, s, lateral, seg_heading[j]

    # ----------------------------------------------------------------- codec
    def to_json_dict(self) -> dict[str, Any]:
        """A plain JSON-able dict (the `town.json` attachment)."""
        lanes = []
        for lane in range(self.n_lanes):
            lanes.append(
                {
                    "points": self.lane_points(lane).tolist(),
                    "width_m": float(self.width_m[lane]),
                    "speed_limit_mps": float(self.speed_limit_mps[lane]),
                    "left": int(self.left[lane]),
                    "right": int(self.right[lane]),
                    "successors": self.successors(lane).astype(int).tolist(),
                    "junction": int(self.junction[lane]),
                    "turn": int(self.turn[lane]),
                }
            )
        return {
            "format": ROADMAP_FORMAT,
            "name": self.name,
            "lanes": lanes,
            "stop_lines": [
                {"lane": int(lane), "s_m": float(s), "signal": int(g)}
                for lane, s, g in zip(self.stop_lane, self.stop_s, self.stop_signal, strict=True)
            ],
            "signals": [{"junction": int(j)} for j in self.signal_junction],
            "junctions": [
                {"center": [float(c[0]), float(c[1])], "radius_m": float(r)}
                for c, r in zip(self.junction_center, self.junction_radius_m, strict=True)
            ],
            "extra": dict(self.extra),
        }

    @classmethod
    def from_json_dict(cls, d: Mapping[str, Any], source: str = "town.json") -> RoadMap:
        """Rebuild from `to_json_dict` output; raises `LogFormatError` naming `source`."""
        try:
            if d.get("format") != ROADMAP_FORMAT:
                raise ValueError(f"format is {d.get('format')!r}, expected {ROADMAP_FORMAT!r}")
            lanes = d["lanes"]
            if not isinstance(lanes, list) or not lanes:
                raise ValueError("it has no lanes")
            pts = [np.asarray(ln["points"], dtype=np.float64).reshape(-1, 2) for ln in lanes]
            if any(p.shape[0] < 2 for p in pts):
                raise ValueError("a lane has fewer than 2 points")
            counts = np.array([p.shape[0] for p in pts], dtype=np.int64)
            succ_lists = [[int(x) for x in ln["successors"]] for ln in lanes]
            n = len(lanes)
            stop_lines = d.get("stop_lines", [])
            signals = d.get("signals", [])
            junctions = d.get("junctions", [])
            rm = cls(
                points=np.concatenate(pts),
                lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
                width_m=np.array([float(ln["width_m"]) for ln in lanes]),
                speed_limit_mps=np.array([float(ln["speed_limit_mps"]) for ln in lanes]),
                left=np.array([int(ln["left"]) for ln in lanes], dtype=np.int32),
                right=np.array([int(ln["right"]) for ln in lanes], dtype=np.int32),
                succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ_lists])]).astype(
                    np.int64
                ),
                succ=np.array([x for s in succ_lists for x in s], dtype=np.int32),
                junction=np.array([int(ln["junction"]) for ln in lanes], dtype=np.int32),
                turn=np.array([int(ln.get("turn", 0)) for ln in lanes], dtype=np.int8),
                stop_lane=np.array([int(s["lane"]) for s in stop_lines], dtype=np.int32),
                stop_s=np.array([float(s["s_m"]) for s in stop_lines], dtype=np.float64),
                stop_signal=np.array([int(s["signal"]) for s in stop_lines], dtype=np.int32),
                signal_junction=np.array([int(g["junction"]) for g in signals], dtype=np.int32),
                junction_center=np.array(
                    [j["center"] for j in junctions], dtype=np.float64
                ).reshape(-1, 2),
                junction_radius_m=np.array(
                    [float(j["radius_m"]) for j in junctions], dtype=np.float64
                ),
                name=str(d.get("name", "town")),
                extra=dict(d.get("extra", {})),
            )
            rm.check(n)
            return rm
        except LogFormatError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise LogFormatError(f"{source}: the road map is malformed ({exc}).") from None

    def check(self, n_lanes: int | None = None) -> None:
        """Validate indices and finiteness; raises ValueError with the problem."""
        n = self.n_lanes if n_lanes is None else n_lanes
        if not np.all(np.isfinite(self.points)):
            raise ValueError("a lane point is not finite")
        for name in ("left", "right", "succ"):
            a = getattr(self, name)
            if a.size and (a.min() < -1 or a.max() >= n):
                raise ValueError(f"{name} refers to a lane that does not exist")
        if self.succ.size and self.succ.min() < 0:
            raise ValueError("a successor index is negative")
        if self.stop_lane.size and (self.stop_lane.min() < 0 or self.stop_lane.max() >= n):
            raise ValueError("a stop line refers to a lane that does not exist")
        g = self.signal_junction.shape[0]
        if self.stop_signal.size and (self.stop_signal.min() < -1 or self.stop_signal.max() >= g):
            raise ValueError("a stop line refers to a signal group that does not exist")
        if not (np.all(self.width_m > 0) and np.all(np.isfinite(self.width_m))):
            raise ValueError("a lane width is not a positive number")
        for name in ("speed_limit_mps", "stop_s", "junction_center", "junction_radius_m"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} holds a value that is not finite")
        n_junctions = self.junction_center.shape[0]
        for name in ("junction", "signal_junction"):
            a = getattr(self, name)
            if a.size and (a.min() < -1 or a.max() >= n_junctions):
                raise ValueError(f"{name} refers to a junction that does not exist")


def _wrap(angle_rad: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return (angle_rad + np.pi) % (2 * np.pi) - np.pi
