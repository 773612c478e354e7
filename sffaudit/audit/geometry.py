"""Oriented-box geometry over (T, N) state series: collision detection and time to collision.

Vectorised over steps and pairs: a bounding-circle broad phase over all pairs of all steps, then
the separating-axis test only on the candidates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sffaudit.log.types import StateSeries


def box_overlap_sat(
    xa: np.ndarray,
    ya: np.ndarray,
    yaw_a: np.ndarray,
    la: np.ndarray,
    wa: np.ndarray,
    xb: np.ndarray,
    yb: np.ndarray,
    yaw_b: np.ndarray,
    lb: np.ndarray,
    wb: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Separating-axis test for oriented boxes, all arrays (M,) [m, rad].

    Returns (overlap (M,) bool, penetration_m (M,)): the smallest overlap along the four axes
    (> 0 when the boxes intersect; touching counts as no overlap).
    """
    d = np.stack([xb - xa, yb - ya], axis=-1)  # (M, 2)
    ua = np.stack([np.cos(yaw_a), np.sin(yaw_a)], axis=-1)
    va = np.stack([-ua[:, 1], ua[:, 0]], axis=-1)
    ub = np.stack([np.cos(yaw_b), np.sin(yaw_b)], axis=-1)
    vb = np.stack([-ub[:, 1], ub[:, 0]], axis=-1)
    axes = np.stack([ua, va, ub, vb], axis=1)  # (M, 4, 2)
    ha = np.stack([la / 2, wa / 2], axis=-1)
    hb = np.stack([lb / 2, wb / 2], axis=-1)
    ax_a = np.stack([ua, va], axis=1)  # (M, 2, 2)
    ax_b = np.stack([ub, vb], axis=1)
    # Projection radius of each box on each axis: sum_i h_i |axis . box_axis_i|.
    ra = (np.abs(np.einsum("mkc,mjc->mkj", axes, ax_a)) * ha[:, None, :]).sum(-1)  # (M, 4)
    rb = (np.abs(np.einsum("mkc,mjc->mkj", axes, ax_b)) * hb[:, None, :]).sum(-1)
    dist = np.abs(np.einsum("mkc,mc->mk", axes, d))
    pen = (ra + rb - dist).min(axis=1)
    return pen > 0, pen


@njit(cache=True)
def _circle_pairs(x, y, r, valid, out_row, out_a, out_b):
    """Fill (or, with empty outputs, only count) the pair-steps whose bounding circles
    overlap, ordered by step, then a, then b > a. Returns the count."""
    T, N = x.shape
    fill = out_row.shape[0] > 0
    k = 0
    for t in range(T):
        for i in range(N):
            if not valid[t, i]:
                continue
            xi, yi, ri = x[t, i], y[t, i], r[t, i]
            for j in range(i + 1, N):
                if not valid[t, j]:
                    continue
                dx, dy, rr = xi - x[t, j], yi - y[t, j], ri + r[t, j]
                if dx * dx + dy * dy < rr * rr:
                    if fill:
                        out_row[k], out_a[k], out_b[k] = t, i, j
                    k += 1
    return k


