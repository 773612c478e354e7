"""Test helpers that drive the REAL ad-rss binding (Intel ad-rss-lib 5) as a reference.

Converts our positive-deceleration `RssDynamics` to ad-rss's negative convention, builds
RelativeObjectStates for the direct formulas and a lane-based WorldModel (one road segment with
lane segments ordered left to right) for `RssCheck.calculateProperResponse`.
"""

from __future__ import annotations

import warnings

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import ad_rss as ad

from sffaudit.rss import constellation as cs
from sffaudit.rss.dynamics import RssDynamics

ad.rss.core.setLogLevel("off")  # its info log prints every dangerous state
phys = ad.physics
W = ad.rss.world


def to_ad_dynamics(d: RssDynamics) -> object:
    """Our RssDynamics (scalars) -> ad.rss.world.RssDynamics (decelerations negative)."""
    r = W.RssDynamics()
    r.alpha_lon.accel_max = phys.Acceleration(float(d.alpha_lon_accel_max))
    r.alpha_lon.brake_max = phys.Acceleration(-float(d.alpha_lon_brake_max))
    r.alpha_lon.brake_min = phys.Acceleration(-float(d.alpha_lon_brake_min))
    r.alpha_lon.brake_min_correct = phys.Acceleration(-float(d.alpha_lon_brake_min_correct))
    r.alpha_lat.accel_max = phys.Acceleration(float(d.alpha_lat_accel_max))
    r.alpha_lat.brake_min = phys.Acceleration(-float(d.alpha_lat_brake_min))
    r.lateral_fluctuation_margin = phys.Distance(float(d.lateral_fluctuation_margin))
    r.response_time = phys.Duration(float(d.response_time_s))
    r.max_speed_on_acceleration = phys.Speed(float(d.max_speed_on_acceleration_mps))
    r.min_longitudinal_safety_distance = phys.Distance(float(d.min_longitudinal_safety_distance_m))
    u = r.unstructured_settings  # must be finite although unused in lane-based checks
    u.pedestrian_turning_radius = phys.Distance(2.0)
    u.drive_away_max_angle = phys.Angle(2.4)
    u.vehicle_yaw_rate_change = phys.AngularAcceleration(0.3)
    u.vehicle_min_radius = phys.Distance(3.5)
    u.vehicle_trajectory_calculation_step = phys.Duration(0.2)
    return r


def rel_state(
    d: RssDynamics, lon_min: float, lon_max: float, lat_min: float = 0.0, lat_max: float = 0.0
) -> object:
    s = ad.rss.core.RelativeObjectState()
    s.dynamics = to_ad_dynamics(d)
    v = s.structured_object_state.velocity
    v.speed_lon_min = phys.Speed(lon_min)
    v.speed_lon_max = phys.Speed(lon_max)
    v.speed_lat_min = phys.Speed(lat_min)
    v.speed_lat_max = phys.Speed(lat_max)
    s.object_type = W.ObjectType.OtherVehicle
    _fill_object_state(s.unstructured_object_state, lon_min, lon_max, 0.0, 4.0, 2.0)
    s.structured_object_state.distance_to_enter_intersection = phys.Distance(0.0)
    s.structured_object_state.distance_to_leave_intersection = phys.Distance(1000.0)
    return s


def _fill_object_state(
    st, v_min: float, v_max: float, x_m: float, length_m: float, width_m: float
) -> None:
    """The unstructured ObjectState must be finite even for lane-based checks."""
    st.yaw = phys.Angle(0.0)
    st.dimension.length = phys.Distance(length_m)
    st.dimension.width = phys.Distance(width_m)
    st.yaw_rate = phys.AngularVelocity(0.0)
    st.center_point.x = phys.Distance(x_m)
    st.center_point.y = phys.Distance(0.0)
    st.speed_range.minimum = phys.Speed(v_min)
    st.speed_range.maximum = phys.Speed(v_max)
    st.steering_angle = phys.Angle(0.0)


def ref_same(v_front: float, v_rear: float, d_front: RssDynamics, d_rear: RssDynamics) -> float:
    out = phys.Distance(0.0)
    ok = ad.rss.structured.calculateSafeLongitudinalDistanceSameDirection(
        rel_state(d_front, v_front, v_front), rel_state(d_rear, v_rear, v_rear), out
    )
    assert ok
    return out.mDistance


