"""Logged and counterfactual paths side by side: the picture of an avoidability result (one per
collision in report.html) and of a `sffaudit whatif` comparison.

Each panel draws the road (`scene.RoadArt`), the replaced vehicle's path (blue) and the other
vehicle's path (red) over the same rows, and both boxes at the row where the worlds differ
most (the logged contact); the left panel is the log, the right one the counterfactual.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.patches import Polygon as MplPolygon

from sffaudit.log.roadmap import RoadMap
from sffaudit.report.images import new_figure, png_data_uri
from sffaudit.report.scene import BINDING_COLOR, EGO_COLOR, ROAD_COLOR, RoadArt


@dataclass(frozen=True)
class PathSet:
    """One world's paths: per vehicle (x, y, yaw) arrays (H,) [m, rad], length, width [m]; the
    first vehicle is the replaced one. `box_row`: the row whose boxes are drawn; `title`."""

    paths: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]
    sizes: Sequence[tuple[float, float]]
    box_row: int
    title: str


def _box(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    lx = np.array([0.5, -0.5, -0.5, 0.5]) * length
    ly = np.array([0.5, 0.5, -0.5, -0.5]) * width
    return np.stack([x + c * lx - s * ly, y + s * lx + c * ly], axis=1)


def side_by_side_png(road_map: RoadMap, worlds: Sequence[PathSet], caption: str = "",
                     half_window_m: float = 30.0,
                     curves: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
                     curves_label: str = "") -> str:
    """PNG data URI of the worlds side by side, all panels centred on the first world's first
    vehicle at its box row; `curves` (label, t [s], values) add a last panel over time with
    the y label `curves_label`."""
    n = len(worlds) + (1 if curves else 0)
    fig = new_figure(4.2 * n, 4.4)
    fig.subplots_adjust(left=0.04, right=0.98, bottom=0.08, top=0.86, wspace=0.08)
    art = RoadArt.from_road_map(road_map)
    first = worlds[0]
    px, py, _ = first.paths[0]
    k = int(np.clip(first.box_row, 0, px.shape[0] - 1))
    cx, cy = float(px[k]), float(py[k])
    for i, world in enumerate(worlds):
        ax = fig.add_subplot(1, n, i + 1)
        ax.add_collection(PolyCollection(art.quads, facecolors=ROAD_COLOR, edgecolors="none"))
        for j, ((x, y, yaw), (length, width)) in enumerate(
            zip(world.paths, world.sizes, strict=True)
        ):
            color = EGO_COLOR if j == 0 else BINDING_COLOR
            ok = np.isfinite(x) & np.isfinite(y)
            ax.plot(x[ok], y[ok], color=color, lw=1.4, ls="-" if j == 0 else "--")
            r = int(np.clip(world.box_row, 0, x.shape[0] - 1))
            if ok[r]:
                ax.add_patch(MplPolygon(_box(x[r], y[r], yaw[r], length, width), closed=True,
                                        facecolor=color, alpha=0.45, edgecolor=color))
        ax.set_xlim(cx - half_window_m, cx + half_window_m)
        ax.set_ylim(cy - half_window_m, cy + half_window_m)
        ax.set_aspect("equal")
        ax.set_title(world.title, fontsize=9)
        ax.tick_params(labelsize=7)
    if curves:
        ax = fig.add_subplot(1, n, n)
        for label, t, v in curves:
            ax.plot(t, v, lw=1.3, label=label)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_ylabel(curves_label, fontsize=8)
        ax.legend(fontsize=7)
        ax.tick_params(labelsize=7)
        fig.subplots_adjust(wspace=0.25)
    if caption:
        fig.suptitle(caption, fontsize=9)
    return png_data_uri(fig, dpi=90)
