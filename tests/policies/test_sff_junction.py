"""Rules "junction" and "gap" of the SFF policy: hold before a blocked box, take only crossing
or oncoming movers into the entry gate, time arrivals, and yield to a gap shorter than the
acceptance time by waiting before the conflict zone (a left-turner in the real World)."""

from __future__ import annotations

import numpy as np
import pytest
from test_sff import _place  # the same placement helper

from sffaudit.log import EventKind, LightState
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff.gap import arrival_s, gap_clash
from sffaudit.policies.sff.junction import box_blocked, entry_gate_rows
from sffaudit.policies.sff.tables import Actors, RoadTables
from sffaudit.policies.sff.tuning import SffTuning
from sffaudit.sff import SffConfig
from simulator.config import ScenarioConfig
from simulator.lanes import LaneGeometry
from simulator.world import World

EGO, NPC = 0, 1


def _params(**tuning):
    return SffTuning(**tuning).rule_params(SffConfig(), 1.0, 0.5)


def _actors(speed, lane, lane_s, yaw=None, accel=None) -> Actors:
    n = len(speed)
    zeros = np.zeros(n)
    return Actors(
        np.asarray(speed, float),
        zeros if accel is None else np.asarray(accel, float),
        zeros if yaw is None else np.asarray(yaw, float),
        np.full(n, 4.5),
        np.asarray(lane, np.int32),
        np.asarray(lane_s, float),
        -np.ones(n, np.int64),
        np.zeros(n, np.uint32),
    )


def test_a_slow_actor_on_the_connector_or_near_the_exit_start_blocks_the_box():
    conn, exit_lane, other = 7, 8, 9
    p = _params()  # box_room_m 2 m, box_slow_mps 2 m/s

    def blocked(lane: int, s_m: float, v_mps: float, **kw) -> bool:
        actors = _actors([5.0, v_mps], [3, lane], [10.0, s_m])
        return bool(box_blocked(conn, exit_lane, 0, actors, _params(**kw) if kw else p))

    assert blocked(conn, 3.0, 0.5)  # stopped on the connector
    assert blocked(exit_lane, 6.0, 1.0)  # rear 3.75 m in: less than 4.5 m + 2 m free
    assert not blocked(exit_lane, 9.0, 1.0)  # rear 6.75 m in: room for the ego
    assert not blocked(exit_lane, 6.0, 5.0)  # moving away: it clears
    assert not blocked(other, 3.0, 0.0)
    assert blocked(exit_lane, 9.0, 1.0, box_room_m=3.0)


def test_the_entry_gate_takes_only_moving_crossers_and_oncomers_off_the_path():
    path = np.array([3, 4, 5], np.int64)
    speed = [8.0, 8.0, 8.0, 0.5, 8.0, 8.0]
    yaw = [0.0, np.pi / 2, np.pi, np.pi / 2, 0.2, np.pi / 2]
    lane = [3, 11, 12, 13, 14, 4]  # the last crosses on the ego's path: not the gate's case
    actors = _actors(speed, lane, np.zeros(6), yaw=yaw)
    assert entry_gate_rows(0, path, actors, _params()).tolist() == [0, 1, 2]


@pytest.mark.parametrize("a", [0.0, 0.5, 2.5])
def test_arrival_time_with_acceleration_up_to_a_cap(a):
    v0, cap = 0.3, 10.0
    for d in (0.0, 1.0, 10.0, 40.0, 200.0):
        t = arrival_s(d, v0, a, cap)
        if a == 0.0:
            assert t == pytest.approx(d / 0.5)  # the 0.5 m/s floor
        else:  # integrate the motion: the distance covered in time t is d
            t_acc = (cap - v0) / a
            covered = v0 * min(t, t_acc) + 0.5 * a * min(t, t_acc) ** 2 + cap * max(t - t_acc, 0)
            assert covered == pytest.approx(d, abs=1e-9)


