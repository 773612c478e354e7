"""What `sffaudit whatif` writes, as one folder swapped in whole (`sffaudit.outdir`):
counterfactual.mcap (the counterfactual world through the normal `RunWriter`, so `sffaudit
info / view / audit` and Foxglove open it), comparison.json (`whatif.compare`) and
comparison.png (logged and counterfactual paths side by side, the potential over time)."""

from __future__ import annotations

import base64
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from sffaudit import atomic
from sffaudit.log.reader import RunLog
from sffaudit.log.types import Event, EventKind, StateSeries, TrafficLights
from sffaudit.log.writer import RunWriter
from sffaudit.outdir import publish_folder
from sffaudit.report.avoid_picture import PathSet, side_by_side_png
from sffaudit.report.jsonsafe import dumps
from sffaudit.whatif.replay import Counterfactual

WHATIF_FILES = ("counterfactual.mcap", "comparison.json", "comparison.png")


def write_mcap(log: RunLog, c: Counterfactual, comparison: dict[str, Any], path: Path) -> Path:
    """The counterfactual world as a log of its own (steps as in the source log)."""
    s = c.counterfactual
    meta = dataclasses.replace(
        log.meta, policy=f"whatif-{c.response}", steps_planned=int(s.n_steps),
        policy_params={"source_log": log.path.name, "source_sha256": log.sha256,
                       "from_step": int(s.steps[0]), "actor": c.actor_id,
                       "response": c.response, "others": c.others},
    )
    contact = comparison["counterfactual"]["contact"]
    lights = log.lights[c.row0 : c.row0 + s.n_steps]
    with RunWriter(path, meta, log.road_map, force=True) as w:
        for k in range(s.n_steps):  # one message per step, as every log
            step, t_s = int(s.steps[k]), float(s.t_s[k])
            tl = (TrafficLights(log.light_ids, lights[k]) if log.light_ids.size else None)
            ev = []
            if contact is not None and contact["step"] == step:
                ev = [Event(step, t_s, EventKind.COLLISION, c.actor_id, other=contact["other"],
                            detail="counterfactual contact")]
            w.write_step(step, t_s, s.at(k), tl, None, ev)
    return path


def _closest_other(comparison: dict[str, Any], c: Counterfactual) -> int:
    """Column of the vehicle the picture shows beside the actor: the logged contact partner,
    else the counterfactual one, else the nearest vehicle over the window."""
    for world in ("logged", "counterfactual"):
        hit = comparison[world]["contact"]
        if hit is not None:
            return c.logged.column(hit["other"])
    s, col = c.logged, c.actor_col
    d = np.hypot(s.x - s.x[:, col : col + 1], s.y - s.y[:, col : col + 1])
    d = np.where(s.valid & s.valid[:, col : col + 1], d, np.inf)
    d[:, col] = np.inf
    return int(np.unravel_index(np.argmin(d), d.shape)[1]) if np.isfinite(d).any() else col


def _paths(s: StateSeries, cols: list[int]) -> list[tuple[np.ndarray, ...]]:
    return [tuple(np.where(s.valid[:, j], getattr(s, f)[:, j], np.nan) for f in ("x", "y", "yaw"))
            for j in cols]


def picture_png(log: RunLog, c: Counterfactual, comparison: dict[str, Any]) -> bytes:
    """comparison.png as bytes."""
    other = _closest_other(comparison, c)
    cols = [c.actor_col] + ([other] if other != c.actor_col else [])
    hit = comparison["logged"]["contact"] or comparison["counterfactual"]["contact"]
    row = (int(np.searchsorted(c.logged.steps, hit["step"])) if hit else
           int(np.nanargmin(np.array([np.inf if d is None else d for d in
                                      comparison["logged"]["distance_m"]]))))
    sizes = [(float(c.logged.length[0, j] or 4.5), float(c.logged.width[0, j] or 1.9))
             for j in cols]
    sizes[0] = (float(c.counterfactual.length[0, c.actor_col]),
                float(c.counterfactual.width[0, c.actor_col]))
    t = c.logged.t_s
    worlds = [PathSet(_paths(c.logged, cols), sizes, row, "logged"),
              PathSet(_paths(c.counterfactual, cols), sizes, row,
                      f"counterfactual: {c.response}, others {c.others}")]
    uri = side_by_side_png(
        log.road_map, worlds,
        caption=f"#{c.actor_id} from step {int(c.logged.steps[0])} (boxes at step "
                f"{int(c.logged.steps[row])})",
        curves=[("logged", t, np.array(comparison["logged"]["max_rho_m2s"])),
                ("counterfactual", t, np.array(comparison["counterfactual"]["max_rho_m2s"]))],
        curves_label=f"max rho of #{c.actor_id} [m^2 s]",
    )
    return base64.b64decode(uri.split(",", 1)[1])


def write_whatif(log: RunLog, c: Counterfactual, comparison: dict[str, Any], out_dir: Path
                 ) -> dict[str, Path]:
    """Write the three files into `out_dir` (replaced whole); name -> path."""
    def write(folder: Path) -> dict[str, Path]:
        return {
            "counterfactual.mcap": write_mcap(log, c, comparison, folder / "counterfactual.mcap"),
            "comparison.json": atomic.write_text(folder / "comparison.json", dumps(comparison)),
            "comparison.png": atomic.write_bytes(folder / "comparison.png",
                                                 picture_png(log, c, comparison)),
        }

    return publish_folder(out_dir, write, owned=WHATIF_FILES, inputs=[log.path])
