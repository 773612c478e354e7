"""Replay RSS over a whole log at once: one row per log row with the verdict about the ego.

The same world model and check as the `rss` policy (`sffaudit.rss.world`, `sffaudit.rss.check`)
run batched over every (step, object) pair within `range_m` of the ego: the world model, the
safe distances and the per-object verdicts do not depend on history, so they are computed for
all object-steps in a few kernel calls; only the history-dependent response (the last state
before the danger threshold, per object) runs sequentially, in one numba loop over the rows.

The ego's frame per step (the route the `rss` policy recorded, else the lanes the ego drove
next; beyond it, and after a lane change, which is not a successor, the straightest successor,
as in the policy) and each actor's previous lane come from `sffaudit.audit.rss_routes`, so a
log of the `rss` policy replays in the frames the policy checked in.

`replay_rss_stepwise` is the plain step-by-step reference (`RssChecker` per step); the tests
check that both agree exactly.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from sffaudit.audit.rss_routes import (
    ego_lanes,
    frame_of_rows,
    lanes_before,
    recorded_routes,
    routes_ahead,
)
from sffaudit.log.reader import RunLog
from sffaudit.log.types import TrafficLights
from sffaudit.rss import constellation as cs
from sffaudit.rss import kernels as kn
from sffaudit.rss.check import RssChecker, binding_rows, verdicts
from sffaudit.rss.dynamics import (
    RssDynamics,
    dynamics_vector,
    ego_vehicle_dynamics,
    other_vehicle_dynamics,
    standing_dynamics_matrix,
)
from sffaudit.rss.frames import WorldCache
from sffaudit.rss.result import EVALUATOR_TEXT, LON_BRAKE_MIN, LON_BRAKE_MIN_CORRECT
from sffaudit.rss.world import (
    EgoSteps,
    ObjectRows,
    build_constellations,
    constellation_batch,
)

NO_OBJECT_RULE = "no relevant object"
COLUMNS = (
    "rss_valid",
    "rss_dangerous",
    "rss_actor",
    "rss_lon_safe_m",
    "rss_lon_current_m",
    "rss_lat_safe_m",
    "rss_lat_current_m",
    "rss_rule",
    "rss_accel_max_mps2",
    "rss_accel_min_mps2",
    "rss_dangerous_ids",
)
def _empty_frame(T: int) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "rss_valid": np.zeros(T, bool),
            "rss_dangerous": np.zeros(T, bool),
            "rss_actor": np.full(T, -1, np.int64),
            "rss_lon_safe_m": np.full(T, np.nan),
            "rss_lon_current_m": np.full(T, np.nan),
            "rss_lat_safe_m": np.full(T, np.nan),
            "rss_lat_current_m": np.full(T, np.nan),
            "rss_rule": np.full(T, NO_OBJECT_RULE, object),
            "rss_accel_max_mps2": np.full(T, np.nan),
            "rss_accel_min_mps2": np.full(T, np.nan),
            "rss_dangerous_ids": np.full(T, "", object),
        }
    )


def dangerous_ids_text(
    step: np.ndarray, dangerous: np.ndarray, object_id: np.ndarray, n_steps: int
) -> np.ndarray:
    """(n_steps,) object: the ids RSS finds dangerous at each step, ascending, as "3,17"
    ("" for none), from rows (R,) with their `step` in [0, n_steps)."""
    out = np.full(n_steps, "", dtype=object)
    d = np.flatnonzero(dangerous)
    if d.size:
        order = np.lexsort((object_id[d], step[d]))
        st, ids = step[d][order], object_id[d][order]
        first, starts = np.unique(st, return_index=True)
        out[first] = [",".join(map(str, p.tolist())) for p in np.split(ids, starts[1:])]
    return out


def _fill(
    out: pd.DataFrame,
    ok: np.ndarray,
    ego_dyn: RssDynamics,
    step: np.ndarray,
    dangerous: np.ndarray,
    lon_resp: np.ndarray,
    fo: np.ndarray,
    lon_ev: np.ndarray,
    object_id: np.ndarray,
    dist_m: np.ndarray,
) -> pd.DataFrame:
    """Per-step columns from the rows (R,) of relevant objects (`step` = log row)."""
    T = len(out)
    accel = float(ego_dyn.alpha_lon_accel_max)
    cap = np.where(
        lon_resp == LON_BRAKE_MIN,
        -float(ego_dyn.alpha_lon_brake_min),
        np.where(
            lon_resp == LON_BRAKE_MIN_CORRECT, -float(ego_dyn.alpha_lon_brake_min_correct), accel
        ),
    )
    acc_max = np.full(T, accel)
    np.minimum.at(acc_max, step[dangerous], cap[dangerous])
    any_d = np.zeros(T, bool)
    any_d[step[dangerous]] = True
    lon_safe, lon_cur = fo[:, kn.V_LON_SAFE_M], fo[:, kn.V_LON_CUR_M]
    row = binding_rows(step, T, dangerous, lon_cur, lon_safe, dist_m, object_id)
    has = row >= 0
    r = row[has]
    left_ok = np.isfinite(fo[r, kn.V_LAT_L_SAFE_M])
    out["rss_valid"] = ok
    out["rss_dangerous"] = any_d & ok
    out["rss_accel_max_mps2"] = np.where(ok, acc_max, np.nan)
    out["rss_accel_min_mps2"] = np.where(ok, -float(ego_dyn.alpha_lon_brake_max), np.nan)
    actor = np.full(T, -1, np.int64)
    actor[has] = object_id[r]
    out["rss_actor"] = actor
    for col, vals in (
        ("rss_lon_safe_m", lon_safe[r]),
        ("rss_lon_current_m", lon_cur[r]),
        ("rss_lat_safe_m", np.where(left_ok, fo[r, kn.V_LAT_L_SAFE_M], fo[r, kn.V_LAT_R_SAFE_M])),
        ("rss_lat_current_m", np.where(left_ok, fo[r, kn.V_LAT_L_CUR_M], fo[r, kn.V_LAT_R_CUR_M])),
    ):
        c = np.full(T, np.nan)
        c[has] = vals
        out[col] = c
    rule = np.full(T, NO_OBJECT_RULE, dtype=object)
    rule[has] = [EVALUATOR_TEXT[int(e)] for e in lon_ev[r]]
    out["rss_rule"] = rule
    out["rss_dangerous_ids"] = dangerous_ids_text(step, dangerous & ok[step], object_id, T)
    return out


def replay_rss(
    log: RunLog,
    ego_col: int,
    ego_dyn: RssDynamics | None = None,
    other_dyn: RssDynamics | None = None,
    corridor_m: float = 8.0,
    range_m: float = 120.0,
) -> pd.DataFrame | None:
    """RSS about the ego at every log row, batched: a (T,) DataFrame with `COLUMNS` (index
    0..T-1), or None without an ego. Distances [m], accelerations [m/s^2] signed; the numbers
    are those of `rss_actor` (most critical dangerous object, else the closest relevant one,
    -1 and NaN if none); rss_dangerous_ids lists every object RSS finds dangerous ("3,17").
    Rows where the ego is absent or off the map have rss_valid False."""
    s = log.states
    T = s.n_steps
    if ego_col < 0 or ego_col >= s.n_actors:
        return None
    ego_dyn = ego_dyn or ego_vehicle_dynamics()
    other_dyn = other_dyn or other_vehicle_dynamics()
    cache = WorldCache.of(log.road_map)
    lanes = ego_lanes(log, ego_col)
    ok = lanes >= 0
    routes = recorded_routes(log, lanes, routes_ahead(log, ego_col, lanes))
    frame = frame_of_rows(cache, lanes, routes)
    out = _empty_frame(T)
    if not ok.any():
        return out
    e = ego_col
    ex, ey = s.x[:, e], s.y[:, e]
    near = s.valid & ok[:, None]
    near[:, e] = False
    near &= np.hypot(s.x - ex[:, None], s.y - ey[:, None]) <= range_m
    k, j = np.nonzero(near)
    prev_all = lanes_before(s.lane, s.valid)
    ego_prev = lanes_before(lanes[:, None], ok[:, None])
    ego = EgoSteps(
        ex,
        ey,
        s.yaw[:, e],
        s.speed[:, e],
        s.length[:, e],
        s.width[:, e],
        np.maximum(lanes, 0),
        np.maximum(frame, 0),
        ego_prev[:, 0],
    )
    rows = ObjectRows(
        k.astype(np.int64),
        s.ids[j],
        j.astype(np.int64),
        s.x[k, j],
        s.y[k, j],
        s.yaw[k, j],
        s.speed[k, j],
        s.length[k, j],
        s.width[k, j],
        s.lane[k, j].astype(np.int64),
        prev_all[k, j],
    )
    sig = cache.signal_states(log.light_ids, log.lights) if log.lights.size else None
    cons = constellation_batch(cache, ego, rows, sig, corridor_m, range_m)
    keep = np.flatnonzero(cons.type != cs.NOT_RELEVANT)
    cons, k, j = cons.take(keep), k[keep], j[keep]
    fo, co = verdicts(
        cons, dynamics_vector(ego_dyn), standing_dynamics_matrix(other_dyn, s.speed[k, j])
    )
    # history: the same object's row at the previous log row (rows are sorted by k, then j)
    row_of = np.full(s.valid.shape, -1, dtype=np.int64)
    row_of[k, j] = np.arange(k.size)
    prev = np.where(k > 0, row_of[np.maximum(k - 1, 0), j], -1)
    kn.resolve_sequence(co, cons.type, cons.lon_position, cons.lat_position, prev)
    dist = np.hypot(s.x[k, j] - ex[k], s.y[k, j] - ey[k])
    return _fill(
        out,
        ok,
        ego_dyn,
        k,
        co[:, kn.C_DANGER].astype(bool),
        co[:, kn.C_LON_RESP],
        fo,
        co[:, kn.C_LON_EV],
        cons.object_id,
        dist,
    )


def replay_rss_stepwise(
    log: RunLog,
    ego_col: int,
    ego_dyn: RssDynamics | None = None,
    other_dyn: RssDynamics | None = None,
    corridor_m: float = 8.0,
    range_m: float = 120.0,
) -> pd.DataFrame | None:
    """The step-by-step reference of `replay_rss` (what the `rss` policy does each step:
    `build_constellations` + `RssChecker.check`); slow, for tests and spot checks."""
    s = log.states
    T = s.n_steps
    if ego_col < 0 or ego_col >= s.n_actors:
        return None
    ego_dyn = ego_dyn or ego_vehicle_dynamics()
    other_dyn = other_dyn or other_vehicle_dynamics()
    cache = WorldCache.of(log.road_map)
    lanes = ego_lanes(log, ego_col)
    routes = recorded_routes(log, lanes, routes_ahead(log, ego_col, lanes))
    prev_all = lanes_before(s.lane, s.valid)
    prev_all[:, ego_col] = lanes_before(lanes[:, None], lanes[:, None] >= 0)[:, 0]
    checker = RssChecker(ego_dyn, other_dyn)
    out = _empty_frame(T)
    ego_id = int(s.ids[ego_col])
    parts: dict[str, list[np.ndarray]] = {n: [] for n in ("step", "d", "resp", "ev", "id", "dist")}
    fos = []
    for k in range(T):
        if lanes[k] < 0:
            checker.reset()
            continue
        st = s.at(k)
        e = st.index_of(ego_id)
        st = st.replace(lane=st.lane.copy())
        st.lane[e] = lanes[k]
        lights = None
        if log.lights.size:
            lights = TrafficLights(ids=log.light_ids, state=log.lights[k])
        c = build_constellations(
            st,
            e,
            log.road_map,
            np.array(routes[k], np.int64),
            lights,
            corridor_m,
            range_m,
            cache=cache,
            only_near=True,
            previous_lanes=prev_all[k, s.valid[k]],
        )
        c = c.take(c.type != cs.NOT_RELEVANT)
        o = c.object_index
        res = checker.check(c, k, standing_dynamics_matrix(other_dyn, st.speed[o]))
        parts["step"].append(np.full(res.n, k))
        parts["d"].append(res.dangerous)
        parts["resp"].append(res.lon_response)
        parts["ev"].append(res.lon_evaluator)
        parts["id"].append(res.object_id)
        parts["dist"].append(np.hypot(st.x[o] - st.x[e], st.y[o] - st.y[e]))
        zero = np.zeros(res.n)
        fos.append(
            np.stack(
                [
                    res.lon_safe_m,
                    res.lon_current_m,
                    zero,
                    zero,
                    res.lat_left_safe_m,
                    res.lat_left_current_m,
                    res.lat_right_safe_m,
                    res.lat_right_current_m,
                ],
                axis=1,
            )
        )
    if not fos:
        return out
    cat = {n: np.concatenate(v) for n, v in parts.items()}
    return _fill(
        out,
        lanes >= 0,
        ego_dyn,
        cat["step"].astype(np.int64),
        cat["d"],
        cat["resp"],
        np.concatenate(fos),
        cat["ev"],
        cat["id"],
        cat["dist"],
    )
