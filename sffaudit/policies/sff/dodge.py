"""Rule "dodge": the lateral part of the safety force — steer away from a threat at the side.

The candidates (`select`) are accelerations only, so against an actor that comes at the ego
from the side (a cut-in ghost, a car drifting over the line, a crossing car) the longitudinal
choice alone can only brake. The safety force F = -d rho / d x_A also has a lateral component:
where the potential falls when the ego stands further left (or right), that side is the way out.

While the ego drives at least `dodge_min_mps` (slower, it keeps to its centre line), on a
step where a pair binds and the chosen acceleration still leaves rho > 0, or brakes
more than `dodge_brake_mps2` below the nominal (`wants_probe`), the policy probes the
potential at two lateral poses of the ego, at the lane offsets +d and -d (d: the room to the
lane edge, `lane_room_m`, at least PROBE_MIN_M), against the same rows (ghosts included):
R_left and R_right, the sums over pairs [m^2 s], and R_0 the same at the ego's own pose. The
ego holds the chosen acceleration in them when that still leaves rho > 0 (the overlap it must
get out of), else the nominal one (the braking a dodge would spare it). Their difference is
the lateral safety force summed over pairs, by a central difference across the lane:
F_lat = -(R_left - R_right) / (2 d) [m s], positive toward the left. The rule (`choose_side`)
dodges toward the side of F_lat when it is asymmetric (|R_left - R_right| >= dodge_asym *
R_0, so a leader straight ahead, whose overlap shrinks alike on both sides, is not dodged) and
that side lowers the potential (R_side < R_0):
1. into the neighbouring lane on that side (same direction, outside junctions), when the ego
   placed there, holding the chosen acceleration, has potential 0 with everyone (the
   lane-change test, `SffPolicy._lane_change_clear`);
2. else within its lane, to the offset side * d: the pure-pursuit point moves sideways
   (`offset_point`), held for `dodge_hold_s` after the last step that asked for it, then the
   ego returns to the centre line.
A symmetric force (a leader ahead: the claims along the lane return to its centre line within
a few metres, so an in-lane shift hardly changes a potential met further ahead) shows no side;
with `dodge_free_lane` (off by default) the ego then takes a neighbouring lane in which it has
potential 0 with everyone (the same lane-change test; one on the route first), instead of
braking in its own.
Everything a dodge decides goes into the decision's terms (`Dodge.terms`) and its rationale.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

from sffaudit.log import ActorStates

# [m] Room the ego keeps from the lane edge when it dodges within its lane.
EDGE_ROOM_M = 0.15
# [m] Least lateral distance of the probes (a lane with no room still shows the force's side).
PROBE_MIN_M = 0.3
# How a dodge found its way out (`Dodge.kind`, the term dodge_kind).
DODGE_NONE, DODGE_IN_LANE, DODGE_LANE, DODGE_FREE_LANE = 0, 1, 2, 3


class Dodge(NamedTuple):
    """One step's lateral escape decision."""

    side: int  # +1 toward the left, -1 toward the right, 0 none
    lane: int  # the neighbouring lane the ego changes into, -1 none (in-lane or none)
    offset_m: float  # [m] lane offset the ego steers to within its lane (left positive)
    force_lat_m_s: float  # [m s] lateral force summed over pairs, > 0 toward the left
    rho_m2s: float  # [m^2 s] R_0: the sum of the probed candidate's potentials
    rho_side_m2s: float  # [m^2 s] the same at the dodged pose (0 after a lane change test)
    probed: bool  # the potential was probed at the lateral poses on this step
    kind: int  # DODGE_*: how the way out was found

    def terms(self) -> dict[str, float]:
        """The decision's terms of this dodge (every decision has them)."""
        return {
            "dodge_side": float(self.side),
            "dodge_lane": float(self.lane),
            "dodge_offset_m": float(self.offset_m),
            "force_lat_m_s": float(self.force_lat_m_s),
            "rho_dodge_m2s": float(self.rho_side_m2s),
            "dodge_probed": float(self.probed),
            "dodge_kind": float(self.kind),
        }


NO_DODGE = Dodge(0, -1, 0.0, 0.0, 0.0, 0.0, False, DODGE_NONE)


def wants_probe(
    binding: int, rho_chosen_m2s: float, a_mps2: float, a_nom_mps2: float, dodge_brake_mps2: float
) -> bool:
    """Whether a step probes the lateral force: a pair binds (column `binding` >= 0) and the
    chosen acceleration a_mps2 leaves rho_chosen_m2s > 0 or is more than dodge_brake_mps2 below
    the nominal a_nom_mps2 [m/s^2]. dodge_brake_mps2 < 0: the rule is off."""
    if dodge_brake_mps2 < 0.0 or binding < 0:
        return False
    return rho_chosen_m2s > 0.0 or a_mps2 < a_nom_mps2 - dodge_brake_mps2


