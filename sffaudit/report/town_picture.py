"""A picture of a whole run at one step: the town, every vehicle, and every vehicle's claimed set
(union over time of its braking procedure), recomputed from the log.

    python -m sffaudit.report.town_picture LOG.mcap STEP OUT.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.patches import Polygon as MplPolygon

from sffaudit.log import read
from sffaudit.report.images import new_figure
from sffaudit.report.scene import EGO_COLOR, OTHER_COLOR, ROAD_COLOR, RoadArt, claimed_outlines


def render_town_png(log_path: Path, step: int, out_path: Path, dpi: int = 110) -> Path:
    """Draw the run in `log_path` at `step` into `out_path` (PNG)."""
    log = read(log_path)
    row = int(np.clip(np.searchsorted(log.states.steps, step), 0, log.states.n_steps - 1))
    states = log.states.at(row)
    road = RoadArt.from_road_map(log.road_map)
    fig = new_figure(8.0, 8.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.add_collection(PolyCollection(road.quads, facecolors=ROAD_COLOR, edgecolors="none"))
    ax.add_collection(LineCollection(road.centre, colors="white", linewidths=0.4))
    claims = claimed_outlines(
        states,
        list(range(states.n)),
        log.road_map,
        log.meta,
        "brake-along-lane",
        float(log.states.t_s[row]),
    )
    ego = int(np.flatnonzero(states.is_ego)[0]) if states.is_ego.any() else -1
    for r, rings in (claims or {}).items():
        color = EGO_COLOR if r == ego else "#d62728"
        for ring in rings:
            ax.add_patch(
                MplPolygon(ring, closed=True, facecolor=color, edgecolor=color, alpha=0.25, lw=0.5)
            )
    colors = [EGO_COLOR if r == ego else OTHER_COLOR for r in range(states.n)]
    ax.add_collection(
        PolyCollection(states.corners, facecolors=colors, edgecolors="black", linewidths=0.4)
    )
    pts = log.road_map.points
    ax.set_xlim(pts[:, 0].min() - 5, pts[:, 0].max() + 5)
    ax.set_ylim(pts[:, 1].min() - 5, pts[:, 1].max() + 5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"{log.path.name}: step {int(log.states.steps[row])}, policy {log.meta.policy}; "
        "ego blue, claimed sets shaded"
    )
    fig.savefig(out_path, dpi=dpi)
    return out_path


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: python -m sffaudit.report.town_picture LOG.mcap STEP OUT.png")
    print(render_town_png(Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])))
