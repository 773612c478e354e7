"""Euclidean distance between oriented boxes, vectorised over any batch shape.

Two convex polygons that do not overlap are as far apart as the closest (corner, edge) pair of
either one against the other, so the distance is the minimum of the 32 corner-to-edge
distances; overlapping boxes (the separating-axis test of `geometry.box_overlap_sat`) are at
distance 0.
"""

from __future__ import annotations

import numpy as np

from sffaudit.audit.geometry import box_overlap_sat


def box_corners(
    x: np.ndarray, y: np.ndarray, yaw: np.ndarray, length: np.ndarray, width: np.ndarray
) -> np.ndarray:
    """(..., 4, 2) corners [m] of boxes centred at (x, y) [m] with heading yaw [rad], going
    round the box (front-left, rear-left, rear-right, front-right); inputs broadcast."""
    x, y, yaw, length, width = np.broadcast_arrays(x, y, yaw, length, width)
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    lx = np.array([0.5, -0.5, -0.5, 0.5]) * length[..., None]
    ly = np.array([0.5, 0.5, -0.5, -0.5]) * width[..., None]
    return np.stack([x[..., None] + c * lx - s * ly, y[..., None] + s * lx + c * ly], axis=-1)


def _corner_edge_m(corners: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(...,) smallest distance [m] from the 4 corners (..., 4, 2) to the 4 edges of poly."""
    a = poly[..., None, :, :]  # (..., 1, 4, 2): edge starts
    e = np.roll(poly, -1, axis=-2)[..., None, :, :] - a
    p = corners[..., :, None, :] - a  # (..., 4 corners, 4 edges, 2)
    f = np.clip((p * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-12), 0.0, 1.0)
    d = p - f[..., None] * e
    return np.sqrt((d * d).sum(-1)).min(axis=(-1, -2))


def box_distance_m(
    xa: np.ndarray, ya: np.ndarray, yaw_a: np.ndarray, la: np.ndarray, wa: np.ndarray,
    xb: np.ndarray, yb: np.ndarray, yaw_b: np.ndarray, lb: np.ndarray, wb: np.ndarray,
) -> np.ndarray:
    """Distance [m] between box A and box B (0 when they overlap), any broadcastable shapes;
    positions, sizes [m], headings [rad]. Returns the broadcast shape."""
    arrs = np.broadcast_arrays(xa, ya, yaw_a, la, wa, xb, yb, yaw_b, lb, wb)
    shape = arrs[0].shape
    flat = [np.ascontiguousarray(a, dtype=np.float64).reshape(-1) for a in arrs]
    ca, cb = box_corners(*flat[:5]), box_corners(*flat[5:])
    dist = np.minimum(_corner_edge_m(ca, cb), _corner_edge_m(cb, ca))
    hit, _ = box_overlap_sat(*flat)
    return np.where(hit, 0.0, dist).reshape(shape)


def min_box_distance_m(
    a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], live: np.ndarray
) -> np.ndarray:
    """Per row the smallest distance [m] between boxes A and B over the live columns.

    a, b: (x, y, yaw, length, width), each broadcastable to live's shape (R, J); live (R, J)
    bool. Returns (R,) (inf for a row without a live column). Exact, with a sound prune: the
    inscribed circles give an upper bound (d_c - (w_a + w_b) / 2, clipped at 0) and the
    circumscribed ones a lower bound (d_c - (diag_a + diag_b) / 2) of each cell's distance, so
    only the cells whose lower bound is at most their row's smallest upper bound are measured
    (none in a row whose upper bound reaches 0: its boxes overlap).
    """
    xa, ya, _, la, wa = (np.broadcast_to(v, live.shape) for v in a)
    xb, yb, _, lb, wb = (np.broadcast_to(v, live.shape) for v in b)
    centre = np.hypot(xa - xb, ya - yb)
    upper = np.where(live, np.maximum(centre - 0.5 * (wa + wb), 0.0), np.inf)
    lower = centre - 0.5 * (np.hypot(la, wa) + np.hypot(lb, wb))
    bound = upper.min(axis=1, keepdims=True)  # 0: the inscribed circles touch, so do the boxes
    need = live & (lower <= bound) & (bound > 0.0)
    rr, jj = np.nonzero(need)
    pick = [np.broadcast_to(v, live.shape)[rr, jj] for v in (*a, *b)]
    out = np.where(bound[:, 0] > 0.0, np.inf, 0.0)
    np.minimum.at(out, rr, box_distance_m(*pick))
    return out


def any_overlap(
    a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...], live: np.ndarray
) -> np.ndarray:
    """Per row, whether boxes A and B overlap in some live column: (R,) bool.

    a, b: (x, y, yaw, length, width), each broadcastable to live's shape (R, J). Cells whose
    inscribed circles overlap are overlaps; the separating-axis test runs only on the cells of
    the other rows whose circumscribed circles meet."""
    xa, ya, _, la, wa = (np.broadcast_to(v, live.shape) for v in a)
    xb, yb, _, lb, wb = (np.broadcast_to(v, live.shape) for v in b)
    centre = np.hypot(xa - xb, ya - yb)
    sure = (live & (centre < 0.5 * (wa + wb))).any(axis=1)
    maybe = live & ~sure[:, None] & (centre < 0.5 * (np.hypot(la, wa) + np.hypot(lb, wb)))
    rr, jj = np.nonzero(maybe)
    pick = [np.ascontiguousarray(np.broadcast_to(v, live.shape)[rr, jj], dtype=np.float64)
            for v in (*a, *b)]
    hit, _ = box_overlap_sat(*pick)
    out = sure.copy()
    out[rr[hit]] = True
    return out
