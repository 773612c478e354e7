"""Reproduce the shipped predictor checkpoint `sffaudit/predictor/predictor.pt` from scratch.

    .venv/bin/python -m sffaudit.bench.reproduce_predictor OUT_DIR [--eval]

records, with the recorder of `sffaudit record` (autopilot ego, 50 NPCs, 3000 steps of 0.05 s):

    OUT_DIR/train/{no,low,intermediate,high}_s{1,2,3}.mcap      (TRAIN_SEEDS, 12 runs)
    OUT_DIR/heldout/{no,low,intermediate,high}_s{101,102}.mcap  (HELDOUT_SEEDS, 8 runs)

which is the same as, per level L and seed S,
`sffaudit record --policy autopilot --aggression L --seed S --steps 3000 -o OUT_DIR/...mcap`;
then trains on the training runs, in that order, with `train_from_recordings` (its defaults:
DEFAULT_DATASET, DEFAULT_MODEL, one torch thread; SHIPPED_EPOCHS = 4, seed 0) into
OUT_DIR/predictor.pt (+ .json). `sffaudit train-predictor OUT_DIR/train/*.mcap --epochs 4`
trains the same configuration (its glob order differs, so its weights do too). With `--eval`
it prints the held-out table, the same as
`sffaudit eval-predictor OUT_DIR/predictor.pt OUT_DIR/heldout/*.mcap`.

Then it records the calibration runs (every ego policy of `sffaudit.log.names.POLICIES` at
every level, seed CALIBRATION_SEED, CALIBRATION_STEPS steps) as
OUT_DIR/calibration/{policy}_{level}_{seed}.mcap and writes the claims' calibrated widening
into the checkpoint's .json (`sffaudit.predictor.calibrate.calibrate_checkpoint`, the block
`info.claims`).

Recording takes about 5 s per run, the dataset about 30 s, training about 2.5 minutes (one
thread, shared 2-core machine). The recorder and the training are deterministic: two runs gave
byte-identical weights (same torch build and thread count; training stops early only if it
overruns `max_minutes`).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sffaudit.log.names import LEVELS, POLICIES
from sffaudit.predictor.train import DEFAULT_DATASET, DEFAULT_MODEL

TRAIN_SEEDS = (1, 2, 3)
HELDOUT_SEEDS = (101, 102)
STEPS = 3000
N_NPCS = 50
SHIPPED_EPOCHS = 4
SHIPPED_SEED = 0
SHIPPED_MAX_MINUTES = 9.0
SHIPPED_DATASET = DEFAULT_DATASET
SHIPPED_MODEL = DEFAULT_MODEL
CALIBRATION_SEED = 7001
CALIBRATION_STEPS = 1200


def calibration_paths(out_dir: str | Path) -> list[Path]:
    """The calibration recordings under out_dir, one per (ego policy, level)."""
    return [Path(out_dir) / "calibration" / f"{pol}_{lvl}_{CALIBRATION_SEED}.mcap"
            for lvl in LEVELS for pol in POLICIES]


def make_calibration_recordings(out_dir: str | Path) -> list[Path]:
    """Record the calibration runs (skipping files that already exist)."""
    from sffaudit.record import record_run

    paths = calibration_paths(out_dir)
    for path in paths:
        if path.exists():
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        pol, level, seed = path.stem.split("_")
        record_run(path, policy=pol, aggression=level, seed=int(seed),
                   steps=CALIBRATION_STEPS, n_npcs=N_NPCS)
    return paths


def recording_paths(out_dir: str | Path, split: str) -> list[Path]:
    """The recordings of `split` ("train" or "heldout") under out_dir, in a fixed order."""
    seeds = TRAIN_SEEDS if split == "train" else HELDOUT_SEEDS
    return [Path(out_dir) / split / f"{lvl}_s{s}.mcap" for lvl in LEVELS for s in seeds]


def make_recordings(out_dir: str | Path) -> dict[str, list[Path]]:
    """Record every training and held-out run (skipping files that already exist)."""
    from sffaudit.record import record_run

    out: dict[str, list[Path]] = {}
    for split in ("train", "heldout"):
        paths = recording_paths(out_dir, split)
        for path in paths:
            if path.exists():
                continue
            path.parent.mkdir(parents=True, exist_ok=True)
            level, seed = path.stem.split("_s")
            record_run(path, policy="autopilot", aggression=level, seed=int(seed), steps=STEPS,
                       n_npcs=N_NPCS)
        out[split] = paths
    return out


def train_shipped(recordings: Sequence[Path], checkpoint: str | Path,
                  progress: bool = True) -> dict[str, Any]:
    """Train the shipped configuration on `recordings` into `checkpoint`."""
    from sffaudit.predictor.train import train_from_recordings

    return train_from_recordings(
        recordings, checkpoint, epochs=SHIPPED_EPOCHS, seed=SHIPPED_SEED,
        max_minutes=SHIPPED_MAX_MINUTES, dataset_config=SHIPPED_DATASET, progress=progress,
        model_overrides=SHIPPED_MODEL,
    )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sffaudit.bench.reproduce_predictor",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--eval", action="store_true", help="print the held-out table")
    args = parser.parse_args(argv)
    recs = make_recordings(args.out_dir)
    ckpt = args.out_dir / "predictor.pt"
    summary = train_shipped(recs["train"], ckpt)
    brief = {k: summary[k] for k in ("samples", "epochs_run", "final", "dataset_seconds",
                                     "train_seconds", "checkpoint")}
    print(json.dumps(brief, indent=2, default=str))
    from sffaudit.predictor.calibrate import calibrate_checkpoint

    q = calibrate_checkpoint(ckpt, make_calibration_recordings(args.out_dir))
    print(f"claims calibrated: q_mps {q:.4f}")
    if args.eval:
        from sffaudit.predictor.evaluate import evaluate_recordings, format_table

        print(format_table(evaluate_recordings(ckpt, recs["heldout"])))


if __name__ == "__main__":
    main()
