"""Counterfactual replay of a logged moment: from step K, one actor does something else.

`replay(log, step, actor, response, others, horizon_s)` re-runs rows K .. K + horizon of the log
with `actor` replaced by its response and returns both worlds as state series over the same rows:

- response "procedure" / "brake": the closed-form rollouts of `sffaudit.sff.response` from the
  actor's logged state at K (the audit's safety procedure; full braking at once with the
  lateral target in its lane that keeps the largest distance to the logged others);
- response "sff": the sff policy (`sffaudit.policies.sff`) deciding every step on an
  `Observation` built from the counterfactual state (route: the lanes the actor drove in the
  log; lights: the logged ones), its control integrated by the kinematic bicycle of
  `sffaudit.sff.dynamics` (Euler, dt of the log), clipped to the actor's vehicle spec;
- others "logged": everyone else replays the log (non-reactive, Waymax's log playback), but a
  vehicle the log says collided with the actor goes on at constant velocity from that
  collision (the log's aftermath, a stopped wreck, is not what it would have done);
  "reactive": everyone else is an IDM driver fitted to its own logged behaviour, following its
  logged path (`whatif.idm`), so it brakes for the counterfactual actor.

Everything comes from the log: the road map, the vehicle specs, the lights; the simulator is
never imported.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from sffaudit.audit.avoid import response_rows
from sffaudit.audit.box_distance import min_box_distance_m
from sffaudit.audit.sff_replay import spec_tables
from sffaudit.errors import ConfigError
from sffaudit.log.observation import Observation
from sffaudit.log.reader import RunLog
from sffaudit.log.types import ActorFlag, ActorStates, StateSeries, TrafficLights
from sffaudit.sff import SffConfig
from sffaudit.sff.dynamics import dynamics
from sffaudit.sff.lanes import as_lane_table
from sffaudit.sff.response import lateral_targets_m, rollout
from sffaudit.whatif.idm import LoggedPaths, fit_idm, idm_accel, leader_gaps

RESPONSES = ("procedure", "brake", "sff")
OTHERS = ("logged", "reactive")
_FIELDS = ("x", "y", "yaw", "speed", "accel", "steer")


@dataclass(frozen=True)
class Counterfactual:
    """Both worlds over the same rows of the log: logged and counterfactual, (H, N) each.

    row0: the log row of step K; actor_col / actor_id: who was replaced; response, others: how.
    """

    row0: int
    actor_col: int
    actor_id: int
    response: str
    others: str
    logged: StateSeries
    counterfactual: StateSeries


def check_request(log: RunLog, step: int, actor: int | None, response: str, others: str
                  ) -> tuple[int, int]:
    """(row of `step`, column of the actor) or `ConfigError` in one line: a step the log does
    not hold, an unknown actor id or one absent at that step, an unknown response / others."""
    s = log.states
    if response not in RESPONSES:
        raise ConfigError(f"--response {response!r}; use one of {', '.join(RESPONSES)}.")
    if others not in OTHERS:
        raise ConfigError(f"--others {others!r}; use one of {', '.join(OTHERS)}.")
    row = int(np.searchsorted(s.steps, step))
    if s.n_steps == 0 or row >= s.n_steps or int(s.steps[row]) != step:
        raise ConfigError(
            f"{log.path}: step {step} is not in the log (steps {int(s.steps[0])}.."
            f"{int(s.steps[-1])})." if s.n_steps else f"{log.path}: the log holds no step."
        )
    who = int(log.meta.ego_id) if actor is None else int(actor)
    col = s.column(who)
    if col < 0:
        raise ConfigError(
            f"{log.path}: no actor id {who} in the log" + ("" if actor is not None else
            " (a drive without an ego: pass --actor ID)") + "."
        )
    if not s.valid[row, col]:
        raise ConfigError(f"{log.path}: actor {who} is not on the road at step {step}.")
    return row, col


def _window(s: StateSeries, rows: slice) -> StateSeries:
    return StateSeries(**{f.name: (getattr(s, f.name)[rows] if f.name not in ("ids",)
                                   else s.ids) for f in dataclasses.fields(s)})


def _closed_form(log: RunLog, win: StateSeries, col: int, response: str,
                 sff: SffConfig) -> dict[str, np.ndarray]:
    """The actor's (H,) x, y, yaw, speed, accel of a closed-form response from row 0 of win."""
    lanes = as_lane_table(log.road_map, sff.lane_step_m, sff.path_lanes)
    rows = response_rows(win, lanes, log.meta.specs, sff, col, np.zeros(1, np.int64), response)
    one = {f: getattr(win, f)[0, col : col + 1] for f in ("length", "width")}
    tau = (win.t_s - win.t_s[0])[None, :]
    if response == "brake" and lanes is not None:
        targets = lateral_targets_m(rows, log.road_map.width_m[rows.lane], one["width"])[0]
    else:
        targets = np.zeros(1)
    best, best_d = None, -np.inf
    others = np.arange(win.n_actors) != col
    for d_t in targets:  # at most three lateral targets
        lat = np.array([d_t]) if response == "brake" else None
        x, y, yaw, v = (a[0] for a in rollout(rows, lanes, tau, blend_m=sff.blend_m,
                                              lateral_m=lat))
        live = win.valid[:, others]
        d = min_box_distance_m(
            (x[:, None], y[:, None], yaw[:, None], one["length"], one["width"]),
            tuple(getattr(win, f)[:, others] for f in ("x", "y", "yaw", "length", "width")),
            live,
        ).min() if others.any() else np.inf
        if best is None or d > best_d:
            best, best_d = (x, y, yaw, v), d
    x, y, yaw, v = best
    accel = np.gradient(v, win.t_s) if v.size > 1 else np.zeros_like(v)
    return {"x": x, "y": y, "yaw": yaw, "speed": v, "accel": accel, "steer": np.zeros_like(v)}


