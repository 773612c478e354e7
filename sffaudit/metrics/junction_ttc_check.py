"""Does TTC see the ego's at-fault collisions coming? One line per collision, and a summary.

For every collision of the ego in which the audit finds the ego at fault, the minimum
box-to-box constant-velocity TTC (`criticality.ttc_cv`) of the ego to the actual collision
partner over the steps in [t_contact - window_s, t_contact) (the contact step itself, where the
boxes overlap and TTC is 0, is left out), and whether that minimum is below threshold_s. The
collision verdicts come from the audit's report folders, the states from the recordings:

    sffaudit record --policy none --aggression high --seed S -o DIR/none_S.mcap
    sffaudit audit DIR/none_S.mcap -o DIR/none_S --no-rrd
    python -m sffaudit.metrics.junction_ttc_check DIR [--window-s 2] [--threshold-s 2]

A recording without its report folder (DIR/<stem>/events.json) is reported and skipped. Exit
status 0 when every at-fault collision passes, 1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sffaudit.log import read
from sffaudit.metrics.criticality import box_rows, ttc_cv


@dataclass(frozen=True)
class CollisionCheck:
    """One at-fault ego collision: run (recording stem), contact step, partner id, whether
    either party drove on a junction connector in the window, the minimum TTC [s] to the
    partner in the window (inf if never finite) and the step where it occurred (-1 if none);
    lead_s: how long before contact [s] the TTC to the partner last rose to threshold_s or
    above (up to lookback_s; the warning time TTC gives); audit_sees: whether the audit's own
    step columns (audit.parquet: min_ttc_s, ttc_actor) name the partner with a TTC below
    threshold_s in the window."""

    run: str
    step: int
    partner: int
    in_junction: bool
    min_ttc_s: float
    at_step: int
    lead_s: float
    audit_sees: bool

    def passes(self, threshold_s: float) -> bool:
        return self.min_ttc_s < threshold_s


def check_run(
    mcap: Path,
    report_dir: Path,
    window_s: float = 2.0,
    threshold_s: float = 2.0,
    lookback_s: float = 10.0,
) -> list[CollisionCheck]:
    """The at-fault ego collisions of one recording and their partner TTC (see module)."""
    import pandas as pd

    log = read(mcap)
    doc = json.loads((report_dir / "events.json").read_text())
    ego = int(log.meta.ego_id)
    s = log.states
    ego_col = s.column(ego)
    audit_steps = pd.read_parquet(report_dir / "audit.parquet", columns=["min_ttc_s", "ttc_actor"])
    out = []
    for c in doc["collisions"]:
        if ego not in (c["a_id"], c["b_id"]) or ego not in c["at_fault"]:
            continue
        partner = c["b_id"] if c["a_id"] == ego else c["a_id"]
        p_col = s.column(partner)
        row = int(c["row"])
        n, n_back = int(round(window_s / log.dt_s)), int(round(lookback_s / log.dt_s))
        back = np.arange(max(row - n_back, 0), row)
        back = back[s.valid[back, ego_col] & s.valid[back, p_col]]
        ttc_back = ttc_cv(
            box_rows(s, back, np.full(back.size, ego_col)),
            box_rows(s, back, np.full(back.size, p_col)),
        )
        in_window = back >= row - n
        rows, ttc = back[in_window], ttc_back[in_window]
        k = int(np.argmin(ttc)) if ttc.size else -1
        best = float(ttc[k]) if ttc.size else float("inf")
        above = np.flatnonzero(ttc_back >= threshold_s)
        start = above[-1] + 1 if above.size else 0
        lead = float(s.t_s[row] - s.t_s[back[start]]) if start < back.size else 0.0
        lanes = s.lane[rows][:, [ego_col, p_col]].astype(int).ravel()
        lanes = lanes[(lanes >= 0) & (lanes < log.road_map.n_lanes)]
        junction = bool((log.road_map.junction[lanes] >= 0).any())
        a = audit_steps.iloc[rows]
        sees = bool(((a["ttc_actor"] == partner) & (a["min_ttc_s"] < threshold_s)).any())
        out.append(
            CollisionCheck(
                run=mcap.stem,
                step=int(c["step"]),
                partner=int(partner),
                in_junction=junction,
                min_ttc_s=best,
                at_step=int(s.steps[rows[k]]) if np.isfinite(best) else -1,
                lead_s=lead,
                audit_sees=sees,
            )
        )
    return out


def check_dir(
    folder: Path, window_s: float = 2.0, threshold_s: float = 2.0
) -> tuple[list[CollisionCheck], list[str]]:
    """All recordings `folder/*.mcap` with a report folder beside them; returns the checks and
    the stems skipped for want of a report."""
    checks: list[CollisionCheck] = []
    skipped = []
    for mcap in sorted(folder.glob("*.mcap")):
        report = folder / mcap.stem
        if not (report / "events.json").is_file():
            skipped.append(mcap.stem)
            continue
        checks.extend(check_run(mcap, report, window_s, threshold_s))
    return checks, skipped


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sffaudit.metrics.junction_ttc_check")
    ap.add_argument("folder", type=Path, help="recordings *.mcap with report folders beside")
    ap.add_argument("--window-s", type=float, default=2.0, help="look-back before contact [s]")
    ap.add_argument("--threshold-s", type=float, default=2.0, help="TTC that passes [s]")
    args = ap.parse_args(argv)
    if not args.folder.is_dir():
        print(f"{args.folder} is not a folder of recordings.", file=sys.stderr)
        return 2
    checks, skipped = check_dir(args.folder, args.window_s, args.threshold_s)
    for stem in skipped:
        print(f"{stem}: no report folder {args.folder / stem}/events.json (run sffaudit audit)")
    w = args.window_s
    print(
        f"{'run':<12} {'step':>5} {'partner':>7} {'junction':>8} {'min TTC [s]':>11} {'at':>5} "
        f"{'lead [s]':>8} {'audit':>5}"
    )
    for c in checks:
        flag = "ok" if c.passes(args.threshold_s) else "MISSED"
        print(
            f"{c.run:<12} {c.step:>5} {c.partner:>7} {str(c.in_junction):>8} "
            f"{c.min_ttc_s:>11.3f} {c.at_step:>5} {c.lead_s:>8.2f} {str(c.audit_sees):>5} {flag}"
        )
    n_ok = sum(c.passes(args.threshold_s) for c in checks)
    junction = [c for c in checks if c.in_junction]
    values = np.array([c.min_ttc_s for c in checks])
    print(
        f"summary: {len(checks)} at-fault ego collisions ({len(junction)} in a junction); "
        f"min TTC to the partner in the {w:g} s before contact < {args.threshold_s:g} s in "
        f"{n_ok}/{len(checks)} (junction {sum(c.passes(args.threshold_s) for c in junction)}/"
        f"{len(junction)}); largest {values.max() if values.size else float('nan'):.3f} s; "
        f"TTC below {args.threshold_s:g} s for a median "
        f"{np.median([c.lead_s for c in checks]) if checks else float('nan'):.2f} s before "
        f"contact; audit step columns name the partner in {sum(c.audit_sees for c in checks)}"
        f"/{len(checks)}"
    )
    return 0 if n_ok == len(checks) else 1


if __name__ == "__main__":
    sys.exit(main())
