"""Batched-over-steps potentials and forces for the offline audit.

`audit_pairs` runs the numba kernels (`sff.kernels`: row frames, per-step broad phase on the
sound reach bound, the potential in continuous time (`kernels.exact`) or on the slice grid
(`kernels.potential.pair_rho`), smooth slice selection) and the forward-mode gradient of the
smooth potential (`smooth.smooth_grads`) for the pair-steps with rho > 0.

Pruning is sound, never by a radius: a pair-step is skipped only when the centres are farther
apart than both reach radii (stopping arc length + twice the lateral offset + half diagonal,
`kernels.claims.rows_core`) plus `REACH_SLACK_M` each, so no footprint of one claim can meet one
of the other; the exact kernel then skips, without clipping, the pairs whose continuous-time
reach bound over the window proves the same. `AuditPairs.pruning` counts both.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sffaudit.errors import ConfigError, LogFormatError
from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import StateSeries
from sffaudit.sff.claims import check_procedure_inputs, end_time, first_slice, n_slices
from sffaudit.sff.config import SffConfig
from sffaudit.sff.constraint import constraint_margin, procedure_control
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import cannot_meet, exact_pair_rho
from sffaudit.sff.kernels.pairs import REACH_SLACK_M, broad_phase
from sffaudit.sff.kernels.potential import pair_rho
from sffaudit.sff.lanes import LaneTable, as_lane_table
from sffaudit.sff.procedure import ProcedureRows, build_rows
from sffaudit.sff.smooth import smooth_grads

_FORCE_CHUNK = 4096
MAX_POSITIVE_PAIR_STEPS = 200_000
"""At most this many pair-steps with rho > 0 per log: each becomes a row of the pairs table
(forces, margins) at about 400 B through the audit and its report, so the bound keeps an audit
under 500 MB (382,500 of them peaked at 542-554 MB in a fresh install). A 5000-step town run
has a few thousand (4,073 for autopilot, seed 123, high), the SUMO fixture 287. A log over it
is refused (`LogFormatError`) before the forces."""


@dataclass(frozen=True)
class AuditPairs:
    """Pair-steps with rho > 0 and per-step maxima.

    columns: flat (R,) arrays `step`, `a_id`, `b_id`, `rho` [m^2 s], `grad_a_px`, `grad_a_py`,
    `grad_a_yaw`, `grad_a_v` (and `grad_b_*`) d rho_eps / d x, `margin_a`, `margin_b` [m^2]
    (NaN without forces), `dist_m` centre distance; `step_max_rho` (T,) max rho per step of
    `steps` (T,), `n_candidates` pair-steps that passed the broad phase; `pruning` counts of
    pair-steps: `pair_steps` (every pair of valid actors at every step), `pruned_reach_discs`
    (centres farther apart than both reach radii), `pruned_reach_window` (the exact kernel's
    continuous-time reach bound), `evaluated` (integrated), `positive` (rho > 0).
    """

    columns: dict[str, np.ndarray]
    steps: np.ndarray
    step_max_rho: np.ndarray
    n_candidates: int
    pruning: dict[str, int]


def _by_kind(table: Mapping[int, float], kind: np.ndarray, name: str) -> np.ndarray:
    kinds = np.unique(kind)
    missing = [int(k) for k in kinds if int(k) not in table]
    if missing:
        raise ConfigError(f"audit_pairs: {name} has no entry for actor kinds {missing}.")
    lut = np.zeros(int(kinds.max()) + 1 if kinds.size else 1)
    for k in kinds:
        lut[int(k)] = float(table[int(k)])
    return lut[kind]


def audit_pairs(
    series: StateSeries, road_map: RoadMap | LaneTable | None, config: SffConfig, *,
    brake_mps2_by_kind: Mapping[int, float], wheelbase_by_kind: Mapping[int, float],
    steps: slice | None = None, with_force: bool = True,
) -> AuditPairs:
    """rho for every pair of valid actors at every step (spacetime mode; pruned only by the
    sound reach bound), forces and constraint margins for the pair-steps with rho > 0. Reaction
    time config.reaction_s for everyone; the log's accel/steer are each actor's control u."""
    return _audit(series, road_map, config, brake_mps2_by_kind, wheelbase_by_kind, steps,
                  with_force)


def _audit(
    series: StateSeries, road_map: RoadMap | LaneTable | None, config: SffConfig,
    brake_mps2_by_kind: Mapping[int, float], wheelbase_by_kind: Mapping[int, float],
    steps: slice | None, with_force: bool,
) -> AuditPairs:
    if config.mode != "spacetime":
        raise ConfigError("audit_pairs supports SffConfig.mode='spacetime' only.")
    rows_t = np.arange(series.n_steps)[steps if steps is not None else slice(None)]
    lanes = as_lane_table(road_map, config.lane_step_m, config.path_lanes)
    valid = series.valid[rows_t]
    tt, nn = np.nonzero(valid)
    step_row, col = rows_t[tt], nn
    kind = series.kind[step_row, col].astype(np.int64)
    brake = _by_kind(brake_mps2_by_kind, kind, "brake_mps2_by_kind")
    wheelbase = _by_kind(wheelbase_by_kind, kind, "wheelbase_by_kind")
    react = np.full(tt.shape[0], config.reaction_s)
    check_procedure_inputs(config, lanes, brake, react)

    def col_of(name: str) -> np.ndarray:
        return getattr(series, name)[step_row, col].astype(np.float64)

    rows = build_rows(
        x=col_of("x"), y=col_of("y"), yaw=col_of("yaw"), v=col_of("speed"), a=col_of("accel"),
        length_m=col_of("length"), width_m=col_of("width"), lane=series.lane[step_row, col],
        t0_s=series.t_s[step_row].astype(np.float64), reaction_s=react, brake_mps2=brake,
        margin_m=config.margin_m, along_lane=config.procedure == "brake-along-lane",
        lanes=lanes,
    )
    grid = np.full(valid.shape, -1, dtype=np.int64)
    grid[tt, nn] = np.arange(tt.shape[0])
    # Sound broad phase: reach discs (padded by the frames' slack), no radius.
    ra, rb = broad_phase(grid, rows.x, rows.y, rows.reach_m + REACH_SLACK_M, np.inf)
    rho, n_window = _potential(rows, lanes, config, ra, rb)
    n_valid = valid.sum(axis=1).astype(np.int64)
    pair_steps = int((n_valid * (n_valid - 1) // 2).sum())
    hit = rho > 0
    n_positive = int(np.count_nonzero(hit))
    if n_positive > MAX_POSITIVE_PAIR_STEPS:
        raise LogFormatError(
            f"{n_positive:,} pair-steps with a positive safety potential (more than "
            f"{MAX_POSITIVE_PAIR_STEPS:,}): vehicles crowded together for long, more than an "
            "audit of bounded memory can tabulate"
        )
    pruning = {
        "pair_steps": pair_steps,
        "pruned_reach_discs": pair_steps - int(ra.shape[0]),
        "pruned_reach_window": n_window,
        "evaluated": int(ra.shape[0]) - n_window,
        "positive": n_positive,
    }
    ra, rb, rho = ra[hit], rb[hit], rho[hit]
    ga = np.full((ra.shape[0], 4), np.nan)
    gb = np.full((ra.shape[0], 4), np.nan)
    margin_a = np.full(ra.shape[0], np.nan)
    margin_b = np.full(ra.shape[0], np.nan)
    if with_force and ra.shape[0]:
        for lo in range(0, ra.shape[0], _FORCE_CHUNK):
            sl = slice(lo, lo + _FORCE_CHUNK)
            _, ga[sl], gb[sl] = smooth_grads(rows, lanes, config, ra[sl], rb[sl])
        control = np.stack([col_of("accel"), col_of("steer")], 1)
        proc = procedure_control(rows, lanes, wheelbase, config.blend_m)
        state = np.stack([rows.x, rows.y, rows.yaw, rows.v], 1)
        wb, tol = wheelbase, config.tol
        margin_a = constraint_margin(ga, state[ra], control[ra], proc[ra], wb[ra], tol)
        margin_b = constraint_margin(gb, state[rb], control[rb], proc[rb], wb[rb], tol)
    step_max = np.zeros(rows_t.shape[0])
    np.maximum.at(step_max, tt[ra], rho)
    cols = {
        "step": series.steps[step_row[ra]].astype(np.int64),
        "a_id": series.ids[col[ra]].astype(np.int64),
        "b_id": series.ids[col[rb]].astype(np.int64),
        "rho": rho,
    }
    for side, g in (("a", ga), ("b", gb)):
        for c, name in enumerate(("px", "py", "yaw", "v")):
            cols[f"grad_{side}_{name}"] = g[:, c]
    cols["margin_a"], cols["margin_b"] = margin_a, margin_b
    cols["dist_m"] = np.hypot(rows.x[ra] - rows.x[rb], rows.y[ra] - rows.y[rb])
    return AuditPairs(cols, series.steps[rows_t], step_max, int(hit.shape[0]), pruning)


def _potential(rows: ProcedureRows, lanes: LaneTable | None, config: SffConfig, ra: np.ndarray,
               rb: np.ndarray) -> tuple[np.ndarray, int]:
    """Spacetime rho (P,) [m^2 s] of row pairs (possibly at different steps) over the absolute
    window [t0, t_end) (`claims.end_time`), and how many pairs the window's reach bound skipped
    (0 on the grid). integration "exact": continuous time (`kernels.exact`); "grid": the sum
    over the absolute slices k * dt_claim_s (poses only for each pair's own slices)."""
    if ra.shape[0] == 0:
        return np.zeros(0), 0
    t0 = rows.t0_s[ra]
    end = end_time(rows.stop_t_s[ra], rows.stop_t_s[rb], t0, config)
    kr, lt = rows.kernel_rows, lane_args(lanes)
    if config.integration == "exact":
        skipped = int(cannot_meet(kr, lt, ra, rb, t0, end, config.blend_m).sum())
        rho, _ = exact_pair_rho(kr, lt, ra, rb, t0, end, config.blend_m, config.quad_rel_tol)
        return rho, skipped
    dt = config.dt_claim_s
    k0 = first_slice(t0, dt)
    count = n_slices(end, k0, dt)
    return pair_rho(kr, lt, ra, rb, k0, count, config.blend_m, dt)[0], 0
