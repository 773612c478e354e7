"""Cut-in ghosts (`sff_cutin`), the crossing escape and the moving-off gap timing of the SFF
policy: unit checks, a forced blind cut-in in the real World, fast = reference decisions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_sff import _place  # the same placement helper

from sffaudit.log import ActorFlag, EventKind, LightState
from sffaudit.policies import sff_kernels as kernels
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff_cutin import (
    GHOST_ID_OFFSET,
    cut_in_ghosts,
    cut_in_ghosts_reference,
    is_ghost,
)
from sffaudit.policies.sff_kernels import CROSS_FRONT_M
from sffaudit.policies.sff_reference import SffReferencePolicy, _arrival_s, _escapable
from simulator.config import ScenarioConfig
from simulator.world import World

EGO, NPC = 0, 1
LC_BLIND = np.uint32(int(ActorFlag.LANE_CHANGING) | int(ActorFlag.IGNORING_VEHICLES))


def _two_lane_road(w: World) -> tuple[int, int]:
    """(lane, its neighbour): a long lane outside junctions with a same-length neighbour."""
    rm = w.road_map
    for lane in np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70.0)):
        for nb in (int(rm.left[lane]), int(rm.right[lane])):
            if nb >= 0 and abs(rm.lane_length_m[nb] - rm.lane_length_m[lane]) < 1.0:
                return int(lane), nb
    raise AssertionError("the town has no two-lane road")


def _cut_in_world(npc_ahead_m: float = 8.0):
    """Ego at 11 m/s on a two-lane road, an NPC at 8 m/s `npc_ahead_m` ahead in the
    neighbour lane; the NPC is made to start a blind lane change into the ego's lane, its
    heading turned 0.03 rad toward it."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    lane, nb = _two_lane_road(w)
    rm = w.road_map
    w.driver.dest_lane[[EGO, NPC]] = lane
    w.driver.dest_s[[EGO, NPC]] = float(rm.lane_length_m[lane]) - 5.0
    _place(w, EGO, lane, 5.0, 11.0)
    _place(w, NPC, nb, 5.0 + npc_ahead_m, 8.0)
    w.driver.lc_target[NPC] = lane
    w.driver.lc_t[NPC] = 0.0
    sgn = 1.0 if lane == int(rm.left[nb]) else -1.0
    w.driver.lc_d0[NPC] = -sgn * 0.5 * (rm.width_m[nb] + rm.width_m[lane])
    w.yaw[NPC] += sgn * 0.03  # already turning toward the ego's lane
    w.driver.ignore_vehicles[NPC] = True
    w.flags[NPC] = LC_BLIND
    return w, w._observe(), lane, nb


def test_ghost_of_a_signalling_neighbour_sits_in_the_ego_lane():
    w, obs, lane, nb = _cut_in_world()
    path = np.array([lane])
    st, src = cut_in_ghosts(obs.states, obs.ego_index, obs.road_map, obs.lane_s_m, path)
    _, _, h_nb = w.road_map.pose_at(np.array([nb]), np.array([obs.lane_s_m[NPC]]))
    assert st.n == obs.states.n + 1 and src.tolist() == [*range(obs.states.n), NPC]
    g = st.n - 1
    assert st.id[g] == obs.states.id[NPC] + GHOST_ID_OFFSET and is_ghost(st.id).tolist()[-1]
    assert st.lane[g] == lane and st.speed[g] == obs.states.speed[NPC]
    s_g = obs.lane_s_m[NPC] * w.road_map.lane_length_m[lane] / w.road_map.lane_length_m[nb]
    x, y, h = w.road_map.pose_at(np.array([lane]), np.array([s_g]))
    assert (st.x[g], st.y[g], st.yaw[g]) == (x[0], y[0], h[0])
    # no indicator, heading away (a change out of the ego's lane that is not complete yet), or
    # the actor already on the path: no ghost
    quiet = obs.states.replace(flags=np.zeros_like(obs.states.flags))
    assert cut_in_ghosts(quiet, obs.ego_index, obs.road_map, obs.lane_s_m, path) == (quiet, None)
    yaw = obs.states.yaw.copy()
    yaw[NPC] -= 2.0 * (yaw[NPC] - h_nb[0])
    away = obs.states.replace(yaw=yaw)
    assert cut_in_ghosts(away, obs.ego_index, obs.road_map, obs.lane_s_m, path)[0] is away
    both = np.array([lane, nb])
    assert cut_in_ghosts(obs.states, 0, obs.road_map, obs.lane_s_m, both)[0].n == obs.states.n


