"""Cut-in ghosts: the claim of an actor that signals a lane change onto the ego's path.

The hand-written claimed set of an actor follows its current lane, so an actor beside the ego
that starts a lane change into the ego's lane enters the potential only once its body is
already swinging across, often too late to brake. A driver who sees the indicator yields
earlier. The SFF policy does the same with a second claim per such actor, a ghost: the actor
placed on the centre line of the lane it moves into (at the same fraction of that lane's
length, the drivers' mapping), heading along it, with its own speed, acceleration, kind and
size. Ghosts enter the potential like any actor, so the ego keeps a ghost's potential from
rising and yields before the actor is there; a ghost behind the ego is escapable like any
actor behind it.

Which actors: flagged `LANE_CHANGING` (the indicator), on a lane outside a junction and off the
ego's path, with a neighbour lane on the path, and heading toward it: turned from their lane's
direction toward that side by more than `cue_rad`. The indicator alone does not say where to:
it stays on until a change is complete, so an actor that has just left the ego's lane still
shows it (its heading still points away).
"""

from __future__ import annotations

import numpy as np

from sffaudit.log import ActorFlag, ActorStates, RoadMap
from sffaudit.policies.sff_kernels import ghost_rows

# A ghost's id: the actor's id plus this offset (ids stay unique; `real_ids` maps back).
GHOST_ID_OFFSET = 1 << 24


def cut_in_ghosts_reference(
    st: ActorStates,
    e: int,
    road_map: RoadMap,
    lane_s_m: np.ndarray,
    path_lanes: np.ndarray,
    cue_rad: float = 0.01,
) -> tuple[ActorStates, np.ndarray | None]:
    """`cut_in_ghosts` in numpy (the test reference)."""
    flagged = (st.flags.astype(np.int64) & int(ActorFlag.LANE_CHANGING)) != 0
    flagged &= (st.flags.astype(np.int64) & int(ActorFlag.COLLIDED)) == 0
    flagged[e] = False
    if not flagged.any():
        return st, None
    lane = st.lane.astype(np.int64)
    rows = np.flatnonzero(flagged & (lane >= 0) & (lane < road_map.n_lanes))
    lane = lane[rows]
    keep = (road_map.junction[lane] < 0) & ~np.isin(lane, path_lanes)
    rows, lane = rows[keep], lane[keep]
    if rows.size == 0:
        return st, None
    left, right = road_map.left[lane].astype(np.int64), road_map.right[lane].astype(np.int64)
    left_on = (left >= 0) & np.isin(left, path_lanes)
    right_on = (right >= 0) & np.isin(right, path_lanes)
    s_m = np.asarray(lane_s_m, dtype=np.float64)[rows]
    _, _, heading = road_map.pose_at(lane, s_m)
    turn = (st.yaw[rows] - heading + np.pi) % (2.0 * np.pi) - np.pi  # > 0: toward the left
    go_left = left_on & (turn > cue_rad)
    go_right = right_on & (turn < -cue_rad)
    target = np.where(go_left, left, np.where(go_right, right, -1))
    ok = target >= 0
    if not ok.any():
        return st, None
    rows, lane, target, s_m = rows[ok], lane[ok], target[ok], s_m[ok]
    length = road_map.lane_length_m
    s_t = s_m * length[target] / np.maximum(length[lane], 1e-9)
    x, y, h = road_map.pose_at(target, s_t)
    return _with_ghost_rows(st, rows, target, x, y, h)


def is_ghost(ids: np.ndarray) -> np.ndarray:
    """(M,) bool: which of `ids` are ghosts."""
    return np.asarray(ids) >= GHOST_ID_OFFSET


def cut_in_ghosts(
    st: ActorStates,
    e: int,
    road_map: RoadMap,
    lane_s_m: np.ndarray,
    path_lanes: np.ndarray,
    cue_rad: float = 0.01,
) -> tuple[ActorStates, np.ndarray | None]:
    """(states, src): `st` with one ghost row appended per actor signalling a lane change onto
    the ego's path (see the module docstring), and src (N + K,) int64, the row of `st` every
    row stands for (identity for the first N). Returns (`st` itself, None) when there is no
    ghost.

    st: N actors, e: the ego's row, lane_s_m (N,) [m] arc length on each actor's lane,
    path_lanes (P,) the ego's path (its lane first), cue_rad [rad]. The selection and the
    poses run in `sff_kernels.ghost_rows` (numba); equal to `cut_in_ghosts_reference`."""
    rm = road_map
    found = ghost_rows(
        st.flags, st.lane, st.yaw, lane_s_m, e, path_lanes, rm.junction, rm.left, rm.right,
        rm.lane_length_m, rm.lane_start, rm.points, rm.s, rm._s_global, cue_rad,
    )  # fmt: skip
    if found.shape[0] == 0:
        return st, None
    rows, target = found[:, 0].astype(np.int64), found[:, 1].astype(np.int64)
    return _with_ghost_rows(st, rows, target, found[:, 2], found[:, 3], found[:, 4])


def _with_ghost_rows(
    st: ActorStates,
    rows: np.ndarray,
    target: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    h: np.ndarray,
) -> tuple[ActorStates, np.ndarray]:
    """`st` with a ghost of each actor `rows` (K,) appended: on lane `target` (K,) at pose
    x, y [m], heading h [rad], id + GHOST_ID_OFFSET, steer 0, the rest its own; and src."""
    cols = {name: getattr(st, name) for name in ActorStates.field_names()}
    ghost = {name: col[rows] for name, col in cols.items()}
    ghost.update(
        id=(st.id[rows] + GHOST_ID_OFFSET).astype(st.id.dtype),
        x=x, y=y, yaw=h, lane=target.astype(st.lane.dtype), steer=np.zeros(rows.size),
    )  # fmt: skip
    merged = {
        name: np.concatenate([cols[name], np.asarray(ghost[name], dtype=cols[name].dtype)])
        for name in cols
    }
    src = np.arange(st.n, dtype=np.int64)
    return ActorStates(**merged), np.concatenate([src, rows])
