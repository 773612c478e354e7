"""The numeric part of one world step, as one numba call (`step_kernel`).

Act (drive the NPC rows), integrate (bicycle, every row), observe (localise, find new contacts
and flag them, count time since collision), then set the lights to the next time. Python keeps
the random draws, the events, respawns and the observation (`simulator.world`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from simulator.collision import find_contacts
from simulator.driver.params import F_COLLIDED
from simulator.drivers import drive_rows
from simulator.dynamics import bicycle_step_inplace
from simulator.lights import light_states
from simulator.tracking import localise


class StepBuffers(NamedTuple):
    """What a step updates besides the actors and the driver memory: collided_s (N,) [s] time
    since each actor's collision; contact (N, N) bool pairs in contact; pairs (4N + 4, 2) int64
    out: new contact pairs; ev (N,) uint8 / lc_from (N,) int32 out: tracking events (see
    `tracking.localise`)."""

    collided_s: np.ndarray
    contact: np.ndarray
    pairs: np.ndarray
    ev: np.ndarray
    lc_from: np.ndarray


class StepCounts(NamedTuple):
    """n_events: actors with tracking events; n_pairs: new contact pairs in `pairs`;
    n_collided: collided actors (counted only while any is collided); n_due: those due for a
    respawn."""

    n_events: int
    n_pairs: int
    n_collided: int
    n_due: int


@njit(cache=True)
def step_kernel(
    u,
    prm,
    geo,
    actors,
    memory,
    timing,
    light,
    buf,
    ego,
    t_next_s,
    respawn_after_s,
    tracking_collided,
):
    """One world step in place; returns `StepCounts`.

    u (N, 4) uniforms of this step; prm `DriveParams` (its dt_s is the step); geo
    `KernelGeometry`; actors `Actors` (row 0 the ego, driven by `ego` = (accel [m/s^2], steer
    [rad])); memory `DriverMemory`; timing `LightTiming`; light (G,) int8, read by the drivers
    and the localisation, then set to the states at t_next_s [s]; buf `StepBuffers`;
    respawn_after_s [s]; tracking_collided: whether any actor was collided before the step."""
    n = actors.x.shape[0]
    dt = prm.dt_s
    out = drive_rows(np.arange(1, n), u, prm, geo, actors, memory, light)
    a_cmd = np.empty(n)
    st_cmd = np.empty(n)
    a_cmd[0], st_cmd[0] = ego
    for r in range(n - 1):
        a_cmd[r + 1] = out.accel[r]
        st_cmd[r + 1] = out.steer[r]
    bicycle_step_inplace(
        actors.x,
        actors.y,
        actors.yaw,
        actors.speed,
        actors.accel,
        actors.steer,
        a_cmd,
        st_cmd,
        actors.wheelbase,
        actors.max_accel,
        actors.max_brake,
        actors.max_steer,
        dt,
    )
    n_ev = localise(geo, actors, memory, light, buf.ev, buf.lc_from)
    flags, pairs, collided_s = actors.flags, buf.pairs, buf.collided_s
    n_pairs = find_contacts(
        actors.x, actors.y, actors.yaw, actors.length, actors.width, buf.contact, pairs
    )
    for k in range(n_pairs):
        flags[pairs[k, 0]] |= F_COLLIDED
        flags[pairs[k, 1]] |= F_COLLIDED
    n_hit = 0
    n_due = 0
    if tracking_collided or n_pairs > 0:
        for i in range(n):
            if flags[i] & F_COLLIDED:
                collided_s[i] += dt
                n_hit += 1
                if collided_s[i] > respawn_after_s:
                    n_due += 1
    light_states(t_next_s, timing, light)
    return StepCounts(n_ev, n_pairs, n_hit, n_due)
