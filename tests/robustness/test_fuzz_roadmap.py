"""Town attachments: `RoadMap.from_json_dict` on hostile JSON structure, and `read` on an
otherwise valid MCAP whose town.json bytes are damaged."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from sffaudit.errors import LogFormatError
from sffaudit.log import read
from sffaudit.log.roadmap import RoadMap

from ._support import FUZZ, clean_outcome, damaged, log_bytes, relink_log, road_map

SOURCE = "fuzzed/town.json"
BASE = road_map().to_json_dict()
TOWN = json.dumps(BASE).encode()


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key/index path in the JSON tree (the root excluded)."""
    out: list[tuple] = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        out.append((*prefix, k))
        if isinstance(v, dict | list) and len(out) < 400:
            out += _paths(v, (*prefix, k))
    return out


PATHS = _paths(BASE)


def _deep(depth: int) -> Any:
    v: Any = 0
    for _ in range(depth):
        v = [v]
    return v


def hostile_values(small_ints: bool) -> st.SearchStrategy[Any]:
    ints = st.integers(-128, 127) if small_ints else st.integers(-(2**70), 2**70)
    floats = (
        st.one_of(st.floats(-100.0, 100.0), st.just(math.nan))
        if small_ints
        else st.floats(allow_nan=True, allow_infinity=True)
    )
    return st.one_of(
        st.none(),
        st.booleans(),
        ints,
        floats,
        st.text(max_size=5),
        st.lists(ints, max_size=4),
        st.lists(st.lists(floats, max_size=3), max_size=3),
        st.dictionaries(st.text(max_size=3), ints, max_size=2),
        st.integers(1, 60).map(_deep),
        st.just([[0.0, 0.0]] * 20_000),  # a huge list
    )


@st.composite
def hostile_maps(draw: st.DrawFn, small_ints: bool) -> Any:
    d = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        node = d
        try:
            for k in path[:-1]:
                node = node[k]
            if draw(st.booleans()) and isinstance(node, dict | list):
                del node[path[-1]]
            else:
                node[path[-1]] = draw(hostile_values(small_ints))
        except (KeyError, IndexError, TypeError):
            pass  # an earlier change removed or replaced this path
    if draw(st.integers(0, 9)) == 0:
        return draw(hostile_values(small_ints))  # not even an object
    return d


def _from_dict(d: Any) -> str:
    try:
        rm = RoadMap.from_json_dict(d, source=SOURCE)
    except LogFormatError as exc:
        msg = str(exc)
        assert SOURCE in msg and "\n" not in msg, msg
        return "LogFormatError"
    rm.check()  # what it accepted is a consistent map
    assert rm.n_lanes >= 1
    assert (rm.lane_length_m >= 0).all()
    rm.pose_at([0], [1.0])
    return "ok"


def test_the_base_map_round_trips() -> None:
    assert _from_dict(copy.deepcopy(BASE)) == "ok"


@settings(FUZZ, max_examples=400)
@given(hostile_maps(small_ints=True))
def test_hostile_structure_is_a_log_format_error(d: Any) -> None:
    event(_from_dict(d))


@settings(FUZZ, max_examples=200)
@given(hostile_maps(small_ints=False))
def test_hostile_structure_with_huge_numbers(d: Any) -> None:
    _from_dict(d)


@pytest.mark.parametrize(
    ("field", "value"),
    [("left", 2**31), ("turn", 300), ("junction", math.inf), ("successors", [2**40])],
)
def test_out_of_range_integer_field(field: str, value: Any) -> None:
    d = copy.deepcopy(BASE)
    d["lanes"][0][field] = value
    assert _from_dict(d) == "LogFormatError"


@pytest.mark.parametrize(
    ("where", "value"),
    [
        (("lanes", 0, "speed_limit_mps"), math.nan),
        (("stop_lines", 0, "s_m"), math.nan),
        (("junctions", 0, "radius_m"), math.inf),
        (("lanes", 2, "junction"), 7),
        (("signals", 0, "junction"), 7),
    ],
)
def test_accepted_maps_have_finite_data_and_valid_junctions(where: tuple, value: Any) -> None:
    d = copy.deepcopy(BASE)
    node = d
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] = value
    assert _from_dict(d) == "LogFormatError"


# ------------------------------------------------------------------ town.json inside a log
def _read(path):  # noqa: ANN001, ANN202
    return read(path)


@pytest.mark.parametrize(
    "town",
    [
        b"",
        b"\xff\xfe not utf-8",
        b"{not json",
        b"[1, 2, 3]",
        b'{"format": "sffaudit.roadmap/1", "lanes": NaN}',
        b'{"format": "sffaudit.roadmap/1", "lanes": [{"points": Infinity}]}',
        b"[" * 100_000 + b"]" * 100_000,
        json.dumps({**BASE, "lanes": []}).encode(),
        json.dumps({**BASE, "format": "sffaudit.roadmap/0"}).encode(),
    ],
)
def test_bad_town_json_in_a_valid_log(town: bytes) -> None:
    assert clean_outcome(_read, relink_log(log_bytes(), town=town)) == "LogFormatError"


def test_missing_town_json() -> None:
    assert clean_outcome(_read, relink_log(log_bytes(), drop_town=True)) == "LogFormatError"


@settings(FUZZ, max_examples=150)
@given(damaged(TOWN))
def test_damaged_town_bytes_in_a_valid_log(town: bytes) -> None:
    event(clean_outcome(_read, relink_log(log_bytes(), town=town)))
