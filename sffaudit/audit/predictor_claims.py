"""SFF recomputed for a log with claimed sets from the learned predictor.

`recompute_pairs_predictor` returns what `sff_replay.recompute_pairs` returns, but every actor's
claimed set is the union over its predicted modes (`sffaudit.predictor.modes`):

- Steps: the predictor runs every `step_stride`-th row of the log (default 4 = 0.2 s, the
  predictor's label interval); one batched raster + CNN pass covers every valid actor of those
  rows. The rows in between hold the last evaluated row's pairs (a zero-order hold: their pair
  rows are copies with `step`/`t_s` of the held row) and its max rho, so per-step views and
  blame windows see every row. `step_stride=1` evaluates every row.
- Potential of a pair: the exact spacetime potential of every (mode of A, mode of B) pair,
  combined by `combine="max"` (default: the largest mode-pair overlap, a lower bound of the
  potential of the two unions and its best single-mode witness) or `"expected"` (sum of
  p_A,m p_B,n rho_mn, the potential expected under independent modes). Mode rows of the same
  actor never form a pair.
- Forces: central finite differences of that combined exact potential w.r.t. each actor's
  CURRENT (px, py, yaw, v), the predicted accelerations held fixed and rolled out again from the
  perturbed state (steps FD_STEPS); with `max` the derivative is that of the maximising mode
  pair. `grad_*` are these derivatives (d rho / d x, force = -grad).
- Margins: `sffaudit.sff.constraint_margin` with those gradients, the logged control (accel,
  steer) and the procedure control of `sff_config.procedure` (braking, lane-following steer
  for brake-along-lane). They are finite; NaN never occurs for rho > 0 rows.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pandas as pd

from sffaudit.audit.sff_replay import spec_tables
from sffaudit.errors import ConfigError
from sffaudit.log.reader import RunLog
from sffaudit.predictor.checkpoint import load_checkpoint
from sffaudit.predictor.features import KindTable, state_features
from sffaudit.predictor.modes import (
    ModeSlices,
    aabb_overlap,
    infer,
    mode_slices,
    own_slice_count,
    pair_common_slices,
)
from sffaudit.predictor.raster import build_static_layers, stop_values
from sffaudit.predictor.raster_states import rasterize_series
from sffaudit.sff import SffConfig, build_lane_table, constraint_margin
from sffaudit.sff.constraint import procedure_control
from sffaudit.sff.potential import spacetime_kernel
from sffaudit.sff.procedure import build_rows

Combine = Literal["max", "expected"]
# finite-difference half steps for (px [m], py [m], yaw [rad], v [m/s])
FD_STEPS = np.array([0.02, 0.02, 0.002, 0.02])
_RASTER_CHUNK = 2048
_PAIR_CHUNK = 50_000
GRAD_NAMES = ("px", "py", "yaw", "v")


def _slices_for(
    state: np.ndarray,
    accel: np.ndarray,
    t0: np.ndarray,
    hd: np.ndarray,
    dt_lab: float,
    config: SffConfig,
    k_count: int,
) -> ModeSlices:
    return mode_slices(
        state[:, 0], state[:, 1], state[:, 2], state[:, 3], accel, t0, hd, dt_lab, config, k_count
    )


def _kernel(
    sl: ModeSlices,
    hl: np.ndarray,
    hw: np.ndarray,
    t0: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    config: SffConfig,
) -> np.ndarray:
    """Exact rho (P,) of claim-row pairs (same instant), chunked over pairs."""
    out = np.zeros(ia.shape[0])
    for lo in range(0, ia.shape[0], _PAIR_CHUNK):
        a, b = ia[lo : lo + _PAIR_CHUNK], ib[lo : lo + _PAIR_CHUNK]
        n_common = pair_common_slices(sl.stop_t_s[a], sl.stop_t_s[b], t0[a], config)
        out[lo : lo + _PAIR_CHUNK], _ = spacetime_kernel(
            sl.cx,
            sl.cy,
            sl.cyaw,
            hl,
            hw,
            a,
            b,
            np.minimum(n_common, sl.cx.shape[1]),
            config.dt_claim_s,
        )
    return out


def _actor_pairs(
    grid: np.ndarray, x: np.ndarray, y: np.ndarray, reach: np.ndarray, config: SffConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Sample pairs (same row, i < j) within the prune radius whose reach discs overlap.
    grid (T', N) sample index or -1; x, y, reach (B,) per sample."""
    iu, ju = np.triu_indices(grid.shape[1], 1)
    out_a, out_b = [], []
    for lo in range(0, grid.shape[0], 256):
        g = grid[lo : lo + 256]
        a, b = g[:, iu], g[:, ju]
        ok = (a >= 0) & (b >= 0)
        a, b = a[ok], b[ok]
        d2 = (x[a] - x[b]) ** 2 + (y[a] - y[b]) ** 2
        keep = (d2 < (reach[a] + reach[b]) ** 2) & (d2 <= config.prune_radius_m**2)
        out_a.append(a[keep])
        out_b.append(b[keep])
    return np.concatenate(out_a), np.concatenate(out_b)


