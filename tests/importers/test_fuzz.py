"""Robustness of the SUMO readers: truncated, bit-flipped, hostile and oversized XML always
ends in an `InputFileError` with one sentence naming the file, never a raw exception, a hang
or unbounded memory."""

from __future__ import annotations

import gzip
import tempfile
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sumo_inputs import COLLISIONS, NET, VTYPES, small_fcd_bytes

from sffaudit.errors import InputFileError
from sffaudit.importers import SumoInputError, load_sumo
from sffaudit.importers.sumo_collisions import read_collisions
from sffaudit.importers.sumo_fcd import scan_fcd
from sffaudit.importers.sumo_net import read_net
from sffaudit.importers.sumo_vtypes import read_vtypes
from sffaudit.importers.xmlstream import XmlLimits

SMALL_FCD = (
    small_fcd_bytes(20).rsplit("</timestep>", 1)[0] + "</timestep>\n</fcd-export>\n"
).encode()
NET_BYTES = NET.read_bytes()
VTYPE_BYTES = VTYPES.read_bytes()
COLLISION_BYTES = COLLISIONS.read_bytes()
BAD_NUMBERS = ("nan", "inf", "-inf", "NaN", "1e999", "", "x")


def _read_fcd(path: Path) -> None:
    drive = load_sumo(path, NET, types_path=VTYPES)
    for _ in drive.iter_steps():
        pass


READERS: dict[str, tuple[bytes, Callable[[Path], object]]] = {
    "fcd": (SMALL_FCD, _read_fcd),
    "net": (NET_BYTES, read_net),
    "vtypes": (VTYPE_BYTES, read_vtypes),
    "collisions": (COLLISION_BYTES, read_collisions),
}


def _clean_outcome(reader: Callable[[Path], object], data: bytes, name: str = "in.xml") -> None:
    """Run `reader` on `data`: it may succeed, or fail with one sentence naming the file."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        try:
            reader(path)
        except InputFileError as exc:
            msg = str(exc)
            assert str(path) in msg, msg
            assert "\n" not in msg and msg.endswith("."), msg


@st.composite
def mutations(draw: st.DrawFn, original: bytes) -> bytes:
    n = len(original)
    ways = ["truncate", "flip", "splice"] + (["number"] if b'="' in original else [])
    how = draw(st.sampled_from(ways))
    if how == "truncate":
        return original[: draw(st.integers(0, n - 1))]
    if how == "flip":
        data = bytearray(original)
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, n - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    if how == "splice":
        i = draw(st.integers(0, n))
        junk = draw(
            st.sampled_from(
                [
                    b"<",
                    b">",
                    b'"',
                    b"&",
                    b"&amp;",
                    b"</x>",
                    b"<x/>",
                    b"\x00",
                    b"\xff\xfe",
                    b"]]>",
                    b"<!--",
                    b"<!DOCTYPE a>",
                ]
            )
        )
        return original[:i] + junk + original[i:]
    # replace one attribute value by a bad number
    starts = [i for i in range(n) if original[i : i + 2] == b'="']
    i = draw(st.sampled_from(starts)) + 2
    j = original.index(b'"', i)
    return original[:i] + draw(st.sampled_from(BAD_NUMBERS)).encode() + original[j:]


FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.mark.parametrize("kind", sorted(READERS))
@FUZZ
@given(data=st.data())
def test_mutated_inputs_fail_cleanly(kind: str, data: st.DataObject) -> None:
    original, reader = READERS[kind]
    _clean_outcome(reader, data.draw(mutations(original)))


@FUZZ
@given(data=st.data())
def test_mutated_gzip_fcd_fails_cleanly(data: st.DataObject) -> None:
    packed = gzip.compress(SMALL_FCD, mtime=0)
    _clean_outcome(_read_fcd, data.draw(mutations(packed)), name="fcd.xml.gz")


@pytest.mark.parametrize("kind", sorted(READERS))
def test_truncated_input_is_named(kind: str, tmp_path: Path) -> None:
    original, reader = READERS[kind]
    path = tmp_path / "cut.xml"
    path.write_bytes(original[: len(original) // 2])
    with pytest.raises(SumoInputError, match="not well-formed XML.*truncated"):
        reader(path)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "1e999"])
def test_non_finite_numbers_are_refused(bad: str, tmp_path: Path) -> None:
    cases = {
        "fcd": (SMALL_FCD, b' x="', _read_fcd),
        "net": (NET_BYTES, b' speed="', read_net),
        "vtypes": (VTYPE_BYTES, b' length="', read_vtypes),
        "collisions": (COLLISION_BYTES, b' time="', read_collisions),
    }
    for kind, (original, key, reader) in cases.items():
        i = original.index(key, max(original.find(b"-->"), 0)) + len(key)
        j = original.index(b'"', i)
        path = tmp_path / f"{kind}.xml"
        path.write_bytes(original[:i] + bad.encode() + original[j:])
        with pytest.raises(SumoInputError, match="not a finite number"):
            reader(path)


BOMB = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]>
<fcd-export><timestep time="0"><vehicle id="&lol3;" x="0" y="0" angle="0" speed="0"/>
</timestep></fcd-export>"""
EXTERNAL = b"""<?xml version="1.0"?>
<!DOCTYPE net [<!ENTITY ext SYSTEM "file:///etc/passwd">]><net>&ext;</net>"""


