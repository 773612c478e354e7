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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from sffaudit.rss import constellation as cs
from sffaudit.rss import kernels as kn
from sffaudit.rss.dynamics import RssDynamics
from sffaudit.rss.formulas import PRECISION_M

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

    def lat_safe_m_of(self, i: int) -> float:
        """`lat_safe_m` of row i alone [m]."""
        left = float(self.lat_left_safe_m[i])
        return left if np.isfinite(left) else float(self.lat_right_safe_m[i])

    def lat_current_m_of(self, i: int) -> float:
        """`lat_current_m` of row i alone [m]."""
        left = float(self.lat_left_current_m[i])
        return left if np.isfinite(left) else float(self.lat_right_current_m[i])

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


def dynamics_matrix(dyn: RssDynamics, m: int) -> np.ndarray:
    """(m, 10) float64 rows of `dyn` in `kernels.DYN_FIELDS` order (fields may be (m,))."""
    cols = [np.asarray(getattr(dyn, f), dtype=np.float64) for f in kn.DYN_FIELDS]
    if all(c.ndim == 0 for c in cols):
        return np.tile(np.array([float(c) for c in cols]), (m, 1))
    return np.stack([np.broadcast_to(c, (m,)) for c in cols], axis=1)


def dynamics_vector(dyn: RssDynamics) -> np.ndarray:
    """(10,) float64 of scalar dynamics `dyn`."""
    return np.array([float(getattr(dyn, f)) for f in kn.DYN_FIELDS])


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
    return kn.verdict_rows(
        c.type, c.lon_position, c.lon_distance_m, c.lat_position, c.lat_distance_m,
        c.ego_lon_speed_min_mps, c.ego_lon_speed_max_mps, c.ego_lat_speed_min_mps,
        c.ego_lat_speed_max_mps, c.other_lon_speed_min_mps, c.other_lon_speed_max_mps,
        c.other_lat_speed_min_mps, c.other_lat_speed_max_mps, c.ego_in_correct_lane,
        c.ego_enter_m, c.ego_leave_m, c.other_enter_m, c.other_leave_m, ego_vec, other_mat,
    )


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


def standing_dynamics_matrix(
    dyn: RssDynamics, speed_mps: np.ndarray, standing_below_mps: float = 0.01
) -> np.ndarray:
    """(M, 10) dynamics of M objects: `dyn` with accel max 0 for those standing still (the
    matrix form of `dynamics.standing_other_dynamics`, without building an RssDynamics)."""
    m = int(np.shape(speed_mps)[0])
    try:
        mat = np.repeat(_dynamics_row(dyn)[None, :], m, axis=0)  # scalar dynamics: cached row
    except TypeError:  # array fields are unhashable
        mat = dynamics_matrix(dyn, m)
    mat[np.abs(speed_mps) < standing_below_mps, kn.ACC] = 0.0
    return mat


@functools.lru_cache(maxsize=8)
def _dynamics_row(dyn: RssDynamics) -> np.ndarray:
    """`dynamics_vector(dyn)` of hashable (scalar) dynamics, cached: the RSS policy needs it
    every step. Callers copy it."""
    return dynamics_vector(dyn)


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


__all__ = [
    "PRECISION_M",
    "ProperResponse",
    "RssChecker",
    "RssResult",
    "binding_rows",
    "check",
    "resolve_response",
]
