"""The review commands: `info`, `audit`, `view`, and the audit steps `demo` shares."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from sffaudit.cli.app import (
    FORMAT_HELP,
    Backend,
    ClaimedSets,
    Format,
    app,
    compile_notice,
    echo_grid,
    echo_json,
    echo_table,
    first_run,
    predictor_needs_claimed_sets,
    require_extra,
)
from sffaudit.errors import SffauditError
from sffaudit.paths import shipped_predictor
from sffaudit.progress import progress_bar

Integration = Literal["exact", "grid"]


@app.command()
def info(
    file: Annotated[Path, typer.Argument(help="An MCAP recording.")],
    fmt: Annotated[Format, typer.Option("--format", help=FORMAT_HELP)] = "text",
) -> None:
    """Channels, message counts, duration, scenario and policy of a recording."""
    from sffaudit.log.info import info as log_info
    from sffaudit.log.info import summary_rows

    described = log_info(file)
    if fmt == "json":
        echo_json(described)
        return
    echo_table(summary_rows(described), title=f"recording {file.name}")
    echo_grid(
        ["channel", "schema", "messages"],
        ([topic, c["schema"], f"{c['messages']:,}"] for topic, c in described["channels"].items()),
        right=[2],
    )


def audit_with_progress(
    file: Path, config: Any, out_dir: Path, *, rrd: bool = True
) -> tuple[Any, dict[str, Path]]:
    """Read, audit and write the report of one log, with a stage bar on a terminal and the
    first-run compile notice (only after the file proved readable, so that a bad file still
    fails in one line). Returns (AuditResult, report paths)."""
    from sffaudit.audit import audit
    from sffaudit.log import read
    from sffaudit.log.info import info as log_info
    from sffaudit.outdir import check_folder, publish_folder
    from sffaudit.report import REPORT_FILES, write_report

    check_folder(out_dir, REPORT_FILES, [file])  # fail before the work, not after it
    if first_run():
        log_info(file)
        compile_notice()
    name = file.name
    with progress_bar(3, f"audit {name}: reading the log") as update:
        log = read(file)
        update(1, 3, description=f"audit {name}: SFF, RSS, blame")
        result = audit(log, config)
        update(2, 3, description=f"audit {name}: writing the report")
        paths = publish_folder(  # the whole folder at once: never a mix of two audits
            out_dir, lambda d: write_report(result, d, rrd=rrd), owned=REPORT_FILES, inputs=[file]
        )
        update(3, 3)
    return result, paths


@app.command()
def audit(
    files: Annotated[
        list[Path],
        typer.Argument(
            help="An MCAP recording; or several, folders (every *.mcap below) and globs: a fleet."
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "-o", "--out", help="Report folder \\[default: reports/NAME; a fleet: reports/fleet]."
        ),
    ] = None,
    fmt: Annotated[
        Format, typer.Option("--format", help="text: one line; json: the summary on stdout.")
    ] = "text",
    claimed_sets: Annotated[
        ClaimedSets, typer.Option(help="Claimed sets: hand-written procedure or the predictor.")
    ] = "procedure",
    predictor: Annotated[
        Path | None,
        typer.Option(help="Predictor checkpoint (.pt) \\[default: the shipped one]."),
    ] = None,
    rrd: Annotated[bool, typer.Option(help="Write run.rrd for rerun.")] = True,
    integration: Annotated[
        Integration,
        typer.Option(
            help="SFF potential: exact (continuous time) or grid (slice sum, approximate)."
        ),
    ] = "exact",
    workers: Annotated[
        int, typer.Option(help="A fleet: local processes (0 = all cores).", min=0)
    ] = 0,
    backend: Annotated[
        Backend, typer.Option(help="A fleet: where logs are audited (ray: sffaudit\\[ray]).")
    ] = "local",
    address: Annotated[str | None, typer.Option(help="A fleet: Ray cluster address.")] = None,
) -> None:
    """Recompute SFF and RSS for every step, explain decisions, assign blame, write the report.

    Several logs (or a folder, or a glob) make a fleet: each log's report in OUT/logs/NAME,
    the fleet tables and fleet.html in OUT; a rerun reuses every finished log."""
    from sffaudit.audit import AuditConfig
    from sffaudit.fleet.units import is_glob

    predictor_needs_claimed_sets(predictor, claimed_sets)
    if claimed_sets == "predictor" and predictor is None:
        predictor = shipped_predictor()
    config = AuditConfig(
        claimed_sets=claimed_sets,
        predictor_path=str(predictor) if claimed_sets == "predictor" else None,
        sff_integration=integration,
    )
    if len(files) > 1 or files[0].is_dir() or (is_glob(str(files[0])) and not files[0].exists()):
        if backend == "ray":
            require_extra("ray", "ray", "--backend ray")
        audit_fleet(files, out or Path("reports") / "fleet", config, workers, backend, address,
                    rrd=rrd, fmt=fmt)  # fmt: skip
        return
    file = files[0]
    out_dir = out if out is not None else Path("reports") / file.stem
    result, paths = audit_with_progress(file, config, out_dir, rrd=rrd)
    if fmt == "json":
        echo_json(result.summary)
    else:
        typer.echo(result.one_line())
        typer.echo(f"report: {paths['report.html']}")


def audit_fleet(
    files: list[Path],
    out: Path,
    config: Any,
    workers: int,
    backend: str,
    address: str | None,
    *,
    rrd: bool,
    fmt: str,
) -> None:
    """`audit` of several logs: a bar with ETA over the logs, then one line (or JSON)."""
    from sffaudit.fleet import run_fleet
    from sffaudit.fleet.units import discover

    n = len(discover(files))
    if first_run():
        compile_notice()
    with progress_bar(n, f"audit {n} logs") as update:

        def on_progress(done: int, total: int, rec: dict[str, Any]) -> None:
            update(done, total, description=f"audit {total} logs: {rec['name']}")

        result = run_fleet(files, out, config, workers=workers, backend=backend,
                           address=address, rrd=rrd, on_progress=on_progress)  # fmt: skip
    if fmt == "json":
        echo_json(result.meta)
    else:
        typer.echo(result.one_line())
        typer.echo(f"report: {result.paths['fleet.html']}")
    for failure in result.failures:
        typer.echo(f"sffaudit: error: {failure['reason']}", err=True)
    if result.failures:  # the others are audited and reported; the bad inputs exit 2
        raise typer.Exit(2)


@app.command()
def view(
    file: Annotated[Path, typer.Argument(help="A .rrd file (or a report folder).")],
    spawn: Annotated[
        bool,
        typer.Option(help="Start the rerun viewer; --no-spawn only prints how to open the file."),
    ] = True,
) -> None:
    """Open a rerun recording (with the blueprint it carries) in the rerun viewer, or say how.

    The viewer is started only with --spawn on a terminal and when the `rerun` binary (shipped
    with rerun-sdk) is found; otherwise the command prints the path and how to open it."""
    path = file / "run.rrd" if file.is_dir() else file
    if not path.exists():
        raise SffauditError(f"{path} does not exist; run `sffaudit audit LOG -o DIR` first.")
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not spawn or not sys.stdout.isatty() or not Path(exe).exists():
        typer.echo(path)
        typer.echo(f"open it with: rerun {path}   (or `rerun --serve-web {path}` for a browser)")
        return
    subprocess.run([exe, str(path)], check=False)
