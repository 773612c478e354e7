"""The fleet audit on small real logs: discovery, tables, resume by key, a half-written unit,
escaping in fleet.html, Ray against the process pool, and a killed CLI run resumed."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sffaudit.audit import AuditConfig
from sffaudit.errors import InputFileError
from sffaudit.fleet import run_fleet
from sffaudit.fleet.tables import TABLES
from sffaudit.fleet.tables import rates as fleet_rates
from sffaudit.fleet.units import LOGS_DIR, UNIT_FILE, discover
from tests.audit.scenes import constant, straight_road, write_scene

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "sample.mcap"
CONFIG = AuditConfig(rss=False)
ODD_NAME = "<b>odd<b> & 'name'"


@pytest.fixture(scope="module")
def fleet_logs(tmp_path_factory) -> Path:
    """A folder: the sample recording, a rear-end (the NPC at fault) under an HTML-like name,
    and a file that is not a log."""
    d = tmp_path_factory.mktemp("fleet_logs")
    shutil.copy(SAMPLE, d / "sample.mcap")
    sub = d / "sub"
    sub.mkdir()
    write_scene(
        sub / f"{ODD_NAME}.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 0.0), constant(-40.0, 0.0, 0.0, 10.0)],
        [0, 0],
        120,
    )
    (d / "junk.mcap").write_bytes(b"not an mcap file")
    return d


def _tables(out: Path) -> dict[str, pd.DataFrame]:
    return {t: pd.read_parquet(out / f"{t}.parquet") for t in TABLES}


def _same(a: Path, b: Path) -> None:
    for t in TABLES:
        pd.testing.assert_frame_equal(_tables(a)[t], _tables(b)[t])


def test_discover_folders_globs_and_errors(fleet_logs: Path) -> None:
    found = discover([fleet_logs, str(fleet_logs / "*.mcap"), fleet_logs / "sample.mcap"])
    assert sorted(p.name for p in found) == sorted(["sample.mcap", f"{ODD_NAME}.mcap", "junk.mcap"])
    with pytest.raises(InputFileError, match="no such file"):
        discover([fleet_logs / "missing.mcap"])
    with pytest.raises(InputFileError, match="matches no"):
        discover([str(fleet_logs / "*.nothing")])


def test_fleet_tables_failures_resume_and_escaping(fleet_logs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = run_fleet([fleet_logs], out, CONFIG, workers=1, rrd=False)
    assert first.meta["units"] == 3 and first.meta["units_ok"] == 2
    assert [f["name"] for f in first.failures] == ["junk"]
    assert "not an MCAP file" in first.failures[0]["reason"]
    fleet = first.tables["fleet"]
    assert sorted(fleet["log"]) == sorted(["sample", ODD_NAME])
    assert {"min_ttc_s", "min_ttc_s_valid", "exposure_km", "exposure_h"} <= set(fleet.columns)
    coll = first.tables["collisions"]
    assert len(coll) == 1 and coll.loc[0, "log"] == ODD_NAME and coll.loc[0, "at_fault"] == "1"
    assert (out / LOGS_DIR / ODD_NAME / "report.html").is_file()
    html = (out / "fleet.html").read_text()
    assert ODD_NAME not in html and "&lt;b&gt;odd&lt;b&gt;" in html  # escaped, never markup
    assert "logs/%3Cb%3Eodd%3Cb%3E%20%26%20%27name%27/report.html" in html
    assert "Logs that failed to audit (1)" in html and "not an MCAP file" in html
    rates = fleet_rates(first.tables).set_index("condition")
    exposure_h = float(fleet["exposure_h"].sum())
    assert rates.loc["collision", "count"] == 1
    assert rates.loc["collision", "per_hour"] == pytest.approx(1 / exposure_h)
    # a second run reuses both finished units and gives the same tables
    again = run_fleet([fleet_logs], out, CONFIG, workers=1, rrd=False)
    assert again.meta["units_resumed"] == 2
    for t in TABLES:  # the files hold what the run returned
        pd.testing.assert_frame_equal(_tables(out)[t], again.tables[t])
    for t in TABLES:
        pd.testing.assert_frame_equal(again.tables[t], first.tables[t])
    # another configuration is another key: nothing is reused
    other = run_fleet([fleet_logs], out, AuditConfig(rss=False, top_k=2), workers=1, rrd=False)
    assert other.meta["units_resumed"] == 0


def test_half_written_unit_is_redone(fleet_logs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_fleet([fleet_logs / "sample.mcap"], out, CONFIG, workers=1, rrd=False)
    marker = out / LOGS_DIR / "sample" / UNIT_FILE
    marker.write_text(marker.read_text()[:40])  # cut short: not a finished unit
    redo = run_fleet([fleet_logs / "sample.mcap"], out, CONFIG, workers=1, rrd=False)
    assert redo.meta["units_resumed"] == 0 and redo.meta["units_ok"] == 1
    assert not [p for p in (out / LOGS_DIR).iterdir() if p.name.startswith(".")]


def test_ray_gives_the_tables_of_the_process_pool(fleet_logs: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    logs = [fleet_logs / "sample.mcap", fleet_logs / "sub"]
    run_fleet(logs, tmp_path / "local", CONFIG, workers=2, rrd=False)
    ray = run_fleet(logs, tmp_path / "ray", CONFIG, workers=2, backend="ray", rrd=False)
    assert ray.meta["units_ok"] == 2 and ray.meta["backend"] == "ray"
    _same(tmp_path / "local", tmp_path / "ray")


def test_cli_killed_mid_fleet_resumes_to_the_same_tables(fleet_logs: Path, tmp_path: Path) -> None:
    logs = [str(fleet_logs / "sub")]
    for i in range(2):  # copies of the sample: more units to kill between
        shutil.copy(SAMPLE, tmp_path / f"copy{i}.mcap")
        logs.append(str(tmp_path / f"copy{i}.mcap"))
    clean = tmp_path / "clean"
    run_fleet(logs, clean, AuditConfig(), workers=1, rrd=False)  # the CLI's configuration
    cmd = [sys.executable, "-m", "sffaudit.cli", "audit", *logs, "--no-rrd", "--workers", "1"]
    out = tmp_path / "killed"
    proc = subprocess.Popen([*cmd, "-o", str(out)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 300
    while not list((out / LOGS_DIR).glob(f"[!.]*/{UNIT_FILE}")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "fleet.parquet").exists()  # killed before the fleet tables
    done = subprocess.run(
        [*cmd, "-o", str(out), "--format", "json"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert '"units_resumed": ' in done.stdout and '"units_resumed": 0' not in done.stdout
    _same(clean, out)