def _hold(
    pairs: pd.DataFrame,
    step_max: np.ndarray,
    eval_rows: np.ndarray,
    series_steps: np.ndarray,
    series_t: np.ndarray,
) -> tuple[pd.DataFrame, np.ndarray]:
    """Copy each evaluated row's pairs and max rho onto the rows up to the next evaluated one."""
    t_total = series_steps.shape[0]
    src = np.searchsorted(eval_rows, np.arange(t_total), side="right") - 1  # (T,) source row
    full_max = step_max[src]
    if pairs.empty or eval_rows.shape[0] == t_total:
        return pairs, full_max
    src_rows = np.searchsorted(series_steps, pairs["step"].to_numpy())
    pos = np.searchsorted(eval_rows, src_rows)
    nxt = np.append(eval_rows[1:], t_total)[pos]
    reps = nxt - src_rows
    take = np.repeat(np.arange(len(pairs)), reps)
    offset = np.arange(take.shape[0]) - np.repeat(np.cumsum(reps) - reps, reps)
    rows = src_rows[take] + offset
    held = pairs.iloc[take].reset_index(drop=True)
    held["step"] = series_steps[rows].astype(np.int64)
    held["t_s"] = series_t[rows]
    held = held.sort_values("step", kind="stable").reset_index(drop=True)
    return held, full_max


