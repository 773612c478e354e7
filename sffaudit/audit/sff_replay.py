"""SFF recomputed for every step of a log: rho, forces and constraint margins for every pair,
and the ego's per-step view of them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorKind, StateSeries, VehicleSpec
from sffaudit.sff import SffConfig, audit_pairs

# Used only for kinds a log's metadata does not describe (for example imported OTHER actors).
DEFAULT_BRAKE_MPS2 = 6.0
DEFAULT_WHEELBASE_FRACTION = 0.6
DEFAULT_LENGTH_M = 4.7


def spec_tables(
    specs: Mapping[int, VehicleSpec], kinds: np.ndarray, brake: str = "max"
) -> tuple[dict[int, float], dict[int, float]]:
    """(brake_mps2_by_kind, wheelbase_m_by_kind) for every kind in `kinds`, from the run
    metadata's vehicle specs (`RunMeta.specs`); `brake` is "max" or "comfort"."""
    brake_by: dict[int, float] = {}
    wheel_by: dict[int, float] = {}
    for k in {int(x) for x in np.unique(kinds)} | {int(ActorKind.OTHER)}:
        spec = specs.get(k)
        if spec is not None:
            brake_by[k] = float(spec.max_brake_mps2 if brake == "max" else spec.comfort_brake_mps2)
            wheel_by[k] = float(spec.wheelbase_m)
        else:
            brake_by[k] = DEFAULT_BRAKE_MPS2
            wheel_by[k] = DEFAULT_WHEELBASE_FRACTION * DEFAULT_LENGTH_M
    return brake_by, wheel_by


def recompute_pairs(
    series: StateSeries,
    road_map: RoadMap,
    specs: Mapping[int, VehicleSpec],
    config: SffConfig,
) -> tuple[pd.DataFrame, np.ndarray, dict[str, int]]:
    """Every pair-step with rho > 0 (with forces and margins), the per-row max rho (T,) and the
    pruning counts (`AuditPairs.pruning`); specs: the log's vehicle specs by kind
    (`RunMeta.specs`)."""
    brake_by, wheel_by = spec_tables(specs, series.kind[series.valid])
    res = audit_pairs(
        series,
        road_map,
        config,
        brake_mps2_by_kind=brake_by,
        wheelbase_by_kind=wheel_by,
        with_force=True,
    )
    pairs = pd.DataFrame(res.columns)
    row_of = np.searchsorted(series.steps, pairs["step"].to_numpy())
    pairs.insert(1, "t_s", series.t_s[row_of])
    return pairs, res.step_max_rho, dict(res.pruning)


