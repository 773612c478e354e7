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
        "/world/ego_force",
        "/world/claims/ego",
        "/world/claims/binding",
        "/plots/rho/ego_max_rho",
        "/plots/controls/accel",
        "/plots/speed/ego",
        "/plots/rss/safe_lon",
        "/plots/rss/current_lon",
        "/plots/rss/dangerous",
        "/plots/ttc/min_ttc",
        "/events",
        "/trace",
    ):
        assert e in entities


def test_one_entity_per_vehicle_with_its_label(report_dir, result):
    """Every actor of the log is its own entity world/vehicles/<id>, labelled, drawn exactly at
    the steps it exists (and cleared the step after)."""
    _, paths = report_dir
    chunks = _chunks(paths["run.rrd"])
    series = result.log.states
    vehicles = {c.entity_path for c in chunks if c.entity_path.startswith("/world/vehicles/")}
    assert vehicles == {f"/world/vehicles/{int(a)}" for a in series.ids}
    j = int(np.argmin(series.valid.sum(axis=0)))  # an actor that is not there all the time
    aid = int(series.ids[j])
    mine = [c for c in chunks if c.entity_path == f"/world/vehicles/{aid}"]
    labels, drawn = [], {}
    for c in mine:
        rb = c.to_record_batch()
        names = rb.schema.names
        if "LineStrips2D:labels" in names:
            labels += [v for v in rb.column(names.index("LineStrips2D:labels")).to_pylist() if v]
        if "LineStrips2D:strips" in names and "step" in names:
            steps = rb.column(names.index("step")).to_numpy()
            strips = rb.column(names.index("LineStrips2D:strips")).to_pylist()
            drawn.update({int(k): len(v) for k, v in zip(steps, strips, strict=True)})
    assert labels and labels[0][0].startswith(f"{aid} ")
    valid = series.valid[:, j]
    for k in np.flatnonzero(valid):
        assert drawn[int(series.steps[k])] == 1
    gone = np.flatnonzero(~valid[1:] & valid[:-1]) + 1
    assert all(drawn[int(series.steps[k])] == 0 for k in gone)


def test_ego_claims_follow_the_steps(report_dir, result):
    """The ego's claim outlines exist at every step with the ego, each a closed box; the first
    one of a step is the ego's margin-grown box around its centre."""
    _, paths = report_dir
    (ch,) = [c for c in _chunks(paths["run.rrd"]) if c.entity_path == "/world/claims/ego"
             and "LineStrips2D:strips" in c.to_record_batch().schema.names]
    rb = ch.to_record_batch()
    names = rb.schema.names
    steps = rb.column(names.index("step")).to_numpy()
    strips = rb.column(names.index("LineStrips2D:strips")).to_pylist()
    series = result.log.states
    col = series.column(int(result.log.meta.ego_id))
    k = int(np.flatnonzero(series.valid[:, col])[10])
    got = strips[int(np.flatnonzero(steps == series.steps[k])[0])]
    assert len(got) >= 1
    box = np.array(got[0], dtype=np.float64)
    assert box.shape == (5, 2) and np.allclose(box[0], box[4])
    np.testing.assert_allclose(box[:4].mean(axis=0), [series.x[k, col], series.y[k, col]],
                               atol=1e-3)


def test_blueprint_shows_the_trace_and_rss_ttc():
    from sffaudit.viz.rerun_export import blueprint

    views: dict[str, str] = {}

    def walk(node) -> None:
        if hasattr(node, "origin"):
            views[str(node.origin)] = type(node).__name__
        for child in getattr(node, "contents", None) or []:
            if not isinstance(child, str):
                walk(child)

    walk(blueprint().root_container)
    assert views["world"] == "Spatial2DView"
    assert views["trace"] == views["events"] == "TextLogView"
    assert views["plots/rss"] == views["plots/ttc"] == "TimeSeriesView"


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


def test_view_no_spawn_prints_the_file(report_dir, capfd):
    """Headless: `sffaudit view DIR --no-spawn` starts nothing and names the .rrd to open."""
    from sffaudit.cli import main

    out, paths = report_dir
    try:
        main(["view", str(out), "--no-spawn"])
    except SystemExit as exited:
        assert exited.code in (0, None)
    lines = capfd.readouterr().out.splitlines()
    assert lines[0] == str(paths["run.rrd"])
    assert f"rerun {paths['run.rrd']}" in lines[1]