@pytest.mark.parametrize("doc", [BOMB, EXTERNAL, b'<!DOCTYPE net SYSTEM "net.dtd"><net/>'])
@pytest.mark.parametrize("reader", [scan_fcd, read_net, read_vtypes, read_collisions])
def test_dtds_and_entities_are_refused(doc: bytes, reader: Callable, tmp_path: Path) -> None:
    path = tmp_path / "evil.xml"
    path.write_bytes(doc)
    with pytest.raises(SumoInputError, match="refused: it declares a DOCTYPE"):
        reader(path)


def test_huge_attribute_is_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "huge.xml.gz"
    with gzip.open(path, "wb") as f:  # 64 MB of one attribute, 64 KB on disk
        f.write(b'<fcd-export><timestep time="0"><vehicle id="')
        block = b"a" * (1 << 20)
        for _ in range(64):
            f.write(block)
        f.write(b'"/></timestep></fcd-export>')
    tracemalloc.start()
    try:
        with pytest.raises(SumoInputError, match="huge attribute"):
            scan_fcd(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 24 << 20


def test_long_fcd_streams_in_bounded_memory(tmp_path: Path) -> None:
    """A 10k-timestep FCD (about 6 MB of XML) is scanned without holding it."""
    path = tmp_path / "long.xml.gz"
    with gzip.open(path, "wt", compresslevel=1) as f:
        f.write("<fcd-export>\n")
        for k in range(10_000):
            f.write(f'<timestep time="{k * 0.05:.2f}">')
            for v in range(5):
                f.write(
                    f'<vehicle id="v{v}" x="{k * 0.1:.2f}" y="{v * 4}.00" angle="90.00" '
                    'type="t" speed="2.00" lane="e_0"/>'
                )
            f.write("</timestep>\n")
        f.write("</fcd-export>\n")
    tracemalloc.start()
    try:
        index = scan_fcd(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert index.n_timesteps == 10_000 and len(index.sumo_ids) == 5
    assert peak < 3 << 20


def test_token_limit_is_configurable(tmp_path: Path) -> None:
    path = tmp_path / "v.xml"
    path.write_bytes(b'<additional><vType id="' + b"b" * 300_000 + b'"/></additional>')
    assert len(read_vtypes(path)) == 1
    with pytest.raises(SumoInputError, match="huge attribute"):
        read_vtypes(path, XmlLimits(chunk_bytes=1 << 14, max_token_bytes=1 << 17))


@pytest.mark.parametrize("what", ["fcd", "net", "vtypes", "collisions"])
def test_missing_and_wrong_files(what: str, tmp_path: Path) -> None:
    reader = {
        "fcd": scan_fcd,
        "net": read_net,
        "vtypes": read_vtypes,
        "collisions": read_collisions,
    }[what]
    with pytest.raises(SumoInputError, match="does not exist"):
        reader(tmp_path / "missing.xml")
    with pytest.raises(SumoInputError, match="is a directory"):
        reader(tmp_path)
    other = tmp_path / "other.xml"
    other.write_bytes(b"<routes/>")
    if what == "vtypes":
        assert reader(other) == {}
    else:
        with pytest.raises(SumoInputError, match="has no <"):
            reader(other)
