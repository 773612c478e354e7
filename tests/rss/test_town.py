"""The RSS policy in the real town (simulator.world.World): it stops behind a braking leader."""

from __future__ import annotations

import numpy as np

from sffaudit.log import ActorFlag
from sffaudit.policies.rss import RssPolicy
from simulator import world as world_mod
from simulator.config import ScenarioConfig


def _place(w, row: int, lane: int, s_m: float, speed_mps: float) -> None:
    x, y, h = w.geometry.pose(np.array([lane]), np.array([s_m]))
    w.x[row], w.y[row], w.yaw[row] = x[0], y[0], h[0]
    w.lane[row], w.s[row], w.d[row], w.speed[row] = lane, s_m, 0.0, speed_mps
    w.accel[row], w.steer[row] = 0.0, 0.0


def test_rss_ego_stops_behind_braking_leader_in_town() -> None:
    """Ego at 12 m/s, a leader 30 m ahead on the same lane brakes at its maximum (a collided
    NPC brakes hard and stays until respawn, which is disabled here)."""
    w = world_mod.World(ScenarioConfig(n_npcs=1, respawn_after_s=1e6))
    obs = w.reset(0)
    road = np.flatnonzero(w.road_map.junction < 0)
    lane = int(road[np.argmax(w.geometry.length[road])])
    assert w.geometry.length[lane] > 80.0
    _place(w, 0, lane, 5.0, 12.0)
    _place(w, 1, lane, 5.0 + 30.0 + 4.7, 12.0)
    w.flags[1] |= np.uint32(ActorFlag.COLLIDED)
    w._n_collided = 1
    w._new_destination(np.array([0]))
    obs = w._observe()
    policy = RssPolicy()
    policy.reset(obs)
    leader = int(obs.states.id[1])
    decisions, gaps, speeds = [], [], []
    for _ in range(200):
        d = policy.decide(obs)
        decisions.append(d)
        res = w.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        assert not res.done, "the RSS ego collided with the braking leader"
        gaps.append(w.s[1] - w.s[0] - 0.5 * (w.length[0] + w.length[1]))
        speeds.append(float(obs.states.speed[0]))
    braking = [d for d in decisions if d.accel_mps2 < d.nominal_accel_mps2]
    assert braking, "RSS never overrode the autopilot"
    first = braking[0]
    assert first.binding_actor == leader and first.terms["accel_max"] < 0.0
    assert first.terms["accel_min"] <= first.accel_mps2 <= first.terms["accel_max"]
    assert first.terms["lon_current_m"] < first.terms["lon_safe_m"]
    assert "same-direction: ego behind" in first.rationale
    # it stops behind the stopped leader, then only creeps while RSS-safe
    assert min(gaps) > 0.0 and min(speeds[100:150]) < 0.1 and max(speeds[150:]) < 1.5
    assert obs.states.speed[1] < 0.01
