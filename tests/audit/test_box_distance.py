"""Box-to-box distance and overlap against shapely's polygon distance (an independent oracle)."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon

from sffaudit.audit.box_distance import any_overlap, box_corners, box_distance_m, min_box_distance_m


def _random_boxes(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    return (rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), rng.uniform(-np.pi, np.pi, n),
            rng.uniform(1.0, 6.0, n), rng.uniform(0.5, 2.5, n))


def test_distance_matches_shapely_on_random_pairs() -> None:
    rng = np.random.default_rng(3)
    a, b = _random_boxes(rng, 400), _random_boxes(rng, 400)
    got = box_distance_m(*a, *b)
    ca, cb = box_corners(*a), box_corners(*b)
    want = np.array([Polygon(p).distance(Polygon(q)) for p, q in zip(ca, cb, strict=True)])
    assert np.allclose(got, want, atol=1e-9)
    assert (want == 0).any() and (want > 0).any()  # both cases exercised


def test_pruned_row_minimum_and_overlap_agree_with_the_full_computation() -> None:
    rng = np.random.default_rng(4)
    r, j = 30, 40
    a = tuple(v.reshape(r, 1) for v in _random_boxes(rng, r))
    b = tuple(v.reshape(1, j) for v in _random_boxes(rng, j))
    live = rng.uniform(size=(r, j)) < 0.8
    full = np.where(live, box_distance_m(*a, *b), np.inf)
    assert np.allclose(min_box_distance_m(a, b, live), full.min(axis=1))
    assert np.array_equal(any_overlap(a, b, live), (full == 0).any(axis=1))
