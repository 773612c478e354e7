"""Criticality measures of any pair of oriented boxes, box to box, vectorised over pair-steps.

Every measure takes two (K, 7) float arrays `a`, `b`, one row per pair-step, columns
`BOX_COLUMNS` = x, y [m] (box centre), yaw [rad], speed [m/s] and accel [m/s^2] along the
heading, length, width [m]; K may be T steps of one pair or any stack of pairs and steps. All run
in one compiled loop (`criticality_kernels`), no Python loop over pairs. The motion model: each
box keeps its heading and moves along it (`criticality_kernels`: a braking box stops and stays,
it never reverses). Contact means the two rectangles overlap (touching included), found exactly
by the separating-axis test as a function of time, so crossing, oblique and head-on geometry is
seen as well as following.

- `ttc_cv`: time to collision under constant velocity [s]: the first t >= 0 at which the boxes
  touch when both keep speed and heading (accel taken as 0); 0 if they overlap now; inf if not
  within horizon_s.
- `ttc_ca`: time to collision under constant acceleration [s]: as ttc_cv with each box holding
  its current longitudinal acceleration (a braking box until standstill).
- `time_headway`: time headway of A to B [s]: the time A, keeping its speed and heading, needs
  to touch B's box where B is now (B frozen at its current pose); for A following B in one lane
  this is the bumper gap over A's speed. inf if A never reaches B's present box within horizon_s.
- `required_deceleration`: deceleration required to avoid the collision (DRAC) [m/s^2]: the
  smallest constant deceleration which, applied by A from now until standstill, keeps A's box
  from ever touching B's box moving at constant velocity. 0 if they do not meet at constant
  velocity; inf if braking cannot avoid the contact. For A following B on a straight lane it is
  the classic (v_A - v_B)^2 / (2 gap) (and v_A^2 / (2 gap) behind a standing B).

Post-encroachment time at junction conflict zones is in `sffaudit.metrics.pet`.
"""

from __future__ import annotations

import numpy as np

from sffaudit.log.types import StateSeries
from sffaudit.metrics.criticality_kernels import (
    MODE_CA,
    MODE_CV,
    MODE_THW,
    first_contact_many,
    first_contact_vs_all,
    required_decel_many,
)

BOX_COLUMNS = ("x", "y", "yaw", "speed", "accel", "length", "width")
_SPEED, _ACCEL = 3, 4
DRAC_MAX_MPS2 = 100.0  # braking beyond this counts as "cannot avoid" (inf)
DRAC_TOL_MPS2 = 1e-4  # bisection tolerance of the required deceleration


def _rows(a: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=np.float64)
    if out.ndim != 2 or out.shape[1] != len(BOX_COLUMNS):
        raise ValueError(f"box rows must be (K, {len(BOX_COLUMNS)}) {BOX_COLUMNS}, got {a.shape}")
    return out


def box_rows(series: StateSeries, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(K, 7) `BOX_COLUMNS` of actor column cols[k] at series row rows[k] (both (K,) int)."""
    out = np.empty((rows.size, len(BOX_COLUMNS)))
    for i, c in enumerate(BOX_COLUMNS):
        out[:, i] = getattr(series, c)[rows, cols]
    return out


def _with(a: np.ndarray, speed: float | None = None, accel: float | None = None) -> np.ndarray:
    out = _rows(a).copy()
    if speed is not None:
        out[:, _SPEED] = speed
    if accel is not None:
        out[:, _ACCEL] = accel
    return out


def ttc_cv(a: np.ndarray, b: np.ndarray, horizon_s: float = 10.0) -> np.ndarray:
    """Time to collision under constant velocity, (K,) [s] (module docstring)."""
    return first_contact_many(_with(a, accel=0.0), _with(b, accel=0.0), float(horizon_s))


def ttc_ca(a: np.ndarray, b: np.ndarray, horizon_s: float = 10.0) -> np.ndarray:
    """Time to collision under constant acceleration, (K,) [s] (module docstring)."""
    return first_contact_many(_rows(a), _rows(b), float(horizon_s))


def time_headway(a: np.ndarray, b: np.ndarray, horizon_s: float = 10.0) -> np.ndarray:
    """Time headway of A to B's present box, (K,) [s] (module docstring)."""
    return first_contact_many(_with(a, accel=0.0), _with(b, speed=0.0, accel=0.0), float(horizon_s))


def required_deceleration(
    a: np.ndarray,
    b: np.ndarray,
    max_decel_mps2: float = DRAC_MAX_MPS2,
    tol_mps2: float = DRAC_TOL_MPS2,
) -> np.ndarray:
    """Deceleration A requires to avoid B (DRAC), (K,) [m/s^2] >= 0 (module docstring)."""
    return required_decel_many(_rows(a), _rows(b), float(max_decel_mps2), float(tol_mps2))


def ego_criticality(
    series: StateSeries, ego_col: int, horizon_s: float = 10.0
) -> dict[str, np.ndarray]:
    """Per-step criticality of the ego against every other valid actor, (T,) each.

    min_ttc_s / ttc_actor: the smallest `ttc_cv` over actors and who; min_ttc_ca_s /
    ttc_ca_actor: the same for `ttc_ca`; min_thw_s / thw_actor: the smallest `time_headway` of
    the ego to any actor; drac_mps2: `required_deceleration` of the ego with respect to
    ttc_actor (0 where no actor is on a constant-velocity collision course within horizon_s,
    inf where braking cannot avoid it). Actor ids are -1 where the measure is inf.
    """
    args = [np.ascontiguousarray(getattr(series, c), dtype=np.float64) for c in BOX_COLUMNS]
    valid = np.ascontiguousarray(series.valid, dtype=np.bool_)
    out: dict[str, np.ndarray] = {}
    ttc_col = np.full(series.n_steps, -1, dtype=np.int64)
    for name, mode in (("ttc", MODE_CV), ("ttc_ca", MODE_CA), ("thw", MODE_THW)):
        best, col = first_contact_vs_all(*args, valid, ego_col, mode, float(horizon_s))
        out[f"min_{name}_s"] = best
        out[f"{name}_actor"] = np.where(col >= 0, series.ids[np.maximum(col, 0)], -1)
        if name == "ttc":
            ttc_col = col
    drac = np.zeros(series.n_steps)
    hit = np.flatnonzero(ttc_col >= 0)
    if hit.size:
        drac[hit] = required_deceleration(
            box_rows(series, hit, np.full(hit.size, ego_col)), box_rows(series, hit, ttc_col[hit])
        )
    out["drac_mps2"] = drac
    return out
