"""Route layer: where an NPC goes, along the lane graph's next-hop tables.

`geo.toward[dest, lane]` is the successor of `lane` on the cheapest way to `dest` (no lane
changes), `geo.next_hop[lane, dest]` the next lane of the shortest route (a left / right
neighbour means a lane change).
"""

from __future__ import annotations

from simulator.driver.params import MAX_PATH
from simulator.kernels import helper

PURSUIT_MAX_HOPS = 4  # lane ends a pursuit point may pass


@helper
def route_ahead(geo, lane, s, dest, lookahead_m, path_lane, path_dist):
    """The lanes ahead from arc length s [m] of `lane` toward lane `dest`: fills path_lane
    (MAX_PATH,) and path_dist (MAX_PATH,) [m] (distance to each lane's start, -s for `lane`)
    until `lookahead_m` [m] is covered, the route ends or MAX_PATH lanes; returns their count."""
    length, toward = geo.length, geo.toward
    path_lane[0] = lane
    path_dist[0] = -s
    n_path = 1
    cur = lane
    while n_path < MAX_PATH and path_dist[n_path - 1] + length[cur] < lookahead_m:
        nxt = toward[dest, cur]
        if nxt < 0:
            break
        path_lane[n_path] = nxt
        path_dist[n_path] = path_dist[n_path - 1] + length[cur]
        n_path += 1
        cur = nxt
    return n_path


@helper
def along_route(geo, lane, s, dest):
    """(lane, s) of the point at arc length s [m] measured from the start of `lane`, carried
    over up to PURSUIT_MAX_HOPS lane ends toward `dest` (clipped at a dead end)."""
    length, toward = geo.length, geo.toward
    for _ in range(PURSUIT_MAX_HOPS):
        if s <= length[lane]:
            break
        s -= length[lane]
        nx = toward[dest, lane]
        if nx < 0:
            s = length[lane]
            break
        lane = nx
    return lane, s


@helper
def route_hop(geo, lane, dest):
    """The next lane of the shortest route from `lane` to `dest` (-1 when there or
    unreachable); a left / right neighbour of `lane` means the route needs a lane change."""
    return geo.next_hop[lane, dest] if lane != dest else -1
