"""The SFF driving policy as a whole: parameters, scenarios in the real World, recording.

The rules one by one: test_sff_{nominal,junction,cutin,escape,select,lateral}.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sffaudit.errors import CheckpointError, ConfigError
from sffaudit.log import ActorFlag, EventKind, LightState
from sffaudit.policies import make_policy, policy_names
from sffaudit.policies.sff import SffPolicy
from simulator.config import ScenarioConfig
from simulator.world import World

EGO = 0
# the junction gap rules off: only the safety potential decides
POTENTIAL_ONLY = {"entry_reaction_s": 0.0, "runner_horizon_s": 0.0, "gap_margin_s": -1.0}


# ---------------------------------------------------------------- parameters
def test_registry_params_roundtrip_and_errors():
    assert {"sff", "rss"} <= set(policy_names())
    pol = make_policy("sff")
    params = json.loads(json.dumps(pol.params))
    assert params["sff"]["margin_m"] > 0.3  # the ego's expanded margin
    assert params["ego_reaction_s"] > params["other_reaction_s"]
    assert params["brake"] in ("max", "comfort")
    assert SffPolicy(**params).params == params
    with pytest.raises(CheckpointError, match="x.pt"):
        make_policy("sff", claimed_sets="predictor", predictor_path="x.pt")
    with pytest.raises(ConfigError, match="claimed_sets"):
        make_policy("sff", claimed_sets="oracle")
    with pytest.raises(ConfigError, match="unknown"):
        make_policy("sff", bogus=1)
    with pytest.raises(ConfigError, match="brake"):
        make_policy("sff", brake="soft")


# ---------------------------------------------------------------- scenarios
def _place(w: World, row: int, lane: int, s_m: float, v_mps: float) -> None:
    x, y, h = w.geometry.pose(np.array([lane]), np.array([s_m]))
    w.x[row], w.y[row], w.yaw[row] = x[0], y[0], h[0]
    w.lane[row], w.s[row], w.d[row] = lane, s_m, 0.0
    w.speed[row], w.accel[row], w.steer[row] = v_mps, 0.0, 0.0
    w.prev_lane[row], w.next_conn[row] = -1, -1


def _straight_successor(w: World, lane: int) -> int:
    rm = w.road_map
    succ = rm.successors(lane)
    return int(succ[np.argmax(rm.turn[succ] == 1)])


def _drive(w: World, pol, obs, steps: int, on_step=None):
    decisions, hit = [], None
    for k in range(steps):
        if on_step is not None:
            obs = on_step(k, obs)
        d = pol.decide(obs)
        decisions.append(d)
        res = w.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        for e in res.events:
            if e.kind == EventKind.COLLISION and EGO in (e.actor, e.other):
                hit = e
        if res.done:
            break
    return obs, decisions, hit


def _leader_scenario(leader_s_m: float = 30.0, leader_v_mps: float = 11.0, **params):
    """Ego at 11 m/s and a leader (centre 28 m ahead at 11 m/s by default) on a long straight
    lane; at step 10 the leader brakes at its maximum and stays stopped."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(0)
    rm = w.road_map
    road = np.flatnonzero((rm.junction < 0) & (rm.lane_length_m > 70))
    stop_at = dict(zip(rm.stop_lane.tolist(), rm.stop_s.tolist(), strict=True))
    lane = int(road[0])
    assert stop_at.get(lane, 1e9) > 40.0
    nxt = _straight_successor(w, lane)
    w.driver.dest_lane[[EGO, 1]] = int(rm.successors(nxt)[0])
    w.driver.dest_s[[EGO, 1]] = 50.0
    _place(w, EGO, lane, 2.0, 11.0)
    _place(w, 1, lane, leader_s_m, leader_v_mps)
    w.flags[1] = 0
    obs = w._observe()
    pol = make_policy("sff", **params)
    pol.reset(obs)

    def brake_leader(k, obs):
        if k == 10:
            w.flags[1] |= np.uint32(ActorFlag.COLLIDED)
        return obs

    return w, pol, obs, brake_leader


