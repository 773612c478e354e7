"""What a decision of the SFF policy records: the binding pair, its force, the rationale.

- `binding_row`: the actor that kept the ego from its nominal, with the potential the audit
  recomputes from the log (a cut-in ghost binds as its actor, with the actor's own potential);
- `pair_terms`: gap and closing speed of that pair;
- `pair_force`: the safety force on the ego and the constraint margin of that pair (the
  forward-mode gradient of the smooth potential, `sff.smooth`: only with `SffTuning.with_force`);
- `rationale`: one line saying why, from the nominal, the choice and the binding pair, and
  where the ego steers when it dodges sideways (`dodge.dodge_text`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sffaudit.log import ActorKind, ActorStates, LightState
from sffaudit.policies.base import Observation
from sffaudit.policies.sff.dodge import dodge_text
from sffaudit.policies.sff.junction import HOLD_BOX, HOLD_REASONS
from sffaudit.policies.sff.nominal import Nominal
from sffaudit.sff import (
    LaneTable,
    SffConfig,
    constraint_margin,
    force,
    procedure_control,
    procedure_rows,
)

NO_FORCE = (0.0, 0.0, 0.0, 0.0)


def binding_row(
    rows: np.ndarray,
    src: np.ndarray | None,
    rho_chosen: np.ndarray,
    col: int,
    terms: dict[str, float],
) -> tuple[int, float]:
    """(row of the observation, rho with it) of the binding pair, column `col` of `rows[1:]`
    (-1 none; rho_chosen (M,) the chosen candidate's potentials; src: the real row of every row
    of the states `rows` index, None when they are the observation's). A ghost binds as its
    actor with the actor's own rho (the value the audit recomputes; 0 when the actor itself was
    pruned); terms then gets cut_in = 1 and cut_in_rho, the ghost's rho."""
    if col < 0:
        return -1, 0.0
    row = int(rows[col + 1])
    real = row if src is None else int(src[row])
    if real == row:
        return row, float(rho_chosen[col])
    terms["cut_in"] = 1.0
    terms["cut_in_rho"] = float(rho_chosen[col])
    own = np.flatnonzero(rows[1:] == real)
    return real, float(rho_chosen[own[0]]) if own.size else 0.0


def pair_terms(st: ActorStates, e: int, row: int) -> dict[str, float]:
    """gap_m [m] (centre distance minus both half lengths) and closing_mps [m/s] (relative
    speed along the line between the centres, > 0 closing) of the ego `e` and `row`."""
    dx, dy = st.x[row] - st.x[e], st.y[row] - st.y[e]
    dist = max(math.hypot(dx, dy), 1e-9)
    gap = dist - 0.5 * (st.length[e] + st.length[row])
    vx = st.speed[row] * math.cos(st.yaw[row]) - st.speed[e] * math.cos(st.yaw[e])
    vy = st.speed[row] * math.sin(st.yaw[row]) - st.speed[e] * math.sin(st.yaw[e])
    return {"gap_m": float(gap), "closing_mps": float(-(vx * dx + vy * dy) / dist)}


def pair_force(
    obs: Observation,
    lanes: LaneTable,
    config: SffConfig,
    a: float,
    steer: float,
    row_b: int,
    ego_path: np.ndarray,
    brake_by_kind: np.ndarray,
    wheelbase_by_kind: np.ndarray,
    reaction_s: np.ndarray,
) -> tuple[tuple[float, float, float, float], float, float]:
    """(force on the ego (px, py, yaw, v), constraint margin [m^2], rho [m^2 s]) of the
    (ego, row_b) pair, the ego holding `a` [m/s^2] during its reaction time and steering
    `steer` [rad]; reaction_s (2,) of the ego and the other."""
    st, e = obs.states, obs.ego_index
    pair = st.take(np.array([e, row_b]))
    acc = pair.accel.copy()
    acc[0] = a
    pair = pair.replace(accel=acc)
    kind = pair.kind.astype(np.int64)
    brake, wb = brake_by_kind[kind], wheelbase_by_kind[kind]
    paths = {0: ego_path}
    rho, ga, _ = force(
        pair,
        lanes,
        config,
        np.array([[0, 1]]),
        brake_mps2=brake,
        wheelbase_m=wb,
        t0_s=obs.t_s,
        reaction_s=reaction_s,
        paths=paths,
    )
    rows, _ = procedure_rows(
        pair, lanes, config, brake_mps2=brake, t0_s=obs.t_s, reaction_s=reaction_s, paths=paths
    )
    proc = procedure_control(rows, lanes, wb, config.blend_m)
    x_a = np.array([[pair.x[0], pair.y[0], pair.yaw[0], pair.speed[0]]])
    margin = constraint_margin(ga[:1], x_a, np.array([[a, steer]]), proc[:1], wb[:1], config.tol)
    f = tuple(float(-g) for g in ga[0])
    return (f[0], f[1], f[2], f[3]), float(margin[0]), float(rho[0])


