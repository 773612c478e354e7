"""`bench table` outputs: a stored run is reused only under the same run key (policy, level,
seed, steps, code version, checkpoint hash); bad grids fail before any work or any file; a full
disk (a real small tmpfs when this test may mount one, else RLIMIT_FSIZE) during `bench table`
or `train-predictor` is one line, exit 2, and leaves no file; `bench speed` refuses an output
folder the OS refuses before it measures anything."""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import pytest

from sffaudit.bench.table import checkpoint_sha256, make_units
from sffaudit.bench.units import _load_done
from sffaudit.errors import ConfigError, InputFileError
from tests.robustness._support import PYTHON, ROOT, small_disk

ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": str(ROOT)}


def _stored(tmp_path: Path, predictor: Path) -> tuple:
    """One sff-predictor unit whose summary and log are on disk, as a finished run leaves them."""
    (unit,) = make_units(1, 50, ["sff-predictor"], ["no"], tmp_path / "runs", str(predictor))
    Path(unit.runs_dir).mkdir(parents=True)
    unit.log_path.write_bytes(b"the run's log")
    unit.summary_path.write_text(json.dumps({"arrivals": 1, **unit.key}))
    return unit


def test_stored_run_reused_only_under_the_same_key(tmp_path: Path) -> None:
    ckpt = tmp_path / "p.pt"
    ckpt.write_bytes(b"weights one")
    unit = _stored(tmp_path, ckpt)
    assert unit.predictor_sha256 == checkpoint_sha256(ckpt) and unit.code_version
    assert _load_done(unit) == {"arrivals": 1, **unit.key}
    ckpt.write_bytes(b"weights two")  # another checkpoint at the same path
    (again,) = make_units(1, 50, ["sff-predictor"], ["no"], tmp_path / "runs", str(ckpt))
    assert again.predictor_sha256 != unit.predictor_sha256 and _load_done(again) is None
    assert _load_done(replace(unit, code_version="another commit")) is None
    assert _load_done(replace(unit, steps=51)) is None
    unit.summary_path.write_text(json.dumps({"arrivals": 1, "steps": 50}))  # an old, keyless row
    assert _load_done(unit) is None


def test_missing_checkpoint_and_empty_grids_fail_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="missing.pt"):
        make_units(1, 50, ["sff"], ["no"], tmp_path, str(tmp_path / "missing.pt"))
    with pytest.raises(ConfigError, match="at least one"):
        make_units(1, 50, [], ["no"], tmp_path)
    for args in (["--policies", ","], ["--predictor", str(tmp_path / "missing.pt")]):
        r = subprocess.run(
            [PYTHON, "-m", "sffaudit.cli", "bench", "table", "--iterations", "1", "--steps", "20",
             "--workers", "1", "-o", str(tmp_path / "b"), *args],
            capture_output=True, text=True, timeout=600, env=ENV,
        )
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert not (tmp_path / "b" / "runs.parquet").exists()
        assert not (tmp_path / "b" / "runs").exists()  # no unit ran


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_full_disk_bench_table_is_one_line_and_leaves_no_file(tmp_path: Path) -> None:
    with small_disk(tmp_path, 96) as (disk, kw):
        r = subprocess.run(
            [PYTHON, "-m", "sffaudit.cli", "bench", "table", "--iterations", "1", "--steps",
             "60", "--policies", "autopilot", "--levels", "no", "--workers", "1", "-o",
             str(disk / "b")],
            capture_output=True, text=True, timeout=600, env=ENV, **kw,
        )
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and "cannot write" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr + r.stdout
        assert _files(disk) == [], _files(disk)  # no partial log, no table


