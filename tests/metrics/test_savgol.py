"""The numpy Savitzky-Golay filter against scipy's `savgol_filter` (mode "interp"), the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from sffaudit.metrics.savgol import savgol


@pytest.mark.parametrize(
    ("n", "window", "poly", "deriv"),
    [(200, 17, 2, 0), (200, 31, 2, 1), (200, 11, 3, 2), (31, 31, 2, 1), (5, 5, 2, 0), (9, 3, 2, 2),
     (40, 11, 2, 3)],
)
def test_matches_scipy(n: int, window: int, poly: int, deriv: int) -> None:
    rng = np.random.default_rng(n + window + poly + deriv)
    y = np.cumsum(rng.normal(size=n)) + 3.0 * np.sin(np.arange(n) / 7.0)
    want = savgol_filter(y, window, poly, deriv=deriv, delta=0.05)
    got = savgol(y, window, poly, deriv=deriv, delta=0.05)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize(("window", "poly"), [(4, 2), (3, 3), (9, 2)])
def test_refuses_an_impossible_window(window: int, poly: int) -> None:
    with pytest.raises(ValueError, match="window"):
        savgol(np.zeros(7), window, poly)