def ref_opposite(v_c: float, v_o: float, d_c: RssDynamics, d_o: RssDynamics) -> float:
    out = phys.Distance(0.0)
    ok = ad.rss.structured.calculateSafeLongitudinalDistanceOppositeDirection(
        rel_state(d_c, v_c, v_c), rel_state(d_o, v_o, v_o), out
    )
    assert ok
    return out.mDistance


def ref_lateral(v_l: float, v_r: float, d_l: RssDynamics, d_r: RssDynamics) -> float:
    out = phys.Distance(0.0)
    ok = ad.rss.structured.calculateSafeLateralDistance(
        rel_state(d_l, 0.0, 0.0, v_l, v_l), rel_state(d_r, 0.0, 0.0, v_r, v_r), out
    )
    assert ok
    return out.mDistance


# ------------------------------------------------------------------ world model
LANE_LENGTH_M = 500.0


def _road(lane_widths_m: list[float], directions: list[object], seg_type: object, first_id: int):
    rs = W.RoadSegment()
    rs.type = seg_type
    rs.minimum_length_before_intersecting_area = phys.Distance(0.0)
    rs.minimum_length_after_intersecting_area = phys.Distance(0.0)
    for i, (w, dd) in enumerate(zip(lane_widths_m, directions, strict=True)):
        ls = W.LaneSegment()
        ls.id = first_id + i
        ls.driving_direction = dd
        ls.length.minimum = phys.Distance(LANE_LENGTH_M)
        ls.length.maximum = phys.Distance(LANE_LENGTH_M)
        ls.width.minimum = phys.Distance(w)
        ls.width.maximum = phys.Distance(w)
        rs.lane_segments.append(ls)
    return rs


def _road_object(
    obj_id: int, kind: object, first_lane: int, spec: dict, entry_m: float, leave_m: float
):
    """A vehicle on an intersection road: in the approach segment or inside the junction."""
    lo, hi = spec["lon"]
    if hi <= entry_m:
        return _object(obj_id, kind, first_lane, (lo, hi), (1.0, 2.0), 4.0, spec["vel"], entry_m)
    if lo < entry_m:
        raise ValueError("test scenes keep intersection vehicles in one segment")
    return _object(
        obj_id,
        kind,
        first_lane + 1,
        (lo - entry_m, hi - entry_m),
        (1.0, 2.0),
        4.0,
        spec["vel"],
        leave_m - entry_m,
    )


def _object(
    obj_id: int,
    kind: object,
    lane_id: int,
    lon: tuple[float, float],
    lat: tuple[float, float],
    lane_w: float,
    vel: tuple[float, float, float, float],
    lane_len: float = LANE_LENGTH_M,
):
    o = W.Object()
    o.object_id = obj_id
    o.object_type = kind
    reg = W.OccupiedRegion()
    reg.segment_id = lane_id
    reg.lon_range.minimum = phys.ParametricValue(lon[0] / lane_len)
    reg.lon_range.maximum = phys.ParametricValue(lon[1] / lane_len)
    reg.lat_range.minimum = phys.ParametricValue(lat[0] / lane_w)
    reg.lat_range.maximum = phys.ParametricValue(lat[1] / lane_w)
    o.occupied_regions.append(reg)
    o.velocity.speed_lon_min = phys.Speed(vel[0])
    o.velocity.speed_lon_max = phys.Speed(vel[1])
    o.velocity.speed_lat_min = phys.Speed(vel[2])
    o.velocity.speed_lat_max = phys.Speed(vel[3])
    _fill_object_state(
        o.state,
        vel[0],
        vel[1],
        0.5 * (lon[0] + lon[1]),
        max(lon[1] - lon[0], 0.1),
        max(lat[1] - lat[0], 0.1),
    )
    return o


