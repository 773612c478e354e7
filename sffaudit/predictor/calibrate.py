"""Calibration and coverage of the learned claims on recordings (`sffaudit.predictor.envelope`).

`calibrate_checkpoint(checkpoint, paths)` measures, on the recordings `paths` (kept apart from
training), the widening q [m/s] under which the actual future progress of an actor stays inside
its claim's progress interval for 95 % of the samples, and writes it into the checkpoint's
.json (`info.claims`: q_mps, level, recordings, samples). `coverage_table(checkpoint, paths)`
reports, on other held-out recordings, per aggression level: the share of samples whose actual
future stays inside the claim for the whole horizon (`coverage`), and the claim's swept area
against the safety procedure's (`area_ratio`, mean of per-sample ratios; both claims follow the
same lane path with the same width, so the ratio of areas is the ratio of swept lengths
including a LENGTH_M car and its two MARGIN_M margins). Caps (car ahead, red lights) bind
only where the physics does, so neither measure applies them (the claim measured is the
uncapped one, a superset).

Run: `python -m sffaudit.predictor.calibrate CHECKPOINT.pt --calibrate DIR --evaluate DIR`.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from sffaudit.predictor.checkpoint import config_path, load_checkpoint
from sffaudit.predictor.dataset import AGGRESSION_LEVELS, DatasetConfig, build_dataset
from sffaudit.predictor.envelope import (
    calibrate_q,
    coverage,
    edge_profiles,
    envelope,
    mode_progress,
)
from sffaudit.predictor.evaluate import evaluate_dataset
from sffaudit.predictor.modes import infer
from sffaudit.sff import profile

LEVEL = 0.95
LENGTH_M = 4.5
MARGIN_M = 0.6
OTHER_REACTION_S = 0.5
TAIL_T_S = 20.0


def _progress(checkpoint: str | Path, paths: Sequence[str | Path], step_stride: int):
    """(model, dataset, mode progress (S, M, H), prob (S, M), actual progress (S, H))."""
    model, raster, _ = load_checkpoint(checkpoint)
    cfg = DatasetConfig(raster=raster, horizon=model.config.horizon,
                        label_dt_s=model.config.label_dt_s, step_stride=step_stride)
    ds = build_dataset(list(paths), cfg, seed=0)
    accel, prob = infer(model, ds.raster(), ds.state)
    dt = model.config.label_dt_s
    prog = mode_progress(accel, ds.speed_mps.astype(np.float64), dt)
    fut = ds.future[..., :2].astype(np.float64)
    step = np.diff(np.concatenate([np.zeros((fut.shape[0], 1, 2)), fut], axis=1), axis=1)
    actual = np.cumsum(np.hypot(step[..., 0], step[..., 1]), axis=1)
    return model, ds, prog, prob, actual


def calibrate_checkpoint(checkpoint: str | Path, paths: Sequence[str | Path],
                         step_stride: int = 20) -> float:
    """Measure q [m/s] on `paths` and store it in the checkpoint's .json; returns q."""
    model, ds, prog, prob, actual = _progress(checkpoint, paths, step_stride)
    q = calibrate_q(prog, prob, actual, model.config.label_dt_s, LEVEL)
    cfg_file = config_path(checkpoint)
    doc = json.loads(cfg_file.read_text())
    doc.setdefault("info", {})["claims"] = {
        "q_mps": round(q, 4), "level": LEVEL, "samples": len(ds),
        "recordings": sorted(Path(p).name for p in paths),
    }
    cfg_file.write_text(json.dumps(doc, indent=2, sort_keys=True))
    return q


def coverage_table(checkpoint: str | Path, paths: Sequence[str | Path],
                   step_stride: int = 20, with_accuracy: bool = False) -> pd.DataFrame:
    """Per aggression level (and "all"): samples, coverage, area_ratio (module doc), q_mps;
    with_accuracy: also minADE_3s of the predictor and of constant velocity on the same
    samples (`evaluate.evaluate_dataset`) and the predictor's improvement over it."""
    model, ds, prog, prob, actual = _progress(checkpoint, paths, step_stride)
    _, _, info = load_checkpoint(checkpoint)
    q = float(info.get("claims", {}).get("q_mps", 0.0))
    dt = model.config.label_dt_s
    speed = ds.speed_mps.astype(np.float64)
    brake = ds.max_brake_mps2.astype(np.float64)
    inside = coverage(prog, prob, actual, q, dt)
    lo, hi = envelope(prog, prob, q, dt)
    sigma, _ = edge_profiles(lo, hi, np.full_like(hi, np.inf), speed, brake, dt,
                             np.array([TAIL_T_S]))
    box = LENGTH_M + 2 * MARGIN_M
    claim_len = sigma[:, -1, 0] + box
    proc_len = profile.distance(speed, ds.accel_mps2.astype(np.float64),
                                np.full_like(speed, OTHER_REACTION_S), brake, TAIL_T_S) + box
    ratio = claim_len / proc_len
    names = np.array([*AGGRESSION_LEVELS, "unknown"])
    level = names[np.where(ds.aggression >= 0, ds.aggression, len(AGGRESSION_LEVELS))]
    df = pd.DataFrame({"aggression": level, "coverage": inside, "area_ratio": ratio})
    rows = [
        {"aggression": a, "samples": len(g), "coverage": g.coverage.mean(),
         "area_ratio": g.area_ratio.mean()}
        for a, g in [*df.groupby("aggression", sort=False), ("all", df)]
    ]
    out = pd.DataFrame(rows)
    out["q_mps"] = q
    if with_accuracy:
        ev = evaluate_dataset(model, ds)
        piv = ev.pivot(index="aggression", columns="method", values="minADE_3s")
        out["minADE_3s"] = out.aggression.map(piv["predictor"])
        out["cv_minADE_3s"] = out.aggression.map(piv["cv"])
        out["better_than_cv"] = 1.0 - out.minADE_3s / out.cv_minADE_3s
    return out


def markdown(df: pd.DataFrame) -> str:
    """A Markdown table of `df` (floats with 3 decimals)."""
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    for _, r in df.iterrows():
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in r]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--calibrate", type=Path, help="folder of calibration recordings")
    ap.add_argument("--evaluate", type=Path, help="folder of held-out recordings")
    args = ap.parse_args(argv)
    if args.calibrate:
        q = calibrate_checkpoint(args.checkpoint, sorted(args.calibrate.glob("*.mcap")))
        print(f"q_mps {q:.4f} written to {config_path(args.checkpoint)}")
    if args.evaluate:
        tab = coverage_table(args.checkpoint, sorted(args.evaluate.glob("*.mcap")),
                             with_accuracy=True)
        print(markdown(tab))


if __name__ == "__main__":
    main()
