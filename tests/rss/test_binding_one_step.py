"""binding_rows' one-step fast path picks the row the general (lexsort) path picks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.rss.check import binding_rows


@settings(max_examples=200, deadline=None)
@given(m=st.integers(1, 12), seed=st.integers(0, 2**32 - 1))
def test_one_step_path_matches_lexsort_path(m: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    dangerous = rng.random(m) < 0.4
    cur = rng.choice([0.5, 1.0, 2.0, np.nan], m)  # ties and NaN on purpose
    safe = rng.choice([0.0, 1.0, np.nan], m)
    dist = rng.choice([3.0, 5.0, 5.0, np.inf], m)
    ids = rng.permutation(100)[:m]
    one = binding_rows(np.zeros(m, np.int64), 1, dangerous, cur, safe, dist, ids)
    # the general path on two steps: the second step is a copy and must give the same row
    two = binding_rows(
        np.repeat([0, 1], m),
        2,
        np.tile(dangerous, 2),
        np.tile(cur, 2),
        np.tile(safe, 2),
        np.tile(dist, 2),
        np.tile(ids, 2),
    )
    assert one[0] == two[0] == two[1] - m
