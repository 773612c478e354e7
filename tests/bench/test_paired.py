"""Paired comparison of two runs.parquet files: pairing by seed, the Wilcoxon signed-rank test
against an exact enumeration of the sign flips, pooled rates, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from sffaudit.bench.paired import main, paired_compare, to_markdown, wilcoxon_p
from sffaudit.errors import SffauditError


def _runs(seeds, arrivals, brakes, km, policy="rss", level="high") -> pd.DataFrame:
    n = len(seeds)
    return pd.DataFrame({
        "policy": [policy] * n, "level": [level] * n, "seed": list(seeds),
        "arrivals": np.asarray(arrivals, float), "accident_free_steps": np.full(n, 5000.0),
        "at_fault_collisions": np.zeros(n), "hard_brakes": np.asarray(brakes, float),
        "distance_driven_m": np.asarray(km, float) * 1000.0, "min_ttc_s": np.full(n, 1.5),
    })  # fmt: skip


def _exact_two_sided(d: np.ndarray) -> float:
    """Exact signed-rank p by enumerating all 2^n sign assignments (no ties, no zeros)."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1.0
    w = ranks[d > 0].sum()
    dist = np.array([sum(r for r, s in zip(ranks, signs, strict=True) if s)
                     for signs in itertools.product((0, 1), repeat=d.size)])  # fmt: skip
    return min(1.0, 2 * min((dist <= w).mean(), (dist >= w).mean()))


def test_wilcoxon_matches_the_exact_enumeration() -> None:
    rng = np.random.default_rng(3)
    for shift in (0.0, 0.4, 1.5):
        d = rng.normal(shift, 1.0, 9)
        assert wilcoxon_p(d) == pytest.approx(_exact_two_sided(d), rel=1e-9)
    assert wilcoxon_p(np.zeros(5)) == 1.0
    assert np.isnan(wilcoxon_p(np.array([np.nan])))


def test_pairs_by_seed_and_reports_per_metric(tmp_path) -> None:
    before = _runs([1000, 1001, 1002, 1003, 1004, 1005, 1006],
                   [1, 2, 0, 3, 1, 2, 2], [10, 20, 30, 40, 50, 60, 70], [1, 1, 2, 2, 1, 1, 0])
    after = _runs([1006, 1005, 1004, 1003, 1002, 1001, 1000, 1099],  # order differs, 1099 unpaired
                  [3, 5, 2, 4, 1, 3, 2, 9], [7, 6, 5, 4, 3, 2, 1, 999], [1, 1, 1, 2, 2, 1, 1, 5])
    before.to_parquet(tmp_path / "b.parquet")
    after.to_parquet(tmp_path / "a.parquet")
    t = paired_compare(tmp_path / "b.parquet", tmp_path / "a.parquet").set_index("metric")
    arr = t.loc["arrivals"]
    assert arr.n_pairs == 7  # seed 1099 has no partner
    d_arr = np.array([2, 3, 1, 4, 2, 5, 3]) - np.array([1, 2, 0, 3, 1, 2, 2])  # by seed
    assert arr.before_mean == pytest.approx(11 / 7) and arr.mean_diff == pytest.approx(d_arr.mean())
    assert arr.p_wilcoxon == pytest.approx(wilcoxon_p(d_arr.astype(float)))
    hb = t.loc["hard_brakes_per_km"]
    assert hb.n_pairs == 6  # seed 1006 did not move before: no rate
    assert hb.before_pooled == pytest.approx(280 / 8) and hb.after_pooled == pytest.approx(28 / 9)
    assert t.loc["min_ttc_s"].p_wilcoxon == 1.0  # all differences zero
    md = to_markdown(t.reset_index())
    assert md.count("\n") == 2 + 5 and "35 -> 3.11" in md


def test_filters_policies_and_rejects_bad_input(tmp_path, capsys) -> None:
    both = pd.concat([_runs([1, 2], [1, 1], [1, 1], [1, 1]),
                      _runs([1, 2], [1, 1], [1, 1], [1, 1], policy="sff|x")])  # fmt: skip
    assert set(paired_compare(both, both, ["rss"])["policy"]) == {"rss"}
    assert "sff\\|x" in to_markdown(paired_compare(both, both))  # escaped for the table
    with pytest.raises(SffauditError, match="more than one run"):
        paired_compare(pd.concat([both, both]), both)
    (tmp_path / "bad.parquet").write_text("not parquet")
    both.drop(columns="min_ttc_s").to_parquet(tmp_path / "short.parquet")
    assert main([str(tmp_path / "bad.parquet"), str(tmp_path / "short.parquet")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.parquet" in err[0]
    assert main([str(tmp_path / "short.parquet"), str(tmp_path / "short.parquet")]) == 2
    assert "lacks columns ['min_ttc_s']" in capsys.readouterr().err
