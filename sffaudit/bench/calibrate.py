"""`sffaudit bench calibrate`: how dangerous a town is, measured with the blind ego.

The seed paper's `none` policy (drive the route, brake for nothing) crashes after 406 / 333 /
337 / 318 steps on average at aggression no / low / intermediate / high in CARLA's Town10; a
town whose blind ego lasts as long exposes a policy to as much danger. For every town preset
and level, `iterations` runs of the `none` ego (world seeds seed_base + i, the paired design of
`bench table`) are recorded and audited by the benchmark's own work unit
(`sffaudit.bench.units.run_unit`: `accident_free_steps` is the audit's metric), on the process
pool of `sffaudit.parallel`; each worker then counts, from the log alone, what the town's
traffic did while the run lasted:

- NPC-NPC collisions: collision events between two actors neither of which is the ego;
- red-light runs: red-light events (an actor crossing a stop line on red) of NPCs;
- blind lane changes: lane-change events of an NPC that carries the IGNORING_VEHICLES flag at
  that step (the simulator raises it for a lane change started without looking, and keeps it
  until the change ends); the other lane changes are counted too.

Rates are pooled: the sum of the counts over the runs of a cell divided by their simulated time
(accident-free runs end at the ego's collision, so a cell holds minutes, not hours: the counts
and the hours are in the table). Writes `calibration.md`, `calibration.csv` (one row per town
and level) and `calibration_runs.csv` (one row per run) into the output folder.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sffaudit import atomic
from sffaudit.bench.units import WorkUnit, run_unit
from sffaudit.errors import ConfigError
from sffaudit.log.names import LEVELS, TOWNS
from sffaudit.log.types import ActorFlag
from sffaudit.provenance import git_commit

TUNING_SEED_LIMIT = 50000
"""Seeds at or above this are the evaluation range (issue 21); tuning stays below."""
BAND = 0.25
"""The calibration goal: the blind ego's mean within +-25 % of the paper's."""
COUNT_COLUMNS = (
    "npc_npc_collisions",
    "npc_red_light_runs",
    "npc_blind_lane_changes",
    "npc_lane_changes",
)


def paper_none_steps() -> dict[str, float]:
    """The paper's accident-free steps of the `none` policy per level (its Table 1)."""
    from sffaudit.report.bench_table import PAPER_TABLE1

    return {lv: float(PAPER_TABLE1[("none", lv)]["accident_free_steps"]) for lv in LEVELS}


def traffic_counts(log: Any) -> dict[str, float]:
    """What the NPCs did in one log (a `sffaudit.log.RunLog`): the `COUNT_COLUMNS` counts and
    `sim_s`, the simulated time the log covers [s]."""
    ev, ego = log.events, int(log.meta.ego_id)
    series = log.states
    kind = ev["kind"].astype(str).to_numpy() if len(ev) else np.zeros(0, str)
    actor = ev["actor"].to_numpy(np.int64) if len(ev) else np.zeros(0, np.int64)
    other = ev["other"].to_numpy(np.int64) if len(ev) else np.zeros(0, np.int64)
    npc = actor != ego
    lane_change = (kind == "lane_change") & npc
    blind = 0
    if lane_change.any():
        row_of = {int(s): i for i, s in enumerate(series.steps)}
        col_of = {int(a): j for j, a in enumerate(series.ids)}
        steps = ev["step"].to_numpy(np.int64)[lane_change]
        rows = np.array([row_of.get(int(s), -1) for s in steps])
        cols = np.array([col_of.get(int(a), -1) for a in actor[lane_change]])
        ok = (rows >= 0) & (cols >= 0)
        flags = series.flags[rows[ok], cols[ok]]
        blind = int(np.count_nonzero(flags & np.uint32(ActorFlag.IGNORING_VEHICLES)))
    return {
        "npc_npc_collisions": float(np.count_nonzero((kind == "collision") & npc & (other != ego))),
        "npc_red_light_runs": float(np.count_nonzero((kind == "red_light") & npc)),
        "npc_blind_lane_changes": float(blind),
        "npc_lane_changes": float(np.count_nonzero(lane_change)),
        "sim_s": float(series.n_steps * log.meta.dt_s),
    }


