"""Savitzky-Golay smoothing and differentiation in numpy (scipy's `savgol_filter`, mode "interp").

One least-squares fit of a degree-`poly` polynomial to each window of `window` samples, on the
window's own centred sample positions x = -h..h (h = window // 2): the value (or `deriv`-th
derivative) of the fit at the centre is the output there; the first and last h samples take the
fit of the first / last whole window evaluated at their own positions, as scipy's "interp" mode
does. Kept here so that auditing a log does not load `scipy.signal` (about 60 MB of resident
memory for this one filter); `tests/metrics/test_savgol.py` checks it against scipy.
"""

from __future__ import annotations

from math import factorial

import numpy as np


def _fit_matrix(window: int, poly: int, deriv: int, delta: float) -> np.ndarray:
    """(window, window) E: E[k] @ y_window is the `deriv`-th derivative [unit / delta^deriv] at
    position k of the degree-`poly` least-squares fit to the window's samples y_window."""
    x = np.arange(window, dtype=np.float64) - window // 2
    powers = np.arange(poly + 1)
    fit = np.linalg.pinv(x[:, None] ** powers)  # (poly + 1, window): samples -> coefficients
    m = powers[deriv:]
    scale = np.array([factorial(int(p)) / factorial(int(p) - deriv) for p in m])
    evaluate = np.zeros((window, poly + 1))
    evaluate[:, deriv:] = scale * x[:, None] ** (m - deriv)  # d^deriv/dx^deriv of x^p at x
    return evaluate @ fit / delta**deriv


def savgol(y: np.ndarray, window: int, poly: int, deriv: int = 0, delta: float = 1.0) -> np.ndarray:
    """Savitzky-Golay filter of the (n,) samples `y` spaced `delta` apart: an odd `window` with
    poly < window <= n; returns (n,) values of the fit's `deriv`-th derivative [y / delta^deriv]."""
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    if window % 2 == 0 or not poly < window <= n or deriv < 0:
        raise ValueError(f"savgol: window {window} must be odd with {poly} < window <= {n}.")
    if deriv > poly:
        return np.zeros(n)
    e = _fit_matrix(window, poly, deriv, delta)
    h = window // 2
    out = np.empty(n)
    out[h : n - h] = np.lib.stride_tricks.sliding_window_view(y, window) @ e[h]
    out[:h] = e[:h] @ y[:window]
    out[n - h :] = e[h + 1 :] @ y[n - window :]
    return out
