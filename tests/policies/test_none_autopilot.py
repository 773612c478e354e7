import numpy as np
import pytest

from sffaudit.errors import ConfigError
from sffaudit.log import Decision, EventKind
from sffaudit.policies import make_policy, policy_names
from simulator.world import World


@pytest.fixture(scope="module")
def world() -> World:
    return World()


def test_registry():
    assert {"none", "autopilot"} <= set(policy_names())
    with pytest.raises(ConfigError, match="autopilot"):
        make_policy("nope")


def _drive(world, name, seed, steps):
    obs = world.reset(seed)
    pol = make_policy(name)
    pol.reset(obs)
    start_xy = (obs.states.x[0], obs.states.y[0])
    travelled, arrivals, decisions = 0.0, 0, []
    for _ in range(steps):
        d = pol.decide(obs)
        decisions.append(d)
        r = world.step(d.accel_mps2, d.steer_rad)
        obs = r.observation
        travelled += obs.states.speed[0] * obs.dt_s
        arrivals += sum(e.kind == EventKind.ARRIVAL for e in r.events)
        if r.done:
            break
    return obs, travelled, arrivals, decisions, start_xy


@pytest.mark.parametrize("name", ["none", "autopilot"])
def test_policies_drive(world, name):
    obs, travelled, _, decisions, _ = _drive(world, name, 2, 300)
    assert all(isinstance(d, Decision) and d.policy == name for d in decisions)
    assert all(np.isfinite(d.accel_mps2) and np.isfinite(d.steer_rad) for d in decisions)
    assert travelled > 20.0
    assert abs(obs.lane_offset_m[0]) < 2.0  # stays on its lane


def test_autopilot_follows_route_and_arrives(world):
    obs, travelled, arrivals, decisions, _ = _drive(world, "autopilot", 1, 3000)
    assert travelled > 300.0
    assert arrivals >= 1
    assert any(d.rationale.startswith("IDM: following") for d in decisions)
    assert any("stop line" in d.rationale for d in decisions)
