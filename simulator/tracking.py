"""Lane localisation of every actor after it moved, and the events it reveals (numba kernel).

Each actor keeps (lane, s, d): the lane whose centre line it follows, the arc length and the
lateral offset (left positive). After a move the actor is projected near its last s; past the
lane end it continues on the successor its route prefers; past half a lane width sideways it
moves to the left / right neighbour (a lane change is reported then). Also: fronts crossing a
stop line on red, arrivals at the destination, and actors that left every lane (`stray`).
"""

from __future__ import annotations

from sffaudit.log import LightState
from simulator.kernels import helper, project_local

_RED = int(LightState.RED)


EV_RED, EV_LANE_CHANGE, EV_ARRIVED, EV_STRAY = 1, 2, 4, 8
STRAY_M = 4.0  # an actor this far off its lane's centre line left every lane


@helper
def localise(geo, actors, memory, light, ev, lc_from):
    """Update actors.lane, s, d, next_conn and prev_lane (the lane before the last lane end),
    each (N,), in place, and fill ev (N,) uint8 with EV_* bits (front crossed a stop line on
    red, moved to a neighbour lane, arrived at its destination, left every lane) and lc_from
    (N,) int32 with the lane left by a lane change (-1 none).

    geo `KernelGeometry`, actors `Actors`, memory `DriverMemory` (its destination), light (G,)
    int8. Returns the number of actors with any event."""
    x, y, L = actors.x, actors.y, actors.length
    lane, s, d = actors.lane, actors.s, actors.d
    next_conn, prev_lane = actors.next_conn, actors.prev_lane
    dest, dest_s = memory.dest_lane, memory.dest_s
    length, width, left, right = geo.length, geo.width, geo.left, geo.right
    junction, stop_s, stop_signal, toward = geo.junction, geo.stop_s, geo.stop_signal, geo.toward
    count = 0
    for i in range(x.shape[0]):
        e = 0
        lc_from[i] = -1
        li = lane[i]
        s_prev = s[i]
        sn, dn, over = project_local(geo, li, s_prev, x[i], y[i])
        ln = li
        if over > 0.0:
            nx = toward[dest[i], li]
            if nx >= 0:
                ln = nx
                prev_lane[i] = li
                sn, dn, over = project_local(geo, nx, over, x[i], y[i])
        if stop_s[li] >= 0.0:
            f_prev = s_prev + 0.5 * L[i]
            f_new = (sn if ln == li else length[li] + sn) + 0.5 * L[i]
            if f_prev < stop_s[li] <= f_new and light[stop_signal[li]] == _RED:
                e |= EV_RED
        half = 0.5 * width[ln]
        nb = -1
        if dn > half and left[ln] >= 0:
            nb = left[ln]
        elif dn < -half and right[ln] >= 0:
            nb = right[ln]
        if nb >= 0:
            sg = sn * length[nb] / max(length[ln], 1e-9)
            s2, d2, _o = project_local(geo, nb, sg, x[i], y[i])
            if abs(d2) < abs(dn):
                lc_from[i] = ln
                e |= EV_LANE_CHANGE
                ln, sn, dn = nb, s2, d2
        lane[i] = ln
        s[i] = sn
        d[i] = dn
        if abs(dn) > STRAY_M:
            e |= EV_STRAY
        if ln == dest[i] and sn >= dest_s[i]:
            e |= EV_ARRIVED
        next_conn[i] = -1
        if junction[ln] < 0:
            nx = toward[dest[i], ln]
            if nx >= 0 and junction[nx] >= 0:
                next_conn[i] = nx
        ev[i] = e
        if e:
            count += 1
    return count
