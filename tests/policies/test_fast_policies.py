"""The fast `none` and `autopilot` policies decide exactly as their previous versions.

`_legacy_policies` holds both policies as they were (verbatim); the legacy autopilot runs the
legacy driver kernel. On the observations of running towns every Decision field must agree to
the bit.
"""

import dataclasses

import numpy as np
import pytest
from _legacy_policies import (
    LegacyAutopilotPolicy,
    LegacyNonePolicy,
)
from _legacy_policies import pure_pursuit_steer as legacy_pure_pursuit_steer
from _legacy_policies import route_lookahead_point as legacy_route_lookahead_point

from sffaudit.policies.autopilot import AutopilotPolicy
from sffaudit.policies.none import (
    NonePolicy,
    RouteFollower,
    pure_pursuit_steer,
    route_lookahead_point,
)
from simulator.config import ScenarioConfig
from simulator.world import World


def _bits(value):
    """A comparable form that tells -0.0 from 0.0 and equal NaNs apart from numbers."""
    if isinstance(value, float):
        return ("f", value.hex())
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _bits(v)) for k, v in value.items()))
    return value


def _assert_same_decision(a, b) -> None:
    for f in dataclasses.fields(a):
        assert _bits(getattr(a, f.name)) == _bits(getattr(b, f.name)), f.name


@pytest.mark.parametrize(
    ("name", "aggression", "seeds", "steps"),
    [
        ("none", "no", (7, 8), 600),
        ("none", "high", (2,), 600),
        ("autopilot", "no", (5,), 2000),
        ("autopilot", "high", (3, 4), 1500),
    ],
)
def test_policy_matches_legacy(name, aggression, seeds, steps):
    world = World(ScenarioConfig(aggression=aggression))
    fast = NonePolicy() if name == "none" else AutopilotPolicy()
    legacy = LegacyNonePolicy() if name == "none" else LegacyAutopilotPolicy()
    reasons = set()
    for k_seed, seed in enumerate(seeds):
        obs = world.reset(seed)
        if k_seed == 0:  # later seeds: the same instances, no reset (kinds change under them)
            fast.reset(obs)
            legacy.reset(obs)
        for _ in range(steps):
            d = fast.decide(obs)
            _assert_same_decision(d, legacy.decide(obs))
            reasons.add(d.terms.get("reason_code"))
            r = world.step(d.accel_mps2, d.steer_rad)
            obs = r.observation
            if r.done:
                break
    if name == "autopilot":
        assert len(reasons) >= 4, reasons  # cruise, follow, lights, yield, curve, ...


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


def test_public_helpers_match_legacy():
    world = World()
    obs = world.reset(1)
    for k in range(300):
        for ld in (0.5, 12.0, 80.0):
            assert route_lookahead_point(obs, ld) == legacy_route_lookahead_point(obs, ld)
        if k % 10 == 0:
            assert _bits(pure_pursuit_steer(obs)) == _bits(legacy_pure_pursuit_steer(obs))
        obs = world.step(1.0, 0.02).observation
