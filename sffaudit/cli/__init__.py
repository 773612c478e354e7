"""The `sffaudit` command.

Exit codes: 0 ok; 2 a usage error (unknown option or command, missing or malformed argument)
or bad input (missing or damaged file, existing output without --force, missing optional
extra), each reported as ONE line on stderr, `sffaudit: error: ...`; 130 interrupted (Ctrl-C:
one line saying what was kept; no output is left half-written). `sffaudit` alone (or
`sffaudit bench` alone) prints the help and exits 2, as click does for a command group called
without a command: the help is what a person wants, and a script that forgot the command still
fails.

The commands live in `record`/`demo` (here), `review` (info, audit, view) and `more` (bench,
training, import), `whatif` (counterfactual replay); `app` holds the Typer objects and shared
helpers.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from sffaudit.cli.app import (
    ClaimedSets,
    Level,
    Policy,
    Town,
    app,
    compile_notice,
    first_run,
    predictor_needs_claimed_sets,
)
from sffaudit.errors import OutputExistsError, SffauditError
from sffaudit.interrupt import last_kept
from sffaudit.paths import shipped_predictor
from sffaudit.progress import progress_bar

__all__ = ["app", "main"]


@app.command()
def record(
    out: Annotated[Path, typer.Option("-o", "--out", help="Output MCAP file.")] = Path(
        "recordings/run.mcap"
    ),
    policy: Annotated[Policy, typer.Option(help="Ego policy.")] = "autopilot",
    aggression: Annotated[Level, typer.Option(help="NPC aggression.")] = "no",
    seed: Annotated[int, typer.Option(min=0, help="World seed.")] = 0,
    steps: Annotated[int, typer.Option(min=1, help="Steps of 0.05 s.")] = 5000,
    npcs: Annotated[int, typer.Option(min=0, help="Number of NPC vehicles.")] = 50,
    town: Annotated[
        Town,
        typer.Option(help="Town preset: calibrated (the paper's danger) or classic (earlier)."),
    ] = "calibrated",
    viz: Annotated[
        bool,
        typer.Option(help="Also write the Foxglove channels (boxes, labels, claimed sets, rho)."),
    ] = False,
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
    claimed_sets: Annotated[
        ClaimedSets, typer.Option(help="sff policy: claimed sets of the other actors.")
    ] = "procedure",
    predictor: Annotated[
        Path | None,
        typer.Option(help="sff policy: predictor checkpoint (.pt) \\[default: the shipped one]."),
    ] = None,
) -> None:
    """Simulate one run and record it to MCAP."""
    params: dict[str, object] = {}
    predictor_needs_claimed_sets(predictor, claimed_sets)
    if claimed_sets == "predictor":
        if policy != "sff":
            raise SffauditError("--claimed-sets predictor needs --policy sff.")
        params["claimed_sets"] = claimed_sets
        params["predictor_path"] = str(predictor or shipped_predictor())
    _record_with_progress(
        out, policy, aggression, seed, steps, n_npcs=npcs, town=town, viz=viz, force=force,
        policy_params=params,
    )


def _record_with_progress(
    out: Path, policy: str, aggression: str, seed: int, steps: int, **options: Any
) -> None:
    """`record.record_run` with a progress bar and the first-run compile notice; prints the
    run's one-line summary. `options` go to `record_run` (n_npcs, viz, force, ...)."""
    from sffaudit.record import record_run

    with progress_bar(steps, f"record {policy}/{aggression} seed {seed}") as update:
        summary = record_run(
            out,
            policy=policy,
            aggression=aggression,
            seed=seed,
            steps=steps,
            progress=update,
            notice=compile_notice if first_run() else None,
            **options,
        )
    typer.echo(summary.one_line())


# The other modules' commands register on import; imported here so that --help lists the
# commands in the order of a session: record, info, audit, view, demo, then the rest.
from sffaudit.cli import review  # noqa: E402


@app.command()
def demo(
    out: Annotated[
        Path, typer.Option("-o", "--out", help="Folder for the demo's log and report.")
    ] = Path("reports/demo"),
    policy: Annotated[Policy, typer.Option(help="Ego policy.")] = "sff",
    aggression: Annotated[Level, typer.Option(help="NPC aggression.")] = "intermediate",
    seed: Annotated[int, typer.Option(min=0, help="World seed.")] = 1,
    steps: Annotated[int, typer.Option(min=1, help="Steps.")] = 5000,
    force: Annotated[bool, typer.Option(help="Overwrite an earlier demo in the folder.")] = False,
) -> None:
    """The main job on defaults: record one run, audit it, write the report, all into -o."""
    from sffaudit.audit import AuditConfig

    log_path = out / f"demo_{policy}_{aggression}_{seed}.mcap"
    for existing in (log_path, out / "report.html"):
        if existing.exists() and not force:
            raise OutputExistsError(f"{existing} exists; pass --force to overwrite the demo.")
    _record_with_progress(log_path, policy, aggression, seed, steps, force=force)
    result, paths = review.audit_with_progress(log_path, AuditConfig(), out, rrd=True)
    typer.echo(result.one_line())
    typer.echo(f"report: {paths['report.html'].resolve()}")


from sffaudit.cli import more, whatif  # noqa: E402, F401


def _usage_line(exc: typer.TyperException) -> str:
    """A parser error as one line: the message, and where to read the usage."""
    message = " ".join(exc.format_message().split()).replace("Value error, ", "")
    ctx = getattr(exc, "ctx", None)
    where = f" (see {ctx.command_path} --help)" if ctx is not None else ""
    return f"sffaudit: error: {message}{where}"


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the app with the exit codes of the module docstring."""
    try:
        code = app(args=argv, prog_name="sffaudit", standalone_mode=False)
    except SffauditError as exc:
        typer.echo(f"sffaudit: error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except typer.Exit as exc:
        code = exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        code = 130
    except typer.TyperException as exc:  # the parser's errors: typer's own click classes
        if type(exc).__name__ != "NoArgsIsHelpError":  # that one has printed the help
            typer.echo(_usage_line(exc), err=True)
        sys.exit(2)
    if code == 130:  # an `Interrupted` said what its command kept (typer drops the exception)
        kept = last_kept() or "no output was left half-written"
        typer.echo(f"sffaudit: interrupted; {kept}.", err=True)
    if isinstance(code, int) and code:
        sys.exit(code)
