"""RSS costs for the benchmark tables: one check (constellations given), one `rss` policy step
in the town, one batched replay of a log."""

from __future__ import annotations

import time

import numpy as np

from sffaudit.rss import constellation as cs
from sffaudit.rss.check import check
from sffaudit.rss.dynamics import ego_vehicle_dynamics, other_vehicle_dynamics


def random_constellations(n_objects: int, rng: np.random.Generator) -> cs.Constellations:
    """(n_objects,) plausible same/opposite/intersection constellations."""
    typ = rng.choice(
        [cs.SAME_DIRECTION, cs.OPPOSITE_DIRECTION, cs.INTERSECTION_SAME_PRIORITY, cs.NOT_RELEVANT],
        n_objects,
    )
    v = rng.uniform(0, 20, (2, n_objects))
    return cs.Constellations.from_arrays(
        object_id=np.arange(1, n_objects + 1),
        type=typ,
        lon_position=rng.integers(0, 5, n_objects),
        lon_distance_m=rng.uniform(0, 80, n_objects),
        lat_position=rng.integers(0, 5, n_objects),
        lat_distance_m=rng.uniform(0, 4, n_objects),
        ego_lon_speed_mps=v[0],
        other_lon_speed_mps=v[1],
        ego_lat_speed_mps=rng.uniform(-1, 1, n_objects),
        other_lat_speed_mps=rng.uniform(-1, 1, n_objects),
        ego_enter_m=rng.uniform(0, 40, n_objects),
        ego_leave_m=rng.uniform(40, 60, n_objects),
        other_enter_m=rng.uniform(0, 40, n_objects),
        other_leave_m=rng.uniform(40, 60, n_objects),
    )


def check_cost_us(n_objects: int = 50, repeats: int = 200, seed: int = 0) -> float:
    """Median wall time [us] of one `check` over `n_objects` objects, with history."""
    rng = np.random.default_rng(seed)
    cons = random_constellations(n_objects, rng)
    ego, other = ego_vehicle_dynamics(), other_vehicle_dynamics()
    hist = check(cons, ego, other).history
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        check(cons, ego, other, hist)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def policy_step_cost_us(n_npcs: int = 50, steps: int = 400, seed: int = 1) -> dict[str, float]:
    """Median wall time [us] per step of the `rss` policy in the town (autopilot nominal, and
    RSS world model + check + restrict) over `steps` steps, the ego driven by the policy."""
    from sffaudit.policies.rss import RssPolicy, restrict, rss_step
    from simulator.config import ScenarioConfig
    from simulator.world import World

    world = World(ScenarioConfig(n_npcs=n_npcs))
    obs = world.reset(seed)
    policy = RssPolicy()
    policy.reset(obs)
    nominal_s, rss_s = [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        nominal = policy.autopilot.decide(obs)
        t1 = time.perf_counter()
        res, dist_m = rss_step(policy._checker, policy._world_cache(obs), obs)
        decision = restrict(nominal, res, obs, dist_m)
        t2 = time.perf_counter()
        nominal_s.append(t1 - t0)
        rss_s.append(t2 - t1)
        out = world.step(decision.accel_mps2, decision.steer_rad)
        obs = out.observation
        if out.done:
            break
    skip = min(20, len(rss_s) - 1)  # first steps compile / load the numba kernels
    return {
        "autopilot_us": float(np.median(nominal_s[skip:]) * 1e6),
        "rss_us": float(np.median(rss_s[skip:]) * 1e6),
    }


def replay_cost_s(path: str, repeats: int = 3) -> float:
    """Best wall time [s] of `audit.rss_replay.replay_rss` over the log at `path`."""
    from sffaudit.audit.rss_replay import replay_rss
    from sffaudit.log import read

    log = read(path)
    col = log.states.column(log.ego_id)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        replay_rss(log, col)
        best = min(best, time.perf_counter() - t0)
    return float(best)
