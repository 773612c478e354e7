"""Scenario configuration: frozen dataclasses, units in the names.

`ScenarioConfig` is everything a run depends on besides the seed; `to_dict()` is what the run
metadata stores. Nothing here is mutable or tuned at run time.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from sffaudit.errors import ConfigError
from sffaudit.log import ActorKind, VehicleSpec
from sffaudit.log.names import LEVELS


@dataclass(frozen=True)
class Blueprint:
    """One vehicle family. Lengths [m], accelerations [m/s^2] (brakes as positive numbers),
    steer [rad] front-wheel angle. `speed_factor` scales the lane speed limit it wants to drive;
    `spawn_weight` its share among NPCs."""

    kind: ActorKind
    name: str
    length_m: float
    width_m: float
    wheelbase_m: float
    max_accel_mps2: float
    comfort_brake_mps2: float
    max_brake_mps2: float
    max_steer_rad: float
    speed_factor: float = 1.0
    spawn_weight: float = 1.0

    def __post_init__(self) -> None:
        if not (0 < self.wheelbase_m < self.length_m and self.width_m > 0):
            raise ConfigError(f"Blueprint {self.name!r}: wheelbase must lie in (0, length).")
        if not (0 < self.comfort_brake_mps2 <= self.max_brake_mps2 and self.max_accel_mps2 > 0):
            raise ConfigError(f"Blueprint {self.name!r}: need 0 < comfort brake <= max brake.")

    def spec(self) -> VehicleSpec:
        return VehicleSpec(
            kind=int(self.kind),
            name=self.name,
            length_m=self.length_m,
            width_m=self.width_m,
            wheelbase_m=self.wheelbase_m,
            max_accel_mps2=self.max_accel_mps2,
            comfort_brake_mps2=self.comfort_brake_mps2,
            max_brake_mps2=self.max_brake_mps2,
            max_steer_rad=self.max_steer_rad,
        )


SEDAN = Blueprint(ActorKind.SEDAN, "sedan", 4.7, 1.85, 2.8, 3.0, 3.0, 8.0, 0.61, 1.0, 4.0)
SUV = Blueprint(ActorKind.SUV, "suv", 4.9, 2.0, 2.9, 2.6, 2.8, 7.5, 0.60, 1.0, 3.0)
VAN = Blueprint(ActorKind.VAN, "van", 5.4, 2.05, 3.4, 2.0, 2.5, 7.0, 0.58, 0.95, 2.0)
FIRE_ENGINE = Blueprint(ActorKind.FIRE_ENGINE, "fire_engine", 9.0, 2.5, 5.0, 1.2, 2.0, 5.5, 0.60,
                        0.8, 1.0)
DEFAULT_BLUEPRINTS: tuple[Blueprint, ...] = (SEDAN, SUV, VAN, FIRE_ENGINE)


@dataclass(frozen=True)
class AggressionLevel:
    """How often NPCs disregard rules. Index k = 0..3 for no / low / intermediate / high.

    Starting point is the seed paper's reference (ignore lights 5k %, ignore surroundings 0.5k %,
    forced lane change 0.001 k^2 per NPC per step). Lights and forced lane changes keep the
    reference values; the probability of a blind lane change is raised from 0.5k % to 5k % per
    lane change so that blind changes, not only red-light runs, add collisions at the higher
    levels. Every "ignore" is drawn once per encounter (per light approach, per lane change):

    | level | ignore light / approach | ignore vehicles / lane change | forced lane change / step |
    |---|---|---|---|
    | no | 0 | 0 | 0 |
    | low | 0.05 | 0.05 | 0.001 |
    | intermediate | 0.10 | 0.10 | 0.004 |
    | high | 0.15 | 0.15 | 0.009 |
    """

    name: str
    index: int
    p_ignore_light: float
    p_ignore_vehicles: float
    p_forced_lane_change: float

    @staticmethod
    def named(name: str) -> AggressionLevel:
        """The level called `name` (no, low, intermediate, high); ConfigError otherwise."""
        key = name.strip().lower()
        if key not in LEVELS:
            raise ConfigError(f"Unknown aggression level {name!r}; use one of {', '.join(LEVELS)}.")
        k = LEVELS.index(key)
        return AggressionLevel(key, k, 0.05 * k, 0.05 * k, 0.001 * k * k)


@dataclass(frozen=True)
class TownConfig:
    """Geometry of the 3x3 town. block_m: junction spacing [m]; junction_half_m: half size of a
    crossroad box (stop lines sit there) [m]; border_stub_m: straight road leaving a border
    crossroad before it loops back [m]; point_spacing_m: centre-line sampling [m]."""

    block_m: float = 110.0
    lane_width_m: float = 3.5
    speed_limit_kmh: float = 40.0
    junction_half_m: float = 14.0
    border_stub_m: float = 40.0
    point_spacing_m: float = 1.0
    turn_lateral_accel_mps2: float = 2.5  # sets the speed limit of curved lanes

    def __post_init__(self) -> None:
        if not 30.0 <= self.speed_limit_kmh <= 50.0:
            raise ConfigError("TownConfig.speed_limit_kmh must lie between 30 and 50.")
        if self.block_m < 4 * self.junction_half_m:
            raise ConfigError("TownConfig.block_m must be at least 4 x junction_half_m.")


LIGHT_PHASINGS: tuple[str, ...] = ("axis", "approach")


@dataclass(frozen=True)
class LightConfig:
    """Signal timing [s]; each crossroad's green durations and offset are drawn from the seed.

    `phasing` says who is green together at a crossroad: "axis", the two opposite approaches
    of an axis (N-S green, then E-W green: two greens per cycle, each approach red about half
    of it); "approach", one approach at a time in turn (E, N, W, S: four greens per cycle, each
    approach red about three quarters of it), as CARLA cycles the lights of a junction group.
    Every green is drawn in [green_min_s, green_max_s] and followed by yellow_s, then all_red_s
    with every approach of the crossroad red."""

    green_min_s: float = 12.0
    green_max_s: float = 22.0
    yellow_s: float = 3.0
    all_red_s: float = 2.0
    phasing: str = "axis"

    def __post_init__(self) -> None:
        if self.phasing not in LIGHT_PHASINGS:
            raise ConfigError(
                f"LightConfig.phasing {self.phasing!r}: use one of {', '.join(LIGHT_PHASINGS)}."
            )
        if not 0.0 < self.green_min_s <= self.green_max_s:
            raise ConfigError("LightConfig: need 0 < green_min_s <= green_max_s.")
        if self.yellow_s < 0.0 or self.all_red_s < 0.0:
            raise ConfigError("LightConfig: yellow_s and all_red_s must not be negative.")


@dataclass(frozen=True)
class DriverParams:
    """NPC driver model. IDM: time headway [s], standstill gap [m] to vehicles and to stop
    points, exponent; lookahead along the route [m]; pure pursuit lookahead = gain * v + min [m];
    lane change duration [s], fixed random lane-change probability per NPC per step; safe
    deceleration a lane change may impose [m/s^2]; junction gap acceptance [s]."""

    idm_headway_s: float = 1.3
    idm_gap_m: float = 2.5
    idm_stop_gap_m: float = 1.0
    idm_delta: float = 4.0
    lookahead_m: float = 60.0
    pursuit_gain_s: float = 0.8
    pursuit_min_m: float = 5.0
    lane_change_s: float = 2.5
    p_random_lane_change: float = 0.0005
    lane_change_safe_brake_mps2: float = 2.0
    junction_gap_s: float = 4.0
    junction_watch_m: float = 35.0


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything a run depends on besides the seed.

    The field defaults are the `classic` town; `simulator.presets` names the scenarios a run
    can choose (`preset` records which one built this configuration, "custom" for one built
    by hand). Spawn placement: every vehicle is put on a road lane, drawn in proportion to lane
    length, at least `spawn_clearance_m` [m] (`respawn_clearance_m` for a replacement after a
    collision) from every other vehicle; an NPC is drawn instead, with probability
    `spawn_on_route_share`, on a road lane of the ego's route that starts less than
    `spawn_on_route_horizon_m` [m] ahead of the ego, with the weight lane length x
    exp(-distance ahead / `spawn_on_route_m` [m]): traffic the ego will meet, as a town whose
    cars start on the roads around the ego's spawn point."""

    n_npcs: int = 50
    dt_s: float = 0.05
    aggression: AggressionLevel = field(default_factory=lambda: AggressionLevel.named("no"))
    blueprints: tuple[Blueprint, ...] = DEFAULT_BLUEPRINTS
    ego_blueprint: Blueprint = SEDAN
    town: TownConfig = field(default_factory=TownConfig)
    lights: LightConfig = field(default_factory=LightConfig)
    driver: DriverParams = field(default_factory=DriverParams)
    respawn_after_s: float = 3.0
    spawn_clearance_m: float = 14.0
    respawn_clearance_m: float = 35.0
    spawn_on_route_share: float = 0.0
    spawn_on_route_m: float = 80.0
    spawn_on_route_horizon_m: float = 250.0
    preset: str = "custom"

    def __post_init__(self) -> None:
        if not 0.0 <= self.spawn_on_route_share <= 1.0:
            raise ConfigError("ScenarioConfig.spawn_on_route_share must lie between 0 and 1.")
        if self.spawn_on_route_m <= 0.0 or self.spawn_on_route_horizon_m <= 0.0:
            raise ConfigError(
                "ScenarioConfig.spawn_on_route_m and spawn_on_route_horizon_m must be positive."
            )
        if isinstance(self.aggression, str):
            object.__setattr__(self, "aggression", AggressionLevel.named(self.aggression))
        if not 0 <= self.n_npcs <= 200:
            raise ConfigError("ScenarioConfig.n_npcs must lie between 0 and 200.")
        if not 0.001 <= self.dt_s <= 0.2:
            raise ConfigError("ScenarioConfig.dt_s must lie between 0.001 and 0.2 s.")
        kinds = [int(b.kind) for b in self.blueprints]
        if len(set(kinds)) != len(kinds) or not kinds:
            raise ConfigError("ScenarioConfig.blueprints must hold distinct kinds.")

    def blueprint_of(self, kind: int) -> Blueprint:
        for b in (*self.blueprints, self.ego_blueprint):
            if int(b.kind) == int(kind):
                return b
        raise ConfigError(f"No blueprint of kind {kind} in the scenario.")

    def vehicle_specs(self) -> dict[str, dict[str, Any]]:
        """{str(kind): VehicleSpec.to_dict()} for every blueprint (run metadata)."""
        out = {str(int(b.kind)): b.spec().to_dict() for b in self.blueprints}
        out.setdefault(str(int(self.ego_blueprint.kind)), self.ego_blueprint.spec().to_dict())
        return out

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for b in d["blueprints"]:
            b["kind"] = int(b["kind"])
        d["ego_blueprint"]["kind"] = int(d["ego_blueprint"]["kind"])
        return d
