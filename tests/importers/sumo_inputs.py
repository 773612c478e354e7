"""Paths and small inputs from the committed SUMO fixture (tests/fixtures/sumo/make_fixture.py)."""

from __future__ import annotations

import gzip
from pathlib import Path

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "sumo"
FCD = FIXTURE / "fcd.xml.gz"
NET = FIXTURE / "grid.net.xml"
VTYPES = FIXTURE / "vtypes.xml"
COLLISIONS = FIXTURE / "collisions.xml"


def small_fcd_bytes(n_timesteps: int = 30) -> bytes:
    """The fixture FCD cut to its first `n_timesteps` timesteps, still a well-formed file."""
    text = gzip.decompress(FCD.read_bytes()).decode()
    head, _, body = text.partition("<timestep ")
    steps = body.split("<timestep ")[:n_timesteps]
    return (head + "".join("<timestep " + s for s in steps)).rstrip()
