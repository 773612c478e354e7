"""RSS at the town's junctions against the REAL ad-rss-lib 5 (`RssCheck` on intersection
world models: `intersecting_road`, constellation type intersection).

Random but seeded sequences: an ego and one or two other vehicles approaching or inside one
junction on conflicting connectors, with random lights, speeds, lengths and dynamics
(accelerations, brakes, response times), moving along their lanes for a few steps so that the
history-dependent responses are exercised. Our side: `build_constellations` on ActorStates +
the town's RoadMap, then `RssChecker`. The reference side is built from the geometry here, not
from our constellations: each conflict area is the overlap of the two lane polygons (shapely),
each vehicle's extent is its centre's arc length +- L/2 along its own lanes, priority follows
the documented rule (who may go by the signal, then straight > right > left), and ad-rss gets
one road of three segments per vehicle (before / the conflict area as the intersection segment
/ after) and derives positions, distances and verdicts itself.
"""

from __future__ import annotations

import adrss_ref as R  # noqa: N812
import numpy as np
import shapely
from roads import states

from sffaudit.log import LightState, TrafficLights
from sffaudit.log.roadmap import TURN_LEFT, TURN_RIGHT, TURN_STRAIGHT
from sffaudit.rss import constellation as cs
from sffaudit.rss.check import RssChecker
from sffaudit.rss.dynamics import RssDynamics, dynamics_vector
from sffaudit.rss.frames import WorldCache
from sffaudit.rss.world import build_constellations
from simulator.town import build_town

N_SEQUENCES = 160
N_STEPS = 6
DT_S = 0.25
RANK = {TURN_STRAIGHT: 2, TURN_RIGHT: 1, TURN_LEFT: 0}


class Oracle:
    """Lane polygons, conflict areas and signals of the town, computed here with shapely."""

    def __init__(self, rm) -> None:
        self.rm = rm
        self.lines = [shapely.LineString(rm.lane_points(a)) for a in range(rm.n_lanes)]
        self.polys = [
            ln.buffer(0.5 * float(rm.width_m[a]), cap_style="flat")
            for a, ln in enumerate(self.lines)
        ]
        self.pred = {int(b): a for a in range(rm.n_lanes) for b in rm.successors(a).tolist()}

    def zone(self, a: int, b: int) -> tuple[float, float] | None:
        """(start, end) [m] of the conflict area on lane a with lane b, None if none."""
        overlap = self.polys[a].intersection(self.polys[b])
        if overlap.area < 0.01:
            return None
        s = shapely.line_locate_point(
            self.lines[a], shapely.points(shapely.get_coordinates(overlap))
        )
        length = float(self.rm.lane_length_m[a])
        return float(np.clip(s.min(), 0, length)), float(np.clip(s.max(), 0, length))

    def may_go(self, lane: int, lights: np.ndarray) -> bool:
        rm = self.rm
        sig = [
            int(g)
            for q, g in zip(rm.stop_lane, rm.stop_signal, strict=True)
            if q == lane and g >= 0
        ]
        return not sig or any(lights[g] == LightState.GREEN for g in sig)


def _vehicle(rng, rm, approach: int, conn: int, inside: bool) -> dict:
    """A vehicle on its lane chain approach -> conn -> exit, at a random place before or in
    the connector. `pos` [m] is its centre's arc length along the chain (0 = approach start)."""
    length = float(rng.choice([4.7, 4.9, 5.4, rng.uniform(3.5, 8.0)]))
    a_len, c_len = float(rm.lane_length_m[approach]), float(rm.lane_length_m[conn])
    if inside:
        pos = a_len + rng.uniform(-0.5 * length, c_len)
    else:
        pos = a_len - rng.uniform(0.5 * length, 45.0)
    chain = [approach, conn, int(rm.successors(conn)[0])]
    return {"chain": chain, "pos": pos, "len": length, "v": float(rng.uniform(0.0, 16.0))}


def _where(rm, veh: dict) -> tuple[int, float, int]:
    """(lane, s on it, previous lane) of a vehicle's centre along its chain."""
    s, prev = veh["pos"], -1
    for k, lane in enumerate(veh["chain"]):
        ln = float(rm.lane_length_m[lane])
        if s < ln or k == len(veh["chain"]) - 1:
            return lane, s, prev
        s -= ln
        prev = lane
    raise AssertionError


