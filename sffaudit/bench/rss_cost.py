"""RSS cost: one `check` over a set of constellations (with history), for the speed tables."""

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
