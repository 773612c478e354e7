"""The wire-format encoders (sffaudit.log.wire) write exactly the bytes protobuf writes, and what
they write reads back: random columns with N = 0, negative ids and lanes, extreme values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sffaudit.errors import InvalidStateError
from sffaudit.log import codec, wire
from sffaudit.log.types import ActorStates, Decision, TrafficLights

INT64 = st.integers(-(2**63), 2**63 - 1)
FINITE = st.floats(allow_nan=False, allow_infinity=False)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


def _ints(dtype: type, n: int) -> st.SearchStrategy[np.ndarray]:
    info = np.iinfo(dtype)
    values = st.one_of(
        st.integers(-2, 130).filter(lambda v: info.min <= v <= info.max),
        st.integers(int(info.min), int(info.max)),
    )
    return hnp.arrays(dtype, n, elements=values)


def _floats(n: int) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, n, elements=FINITE)


@st.composite
def actor_states(draw: st.DrawFn, max_n: int = 40) -> ActorStates:
    n = draw(st.integers(0, max_n))
    cols = {
        "id": draw(_ints(np.int64, n)),
        "kind": draw(_ints(np.int8, n)),
        "lane": draw(_ints(np.int32, n)),
        "flags": draw(_ints(np.uint32, n)),
    }
    for f in codec.FLOAT_STATE_COLUMNS:
        cols[f] = draw(_floats(n))
    return ActorStates(**cols)


@st.composite
def traffic_lights(draw: st.DrawFn) -> TrafficLights:
    n = draw(st.integers(0, 60))
    return TrafficLights(ids=draw(_ints(np.int32, n)), state=draw(_ints(np.int8, n)))


# term names over a two-letter alphabet, so that one name is often a prefix of another
TERM_NAMES = st.one_of(st.text(alphabet="ab", max_size=4), st.text(max_size=12))


@st.composite
def decisions(draw: st.DrawFn) -> Decision:
    return Decision(
        step=draw(INT64),
        policy=draw(st.text(max_size=30)),
        nominal_accel_mps2=draw(ANY_FLOAT),
        nominal_steer_rad=draw(ANY_FLOAT),
        accel_mps2=draw(ANY_FLOAT),
        steer_rad=draw(ANY_FLOAT),
        binding_actor=draw(INT64),
        rho=draw(ANY_FLOAT),
        force=tuple(draw(st.lists(ANY_FLOAT, min_size=4, max_size=4))),
        margin=draw(ANY_FLOAT),
        rationale=draw(st.text(max_size=200)),
        terms=draw(st.dictionaries(TERM_NAMES, ANY_FLOAT, max_size=8)),
    )


@settings(max_examples=200, deadline=None)
@given(step=INT64, t_s=ANY_FLOAT, states=actor_states())
@example(step=0, t_s=0.0, states=ActorStates.empty())
@example(step=-1, t_s=-0.0, states=ActorStates.empty())
def test_states_bytes_equal_protobuf(step: int, t_s: float, states: ActorStates) -> None:
    want = codec.encode_states_pb(step, t_s, states)
    assert wire.states_bytes(step, t_s, states) == want
    assert codec.encode_states(step, t_s, states) == want


@settings(max_examples=100, deadline=None)
@given(steps=st.lists(st.integers(0, 2**40), min_size=1, max_size=6, unique=True).map(sorted),
       data=st.data())  # fmt: skip
def test_states_read_back(steps: list[int], data: st.DataObject) -> None:
    runs = [data.draw(actor_states(max_n=12)) for _ in steps]
    payloads = [codec.encode_states(k, k * 0.05, s) for k, s in zip(steps, runs, strict=True)]
    cols = codec.decode_states(payloads, "test")
    np.testing.assert_array_equal(cols["step"], steps)
    np.testing.assert_array_equal(cols["t_s"], [k * 0.05 for k in steps])
    np.testing.assert_array_equal(cols["n"], [s.n for s in runs])
    for f in ActorStates.field_names():
        want = np.concatenate([getattr(s, f) for s in runs])
        assert cols[f].dtype == want.dtype, f
        np.testing.assert_array_equal(cols[f], want, err_msg=f)


@settings(max_examples=200, deadline=None)
@given(step=INT64, t_s=ANY_FLOAT, lights=traffic_lights())
def test_lights_bytes_equal_protobuf(step: int, t_s: float, lights: TrafficLights) -> None:
    want = codec.encode_lights_pb(step, t_s, lights)
    assert wire.lights_bytes(step, t_s, lights) == want
    assert codec.encode_lights(step, t_s, lights) == want


@settings(max_examples=100, deadline=None)
@given(step=INT64, states=actor_states(max_n=8), lights=st.none() | traffic_lights())
def test_states_and_lights_in_one_call(
    step: int, states: ActorStates, lights: TrafficLights | None
) -> None:
    want = (
        codec.encode_states_pb(step, 1.5, states),
        None if lights is None else codec.encode_lights_pb(step, 1.5, lights),
    )
    assert codec.encode_states_and_lights(step, 1.5, states, lights) == want
    if lights is not None:  # a light list (no fast path) beside canonical states
        odd = TrafficLights(ids=lights.ids.tolist(), state=lights.state.tolist())
        assert codec.encode_states_and_lights(step, 1.5, states, odd) == want


@settings(max_examples=300, deadline=None)
@given(decision=decisions(), t_s=ANY_FLOAT)
def test_decision_bytes_equal_protobuf(decision: Decision, t_s: float) -> None:
    assert codec.encode_decision(decision, t_s) == codec.encode_decision_pb(decision, t_s)


def test_term_order_puts_a_prefix_after_its_extensions() -> None:
    terms = {"a": 1.0, "ab": 2.0, "": 3.0, "b": 4.0, "abc": 0.0, "B": -0.0}
    d = Decision(3, "sff", 0.0, 0.0, 0.0, 0.0, terms=terms)
    assert codec.encode_decision(d, 0.15) == codec.encode_decision_pb(d, 0.15)
    order = sorted((k.encode() for k in terms), key=wire.upb_map_order)
    assert order == [b"B", b"abc", b"ab", b"a", b"b", b""]


def test_odd_inputs_take_the_protobuf_path() -> None:
    """Non-canonical dtypes, non-contiguous columns, lists and unequal lengths: same bytes."""
    rng = np.random.default_rng(0)
    n = 7
    base = {
        "id": np.arange(n, dtype=np.int64) - 3,
        "kind": np.arange(n, dtype=np.int8),
        "lane": np.arange(n, dtype=np.int32) - 2,
        "flags": np.arange(n, dtype=np.uint32),
        **{f: rng.normal(size=n) for f in codec.FLOAT_STATE_COLUMNS},
    }
    variants = [
        {**base, "kind": base["kind"].astype(np.int64)},
        {**base, "x": rng.normal(size=2 * n)[::2]},  # strided view
        {**base, "y": base["y"].astype(np.float32)},
        {**base, "lane": base["lane"][:-1]},  # columns of unequal length
    ]
    for cols in variants:
        s = ActorStates(**cols)
        assert wire.states_bytes(5, 0.25, ActorStates(**cols)) is None
        assert codec.encode_states(5, 0.25, s) == codec.encode_states_pb(5, 0.25, s)
    for lights in (
        TrafficLights(ids=[3, 1, 2], state=[0, 1, 2]),
        TrafficLights(ids=np.array([3, 1], dtype=np.int64), state=np.array([0, 2], np.int8)),
        TrafficLights(ids=np.array([3, 1], dtype=np.int32), state=np.array([0], np.int8)),
    ):
        assert wire.lights_bytes(9, 0.45, lights) is None
        assert codec.encode_lights(9, 0.45, lights) == codec.encode_lights_pb(9, 0.45, lights)
    with pytest.raises(ValueError):  # as protobuf: int64 out of range
        codec.encode_states(2**63, 0.0, ActorStates.empty())


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_state_names_the_step(bad: float) -> None:
    rng = np.random.default_rng(1)
    s = ActorStates.from_arrays(
        id=[4, 9, 2],
        kind=[0, 1, 2],
        lane=[0, -1, 3],
        flags=[0, 1, 0],
        **{f: rng.uniform(1, 2, 3) for f in codec.FLOAT_STATE_COLUMNS},
    )
    bad_s = s.replace(speed=np.array([1.0, bad, 2.0]))
    for encode in (codec.encode_states, codec.encode_states_pb):
        with pytest.raises(InvalidStateError, match=r"Step 12: .*'speed'.*actor id 9"):
            encode(12, 0.6, bad_s)
    assert wire.states_bytes(12, 0.6, bad_s) is None


def test_decision_force_length_checked() -> None:
    d = Decision(1, "sff", 0.0, 0.0, 0.0, 0.0, force=(1.0, 2.0))
    for encode in (codec.encode_decision, codec.encode_decision_pb):
        with pytest.raises(ValueError, match="4 components"):
            encode(d, 0.05)
    with pytest.raises(ValueError):
        codec.encode_decision(Decision(1, "sff", 0.0, 0.0, 0.0, 0.0, binding_actor=2**63), 0.0)