def _frame_lanes(rm, ego: dict, lane: int) -> list[int]:
    """The ego's lanes ahead: its chain from `lane` on, then straight successors, until 200 m
    from the start of `lane`, but at least one lane more and never ending on a connector."""
    chain = ego["chain"][ego["chain"].index(lane) :]
    out, reach = [chain[0]], float(rm.lane_length_m[lane])
    while (reach < 200.0 or len(out) == 1 or rm.junction[out[-1]] >= 0) and len(out) < 12:
        succ = rm.successors(out[-1])
        if succ.size == 0:
            break
        nxt = (
            chain[len(out)]
            if len(out) < len(chain)
            else int(next((x for x in succ if rm.turn[x] == TURN_STRAIGHT), succ[0]))
        )
        out.append(int(nxt))
        reach += float(rm.lane_length_m[nxt])
    return out


def _lanes_with_offsets(rm, lane: int, prev: int, ahead: list[int]) -> list[tuple[int, float]]:
    """(lane, where it starts [m] relative to the start of `lane`): the previous lane, `lane`
    and the lanes `ahead` of it."""
    out = [(prev, -float(rm.lane_length_m[prev]))] if prev >= 0 else []
    start = 0.0
    for ln in [lane, *ahead]:
        out.append((ln, start))
        start += float(rm.lane_length_m[ln])
    return out


def _reference(oracle: Oracle, rm, ego: dict, obj: dict, lights: np.ndarray) -> dict | None:
    """The conflict the documented rule picks (or None), in each vehicle's coordinate along
    its own lanes (0 = the start of its current lane)."""
    lane_e, s_e, prev_e = _where(rm, ego)
    lane_o, s_o, prev_o = _where(rm, obj)
    ego_lanes = _lanes_with_offsets(rm, lane_e, prev_e, _frame_lanes(rm, ego, lane_e)[1:])
    obj_lanes = _lanes_with_offsets(rm, lane_o, prev_o, [])
    obj_lanes += [(int(x), float(rm.lane_length_m[lane_o])) for x in rm.successors(lane_o)]
    best = None
    for qe, (y, y0) in enumerate(ego_lanes):
        for x, x0 in obj_lanes:
            if y == x or rm.junction[y] < 0 or rm.junction[y] != rm.junction[x]:
                continue
            road_y = {oracle.pred[y], int(rm.left[oracle.pred[y]]), int(rm.right[oracle.pred[y]])}
            ze, zo = oracle.zone(y, x), oracle.zone(x, y)
            if ze is None or oracle.pred[x] in road_y:
                continue
            g = {
                "ego": {
                    "rear": s_e - 0.5 * ego["len"],
                    "front": s_e + 0.5 * ego["len"],
                    "zone_in": y0 + ze[0],
                    "zone_out": y0 + ze[1],
                    "v": ego["v"],
                },
                "obj": {
                    "rear": s_o - 0.5 * obj["len"],
                    "front": s_o + 0.5 * obj["len"],
                    "zone_in": x0 + zo[0],
                    "zone_out": x0 + zo[1],
                    "v": obj["v"],
                },
            }
            if not (
                g["ego"]["zone_out"] > g["ego"]["rear"] and g["obj"]["zone_out"] > g["obj"]["rear"]
            ):
                continue  # one of them has left this conflict area
            key = (g["ego"]["zone_in"] - g["ego"]["front"], g["obj"]["zone_in"] - g["obj"]["front"])
            if best is not None and not key < best[0]:
                continue
            # on the conflict lane or just past it: it may go; before it: its signal decides
            e_on = y in (prev_e, lane_e)
            go_e = e_on or oracle.may_go(ego_lanes[qe - 1][0], lights)
            go_o = x in (prev_o, lane_o) or oracle.may_go(lane_o, lights)
            r_e, r_o = RANK[int(rm.turn[y])], RANK[int(rm.turn[x])]
            if go_e != go_o:
                typ = cs.INTERSECTION_EGO_PRIORITY if go_e else cs.INTERSECTION_OBJECT_PRIORITY
            elif r_e != r_o:
                typ = cs.INTERSECTION_EGO_PRIORITY if r_e > r_o else cs.INTERSECTION_OBJECT_PRIORITY
            else:
                typ = cs.INTERSECTION_SAME_PRIORITY
            best = (key, dict(g, type=typ))
    return None if best is None else best[1]