def lane_room_m(lane_width_m: float, ego_width_m: float) -> float:
    """[m] How far the ego's centre may move off its lane's centre line, each side: half the
    width left beside the body, less EDGE_ROOM_M (0 in a narrow lane)."""
    return max(0.5 * (lane_width_m - ego_width_m) - EDGE_ROOM_M, 0.0)


def shifted(st: ActorStates, e: int, yaw_lane_rad: float, shift_m: np.ndarray) -> list[ActorStates]:
    """Copies of `st` with the ego (row e) moved shift_m (K,) [m] along the left normal of a
    lane heading yaw_lane_rad [rad] (its own heading kept)."""
    nx, ny = -math.sin(yaw_lane_rad), math.cos(yaw_lane_rad)
    out = []
    for d in np.asarray(shift_m, dtype=np.float64):
        x, y = st.x.copy(), st.y.copy()
        x[e] += d * nx
        y[e] += d * ny
        out.append(st.replace(x=x, y=y))
    return out


def choose_side(r_left: float, r_right: float, r_0: float, asym: float) -> int:
    """+1 (left), -1 (right) or 0: the side the lateral force points to when the potentials
    R_left, R_right at the two lateral poses differ by at least asym * R_0 and the lower one is
    below R_0 (all [m^2 s]); 0 when the force is (nearly) symmetric or no side helps."""
    if not (r_0 > 0.0 and abs(r_left - r_right) >= asym * r_0):
        return 0
    side = 1 if r_left < r_right else -1
    return side if min(r_left, r_right) < r_0 else 0


def offset_point(
    point: tuple[float, float], x_m: float, y_m: float, offset_m: float
) -> tuple[float, float]:
    """The pure-pursuit point `point` (x, y) [m] moved offset_m [m] to the left (negative:
    right) of the chord from the ego at (x_m, y_m) to it."""
    dx, dy = point[0] - x_m, point[1] - y_m
    n = math.hypot(dx, dy)
    if n < 1e-9 or offset_m == 0.0:
        return point
    return point[0] - offset_m * dy / n, point[1] + offset_m * dx / n


def probe(
    potential: Any,
    st: ActorStates,
    e: int,
    rows: np.ndarray,
    a_mps2: float,
    t0_s: float,
    ego_path: np.ndarray,
    lights: Any,
    yaw_lane_rad: float,
    shifts_m: np.ndarray,
) -> np.ndarray:
    """(K,) [m^2 s]: the sum over `rows` (the ego first) of the ego's potential, holding a_mps2,
    with the ego moved by each of shifts_m (K,) [m] to the left of the lane heading
    (`EgoPotential.candidates` per pose)."""
    accel = np.array([a_mps2])
    out = np.empty(len(shifts_m))
    for k, moved in enumerate(shifted(st, e, yaw_lane_rad, shifts_m)):
        rho = potential.candidates(moved, rows, accel, t0_s, ego_path, lights)
        out[k] = float(rho[0, 1:].sum())
    return out


class DodgeMemory(NamedTuple):
    """What the dodge rule keeps between steps: the side and in-lane offset [m] it holds, and
    until when [s] (`dodge_hold_s` after the last step that asked for it)."""

    side: int
    offset_m: float
    until_s: float


NO_MEMORY = DodgeMemory(0, 0.0, -math.inf)