def world_model(time_index: int, scene: dict, ego_dyn: RssDynamics, other_dyn: list[RssDynamics]):
    """An ad-rss WorldModel from a scene dict describing one ego and M objects on one road
    segment of `len(lane_w)` lanes ordered left to right (all lanes 500 m long).

    scene: lane_w (list[float]); lane_dir (list[+1/-1] per lane, +1 = ego's driving direction);
    ego: dict(lane, lon=(min,max), lat=(min,max) within its lane, vel=(lon_min, lon_max,
    lat_min, lat_max)); objects: list of dicts as ego plus id and type (cs.SAME_DIRECTION /
    cs.OPPOSITE_DIRECTION / cs.NOT_RELEVANT, or cs.INTERSECTION_* with `entry` = (ego road entry
    lon [m], object road entry lon [m]) and `leave` = (ego exit, object exit)).
    """
    wm = W.WorldModel()
    wm.time_index = time_index
    wm.default_ego_vehicle_rss_dynamics = to_ad_dynamics(ego_dyn)
    dirs = [
        W.LaneDrivingDirection.Positive if d > 0 else W.LaneDrivingDirection.Negative
        for d in scene["lane_dir"]
    ]
    ego = scene["ego"]
    for obj, odyn in zip(scene["objects"], other_dyn, strict=True):
        wc = W.Constellation()
        wc.constellation_type = W.ConstellationType(int(obj["type"]))
        wc.ego_vehicle_rss_dynamics = to_ad_dynamics(ego_dyn)
        wc.object_rss_dynamics = to_ad_dynamics(odyn)
        if obj["type"] in cs.INTERSECTION_TYPES:
            e_entry, o_entry = obj["entry"]
            e_leave, o_leave = obj["leave"]
            wc.ego_vehicle_road = _intersection_road(e_entry, e_leave, 100)
            wc.intersecting_road = _intersection_road(o_entry, o_leave, 200)
            ego_i = scene.get("ego_int", ego)
            wc.ego_vehicle = _road_object(1, W.ObjectType.EgoVehicle, 100, ego_i, e_entry, e_leave)
            wc.object = _road_object(
                obj["id"], W.ObjectType.OtherVehicle, 200, obj, o_entry, o_leave
            )
        else:
            road = _road(scene["lane_w"], dirs, W.RoadSegmentType.Normal, 10)
            wc.ego_vehicle_road.append(road)
            w_e = scene["lane_w"][ego["lane"]]
            wc.ego_vehicle = _object(
                1,
                W.ObjectType.EgoVehicle,
                10 + ego["lane"],
                ego["lon"],
                ego["lat"],
                w_e,
                ego["vel"],
            )
            w_o = scene["lane_w"][obj["lane"]]
            wc.object = _object(
                obj["id"],
                W.ObjectType.OtherVehicle,
                10 + obj["lane"],
                obj["lon"],
                obj["lat"],
                w_o,
                obj["vel"],
            )
        wm.constellations.append(wc)
    return wm


def _intersection_road(entry_m: float, leave_m: float, lane_id: int):
    """A road of three segments: normal [0, entry), intersection [entry, leave), normal after.
    The vehicle occupies lane_id (the first normal segment's lane)."""
    area = W.RoadArea()
    lengths = [
        (entry_m, W.RoadSegmentType.Normal),
        (leave_m - entry_m, W.RoadSegmentType.Intersection),
        (100.0, W.RoadSegmentType.Normal),
    ]
    for k, (length, typ) in enumerate(lengths):
        rs = W.RoadSegment()
        rs.type = typ
        rs.minimum_length_before_intersecting_area = phys.Distance(0.0)
        rs.minimum_length_after_intersecting_area = phys.Distance(0.0)
        ls = W.LaneSegment()
        ls.id = lane_id + k
        ls.driving_direction = W.LaneDrivingDirection.Positive
        ls.length.minimum = phys.Distance(length)
        ls.length.maximum = phys.Distance(length)
        ls.width.minimum = phys.Distance(4.0)
        ls.width.maximum = phys.Distance(4.0)
        rs.lane_segments.append(ls)
        area.append(rs)
    return area


def run_check(checker, wm) -> tuple[object, object, object]:
    """One RssCheck step: (situation snapshot, rss state snapshot, proper response)."""
    sit = ad.rss.core.RssSituationSnapshot()
    states = ad.rss.state.RssStateSnapshot()
    resp = ad.rss.state.ProperResponse()
    ok = checker.calculateProperResponse(wm, sit, states, resp)
    assert ok, "ad-rss rejected the world model"
    return sit, states, resp


