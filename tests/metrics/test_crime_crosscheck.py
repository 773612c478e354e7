"""Our criticality measures against CommonRoad-CriMe 0.4.5 on scenes from the sample recording.

Like with like (definitions as CriMe has them, `sffaudit.metrics.crime_bridge` for the scene
conversion):
- TTC (CV and CA) vs CriMe `TTCStar`: CriMe steps both vehicles' given trajectories (here our
  motion model, sampled every DT_S) and returns the first sampled time at which the boxes
  collide, so its value lies in [ours, ours + DT_S]; both inf when there is no contact.
- THW vs CriMe `THW`: the first sampled time at which the ego's front passes the other's
  present rear along the lane, ego at constant velocity: in [ours, ours + DT_S].
- TTC (lane) vs CriMe `TTC` (Jansson 2005, (5.26): 1-D constant acceleration along the lane,
  rounded to 0.01 s). CriMe takes the other's acceleration as a magnitude (its sign is lost),
  treats |relative acceleration| <= 0.1 as constant velocity and lets a braking vehicle
  reverse; compared where those agree with our model: the other not braking, both still moving
  at the time of contact; ours is ttc_cv where CriMe switches to constant velocity, else ttc_ca.
- DRAC vs CriMe `ALongReq` (mode 1: a_obj - v_rel^2 / (2 gap), capped at 0, rounded to 0.01)
  with the other's acceleration read as 0 (our DRAC keeps the other's velocity): -CriMe = ours
  on closing pairs (CriMe's formula also returns a deceleration for opening pairs, where ours
  is 0: left out).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

pytest.importorskip("commonroad_crime")

from sffaudit.log import read  # noqa: E402
from sffaudit.metrics.crime_bridge import crime_values, motion_samples  # noqa: E402
from sffaudit.metrics.crime_scenes import contact_scenes, following_scenes  # noqa: E402
from sffaudit.metrics.criticality import (  # noqa: E402
    required_deceleration,
    time_headway,
    ttc_ca,
    ttc_cv,
)
from sffaudit.metrics.pet import box_polygons  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample.mcap"
DT_S = 0.02  # step of the CommonRoad scenes
EPS = 1e-6
GAP_M = 0.02  # (w_a + w_b) / 2 sin(0.01 rad) + l (1 - cos(0.01 rad)) < 2 cm for our cars


@pytest.fixture(scope="module")
def evaluated():
    log = read(SAMPLE)
    picked = {
        "cv": contact_scenes(log, "cv", n_contact=45, n_clear=8, dt_s=DT_S),
        "ca": contact_scenes(log, "ca", n_contact=45, n_clear=8, dt_s=DT_S),
        "follow": following_scenes(log, n=30, dt_s=DT_S),
    }
    flat = [(k, p, s) for k, ps in picked.items() for p in ps for s in p.scenes]
    values = crime_values([s for _, _, s in flat])
    return picked, {s.name: v for (_, _, s), v in zip(flat, values, strict=True)}


def _rows(picks) -> tuple[np.ndarray, np.ndarray]:
    return np.array([p.a_box for p in picks]), np.array([p.b_box for p in picks])


def _yaw_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a[:, 2] - b[:, 2] + np.pi) % (2 * np.pi) - np.pi)


def test_enough_scenes(evaluated) -> None:
    picked, values = evaluated
    n = sum(len(p.scenes) for ps in picked.values() for p in ps)
    assert n >= 100 and len(values) == n
    assert not any(k.startswith("error") for v in values.values() for k in v)
    a, b = _rows(picked["cv"])
    crossing = (_yaw_gap(a, b) > 0.5) & (_yaw_gap(a, b) < np.pi - 0.5)
    assert crossing.sum() >= 15  # crossing and oblique paths, not only following


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_box_ttc_matches_ttc_star(evaluated, model: str) -> None:
    picked, values = evaluated
    a, b = _rows(picked[model])
    ours = (ttc_cv if model == "cv" else ttc_ca)(a, b, 10.0)
    theirs = np.array([values[p.scenes[0].name]["TTCStar"] for p in picked[model]])
    finite = np.isfinite(ours)
    assert finite.sum() >= 40
    assert not np.any(~finite & np.isfinite(theirs))  # CriMe finds no contact we miss
    # CriMe samples every DT_S: a contact shorter than a step (a graze) can fall between its
    # samples; an independent shapely check on its grid confirms each such miss
    missed = np.flatnonzero(finite & ~np.isfinite(theirs))
    grid = np.arange(0.0, 10.0 + DT_S / 2, DT_S)
    for i in missed:
        assert _sampled_overlap(a[i], b[i], grid, model) is None, i
    assert missed.size <= 3
    hit = finite & np.isfinite(theirs)
    lag = theirs[hit] - ours[hit]
    assert np.all((lag >= -EPS) & (lag <= DT_S + EPS)), lag


def test_time_headway_matches_thw(evaluated) -> None:
    picked, values = evaluated
    a, b = _rows(picked["follow"])
    ours = time_headway(a, b, 10.0)
    theirs = np.array([values[p.scenes[0].name]["THW"] for p in picked["follow"]])
    finite = np.isfinite(ours)
    assert finite.sum() >= 20
    assert np.array_equal(finite, np.isfinite(theirs))
    lag = theirs[finite] - ours[finite]
    assert np.all((lag >= -EPS) & (lag <= DT_S + EPS)), lag


def test_lane_ttc_matches_crime_ttc_where_models_agree(evaluated) -> None:
    picked, values = evaluated
    a, b = _rows(picked["follow"])
    theirs = np.array([values[p.scenes[1].name]["TTC"] for p in picked["follow"]])
    cv_like = np.abs(b[:, 4] - a[:, 4]) <= 0.1
    ours = np.where(cv_like, ttc_cv(a, b, 1e9), ttc_ca(a, b, 1e9))
    moving = np.minimum(_stop_time(a), _stop_time(b)) > np.where(np.isfinite(theirs), theirs, 0)
    comparable = (b[:, 4] >= 0) & moving
    assert comparable.sum() >= 10
    assert np.array_equal(np.isfinite(ours[comparable]), np.isfinite(theirs[comparable]))
    both = comparable & np.isfinite(ours)
    assert both.sum() >= 3
    # CriMe rounds to 0.01 s; its 1-D gap differs from the box gap of headings up to 0.01 rad
    # off the lane by at most GAP_M, i.e. GAP_M / closing speed at contact in time
    t = ours[both]
    closing = np.abs(
        (b[both, 3] - a[both, 3]) + np.where(cv_like[both], 0, b[both, 4] - a[both, 4]) * t
    )
    tol = 0.005 + GAP_M / np.maximum(closing, 0.1) + EPS
    assert np.all(np.abs(theirs[both] - t) <= tol), (theirs[both], t, tol)


def test_required_deceleration_matches_a_long_req(evaluated) -> None:
    picked, values = evaluated
    a, b = _rows(picked["follow"])
    theirs = np.array([values[p.scenes[0].name]["ALongReq"] for p in picked["follow"]])
    ours = required_deceleration(a, b)
    closing = a[:, 3] > b[:, 3]
    assert closing.sum() >= 10
    assert np.all(np.abs(-theirs[closing] - ours[closing]) <= 0.005 + 2e-4)


def _sampled_overlap(a: np.ndarray, b: np.ndarray, t: np.ndarray, model: str) -> float | None:
    """First time in t at which the two boxes (moved by `motion_samples`) overlap, by shapely."""
    polys = []
    for row in (a, b):
        m = motion_samples(row, t, model)
        polys.append(box_polygons(m[:, 0], m[:, 1], m[:, 2], np.full(t.size, row[5]),
                                  np.full(t.size, row[6])))  # fmt: skip
    hit = shapely.intersects(*polys)
    return float(t[np.argmax(hit)]) if hit.any() else None


def _stop_time(r: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r[:, 4] < 0, r[:, 3] / -r[:, 4], np.inf)
