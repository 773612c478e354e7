"""Oriented-box overlap over all pairs, with a bounding-circle broad phase (numba kernel).

Reports each pair once at first contact: `contact` (N, N) bool remembers which pairs already
touch, so a pair that stays in contact is not reported again.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def new_contacts(
    x: np.ndarray,
    y: np.ndarray,
    yaw: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    contact: np.ndarray,
) -> np.ndarray:
    """(K, 2) int64 row pairs (i < j) whose boxes overlap now and did not at the last call;
    updates `contact` (N, N) bool in place. Boxes are centred at (x, y) [m] with heading yaw."""
    out = np.empty((4 * x.shape[0] + 4, 2), np.int64)
    k = find_contacts(x, y, yaw, length, width, contact, out)
    return out[:k]


def boxes_overlap(x, y, yaw, length, width) -> np.ndarray:
    """(N, N) bool overlap matrix (diagonal False); for tests and one-off checks."""
    n = x.shape[0]
    contact = np.zeros((n, n), bool)
    find_contacts(
        np.asarray(x, float),
        np.asarray(y, float),
        np.asarray(yaw, float),
        np.asarray(length, float),
        np.asarray(width, float),
        contact,
        np.empty((n * n + 1, 2), np.int64),
    )
    return contact | contact.T


@njit(cache=True)
def find_contacts(x, y, yaw, L, W, contact, out):
    """New contacts of boxes (N,) at x, y [m], yaw [rad], length L, width W [m]: writes the
    row pairs (i < j) into out (K, 2) int64, at most K, updates contact (N, N) bool; returns
    the number of pairs written."""
    n = x.shape[0]
    radius = np.empty(n)
    for i in range(n):
        radius[i] = 0.5 * math.sqrt(L[i] ** 2 + W[i] ** 2)
    k = 0
    for i in range(n):
        ci = si = 0.0
        have_i = False  # cos / sin of yaw[i], computed once a pair needs the narrow phase
        ri = radius[i]
        for j in range(i + 1, n):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            rj = radius[j]
            hit = False
            if dx * dx + dy * dy <= (ri + rj) ** 2:
                if not have_i:
                    ci, si = math.cos(yaw[i]), math.sin(yaw[i])
                    have_i = True
                cj, sj = math.cos(yaw[j]), math.sin(yaw[j])
                hit = True
                for ax_i in range(4):
                    if ax_i == 0:
                        ax, ay = ci, si
                    elif ax_i == 1:
                        ax, ay = -si, ci
                    elif ax_i == 2:
                        ax, ay = cj, sj
                    else:
                        ax, ay = -sj, cj
                    pi = 0.5 * L[i] * abs(ax * ci + ay * si) + 0.5 * W[i] * abs(-ax * si + ay * ci)
                    pj = 0.5 * L[j] * abs(ax * cj + ay * sj) + 0.5 * W[j] * abs(-ax * sj + ay * cj)
                    if abs(dx * ax + dy * ay) > pi + pj:
                        hit = False
                        break
            if hit:
                if not contact[i, j] and k < out.shape[0]:
                    out[k, 0] = i
                    out[k, 1] = j
                    k += 1
                contact[i, j] = True
            elif contact[i, j]:
                contact[i, j] = False
    return k
