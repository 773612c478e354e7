"""Oriented-box overlap by the separating-axis theorem, vectorised over box pairs.

Used to check an import: boxes rebuilt from converted states must overlap where SUMO reported
a collision.
"""

from __future__ import annotations

import numpy as np


def boxes_overlap(corners_a: np.ndarray, corners_b: np.ndarray, tol_m: float = 0.0) -> np.ndarray:
    """True where box A[i] and box B[i] overlap by more than `tol_m` along every axis.

    corners_a, corners_b: (M, 4, 2) corners [m] in order around each box (as
    `ActorStates.corners`). Returns (M,) bool. The candidate axes are the 2 edge normals of each
    box; the boxes are disjoint iff their projections separate on one of them.
    """
    a = np.asarray(corners_a, dtype=np.float64)
    b = np.asarray(corners_b, dtype=np.float64)
    edges = np.concatenate([a[:, 1:3] - a[:, 0:2], b[:, 1:3] - b[:, 0:2]], axis=1)  # (M, 4, 2)
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    axes /= np.maximum(np.linalg.norm(axes, axis=-1, keepdims=True), 1e-12)
    pa = np.einsum("mck,mak->mac", a, axes)  # (M, 4 axes, 4 corners)
    pb = np.einsum("mck,mak->mac", b, axes)
    overlap = np.minimum(pa.max(-1), pb.max(-1)) - np.maximum(pa.min(-1), pb.min(-1))
    return np.all(overlap > tol_m, axis=-1)


def all_pairs_overlap(corners: np.ndarray, tol_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of overlapping boxes among N. corners (N, 4, 2). Returns i, j (K,).

    A bounding-circle broad phase prunes pairs before the SAT test.
    """
    c = np.asarray(corners, dtype=np.float64)
    n = c.shape[0]
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    centre = c.mean(axis=1)
    radius = np.linalg.norm(c - centre[:, None], axis=-1).max(axis=1)
    i, j = np.triu_indices(n, k=1)
    near = np.linalg.norm(centre[i] - centre[j], axis=1) <= radius[i] + radius[j]
    i, j = i[near], j[near]
    hit = boxes_overlap(c[i], c[j], tol_m)
    return i[hit], j[hit]