def _undo_aftermath(log: RunLog, win: StateSeries, col: int, cf: dict[str, np.ndarray],
                    valid: np.ndarray, body: dict[str, np.ndarray]) -> None:
    """In place: every vehicle the log says collided with the replaced actor within the window
    goes on at constant velocity from its state at that collision (what the log holds after it
    is the crash's aftermath: stopped, flagged COLLIDED, removed)."""
    ev = log.events
    if ev.empty:
        return
    me = int(win.ids[col])
    hit = ev[(ev["kind"] == "collision") & ((ev["actor"] == me) | (ev["other"] == me))
             & (ev["step"] >= int(win.steps[0])) & (ev["step"] <= int(win.steps[-1]))]
    for step, a, b in zip(hit["step"], hit["actor"], hit["other"], strict=True):
        j = win.column(int(b) if int(a) == me else int(a))
        r = int(np.searchsorted(win.steps, int(step)))
        if j < 0 or not win.valid[r, j]:
            continue
        dt = (win.t_s[r:] - win.t_s[r])
        v, yaw = win.speed[r, j], win.yaw[r, j]
        cf["x"][r:, j] = win.x[r, j] + dt * v * np.cos(yaw)
        cf["y"][r:, j] = win.y[r, j] + dt * v * np.sin(yaw)
        cf["yaw"][r:, j], cf["speed"][r:, j], cf["accel"][r:, j] = yaw, v, 0.0
        valid[r:, j] = True
        for f in ("kind", "length", "width"):
            body[f][r:, j] = getattr(win, f)[r, j]
        body["flags"][r:, j] = win.flags[r, j] & ~np.uint32(ActorFlag.COLLIDED)


def _lane_memory(log: RunLog, win: StateSeries) -> tuple[np.ndarray, np.ndarray]:
    """(H, N) next junction connector (-1 inside a junction or none ahead) and previous lane
    (-1 unknown) of every column, from its logged lanes (a backward and a forward fill)."""
    lane = win.lane.astype(np.int64)
    rm = log.road_map
    h = lane.shape[0]
    ok = (lane >= 0) & win.valid
    conn = ok & (rm.junction[np.clip(lane, 0, None)] >= 0)
    rows = np.arange(h)[:, None]
    nxt = np.where(conn, rows, h)
    nxt = np.minimum.accumulate(nxt[::-1], axis=0)[::-1]
    cols = np.arange(lane.shape[1])[None, :]
    next_conn = np.where(nxt < h, lane[np.minimum(nxt, h - 1), cols], -1)
    next_conn = np.where(conn, -1, next_conn)
    change = np.zeros_like(ok)
    change[1:] = ok[1:] & ok[:-1] & (lane[1:] != lane[:-1])
    last = np.where(change, rows, -1)
    last = np.maximum.accumulate(last, axis=0)
    prev = np.where(last > 0, lane[np.maximum(last - 1, 0), cols], -1)
    return next_conn, prev


