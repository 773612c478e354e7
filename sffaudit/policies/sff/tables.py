"""The named inputs of the SFF policy's rule kernels (numba-compatible `NamedTuple`s).

numba takes a `typing.NamedTuple` of arrays and numbers as one argument and reads its fields
by name, so every rule kernel gets a few of these instead of long lists of positional floats:

- `RoadTables`: the road map's arrays, built once per map (`RoadTables.build`);
- `Actors`: the observation's actors in lane terms (the junction, gap and cut-in rules);
- `Bodies`: the rows the potential sees, cut-in ghosts included (pruning, escapes, selection);
- `Ego`: the ego's row and its vehicle limits;
- `RuleParams`: the policy's tuning as the kernels read it (`SffTuning.rule_params`);
- `PotentialTables`: what the ego's potential kernel needs besides the states (built once per
  policy and map, `EgoPotential.tables`).

All arrays are (N,) over actors or (L,) over lanes unless said otherwise; units in the names or
in brackets.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from sffaudit.log import ActorStates, VehicleSpec
from sffaudit.log.names import MOVING_MPS  # below it [m/s] an actor counts as stopped
from sffaudit.sff.kernels.claims import LaneArrays
from sffaudit.sff.kernels.ego_rho import SliceGrid

RED, YELLOW = 0, 1  # LightState.RED, LightState.YELLOW (numba freezes module constants)
FLAG_COLLIDED, FLAG_LANE_CHANGING = 2, 4  # ActorFlag.COLLIDED, ActorFlag.LANE_CHANGING

__all__ = [
    "MOVING_MPS",
    "Actors",
    "Bodies",
    "Ego",
    "PotentialTables",
    "RoadTables",
    "RuleParams",
]


class RoadTables(NamedTuple):
    """Per-map arrays (L lanes, S successor entries, V centre-line vertices, G signals)."""

    succ_start: np.ndarray  # (L + 1,) int: lane q's successors are succ[succ_start[q]:...[q + 1]]
    succ: np.ndarray  # (S,) int: successor lanes, the simulator's default first
    left: np.ndarray  # (L,) int: left neighbour lane, -1 none
    right: np.ndarray  # (L,) int: right neighbour lane, -1 none
    lane_len_m: np.ndarray  # (L,) [m] lane length
    toward: np.ndarray  # (L, L) int: toward[dest, q], q's successor toward lane dest (-1 none)
    vlim: np.ndarray  # (L,) [m/s] speed limit
    vlim_sq: np.ndarray  # (L,) [m^2/s^2] speed limit squared by Python (`v ** 2`, libm pow)
    junction: np.ndarray  # (L,) int: junction of a connector lane, -1 for a road lane
    signal_junction: np.ndarray  # (G,) int: the junction each signal group controls
    conflict: np.ndarray  # (L, L) bool: connectors whose swept paths cross
    zone_in: np.ndarray  # (L, L) [m]: arc length on lane a where its conflict zone with b starts
    zone_out: np.ndarray  # (L, L) [m]: ... and where it ends
    lane_start: np.ndarray  # (L + 1,) int: first vertex of each lane in `points`
    points: np.ndarray  # (V, 2) [m] centre-line vertices
    s_vertex: np.ndarray  # (V,) [m] arc length of each vertex on its lane (`RoadMap.s`)
    s_global: np.ndarray  # (V,) [m] vertex arc length over all lanes in a row (pose search)
    stop_s: np.ndarray  # (L,) [m] arc length of the lane's stop line, -1 none
    stop_signal: np.ndarray  # (L,) int: signal group of that stop line (0 none)

    @classmethod
    def build(cls, rm: Any, geom: Any) -> RoadTables:
        """The tables of road map `rm` and its `simulator.lanes.LaneGeometry` `geom`."""
        c = np.ascontiguousarray
        vlim = c(rm.speed_limit_mps, dtype=np.float64)
        stop_s = np.full(rm.n_lanes, -1.0)
        stop_signal = np.zeros(rm.n_lanes, dtype=np.int64)
        stop_s[rm.stop_lane] = rm.stop_s
        stop_signal[rm.stop_lane] = np.maximum(rm.stop_signal, 0)
        return cls(
            succ_start=c(rm.succ_start),
            succ=c(rm.succ),
            left=c(rm.left),
            right=c(rm.right),
            lane_len_m=c(rm.lane_length_m),
            toward=c(geom.toward),
            vlim=vlim,
            vlim_sq=np.array([float(v) ** 2 for v in vlim]),
            junction=c(rm.junction),
            signal_junction=c(rm.signal_junction),
            conflict=c(geom.conflict),
            zone_in=c(geom.zone_in),
            zone_out=c(geom.zone_out),
            lane_start=c(rm.lane_start),
            points=c(rm.points),
            s_vertex=c(rm.s),
            s_global=c(rm.s_global),  # the search table of RoadMap.pose_at
            stop_s=stop_s,
            stop_signal=stop_signal,
        )


class Actors(NamedTuple):
    """The observation's N actors in lane terms (ghosts excluded)."""

    speed: np.ndarray  # (N,) [m/s]
    accel: np.ndarray  # (N,) [m/s^2]
    yaw: np.ndarray  # (N,) [rad]
    length: np.ndarray  # (N,) [m]
    lane: np.ndarray  # (N,) int: current lane, -1 off the map
    lane_s: np.ndarray  # (N,) [m] arc length on that lane
    next_connector: np.ndarray  # (N,) int: connector taken next, -1 inside a junction/unknown
    flags: np.ndarray  # (N,) uint32 ActorFlag bits

    @classmethod
    def of(cls, st: ActorStates, lane_s_m: np.ndarray, next_connector: np.ndarray) -> Actors:
        return cls(
            st.speed, st.accel, st.yaw, st.length, st.lane, lane_s_m, next_connector, st.flags
        )


