"""Report writers: the audit's tables, JSON, the Markdown decision trace, the self-contained HTML
page and the rerun recording, all written atomically into one folder.

`write_report(result, out_dir)` is what the CLI calls; `bench_table.write_bench_table` writes
the benchmark table of many runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from sffaudit import atomic
from sffaudit.errors import InputFileError
from sffaudit.report import jsonsafe
from sffaudit.report.parquet import write_parquet

if TYPE_CHECKING:
    from sffaudit.audit.result import AuditResult

__all__ = ["REPORT_FILES", "write_report"]

REPORT_FILES = (
    "audit.parquet",
    "pairs.parquet",
    "events.json",
    "summary.json",
    "trace.md",
    "report.html",
    "run.rrd",
)


def _events_doc(result: AuditResult) -> dict:
    return {
        "log": result.log.path.name,
        "sha256": result.log.sha256,
        "events": [e.to_dict() for e in result.events],
        "collisions": [c.to_dict() for c in result.collisions],
    }


def write_report(result: AuditResult, out_dir: Path, *, rrd: bool = True) -> dict[str, Path]:
    """Write every report file of one audit into `out_dir` (created if missing).

    Files: audit.parquet (result.steps), pairs.parquet (result.pairs), events.json (events and
    collision verdicts), summary.json (result.summary), trace.md, report.html and, when `rrd`,
    run.rrd. Each file is written under a temporary name and moved into place, so a failure
    never leaves a half-written file and never removes other files in the folder. Returns file
    name -> path. Raises `InputFileError` if `out_dir` exists and is not a folder.
    """
    from sffaudit.provenance import git_commit, package_versions
    from sffaudit.report.html_report import render_html
    from sffaudit.report.trace_md import render_trace

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputFileError(
            f"report folder {out_dir} exists and is not a folder; pass another -o."
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {
        "audit.parquet": write_parquet(result.steps, out_dir / "audit.parquet", result.log.meta),
        "pairs.parquet": write_parquet(result.pairs, out_dir / "pairs.parquet", result.log.meta),
        "events.json": atomic.write_text(
            out_dir / "events.json", jsonsafe.dumps(_events_doc(result)) + "\n"
        ),
        "summary.json": atomic.write_text(
            out_dir / "summary.json", jsonsafe.dumps(result.summary) + "\n"
        ),
        "trace.md": atomic.write_text(out_dir / "trace.md", render_trace(result)),
    }
    paths["report.html"] = atomic.write_text(
        out_dir / "report.html", render_html(result, package_versions(), git_commit())
    )
    if rrd:
        from sffaudit.viz.rerun_export import write_rrd

        paths["run.rrd"] = write_rrd(result, out_dir / "run.rrd")
    return paths
