"""Paired statistics of a runs table: the bootstrap against closed forms, Kaplan-Meier against a
hand-computed example and scipy, the log-rank test against the textbook formula, pairing by
seed, and the claims wording (a win only at p < 0.05)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import CensoredData, binom, chi2, ecdf

from sffaudit.bench.paired import wilcoxon_p
from sffaudit.bench.stats import (
    ALPHA,
    bootstrap_mean_ci,
    kaplan_meier,
    km_curves,
    logrank_p,
    logrank_table,
    paired_differences,
    survival_at,
    survival_summary,
)
from sffaudit.errors import SffauditError
from sffaudit.report.bench_stats import claims_paragraph, paired_markdown


def test_bootstrap_of_a_binary_sample_has_binomial_quantiles() -> None:
    # The resampled mean of k ones among n values is Binomial(n, k/n) / n: its 2.5 % and 97.5 %
    # quantiles are binomial ones. n, k chosen so that the binomial CDF jumps well across 0.025
    # and 0.975 (a Monte Carlo quantile then lands exactly on the jump's value).
    n, k = 30, 10
    cdf = binom.cdf(np.arange(n + 1), n, k / n)
    for a in (0.025, 0.975):
        q = np.searchsorted(cdf, a)
        assert cdf[q - 1] < a - 0.006 and cdf[q] > a + 0.006
    d = np.r_[np.ones(k), np.zeros(n - k)]
    low, high = bootstrap_mean_ci(d, resamples=40_000, seed=5)
    assert (low, high) == (binom.ppf(0.025, n, k / n) / n, binom.ppf(0.975, n, k / n) / n)


def test_bootstrap_spread_matches_the_plug_in_standard_error() -> None:
    # For a large n the bootstrap mean is close to normal with sd = population sd / sqrt(n).
    rng = np.random.default_rng(0)
    d = rng.exponential(2.0, 400)
    low, high = bootstrap_mean_ci(d, resamples=20_000, seed=1)
    se = d.std(ddof=0) / np.sqrt(d.size)
    assert (high - low) / (2 * 1.959964) == pytest.approx(se, rel=0.04)
    assert (low + high) / 2 == pytest.approx(d.mean(), abs=0.1 * se)
    assert bootstrap_mean_ci(d, seed=3) == bootstrap_mean_ci(d, seed=3)  # seeded
    assert bootstrap_mean_ci(np.full(7, 2.5)) == (2.5, 2.5)
    assert np.isnan(bootstrap_mean_ci(np.array([np.nan]))[0])


def test_kaplan_meier_by_hand() -> None:
    t = np.array([2.0, 3.0, 3.0, 5.0, 7.0, 8.0])
    e = np.array([True, True, False, True, False, True])
    times, s, at_risk, deaths = kaplan_meier(t, e)
    np.testing.assert_array_equal(times, [2, 3, 5, 8])
    np.testing.assert_array_equal(at_risk, [6, 5, 3, 1])  # the run censored at 3 is at risk at 3
    np.testing.assert_array_equal(deaths, [1, 1, 1, 1])
    np.testing.assert_allclose(s, [5 / 6, 2 / 3, 4 / 9, 0.0])
    assert survival_at(times, s, 1.9) == 1.0 and survival_at(times, s, 6.0) == pytest.approx(4 / 9)
    assert kaplan_meier(np.array([5.0, 5.0]), np.array([False, False]))[0].size == 0


def test_kaplan_meier_matches_scipy() -> None:
    rng = np.random.default_rng(7)
    t = rng.integers(1, 60, 300).astype(float)  # many ties, events and censorings mixed
    e = rng.random(300) < 0.55
    times, s, _, _ = kaplan_meier(t, e)
    ref = ecdf(CensoredData.right_censored(t, ~e)).sf
    np.testing.assert_allclose(s, ref.evaluate(times), rtol=1e-12)
    grid = np.linspace(0, 70, 141)
    mine = np.array([survival_at(times, s, g) for g in grid])
    np.testing.assert_allclose(mine, ref.evaluate(grid), rtol=1e-12)


def _textbook_logrank(ta, ea, tb, eb) -> float:
    """Two-sided p of the log-rank chi-square, written out: sum over the distinct event times of
    observed - expected events of group a and its hypergeometric variance."""
    t, e = np.r_[ta, tb], np.r_[ea, eb]
    in_a = np.r_[np.ones(len(ta), bool), np.zeros(len(tb), bool)]
    o_minus_e = var = 0.0
    for u in np.unique(t[e]):
        risk = t >= u
        n, na = risk.sum(), (risk & in_a).sum()
        d, da = (e & (t == u)).sum(), (e & (t == u) & in_a).sum()
        o_minus_e += da - d * na / n
        var += d * (na / n) * (1 - na / n) * (n - d) / (n - 1) if n > 1 else 0.0
    return float(chi2.sf(o_minus_e**2 / var, 1))


def test_logrank_matches_the_textbook_formula() -> None:
    ta = np.array([6.0, 6, 6, 7, 10, 13, 16, 22, 23])
    ea = np.array([1, 1, 1, 0, 1, 1, 1, 1, 1], bool)
    tb, eb = np.array([1.0, 1, 2, 2, 3, 4, 4, 5, 5, 8]), np.ones(10, bool)
    z, p = logrank_p(ta, ea, tb, eb)
    assert p == pytest.approx(_textbook_logrank(ta, ea, tb, eb), rel=1e-9)
    assert p < 0.01 and z < 0  # group a collides later than expected under equal hazards
    assert logrank_p(tb, eb, ta, ea)[0] == pytest.approx(-z)
    assert logrank_p(ta, np.zeros(9, bool), tb, np.zeros(10, bool)) == (0.0, 1.0)


def _runs() -> pd.DataFrame:
    """sff beats rss on arrivals at high on 8 seeds; rss crashes early on half of them."""
    seeds = np.arange(1000, 1008)
    rows = []
    for policy, arr, aft, col in (
        ("sff", [3, 2, 3, 4, 2, 3, 3, 4], [5000] * 8, [0] * 8),
        ("rss", [1, 1, 2, 1, 0, 2, 1, 2], [100, 300, 5000, 800, 5000, 5000, 40, 5000],
         [1, 1, 0, 1, 0, 0, 1, 0]),
        ("autopilot", [3, 2, 3, 4, 2, 3, 3, 4], [5000] * 8, [0] * 8),
    ):  # fmt: skip
        order = np.random.default_rng(len(policy)).permutation(8)  # rows in any order
        for i in order:
            rows.append({"policy": policy, "level": "high", "seed": int(seeds[i]),
                         "iteration": int(i), "steps": 5000, "arrivals": float(arr[i]),
                         "accident_free_steps": float(aft[i]),
                         "collisions": float(col[i])})  # fmt: skip
    rows.append({**rows[0], "seed": 1099})  # an unpaired seed of sff
    return pd.DataFrame(rows)


def test_paired_differences_pair_by_seed() -> None:
    t = paired_differences(_runs())
    assert set(zip(t.a, t.b, strict=True)) == {("sff", "rss"), ("sff", "autopilot"),
                                               ("rss", "autopilot")}  # fmt: skip
    r = t[(t.a == "sff") & (t.b == "rss") & (t.metric == "arrivals")].iloc[0]
    d = np.array([3, 2, 3, 4, 2, 3, 3, 4.0]) - np.array([1, 1, 2, 1, 0, 2, 1, 2.0])
    assert r.n_pairs == 8 and r.mean_diff == pytest.approx(d.mean())
    assert r.p_wilcoxon == pytest.approx(wilcoxon_p(d)) and r.p_wilcoxon < ALPHA
    assert (r.ci_low, r.ci_high) == bootstrap_mean_ci(d)
    same = t[(t.a == "sff") & (t.b == "autopilot") & (t.metric == "arrivals")].iloc[0]
    assert same.mean_diff == 0 and same.p_wilcoxon == 1.0
    with pytest.raises(SffauditError, match="more than one run"):
        paired_differences(pd.concat([_runs(), _runs()]))


def test_survival_tables_and_curves() -> None:
    runs = _runs()
    s = survival_summary(runs).set_index("policy")
    assert s.loc["rss", "collisions"] == 4 and s.loc["rss", "km_end"] == pytest.approx(0.5)
    assert s.loc["rss", "median_steps"] == 800 and np.isnan(s.loc["sff", "median_steps"])
    assert s["censored_at_length"].all()
    lr = logrank_table(runs).set_index(["a", "b"])
    assert lr.loc[("sff", "rss"), "p_logrank"] < ALPHA and lr.loc[("sff", "rss"), "z"] < 0
    assert lr.loc[("sff", "autopilot"), "p_logrank"] == 1.0  # neither collides
    t, surv = km_curves(runs, "high")["rss"]
    np.testing.assert_allclose(t, [0, 40, 100, 300, 800, 5000])
    np.testing.assert_allclose(surv, [1, 7 / 8, 6 / 8, 5 / 8, 4 / 8, 4 / 8])


def test_claims_are_made_only_where_the_test_supports_them() -> None:
    runs = _runs()
    paired, logrank = paired_differences(runs), logrank_table(runs)
    text = claims_paragraph(paired, logrank, ALPHA)
    lines = text.splitlines()
    assert len(lines) == 3 * 3  # three pairs x (arrivals, accident-free steps, time)
    first = lines[0]
    assert first.startswith("- **sff vs rss**, arrivals: sff has more arrivals than rss at high "
                            "(paired diff +1.75 [")  # fmt: skip
    assert "p = 0.0" in first
    assert "sff has a longer time to the first collision than rss at high" in text
    assert "- **sff vs autopilot**, arrivals: no significant difference at high (+0.00 [0.00, " \
           "0.00], p = 1.000)." in lines  # fmt: skip
    # a non-significant difference is never claimed, whatever its sign
    paired.loc[:, "p_wilcoxon"] = 0.2
    logrank.loc[:, "p_logrank"] = 0.06
    weak = claims_paragraph(paired, logrank, ALPHA)
    assert " has " not in weak and weak.count("no significant difference") == 9
    md = paired_markdown(paired.assign(a="sff|x"), survival_summary(runs), logrank, ALPHA)
    assert "sff\\|x" in md and "![survival at high](survival_high.png)" in md
