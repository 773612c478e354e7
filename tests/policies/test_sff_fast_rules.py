"""The SFF policy's numba rules (`sff_kernels`) equal their numpy reference
(`SffReferencePolicy`, `sff_nominal`, `sff_select`, `sff_lateral`): whole runs decide
identically, and each kernel agrees with its reference on perturbed recorded observations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sffaudit.log import TrafficLights
from sffaudit.policies import sff_kernels as kernels
from sffaudit.policies.sff import HOLD_REASONS, SffPolicy
from sffaudit.policies.sff_lateral import pursuit_point
from sffaudit.policies.sff_nominal import can_stop_comfortably, nominal_accel, route_path
from sffaudit.policies.sff_reference import SffReferencePolicy, _escapable
from sffaudit.policies.sff_select import candidate_grid, select
from sffaudit.record import scenario_config
from simulator.world import World


def _same(a, b) -> bool:
    return dataclasses.astuple(a) == dataclasses.astuple(b)


@pytest.mark.parametrize(
    ("aggression", "seed", "steps", "params"),
    [
        ("intermediate", 2, 500, {}),  # following and full braking
        ("high", 4, 400, {}),  # a lane change
        ("intermediate", 3, 300, {"side_escape_mps": 1.5, "box_room_m": -1.0}),
        ("low", 5, 300, {"brake": "comfort", "decay": 0.8}),
    ],
)
def test_fast_policy_decides_exactly_as_the_reference(aggression, seed, steps, params):
    world = World(scenario_config(aggression))
    obs = world.reset(seed)
    fast, ref = SffPolicy(**params), SffReferencePolicy(**params)
    fast.reset(obs)
    ref.reset(obs)
    for k in range(steps):
        d_ref, d_fast = ref.decide(obs), fast.decide(obs)
        assert _same(d_ref, d_fast), f"step {k}: {d_ref} != {d_fast}"
        res = world.step(d_ref.accel_mps2, d_ref.steer_rad)
        obs = res.observation
        if res.done:
            break


# ---------------------------------------------------------------- recorded observations
@pytest.fixture(scope="module")
def recorded():
    """Every 5th observation of 600 steps of the fast policy at aggression intermediate,
    with the two policies reset on the town."""
    world = World(scenario_config("intermediate"))
    obs = world.reset(3)
    fast, ref = SffPolicy(), SffReferencePolicy()
    fast.reset(obs)
    ref.reset(obs)
    out = []
    for k in range(600):
        d = fast.decide(obs)
        if k % 5 == 0:
            out.append(obs)
        obs = world.step(d.accel_mps2, d.steer_rad).observation
    return out, fast, ref


def _perturbed(obs, rng):
    """The observation with random speeds, accelerations, headings, lane positions, next
    connectors and light states: the rules' branches all become likely."""
    st, rm = obs.states, obs.road_map
    n = st.n
    conn = np.flatnonzero(rm.junction >= 0)
    states = st.replace(
        speed=np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.0, 14.0, n)),
        accel=rng.uniform(-4.0, 2.0, n),
        yaw=st.yaw + rng.choice([0.0, 0.0, math.pi / 2, -math.pi / 2, math.pi], n),
    )
    lane_s = rng.uniform(0.0, 1.0, n) * rm.lane_length_m[np.clip(st.lane, 0, rm.n_lanes - 1)]
    nxt = np.where(rng.random(n) < 0.3, -1, rng.choice(conn, n))
    lights = TrafficLights(
        obs.lights.ids, rng.integers(0, 4, obs.lights.state.shape[0]).astype(obs.lights.state.dtype)
    )
    return dataclasses.replace(
        obs,
        states=states,
        lane_s_m=lane_s,
        next_connector=nxt.astype(obs.next_connector.dtype),
        lights=lights,
    )


def _path(ref, obs):
    st, e = obs.states, obs.ego_index
    return route_path(
        obs.road_map,
        ref._toward,
        np.asarray(obs.route_lanes),
        int(st.lane[e]),
        float(obs.lane_s_m[e]),
        int(obs.destination[0]),
        ref.tuning.lookahead_m,
        ref.config.path_lanes,
    )