def recompute_pairs_predictor(
    log: RunLog,
    sff_config: SffConfig,
    predictor_path: str | None,
    *,
    step_stride: int = 4,
    combine: Combine = "max",
) -> tuple[pd.DataFrame, np.ndarray]:
    """Every pair-step with rho > 0 under predictor claims and the per-row max rho (T,).

    Columns as `recompute_pairs`: step, t_s, a_id, b_id, rho [m^2 s], grad_a_{px,py,yaw,v},
    grad_b_*, margin_a, margin_b [m^2], dist_m [m]. See the module docstring for the step
    subsampling, the combination over modes and the finite-difference forces."""
    if not predictor_path:
        raise ConfigError(
            "--claimed-sets predictor needs --predictor PATH (e.g. the shipped "
            "sffaudit/predictor/predictor.pt)."
        )
    if combine not in ("max", "expected"):
        raise ConfigError(f"combine is {combine!r}; use 'max' or 'expected'.")
    if sff_config.mode != "spacetime":
        raise ConfigError("Predictor claims support SffConfig.mode='spacetime' only.")
    if step_stride < 1:
        raise ConfigError("step_stride must be >= 1.")
    model, raster_cfg, _ = load_checkpoint(predictor_path)
    mcfg = model.config
    m_modes, dt_lab = mcfg.n_modes, mcfg.label_dt_s
    series, road_map = log.states, log.road_map
    eval_rows = np.arange(0, series.n_steps, step_stride)
    valid = series.valid[eval_rows]
    tt, nn = np.nonzero(valid)
    row_of, col = eval_rows[tt], nn  # (B,) series row and column of each sample
    b_count = tt.shape[0]
    kinds = KindTable.from_specs(log.meta.vehicle_specs)

    def col_of(name: str) -> np.ndarray:
        return getattr(series, name)[row_of, col]

    # one batched raster + CNN pass over every sample
    static = build_static_layers(road_map, raster_cfg)
    sv = stop_values(static, log.lights, log.light_ids)
    feats = state_features(
        col_of("kind"),
        col_of("speed"),
        col_of("accel"),
        col_of("steer"),
        col_of("length"),
        col_of("width"),
        col_of("lane"),
        col_of("flags"),
        road_map,
        kinds,
    )
    accel = np.zeros((b_count, m_modes, mcfg.horizon, 2), dtype=np.float32)
    prob = np.zeros((b_count, m_modes))
    for lo in range(0, b_count, _RASTER_CHUNK):
        sl = slice(lo, lo + _RASTER_CHUNK)
        crops = rasterize_series(static, series, row_of[sl], col[sl], sv)
        accel[sl], prob[sl] = infer(model, crops, feats[sl])

    # claim rows: sample-major, mode-minor (row = b * M + m)
    state = np.stack([col_of("x"), col_of("y"), col_of("yaw"), col_of("speed")], 1).astype(float)
    t0 = series.t_s[row_of].astype(np.float64)
    hl = 0.5 * col_of("length") + sff_config.margin_m
    hw = 0.5 * col_of("width") + sff_config.margin_m
    rep = np.repeat(np.arange(b_count), m_modes)
    k_count = own_slice_count(sff_config, mcfg.horizon, dt_lab)
    claims = _slices_for(
        state[rep],
        accel.reshape(-1, mcfg.horizon, 2),
        t0[rep],
        np.hypot(hl, hw)[rep],
        dt_lab,
        sff_config,
        k_count,
    )
    reach = claims.reach_m.reshape(b_count, m_modes).max(1)

    grid = np.full(valid.shape, -1, dtype=np.int64)
    grid[tt, nn] = np.arange(b_count)
    sa, sb = _actor_pairs(grid, state[:, 0], state[:, 1], reach, sff_config)
    # every mode pair of every actor pair, pruned by the mode claims' AABBs
    mm = np.arange(m_modes)
    qa = (sa[:, None, None] * m_modes + mm[None, :, None]).repeat(m_modes, 2).reshape(-1)
    qb = (sb[:, None, None] * m_modes + mm[None, None, :]).repeat(m_modes, 1).reshape(-1)
    qp = np.repeat(np.arange(sa.shape[0]), m_modes * m_modes)
    ok = aabb_overlap(claims.aabb, qa, qb)
    qa, qb, qp = qa[ok], qb[ok], qp[ok]
    rho_q = _kernel(claims, hl[rep], hw[rep], t0[rep], qa, qb, sff_config)
    pos = rho_q > 0
    qa, qb, qp, rho_q = qa[pos], qb[pos], qp[pos], rho_q[pos]
    w_q = prob.reshape(-1)[qa] * prob.reshape(-1)[qb]
    rho_p = np.zeros(sa.shape[0])
    if combine == "max":
        np.maximum.at(rho_p, qp, rho_q)
        # keep only each pair's maximising mode pair (first on ties) for the derivative
        order = np.lexsort((-rho_q, qp))
        first = np.ones(order.shape[0], dtype=bool)
        first[1:] = qp[order][1:] != qp[order][:-1]
        keep = order[first]
        qa, qb, qp, w_q = qa[keep], qb[keep], qp[keep], np.ones(keep.shape[0])
    else:
        np.add.at(rho_p, qp, w_q * rho_q)
    hit = np.flatnonzero(rho_p > 0)
    remap = np.full(sa.shape[0], -1)
    remap[hit] = np.arange(hit.shape[0])

    grads = _fd_grads(
        claims,
        state,
        accel,
        t0,
        hl,
        hw,
        rep,
        qa,
        qb,
        remap[qp],
        w_q,
        hit.shape[0],
        m_modes,
        dt_lab,
        sff_config,
        k_count,
    )
    pa, pb = sa[hit], sb[hit]
    margins = _margins(log, sff_config, state, col_of, grads, pa, pb)
    step_max = np.zeros(eval_rows.shape[0])
    np.maximum.at(step_max, tt[pa], rho_p[hit])
    cols: dict[str, np.ndarray] = {
        "step": series.steps[row_of[pa]].astype(np.int64),
        "t_s": series.t_s[row_of[pa]].astype(np.float64),
        "a_id": series.ids[col[pa]].astype(np.int64),
        "b_id": series.ids[col[pb]].astype(np.int64),
        "rho": rho_p[hit],
    }
    for side, g in (("a", grads[0]), ("b", grads[1])):
        for c, name in enumerate(GRAD_NAMES):
            cols[f"grad_{side}_{name}"] = g[:, c]
    cols["margin_a"], cols["margin_b"] = margins
    cols["dist_m"] = np.hypot(state[pa, 0] - state[pb, 0], state[pa, 1] - state[pb, 1])
    pairs = pd.DataFrame(cols)
    return _hold(pairs, step_max, eval_rows, series.steps, series.t_s)


