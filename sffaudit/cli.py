"""The `sffaudit` command. Every user-caused error prints one line and exits with code 2."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from sffaudit.errors import SffauditError
from sffaudit.log.names import LEVELS, POLICIES
from sffaudit.progress import progress_bar

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Explainable driving-safety review: record, audit, report, benchmark.",
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks: the paper's table, and speed.")
import_app = typer.Typer(no_args_is_help=True, help="Import drives made by other tools.")
app.add_typer(bench_app, name="bench")
app.add_typer(import_app, name="import")


@app.command()
def record(
    out: Annotated[Path, typer.Option("-o", "--out", help="Output MCAP file.")] = Path(
        "recordings/run.mcap"
    ),
    policy: Annotated[str, typer.Option(help="Ego policy: none|autopilot|rss|sff.")] = "autopilot",
    aggression: Annotated[
        str, typer.Option(help="NPC aggression: no|low|intermediate|high.")
    ] = "no",
    seed: Annotated[int, typer.Option(help="World seed.")] = 0,
    steps: Annotated[int, typer.Option(help="Steps of 0.05 s.")] = 5000,
    npcs: Annotated[int, typer.Option(help="Number of NPC vehicles.")] = 50,
    viz: Annotated[bool, typer.Option(help="Also write Foxglove scene channels.")] = False,
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
    claimed_sets: Annotated[
        str, typer.Option(help="sff policy: claimed sets from 'procedure' or 'predictor'.")
    ] = "procedure",
    predictor: Annotated[
        Path | None, typer.Option(help="sff policy: predictor checkpoint (.pt).")
    ] = None,
) -> None:
    """Simulate one run and record it to MCAP."""
    from sffaudit.record import record_run

    params: dict[str, object] = {}
    if policy == "sff" and claimed_sets != "procedure":
        params["claimed_sets"] = claimed_sets
        if predictor is not None:
            params["predictor_path"] = str(predictor)
    with progress_bar(None, f"record {policy}/{aggression} seed {seed}") as update:
        summary = record_run(
            out,
            policy=policy,
            aggression=aggression,
            seed=seed,
            steps=steps,
            n_npcs=npcs,
            viz=viz,
            force=force,
            policy_params=params,
            progress=update,
        )
    typer.echo(summary.one_line())


@app.command()
def info(file: Annotated[Path, typer.Argument(help="An MCAP recording.")]) -> None:
    """Channels, message counts, duration, scenario and policy of a recording."""
    from sffaudit.log.info import info as log_info

    typer.echo(json.dumps(log_info(file), indent=2, default=str))


@app.command()
def audit(
    file: Annotated[Path, typer.Argument(help="An MCAP recording.")],
    out: Annotated[Path | None, typer.Option("-o", "--out", help="Report folder.")] = None,
    fmt: Annotated[
        str, typer.Option("--format", help="text|json (json: summary to stdout).")
    ] = "text",
    claimed_sets: Annotated[str, typer.Option(help="procedure|predictor")] = "procedure",
    predictor: Annotated[Path | None, typer.Option(help="Predictor checkpoint (.pt).")] = None,
    rrd: Annotated[bool, typer.Option(help="Write run.rrd for rerun.")] = True,
) -> None:
    """Recompute SFF and RSS for every step, explain decisions, assign blame, write the report."""
    from sffaudit.audit import AuditConfig, audit_file
    from sffaudit.report import write_report

    if fmt not in ("text", "json"):
        raise SffauditError(f"--format must be text or json, got {fmt!r}.")
    out_dir = out if out is not None else Path("reports") / file.stem
    config = AuditConfig(
        claimed_sets=claimed_sets, predictor_path=str(predictor) if predictor else None
    )
    result = audit_file(file, config)
    paths = write_report(result, out_dir, rrd=rrd)
    if fmt == "json":
        typer.echo(json.dumps(result.summary, indent=2, default=str))
    else:
        typer.echo(result.one_line())
        typer.echo(f"report: {paths['report.html']}")


@app.command()
def view(file: Annotated[Path, typer.Argument(help="A .rrd file (or a report folder).")]) -> None:
    """Open a rerun recording in the rerun viewer, or say how."""
    import shutil
    import subprocess

    path = file / "run.rrd" if file.is_dir() else file
    if not path.exists():
        raise SffauditError(f"{path} does not exist; run `sffaudit audit LOG -o DIR` first.")
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not sys.stdout.isatty() or not Path(exe).exists():
        typer.echo(f"open it with: rerun {path}   (or `rerun --serve-web {path}` for a browser)")
        return
    subprocess.run([exe, str(path)], check=False)


@bench_app.command("speed")
def bench_speed(
    steps: Annotated[int, typer.Option(help="Steps per measurement.")] = 2000,
    out: Annotated[Path, typer.Option("-o", "--out", help="Markdown output.")] = Path(
        "reports/bench/speed.md"
    ),
) -> None:
    """Speed of our world, recording, policies and audit, against SUMO and highway-env."""
    from sffaudit.bench.speed import run_speed_bench

    text = run_speed_bench(steps=steps, out_path=out, echo=typer.echo)
    typer.echo(text)


@bench_app.command("table")
def bench_table(
    iterations: Annotated[int, typer.Option(help="Iterations (seeds) per cell.")] = 50,
    steps: Annotated[int, typer.Option(help="Steps per run.")] = 5000,
    policies: Annotated[str, typer.Option(help="Comma-separated policies.")] = ",".join(POLICIES),
    levels: Annotated[str, typer.Option(help="Comma-separated aggression levels.")] = ",".join(
        LEVELS
    ),
    workers: Annotated[int, typer.Option(help="Local processes (0 = all cores).")] = 0,
    backend: Annotated[str, typer.Option(help="local|ray")] = "local",
    address: Annotated[str | None, typer.Option(help="Ray cluster address.")] = None,
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder.")] = Path(
        "reports/bench"
    ),
    predictor: Annotated[
        Path | None, typer.Option(help="Add an 'sff-predictor' row using this checkpoint.")
    ] = None,
    predictor_iterations: Annotated[
        int | None, typer.Option(help="Iterations of the sff-predictor row (default: all).")
    ] = None,
) -> None:
    """Reproduce the paper's table: policies x aggression x iterations, recorded and audited."""
    from sffaudit.bench.table import run_table

    result = run_table(
        iterations=iterations,
        steps=steps,
        policies=[p.strip() for p in policies.split(",") if p.strip()],
        levels=[lv.strip() for lv in levels.split(",") if lv.strip()],
        workers=workers,
        backend=backend,
        address=address,
        out_dir=out,
        predictor=str(predictor) if predictor else None,
        predictor_iterations=predictor_iterations,
    )
    typer.echo(result)


