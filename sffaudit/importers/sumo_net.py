"""A SUMO network (`net.xml`) as our `RoadMap`.

Normal lanes become road lanes (shape, width, speed); lanes of `function="internal"` edges
become junction connectors. Successors follow `<connection>` elements (through `via` when
given); left/right neighbours follow the lane index within an edge (SUMO index 0 is the
rightmost lane). A stop line sits at the end of each lane that enters a traffic-light
junction; links of one lane whose state columns agree in every phase of the `tlLogic` (priority
`G` and permissive `g` told apart) share one signal group. Programs, link states and right of
way: `sumo_signals`, `sumo_links`. Junction centres and radii come
from `<junction>` shapes (internal junction points are skipped).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sffaudit.importers.sumo_links import JunctionRequests, right_of_way
from sffaudit.importers.sumo_signals import SignalTable, TlProgram, program_from_attrs
from sffaudit.importers.xmlstream import SumoInputError, XmlLimits, attr_float, attr_str, iter_xml
from sffaudit.log.roadmap import TURN_LEFT, TURN_NONE, TURN_RIGHT, TURN_STRAIGHT, RoadMap

DEFAULT_LANE_WIDTH_M = 3.2  # SUMO's default lane width
MAX_SHAPE_POINTS = 100_000
_TURN_BY_DIR = {
    "s": TURN_STRAIGHT,
    "l": TURN_LEFT,
    "L": TURN_LEFT,
    "t": TURN_LEFT,
    "r": TURN_RIGHT,
    "R": TURN_RIGHT,
}
_NET_TAGS = frozenset({"edge", "lane", "junction", "connection", "tlLogic", "phase", "request"})


@dataclass(frozen=True)
class SumoNet:
    """The converted network: `road_map` plus the SUMO lane id -> lane index mapping."""

    road_map: RoadMap
    lane_index: dict[str, int]
    junction_ids: tuple[str, ...]
    signal_links: tuple[dict[str, object], ...] = field(default=())
    programs: dict[str, TlProgram] = field(default_factory=dict)
    signals: SignalTable = field(default_factory=lambda: SignalTable((), np.zeros(0, np.int64)))
    entry_group: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))


def parse_shape(raw: str, path: Path, what: str, owner: str) -> np.ndarray:
    """SUMO shape "x,y x,y ..." (a z may follow each pair) as (P, 2) float64; finite or raise."""
    pairs = raw.split()
    if len(pairs) > MAX_SHAPE_POINTS:
        raise SumoInputError(
            f"{what} file {path} gives {owner} more than {MAX_SHAPE_POINTS} points."
        )
    try:
        pts = np.array([[float(v) for v in p.split(",")[:2]] for p in pairs], dtype=np.float64)
    except ValueError:
        raise SumoInputError(
            f"{what} file {path} gives {owner} a shape that is not numbers."
        ) from None
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise SumoInputError(f"{what} file {path} gives {owner} a shape that is not x,y pairs.")
    if not np.all(np.isfinite(pts)):
        raise SumoInputError(f"{what} file {path} gives {owner} a shape with a non-finite value.")
    return pts


@dataclass
class _Lane:
    sumo_id: str
    edge: str
    index: int
    internal: bool
    points: np.ndarray
    width_m: float
    speed_mps: float


def _junction_of_internal(edge_id: str) -> str:
    """':B1_22' -> 'B1' (internal edge ids are ':<junction>_<n>')."""
    return edge_id[1:].rsplit("_", 1)[0]


def read_net(path: str | Path, limits: XmlLimits | None = None) -> SumoNet:
    """Stream `path` and build the `RoadMap`. Raises `SumoInputError`."""
    path = Path(path)
    what = "network"
    lanes: list[_Lane] = []
    edge_to: dict[str, str] = {}
    edge_stack: list[tuple[str, bool]] = []
    connections: list[dict[str, str]] = []
    junctions: list[tuple[str, float, float, float]] = []
    tl_attrs: dict[str, dict[str, str]] = {}
    tl_phase_attrs: dict[str, list[dict[str, str]]] = defaultdict(list)
    requests = JunctionRequests()
    current_tl: str | None = None
    current_junction: str | None = None
    saw_net = False
    for event, tag, attrs in iter_xml(path, _NET_TAGS | {"net"}, what, limits):
        if tag == "net":
            saw_net = True
            continue
        if event == "end":
            if tag == "edge" and edge_stack:
                edge_stack.pop()
            elif tag == "tlLogic":
                current_tl = None
            elif tag == "junction":
                current_junction = None
            continue
        assert attrs is not None
        if tag == "edge":
            eid = attr_str(attrs, "id", path, what)
            edge_stack.append((eid, attrs.get("function") == "internal"))
            if "to" in attrs:
                edge_to[eid] = attrs["to"]
        elif tag == "lane" and edge_stack:
            eid, internal = edge_stack[-1]
            lid = attr_str(attrs, "id", path, what)
            lanes.append(
                _Lane(
                    sumo_id=lid,
                    edge=eid,
                    index=int(attr_float(attrs, "index", path, what)),
                    internal=internal,
                    points=parse_shape(
                        attr_str(attrs, "shape", path, what), path, what, f"lane {lid!r}"
                    ),
                    width_m=attr_float(attrs, "width", path, what, DEFAULT_LANE_WIDTH_M),
                    speed_mps=attr_float(attrs, "speed", path, what),
                )
            )
        elif tag == "junction":
            if attrs.get("type") == "internal":
                continue
            jid = attr_str(attrs, "id", path, what)
            current_junction = jid
            requests.inc_lanes[jid] = attrs.get("incLanes", "").split()
            cx = attr_float(attrs, "x", path, what)
            cy = attr_float(attrs, "y", path, what)
            radius = 1.0
            if attrs.get("shape"):
                shp = parse_shape(attrs["shape"], path, what, f"junction {jid!r}")
                radius = max(float(np.max(np.hypot(shp[:, 0] - cx, shp[:, 1] - cy))), 1.0)
            junctions.append((jid, cx, cy, radius))
        elif tag == "connection":
            connections.append(attrs)
        elif tag == "request" and current_junction is not None:
            requests.add(current_junction, attrs, path)
        elif tag == "tlLogic":
            current_tl = attr_str(attrs, "id", path, what)
            if current_tl in tl_attrs:  # a second program of one tl: the first one runs
                current_tl = None
                continue
            tl_attrs[current_tl] = attrs
            tl_phase_attrs[current_tl] = []
        elif tag == "phase" and current_tl is not None:
            tl_phase_attrs[current_tl].append(attrs)
    if not saw_net:
        raise SumoInputError(f"{what} file {path} has no <net> element; is it a SUMO network?")
    if not lanes:
        raise SumoInputError(f"{what} file {path} defines no lanes.")
    programs = {tl: program_from_attrs(a, tl_phase_attrs[tl], path) for tl, a in tl_attrs.items()}
    return _build(path, lanes, edge_to, connections, junctions, programs, requests)


def _build(
    path: Path,
    lanes: list[_Lane],
    edge_to: dict[str, str],
    connections: list[dict[str, str]],
    junctions: list[tuple[str, float, float, float]],
    programs: dict[str, TlProgram],
    requests: JunctionRequests,
) -> SumoNet:
    what = "network"
    lane_index: dict[str, int] = {}
    for i, ln in enumerate(lanes):
        if ln.sumo_id in lane_index:
            raise SumoInputError(f"{what} file {path} defines lane {ln.sumo_id!r} twice.")
        if ln.points.shape[0] < 2:  # SUMO writes >= 2 points; pad a lone point to a stub
            ln.points = np.vstack([ln.points, ln.points])
        lane_index[ln.sumo_id] = i
    n = len(lanes)
    junction_index = {jid: k for k, (jid, *_rest) in enumerate(junctions)}

    left = np.full(n, -1, np.int32)
    right = np.full(n, -1, np.int32)
    by_edge: dict[str, list[int]] = defaultdict(list)
    for i, ln in enumerate(lanes):
        by_edge[ln.edge].append(i)
    for members in by_edge.values():
        members.sort(key=lambda i: lanes[i].index)
        for a, b in zip(members[:-1], members[1:], strict=True):
            left[a], right[b] = b, a

    junction = np.array(
        [
            junction_index.get(_junction_of_internal(ln.edge), -1) if ln.internal else -1
            for ln in lanes
        ],
        dtype=np.int32,
    )
    turn = np.full(n, TURN_NONE, np.int8)
    succ_sets: list[set[int]] = [set() for _ in range(n)]
    # (tl, from lane) -> link indices; resolved to signal groups below
    tl_links: dict[tuple[str, int], list[int]] = defaultdict(list)
    for c in connections:
        try:
            src = lane_index[f"{c['from']}_{c['fromLane']}"]
            dst_id = c["via"] if "via" in c else f"{c['to']}_{c['toLane']}"
        except KeyError:
            raise SumoInputError(
                f"{what} file {path} has a <connection> naming a lane it does not define "
                f"(from={c.get('from')!r}, fromLane={c.get('fromLane')!r})."
            ) from None
        dst = lane_index.get(dst_id)
        if dst is None:
            continue  # a connection to a lane this network leaves out (e.g. a removed edge)
        succ_sets[src].add(dst)
        if "via" in c and lanes[dst].internal:
            turn[dst] = _TURN_BY_DIR.get(c.get("dir", ""), TURN_NONE)
        if "tl" in c and "linkIndex" in c:
            try:
                tl_links[(c["tl"], src)].append(int(c["linkIndex"]))
            except ValueError:
                raise SumoInputError(
                    f"{what} file {path} has a <connection> whose linkIndex is not an integer."
                ) from None

    tl_phases = {tl: list(p.states) for tl, p in programs.items()}
    stop_lane, stop_s, stop_signal, signal_junction, signal_links = _signals(
        lanes, tl_links, tl_phases, edge_to, junction_index
    )
    group_of_link = {
        (str(g["tl"]), int(li)): k
        for k, g in enumerate(signal_links)
        for li in g["link_indices"]  # type: ignore[attr-defined]
    }
    row, entry_group = right_of_way(
        path, [ln.sumo_id for ln in lanes], lane_index, connections, requests, group_of_link
    )
    row["group_green"] = [
        "".join(
            sorted({c for p in tl_phases.get(str(g["tl"]), []) for c in _column(p, g)} & {"G", "g"})
        )
        for g in signal_links
    ]
    succ_lists = [sorted(s) for s in succ_sets]
    counts = np.array([ln.points.shape[0] for ln in lanes], dtype=np.int64)
    road_map = RoadMap(
        points=np.concatenate([ln.points for ln in lanes]),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.array([ln.width_m for ln in lanes], dtype=np.float64),
        speed_limit_mps=np.array([ln.speed_mps for ln in lanes], dtype=np.float64),
        left=left,
        right=right,
        succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ_lists])]).astype(np.int64),
        succ=np.array([x for s in succ_lists for x in s], dtype=np.int32),
        junction=junction,
        turn=turn,
        stop_lane=np.array(stop_lane, dtype=np.int32),
        stop_s=np.array(stop_s, dtype=np.float64),
        stop_signal=np.array(stop_signal, dtype=np.int32),
        signal_junction=np.array(signal_junction, dtype=np.int32),
        junction_center=np.array([[j[1], j[2]] for j in junctions], dtype=np.float64).reshape(
            -1, 2
        ),
        junction_radius_m=np.array([j[3] for j in junctions], dtype=np.float64),
        name=path.name,
        extra={
            "source": "sumo",
            "sumo_lane_ids": [ln.sumo_id for ln in lanes],
            "sumo_junction_ids": [j[0] for j in junctions],
            "sumo_signals": signal_links,
            "sumo_right_of_way": row,
        },
    )
    try:
        road_map.check()
    except ValueError as exc:
        raise SumoInputError(f"{what} file {path} gives an unusable road map ({exc}).") from None
    signals = SignalTable(
        tuple(str(g["tl"]) for g in signal_links),
        np.array([min(g["link_indices"]) for g in signal_links], dtype=np.int64),  # type: ignore[call-overload]
    )
    return SumoNet(
        road_map,
        lane_index,
        tuple(j[0] for j in junctions),
        tuple(signal_links),
        programs,
        signals,
        entry_group,
    )


def _column(phase_state: str, group: dict[str, object]) -> str:
    """The characters of one phase state string at a group's links."""
    return "".join(phase_state[li] for li in group["link_indices"] if li < len(phase_state))  # type: ignore[attr-defined]


