import pytest

from simulator.config import ScenarioConfig
from simulator.world import World


@pytest.fixture(scope="session")
def world_no() -> World:
    return World(ScenarioConfig(aggression="no"))
