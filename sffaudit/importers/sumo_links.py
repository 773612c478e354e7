"""Right of way of a SUMO network as plain data for the road map's `extra`.

Each internal lane (every part of a connection's path across a junction) is tagged with the
junction, the junction link index (the row of the junction's `<request>` table, numbered as
`sumolib`'s `Node.getLinkIndex` does: the connections of the junction's `incLanes`, lane by
lane, each lane's connections in file order), the signal group of its TLS link (-1 when not
signalised) and the connection's static state (`M` major, `m` minor, `=` equal, `s` stop, `w`
all-way stop, `o` signalised). See `sffaudit.audit.right_of_way` for how blame reads it.

`extra["sumo_right_of_way"]`:
  junctions  list[str]         junction ids that have a request table
  response   list[list[str]]   per junction, the `response` string of each request index
  lane_link  list[[lane, junction, link, group, state]]  one row per internal lane
  group_green list[str]        per signal group, which greens its program shows ("G", "g", "Gg")
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sffaudit.importers.xmlstream import SumoInputError, attr_str

MAX_CHAIN = 8  # internal lanes in a row on one connection (SUMO splits a turn in two at most)


@dataclass
class JunctionRequests:
    """What the network stream collects: each junction's `incLanes` and request rows."""

    inc_lanes: dict[str, list[str]] = field(default_factory=dict)
    response: dict[str, dict[int, str]] = field(default_factory=dict)

    def add(self, junction: str, attrs: dict[str, str], path: Path) -> None:
        """Record one `<request index response>` of `junction`."""
        raw = attr_str(attrs, "index", path, "network")
        try:
            index = int(raw)
        except ValueError:
            raise SumoInputError(
                f"network file {path} gives junction {junction!r} a request index {raw[:20]!r} "
                "that is not an integer."
            ) from None
        self.response.setdefault(junction, {})[index] = attr_str(attrs, "response", path, "network")


def right_of_way(
    path: Path,
    lane_ids: list[str],
    lane_index: dict[str, int],
    connections: list[dict[str, str]],
    requests: JunctionRequests,
    group_of_link: dict[tuple[str, int], int],
) -> tuple[dict[str, object], np.ndarray]:
    """The `extra["sumo_right_of_way"]` record (without `group_green`) and, per lane (L,)
    int32, the signal group of the link a vehicle enters by driving onto that lane (-1 for
    lanes that are no junction entry or not signalised)."""
    junctions = sorted(requests.response)
    jpos = {j: k for k, j in enumerate(junctions)}
    by_lane: dict[str, list[dict[str, str]]] = {}
    for c in connections:
        if c.get("from", "").startswith(":") or c.get("to", "").startswith(":"):
            continue
        by_lane.setdefault(f"{c.get('from')}_{c.get('fromLane')}", []).append(c)
    origin: dict[str, tuple[int, int, int, str]] = {}
    entry_group = np.full(len(lane_ids), -1, np.int32)
    for j, inc in requests.inc_lanes.items():
        if j not in jpos:
            continue
        link = 0
        for lane in inc:
            for c in by_lane.get(lane, []):
                group = -1
                if "tl" in c and "linkIndex" in c:
                    group = group_of_link.get((c["tl"], _int(c["linkIndex"], path)), -1)
                via = c.get("via")
                if via is not None and via in lane_index:
                    origin[via] = (jpos[j], link, group, c.get("state", ""))
                    entry_group[lane_index[via]] = group
                link += 1
    for _ in range(MAX_CHAIN):  # later parts of a split internal lane inherit the link
        grew = False
        for c in connections:
            src = f"{c.get('from')}_{c.get('fromLane')}"
            via = c.get("via")
            if src in origin and via is not None and via in lane_index and via not in origin:
                origin[via] = origin[src]
                grew = True
        if not grew:
            break
    lane_link = [[lane_index[ln], *origin[ln]] for ln in sorted(origin, key=lane_index.get)]
    response = [
        [requests.response[j].get(i, "") for i in range(max(requests.response[j]) + 1)]
        for j in junctions
    ]
    return {"junctions": junctions, "response": response, "lane_link": lane_link}, entry_group


def _int(raw: str, path: Path) -> int:
    try:
        return int(raw)
    except ValueError:
        raise SumoInputError(
            f"network file {path} has a <connection> whose linkIndex is not an integer."
        ) from None
