"""The audit's numba broad phase finds exactly the pair-steps of the plain numpy reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.audit.geometry import broad_phase_pairs


def _reference(x, y, length, width, valid):
    """The numpy broad phase the kernel replaced: all pairs, circle test, row-major order."""
    n = x.shape[1]
    iu, ju = np.triu_indices(n, k=1)
    r = 0.5 * np.hypot(length, width)
    dx, dy = x[:, iu] - x[:, ju], y[:, iu] - y[:, ju]
    near = valid[:, iu] & valid[:, ju] & (dx * dx + dy * dy < (r[:, iu] + r[:, ju]) ** 2)
    rows, p = np.nonzero(near)
    return rows, iu[p], ju[p]


@settings(max_examples=60, deadline=None)
@given(
    t=st.integers(1, 12),
    n=st.integers(0, 14),
    spread=st.floats(1.0, 60.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_broad_phase_matches_numpy_reference(t: int, n: int, spread: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, spread, (t, n)), rng.uniform(0, spread, (t, n))
    length, width = rng.uniform(3.0, 9.0, (t, n)), rng.uniform(1.5, 2.6, (t, n))
    valid = rng.random((t, n)) < 0.8
    got = broad_phase_pairs(x, y, length, width, valid)
    want = _reference(x, y, length, width, valid)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
