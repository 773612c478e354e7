"""The fleet audit's evidence: a fleet of recordings (every policy and level) and SUMO imports,
audited on a local process pool and on a real local Ray cluster, killed mid-run and resumed.

    python -m sffaudit.bench.fleet_check DIR [--logs 200] [--steps 1000] [--workers 2]

Records `--logs` minus the SUMO drives (policies x levels x seeds from 3000, `--steps` steps
each) into DIR/logs, imports the committed SUMO fixture (without an ego and with two vehicles
as the ego), then:
1. audits the fleet locally (`DIR/local`), and, for the memory check, its first 50 logs
   (`DIR/local50`);
2. audits it on Ray with two workers (`DIR/ray`);
3. starts a local audit in a child process (`DIR/resumed`), kills it (SIGKILL) once a quarter of
   the units are done, and resumes it;
and prints: logs per minute, peak RSS per worker for 50 and for all logs, and whether the fleet
tables (fleet, triggers, collisions, moments parquet) of 2 and 3 equal those of 1.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from sffaudit.fleet.tables import TABLES
from sffaudit.log.names import LEVELS

SIM_POLICIES = ("none", "autopilot", "rss", "sff")
FIXTURE = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "sumo"
SUMO_EGOS = (None, "0", "5")  # no ego, and two vehicles of the fixture as the ego


def _record_one(args: tuple[str, str, int, int, str]) -> str:
    from sffaudit.record import record_run

    policy, level, seed, steps, out = args
    if not Path(out).exists():
        record_run(out, policy=policy, aggression=level, seed=seed, steps=steps)
    return out


def make_logs(folder: Path, n_logs: int, steps: int, workers: int) -> list[Path]:
    """Record and import the fleet into `folder` (existing files are kept)."""
    from sffaudit.importers.sumo import import_sumo
    from sffaudit.parallel import run_local

    folder.mkdir(parents=True, exist_ok=True)
    n_sim = n_logs - len(SUMO_EGOS)
    cells = itertools.cycle(itertools.product(SIM_POLICIES, LEVELS))
    jobs = []
    for i in range(n_sim):
        policy, level = next(cells)
        seed = 3000 + i // (len(SIM_POLICIES) * len(LEVELS))
        jobs.append((policy, level, seed, steps, str(folder / f"{policy}_{level}_{seed}.mcap")))
    for _ in run_local(_record_one, jobs, workers=workers):
        pass
    for ego in SUMO_EGOS:
        out = folder / f"sumo_{ego or 'noego'}.mcap"
        if not out.exists():
            import_sumo(
                FIXTURE / "fcd.xml.gz",
                FIXTURE / "grid.net.xml",
                out,
                collisions_path=FIXTURE / "collisions.xml",
                types_path=FIXTURE / "vtypes.xml",
                ego_id=ego,
            )
    return sorted(folder.glob("*.mcap"))


def _audit_cli(logs: list[Path], out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "sffaudit.cli", "audit", *map(str, logs), "-o", str(out),
            "--no-rrd", "--format", "json", *extra]  # fmt: skip


def run_audit(logs: list[Path], out: Path, *extra: str) -> dict:
    """One fleet audit in a child process; returns its fleet_run.json."""
    subprocess.run(_audit_cli(logs, out, *extra), check=False, capture_output=True)
    return json.loads((out / "fleet_run.json").read_text())


def kill_and_resume(logs: list[Path], out: Path, workers: int) -> tuple[int, dict]:
    """Start a fleet audit, SIGKILL its process group once a quarter of the units are done,
    then resume; returns (units done at the kill, the resumed run's fleet_run.json)."""
    cmd = _audit_cli(logs, out, "--workers", str(workers))
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    target = max(1, len(logs) // 4)
    done = 0
    while proc.poll() is None:
        done = len(list((out / "logs").glob("[!.]*/fleet_unit.json")))
        if done >= target:
            os.killpg(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.2)
    proc.wait()
    return done, run_audit(logs, out, "--workers", str(workers))


def same_tables(a: Path, b: Path) -> bool:
    return all(
        pd.read_parquet(a / f"{t}.parquet").equals(pd.read_parquet(b / f"{t}.parquet"))
        for t in TABLES
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sffaudit.bench.fleet_check")
    ap.add_argument("dir", type=Path)
    ap.add_argument("--logs", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if args.logs <= len(SUMO_EGOS) or args.steps < 1 or args.workers < 1:
        print(f"--logs must exceed {len(SUMO_EGOS)}, --steps and --workers >= 1.", file=sys.stderr)
        return 2
    logs = make_logs(args.dir / "logs", args.logs, args.steps, args.workers)
    w = ("--workers", str(args.workers))
    local = run_audit(logs, args.dir / "local", *w)
    local50 = run_audit(logs[:50], args.dir / "local50", *w)
    ray = run_audit(logs, args.dir / "ray", "--backend", "ray", *w)
    at_kill, resumed = kill_and_resume(logs, args.dir / "resumed", args.workers)
    peak = {k: max(r["peak_rss_mb_per_worker"].values()) for k, r in
            (("50", local50), (str(len(logs)), local))}  # fmt: skip
    print(f"logs: {len(logs)} ({args.steps} steps each, SUMO drives {len(SUMO_EGOS)})")
    for name, r in (("local", local), ("ray", ray), ("resumed", resumed)):
        print(f"{name}: {r['units_ok']} ok, {r['units_failed']} failed, {r['units_resumed']} "
              f"reused, wall {r['wall_s']:.1f} s, {r['logs_per_minute']:.1f} logs/min")  # fmt: skip
    print(f"peak RSS per worker [MB]: {peak}")
    print(f"ray tables == local tables: {same_tables(args.dir / 'ray', args.dir / 'local')}")
    print(f"killed after {at_kill} units; resumed tables == local tables: "
          f"{same_tables(args.dir / 'resumed', args.dir / 'local')}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