def broad_phase_pairs(
    x: np.ndarray, y: np.ndarray, length: np.ndarray, width: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Candidate pair-steps of (T, N) boxes [m]: valid pairs whose circumscribed circles
    overlap. Returns (row, a, b), each (K,) int64, a < b, ordered by row, a, b."""
    r = 0.5 * np.hypot(length, width)
    args = [np.ascontiguousarray(v, dtype=np.float64) for v in (x, y, r)]
    ok = np.ascontiguousarray(valid, dtype=np.bool_)
    empty = np.zeros(0, np.int64)
    n = _circle_pairs(*args, ok, empty, empty, empty)
    rows, a, b = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    _circle_pairs(*args, ok, rows, a, b)
    return rows, a, b


def detect_contacts(series: StateSeries, min_penetration_m: float = 0.0) -> dict[str, np.ndarray]:
    """All overlapping pairs at every step.

    Returns flat arrays over detected pair-steps: row (index into the series' time axis), a, b
    (column indices, a < b), penetration_m. Cost: O(T N^2) cheap circle tests, SAT on candidates.
    """
    rows, a, b = broad_phase_pairs(series.x, series.y, series.length, series.width, series.valid)
    hit, pen = box_overlap_sat(
        series.x[rows, a],
        series.y[rows, a],
        series.yaw[rows, a],
        series.length[rows, a],
        series.width[rows, a],
        series.x[rows, b],
        series.y[rows, b],
        series.yaw[rows, b],
        series.length[rows, b],
        series.width[rows, b],
    )
    keep = hit & (pen > min_penetration_m)
    return {"row": rows[keep], "a": a[keep], "b": b[keep], "penetration_m": pen[keep]}


def contact_onsets(contacts: dict[str, np.ndarray], gap_rows: int = 1) -> dict[str, np.ndarray]:
    """First row of each contact episode per pair (an episode = consecutive overlapping rows,
    allowing gaps of up to `gap_rows`). Returns row, a, b, max penetration, last row."""
    if contacts["row"].size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return {
            "row": empty,
            "a": empty,
            "b": empty,
            "penetration_m": np.zeros(0),
            "last_row": empty,
        }
    order = np.lexsort((contacts["row"], contacts["b"], contacts["a"]))
    row, a, b, pen = (contacts[k][order] for k in ("row", "a", "b", "penetration_m"))
    new = np.ones(row.size, dtype=bool)
    new[1:] = (a[1:] != a[:-1]) | (b[1:] != b[:-1]) | (row[1:] - row[:-1] > gap_rows + 1)
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], row.size) - 1
    max_pen = np.maximum.reduceat(pen, starts)
    return {
        "row": row[starts],
        "a": a[starts],
        "b": b[starts],
        "penetration_m": max_pen,
        "last_row": row[ends],
    }


def ego_ttc(
    series: StateSeries, ego_col: int, horizon_s: float = 10.0
) -> tuple[np.ndarray, np.ndarray]:
    """Time to collision of the ego with the actors in its path, per step (T,).

    Constant-velocity model in the ego frame: an actor counts when it is ahead, closing, and its
    predicted lateral offset at contact is within the half-widths. TTC = bumper gap / closing
    speed [s]; inf when nothing is closing within `horizon_s`. Returns (ttc_s, actor_id) with
    actor_id -1 where inf.
    """
    T, N = series.valid.shape
    ex, ey, eyaw = (
        series.x[:, ego_col : ego_col + 1],
        series.y[:, ego_col : ego_col + 1],
        series.yaw[:, ego_col : ego_col + 1],
    )
    c, s = np.cos(eyaw), np.sin(eyaw)
    dx, dy = series.x - ex, series.y - ey
    x_rel = c * dx + s * dy
    y_rel = -s * dx + c * dy
    ev = series.speed[:, ego_col : ego_col + 1]
    vx = series.speed * np.cos(series.yaw) - ev * c
    vy = series.speed * np.sin(series.yaw) - ev * s
    vx_rel = c * vx + s * vy
    vy_rel = -s * vx + c * vy
    half_l = 0.5 * (series.length + series.length[:, ego_col : ego_col + 1])
    half_w = 0.5 * (series.width + series.width[:, ego_col : ego_col + 1])
    gap = x_rel - half_l
    closing = -vx_rel
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where((closing > 1e-3) & (gap > 0), gap / closing, np.inf)
    lat_at = np.abs(y_rel + vy_rel * np.where(np.isfinite(ttc), ttc, 0.0))
    ok = series.valid & (lat_at < half_w) & (ttc <= horizon_s)
    ok[:, ego_col] = False
    ok &= series.valid[:, ego_col : ego_col + 1]
    ttc = np.where(ok, ttc, np.inf)
    j = np.argmin(ttc, axis=1)
    best = ttc[np.arange(T), j]
    actor = np.where(np.isfinite(best), series.ids[j], -1)
    return best, actor
