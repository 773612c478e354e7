"""Peak resident memory of whole `sffaudit` processes on the hostile corpus and on real inputs.

Each case runs `/usr/bin/time -f %M python -m sffaudit.cli ...` in a fresh process: the peak RSS
[MB] of that process alone, imports included (nothing subtracted, nothing freed first). The
corpus is `_hostile` (crafted metadata and tables, bombs, off-map, stacked, piled-up and
long-overlapping actors)
plus the XML bomb through `import sumo`; `--real` adds the audit of recordings/sample.mcap and
of the SUMO fixture's import, and `--log FILE` the audit of any other recording (a 5000-step
`sffaudit record --steps 5000 --seed 123`, say). Prints one Markdown row per case: name, class,
exit code, peak RSS [MB], wall time [s], the first stderr line. `test_peak_rss.py` asserts the
bounds; run `python -m tests.robustness.peak_rss --real` for the table.
"""

from __future__ import annotations

import argparse
import gzip
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from tests.robustness import _hostile

ROOT = Path(__file__).resolve().parents[2]
TIME = shutil.which("time") or "/usr/bin/time"
SUMO = ROOT / "tests" / "fixtures" / "sumo"


@dataclass(frozen=True)
class Case:
    """One command of the corpus: `argv` after `sffaudit`, the class it belongs to."""

    name: str
    kind: str
    argv: tuple[str, ...]


@dataclass(frozen=True)
class Peak:
    """What one case's process did: exit code, peak RSS [MB], wall time [s], stderr's first
    line (the refusal, or '')."""

    code: int
    peak_mb: float
    wall_s: float
    first_line: str


def _audit(path: Path, out: Path) -> tuple[str, ...]:
    return ("audit", str(path), "-o", str(out / f"{path.stem}.out"))


def corpus(folder: Path) -> list[Case]:
    """Write every hostile input into `folder`; the commands that feed them to the CLI."""
    cases: list[Case] = []
    classes = {
        "crafted metadata": _hostile.crafted_metadata(),
        "crafted tables": _hostile.crafted_tables(),
        "bomb": _hostile.bombs(),
        "off-map": {"off_map.mcap": _hostile.off_map()},
        "stacked": {"stacked_60_steps.mcap": _hostile.stacked(n_steps=60)},
        "pile-up": {"pile_up.mcap": _hostile.stacked(n_steps=2, n_actors=1000)},
        "long overlap": {"stacked.mcap": _hostile.stacked(),
                         "stacked_1000_steps.mcap": _hostile.stacked(n_steps=1000),
                         "stacked_80_cars.mcap": _hostile.stacked(n_actors=80)},
    }
    for kind, files in classes.items():
        for name, data in sorted(files.items()):
            path = folder / name
            path.write_bytes(data)
            cases.append(Case(name, kind, _audit(path, folder)))
    bomb = folder / "xml_bomb.fcd.xml.gz"
    bomb.write_bytes(gzip.compress(b"<fcd-export>" + b"<a>" * 20_000_000, 9))
    cases.append(Case(bomb.name, "xml bomb", ("import", "sumo", "--fcd", str(bomb), "--net",
                                              str(SUMO / "grid.net.xml"), "-o",
                                              str(folder / "bomb.mcap"))))  # fmt: skip
    return cases


def real_cases(folder: Path, logs: list[Path]) -> list[Case]:
    """The audit of the sample recording, the SUMO fixture's import and audit, `logs`' audits.
    The SUMO audit needs its import first: run the cases in order."""
    sumo_log = folder / "sumo_fixture.mcap"
    cases = [
        Case("sample.mcap", "real", _audit(ROOT / "recordings" / "sample.mcap", folder)),
        Case("sumo import", "real", (
            "import", "sumo", "--fcd", str(SUMO / "fcd.xml.gz"), "--net",
            str(SUMO / "grid.net.xml"), "--collisions", str(SUMO / "collisions.xml"),
            "--types", str(SUMO / "vtypes.xml"), "-o", str(sumo_log))),
        Case("sumo audit", "real", _audit(sumo_log, folder)),
    ]  # fmt: skip
    return cases + [Case(p.name, "real", _audit(p, folder)) for p in logs]


def measure(case: Case, timeout_s: float = 900.0) -> Peak:
    """Run one case in a fresh process under `time -f %M` (its own peak RSS)."""
    t0 = time.perf_counter()
    proc = subprocess.run(
        [TIME, "-f", "peak-kb %M", sys.executable, "-m", "sffaudit.cli", *case.argv],
        capture_output=True, text=True, timeout=timeout_s, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT), "RERUN_ANALYTICS": "0"},
    )  # fmt: skip
    wall_s = time.perf_counter() - t0
    lines = proc.stderr.strip().splitlines()
    kb = next(int(x.split()[-1]) for x in reversed(lines) if x.startswith("peak-kb "))
    lines = [x for x in lines if not x.startswith(("peak-kb ", "Command exited"))]
    return Peak(proc.returncode, kb / 1024, wall_s, lines[0] if lines else "")


def main(argv: list[str] | None = None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m tests.robustness.peak_rss")
    ap.add_argument("--real", action="store_true", help="also the sample and the SUMO fixture")
    ap.add_argument("--log", type=Path, action="append", default=[], help="another recording")
    ap.add_argument("--only-real", action="store_true", help="skip the hostile corpus")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = [] if args.only_real else corpus(folder)
        if args.real or args.log or args.only_real:
            cases += real_cases(folder, [p.resolve() for p in args.log])
        print("| input | class | exit | peak RSS [MB] | wall [s] | stderr |")
        print("|---|---|---|---|---|---|")
        for case in cases:
            p = measure(case)
            line = p.first_line.replace("|", "\\\\|")[:110]
            print(f"| {case.name} | {case.kind} | {p.code} | {p.peak_mb:.0f} | {p.wall_s:.1f} "
                  f"| {line} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
