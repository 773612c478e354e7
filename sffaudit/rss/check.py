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

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from sffaudit.rss import constellation as cs
from sffaudit.rss import kernels as kn
from sffaudit.rss.dynamics import (
    RssDynamics,
    dynamics_matrix,
    dynamics_vector,
)
from sffaudit.rss.result import (
    LAT_NONE,
    LON_BRAKE_MIN,
    LON_BRAKE_MIN_CORRECT,
    LON_NONE,
    UNBOUNDED_MPS2,
    ProperResponse,
    RssResult,
)


def _previous(c: cs.Constellations, history: Mapping[int, Mapping[str, Any]]):
    """The previous check's remembered state per row (prev_known, lon, lat, intersection)."""
    m = c.n
    prev_known = np.zeros(m, dtype=bool)
    prev_lon = np.zeros(m, dtype=bool)
    prev_lat = np.zeros(m, dtype=bool)
    prev_int = np.full(m, -1, dtype=np.int8)
    if history:
        types = c.type.tolist()
        for i, oid in enumerate(c.object_id.tolist()):
            h = history.get(oid)
            if h is not None and h["type"] == types[i]:
                if "lon_safe" in h:
                    prev_known[i] = True
                    prev_lon[i], prev_lat[i] = h["lon_safe"], h["lat_safe"]
                elif h.get("intersection_state", -1) >= 0:
                    prev_int[i] = h["intersection_state"]
    return prev_known, prev_lon, prev_lat, prev_int


