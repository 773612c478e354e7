"""Our RSS against the REAL ad-rss-lib 5 (Python binding `ad_rss`): the safe-distance kernels
(`formulas`, through their vectorised face) over broad grids, and verdicts / proper responses
over sequences of time steps through `RssCheck`."""

from __future__ import annotations

import adrss_ref as R  # noqa: N812  (the real ad-rss binding, a dev dependency: no skip)
import numpy as np
import pytest

from sffaudit.rss import constellation as cs
from sffaudit.rss import formulas as fm
from sffaudit.rss.check import RssChecker
from sffaudit.rss.dynamics import RssDynamics, other_vehicle_dynamics
from sffaudit.rss.result import UNBOUNDED_MPS2


def _random_dynamics(rng: np.random.Generator) -> RssDynamics:
    bmax = rng.uniform(6.0, 10.0)
    bmin = rng.uniform(3.0, bmax)
    return RssDynamics(
        alpha_lon_accel_max=rng.choice([0.0, rng.uniform(0.0, 5.0)]),
        alpha_lon_brake_max=bmax,
        alpha_lon_brake_min=bmin,
        alpha_lon_brake_min_correct=rng.uniform(1.0, bmin),
        alpha_lat_accel_max=rng.uniform(0.0, 1.0),
        alpha_lat_brake_min=rng.uniform(0.3, 2.0),
        lateral_fluctuation_margin=rng.uniform(0.0, 0.5),
        response_time_s=rng.uniform(0.1, 3.0),
        max_speed_on_acceleration_mps=rng.uniform(3.0, 40.0),
        min_longitudinal_safety_distance_m=rng.choice([0.0, rng.uniform(0.0, 3.0)]),
    )


N_FORMULA_CASES = 4000


def test_safe_distances_match_adrss_over_random_grid() -> None:
    rng = np.random.default_rng(20240611)
    worst = {"same": 0.0, "opposite": 0.0, "lateral": 0.0}
    for _ in range(N_FORMULA_CASES):
        d1, d2 = _random_dynamics(rng), _random_dynamics(rng)
        v1, v2 = rng.choice([0.0, 0.0005, rng.uniform(0, 40)], 2)
        l1, l2 = rng.uniform(-3, 3, 2)
        ours = fm.safe_longitudinal_distance_same_direction(v1, v2, d1, d2)
        worst["same"] = max(worst["same"], abs(float(ours) - R.ref_same(v1, v2, d1, d2)))
        ours = fm.safe_longitudinal_distance_opposite_direction(v1, v2, d1, d2)
        worst["opposite"] = max(
            worst["opposite"], abs(float(ours) - R.ref_opposite(v1, v2, d1, d2))
        )
        ours = fm.safe_lateral_distance(l1, l2, d1, d2)
        worst["lateral"] = max(worst["lateral"], abs(float(ours) - R.ref_lateral(l1, l2, d1, d2)))
    assert max(worst.values()) < 1e-6, worst


def test_safe_distances_vectorised_equals_scalar_and_regular_grid() -> None:
    """A regular speed grid with CARLA's defaults, computed in one broadcast call."""
    ego, other = RssDynamics(), other_vehicle_dynamics()
    v = np.linspace(0.0, 30.0, 31)
    grid = fm.safe_longitudinal_distance_same_direction(v[:, None], v[None, :], other, ego)
    assert grid.shape == (31, 31)
    for i in range(0, 31, 5):
        for j in range(0, 31, 3):
            assert abs(grid[i, j] - R.ref_same(v[i], v[j], other, ego)) < 1e-6
    lat = np.linspace(-2.0, 2.0, 21)
    g = fm.safe_lateral_distance(lat[:, None], lat[None, :], ego, other)
    for i in range(0, 21, 4):
        for j in range(0, 21, 4):
            assert abs(g[i, j] - R.ref_lateral(lat[i], lat[j], ego, other)) < 1e-6


def test_per_object_dynamics_broadcast_like_scalar_calls() -> None:
    """Dynamics fields given as arrays (one value per object) broadcast against the speeds."""
    rng = np.random.default_rng(5)
    dyns = [_random_dynamics(rng) for _ in range(6)]
    stacked = RssDynamics(
        **{f: np.array([getattr(d, f) for d in dyns]) for f in RssDynamics.__dataclass_fields__}
    )
    ego = RssDynamics()
    v = rng.uniform(0.0, 30.0, 6)
    lat = rng.uniform(-2.0, 2.0, 6)
    same = fm.safe_longitudinal_distance_same_direction(v, 12.0, stacked, ego)
    opp = fm.safe_longitudinal_distance_opposite_direction(12.0, v, ego, stacked)
    side = fm.safe_lateral_distance(lat, 0.3, stacked, ego)
    assert same.shape == opp.shape == side.shape == (6,)
    for i, d in enumerate(dyns):
        assert same[i] == fm.safe_longitudinal_distance_same_direction(v[i], 12.0, d, ego)
        assert abs(same[i] - R.ref_same(v[i], 12.0, d, ego)) < 1e-6
        assert abs(opp[i] - R.ref_opposite(12.0, v[i], ego, d)) < 1e-6
        assert abs(side[i] - R.ref_lateral(lat[i], 0.3, d, ego)) < 1e-6