def scene_constellations(scene: dict) -> cs.Constellations:
    """Our Constellations for the same scene dict, with ad-rss's lane-frame conventions
    (lateral coordinate from the left road edge growing to the right)."""
    lane_w = np.asarray(scene["lane_w"], dtype=float)
    lane_left = np.concatenate([[0.0], np.cumsum(lane_w)])[:-1]
    ego = scene["ego"]
    rows: dict[str, list] = {
        k: []
        for k in (
            "object_id",
            "type",
            "lon_position",
            "lon_distance_m",
            "lat_position",
            "lat_distance_m",
            "ego_in_correct_lane",
            "other_in_correct_lane",
            "ego_enter_m",
            "ego_leave_m",
            "other_enter_m",
            "other_leave_m",
        )
    }
    speeds: dict[str, list] = {
        k: []
        for k in (
            "ego_lon_speed_min_mps",
            "ego_lon_speed_max_mps",
            "ego_lat_speed_min_mps",
            "ego_lat_speed_max_mps",
            "other_lon_speed_min_mps",
            "other_lon_speed_max_mps",
            "other_lat_speed_min_mps",
            "other_lat_speed_max_mps",
        )
    }
    for obj in scene["objects"]:
        t = int(obj["type"])
        rows["object_id"].append(obj["id"])
        rows["type"].append(t)
        if t in cs.INTERSECTION_TYPES:
            (e_entry, o_entry), (e_leave, o_leave) = obj["entry"], obj["leave"]
            ego = scene.get("ego_int", scene["ego"])
            e_raw = e_entry - ego["lon"][1]
            o_raw = o_entry - obj["lon"][1]
            o_len, e_len = obj["lon"][1] - obj["lon"][0], ego["lon"][1] - ego["lon"][0]
            c, gap = cs.relative_position(o_raw, o_raw + o_len, e_raw, e_raw + e_len)
            rows["lon_position"].append(int(cs.LON_CODE[c]))
            rows["lon_distance_m"].append(float(gap))
            rows["lat_position"].append(cs.LAT_OVERLAP)
            rows["lat_distance_m"].append(0.0)
            rows["ego_in_correct_lane"].append(True)
            rows["other_in_correct_lane"].append(True)
            rows["ego_enter_m"].append(max(0.0, e_raw))
            rows["ego_leave_m"].append(max(0.0, e_leave - ego["lon"][0]))
            rows["other_enter_m"].append(max(0.0, o_raw))
            rows["other_leave_m"].append(max(0.0, o_leave - obj["lon"][0]))
        else:
            ego = scene["ego"]
            c, gap = cs.relative_position(
                ego["lon"][0], ego["lon"][1], obj["lon"][0], obj["lon"][1]
            )
            rows["lon_position"].append(int(cs.LON_CODE[c]))
            rows["lon_distance_m"].append(float(gap))
            el = lane_left[ego["lane"]]
            ol = lane_left[obj["lane"]]
            c, lgap = cs.relative_position(
                el + ego["lat"][0], el + ego["lat"][1], ol + obj["lat"][0], ol + obj["lat"][1]
            )
            rows["lat_position"].append(int(cs.LAT_CODE[c]))
            rows["lat_distance_m"].append(float(lgap))
            ego_pos_lane = scene["lane_dir"][ego["lane"]] > 0
            obj_pos_lane = scene["lane_dir"][obj["lane"]] > 0
            rows["ego_in_correct_lane"].append(ego_pos_lane)
            rows["other_in_correct_lane"].append(
                not obj_pos_lane if t == cs.OPPOSITE_DIRECTION else obj_pos_lane
            )
            rows["ego_enter_m"].append(0.0)
            rows["ego_leave_m"].append(1000.0)
            rows["other_enter_m"].append(0.0)
            rows["other_leave_m"].append(1000.0)
        for who, spec in (("ego", ego), ("other", obj)):
            v = spec["vel"]
            speeds[f"{who}_lon_speed_min_mps"].append(v[0])
            speeds[f"{who}_lon_speed_max_mps"].append(v[1])
            speeds[f"{who}_lat_speed_min_mps"].append(v[2])
            speeds[f"{who}_lat_speed_max_mps"].append(v[3])
    return cs.Constellations.from_arrays(**rows, **speeds)