def calibration_unit(unit: WorkUnit) -> dict[str, Any]:
    """`run_unit` (record, audit, summarise; resumable) plus `traffic_counts` of its log."""
    from sffaudit.log import read

    row = run_unit(unit)
    return {**row, **traffic_counts(read(Path(unit.runs_dir) / row["log"]))}


def make_units(
    iterations: int, steps: int, seed_base: int, towns: Sequence[str], levels: Sequence[str],
    runs_dir: Path,
) -> list[WorkUnit]:
    """The `none` runs of every town and level, validated (`ConfigError` before any work):
    iteration-major, one runs folder per town (`runs_dir / town`)."""
    bad = [t for t in towns if t not in TOWNS] + [lv for lv in levels if lv not in LEVELS]
    if bad or not towns or not levels:
        raise ConfigError(
            f"unknown or missing towns / levels {bad}; towns: {', '.join(TOWNS)}; "
            f"levels: {', '.join(LEVELS)}."
        )
    if iterations <= 0 or steps <= 0:
        raise ConfigError("--iterations and --steps must be positive.")
    if seed_base < 0:
        raise ConfigError(f"--seed-base must not be negative, got {seed_base}.")
    code = git_commit()
    return [
        WorkUnit("none", lv, i, steps, str(runs_dir / t), code_version=code, town=t,
                 seed_base=seed_base)
        for i in range(iterations)
        for t in towns
        for lv in levels
    ]


def summarise(runs: pd.DataFrame, paper: dict[str, float] | None = None) -> pd.DataFrame:
    """One row per (town, level): the blind ego's accident-free steps (mean, 95 % half-width,
    the paper's value, the ratio, whether within the band, how many runs reached the step cap)
    and the pooled per-hour rates of `COUNT_COLUMNS`."""
    from sffaudit.report.stats import mean_ci95

    paper = paper_none_steps() if paper is None else paper
    out = []
    for town in [t for t in TOWNS if t in set(runs["town"])]:
        for level in [lv for lv in LEVELS if lv in set(runs["level"])]:
            g = runs[(runs["town"] == town) & (runs["level"] == level)]
            if g.empty:
                continue
            afs = g["accident_free_steps"].to_numpy(np.float64)
            mean, half, n = mean_ci95(afs)
            ref = paper.get(level, float("nan"))
            hours = float(g["sim_s"].sum()) / 3600.0
            row: dict[str, Any] = {
                "town": town,
                "level": level,
                "runs": n,
                "seeds": f"{int(g['seed'].min())}-{int(g['seed'].max())}",
                "none_accident_free_steps_mean": mean,
                "none_accident_free_steps_ci95": half,
                "none_accident_free_steps_median": float(np.median(afs)),
                "runs_at_step_cap": int(np.count_nonzero(afs >= g["steps"].to_numpy())),
                "paper_none_accident_free_steps": ref,
                "ratio_to_paper": mean / ref if ref else float("nan"),
                "within_band": bool(abs(mean / ref - 1.0) <= BAND) if ref else False,
                "simulated_h": hours,
            }
            for c in COUNT_COLUMNS:
                row[c] = float(g[c].sum())
                row[f"{c}_per_h"] = row[c] / hours if hours > 0 else float("nan")
            out.append(row)
    return pd.DataFrame(out)


