"""The benchmark table of many runs: per policy x aggression level, mean arrivals and mean
accident-free steps with 95 % t-intervals beside the seed paper's Table 1, plus at-fault
collisions, red-light violations, hard brakes per km, mean speed, min TTC and time in the unsafe
set (rho > 0). Writes `table.md`, `table.csv` and one grouped bar plot per headline metric."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from sffaudit import atomic
from sffaudit.errors import ConfigError
from sffaudit.log.names import LEVELS, POLICIES
from sffaudit.report.images import new_figure
from sffaudit.report.stats import mean_ci95

# The paper's columns none / autopilot / RSS / SFF; its SFF drives on LEARNED claimed sets, so
# its values sit beside our `sff-predictor` row, not beside `sff` (procedure claims, ours).
PAPER_POLICIES = ("none", "autopilot", "rss", "sff-predictor")
# How the Markdown table names a policy (the CSV keeps the run key).
POLICY_LABELS = {
    "sff": "sff (procedure claims, ours)",
    "sff-predictor": "sff-predictor (learned claims, the paper's method)",
}
# Suk, Kim et al. (NeurIPS 2022 ML4AD), Table 1: means of 50 iterations of 5000 steps.
PAPER_TABLE1: Mapping[tuple[str, str], Mapping[str, float]] = {
    (p, lv): {"arrivals": a, "accident_free_steps": s}
    for lv, row_a, row_s in (
        ("no", (0.26, 0.92, 0.30, 1.40), (406, 1690, 2115, 2495)),
        ("low", (0.18, 0.86, 0.40, 1.36), (333, 1506, 2427, 2287)),
        ("intermediate", (0.18, 0.78, 0.26, 1.24), (337, 1436, 2173, 2050)),
        ("high", (0.06, 0.52, 0.44, 1.00), (318, 1332, 2594, 1886)),
    )
    for p, a, s in zip(PAPER_POLICIES, row_a, row_s, strict=True)
}

HEADLINE = ("arrivals", "accident_free_steps")
# (output column, run column, how): "mean" over runs, or a special rule.
EXTRA_COLUMNS = (
    ("at_fault_collisions", "at_fault_collisions", "mean"),
    ("collisions", "collisions", "mean"),
    ("red_light_violations", "red_light_violations", "mean"),
    ("hard_brakes_per_km", "hard_brakes", "per_km"),
    ("mean_speed_mps", "mean_speed_mps", "mean"),
    ("min_ttc_s", "min_ttc_s", "mean"),
    ("time_rho_positive_s", "time_rho_positive_s", "mean"),
)
REQUIRED = ("policy", "level", *HEADLINE)


def _order(values: pd.Series, preferred: tuple[str, ...]) -> list[str]:
    present = list(dict.fromkeys(values.astype(str)))
    return [v for v in preferred if v in present] + sorted(v for v in present if v not in preferred)


def _col(group: pd.DataFrame, name: str) -> np.ndarray:
    if name not in group:
        return np.full(len(group), np.nan)
    return pd.to_numeric(group[name], errors="coerce").to_numpy(dtype=np.float64)


def summarize_runs(
    df_runs: pd.DataFrame, paper: Mapping[tuple[str, str], Mapping[str, float]] | None = None
) -> pd.DataFrame:
    """One row per (policy, level): n_runs, <metric>_mean, <metric>_ci95 (half-width) and
    paper_<metric> for the headline metrics, then the extra columns (means over runs; hard
    brakes per km pooled as total hard brakes / total km driven)."""
    missing = [c for c in REQUIRED if c not in df_runs.columns]
    if missing:
        raise ConfigError(f"the runs table lacks the columns {missing}; each run needs them.")
    paper = PAPER_TABLE1 if paper is None else paper
    rows = []
    policies = _order(df_runs["policy"], POLICIES)
    for level in _order(df_runs["level"], LEVELS):
        for policy in policies:
            g = df_runs[
                (df_runs["policy"].astype(str) == policy) & (df_runs["level"].astype(str) == level)
            ]
            if g.empty:
                continue
            row: dict[str, object] = {"policy": policy, "level": level, "n_runs": len(g)}
            ref = paper.get((policy, level), {})
            for name in HEADLINE:
                mean, half, _ = mean_ci95(_col(g, name))
                row[f"{name}_mean"], row[f"{name}_ci95"] = mean, half
                row[f"paper_{name}"] = float(ref.get(name, np.nan))
            for out, src, how in EXTRA_COLUMNS:
                v = _col(g, src)
                if how == "per_km":
                    km = np.nansum(_col(g, "distance_driven_m")) / 1000.0
                    row[out] = float(np.nansum(v) / km) if km > 0 else float("nan")
                else:
                    finite = v[np.isfinite(v)]
                    row[out] = float(finite.mean()) if finite.size else float("nan")
            rows.append(row)
    return pd.DataFrame(rows)


def _fmt(v: float, digits: int = 2) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}f}"


def _ci(mean: float, half: float, digits: int) -> str:
    if not np.isfinite(mean):
        return "n/a"
    return _fmt(mean, digits) + (f" ± {_fmt(half, digits)}" if np.isfinite(half) else "")


def table_markdown(table: pd.DataFrame) -> str:
    """The summary as a Markdown table (means ± 95 % CI half-widths, paper values beside)."""
    header = (
        "| level | policy | runs | arrivals | paper | accident-free steps | paper | at-fault coll. "
        "| red-light viol. | hard brakes /km | mean speed [m/s] | min TTC [s] | time rho>0 [s] |"
    )
    lines = [
        "# Benchmark: policies x aggression levels",
        "",
        "Means over runs with 95 % confidence half-widths (Student t). `paper`: Suk, Kim et al. "
        "2022, Table 1 (50 iterations of 5000 steps, CARLA); the paper's SFF drives on learned "
        "claimed sets, so its values sit beside `sff-predictor`.",
        "",
        header,
        "|" + "---|" * (header.count("|") - 1),
    ]
    for r in table.itertuples(index=False):
        d = r._asdict()
        lines.append(
            f"| {d['level']} | {POLICY_LABELS.get(d['policy'], d['policy'])} | {d['n_runs']} "
            f"| {_ci(d['arrivals_mean'], d['arrivals_ci95'], 2)} | {_fmt(d['paper_arrivals'])} "
            f"| {_ci(d['accident_free_steps_mean'], d['accident_free_steps_ci95'], 0)} "
            f"| {_fmt(d['paper_accident_free_steps'], 0)} "
            f"| {_fmt(d['at_fault_collisions'])} | {_fmt(d['red_light_violations'])} "
            f"| {_fmt(d['hard_brakes_per_km'])} | {_fmt(d['mean_speed_mps'])} "
            f"| {_fmt(d['min_ttc_s'])} | {_fmt(d['time_rho_positive_s'], 1)} |"
        )
    return "\n".join(lines) + "\n"


def bar_plot(table: pd.DataFrame, metric: str, target: Path) -> Path:
    """Grouped bars per level (one bar per policy) with 95 % intervals; the paper's values as
    black diamonds. Written atomically as PNG."""
    levels = list(dict.fromkeys(table["level"]))
    policies = list(dict.fromkeys(table["policy"]))
    fig = new_figure(9.0, 4.2)
    fig.subplots_adjust(left=0.09, right=0.985, top=0.9, bottom=0.12)
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(len(policies), 1)
    colors = ("#9aa9b8", "#1f77b4", "#ff7f0e", "#2ca02c", "#7b2d8b", "#8c564b")
    paper_drawn = False
    for j, policy in enumerate(policies):
        sub = table[table["policy"] == policy].set_index("level").reindex(levels)
        x = np.arange(len(levels)) + (j - (len(policies) - 1) / 2) * width
        mean = sub[f"{metric}_mean"].to_numpy(dtype=float)
        half = np.nan_to_num(sub[f"{metric}_ci95"].to_numpy(dtype=float))
        ax.bar(
            x,
            np.nan_to_num(mean),
            width * 0.92,
            yerr=half,
            capsize=3,
            label=policy,
            color=colors[j % len(colors)],
            error_kw={"lw": 0.9},
        )
        ref = sub[f"paper_{metric}"].to_numpy(dtype=float)
        if np.any(np.isfinite(ref)):
            ax.plot(x, ref, "D", color="black", ms=4, label=None if paper_drawn else "paper")
            paper_drawn = True
    ax.set_xticks(np.arange(len(levels)), levels)
    ax.set_xlabel("aggression level")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(f"{metric.replace('_', ' ')}: mean and 95 % CI per policy", fontsize=10)
    ax.grid(True, axis="y", color="#e5e5e5")
    ax.legend(fontsize=8, frameon=False, ncol=len(policies) + 1)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return atomic.write_with(target, lambda tmp: fig.savefig(tmp, format="png", dpi=110))


def write_bench_table(
    df_runs: pd.DataFrame,
    out_dir: str | Path,
    paper: Mapping[tuple[str, str], Mapping[str, float]] | None = None,
) -> dict[str, Path]:
    """Write table.md, table.csv, arrivals.png and accident_free_steps.png into `out_dir`.

    df_runs: one row per run with columns policy, level (and usually iteration, seed) and one
    column per metric name (arrivals, accident_free_steps, at_fault_collisions, ...). paper:
    (policy, level) -> {metric: value}; defaults to `PAPER_TABLE1`. Returns name -> path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = summarize_runs(df_runs, paper)
    paths = {
        "table.csv": atomic.write_text(out / "table.csv", table.to_csv(index=False)),
        "table.md": atomic.write_text(out / "table.md", table_markdown(table)),
    }
    for metric in HEADLINE:
        paths[f"{metric}.png"] = bar_plot(table, metric, out / f"{metric}.png")
    return paths
