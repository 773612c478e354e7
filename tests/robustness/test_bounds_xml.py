"""The XML bomb of issue 18 (finding 17): a 58 KB gzip of 20 million nested elements is refused
in one line by the streaming reader, in bounded memory (expat's own allocations: peak RSS of a
child process), while a file nested as deep as SUMO's still streams."""

from __future__ import annotations

import gzip
from pathlib import Path

from sffaudit.importers.xmlstream import iter_xml

from ._support import child_peak_rss_mb

BOMB_CODE = """
import gzip, sys, tempfile, time
from pathlib import Path
from sffaudit.errors import SffauditError
from sffaudit.importers.xmlstream import iter_xml
path = Path(tempfile.mkdtemp()) / "fcd.xml.gz"
path.write_bytes(gzip.compress(b"<fcd-export>" + b"<a>" * 20_000_000, 9))
t0 = time.process_time()
try:
    for _ in iter_xml(path, frozenset({"timestep"}), "FCD"):
        pass
    print("accepted")
except SffauditError as exc:
    print(f"{path.stat().st_size} {time.process_time() - t0:.2f} {exc}")
"""


def test_nested_bomb_refused_in_bounded_memory() -> None:
    rc, peak_mb, out = child_peak_rss_mb(BOMB_CODE, timeout_s=120)
    assert rc == 0, out
    line = out.strip().splitlines()[-1]
    size, cpu_s, message = line.split(" ", 2)
    assert int(size) < 100_000 and "nests elements more than" in message, line
    assert float(cpu_s) < 10 and peak_mb < 500, (cpu_s, peak_mb)


def test_sumo_depth_still_streams(tmp_path: Path) -> None:
    path = tmp_path / "fcd.xml.gz"
    body = b'<timestep time="0.00"><vehicle id="a" x="1" y="2"/></timestep>' * 3
    path.write_bytes(gzip.compress(b"<fcd-export>" + body + b"</fcd-export>"))
    events = list(iter_xml(path, frozenset({"timestep", "vehicle"}), "FCD"))
    assert [e[:2] for e in events[:4]] == [
        ("start", "timestep"), ("start", "vehicle"), ("end", "vehicle"), ("end", "timestep")
    ]
    assert len(events) == 12
