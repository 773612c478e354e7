"""The other commands: `bench table`, `bench speed`, `train-predictor`, `eval-predictor` and
`import sumo`."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Annotated

import typer

from sffaudit.bench.units import SEED_BASE
from sffaudit.cli.app import (
    FORMAT_HELP,
    Backend,
    Format,
    Town,
    app,
    bench_app,
    echo_json,
    echo_table,
    finite_positive,
    import_app,
    notice,
    require_extra,
)
from sffaudit.errors import SffauditError
from sffaudit.log.names import LEVELS, POLICIES, TOWNS
from sffaudit.paths import shipped_predictor
from sffaudit.progress import progress_bar, stage


@bench_app.command("speed")
def bench_speed(
    steps: Annotated[int, typer.Option(min=1, help="Steps per measurement.")] = 2000,
    out: Annotated[Path, typer.Option("-o", "--out", help="Markdown output.")] = Path(
        "reports/bench/speed.md"
    ),
) -> None:
    """Speed of our world, recording, policies and audit, against SUMO and highway-env."""
    from sffaudit.bench.peers import sumo_home
    from sffaudit.bench.speed import run_speed_bench

    missing = [
        name
        for name, found in (
            ("SUMO", sumo_home() is not None),
            ("highway-env", importlib.util.find_spec("highway_env") is not None),
        )
        if not found
    ]
    if missing:  # our own numbers are still worth having: say so, do not fail
        notice(
            f"{' and '.join(missing)} not installed, so not compared "
            "(pip install 'sffaudit[peers]')."
        )
    text = run_speed_bench(steps=steps, out_path=out, echo=typer.echo)
    typer.echo(text)


@bench_app.command("calibrate")
def bench_calibrate(
    iterations: Annotated[int, typer.Option(min=1, help="Seeds per town and level.")] = 50,
    steps: Annotated[int, typer.Option(min=1, help="Step cap per run.")] = 5000,
    seed_base: Annotated[
        int, typer.Option(min=0, help="Iteration i runs world seed SEED_BASE + i.")
    ] = 1000,
    towns: Annotated[str, typer.Option(help="Comma-separated town presets.")] = ",".join(TOWNS),
    levels: Annotated[str, typer.Option(help="Comma-separated aggression levels.")] = ",".join(
        LEVELS
    ),
    workers: Annotated[int, typer.Option(min=0, help="Local processes (0 = all cores).")] = 0,
    evaluation: Annotated[
        bool, typer.Option(help="Allow seeds of the evaluation range (>= 50000).")
    ] = False,
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder.")] = Path(
        "reports/bench"
    ),
) -> None:
    """How dangerous each town is: the blind `none` ego's accident-free steps against the
    paper's, with the NPCs' collisions, red-light runs and blind lane changes per hour."""
    from sffaudit.bench.calibrate import run_calibration

    result = run_calibration(
        iterations=iterations,
        steps=steps,
        seed_base=seed_base,
        towns=[t.strip() for t in towns.split(",") if t.strip()],
        levels=[lv.strip() for lv in levels.split(",") if lv.strip()],
        workers=workers,
        out_dir=out,
        allow_evaluation_seeds=evaluation,
        command=(
            f"sffaudit bench calibrate --iterations {iterations} --steps {steps} "
            f"--seed-base {seed_base} --towns {towns} --levels {levels}"
            + (" --evaluation" if evaluation else "")
        ),
    )
    typer.echo(result)


@bench_app.command("table")
def bench_table(
    iterations: Annotated[int, typer.Option(min=1, help="Iterations (seeds) per cell.")] = 50,
    steps: Annotated[int, typer.Option(min=1, help="Steps per run.")] = 5000,
    policies: Annotated[str, typer.Option(help="Comma-separated policies.")] = ",".join(POLICIES),
    levels: Annotated[str, typer.Option(help="Comma-separated aggression levels.")] = ",".join(
        LEVELS
    ),
    workers: Annotated[int, typer.Option(min=0, help="Local processes (0 = all cores).")] = 0,
    backend: Annotated[
        Backend, typer.Option(help="Where runs execute (ray: pip install 'sffaudit\\[ray]').")
    ] = "local",
    address: Annotated[str | None, typer.Option(help="Ray cluster address.")] = None,
    out: Annotated[Path, typer.Option("-o", "--out", help="Output folder.")] = Path(
        "reports/bench"
    ),
    predictor: Annotated[
        Path | None,
        typer.Option(
            help="Add an 'sff-predictor' row using this checkpoint \\[default with --policies "
            "...,sff-predictor: the shipped one]."
        ),
    ] = None,
    predictor_iterations: Annotated[
        int | None,
        typer.Option(min=1, help="Iterations of the sff-predictor row (default: all)."),
    ] = None,
    seed_base: Annotated[
        int,
        typer.Option(
            min=0,
            help="Iteration i runs world seed SEED_BASE + i. Tuning and development: below "
            "50000; the published table: 50000.",
        ),
    ] = SEED_BASE,
    readme: Annotated[
        Path | None,
        typer.Option(help="Also rewrite this README's results block (between its markers)."),
    ] = None,
    town: Annotated[
        Town, typer.Option(help="Town preset of every run (calibrated or classic).")
    ] = "calibrated",
) -> None:
    """Reproduce the paper's table: policies x aggression x iterations, recorded and audited."""
    from sffaudit.bench.table import run_table

    if backend == "ray":
        require_extra("ray", "ray", "--backend ray")
    chosen = [p.strip() for p in policies.split(",") if p.strip()]
    if predictor is None and "sff-predictor" in chosen:
        predictor = shipped_predictor()
    if predictor is not None and not predictor.is_file():
        raise SffauditError(f"--predictor {predictor}: no such checkpoint; train one first.")
    result = run_table(
        iterations=iterations,
        steps=steps,
        policies=chosen,
        levels=[lv.strip() for lv in levels.split(",") if lv.strip()],
        workers=workers,
        backend=backend,
        address=address,
        out_dir=out,
        predictor=str(predictor) if predictor else None,
        predictor_iterations=predictor_iterations,
        seed_base=seed_base,
        readme=readme,
        town=town,
    )
    typer.echo(result)


