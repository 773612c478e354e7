"""Tiny numpy/torch shim so the closed-form math is written once for both backends."""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import torch


def ns(*arrays: Any) -> ModuleType:
    """`torch` if any argument is a tensor, else `numpy`."""
    return torch if any(isinstance(a, torch.Tensor) for a in arrays) else np


def wrap_angle(xp: ModuleType, a: Any) -> Any:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def take_along(xp: ModuleType, a: Any, idx: Any) -> Any:
    """a[r, idx[r, ...]] for a (R, P) and idx (R, ...) integer."""
    if xp is torch:
        flat = idx.reshape(idx.shape[0], -1)
        return torch.gather(a, 1, flat).reshape(idx.shape)
    flat = idx.reshape(idx.shape[0], -1)
    return np.take_along_axis(a, flat, axis=1).reshape(idx.shape)
