"""Import the committed SUMO drive and check it against SUMO's own view of it."""

from __future__ import annotations

import gzip
import re

import numpy as np
import pytest
import shapely
from sumo_inputs import COLLISIONS, FCD, NET, VTYPES

from sffaudit.audit.geometry import box_overlap_sat
from sffaudit.errors import ConfigError, OutputExistsError
from sffaudit.importers import SumoInputError, import_sumo, load_sumo
from sffaudit.importers.sumo_collisions import read_collisions
from sffaudit.log.reader import read
from sffaudit.log.types import ActorFlag, ActorKind, EventKind, LightState

GRAZE_AREA_M2 = 0.05  # an unreported overlap must stay below this (a corner touch)


@pytest.fixture(scope="module")
def drive():
    return load_sumo(FCD, NET, collisions_path=COLLISIONS, types_path=VTYPES, ego_id="5")


@pytest.fixture(scope="module")
def steps(drive):
    return list(drive.iter_steps())


def test_import_round_trips_through_the_log(tmp_path) -> None:
    out = tmp_path / "sumo.mcap"
    summary = import_sumo(FCD, NET, out, collisions_path=COLLISIONS, types_path=VTYPES, ego_id="5")
    assert summary.n_steps == 1400 and summary.n_actors == 40 and summary.dt_s == 0.05
    assert summary.n_collisions == 6 and summary.n_collisions_unmatched == 0
    assert not (tmp_path / "sumo.mcap.partial").exists()
    run = read(out)
    assert run.complete and run.meta.source == "sumo" and run.meta.policy == "sumo"
    assert run.meta.ego_id == 5 and run.meta.scenario["sumo_ids"][5] == "5"
    assert run.meta.scenario["fcd"] == "fcd.xml.gz" and len(run.meta.scenario["net_sha256"]) == 64
    assert run.states.n_steps == 1400 and run.states.n_actors == 40
    assert run.road_map.n_lanes == summary.n_lanes
    ego_col = run.states.column(5)
    ego_rows = run.states.valid[:, ego_col]
    assert np.all(run.states.flags[ego_rows, ego_col] & ActorFlag.EGO)
    others = run.states.valid.copy()
    others[:, ego_col] = False
    assert not np.any(run.states.flags[others] & ActorFlag.EGO)
    assert (run.events["kind"] == EventKind.COLLISION.value).sum() == 6
    # signal states from the net's programs: every group shows green and red at some step
    assert run.lights.shape == (1400, 108)
    assert np.all(np.any(run.lights == LightState.GREEN, axis=0))
    assert np.all(np.any(run.lights == LightState.RED, axis=0))
    specs = run.meta.vehicle_specs
    assert specs[str(int(ActorKind.SEDAN))]["max_brake_mps2"] == 8.0  # aggr_car emergencyDecel
    assert specs[str(int(ActorKind.SEDAN))]["wheelbase_m"] == pytest.approx(0.6 * 4.6)


def test_states_match_the_fcd_text(steps, drive) -> None:
    """One vehicle line of the FCD, converted by hand, equals the imported state."""
    text = gzip.decompress(FCD.read_bytes()).decode()
    m = re.search(r'<timestep time="40.00">(.*?)</timestep>', text, re.S)
    assert m is not None
    line = re.search(
        r'<vehicle id="(\w+)" x="([\d.]+)" y="([\d.]+)" angle="([\d.]+)" '
        r'type="(\w+)" speed="([\d.]+)" lane="([^"]+)" acceleration="([-\d.]+)"',
        m.group(1),
    )
    sid, fx, fy, ang, vtype, v, lane, acc = line.groups()
    s = steps[800].states
    assert steps[800].t_s == pytest.approx(40.0)
    j = drive.index.sumo_ids.index(sid)
    r = s.index_of(j)
    length = {"aggr_car": 4.6, "aggr_truck": 7.5, "fire": 8.0}[vtype]
    a = np.radians(float(ang))
    assert s.x[r] == pytest.approx(float(fx) - 0.5 * length * np.sin(a))
    assert s.y[r] == pytest.approx(float(fy) - 0.5 * length * np.cos(a))
    assert s.speed[r] == float(v) and s.accel[r] == float(acc) and s.length[r] == length
    assert s.lane[r] == drive.net.lane_index[lane]


def test_actor_ids_follow_first_appearance(steps) -> None:
    first = {}
    for s in steps:
        for i in s.states.id.tolist():
            first.setdefault(i, s.step)
    order = sorted(first, key=lambda i: (first[i], i))
    assert order == sorted(first)
    assert len(first) == 40


def test_vehicles_sit_on_their_lanes(steps, drive) -> None:
    """Box centres lie near the centre line of the lane SUMO names (not while lane-changing)."""
    rm = drive.net.road_map
    s = steps[900].states
    on = s.lane >= 0
    assert on.all()
    _, _, lateral, _ = rm.project(s.xy[on], lanes=s.lane[on])
    assert np.median(np.abs(lateral)) < 0.2
    assert np.all(np.abs(lateral) < rm.width_m[s.lane[on]])


