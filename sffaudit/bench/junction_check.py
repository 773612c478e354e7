"""Do RSS and TTC see the ego's at-fault collisions coming? One row per at-fault ego collision
in a set of audit outputs: the partner, when the recomputed RSS state was first dangerous
against it, and the minimum box-to-box TTC to it before contact.

    sffaudit record --policy none --aggression high --seed S -o DIR/none_S.mcap
    sffaudit audit DIR/none_S.mcap -o DIR/none_S --no-rrd
    python -m sffaudit.bench.junction_check DIR [--lead-s 1.0] [--window-s 2] [--threshold-s 2]

DIR holds audit output folders (each with summary.json and audit.parquet), directly or one
level down. Per at-fault ego collision (summary.json `collisions`, the ego among `at_fault`) a
row (`collision_row`, a dict: a further column is one more key there):

- `warned_s` [s]: how long before contact RSS has been dangerous against the partner without
  a break up to the step before contact (0 if it is not dangerous then), from audit.parquet's
  `rss_dangerous_ids` (every object RSS finds dangerous at a step);
- `earliest_s` [s]: the earliest time before contact, within `LOOKBACK_S`, at which RSS was
  dangerous against the partner (NaN if never);
- `junction`: either party drove on a junction connector in the TTC window;
- `min_ttc_s` [s]: the minimum constant-velocity box TTC (`criticality.ttc_cv`) of the ego to
  the partner over the steps in [t_contact - window_s, t_contact) (the contact step itself,
  where the boxes overlap and TTC is 0, is left out; inf if never finite), `ttc_step` its step;
- `ttc_lead_s` [s]: how long before contact TTC to the partner last rose to threshold_s or above
  (up to `LOOKBACK_S`);
- `audit_sees`: the audit's own step columns (`min_ttc_s`, `ttc_actor`) name the partner with a
  TTC below threshold_s in the window.

The TTC columns need the recording: the file named in summary.json `identity.log`, looked for
beside the audit folder and in DIR (NaN and a note when it is not found). Then two summary
lines. Exit status 0 when every at-fault collision passes both checks (RSS warned at least
lead_s before contact, min TTC below threshold_s), 1 otherwise, 2 on a usage error.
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

from sffaudit.log import RunLog, read
from sffaudit.metrics.criticality import box_rows, ttc_cv

LOOKBACK_S = 10.0  # how far before contact `earliest_s` and `ttc_lead_s` look [s]
NO_TTC = {"junction": None, "min_ttc_s": float("nan"), "ttc_step": -1, "ttc_lead_s": float("nan")}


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


def ttc_columns(
    log: RunLog, ego: int, partner: int, row: int, window_s: float, threshold_s: float
) -> dict[str, Any]:
    """The TTC columns (module docstring) of the contact at state row `row` of `log`."""
    s = log.states
    ego_col, p_col = s.column(ego), s.column(partner)
    n_win, n_back = int(round(window_s / log.dt_s)), int(round(LOOKBACK_S / log.dt_s))
    back = np.arange(max(row - n_back, 0), row)
    back = back[s.valid[back, ego_col] & s.valid[back, p_col]]
    ttc_back = ttc_cv(
        box_rows(s, back, np.full(back.size, ego_col)),
        box_rows(s, back, np.full(back.size, p_col)),
    )
    in_window = back >= row - n_win
    rows, ttc = back[in_window], ttc_back[in_window]
    k = int(np.argmin(ttc)) if ttc.size else -1
    best = float(ttc[k]) if ttc.size else float("inf")
    above = np.flatnonzero(ttc_back >= threshold_s)
    start = int(above[-1]) + 1 if above.size else 0
    lead = float(s.t_s[row] - s.t_s[back[start]]) if start < back.size else 0.0
    lanes = s.lane[rows][:, [ego_col, p_col]].astype(int).ravel()
    lanes = lanes[(lanes >= 0) & (lanes < log.road_map.n_lanes)]
    return {
        "junction": bool((log.road_map.junction[lanes] >= 0).any()),
        "min_ttc_s": round(best, 3),
        "ttc_step": int(s.steps[rows[k]]) if np.isfinite(best) else -1,
        "ttc_lead_s": round(lead, 2),
    }


def audit_sees(
    steps: pd.DataFrame, partner: int, contact_row: int, n_window: int, thr: float
) -> bool:
    """The audit's step columns name `partner` with a TTC below `thr` [s] in the `n_window`
    rows before `contact_row`."""
    if not {"min_ttc_s", "ttc_actor"} <= set(steps.columns):
        return False
    a = steps.iloc[max(contact_row - n_window, 0) : contact_row]
    return bool(((a["ttc_actor"] == partner) & (a["min_ttc_s"] < thr)).any())


def collision_row(
    name: str,
    steps: pd.DataFrame,
    coll: dict[str, Any],
    ego: int,
    log: RunLog | None = None,
    window_s: float = 2.0,
    threshold_s: float = 2.0,
) -> dict[str, Any]:
    """One printed row for collision `coll` of run `name` (steps: its audit.parquet; log: its
    recording, None to leave the TTC columns out)."""
    partner = int(coll["b_id"]) if int(coll["a_id"]) == ego else int(coll["a_id"])
    row = int(np.searchsorted(steps["step"].to_numpy(), int(coll["step"])))
    row = min(row, len(steps) - 1)
    t_s = steps["t_s"].to_numpy(dtype=float)
    warned, earliest = warning_times(t_s, dangerous_against(steps, partner), row)
    out: dict[str, Any] = {
        "run": name,
        "step": int(coll["step"]),
        "t_s": round(float(coll["t_s"]), 2),
        "partner": partner,
        "class": coll.get("geometric_class", ""),
        "warned_s": round(warned, 2),
        "earliest_s": round(earliest, 2),
        **NO_TTC,
    }
    if log is not None:
        log_row = int(np.searchsorted(log.states.steps, int(coll["step"])))
        out.update(ttc_columns(log, ego, partner, log_row, window_s, threshold_s))
    dt_s = float(np.median(np.diff(t_s))) if t_s.size > 1 else 0.05
    n_window = int(round(window_s / dt_s))
    out["audit_sees"] = audit_sees(steps, partner, row, n_window, threshold_s)
    return out


def find_log(audit_dir: Path, root: Path, summary: dict[str, Any]) -> Path | None:
    """The recording an audit folder was made from (summary.json `identity.log`), beside the
    folder or in `root`; None if not found."""
    name = str(summary.get("identity", {}).get("log", ""))
    for folder in (audit_dir.parent, root):
        if name and (folder / name).is_file():
            return folder / name
    return None


def check(root: Path, window_s: float = 2.0, threshold_s: float = 2.0) -> pd.DataFrame:
    """One row per at-fault ego collision of every audit output under `root`."""
    rows = []
    for d in audit_dirs(root):
        summary = json.loads((d / "summary.json").read_text())
        colls = at_fault_ego_collisions(summary)
        if not colls:
            continue
        steps = pd.read_parquet(d / "audit.parquet")
        ego = int(summary["run"]["ego_id"])
        path = find_log(d, root, summary)
        log = read(path) if path is not None else None
        rows.extend(collision_row(d.name, steps, c, ego, log, window_s, threshold_s) for c in colls)
    return pd.DataFrame(rows)


def passes(table: pd.DataFrame, lead_s: float, threshold_s: float) -> pd.Series:
    """(rows,) bool: RSS warned at least lead_s [s] before contact and TTC fell below
    threshold_s [s]; a row without TTC columns passes on RSS alone."""
    if table.empty:
        return pd.Series([], dtype=bool)
    ttc_ok = table["min_ttc_s"].isna() | (table["min_ttc_s"] < threshold_s)
    return (table["warned_s"] >= lead_s) & ttc_ok


def summary_line(table: pd.DataFrame, n_runs: int, lead_s: float, threshold_s: float = 2.0) -> str:
    """Two lines: the RSS and the TTC result over all rows."""
    n = len(table)
    ok = int((table["warned_s"] >= lead_s).sum()) if n else 0
    rss = (
        f"{n_runs} audited runs, {n} at-fault ego collisions; RSS dangerous against the partner "
        f"at least {lead_s:g} s before contact (without a break): {ok}/{n}"
    )
    with_ttc = table[table["min_ttc_s"].notna()] if n else table
    m = len(with_ttc)
    ttc_ok = int((with_ttc["min_ttc_s"] < threshold_s).sum()) if m else 0
    junction = int(with_ttc["junction"].astype(bool).sum()) if m else 0
    largest = float(with_ttc["min_ttc_s"].max()) if m else float("nan")
    ttc = (
        f"min TTC to the partner before contact < {threshold_s:g} s: {ttc_ok}/{m} with a "
        f"recording ({junction} in a junction), largest {largest:.3f} s; audit step columns "
        f"name the partner in {int(table['audit_sees'].sum()) if n else 0}/{n}"
    )
    return rss + "\n" + ttc


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m sffaudit.bench.junction_check", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("dir", type=Path, help="folder of audit outputs (summary.json, audit.parquet)")
    ap.add_argument("--lead-s", type=float, default=1.0, help="required RSS warning time [s]")
    ap.add_argument("--window-s", type=float, default=2.0, help="TTC look-back before contact [s]")
    ap.add_argument("--threshold-s", type=float, default=2.0, help="TTC that passes [s]")
    args = ap.parse_args(argv)
    if not args.dir.is_dir():
        print(f"{args.dir} is not a folder of audit outputs.", file=sys.stderr)
        return 2
    table = check(args.dir, args.window_s, args.threshold_s)
    if len(table):
        print(table.to_string(index=False))
        for run in table.loc[table["min_ttc_s"].isna(), "run"].unique():
            print(f"{run}: recording not found beside the audit folder; TTC columns left out")
    n_runs = len(list(audit_dirs(args.dir)))
    print(summary_line(table, n_runs, args.lead_s, args.threshold_s))
    return 0 if bool(passes(table, args.lead_s, args.threshold_s).all()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
