"""What one driver call precomputes over the whole scene, and the per-row scratch.

The prefilters only skip actors the full tests of the hazard layers would reject, so every
entry (all rows, a subset, one row) gives the same result to the bit: `on_path[lane] == r + 1`
marks the lanes of row r's path; `bucket[J, :n_in[J]]` lists, in row order, the actors inside
junction J, just out of it or heading into it (lane, prev_lane, next_conn and s do not change
during a call).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from simulator.driver.params import MAX_PATH


class Nearby(NamedTuple):
    """on_path (L,) int64 path marks; near (N,) int64 scratch for the actors within reach;
    cos_yaw, sin_yaw (N,) of each actor's yaw; half_diag (N,) [m] half the box diagonal (the
    largest lateral half extent a box can have at any heading); bucket (J, N) int64 and n_in
    (J,) int64 the actors at each junction; path_lane (MAX_PATH,) int64 and path_dist
    (MAX_PATH,) [m] the current row's path: its lanes and the distance from the row's position
    to the start of each (negative for the lane it is on)."""

    on_path: np.ndarray
    near: np.ndarray
    cos_yaw: np.ndarray
    sin_yaw: np.ndarray
    half_diag: np.ndarray
    bucket: np.ndarray
    n_in: np.ndarray
    path_lane: np.ndarray
    path_dist: np.ndarray


@njit(cache=True)
def scan(geo, actors):
    """The `Nearby` of a scene: `geo` a `KernelGeometry`, `actors` an `Actors`."""
    junction = geo.junction
    lane, prev_lane, next_conn = actors.lane, actors.prev_lane, actors.next_conn
    W, L, yaw = actors.width, actors.length, actors.yaw
    n = yaw.shape[0]
    cos_yaw = np.empty(n)
    sin_yaw = np.empty(n)
    half_diag = np.empty(n)
    for j in range(n):
        cos_yaw[j], sin_yaw[j] = math.cos(yaw[j]), math.sin(yaw[j])
        half_diag[j] = 0.5 * math.sqrt(W[j] * W[j] + L[j] * L[j])
    n_junctions = 1
    for ln in range(junction.shape[0]):
        n_junctions = max(n_junctions, junction[ln] + 1)
    bucket = np.empty((n_junctions, n), np.int64)
    n_in = np.zeros(n_junctions, np.int64)
    for j in range(n):
        jj = junction[lane[j]]
        if jj >= 0:
            bucket[jj, n_in[jj]] = j
            n_in[jj] += 1
            continue
        if prev_lane[j] >= 0:
            jj = junction[prev_lane[j]]
            if jj >= 0:
                bucket[jj, n_in[jj]] = j
                n_in[jj] += 1
        if next_conn[j] >= 0:
            jn = junction[next_conn[j]]
            if jn >= 0 and jn != jj:
                bucket[jn, n_in[jn]] = j
                n_in[jn] += 1
    return Nearby(
        np.zeros(geo.length.shape[0], np.int64),
        np.empty(n, np.int64),
        cos_yaw,
        sin_yaw,
        half_diag,
        bucket,
        n_in,
        np.empty(MAX_PATH, np.int64),
        np.empty(MAX_PATH),
    )
