"""Rule "cut-in" of the SFF policy: the ghost appears only with the indicator and a heading
toward the ego's path, sits in the lane the actor moves into, and makes the ego yield early to a
blind cut-in in the real World."""

from __future__ import annotations

import numpy as np
from test_sff import _place  # the same placement helper

from sffaudit.log import ActorFlag, EventKind
from sffaudit.policies.sff import SffPolicy
from sffaudit.policies.sff.cutin import GHOST_ID_OFFSET, ghost_rows, is_ghost, with_ghosts
from sffaudit.policies.sff.tables import Actors, RoadTables
from simulator.config import ScenarioConfig
from simulator.lanes import LaneGeometry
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


def cut_in_ghosts(st, e, road_map, lane_s_m, path, cue_rad=0.01):
    """The policy's ghost step: `ghost_rows` on the observation's actors, then `with_ghosts`."""
    road = RoadTables.build(road_map, LaneGeometry.of(road_map))
    actors = Actors.of(st, lane_s_m, np.full(st.n, -1))
    return with_ghosts(st, ghost_rows(e, actors, path, road, cue_rad))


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
    assert np.allclose([st.x[g], st.y[g], st.yaw[g]], [x[0], y[0], h[0]], rtol=0, atol=1e-9)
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
