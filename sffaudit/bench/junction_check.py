"""Does RSS warn about the car the ego hits? For every at-fault ego collision in a set of audit
outputs: the partner, and when the recomputed RSS state was first dangerous against it.

    python -m sffaudit.bench.junction_check DIR [--lead-s 1.0]

DIR holds audit output folders (`sffaudit audit LOG -o DIR/NAME`, each with summary.json and
audit.parquet), directly or one level down. Per at-fault ego collision (summary.json
`collisions`, the ego among `at_fault`) it reads audit.parquet's `rss_dangerous_ids` (every
object RSS finds dangerous at a step) and prints one row:

- `warned_s` [s]: how long before contact RSS has been dangerous against the partner without
  a break up to the step before contact (0 if it is not dangerous then);
- `earliest_s` [s]: the earliest time before contact, within `LOOKBACK_S`, at which RSS was
  dangerous against the partner (NaN if never);

then a summary line: how many collisions had `warned_s >= lead_s`. One row per collision is a
dict built by `collision_row`; a further column is one more key there.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

LOOKBACK_S = 10.0  # how far before contact `earliest_s` looks [s]


def audit_dirs(root: Path) -> Iterator[Path]:
    """Audit output folders under `root` (itself, its children), sorted by path."""
    found = [p.parent for p in sorted(root.glob("summary.json"))]
    found += [p.parent for p in sorted(root.glob("*/summary.json"))]
    yield from found


def at_fault_ego_collisions(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The collisions of summary.json that involve the ego and put it at fault."""
    ego = int(summary["run"]["ego_id"])
    return [
        c
        for c in summary.get("collisions", [])
        if ego in (int(c["a_id"]), int(c["b_id"])) and ego in [int(a) for a in c["at_fault"]]
    ]


def dangerous_against(steps: pd.DataFrame, actor: int) -> np.ndarray:
    """(T,) bool: RSS finds `actor` dangerous at each step (audit.parquet `rss_dangerous_ids`)."""
    if "rss_dangerous_ids" not in steps:
        raise SystemExit(
            "audit.parquet has no rss_dangerous_ids column: re-run `sffaudit audit` with this "
            "version of sffaudit."
        )
    key = str(actor)
    return np.array([key in str(v).split(",") for v in steps["rss_dangerous_ids"]], dtype=bool)


def warning_times(t_s: np.ndarray, danger: np.ndarray, contact_row: int) -> tuple[float, float]:
    """(warned_s, earliest_s) [s] before the contact at row `contact_row` (see the module
    docstring), from the step times t_s (T,) [s] and danger (T,) bool."""
    t0 = float(t_s[contact_row])
    before = np.arange(contact_row)
    if before.size == 0:
        return 0.0, float("nan")
    warned = 0.0
    if danger[contact_row - 1]:
        quiet = np.flatnonzero(~danger[:contact_row])
        start = int(quiet[-1]) + 1 if quiet.size else 0
        warned = t0 - float(t_s[start])
    window = before[(t0 - t_s[before] <= LOOKBACK_S) & danger[before]]
    earliest = t0 - float(t_s[window[0]]) if window.size else float("nan")
    return warned, earliest


def collision_row(name: str, steps: pd.DataFrame, coll: dict[str, Any], ego: int) -> dict:
    """One printed row for collision `coll` of run `name` (steps: its audit.parquet)."""
    partner = int(coll["b_id"]) if int(coll["a_id"]) == ego else int(coll["a_id"])
    row = int(np.searchsorted(steps["step"].to_numpy(), int(coll["step"])))
    row = min(row, len(steps) - 1)
    warned, earliest = warning_times(
        steps["t_s"].to_numpy(dtype=float), dangerous_against(steps, partner), row
    )
    return {
        "run": name,
        "step": int(coll["step"]),
        "t_s": round(float(coll["t_s"]), 2),
        "partner": partner,
        "class": coll.get("geometric_class", ""),
        "warned_s": round(warned, 2),
        "earliest_s": round(earliest, 2),
    }


def check(root: Path) -> pd.DataFrame:
    """One row per at-fault ego collision of every audit output under `root`."""
    rows = []
    for d in audit_dirs(root):
        summary = json.loads((d / "summary.json").read_text())
        colls = at_fault_ego_collisions(summary)
        if not colls:
            continue
        steps = pd.read_parquet(d / "audit.parquet")
        ego = int(summary["run"]["ego_id"])
        rows.extend(collision_row(d.name, steps, c, ego) for c in colls)
    return pd.DataFrame(rows)


def summary_line(table: pd.DataFrame, n_runs: int, lead_s: float) -> str:
    n = len(table)
    ok = int((table["warned_s"] >= lead_s).sum()) if n else 0
    return (
        f"{n_runs} audited runs, {n} at-fault ego collisions; RSS dangerous against the partner "
        f"at least {lead_s:g} s before contact (without a break): {ok}/{n}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m sffaudit.bench.junction_check", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("dir", type=Path, help="folder of audit outputs (summary.json, audit.parquet)")
    ap.add_argument("--lead-s", type=float, default=1.0, help="required warning time [s]")
    args = ap.parse_args(argv)
    if not args.dir.is_dir():
        print(f"{args.dir} is not a folder of audit outputs.", file=sys.stderr)
        return 2
    table = check(args.dir)
    if len(table):
        print(table.to_string(index=False))
    print(summary_line(table, len(list(audit_dirs(args.dir))), args.lead_s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
