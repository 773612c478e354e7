"""Rule "escape" of the SFF policy: which unavoidable overlaps the ego may leave by
accelerating (behind, beside while standing, crossing at its side), and never across a red
stop line."""

from __future__ import annotations

import math

import numpy as np
from test_sff import _place  # the same placement helper

from sffaudit.log import LightState
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff.escape import CROSS_FRONT_M, cap_at_light, escapable
from sffaudit.policies.sff.tables import Bodies
from sffaudit.policies.sff.tuning import SffTuning
from sffaudit.sff import SffConfig
from simulator.config import ScenarioConfig
from simulator.world import World

EGO, NPC = 0, 1
LENGTH_M, WIDTH_M = 4.6, 1.9


def _escapable(
    lon_m: float, lat_m: float, heading_rad: float, ego_mps=5.0, other_mps=8.0, **tuning
) -> bool:
    """Whether an actor at (lon_m, lat_m) in the frame of an ego heading 0.3 rad, turned
    heading_rad from the ego's heading, is escapable."""
    yaw = 0.3
    c, s = math.cos(yaw), math.sin(yaw)
    x = np.array([10.0, 10.0 + lon_m * c - lat_m * s])
    y = np.array([-4.0, -4.0 + lon_m * s + lat_m * c])
    two = np.ones(2)
    yaws, speeds = np.array([yaw, yaw + heading_rad]), np.array([ego_mps, other_mps])
    ids, kinds, zeros = np.arange(2), np.zeros(2, np.int8), np.zeros(2)
    bodies = Bodies(ids, kinds, x, y, yaws, speeds, zeros, LENGTH_M * two, WIDTH_M * two)
    params = SffTuning(**tuning).rule_params(SffConfig(), 1.0, 0.5)
    return bool(escapable(bodies, 0, 1, params))


def test_an_actor_behind_the_rear_is_escapable_and_one_ahead_is_not():
    assert _escapable(-0.5 * LENGTH_M - 0.1, 0.0, 0.0)
    assert not _escapable(-0.5 * LENGTH_M + 0.1, 0.0, 0.0, cross_escape_sin=0.0)
    assert not _escapable(8.0, 0.0, math.pi)  # oncoming ahead


def test_beside_a_standing_ego_only_with_side_escape_on():
    assert _escapable(0.0, 3.0, 0.0, ego_mps=0.5, side_escape_mps=1.5)
    assert not _escapable(0.0, 3.0, 0.0, ego_mps=2.0, side_escape_mps=1.5)  # ego too fast
    assert not _escapable(0.0, 3.0, 0.0, ego_mps=0.5, other_mps=0.3, side_escape_mps=1.5)
    assert not _escapable(0.0, 3.0, 0.0, ego_mps=0.5)  # rule off by default (0 m/s)


def test_crossing_actor_at_the_side_is_escapable_and_ahead_is_not():
    half = 0.5 * LENGTH_M

    def crossing(t_c_m: float, angle_rad: float, **kw) -> bool:
        """An actor 15 m before the point t_c_m along the ego's heading, heading through it
        at angle_rad to the ego's heading."""
        back = 15.0
        lon, lat = t_c_m - back * math.cos(angle_rad), -back * math.sin(angle_rad)
        return _escapable(lon, lat, angle_rad, **kw)

    assert _escapable(0.0, 12.0, -math.pi / 2)  # from the left, at the ego's middle
    assert not _escapable(0.0, 12.0, -math.pi / 2, cross_escape_sin=0.0)  # rule off
    assert not _escapable(half + 3.0, 12.0, -math.pi / 2)  # crossing in front of it
    assert not _escapable(0.0, 12.0, math.pi / 2)  # moving away
    assert not _escapable(0.0, 12.0, -math.pi / 2, other_mps=0.8)  # too slow to count
    # shallow, nearly oncoming (sin 0.35): the corridor is wide along the ego's heading line
    shallow = math.pi - 0.36
    assert crossing(4.2, shallow)
    assert not crossing(14.0, shallow)
    assert not crossing(4.2, math.pi - 0.2)  # |sin| 0.2 below cross_escape_sin 0.3
    # perpendicular: the edge is where the corridor reaches CROSS_FRONT_M behind the front
    edge = half - CROSS_FRONT_M + WIDTH_M
    assert not crossing(edge + 0.2, math.pi / 2)
    assert crossing(edge - 0.2, math.pi / 2)


def test_the_light_cap_keeps_only_candidates_up_to_the_nominal():
    grid = np.array([-8.0, -2.0, 0.0, 1.0, 3.0])
    assert cap_at_light(grid, 2, int(LightState.RED), True).tolist() == [-8.0, -2.0, 0.0]
    assert cap_at_light(grid, 2, -1, True).tolist() == grid.tolist()  # no light decides it
    assert cap_at_light(grid, 2, int(LightState.YELLOW), False).tolist() == grid.tolist()  # off


def _stopped_at_red_with_a_car_closing_behind(**params):
    """Ego stopped 1 m before a red stop line, a car (scripted) closing from 12 m behind at
    4 m/s and braking to stop just behind it. Returns the ego's front arc length per step
    and the stop line's arc length."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    rm = w.road_map
    red = int(LightState.RED)
    for t in np.arange(0.0, 200.0, 0.5):
        now, later = w._timing.states(t), w._timing.states(t + 8.0)
        ok = [i for i, sig in enumerate(rm.stop_signal) if now[sig] == red and later[sig] == red]
        if ok:
            break
    i = ok[0]
    lane, stop_s = int(rm.stop_lane[i]), float(rm.stop_s[i])
    w._step = int(round(t / w.config.dt_s))
    w._light_state[:] = w._timing.states(t)
    half = 0.5 * float(w.length[EGO])
    s_ego = stop_s - 1.0 - half
    w.driver.dest_lane[[EGO, NPC]] = int(rm.successors(lane)[0])
    w.driver.dest_s[[EGO, NPC]] = 40.0
    _place(w, EGO, lane, s_ego, 0.0)
    gap_end = s_ego - 0.5 * (float(w.length[EGO]) + float(w.length[NPC])) - 0.3  # 0.3 m behind
    s0, v0 = gap_end - 12.0, 4.0
    b = v0 * v0 / (2.0 * (gap_end - s0))

    def script(k: int) -> None:
        t_s = min(k * w.config.dt_s, v0 / b)
        _place(w, NPC, lane, s0 + v0 * t_s - 0.5 * b * t_s * t_s, v0 - b * t_s)
        w.accel[NPC] = -b if t_s < v0 / b else 0.0

    pol = SffPolicy(**params)
    fronts = []
    for k in range(100):
        script(k)
        obs = w._observe()
        on_lane = int(obs.states.lane[EGO]) == lane
        fronts.append(float(obs.lane_s_m[EGO]) + half if on_lane else math.inf)
        d = pol.decide(obs)
        w.step(d.accel_mps2, d.steer_rad)
    return fronts, stop_s


def test_no_escape_across_a_red_line_from_a_car_closing_behind():
    fronts, stop_s = _stopped_at_red_with_a_car_closing_behind()
    assert max(fronts) <= stop_s
    fronts_off, _ = _stopped_at_red_with_a_car_closing_behind(light_caps_accel=False)
    assert max(fronts_off) > max(fronts) + 0.3  # without the cap it moves up to escape
