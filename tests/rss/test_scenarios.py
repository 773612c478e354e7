"""The RSS policy in closed loop on a hand-rolled road: it stops behind a braking leader and
brakes for a cut-in, while a naive cruise policy under it would crash; every decision is a
proper response (within the RSS acceleration range while dangerous) and the brake is released
at the policy's jerk, without the brake/throttle oscillation of a brake-at-maximum
restrictor."""

from __future__ import annotations

import numpy as np
import pytest
from roads import states, straight_road

from sffaudit.bench.rss_cost import check_cost_us
from sffaudit.log import Decision, TrafficLights
from sffaudit.policies import base
from sffaudit.policies.rss import RssPolicy

DT = 0.05
HARD_BRAKE_MPS2 = 4.05  # sffaudit.log.names.HARD_BRAKE_MPS2 (nuPlan's comfort bound)


def _assert_proper(decisions, jerk_mps3: float) -> None:
    """Every decision: within [accel_min, accel_max] while RSS's maximum is negative (never
    accelerating while dangerous), never above the nominal, and a restricted safe step at most
    jerk * DT above the previous final acceleration."""
    prev = None
    for d in decisions:
        a, t = d.accel_mps2, d.terms
        assert a <= d.nominal_accel_mps2
        if t["accel_max"] < 0.0:
            assert t["accel_min"] <= a <= t["accel_max"] < 0.0, d
        elif a < d.nominal_accel_mps2:
            assert prev is not None and a == pytest.approx(prev + jerk_mps3 * DT) and a < 0.0, d
            assert "releasing the brake" in d.rationale
        prev = a


def _onsets(a: np.ndarray) -> int:
    """Number of runs of True in a (T,) bool array."""
    return int(np.count_nonzero(a[1:] & ~a[:-1]) + a[:1].sum())


class Cruise:
    """Nominal policy that ignores everyone: P control to 15 m/s, straight ahead."""

    name = "cruise"

    def reset(self, obs) -> None:
        pass

    def decide(self, obs) -> Decision:
        v = float(obs.states.speed[obs.ego_index])
        a = float(np.clip(0.8 * (15.0 - v), -3.0, 2.0))
        return Decision(
            step=obs.step,
            policy="cruise",
            nominal_accel_mps2=a,
            nominal_steer_rad=0.0,
            accel_mps2=a,
            steer_rad=0.0,
        )


def _obs(k: int, st, road) -> object:
    n = st.n
    return base.Observation(
        step=k,
        t_s=k * DT,
        dt_s=DT,
        states=st,
        ego_index=0,
        lights=TrafficLights(ids=np.zeros(0, np.int32), state=np.zeros(0, np.int8)),
        road_map=road,
        route_lanes=np.array([0], np.int32),
        destination=(0, 900.0),
        vehicle_specs={},
        lane_s_m=st.x.copy(),
        lane_offset_m=st.y.copy(),
        next_connector=np.full(n, -1),
        previous_lane=np.full(n, -1),
    )


def _run(rows, other_accel, other_vy, steps: int, policy):
    """Integrate simple kinematics; returns min bumper gap [m] and the decisions."""
    road = straight_road()
    x = np.array([r["x"] for r in rows], float)
    y = np.array([r["y"] for r in rows], float)
    v = np.array([r["speed"] for r in rows], float)
    decisions, min_gap = [], np.inf
    for k in range(steps):
        lane = np.where(y > 1.75, 1, 0)
        st = states(
            [
                {**r, "x": x[i], "y": y[i], "speed": v[i], "lane": int(lane[i]), "yaw": 0.0}
                for i, r in enumerate(rows)
            ]
        )
        obs = _obs(k, st, road)
        if k == 0:
            policy.reset(obs)
        d = policy.decide(obs)
        decisions.append(d)
        acc = np.concatenate([[d.accel_mps2], other_accel(k * DT)])
        x = x + v * DT
        v = np.maximum(v + acc * DT, 0.0)
        y[1:] = np.maximum(y[1:] + other_vy(k * DT) * DT, 0.0)
        same_lane = np.abs(y[1:] - y[0]) < 1.9
        gaps = (x[1:] - x[0] - 4.6)[same_lane & (x[1:] > x[0])]
        if gaps.size:
            min_gap = min(min_gap, float(gaps.min()))
    return min_gap, decisions, v


