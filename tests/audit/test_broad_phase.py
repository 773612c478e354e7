"""The audit's broad phase keeps every pair of boxes that truly overlap (shapely), keeps only
pairs whose circumcircles overlap, and lists them in (row, i, j) order."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.audit.geometry import broad_phase_pairs


def _box(x: float, y: float, yaw: float, length: float, width: float) -> shapely.Polygon:
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [0.5 * length, 0.5 * width]
    return shapely.Polygon(local @ np.array([[c, s], [-s, c]]) + [x, y])


def _check(t: int, n: int, spread: float, seed: int) -> int:
    """Run the broad phase on random boxes and check it; returns the number of true overlaps."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, spread, (t, n)), rng.uniform(0, spread, (t, n))
    yaw = rng.uniform(-np.pi, np.pi, (t, n))
    length, width = rng.uniform(3.0, 9.0, (t, n)), rng.uniform(1.5, 2.6, (t, n))
    valid = rng.random((t, n)) < 0.8
    rows, ii, jj = broad_phase_pairs(x, y, length, width, valid)
    got = set(zip(rows.tolist(), ii.tolist(), jj.tolist(), strict=True))
    assert len(got) == rows.size  # no duplicates
    order = np.lexsort((jj, ii, rows))
    assert np.array_equal(order, np.arange(rows.size))  # (row, i, j) order
    overlaps = 0
    for r in range(t):
        boxes = [_box(x[r, k], y[r, k], yaw[r, k], length[r, k], width[r, k]) for k in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                listed = (r, i, j) in got
                if not (valid[r, i] and valid[r, j]):
                    assert not listed
                    continue
                if shapely.intersection(boxes[i], boxes[j]).area > 1e-9:
                    overlaps += 1
                    assert listed, (r, i, j)
                if listed:  # only pairs whose circumcircles overlap
                    reach = 0.5 * (np.hypot(length[r, i], width[r, i])
                                   + np.hypot(length[r, j], width[r, j]))
                    assert np.hypot(x[r, i] - x[r, j], y[r, i] - y[r, j]) < reach
    return overlaps


@settings(max_examples=60, deadline=None)
@given(
    t=st.integers(1, 12),
    n=st.integers(0, 14),
    spread=st.floats(1.0, 60.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_broad_phase_keeps_every_overlap_and_only_near_pairs(
    t: int, n: int, spread: float, seed: int
) -> None:
    _check(t, n, spread, seed)


def test_a_dense_cluster_has_many_overlaps_and_all_are_kept() -> None:
    assert _check(6, 14, 4.0, seed=3) > 50