def test_paper_example_values() -> None:
    """Hand check: rear 20 m/s, 1 s response at 3.5 m/s^2 -> 23.5 m/s, brake 4: 21.75 + 69.03;
    front standing: safe = 90.78 m."""
    d = fm.safe_longitudinal_distance_same_direction(0.0, 20.0, RssDynamics(), RssDynamics())
    assert d == pytest.approx(21.75 + 23.5**2 / 8.0)


# ------------------------------------------------------------------ world-model sequences
LANES_W = [3.5, 3.5, 3.5]
LANES_DIR = [+1, +1, -1]
N_SEQUENCES = 60
N_STEPS = 25


def _new_object(rng: np.random.Generator, obj_id: int) -> dict:
    t = int(
        rng.choice(
            [cs.SAME_DIRECTION] * 4
            + [cs.OPPOSITE_DIRECTION] * 2
            + [cs.NOT_RELEVANT]
            + list(cs.INTERSECTION_TYPES)
        )
    )
    o = {"id": obj_id, "type": t, "len": rng.uniform(3.5, 8.0), "w": rng.uniform(1.6, 2.4)}
    if t in cs.INTERSECTION_TYPES:
        o["entry_o"] = rng.uniform(30.0, 80.0)
        o["leave_o"] = o["entry_o"] + rng.uniform(10.0, 20.0)
        o["s"] = rng.uniform(0.0, o["entry_o"] - o["len"])
        o["lane"], o["lat"] = 0, 1.0
    else:
        o["lane"] = (
            2 if t == cs.OPPOSITE_DIRECTION and rng.random() < 0.8 else int(rng.integers(0, 3))
        )
        o["s"] = 200.0 + rng.uniform(-60.0, 60.0)
        o["lat"] = rng.uniform(0.0, 3.5 - o["w"])
    o["v"] = rng.uniform(0.0, 20.0)
    o["vlat"] = rng.uniform(-1.5, 1.5)
    return o


def _scene(ego: dict, objs: list[dict], rng: np.random.Generator, entry: float, leave: float):
    def spec(o: dict) -> dict:
        spread = rng.choice([0.0, 0.0, rng.uniform(0.0, 1.0)])
        lat_sp = rng.choice([0.0, rng.uniform(0.0, 0.5)])
        return {
            "lane": o["lane"],
            "lon": (o["s"], o["s"] + o["len"]),
            "lat": (o["lat"], o["lat"] + o["w"]),
            "vel": (o["v"], o["v"] + spread, o["vlat"] - lat_sp, o["vlat"] + lat_sp),
        }

    scene = {"lane_w": LANES_W, "lane_dir": LANES_DIR, "ego": spec(ego), "objects": []}
    for o in objs:
        s = spec(o)
        s["id"], s["type"] = o["id"], o["type"]
        if o["type"] in cs.INTERSECTION_TYPES:
            s["entry"], s["leave"] = (entry, o["entry_o"]), (leave, o["leave_o"])
        scene["objects"].append(s)
    return scene


def _step(o: dict, rng: np.random.Generator, dt: float, lane_w: float = 3.5) -> None:
    o["s"] += o["v"] * dt * (1 if o.get("fwd", True) else -1)
    o["v"] = float(np.clip(o["v"] + rng.normal(0, 1.5), 0.0, 25.0))
    o["vlat"] = float(np.clip(o["vlat"] + rng.normal(0, 0.4), -2.0, 2.0))
    if "entry_o" not in o:
        o["lat"] = float(
            np.clip(o["lat"] + o["vlat"] * dt + rng.normal(0, 0.1), 0.0, lane_w - o["w"])
        )
        if rng.random() < 0.05:
            o["lane"] = int(np.clip(o["lane"] + rng.choice([-1, 1]), 0, 2))


