"""A constraint violation is a margin episode in which the exact potential rose."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sffaudit.audit.sff_replay import ego_view, mark_violations
from sffaudit.log.synthetic import grid_town, synthetic_series


def _pairs(rows: list[tuple[int, int, int, float, float]]) -> pd.DataFrame:
    """(step, a_id, b_id, rho, margin_a) rows; b always keeps its constraint."""
    step, a, b, rho, margin = (np.array(c) for c in zip(*rows, strict=True))
    zero = np.zeros(len(rows))
    grads = {f"grad_{s}_{q}": zero for s in "ab" for q in ("px", "py", "yaw", "v")}
    return pd.DataFrame({"step": step, "a_id": a, "b_id": b, "rho": rho.astype(float),
                         "margin_a": margin.astype(float), "margin_b": zero, **grads})


def test_episode_with_a_rise_is_one_violation_and_a_falling_one_is_none():
    series = synthetic_series(grid_town(), 20, 4, seed=0)
    ids = series.ids
    e, x, y = int(ids[0]), int(ids[1]), int(ids[2])
    rows = []
    # e vs x: margin bad on steps 3..7, rho rises once (5 -> 6), otherwise falls
    for k, r in zip(range(3, 8), [2.0, 1.9, 1.8, 2.5, 2.4], strict=True):
        rows.append((k, e, x, r, -0.5))
    # e vs y: margin bad on steps 10..13, rho only falls (the procedure would have cut it)
    for k, r in zip(range(10, 14), [3.0, 2.9, 2.8, 2.7], strict=True):
        rows.append((k, e, y, r, -0.5))
    marked = mark_violations(_pairs(rows), series, margin_tol=1e-3, rise_tol=1e-6)
    flagged = marked.loc[marked["violation_a"], "step"].tolist()
    assert flagged == [3, 4, 5, 6, 7]
    assert not marked["violation_b"].any()
    np.testing.assert_allclose(marked["rho_rise"].iloc[:4], [-0.1, -0.1, 0.7, -0.1])
    assert marked["rho_next"].iloc[4] == 0.0  # the pair has no row at step 8: rho 0 there
    view = ego_view(marked, series, e)
    flags = view["ego_violation"].to_numpy()
    assert np.flatnonzero(flags).tolist() == [3, 4, 5, 6, 7]
    # margin alone (claims without an exact potential): both episodes
    loose = mark_violations(_pairs(rows), series, margin_tol=1e-3, rise_tol=None)
    assert loose["violation_a"].sum() == 9


def test_a_rise_within_tolerance_is_no_violation():
    series = synthetic_series(grid_town(), 10, 3, seed=1)
    e, x = int(series.ids[0]), int(series.ids[1])
    rows = [(2, e, x, 4.0, -0.2), (3, e, x, 4.0 + 1e-7, -0.2), (4, e, x, 3.9, -0.2)]
    marked = mark_violations(_pairs(rows), series, margin_tol=1e-3, rise_tol=1e-6)
    assert not marked["violation_a"].any()
    strict = mark_violations(_pairs(rows), series, margin_tol=1e-3, rise_tol=1e-9)
    assert strict["violation_a"].all()
