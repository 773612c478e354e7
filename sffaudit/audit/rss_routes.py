"""The ego's frame and every actor's previous lane as a log shows them, for the RSS replay.

A log does not hold the ego's route. Each row's "route ahead" is the sequence of lanes the ego
actually drives through from that row on, up to the lane where it next arrives at a destination
(an `arrival` event): the route the simulator planned for it (`routes_ahead`). A log of the
`rss` policy also records, per step, the lanes of the frame the policy checked in (decision
terms `frame_lane_0..`, the planned route within the frame's reach); where they are present and
start on the ego's lane they replace it (`recorded_routes`), since the driven lanes end where
the log ends (a run that ends in a queue, say). Each actor's previous lane (the policy's
`Observation.previous_lane`) is the lane it drove before in the log (`lanes_before`).
"""

from __future__ import annotations

import numpy as np

from sffaudit.log import EventKind
from sffaudit.log.reader import RunLog
from sffaudit.rss.frames import WorldCache

MAX_ROUTE_LANES = 13


def lanes_before(lanes: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, N) int64: for every log row and actor column of `lanes` (T, N) (valid (T, N)
    bool), the lane the actor drove before its current one (-1 unknown: on its first lane, or
    after an absence). Past rows only, as the policy's `Observation.previous_lane`."""
    T, N = lanes.shape
    a = np.where(valid, lanes, -2).astype(np.int64).T.reshape(-1)
    col = np.repeat(np.arange(N), T)
    new = np.ones(a.size, dtype=bool)
    new[1:] = (a[1:] != a[:-1]) | (col[1:] != col[:-1])
    run = np.cumsum(new) - 1
    run_lane, run_col = a[new], col[new]
    before = np.full(run_lane.size, -1, dtype=np.int64)
    if run_lane.size > 1:
        before[1:] = np.where(run_col[1:] == run_col[:-1], np.maximum(run_lane[:-1], -1), -1)
    return before[run].reshape(N, T).T


def ego_lanes(log: RunLog, ego_col: int) -> np.ndarray:
    """(T,) the ego's lane per log row (projected where the log has none; -1 where the ego is
    absent or off the map)."""
    s = log.states
    lane = np.where(s.valid[:, ego_col], s.lane[:, ego_col], -1).astype(np.int64)
    lost = np.flatnonzero((lane < 0) & s.valid[:, ego_col])
    if lost.size:
        xy = np.stack([s.x[lost, ego_col], s.y[lost, ego_col]], axis=1)
        lane[lost] = log.road_map.project(xy, s.yaw[lost, ego_col])[0]
    return lane


def routes_ahead(log: RunLog, ego_col: int, lanes: np.ndarray) -> list[tuple[int, ...]]:
    """(T,) the route ahead of each log row: the ego's distinct consecutive lanes from that
    row up to the lane of its next arrival (see the module docstring); () where lane < 0."""
    T = lanes.shape[0]
    if T == 0:
        return []
    new_run = np.concatenate([[True], lanes[1:] != lanes[:-1]])
    run_of_row = np.cumsum(new_run) - 1
    run_lane = lanes[new_run].tolist()
    ev = log.events
    arr_steps = np.zeros(0, dtype=np.int64)
    if len(ev):
        mine = (ev["kind"].astype(str) == str(EventKind.ARRIVAL)) & (ev["actor"] == log.ego_id)
        arr_steps = np.sort(ev.loc[mine, "step"].to_numpy(dtype=np.int64))
    steps = log.states.steps
    nxt = np.searchsorted(arr_steps, steps, side="right")
    end_row = np.full(T, T - 1)
    has = nxt < arr_steps.size
    end_row[has] = np.minimum(np.searchsorted(steps, arr_steps[nxt[has]]), T - 1)
    last_run = run_of_row[end_row]
    memo: dict[tuple[int, int], tuple[int, ...]] = {}
    out = []
    for r, e, ln in zip(run_of_row.tolist(), last_run.tolist(), lanes.tolist(), strict=True):
        if ln < 0:
            out.append(())
            continue
        key = (r, e)
        route = memo.get(key)
        if route is None:
            route = tuple(x for x in run_lane[r : min(e + 1, r + MAX_ROUTE_LANES)] if x >= 0)
            memo[key] = route
        out.append(route)
    return out


FRAME_LANE_TERM = "term.frame_lane_"


def recorded_routes(
    log: RunLog, lanes: np.ndarray, routes: list[tuple[int, ...]]
) -> list[tuple[int, ...]]:
    """(T,) `routes` with each row's route replaced by the frame lanes its decision recorded
    (columns term.frame_lane_0.., lane ids; see the module docstring) where they exist and
    start on the row's ego lane `lanes` (T,)."""
    dec = log.decisions
    cols = sorted(
        (c for c in dec.columns if c.startswith(FRAME_LANE_TERM)),
        key=lambda c: int(c[len(FRAME_LANE_TERM):]),
    )
    if not cols:
        return routes
    dec = dec.drop_duplicates("step", keep="last").set_index("step").reindex(log.states.steps)
    frame = dec[cols].to_numpy(dtype=float)
    use = np.isfinite(frame[:, 0]) & (frame[:, 0] == lanes) & (lanes >= 0)
    out = list(routes)
    for k in np.flatnonzero(use).tolist():
        f = frame[k]
        out[k] = tuple(int(x) for x in f[np.isfinite(f)])
    return out


def frame_of_rows(
    cache: WorldCache, lanes: np.ndarray, routes: list[tuple[int, ...]]
) -> np.ndarray:
    """(T,) int64 the frame id of each row (ego lane `lanes` (T,), its route), -1 off the map."""
    frame = np.full(lanes.shape[0], -1, dtype=np.int64)
    for k, (ln, route) in enumerate(zip(lanes.tolist(), routes, strict=True)):
        if ln >= 0:
            frame[k] = cache.frame_id(ln, route)
    return frame
