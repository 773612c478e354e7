"""An oracle for SUMO drives that shares no code with the importer: SUMO's own `sumolib` reads
the network, SUMO's recorded signal states (tls.xml) give the light of each link, and the FCD
is read with ElementTree. It lists every junction entry (a vehicle's front moving from a
normal lane onto a connection's internal lane) with the connection's direction and the state
SUMO showed on its link the step before."""

from __future__ import annotations

import gzip
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sumo


def sumolib():  # noqa: ANN201 - sumolib ships with eclipse-sumo under SUMO_HOME/tools
    tools = str(Path(sumo.SUMO_HOME) / "tools")
    if tools not in sys.path:
        sys.path.append(tools)
    import sumolib as lib

    return lib


@dataclass(frozen=True)
class Entry:
    """Vehicle `vid` entered junction `junction` at `step` by a connection of direction `dir`
    whose link showed `state` the step before; `came_from` / `goes_to` the far nodes."""

    vid: str
    step: int
    junction: str
    dir: str
    state: str
    came_from: str
    goes_to: str


def _states(tls_path: Path) -> dict[str, tuple[np.ndarray, list[str]]]:
    out: dict[str, tuple[list[float], list[str]]] = {}
    for e in ET.parse(tls_path).getroot().iter("tlsState"):
        t, s = out.setdefault(e.get("id", ""), ([], []))
        t.append(float(e.get("time", "0")))
        s.append(e.get("state", ""))
    return {k: (np.array(t), s) for k, (t, s) in out.items()}


def junction_entries(fcd: Path, net_path: Path, tls_path: Path, dt_s: float) -> list[Entry]:
    """Every junction entry of the drive, in time order."""
    net = sumolib().net.readNet(str(net_path), withInternal=True)
    by_via = {}
    for edge in net.getEdges(withInternal=False):
        for lane in edge.getLanes():
            for c in lane.getOutgoing():
                if c.getViaLaneID():
                    by_via[(lane.getID(), c.getViaLaneID())] = c
    states = _states(tls_path)
    last_lane: dict[str, tuple[int, str]] = {}
    out = []
    t0 = None
    with gzip.open(fcd) as f:
        for _ev, step_el in ET.iterparse(f):
            if step_el.tag != "timestep":
                continue
            t = float(step_el.get("time", "0"))
            t0 = t if t0 is None else t0
            k = round((t - t0) / dt_s)
            for v in step_el.iter("vehicle"):
                vid, lane = v.get("id", ""), v.get("lane", "")
                prev = last_lane.get(vid)
                last_lane[vid] = (k, lane)
                if prev is None or prev[0] != k - 1 or prev[1] == lane:
                    continue
                c = by_via.get((prev[1], lane))
                if c is None:
                    continue
                state = "O"
                if c.getTLSID():
                    times, recorded = states[c.getTLSID()]
                    i = int(np.searchsorted(times, t - dt_s + 1e-6, side="right")) - 1
                    state = recorded[max(i, 0)][c.getTLLinkIndex()]
                out.append(
                    Entry(
                        vid,
                        k,
                        c.getFrom().getToNode().getID(),
                        c.getDirection(),
                        state,
                        c.getFrom().getFromNode().getID(),
                        c.getTo().getToNode().getID(),
                    )
                )
            step_el.clear()
    return out


def red_runners(entries: list[Entry]) -> list[Entry]:
    """Entries on red (SUMO's `r`, or `u` red-yellow)."""
    return [e for e in entries if e.state in "ru"]


def permissive_left_against_oncoming(
    entries: list[Entry], a: str, b: str, lo: int, hi: int
) -> str | None:
    """The vehicle of {a, b} that turned left on a permissive green (`g`) while the other drove
    straight on priority green (`G`) from the opposite approach, both entering the same
    junction in steps [lo, hi]; None when that is not the situation."""
    mine = {v: [e for e in entries if e.vid == v and lo <= e.step <= hi] for v in (a, b)}
    for left, straight in ((a, b), (b, a)):
        for el in mine[left]:
            for es in mine[straight]:
                if (
                    el.junction == es.junction
                    and el.dir == "l"
                    and el.state == "g"
                    and es.dir == "s"
                    and es.state == "G"
                    and es.goes_to == el.came_from
                ):
                    return left
    return None