def dodge_step(
    obs: Any,
    st: ActorStates,
    rows: np.ndarray,
    rho_chosen: np.ndarray,
    rho_nominal: np.ndarray,
    binding: int,
    a_mps2: float,
    a_nom_mps2: float,
    ego_path: np.ndarray,
    potential: Any,
    tuning: Any,
    memory: DodgeMemory,
    lane_clear: Callable[[int], bool],
) -> tuple[Dodge, DodgeMemory]:
    """(this step's dodge, the memory after it) of the ego (row obs.ego_index of `st`, ghosts
    included) whose chosen candidate (holding a_mps2) and nominal one (a_nom_mps2) [m/s^2]
    have the potentials rho_chosen and rho_nominal (M,) [m^2 s] with rows[1:] (column
    `binding` binds, -1 none); tuning: `SffTuning` (dodge_brake_mps2, dodge_asym,
    dodge_min_mps, dodge_hold_s); lane_clear(lane): whether the ego placed in that
    neighbouring lane has potential 0 with everyone."""
    e, t_s, rm = obs.ego_index, float(obs.t_s), obs.road_map
    r_chosen = float(rho_chosen.sum()) if rho_chosen.size else 0.0
    if float(st.speed[e]) < tuning.dodge_min_mps:  # too slow to dodge: back to the centre
        return NO_DODGE, NO_MEMORY
    held = (
        Dodge(memory.side, -1, memory.offset_m, 0.0, 0.0, 0.0, False, DODGE_IN_LANE)
        if t_s < memory.until_s
        else NO_DODGE
    )
    if not wants_probe(binding, r_chosen, a_mps2, a_nom_mps2, tuning.dodge_brake_mps2):
        return held, memory
    a_probe = a_mps2 if r_chosen > 0.0 else a_nom_mps2
    r_0 = r_chosen if r_chosen > 0.0 else float(rho_nominal.sum())
    lane = int(st.lane[e])
    if lane < 0 or lane >= rm.n_lanes:
        return held, memory
    room = lane_room_m(float(rm.width_m[lane]), float(st.width[e]))
    reach = max(room, PROBE_MIN_M)
    d_cur = float(obs.lane_offset_m[e])
    shifts = np.array([reach - d_cur, -reach - d_cur])
    args = (potential, st, e, rows, a_probe, t_s, ego_path, obs.lights, float(st.yaw[e]))
    r_left, r_right = probe(*args, shifts)
    force = -(r_left - r_right) / (2.0 * reach)
    side = choose_side(float(r_left), float(r_right), r_0, tuning.dodge_asym)
    s_m, length = float(obs.lane_s_m[e]), float(rm.lane_length_m[lane])
    can_change = rm.junction[lane] < 0 and 3.0 < s_m < length - 3.0

    def free(nb: int) -> bool:
        return nb >= 0 and can_change and rm.junction[nb] < 0 and lane_clear(nb)

    if side == 0:
        if tuning.dodge_free_lane and r_0 > 0.0:  # symmetric: a free lane beside the ego
            for nb in neighbours_by_route(rm, lane, obs.route_lanes):
                if free(nb):
                    way = 1 if nb == int(rm.left[lane]) else -1
                    return Dodge(way, nb, 0.0, force, r_0, 0.0, True, DODGE_FREE_LANE), NO_MEMORY
        return held._replace(force_lat_m_s=force, rho_m2s=r_0, probed=True), memory
    nb = int(rm.left[lane] if side > 0 else rm.right[lane])
    if free(nb):
        return Dodge(side, nb, 0.0, force, r_0, 0.0, True, DODGE_LANE), NO_MEMORY
    r_side = float(r_left if side > 0 else r_right)
    if room <= 0.0:  # no room within the lane: the force is recorded, nothing steers
        return held._replace(force_lat_m_s=force, rho_m2s=r_0, probed=True), memory
    offset = side * room
    dodge = Dodge(side, -1, offset, force, r_0, r_side, True, DODGE_IN_LANE)
    return dodge, DodgeMemory(side, offset, t_s + tuning.dodge_hold_s)


def neighbours_by_route(road_map: Any, lane: int, route: np.ndarray) -> list[int]:
    """The same-direction neighbours of `lane` (left, then right), one on the route first."""
    out = [int(n) for n in (road_map.left[lane], road_map.right[lane]) if n >= 0]
    return sorted(out, key=lambda n: not bool(np.any(np.asarray(route) == n)))


def dodge_text(terms: Mapping[str, float]) -> str:
    """The rationale's clause of a dodge ('' none): where the ego steers and why."""
    side = terms.get("dodge_side", 0.0)
    if side == 0.0:
        return ""
    way = "left" if side > 0 else "right"
    force = terms.get("force_lat_m_s", 0.0)
    why = (
        f"the lateral safety force points {way} ({force:+.3g} m s)"
        if terms.get("dodge_probed", 0.0) > 0.0
        else "held from the last threat"
    )
    lane = int(terms.get("dodge_lane", -1.0))
    if lane >= 0 and terms.get("dodge_kind", 0.0) == DODGE_FREE_LANE:
        return (
            f"; steering {way} into lane {lane}, free (rho 0 with everyone there), instead "
            "of braking in my own lane"
        )
    if lane >= 0:
        return f"; steering {way} into lane {lane}, free (rho 0 with everyone there): {why}"
    return f"; steering {abs(terms['dodge_offset_m']):.2f} m {way} within the lane: {why}"


__all__ = [
    "NO_DODGE",
    "DODGE_FREE_LANE",
    "DODGE_IN_LANE",
    "DODGE_LANE",
    "DODGE_NONE",
    "NO_MEMORY",
    "Dodge",
    "DodgeMemory",
    "choose_side",
    "dodge_step",
    "dodge_text",
    "lane_room_m",
    "neighbours_by_route",
    "offset_point",
    "probe",
    "shifted",
    "wants_probe",
]
