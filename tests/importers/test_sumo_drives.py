"""Aggressive SUMO drives made by the real `sumo` (tests/fixtures/sumo/make_fixture.py), imported
and audited, checked against SUMO's own records and an oracle that shares no code with the
importer (`sumo_oracle`: sumolib, SUMO's recorded signal states, ElementTree).

`SUMO_DRIVE_DIRS` (paths separated by ":") points the same checks at other drives, e.g. held-out
seeds of the generator: each folder holds fcd.xml.gz, grid.net.xml, vtypes.xml, collisions.xml
and tls.xml. Without it one drive is generated (seed 1, 150 s, about 90 collisions; ~10 s).
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from sumo_inputs import FIXTURE
from sumo_oracle import (
    Entry,
    junction_entries,
    permissive_left_against_oncoming,
    red_runners,
    sumolib,
)

from sffaudit.audit.geometry import contact_onsets, detect_contacts
from sffaudit.audit.result import AuditConfig, AuditResult
from sffaudit.audit.run import audit_file
from sffaudit.importers import import_sumo, load_sumo
from sffaudit.log.reader import RunLog, read
from sffaudit.log.types import LightState

sys.path.insert(0, str(FIXTURE))
from make_fixture import DriveSpec, make  # noqa: E402

DT_S = 0.05
MATCH_STEPS = 2
BODY_TOL_M = 0.1  # FCD positions have two decimals


@dataclass
class Drive:
    folder: Path
    static: bool
    log: RunLog
    result: AuditResult
    entries: list[Entry]


def _folders(tmp: Path) -> list[Path]:
    given = os.environ.get("SUMO_DRIVE_DIRS")
    if given:
        return [Path(p) for p in given.split(":") if p]
    folder = tmp / "seed1"
    make(folder, DriveSpec.drawn(1, end_s=150.0))
    return [folder]


@pytest.fixture(scope="module")
def drives(tmp_path_factory) -> list[Drive]:
    out = []
    for folder in _folders(tmp_path_factory.mktemp("sumo_drives")):
        net = folder / "grid.net.xml"
        kinds = {t.get("type") for t in ET.parse(net).getroot().iter("tlLogic")}
        static = kinds <= {"static"}
        mcap = folder / "drive.mcap"
        import_sumo(
            folder / "fcd.xml.gz",
            net,
            mcap,
            collisions_path=folder / "collisions.xml",
            types_path=folder / "vtypes.xml",
            tls_path=None if static else folder / "tls.xml",
            force=True,
        )
        log = read(mcap)
        result = audit_file(mcap, AuditConfig())
        entries = junction_entries(folder / "fcd.xml.gz", net, folder / "tls.xml", DT_S)
        out.append(Drive(folder, static, log, result, entries))
    return out


@dataclass(frozen=True)
class Record:
    """One SUMO collision record: step, SUMO ids, each body's front and back (2,) [m]."""

    step: int
    collider: str
    victim: str
    points: dict[str, np.ndarray]


def _sumo_records(d: Drive) -> list[Record]:
    t0 = float(d.log.meta.scenario["time_offset_s"])
    out = []
    for c in ET.parse(d.folder / "collisions.xml").getroot().iter("collision"):
        pts = {
            k: np.array([float(v) for v in c.get(k, "nan,nan").split(",")])
            for k in ("colliderFront", "colliderBack", "victimFront", "victimBack")
        }
        step = round((float(c.get("time", "0")) - t0) / DT_S)
        out.append(Record(step, c.get("collider", ""), c.get("victim", ""), pts))
    return out


def _our(d: Drive) -> dict[str, int]:
    return {s: j for j, s in enumerate(d.log.meta.scenario["sumo_ids"])}


def test_the_drives_are_what_the_checks_need(drives) -> None:
    for d in drives:
        assert len(_sumo_records(d)) >= 20
        assert red_runners(d.entries), "no red-light runner"
        assert any(e.dir == "l" and e.state == "g" for e in d.entries)


def test_bodies_are_where_sumo_has_them(drives) -> None:
    """SUMO writes both bodies' front and back into each collision record: our boxes have the
    same front bumper and the same back (the rear follows the driven path, also on curved
    junction lanes)."""
    for d in drives:
        s, our = d.log.states, _our(d)
        worst = 0.0
        for rec in _sumo_records(d):
            row = int(np.searchsorted(s.steps, rec.step))
            for vid, who in ((rec.collider, "collider"), (rec.victim, "victim")):
                front, back = rec.points[who + "Front"], rec.points[who + "Back"]
                c = s.column(our[vid])
                u = np.array([np.cos(s.yaw[row, c]), np.sin(s.yaw[row, c])])
                half = 0.5 * s.length[row, c] * u
                centre = np.array([s.x[row, c], s.y[row, c]])
                worst = max(
                    worst,
                    float(np.hypot(*(centre + half - front))),
                    float(np.hypot(*(centre - half - back))),
                )
        assert worst < BODY_TOL_M, worst


def test_every_sumo_collision_is_a_contact_the_audit_finds(drives) -> None:
    """The audit's own contact detection has the pair in contact within +-2 steps of each SUMO
    record, and at most one contact per 10 SUMO collisions that SUMO did not report."""
    for d in drives:
        s, our = d.log.states, _our(d)
        on = contact_onsets(detect_contacts(s, 0.0))
        episodes: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for r, last, a, b in zip(on["row"], on["last_row"], on["a"], on["b"], strict=True):
            key = tuple(sorted((int(s.ids[a]), int(s.ids[b]))))
            episodes.setdefault(key, []).append((int(s.steps[r]), int(s.steps[last])))
        records = _sumo_records(d)
        for rec in records:
            key = tuple(sorted((our[rec.collider], our[rec.victim])))
            assert any(
                lo - MATCH_STEPS <= rec.step <= hi + MATCH_STEPS for lo, hi in episodes.get(key, [])
            ), rec
        sources = Counter(c.source for c in d.result.collisions)
        assert sources["log"] == 0
        assert sources["geometry"] <= len(records) / 10, sources


