"""Paired comparison of two benchmark runs (`sffaudit bench table`'s runs.parquet, before and
after a change), seed by seed.

The table's design is paired: iteration i uses world seed seed_base + i for every policy and
level, so the same (policy, level, seed) in two runs.parquet files is the same world with a
changed ego (or audit). `paired_compare` joins the two on (policy, level, seed), keeps the
pairs present in both (and, with `policies`, the policies given), and per (policy, level) and
metric reports the means before and after over those pairs, the mean paired difference, and a
Wilcoxon signed-rank test of the differences (scipy, two-sided, zero differences dropped:
`zero_method="wilcox"`); p is 1.0 when every difference is zero (nothing to test), NaN with
fewer than 1 usable pair. A pair missing a metric's value (NaN, e.g. no finite min TTC) is left
out of that metric.

Metrics (`METRICS`: output name -> how a run's value is read): the run columns as logged, and
hard_brakes_per_km = hard_brakes / (distance_driven_m / 1000) per run (NaN for a run that did
not move); the benchmark table pools this one as total brakes / total km, which
`pooled_per_km` gives for the same pairs.

Command line: `python -m sffaudit.bench.paired BEFORE.parquet AFTER.parquet [--policies rss]
[--out comparison.md]` prints (or writes) the Markdown table; bad input: one line, exit 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sffaudit.errors import SffauditError
from sffaudit.log.names import LEVELS

KEY = ("policy", "level", "seed")
METRICS = {
    "arrivals": "arrivals",
    "accident_free_steps": "accident_free_steps",
    "at_fault_collisions": "at_fault_collisions",
    "hard_brakes_per_km": None,  # derived per run (module docstring)
    "min_ttc_s": "min_ttc_s",
}


def load_runs(path: str | Path) -> pd.DataFrame:
    """A runs.parquet file, checked for the columns the comparison reads."""
    path = Path(path)
    try:
        df = pd.read_parquet(path)
    except (OSError, ValueError) as e:
        raise SffauditError(f"{path}: not a readable runs.parquet ({e.__class__.__name__})") from e
    need = set(KEY) | {"hard_brakes", "distance_driven_m"} | {c for c in METRICS.values() if c}
    missing = sorted(need - set(df.columns))
    if missing:
        raise SffauditError(f"{path}: runs.parquet lacks columns {missing}")
    return df


def metric_values(df: pd.DataFrame, name: str) -> np.ndarray:
    """(R,) float: metric `name` of each run (module docstring)."""
    if name == "hard_brakes_per_km":
        km = df["distance_driven_m"].to_numpy(float) / 1000.0
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(km > 0, df["hard_brakes"].to_numpy(float) / km, np.nan)
    return df[METRICS[name]].to_numpy(float)


def wilcoxon_p(diff: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (NaN dropped); 1.0 when all
    are zero, NaN when none is left."""
    from scipy.stats import wilcoxon

    d = diff[np.isfinite(diff)]
    if d.size == 0:
        return float("nan")
    if not np.any(d != 0):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def pooled_per_km(df: pd.DataFrame) -> float:
    """Total hard brakes / total km driven of the runs in df (the table's pooled rate)."""
    km = float(np.nansum(df["distance_driven_m"].to_numpy(float))) / 1000.0
    return float(np.nansum(df["hard_brakes"].to_numpy(float)) / km) if km > 0 else float("nan")


def paired_compare(
    before: str | Path | pd.DataFrame,
    after: str | Path | pd.DataFrame,
    policies: Sequence[str] | None = None,
) -> pd.DataFrame:
    """One row per (policy, level, metric): n_pairs, before_mean, after_mean, mean_diff (after -
    before, over the pairs), p_wilcoxon; for hard_brakes_per_km also before_pooled /
    after_pooled. Levels in the order of `sffaudit.log.names.LEVELS`, unknown ones after."""
    b = before if isinstance(before, pd.DataFrame) else load_runs(before)
    a = after if isinstance(after, pd.DataFrame) else load_runs(after)
    if policies is not None:
        b, a = b[b["policy"].isin(policies)], a[a["policy"].isin(policies)]
    for name, df in (("before", b), ("after", a)):
        if df.duplicated(list(KEY)).any():
            raise SffauditError(f"{name}: more than one run per (policy, level, seed)")
    joined = b.merge(a, on=list(KEY), suffixes=("_b", "_a"))
    rows = []
    for (policy, level), g in joined.groupby(["policy", "level"], sort=False):
        gb = g.rename(columns=lambda c: c[:-2] if c.endswith("_b") else c)
        ga = g.rename(columns=lambda c: c[:-2] if c.endswith("_a") else c)
        for name in METRICS:
            vb, va = metric_values(gb, name), metric_values(ga, name)
            ok = np.isfinite(vb) & np.isfinite(va)
            row = {"policy": policy, "level": level, "metric": name, "n_pairs": int(ok.sum()),
                   "before_mean": float(vb[ok].mean()) if ok.any() else float("nan"),
                   "after_mean": float(va[ok].mean()) if ok.any() else float("nan"),
                   "mean_diff": float((va[ok] - vb[ok]).mean()) if ok.any() else float("nan"),
                   "p_wilcoxon": wilcoxon_p(va[ok] - vb[ok])}  # fmt: skip
            if name == "hard_brakes_per_km":
                row["before_pooled"], row["after_pooled"] = pooled_per_km(gb), pooled_per_km(ga)
            rows.append(row)
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    rank = {lv: i for i, lv in enumerate(dict.fromkeys([*LEVELS, *a["level"]]))}
    out["_rank"] = out["level"].map(rank)
    out = out.sort_values(["policy", "_rank"], kind="stable").drop(columns="_rank")
    return out.reset_index(drop=True)


def to_markdown(table: pd.DataFrame) -> str:
    """The comparison as a Markdown table (policy, level, metric, pairs, before -> after
    means, mean difference, Wilcoxon p, and the pooled rate for hard brakes per km)."""
    lines = ["| policy | level | metric | pairs | before | after | mean diff | Wilcoxon p "
             "| pooled before -> after |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in table.to_dict("records"):
        pooled = r.get("before_pooled", float("nan"))
        note = f"{pooled:.3g} -> {r['after_pooled']:.3g}" if np.isfinite(pooled) else ""
        lines.append(
            f"| {_md(r['policy'])} | {_md(r['level'])} | {r['metric']} | {r['n_pairs']} "
            f"| {r['before_mean']:.4g} | {r['after_mean']:.4g} | {r['mean_diff']:+.3g} "
            f"| {r['p_wilcoxon']:.3g} | {note} |"
        )
    return "\n".join(lines) + "\n"


def _md(text: object) -> str:
    """A string from the data, escaped for a Markdown table cell."""
    return str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m sffaudit.bench.paired", description=__doc__)
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--policies", default=None, help="comma-separated; default: all")
    ap.add_argument("--out", default=None, help="write the Markdown table here")
    args = ap.parse_args(argv)
    try:
        pol = args.policies.split(",") if args.policies else None
        md = to_markdown(paired_compare(args.before, args.after, pol))
    except SffauditError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.out:
        Path(args.out).write_text(md)
    else:
        print(md, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