class _SffDriver:
    """The sff policy driving the actor on observations of the counterfactual world."""

    def __init__(self, log: RunLog, win: StateSeries, col: int) -> None:
        from sffaudit.policies.sff import SffPolicy

        params = dict(log.meta.policy_params) if log.meta.policy == "sff" else {}
        self.policy = SffPolicy(**params)
        self.log, self.win, self.col = log, win, col
        lanes = win.lane[:, col][win.valid[:, col] & (win.lane[:, col] >= 0)]
        keep = np.concatenate([[True], lanes[1:] != lanes[:-1]]) if lanes.size else lanes
        self.route = lanes[keep].astype(np.int32) if lanes.size else np.zeros(0, np.int32)
        if self.route.size == 0:
            raise ConfigError(f"{log.path}: actor {int(win.ids[col])} drives on no lane of the "
                              "map; the sff response needs a route.")
        self.next_conn, self.prev = _lane_memory(log, win)
        kind = int(win.kind[0, col])
        spec = log.meta.spec(kind)
        self.wheelbase = spec.wheelbase_m if spec else 0.6 * float(win.length[0, col])
        self.max_accel = spec.max_accel_mps2 if spec else 3.0
        self.max_brake = spec.max_brake_mps2 if spec else 6.0
        self.max_steer = spec.max_steer_rad if spec else 0.6
        self.started = False

    def step(self, k: int, state: dict[str, np.ndarray], light_row: np.ndarray
             ) -> tuple[float, float]:
        """(accel, steer) the policy chooses at row k of the window for the state columns."""
        w, rm = self.win, self.log.road_map
        m = w.valid[k].copy()
        m[self.col] = True
        idx = np.flatnonzero(m)
        cols = {f: state[f][k, idx] for f in _FIELDS}
        lane, s, d, _ = rm.project(np.stack([cols["x"], cols["y"]], 1), cols["yaw"])
        flags = w.flags[k, idx] & ~np.uint32(ActorFlag.EGO)
        ego = int(np.flatnonzero(idx == self.col)[0])
        flags[ego] |= np.uint32(ActorFlag.EGO)
        states = ActorStates.from_arrays(
            id=w.ids[idx], kind=w.kind[k, idx], **cols, length=w.length[k, idx],
            width=w.width[k, idx], lane=lane, flags=flags,
        )
        here = np.flatnonzero(self.route == lane[ego])
        route = self.route[here[0]:] if here.size else self.route
        obs = Observation(
            step=int(w.steps[k]), t_s=float(w.t_s[k]), dt_s=self.log.dt_s, states=states,
            ego_index=ego, lights=TrafficLights(self.log.light_ids, light_row),
            road_map=rm, route_lanes=route,
            destination=(int(self.route[-1]), float(rm.lane_length_m[self.route[-1]])),
            vehicle_specs=self.log.meta.vehicle_specs, lane_s_m=s, lane_offset_m=d,
            next_connector=self.next_conn[k, idx].astype(np.int32),
            previous_lane=self.prev[k, idx].astype(np.int32),
        )
        if not self.started:
            self.policy.reset(obs)
            self.started = True
        decision = self.policy.decide(obs)
        return (float(np.clip(decision.accel_mps2, -self.max_brake, self.max_accel)),
                float(np.clip(decision.steer_rad, -self.max_steer, self.max_steer)))


