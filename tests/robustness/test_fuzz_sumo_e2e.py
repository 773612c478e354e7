"""SUMO inputs end to end: a damaged fixture either imports to a log that `read` accepts, or
the import raises `InputFileError` naming the file (and leaves no log behind). The readers
themselves are fuzzed in tests/importers/test_fuzz.py."""

from __future__ import annotations

import functools
import gzip
import tempfile
import time
from pathlib import Path

from hypothesis import event, given, settings
from hypothesis import strategies as st

from sffaudit.errors import InputFileError
from sffaudit.importers.sumo import import_sumo
from sffaudit.log import read

from ._support import FUZZ, MAX_WALL_S, ROOT, check_message, damaged

FIXTURE = ROOT / "tests" / "fixtures" / "sumo"


@functools.cache
def small_fcd() -> bytes:
    """The fixture FCD cut to its first 15 timesteps, still well-formed."""
    text = gzip.decompress((FIXTURE / "fcd.xml.gz").read_bytes()).decode()
    head, _, body = text.partition("<timestep ")
    steps = body.split("<timestep ")[:15]
    kept = head + "".join("<timestep " + s for s in steps)
    return (kept.rsplit("</timestep>", 1)[0] + "</timestep>\n</fcd-export>\n").encode()


NET = (FIXTURE / "grid.net.xml").read_bytes()
COLLISIONS = (FIXTURE / "collisions.xml").read_bytes()


def _import_then_read(fcd: bytes, net: bytes, collisions: bytes) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        paths = {"fcd.xml": fcd, "grid.net.xml": net, "collisions.xml": collisions}
        for name, data in paths.items():
            (d / name).write_bytes(data)
        out = d / "out.mcap"
        t0 = time.perf_counter()
        try:
            import_sumo(
                d / "fcd.xml",
                d / "grid.net.xml",
                out,
                collisions_path=d / "collisions.xml",
                default_size_m=(5.0, 1.8),
            )
        except InputFileError as exc:
            msg = str(exc)
            assert "\n" not in msg, msg
            assert any(str(d / n) in msg for n in paths), msg
            assert not out.exists() and not (d / "out.mcap.partial").exists()
            return type(exc).__name__
        finally:
            assert time.perf_counter() - t0 < 4 * MAX_WALL_S
        try:
            run = read(out, allow_truncated=False)
        except InputFileError as exc:  # the importer wrote a log its own reader refuses
            check_message(exc, out)
            raise AssertionError(f"read() refuses an imported log: {exc}") from None
        assert run.complete and run.states.n_steps >= 1
        return "ok"


def test_the_fixture_imports() -> None:
    assert _import_then_read(small_fcd(), NET, COLLISIONS) == "ok"


@settings(FUZZ, max_examples=120)
@given(st.sampled_from(["fcd", "net", "collisions"]), st.data())
def test_damaged_sumo_input_imports_or_is_refused(which: str, data: st.DataObject) -> None:
    inputs = {"fcd": small_fcd(), "net": NET, "collisions": COLLISIONS}
    inputs[which] = data.draw(damaged(inputs[which]), label=which)
    event(_import_then_read(inputs["fcd"], inputs["net"], inputs["collisions"]))
