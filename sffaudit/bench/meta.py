"""`bench_meta.json`: the benchmark's provenance, computed from runs.parquet alone (no key is
typed by hand, and a resumed table gives the same figures for the rows it reused).

Each run row carries its own provenance (`sffaudit.bench.units`). From them:
- `wall_s_total`: the sum over sessions (one `bench table` call each, the row's `session`) of
  the session's wall span, last `ended_unix_s` minus first `started_unix_s` of the runs it
  computed. The time between sessions (an interrupted table resumed later) is not counted, and
  neither is a session's set-up before its first run starts nor the writing of the table after
  its last run ends (seconds). A run reused by a resume belongs to the session that computed it.
- `cpu_s_total`, `record_s_total`, `audit_s_total`, `run_wall_s_total`: sums over runs of
  `cpu_s` (worker CPU seconds), `record_s`, `audit_s` (wall seconds of the stages) and
  `wall_s` (wall seconds of each run).
- the grid: runs per policy, levels, steps, iterations per policy, seed bases and the seed
  range, and whether every seed lies in the evaluation range (>= `units.EVAL_SEED_BASE`);
- the town presets (None for a table written before runs recorded their town), the code
  versions (commits), predictor checkpoints and machines (cpu model, cores) seen.
A figure whose columns a runs table lacks (one written before the runs recorded it) is None.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from sffaudit.bench.units import EVAL_SEED_BASE
from sffaudit.log.names import LEVELS, POLICIES


def _present(runs: pd.DataFrame, *columns: str) -> bool:
    return all(c in runs.columns and runs[c].notna().all() for c in columns)


def _total(runs: pd.DataFrame, column: str) -> float | None:
    return float(runs[column].astype(float).sum()) if _present(runs, column) else None


def _unique(runs: pd.DataFrame, column: str) -> list[Any] | None:
    if column not in runs.columns:
        return None
    return sorted({v for v in runs[column].tolist() if isinstance(v, str) and v})


def _ordered(values: pd.Series, preferred: tuple[str, ...]) -> list[str]:
    present = set(values.astype(str))
    return [v for v in preferred if v in present] + sorted(present - set(preferred))


def sessions(runs: pd.DataFrame) -> list[dict[str, Any]]:
    """One entry per session (ordered by start): session, runs, wall_s (its span), cpu_s.
    Empty when the runs lack the columns."""
    if not _present(runs, "session", "started_unix_s", "ended_unix_s", "cpu_s"):
        return []
    g = runs.groupby("session", sort=True)
    span = g["ended_unix_s"].max() - g["started_unix_s"].min()
    return [
        {"session": str(s), "runs": int(n), "wall_s": float(w), "cpu_s": float(c)}
        for s, n, w, c in zip(span.index, g.size(), span, g["cpu_s"].sum(), strict=True)
    ]


def bench_meta(runs: pd.DataFrame) -> dict[str, Any]:
    """The provenance dict of a runs table (module docstring); JSON-serialisable."""
    seeds = runs["seed"].to_numpy(dtype=np.int64)
    if "seed_base" in runs.columns:
        bases = runs["seed_base"].to_numpy(dtype=np.int64)
    else:  # a table written before the seed base was recorded: iteration i ran seed base + i
        bases = seeds - runs["iteration"].to_numpy(dtype=np.int64)
    per_session = sessions(runs)
    machines = None
    if _present(runs, "cpu_model", "cpu_cores"):
        pairs = runs[["cpu_model", "cpu_cores"]].drop_duplicates().sort_values("cpu_model")
        machines = [
            {"cpu_model": str(m), "cpu_cores": int(c)}
            for m, c in pairs.itertuples(index=False)
        ]
    policies = _ordered(runs["policy"], (*POLICIES, "sff-predictor"))
    return {
        "runs": len(runs),
        "runs_per_policy": {p: int((runs["policy"] == p).sum()) for p in policies},
        "iterations_per_policy": {
            p: int(runs.loc[runs["policy"] == p, "iteration"].nunique()) for p in policies
        },
        "levels": _ordered(runs["level"], LEVELS),
        "steps": sorted(int(s) for s in runs["steps"].unique()),
        "seed_bases": sorted(int(b) for b in np.unique(bases)),
        "seed_range": [int(seeds.min()), int(seeds.max())] if seeds.size else None,
        "evaluation_seeds": bool(seeds.size and seeds.min() >= EVAL_SEED_BASE),
        "towns": _unique(runs, "town"),
        "code_versions": _unique(runs, "code_version"),
        "predictor_sha256": _unique(runs, "predictor_sha256"),
        "machines": machines,
        "sessions": per_session,
        "wall_s_total": float(sum(s["wall_s"] for s in per_session)) if per_session else None,
        "cpu_s_total": _total(runs, "cpu_s"),
        "run_wall_s_total": _total(runs, "wall_s"),
        "record_s_total": _total(runs, "record_s"),
        "audit_s_total": _total(runs, "audit_s"),
    }
