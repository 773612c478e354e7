"""Junction passages picked from our logs for the CommonRoad-CriMe PET cross-check.

A **visit** is a maximal run of log rows during which one actor's lane is one junction
connector. Two visits by different actors on connectors of one junction form a pair. Three
kinds of scene, chosen by our geometry and our timing only, never by comparing with CriMe:

- "cross": the connectors conflict (`zones.conflict`, e.g. `sffaudit.rss.conflicts`) and their
  strips overlap (`pet.conflict_area`), and each box enters and leaves that area within
  search_s of its own visit (not while it is on the other connector at another time).
  Window: from lead_s before the first entry until tail_s after the last exit, so both
  passages are whole.
- "cut": such a pair whose second entry comes more than tail_s + lead_s after the first exit;
  the window holds only the first passage (lead_s before its entry to tail_s after its exit):
  the second actor does not encroach within it.
- "clear": the connectors do not conflict and the visits overlap in time; the window covers
  both visits (lead_s before the first starts to tail_s after the last ends).

Windows longer than max_span_s, leaving the log, or in which either actor is not valid or not
on a lane at the first row are skipped.

The scene (`crime_bridge.lane_scene`, both trajectories as logged) holds one row more than the
window, because CriMe's PET never reads the last state of a trajectory (its loops run over the
prediction's state list, which starts at step 1). Its lanelets are the lanes of the passage
only: each actor's lane at the window's first row (CriMe builds its ego's curvilinear frame on
it), its connector and, where the log shows them, the lane it came from (a predecessor of the
connector) and the lane it left onto (a successor). The junction's incomings are the roads the
actors came from (lanes that are left / right neighbours form one road). Lanes further along stay
out, because CriMe's choice of the other vehicle's "direction lanelet"
(`ET.get_dir_lanelet_id`) takes the predecessor of the next lanelet it enters that it did not
reach from its present ones, which past the exit lane is a lane away from the conflict area.

That inference also assumes each vehicle's centre lies in its own lanelets: a car whose centre
is off its logged lane (an NPC changing lanes at the junction, say) can make CriMe take the
lanelet it came from as its direction and find an empty conflict area (PET inf). `Picked.on_lanes`
says whether the scene is free of that (our geometry: every row where an actor's logged lane
is a scene lane has its centre in that lane's strip, `pet.lane_strip`).
"""

from __future__ import annotations

import numpy as np
import shapely

from sffaudit.log.reader import RunLog
from sffaudit.log.roadmap import TURN_LEFT, TURN_RIGHT
from sffaudit.metrics.crime_bridge import lane_scene
from sffaudit.metrics.crime_scenes import Picked, spread
from sffaudit.metrics.criticality import box_rows
from sffaudit.metrics.pet import (
    ConflictZones,
    box_polygons,
    conflict_area,
    entry_exit,
    lane_strip,
)

KINDS = ("cross", "cut", "clear")