def replay(log: RunLog, step: int, actor: int | None = None, response: str = "procedure",
           others: str = "logged", horizon_s: float = 10.0, sff: SffConfig | None = None
           ) -> Counterfactual:
    """Re-run the log from `step` for `horizon_s` [s] (or to its end) with `actor` (default the
    ego) replaced by `response` and the others `logged` or `reactive` (module text)."""
    if not horizon_s > 0:
        raise ConfigError(f"--horizon-s is {horizon_s}; give a duration > 0.")
    row0, col = check_request(log, step, actor, response, others)
    sff = sff or SffConfig()
    s = log.states
    last = min(s.n_steps, row0 + int(round(horizon_s / log.dt_s)) + 1)
    win = _window(s, slice(row0, last))
    h = win.n_steps
    cf = {f: getattr(win, f).copy() for f in _FIELDS}
    valid = win.valid.copy()
    valid[:, col] = True  # the actor drives on even where the log lost it (a crash removal)
    body = {f: getattr(win, f).copy() for f in ("kind", "length", "width", "flags")}
    for f in ("kind", "length", "width"):
        body[f][:, col] = getattr(win, f)[0, col]
    body["flags"][:, col] = win.flags[0, col] & ~np.uint32(ActorFlag.COLLIDED)
    if others == "logged":
        _undo_aftermath(log, win, col, cf, valid, body)
    driver = _SffDriver(log, win, col) if response == "sff" else None
    if driver is None:
        for f, v in _closed_form(log, win, col, response, sff).items():
            cf[f][:, col] = v
    idm = None
    if others == "reactive":
        kind = win.kind[0].astype(np.int64)
        brake_by, _ = spec_tables(log.meta.specs, kind, "max")
        idm = fit_idm(s, np.array([brake_by[int(k)] for k in kind]))
        paths = LoggedPaths.of(win, 0)
        last_valid = (h - 1) - np.argmax(win.valid[::-1], axis=0)
        s_along = np.zeros(s.n_actors)
        v_now = win.speed[0].copy()
    light_rows = log.lights[row0:last] if log.lights.shape[0] else np.zeros((h, 0), np.int8)
    for k in range(h - 1):  # the world moves one step at a time: later states depend on these
        if driver is not None:
            a, steer = driver.step(k, cf, light_rows[k])
            x = np.array([cf["x"][k, col], cf["y"][k, col], cf["yaw"][k, col],
                          cf["speed"][k, col]])
            dx = dynamics(x, np.array([a, steer]), driver.wheelbase)
            nxt = x + log.dt_s * dx
            cf["x"][k + 1, col], cf["y"][k + 1, col], cf["yaw"][k + 1, col] = nxt[:3]
            cf["speed"][k + 1, col] = max(nxt[3], 0.0)
            cf["accel"][k, col], cf["steer"][k, col] = a, steer
        if idm is not None:
            live = valid[k]
            born = live & ~valid[k - 1] if k else np.zeros_like(live)
            v_now = np.where(born, win.speed[k], v_now)  # a late spawn enters at its speed
            gap, v_lead = leader_gaps(cf["x"][k], cf["y"][k], cf["yaw"][k], cf["speed"][k],
                                      body["length"][k], body["width"][k], live)
            acc = np.where(live, idm_accel(idm, v_now, gap, v_lead), 0.0)
            v_now = np.maximum(v_now + acc * log.dt_s, 0.0)
            s_along = s_along + np.where(live, v_now, 0.0) * log.dt_s
            px, py, pyaw = paths.pose_at(s_along, last_valid)
            mask = (np.arange(s.n_actors) != col) & valid[k + 1]
            for f, v in (("x", px), ("y", py), ("yaw", pyaw), ("speed", v_now), ("accel", acc)):
                cf[f][k + 1, mask] = v[mask]
    lane, _, _, _ = log.road_map.project(np.stack([cf["x"][:, col], cf["y"][:, col]], 1),
                                         cf["yaw"][:, col])
    lanes_cf = win.lane.copy()
    lanes_cf[:, col] = lane
    counter = dataclasses.replace(win, valid=valid, lane=lanes_cf, **cf, **body)
    return Counterfactual(row0=row0, actor_col=col, actor_id=int(s.ids[col]),
                          response=response, others=others, logged=win, counterfactual=counter)


def describe(c: Counterfactual) -> dict[str, Any]:
    """Row-independent facts of the request (for the comparison file)."""
    return {"actor": c.actor_id, "response": c.response, "others": c.others,
            "step": int(c.logged.steps[0]), "steps": int(c.logged.n_steps)}
