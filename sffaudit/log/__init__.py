"""The data contract (types, road map) and the MCAP writer and reader. Leaf package."""

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import (
    SCHEMA_VERSION,
    ActorFlag,
    ActorKind,
    ActorStates,
    Decision,
    Event,
    EventKind,
    LightState,
    RunMeta,
    StateSeries,
    TrafficLights,
    VehicleSpec,
)

__all__ = [
    "SCHEMA_VERSION",
    "ActorFlag",
    "ActorKind",
    "ActorStates",
    "Decision",
    "Event",
    "EventKind",
    "LightState",
    "RoadMap",
    "RunMeta",
    "StateSeries",
    "TrafficLights",
    "VehicleSpec",
]

# MCAP recording: writer, reader, info (appended; import order keeps the types above first).
from sffaudit.log.info import info  # noqa: E402
from sffaudit.log.reader import RunLog, read  # noqa: E402
from sffaudit.log.writer import RunWriter  # noqa: E402

__all__ += ["RunLog", "RunWriter", "info", "read"]