def _left_turn_setup():
    """A signalised approach with a left-turn connector and, green at the same time, the
    oncoming approach whose straight connector crosses it; (world, t, lanes, connectors)."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    rm, g = w.road_map, w.geometry
    green = int(LightState.GREEN)
    t = 0.0
    for _ in range(400):
        now, later = w._timing.states(t), w._timing.states(t + 12.0)
        for i, lane_e in enumerate(rm.stop_lane):
            if now[rm.stop_signal[i]] != green or later[rm.stop_signal[i]] != green:
                continue
            succ = rm.successors(int(lane_e))
            for cl in succ[rm.turn[succ] == 2]:
                for k, lane_o in enumerate(rm.stop_lane):
                    sig_o = rm.stop_signal[k]
                    if lane_o == lane_e or rm.junction[cl] != rm.signal_junction[sig_o]:
                        continue
                    if now[sig_o] != green:
                        continue
                    so = rm.successors(int(lane_o))
                    straight = so[rm.turn[so] == 1]
                    if straight.size and g.conflict[cl, straight[0]]:
                        return w, t, int(lane_e), int(cl), int(lane_o), int(straight[0])
        t += 0.5
    raise AssertionError("no left turn against an oncoming green found")


def _green_start_left_turn(**params):
    """Ego stopped at the line of a left turn just turned green, the oncoming NPC moving off
    from its line (0.5 m/s, 2.5 m/s^2) to go straight across the turn without yielding
    (scripted). Returns, per step,
    (ego lane, ego front on its connector, NPC lane, NPC rear on its connector), the
    decisions, the collision event, the geometry, the connectors and the NPC's exit lane."""
    w, t, lane_e, cl, lane_o, cs = _left_turn_setup()
    rm = w.road_map
    w._step = int(round(t / w.config.dt_s))
    w._light_state[:] = w._timing.states(t)
    half_e, half_o = 0.5 * float(w.length[EGO]), 0.5 * float(w.length[NPC])
    _place(w, EGO, lane_e, float(rm.lane_length_m[lane_e]) - 1.0 - half_e, 0.0)
    _place(w, NPC, lane_o, float(rm.lane_length_m[lane_o]) - 1.0 - half_o, 0.5)
    w.accel[NPC] = 2.5
    w.flags[NPC] = 0
    w.driver.dest_lane[EGO] = int(rm.successors(cl)[0])
    w.driver.dest_lane[NPC] = int(rm.successors(cs)[0])
    w.driver.dest_s[[EGO, NPC]] = 40.0
    s0 = float(rm.lane_length_m[lane_o]) - 1.0 - half_o
    chain = [(lane_o, float(rm.lane_length_m[lane_o])), (cs, float(rm.lane_length_m[cs]))]
    beyond = int(rm.successors(cs)[0])

    def script(k: int) -> None:
        """The NPC is scripted, not driven: 0.5 m/s + 2.5 m/s^2 up to 8 m/s along its lanes,
        whatever the ego does (a driver that does not yield)."""
        t_s = k * w.config.dt_s
        t_acc = (8.0 - 0.5) / 2.5
        dist = 0.5 * min(t_s, t_acc) + 1.25 * min(t_s, t_acc) ** 2 + 8.0 * max(t_s - t_acc, 0.0)
        s_m, lane = s0 + dist, beyond
        for ln, length in chain:
            if s_m < length:
                lane = ln
                break
            s_m -= length
        _place(w, NPC, lane, s_m, 0.5 + 2.5 * min(t_s, t_acc))
        w.accel[NPC] = 2.5 if t_s < t_acc else 0.0
        w.next_conn[NPC] = cs if lane == lane_o else -1  # its intent, as a driver shows it

    script(0)
    obs = w._observe()
    pol = SffPolicy(**params)
    track, decisions, hit = [], [], None
    for k in range(200):
        script(k)
        obs = w._observe()
        st = obs.states
        ego_front, npc_rear = float(obs.lane_s_m[EGO]) + half_e, float(obs.lane_s_m[NPC]) - half_o
        track.append((int(st.lane[EGO]), ego_front, int(st.lane[NPC]), npc_rear))
        d = pol.decide(obs)
        decisions.append(d)
        res = w.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        hit = hit or next((e for e in res.events if e.kind == EventKind.COLLISION), None)
        if res.done:
            break
    return track, decisions, hit, w.geometry, cl, cs, beyond


