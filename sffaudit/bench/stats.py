"""Paired statistics of one benchmark table (runs.parquet): policy against policy on the shared
seeds, and survival of the time to the first ego collision.

Paired differences. Iteration i runs world seed `seed_base + i` for every policy and level, so
two policies' runs on the same (level, seed) are the same world with another ego. For each level
and policy pair (a, b) of `PAIRS` present in the table, and each metric of `PAIRED_METRICS`,
d = value(a) - value(b) per shared seed: its mean, a percentile-bootstrap 95 % interval of the
mean (`bootstrap_mean_ci`: `BOOTSTRAP_RESAMPLES` resamples of the seeds with replacement, numpy's
generator seeded with `BOOTSTRAP_SEED` afresh for every cell, all resamples in one array
operation) and the two-sided Wilcoxon signed-rank p (`sffaudit.bench.paired.wilcoxon_p`).

Survival. A run's time to the first ego collision is its `accident_free_steps` (the steps before
the collision's step, `sffaudit.metrics.safety`); a run without an ego collision
(`collisions == 0`) is censored at that same value, which is then its run length. Kaplan-Meier
estimate per (level, policy) (`kaplan_meier`, own vectorised estimator, checked against
scipy.stats.ecdf in the tests) and a log-rank test per policy pair and level
(scipy.stats.logrank; p = 1.0 when neither policy has a collision: nothing to test).

p-values are per comparison, not adjusted for the number of comparisons.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from sffaudit.bench.paired import wilcoxon_p
from sffaudit.errors import SffauditError
from sffaudit.log.names import LEVELS

PAIRS: tuple[tuple[str, str], ...] = (
    ("sff", "rss"),
    ("sff", "autopilot"),
    ("rss", "autopilot"),
    ("sff-predictor", "sff"),
    ("sff-predictor", "rss"),
    ("sff-predictor", "autopilot"),
)
"""The comparisons of interest, (a, b): differences are a - b."""
PAIRED_METRICS = ("arrivals", "accident_free_steps")
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 21
ALPHA = 0.05
"""A difference counts as significant when its p-value is below ALPHA."""


def bootstrap_mean_ci(
    diff: np.ndarray,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """Percentile-bootstrap interval (low, high) of the mean of `diff` ((n,) float, NaN left
    out): `resamples` means of n values drawn with replacement, one (resamples, n) index array,
    and their (1 -+ confidence) / 2 quantiles. (NaN, NaN) for an empty input."""
    d = np.asarray(diff, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, size=(resamples, d.size))].mean(axis=1)
    low, high = np.quantile(means, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return float(low), float(high)


def _levels(runs: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(runs["level"].astype(str)))
    return [lv for lv in LEVELS if lv in present] + sorted(set(present) - set(LEVELS))


def _check_unique(runs: pd.DataFrame) -> None:
    if runs.duplicated(["policy", "level", "seed"]).any():
        raise SffauditError("the runs table has more than one run per (policy, level, seed)")


def paired_differences(
    runs: pd.DataFrame, pairs: Sequence[tuple[str, str]] = PAIRS
) -> pd.DataFrame:
    """One row per (level, pair present, metric): level, a, b, metric, n_pairs, mean_a, mean_b,
    mean_diff (a - b), ci_low, ci_high (bootstrap 95 %, differences in seed order, so the rows'
    order in `runs` does not matter), p_wilcoxon. Levels in LEVELS order, pairs in `pairs`
    order; a pair with no shared seed at a level is left out."""
    _check_unique(runs)
    present = set(runs["policy"].astype(str))
    rows = []
    for level in _levels(runs):
        at = runs[runs["level"].astype(str) == level]
        for a, b in pairs:
            if a not in present or b not in present:
                continue
            joined = (  # by seed: the bootstrap draws by position, so the order is fixed
                at[at["policy"] == a]
                .merge(at[at["policy"] == b], on="seed", suffixes=("_a", "_b"))
                .sort_values("seed", kind="stable")
            )
            if joined.empty:
                continue
            for metric in PAIRED_METRICS:
                va = joined[f"{metric}_a"].to_numpy(dtype=np.float64)
                vb = joined[f"{metric}_b"].to_numpy(dtype=np.float64)
                ok = np.isfinite(va) & np.isfinite(vb)
                d = va[ok] - vb[ok]
                low, high = bootstrap_mean_ci(d)
                rows.append({
                    "level": level, "a": a, "b": b, "metric": metric, "n_pairs": int(ok.sum()),
                    "mean_a": float(va[ok].mean()) if ok.any() else float("nan"),
                    "mean_b": float(vb[ok].mean()) if ok.any() else float("nan"),
                    "mean_diff": float(d.mean()) if d.size else float("nan"),
                    "ci_low": low, "ci_high": high, "p_wilcoxon": wilcoxon_p(d),
                })  # fmt: skip
    return pd.DataFrame(rows)


def survival_data(runs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(time_steps (R,) float, collided (R,) bool) of the runs: time to the first ego collision,
    censored (collided False) at the run length (module docstring)."""
    return (
        runs["accident_free_steps"].to_numpy(dtype=np.float64),
        runs["collisions"].to_numpy(dtype=np.float64) > 0,
    )


