"""What the commands print: human-readable `info` and `import` summaries by default, clean
JSON with `--format json`, the demo's files inside its folder, and the provenance and speed
figures they report."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sffaudit import provenance
from sffaudit.log.info import rounded
from sffaudit.paths import shipped_predictor
from sffaudit.record import RecordSummary

EXE = [sys.executable, "-m", "sffaudit.cli"]
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "MPLBACKEND": "Agg", "COLUMNS": "120"}
SUMO = Path(__file__).resolve().parents[1] / "fixtures" / "sumo"
FLOAT_NOISE = re.compile(r"\d\.\d*(0000000|9999999)\d")


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*EXE, *args], capture_output=True, text=True, cwd=cwd, env=ENV, timeout=600
    )


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "small.mcap"
    r = run("record", "--aggression", "low", "--seed", "3", "--steps", "120", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_info_is_a_table_for_people(small_recording: Path) -> None:
    r = run("info", str(small_recording))
    assert r.returncode == 0, r.stderr
    text = r.stdout
    for expected in (
        "scenario",
        "sffaudit town (calibrated), 50 NPCs",
        "aggression",
        "low",
        "autopilot",
        "complete",
        "/sim/state",
        "sffaudit.ActorStates",
        "120",
    ):
        assert expected in text, (expected, text)
    assert "null" not in text and "{" not in text and not FLOAT_NOISE.search(text)


def test_info_format_json_is_clean_json(small_recording: Path) -> None:
    r = run("info", "--format", "json", str(small_recording))
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["scenario"] == "sffaudit town (calibrated), 50 NPCs"
    assert info["steps"] == 120 and info["duration_s"] == pytest.approx(5.95)
    assert info["policy"] == "autopilot" and info["complete"] is True
    assert not FLOAT_NOISE.search(r.stdout), r.stdout


def test_rounded_removes_float_noise() -> None:
    data = {"p": 0.009000000000000001, "q": [0.1 + 0.2, float("nan")], "n": 3, "s": "x"}
    assert rounded(data) == {"p": 0.009, "q": [0.3, None], "n": 3, "s": "x"}
    assert rounded(1 / 3) == pytest.approx(1 / 3, rel=1e-11)


def test_import_sumo_summary_text_and_json(tmp_path: Path) -> None:
    fcd, net = str(SUMO / "fcd.xml.gz"), str(SUMO / "grid.net.xml")
    args = ["import", "sumo", "--fcd", fcd, "--net", net, "--types", str(SUMO / "vtypes.xml")]
    r = run(*args, "-o", str(tmp_path / "a.mcap"))
    assert r.returncode == 0, r.stderr
    assert "ImportSummary(" not in r.stdout
    assert "steps" in r.stdout and "actors" in r.stdout and str(tmp_path / "a.mcap") in r.stdout
    r = run(*args, "-o", str(tmp_path / "b.mcap"), "--format", "json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["n_steps"] > 0 and summary["out_path"] == str(tmp_path / "b.mcap")
    assert not FLOAT_NOISE.search(r.stdout), r.stdout
    info = json.loads(run("info", "--format", "json", str(tmp_path / "b.mcap")).stdout)
    assert info["scenario"] == "SUMO drive fcd.xml.gz on grid.net.xml"


def test_demo_writes_inside_its_folder_and_refuses_to_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    args = ["demo", "-o", str(out), "--policy", "autopilot", "--aggression", "no", "--steps", "40"]
    log = out / "demo_autopilot_no_1.mcap"
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert log.is_file() and (out / "report.html").is_file()
    assert not (tmp_path / "recordings").exists()
    before = log.read_bytes()
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--force" in r.stderr
    assert log.read_bytes() == before
    r = run(*args, "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_speed_excludes_the_first_step() -> None:
    """The first step loads (or compiles) the kernels: steps/s counts the steps after it."""
    summary = RecordSummary(
        path=Path("x.mcap"),
        policy="none",
        aggression="no",
        seed=0,
        steps=101,
        arrivals=0,
        collision_step=None,
        interrupted=False,
        wall_s=61.0,
        timed_steps=100,
        timed_s=1.0,
    )
    assert summary.steps_per_s == pytest.approx(100.0)
    assert "100 steps/s" in summary.one_line()


def test_an_installed_copy_says_it_is_a_release(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(provenance, "_git", lambda *_args: None)
    monkeypatch.setattr(
        provenance, "__file__", "/venv/lib/python3.11/site-packages/sffaudit/provenance.py"
    )
    version = provenance.metadata.version("sffaudit")
    expected = f"release {version} (installed, no git checkout)"
    assert provenance.git_commit.__wrapped__() == expected


def test_the_shipped_predictor_is_found_in_the_package() -> None:
    path = shipped_predictor()
    assert path.is_file() and path.name == "predictor.pt"
    assert path.parent.parent == Path(provenance.__file__).resolve().parent
