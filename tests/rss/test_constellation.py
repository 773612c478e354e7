"""`constellation.relative_position`: the ego's position codes and gaps, with ad-rss's 1 mm
precision (a gap below it is an overlap)."""

from __future__ import annotations

from sffaudit.rss import constellation as cs


def _lon(ego_min: float, ego_max: float, obj_min: float, obj_max: float) -> tuple[int, float]:
    c, gap = cs.relative_position(ego_min, ego_max, obj_min, obj_max)
    return int(cs.LON_CODE[c]), gap


def test_ego_ahead_behind_and_overlapping() -> None:
    assert _lon(20.0, 24.5, 10.0, 14.0) == (cs.LON_IN_FRONT, 6.0)
    assert _lon(0.0, 4.5, 10.0, 14.0) == (cs.LON_AT_BACK, 5.5)
    assert _lon(12.0, 16.5, 10.0, 14.0) == (cs.LON_OVERLAP_FRONT, 0.0)
    assert _lon(8.0, 12.5, 10.0, 14.0) == (cs.LON_OVERLAP_BACK, 0.0)
    assert _lon(9.0, 15.0, 10.0, 14.0) == (cs.LON_OVERLAP, 0.0)


def test_a_gap_below_one_millimetre_is_an_overlap() -> None:
    assert _lon(14.0005, 18.5, 10.0, 14.0)[0] == cs.LON_OVERLAP_FRONT
    assert _lon(14.002, 18.5, 10.0, 14.0)[0] == cs.LON_IN_FRONT


def test_lateral_codes_grow_to_the_right() -> None:
    c, gap = cs.relative_position(3.0, 5.0, 0.0, 2.0)  # ego's range right of the object's
    assert (int(cs.LAT_CODE[c]), gap) == (cs.LAT_AT_RIGHT, 1.0)
    c, _ = cs.relative_position(0.0, 2.0, 3.0, 5.0)
    assert int(cs.LAT_CODE[c]) == cs.LAT_AT_LEFT
