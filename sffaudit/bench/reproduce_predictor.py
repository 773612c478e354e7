"""Reproduce the shipped predictor checkpoint `sffaudit/predictor/predictor.pt` from scratch.

    .venv/bin/python -m sffaudit.bench.reproduce_predictor OUT_DIR
        [--checkpoint sffaudit/predictor/predictor.pt] [--report reports/predictor]
        [--readme README.md]

records, with the recorder of `sffaudit record` (50 NPCs, steps of 0.05 s, town TOWN), every
ego policy of `sffaudit.log.names.POLICIES` (sff on procedure claims) at every level:

    OUT_DIR/train/{policy}_{level}_s{seed}.mcap     (train seeds, below the evaluation range)
    OUT_DIR/heldout/{policy}_{level}_s{seed}.mcap   (held-out seeds, distinct from them)

which is, per recording, `sffaudit record --policy P --aggression L --seed S --steps STEPS
--town calibrated -o ...mcap`. The blind `none` ego crashes after a few hundred steps and its
run ends there, so it is recorded on more seeds (`BLIND_*_SEEDS`) to contribute about as many
samples as each other policy. Then it trains on the training runs, in `recording_paths` order,
with `train_from_recordings` (DEFAULT_DATASET, DEFAULT_MODEL, one torch thread; SHIPPED_EPOCHS,
seed 0) into the checkpoint (default OUT_DIR/predictor.pt, + .json); records the calibration
runs (every policy at every level, seed CALIBRATION_SEED, CALIBRATION_STEPS steps) as
OUT_DIR/calibration/{policy}_{level}_{seed}.mcap and writes the claims' calibrated widening
into the .json (`calibrate.calibrate_checkpoint`, the block `info.claims`); and writes the
held-out coverage table (`write_coverage_report`: REPORT/coverage.md and, with `--readme`,
the README's generated block).

The .pt is a function of the recordings alone (recorder and training deterministic, the
torch save written through memory so its zip names do not depend on the file name): two runs
on the same machine give byte-identical weights (`cmp`). The .json holds the wall and CPU
seconds as well, which differ from run to run.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit import atomic
from sffaudit.log.names import LEVELS, POLICIES
from sffaudit.predictor.train import DEFAULT_DATASET, DEFAULT_MODEL

TOWN = "calibrated"
TRAIN_SEEDS = (1, 2)
HELDOUT_SEEDS = (101, 102)
BLIND_TRAIN_SEEDS = tuple(range(1, 13))
BLIND_HELDOUT_SEEDS = tuple(range(101, 107))
STEPS = 2500
N_NPCS = 50
SHIPPED_EPOCHS = 4
SHIPPED_SEED = 0
SHIPPED_MAX_MINUTES = 9.0
SHIPPED_DATASET = DEFAULT_DATASET
SHIPPED_MODEL = DEFAULT_MODEL
CALIBRATION_SEED = 7001
CALIBRATION_STEPS = 1200
COVERAGE_BEGIN = (
    "<!-- predictor-coverage: written by `python -m sffaudit.bench.reproduce_predictor OUT "
    "--readme README.md`; do not edit by hand -->"
)
COVERAGE_END = "<!-- /predictor-coverage -->"


def split_seeds(policy: str, split: str) -> tuple[int, ...]:
    """World seeds of `policy` in `split` ("train" or "heldout"); all below 50000."""
    blind = policy == "none"
    if split == "train":
        return BLIND_TRAIN_SEEDS if blind else TRAIN_SEEDS
    return BLIND_HELDOUT_SEEDS if blind else HELDOUT_SEEDS


def recording_paths(out_dir: str | Path, split: str) -> list[Path]:
    """The recordings of `split` ("train" or "heldout") under out_dir, in a fixed order."""
    return [Path(out_dir) / split / f"{pol}_{lvl}_s{s}.mcap"
            for lvl in LEVELS for pol in POLICIES for s in split_seeds(pol, split)]


def calibration_paths(out_dir: str | Path) -> list[Path]:
    """The calibration recordings under out_dir, one per (ego policy, level)."""
    return [Path(out_dir) / "calibration" / f"{pol}_{lvl}_{CALIBRATION_SEED}.mcap"
            for lvl in LEVELS for pol in POLICIES]


def record_missing(paths: Sequence[Path], steps: int) -> list[Path]:
    """Record every file of `paths` that does not exist yet (name `{policy}_{level}_[s]{seed}`),
    `steps` steps in TOWN; returns `paths`."""
    from sffaudit.record import record_run

    for path in paths:
        if path.exists():
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        pol, level, seed = path.stem.split("_")
        record_run(path, policy=pol, aggression=level, seed=int(seed.lstrip("s")), steps=steps,
                   n_npcs=N_NPCS, town=TOWN)
    return list(paths)


def train_shipped(recordings: Sequence[Path], checkpoint: str | Path,
                  progress: bool = True) -> dict[str, Any]:
    """Train the shipped configuration on `recordings` into `checkpoint`."""
    from sffaudit.predictor.train import train_from_recordings

    return train_from_recordings(
        recordings, checkpoint, epochs=SHIPPED_EPOCHS, seed=SHIPPED_SEED,
        max_minutes=SHIPPED_MAX_MINUTES, dataset_config=SHIPPED_DATASET, progress=progress,
        model_overrides=SHIPPED_MODEL,
    )


def samples_by_policy(summary: dict[str, Any]) -> pd.DataFrame:
    """Training samples per (level, policy) from a `train_from_recordings` summary."""
    rows = [dict(zip(("policy", "level", "seed"), Path(name).stem.split("_"), strict=True),
                 samples=n)
            for name, n in zip(summary["recordings"], summary["samples_per_recording"],
                               strict=True)]
    tab = pd.DataFrame(rows).pivot_table(index="level", columns="policy", values="samples",
                                         aggfunc="sum")
    return tab.reindex(index=list(LEVELS), columns=list(POLICIES))


def coverage_by_policy(checkpoint: str | Path, heldout: Sequence[Path]) -> pd.DataFrame:
    """Coverage per level (rows, "all" last) and ego policy (columns, those with recordings in
    `heldout`, named `{policy}_{level}_s{seed}.mcap`), each by `calibrate.coverage_table`."""
    from sffaudit.predictor.calibrate import coverage_table

    cols = {}
    for pol in POLICIES:
        mine = [p for p in heldout if Path(p).stem.split("_")[0] == pol]
        if mine:
            cols[pol] = coverage_table(checkpoint, mine).set_index("aggression")["coverage"]
    return pd.DataFrame(cols).rename_axis("aggression").reset_index()


def coverage_block(table: pd.DataFrame, checkpoint: str | Path, n_recordings: int,
                   by_policy: pd.DataFrame | None = None) -> str:
    """The coverage table as Markdown with the lines saying what was measured on what."""
    from sffaudit.predictor.calibrate import LEVEL, markdown

    q = float(table["q_mps"].iloc[0])
    seeds = sorted({*HELDOUT_SEEDS, *BLIND_HELDOUT_SEEDS})
    cols = ["aggression", "samples", "coverage", "area_ratio", "minADE_3s", "cv_minADE_3s",
            "better_than_cv"]
    return "\n".join([
        f"Held-out coverage of `{Path(checkpoint).name}`'s calibrated claims (widening "
        f"q = {q:.4f} m/s for {LEVEL:.0%} coverage, calibrated on seed {CALIBRATION_SEED}): "
        f"{n_recordings} recordings of every ego policy ({', '.join(POLICIES)}) at every level "
        f"in the town `{TOWN}`, world seeds {seeds[0]}-{seeds[-1]} (none of them trained or "
        f"calibrated on), {STEPS} steps (the blind ego's runs end at its crash). coverage: share "
        "of samples whose actual progress stays inside the claim for all 3 s; area_ratio: the "
        "claim's swept area over the safety procedure's; minADE_3s [m] of the predictor and of "
        "constant velocity on the same samples, better_than_cv = 1 - their ratio.",
        "",
        markdown(table[cols]),
        "",
        *([] if by_policy is None else [
            "Coverage per ego policy of the recording (same samples, split by recording):",
            "",
            markdown(by_policy),
            "",
        ]),
    ])


def write_coverage_report(checkpoint: str | Path, heldout: Sequence[Path],
                          report_dir: str | Path, readme: Path | None = None) -> pd.DataFrame:
    """Measure `calibrate.coverage_table` (with accuracy) on `heldout`, and per ego policy
    (`coverage_by_policy`), write
    report_dir/coverage.md (and splice it into `readme` between the COVERAGE markers)."""
    from sffaudit.bench.publish import splice
    from sffaudit.predictor.calibrate import coverage_table

    table = coverage_table(checkpoint, heldout, with_accuracy=True)
    block = coverage_block(table, checkpoint, len(heldout),
                           coverage_by_policy(checkpoint, heldout))
    text = None
    if readme is not None:  # checked before anything is written
        text = splice(readme.read_text(), block, COVERAGE_BEGIN, COVERAGE_END)
    atomic.write_text(atomic.make_parent(Path(report_dir) / "coverage.md"), block)
    if readme is not None and text is not None:
        atomic.write_text(readme, text)
    return table


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sffaudit.bench.reproduce_predictor",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--checkpoint", type=Path, help="default OUT_DIR/predictor.pt")
    parser.add_argument("--report", type=Path, help="write DIR/coverage.md (default OUT_DIR)")
    parser.add_argument("--readme", type=Path, help="splice the coverage table into it")
    parser.add_argument("--skip-training", action="store_true",
                        help="use the existing checkpoint (calibrate and report only)")
    args = parser.parse_args(argv)
    ckpt = args.checkpoint or args.out_dir / "predictor.pt"
    train = record_missing(recording_paths(args.out_dir, "train"), STEPS)
    if not args.skip_training:
        summary = train_shipped(train, ckpt)
        brief = {k: summary[k] for k in ("samples", "epochs_run", "final", "dataset_seconds",
                                         "train_seconds", "dataset_cpu_seconds",
                                         "train_cpu_seconds", "checkpoint")}
        print(json.dumps(brief, indent=2, default=str))
        cpu_min = (summary["dataset_cpu_seconds"] + summary["train_cpu_seconds"]) / 60.0
        print(f"dataset + training: {cpu_min:.2f} CPU minutes ({os.cpu_count()} cores)")
        print("training samples per level and ego policy:")
        print(samples_by_policy(summary).to_string())
    from sffaudit.predictor.calibrate import calibrate_checkpoint

    calibration = record_missing(calibration_paths(args.out_dir), CALIBRATION_STEPS)
    print(f"claims calibrated: q_mps {calibrate_checkpoint(ckpt, calibration):.4f}")
    heldout = record_missing(recording_paths(args.out_dir, "heldout"), STEPS)
    write_coverage_report(ckpt, heldout, args.report or args.out_dir, args.readme)
    print((Path(args.report or args.out_dir) / "coverage.md").read_text())


if __name__ == "__main__":
    main()