def _fd_grads(
    claims: ModeSlices,
    state: np.ndarray,
    accel: np.ndarray,
    t0: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    rep: np.ndarray,
    qa: np.ndarray,
    qb: np.ndarray,
    qp: np.ndarray,
    w_q: np.ndarray,
    n_pairs: int,
    m_modes: int,
    dt_lab: float,
    config: SffConfig,
    k_count: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Central differences (n_pairs, 4) of the combined rho w.r.t. each side's current state.

    qa, qb: contributing claim rows; qp: their pair index (into the n_pairs hits); w_q weights.
    Each side's claim row is rebuilt from 8 perturbed states (same accelerations) and clipped
    against the other side's unperturbed row."""
    grads = (np.zeros((n_pairs, 4)), np.zeros((n_pairs, 4)))
    q = qa.shape[0]
    if q == 0:
        return grads
    h = accel.shape[2]
    flat_acc = accel.reshape(-1, h, 2)
    delta = np.concatenate([np.diag(FD_STEPS), -np.diag(FD_STEPS)])  # (8, 4): +h then -h
    for side, (mine, other) in enumerate(((qa, qb), (qb, qa))):
        samp = rep[mine]
        pert = (state[samp][:, None, :] + delta[None]).reshape(-1, 4)  # (Q*8, 4)
        idx = np.repeat(np.arange(q), 8)
        hd = np.hypot(hl, hw)[samp][idx]
        new = _slices_for(pert, flat_acc[mine][idx], t0[samp][idx], hd, dt_lab, config, k_count)
        # stack: perturbed rows first, then the partners' unperturbed rows
        part = other[idx]
        stacked = ModeSlices(
            cx=np.concatenate([new.cx, claims.cx[part]]),
            cy=np.concatenate([new.cy, claims.cy[part]]),
            cyaw=np.concatenate([new.cyaw, claims.cyaw[part]]),
            stop_t_s=np.concatenate([new.stop_t_s, claims.stop_t_s[part]]),
            end_t_s=np.concatenate([new.end_t_s, claims.end_t_s[part]]),
            reach_m=np.concatenate([new.reach_m, claims.reach_m[part]]),
            aabb=np.concatenate([new.aabb, claims.aabb[part]]),
            k0=np.concatenate([new.k0, claims.k0[part]]),
        )
        rows_hl = np.concatenate([hl[samp][idx], hl[rep[part]]])
        rows_hw = np.concatenate([hw[samp][idx], hw[rep[part]]])
        t_rows = np.concatenate([t0[samp][idx], t0[rep[part]]])
        n = idx.shape[0]
        rho = _kernel(
            stacked, rows_hl, rows_hw, t_rows, np.arange(n), n + np.arange(n), config
        ).reshape(q, 8)
        d = (rho[:, :4] - rho[:, 4:]) / (2 * FD_STEPS[None, :]) * w_q[:, None]
        np.add.at(grads[side], qp, d)
    return grads


def _margins(
    log: RunLog, config: SffConfig, state: np.ndarray, col_of, grads, pa, pb
) -> tuple[np.ndarray, np.ndarray]:
    """Constraint margins of both sides of each pair: logged control vs the procedure control."""
    if pa.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    series = log.states
    brake_by, wheel_by = spec_tables(log.meta.specs, series.kind[series.valid])
    used = np.unique(np.concatenate([pa, pb]))
    kind = col_of("kind")[used].astype(np.int64)
    brake = np.array([brake_by.get(int(k), 6.0) for k in kind])
    wheel = np.array([wheel_by.get(int(k), 2.8) for k in kind])
    along = config.procedure == "brake-along-lane"
    lanes = build_lane_table(log.road_map, config.lane_step_m, config.path_lanes) if along else None
    rows = build_rows(
        x=state[used, 0],
        y=state[used, 1],
        yaw=state[used, 2],
        v=state[used, 3],
        a=col_of("accel")[used].astype(float),
        length_m=col_of("length")[used].astype(float),
        width_m=col_of("width")[used].astype(float),
        lane=col_of("lane")[used],
        t0_s=np.zeros(used.shape[0]),
        reaction_s=np.full(used.shape[0], config.reaction_s),
        brake_mps2=brake,
        margin_m=config.margin_m,
        along_lane=along,
        lanes=lanes,
    )
    proc = procedure_control(rows, lanes, wheel, config.blend_m)
    control = np.stack([col_of("accel")[used], col_of("steer")[used]], 1).astype(float)
    at = np.searchsorted(used, pa), np.searchsorted(used, pb)
    out = []
    for g, i in zip(grads, at, strict=True):
        out.append(constraint_margin(g, state[used][i], control[i], proc[i], wheel[i], config.tol))
    return out[0], out[1]
