"""Our post-encroachment time against CommonRoad-CriMe 0.4.5's `PET` on junction passages
recorded by the simulator (autopilot ego, high aggression, seeds SEEDS, STEPS steps each).

Scenes (`sffaudit.metrics.crime_pet`): "cross", two actors through conflicting connectors of one
junction, both passages whole; "cut", such a pair in a window that holds only the first
passage; "clear", two actors on connectors of one junction that do not conflict, at the same
time. The conflicting connectors are the audit's (`sffaudit.rss.conflicts`); the conflict area
is the overlap of the two lane strips, which CriMe gets as the two lanelets' polygons.

The shared definition: PET = entry of the second - exit of the first, at the scene's time
steps, the boxes' occupancy of the conflict area by polygon intersection. Where they differ:
- entry: ours is the first occupied step, CriMe's the step before it (`ET.get_ca_time_info`,
  `max(i - 1, 0)`); the exit is the first free step for both. So CriMe's PET = ours - one step.
- overlap: where both occupy the area at one step, our PET is 0 and CriMe's difference is
  negative, which it reports as inf (as it does for "no encroachment").
- CriMe infers the conflict area from the lanelets that contain each vehicle's centre
  (`ET.get_ca`, `get_dir_lanelet_id`); a car whose centre is off its logged lane (an NPC
  changing lanes in the junction) can make it pick the lanelet it came from and find an empty
  area (inf). Such scenes (`Picked.on_lanes` False, our geometry) are counted, not compared.
- commonroad-io's `Lanelet.orientation_by_position` asserts that a point lies between the
  lanelet's end caps through `arccos` of a dot product; a point on a straight centre line (our
  simulated cars drive on them) rounds the dot product above 1, arccos gives NaN and the
  assertion fails. CriMe raises for such scenes; they are counted and left out (few).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("commonroad_crime")

from sffaudit.log import read  # noqa: E402
from sffaudit.metrics.crime_bridge import crime_values  # noqa: E402
from sffaudit.metrics.crime_pet import pet_scenes  # noqa: E402
from sffaudit.metrics.pet import pair_pet, track  # noqa: E402
from sffaudit.record import record_run  # noqa: E402
from sffaudit.rss.conflicts import ConflictTables  # noqa: E402

SEEDS = (11, 12)
STEPS = 3000
PER_LOG = {"cross": 70, "cut": 8, "clear": 8}
MAX_SPAN_S = 12.0
CRIME_RAISES = "AssertionError() in orientation_by_position"  # module docstring


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory) -> list[dict]:
    """One record per scene: kind, ours (PET [s], who left first), CriMe's value or error."""
    rows, scenes = [], []
    for seed in SEEDS:
        path = tmp_path_factory.mktemp("pet") / f"autopilot_high_{seed}.mcap"
        record_run(path, policy="autopilot", aggression="high", seed=seed, steps=STEPS,
                   town="classic")  # the long runs with many crossings this count needs
        log = read(path)
        zones = ConflictTables.of(log.road_map).kernel
        s = log.states
        for p in pet_scenes(log, zones, PER_LOG, max_span_s=MAX_SPAN_S):
            first, last = p.rows_span
            span = np.arange(first, last + 1)
            found = pair_pet(log.road_map, zones, s.t_s[span], track(s, span, p.a),
                             track(s, span, p.b))  # fmt: skip
            _, kind, _, _, x, y = p.scenes[0].name.split(":")
            mine = [r for r in found if (r["lane_a"], r["lane_b"]) == (int(x), int(y))]
            rows.append({"seed": seed, "name": p.scenes[0].name, "kind": kind, "dt": log.dt_s,
                         "found": found, "ours": mine[0]["pet_s"] if mine else math.inf,
                         "first": mine[0]["first"] if mine else -1,
                         "on_lanes": p.on_lanes})  # fmt: skip
            scenes.append(p.scenes[0])
    for row, value in zip(rows, crime_values(scenes), strict=True):
        row["crime"] = value["PET"]
        row["error"] = value.get("error:PET") or value.get("error:scene")
    return rows


def _compared(rows: list[dict], kind: str) -> list[dict]:
    return [r for r in rows if r["kind"] == kind and r["error"] is None]


def test_crime_raises_only_on_its_lanelet_orientation_assertion(evaluated) -> None:
    errors = [r["error"] for r in evaluated if r["error"] is not None]
    assert all(e == CRIME_RAISES for e in errors), set(errors)
    assert len(errors) <= 0.05 * len(evaluated)


def test_crossing_pet_is_crimes_plus_one_step(evaluated) -> None:
    crossing = _compared(evaluated, "cross")
    rows = [r for r in crossing if r["on_lanes"]]
    assert len(rows) >= 0.9 * len(crossing)  # off-lane centres are the exception
    ours = np.array([r["ours"] for r in rows])
    theirs = np.array([r["crime"] for r in rows])
    dt = np.array([r["dt"] for r in rows])
    gap = ours >= dt - 1e-9  # the second entered at least one step after the first left
    assert np.isfinite(ours).all()  # both passages are whole in these windows
    both = gap & np.isfinite(theirs)
    assert both.sum() >= 100
    assert np.array_equal(gap, np.isfinite(theirs))  # ours 0 (overlap) <-> CriMe inf
    # CriMe rounds to 1e-4 s
    assert np.abs(theirs[both] - (ours[both] - dt[both])).max() <= 1e-4 + 1e-9
    first = np.array([r["first"] for r in rows])[both]
    assert (first == 0).sum() >= 10 and (first == 1).sum() >= 10  # CriMe's two cases
    assert ours[both].min() < 2.0 and ours[both].max() > 6.0  # tight and loose passages


@pytest.mark.parametrize("kind", ["cut", "clear"])
def test_no_encroachment_is_inf_for_both(evaluated, kind: str) -> None:
    rows = _compared(evaluated, kind)
    assert len(rows) >= 10
    for r in rows:
        assert all(math.isinf(f["pet_s"]) for f in r["found"]), r
        assert math.isinf(r["crime"]), r
