"""Aggression: the NPCs disregard lights and vehicles at the configured rates.

Each decision is drawn from the seeded uniforms: once per light approach (run the light), per
lane-change attempt (blind: skip the gap check) and per step (a forced change). With fixed
seeds the observed shares are fixed numbers; the tolerances are four binomial standard
deviations of the sample sizes.
"""

import numpy as np
import pytest
from sim_helpers import park_far, place, quiet_world, scene_of

from simulator.config import AggressionLevel, ScenarioConfig
from simulator.drivers import drive, drive_params
from simulator.world import World


def _close_to(share: float, p: float, n: int) -> bool:
    return abs(share - p) <= 4.0 * np.sqrt(max(p * (1.0 - p), 1e-12) / n)


@pytest.mark.parametrize("level", ["no", "high"])
def test_lights_are_run_at_the_configured_share_of_approaches(level):
    w = World(ScenarioConfig(aggression=level))
    w.reset(3)
    d = w.driver
    npc = np.arange(w._n) != 0
    last = d.light_lane.copy()
    decisions = []
    for _ in range(4000):
        w.step(0.0, 0.0)
        new = npc & (d.light_lane >= 0) & (d.light_lane != last)
        decisions += d.ignore_light[new].tolist()
        last[:] = d.light_lane
    p = AggressionLevel.named(level).p_ignore_light
    assert len(decisions) > 500
    assert _close_to(float(np.mean(decisions)), p, len(decisions)), np.mean(decisions)


def _lane_change_trials(level: str, occupied: bool, n: int, seed: int) -> np.ndarray:
    """Start flags of n independent single-step trials of one NPC on a lane with a left
    neighbour: its route needs the change when the neighbour is `occupied` (a car beside
    it), else it cruises with a free neighbour (only random / forced changes)."""
    w = quiet_world(2)
    w.reset(0)
    g = w.geometry
    lane = int(
        next(
            ln
            for ln in np.flatnonzero((g.junction < 0) & (g.left >= 0))
            if g.next_hop[ln, g.left[ln]] == g.left[ln] and g.length[ln] >= 80.0
        )
    )
    target = int(g.left[lane])
    park_far(w, [0, 2])
    params = drive_params(w.config.driver, AggressionLevel.named(level), w.config.dt_s)
    rng = np.random.default_rng(seed)
    started = np.zeros(n, bool)
    for k in range(n):
        if occupied:
            place(w, 1, lane, 30.0, speed_mps=8.0, dest_lane=target, dest_s=70.0)
            place(w, 2, target, 30.0, speed_mps=8.0, dest_lane=target)
        else:
            place(w, 1, lane, 30.0, speed_mps=8.0)
        drive(scene_of(w), np.array([1]), w.driver, params, rng.random((w._n, 4)))
        started[k] = w.driver.lc_target[1] >= 0
    return started


def test_blind_lane_changes_at_the_configured_rate():
    p = AggressionLevel.named("high").p_ignore_vehicles
    started = _lane_change_trials("high", occupied=True, n=3000, seed=1)
    assert _close_to(started.mean(), p, started.size), started.mean()
    assert not _lane_change_trials("no", occupied=True, n=300, seed=1).any()


def test_forced_and_random_lane_changes_at_the_configured_rate():
    agg = AggressionLevel.named("high")
    p_rand = quiet_world(0).config.driver.p_random_lane_change  # 0 in the quiet world
    p = 1.0 - (1.0 - p_rand) * (1.0 - agg.p_forced_lane_change)
    started = _lane_change_trials("high", occupied=False, n=20000, seed=2)
    assert _close_to(started.mean(), p, started.size), started.mean()