def test_follows_a_hard_braking_leader_without_collision():
    w, pol, obs, brake_leader = _leader_scenario()
    obs, decisions, hit = _drive(w, pol, obs, 200, brake_leader)
    assert hit is None
    assert obs.states.speed[EGO] < 0.05  # stopped behind it
    gap = np.hypot(w.x[1] - w.x[EGO], w.y[1] - w.y[EGO]) - 0.5 * (w.length[1] + w.length[EGO])
    assert 0.3 < gap < 12.0
    braking = [d for d in decisions if d.accel_mps2 < -0.5]
    assert braking and any(d.binding_actor == int(w.id[1]) for d in braking)
    assert any("instead of" in d.rationale and "#1" in d.rationale for d in braking)
    assert all(d.rho >= 0.0 for d in decisions)
    jerk = np.abs(np.diff([d.accel_mps2 for d in decisions])) / obs.dt_s
    assert np.median(jerk) < 1.0  # smooth almost everywhere


def test_force_and_margin_on_request():
    # a stopped car 6 m (bumper to bumper) ahead of the ego at 11 m/s: the overlap of the claims
    # cannot be avoided any more, rho > 0 on every step until contact
    w, pol, obs, brake_leader = _leader_scenario(12.7, 0.0, with_force=True)
    obs, decisions, hit = _drive(w, pol, obs, 30, brake_leader)
    pos = [d for d in decisions if d.rho > 0]
    assert pos and all(d.terms["force_computed"] == 1.0 for d in pos)
    yaw = obs.states.yaw[EGO]
    along = [d.force[0] * np.cos(yaw) + d.force[1] * np.sin(yaw) for d in pos]
    assert np.median(along) < 0.0  # the leader pushes the ego back
    assert all(d.accel_mps2 <= -7.9 for d in pos)  # full braking: the safety procedure
    assert all("safety procedure" in d.rationale for d in pos)
    assert all(abs(d.margin) < 1e-3 for d in pos)  # the procedure meets the constraint exactly
    assert all(d.force == (0.0, 0.0, 0.0, 0.0) for d in decisions if d.rho == 0)


def _red_light_runner_setup(seed: int = 0):
    """Ego on a green approach, an NPC on the crossing approach (red for it) that runs the
    light: both reach the conflict zone at the same time at 11 m/s."""
    w = World(ScenarioConfig(n_npcs=1, aggression="no"))
    w.reset(seed)
    rm, g = w.road_map, w.geometry
    t = 0.0
    for _ in range(400):
        now, later = w._timing.states(t), w._timing.states(t + 7.0)
        for i, lane_e in enumerate(rm.stop_lane):
            sig_e = rm.stop_signal[i]
            if now[sig_e] != LightState.GREEN or later[sig_e] != LightState.GREEN:
                continue
            ce = _straight_successor(w, int(lane_e))
            for k, lane_c in enumerate(rm.stop_lane):
                sig_c = rm.stop_signal[k]
                if rm.junction[ce] != rm.signal_junction[sig_c] or now[sig_c] != LightState.RED:
                    continue
                cc = _straight_successor(w, int(lane_c))
                if g.conflict[ce, cc] and rm.turn[ce] == 1 and rm.turn[cc] == 1:
                    return w, t, int(lane_e), ce, int(lane_c), cc
        t += 0.5
    raise AssertionError("no crossing found")


