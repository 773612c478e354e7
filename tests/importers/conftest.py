"""Fixtures of the importer tests."""

from __future__ import annotations

import pytest
from sumo_inputs import small_fcd_bytes


@pytest.fixture(scope="session")
def small_fcd() -> bytes:
    raw = small_fcd_bytes()
    # the last kept timestep ends with "</timestep>"; close the root element
    return (raw.rsplit("</timestep>", 1)[0] + "</timestep>\n</fcd-export>\n").encode()
