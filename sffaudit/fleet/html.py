"""`fleet.html`: one self-contained page (inline CSS and PNG, no scripts, no external URLs) for a
fleet: what was audited, how often each triggering condition occurs per hour and per 1,000 km,
distributions of the key metrics, the worst moments with links into the per-log reports, and
the logs that failed to audit with their one-line reason. Every string from a log or the audit
goes through `esc` before it reaches the page.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from typing import Any
from urllib.parse import quote

import numpy as np
import pandas as pd

from sffaudit.fleet.tables import exposure, rates, worst_moments
from sffaudit.report.fmt import fmt_num
from sffaudit.report.html_parts import Html, esc, table
from sffaudit.report.images import new_figure, png_data_uri

# (metric column, axis label) of the distribution plots, in order.
DISTRIBUTIONS: tuple[tuple[str, str], ...] = (
    ("accident_free_steps", "accident-free steps"),
    ("min_ttc_s", "minimum TTC [s]"),
    ("time_rho_positive_s", "time with potential > 0 [s]"),
    ("rss_dangerous_time_s", "time RSS-dangerous [s]"),
    ("hard_brakes", "hard brakes"),
    ("mean_speed_mps", "mean speed [m/s]"),
    ("max_jerk_mps3", "max jerk [m/s^3]"),
    ("red_light_violations", "red-light violations"),
)


def _distributions_png(fleet: pd.DataFrame) -> str | None:
    """A grid of histograms of the metrics in DISTRIBUTIONS (valid, finite values only);
    None when no metric has a value."""
    present = [(c, label) for c, label in DISTRIBUTIONS if c in fleet]
    if not present or fleet.empty:
        return None
    n_cols = 4
    n_rows = (len(present) + n_cols - 1) // n_cols
    fig = new_figure(12.0, 2.4 * n_rows)
    fig.subplots_adjust(left=0.05, right=0.99, top=0.93, bottom=0.12, wspace=0.3, hspace=0.6)
    for i, (col, label) in enumerate(present):
        ax = fig.add_subplot(n_rows, n_cols, i + 1)
        values = pd.to_numeric(fleet[col], errors="coerce").to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        if values.size:
            lo, hi = float(values.min()), float(values.max())
            bins = 1 if hi == lo else min(20, max(5, values.size // 5))
            ax.hist(values, bins=bins, range=(lo - 0.5, hi + 0.5) if hi == lo else None,
                    color="#4c72b0")  # fmt: skip
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
        ax.set_title(f"{label} (n = {values.size})", fontsize=9)
        ax.tick_params(labelsize=8)
    return png_data_uri(fig, dpi=90)


def _link(log: str) -> Html:
    """The log's name as a link to its report (`logs/<name>/report.html`)."""
    return Html(f"<a href='logs/{esc(quote(log))}/report.html'>{esc(log)}</a>")


def _logs_section(fleet: pd.DataFrame) -> str:
    cols = ["log", "source", "policy", "level", "steps", "n_collisions", "n_at_fault_collisions",
            "n_triggers", "exposure_km", "exposure_h"]  # fmt: skip
    cols = [c for c in cols if c in fleet]
    rows = []
    for rec in fleet[cols].to_dict("records"):
        rows.append([_link(rec[c]) if c == "log" else fmt_num(rec[c]) for c in cols])
    body = table(cols, rows, num_cols=range(4, len(cols)))
    return f"<section id='logs'><h2>Logs ({len(fleet)})</h2>{body}</section>"


def _rates_section(tables: dict[str, pd.DataFrame]) -> str:
    exp = exposure(tables["fleet"])
    frame = rates(tables)
    rows = [
        (r.condition, r.count, r.logs, fmt_num(r.per_hour), fmt_num(r.per_1000_km))
        for r in frame.itertuples()
    ]
    return (
        "<section id='rates'><h2>How often: triggering conditions and collisions</h2>"
        f"<p>Exposure: {esc(fmt_num(exp['km']))} km and {esc(fmt_num(exp['h']))} h "
        f"({esc(exp['basis'])}: the ego's driving where a log has an ego, the sum over all "
        "vehicles for drives without one).</p>"
        + table(["condition", "count", "logs", "per hour", "per 1,000 km"], rows, (1, 2, 3, 4))
        + "</section>"
    )


def _worst_section(tables: dict[str, pd.DataFrame], top: int) -> str:
    worst = worst_moments(tables, top)
    rows = []
    for r in worst.itertuples():
        rows.append([_link(r.log), r.step, fmt_num(r.t_s), r.what, fmt_num(r.rho_m2s)])
    body = table(["log", "step", "t [s]", "what", "potential [m^2 s]"], rows, (1, 2, 4))
    return (
        f"<section id='worst'><h2>Worst moments of the fleet (top {top})</h2>"
        "<p>Collisions first, by the largest potential of the pair before the contact; then the "
        "explained moments, by the ego's potential. Each log name opens its report.</p>"
        f"{body}</section>"
    )


def _failures_section(failures: Sequence[dict[str, Any]]) -> str:
    rows = [(f["name"], f["path"], f["reason"]) for f in failures]
    return (
        f"<section id='failures'><h2>Logs that failed to audit ({len(failures)})</h2>"
        + table(["log", "file", "reason"], rows)
        + "</section>"
    )


def render_fleet_html(
    tables: dict[str, pd.DataFrame],
    failures: Sequence[dict[str, Any]],
    meta: dict[str, Any],
    top: int = 20,
) -> str:
    """The page. meta: facts of the run shown in the header (n_units, resumed, code, ...)."""
    css = resources.files("sffaudit.report").joinpath("report.css").read_text(encoding="utf-8")
    fleet = tables["fleet"]
    n_ok = len(fleet)
    n_coll = len(tables["collisions"])
    n_fault = int(fleet["n_at_fault_collisions"].sum()) if n_ok else 0
    verdict = (
        f"{n_ok} of {n_ok + len(failures)} logs audited ({len(failures)} failed); "
        f"{n_coll} collisions, {n_fault} with a party at fault; "
        f"{len(tables['triggers'])} triggering conditions."
    )
    png = _distributions_png(fleet)
    dist = (
        f"<img alt='distributions of the key metrics' src='{png}'>" if png
        else "<p class='na'>no data</p>"
    )  # fmt: skip
    header = "".join(
        f"<tr><td>{esc(k)}</td><td class='mono'>{esc(fmt_num(v))}</td></tr>"
        for k, v in meta.items()
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>sffaudit fleet audit</title><style>{css}</style></head><body>"
        f"<header><h1>Fleet audit: {n_ok + len(failures)} logs</h1>"
        f"<div class='sub'>{esc(meta.get('code', ''))}</div></header><main>"
        f"<section id='verdict' class='verdict{' bad' if n_fault or failures else ''}'>"
        f"<h2>Verdict</h2><p>{esc(verdict)}</p></section>"
        + _rates_section(tables)
        + "<section id='distributions'><h2>Distributions of the key metrics (one value per "
        f"log)</h2>{dist}</section>"
        + _worst_section(tables, top)
        + _failures_section(failures)
        + _logs_section(fleet)
        + f"<section id='run'><h2>This fleet audit</h2><table><tbody>{header}</tbody></table>"
        "</section></main></body></html>"
    )