def _random_dynamics(rng, response_s: tuple[float, float]) -> RssDynamics:
    bmax = rng.uniform(6.0, 10.0)
    bmin = rng.uniform(3.0, bmax)
    return RssDynamics(
        alpha_lon_accel_max=float(rng.choice([0.0, rng.uniform(0.5, 4.0)])),
        alpha_lon_brake_max=bmax,
        alpha_lon_brake_min=bmin,
        alpha_lon_brake_min_correct=rng.uniform(1.0, bmin),
        response_time_s=rng.uniform(*response_s),
        max_speed_on_acceleration_mps=rng.uniform(10.0, 30.0),
        min_longitudinal_safety_distance_m=float(rng.choice([0.0, rng.uniform(0.0, 2.0)])),
    )


def _scene(rng, rm, oracle: Oracle):
    """An ego and 1-2 objects on connectors of one junction that conflict with the ego's."""
    j = int(rng.integers(0, rm.junction_center.shape[0]))
    conns = np.flatnonzero(rm.junction == j)
    conn_e = int(rng.choice(conns))
    appr_e = oracle.pred[conn_e]
    road_e = {appr_e, int(rm.left[appr_e]), int(rm.right[appr_e])}
    others = [
        int(c)
        for c in conns
        if oracle.pred[int(c)] not in road_e and oracle.zone(conn_e, int(c)) is not None
    ]
    if not others:
        return None
    ego = _vehicle(rng, rm, appr_e, conn_e, bool(rng.random() < 0.4))
    objs = []
    for k in range(int(rng.integers(1, 3))):
        c = int(rng.choice(others))
        o = _vehicle(rng, rm, oracle.pred[c], c, bool(rng.random() < 0.4))
        o["id"] = 10 + k
        objs.append(o)
    return ego, objs


def _states(rm, vehicles: list[dict]):
    rows, prev = [], []
    for i, v in enumerate(vehicles):
        lane, s, p = _where(rm, v)
        x, y, h = rm.pose_at(np.array([lane]), np.array([s]))
        rows.append(
            {
                "id": v.get("id", 0),
                "x": float(x[0]),
                "y": float(y[0]),
                "yaw": float(h[0]),
                "speed": v["v"],
                "lane": lane,
                "length": v["len"],
                "flags": 1 if i == 0 else 0,
            }
        )
        prev.append(p)
    return states(rows), np.array(prev)


def _compare(ours, states_ref, resp, tag: str) -> None:
    import ad_rss as ad

    by_id = {int(s.object_id): s for s in states_ref.individual_responses}
    for i in range(ours.n):
        s = by_id[int(ours.object_id[i])]
        lon = s.longitudinal_state
        info = lon.rss_state_information
        where = f"{tag} object {int(ours.object_id[i])} type {int(ours.type[i])}"
        assert bool(ours.dangerous[i]) == bool(ad.rss.state.isDangerous(s)), where
        assert bool(ours.lon_safe[i]) == bool(lon.is_safe), where
        assert int(ours.lon_response[i]) == int(lon.response), where
        assert int(ours.lon_evaluator[i]) == int(info.evaluator), where
        assert abs(ours.lon_safe_m[i] - info.safe_distance.mDistance) < 1e-6, where
        assert abs(ours.lon_current_m[i] - info.current_distance.mDistance) < 1e-6, where
        for side, st in (("left", s.lateral_state_left), ("right", s.lateral_state_right)):
            assert bool(getattr(ours, f"lat_{side}_safe")[i]) == bool(st.is_safe), where + side
            assert int(getattr(ours, f"lat_{side}_response")[i]) == int(st.response), where
    r, ar = ours.response, resp.acceleration_restrictions
    assert r.is_safe == bool(resp.is_safe), tag
    assert set(r.dangerous_ids) == {int(x) for x in resp.dangerous_objects}, tag
    assert r.lon_response == int(resp.longitudinal_response), tag
    assert r.lat_left_response == int(resp.lateral_response_left), tag
    assert r.lat_right_response == int(resp.lateral_response_right), tag
    assert abs(r.lon_min_mps2 - ar.longitudinal_range.minimum.mAcceleration) < 1e-9, tag
    assert abs(r.lon_max_mps2 - ar.longitudinal_range.maximum.mAcceleration) < 1e-9, tag
    assert abs(r.lat_left_max_mps2 - ar.lateral_left_range.maximum.mAcceleration) < 1e-9, tag
    assert abs(r.lat_right_max_mps2 - ar.lateral_right_range.maximum.mAcceleration) < 1e-9, tag