def markdown(table: pd.DataFrame, command: str) -> str:
    """The calibration table as Markdown; every embedded string escaped."""
    from sffaudit.report.trace_md import md_escape

    head = (
        "| town | level | runs | seeds | none accident-free steps (mean ± 95 %) | median "
        "| at cap | paper | ratio | within ±25 % | NPC-NPC coll. /h | red-light runs /h "
        "| blind lane changes /h | lane changes /h | simulated h |"
    )
    lines = [
        "# Exposure calibration: the blind ego against the paper",
        "",
        f"Written by `{md_escape(command)}`. Each run drives the `none` ego (route at the speed "
        "limit, brakes for nothing) until its first collision or the step cap; accident-free "
        "steps are the audit's metric. `paper`: Suk, Kim et al. 2022, Table 1, `none` row "
        "(CARLA Town10, 50 iterations). Rates per simulated hour, pooled over the runs of a "
        "cell (counts from the logs: collision events between two NPCs; red-light events of "
        "NPCs; lane-change events of NPCs flagged IGNORING_VEHICLES, i.e. started without "
        "looking).",
        "",
        head,
        "|" + "---|" * (head.count("|") - 1),
    ]
    for r in table.to_dict("records"):
        lines.append(
            f"| {md_escape(r['town'])} | {md_escape(r['level'])} | {r['runs']} "
            f"| {md_escape(r['seeds'])} "
            f"| {r['none_accident_free_steps_mean']:.0f} "
            f"± {r['none_accident_free_steps_ci95']:.0f} "
            f"| {r['none_accident_free_steps_median']:.0f} | {r['runs_at_step_cap']} "
            f"| {r['paper_none_accident_free_steps']:.0f} | {r['ratio_to_paper']:.2f} "
            f"| {'yes' if r['within_band'] else 'no'} "
            f"| {r['npc_npc_collisions_per_h']:.1f} | {r['npc_red_light_runs_per_h']:.1f} "
            f"| {r['npc_blind_lane_changes_per_h']:.1f} | {r['npc_lane_changes_per_h']:.1f} "
            f"| {r['simulated_h']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def run_calibration(
    *,
    iterations: int = 50,
    steps: int = 5000,
    seed_base: int = 1000,
    towns: Iterable[str] = TOWNS,
    levels: Iterable[str] = LEVELS,
    workers: int = 0,
    out_dir: Path = Path("reports/bench"),
    allow_evaluation_seeds: bool = False,
    command: str = "sffaudit bench calibrate",
) -> str:
    """Run the calibration and write its files into `out_dir`; returns a one-line summary.
    Seeds reaching the evaluation range (>= `TUNING_SEED_LIMIT`) need `allow_evaluation_seeds`
    (the integrator's published run), so tuning cannot touch them by accident."""
    from sffaudit.parallel import run
    from sffaudit.progress import progress_bar

    if seed_base + iterations > TUNING_SEED_LIMIT and not allow_evaluation_seeds:
        raise ConfigError(
            f"seeds {seed_base}-{seed_base + iterations - 1} reach the evaluation range "
            f"(>= {TUNING_SEED_LIMIT}); tune below it, or pass --evaluation for the published run."
        )
    out_dir = Path(out_dir)
    units = make_units(iterations, steps, seed_base, list(towns), list(levels),
                       out_dir / "calibration_runs")
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = [{} for _ in units]
    with progress_bar(len(units), "bench calibrate") as advance:
        for i, row in run(calibration_unit, units, workers=workers):
            rows[i] = row
            advance()
    wall_s = time.perf_counter() - t0
    runs = pd.DataFrame(rows)
    table = summarise(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    keep = ["town", "level", "iteration", "seed", "steps", "steps_recorded",
            "accident_free_steps", "sim_s", *COUNT_COLUMNS, "log_sha256", "code_version"]
    atomic.write_text(out_dir / "calibration_runs.csv", runs[keep].to_csv(index=False))
    atomic.write_text(out_dir / "calibration.csv", table.to_csv(index=False))
    atomic.write_text(out_dir / "calibration.md", markdown(table, command))
    n_ok = int(table["within_band"].sum())
    return (
        f"{len(rows)} runs in {wall_s:,.0f} s; {n_ok}/{len(table)} cells within ±25 % of the "
        f"paper; table: {out_dir / 'calibration.md'}"
    )

