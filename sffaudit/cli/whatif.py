"""`sffaudit whatif`: counterfactual replay of one logged moment (`sffaudit.whatif`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from sffaudit.cli.app import app

Response = Literal["procedure", "brake", "sff"]
Others = Literal["logged", "reactive"]


@app.command()
def whatif(
    file: Annotated[Path, typer.Argument(help="An MCAP recording.")],
    step: Annotated[int, typer.Option(help="Logged step to replay from.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder (replaced whole).")],
    actor: Annotated[
        int | None, typer.Option(help="Actor id to replace \\[default: the ego].")
    ] = None,
    response: Annotated[
        Response,
        typer.Option(help="What the actor does instead: its safety procedure, full braking in "
                          "its lane, or the sff policy."),
    ] = "procedure",
    others: Annotated[
        Others,
        typer.Option(help="The others: replay the log, or react (IDM fitted to their log)."),
    ] = "logged",
    horizon_s: Annotated[
        float, typer.Option(min=0.05, help="How long to replay from the step \\[s].")
    ] = 10.0,
) -> None:
    """Re-run a log from one step with one actor doing something else; write the
    counterfactual MCAP, comparison.json and comparison.png."""
    from sffaudit.log import read
    from sffaudit.outdir import check_folder
    from sffaudit.whatif import compare, replay
    from sffaudit.whatif.output import WHATIF_FILES, write_whatif

    check_folder(out, WHATIF_FILES, [file])
    log = read(file)
    c = replay(log, step, actor, response, others, horizon_s)
    comparison = compare(log, c)
    paths = write_whatif(log, c, comparison, out)

    def said(world: str) -> str:
        w = comparison[world]
        hit = w["contact"]
        contact = f"contact with #{hit['other']} at step {hit['step']}" if hit else "no contact"
        dist = w["min_distance_m"]
        return f"{world}: {contact}, min distance {dist:.2f} m" if dist is not None else contact

    typer.echo(f"#{c.actor_id} from step {step} ({response}, others {others}): "
               f"{said('logged')}; {said('counterfactual')}")
    typer.echo(f"wrote {paths['comparison.json'].parent}")
