"""Box-to-box criticality measures against closed forms and an independent sampled oracle."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sffaudit.metrics.criticality import (
    required_deceleration,
    time_headway,
    ttc_ca,
    ttc_cv,
)
from sffaudit.metrics.pet import box_polygons


def box(x, y, yaw, v, a=0.0, length=4.0, width=2.0) -> np.ndarray:
    return np.array([[x, y, yaw, v, a, length, width]], dtype=float)


def test_following_cv_is_gap_over_closing_speed() -> None:
    # bumper gap 20 - 4 = 16 m, closing 10 - 5 = 5 m/s
    assert ttc_cv(box(0, 0, 0, 10), box(20, 0, 0, 5))[0] == pytest.approx(3.2, abs=1e-9)
    assert ttc_cv(box(0, 0, 0, 5), box(20, 0, 0, 10))[0] == np.inf  # opening
    assert ttc_cv(box(0, 0, 0, 10), box(20, 0, 0, 5), horizon_s=3.0)[0] == np.inf


def test_head_on() -> None:
    # gap 30 - 4 = 26 m closed at 10 + 5 m/s
    t = ttc_cv(box(0, 0, 0, 10), box(30, 0, np.pi, 5))[0]
    assert t == pytest.approx(26 / 15, abs=1e-9)


def test_perpendicular_crossing_contact_times() -> None:
    a = box(-20, 0, 0, 10)  # heading +x, spans y in [-1, 1]
    # B heading +y; its front reaches y = -1 when A's front reaches x = -1: t = 1.7 (corners)
    assert ttc_cv(a, box(0, -20, np.pi / 2, 10))[0] == pytest.approx(1.7, abs=1e-9)
    # B later: its front reaches A's right side (y = -1) at t = 2.2, when A spans x in [0, 4]
    # and B spans x in [-1, 1]: a side impact no 1-D gap / closing-speed formula sees
    assert ttc_cv(a, box(0, -25, np.pi / 2, 10))[0] == pytest.approx(2.2, abs=1e-9)
    # B later still: A's rear (x = 5 at t = 2.7) has cleared B's lane
    assert ttc_cv(a, box(0, -30, np.pi / 2, 10))[0] == np.inf


def test_overlapping_boxes_have_zero_ttc() -> None:
    assert ttc_cv(box(0, 0, 0, 3), box(3, 0.5, 0.4, 0))[0] == 0.0
    assert ttc_ca(box(0, 0, 0, 3), box(3, 0.5, 0.4, 0))[0] == 0.0


def test_constant_acceleration_roots() -> None:
    # from rest at 2 m/s^2 to a standing box 16 m ahead: t^2 = 16
    assert ttc_ca(box(0, 0, 0, 0, 2.0), box(20, 0, 0, 0))[0] == pytest.approx(4.0, abs=1e-9)
    # braking 10 m/s at -5 m/s^2 stops after 10 m: short of a gap of 16 m, not of 8 m
    assert ttc_ca(box(0, 0, 0, 10, -5.0), box(20, 0, 0, 0))[0] == np.inf
    t = ttc_ca(box(0, 0, 0, 10, -5.0), box(12, 0, 0, 0))[0]
    assert t == pytest.approx((10 - np.sqrt(20)) / 5, abs=1e-9)  # 10 t - 2.5 t^2 = 8
    # a leader that brakes to standstill stays there: 20 + 5 - 10 t = 0 -> 2.5 s (an
    # unclamped constant-acceleration formula would let it reverse and meet at 2 s)
    t = ttc_ca(box(0, 0, 0, 10), box(24, 0, 0, 10, -10.0))[0]
    assert t == pytest.approx(2.5, abs=1e-9)


def test_time_headway_to_the_present_box() -> None:
    assert time_headway(box(0, 0, 0, 10), box(20, 0, 0, 5))[0] == pytest.approx(1.6, abs=1e-9)
    assert time_headway(box(0, 0, 0, 10), box(-20, 0, 0, 30))[0] == np.inf  # behind


def test_required_deceleration_closed_forms() -> None:
    # following: (v_a - v_b)^2 / (2 gap); behind a standing box v_a^2 / (2 gap)
    a = box(0, 0, 0, 10)
    assert required_deceleration(a, box(20, 0, 0, 5))[0] == pytest.approx(25 / 32, abs=2e-4)
    assert required_deceleration(a, box(20, 0, 0, 0))[0] == pytest.approx(100 / 32, abs=2e-4)
    assert required_deceleration(a, box(20, 0, 0, 12))[0] == 0.0  # not on a collision course
    assert required_deceleration(a, box(3, 0.5, 0.4, 0))[0] == np.inf  # overlapping now
    # crossing: B (heading +y at 10 m/s) sweeps A's lane while its centre is in y in [-3, 3],
    # t in [1.7, 2.3]; A must keep its front (x = -18 + s) at or before x = -1 until 2.3 s:
    # 10 * 2.3 - d 2.3^2 / 2 <= 17 -> d = 12 / 2.3^2
    d = required_deceleration(box(-20, 0, 0, 10), box(0, -20, np.pi / 2, 10))[0]
    assert d == pytest.approx(12 / 2.3**2, abs=2e-4)


def _sampled_first_overlap(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> float:
    """Independent oracle: shapely overlap of the two boxes at each sampled time."""

    def at(row: np.ndarray) -> np.ndarray:
        x, y, yaw, v, acc, length, width = row
        t_stop = np.inf if acc >= 0 else v / -acc
        tau = np.minimum(t, t_stop)
        s = v * tau + 0.5 * acc * tau**2
        return box_polygons(x + s * np.cos(yaw), y + s * np.sin(yaw), np.full_like(t, yaw),
                            np.full_like(t, length), np.full_like(t, width))  # fmt: skip

    hit = shapely.intersects(at(a), at(b))
    return float(t[np.argmax(hit)]) if hit.any() else np.inf


def test_random_oblique_pairs_match_a_sampled_oracle() -> None:
    rng = np.random.default_rng(7)
    K = 300
    a = np.column_stack([np.zeros(K), np.zeros(K), rng.uniform(-np.pi, np.pi, K),
                         rng.uniform(0, 15, K), rng.uniform(-4, 3, K),
                         rng.uniform(3.5, 12, K), rng.uniform(1.6, 2.6, K)])  # fmt: skip
    b = np.column_stack([rng.uniform(-20, 20, K), rng.uniform(-20, 20, K),
                         rng.uniform(-np.pi, np.pi, K), rng.uniform(0, 15, K),
                         rng.uniform(-4, 3, K), rng.uniform(3.5, 12, K),
                         rng.uniform(1.6, 2.6, K)])  # fmt: skip
    dt = 2e-3
    t = np.arange(0, 4.0 + dt / 2, dt)
    ours = ttc_ca(a, b, horizon_s=4.0)
    oracle = np.array([_sampled_first_overlap(a[i], b[i], t) for i in range(K)])
    finite = np.isfinite(oracle)
    assert finite.sum() > 40  # the draw holds enough contacts to mean something
    # a sampled first overlap lies at most one sample after the exact first contact
    assert np.all(np.isfinite(ours[finite]))
    assert np.all(oracle[finite] - ours[finite] >= -1e-9)
    assert np.all(oracle[finite] - ours[finite] <= dt + 1e-9)
    # where sampling finds no overlap, any exact contact is a graze shorter than a sample
    missed = ~finite & np.isfinite(ours)
    assert missed.sum() <= 2
