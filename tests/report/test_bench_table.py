"""Benchmark table: t-intervals, the paper's values beside ours, pooled rates, files."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sffaudit.errors import ConfigError
from sffaudit.report.bench_table import PAPER_TABLE1, summarize_runs, write_bench_table
from sffaudit.report.stats import mean_ci95, t_cdf, t_ppf


@pytest.mark.parametrize(
    ("df", "q"), [(1, 12.7062047), (2, 4.3026527), (4, 2.7764451), (9, 2.2621572), (49, 2.0095752)]
)
def test_t_quantiles_match_tables(df, q):
    assert t_ppf(0.975, df) == pytest.approx(q, abs=1e-6)
    assert t_cdf(q, df) == pytest.approx(0.975, abs=1e-7)
    assert t_ppf(0.025, df) == pytest.approx(-q, abs=1e-6)


def test_mean_ci95_by_hand():
    v = np.array([1.0, 2.0, 4.0, 7.0, np.nan])
    mean, half, n = mean_ci95(v)
    assert n == 4 and mean == pytest.approx(3.5)
    assert half == pytest.approx(3.1824463 * np.std(v[:4], ddof=1) / 2.0, rel=1e-6)
    assert math.isnan(mean_ci95(np.array([3.0]))[1])


def _runs(rng):
    rows = []
    for policy in ("sff", "rss", "autopilot"):
        for level in ("high", "no"):
            for it in range(5):
                rows.append(
                    {
                        "policy": policy,
                        "level": level,
                        "iteration": it,
                        "seed": it,
                        "arrivals": float(rng.integers(0, 3)),
                        "accident_free_steps": float(rng.integers(500, 5000)),
                        "at_fault_collisions": float(rng.integers(0, 2)),
                        "collisions": 1.0,
                        "red_light_violations": 0.0,
                        "hard_brakes": 2.0,
                        "distance_driven_m": 500.0,
                        "mean_speed_mps": 6.0,
                        "min_ttc_s": np.inf if it == 0 else 2.0,
                        "time_rho_positive_s": 12.0,
                    }
                )
    return pd.DataFrame(rows)


def test_summary_has_paper_values_and_intervals():
    runs = _runs(np.random.default_rng(0))
    table = summarize_runs(runs)
    assert table[["level", "policy"]].values.tolist()[:3] == [
        ["no", "autopilot"],
        ["no", "rss"],
        ["no", "sff"],
    ]
    row = table[(table.policy == "sff") & (table.level == "high")].iloc[0]
    cell = runs[(runs.policy == "sff") & (runs.level == "high")]
    mean, half, _ = mean_ci95(cell["arrivals"].to_numpy())
    assert row.arrivals_mean == pytest.approx(mean) and row.arrivals_ci95 == pytest.approx(half)
    assert np.isnan(row.paper_arrivals)  # the paper's SFF drives on learned claims
    assert PAPER_TABLE1[("sff-predictor", "high")]["arrivals"] == 1.00
    assert row.hard_brakes_per_km == pytest.approx(10 / 2.5)  # 10 brakes over 2.5 km
    assert row.min_ttc_s == pytest.approx(2.0)  # infinite TTC (no encounter) is left out
    assert row.n_runs == 5


def test_unknown_cells_have_no_paper_value():
    runs = _runs(np.random.default_rng(1)).assign(policy="sff")
    table = summarize_runs(runs)
    assert table["paper_arrivals"].isna().all()
    pred = summarize_runs(_runs(np.random.default_rng(1)).assign(policy="sff-predictor"))
    high = pred[pred.level == "high"].iloc[0]
    assert high.paper_arrivals == 1.00 and high.paper_accident_free_steps == 1886


def test_missing_columns_are_a_user_error():
    with pytest.raises(ConfigError, match="accident_free_steps"):
        summarize_runs(pd.DataFrame({"policy": ["sff"], "level": ["no"], "arrivals": [1.0]}))


def test_files_are_written(tmp_path):
    paths = write_bench_table(_runs(np.random.default_rng(2)), tmp_path)
    assert set(paths) == {"table.md", "table.csv", "arrivals.png", "accident_free_steps.png"}
    md = paths["table.md"].read_text()
    assert md.count("\n| ") == 1 + 6  # header + one row per cell
    assert "| high | sff (procedure claims, ours) | 5 |" in md and "| 1886 |" not in md
    csv = pd.read_csv(paths["table.csv"])
    assert len(csv) == 6 and "paper_accident_free_steps" in csv.columns
    for png in ("arrivals.png", "accident_free_steps.png"):
        assert paths[png].read_bytes()[:4] == b"\x89PNG"
