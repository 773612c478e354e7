"""Oriented-box geometry over (T, N) state series: collision detection and the ego's criticality.

Vectorised over steps and pairs: a bounding-circle broad phase over all pairs of all steps, then
the separating-axis test only on the candidates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sffaudit.log.types import StateSeries
from sffaudit.metrics.criticality import ego_criticality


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


CONTACT_BLOCK = 1 << 16
"""Candidate pair-steps per separating-axis block in `detect_contacts`: its temporaries stay
about 25 MB however many candidates a pile-up has (the results are kept, not the temporaries)."""


def detect_contacts(series: StateSeries, min_penetration_m: float = 0.0,
                    max_contacts: int | None = None) -> dict[str, np.ndarray]:
    """All overlapping pairs at every step.

    Returns flat arrays over detected pair-steps: row (index into the series' time axis), a, b
    (column indices, a < b), penetration_m. Cost: O(T N^2) cheap circle tests, SAT on candidates
    in blocks of `CONTACT_BLOCK`. With `max_contacts`, stops as soon as more pair-steps than
    that overlap and returns what it found so far (the caller refuses the log).
    """
    rows, a, b = broad_phase_pairs(series.x, series.y, series.length, series.width, series.valid)
    keep = np.zeros(rows.size, dtype=bool)
    pen = np.zeros(rows.size)
    found = 0
    for lo in range(0, rows.size, CONTACT_BLOCK):
        if max_contacts is not None and found > max_contacts:
            break
        r, ia, ib = (v[lo : lo + CONTACT_BLOCK] for v in (rows, a, b))
        hit, depth = box_overlap_sat(
            series.x[r, ia], series.y[r, ia], series.yaw[r, ia], series.length[r, ia],
            series.width[r, ia], series.x[r, ib], series.y[r, ib], series.yaw[r, ib],
            series.length[r, ib], series.width[r, ib],
        )  # fmt: skip
        keep[lo : lo + CONTACT_BLOCK] = hit & (depth > min_penetration_m)
        pen[lo : lo + CONTACT_BLOCK] = depth
        found += int(np.count_nonzero(keep[lo : lo + CONTACT_BLOCK]))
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


def ego_ttc(series: StateSeries, ego_col: int, horizon_s: float = 10.0) -> dict[str, np.ndarray]:
    """Per-step criticality of the ego against every actor, each (T,): box-to-box time to
    collision under constant velocity (`min_ttc_s`, `ttc_actor`) and constant acceleration
    (`min_ttc_ca_s`, `ttc_ca_actor`), time headway (`min_thw_s`, `thw_actor`) and the
    deceleration the ego needs to avoid its TTC partner (`drac_mps2`); definitions and units in
    `sffaudit.metrics.criticality`. Crossing and oblique paths count as well as following; TTC
    is 0 at steps where the boxes overlap and inf (actor -1) when nothing meets the ego within
    `horizon_s`."""
    return ego_criticality(series, ego_col, horizon_s)