def test_route_path_nominal_and_pursuit_match_reference(recorded):
    observations, fast, ref = recorded
    rng = np.random.default_rng(0)
    tab, tun = fast._tables, fast.tuning
    for obs in observations:
        st, e, rm = obs.states, obs.ego_index, obs.road_map
        lane, s_m = int(st.lane[e]), float(obs.lane_s_m[e])
        for lookahead in (tun.lookahead_m, rng.uniform(5.0, 200.0)):
            for route in (np.asarray(obs.route_lanes), rng.integers(0, rm.n_lanes, 6)):
                for dest in (int(obs.destination[0]), -1):
                    want = route_path(rm, ref._toward, route, lane, s_m, dest, lookahead, 8)
                    lanes, starts, lc = kernels.route_path(
                        tab.succ_start, tab.succ, tab.left, tab.right, tab.lane_len_m,
                        tab.toward, route, lane, s_m, dest, lookahead, 8,
                    )  # fmt: skip
                    assert np.array_equal(lanes, want.lanes) and lc == want.lane_change_to
                    assert np.array_equal(starts, want.start_m)
        path = _path(ref, obs)
        light_state = rng.integers(0, 4, obs.lights.state.shape[0]).astype(np.int8)
        for _ in range(4):
            kw = dict(
                v_mps=rng.uniform(0.0, 15.0), length_m=rng.uniform(3.0, 12.0),
                max_accel_mps2=rng.uniform(1.0, 4.0), comfort_brake_mps2=rng.uniform(2.0, 4.0),
                max_brake_mps2=rng.uniform(5.0, 9.0), go_on_yellow=bool(rng.random() < 0.3),
            )  # fmt: skip
            hold = rng.choice([math.inf, rng.uniform(-2.0, 40.0), 0.2])
            want = nominal_accel(rm, path, ref._stop_s, ref._stop_signal, light_state, **kw,
                                 params=tun.nominal(), hold_m=hold)  # fmt: skip
            got = kernels.nominal_accel(
                path.lanes, path.start_m, tab.vlim, tab.vlim_sq, ref._stop_s, ref._stop_signal,
                light_state, *kw.values(), tun.speed_gain_per_s, tun.curve_brake_frac,
                tun.stop_brake_frac, tun.stop_gap_m, hold,
            )  # fmt: skip
            assert got == dataclasses.astuple(want)[:6]  # all but hold_reason
        for seq, ln in ((path.lanes, lane), (np.asarray(obs.route_lanes), lane),
                        (path.lanes, int(rng.integers(0, rm.n_lanes)))):  # fmt: skip
            for s in (s_m + rng.uniform(0.0, 60.0), rng.uniform(-1.0, 300.0), 0.0):
                want = pursuit_point(rm, seq, ln, s)
                got = kernels.pursuit_point(
                    tab.succ_start, tab.succ, tab.lane_len_m, tab.lane_start, tab.points,
                    tab.s_vertex, tab.s_global, seq, ln, s,
                )  # fmt: skip
                assert got == want