def visits(log: RunLog) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every actor's connector visits: (actor column (V,), lane (V,), first row (V,), last row
    (V,)), ordered by actor, then row."""
    s, rm = log.states, log.road_map
    lane = np.where(s.valid, s.lane, -1).astype(np.int64).T  # (N, T)
    conn = np.zeros_like(lane, dtype=bool)
    conn[lane >= 0] = rm.junction[lane[lane >= 0]] >= 0
    prev = np.pad(lane, ((0, 0), (1, 0)), constant_values=-1)[:, :-1]
    nxt = np.pad(lane, ((0, 0), (0, 1)), constant_values=-1)[:, 1:]
    a0, r0 = np.nonzero(conn & (lane != prev))
    _, r1 = np.nonzero(conn & (lane != nxt))
    return a0, lane[a0, r0], r0, r1


def _windows(log: RunLog, zones: ConflictZones, lead: int, tail: int, search: int) -> dict:
    """Candidate windows per kind: {kind: (visit i (K,), visit j (K,), first (K,), last (K,))}
    in rows (module docstring)."""
    s, rm = log.states, log.road_map
    actor, lane, start, end = visits(log)
    i, j = np.triu_indices(actor.size, 1)
    ok = (actor[i] != actor[j]) & (rm.junction[lane[i]] == rm.junction[lane[j]])
    i, j = i[ok], j[ok]
    conflict = zones.conflict[lane[i], lane[j]] & zones.conflict[lane[j], lane[i]]
    together = (start[i] <= end[j]) & (start[j] <= end[i])
    ci, cj = i[~conflict & together], j[~conflict & together]
    out = {"clear": (ci, cj, np.minimum(start[ci], start[cj]) - lead,
                     np.maximum(end[ci], end[cj]) + tail)}  # fmt: skip
    i, j = i[conflict], j[conflict]
    areas = {key: conflict_area(rm, zones, *key) for key in set(zip(lane[i], lane[j], strict=True))}
    boxes = box_polygons(s.x, s.y, s.yaw, s.length, s.width)  # (T, N)
    rows = np.arange(s.n_steps)
    hits: list[tuple[int, int, float, float, float, float]] = []
    for p, q in zip(i, j, strict=True):
        area = areas[(lane[p], lane[q])]
        if area is None:
            continue
        r0 = max(min(start[p], start[q]) - search, 0)
        r1 = min(max(end[p], end[q]) + search, s.n_steps - 1)
        span = rows[r0 : r1 + 1]
        near = [(span >= start[v] - search) & (span <= end[v] + search) for v in (p, q)]
        occ = s.valid[span][:, [actor[p], actor[q]]].T & np.stack(near) & np.stack(
            [area.intersects(boxes[span, actor[p]]), area.intersects(boxes[span, actor[q]])]
        )  # fmt: skip
        t_in, t_out = entry_exit(occ, span.astype(float))
        if np.isfinite(t_out).all():
            hits.append((int(p), int(q), *t_in.tolist(), *t_out.tolist()))
    h = np.array(hits, dtype=float).reshape(-1, 6)
    hi, hj = h[:, 0].astype(int), h[:, 1].astype(int)
    a_in, b_in, a_out, b_out = (h[:, k].astype(int) for k in range(2, 6))
    first_in, last_out = np.minimum(a_in, b_in), np.maximum(a_out, b_out)
    out["cross"] = (hi, hj, first_in - lead, last_out + tail)
    a_first = a_out <= b_in
    gap = np.where(a_first, b_in - a_out, a_in - b_out)
    cut = gap > lead + tail
    out["cut"] = (hi[cut], hj[cut], first_in[cut] - lead,
                  np.where(a_first, a_out, b_out)[cut] + tail)  # fmt: skip
    return out


def pet_scenes(
    log: RunLog,
    zones: ConflictZones,
    n: dict[str, int],
    lead_s: float = 0.5,
    tail_s: float = 0.5,
    search_s: float = 2.0,
    max_span_s: float = 15.0,
) -> list[Picked]:
    """Up to n[kind] scenes of each kind (module docstring), spread evenly over the candidates.
    Picked.rows_span is the window (first, last) of log rows that CriMe reads; a scene's name
    is pet:<kind>:<column a>:<column b>:<lane a>:<lane b>."""
    s = log.states
    rate = 1.0 / log.dt_s
    lead, tail, search = (int(round(x * rate)) for x in (lead_s, tail_s, search_s))
    actor, lane, _, _ = v = visits(log)
    out = []
    for kind, (vi, vj, first, last) in _windows(log, zones, lead, tail, search).items():
        ok = (first >= 0) & (last + 1 < s.n_steps) & ((last - first) <= max_span_s * rate)
        idx = np.flatnonzero(ok)
        good = [k for k in idx if _usable(s, actor[vi[k]], actor[vj[k]], first[k], last[k])]
        for k in spread(np.array(good, dtype=int), n.get(kind, 0)):
            out.append(_scene(log, v, kind, int(vi[k]), int(vj[k]), int(first[k]), int(last[k])))
    return out


def _usable(s, a: int, b: int, first: int, last: int) -> bool:
    """Both valid throughout the scene's rows and on a lane at the first."""
    span = slice(first, last + 2)
    return bool(s.valid[span, a].all() and s.valid[span, b].all()
                and s.lane[first, a] >= 0 and s.lane[first, b] >= 0)  # fmt: skip


