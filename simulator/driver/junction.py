"""Hazard: yielding at a junction to a conflicting vehicle that has the way.

For the first junction connector c on row i's path (inside it, or entering within
junction_watch_m), every actor j at that junction whose connector cj crosses or merges with c
(`geo.conflict`) and has not cleared the conflict zone is a candidate. Who has the way:
inside the junction beats outside; both inside or both outside: the earlier arrival at the
zone (ties: the lower row), except that outside, a vehicle more than junction_gap_s away
is ignored and the connector of higher rank (straight > right > left) goes first. A vehicle
waiting at a red light never has the way. Row i stops at the junction entry (outside) or
ZONE_STOP_M before the zone (inside; once within ZONE_CLEAR_M of it, it clears it instead).
"""

from __future__ import annotations

from simulator.driver.longitudinal import idm_term
from simulator.driver.params import MIN_GAP_M, RED, tighter
from simulator.kernels import helper
from simulator.state import REASON_YIELD

WATCH_REACH_M = 40.0  # actors farther than watch + this from the junction entry are ignored
OUTSIDE_REACH_M = 20.0  # an approaching actor counts within watch + this of the zone
TAIL_OUT_M = 1.0  # an actor just out of the junction counts until its rear is this far out
MIN_ARRIVAL_SPEED_MPS = 1.0  # row i's arrival time uses at least this speed
MIN_OTHER_SPEED_MPS = 0.5  # and the others' at least this
ZONE_STOP_M = 0.5
ZONE_CLEAR_M = 0.3


@helper
def approach(j, jc, junction, length, lane, s, L, prev_lane, next_conn):
    """(connector, s [m] on it, inside) of actor j at junction jc: its connector when inside,
    the one it just left (tail still in, s past its end), or the one it takes next (outside);
    connector -1 when j is not at jc. Arrays: the geometry's junction, length (L,), the
    actors' lane, s, length L, prev_lane, next_conn (N,)."""
    lj = lane[j]
    sj = s[j]
    if junction[lj] == jc:
        return lj, sj, True
    if (
        junction[lj] < 0
        and prev_lane[j] >= 0
        and junction[prev_lane[j]] == jc
        and sj < L[j] + TAIL_OUT_M
    ):
        return prev_lane[j], sj + length[prev_lane[j]], True  # just left: its tail is still in
    if junction[lj] < 0 and next_conn[j] >= 0 and junction[next_conn[j]] == jc:
        return next_conn[j], sj, False
    return -1, sj, False


@helper
def has_way(i, j, inside_i, inside_j, ti, tj, rank_i, rank_j, gap_s):
    """Whether actor j (arriving at the zone in tj [s]) goes before row i (in ti [s])."""
    if inside_j and not inside_i:
        return True
    if inside_i and not inside_j:
        return False
    if inside_i and inside_j:
        return tj < ti or (tj == ti and j < i)
    if tj > gap_s:
        return False
    if rank_j != rank_i:
        return rank_j > rank_i
    return tj < ti or (tj == ti and j < i)


@helper
def junction_yield(i, prm, geo, actors, light, nb, n_path, b):
    """`b` tightened by every conflicting vehicle with the way at the first junction on row
    i's path (REASON_YIELD, binding row j, distance to the wait point [m])."""
    x, y, v, L, lane, s = actors.x, actors.y, actors.speed, actors.length, actors.lane, actors.s
    prev_lane, next_conn = actors.prev_lane, actors.next_conn
    junction, length, conflict, rank = geo.junction, geo.length, geo.conflict, geo.rank
    zin, zout, stop_s, stop_signal = geo.zone_in, geo.zone_out, geo.stop_s, geo.stop_signal
    path_l, path_d, bucket = nb.path_lane, nb.path_dist, nb.bucket
    watch_m = prm.junction_watch_m
    kc = -1
    for k in range(n_path):
        if junction[path_l[k]] >= 0:
            kc = k
            break
    if kc < 0:
        return b
    c = path_l[kc]
    jc = junction[c]
    inside_i = kc == 0
    d_entry = path_d[kc] - 0.5 * L[i]
    if not (inside_i or d_entry < watch_m):
        return b
    vi = v[i]
    amax, bc = actors.max_accel[i], actors.comfort_brake[i]
    T, s0_stop, gap_s = prm.idm_headway_s, prm.idm_stop_gap_m, prm.junction_gap_s
    ti_base = max(vi, MIN_ARRIVAL_SPEED_MPS)
    jcx = x[i] + nb.cos_yaw[i] * max(d_entry, 0.0)
    jcy = y[i] + nb.sin_yaw[i] * max(d_entry, 0.0)
    reach2 = (watch_m + WATCH_REACH_M) ** 2
    for q in range(nb.n_in[jc]):
        j = bucket[jc, q]
        if j == i or (x[j] - jcx) ** 2 + (y[j] - jcy) ** 2 > reach2:
            continue
        cj, sj, inside_j = approach(j, jc, junction, length, lane, s, L, prev_lane, next_conn)
        if cj < 0 or cj == c or not conflict[c, cj]:
            continue
        di = path_d[kc] + zin[c, cj] - 0.5 * L[i]
        if path_d[kc] + zout[c, cj] + 0.5 * L[i] < 0.0:
            continue  # i is through this zone
        if inside_j:
            if sj - 0.5 * L[j] > zout[cj, c]:
                continue  # j cleared the zone
            dj = zin[cj, c] - sj - 0.5 * L[j]
        else:
            lj = lane[j]
            if stop_s[lj] >= 0.0 and light[stop_signal[lj]] == RED:
                continue
            dj = length[lj] - s[j] + zin[cj, c] - 0.5 * L[j]
            if dj > watch_m + OUTSIDE_REACH_M:
                continue
        tj = max(dj, 0.0) / max(v[j], MIN_OTHER_SPEED_MPS)
        ti = max(di, 0.0) / ti_base
        if not has_way(i, j, inside_i, inside_j, ti, tj, rank[c], rank[cj], gap_s):
            continue
        dstop = d_entry if not inside_i else di - ZONE_STOP_M
        if inside_i and dstop < ZONE_CLEAR_M:
            continue  # already in the zone: clear it
        term = idm_term(vi, vi, max(dstop, MIN_GAP_M), amax, bc, T, s0_stop)
        b = tighter(b, term, j, dstop, REASON_YIELD)
    return b