def test_junction_rules_match_reference(recorded):
    observations, fast, ref = recorded
    rng = np.random.default_rng(1)
    tab, tun = fast._tables, fast.tuning
    conn = np.flatnonzero(observations[0].road_map.junction >= 0)
    seen = {"hold": 0, "wait": 0, "runner": 0, "gap": 0, "gate": 0}
    for obs0 in observations:
        for _ in range(3):
            obs = _perturbed(obs0, rng)
            st, e = obs.states, obs.ego_index
            comfort = float(obs.vehicle_specs[str(int(st.kind[e]))]["comfort_brake_mps2"])
            path = _path(ref, obs)
            a_nom = float(rng.uniform(-3.0, 2.0))
            hold = ref._box_hold(obs, path, a_nom)
            assert fast._box_hold(obs, path, a_nom) == hold
            seen["hold"] += math.isfinite(hold[0])
            seen["wait"] += hold[1] == HOLD_REASONS["gap"]
            d_entry = float(rng.uniform(-5.0, 45.0))
            stoppable = can_stop_comfortably(float(st.speed[e]), d_entry - tun.stop_gap_m,
                                             comfort)  # fmt: skip
            c = int(rng.choice(conn))
            first = kernels.gap_clash(
                c, d_entry, e, st.speed, st.length, st.lane, obs.lane_s_m, obs.next_connector,
                obs.lights.state, tab.junction, tab.lane_len_m, ref._stop_s, ref._stop_signal,
                tab.conflict, tab.zone_in, tab.zone_out, tun.gap_margin_s, tun.gap_accel_mps2,
                st.accel, tab.vlim, tun.gap_start_accel_mps2,
            )  # fmt: skip
            assert ref._gap_clash(obs, c, d_entry) == first
            seen["gap"] += math.isfinite(first)
            j = int(tab.junction[c])
            runner = kernels.runner_coming(
                j, e, st.speed, st.accel, st.length, st.lane, obs.lane_s_m, obs.lights.state,
                tab.signal_junction, ref._stop_s, ref._stop_signal, tun.runner_horizon_s,
                tun.runner_brake_mps2,
            )  # fmt: skip
            assert ref._runner_coming(obs, j, d_entry) == (stoppable and runner)
            seen["runner"] += stoppable and runner
            rows = kernels.entry_gate_rows(e, path.lanes, st.speed, st.yaw, st.lane,
                                           tun.entry_heading_rad)  # fmt: skip
            gate = False
            if stoppable and rows.shape[0] > 1:
                gate = _gate(fast, obs, path, a_nom, rows)
            assert ref._entry_gate_blocked(obs, path, a_nom, d_entry) == gate
            seen["gate"] += gate
    assert all(v > 0 for v in seen.values()), seen  # every rule fired somewhere


def _gate(fast, obs, path, a_nom, rows):
    from sffaudit.sff import ego_rho_for_rows

    rho = ego_rho_for_rows(
        obs.states, rows, fast._lanes, fast.config, accels_mps2=np.array([max(a_nom, 0.0)]),
        brake_by_kind=fast._brake_by_kind, t0_s=obs.t_s,
        ego_reaction_s=fast.tuning.entry_reaction_s, other_reaction_s=fast.other_reaction_s,
        ego_path=path.lanes,
    )  # fmt: skip
    return bool(rho.max() > 0.0)


def test_near_rows_match_reference(recorded):
    observations, fast, ref = recorded
    rng = np.random.default_rng(2)
    for obs0 in observations:
        obs = _perturbed(obs0, rng)
        st, e = obs.states, obs.ego_index
        for a_max in (float(rng.uniform(-8.0, 3.0)), 0.0, float(st.accel[e])):
            rows, within = ref._near(st, e, a_max)
            got, n_within = fast._near(st, e, a_max)
            assert np.array_equal(got, rows) and n_within == within.shape[0]


# ---------------------------------------------------------------- candidates and selection
def test_candidate_grid_matches_reference():
    rng = np.random.default_rng(3)
    edge = [0.0, -0.0, 1e-9, -1e-9, 4e-7, -4e-7, 0.5, -0.5, 0.2, -8.0, 3.0, 9.0, -9.0]
    fallback = 0
    for k in range(3000):
        nom = rng.choice(edge) if k % 3 == 0 else rng.uniform(-10.0, 5.0)
        prev = rng.choice(edge) if k % 5 == 0 else rng.uniform(-10.0, 5.0)
        brake, acc = rng.choice([8.0, 6.0, rng.uniform(3.0, 9.0)]), rng.uniform(1.0, 4.0)
        jerk, n = rng.choice([0.3, rng.uniform(0.0, 2.0)]), int(rng.integers(2, 12))
        lo_hi = min(max(nom, -brake), acc)
        grid, i_nom, ok = kernels.candidate_grid(nom, prev, brake, acc, jerk, n,
                                                 round(lo_hi, 6))  # fmt: skip
        want, want_i = candidate_grid(nom, prev, brake, acc, jerk, n)
        if not ok:  # +0.0 and -0.0 both in the grid: the policy takes the reference
            fallback += 1
            assert np.any(want == 0.0)
            continue
        assert i_nom == want_i
        assert grid.tobytes() == want.tobytes()
    assert 0 < fallback < 300


