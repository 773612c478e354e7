"""The reproduce pipeline of the shipped predictor: its recordings, byte-identical checkpoints,
calibration against coverage, and the coverage table written into a README; on real
recordings of the bundled simulator and real torch, at a tiny size."""

from pathlib import Path

import pytest

from sffaudit.bench import reproduce_predictor as rp
from sffaudit.bench.publish import extract
from sffaudit.log.names import LEVELS, POLICIES
from sffaudit.predictor.calibrate import LEVEL, calibrate_checkpoint
from sffaudit.predictor.dataset import DatasetConfig
from sffaudit.predictor.raster import RasterConfig
from sffaudit.predictor.train import train_from_recordings
from sffaudit.record import record_run

REPO = Path(__file__).resolve().parents[2]
TINY_DATA = DatasetConfig(raster=RasterConfig(size_px=32, res_m=1.0, origin_col_px=8),
                          step_stride=10)
TINY_MODEL = {"conv_width": 4, "hidden": 32}


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> list[Path]:
    out = tmp_path_factory.mktemp("recs")
    runs = [("autopilot", "no", 11), ("rss", "high", 12)]
    paths = [out / f"{pol}_{lvl}_s{seed}.mcap" for pol, lvl, seed in runs]
    for path, (pol, lvl, seed) in zip(paths, runs, strict=True):
        record_run(path, policy=pol, aggression=lvl, seed=seed, steps=240, town=rp.TOWN)
    return paths


def _train(recs: list[Path], out: Path) -> dict:
    return train_from_recordings(recs, out, epochs=1, seed=3, dataset_config=TINY_DATA,
                                 progress=False, model_overrides=TINY_MODEL)


def test_recordings_cover_every_policy_and_level_on_tuning_seeds() -> None:
    for split in ("train", "heldout"):
        names = [p.stem.split("_") for p in rp.recording_paths("OUT", split)]
        assert {(pol, lvl) for pol, lvl, _ in names} == {(p, v) for p in POLICIES for v in LEVELS}
        assert all(int(seed[1:]) < 50000 for *_, seed in names)
    train = {s for pol in POLICIES for s in rp.split_seeds(pol, "train")}
    held = {s for pol in POLICIES for s in rp.split_seeds(pol, "heldout")}
    assert not train & held and rp.CALIBRATION_SEED not in train | held
    assert rp.CALIBRATION_SEED < 50000
    # the blind ego's runs end at its crash: it is recorded on more seeds than the others
    assert len(rp.split_seeds("none", "train")) > len(rp.split_seeds("sff", "train"))


def test_training_twice_writes_byte_identical_checkpoints(recordings, tmp_path) -> None:
    first = _train(recordings, tmp_path / "a.pt")
    second = _train(recordings, tmp_path / "other_name.pt")
    assert (tmp_path / "a.pt").read_bytes() == (tmp_path / "other_name.pt").read_bytes()
    assert first["samples"] == sum(first["samples_per_recording"]) > 0
    assert all(n > 0 for n in first["samples_per_recording"])
    assert first["train_cpu_seconds"] > 0 and first["dataset_cpu_seconds"] > 0
    by = rp.samples_by_policy(first)
    assert by.loc["no", "autopilot"] == first["samples_per_recording"][0]
    assert by.loc["high", "rss"] == first["samples_per_recording"][1]
    assert second["samples_per_recording"] == first["samples_per_recording"]


def test_calibrated_claims_cover_their_own_calibration_set(recordings, tmp_path) -> None:
    ckpt = tmp_path / "p.pt"
    _train(recordings, ckpt)
    q = calibrate_checkpoint(ckpt, recordings)
    assert q >= 0.0
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{rp.COVERAGE_BEGIN}\nold\n{rp.COVERAGE_END}\nrest\n")
    table = rp.write_coverage_report(ckpt, recordings, tmp_path / "rep", readme)
    overall = table.set_index("aggression").loc["all"]
    assert overall["coverage"] >= LEVEL - 0.005  # q is stored rounded to 4 decimals
    assert overall["samples"] == table[table.aggression != "all"]["samples"].sum()
    assert (table["area_ratio"] > 0).all()
    block = (tmp_path / "rep" / "coverage.md").read_text()
    assert extract(readme.read_text(), rp.COVERAGE_BEGIN, rp.COVERAGE_END) == block
    assert readme.read_text().startswith("intro\n") and readme.read_text().endswith("rest\n")
    assert "| all |" in block and "old" not in readme.read_text()
    by = rp.coverage_by_policy(ckpt, recordings).set_index("aggression")
    assert list(by.columns) == ["autopilot", "rss"]  # the policies recorded, in registry order
    assert by.loc["No", "autopilot"] == table.set_index("aggression").loc["No", "coverage"]
    assert by.loc["High", "rss"] == table.set_index("aggression").loc["High", "coverage"]


def test_readme_shows_the_generated_coverage_table() -> None:
    written = (REPO / "reports" / "predictor" / "coverage.md").read_text()
    shown = extract((REPO / "README.md").read_text(), rp.COVERAGE_BEGIN, rp.COVERAGE_END)
    assert shown == written
    for level in LEVELS:  # minADE at 3 s at least 30 % better than constant velocity
        row = next(line for line in written.splitlines()
                   if line.startswith(f"| {level.capitalize()} |"))
        assert float(row.strip("| ").split(" | ")[-1]) >= 0.3
