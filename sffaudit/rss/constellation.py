"""RSS constellations: the ego/object relations RSS reasons about, struct of arrays.

Codes follow ad-rss-lib's enumerations so a reader can compare one to one:
constellation type (`ad::rss::world::ConstellationType`), the ego's longitudinal position
relative to the object (`LongitudinalRelativePosition`: ego in front ... ego at back) and the
ego's lateral position relative to the object (`LateralRelativePosition`: ego at left ... ego at
right). Lateral coordinates grow to the RIGHT of the ego's driving direction (lanes ordered left to
right), lateral speeds are positive to the right.

`relative_position` is the one comparison of two ranges along an axis behind every position
code (the world model's kernels call it per row).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from sffaudit.errors import InvalidStateError
from sffaudit.rss.formulas import EPS_M, gt

NOT_RELEVANT, SAME_DIRECTION, OPPOSITE_DIRECTION = 0, 1, 2
INTERSECTION_EGO_PRIORITY, INTERSECTION_OBJECT_PRIORITY, INTERSECTION_SAME_PRIORITY = 3, 4, 5
INTERSECTION_TYPES = (
    INTERSECTION_EGO_PRIORITY,
    INTERSECTION_OBJECT_PRIORITY,
    INTERSECTION_SAME_PRIORITY,
)
TYPE_NAMES = (
    "not-relevant",
    "same-direction",
    "opposite-direction",
    "intersection: ego has priority",
    "intersection: object has priority",
    "intersection: same priority",
)

# ego's longitudinal position relative to the object
LON_IN_FRONT, LON_OVERLAP_FRONT, LON_OVERLAP, LON_OVERLAP_BACK, LON_AT_BACK = 0, 1, 2, 3, 4
# ego's lateral position relative to the object
LAT_AT_LEFT, LAT_OVERLAP_LEFT, LAT_OVERLAP, LAT_OVERLAP_RIGHT, LAT_AT_RIGHT = 0, 1, 2, 3, 4

_COLUMNS = (
    "object_id",
    "object_index",
    "type",
    "lon_position",
    "lon_distance_m",
    "lat_position",
    "lat_distance_m",
    "ego_lon_speed_min_mps",
    "ego_lon_speed_max_mps",
    "ego_lat_speed_min_mps",
    "ego_lat_speed_max_mps",
    "other_lon_speed_min_mps",
    "other_lon_speed_max_mps",
    "other_lat_speed_min_mps",
    "other_lat_speed_max_mps",
    "ego_in_correct_lane",
    "other_in_correct_lane",
    "ego_enter_m",
    "ego_leave_m",
    "other_enter_m",
    "other_leave_m",
)
_INT = {
    "object_id": np.int64,
    "object_index": np.int64,
    "type": np.int8,
    "lon_position": np.int8,
    "lat_position": np.int8,
}
_BOOL = ("ego_in_correct_lane", "other_in_correct_lane")


@dataclass(frozen=True)
class Constellations:
    """One row per object, every column (M,).

    object_id / object_index: actor id and its row in the ActorStates (-1 if synthetic);
    type: constellation code; lon_position / lon_distance_m: ego relative to object along the
    ego's lane frame and the bumper-to-bumper gap [m] (0 when overlapping); for intersections the
    positions are intersection-centric as in ad-rss. lat_position / lat_distance_m: likewise
    laterally [m]. *_lon_speed_*: each vehicle's speed along its OWN driving direction, >= 0
    [m/s] (range min/max); *_lat_speed_*: lateral speed in the ego's frame, positive right [m/s].
    *_in_correct_lane: bool. ego/other_enter_m, *_leave_m: distances to enter / leave the
    intersection conflict area [m] (intersection rows only; 0 and 1000 elsewhere, as ad-rss).
    """

    object_id: np.ndarray
    object_index: np.ndarray
    type: np.ndarray
    lon_position: np.ndarray
    lon_distance_m: np.ndarray
    lat_position: np.ndarray
    lat_distance_m: np.ndarray
    ego_lon_speed_min_mps: np.ndarray
    ego_lon_speed_max_mps: np.ndarray
    ego_lat_speed_min_mps: np.ndarray
    ego_lat_speed_max_mps: np.ndarray
    other_lon_speed_min_mps: np.ndarray
    other_lon_speed_max_mps: np.ndarray
    other_lat_speed_min_mps: np.ndarray
    other_lat_speed_max_mps: np.ndarray
    ego_in_correct_lane: np.ndarray
    other_in_correct_lane: np.ndarray
    ego_enter_m: np.ndarray
    ego_leave_m: np.ndarray
    other_enter_m: np.ndarray
    other_leave_m: np.ndarray

    @classmethod
    def from_arrays(cls, **cols: Any) -> Constellations:
        """Build from array-likes; missing intersection/speed-range columns get defaults
        (min = max for speeds given as `ego_lon_speed_mps` etc., enter 0, leave 1000, correct
        lane True, object_index -1)."""
        cols = dict(cols)
        for who in ("ego", "other"):
            for ax in ("lon", "lat"):
                single = cols.pop(f"{who}_{ax}_speed_mps", None)
                if single is not None:
                    cols.setdefault(f"{who}_{ax}_speed_min_mps", single)
                    cols.setdefault(f"{who}_{ax}_speed_max_mps", single)
        m = np.shape(cols["object_id"])[0]
        defaults = {
            "object_index": -1,
            "ego_in_correct_lane": True,
            "other_in_correct_lane": True,
            "ego_enter_m": 0.0,
            "other_enter_m": 0.0,
            "ego_leave_m": 1000.0,
            "other_leave_m": 1000.0,
            "ego_lat_speed_min_mps": 0.0,
            "ego_lat_speed_max_mps": 0.0,
            "other_lat_speed_min_mps": 0.0,
            "other_lat_speed_max_mps": 0.0,
        }
        out = {}
        for name in _COLUMNS:
            v = cols.get(name, defaults.get(name))
            if v is None:
                raise InvalidStateError(f"Constellations is missing column {name!r}.")
            dtype = _INT.get(name, np.bool_ if name in _BOOL else np.float64)
            out[name] = np.broadcast_to(np.asarray(v, dtype=dtype), (m,)).copy()
        return cls(**out)

    @property
    def n(self) -> int:
        return int(self.object_id.shape[0])

    def take(self, index: Any) -> Constellations:
        return Constellations(**{f: getattr(self, f)[index] for f in _COLUMNS})

    def replace(self, **changes: Any) -> Constellations:
        return dataclasses.replace(self, **changes)


@njit(cache=True)
def relative_position(a_min: float, a_max: float, b_min: float, b_max: float):
    """Where range [a_min, a_max] lies relative to [b_min, b_max] along one axis, comparing with
    ad-rss's 1 mm precision (`calculateRelativeLongitudinalPosition` and its lateral and
    intersection twins): (0 a beyond b, 1 a before b, 2 overlapping beyond, 3 overlapping
    before, 4 overlapping; the gap [m], 0 when overlapping). With a the ego's range,
    `LON_CODE[c]` / `LAT_CODE[c]` is the ego's longitudinal position along its driving direction
    / lateral position in a frame growing to the right; at intersections a is the object's and b
    the ego's range of distances before the conflict area, and `LON_CODE[c]` the ego's
    intersection-centric position (the one closer to the entry is "in front")."""
    if gt(a_min, b_max, EPS_M):
        return 0, a_min - b_max
    if gt(b_min, a_max, EPS_M):
        return 1, b_min - a_max
    if gt(a_min, b_min, EPS_M) and gt(a_max, b_max, EPS_M):
        return 2, 0.0
    if gt(b_min, a_min, EPS_M) and gt(b_max, a_max, EPS_M):
        return 3, 0.0
    return 4, 0.0


# the position code of each `relative_position` outcome
LON_CODE = np.array([LON_IN_FRONT, LON_AT_BACK, LON_OVERLAP_FRONT, LON_OVERLAP_BACK, LON_OVERLAP],
                    dtype=np.int8)
LAT_CODE = np.array([LAT_AT_RIGHT, LAT_AT_LEFT, LAT_OVERLAP_RIGHT, LAT_OVERLAP_LEFT, LAT_OVERLAP],
                    dtype=np.int8)