@pytest.mark.parametrize("m", [0, 1, 3, 9, 20, 150])
def test_select_step_matches_reference(m):
    """rho_prev lookup, `_escapable` and `select` against random potentials with zeros,
    ties, unavoidable overlaps ahead and behind, and more columns than numpy's pairwise sum
    block of 8 (the rise's summation order)."""
    rng = np.random.default_rng(m)
    n = m + 5
    x, y = rng.uniform(-30, 30, n), rng.uniform(-30, 30, n)
    yaw, speed = rng.uniform(-4, 4, n), rng.uniform(0, 10, n)
    length = rng.uniform(3, 12, n)
    ids = rng.permutation(1000)[:n]
    from sffaudit.log import ActorStates

    st = ActorStates.from_arrays(
        id=ids, kind=np.zeros(n), x=x, y=y, yaw=yaw, speed=speed, accel=np.zeros(n),
        steer=np.zeros(n), length=length, width=rng.uniform(1.5, 2.6, n), lane=np.zeros(n),
        flags=np.zeros(n),
    )  # fmt: skip
    for trial in range(60):
        e = int(rng.integers(0, n))
        rows = np.concatenate([[e], rng.permutation(np.delete(np.arange(n), e))[:m]])
        grid, i_nom = candidate_grid(rng.uniform(-8, 3), rng.uniform(-8, 3), 8.0, 3.0, 0.3)
        c = grid.shape[0]
        rho_all = rng.exponential(0.5, (c + 1, m + 1)) * (rng.random((c + 1, m + 1)) < 0.4)
        rho_all[:, 0] = 0.0
        if trial % 4 == 0:
            rho_all[:, 1:] = np.round(rho_all[:, 1:], 1)  # ties
        if trial % 3 == 0 and m:
            rho_all[:, 1 + int(rng.integers(0, m))] += 0.3  # unavoidable
        prev_ids = np.sort(rng.choice(ids, min(n, 4), replace=False)).astype(np.int64)
        prev_rho = rng.exponential(0.5, prev_ids.shape[0]) * (trial % 2)
        prev, jerk = float(rng.choice([grid[i_nom], rng.uniform(-8, 3)])), 0.3
        side = float(rng.choice([0.0, 20.0]))
        cross = float(rng.choice([0.0, 0.3]))
        got = kernels.select_step(
            grid, i_nom, rho_all, rows, e, st.id, st.x, st.y, st.yaw, st.speed, st.length,
            st.width, prev_ids, prev_rho, prev, jerk, 0.9, 1e-6, side, cross,
        )  # fmt: skip
        ref = SffReferencePolicy()
        ref._prev_ids, ref._prev_rho = prev_ids, prev_rho
        rho, rho_ref = rho_all[:-1, 1:], rho_all[-1, 1:]
        r_ids = st.id[rows[1:]]
        want = select(grid, i_nom, rho, rho_ref, ref._rho_prev(r_ids), prev, jerk, 0.9, 1e-6,
                      behind=_escapable(st, e, rows[1:], side, cross))  # fmt: skip
        index, adm, rise, target, binding, smoothed, hit_ids, hit_rho, rho_nom, n_adm = got
        assert (index, binding, smoothed) == (want.index, want.binding, want.smoothed)
        assert np.array_equal(adm, want.admissible) and n_adm == want.admissible.sum()
        assert rise.tobytes() == want.rise.tobytes()
        assert target.tobytes() == want.target.tobytes()
        hit = rho[index] > 0.0
        order = np.argsort(r_ids[hit])
        assert np.array_equal(hit_ids, r_ids[hit][order])
        assert np.array_equal(hit_rho, rho[index][hit][order])
        assert rho_nom == (float(rho[i_nom].max()) if rho.size else 0.0)


def test_pairwise_sum_is_numpys():
    rng = np.random.default_rng(4)
    for n in (*range(0, 40), 127, 128, 129, 300, 1000, 4097):
        a = rng.exponential(1.0, n) * 10.0 ** rng.integers(-8, 4, n)
        assert kernels._pairwise_sum(a, 0, n) == a.sum()
        assert kernels._pairwise_sum(np.concatenate([[7.0], a]), 1, n) == a.sum()
