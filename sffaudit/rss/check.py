"""The RSS check: per-object verdicts with their reasons, the history-dependent proper
response, and the ego's acceleration restrictions (ad-rss `RssSituationChecking` +
`RssResponseResolving`).

Verdict per object: longitudinally safe if the current gap exceeds the safe distance by at least
1 mm; laterally safe likewise on the side that faces the object; DANGEROUS = longitudinally AND
laterally unsafe. Which response applies depends on the last state before the danger threshold
(RSS paper v6, definition 10, as ad-rss implements it): if the object was laterally safe then, it
is its lateral move that made it dangerous, so no longitudinal braking is required; if it was
longitudinally safe, no lateral response. That state is kept per object id in `history`, a
plain dict from the PREVIOUS check only (ad-rss forgets an object that is missing for one step,
or whose constellation type changes).

Intersections: the vehicle without priority must be able to stop before the conflict area;
failing that, a safe longitudinal distance (intersection-centric), failing that, no overlap in
time of both vehicles' occupation of the conflict area. Only the longitudinal response applies.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sffaudit.rss import constellation as cs
from sffaudit.rss.dynamics import RssDynamics
from sffaudit.rss.formulas import (
    PRECISION_M,
    PRECISION_S,
    safe_lateral_distance,
    safe_longitudinal_distance_opposite_direction,
    safe_longitudinal_distance_same_direction,
    stop_in_front_of_intersection_distance,
    tol_gt,
)
from sffaudit.rss.intersection import time_to_cover_distance

# longitudinal responses (ad-rss LongitudinalResponse, ascending severity)
LON_NONE, LON_BRAKE_MIN_CORRECT, LON_BRAKE_MIN = 0, 1, 2
# lateral responses
LAT_NONE, LAT_BRAKE_MIN = 0, 1
# evaluators (ad-rss RssStateEvaluator)
EV_NONE, EV_OPP_EGO_CORRECT, EV_OPP, EV_SAME_EGO_FRONT, EV_SAME_OTHER_FRONT, EV_LATERAL = (
    0,
    1,
    2,
    3,
    4,
    5,
)
EV_INT_EGO_STOPS, EV_INT_OTHER_STOPS, EV_INT_EGO_FRONT, EV_INT_OTHER_FRONT, EV_INT_OVERLAP = (
    6,
    7,
    8,
    9,
    10,
)
# the last safe intersection state (ad-rss IntersectionState)
INT_NON_PRIO_ABLE_TO_BRAKE, INT_SAFE_LON_DISTANCE, INT_NO_TIME_OVERLAP = 0, 1, 2

UNBOUNDED_MPS2 = -np.inf  # ad-rss reports -1000 m/s^2 for an unbounded minimum

_EVALUATOR_TEXT = {
    EV_NONE: "not relevant",
    EV_OPP_EGO_CORRECT: "opposite-direction: ego in correct lane",
    EV_OPP: "opposite-direction: ego not in correct lane",
    EV_SAME_EGO_FRONT: "same-direction: ego in front",
    EV_SAME_OTHER_FRONT: "same-direction: ego behind",
    EV_INT_EGO_STOPS: "intersection: object has priority, ego must be able to stop",
    EV_INT_OTHER_STOPS: "intersection: ego has priority, object must be able to stop",
    EV_INT_EGO_FRONT: "intersection: ego in front",
    EV_INT_OTHER_FRONT: "intersection: object in front",
    EV_INT_OVERLAP: "intersection: conflict-area times overlap",
}
_LON_RESPONSE_TEXT = ("none", "brake-min-correct", "brake-min")


@dataclass(frozen=True)
class ProperResponse:
    """The ego's combined proper response (ad-rss ProperResponse / AccelerationRestriction).

    Accelerations are signed [m/s^2] (negative = braking) along / across the ego's lane:
    longitudinal range [lon_min, lon_max]; lateral ranges per side: the ego's lateral
    acceleration towards the left (right) must stay <= lat_left_max (lat_right_max); their
    minima are unbounded (-inf).
    """

    is_safe: bool
    dangerous_ids: tuple[int, ...]
    lon_response: int
    lat_left_response: int
    lat_right_response: int
    lon_min_mps2: float
    lon_max_mps2: float
    lat_left_min_mps2: float
    lat_left_max_mps2: float
    lat_right_min_mps2: float
    lat_right_max_mps2: float


@dataclass(frozen=True)
class RssResult:
    """Per-object verdicts (every array (M,)) plus the ego's proper response and the history
    to pass to the next check. Distances [m]; np.inf where a side is not evaluated."""

    object_id: np.ndarray
    type: np.ndarray
    lon_safe_m: np.ndarray
    lon_current_m: np.ndarray
    lon_safe: np.ndarray
    lon_response: np.ndarray
    lon_evaluator: np.ndarray
    lat_left_safe_m: np.ndarray
    lat_left_current_m: np.ndarray
    lat_left_safe: np.ndarray
    lat_left_response: np.ndarray
    lat_right_safe_m: np.ndarray
    lat_right_current_m: np.ndarray
    lat_right_safe: np.ndarray
    lat_right_response: np.ndarray
    dangerous: np.ndarray
    response: ProperResponse
    history: Mapping[int, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.object_id.shape[0])

    @property
    def lat_safe(self) -> np.ndarray:
        """(M,) laterally safe on both sides."""
        return self.lat_left_safe & self.lat_right_safe

    @property
    def lat_safe_m(self) -> np.ndarray:
        """(M,) safe lateral distance of the evaluated side [m] (0 when overlapping)."""
        return np.where(
            np.isfinite(self.lat_left_safe_m), self.lat_left_safe_m, self.lat_right_safe_m
        )

    @property
    def lat_current_m(self) -> np.ndarray:
        """(M,) current lateral distance of the evaluated side [m]."""
        return np.where(
            np.isfinite(self.lat_left_current_m), self.lat_left_current_m, self.lat_right_current_m
        )

    def rule(self, i: int) -> str:
        """The rule that decided object row i, e.g. 'same-direction: ego behind'."""
        return _EVALUATOR_TEXT[int(self.lon_evaluator[i])]

    def reason(self, i: int) -> str:
        """One line: rule, distances and the required response for object row i."""
        lon = f"lon {self.lon_current_m[i]:.1f} m vs safe {self.lon_safe_m[i]:.1f} m"
        lat = f"lat {self.lat_current_m[i]:.1f} m vs safe {self.lat_safe_m[i]:.1f} m"
        verdict = "DANGEROUS" if self.dangerous[i] else "safe"
        return (
            f"#{int(self.object_id[i])} {verdict} ({self.rule(i)}): {lon}, {lat}; "
            f"response {_LON_RESPONSE_TEXT[int(self.lon_response[i])]}"
        )


def _same_direction(c: cs.Constellations, ego: RssDynamics, other: RssDynamics):
    ego_front = (c.lon_position == cs.LON_IN_FRONT) | (c.lon_position == cs.LON_OVERLAP_FRONT)
    safe_ego_front = safe_longitudinal_distance_same_direction(
        c.ego_lon_speed_min_mps, c.other_lon_speed_max_mps, ego, other
    )
    safe_ego_back = safe_longitudinal_distance_same_direction(
        c.other_lon_speed_min_mps, c.ego_lon_speed_max_mps, other, ego
    )
    safe = np.where(ego_front, safe_ego_front, safe_ego_back)
    response = np.where(ego_front, LON_NONE, LON_BRAKE_MIN)
    evaluator = np.where(ego_front, EV_SAME_EGO_FRONT, EV_SAME_OTHER_FRONT)
    return safe, response, evaluator


def _opposite_direction(c: cs.Constellations, ego: RssDynamics, other: RssDynamics):
    correct = c.ego_in_correct_lane
    safe_correct = safe_longitudinal_distance_opposite_direction(
        c.ego_lon_speed_max_mps, c.other_lon_speed_max_mps, ego, other
    )
    safe_wrong = safe_longitudinal_distance_opposite_direction(
        c.other_lon_speed_max_mps, c.ego_lon_speed_max_mps, other, ego
    )
    safe = np.where(correct, safe_correct, safe_wrong)
    response = np.where(correct, LON_BRAKE_MIN_CORRECT, LON_BRAKE_MIN)
    evaluator = np.where(correct, EV_OPP_EGO_CORRECT, EV_OPP)
    return safe, response, evaluator


def _lateral(c: cs.Constellations, ego: RssDynamics, other: RssDynamics):
    """Left/right safe distance, current distance, safe flags (ad-rss calculateLateralRssState)."""
    at_left = c.lat_position == cs.LAT_AT_LEFT  # ego left of the object: check ego's right side
    at_right = c.lat_position == cs.LAT_AT_RIGHT
    right_safe_m = safe_lateral_distance(
        c.ego_lat_speed_max_mps, c.other_lat_speed_min_mps, ego, other
    )
    left_safe_m = safe_lateral_distance(
        c.other_lat_speed_max_mps, c.ego_lat_speed_min_mps, other, ego
    )
    inf = np.full(c.n, np.inf)
    l_safe_m = np.where(at_left, inf, np.where(at_right, left_safe_m, 0.0))
    l_cur_m = np.where(at_left, inf, np.where(at_right, c.lat_distance_m, 0.0))
    r_safe_m = np.where(at_right, inf, np.where(at_left, right_safe_m, 0.0))
    r_cur_m = np.where(at_right, inf, np.where(at_left, c.lat_distance_m, 0.0))
    dist_safe = (at_left & tol_gt(c.lat_distance_m, right_safe_m)) | (
        at_right & tol_gt(c.lat_distance_m, left_safe_m)
    )
    left_side_free = at_left | (c.lat_position == cs.LAT_OVERLAP_LEFT)
    right_side_free = at_right | (c.lat_position == cs.LAT_OVERLAP_RIGHT)
    l_safe = dist_safe | left_side_free
    r_safe = dist_safe | (~left_side_free & right_side_free)
    return l_safe_m, l_cur_m, l_safe, r_safe_m, r_cur_m, r_safe


def _intersection(c: cs.Constellations, ego: RssDynamics, other: RssDynamics):
    """Safe flag, safe and current distance, evaluator and state code per row."""
    ego_prio = c.type == cs.INTERSECTION_EGO_PRIORITY
    other_prio = c.type == cs.INTERSECTION_OBJECT_PRIORITY
    ego_stop_m = stop_in_front_of_intersection_distance(c.ego_lon_speed_max_mps, ego)
    other_stop_m = stop_in_front_of_intersection_distance(c.other_lon_speed_max_mps, other)
    ego_stops = ~ego_prio & tol_gt(c.ego_enter_m, ego_stop_m)
    other_checked = ~ego_stops & ~other_prio
    other_stops = other_checked & tol_gt(c.other_enter_m, other_stop_m)
    able = ego_stops | other_stops

    ego_front = c.lon_position == cs.LON_IN_FRONT
    safe_ego_front = safe_longitudinal_distance_same_direction(
        c.ego_lon_speed_min_mps, c.other_lon_speed_max_mps, ego, other
    )
    safe_other_front = safe_longitudinal_distance_same_direction(
        c.other_lon_speed_min_mps, c.ego_lon_speed_max_mps, other, ego
    )
    lon_safe_m = np.where(ego_front, safe_ego_front, safe_other_front)
    lon_ok = ~able & tol_gt(c.lon_distance_m, lon_safe_m)

    t_reach_ego = time_to_cover_distance(
        c.ego_lon_speed_max_mps,
        ego.max_speed_on_acceleration_mps,
        ego.response_time_s,
        ego.alpha_lon_accel_max,
        -np.asarray(ego.alpha_lon_brake_min),
        c.ego_enter_m,
    )
    # ad-rss uses the EGO's max_speed_on_acceleration for the other vehicle here too
    t_reach_other = time_to_cover_distance(
        c.other_lon_speed_max_mps,
        ego.max_speed_on_acceleration_mps,
        other.response_time_s,
        other.alpha_lon_accel_max,
        -np.asarray(other.alpha_lon_brake_min),
        c.other_enter_m,
    )
    t_leave_ego = time_to_cover_distance(
        c.ego_lon_speed_min_mps,
        ego.max_speed_on_acceleration_mps,
        ego.response_time_s,
        -np.asarray(ego.alpha_lon_brake_max),
        -np.asarray(ego.alpha_lon_brake_max),
        c.ego_leave_m,
    )
    t_leave_other = time_to_cover_distance(
        c.other_lon_speed_min_mps,
        ego.max_speed_on_acceleration_mps,
        other.response_time_s,
        -np.asarray(other.alpha_lon_brake_max),
        -np.asarray(other.alpha_lon_brake_max),
        c.other_leave_m,
    )
    no_overlap = (
        tol_gt(t_reach_ego, t_leave_other, PRECISION_S)
        | tol_gt(t_reach_other, t_leave_ego, PRECISION_S)
        | (np.isinf(t_reach_ego) & np.isinf(t_reach_other))
    )
    time_ok = ~able & ~lon_ok & no_overlap

    safe = able | lon_ok | time_ok
    # the evaluator/current/safe that ad-rss reports at the stage that decided
    evaluator = np.where(
        able,
        np.where(ego_stops, EV_INT_EGO_STOPS, EV_INT_OTHER_STOPS),
        np.where(lon_ok, np.where(ego_front, EV_INT_EGO_FRONT, EV_INT_OTHER_FRONT), EV_INT_OVERLAP),
    )
    safe_m = np.where(
        able, np.where(ego_stops, ego_stop_m, other_stop_m), np.where(lon_ok, lon_safe_m, 0.0)
    )
    cur_m = np.where(
        able,
        np.where(ego_stops, c.ego_enter_m, c.other_enter_m),
        np.where(lon_ok, c.lon_distance_m, 0.0),
    )
    state = np.where(
        able,
        INT_NON_PRIO_ABLE_TO_BRAKE,
        np.where(lon_ok, INT_SAFE_LON_DISTANCE, INT_NO_TIME_OVERLAP),
    )
    return safe, safe_m, cur_m, evaluator, state


def check(
    constellations: cs.Constellations,
    ego_dyn: RssDynamics,
    other_dyn: RssDynamics,
    history: Mapping[int, Mapping[str, Any]] | None = None,
) -> RssResult:
    """Check every constellation and resolve the ego's proper response.

    constellations: (M,) rows; ego_dyn: the ego's dynamics (scalars); other_dyn: the objects'
    dynamics, scalars or (M,) arrays; history: `RssResult.history` of the previous time step
    (None or {} at the first). Returns per-object verdicts, the combined `ProperResponse` and
    the history for the next step. Pure: the inputs are not modified.
    """
    c = constellations
    history = history or {}
    m = c.n
    t = c.type
    same = t == cs.SAME_DIRECTION
    opp = t == cs.OPPOSITE_DIRECTION
    inter = np.isin(t, cs.INTERSECTION_TYPES)
    relevant = same | opp | inter

    s_safe, s_resp, s_ev = _same_direction(c, ego_dyn, other_dyn)
    o_safe, o_resp, o_ev = _opposite_direction(c, ego_dyn, other_dyn)
    lon_safe_m = np.where(same, s_safe, np.where(opp, o_safe, np.inf))
    lon_cur_m = np.where(same | opp, c.lon_distance_m, np.inf)
    lon_response = np.where(same, s_resp, np.where(opp, o_resp, LON_NONE)).astype(np.int8)
    lon_ev = np.where(same, s_ev, np.where(opp, o_ev, EV_NONE)).astype(np.int8)
    lon_safe = ~relevant | ((same | opp) & tol_gt(c.lon_distance_m, lon_safe_m))

    ls_m, lc_m, l_safe, rs_m, rc_m, r_safe = _lateral(c, ego_dyn, other_dyn)
    nonint = same | opp
    inf = np.full(m, np.inf)
    lat_left_safe_m = np.where(nonint, ls_m, np.where(inter, 0.0, inf))
    lat_left_cur_m = np.where(nonint, lc_m, np.where(inter, 0.0, inf))
    lat_right_safe_m = np.where(nonint, rs_m, np.where(inter, 0.0, inf))
    lat_right_cur_m = np.where(nonint, rc_m, np.where(inter, 0.0, inf))
    lat_left_safe = ~relevant | (nonint & l_safe)
    lat_right_safe = ~relevant | (nonint & r_safe)
    lat_left_resp = np.where(lat_left_safe | inter, LAT_NONE, LAT_BRAKE_MIN).astype(np.int8)
    lat_right_resp = np.where(lat_right_safe | inter, LAT_NONE, LAT_BRAKE_MIN).astype(np.int8)
    lon_response = np.where(lon_safe, LON_NONE, lon_response).astype(np.int8)

    if np.any(inter):
        i_safe, i_safe_m, i_cur_m, i_ev, i_state = _intersection(c, ego_dyn, other_dyn)
        lon_safe = np.where(inter, i_safe, lon_safe)
        lon_safe_m = np.where(inter, i_safe_m, lon_safe_m)
        lon_cur_m = np.where(inter, i_cur_m, lon_cur_m)
        lon_ev = np.where(inter, i_ev, lon_ev).astype(np.int8)
    else:
        i_state = np.zeros(m, dtype=np.int8)
    lat_safe = lat_left_safe & lat_right_safe
    dangerous = ~lon_safe & ~lat_safe

    # ---------------------------------------------------------------- history (per object)
    ids = c.object_id
    new_history: dict[int, dict[str, Any]] = {}
    prev_lon = np.zeros(m, dtype=bool)
    prev_lat = np.zeros(m, dtype=bool)
    prev_known = np.zeros(m, dtype=bool)
    prev_int = np.full(m, -1, dtype=np.int8)
    if history:
        for i, oid in enumerate(ids.tolist()):
            h = history.get(oid)
            if h is not None and h["type"] == int(t[i]):
                if "lon_safe" in h:
                    prev_known[i] = True
                    prev_lon[i], prev_lat[i] = h["lon_safe"], h["lat_safe"]
                elif h.get("intersection_state", -1) >= 0:
                    prev_int[i] = h["intersection_state"]

    # non-intersection: remember the last state before the danger threshold
    overlap_lat = np.isin(
        c.lat_position, (cs.LAT_OVERLAP_LEFT, cs.LAT_OVERLAP, cs.LAT_OVERLAP_RIGHT)
    )
    spont_lon = dangerous & ~prev_known & same & overlap_lat
    rem_lon = np.where(dangerous, np.where(prev_known, prev_lon, spont_lon), lon_safe)
    rem_lat = np.where(dangerous, prev_known & prev_lat, lat_safe)
    only_lat = nonint & rem_lat & ~rem_lon
    only_lon = nonint & rem_lon & ~rem_lat
    lon_response = np.where(only_lat, LON_NONE, lon_response).astype(np.int8)
    lat_left_resp = np.where(only_lon, LAT_NONE, lat_left_resp).astype(np.int8)
    lat_right_resp = np.where(only_lon, LAT_NONE, lat_right_resp).astype(np.int8)

    # intersection: response from the last safe intersection state
    if np.any(inter):
        ego_prio = t == cs.INTERSECTION_EGO_PRIORITY
        ego_front = c.lon_position == cs.LON_IN_FRONT
        from_prev = np.select(
            [prev_int == INT_NON_PRIO_ABLE_TO_BRAKE, prev_int == INT_SAFE_LON_DISTANCE],
            [
                np.where(ego_prio, LON_NONE, LON_BRAKE_MIN),
                np.where(ego_front, LON_NONE, LON_BRAKE_MIN),
            ],
            LON_BRAKE_MIN,
        )
        i_resp = np.where(lon_safe, LON_NONE, np.where(prev_int >= 0, from_prev, LON_BRAKE_MIN))
        lon_response = np.where(inter, i_resp, lon_response).astype(np.int8)
        keep_state = np.where(lon_safe, i_state, prev_int)
    else:
        keep_state = prev_int

    types = t.tolist()
    for i, oid in enumerate(ids.tolist()):
        if nonint[i]:
            new_history[oid] = {
                "type": types[i],
                "lon_safe": bool(rem_lon[i]),
                "lat_safe": bool(rem_lat[i]),
            }
        elif inter[i]:
            new_history[oid] = {"type": types[i], "intersection_state": int(keep_state[i])}
        else:
            new_history[oid] = {"type": types[i]}

    response = resolve_response(
        ego_dyn, dangerous, ids, lon_response, lat_left_resp, lat_right_resp
    )
    return RssResult(
        object_id=ids,
        type=t,
        lon_safe_m=lon_safe_m,
        lon_current_m=lon_cur_m,
        lon_safe=lon_safe,
        lon_response=lon_response,
        lon_evaluator=lon_ev,
        lat_left_safe_m=lat_left_safe_m,
        lat_left_current_m=lat_left_cur_m,
        lat_left_safe=lat_left_safe,
        lat_left_response=lat_left_resp,
        lat_right_safe_m=lat_right_safe_m,
        lat_right_current_m=lat_right_cur_m,
        lat_right_safe=lat_right_safe,
        lat_right_response=lat_right_resp,
        dangerous=dangerous,
        response=response,
        history=new_history,
    )


def resolve_response(
    ego_dyn: RssDynamics,
    dangerous: np.ndarray,
    object_id: np.ndarray,
    lon_response: np.ndarray,
    lat_left_response: np.ndarray,
    lat_right_response: np.ndarray,
) -> ProperResponse:
    """Combine the dangerous objects' responses into the ego's acceleration restrictions
    (ad-rss `RssResponseResolving::provideProperResponse`): the most severe response wins, and
    each dangerous object lowers the maximum acceleration to what its response allows."""
    accel = float(ego_dyn.alpha_lon_accel_max)
    lon_cap = np.select(
        [lon_response == LON_BRAKE_MIN, lon_response == LON_BRAKE_MIN_CORRECT],
        [-float(ego_dyn.alpha_lon_brake_min), -float(ego_dyn.alpha_lon_brake_min_correct)],
        accel,
    )
    lat_accel = float(ego_dyn.alpha_lat_accel_max)
    lat_brake = -float(ego_dyn.alpha_lat_brake_min)
    left_cap = np.where(lat_left_response == LAT_BRAKE_MIN, lat_brake, lat_accel)
    right_cap = np.where(lat_right_response == LAT_BRAKE_MIN, lat_brake, lat_accel)
    d = np.asarray(dangerous, dtype=bool)
    return ProperResponse(
        is_safe=not bool(d.any()),
        dangerous_ids=tuple(int(x) for x in object_id[d]),
        lon_response=int(lon_response[d].max(initial=LON_NONE)),
        lat_left_response=int(lat_left_response[d].max(initial=LAT_NONE)),
        lat_right_response=int(lat_right_response[d].max(initial=LAT_NONE)),
        lon_min_mps2=-float(ego_dyn.alpha_lon_brake_max),
        lon_max_mps2=float(np.min(lon_cap[d], initial=accel)),
        lat_left_min_mps2=UNBOUNDED_MPS2,
        lat_left_max_mps2=float(np.min(left_cap[d], initial=lat_accel)),
        lat_right_min_mps2=UNBOUNDED_MPS2,
        lat_right_max_mps2=float(np.min(right_cap[d], initial=lat_accel)),
    )


class RssChecker:
    """Stateful wrapper: keeps the per-object history between consecutive `check` calls.

    `check(constellations, time_index)`; time_index must increase (as ad-rss requires).
    """

    def __init__(self, ego_dyn: RssDynamics, other_dyn: RssDynamics) -> None:
        self.ego_dyn = ego_dyn
        self.other_dyn = other_dyn
        self._history: Mapping[int, Mapping[str, Any]] = {}
        self._last_time_index: int | None = None

    def reset(self) -> None:
        self._history = {}
        self._last_time_index = None

    @property
    def history(self) -> Mapping[int, Mapping[str, Any]]:
        return self._history

    def check(
        self,
        constellations: cs.Constellations,
        time_index: int,
        other_dyn: RssDynamics | None = None,
    ) -> RssResult:
        if self._last_time_index is not None and time_index <= self._last_time_index:
            raise ValueError(
                f"RssChecker.check: time_index {time_index} does not increase "
                f"(last {self._last_time_index}); call reset() to start a new run."
            )
        res = check(
            constellations,
            self.ego_dyn,
            self.other_dyn if other_dyn is None else other_dyn,
            self._history,
        )
        self._history = res.history
        self._last_time_index = time_index
        return res


__all__ = ["PRECISION_M", "ProperResponse", "RssChecker", "RssResult", "check", "resolve_response"]
