"""The benchmark's paired statistics as text and pictures: `paired.md` (paired differences with
bootstrap intervals and Wilcoxon p, Kaplan-Meier summaries, log-rank p), one survival plot per
level (`survival_<level>.png`) and the claims paragraph of the README, every claim with its
p-value. Inputs are the tables of `sffaudit.bench.stats` (this layer computes nothing new):

- paired: level, a, b, metric, n_pairs, mean_a, mean_b, mean_diff, ci_low, ci_high, p_wilcoxon;
- survival: level, policy, runs, collisions, censored_at_length, km_end, median_steps;
- logrank: level, a, b, runs_a, runs_b, collisions_a, collisions_b, z, p_logrank.
A claim of a difference is made only where p < alpha; elsewhere "no significant difference".
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from sffaudit import atomic
from sffaudit.report.images import new_figure

METRIC_WORDS = {"arrivals": "arrivals", "accident_free_steps": "accident-free steps"}
COLORS = {"none": "#9aa9b8", "autopilot": "#1f77b4", "rss": "#ff7f0e", "sff": "#2ca02c",
          "sff-predictor": "#7b2d8b"}  # fmt: skip


def md_text(text: object) -> str:
    """A string from the data, escaped for Markdown (table cells and running text)."""
    out = str(text).replace("\\", "\\\\").replace("\n", " ")
    for ch in "|*_`[]<>#":
        out = out.replace(ch, "\\" + ch)
    return out


def _num(v: float, digits: int) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}f}"


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _p_is(p: float) -> str:
    """'p = 0.003', 'p < 0.001' or 'p n/a'."""
    text = _p(p)
    return f"p {text}" if text.startswith("<") or text == "n/a" else f"p = {text}"


def _digits(metric: str) -> int:
    return 0 if metric == "accident_free_steps" else 2


def _interval(r: Mapping[str, float]) -> str:
    """'+0.40 [0.10, 0.70]' for a paired row (the mean difference and its interval)."""
    k = _digits(str(r["metric"]))
    sign = "+" if r["mean_diff"] >= 0 else ""
    return f"{sign}{_num(r['mean_diff'], k)} [{_num(r['ci_low'], k)}, {_num(r['ci_high'], k)}]"


def paired_markdown(
    paired: pd.DataFrame, survival: pd.DataFrame, logrank: pd.DataFrame, alpha: float
) -> str:
    """paired.md: one section per level with the paired differences, the KM summary per policy
    and the log-rank tests."""
    lines = [
        "# Benchmark: paired comparisons and survival",
        "",
        "Paired differences a - b over the seeds both policies ran at a level (mean, percentile "
        "bootstrap 95 % interval of the mean, two-sided Wilcoxon signed-rank p). Survival: "
        "Kaplan-Meier estimate of the time to the first ego collision, a run without one "
        "censored at its length; log-rank p per pair. p-values are per comparison, not adjusted "
        f"for multiplicity; a difference counts as significant at p < {alpha:g}. With n pairs "
        "(no zero difference) the smallest Wilcoxon p is 2 / 2^n: 0.0625 for 5.",
    ]
    levels = list(dict.fromkeys([*survival.get("level", []), *paired.get("level", [])]))
    for level in levels:
        lines += ["", f"## {md_text(level)}", ""]
        sub = paired[paired["level"] == level] if not paired.empty else paired
        if not sub.empty:
            lines += ["| a | b | metric | pairs | mean a | mean b | a - b [95 % CI] | "
                      "Wilcoxon p |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
            for r in sub.to_dict("records"):
                k = _digits(r["metric"])
                d = _interval(r)
                lines.append(
                    f"| {md_text(r['a'])} | {md_text(r['b'])} | {METRIC_WORDS[r['metric']]} "
                    f"| {r['n_pairs']} | {_num(r['mean_a'], k)} | {_num(r['mean_b'], k)} "
                    f"| {d} | {_p(r['p_wilcoxon'])} |"
                )
            lines.append("")
        lines += ["| policy | runs | runs with a collision | KM survival at run end | median "
                  "steps to collision |", "|---|---|---|---|---|"]  # fmt: skip
        for r in survival[survival["level"] == level].to_dict("records"):
            m = r["median_steps"]
            median = f"{m:.0f}" if np.isfinite(m) else "not reached"
            lines.append(
                f"| {md_text(r['policy'])} | {r['runs']} | {r['collisions']} "
                f"| {r['km_end']:.3f} | {median} |"
            )
        sub = logrank[logrank["level"] == level] if not logrank.empty else logrank
        if not sub.empty:
            lines += ["", "| a | b | collisions a / runs | collisions b / runs | log-rank p |",
                      "|---|---|---|---|---|"]  # fmt: skip
            for r in sub.to_dict("records"):
                lines.append(
                    f"| {md_text(r['a'])} | {md_text(r['b'])} | {r['collisions_a']} / "
                    f"{r['runs_a']} | {r['collisions_b']} / {r['runs_b']} | {_p(r['p_logrank'])} |"
                )
        lines.append("")
        lines.append(f"![survival at {md_text(level)}](survival_{level}.png)")
    if not survival.empty and not survival["censored_at_length"].all():
        lines += ["", "Some censored runs end before their run length: see runs.parquet."]
    return "\n".join(lines) + "\n"


def claims_paragraph(paired: pd.DataFrame, logrank: pd.DataFrame, alpha: float) -> str:
    """The README's claims, one bullet per policy pair and measure: the levels where a is
    significantly above or below b (paired difference, bootstrap interval, Wilcoxon p; for the
    time to the first collision the log-rank p), and "no significant difference" at the rest."""
    bullets = []
    pairs = list(dict.fromkeys(zip(paired.get("a", []), paired.get("b", []), strict=True)))
    for a, b in pairs:
        for metric, word in METRIC_WORDS.items():
            sub = paired[(paired["a"] == a) & (paired["b"] == b) & (paired["metric"] == metric)]
            more, fewer, same = [], [], []
            for r in sub.to_dict("records"):
                level, p = md_text(r["level"]), _p_is(r["p_wilcoxon"])
                if np.isfinite(r["p_wilcoxon"]) and r["p_wilcoxon"] < alpha:
                    cell = f"{level} (paired diff {_interval(r)}, {p})"
                    (more if r["mean_diff"] > 0 else fewer).append(cell)
                else:
                    same.append(f"{level} ({_interval(r)}, {p})")
            bullets.append(_bullet(a, b, word, f"more {word}", f"fewer {word}", more, fewer, same))
        sub = logrank[(logrank["a"] == a) & (logrank["b"] == b)] if not logrank.empty else logrank
        later, sooner, same = [], [], []
        for r in sub.to_dict("records"):
            counts = f"{r['collisions_a']}/{r['runs_a']} vs {r['collisions_b']}/{r['runs_b']}"
            cell = f"{md_text(r['level'])} (collisions {counts}, log-rank {_p_is(r['p_logrank'])})"
            if r["p_logrank"] < alpha:
                (sooner if r["z"] > 0 else later).append(cell)
            else:
                same.append(cell)
        if later or sooner or same:
            what = "time to the first collision"
            bullets.append(_bullet(a, b, what, f"a longer {what}", f"a shorter {what}", later,
                                   sooner, same))  # fmt: skip
    return "\n".join(bullets) + ("\n" if bullets else "")


def _bullet(a: str, b: str, what: str, up: str, down: str, more: list[str],
            fewer: list[str], same: list[str]) -> str:  # fmt: skip
    """'- **a vs b**, what: a has <up> than b at ...; a has <down> than b at ...; no significant
    difference at ...'."""
    ea, eb = md_text(a), md_text(b)
    parts = []
    if more:
        parts.append(f"{ea} has {up} than {eb} at " + ", ".join(more))
    if fewer:
        parts.append(f"{ea} has {down} than {eb} at " + ", ".join(fewer))
    if same:
        parts.append("no significant difference at " + ", ".join(same))
    return f"- **{ea} vs {eb}**, {what}: " + "; ".join(parts) + "."