def verdicts(
    c: cs.Constellations, ego_vec: np.ndarray, other_mat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """History-independent verdicts of every row: `kernels.verdict_rows` on the columns."""
    rows = kn.VerdictInputs(
        c.type, c.lon_position, c.lon_distance_m, c.lat_position, c.lat_distance_m,
        c.ego_lon_speed_min_mps, c.ego_lon_speed_max_mps, c.ego_lat_speed_min_mps,
        c.ego_lat_speed_max_mps, c.other_lon_speed_min_mps, c.other_lon_speed_max_mps,
        c.other_lat_speed_min_mps, c.other_lat_speed_max_mps, c.ego_in_correct_lane,
        c.ego_enter_m, c.ego_leave_m, c.other_enter_m, c.other_leave_m,
    )
    return kn.verdict_rows(rows, ego_vec, other_mat)


def check(
    constellations: cs.Constellations,
    ego_dyn: RssDynamics,
    other_dyn: RssDynamics | np.ndarray,
    history: Mapping[int, Mapping[str, Any]] | None = None,
    ego_vec: np.ndarray | None = None,
) -> RssResult:
    """Check every constellation and resolve the ego's proper response.

    constellations: (M,) rows; ego_dyn: the ego's dynamics (scalars); other_dyn: the objects'
    dynamics, scalars or (M,) arrays, or already an (M, 10) `dynamics_matrix`; history:
    `RssResult.history` of the previous time step (None or {} at the first). Returns per-object
    verdicts, the combined `ProperResponse` and the history for the next step. Pure: the inputs
    are not modified. ego_vec: `dynamics_vector(ego_dyn)` when the caller has it cached.
    """
    c = constellations
    m = c.n
    other = other_dyn if isinstance(other_dyn, np.ndarray) else dynamics_matrix(other_dyn, m)
    fo, co = verdicts(c, dynamics_vector(ego_dyn) if ego_vec is None else ego_vec, other)
    prev = _previous(c, history or {})
    rem_lon, rem_lat, state = kn.resolve_rows(co, c.type, c.lon_position, c.lat_position, *prev)

    new_history: dict[int, dict[str, Any]] = {}
    for oid, typ, a, b, st in zip(
        c.object_id.tolist(), c.type.tolist(), rem_lon.tolist(), rem_lat.tolist(),
        state.tolist(), strict=True,
    ):
        if typ in (cs.SAME_DIRECTION, cs.OPPOSITE_DIRECTION):
            new_history[oid] = {"type": typ, "lon_safe": a, "lat_safe": b}
        elif typ != cs.NOT_RELEVANT:
            new_history[oid] = {"type": typ, "intersection_state": st}
        # not-relevant objects are not remembered: a type change forgets the state anyway

    cb = co.astype(bool)
    dangerous = cb[:, kn.C_DANGER]
    lon_response = co[:, kn.C_LON_RESP]
    lat_left_resp, lat_right_resp = co[:, kn.C_LAT_L_RESP], co[:, kn.C_LAT_R_RESP]
    response = resolve_response(
        ego_dyn, dangerous, c.object_id, lon_response, lat_left_resp, lat_right_resp
    )
    return RssResult(
        object_id=c.object_id,
        type=c.type,
        lon_safe_m=fo[:, kn.V_LON_SAFE_M],
        lon_current_m=fo[:, kn.V_LON_CUR_M],
        lon_safe=cb[:, kn.C_LON_SAFE],
        lon_response=lon_response,
        lon_evaluator=co[:, kn.C_LON_EV],
        lat_left_safe_m=fo[:, kn.V_LAT_L_SAFE_M],
        lat_left_current_m=fo[:, kn.V_LAT_L_CUR_M],
        lat_left_safe=cb[:, kn.C_LAT_L_SAFE],
        lat_left_response=lat_left_resp,
        lat_right_safe_m=fo[:, kn.V_LAT_R_SAFE_M],
        lat_right_current_m=fo[:, kn.V_LAT_R_CUR_M],
        lat_right_safe=cb[:, kn.C_LAT_R_SAFE],
        lat_right_response=lat_right_resp,
        dangerous=dangerous,
        response=response,
        history=new_history,
    )


@functools.lru_cache(maxsize=8)
def _safe_response(ego_dyn: RssDynamics, accel: float, lat_accel: float) -> ProperResponse:
    """The response when nothing is dangerous (cached: it is built every step)."""
    return ProperResponse(
        is_safe=True, dangerous_ids=(), lon_response=LON_NONE, lat_left_response=LAT_NONE,
        lat_right_response=LAT_NONE, lon_min_mps2=-float(ego_dyn.alpha_lon_brake_max),
        lon_max_mps2=accel, lat_left_min_mps2=UNBOUNDED_MPS2, lat_left_max_mps2=lat_accel,
        lat_right_min_mps2=UNBOUNDED_MPS2, lat_right_max_mps2=lat_accel,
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
    lat_accel = float(ego_dyn.alpha_lat_accel_max)
    rows = np.flatnonzero(dangerous).tolist()  # usually none or a few
    if not rows:
        return _safe_response(ego_dyn, accel, lat_accel)
    lat_brake = -float(ego_dyn.alpha_lat_brake_min)
    lon_cap = {
        LON_NONE: accel,
        LON_BRAKE_MIN_CORRECT: -float(ego_dyn.alpha_lon_brake_min_correct),
        LON_BRAKE_MIN: -float(ego_dyn.alpha_lon_brake_min),
    }
    lon = [int(lon_response[i]) for i in rows]
    left = [int(lat_left_response[i]) for i in rows]
    right = [int(lat_right_response[i]) for i in rows]
    return ProperResponse(
        is_safe=False,
        dangerous_ids=tuple(int(object_id[i]) for i in rows),
        lon_response=max(lon),
        lat_left_response=max(left),
        lat_right_response=max(right),
        lon_min_mps2=-float(ego_dyn.alpha_lon_brake_max),
        lon_max_mps2=min(lon_cap[r] for r in lon),
        lat_left_min_mps2=UNBOUNDED_MPS2,
        lat_left_max_mps2=min(lat_brake if r else lat_accel for r in left),
        lat_right_min_mps2=UNBOUNDED_MPS2,
        lat_right_max_mps2=min(lat_brake if r else lat_accel for r in right),
    )


@njit(cache=True)
def _first_in_order(dangerous: np.ndarray, cur: np.ndarray, safe: np.ndarray,
                    dist: np.ndarray, object_id: np.ndarray) -> int:
    """The row `binding_rows`' lexsort puts first: dangerous rows before the others, then the
    smallest key (cur - safe if dangerous, else dist; NaN after every number), then the
    smallest id."""
    key = np.where(dangerous, cur - safe, dist)
    best = 0
    for i in range(1, key.shape[0]):
        if dangerous[i] != dangerous[best]:
            if dangerous[i]:
                best = i
            continue
        ki, kb = key[i], key[best]
        if np.isnan(ki) != np.isnan(kb):
            if np.isnan(kb):
                best = i
            continue
        if (not np.isnan(ki) and ki < kb) or (
            (np.isnan(ki) or ki == kb) and object_id[i] < object_id[best]
        ):
            best = i
    return best


def binding_rows(
    step: np.ndarray,
    n_steps: int,
    dangerous: np.ndarray,
    lon_current_m: np.ndarray,
    lon_safe_m: np.ndarray,
    dist_m: np.ndarray,
    object_id: np.ndarray,
) -> np.ndarray:
    """(n_steps,) the row of each step's binding object, -1 if the step has no row: the most
    critical dangerous object (smallest lon current - safe distance), else the closest one by
    centre distance `dist_m`; ties go to the smaller id. Rows (R,) of relevant objects, `step`
    (R,) in [0, n_steps)."""
    out = np.full(n_steps, -1, dtype=np.int64)
    if step.shape[0] == 0:
        return out
    if n_steps == 1:  # one step (the policy): the same order without the lexsort
        out[0] = _first_in_order(
            np.asarray(dangerous, dtype=np.bool_), np.asarray(lon_current_m, dtype=np.float64),
            np.asarray(lon_safe_m, dtype=np.float64), np.asarray(dist_m, dtype=np.float64),
            np.asarray(object_id, dtype=np.int64))
        return out
    with np.errstate(invalid="ignore"):
        key = np.where(dangerous, lon_current_m - lon_safe_m, dist_m)
    order = np.lexsort((object_id, key, ~np.asarray(dangerous, dtype=bool), step))
    first = np.concatenate([[True], step[order][1:] != step[order][:-1]])
    out[step[order][first]] = order[first]
    return out


class RssChecker:
    """Stateful wrapper: keeps the per-object history between consecutive `check` calls.

    `check(constellations, time_index)`; time_index must increase (as ad-rss requires).
    """

    def __init__(self, ego_dyn: RssDynamics, other_dyn: RssDynamics) -> None:
        self.ego_dyn = ego_dyn
        self.other_dyn = other_dyn
        self._ego_vec = dynamics_vector(ego_dyn)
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
            self._ego_vec,
        )
        self._history = res.history
        self._last_time_index = time_index
        return res