@app.command("train-predictor")
def train_predictor(
    recordings: Annotated[list[Path], typer.Argument(help="MCAP recordings to train on.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Checkpoint path (.pt).")] = Path(
        "predictor.pt"
    ),
    epochs: Annotated[int, typer.Option(min=1, help="Training epochs.")] = 4,
    seed: Annotated[int, typer.Option(min=0, help="Training seed.")] = 0,
    max_minutes: Annotated[
        float, typer.Option(callback=finite_positive, help="Stop training after this long.")
    ] = 9.0,
) -> None:
    """Train the learned claimed-set predictor from recordings."""
    from sffaudit.predictor.train import train_from_recordings

    # Sorted, so the same set of files trains the same weights whatever the shell's order.
    result = train_from_recordings(
        sorted(recordings), out, epochs=epochs, seed=seed, max_minutes=max_minutes
    )
    echo_json(result)


@app.command("eval-predictor")
def eval_predictor(
    checkpoint: Annotated[Path, typer.Argument(help="Predictor checkpoint (.pt).")],
    recordings: Annotated[list[Path], typer.Argument(help="Held-out MCAP recordings.")],
) -> None:
    """minADE/minFDE and probability-weighted ADE/FDE at 1, 2, 3 s against baselines."""
    from sffaudit.predictor.evaluate import evaluate_recordings, format_table

    with stage(f"evaluating on {len(recordings)} recordings"):
        table = format_table(evaluate_recordings(checkpoint, recordings))
    typer.echo(table)


@import_app.command("sumo")
def import_sumo_cmd(
    fcd: Annotated[Path, typer.Option(help="SUMO floating-car data (.xml or .xml.gz).")],
    net: Annotated[Path, typer.Option(help="SUMO network (.net.xml).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Output MCAP file.")],
    collisions: Annotated[Path | None, typer.Option(help="SUMO collision output.")] = None,
    types: Annotated[Path | None, typer.Option(help="vType or routes file with sizes.")] = None,
    tls: Annotated[
        Path | None,
        typer.Option(help="SUMO tls-state output (SaveTLSStates); default: the net's programs."),
    ] = None,
    default_size: Annotated[
        tuple[float, float] | None,
        typer.Option(
            metavar="LENGTH WIDTH", help="Size \\[m] of vehicle types --types does not define."
        ),
    ] = None,
    ego: Annotated[str | None, typer.Option(help="SUMO vehicle id to treat as ego.")] = None,
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
    fmt: Annotated[Format, typer.Option("--format", help=FORMAT_HELP)] = "text",
) -> None:
    """Convert SUMO FCD output into an sffaudit MCAP log."""
    from sffaudit.importers.sumo import import_sumo
    from sffaudit.provenance import git_commit, package_versions

    with progress_bar(None, f"import {fcd.name}"):
        summary = import_sumo(
            fcd,
            net,
            out,
            collisions_path=collisions,
            types_path=types,
            tls_path=tls,
            default_size_m=default_size,
            ego_id=ego,
            force=force,
            package_versions=package_versions(),
            git_commit=git_commit(),
        )
    if summary.unknown_types and default_size is not None:
        typer.echo(
            f"warning: vehicle types without sizes ({', '.join(summary.unknown_types)}) "
            f"imported as {default_size[0]:g} x {default_size[1]:g} m (--default-size).",
            err=True,
        )
    fields = dataclasses.asdict(summary)
    if fmt == "json":
        echo_json(fields)
        return
    unknown = ", ".join(summary.unknown_types) or "none"
    echo_table(
        [
            ("written", str(summary.out_path)),
            ("steps", f"{summary.n_steps:,} of {summary.dt_s:g} s ({summary.duration_s:.2f} s)"),
            ("actors", f"{summary.n_actors:,}"),
            ("lanes", f"{summary.n_lanes:,}"),
            ("ego id", str(summary.ego_id) if summary.ego_id >= 0 else "none"),
            ("collisions", f"{summary.n_collisions} ({summary.n_collisions_unmatched} unmatched)"),
            ("acceleration", "from the FCD" if summary.has_acceleration else "derived from speed"),
            ("unknown vehicle types", unknown),
            ("red lights run", f"{summary.n_red_light}"),
        ],
        title="SUMO import",
    )
