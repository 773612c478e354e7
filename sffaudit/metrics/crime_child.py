"""The child side of `crime_bridge`: one scene dict -> a CommonRoad scenario -> CriMe values.

Imported only in the child process that `crime_bridge.crime_values` starts (with the
pure-Python protobuf implementation, see there); it needs the optional extra `crime`
(commonroad-crime 0.4.5 with commonroad-io 2024.3).
"""

from __future__ import annotations

import copy
import functools
import logging
import math
import traceback

import numpy as np

EGO_ID, OTHER_ID = 1, 2


def _states(traj: list, other_accel: float | None = None) -> list:
    from commonroad.scenario.state import CustomState, InitialState

    out = []
    for k, (x, y, yaw, v, a) in enumerate(traj):
        acc = a if other_accel is None else other_accel
        kw = dict(time_step=k, position=np.array([x, y]), orientation=yaw, velocity=v,
                  acceleration=acc)  # fmt: skip
        state = InitialState(yaw_rate=0.0, slip_angle=0.0, **kw) if k == 0 else CustomState(**kw)
        # CriMe's TTC / required acceleration read the lateral components too.
        state.velocity_y = 0.0
        state.acceleration_y = 0.0
        out.append(state)
    return out


def _obstacle(obstacle_id: int, traj: list, lw: tuple, other_accel: float | None = None):
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.trajectory import Trajectory

    states = _states(traj, other_accel)
    shape = Rectangle(float(lw[0]), float(lw[1]))
    pred = TrajectoryPrediction(Trajectory(1, states[1:]), shape)
    return DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, states[0], pred)


def build_scenario(scene: dict):
    """The CommonRoad Scenario of one scene dict (`crime_bridge.CrimeScene` as a dict)."""
    from commonroad.scenario.intersection import Intersection, IntersectionIncomingElement
    from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
    from commonroad.scenario.scenario import Scenario, Tag

    lanelets = [
        Lanelet(np.array(d["left"]), np.array(d["centre"]), np.array(d["right"]), d["id"],
                predecessor=list(d["pred"]), successor=list(d["succ"]),
                lanelet_type={LaneletType.INTERSECTION} if d["junction"] else {LaneletType.URBAN})
        for d in scene["lanelets"]
    ]  # fmt: skip
    tags = {Tag.INTERSECTION} if scene["incomings"] else set()
    sc = Scenario(dt=float(scene["dt_s"]), tags=tags)
    net = LaneletNetwork.create_from_lanelet_list(lanelets)
    if scene["incomings"]:
        incs = [
            IntersectionIncomingElement(g["id"], set(g["lanelets"]), set(g["right"]),
                                        set(g["straight"]), set(g["left"]))
            for g in scene["incomings"]
        ]  # fmt: skip
        net.add_intersection(Intersection(5000, incs))
    sc.add_objects(net)
    sc.add_objects(_obstacle(EGO_ID, scene["ego"], scene["ego_lw"]))
    sc.add_objects(_obstacle(OTHER_ID, scene["other"], scene["other_lw"], scene["other_accel"]))
    sc.assign_obstacles_to_lanelets(time_steps=[0])  # CriMe reads step 0 only
    return sc


@functools.cache
def _default_configuration():
    """CriMe's default configuration, built once: its constructor loads the vehicle parameters
    from YAML (~0.15 s); each measure gets a deep copy (~0.3 ms), the same as a fresh one."""
    from commonroad_crime.data_structure.configuration import CriMeConfiguration

    return CriMeConfiguration()


def _where(e: Exception) -> str:
    """The exception and the function it was raised in, e.g. "AssertionError() in f"."""
    frames = traceback.extract_tb(e.__traceback__)
    return f"{e!r} in {frames[-1].name}" if frames else repr(e)


def evaluate(scene: dict) -> dict:
    """{measure: value at time step 0} for the scene's measures; NaN and "error:<measure>"
    (the exception and the function that raised it) where CriMe raised."""
    import commonroad_crime.measure as crime_measures

    logging.disable(logging.WARNING)
    out: dict = {"name": scene["name"]}
    try:
        sc = build_scenario(scene)
    except Exception as e:  # noqa: BLE001 - reported per scene, not fatal to the batch
        return out | {m: math.nan for m in scene["measures"]} | {"error:scene": _where(e)}
    for name in scene["measures"]:
        try:
            config = copy.deepcopy(_default_configuration())
            config.update(ego_id=EGO_ID, sce=sc)
            measure = getattr(crime_measures, name)(config)
            value = measure.compute(vehicle_id=OTHER_ID, time_step=0, verbose=False)
            out[name] = float(value)
        except Exception as e:  # noqa: BLE001
            out[name] = math.nan
            out[f"error:{name}"] = _where(e)
    return out
