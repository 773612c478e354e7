"""The report of a drive without an ego: the committed SUMO fixture with its vehicles renamed
(so a SUMO id can never be mistaken for our internal number), imported and audited through the
real command line under `python -W error`, then read back from the files it wrote.

Slow: one import and one audit of 1000 steps x 40 vehicles (about 20-40 s, more on a cold numba
cache), shared by every test of this file.
"""

from __future__ import annotations

import gzip
import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

import sffaudit
from sffaudit.report.trace_md import md_escape

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "sumo"
END_S = 50.0  # keep the first 50 s: every fixture collision but the last lies before
PREFIX = "veh_"  # the renamed SUMO id of fixture vehicle N is "veh_N"


def _renamed(text: str) -> str:
    """Every vehicle id N of an FCD or collision file as veh_N."""
    text = re.sub(r'(<vehicle id=")([^"]+)"', rf'\g<1>{PREFIX}\g<2>"', text)
    return re.sub(r'((?:collider|victim)=")([^"]+)"', rf'\g<1>{PREFIX}\g<2>"', text)


def _cut_fcd(text: str) -> str:
    head, _, body = text.partition("<timestep ")
    kept = [s for s in body.split("<timestep ") if float(re.match(r'time="([^"]+)"', s)[1]) < END_S]
    fcd = head + "".join("<timestep " + s for s in kept)
    return fcd.rsplit("</timestep>", 1)[0] + "</timestep>\n</fcd-export>\n"


def _cut_collisions(text: str) -> str:
    return re.sub(
        r'\s*<collision time="([^"]+)"[^>]*/>',
        lambda m: m[0] if float(m[1]) < END_S else "",
        text,
    )


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`sffaudit ARGS` in a fresh interpreter that turns every warning into an error (the
    sffaudit this test imports, whatever the working folder)."""
    root = str(Path(sffaudit.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-W", "error", "-c", "from sffaudit.cli import main; main()", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )


@pytest.fixture(scope="module")
def no_ego(tmp_path_factory):
    """(report folder, import process, audit process, collisions.xml text)."""
    d = tmp_path_factory.mktemp("no_ego")
    fcd = _renamed(_cut_fcd(gzip.decompress((FIXTURE / "fcd.xml.gz").read_bytes()).decode()))
    (d / "fcd.xml").write_text(fcd)
    coll = _renamed(_cut_collisions((FIXTURE / "collisions.xml").read_text()))
    (d / "collisions.xml").write_text(coll)
    imp = _cli(
        "import", "sumo",
        "--fcd", str(d / "fcd.xml"),
        "--net", str(FIXTURE / "grid.net.xml"),
        "--collisions", str(d / "collisions.xml"),
        "--types", str(FIXTURE / "vtypes.xml"),
        "-o", str(d / "drive.mcap"),
        cwd=d,
    )  # fmt: skip
    assert imp.returncode == 0, imp.stderr
    aud = _cli("audit", str(d / "drive.mcap"), "-o", str(d / "out"), cwd=d)
    assert aud.returncode == 0, aud.stderr
    return d / "out", imp, aud, coll


def test_import_and_audit_raise_no_warning(no_ego):
    _, imp, aud, _ = no_ego
    # under -W error a warning is an exception: exit 0 and nothing on stderr means none was raised
    assert imp.returncode == 0 and aud.returncode == 0
    assert "Warning" not in imp.stderr + aud.stderr
    assert "Traceback" not in imp.stderr + aud.stderr


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.alts: list[str] = []
        self.sections: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.alts.append(a.get("alt", ""))
        if tag == "section":
            self.sections.append(a.get("id", ""))


def _sumo_pairs(coll: str) -> list[tuple[float, set[str]]]:
    return [
        (float(m[1]), {m[2], m[3]})
        for m in re.finditer(
            r'<collision time="([^"]+)"[^>]*collider="([^"]+)" victim="([^"]+)"', coll
        )
    ]


def test_one_centred_picture_per_collision_with_both_vehicles_named(no_ego):
    out, _, _, coll = no_ego
    page = (out / "report.html").read_text(encoding="utf-8")
    summary = pd.read_json(out / "summary.json", typ="series")
    n = len(summary["collisions"])
    assert n >= len(_sumo_pairs(coll)) > 0
    parser = _Images()
    parser.feed(page)
    pictures = [a for a in parser.alts if a.startswith("collision at step")]
    assert len(pictures) == n
    cards = re.findall(r"<div class='moment collision-card'>(.*?)</div></div></div>", page, re.S)
    assert len(cards) == n
    titles = [
        (float(re.search(r"t = ([\d.]+) s", c)[1]), re.search(r"<h3>(.*?)</h3>", c)[1])
        for c in cards
    ]
    for t_s, pair in _sumo_pairs(coll):
        # a card within 2 steps of SUMO's record names both vehicles by their SUMO ids
        assert any(
            abs(t - t_s) <= 0.1 + 1e-9
            and all(re.search(rf"\b{re.escape(v)}\b", title) for v in pair)
            for t, title in titles
        ), (t_s, pair)
    assert all("claimed sets" in c for c in cards)
    assert "not installed" not in page


def test_sumo_ids_in_tables_trace_and_parquet(no_ego):
    out, _, _, coll = no_ego
    page = (out / "report.html").read_text(encoding="utf-8")
    trace = (out / "trace.md").read_text(encoding="utf-8")
    blame = page.split("id='blame'", 1)[1].split("</table>", 1)[0]
    rows = re.findall(r"<tr>(.*?)</tr>", blame, re.S)[1:]
    assert rows and all(PREFIX in r for r in rows)
    # no bare internal "#<number>" left in a verdict, in the page or the trace
    assert not re.search(r"#\d", blame) and not re.search(r"\\#\d", trace)
    assert md_escape(f"#{PREFIX}") in trace  # Markdown-escaped: \#veh\_
    pairs = pd.read_parquet(out / "pairs.parquet")
    assert pairs["a_vehicle"].str.startswith(PREFIX).all()
    assert pairs["b_vehicle"].str.startswith(PREFIX).all()
    steps = pd.read_parquet(out / "audit.parquet")
    assert "ttc_vehicle" in steps.columns and steps["ttc_vehicle"].isna().all()  # no ego, no TTC
    for _, pair in _sumo_pairs(coll):
        assert any(f"{a} / {b}" in page for a in pair for b in pair if a != b)


def test_fleet_summary_replaces_the_ego_timeline(no_ego):
    out, _, _, _ = no_ego
    page = (out / "report.html").read_text(encoding="utf-8")
    parser = _Images()
    parser.feed(page)
    assert "fleet" in parser.sections and "timeline" not in parser.sections
    assert "fleet summary plots" in parser.alts
    assert parser.sections.index("verdict") == 0
    assert "A drive without an ego" in page