def _drive(w: World, pol, obs, steps: int):
    decisions, hit = [], None
    for _ in range(steps):
        d = pol.decide(obs)
        decisions.append(d)
        res = w.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        hit = hit or next(
            (e for e in res.events if e.kind == EventKind.COLLISION and EGO in (e.actor, e.other)),
            None,
        )
        if res.done:
            break
    return decisions, hit


def test_blind_cut_in_is_yielded_to_early_only_with_ghosts():
    """Without ghosts the ego sees the cut-in only once the NPC swings across and hits it;
    with them it brakes from the first step, binds the NPC itself (the audit's id and rho)
    and leaves room."""
    w, obs, lane, _ = _cut_in_world()
    on, hit_on = _drive(w, SffPolicy(), obs, 60)
    w, obs, lane, _ = _cut_in_world()
    off, hit_off = _drive(w, SffPolicy(cut_in_cue_rad=-1.0), obs, 60)
    assert hit_on is None
    first_on = next(k for k, d in enumerate(on) if d.accel_mps2 < -0.5)
    first_off = next((k for k, d in enumerate(off) if d.accel_mps2 < -0.5), len(off))
    assert first_on <= 3 < first_off
    d0 = on[first_on]
    assert d0.binding_actor == NPC and d0.terms["cut_in"] == 1.0 and d0.terms["cut_in_rho"] >= 0
    assert "signalling a lane change" in d0.rationale
    assert all(d.binding_actor < GHOST_ID_OFFSET for d in on + off)
    assert hit_off is not None or min(d.accel_mps2 for d in off) < -4.0  # late and hard


def test_cut_in_decisions_equal_the_reference():
    w, obs, _, _ = _cut_in_world()
    fast, ref = SffPolicy(), SffReferencePolicy()
    for k in range(60):
        d_fast, d_ref = fast.decide(obs), ref.decide(obs)
        assert dataclasses.astuple(d_fast) == dataclasses.astuple(d_ref), f"step {k}"
        obs = w.step(d_ref.accel_mps2, d_ref.steer_rad).observation


def test_crossing_actor_at_the_side_is_escapable_and_ahead_is_not():
    w, obs, _, _ = _cut_in_world()
    st, e = obs.states, obs.ego_index
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    half = 0.5 * float(st.length[e])

    def actor_at(lon_m: float, lat_m: float, heading_rad: float):
        x = st.x[e] + lon_m * c - lat_m * s
        y = st.y[e] + lon_m * s + lat_m * c
        return st.replace(
            x=np.array([st.x[e], x]), y=np.array([st.y[e], y]),
            yaw=np.array([st.yaw[e], st.yaw[e] + heading_rad]), speed=np.array([5.0, 8.0]),
            length=st.length[:2], id=st.id[:2], kind=st.kind[:2], accel=st.accel[:2],
            steer=st.steer[:2], width=st.width[:2], lane=st.lane[:2], flags=st.flags[:2],
        )  # fmt: skip

    def crossing(t_c_m: float, angle_rad: float):
        """An actor 15 m before the point t_c_m along the ego's heading, heading through it at
        angle_rad to the ego's heading."""
        back = 15.0
        return actor_at(
            t_c_m - back * math.cos(angle_rad), -back * math.sin(angle_rad), angle_rad
        )

    rows = np.array([1])
    side = actor_at(0.0, 12.0, -math.pi / 2)  # from the left, at the ego's middle
    ahead = actor_at(half + 3.0, 12.0, -math.pi / 2)  # crossing in front of it
    away = actor_at(0.0, 12.0, math.pi / 2)  # moving away
    assert _escapable(side, 0, rows, 0.0, 0.3).tolist() == [True]
    assert _escapable(side, 0, rows, 0.0, 0.0).tolist() == [False]  # rule off
    assert _escapable(ahead, 0, rows, 0.0, 0.3).tolist() == [False]
    assert _escapable(away, 0, rows, 0.0, 0.3).tolist() == [False]
    # shallow, nearly oncoming (sin 0.35): the corridor is wide along the ego's heading line
    shallow = math.pi - 0.36
    assert _escapable(crossing(4.2, shallow), 0, rows, 0.0, 0.3).tolist() == [True]
    assert _escapable(crossing(14.0, shallow), 0, rows, 0.0, 0.3).tolist() == [False]
    assert _escapable(crossing(4.2, math.pi - 0.2), 0, rows, 0.0, 0.3).tolist() == [False]
    # perpendicular: the edge is where the corridor reaches CROSS_FRONT_M behind the front
    edge = half - CROSS_FRONT_M + 0.5 * float(st.width[0] + st.width[1])
    assert _escapable(crossing(edge + 0.2, math.pi / 2), 0, rows, 0.0, 0.3).tolist() == [False]
    assert _escapable(crossing(edge - 0.2, math.pi / 2), 0, rows, 0.0, 0.3).tolist() == [True]