def _signals(
    lanes: list[_Lane],
    tl_links: dict[tuple[str, int], list[int]],
    tl_phases: dict[str, list[str]],
    edge_to: dict[str, str],
    junction_index: dict[str, int],
) -> tuple[list[int], list[float], list[int], list[int], list[dict[str, object]]]:
    """Stop lines and signal groups: one group per (tl, lane, column pattern over phases; `G`
    and `g` told apart, so a group is all priority or all permissive in each phase)."""
    stop_lane: list[int] = []
    stop_s: list[float] = []
    stop_signal: list[int] = []
    signal_junction: list[int] = []
    signal_links: list[dict[str, object]] = []
    for (tl, src), link_indices in sorted(tl_links.items()):
        phases = tl_phases.get(tl, [])
        groups: dict[str, list[int]] = defaultdict(list)
        for li in sorted(set(link_indices)):
            column = "".join(p[li] if li < len(p) else "?" for p in phases)
            groups[column or f"link{li}"].append(li)
        seg = np.diff(lanes[src].points, axis=0)
        length_m = float(np.sum(np.hypot(seg[:, 0], seg[:, 1])))
        jname = edge_to.get(lanes[src].edge, tl)
        for members in groups.values():
            g = len(signal_junction)
            signal_junction.append(junction_index.get(jname, junction_index.get(tl, -1)))
            signal_links.append(
                {"tl": tl, "link_indices": members, "from_lane": lanes[src].sumo_id}
            )
            stop_lane.append(src)
            stop_s.append(length_m)
            stop_signal.append(g)
    return stop_lane, stop_s, stop_signal, signal_junction, signal_links