def kaplan_meier(
    time_steps: np.ndarray, collided: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kaplan-Meier estimate of the survival function S(t) = P(T > t).

    time_steps (R,) float, collided (R,) bool (False: censored at time_steps). Returns, per
    distinct collision time t_k (K,) ascending: t_k, S(t_k) (survival just after t_k), the runs
    at risk at t_k (time >= t_k) and the collisions at t_k. S is 1 before t_0 and stays at its
    last value after t_{K-1}; K = 0 without a collision."""
    t = np.asarray(time_steps, dtype=np.float64)
    e = np.asarray(collided, dtype=bool)
    times, deaths = np.unique(t[e], return_counts=True)
    at_risk = t.size - np.searchsorted(np.sort(t), times, side="left")
    survival = np.cumprod(1.0 - deaths / at_risk)
    return times, survival, at_risk, deaths


def survival_at(times: np.ndarray, survival: np.ndarray, t: float) -> float:
    """S(t) of a `kaplan_meier` estimate (a right-continuous step function)."""
    k = int(np.searchsorted(times, t, side="right"))
    return 1.0 if k == 0 else float(survival[k - 1])


def logrank_p(
    time_a: np.ndarray, collided_a: np.ndarray, time_b: np.ndarray, collided_b: np.ndarray
) -> tuple[float, float]:
    """(z, p) of the two-sided log-rank test of two samples (scipy.stats.logrank); z > 0 when
    sample a collides more than expected under equal hazards. (0.0, 1.0) when neither collides."""
    from scipy.stats import CensoredData, logrank

    ca, cb = np.asarray(collided_a, bool), np.asarray(collided_b, bool)
    if not (ca.any() or cb.any()):
        return 0.0, 1.0
    res = logrank(
        CensoredData.right_censored(np.asarray(time_a, float), ~ca),
        CensoredData.right_censored(np.asarray(time_b, float), ~cb),
    )
    return float(res.statistic), float(res.pvalue)


def survival_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (level, policy): runs, collisions (runs with one), censored_at_length (all
    censored runs end at the run length: True/False), km_end (S at the longest run length),
    median_steps (first t with S <= 0.5, NaN if never)."""
    rows = []
    for level in _levels(runs):
        at = runs[runs["level"].astype(str) == level]
        for policy in dict.fromkeys(at["policy"].astype(str)):
            g = at[at["policy"] == policy]
            t, e = survival_data(g)
            times, s, _, _ = kaplan_meier(t, e)
            length = g["steps"].to_numpy(dtype=np.float64)
            below = np.flatnonzero(s <= 0.5)
            rows.append({
                "level": level, "policy": policy, "runs": len(g), "collisions": int(e.sum()),
                "censored_at_length": bool(np.all(t[~e] == length[~e])),
                "km_end": survival_at(times, s, float(length.max())),
                "median_steps": float(times[below[0]]) if below.size else float("nan"),
            })  # fmt: skip
    return pd.DataFrame(rows)


def logrank_table(runs: pd.DataFrame, pairs: Sequence[tuple[str, str]] = PAIRS) -> pd.DataFrame:
    """One row per (level, pair present): level, a, b, runs_a, runs_b, collisions_a,
    collisions_b, z, p_logrank (all runs of each policy at the level, paired or not)."""
    _check_unique(runs)
    present = set(runs["policy"].astype(str))
    rows = []
    for level in _levels(runs):
        at = runs[runs["level"].astype(str) == level]
        for a, b in pairs:
            ga, gb = at[at["policy"] == a], at[at["policy"] == b]
            if a not in present or b not in present or ga.empty or gb.empty:
                continue
            (ta, ea), (tb, eb) = survival_data(ga), survival_data(gb)
            z, p = logrank_p(ta, ea, tb, eb)
            rows.append({
                "level": level, "a": a, "b": b, "runs_a": len(ga), "runs_b": len(gb),
                "collisions_a": int(ea.sum()), "collisions_b": int(eb.sum()),
                "z": z, "p_logrank": p,
            })  # fmt: skip
    return pd.DataFrame(rows)


def km_curves(runs: pd.DataFrame, level: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """policy -> (t (K+2,), S (K+2,)) step-function vertices of the KM curve at `level`, from
    (0, 1) to (longest run length, S at its end): ready for a `where="post"` step plot."""
    at = runs[runs["level"].astype(str) == level]
    out = {}
    for policy in dict.fromkeys(at["policy"].astype(str)):
        g = at[at["policy"] == policy]
        times, s, _, _ = kaplan_meier(*survival_data(g))
        end = float(g["steps"].max())
        last = float(s[-1]) if s.size else 1.0
        out[policy] = (np.r_[0.0, times, end], np.r_[1.0, s, last])
    return out
