"""Rule "dodge" of the SFF policy: the lateral safety force picks a side only when it is
asymmetric, the ego steers within its lane away from a car drifting over the line, and it takes
a free neighbouring lane instead of braking behind a car stopped in its own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sff import _place  # the same placement helper
from test_sff_cutin import _drive, _two_lane_road

from sffaudit.errors import ConfigError
from sffaudit.log import ActorFlag, EventKind
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff.dodge import (
    DODGE_FREE_LANE,
    DODGE_IN_LANE,
    choose_side,
    dodge_text,
    lane_room_m,
    offset_point,
    wants_probe,
)
from simulator.config import ScenarioConfig
from simulator.world import World

EGO, NPC = 0, 1
COLLISION = EventKind.COLLISION


def test_the_side_is_the_lower_potential_only_when_the_force_is_asymmetric():
    assert choose_side(1.0, 3.0, 2.0, 0.2) == 1  # lower on the left: left
    assert choose_side(3.0, 1.0, 2.0, 0.2) == -1
    assert choose_side(1.9, 2.1, 2.0, 0.2) == 0  # |difference| 0.2 < 0.2 * 2.0 + ...: symmetric
    assert choose_side(1.5, 2.1, 2.0, 0.2) == 1  # 0.6 >= 0.4
    assert choose_side(2.5, 3.5, 2.0, 0.2) == 0  # asymmetric, but no side lowers it
    assert choose_side(0.0, 1.0, 0.0, 0.2) == 0  # nothing to escape from


def test_room_probe_trigger_and_offset_point():
    assert lane_room_m(3.5, 1.9) == pytest.approx(0.5 * (3.5 - 1.9) - 0.15)
    assert lane_room_m(2.0, 1.9) == 0.0
    assert wants_probe(0, 0.1, 0.0, 0.0, 1.0)  # rho left under the choice
    assert wants_probe(0, 0.0, -2.0, 0.5, 1.0)  # brakes 2.5 below the nominal
    assert not wants_probe(0, 0.0, -0.2, 0.5, 1.0)
    assert not wants_probe(-1, 1.0, -8.0, 0.5, 1.0)  # nobody binds
    assert not wants_probe(0, 1.0, -8.0, 0.5, -1.0)  # rule off
    # the ego at the origin, the point 10 m ahead along +x: left is +y
    assert offset_point((10.0, 0.0), 0.0, 0.0, 0.5) == pytest.approx((10.0, 0.5))
    assert offset_point((0.0, 10.0), 0.0, 0.0, -0.5) == pytest.approx((0.5, 10.0))
    assert offset_point((3.0, 4.0), 0.0, 0.0, 0.0) == (3.0, 4.0)


def test_the_rationale_clause_says_where_and_why():
    assert dodge_text({"dodge_side": 0.0}) == ""
    base = {"dodge_side": -1.0, "dodge_lane": -1.0, "dodge_offset_m": -0.65, "dodge_probed": 1.0}
    text = dodge_text({**base, "force_lat_m_s": -2.0, "dodge_kind": float(DODGE_IN_LANE)})
    assert "0.65 m right within the lane" in text and "force points right (-2 m s)" in text
    held = dodge_text({**base, "dodge_probed": 0.0, "dodge_kind": float(DODGE_IN_LANE)})
    assert "held from the last threat" in held
    free = {**base, "dodge_side": 1.0, "dodge_lane": 4.0, "dodge_kind": float(DODGE_FREE_LANE)}
    assert "into lane 4, free (rho 0 with everyone there), instead of braking" in dodge_text(free)
    with pytest.raises(ConfigError):
        SffPolicy(dodge_asym=-0.1)


def _drift_world(ahead_m: float = 3.0, over_m: float = 1.0):
    """Ego at 11 m/s on the leftmost lane of a two-lane road; an NPC at 8 m/s in the right
    lane, ahead_m ahead, drifted over_m toward the ego's lane (no indicator)."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    lane, nb = _two_lane_road(w)
    rm = w.road_map
    assert int(rm.left[nb]) == lane and int(rm.left[lane]) < 0  # the ego's left is no lane
    w.driver.dest_lane[[EGO, NPC]] = lane
    w.driver.dest_s[[EGO, NPC]] = float(rm.lane_length_m[lane]) - 5.0
    _place(w, EGO, lane, 5.0, 11.0)
    _place(w, NPC, nb, 5.0 + ahead_m, 8.0)
    _, _, h = w.geometry.pose(np.array([nb]), np.array([5.0 + ahead_m]))
    w.x[NPC] -= math.sin(h[0]) * over_m  # toward the left: the ego's lane
    w.y[NPC] += math.cos(h[0]) * over_m
    w.d[NPC] = over_m
    w.flags[NPC] = 0
    return w, w._observe()