# ------------------------------------------------------------------ intersections from geometry
def _straddling_object(
    obj_id: int,
    kind: object,
    first_lane: int,
    lo: float,
    hi: float,
    bounds: list[float],
    vel: tuple[float, float, float, float],
):
    """A vehicle occupying [lo, hi] [m] along a road of consecutive segments with boundaries
    `bounds` (b0 < b1 < ...; segment k spans [b_k, b_k+1)): one occupied region per segment it
    touches, so it may straddle the entry or the exit of the intersection segment."""
    o = _object(obj_id, kind, first_lane, (0.0, 0.0), (1.0, 2.0), 4.0, vel)
    regions = W.OccupiedRegionVector()
    for k in range(len(bounds) - 1):
        a, b = max(lo, bounds[k]), min(hi, bounds[k + 1])
        if b <= a:
            continue
        seg_len = bounds[k + 1] - bounds[k]
        reg = W.OccupiedRegion()
        reg.segment_id = first_lane + k
        reg.lon_range.minimum = phys.ParametricValue((a - bounds[k]) / seg_len)
        reg.lon_range.maximum = phys.ParametricValue((b - bounds[k]) / seg_len)
        reg.lat_range.minimum = phys.ParametricValue(0.25)
        reg.lat_range.maximum = phys.ParametricValue(0.5)
        regions.append(reg)
    o.occupied_regions = regions
    return o


def _road_of(bounds: list[float], lane_id: int):
    """A road area of Normal, Intersection, Normal segments between `bounds` (4 values)."""
    area = W.RoadArea()
    types = (W.RoadSegmentType.Normal, W.RoadSegmentType.Intersection, W.RoadSegmentType.Normal)
    for k, typ in enumerate(types):
        rs = W.RoadSegment()
        rs.type = typ
        rs.minimum_length_before_intersecting_area = phys.Distance(0.0)
        rs.minimum_length_after_intersecting_area = phys.Distance(0.0)
        ls = W.LaneSegment()
        ls.id = lane_id + k
        ls.driving_direction = W.LaneDrivingDirection.Positive
        length = bounds[k + 1] - bounds[k]
        ls.length.minimum = phys.Distance(length)
        ls.length.maximum = phys.Distance(length)
        ls.width.minimum = phys.Distance(4.0)
        ls.width.maximum = phys.Distance(4.0)
        rs.lane_segments.append(ls)
        area.append(rs)
    return area


def intersection_world_model(time_index: int, ego_dyn: RssDynamics, items: list[dict]):
    """An ad-rss WorldModel of intersection constellations. Each item: id, type
    (cs.INTERSECTION_*), dyn (the object's RssDynamics), and for "ego" and "obj" a dict with
    rear, front [m] (the vehicle's extent along its own lanes), zone_in, zone_out [m] (the
    conflict area along the same coordinate) and v [m/s]: each vehicle gets its own road of
    three segments (before the conflict area, the area as the intersection segment, after)."""
    wm = W.WorldModel()
    wm.time_index = time_index
    wm.default_ego_vehicle_rss_dynamics = to_ad_dynamics(ego_dyn)
    for it in items:
        wc = W.Constellation()
        wc.constellation_type = W.ConstellationType(int(it["type"]))
        wc.ego_vehicle_rss_dynamics = to_ad_dynamics(ego_dyn)
        wc.object_rss_dynamics = to_ad_dynamics(it["dyn"])
        for who, road_id in (("ego", 100), ("obj", 200)):
            g = it[who]
            origin = min(g["rear"], g["zone_in"]) - 5.0
            end = max(g["front"], g["zone_out"]) + 100.0
            bounds = [0.0, g["zone_in"] - origin, g["zone_out"] - origin, end - origin]
            vel = (g["v"], g["v"], 0.0, 0.0)
            if who == "ego":
                wc.ego_vehicle_road = _road_of(bounds, road_id)
                wc.ego_vehicle = _straddling_object(
                    1,
                    W.ObjectType.EgoVehicle,
                    road_id,
                    g["rear"] - origin,
                    g["front"] - origin,
                    bounds,
                    vel,
                )
            else:
                wc.intersecting_road = _road_of(bounds, road_id)
                wc.object = _straddling_object(
                    it["id"],
                    W.ObjectType.OtherVehicle,
                    road_id,
                    g["rear"] - origin,
                    g["front"] - origin,
                    bounds,
                    vel,
                )
        wm.constellations.append(wc)
    return wm
