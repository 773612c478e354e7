"""Post-encroachment time: entry/exit arithmetic and conflict areas from the road map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sffaudit.log import read
from sffaudit.metrics.pet import (
    box_polygons,
    conflict_area,
    lane_strip,
    occupancy,
    pair_pet,
    pet_from_occupancy,
)

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample.mcap"


def _mask(T: int, on: tuple[int, int] | None) -> np.ndarray:
    m = np.zeros(T, bool)
    if on:
        m[on[0] : on[1]] = True
    return m


def test_pet_is_entry_of_the_second_minus_exit_of_the_first() -> None:
    t = np.arange(40) * 0.1
    cases = [  # (A occupies steps, B occupies steps) -> PET [s], who left first
        ((2, 8), (15, 20), 0.7, 0),  # A out at step 8 (0.8 s), B in at 15 (1.5 s)
        ((25, 30), (5, 12), 1.3, 1),  # B first: out at 1.2 s, A in at 2.5 s
        ((2, 8), (8, 12), 0.0, 0),  # B enters the step A leaves
        ((2, 10), (6, 12), 0.0, -1),  # both inside at once: PET 0
        ((2, 8), None, np.inf, -1),  # B never enters
    ]
    a = np.stack([_mask(40, c[0]) for c in cases])
    b = np.stack([_mask(40, c[1]) for c in cases])
    pet, first = pet_from_occupancy(a, b, t)
    assert pet == pytest.approx([c[2] for c in cases], abs=1e-12)
    assert first.tolist() == [c[3] for c in cases]
    # an actor still inside at the end never exits: the other cannot follow it
    pet, _ = pet_from_occupancy(_mask(40, (30, 40))[None], _mask(40, (2, 5))[None], t)
    assert pet[0] == pytest.approx(3.0 - 0.5)


@pytest.fixture(scope="module")
def town():
    from simulator.lanes import LaneGeometry  # the road map's conflict zones

    rm = read(SAMPLE).road_map
    return rm, LaneGeometry.of(rm)


def test_conflict_area_of_crossing_connectors(town) -> None:
    rm, zones = town
    conn = np.flatnonzero(rm.junction >= 0)
    pairs = [(a, b) for a in conn for b in conn if a < b and zones.conflict[a, b]]
    areas = {p: conflict_area(rm, zones, *p) for p in pairs}
    crossing = [p for p, g in areas.items() if g is not None]
    assert len(crossing) > 20
    for a, b in crossing[:20]:
        g = areas[(a, b)]
        # inside both lane strips, within what two full strips share
        full = lane_strip(rm, a).intersection(lane_strip(rm, b))
        assert g.area > 0 and g.area <= full.area + 1e-6
    assert conflict_area(rm, zones, conn[0], conn[0]) is None


def test_pair_pet_of_two_cars_crossing_one_after_the_other(town) -> None:
    rm, zones = town
    conn = np.flatnonzero(rm.junction >= 0)
    a, b = next(
        (a, b) for a in conn for b in conn
        if zones.conflict[a, b] and conflict_area(rm, zones, a, b) is not None
        and rm.lane_length_m[a] > 15 and rm.lane_length_m[b] > 15
    )  # fmt: skip
    t = np.arange(200) * 0.05
    area = conflict_area(rm, zones, a, b)

    def drive(lane: int, t0_s: float) -> dict:
        s_m = np.clip((t - t0_s) * 8.0, 0.0, rm.lane_length_m[lane])
        x, y, yaw = rm.pose_at(np.full(t.size, lane), s_m)
        return {"x": x, "y": y, "yaw": yaw, "length": np.full(t.size, 4.5),
                "width": np.full(t.size, 1.9), "lane": np.full(t.size, lane),
                "valid": (t >= t0_s) & (s_m < rm.lane_length_m[lane])}  # fmt: skip

    car_a, car_b = drive(a, 0.0), drive(b, 4.0)
    got = [r for r in pair_pet(rm, zones, t, car_a, car_b) if (r["lane_a"], r["lane_b"]) == (a, b)]
    assert len(got) == 1 and got[0]["first"] == 0
    # expected from the occupancy of each box in the area, step by step
    occ = occupancy(
        np.stack([box_polygons(**{k: c[k] for k in ("x", "y", "yaw", "length", "width")})
                  for c in (car_a, car_b)]),
        np.stack([car_a["valid"], car_b["valid"]]), np.array([area, area], dtype=object),
    )  # fmt: skip
    a_out = t[np.flatnonzero(occ[0])[-1] + 1]
    b_in = t[np.flatnonzero(occ[1])[0]]
    assert got[0]["pet_s"] == pytest.approx(b_in - a_out, abs=1e-9) and got[0]["pet_s"] > 0