def mark_violations(
    pairs: pd.DataFrame, series: StateSeries, margin_tol: float, rise_tol: float | None
) -> pd.DataFrame:
    """`pairs` with `rho_next` (the pair's rho at the next row of the series [m^2 s]: 0 when
    both actors are still there and the pair has no row, NaN when one is gone or at the last
    row), `rho_rise` = rho_next - rho, and `violation_a` / `violation_b`.

    Actor a (b) violates its constraint against b (a) on the rows of an EPISODE (consecutive
    rows of the pair with margin < -margin_tol [m^2]) in which the exact potential rose, at
    some row, by more than rise_tol [m^2 s] * (1 + rho). Under exact execution of both
    procedures the exact potential cannot rise, so a flagged violation is never a quadrature
    artefact; an episode is judged as a whole, so a rise at some of its rows does not split
    one violation into many. rise_tol None: the margin alone decides (claims whose potential is
    not exact, e.g. the predictor's)."""
    out = pairs.copy(deep=False)  # copy-on-write: the new columns never copy the old ones
    n = len(out)
    rho = out["rho"].to_numpy(dtype=np.float64)
    rows = np.searchsorted(series.steps, out["step"].to_numpy()).astype(np.int64)
    a_id = out["a_id"].to_numpy(dtype=np.int64)
    b_id = out["b_id"].to_numpy(dtype=np.int64)
    rho_next = np.full(n, np.nan)
    if n:
        ca = np.searchsorted(series.ids, a_id)
        cb = np.searchsorted(series.ids, b_id)
        # one int64 key per pair-row, (pair, row) in lexicographic order: row + 1 is key + 1
        key = (ca * np.int64(series.n_actors) + cb) * np.int64(series.n_steps + 1) + rows
        order_key = np.argsort(key, kind="stable")
        sorted_key = key[order_key]
        at = np.minimum(np.searchsorted(sorted_key, key + 1), n - 1)
        hit = sorted_key[at] == key + 1
        found = np.where(hit, rho[order_key[at]], 0.0)
        r1 = np.minimum(rows + 1, series.n_steps - 1)
        both = (rows + 1 < series.n_steps) & series.valid[r1, ca] & series.valid[r1, cb]
        rho_next = np.where(both, found, np.nan)
    out["rho_next"] = rho_next
    out["rho_rise"] = rho_next - rho
    if rise_tol is None:
        rose = np.ones(n, dtype=bool)
    else:
        rose = np.nan_to_num(out["rho_rise"].to_numpy(), nan=-np.inf) > rise_tol * (1.0 + rho)
    order = np.lexsort((rows, b_id, a_id))
    for side in ("a", "b"):
        margin = out[f"margin_{side}"].to_numpy(dtype=np.float64)
        bad = np.nan_to_num(margin, nan=np.inf) < -margin_tol
        # episodes: runs of bad rows, consecutive in time, of one pair
        o_bad, o_rows = bad[order], rows[order]
        same = np.zeros(n, dtype=bool)
        same[1:] = (
            (a_id[order][1:] == a_id[order][:-1])
            & (b_id[order][1:] == b_id[order][:-1])
            & (o_rows[1:] == o_rows[:-1] + 1)
            & o_bad[:-1]
        )
        episode = np.cumsum(~same)
        confirmed = np.zeros(int(episode.max()) + 1 if n else 1, dtype=bool)
        np.logical_or.at(confirmed, episode, o_bad & rose[order])
        flag = np.zeros(n, dtype=bool)
        flag[order] = o_bad & confirmed[episode]
        out[f"violation_{side}"] = flag
    return out


def ego_view(
    pairs: pd.DataFrame, series: StateSeries, ego_id: int
) -> pd.DataFrame:
    """Per row of the series: the ego's max rho and the actor behind it, its force, the ego's
    minimum constraint margin and whether it violated the constraint against any actor (the
    `violation_a` / `violation_b` columns of `mark_violations`)."""
    T = series.n_steps
    out = {
        "ego_max_rho": np.zeros(T),
        "ego_rho_actor": np.full(T, -1, dtype=np.int64),
        "ego_force_px": np.zeros(T),
        "ego_force_py": np.zeros(T),
        "ego_min_margin": np.full(T, np.inf),
        "ego_violation": np.zeros(T, dtype=bool),
        "n_pairs": np.zeros(T, dtype=np.int64),
    }
    if not pairs.empty:
        rows_all = np.searchsorted(series.steps, pairs["step"].to_numpy())
        np.add.at(out["n_pairs"], rows_all, 1)
    if ego_id < 0 or pairs.empty:
        out["ego_min_margin"][:] = np.nan
        return pd.DataFrame(out)
    is_a = pairs["a_id"].to_numpy() == ego_id
    is_b = pairs["b_id"].to_numpy() == ego_id
    sel = is_a | is_b
    if not sel.any():
        out["ego_min_margin"][:] = np.nan
        return pd.DataFrame(out)
    p = pairs[sel]
    a_side = is_a[sel]
    other = np.where(a_side, p["b_id"], p["a_id"])
    margin = np.where(a_side, p["margin_a"], p["margin_b"])
    violated = np.where(a_side, p["violation_a"], p["violation_b"]).astype(bool)
    fx = -np.where(a_side, p["grad_a_px"], p["grad_b_px"])
    fy = -np.where(a_side, p["grad_a_py"], p["grad_b_py"])
    rows = np.searchsorted(series.steps, p["step"].to_numpy())
    rho = p["rho"].to_numpy()
    # Highest rho per row: sort by (row, rho) and keep each row's last entry.
    order = np.lexsort((rho, rows))
    last = np.ones(order.size, dtype=bool)
    last[:-1] = rows[order][1:] != rows[order][:-1]
    best = order[last]
    r = rows[best]
    out["ego_max_rho"][r] = rho[best]
    out["ego_rho_actor"][r] = other[best]
    out["ego_force_px"][r] = fx[best]
    out["ego_force_py"][r] = fy[best]
    np.minimum.at(out["ego_min_margin"], rows, np.nan_to_num(margin, nan=np.inf))
    np.logical_or.at(out["ego_violation"], rows, violated)
    out["ego_min_margin"][~np.isfinite(out["ego_min_margin"])] = np.nan
    return pd.DataFrame(out)


