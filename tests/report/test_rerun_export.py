"""run.rrd: written, loads back with rerun's own reader and CLI, holds the right geometry."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from sffaudit.viz.rerun_export import _ego_force, _vehicle_outlines, write_rrd


def _chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(path).stream().collect().stream())


def test_rrd_loads_back_with_every_entity(report_dir, result):
    out, paths = report_dir
    rrd = paths["run.rrd"]
    assert rrd.stat().st_size > 10_000
    chunks = _chunks(rrd)
    entities = {c.entity_path for c in chunks}
    for e in (
        "/world/lanes",
        "/world/vehicles",
        "/world/ego_force",
        "/plots/rho/ego_max_rho",
        "/plots/controls/accel",
        "/plots/speed/ego",
        "/events",
        "/trace",
    ):
        assert e in entities
    rows = sum(c.num_rows for c in chunks if c.entity_path == "/world/vehicles")
    assert rows == result.log.states.n_steps


def test_vehicle_outlines_match_the_box_corners(report_dir, result):
    out, paths = report_dir
    (veh,) = [c for c in _chunks(paths["run.rrd"]) if c.entity_path == "/world/vehicles"]
    rb = veh.to_record_batch()
    steps = rb.column(rb.schema.names.index("step")).to_numpy()
    k = 250
    row = int(np.flatnonzero(steps == k)[0])
    strips = rb.column(rb.schema.names.index("LineStrips2D:strips"))[row].as_py()
    series = result.log.states
    corners = series.at(k).corners  # (N, 4, 2)
    got = np.array(strips, dtype=np.float64)  # (N, 5, 2)
    assert got.shape == (series.valid[k].sum(), 5, 2)
    np.testing.assert_allclose(got[:, :4], corners, atol=1e-4)
    np.testing.assert_allclose(got[:, 4], got[:, 0])  # closed outline


def test_outline_colours_and_counts_per_step(result):
    strips, colors, lengths = _vehicle_outlines(result.log.states, ego_id=0)
    assert lengths.tolist() == result.log.states.valid.sum(axis=1).tolist()
    assert strips.shape == (lengths.sum(), 5, 2)
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    assert np.all(colors[first] == 0x1F77B4FF)  # column 0 is the ego: blue first outline


def test_force_arrow_is_minus_the_ego_gradient(result):
    series, steps, pairs = result.log.states, result.steps, result.pairs
    origin, vec, show = _ego_force(series, steps, pairs, ego_id=0)
    assert show.sum() == (steps["ego_max_rho"] > 0).sum()
    k = int(pairs["step"].iloc[3])
    g = pairs.loc[pairs["step"] == k, ["grad_a_px", "grad_a_py"]].to_numpy().sum(axis=0)
    unit = vec[k] / np.linalg.norm(vec[k])
    np.testing.assert_allclose(unit, -g / np.linalg.norm(g), atol=1e-9)
    np.testing.assert_allclose(origin[k], [series.x[k, 0], series.y[k, 0]])
    assert not show[steps["ego_max_rho"].to_numpy() <= 0].any()


def test_rerun_cli_verifies_the_file(report_dir):
    _, paths = report_dir
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    assert Path(exe).exists(), "the rerun binary ships with rerun-sdk, a dependency"
    proc = subprocess.run(
        [exe, "rrd", "verify", str(paths["run.rrd"])], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr


def test_write_rrd_replaces_atomically(result, tmp_path):
    target = tmp_path / "run.rrd"
    target.write_bytes(b"old")
    write_rrd(result, target)
    assert target.read_bytes()[:4] != b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run.rrd"]


def test_blueprint_travels_with_the_file(report_dir, result):
    from rerun.chunk import RrdReader

    _, paths = report_dir
    reader = RrdReader(paths["run.rrd"])
    assert len(reader.blueprints()) == 1
    (rec,) = reader.recordings()
    assert rec.recording_id == result.log.sha256[:32]