def test_intersections_match_adrss_on_town_junctions() -> None:
    import ad_rss as ad

    rm = build_town()
    oracle = Oracle(rm)
    cache = WorldCache(rm)
    rng = np.random.default_rng(15)
    n_signals = int(rm.signal_junction.shape[0])
    seen = {"cases": 0, "dangerous": 0, "safe": 0, "inside": 0, "before": 0, "cleared": 0}
    types: dict[int, int] = {}
    evaluators: set[int] = set()
    responses: set[int] = set()
    done = 0
    while done < N_SEQUENCES:
        scene = _scene(rng, rm, oracle)
        if scene is None:
            continue
        done += 1
        ego, objs = scene
        ego_dyn = _random_dynamics(rng, (0.3, 1.5))
        obj_dyn = {o["id"]: _random_dynamics(rng, (0.5, 2.5)) for o in objs}
        ref, mine = ad.rss.core.RssCheck(), RssChecker(ego_dyn, obj_dyn[objs[0]["id"]])
        lights = rng.choice([LightState.RED, LightState.YELLOW, LightState.GREEN], n_signals)
        for k in range(N_STEPS):
            if rng.random() < 0.2:
                lights = rng.choice(
                    [LightState.RED, LightState.YELLOW, LightState.GREEN], n_signals
                )
            st, prev = _states(rm, [ego, *objs])
            lane_e = int(st.lane[0])
            route = np.array(ego["chain"][ego["chain"].index(lane_e) :], np.int64)
            tl = TrafficLights(ids=np.arange(n_signals), state=lights.astype(np.int8))
            cons = build_constellations(
                st, 0, rm, route, tl, cache=cache, previous_lanes=prev, range_m=200.0
            )
            items = []
            for i, o in enumerate(objs):
                want = _reference(oracle, rm, ego, o, lights)
                got = int(cons.type[i])
                tag = f"seq {done} step {k} object {o['id']}"
                if want is None:
                    assert got not in cs.INTERSECTION_TYPES, tag
                    seen["cleared"] += 1
                    continue
                assert got == want["type"], tag
                items.append(dict(want, id=o["id"], dyn=obj_dyn[o["id"]]))
                inside = want["ego"]["front"] > want["ego"]["zone_in"]
                seen["inside" if inside else "before"] += 1
            keep = np.isin(cons.object_id, [it["id"] for it in items])
            if items:
                wm = R.intersection_world_model(k + 1, ego_dyn, items)
                _, states_ref, resp = R.run_check(ref, wm)
                sub = cons.take(keep)
                other = np.stack([dynamics_vector(obj_dyn[int(i)]) for i in sub.object_id])
                ours = mine.check(sub, k + 1, other)
                _compare(ours, states_ref, resp, f"seq {done} step {k}")
                seen["cases"] += ours.n
                seen["dangerous"] += int(ours.dangerous.sum())
                seen["safe"] += int((~ours.dangerous).sum())
                for t in ours.type.tolist():
                    types[t] = types.get(t, 0) + 1
                evaluators.update(ours.lon_evaluator.tolist())
                responses.update(ours.lon_response.tolist())
            for v in (ego, *objs):
                v["pos"] += v["v"] * DT_S
                v["v"] = float(np.clip(v["v"] + rng.normal(0.0, 1.5), 0.0, 18.0))
    print(f"ad-rss intersection agreement: {seen}, types {types}, evaluators {evaluators}")
    assert seen["cases"] >= 500
    assert all(types.get(t, 0) >= 50 for t in cs.INTERSECTION_TYPES), types
    assert seen["dangerous"] >= 50 and seen["safe"] >= 50, seen
    assert seen["inside"] >= 50 and seen["before"] >= 50 and seen["cleared"] > 0, seen
    assert evaluators >= {6, 7, 8, 9, 10}, evaluators
    assert responses >= {0, 2}, responses