def future_lanes(
    series: StateSeries, road_map: RoadMap, col: int, row: int, max_lanes: int = 8
) -> np.ndarray:
    """The lanes actor `col` drives from `row` on, in order, as far as each is a successor of
    the one before (a lane change ends the path, as it does for the policy's route path)."""
    lanes = series.lane[row:, col][series.valid[row:, col]]
    lanes = lanes[lanes >= 0]
    if lanes.size == 0:
        return np.zeros(0, dtype=np.int32)
    change = np.ones(lanes.size, dtype=bool)
    change[1:] = lanes[1:] != lanes[:-1]
    seq = lanes[change][: max_lanes + 1]
    keep = 1
    while keep < seq.size and seq[keep] in road_map.successors(int(seq[keep - 1])):
        keep += 1
    return seq[:keep].astype(np.int32)


def policy_rho_at(
    log: Any, ego_col: int, rows: np.ndarray, other_ids: np.ndarray, params: Mapping[str, Any]
) -> np.ndarray:
    """rho between the ego and `other_ids[i]` at log row `rows[i]`, recomputed with the SFF
    policy's own parameters (`policy_params`: "sff" SffConfig fields, "ego_reaction_s",
    "other_reaction_s", "brake"), the ego holding the recorded decision's acceleration during
    its reaction time and following the lanes it actually drove next. (M,) [m^2 s]."""
    from sffaudit.sff import build_lane_table, ego_rho_for_accels

    series = log.states
    config = SffConfig(**dict(params["sff"]))
    lanes = build_lane_table(log.road_map, config.lane_step_m, config.path_lanes)
    brake_by, _ = spec_tables(
        log.meta.specs, series.kind[series.valid], brake=str(params.get("brake", "max"))
    )
    dec = log.decisions.drop_duplicates("step", keep="last").set_index("step")
    out = np.full(rows.shape[0], np.nan)
    for i, (row, other) in enumerate(zip(rows, other_ids, strict=True)):
        states = series.at(int(row))
        ego_row = states.index_of(int(series.ids[ego_col]))
        j = states.index_of(int(other))
        if ego_row < 0 or j < 0:
            continue
        react = np.full(states.n, float(params.get("other_reaction_s", config.reaction_s)))
        react[ego_row] = float(params.get("ego_reaction_s", config.reaction_s))
        brake = np.array([brake_by[int(k)] for k in states.kind])
        if "ego_brake" in params:
            ego_brake_by, _ = spec_tables(
                log.meta.specs, states.kind, brake=str(params["ego_brake"])
            )
            brake[ego_row] = ego_brake_by[int(states.kind[ego_row])]
        accel = float(dec.loc[int(series.steps[row]), "accel_mps2"])
        rho = ego_rho_for_accels(
            states,
            lanes,
            config,
            ego_row=ego_row,
            accels_mps2=np.array([accel]),
            brake_mps2=brake,
            t0_s=float(series.t_s[row]),
            reaction_s=react,
            ego_path=future_lanes(series, log.road_map, ego_col, int(row), config.path_lanes),
        )
        out[i] = rho[0, j]
    return out