def _compare(ours, states, resp, scene, tag: str) -> int:
    import ad_rss as ad

    by_id = {int(s.object_id): s for s in states.individual_responses}
    n = 0
    cst = R.scene_constellations(scene)
    for i in range(ours.n):
        oid = int(ours.object_id[i])
        s = by_id[oid]
        where = (
            f"{tag} object {oid} type {int(ours.type[i])} latpos {int(cst.lat_position[i])}"
            f" latd {cst.lat_distance_m[i]:.3f} ours L {ours.lat_left_safe_m[i]:.3f} "
            f"R {ours.lat_right_safe_m[i]:.3f} ref L "
            f"{s.lateral_state_left.rss_state_information.safe_distance.mDistance:.3f} R "
            f"{s.lateral_state_right.rss_state_information.safe_distance.mDistance:.3f}"
        )
        assert bool(ours.dangerous[i]) == bool(ad.rss.state.isDangerous(s)), where
        lon = s.longitudinal_state
        assert bool(ours.lon_safe[i]) == bool(lon.is_safe), where
        assert int(ours.lon_response[i]) == int(lon.response), where
        info = lon.rss_state_information
        if ours.type[i] != cs.NOT_RELEVANT:
            assert int(ours.lon_evaluator[i]) == int(info.evaluator), where
            assert abs(ours.lon_safe_m[i] - info.safe_distance.mDistance) < 1e-6, where
            assert abs(ours.lon_current_m[i] - info.current_distance.mDistance) < 1e-6, where
        for side, st in (("left", s.lateral_state_left), ("right", s.lateral_state_right)):
            assert bool(getattr(ours, f"lat_{side}_safe")[i]) == bool(st.is_safe), where + side
            assert int(getattr(ours, f"lat_{side}_response")[i]) == int(st.response), where
            sm = getattr(ours, f"lat_{side}_safe_m")[i]
            if np.isfinite(sm):
                assert abs(sm - st.rss_state_information.safe_distance.mDistance) < 1e-6, where
        n += 1
    r = ours.response
    ar = resp.acceleration_restrictions
    assert r.is_safe == bool(resp.is_safe), tag
    assert set(r.dangerous_ids) == {int(x) for x in resp.dangerous_objects}, tag
    assert r.lon_response == int(resp.longitudinal_response), tag
    assert r.lat_left_response == int(resp.lateral_response_left), tag
    assert r.lat_right_response == int(resp.lateral_response_right), tag
    assert r.lon_min_mps2 == pytest.approx(ar.longitudinal_range.minimum.mAcceleration), tag
    assert r.lon_max_mps2 == pytest.approx(ar.longitudinal_range.maximum.mAcceleration), tag
    assert r.lat_left_max_mps2 == pytest.approx(ar.lateral_left_range.maximum.mAcceleration), tag
    assert r.lat_right_max_mps2 == pytest.approx(ar.lateral_right_range.maximum.mAcceleration)
    assert r.lat_left_min_mps2 == UNBOUNDED_MPS2
    assert ar.lateral_left_range.minimum.mAcceleration <= -1000.0
    return n


def test_verdicts_and_responses_match_adrss_over_sequences() -> None:
    import ad_rss as ad

    rng = np.random.default_rng(7)
    compared = dangerous = inter = hist = 0
    dt = 0.2
    for seq in range(N_SEQUENCES):
        ego_dyn = RssDynamics(response_time_s=rng.uniform(0.5, 1.5))
        other_dyn = other_vehicle_dynamics().replace(response_time_s=rng.uniform(1.0, 2.5))
        ego = {
            "lane": int(rng.choice([0, 1, 1, 2])),
            "s": 200.0,
            "len": 4.6,
            "w": 1.9,
            "lat": 0.8,
            "v": rng.uniform(0.0, 18.0),
            "vlat": rng.uniform(-0.5, 0.5),
        }
        entry = rng.uniform(30.0, 80.0)
        leave = entry + rng.uniform(10.0, 20.0)
        ego_int = {"s": rng.uniform(0.0, entry - 4.6)}
        objs = [_new_object(rng, 10 + k) for k in range(int(rng.integers(1, 5)))]
        ref = ad.rss.core.RssCheck()
        mine = RssChecker(ego_dyn, other_dyn)
        for k in range(N_STEPS):
            visible = [o for o in objs if rng.random() > 0.05]
            if not visible:
                continue
            scene = _scene(ego, visible, rng, entry, leave)
            # the ego as seen along its own intersection road (intersection constellations)
            e_int = scene["ego"].copy()
            e_int["lon"] = (ego_int["s"], ego_int["s"] + ego["len"])
            scene["ego_int"] = e_int
            wm = R.world_model(k + 1, scene, ego_dyn, [other_dyn] * len(visible))
            _, states, resp = R.run_check(ref, wm)
            ours = mine.check(R.scene_constellations(scene), k + 1)
            compared += _compare(ours, states, resp, scene, f"seq {seq} step {k}")
            dangerous += int(ours.dangerous.sum())
            inter += int(np.isin(ours.type, cs.INTERSECTION_TYPES).sum())
            # dangerous but no longitudinal braking although behind: decided by history
            hist += int(
                (
                    ours.dangerous & (ours.lon_response == 0) & ~np.isin(ours.lon_evaluator, (3,))
                ).sum()
            )
            _step(ego, rng, dt)
            ego_int["s"] = min(ego_int["s"] + ego["v"] * dt, leave - 4.7)
            if ego_int["s"] < entry <= ego_int["s"] + 4.6:
                ego_int["s"] = entry
            for o in objs:
                _step(o, rng, dt)
                if "entry_o" in o:
                    o["s"] = min(o["s"], o["leave_o"] - o["len"] - 0.1)
                    if o["s"] < o["entry_o"] <= o["s"] + o["len"]:  # keep in one segment
                        o["s"] = o["entry_o"]
    print(
        f"ad-rss sequence agreement: {compared} object-steps, {dangerous} dangerous, "
        f"{inter} intersection, {hist} history-decided no-brake"
    )
    assert compared > 1000
    assert dangerous > 50 and inter > 100 and hist > 10
