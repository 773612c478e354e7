"""SFF costs: timers for the audit path (`audit_pairs`) and the policy's fast path
(`ego_rho_for_accels`) on a recorded town log, and on a synthetic grid town with
lane-following traffic (`sffaudit.log.synthetic`).

    .venv/bin/sffaudit record --policy autopilot --aggression intermediate --seed 0 \
        --steps 5000 -o /tmp/sffbench.mcap --force
    .venv/bin/python -m sffaudit.bench.sff_cost [/tmp/sffbench.mcap]

prints one line per input (the log first, then the synthetic town). Times are wall clock on
one core; `cold` is the first call in the process (numba cache loading).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from sffaudit.log import read
from sffaudit.log.synthetic import grid_town, synthetic_series
from sffaudit.log.types import ActorStates
from sffaudit.sff import SffConfig, audit_pairs, build_lane_table, ego_rho_for_accels


def bench_audit(
    n_steps: int = 5000, n_actors: int = 51, seed: int = 0, repeats: int = 1
) -> dict[str, float]:
    """Wall time [s] of `audit_pairs` with forces on a synthetic run (median of `repeats`)."""
    rm = grid_town()
    series = synthetic_series(rm, n_steps, n_actors, seed=seed)
    lanes = build_lane_table(rm)
    cfg = SffConfig()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        res = audit_pairs(
            series, lanes, cfg, brake_mps2_by_kind={0: 6.0}, wheelbase_by_kind={0: 2.8}
        )
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    audit_pairs(series, lanes, cfg, brake_mps2_by_kind={0: 6.0}, wheelbase_by_kind={0: 2.8},
                with_force=False)
    exact_only = time.perf_counter() - t
    return {
        "seconds_exact_only": exact_only,
        "seconds": float(np.median(times)),
        "pair_steps_rho_pos": float(res.columns["rho"].shape[0]),
        "pair_steps_clipped": float(res.n_candidates),
    }


def bench_policy(n_npcs: int = 50, n_accels: int = 8, repeats: int = 300) -> dict[str, float]:
    """Median time [ms] of `ego_rho_for_accels` for one ego among n_npcs actors."""
    rm = grid_town()
    lanes = build_lane_table(rm)
    series = synthetic_series(rm, 2, n_npcs + 1, seed=1)
    st: ActorStates = series.at(0)
    cfg = SffConfig()
    acc = np.linspace(-6.0, 2.0, n_accels)
    brake = np.full(st.n, 6.0)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        ego_rho_for_accels(st, lanes, cfg, ego_row=0, accels_mps2=acc, brake_mps2=brake, t0_s=0.0)
        times.append(time.perf_counter() - t)
    return {"ms_per_call": 1e3 * float(np.median(times))}


def log_inputs(path: str | Path) -> tuple[Any, dict[int, float], dict[int, float]]:
    """(RunLog, brake_mps2_by_kind (max brake), wheelbase_by_kind) of a recorded log, as the
    audit passes them (kinds without a spec get 6 m/s^2 and 2.8 m)."""
    log = read(path)
    specs = log.meta.specs
    kinds = {int(k) for k in np.unique(log.states.kind[log.states.valid])}
    brake = {k: specs[k].max_brake_mps2 if k in specs else 6.0 for k in kinds}
    wheel = {k: specs[k].wheelbase_m if k in specs else 2.8 for k in kinds}
    return log, brake, wheel


def bench_audit_log(path: str | Path, repeats: int = 3) -> dict[str, float]:
    """Wall time [s] of `audit_pairs` with forces over a whole recorded log (RoadMap passed as
    the audit does, so the lane table build is included): first call and median of the next
    `repeats`; plus the exact pass alone."""
    log, brake, wheel = log_inputs(path)
    cfg = SffConfig()
    kw = {"brake_mps2_by_kind": brake, "wheelbase_by_kind": wheel}
    times = []
    for _ in range(repeats + 1):
        t = time.perf_counter()
        res = audit_pairs(log.states, log.road_map, cfg, **kw)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    audit_pairs(log.states, log.road_map, cfg, with_force=False, **kw)
    exact_only = time.perf_counter() - t
    return {
        "steps": float(log.states.n_steps),
        "actors": float(log.states.valid.sum(1).max()),
        "seconds_cold": times[0],
        "seconds": float(np.median(times[1:])),
        "seconds_exact_only": exact_only,
        "pair_steps_rho_pos": float(res.columns["rho"].shape[0]),
        "pair_steps_clipped": float(res.n_candidates),
    }


def bench_policy_log(path: str | Path, n_accels: int = 8, n_calls: int = 300
                     ) -> dict[str, float]:
    """Median time [us] of `ego_rho_for_accels` for the log's ego (or row 0) against all
    actors, at `n_calls` steps spread over the log."""
    log, brake_by, _ = log_inputs(path)
    cfg = SffConfig()
    lanes = build_lane_table(log.road_map, cfg.lane_step_m, cfg.path_lanes)
    series = log.states
    acc = np.linspace(-6.0, 2.0, n_accels)
    times, near = [], []
    for row in np.linspace(0, series.n_steps - 1, n_calls).astype(int):
        st = series.at(int(row))
        ego = max(st.index_of(int(log.meta.ego_id)), 0)
        brake = np.array([brake_by.get(int(k), 6.0) for k in st.kind])
        t = time.perf_counter()
        ego_rho_for_accels(st, lanes, cfg, ego_row=ego, accels_mps2=acc, brake_mps2=brake,
                           t0_s=float(series.t_s[row]))
        times.append(time.perf_counter() - t)
        d = np.hypot(st.x - st.x[ego], st.y - st.y[ego])
        near.append(int(np.count_nonzero(d <= cfg.prune_radius_m)) - 1)
    return {"us_per_call": 1e6 * float(np.median(times[1:])), "us_first": 1e6 * times[0],
            "actors": float(series.valid.sum(1).max()), "mean_near": float(np.mean(near))}


def main(argv: list[str]) -> None:
    path = Path(argv[0]) if argv else Path("/tmp/sffbench.mcap")
    if path.exists():
        print(f"town log {path}: audit_pairs:", bench_audit_log(path))
        print(f"town log {path}: ego_rho_for_accels:", bench_policy_log(path))
    else:
        print(f"no log at {path}; record one with: .venv/bin/sffaudit record --policy autopilot "
              f"--aggression intermediate --seed 0 --steps 5000 -o {path} --force")
    print("synthetic grid town: audit_pairs:", bench_audit())
    print("synthetic grid town: ego_rho_for_accels:", bench_policy())


if __name__ == "__main__":
    main(sys.argv[1:])
