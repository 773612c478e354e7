"""Every published file of the benchmark, written from runs.parquet alone: table.md, table.csv,
arrivals.png, accident_free_steps.png (`report.bench_table`), paired.md and survival_<level>.png
(`bench.stats` rendered by `report.bench_stats`), bench_meta.json (`bench.meta`) and, given a
README, its results block between `BEGIN` and `END` (the provenance sentence, the claims with
their p-values, the table and the plots). `sffaudit bench table` calls `publish` after its runs;
the README check test regenerates the block from the committed runs.parquet.

Command line: `python -m sffaudit.bench.publish DIR [--readme README.md]` republishes DIR from
DIR/runs.parquet; bad input (no readable runs.parquet, a README without the markers): one line,
exit 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit import atomic
from sffaudit.bench import stats
from sffaudit.bench.meta import bench_meta
from sffaudit.bench.units import EVAL_SEED_BASE
from sffaudit.errors import SffauditError
from sffaudit.log.names import POLICIES
from sffaudit.report.bench_stats import claims_paragraph, md_text, paired_markdown, survival_plot
from sffaudit.report.bench_table import (
    PAPER_TABLE1,
    summarize_runs,
    table_markdown,
    write_bench_table,
)

BEGIN = (
    "<!-- bench-results: written by `python -m sffaudit.bench.publish reports/bench --readme "
    "README.md` from reports/bench/runs.parquet; do not edit by hand -->"
)
END = "<!-- /bench-results -->"


def load_runs(path: Path) -> pd.DataFrame:
    """DIR/runs.parquet (or the file itself); `SffauditError` naming it if it cannot be read."""
    path = path / "runs.parquet" if path.is_dir() else path
    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as e:
        raise SffauditError(f"{path}: not a readable runs.parquet ({e.__class__.__name__})") from e


# Every name `publish` may write in the folder (survival_<level>.png for each level), besides
# runs.parquet when `bench table` hands it over: the set that lands (or stays) whole.
OWNED = ("table.csv", "table.md", "arrivals.png", "accident_free_steps.png", "paired.md",
         "bench_meta.json")  # fmt: skip
RUNS_FILE = "runs.parquet"


def _owned(out_dir: Path, with_runs: bool) -> set[str]:
    """The names a new set replaces: `OWNED`, every survival plot already there (a level the
    new runs lack must not keep an old plot), and runs.parquet when it is part of the set."""
    old = {p.name for p in out_dir.glob("survival_*.png")} if out_dir.is_dir() else set()
    return set(OWNED) | old | ({RUNS_FILE} if with_runs else set())


def _write_set(runs: pd.DataFrame, folder: Path, with_runs: bool) -> dict[str, Path]:
    """Every derived file of `runs` (and runs.parquet itself when `with_runs`) into `folder`."""
    paths = write_bench_table(runs, folder, PAPER_TABLE1)
    paired, logrank = stats.paired_differences(runs), stats.logrank_table(runs)
    survival = stats.survival_summary(runs)
    paths["paired.md"] = atomic.write_text(
        folder / "paired.md", paired_markdown(paired, survival, logrank, stats.ALPHA)
    )
    for level, at in survival.groupby("level", sort=False):
        name = f"survival_{level}.png"
        n_runs = dict(zip(at["policy"], at["runs"], strict=True))
        paths[name] = survival_plot(stats.km_curves(runs, level), level, folder / name, n_runs)
    meta = json.dumps(bench_meta(runs), indent=2) + "\n"
    paths["bench_meta.json"] = atomic.write_text(folder / "bench_meta.json", meta)
    if with_runs:
        paths[RUNS_FILE] = atomic.write_with(
            folder / RUNS_FILE, lambda tmp: runs.to_parquet(tmp, index=False)
        )
    return paths


def publish(
    runs: pd.DataFrame, out_dir: Path, readme: Path | None = None, *, with_runs: bool = False
) -> dict[str, Path]:
    """Write every published file of `runs` into `out_dir` as one set (and then the block into
    `readme`); returns name -> path. With `with_runs`, runs.parquet itself is part of the set.

    The set is built in a staging folder and swapped in with the rest of `out_dir` in one step
    (`sffaudit.outdir.publish_folder`; the per-run logs and any other file are carried over as
    hard links), so a failure (a full disk between two files, Ctrl-C, a kill) leaves the
    previous set whole: never a new table.csv beside an old table.md. An OS refusal is one
    `OutputError` line (exit 2)."""
    from sffaudit.outdir import publish_folder

    out_dir = Path(out_dir)
    readme_text = None
    if readme is not None:  # checked before anything is written
        link = Path(os.path.relpath(out_dir.resolve(), readme.resolve().parent)).as_posix()
        readme_text = splice(_read(readme), readme_block(runs, link))
    paths = publish_folder(
        out_dir, lambda folder: _write_set(runs, folder, with_runs),
        owned=_owned(out_dir, with_runs),
    )  # fmt: skip
    if readme is not None and readme_text is not None:
        paths[readme.name] = atomic.write_text(readme, readme_text)
    return paths


def check_readme(path: Path) -> None:
    """`SffauditError` unless `path` reads and holds the results markers."""
    extract(_read(path))


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as e:
        raise SffauditError(f"{path}: cannot be read ({e.strerror or e})") from None


def splice(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """`text` with the lines between the `begin` and `end` markers (default: the benchmark's)
    replaced by `block`."""
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise SffauditError(f"the README lacks the markers {begin!r} ... {end!r}")
    return text[: start + len(begin)] + "\n" + block + text[stop:]


def extract(text: str, begin: str = BEGIN, end: str = END) -> str:
    """The block between the markers of `text` (what `splice` put there)."""
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise SffauditError(f"the README lacks the markers {begin!r} ... {end!r}")
    return text[start + len(begin) + 1 : stop]


def _minutes(seconds: float | None) -> str | None:
    return None if seconds is None else f"{seconds / 60.0:.1f} min"


def command(runs: pd.DataFrame, meta: dict[str, Any]) -> str:
    """The `sffaudit bench table` command line that reproduces the grid of `runs`."""
    per = meta["iterations_per_policy"]
    base = ",".join(str(b) for b in meta["seed_bases"])
    plain = [p for p in per if p != "sff-predictor"]
    steps = ",".join(str(s) for s in meta["steps"])
    parts = ["sffaudit bench table", f"--iterations {max(per.values())}", f"--steps {steps}",
             f"--seed-base {base}"]  # fmt: skip
    if plain != list(POLICIES):
        parts.append(f"--policies {','.join(plain)}")
    if meta.get("towns"):
        parts.append(f"--town {','.join(meta['towns'])}")
    if "sff-predictor" in per:
        path = runs.loc[runs["policy"] == "sff-predictor", "predictor"].dropna()
        parts.append(f"--predictor {path.iloc[0] if len(path) else 'PATH'}")
        parts.append(f"--predictor-iterations {per['sff-predictor']}")
    return " ".join(parts)


def provenance_sentence(runs: pd.DataFrame) -> str:
    """Which command, seeds, code and machine produced `runs`, and its wall and CPU time."""
    meta = bench_meta(runs)
    lo, hi = meta["seed_range"]
    rule = (f"the evaluation range, >= {EVAL_SEED_BASE}, which no tuning used"
            if meta["evaluation_seeds"] else
            f"development seeds, below {EVAL_SEED_BASE}: not an evaluation")  # fmt: skip
    per = ", ".join(f"{n} {md_text(p)}" for p, n in meta["runs_per_policy"].items())
    code = ", ".join(f"`{md_text(c)}`" for c in meta["code_versions"] or []) or "not recorded"
    machines = ", ".join(f"{md_text(m['cpu_model'])} ({m['cpu_cores']} cores)"
                         for m in meta["machines"] or []) or "not recorded"  # fmt: skip
    wall, cpu = _minutes(meta["wall_s_total"]), _minutes(meta["cpu_s_total"])
    rec, aud = _minutes(meta["record_s_total"]), _minutes(meta["audit_s_total"])
    if wall is None or cpu is None:
        times = ("wall and CPU time not recorded (this runs.parquet predates per-run provenance; "
                 f"recording {rec}, auditing {aud} summed over runs, wall per stage)")  # fmt: skip
    else:
        n = len(meta["sessions"])
        times = (f"{wall} wall (the sum over {n} session{'s' if n > 1 else ''} of first run "
                 f"start to last run end), {cpu} CPU summed over runs; recording {rec} and "
                 f"auditing {aud} of wall summed over runs")  # fmt: skip
    towns = ", ".join(f"`{md_text(t)}`" for t in meta.get("towns") or [])
    towns = f"the town {towns}" if towns else "a town not recorded (before town presets)"
    return (f"Latest table: `{md_text(command(runs, meta))}`: {meta['runs']} runs ({per}) in "
            f"{towns}, on world seeds {lo}-{hi} ({rule}); code {code}; machine {machines}; "
            f"{times}. All figures here are computed from `runs.parquet` "
            "(`bench_meta.json`).")  # fmt: skip


def readme_block(runs: pd.DataFrame, link: str = "reports/bench") -> str:
    """The README's results block: provenance, claims, table, plots (links under `link`)."""
    paired, logrank = stats.paired_differences(runs), stats.logrank_table(runs)
    table = table_markdown(summarize_runs(runs, PAPER_TABLE1)).split("\n", 2)[2]
    levels = stats.survival_summary(runs)["level"].unique()
    lines = [
        provenance_sentence(runs),
        "",
        f"Claims, each backed by its paired test on the shared seeds (significant at p < "
        f"{stats.ALPHA:g}; a - b with a bootstrap 95 % interval and the Wilcoxon signed-rank p; "
        f"the time to the first collision by the log-rank test; all tables in "
        f"[`{link}/paired.md`]({link}/paired.md)):",
        "",
        claims_paragraph(paired, logrank, stats.ALPHA).rstrip("\n"),
        "",
        table.rstrip("\n"),
        "",
        f"![arrivals per policy and level]({link}/arrivals.png)",
        "",
        f"![accident-free steps per policy and level]({link}/accident_free_steps.png)",
        "",
        " ".join(f"![survival at {lv}]({link}/survival_{lv}.png)" for lv in levels),
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m sffaudit.bench.publish", description=__doc__)
    ap.add_argument("dir", type=Path, help="folder holding runs.parquet")
    ap.add_argument("--readme", type=Path, default=None, help="README to update")
    args = ap.parse_args(argv)
    try:
        paths = publish(load_runs(args.dir), args.dir, args.readme)
    except SffauditError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
