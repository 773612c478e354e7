"""Two array helpers the closed-form claim math shares (numpy arrays and `dual.Dual`s)."""

from __future__ import annotations

from typing import Any

import numpy as np


def wrap_angle(a: Any) -> Any:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def take_along(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """a[r, idx[r, ...]] for a (R, P) and idx (R, ...) integer."""
    flat = idx.reshape(idx.shape[0], -1)
    return np.take_along_axis(a, flat, axis=1).reshape(idx.shape)
