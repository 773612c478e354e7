"""Helpers to script scenes in the simulator tests."""

import numpy as np

from simulator.config import DriverParams, ScenarioConfig
from simulator.lights import LightTiming
from simulator.world import World


def quiet_world(n_npcs: int) -> World:
    """A world without random lane changes (for scripted scenes)."""
    return World(ScenarioConfig(n_npcs=n_npcs, driver=DriverParams(p_random_lane_change=0.0)))


def place(world: World, row: int, lane: int, s_m: float, speed_mps: float = 0.0,
          dest_lane: int | None = None, dest_s: float | None = None) -> None:
    """Put `row` on the centre line of `lane` at arc length s_m."""
    g = world.geometry
    x, y, h = g.pose(np.array([lane]), np.array([s_m]))
    world.x[row], world.y[row], world.yaw[row] = x[0], y[0], h[0]
    world.lane[row], world.s[row], world.d[row] = lane, s_m, 0.0
    world.speed[row] = speed_mps
    world.driver.dest_lane[row] = lane if dest_lane is None else dest_lane
    world.driver.dest_s[row] = g.length[lane] - 1.0 if dest_s is None else dest_s
    world.driver.reset_rows(np.array([row]))


def park_far(world: World, rows) -> None:
    """Move rows far away from the town so they do not interact."""
    for k, r in enumerate(rows):
        world.x[r], world.y[r] = 5000.0 + 30.0 * k, 5000.0
        world.speed[r] = 0.0


def always_red(world: World) -> None:
    g = world.road_map.signal_junction.size
    world._timing = LightTiming(np.zeros(g), np.zeros(g), np.full(g, 1e9), np.zeros(g), 0.0)
    world._light_state[:] = world._timing.states(0.0)
