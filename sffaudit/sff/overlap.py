"""Exact overlap area of oriented rectangles, vectorised over many pairs (numpy).

Rectangle A is moved into B's frame, where B is the axis-aligned box |x| <= hl_b, |y| <= hw_b,
and clipped by B's four half-planes with Sutherland-Hodgman on fixed-size arrays (a convex
quadrilateral clipped by four half-planes has at most 8 vertices). The area is the shoelace
formula over the clipped polygon, whose unused slots repeat its last vertex (they add nothing).
Collinear edges (aligned cars in one lane) are handled exactly: a vertex on a clip line counts
as inside.
"""

from __future__ import annotations

import numpy as np

_MAXV = 8


def rect_corners(cx: np.ndarray, cy: np.ndarray, yaw: np.ndarray, hl: np.ndarray, hw: np.ndarray
                 ) -> np.ndarray:
    """(..., 4, 2) CCW corners of boxes centred at (cx, cy) [m] with half sizes hl, hw [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    lx = np.stack([hl, -hl, -hl, hl], axis=-1) * np.ones_like(cx)[..., None]
    ly = np.stack([hw, hw, -hw, -hw], axis=-1) * np.ones_like(cx)[..., None]
    x = cx[..., None] + c[..., None] * lx - s[..., None] * ly
    y = cy[..., None] + s[..., None] * lx + c[..., None] * ly
    return np.stack([x, y], axis=-1)


def _clip(px: np.ndarray, py: np.ndarray, cnt: np.ndarray, axis: int, sign: float, bound: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip polygons (Q, 8) by sign * coord <= bound (Q,). Returns new px, py, cnt."""
    q = px.shape[0]
    coord = px if axis == 0 else py
    val = bound[:, None] - sign * coord  # >= 0 inside
    idx = np.arange(_MAXV)
    live = idx[None, :] < cnt[:, None]
    nxt = np.where(idx[None, :] + 1 < cnt[:, None], idx[None, :] + 1, 0)
    pxn = np.take_along_axis(px, nxt, axis=1)
    pyn = np.take_along_axis(py, nxt, axis=1)
    valn = np.take_along_axis(val, nxt, axis=1)
    ins, insn = val >= 0, valn >= 0
    keep = live & ins
    cross = live & (ins != insn)
    denom = val - valn
    t = np.where(cross, val / np.where(cross, denom, 1.0), 0.0)
    ix = px + t * (pxn - px)
    iy = py + t * (pyn - py)
    # exact coordinate on the clip line
    if axis == 0:
        ix = np.where(cross, sign * bound[:, None], ix)
    else:
        iy = np.where(cross, sign * bound[:, None], iy)
    cand_x = np.stack([px, ix], axis=2).reshape(q, 2 * _MAXV)
    cand_y = np.stack([py, iy], axis=2).reshape(q, 2 * _MAXV)
    valid = np.stack([keep, cross], axis=2).reshape(q, 2 * _MAXV)
    pos = np.cumsum(valid, axis=1) - 1
    new_cnt = valid.sum(axis=1)
    out_x = np.zeros((q, _MAXV + 1))
    out_y = np.zeros((q, _MAXV + 1))
    dest = np.where(valid, np.minimum(pos, _MAXV), _MAXV)  # slot 8 is a trash slot
    rows = np.broadcast_to(np.arange(q)[:, None], dest.shape)
    out_x[rows[valid], dest[valid]] = cand_x[valid]
    out_y[rows[valid], dest[valid]] = cand_y[valid]
    new_cnt = np.minimum(new_cnt, _MAXV)
    return out_x[:, :_MAXV], out_y[:, :_MAXV], new_cnt


def rect_overlap_area(
    ax: np.ndarray, ay: np.ndarray, ayaw: np.ndarray, ahl: np.ndarray, ahw: np.ndarray,
    bx: np.ndarray, by: np.ndarray, byaw: np.ndarray, bhl: np.ndarray, bhw: np.ndarray,
) -> np.ndarray:
    """Exact intersection area [m^2] of boxes A and B, all inputs (Q,) (centres [m], yaw [rad],
    half length / half width [m]). Returns (Q,) >= 0."""
    q = ax.shape[0]
    if q == 0:
        return np.zeros(0)
    corners = rect_corners(ax, ay, ayaw, ahl, ahw)  # (Q, 4, 2)
    c, s = np.cos(byaw)[:, None], np.sin(byaw)[:, None]
    rx = corners[..., 0] - bx[:, None]
    ry = corners[..., 1] - by[:, None]
    px = np.zeros((q, _MAXV))
    py = np.zeros((q, _MAXV))
    px[:, :4] = c * rx + s * ry
    py[:, :4] = -s * rx + c * ry
    cnt = np.full(q, 4)
    for axis, sign, bound in ((0, 1.0, bhl), (0, -1.0, bhl), (1, 1.0, bhw), (1, -1.0, bhw)):
        px, py, cnt = _clip(px, py, cnt, axis, sign, bound)
    last = np.maximum(cnt - 1, 0)
    fill = np.minimum(np.arange(_MAXV)[None, :], last[:, None])
    px = np.take_along_axis(px, fill, axis=1)
    py = np.take_along_axis(py, fill, axis=1)
    area = 0.5 * np.sum(px * np.roll(py, -1, axis=1) - np.roll(px, -1, axis=1) * py, axis=1)
    return np.where(cnt >= 3, np.maximum(area, 0.0), 0.0)
