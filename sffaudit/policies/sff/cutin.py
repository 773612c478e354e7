"""Rule "cut-in": the claim of an actor that signals a lane change onto the ego's path.

The hand-written claimed set of an actor follows its current lane, so an actor beside the ego
that starts a lane change into the ego's lane enters the potential only once its body is
already swinging across, often too late to brake. A driver who sees the indicator yields
earlier. The SFF policy does the same with a second claim per such actor, a ghost: the actor
placed on the centre line of the lane it moves into (at the same fraction of that lane's
length, the drivers' mapping), heading along it, with its own speed, acceleration, kind and
size. Ghosts enter the potential like any actor, so the ego keeps a ghost's potential from
rising and yields before the actor is there; a ghost behind the ego is escapable like any
actor behind it.

Which actors (`ghost_rows`): flagged `LANE_CHANGING` (the indicator) and not collided, on a
lane outside a junction and off the ego's path, with a neighbour lane on the path, and heading
toward it: turned from their lane's direction toward that side by more than `cue_rad`. The
indicator alone does not say where to: it stays on until a change is complete, so an actor that
has just left the ego's lane still shows it (its heading still points away).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from sffaudit.log import ActorStates
from sffaudit.policies.sff.lateral import lane_pose
from sffaudit.policies.sff.nominal import on_path
from sffaudit.policies.sff.tables import FLAG_COLLIDED, FLAG_LANE_CHANGING, Actors, RoadTables
from sffaudit.sff.kernels.geometry import wrap_angle

# A ghost's id: the actor's id plus this offset (ids stay unique; `is_ghost` tells them).
GHOST_ID_OFFSET = 1 << 24


class Ghosts(NamedTuple):
    """K cut-in ghosts."""

    row: np.ndarray  # (K,) int64: the actor's row in the observation
    lane: np.ndarray  # (K,) int64: the lane it moves into (on the ego's path)
    x: np.ndarray  # (K,) [m] the ghost's pose: on that lane's centre line
    y: np.ndarray  # (K,) [m]
    yaw: np.ndarray  # (K,) [rad] the lane's heading there


@njit(cache=True, error_model="numpy")
def ghost_rows(
    ego_row: int, actors: Actors, path_lanes: np.ndarray, road: RoadTables, cue_rad: float
) -> Ghosts:
    """The ghosts of the actors signalling a lane change onto `path_lanes` (the ego's path)
    and heading toward it by more than cue_rad [rad] (see the module docstring)."""
    n = actors.flags.shape[0]
    n_lanes = road.junction.shape[0]
    rows = np.empty(n, np.int64)
    lanes = np.empty(n, np.int64)
    xs, ys, hs = np.empty(n), np.empty(n), np.empty(n)
    k = 0
    for i in range(n):
        flags = actors.flags[i]
        if i == ego_row or (flags & FLAG_LANE_CHANGING) == 0 or (flags & FLAG_COLLIDED) != 0:
            continue
        ln = actors.lane[i]
        if ln < 0 or ln >= n_lanes or road.junction[ln] >= 0 or on_path(path_lanes, ln):
            continue
        lf, rt = road.left[ln], road.right[ln]
        left_on = lf >= 0 and on_path(path_lanes, lf)
        right_on = rt >= 0 and on_path(path_lanes, rt)
        if not (left_on or right_on):
            continue
        _, _, head = lane_pose(road, ln, actors.lane_s[i])
        turn = wrap_angle(actors.yaw[i] - head)  # > 0: toward the left
        if left_on and turn > cue_rad:
            tg = lf
        elif right_on and turn < -cue_rad:
            tg = rt
        else:
            continue
        s_t = actors.lane_s[i] * road.lane_len_m[tg] / max(road.lane_len_m[ln], 1e-9)
        rows[k], lanes[k] = i, tg
        xs[k], ys[k], hs[k] = lane_pose(road, tg, s_t)
        k += 1
    return Ghosts(rows[:k].copy(), lanes[:k].copy(), xs[:k].copy(), ys[:k].copy(), hs[:k].copy())


def is_ghost(ids: np.ndarray) -> np.ndarray:
    """(M,) bool: which of `ids` are ghosts."""
    return np.asarray(ids) >= GHOST_ID_OFFSET


def with_ghosts(st: ActorStates, ghosts: Ghosts) -> tuple[ActorStates, np.ndarray | None]:
    """(states, src): `st` (N actors) with one row appended per ghost — on its lane at its
    pose, id + GHOST_ID_OFFSET, steer 0, the rest the actor's own — and src (N + K,) int64,
    the row of `st` every row stands for (identity for the first N). (`st`, None) when there
    is no ghost."""
    if ghosts.row.shape[0] == 0:
        return st, None
    rows = ghosts.row
    cols = {name: getattr(st, name) for name in ActorStates.field_names()}
    ghost = {name: col[rows] for name, col in cols.items()}
    ghost.update(
        id=(st.id[rows] + GHOST_ID_OFFSET).astype(st.id.dtype),
        x=ghosts.x,
        y=ghosts.y,
        yaw=ghosts.yaw,
        lane=ghosts.lane.astype(st.lane.dtype),
        steer=np.zeros(rows.size),
    )
    merged = {
        name: np.concatenate([cols[name], np.asarray(ghost[name], dtype=cols[name].dtype)])
        for name in cols
    }
    src = np.arange(st.n, dtype=np.int64)
    return ActorStates(**merged), np.concatenate([src, rows])