class Bodies(NamedTuple):
    """Poses and motion of the rows the potential sees (the observation's, ghosts appended)."""

    id: np.ndarray  # (N,) int64 actor id
    kind: np.ndarray  # (N,) int ActorKind
    x: np.ndarray  # (N,) [m]
    y: np.ndarray  # (N,) [m]
    yaw: np.ndarray  # (N,) [rad]
    speed: np.ndarray  # (N,) [m/s]
    accel: np.ndarray  # (N,) [m/s^2]
    length: np.ndarray  # (N,) [m]
    width: np.ndarray  # (N,) [m]

    @classmethod
    def of(cls, st: ActorStates) -> Bodies:
        return cls(st.id, st.kind, st.x, st.y, st.yaw, st.speed, st.accel, st.length, st.width)


class Ego(NamedTuple):
    """The ego's row and the limits of its vehicle spec."""

    row: int  # row of the ego in `Actors` and `Bodies`
    max_accel_mps2: float  # [m/s^2]
    comfort_brake_mps2: float  # [m/s^2] > 0
    max_brake_mps2: float  # [m/s^2] > 0

    @classmethod
    def of(cls, row: int, spec: VehicleSpec) -> Ego:
        return cls(
            int(row),
            float(spec.max_accel_mps2),
            float(spec.comfort_brake_mps2),
            float(spec.max_brake_mps2),
        )


class RuleParams(NamedTuple):
    """The tuning the rule kernels read; every field is the `SffTuning` field of the same name
    (documented there) except the last six, which come from the policy's other parameters."""

    speed_gain_per_s: float
    curve_brake_frac: float
    stop_brake_frac: float
    stop_gap_m: float
    box_room_m: float
    box_slow_mps: float
    entry_reaction_s: float
    entry_heading_rad: float
    runner_horizon_s: float
    runner_brake_mps2: float
    gap_margin_s: float
    gap_accel_mps2: float
    gap_start_accel_mps2: float
    side_escape_mps: float
    cross_escape_sin: float
    cut_in_cue_rad: float
    decay: float
    prune_slack_m: float
    tol: float  # [m^2 s] SffConfig.tol: a potential this small counts as no rise
    margin_m: float  # [m] SffConfig.margin_m: the ego's expanded footprint margin
    prune_radius_m: float  # [m] SffConfig.prune_radius_m: actors farther away are ignored
    path_lanes: int  # SffConfig.path_lanes: most lanes of the route path
    ego_reaction_s: float  # [s] the ego's reaction time in its claim
    other_reaction_s: float  # [s] the other actors' reaction time in theirs


class PotentialTables(NamedTuple):
    """The ego potential's constant inputs: procedure braking by ActorKind (K,) [m/s^2], the
    procedure (brake-along-lane or brake-straight), the squared prune radius [m^2], the lane
    table's arrays and the slice grid of the policy's SffConfig."""

    brake_by_kind: np.ndarray
    along_lane: bool
    prune_r2: float
    lanes: LaneArrays
    grid: SliceGrid
