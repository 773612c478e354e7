"""The `autopilot` and `none` policies drive the ego as their rules say."""

import numpy as np

from sffaudit.log import EventKind, LightState
from sffaudit.policies.autopilot import AutopilotPolicy
from sffaudit.policies.none import NonePolicy, RouteFollower
from simulator.config import ScenarioConfig
from simulator.lights import LightTiming
from simulator.state import REASON_RED
from simulator.world import EGO_ROW, World


def _lights(world: World, state: LightState) -> None:
    g = world.road_map.signal_junction.size
    big = np.full(g, 1e12)
    green = big if state == LightState.GREEN else np.zeros(g)
    world._timing = LightTiming(np.zeros(g), green, big * 10, np.zeros(g), 0.0)
    world._light_state[:] = world._timing.states(0.0)


def _ego_before_a_light(world: World, speed_mps: float):
    """The ego alone 60 m before a stop line, heading through the junction; NPCs parked."""
    g = world.geometry
    lane = int(
        next(ln for ln in np.flatnonzero((g.junction < 0) & (g.stop_s >= 0)) if g.stop_s[ln] > 70.0)
    )
    s = g.stop_s[lane] - 60.0
    x, y, h = g.pose(np.array([lane]), np.array([s]))
    world.x[EGO_ROW], world.y[EGO_ROW], world.yaw[EGO_ROW] = x[0], y[0], h[0]
    world.lane[EGO_ROW], world.s[EGO_ROW], world.d[EGO_ROW] = lane, s, 0.0
    world.speed[EGO_ROW] = speed_mps
    conn = int(world.road_map.successors(lane)[0])
    world.next_conn[EGO_ROW] = conn
    world.driver.dest_lane[EGO_ROW] = int(world.road_map.successors(conn)[0])
    world.driver.dest_s[EGO_ROW] = 20.0
    for r in range(1, world._n):
        world.x[r], world.y[r], world.speed[r] = 5000.0 + 30.0 * r, 5000.0, 0.0
    world._route_cache = (-1, -1, np.zeros(0, np.int32))
    return lane, world._observe()


def _drive(world, policy, obs, steps):
    events = []
    for _ in range(steps):
        d = policy.decide(obs)
        r = world.step(d.accel_mps2, d.steer_rad)
        obs, events = r.observation, events + list(r.events)
    return obs, events, d


def test_autopilot_stops_at_red_before_the_line():
    w = World(ScenarioConfig(n_npcs=3))
    w.reset(0)
    _lights(w, LightState.RED)
    lane, obs = _ego_before_a_light(w, 10.0)
    pol = AutopilotPolicy()
    pol.reset(obs)
    assert pol.decide(obs).terms["reason_code"] == REASON_RED
    obs, events, last = _drive(w, pol, obs, 400)
    front = w.s[EGO_ROW] + 0.5 * w.length[EGO_ROW]
    assert w.lane[EGO_ROW] == lane and 0.0 <= w.geometry.stop_s[lane] - front < 2.0
    assert w.speed[EGO_ROW] < 0.05 and "stop line" in last.rationale
    assert not any(e.kind == EventKind.RED_LIGHT for e in events)


def test_none_runs_the_red_light_at_the_speed_limit():
    w = World(ScenarioConfig(n_npcs=3))
    w.reset(0)
    _lights(w, LightState.RED)
    lane, obs = _ego_before_a_light(w, 10.0)
    obs, events, _ = _drive(w, NonePolicy(), obs, 200)
    assert any(e.kind == EventKind.RED_LIGHT and e.actor == 0 for e in events)
    assert abs(w.speed[EGO_ROW] - w.geometry.speed_limit[w.lane[EGO_ROW]]) < 0.5


def test_autopilot_is_deterministic_and_leaves_the_observation_alone():
    w = World()
    obs = w.reset(3)
    a, b = AutopilotPolicy(), AutopilotPolicy()
    a.reset(obs)
    b.reset(obs)
    for _ in range(200):
        flags = obs.states.flags.copy()
        da, db = a.decide(obs), b.decide(obs)
        assert da == db
        assert np.array_equal(obs.states.flags, flags)  # the driver writes a scratch copy
        obs = w.step(da.accel_mps2, da.steer_rad).observation


def test_route_follower_point_matches_road_map():
    rm = World().road_map
    f = RouteFollower(rm)
    rng = np.random.default_rng(0)
    lanes = rng.integers(0, rm.n_lanes, 4000)
    s = rng.uniform(-5.0, 1.05, 4000) * rm.lane_length_m[lanes]
    s[::50] = 0.0
    s[1::50] = rm.lane_length_m[lanes[1::50]]
    x, y, _ = rm.pose_at(lanes, s)
    for k in range(lanes.size):
        px, py = f.point_at(int(lanes[k]), float(s[k]))
        assert (px.hex(), py.hex()) == (float(x[k]).hex(), float(y[k]).hex())
