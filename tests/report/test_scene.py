"""Top-down scene pictures: road drawing geometry and the claimed-set integration."""

from __future__ import annotations

import numpy as np

from sffaudit.report.scene import RoadArt, SceneRenderer, claimed_outlines
from sffaudit.report.synthetic import grid_road_map


def test_road_quads_cover_each_segment_with_the_lane_width():
    rm = grid_road_map()
    art = RoadArt.from_road_map(rm)
    n_segments = int(np.sum(np.diff(rm.lane_start) - 1))
    assert art.quads.shape == (n_segments, 4, 2)
    q = art.quads[0]
    assert np.linalg.norm(q[0] - q[3]) == np.float64(3.5)  # across the lane: its width
    mid = art.quads.mean(axis=1)
    np.testing.assert_allclose(mid, art.centre.mean(axis=1), atol=1e-9)


def test_renderer_draws_and_cleans_up(result):
    snap = result.log.states.at(100)
    r = SceneRenderer(RoadArt.from_road_map(result.log.road_map))
    before = len(r.ax.collections)
    a = r.render(snap, {0: "#1f77b4", 1: "#d62728"}, "t", None)
    assert len(r.ax.collections) == before
    x0, y0 = float(snap.x[0]), float(snap.y[0])
    ring = np.array([[0, 0], [15, 0], [15, 5], [0, 5], [0, 0]], dtype=float) + [x0, y0]
    b = r.render(snap, {0: "#1f77b4", 1: "#d62728"}, "t", {0: [ring]}, labels={0: "ego"})
    assert a.startswith("data:image/png;base64,") and a != b
    assert len(r.ax.patches) == 0 and len(r.ax.texts) == 0


def test_renderer_centres_on_the_given_point(result):
    snap = result.log.states.at(100)
    r = SceneRenderer(RoadArt.from_road_map(result.log.road_map), half_window_m=20.0)
    r.render(snap, {0: "#1f77b4"}, "t", None, centre_xy=(12.0, -7.0))
    assert r.ax.get_xlim() == (-8.0, 32.0) and r.ax.get_ylim() == (-27.0, 13.0)
    r.render(snap, {3: "#1f77b4"}, "t", None)  # default: the first highlighted vehicle
    assert np.mean(r.ax.get_xlim()) == float(snap.x[3])


def test_claimed_outlines_follow_the_sff_package(result):
    snap = result.log.states.at(100)
    out = claimed_outlines(
        snap,
        [0, 1],
        result.log.road_map,
        result.log.meta,
        "brake-along-lane",
        float(result.log.states.t_s[100]),
    )
    assert set(out) == {0, 1}
    assert all(ring.shape[1] == 2 and len(ring) >= 4 for rings in out.values() for ring in rings)
