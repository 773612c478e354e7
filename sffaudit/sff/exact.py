"""The exact safety potential of two boxes, through the audit's own path.

`box_pair_potential(a, b, ...)` builds the two procedure rows with `procedure.build_rows` (as
`audit.audit_pairs` does, t0 = 0), takes the audit's horizon rule (`claims.end_time`) and
integrates with `kernels.exact.exact_pair_rho` (spacetime) or intersects the swept sets
(spatial).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely

from sffaudit.errors import ConfigError
from sffaudit.sff.claims import end_time, rect_corners
from sffaudit.sff.config import SffConfig
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
from sffaudit.sff.procedure import ProcedureRows, build_rows
from sffaudit.sff.profile import distance

BOX_KEYS = ("x_m", "y_m", "yaw_rad", "v_mps", "length_m", "width_m", "brake_mps2")
REL_TOL = 1e-9  # along-lane rule's tolerance (unused here: brake-straight is exact)


def _box(box: Any, name: str) -> dict[str, float]:
    """Validated floats of one box mapping (ConfigError naming the key otherwise)."""
    if not isinstance(box, Mapping):
        raise ConfigError(f"box_pair_potential: box {name} must be a mapping with keys "
                          f"{', '.join(BOX_KEYS)}.")
    out = {}
    for key in (*BOX_KEYS, "accel_mps2"):
        if key not in box:
            if key == "accel_mps2":
                out[key] = 0.0
                continue
            raise ConfigError(f"box_pair_potential: box {name} has no key {key!r}.")
        try:
            value = float(box[key])
        except (TypeError, ValueError):
            raise ConfigError(
                f"box_pair_potential: box {name}[{key!r}] is {box[key]!r}; give a number."
            ) from None
        if not math.isfinite(value):
            raise ConfigError(f"box_pair_potential: box {name}[{key!r}] is {value}; give a "
                              "finite number.")
        out[key] = value
    for key in ("length_m", "width_m"):
        if out[key] < 0:
            raise ConfigError(f"box_pair_potential: box {name}[{key!r}] is {out[key]}; give a "
                              "size >= 0.")
    if out["brake_mps2"] <= 0:
        raise ConfigError(f"box_pair_potential: box {name}['brake_mps2'] is "
                          f"{out['brake_mps2']}; give a deceleration > 0.")
    return out


def box_rows(
    a: Mapping[str, float], b: Mapping[str, float], config: SffConfig
) -> ProcedureRows:
    """The audit's brake-straight procedure rows (M = 2, t0 = 0) of two validated boxes."""
    ba, bb = _box(a, "a"), _box(b, "b")

    def col(key: str) -> np.ndarray:
        return np.array([ba[key], bb[key]], dtype=np.float64)

    return build_rows(
        x=col("x_m"), y=col("y_m"), yaw=col("yaw_rad"), v=col("v_mps"), a=col("accel_mps2"),
        length_m=col("length_m"), width_m=col("width_m"), lane=np.zeros(2, np.int64),
        t0_s=np.zeros(2), reaction_s=np.full(2, config.reaction_s),
        brake_mps2=col("brake_mps2"), margin_m=config.margin_m, along_lane=False, lanes=None,
    )


def box_pair_potential(
    a: Mapping[str, float], b: Mapping[str, float], *, procedure: str = "brake-straight",
    mode: str = "spacetime", reaction_s: float = 0.0, margin_m: float = 0.0,
    tail_s: float = 1.0,
) -> float:
    """Exact SFF safety potential rho_AB of two boxes, as the audit computes it.

    a, b: mappings with x_m, y_m [m] (box centre, world frame), yaw_rad [rad] (heading,
    counter-clockwise from +x), v_mps [m/s] (clipped at 0, as the audit does), length_m,
    width_m [m] (>= 0), brake_mps2 [m/s^2] (> 0) and optionally accel_mps2 [m/s^2] (held during
    the reaction time, default 0). Each actor executes `brake-straight` from t0 = 0: hold the
    heading, keep accel_mps2 for reaction_s [s] (or until v = 0 if it is negative), then brake
    at brake_mps2 until standstill. Its footprint is the box grown by margin_m [m] on each side.

    Horizon (the audit's rule, `claims.end_time`): t_end = min(max(stop_a, stop_b) + tail_s,
    t0 + SffConfig.max_horizon_s) with stop_* the absolute standstill times and the default
    max_horizon_s = 10 s.

    mode "spacetime": rho = integral over t in [t0, t_end) of area(A(t) cap B(t)) dt [m^2 s]
    (exact, `kernels.exact.exact_pair_rho`). mode "spatial": rho = area(S_A cap S_B) [m^2], S_X
    the set swept by X's footprint over the window: a pure translation along the heading with a
    non-decreasing arc length sweeps exactly the convex hull of the start box and the box at
    t_end (at its stop pose unless the horizon cap binds). procedure "brake-along-lane" needs a
    road map (ConfigError). Bad inputs raise ConfigError naming the key.
    """
    if procedure == "brake-along-lane":
        raise ConfigError("box_pair_potential: procedure 'brake-along-lane' needs a road map; "
                          "use procedure='brake-straight' or audit_pairs with a road map.")
    config = SffConfig(procedure=procedure, mode=mode, reaction_s=reaction_s,
                       margin_m=margin_m, tail_s=tail_s)  # type: ignore[arg-type]
    rows = box_rows(a, b, config)
    t_end = float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, config))
    if config.mode == "spatial":
        return swept_intersection_area(rows, t_end)
    rho, _ = exact_pair_rho(
        rows.kernel_rows, lane_args(None), np.array([0], np.int64), np.array([1], np.int64),
        np.zeros(1), np.array([t_end]), config.blend_m, REL_TOL,
    )
    return float(rho[0])


def swept_intersection_area(rows: ProcedureRows, t_end_s: float) -> float:
    """area(S_0 cap S_1) [m^2] of two brake-straight rows, S_i the convex hull of row i's
    footprint at its t0 and at t_end_s [s] (shapely, exact up to rounding)."""
    sigma = distance(rows.v, rows.a, rows.reaction_s, rows.brake_mps2, t_end_s - rows.t0_s)
    start = rect_corners(rows.x, rows.y, rows.yaw, rows.half_len, rows.half_wid)
    stop = rect_corners(rows.x + sigma * np.cos(rows.yaw), rows.y + sigma * np.sin(rows.yaw),
                        rows.yaw, rows.half_len, rows.half_wid)
    pts = np.concatenate([start, stop], axis=1)  # (2, 8, 2)
    hulls = shapely.convex_hull(shapely.multipoints(pts))
    return float(shapely.area(shapely.intersection(hulls[0], hulls[1])))
