import pytest
from _sff_roads import crossroad

from sffaudit.sff import build_lane_table


@pytest.fixture(scope="session")
def road():
    return crossroad()


@pytest.fixture(scope="session")
def lanes(road):
    return build_lane_table(road)