def _braking_leader():
    """The ego at 15 m/s 100 m behind a leader at 15 m/s that brakes at 6 m/s^2 after 1 s:
    (rows, the leader's longitudinal acceleration of t, no lateral motion)."""
    rows = [
        {"id": 0, "x": 100.0, "y": 0.0, "speed": 15.0, "flags": 1},
        {"id": 7, "x": 200.0, "y": 0.0, "speed": 15.0, "kind": 2},
    ]
    return rows, (lambda t: np.array([-6.0 if t > 1.0 else 0.0])), (lambda t: np.array([0.0]))


def test_rss_stops_behind_braking_leader() -> None:
    rows, leader_brake, no_lat = _braking_leader()
    gap_naive, _, _ = _run(rows, leader_brake, no_lat, 300, Cruise())
    assert gap_naive < 0.0  # the nominal policy alone crashes
    policy = RssPolicy(autopilot=Cruise())
    gap, decisions, v = _run(rows, leader_brake, no_lat, 300, policy)
    assert gap > 0.0
    assert v[0] < 1.5  # behind the stopped leader it only creeps while RSS-safe
    _assert_proper(decisions, policy.release_jerk_mps3)
    braking = [d for d in decisions if d.terms["accel_max"] < 0.0]
    assert braking and all(d.binding_actor == 7 for d in braking)
    d = braking[0]
    assert d.terms["lon_current_m"] < d.terms["lon_safe_m"]
    assert "van #7" in d.rationale and "same-direction: ego behind" in d.rationale
    assert d.accel_mps2 == d.terms["accel_max"] == -4.0  # brake_min: RSS asks no harder
    # the leader's -6 m/s^2 needs no hard brake of an RSS ego; creeping up behind it, the
    # brake is released at a bounded jerk, not toggled (a brake-at-brake_max restrictor made
    # 69 hard-brake onsets here, one every 2-4 steps)
    a = np.array([d.accel_mps2 for d in decisions])
    assert _onsets(a < -HARD_BRAKE_MPS2) == 0
    assert _onsets(a < 0.0) <= 6


def test_rss_brakes_for_cut_in() -> None:
    rows = [
        {"id": 0, "x": 100.0, "y": 0.0, "speed": 15.0, "flags": 1},
        {"id": 9, "x": 170.0, "y": 3.5, "speed": 6.0},
    ]
    keep = lambda t: np.array([0.0])  # noqa: E731
    cut_in = lambda t: np.array([-1.2 if t < 3.0 else 0.0])  # noqa: E731
    gap_naive, _, _ = _run(rows, keep, cut_in, 240, Cruise())
    assert gap_naive < 0.0
    policy = RssPolicy(autopilot=Cruise())
    gap, decisions, _ = _run(rows, keep, cut_in, 240, policy)
    assert gap > 0.0
    _assert_proper(decisions, policy.release_jerk_mps3)
    first = next(d for d in decisions if d.accel_mps2 < 0)
    assert first.binding_actor == 9 and first.terms["accel_max"] < 0.0
    assert first.terms["accel_min"] <= first.accel_mps2 <= first.terms["accel_max"]
    assert decisions[0].accel_mps2 == decisions[0].nominal_accel_mps2  # passed through first


def test_release_jerk_is_a_parameter() -> None:
    """An unbounded release (inf) passes the nominal control as soon as RSS is safe again."""
    rows, leader_brake, no_lat = _braking_leader()
    policy = RssPolicy(autopilot=Cruise(), release_jerk_mps3=np.inf)
    gap, decisions, _ = _run(rows, leader_brake, no_lat, 300, policy)
    assert gap > 0.0
    for d in decisions:
        if d.terms["accel_max"] >= 0.0:
            assert d.accel_mps2 == d.nominal_accel_mps2
    with pytest.raises(ValueError, match="release_jerk_mps3"):
        RssPolicy(autopilot=Cruise(), release_jerk_mps3=0.0)


def test_check_cost_runs() -> None:
    assert 0.0 < check_cost_us(n_objects=5, repeats=3) < 1e6
