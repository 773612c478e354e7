"""Files that ship inside the package (package data), found through the package folder, so
they resolve in a source tree and in an installed copy. Imports nothing heavy."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def shipped_predictor() -> Path:
    """The trained predictor checkpoint `sffaudit/predictor/predictor.pt` (+ its `.json`),
    the default of every `--predictor` option and of the sff policy's learned claims."""
    return Path(str(files("sffaudit").joinpath("predictor", "predictor.pt")))