def test_the_ego_steers_away_from_a_car_drifting_over_the_line_within_its_lane():
    """The drifting car leaves an unavoidable overlap (full braking either way); with the rule
    the ego also moves toward the free side of its lane (left), the potential it keeps falls
    faster and clears earlier."""
    runs = {}
    for name, params in (("on", {}), ("off", {"dodge_brake_mps2": -1.0})):
        w, obs = _drift_world()
        pol, decisions, offsets_m, speeds = SffPolicy(**params), [], [], []
        for _ in range(120):
            decisions.append(pol.decide(obs))
            res = w.step(decisions[-1].accel_mps2, decisions[-1].steer_rad)
            obs = res.observation
            assert not any(EGO in (e.actor, e.other) for e in res.events if e.kind == COLLISION)
            offsets_m.append(float(w.d[EGO]))
            speeds.append(float(w.speed[EGO]))
        runs[name] = (decisions, max(offsets_m), offsets_m[-1], speeds)
    on, off = runs["on"][0], runs["off"][0]
    assert all(d.terms["dodge_side"] == 0.0 for d in off)
    dodged = [d for d in on if d.terms["dodge_probed"] > 0 and d.terms["dodge_side"] != 0]
    assert dodged and all(d.terms["dodge_side"] == 1.0 for d in dodged)  # away: to the left
    assert all(
        d.terms["dodge_kind"] == DODGE_IN_LANE and d.terms["dodge_lane"] == -1.0 for d in dodged
    )
    assert all(d.terms["force_lat_m_s"] > 0 for d in dodged)  # the force points left
    assert all(d.terms["rho_dodge_m2s"] < d.rho + 1e-12 or d.rho == 0 for d in dodged)
    assert "within the lane: the lateral safety force points left" in dodged[0].rationale
    assert max(d.steer_rad for d in on[:10]) > 0.01  # steers left at once
    assert max(abs(d.steer_rad) for d in off[:10]) < 1e-3
    # the ego moves left of its centre line, not beyond the lane's room, keeps to it while
    # slower than dodge_min_mps (it brakes almost to a stop here) and returns to the centre
    assert 0.1 < runs["on"][1] <= lane_room_m(3.5, 1.9) + 0.1
    assert abs(runs["on"][2]) < 0.1 < runs["on"][1]
    slow = [d for d, v in zip(on[1:], runs["on"][3][:-1], strict=True) if v < 3.0]
    assert slow and all(d.terms["dodge_side"] == 0.0 for d in slow)
    clear_on = next(k for k, d in enumerate(on) if d.rho == 0.0)
    clear_off = next(k for k, d in enumerate(off) if d.rho == 0.0)
    assert clear_on < clear_off
    assert sum(d.rho for d in on[:clear_off]) < sum(d.rho for d in off[:clear_off])


def _stopped_ahead_world(ahead_m: float = 35.0):
    """Ego at 11 m/s in the right lane of a two-lane road (destination on it), a car stopped
    (collided, it stays) ahead_m ahead in the same lane; the left lane is empty."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    left, lane = _two_lane_road(w)
    rm = w.road_map
    w.driver.dest_lane[[EGO, NPC]] = lane
    w.driver.dest_s[[EGO, NPC]] = float(rm.lane_length_m[lane]) - 5.0
    _place(w, EGO, lane, 5.0, 11.0)
    _place(w, NPC, lane, 5.0 + ahead_m, 0.0)
    w.flags[NPC] = np.uint32(ActorFlag.COLLIDED)  # it brakes and stays (never respawned)
    w.collided_s[NPC] = -1e9
    return w, w._observe(), lane, left


def test_a_free_neighbouring_lane_is_taken_instead_of_braking_behind_a_stopped_car():
    """With dodge_free_lane the symmetric force of a car stopped ahead sends the ego into the
    free left lane (it leaves its own lane; the change starts when the braking does, so the
    ego, still partly in its lane, stops beside the car rather than passing it). Without the
    flag it brakes in its lane."""
    w, obs, lane, left = _stopped_ahead_world()
    decisions, hit = _drive(w, SffPolicy(dodge_free_lane=True), obs, 60)
    assert hit is None
    free = [d for d in decisions if d.terms["dodge_kind"] == DODGE_FREE_LANE]
    assert free and all(d.terms["dodge_lane"] == left for d in free)
    first = free[0]
    assert first.terms["lane_change_to"] == left and first.terms["dodge_side"] == 1.0
    assert first.terms["force_lat_m_s"] == pytest.approx(0.0, abs=0.2 * first.rho + 0.5)
    assert f"into lane {left}, free (rho 0 with everyone there)" in first.rationale
    assert int(w.lane[EGO]) == left
    w, obs, lane, left = _stopped_ahead_world()
    kept, hit = _drive(w, SffPolicy(), obs, 60)
    assert hit is None and int(w.lane[EGO]) == lane
    assert all(d.terms["lane_change_to"] == -1.0 for d in kept)
    assert all(d.terms["dodge_kind"] != DODGE_FREE_LANE for d in kept)
