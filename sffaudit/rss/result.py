"""What an RSS check returns: per-object verdicts with the rule that decided them and their
distances, the ego's combined proper response, and the codes both use (ad-rss-lib's
`LongitudinalResponse`, `LateralResponse`, `RssStateEvaluator` and `IntersectionState`, one to
one). Built by `check.check`; the numba kernels (`kernels`) write the same codes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# longitudinal responses (ad-rss LongitudinalResponse, ascending severity)
LON_NONE, LON_BRAKE_MIN_CORRECT, LON_BRAKE_MIN = 0, 1, 2
# lateral responses
LAT_NONE, LAT_BRAKE_MIN = 0, 1
# evaluators (ad-rss RssStateEvaluator)
EV_NONE, EV_OPP_EGO_CORRECT, EV_OPP, EV_SAME_EGO_FRONT, EV_SAME_OTHER_FRONT, EV_LATERAL = range(6)
EV_INT_EGO_STOPS, EV_INT_OTHER_STOPS, EV_INT_EGO_FRONT, EV_INT_OTHER_FRONT, EV_INT_OVERLAP = (
    range(6, 11)
)
# the last safe intersection state (ad-rss IntersectionState)
INT_NON_PRIO_ABLE_TO_BRAKE, INT_SAFE_LON_DISTANCE, INT_NO_TIME_OVERLAP = 0, 1, 2

UNBOUNDED_MPS2 = -np.inf  # ad-rss reports -1000 m/s^2 for an unbounded minimum

EVALUATOR_TEXT = {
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
LON_RESPONSE_TEXT = ("none", "brake-min-correct", "brake-min")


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
        return EVALUATOR_TEXT[int(self.lon_evaluator[i])]

    def reason(self, i: int) -> str:
        """One line: rule, distances and the required response for object row i."""
        lon = f"lon {self.lon_current_m[i]:.1f} m vs safe {self.lon_safe_m[i]:.1f} m"
        lat = f"lat {self.lat_current_m[i]:.1f} m vs safe {self.lat_safe_m[i]:.1f} m"
        verdict = "DANGEROUS" if self.dangerous[i] else "safe"
        return (
            f"#{int(self.object_id[i])} {verdict} ({self.rule(i)}): {lon}, {lat}; "
            f"response {LON_RESPONSE_TEXT[int(self.lon_response[i])]}"
        )
