"""Top-down pictures of the scene at a key moment: lanes from the log's road map, every vehicle
as an oriented box (the vehicles the moment is about highlighted and labelled), and their claimed
sets (union over time per actor, translucent) recomputed with `sffaudit.sff`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.patches import Polygon as MplPolygon

from sffaudit.log import ActorStates, RoadMap, RunMeta
from sffaudit.report.images import new_figure, png_data_uri

EGO_COLOR = "#1f77b4"
BINDING_COLOR = "#d62728"
OTHER_COLOR = "#7f7f7f"
ROAD_COLOR = "#dcdcdc"


@dataclass(frozen=True)
class RoadArt:
    """Precomputed drawing of a road map: one quad per centre-line segment (Sg, 4, 2) [m] and
    the centre-line segments (Sg, 2, 2) [m]."""

    quads: np.ndarray
    centre: np.ndarray

    @classmethod
    def from_road_map(cls, road_map: RoadMap) -> RoadArt:
        p = np.asarray(road_map.points, dtype=np.float64)
        starts = np.asarray(road_map.lane_start, dtype=np.int64)
        counts = np.diff(starts)
        lane_of_vertex = np.repeat(np.arange(counts.size), counts)
        last = np.zeros(p.shape[0], dtype=bool)
        last[starts[1:] - 1] = True
        i = np.flatnonzero(~last[:-1]) if p.shape[0] > 1 else np.zeros(0, dtype=np.int64)
        a, b = p[i], p[i + 1]
        d = b - a
        n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(
            np.linalg.norm(d, axis=1, keepdims=True), 1e-9
        )
        # Lengthen each quad a little so consecutive segments of a bent lane overlap.
        ext = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9) * 0.3
        hw = (np.asarray(road_map.width_m)[lane_of_vertex[i]] / 2.0)[:, None]
        quads = np.stack(
            [a - ext + n * hw, b + ext + n * hw, b + ext - n * hw, a - ext - n * hw], 1
        )
        return cls(quads=quads, centre=np.stack([a, b], axis=1))


def claimed_outlines(
    states: ActorStates,
    rows: list[int],
    road_map: RoadMap | object,
    meta: RunMeta,
    procedure: str,
    t0_s: float,
) -> dict[int, list[np.ndarray]]:
    """Exterior rings (each (V, 2) [m]) of the union over time of the claimed set of each
    actor row in `rows`, recomputed with `sffaudit.sff` from the states alone, with the audit's
    vehicle specs and procedure. road_map: a RoadMap or an `sffaudit.sff.LaneTable` built from
    it."""
    from sffaudit.audit.sff_replay import spec_tables
    from sffaudit.sff import SffConfig, claimed_sets

    if not rows:
        return {}

    sub = states.take(np.asarray(rows, dtype=np.int64))
    brake_by, wheel_by = spec_tables(meta.specs, sub.kind)
    kinds = sub.kind.astype(int).tolist()
    claims = claimed_sets(
        sub,
        road_map,
        SffConfig(procedure=procedure),  # type: ignore[arg-type]
        brake_mps2=np.array([brake_by[k] for k in kinds], dtype=np.float64),
        wheelbase_m=np.array([wheel_by[k] for k in kinds], dtype=np.float64),
        t0_s=t0_s,
    )
    out: dict[int, list[np.ndarray]] = {}
    for j, row in enumerate(rows):
        geom = claims.swept(j)
        polys = getattr(geom, "geoms", [geom])
        out[row] = [np.asarray(g.exterior.coords) for g in polys if not g.is_empty]
    return out


class SceneRenderer:
    """Draws top-down pictures on one reused figure: the road is drawn once, and each picture
    adds the vehicles and claimed sets of one moment, saves, and removes them again."""

    def __init__(self, road: RoadArt, half_window_m: float = 35.0, size_in: float = 4.6) -> None:
        self.half_window_m = half_window_m
        self.fig = new_figure(size_in, size_in)
        self.fig.subplots_adjust(left=0.13, right=0.97, top=0.93, bottom=0.1)
        ax = self.fig.add_subplot(1, 1, 1)
        ax.add_collection(
            PolyCollection(road.quads, facecolors=ROAD_COLOR, edgecolors="none", zorder=0)
        )
        ax.add_collection(
            LineCollection(
                road.centre, colors="white", linewidths=0.6, linestyles=(0, (4, 4)), zorder=1
            )
        )
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        self.ax = ax
        self.road = road

    def render(
        self,
        states: ActorStates,
        highlight: Mapping[int, str],
        title: str,
        claims: Mapping[int, list[np.ndarray]] | None,
        centre_xy: tuple[float, float] | None = None,
        labels: Mapping[int, str] | None = None,
        half_window_m: float | None = None,
    ) -> str:
        """One picture; a PNG data URI. highlight: row of `states` -> colour (the other
        vehicles grey); claims: row -> exterior rings (V, 2) [m], shaded in the row's colour;
        centre_xy [m]: the picture's centre (default: the first highlighted vehicle, else the
        mean position); labels: row -> text written beside that vehicle; half_window_m [m]:
        half the picture's width (default: the renderer's)."""
        ax = self.ax
        added = []
        for row, rings in (claims or {}).items():
            color = highlight.get(row, BINDING_COLOR)
            for ring in rings:
                added.append(
                    ax.add_patch(
                        MplPolygon(
                            ring,
                            closed=True,
                            facecolor=color,
                            edgecolor=color,
                            alpha=0.22,
                            lw=0.8,
                            zorder=2,
                        )
                    )
                )
        corners = states.corners
        colors = np.full(states.n, OTHER_COLOR, dtype=object)
        rows = [r for r in highlight if 0 <= r < states.n]
        for row in rows:
            colors[row] = highlight[row]
        added.append(
            ax.add_collection(
                PolyCollection(
                    corners, facecolors=list(colors), edgecolors="black", linewidths=0.5, zorder=3
                )
            )
        )
        front = (corners[:, 0] + corners[:, 3]) / 2.0
        added.append(
            ax.add_collection(
                LineCollection(
                    np.stack([states.xy, front], axis=1), colors="white", linewidths=0.8, zorder=4
                )
            )
        )
        for row, text in (labels or {}).items():
            if 0 <= row < states.n:
                added.append(
                    ax.annotate(
                        text,
                        (float(states.x[row]), float(states.y[row])),
                        xytext=(6, 6),
                        textcoords="offset points",
                        fontsize=8,
                        fontweight="bold",
                        color=highlight.get(row, "black"),
                        bbox={
                            "boxstyle": "round,pad=0.15",
                            "fc": "white",
                            "ec": "none",
                            "alpha": 0.8,
                        },
                        zorder=5,
                    )
                )
        if centre_xy is not None:
            cx, cy = float(centre_xy[0]), float(centre_xy[1])
        elif rows:
            cx, cy = float(states.x[rows[0]]), float(states.y[rows[0]])
        elif states.n:
            cx, cy = float(np.mean(states.x)), float(np.mean(states.y))
        else:
            cx, cy = (float(np.mean(self.road.centre[..., k])) for k in (0, 1))
        w = self.half_window_m if half_window_m is None else half_window_m
        ax.set_xlim(cx - w, cx + w)
        ax.set_ylim(cy - w, cy + w)
        ax.set_title(title, fontsize=9)
        try:
            return png_data_uri(self.fig, dpi=100)
        finally:
            for artist in added:
                artist.remove()