def test_reported_collisions_are_box_overlaps(steps, drive) -> None:
    """Every SUMO collision starts an overlap of rebuilt boxes within one step; every other
    overlap is a grazing corner contact."""
    episodes: dict[tuple[int, int], list[int]] = {}
    worst_area: dict[tuple[int, int], float] = {}
    for s in steps:
        st = s.states
        i, j = np.triu_indices(st.n, 1)
        hit, _ = box_overlap_sat(
            st.x[i],
            st.y[i],
            st.yaw[i],
            st.length[i],
            st.width[i],
            st.x[j],
            st.y[j],
            st.yaw[j],
            st.length[j],
            st.width[j],
        )
        i, j = i[hit], j[hit]
        c = st.corners
        for a, b in zip(i.tolist(), j.tolist(), strict=True):
            key = tuple(sorted((int(s.states.id[a]), int(s.states.id[b]))))
            episodes.setdefault(key, []).append(s.step)
            area = shapely.Polygon(c[a]).intersection(shapely.Polygon(c[b])).area
            worst_area[key] = max(worst_area.get(key, 0.0), area)
    reported = {}
    for step, items in drive.collisions.items():
        for a, b, _c in items:
            reported[tuple(sorted((a, b)))] = step
    assert len(reported) == 6
    for key, step in reported.items():
        assert key in episodes, f"SUMO collision {key} at step {step} has no box overlap"
        assert abs(episodes[key][0] - step) <= 1
    unreported = set(episodes) - set(reported)
    assert all(worst_area[k] < GRAZE_AREA_M2 for k in unreported), {
        k: worst_area[k] for k in unreported
    }


def test_net_structure(drive) -> None:
    rm = drive.net.road_map
    idx = drive.net.lane_index
    assert rm.junction[idx["A0A1_0"]] == -1 and rm.junction[idx[":A1_11_0"]] >= 0
    assert rm.left[idx["A0A1_0"]] == idx["A0A1_1"] and rm.right[idx["A0A1_1"]] == idx["A0A1_0"]
    assert idx[":A1_11_0"] in rm.successors(idx["A0A1_0"]).tolist()  # via the connector
    assert idx["A1A2_0"] in rm.successors(idx[":A1_11_0"]).tolist()
    # 9 signalised crossroads x 4 approaches: the right lane's links (right, straight: both
    # G) one group, the left lane's straight (G) and left/turnaround (g) links two more
    assert rm.stop_lane.size == 108 and rm.signal_junction.size == 108
    np.testing.assert_allclose(rm.stop_s, rm.lane_length_m[rm.stop_lane])
    centre = rm.junction_center[rm.junction[idx[":A1_11_0"]]]
    np.testing.assert_allclose(centre, [100.0, 220.0])


def test_types_without_sizes_are_an_error_unless_a_default_size_is_given() -> None:
    with pytest.raises(SumoInputError) as err:
        load_sumo(FCD, NET)
    msg = str(err.value)
    assert "\n" not in msg and str(FCD) in msg and "--default-size" in msg
    assert all(f"'{t}'" in msg for t in ("aggr_car", "aggr_truck", "fire"))
    d = load_sumo(FCD, NET, default_size_m=(4.5, 1.7))
    assert set(d.unknown_types) == {"aggr_car", "aggr_truck", "fire"}
    assert np.all(d.length_m == 4.5) and np.all(d.width_m == 1.7)
    assert d.scenario["types_without_size"] == ["aggr_car", "aggr_truck", "fire"]
    assert d.ego_id == -1 and d.meta().policy == "none" and d.meta().ego_id == -1
    with pytest.raises(SumoInputError, match="positive"):
        load_sumo(FCD, NET, default_size_m=(0.0, 1.7))


def test_kinds_from_vtypes(drive) -> None:
    kinds = {t: int(k) for t, k in zip(drive.index.types, drive.kind, strict=True)}
    assert kinds == {
        "aggr_car": ActorKind.SEDAN,
        "aggr_truck": ActorKind.FIRE_ENGINE,
        "fire": ActorKind.FIRE_ENGINE,
    }


def test_user_errors(tmp_path) -> None:
    with pytest.raises(SumoInputError, match="does not exist"):
        load_sumo(tmp_path / "nope.xml", NET)
    with pytest.raises(ConfigError, match="--ego"):
        load_sumo(FCD, NET, types_path=VTYPES, ego_id="no-such-car")
    out = tmp_path / "x.mcap"
    out.write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        import_sumo(FCD, NET, out)
    assert out.read_bytes() == b"keep"
    assert len(read_collisions(COLLISIONS)) == 6


def test_failed_import_leaves_no_output(tmp_path) -> None:
    text = gzip.decompress(FCD.read_bytes()).decode()
    cut = text.find('<timestep time="20.00">')
    damaged = text[:cut] + re.sub(r'speed="[^"]*"', 'speed="nan"', text[cut:], count=1)
    bad = tmp_path / "bad.xml"
    bad.write_text(damaged)
    out = tmp_path / "out.mcap"
    with pytest.raises(SumoInputError, match="not a finite number"):
        import_sumo(bad, NET, out, types_path=VTYPES)
    assert not out.exists() and not (tmp_path / "out.mcap.partial").exists()


def test_an_import_owns_its_output_while_it_runs(tmp_path) -> None:
    """Another writer holding the output path: the import refuses at once (one line), and the
    existing file is untouched, so two imports to one path never both succeed."""
    from sffaudit.atomic import exclusive
    from sffaudit.errors import OutputError

    out = tmp_path / "drive.mcap"
    out.write_bytes(b"the other writer's file")
    with exclusive(out), pytest.raises(OutputError):
        import_sumo(FCD, NET, out, types_path=VTYPES, force=True)
    assert out.read_bytes() == b"the other writer's file"
    assert not list(tmp_path.glob("*.partial"))
