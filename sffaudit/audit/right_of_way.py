"""Who had to yield at a junction, from the right-of-way table an importer put in the road map
(`extra["sumo_right_of_way"]`, written by `sffaudit.importers.sumo_links`) and the logged
signal states.

Each actor's link is the junction lane it drives on at the collision (else the next one it
enters within the window, else the last one it left). Link i must yield to link k when the
junction's response row i has k set (`response[i][n-1-k] == "1"`, SUMO's bit order) and link i
was minor when its actor entered the junction: a permissive green `g` (or yellow of a group
whose greens are all permissive), or a non-signalised minor state (`m`, `=`, `s`, `w`). A
priority green `G` (or a major `M`) never yields, and nobody yields to a link that showed red.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import LightState, StateSeries

MAJOR_STATES = frozenset("GMO")


@dataclass(frozen=True)
class Link:
    """An actor's link: junction, junction link index, signal group (-1 none), whether it was
    minor and whether it showed red when the actor entered (at series row `entry_row`)."""

    junction: int
    link: int
    minor: bool
    red: bool
    entry_row: int


@dataclass(frozen=True)
class RightOfWay:
    """Lane tables (L,): junction (-1 off junction), link, group, static state; per junction
    the must-yield matrix (n, n) bool; per group its greens; lights (T, G) on the series rows."""

    lane_junction: np.ndarray
    lane_link: np.ndarray
    lane_group: np.ndarray
    lane_state: np.ndarray
    junction_ids: tuple[str, ...]
    must_yield: tuple[np.ndarray, ...]
    group_green: tuple[str, ...]
    lights: np.ndarray
    light_col: dict[int, int]

    @classmethod
    def from_log(
        cls, road_map: RoadMap, light_ids: np.ndarray, lights: np.ndarray
    ) -> RightOfWay | None:
        """The table of a road map that carries one (None otherwise)."""
        raw: Any = road_map.extra.get("sumo_right_of_way")
        if not raw or not raw.get("lane_link"):
            return None
        n = road_map.n_lanes
        rows = raw["lane_link"]
        lane = np.array([r[0] for r in rows], dtype=np.int64)
        junction = np.full(n, -1, np.int32)
        link = np.full(n, -1, np.int32)
        group = np.full(n, -1, np.int32)
        state = np.full(n, "", dtype="<U1")
        junction[lane] = [r[1] for r in rows]
        link[lane] = [r[2] for r in rows]
        group[lane] = [r[3] for r in rows]
        state[lane] = [str(r[4])[:1] for r in rows]
        must = tuple(
            np.array([[ch == "1" for ch in reversed(s)] for s in resp], dtype=bool).reshape(
                len(resp), -1
            )
            for resp in raw["response"]
        )
        return cls(
            junction,
            link,
            group,
            state,
            tuple(raw["junctions"]),
            must,
            tuple(raw.get("group_green", ())),
            lights,
            {int(g): k for k, g in enumerate(light_ids)},
        )

    def link_of(self, series: StateSeries, row: int, col: int, window: int) -> Link | None:
        """The actor's junction link around `row` (see the module docstring)."""
        lo, hi = max(row - window, 0), min(row + window, series.n_steps - 1)
        lanes = np.where(series.valid[lo : hi + 1, col], series.lane[lo : hi + 1, col], -1)
        on = np.where(lanes >= 0, self.lane_junction[np.maximum(lanes, 0)] >= 0, False)
        here = row - lo
        after = np.flatnonzero(on[here:])
        before = np.flatnonzero(on[:here])
        if after.size:
            k = here + int(after[0])
        elif before.size:
            k = int(before[-1])
        else:
            return None
        ln = int(lanes[k])
        j, lk = int(self.lane_junction[ln]), int(self.lane_link[ln])
        same = (
            (self.lane_junction[np.maximum(lanes, 0)] == j)
            & (self.lane_link[np.maximum(lanes, 0)] == lk)
            & (lanes >= 0)
        )
        start = k
        while start > 0 and same[start - 1]:
            start -= 1
        entry = lo + max(start - 1, 0)  # the step before the front crossed into the junction
        g = int(self.lane_group[ln])
        light = LightState.OFF
        if g >= 0 and g in self.light_col:
            light = LightState(int(self.lights[entry, self.light_col[g]]))
        if g >= 0 and light != LightState.OFF:
            greens = self.group_green[g] if g < len(self.group_green) else ""
            minor = light == LightState.RED or greens != "G"
            red = light == LightState.RED
        else:
            minor, red = str(self.lane_state[ln]) not in MAJOR_STATES, False
        return Link(j, lk, bool(minor), bool(red), entry)

    def who_yields(
        self, series: StateSeries, row: int, col_a: int, col_b: int, window: int
    ) -> tuple[int | None, str]:
        """The column that had to yield to the other (None: neither or both) and why."""
        la, lb = self.link_of(series, row, col_a, window), self.link_of(series, row, col_b, window)
        if la is None or lb is None or la.junction != lb.junction:
            return None, ""
        must = self.must_yield[la.junction]

        def yields(x: Link, y: Link) -> bool:
            in_range = x.link < must.shape[0] and y.link < must.shape[1]
            return in_range and bool(must[x.link, y.link]) and x.minor and not y.red

        ab, ba = yields(la, lb), yields(lb, la)
        if ab == ba:
            return None, ""
        who, x, y = (col_a, la, lb) if ab else (col_b, lb, la)
        text = (
            f"link {x.link} must yield to link {y.link} at junction {self.junction_ids[x.junction]}"
        )
        return who, text