@pytest.mark.parametrize("a", [0.0, 0.5, 2.5])
def test_arrival_time_with_acceleration_up_to_a_cap(a):
    d = np.array([0.0, 1.0, 10.0, 40.0, 200.0])
    v0, cap = 0.3, 10.0
    got = _arrival_s(d, np.full(5, v0), np.full(5, a), np.full(5, cap))
    for di, t in zip(d, got, strict=True):
        assert t == kernels.arrival_s(float(di), v0, a, cap)
        if a == 0.0:
            assert t == pytest.approx(di / 0.5)  # the 0.5 m/s floor
        else:  # integrate the motion: the distance covered in time t is di
            t_acc = (cap - v0) / a
            covered = v0 * min(t, t_acc) + 0.5 * a * min(t, t_acc) ** 2 + cap * max(t - t_acc, 0)
            assert covered == pytest.approx(di, abs=1e-9)


# ---------------------------------------------------------------- waiting in the junction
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
        track.append((int(st.lane[EGO]), float(obs.lane_s_m[EGO]) + half_e,
                      int(st.lane[NPC]), float(obs.lane_s_m[NPC]) - half_o))  # fmt: skip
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
    assert any(f.rationale.startswith("holding") and "conflict zone" in f.rationale
               for f in decisions[:k_pass])  # fmt: skip
    assert any(lane == cl and front > zin for lane, front, _, _ in track[k_pass:])  # it turns
    # timing the car at constant speed (gap_start_accel_mps2 < 0) sees the clash only once it
    # is past 1 m/s: later
    old = _green_start_left_turn(gap_start_accel_mps2=-1.0)[1]
    waits = [k for k, d in enumerate(decisions) if "conflict zone" in d.rationale]
    old_waits = [k for k, d in enumerate(old) if "conflict zone" in d.rationale]
    assert waits[0] == 0 and old_waits[0] > 10


# ---------------------------------------------------------------- no escape across a red line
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


def test_ghost_kernel_equals_the_numpy_reference():
    """`cut_in_ghosts` (numba) = `cut_in_ghosts_reference` on recorded observations with
    random indicators, headings and paths."""
    from sffaudit.record import scenario_config

    assert (
        int(ActorFlag.LANE_CHANGING), int(ActorFlag.COLLIDED)
    ) == (kernels._F_LC, kernels._F_COLLIDED)
    world = World(scenario_config("high"))
    obs = world.reset(4)
    pol = SffPolicy()
    rng = np.random.default_rng(0)
    rm = obs.road_map
    n_ghosts = 0
    for k in range(300):
        d = pol.decide(obs)
        if k % 10 == 0:
            st = obs.states
            flags = st.flags | np.where(rng.random(st.n) < 0.4, np.uint32(4), np.uint32(0))
            yaw = st.yaw + rng.normal(0.0, 0.05, st.n)
            moved = st.replace(flags=flags.astype(st.flags.dtype), yaw=yaw)
            for path in (np.asarray(obs.route_lanes)[:4], rng.integers(0, rm.n_lanes, 12)):
                for cue in (0.01, 0.0, 0.05):
                    got, src = cut_in_ghosts(moved, obs.ego_index, rm, obs.lane_s_m, path, cue)
                    want, src_w = cut_in_ghosts_reference(
                        moved, obs.ego_index, rm, obs.lane_s_m, path, cue
                    )
                    assert np.array_equal(src, src_w)
                    for name in got.field_names():
                        assert getattr(got, name).tobytes() == getattr(want, name).tobytes()
                    n_ghosts += got.n - st.n
        obs = world.step(d.accel_mps2, d.steer_rad).observation
    assert n_ghosts > 20
