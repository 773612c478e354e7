"""How many ego constraint violations the old rule (grid potential, margin alone) flags that
the audit's rule (exact potential, margin episode with an exact rise) does not.

    .venv/bin/python -m sffaudit.bench.grid_artefacts OUT_DIR [--seeds 1000 1001 1002]

records benchmark-style runs (none, autopilot, rss, sff x levels no and high, 5000 steps,
ending at an ego collision; kept in OUT_DIR and reused), audits each under both integrations and
prints one JSON line per log: violation episodes (onsets of `ego_violation`) under each rule,
positive pair-steps and the SFF stage time, then the totals.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sffaudit.audit import AuditConfig, audit
from sffaudit.log import read
from sffaudit.record import record_run


def onsets(flags: np.ndarray) -> int:
    """Number of runs of True in a (T,) bool array."""
    f = np.asarray(flags, dtype=bool)
    return int(f[0]) + int(np.count_nonzero(f[1:] & ~f[:-1])) if f.size else 0


def margin_only(result: object, ego_id: int, tol: float = 1e-3) -> np.ndarray:
    """(T,) the ego's steps with a constraint margin below -tol against any actor."""
    pairs, steps = result.pairs, result.steps["step"].to_numpy()  # type: ignore[attr-defined]
    flag = np.zeros(steps.size, dtype=bool)
    for side in ("a", "b"):
        bad = pairs.loc[(pairs[f"{side}_id"] == ego_id) & (pairs[f"margin_{side}"] < -tol), "step"]
        flag[np.searchsorted(steps, bad.to_numpy())] = True
    return flag


def compare(path: Path) -> dict[str, object]:
    """Violation episodes of one log under the four combinations of integration and rule."""
    log = read(path)
    row: dict[str, object] = {"log": path.name}
    for integration in ("grid", "exact"):
        result = audit(log, AuditConfig(sff_integration=integration, rss=False))
        row[f"{integration}_margin_and_rise"] = onsets(result.steps["ego_violation"].to_numpy())
        row[f"{integration}_margin_only"] = onsets(margin_only(result, int(log.meta.ego_id)))
        row[f"{integration}_positive_pair_steps"] = len(result.pairs)
        row[f"{integration}_sff_s"] = round(result.timings_s["sff"], 3)
    return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002])
    args = parser.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for policy in ("none", "autopilot", "rss", "sff"):
        for level in ("no", "high"):
            for seed in args.seeds:
                path = args.out_dir / f"{policy}_{level}_{seed}.mcap"
                if not path.exists():
                    record_run(path, policy=policy, aggression=level, seed=seed, steps=5000)
                rows.append(compare(path))
                print(json.dumps(rows[-1]), flush=True)
    totals = {k: sum(r[k] for r in rows) for k in rows[0] if k != "log"}  # type: ignore[misc]
    print("TOTAL", json.dumps(totals))


if __name__ == "__main__":
    main()
