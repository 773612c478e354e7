"""Helpers to script scenes in the simulator tests."""

import numpy as np

from sffaudit.log import LightState
from sffaudit.log.roadmap import TURN_LEFT, TURN_STRAIGHT
from simulator.config import DriverParams, ScenarioConfig
from simulator.lights import LightTiming
from simulator.state import Scene
from simulator.world import World


def quiet_world(n_npcs: int, **driver) -> World:
    """A world without random lane changes (for scripted scenes)."""
    params = DriverParams(**{"p_random_lane_change": 0.0, **driver})
    return World(ScenarioConfig(n_npcs=n_npcs, driver=params))


def place(world: World, row: int, lane: int, s_m: float, speed_mps: float = 0.0,
          dest_lane: int | None = None, dest_s: float | None = None) -> None:
    """Put `row` on the centre line of `lane` at arc length s_m, with its next connector set
    as the localisation would."""
    g = world.geometry
    x, y, h = g.pose(np.array([lane]), np.array([s_m]))
    world.x[row], world.y[row], world.yaw[row] = x[0], y[0], h[0]
    world.lane[row], world.s[row], world.d[row] = lane, s_m, 0.0
    world.speed[row] = speed_mps
    world.driver.dest_lane[row] = lane if dest_lane is None else dest_lane
    world.driver.dest_s[row] = g.length[lane] - 1.0 if dest_s is None else dest_s
    world.driver.reset_rows(np.array([row]))
    world.prev_lane[row] = -1
    nxt = int(g.toward[world.driver.dest_lane[row], lane])
    world.next_conn[row] = nxt if g.junction[lane] < 0 and nxt >= 0 and g.junction[nxt] >= 0 else -1


def park_far(world: World, rows) -> None:
    """Move rows far away from the town so they do not interact."""
    for k, r in enumerate(rows):
        world.x[r], world.y[r] = 5000.0 + 30.0 * k, 5000.0
        world.speed[r] = 0.0


def fixed_lights(world: World, state: LightState) -> None:
    """Every signal group shows `state` for good."""
    g = world.road_map.signal_junction.size
    big = np.full(g, 1e12)
    if state == LightState.GREEN:
        timing = LightTiming(np.zeros(g), big, big * 10, np.zeros(g), 0.0)
    elif state == LightState.YELLOW:
        timing = LightTiming(np.zeros(g), np.zeros(g), big * 10, np.zeros(g), 1e12)
    else:
        timing = LightTiming(np.zeros(g), np.zeros(g), big, np.zeros(g), 0.0)
    world._timing = timing
    world._light_state[:] = timing.states(0.0)
    assert np.all(world._light_state == int(state))


def always_red(world: World) -> None:
    fixed_lights(world, LightState.RED)


def scene_of(world: World) -> Scene:
    """The world's current scene (live views: `drive` updates the world's flags)."""
    return Scene(world.geometry, world._actors, world._light_state)


def is_straight(world: World, lane: int) -> bool:
    return bool(np.ptp(world.road_map.lane_points(lane), axis=0).min() < 1e-6)


def straight_road_lane(world: World, min_len: float = 80.0) -> int:
    """A straight road lane ending at a stop line."""
    g = world.geometry
    road = np.flatnonzero((g.junction < 0) & (g.stop_s >= 0))
    return int(next(ln for ln in road if is_straight(world, ln) and g.length[ln] >= min_len))


def predecessor(world: World, lane: int) -> int:
    rm = world.road_map
    return int(next(p for p in range(rm.n_lanes) if lane in rm.successors(p)))


def straight_route(world: World) -> tuple[int, int, int]:
    """(road lane, straight connector, road lane) in a row, all with the same speed limit."""
    g, rm = world.geometry, world.road_map
    for c in np.flatnonzero((g.junction >= 0) & (rm.turn == TURN_STRAIGHT)):
        before, after = predecessor(world, int(c)), int(rm.successors(int(c))[0])
        same_limit = len({g.speed_limit[before], g.speed_limit[c], g.speed_limit[after]}) == 1
        if is_straight(world, before) and is_straight(world, after) and same_limit:
            return before, int(c), after
    raise AssertionError("no straight route in the town")


def left_turn_against_straight(world: World) -> tuple[int, int]:
    """(left-turn connector, oncoming straight connector) of one junction that conflict."""
    g, rm = world.geometry, world.road_map
    for c in np.flatnonzero((g.junction >= 0) & (rm.turn == TURN_LEFT)):
        for o in np.flatnonzero((g.junction == g.junction[c]) & (rm.turn == TURN_STRAIGHT)):
            if g.conflict[c, o] and g.stop_signal[predecessor(world, int(o))] % 2 == (
                g.stop_signal[predecessor(world, int(c))] % 2
            ):
                return int(c), int(o)
    raise AssertionError("no conflicting left turn")