@pytest.mark.parametrize("claims", ["procedure", "predictor"])
def test_stops_for_a_vehicle_running_a_red_light_across_its_path(claims):
    w, t_green, lane_e, ce, lane_c, cc = _red_light_runner_setup()
    rm, g = w.road_map, w.geometry
    w._step = int(round(t_green / w.config.dt_s))
    w._light_state[:] = w._timing.states(t_green)
    to_conflict = 42.0
    s_e = float(rm.lane_length_m[lane_e]) + g.zone_in[ce, cc] - to_conflict
    s_c = float(rm.lane_length_m[lane_c]) + g.zone_in[cc, ce] - to_conflict
    assert s_e > 0 and s_c > 0
    _place(w, EGO, lane_e, s_e, 11.0)
    _place(w, 1, lane_c, s_c, 11.0)
    w.flags[1] = 0
    w.driver.dest_lane[EGO] = int(rm.successors(ce)[0])
    w.driver.dest_lane[1] = int(rm.successors(cc)[0])
    w.driver.dest_s[[EGO, 1]] = 40.0
    w.driver.light_lane[1] = lane_c  # the NPC has decided to run this red light
    w.driver.ignore_light[1] = True
    obs = w._observe()
    # the potential's own response, no gap rules; on either claim source
    pol = make_policy("sff", **POTENTIAL_ONLY, claimed_sets=claims)
    pol.reset(obs)
    obs, decisions, hit = _drive(w, pol, obs, 160)
    assert hit is None
    runner = int(w.id[1])
    assert any(d.binding_actor == runner and d.accel_mps2 < 0 for d in decisions)
    assert min(d.accel_mps2 for d in decisions) < -1.0
    # the NPC really ran the red light through the ego's path
    assert rm.junction[w.lane[1]] < 0 and w.prev_lane[1] >= 0


def _runner_approach(**params):
    """Ego 60 m before the conflict zone of a green crossing at 11 m/s, a light runner 45 m
    before it on the red crossing approach; (decisions, hit, ego lanes driven, runner row)."""
    w, t_green, lane_e, ce, lane_c, cc = _red_light_runner_setup()
    rm, g = w.road_map, w.geometry
    w._step = int(round(t_green / w.config.dt_s))
    w._light_state[:] = w._timing.states(t_green)
    s_e = float(rm.lane_length_m[lane_e]) + g.zone_in[ce, cc] - 60.0
    s_c = float(rm.lane_length_m[lane_c]) + g.zone_in[cc, ce] - 45.0
    assert s_e > 0 and s_c > 0
    _place(w, EGO, lane_e, s_e, 11.0)
    _place(w, 1, lane_c, s_c, 11.0)
    w.flags[1] = 0
    w.driver.dest_lane[EGO] = int(rm.successors(ce)[0])
    w.driver.dest_lane[1] = int(rm.successors(cc)[0])
    w.driver.dest_s[[EGO, 1]] = 40.0
    w.driver.light_lane[1] = lane_c
    w.driver.ignore_light[1] = True
    obs = w._observe()
    pol = make_policy("sff", **params)
    pol.reset(obs)
    lanes: list[tuple[int, int]] = []

    def log_lanes(k, o):
        lanes.append((int(o.states.lane[EGO]), int(o.states.lane[1])))
        return o

    obs, decisions, hit = _drive(w, pol, obs, 160, log_lanes)
    return decisions, hit, lanes, rm, lane_c


def test_holds_before_the_junction_while_a_light_runner_approaches():
    decisions, hit, lanes, rm, lane_c = _runner_approach()
    assert hit is None
    assert any(d.rationale.startswith("holding") for d in decisions)
    # the ego does not enter the junction while the runner is still on its approach
    assert not any(rm.junction[e] >= 0 and r == lane_c for e, r in lanes)
    off, _, _, _, _ = _runner_approach(**POTENTIAL_ONLY)
    assert not any(d.rationale.startswith("holding") for d in off)


def _episode(aggression: str, seed: int, steps: int) -> tuple[int, bool]:
    """(steps driven, whether the ego collided) of one run."""
    w = World(ScenarioConfig(aggression=aggression))
    obs = w.reset(seed)
    pol = make_policy("sff")
    pol.reset(obs)
    obs, decisions, hit = _drive(w, pol, obs, steps)
    return len(decisions), hit is not None