def test_full_disk_train_predictor_is_one_line_and_leaves_no_file(tmp_path: Path) -> None:
    with small_disk(tmp_path, 96) as (disk, kw):  # the checkpoint is ~350 KB
        r = subprocess.run(
            [PYTHON, "-m", "sffaudit.cli", "train-predictor", str(ROOT / "recordings" /
             "sample.mcap"), "-o", str(disk / "p.pt"), "--epochs", "1", "--max-minutes", "0.05"],
            capture_output=True, text=True, timeout=600, env=ENV, **kw,
        )
        assert r.returncode == 2, r.stderr
        err = r.stderr.strip().splitlines()
        assert err and "cannot write" in err[-1] and "p.pt" in err[-1], r.stderr
        assert "Traceback" not in r.stderr + r.stdout
        assert _files(disk) == [], _files(disk)  # neither the weights nor the .json


def test_bench_speed_refuses_an_unwritable_output_before_measuring(tmp_path: Path) -> None:
    (tmp_path / "a_file").write_text("")
    t0 = time.monotonic()
    r = subprocess.run(
        [PYTHON, "-m", "sffaudit.cli", "bench", "speed", "--steps", "200", "-o",
         str(tmp_path / "a_file" / "speed.md")],
        capture_output=True, text=True, timeout=600, env=ENV,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "cannot write" in r.stderr and "measuring" not in r.stdout + r.stderr
    assert time.monotonic() - t0 < 60.0  # refused at once, not after the measurements


BENCH = ROOT / "reports" / "bench"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in _files(folder)}


def _two_sets(tmp_path: Path) -> tuple[Path, object, object]:
    """A bench folder published from two levels of the committed runs, with a per-run file
    beside it; returns (folder, the runs published, all committed runs)."""
    from sffaudit.bench.publish import load_runs, publish

    runs = load_runs(BENCH)
    few = runs[runs["level"].isin(["no", "low"])].reset_index(drop=True)
    folder = tmp_path / "b"
    (folder / "runs" / "u1").mkdir(parents=True)
    (folder / "runs" / "u1" / "summary.json").write_text("{}")
    publish(few, folder, with_runs=True)
    return folder, few, runs


def test_bench_files_land_as_one_set_or_not_at_all(tmp_path: Path) -> None:
    """A write that fails between two files of the set (the PNGs exceed RLIMIT_FSIZE, EFBIG,
    after table.csv and table.md fit: a disk filling up between files) leaves the previous set
    whole, byte for byte, with one line and exit 2; no staging folder is left."""
    from sffaudit.bench.publish import OWNED

    folder, _few, runs = _two_sets(tmp_path)
    before = _snapshot(folder)
    assert set(OWNED) | {"runs.parquet", "survival_no.png", "survival_low.png"} <= set(before)
    runs.to_parquet(tmp_path / "all.parquet")
    os.replace(tmp_path / "all.parquet", folder / "runs.parquet")  # the next run's result
    before["runs.parquet"] = (folder / "runs.parquet").read_bytes()
    limit = 16 * 1024  # table.csv / table.md fit (~3 KB), every PNG (~30 KB) does not

    def small_files() -> None:
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    r = subprocess.run(
        [PYTHON, "-m", "sffaudit.bench.publish", str(folder)], capture_output=True, text=True,
        timeout=600, env=ENV, preexec_fn=small_files,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "cannot write" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert _snapshot(folder) == before  # the old set (two levels' plots), whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no staging folder left


def test_a_new_set_replaces_the_old_whole(tmp_path: Path) -> None:
    """A set of fewer levels drops the old levels' survival plots; the runs' files stay."""
    from sffaudit.bench.publish import load_runs, publish
    from sffaudit.report.bench_table import summarize_runs, table_markdown

    folder, few, runs = _two_sets(tmp_path)
    only_no = runs[runs["level"] == "no"].reset_index(drop=True)
    publish(only_no, folder, with_runs=True)
    names = set(_files(folder))
    assert "survival_no.png" in names and "survival_low.png" not in names
    assert "runs/u1/summary.json" in names
    assert (folder / "table.md").read_text() == table_markdown(summarize_runs(only_no))
    assert len(load_runs(folder)) == len(only_no) < len(few)
