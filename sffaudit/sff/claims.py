"""Claimed sets C_A: footprints of each actor's safety procedure on the absolute time grid."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from sffaudit.errors import ConfigError, InvalidStateError
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable, as_lane_table
from sffaudit.sff.procedure import ProcedureRows, build_rows, poses

_EPS_T = 1e-9  # slack [s] when comparing slice times with stop times


def rect_corners(cx: np.ndarray, cy: np.ndarray, yaw: np.ndarray, hl: np.ndarray, hw: np.ndarray
                 ) -> np.ndarray:
    """(..., 4, 2) CCW corners of boxes centred at (cx, cy) [m] with heading yaw [rad] and
    half sizes hl, hw [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    lx = np.stack([hl, -hl, -hl, hl], axis=-1) * np.ones_like(cx)[..., None]
    ly = np.stack([hw, hw, -hw, -hw], axis=-1) * np.ones_like(cx)[..., None]
    x = cx[..., None] + c[..., None] * lx - s[..., None] * ly
    y = cy[..., None] + s[..., None] * lx + c[..., None] * ly
    return np.stack([x, y], axis=-1)


def first_slice(t0_s: Any, dt_claim_s: float) -> Any:
    """Index k0 of the first slice t_k = k * dt_claim_s at or after t0_s."""
    return np.ceil(np.asarray(t0_s) / dt_claim_s - _EPS_T).astype(np.int64)


def end_time(stop_a: Any, stop_b: Any, t0_s: Any, config: SffConfig) -> Any:
    """Last claimed instant [s] of a pair: both stopped, plus the tail, capped by the horizon."""
    both = np.maximum(stop_a, stop_b) + config.tail_s
    return np.minimum(both, np.asarray(t0_s) + config.max_horizon_s)


def n_slices(end_s: Any, k0: Any, dt_claim_s: float) -> Any:
    """Number of grid slices k0 * dt <= t_k <= end_s (>= 0)."""
    k_end = np.floor(np.asarray(end_s) / dt_claim_s + _EPS_T).astype(np.int64)
    return np.maximum(k_end - k0 + 1, 0)


@dataclass(frozen=True, eq=False)
class Claims:
    """Claimed sets of N actors at time t0_s, struct of arrays.

    t_s (K,) absolute slice times [s] (k0 * dt ... until the latest actor's stop + tail);
    center (N, K, 2) footprint centres [m]; yaw (N, K) [rad]; half_len, half_wid (N,) half sizes
    of the margin-expanded box [m]; stop_t_s (N,) absolute standstill time [s]; end_t_s (N,) the
    actor's own last claimed instant (stop + tail, capped) [s]; reach_m (N,) radius around the
    current centre holding every footprint [m]; aabb (N, 4) xmin, ymin, xmax, ymax over the
    actor's own slices [m]; ids (N,); rows: the procedure inputs; k0: index of t_s[0];
    sampled: the slices are all that is known of the claim (learned claims: the exact
    continuous-time potential does not apply, `potential` sums the grid).
    """

    t_s: np.ndarray
    center: np.ndarray
    yaw: np.ndarray
    half_len: np.ndarray
    half_wid: np.ndarray
    stop_t_s: np.ndarray
    end_t_s: np.ndarray
    reach_m: np.ndarray
    aabb: np.ndarray
    ids: np.ndarray
    rows: ProcedureRows
    k0: int
    t0_s: float
    config: SffConfig
    lanes: LaneTable | None
    sampled: bool = False

    @property
    def n(self) -> int:
        return int(self.center.shape[0])

    def own_slices(self, i: int, until_s: float | None = None) -> int:
        end = self.end_t_s[i] if until_s is None else until_s
        return int(min(n_slices(end, self.k0, self.config.dt_claim_s), self.t_s.shape[0]))

    def polygons(self, i: int, until_s: float | None = None) -> list[shapely.Polygon]:
        """Exact footprints of actor row i per slice, until its own end (or `until_s`)."""
        k = self.own_slices(i, until_s)
        c = rect_corners(
            self.center[i, :k, 0], self.center[i, :k, 1], self.yaw[i, :k],
            np.full(k, self.half_len[i]), np.full(k, self.half_wid[i]),
        )
        return list(shapely.polygons(c))

    def swept(self, i: int, until_s: float | None = None) -> BaseGeometry:
        """The set actor row i's footprint sweeps from "now" (its current box, t0) through its
        slices until its own end (or `until_s`): the union over consecutive poses of the convex
        hull of the two footprints (the spatial claimed set). Exact for brake-straight (a pure
        translation sweeps exactly that hull); along a lane a rotating box bulges past the
        hull by at most the sagitta r (1 - cos(dpsi / 2)) of its half diagonal r over the
        heading change dpsi between slices (under a millimetre at 0.1 s slices). Nothing
        tunnels: the hulls cover the path between slices, whatever the speed."""
        k = self.own_slices(i, until_s)
        r = self.rows
        cx = np.concatenate([[r.x[i]], self.center[i, :k, 0]])
        cy = np.concatenate([[r.y[i]], self.center[i, :k, 1]])
        cyaw = np.concatenate([[r.yaw[i]], self.yaw[i, :k]])
        c = rect_corners(
            cx, cy, cyaw, np.full(k + 1, self.half_len[i]), np.full(k + 1, self.half_wid[i])
        )  # (k + 1, 4, 2)
        if k == 0:
            return shapely.polygons(c[0])
        hulls = shapely.convex_hull(shapely.multipoints(np.concatenate([c[:-1], c[1:]], axis=1)))
        return shapely.union_all(hulls)


def _per_actor(value: Any, n: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    if not np.all(np.isfinite(arr)):
        raise InvalidStateError(f"claimed_sets: {name} holds a non-finite value.")
    return arr


def check_procedure_inputs(
    config: SffConfig, road_map: Any, brake_mps2: np.ndarray, reaction_s: np.ndarray
) -> None:
    if config.procedure == "brake-along-lane" and road_map is None:
        raise ConfigError(
            "SffConfig.procedure 'brake-along-lane' needs a road map; pass road_map or use "
            "procedure='brake-straight'."
        )
    if np.any(brake_mps2 <= 0):
        raise ConfigError("brake_mps2 must be > 0 for every actor (a positive deceleration).")
    if np.any(reaction_s < 0):
        raise ConfigError("reaction_s must be >= 0 for every actor.")


def procedure_rows(
    states: ActorStates, road_map: RoadMap | LaneTable | None, config: SffConfig, *,
    brake_mps2: np.ndarray, t0_s: float, reaction_s: np.ndarray | float | None = None,
    paths: Mapping[int, np.ndarray] | None = None,
) -> tuple[ProcedureRows, LaneTable | None]:
    """The procedure inputs of every actor of `states` (see `claimed_sets`)."""
    n = states.n
    lanes = as_lane_table(road_map, config.lane_step_m, config.path_lanes)
    brake = _per_actor(brake_mps2, n, "brake_mps2")
    react = _per_actor(config.reaction_s if reaction_s is None else reaction_s, n, "reaction_s")
    check_procedure_inputs(config, lanes, brake, react)
    rows = build_rows(
        x=states.x, y=states.y, yaw=states.yaw, v=states.speed, a=states.accel,
        length_m=states.length, width_m=states.width, lane=states.lane,
        t0_s=np.full(n, float(t0_s)), reaction_s=react, brake_mps2=brake,
        margin_m=config.margin_m, along_lane=config.procedure == "brake-along-lane",
        lanes=lanes, paths=paths,
    )
    return rows, lanes


def claimed_sets(
    states: ActorStates, road_map: RoadMap | LaneTable | None, config: SffConfig, *,
    brake_mps2: np.ndarray, wheelbase_m: np.ndarray, t0_s: float,
    reaction_s: np.ndarray | float | None = None, paths: Mapping[int, np.ndarray] | None = None,
) -> Claims:
    """Claimed sets of all actors in `states` at time t0_s [s].

    brake_mps2 (N,) positive braking deceleration of the procedure [m/s^2]; wheelbase_m (N,)
    [m] (used by the procedure control, kept for a uniform signature); reaction_s (N,) or scalar
    remaining reaction time [s] (default config.reaction_s; pass reaction_s - elapsed to continue
    a procedure); paths: row index -> lane sequence to follow (e.g. the ego's route). Pass a
    `LaneTable` (`build_lane_table`) instead of the `RoadMap` to skip resampling on every call.
    """
    del wheelbase_m
    rows, lanes = procedure_rows(
        states, road_map, config, brake_mps2=brake_mps2, t0_s=t0_s, reaction_s=reaction_s,
        paths=paths,
    )
    dt = config.dt_claim_s
    k0 = int(first_slice(t0_s, dt))
    own_end = np.minimum(rows.stop_t_s + config.tail_s, t0_s + config.max_horizon_s)
    k_count = int(n_slices(own_end.max(initial=t0_s), k0, dt)) if states.n else 0
    k_count = max(k_count, 1)
    t_s = (k0 + np.arange(k_count)) * dt
    tau = np.broadcast_to(t_s[None, :] - t0_s, (states.n, k_count))
    cx, cy, cyaw = poses(rows, lanes, config.blend_m, tau)
    hd = rows.half_diag_m[:, None]
    k_own = np.minimum(n_slices(own_end, k0, dt), k_count)
    live = np.arange(k_count)[None, :] < np.maximum(k_own, 1)[:, None]
    aabb = np.stack(
        [
            np.where(live, cx - hd, np.inf).min(1), np.where(live, cy - hd, np.inf).min(1),
            np.where(live, cx + hd, -np.inf).max(1), np.where(live, cy + hd, -np.inf).max(1),
        ],
        axis=1,
    )
    return Claims(
        t_s=t_s, center=np.stack([cx, cy], -1), yaw=cyaw, half_len=rows.half_len,
        half_wid=rows.half_wid, stop_t_s=rows.stop_t_s, end_t_s=own_end, reach_m=rows.reach_m,
        aabb=aabb, ids=states.id, rows=rows, k0=k0, t0_s=float(t0_s), config=config,
        lanes=lanes,
    )

