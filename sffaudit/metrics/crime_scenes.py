"""Scenes picked from our logs for the CommonRoad-CriMe cross-check (`crime_bridge`).

Each picker returns `Picked` records: the pair-step (row, column a = CriMe's ego, column b),
the two `criticality.BOX_COLUMNS` rows as logged, and the `CrimeScene` built from them. The
pickers choose by geometry only (which pairs are near, aligned, in one lane, at conflicting
connectors), never by comparing with CriMe, and spread the choice over the log.

- `contact_scenes`: any pairs of actors at sampled steps whose centres are within reach, the
  pairs with a finite first contact under our motion model first, then near pairs without one;
  both vehicles extrapolated by that model (`crime_bridge.extrapolated_scene`) for `TTCStar`.
- `following_scenes`: a follows b on the same straight road lane (headings within
  max_yaw_err_rad of the lane, b ahead, lateral offsets within lane_offset_m), for CriMe's
  lane-based `THW`, `TTC` and `ALongReq`; the scene frame turns the lane to FRAME_TILT_RAD
  from +x (`crime_bridge`).

Junction passages for CriMe's `PET` are picked by `crime_pet.pet_scenes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.log.reader import RunLog
from sffaudit.metrics.crime_bridge import (
    FRAME_TILT_RAD,
    CrimeScene,
    extrapolated_scene,
    lane_scene,
    motion_samples,
)
from sffaudit.metrics.criticality import box_rows, ttc_ca, ttc_cv


@dataclass(frozen=True)
class Picked:
    """One picked pair-step: log row, columns a (CriMe's ego) and b, their box rows (7,) and
    the scenes built from them; for PET scenes (`crime_pet`) rows_span is the window (first,
    last) of log rows that CriMe reads, and on_lanes whether each actor's centre lies in the
    strip of its logged lane at every row of it where that lane is one of the scene's."""

    row: int
    a: int
    b: int
    a_box: np.ndarray
    b_box: np.ndarray
    scenes: tuple[CrimeScene, ...]
    rows_span: tuple[int, int] = (0, 0)
    on_lanes: bool = True


def _all_pairs(log: RunLog, stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = log.states
    rows = np.arange(0, s.n_steps, stride)
    T, N = rows.size, s.n_actors
    r = np.repeat(rows, N * N)
    ia = np.tile(np.repeat(np.arange(N), N), T)
    ib = np.tile(np.tile(np.arange(N), N), T)
    ok = (ia != ib) & s.valid[r, ia] & s.valid[r, ib]
    return r[ok], ia[ok], ib[ok]


def spread(idx: np.ndarray, n: int) -> np.ndarray:
    """At most n of idx, evenly spaced over it (deterministic)."""
    if idx.size <= n:
        return idx
    return idx[np.linspace(0, idx.size - 1, n).round().astype(int)]


def contact_scenes(
    log: RunLog,
    model: str,
    n_contact: int,
    n_clear: int,
    horizon_s: float = 10.0,
    dt_s: float = 0.02,
    stride: int = 10,
) -> list[Picked]:
    """Pairs for `TTCStar` under `model` ("cv" | "ca"): n_contact with a finite first contact
    within horizon_s (spread over the log), n_clear within 30 m of each other without one."""
    r, ia, ib = _all_pairs(log, stride)
    A, B = box_rows(log.states, r, ia), box_rows(log.states, r, ib)
    ttc = (ttc_cv if model == "cv" else ttc_ca)(A, B, horizon_s)
    near = np.hypot(A[:, 0] - B[:, 0], A[:, 1] - B[:, 1]) < 30.0
    contact = spread(np.flatnonzero(np.isfinite(ttc) & (ttc > 0) & (A[:, 3] > 0.5)), n_contact)
    clear = spread(np.flatnonzero(~np.isfinite(ttc) & near), n_clear)
    out = []
    for i in np.concatenate([contact, clear]):
        scene = extrapolated_scene(f"{model}:{r[i]}:{ia[i]}:{ib[i]}", A[i], B[i], model,
                                   horizon_s, dt_s, ("TTCStar",))  # fmt: skip
        out.append(Picked(int(r[i]), int(ia[i]), int(ib[i]), A[i], B[i], (scene,)))
    return out


def following_scenes(
    log: RunLog,
    n: int,
    horizon_s: float = 10.0,
    dt_s: float = 0.02,
    stride: int = 5,
    max_yaw_err_rad: float = 0.01,
    lane_offset_m: float = 0.3,
    max_gap_m: float = 60.0,
) -> list[Picked]:
    """a behind b on one straight road lane (module docstring). Two scenes each: for `THW` and
    `ALongReq` both extrapolated at constant velocity, b's acceleration read as 0 (our time
    headway holds a's speed, our required deceleration b's velocity); for `TTC` both at
    constant acceleration, b's own acceleration (CriMe derives a's from a's trajectory)."""
    s, rm = log.states, log.road_map
    r, ia, ib = _all_pairs(log, stride)
    lane_a, lane_b = s.lane[r, ia].astype(int), s.lane[r, ib].astype(int)
    ok = (lane_a == lane_b) & (lane_a >= 0)
    r, ia, ib, lane = r[ok], ia[ok], ib[ok], lane_a[ok]
    ok = rm.junction[lane] < 0
    r, ia, ib, lane = r[ok], ia[ok], ib[ok], lane[ok]
    A, B = box_rows(s, r, ia), box_rows(s, r, ib)
    near = np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1]) < max_gap_m + 0.5 * (A[:, 5] + B[:, 5])
    r, ia, ib, lane, A, B = r[near], ia[near], ib[near], lane[near], A[near], B[near]
    straight_lanes = {int(x) for x in np.unique(lane) if _is_straight(rm.lane_points(int(x)))}
    keep = np.isin(lane, list(straight_lanes))
    r, ia, ib, lane, A, B = r[keep], ia[keep], ib[keep], lane[keep], A[keep], B[keep]
    pl, ps, pd, ph = rm.project(A[:, :2], lanes=lane)
    ql, qs, qd, qh = rm.project(B[:, :2], lanes=lane)
    straight = np.ones(lane.size, dtype=bool)

    def wrap(x: np.ndarray) -> np.ndarray:
        return np.abs((x + np.pi) % (2 * np.pi) - np.pi)

    gap = qs - ps - 0.5 * (A[:, 5] + B[:, 5])
    ok = (
        straight
        & (wrap(A[:, 2] - ph) < max_yaw_err_rad)
        & (wrap(B[:, 2] - qh) < max_yaw_err_rad)
        & (np.abs(pd) < lane_offset_m)
        & (np.abs(qd) < lane_offset_m)
        & (gap > 0.5)
        & (gap < max_gap_m)
        & (A[:, 3] > 1.0)
    )
    t = np.arange(int(round(horizon_s / dt_s)) + 1) * dt_s
    out = []
    for i in spread(np.flatnonzero(ok), n):
        name, sizes = f"follow:{r[i]}:{ia[i]}:{ib[i]}", ((A[i, 5], A[i, 6]), (B[i, 5], B[i, 6]))
        scenes = []
        for model, measures, b_acc in (("cv", ("THW", "ALongReq"), 0.0), ("ca", ("TTC",), None)):
            ego, other = motion_samples(A[i], t, model), motion_samples(B[i], t, model)
            scenes.append(lane_scene(f"{name}:{model}", rm, [int(lane[i])], ego, other, *sizes,
                                     dt_s, measures, other_accel=b_acc,
                                     frame_yaw=float(ph[i]) - FRAME_TILT_RAD))  # fmt: skip
        out.append(Picked(int(r[i]), int(ia[i]), int(ib[i]), A[i], B[i], tuple(scenes)))
    return out


def _is_straight(points: np.ndarray, tol_m: float = 0.05) -> bool:
    d = points[-1] - points[0]
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-9)
    return bool(np.abs((points - points[0]) @ n).max() < tol_m)
