"""The NPC driver: batched entry points over the layers of `simulator.driver`.

Per row, a priority cascade (CARLA-agent style), `drive_row`:
1. route: the lanes ahead on the route within `lookahead_m` (`driver.route`);
2. local planner: the desired speed (lowered before slower lanes), then the obstacles, each
   as an IDM interaction term, the largest binding: the nearest vehicle on the path or in a
   short corridor ahead (`driver.leader`), the stop line of a red / yellow light, a
   conflicting vehicle with the way at a junction (`driver.junction`), the lane end while a
   needed lane change waits for a gap; lane changes (`driver.planner`);
3. longitudinal: IDM toward the desired speed (`driver.longitudinal`);
4. lateral: pure pursuit of the (target) lane centre line (`driver.lateral`).

Aggression draws are made per encounter from the uniforms u (N, 4) the caller draws from its
seeded generator, columns `U_LIGHT`, `U_RANDOM_LC`, `U_FORCED_LC`, `U_BLIND_LC`.

Entry points: `drive` (any rows of a `Scene`, from Python), `drive_rows` (the kernel the
world's step calls), `drive_one` (one row: the fast path of the ego policies). Rows are driven
in order and update the driver memory and flags in place, so a later row sees the lane changes
an earlier row started in the same call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from simulator.driver.junction import junction_yield
from simulator.driver.lateral import pursuit_steer
from simulator.driver.leader import vehicle_ahead
from simulator.driver.longitudinal import idm_accel
from simulator.driver.nearby import scan
from simulator.driver.params import (
    F_COLLIDED,
    Binding,
    Control,
    DriveOutput,
    DriveParams,
    drive_params,
)
from simulator.driver.planner import (
    desired_speed,
    light_ahead,
    plan_lane_change,
    reference_lane,
    update_lane_change,
)
from simulator.driver.route import route_ahead
from simulator.kernels import helper
from simulator.state import REASON_COLLIDED, DriverState, Scene

__all__ = ["Control", "DriveOutput", "DriveParams", "drive", "drive_one", "drive_params"]


def drive(
    scene: Scene, rows: np.ndarray, state: DriverState, params: DriveParams, u: np.ndarray
) -> DriveOutput:
    """Controls for `rows` (M,) of `scene`; updates `state` and `scene.actors.flags` in place.

    params: `drive_params(...)`; u: (N, 4) uniforms in [0, 1) for the aggression draws."""
    return drive_rows(
        np.asarray(rows, np.int64),
        u,
        params,
        scene.geometry.kernel,
        scene.actors,
        state.memory,
        scene.light_state,
    )


@njit(cache=True)
def drive_rows(rows, u, prm, geo, actors, memory, light):
    """`DriveOutput` (M,) for rows (M,) int64: prm `DriveParams`, geo `KernelGeometry`,
    actors `Actors`, memory `DriverMemory` (updated in place, as actors.flags), light (G,)
    int8 LightState per signal group, u (N, 4) uniforms."""
    m = rows.shape[0]
    out = DriveOutput(
        np.zeros(m), np.zeros(m), np.zeros(m, np.int8), np.full(m, -1, np.int64), np.zeros(m)
    )
    nb = scan(geo, actors)
    for r in range(m):
        c = drive_row(r, rows[r], u, prm, geo, actors, memory, light, nb)
        out.accel[r] = c.accel_mps2
        out.steer[r] = c.steer_rad
        out.reason[r] = c.reason
        out.binding_row[r] = c.binding_row
        out.binding_dist_m[r] = c.binding_dist_m
    return out


@njit(cache=True)
def drive_one(row, u, prm, geo, actors, memory, light):
    """`Control` of one row (arguments as `drive_rows`)."""
    out = drive_rows(np.full(1, row, np.int64), u, prm, geo, actors, memory, light)
    return Control(
        out.accel[0], out.steer[0], out.reason[0], out.binding_row[0], out.binding_dist_m[0]
    )


@helper
def drive_row(r, i, u, prm, geo, actors, memory, light, nb):
    """`Control` of actor row i, the r-th row of this call (nb: `nearby.scan` of the scene)."""
    bm = actors.max_brake[i]
    if actors.flags[i] & F_COLLIDED:
        return Control(-bm, 0.0, REASON_COLLIDED, -1, 0.0)
    update_lane_change(i, prm, geo, actors, memory)
    ref, s_ref = reference_lane(i, geo, actors, memory)
    n_path = route_ahead(
        geo, ref, s_ref, memory.dest_lane[i], prm.lookahead_m, nb.path_lane, nb.path_dist
    )
    for k in range(n_path):
        nb.on_path[nb.path_lane[k]] = r + 1
    v0, reason = desired_speed(i, ref, geo, actors, nb, n_path)
    b = Binding(0.0, -1, 0.0, reason)
    b = vehicle_ahead(r, i, prm, geo, actors, memory, nb, n_path, b)
    b, runs_light = light_ahead(i, u, prm, geo, actors, memory, light, nb, n_path, b)
    if not runs_light:
        b = junction_yield(i, prm, geo, actors, light, nb, n_path, b)
    b, ref, s_ref = plan_lane_change(i, u, prm, geo, actors, memory, nb, ref, s_ref, b)
    vi, amax = actors.speed[i], actors.max_accel[i]
    a = idm_accel(vi, v0, b.term, amax, bm, prm.idm_delta)
    steer = pursuit_steer(i, ref, s_ref, prm, geo, actors, memory, nb)
    return Control(a, steer, b.reason, b.row, b.dist_m)
