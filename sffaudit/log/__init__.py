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
