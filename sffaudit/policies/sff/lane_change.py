"""Rule "lane change clear": may the ego move beside itself into a neighbouring lane now?

The ego is placed at its own arc length in the target lane (`lateral.lane_change_pose`) and
asked, on the policy's claim source (`EgoPotential.candidates`: procedure or learned claims),
whether holding its command `a` (and max(a, 0)) it has rho 0 with every actor whose claim may
reach it there (`near.near_rows`). The route's lanes from the target on are its path.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sffaudit.log import ActorStates
from sffaudit.policies.sff.lateral import lane_change_pose
from sffaudit.policies.sff.near import near_rows
from sffaudit.policies.sff.potential import EgoPotential
from sffaudit.policies.sff.tables import Bodies, RuleParams


def lane_change_clear(
    potential: EgoPotential, rules: RuleParams, brake_by_kind: np.ndarray, obs: Any,
    target: int, a: float, st: ActorStates, e: int, lane: int, s_m: float,
) -> bool:
    """Whether the ego (row e of `st`, on `lane` at arc length s_m [m]) placed beside itself
    in lane `target`, holding `a` [m/s^2], has rho 0 with all; brake_by_kind (K,) [m/s^2]."""
    x, y, h = lane_change_pose(obs.road_map, lane, s_m, target)
    moved = st.replace(x=st.x.copy(), y=st.y.copy(), yaw=st.yaw.copy(), lane=st.lane.copy())
    moved.x[e], moved.y[e], moved.yaw[e], moved.lane[e] = x, y, h, target
    rows = near_rows(e, a, Bodies.of(moved), brake_by_kind, rules).rows
    route = np.asarray(obs.route_lanes)
    k = np.flatnonzero(route == target)
    ego_path = route[k[0] :] if k.size else np.array([target])
    accels = np.array([a, max(a, 0.0)])
    rho = potential.candidates(moved, rows, accels, obs.t_s, ego_path, obs.lights)
    return bool(rho.max() <= 0.0)
