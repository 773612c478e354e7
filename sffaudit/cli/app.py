"""The Typer applications and what every command shares: option choices, output formats
(a table for people, `--format json` for programs), optional extras, notices."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

import typer

from sffaudit.progress import COMPILE_NOTICE, kernels_cold

# A first run? Checked before `sffaudit.log` is imported below: its eagerly typed kernels
# compile (or load from the cache) on import, after which the cache is never empty.
_FIRST_RUN = {"cold": kernels_cold(), "told": False}

from sffaudit.errors import SffauditError  # noqa: E402
from sffaudit.log.info import rounded  # noqa: E402
from sffaudit.log.names import LEVELS, POLICIES, TOWNS  # noqa: E402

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

# Choices shown in --help and checked by the parser; the names come from the registry.
Policy = Literal[POLICIES]  # type: ignore[valid-type]
Level = Literal[LEVELS]  # type: ignore[valid-type]
Town = Literal[TOWNS]  # type: ignore[valid-type]
ClaimedSets = Literal["procedure", "predictor"]
Format = Literal["text", "json"]
Backend = Literal["local", "ray"]

FORMAT_HELP = "text: a table for people; json: for programs."


def finite_positive(value: float) -> float:
    """Option callback: a finite number > 0 (click's FloatRange lets NaN through)."""
    if not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"{value} is not a finite number > 0.")
    return value


def predictor_needs_claimed_sets(predictor: Path | None, claimed_sets: str) -> None:
    """`--predictor` does nothing unless `--claimed-sets predictor`: refuse it, do not ignore it."""
    if predictor is not None and claimed_sets != "predictor":
        raise SffauditError(
            f"--predictor {predictor} is used only with --claimed-sets predictor; add that "
            "option or drop --predictor."
        )


def notice(message: str) -> None:
    """One informational line on stderr (never on stdout, which may be piped)."""
    typer.echo(f"sffaudit: {message}", err=True)


def first_run() -> bool:
    """True when numba's kernel cache was empty as this command started (see `kernels_cold`)."""
    return bool(_FIRST_RUN["cold"])


def compile_notice(message: str = COMPILE_NOTICE) -> None:
    """On a first run, say once that the kernels are compiling (call it after the inputs are
    checked). Only for a person at a terminal: on a pipe (scripts, CI) stderr stays one line
    per problem, as a bad input that is found only later must still fail in one line."""
    if _FIRST_RUN["cold"] and not _FIRST_RUN["told"] and sys.stderr.isatty():
        _FIRST_RUN["told"] = True
        notice(message)


def echo_json(data: Any) -> None:
    """`data` as indented JSON on stdout, floats rounded to 12 significant digits."""
    typer.echo(json.dumps(rounded(data), indent=2, default=str))


def echo_table(rows: Iterable[tuple[str, str]], title: str | None = None) -> None:
    """Two-column (field, value) table on stdout."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=False, box=box.SIMPLE, title_justify="left")
    table.add_column("field", style="bold")
    table.add_column("value", overflow="fold")
    for name, value in rows:
        table.add_row(name, value)
    Console(file=sys.stdout, highlight=False).print(table)


def echo_grid(
    header: list[str], rows: Iterable[list[str]], *, right: Iterable[int] = (), title: str = ""
) -> None:
    """A table with a header row on stdout; the columns numbered in `right` right-aligned."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title or None, box=box.SIMPLE, title_justify="left")
    right = set(right)
    for i, name in enumerate(header):
        table.add_column(name, justify="right" if i in right else "left")
    for row in rows:
        table.add_row(*row)
    Console(file=sys.stdout, highlight=False).print(table)


def require_extra(module: str, extra: str, what: str) -> None:
    """Fail in one line naming the extra to install when the optional `module` is missing."""
    if importlib.util.find_spec(module) is None:
        raise SffauditError(
            f"{what} needs the optional package {module!r}, which is not installed; "
            f"install it with: pip install 'sffaudit[{extra}]'."
        )