def _passage_lanes(log: RunLog, col: int, lane: int, r0: int, r1: int) -> tuple[list, list]:
    """([lane came from] or [], [connector, lane left onto]) of one visit (module docstring)."""
    s, rm = log.states, log.road_map
    before = int(s.lane[r0 - 1, col]) if r0 > 0 and s.valid[r0 - 1, col] else -1
    after = int(s.lane[r1 + 1, col]) if r1 + 1 < s.n_steps and s.valid[r1 + 1, col] else -1
    came = [before] if before >= 0 and lane in {int(q) for q in rm.successors(before)} else []
    left = [after] if after >= 0 and after in {int(q) for q in rm.successors(lane)} else []
    return came, [lane, *left]


def _road(rm, lane: int) -> frozenset:
    """The lanes of lane's road: lane and its left / right neighbours, transitively."""
    seen, todo = {lane}, [lane]
    while todo:
        q = todo.pop()
        for nb in (int(rm.left[q]), int(rm.right[q])):
            if nb >= 0 and nb not in seen:
                seen.add(nb)
                todo.append(nb)
    return frozenset(seen)


def _scene(log: RunLog, v: tuple, kind: str, i: int, j: int, first: int, last: int) -> Picked:
    """The Picked scene of visit pair (i, j) in window [first, last] (module docstring)."""
    s, rm = log.states, log.road_map
    actor, lane, start, end = v
    a, b, x, y = int(actor[i]), int(actor[j]), int(lane[i]), int(lane[j])
    came_a, through_a = _passage_lanes(log, a, x, int(start[i]), int(end[i]))
    came_b, through_b = _passage_lanes(log, b, y, int(start[j]), int(end[j]))
    roads: dict[frozenset, dict] = {}
    for c, came in ((x, came_a), (y, came_b)):
        road = _road(rm, came[0]) if came else frozenset({-1 - c})
        turn = {TURN_LEFT: "left", TURN_RIGHT: "right"}.get(int(rm.turn[c]), "straight")
        g = roads.setdefault(road, {"lanelets": [], "right": [], "straight": [], "left": []})
        g["lanelets"] = sorted(set(g["lanelets"]) | set(came))
        g[turn] = sorted(set(g[turn]) | {c})
    at_first = [int(s.lane[first, a]), int(s.lane[first, b])]
    lanes = sorted(set(at_first + came_a + through_a + came_b + through_b))
    span = np.arange(first, last + 2)  # one more row than CriMe reads (module docstring)
    ego = box_rows(s, span, np.full(span.size, a))[:, :5]
    other = box_rows(s, span, np.full(span.size, b))[:, :5]
    scene = lane_scene(f"pet:{kind}:{a}:{b}:{x}:{y}", rm, lanes, ego, other,
                       (s.length[first, a], s.width[first, a]),
                       (s.length[first, b], s.width[first, b]), log.dt_s, ("PET",),
                       list(roads.values()))  # fmt: skip
    on = all(_centres_on_lanes(log, col, span[:-1], lanes) for col in (a, b))
    return Picked(first, a, b, ego[0], other[0], (scene,), (first, last), on)


def _centres_on_lanes(log: RunLog, col: int, rows: np.ndarray, lanes: list[int]) -> bool:
    """Whether actor col's centre lies in the strip of its logged lane at every row where that
    lane is one of `lanes`."""
    s, rm = log.states, log.road_map
    lane = s.lane[rows, col].astype(int)
    pts = shapely.points(s.x[rows, col], s.y[rows, col])
    for ln in set(lanes) & {int(q) for q in lane}:
        at = lane == ln
        if not shapely.intersects(lane_strip(rm, ln), pts[at]).all():
            return False
    return True