def survival_plot(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    level: str,
    target: Path,
    runs: Mapping[str, int] | None = None,
) -> Path:
    """Kaplan-Meier step curves (policy -> (t, S) vertices, `stats.km_curves`) of one level,
    the legend giving each policy's number of runs (`runs`, when given); written atomically as
    PNG."""
    fig = new_figure(6.4, 3.8)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.9, bottom=0.14)
    ax = fig.add_subplot(1, 1, 1)
    for j, (policy, (t, s)) in enumerate(curves.items()):
        color = COLORS.get(policy, ("#8c564b", "#e377c2", "#17becf")[j % 3])
        label = f"{policy} ({runs[policy]} runs)" if runs and policy in runs else policy
        dash = ("-", "--", "-.", ":")[j % 4]  # curves that coincide (often at 1.0) stay visible
        lw = max(2.4 - 0.4 * j, 0.8)  # later curves thinner, drawn over the earlier ones
        ax.step(t, s, where="post", label=label, color=color, lw=lw, ls=dash)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("steps")
    ax.set_ylabel("share of runs without an ego collision")
    ax.set_title(f"Kaplan-Meier survival to the first ego collision: {level}", fontsize=10)
    ax.grid(True, color="#e5e5e5")
    ax.legend(fontsize=8, frameon=False, loc="lower left")
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return atomic.write_with(target, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
