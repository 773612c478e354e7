"""The block-pruned polyline projection equals the plain scan over every segment, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sffaudit.rss.frames import Polyline, project


@njit
def _project_scan(pl_ax, pl_ay, pl_dx, pl_dy, pl_len, pl_s0, pl_h, x, y):
    """`frames.project` by a plain scan over every segment in order: the nearest segment (the
    first one on ties), its straight extension at both ends of the line."""
    n, m = x.shape[0], pl_ax.shape[0]
    s, d, h = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        best, bj, bf = np.inf, 0, 0.0
        for j in range(m):
            rx, ry = x[i] - pl_ax[j], y[i] - pl_ay[j]
            f = (rx * pl_dx[j] + ry * pl_dy[j]) / (pl_len[j] * pl_len[j])
            if f < 0.0 and j > 0:
                f = 0.0
            if f > 1.0 and j < m - 1:
                f = 1.0
            ex, ey = rx - f * pl_dx[j], ry - f * pl_dy[j]
            d2 = ex * ex + ey * ey
            if d2 < best:
                best, bj, bf = d2, j, f
        rx, ry = x[i] - pl_ax[bj], y[i] - pl_ay[bj]
        s[i] = pl_s0[bj] + bf * pl_len[bj]
        d[i] = (pl_dx[bj] * ry - pl_dy[bj] * rx) / pl_len[bj]
        h[i] = pl_h[bj]
    return s, d, h


def _scan(line: Polyline, x: np.ndarray, y: np.ndarray):
    return _project_scan(
        line.ax, line.ay, line.dx, line.dy, line.length, line.s0, line.heading, x, y
    )


@settings(max_examples=150, deadline=None)
@given(
    k=st.integers(2, 90),
    wiggle=st.floats(0.0, 3.0),
    spread=st.floats(1.0, 300.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_pruned_projection_equals_scan(k: int, wiggle: float, spread: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, wiggle * 0.1, k - 1))  # curves, loops when wiggly
    step = rng.uniform(0.3, 4.0, k - 1)
    pts = np.zeros((k, 2))
    pts[1:, 0] = np.cumsum(step * np.cos(heading))
    pts[1:, 1] = np.cumsum(step * np.sin(heading))
    line = Polyline.of(pts, np.zeros(k - 1, bool))
    x = rng.uniform(-spread, spread, 200) + pts[:, 0].mean()
    y = rng.uniform(-spread, spread, 200) + pts[:, 1].mean()
    # points on vertices and on the line itself: exact ties between neighbouring segments
    x = np.concatenate([x, pts[:, 0]])
    y = np.concatenate([y, pts[:, 1]])
    for got, want in zip(project(line, x, y), _scan(line, x, y), strict=True):
        np.testing.assert_array_equal(got, want)


def test_pruned_projection_on_town_frames() -> None:
    from sffaudit.record import scenario_config
    from sffaudit.rss.frames import WorldCache
    from simulator.world import World

    world = World(scenario_config("no"))
    cache = WorldCache(world.road_map)
    rng = np.random.default_rng(0)
    x = rng.uniform(-50, 400, 3000)
    y = rng.uniform(-50, 400, 3000)
    for lane in range(0, world.road_map.n_lanes, 7):
        line = cache.frames[cache.frame_id(lane, ())].line
        for got, want in zip(project(line, x, y), _scan(line, x, y), strict=True):
            np.testing.assert_array_equal(got, want)