def test_one_collision_one_row(drives) -> None:
    """Each SUMO record is merged into exactly one collision of its pair, and no pair has two
    collisions whose contact episodes overlap."""
    for d in drives:
        our = _our(d)
        rows = [c for c in d.result.collisions if c.source != "geometry"]
        pairs = {tuple(sorted((our[r.collider], our[r.victim]))) for r in _sumo_records(d)}
        assert {(c.a_id, c.b_id) for c in rows} == pairs
        per_pair = Counter((c.a_id, c.b_id) for c in d.result.collisions)
        for (a, b), n in per_pair.items():
            steps = sorted(c.step for c in d.result.collisions if (c.a_id, c.b_id) == (a, b))
            assert n == 1 or min(np.diff(steps)) > MATCH_STEPS


def test_penetration_is_the_impact_depth(drives) -> None:
    """No deeper than the two bodies can close in the first two steps of contact (relative
    speed of the centres plus 3 m/s for turning corners), however long they overlap after."""
    for d in drives:
        s = d.log.states
        for c in d.result.collisions:
            if c.source == "log":
                continue
            ca, cb = s.column(c.a_id), s.column(c.b_id)
            rows = np.arange(max(c.row - 1, 0), min(c.row + 3, s.n_steps))
            va = s.speed[rows, ca] * np.stack([np.cos(s.yaw[rows, ca]), np.sin(s.yaw[rows, ca])])
            vb = s.speed[rows, cb] * np.stack([np.cos(s.yaw[rows, cb]), np.sin(s.yaw[rows, cb])])
            closing = float(np.max(np.hypot(*(va - vb)))) + 3.0
            assert c.penetration_m <= 2 * closing * DT_S + 0.05, c


def test_signal_states_are_sumos(drives) -> None:
    """The lights computed from the network's programs equal SUMO's recorded states."""
    for d in drives:
        if not d.static:
            continue
        from_tls = load_sumo(
            d.folder / "fcd.xml.gz",
            d.folder / "grid.net.xml",
            types_path=d.folder / "vtypes.xml",
            tls_path=d.folder / "tls.xml",
        ).light_table()
        assert np.array_equal(from_tls, d.log.lights)
        assert np.any(d.log.lights == LightState.RED) and np.any(d.log.lights == LightState.GREEN)


def test_red_light_events_are_sumos_red_runners(drives) -> None:
    for d in drives:
        our = _our(d)
        ev = d.log.events[d.log.events["kind"] == "red_light"]
        logged = set(zip(ev["actor"].astype(int), ev["step"].astype(int), strict=True))
        assert logged == {(our[e.vid], e.step) for e in red_runners(d.entries)}
        assert d.result.metrics["red_light_violations"].value == len(logged)


def test_red_light_runners_are_at_fault(drives) -> None:
    window = int(round(AuditConfig().blame_window_s / DT_S))
    for d in drives:
        sid = d.log.meta.scenario["sumo_ids"]
        reds = red_runners(d.entries)
        n = 0
        for c in d.result.collisions:
            a, b = sid[c.a_id], sid[c.b_id]
            ran = {e.vid for e in reds if e.vid in (a, b) and c.step - window <= e.step <= c.step}
            if len(ran) == 1:
                n += 1
                assert {sid[x] for x in c.at_fault} == ran, c.verdict
        assert n > 0


def test_permissive_left_turners_are_at_fault_against_oncoming_traffic(drives) -> None:
    window = int(round(AuditConfig().blame_window_s / DT_S))
    for d in drives:
        sid = d.log.meta.scenario["sumo_ids"]
        reds = {e.vid for e in red_runners(d.entries)}
        n = 0
        for c in d.result.collisions:
            a, b = sid[c.a_id], sid[c.b_id]
            left = permissive_left_against_oncoming(d.entries, a, b, c.step - window, c.step)
            if left is None or {a, b} & reds:
                continue
            n += 1
            assert [sid[x] for x in c.at_fault] == [left], c.verdict
            assert c.basis == "right_of_way"
        assert n > 0


def test_junction_link_indices_are_sumolibs() -> None:
    """The right-of-way table numbers each junction's links as sumolib does."""
    from sffaudit.importers.sumo_net import read_net

    path = FIXTURE / "grid.net.xml"
    sn = read_net(path)
    row = sn.road_map.extra["sumo_right_of_way"]
    ids = sn.road_map.extra["sumo_lane_ids"]
    net = sumolib().net.readNet(str(path), withInternal=True)
    by_via = {
        c.getViaLaneID(): c
        for e in net.getEdges(withInternal=False)
        for ln in e.getLanes()
        for c in ln.getOutgoing()
    }
    checked = 0
    for lane, j, link, _group, _state in row["lane_link"]:
        c = by_via.get(ids[lane])
        if c is None:
            continue  # a later part of a split junction lane
        node = c.getFrom().getToNode()
        assert (row["junctions"][j], link) == (node.getID(), node.getLinkIndex(c))
        checked += 1
    assert checked == 192