@app.command("train-predictor")
def train_predictor(
    recordings: Annotated[list[Path], typer.Argument(help="MCAP recordings to train on.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Checkpoint path (.pt).")] = Path(
        "predictor.pt"
    ),
    epochs: Annotated[int, typer.Option(help="Training epochs.")] = 4,
    seed: Annotated[int, typer.Option(help="Training seed.")] = 0,
    max_minutes: Annotated[float, typer.Option(help="Stop training after this long.")] = 9.0,
) -> None:
    """Train the learned claimed-set predictor from recordings."""
    from sffaudit.predictor.train import train_from_recordings

    # Sorted, so the same set of files trains the same weights whatever the shell's order.
    result = train_from_recordings(
        sorted(recordings), out, epochs=epochs, seed=seed, max_minutes=max_minutes
    )
    typer.echo(json.dumps(result, indent=2, default=str))


@app.command("eval-predictor")
def eval_predictor(
    checkpoint: Annotated[Path, typer.Argument(help="Predictor checkpoint (.pt).")],
    recordings: Annotated[list[Path], typer.Argument(help="Held-out MCAP recordings.")],
) -> None:
    """minADE/minFDE and probability-weighted ADE/FDE at 1, 2, 3 s against baselines."""
    from sffaudit.predictor.evaluate import evaluate_recordings, format_table

    typer.echo(format_table(evaluate_recordings(checkpoint, recordings)))


@import_app.command("sumo")
def import_sumo_cmd(
    fcd: Annotated[Path, typer.Option(help="SUMO floating-car data (.xml or .xml.gz).")],
    net: Annotated[Path, typer.Option(help="SUMO network (.net.xml).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output MCAP file.")],
    collisions: Annotated[Path | None, typer.Option(help="SUMO collision output.")] = None,
    types: Annotated[Path | None, typer.Option(help="vType or routes file with sizes.")] = None,
    ego: Annotated[str | None, typer.Option(help="SUMO vehicle id to treat as ego.")] = None,
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
) -> None:
    """Convert SUMO FCD output into an sffaudit MCAP log."""
    from sffaudit.importers.sumo import import_sumo
    from sffaudit.provenance import git_commit, package_versions

    summary = import_sumo(
        fcd,
        net,
        out,
        collisions_path=collisions,
        types_path=types,
        ego_id=ego,
        force=force,
        package_versions=package_versions(),
        git_commit=git_commit(),
    )
    typer.echo(str(summary))


@app.command()
def demo(
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the demo run.")] = Path(
        "reports/demo"
    ),
    policy: Annotated[str, typer.Option(help="Ego policy.")] = "sff",
    aggression: Annotated[str, typer.Option(help="NPC aggression.")] = "intermediate",
    seed: Annotated[int, typer.Option(help="World seed.")] = 1,
    steps: Annotated[int, typer.Option(help="Steps.")] = 5000,
) -> None:
    """The main job on defaults: record one run, audit it, write the report."""
    from sffaudit.audit import AuditConfig, audit_file
    from sffaudit.record import record_run
    from sffaudit.report import write_report

    log_path = Path("recordings") / f"demo_{policy}_{aggression}_{seed}.mcap"
    with progress_bar(None, f"record {policy}/{aggression} seed {seed}") as update:
        summary = record_run(
            log_path,
            policy=policy,
            aggression=aggression,
            seed=seed,
            steps=steps,
            force=True,
            progress=update,
        )
    typer.echo(summary.one_line())
    result = audit_file(log_path, AuditConfig())
    paths = write_report(result, out, rrd=True)
    typer.echo(result.one_line())
    typer.echo(f"report: {paths['report.html'].resolve()}")


def main() -> None:
    """Console entry point: run the app, turning user errors into one line and exit code 2."""
    import click

    try:
        code = app(standalone_mode=False)
    except SffauditError as exc:
        typer.echo(f"sffaudit: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        code = exc.exit_code
    except click.ClickException as exc:  # usage errors: bad option, missing argument
        exc.show()
        sys.exit(2)
    except (KeyboardInterrupt, click.exceptions.Abort):
        code = 130
    if code == 130:
        typer.echo("sffaudit: interrupted; files written so far are closed and readable.", err=True)
    if isinstance(code, int) and code:
        sys.exit(code)


if __name__ == "__main__":
    main()