def direction(st: ActorStates, e: int, row: int) -> str:
    """Where `row` is seen from the ego `e`: ahead, behind, to the left or to the right."""
    dx, dy = st.x[row] - st.x[e], st.y[row] - st.y[e]
    c, s = math.cos(st.yaw[e]), math.sin(st.yaw[e])
    lon, lat = c * dx + s * dy, -s * dx + c * dy
    if abs(lon) >= abs(lat):
        return "ahead" if lon > 0 else "behind"
    return "to the left" if lat > 0 else "to the right"


def rationale(
    obs: Observation,
    nominal: Nominal,
    a: float,
    row_b: int,
    rho_b: float,
    terms: Mapping[str, float],
    max_brake_mps2: float,
    creeping: bool,
) -> str:
    """One line: what the nominal wanted (holding, stopping for a light, tracking a speed) and
    what the ego did instead and because of whom (`terms` with gap_m, closing_mps and
    n_admissible; the cut-in terms when a ghost binds), then where it steers when it dodges
    (`dodge.dodge_text` of the dodge terms)."""
    line = _longitudinal(obs, nominal, a, row_b, rho_b, terms, max_brake_mps2, creeping)
    return line + dodge_text(terms)


def _longitudinal(
    obs: Observation,
    nominal: Nominal,
    a: float,
    row_b: int,
    rho_b: float,
    terms: Mapping[str, float],
    max_brake_mps2: float,
    creeping: bool,
) -> str:
    """The longitudinal part of `rationale`."""
    st, e = obs.states, obs.ego_index
    a_nom = nominal.accel_mps2
    if nominal.held:
        reason = HOLD_REASONS.get(nominal.hold_rule, HOLD_REASONS[HOLD_BOX])
        why = f"holding {nominal.stop_dist_m:.1f} m {reason}"
    elif nominal.light >= 0:
        light = LightState(nominal.light).name.lower()
        why = f"stopping for {light} in {nominal.stop_dist_m:.1f} m"
    else:
        why = f"tracking {nominal.v_target_mps:.1f} m/s"
    if row_b < 0:
        if abs(a - a_nom) > 1e-6:
            return f"{why}: {a:+.1f} m/s2 (jerk-limited towards nominal {a_nom:+.1f})"
        return f"{why}: {a:+.1f} m/s2, rho = 0 with everyone"
    who = _who(st, e, row_b, terms)
    with_who = f"rho = {rho_text(rho_b)} m2s with {who}"  # the decision's rho and actor
    if terms.get("cut_in", 0.0) > 0.0:  # the binding claim is the actor's cut-in ghost
        with_who += (
            ", signalling a lane change into my path (its claim placed there: rho = "
            f"{rho_text(terms['cut_in_rho'])} m2s)"
        )
    if creeping:
        return f"creeping at {a:+.1f} m/s2 past a stopped actor: {with_who}"
    if abs(a - a_nom) <= 1e-6:
        return f"{why}: {a:+.1f} m/s2 as nominal, {with_who}"
    if terms["n_admissible"] == 1 and a <= -max_brake_mps2 + 1e-6 and rho_b > 0:
        return (
            f"safety procedure: full brake at {a:+.1f} m/s2 instead of {a_nom:+.1f}, the "
            f"overlap cannot be avoided: {with_who}"
        )
    verb = (
        "braked" if a < min(a_nom, 0.0) - 1e-6 else ("accelerated" if a > a_nom + 1e-6 else "held")
    )
    nominal_rho = terms.get("rho_binding_nominal", math.nan)
    at_nominal = (
        f"; the nominal would give rho = {rho_text(nominal_rho)} m2s with it"
        if math.isfinite(nominal_rho) and nominal_rho != rho_b
        else ""
    )
    if terms["n_admissible"] == 0:
        return (
            f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f} (no candidate keeps every "
            f"potential from rising: the least rise): {with_who}{at_nominal}"
        )
    return f"{verb} at {a:+.1f} m/s2 instead of {a_nom:+.1f}: {with_who}{at_nominal}"


def rho_text(rho_m2s: float) -> str:
    """A potential [m^2 s] as the rationale writes it: three significant digits, so that a
    small positive potential never reads as 0 (`sffaudit.audit.consistency` parses it back)."""
    return f"{rho_m2s:.3g}"


def _who(st: ActorStates, e: int, row: int, terms: Mapping[str, Any]) -> str:
    kind = int(st.kind[row])
    name = ActorKind(kind).name.lower() if kind in ActorKind._value2member_map_ else "actor"
    return (
        f"{name} #{int(st.id[row])}, {terms['gap_m']:.1f} m {direction(st, e, row)}, "
        f"closing at {terms['closing_mps']:.1f} m/s"
    )