def test_short_run_at_no_aggression_drives_without_collision():
    w = World(ScenarioConfig(aggression="no"))
    obs = w.reset(1)
    pol = make_policy("sff")
    pol.reset(obs)
    travelled = 0.0

    def count(k, o):
        nonlocal travelled
        travelled += float(o.states.speed[EGO]) * o.dt_s
        return o

    obs, decisions, hit = _drive(w, pol, obs, 1200, count)
    assert hit is None
    assert travelled > 200.0
    assert abs(obs.lane_offset_m[EGO]) < 1.5
    assert all(np.isfinite(d.accel_mps2) and np.isfinite(d.steer_rad) for d in decisions)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_5000_steps_at_no_aggression(seed):
    n, collided = _episode("no", seed, 5000)
    assert not collided and n == 5000


# ---------------------------------------------------------------- recording and audit replay
def test_record_and_recorded_rho_matches_replay(tmp_path):
    from sffaudit.audit.sff_replay import policy_rho_at
    from sffaudit.log import read
    from sffaudit.record import record_run

    out = tmp_path / "sff.mcap"
    summary = record_run(out, policy="sff", aggression="high", seed=0, steps=400,
                         town="classic")  # calibrated seed 0 binds no actor in 400 steps
    assert summary.steps >= 1
    log = read(out)
    params = log.meta.policy_params
    assert params["sff"]["margin_m"] == make_policy("sff").params["sff"]["margin_m"]
    dec = log.decisions.drop_duplicates("step", keep="last")
    hit = dec[dec["binding_actor"] >= 0]
    assert len(hit) > 0
    hit = hit.iloc[:: max(1, len(hit) // 12)]
    rows = np.searchsorted(log.states.steps, hit["step"].to_numpy())
    ego_col = log.states.column(int(log.meta.ego_id))
    replay = policy_rho_at(log, ego_col, rows, hit["binding_actor"].to_numpy(), params)
    close = np.isclose(replay, hit["rho"].to_numpy(), rtol=1e-6, atol=1e-9)
    assert close.mean() >= 0.8  # the audit replays the ego's path from the lanes it drove


def test_predictor_claimed_sets_drive_and_record(tmp_path) -> None:
    """--claimed-sets predictor: the shipped checkpoint gives the other actors' claims."""
    from sffaudit.log import read
    from sffaudit.record import record_run

    out = tmp_path / "pred.mcap"
    summary = record_run(out, policy="sff", aggression="intermediate", seed=1, steps=300,
                         policy_params={"claimed_sets": "predictor"})
    assert summary.steps >= 1
    log = read(out)
    assert log.meta.policy_params["claimed_sets"] == "predictor"
    assert log.meta.policy_params["predictor_path"].endswith("predictor.pt")
    assert (log.decisions["rationale"].str.len() > 0).all()


def test_predictor_claims_follow_a_hard_braking_leader_without_collision():
    """The same rules on the learned claims: a queue behind a braking leader."""
    w, pol, obs, brake_leader = _leader_scenario(claimed_sets="predictor")
    obs, decisions, hit = _drive(w, pol, obs, 200, brake_leader)
    assert hit is None
    assert obs.states.speed[EGO] < 0.05
    gap = np.hypot(w.x[1] - w.x[EGO], w.y[1] - w.y[EGO]) - 0.5 * (w.length[1] + w.length[EGO])
    assert 0.3 < gap < 12.0
    assert any(d.binding_actor == int(w.id[1]) and d.accel_mps2 < -0.5 for d in decisions)


def test_predictor_claims_hold_before_the_junction_while_a_light_runner_approaches():
    """The junction gate works the same on the learned claims (the claim source is an input)."""
    decisions, hit, lanes, rm, lane_c = _runner_approach(claimed_sets="predictor")
    assert hit is None
    assert any(d.rationale.startswith("holding") for d in decisions)
    assert not any(rm.junction[e] >= 0 and r == lane_c for e, r in lanes)