def test_left_turner_enters_and_waits_before_the_conflict_zone():
    """The oncoming car has the way: the ego enters the junction on green but stops before
    the conflict zone until the car has passed it, then turns."""
    track, decisions, hit, g, cl, cs, beyond = _green_start_left_turn()
    assert hit is None
    zin, zout = g.zone_in[cl, cs], g.zone_out[cs, cl]
    passed = [npc == cs and rear > zout or npc == beyond for _, _, npc, rear in track]
    k_pass = passed.index(True)
    ego_in = [lane == cl for lane, _, _, _ in track]
    assert any(ego_in[:k_pass])  # it entered the junction before the car passed
    assert all(front < zin for lane, front, _, _ in track[:k_pass] if lane == cl)
    assert any(
        f.rationale.startswith("holding") and "conflict zone" in f.rationale
        for f in decisions[:k_pass]
    )
    assert any(lane == cl and front > zin for lane, front, _, _ in track[k_pass:])  # it turns
    # timing the car at constant speed (gap_start_accel_mps2 < 0) sees the clash only once it
    # is past 1 m/s: later
    old = _green_start_left_turn(gap_start_accel_mps2=-1.0)[1]
    waits = [k for k, d in enumerate(decisions) if "conflict zone" in d.rationale]
    old_waits = [k for k, d in enumerate(old) if "conflict zone" in d.rationale]
    assert waits[0] == 0 and old_waits[0] > 10


def test_gap_rule_yields_only_to_a_gap_shorter_than_the_acceptance_time():
    """The ego stopped at the left-turn line, the oncoming car at 8 m/s on its approach: the
    first conflict zone is a clash while the car reaches it within gap_margin_s of the ego,
    and none once the car is far enough back, stopped, or held by its red light."""
    w, t, lane_e, cl, lane_o, cs = _left_turn_setup()
    rm, g = w.road_map, w.geometry
    road = RoadTables.build(rm, LaneGeometry.of(rm))
    green = w._timing.states(t)
    half = 0.5 * float(w.length[EGO])
    _place(w, EGO, lane_e, float(rm.lane_length_m[lane_e]) - 1.0 - half, 0.0)
    half_o = 0.5 * float(w.length[NPC])
    _place(w, NPC, lane_o, float(rm.lane_length_m[lane_o]) - 10.0 - half_o, 8.0)
    w.next_conn[NPC] = cs
    obs = w._observe()
    base = Actors.of(obs.states, obs.lane_s_m, obs.next_connector)

    def clash(back_m: float, v_mps: float = 8.0, lights=green, **tuning) -> float:
        """The first clash with the car's front back_m [m] before its line at v_mps."""
        speed, lane_s = base.speed.copy(), base.lane_s.copy()
        speed[NPC], lane_s[NPC] = v_mps, float(rm.lane_length_m[lane_o]) - back_m - half_o
        actors = base._replace(speed=speed, lane_s=lane_s)
        return gap_clash(cl, 1.0, EGO, actors, road, np.asarray(lights), _params(**tuning))

    assert clash(10.0) == pytest.approx(g.zone_in[cl, cs])  # it is there first: wait
    assert clash(250.0) == np.inf  # it arrives long after the ego has left the zone
    assert clash(10.0, v_mps=0.0) == np.inf  # standing: no gap to accept
    red = green.copy()
    red[rm.stop_signal[list(rm.stop_lane).index(lane_o)]] = int(LightState.RED)
    assert clash(10.0, lights=red) == np.inf  # held by its light: the runner rule's case
    far = next(d for d in np.arange(10.0, 250.0, 5.0) if clash(d) == np.inf)
    assert clash(far, gap_margin_s=4.0) < np.inf  # a longer acceptance time: still a clash
