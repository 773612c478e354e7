"""Our scenes as CommonRoad scenarios, evaluated by CommonRoad-CriMe (optional extra `crime`).

A `CrimeScene` is plain data: two vehicles' state sequences at one step size (x, y, yaw, v, a
per step) and sizes, plus the lanelets (left bound, centre line, right bound from our lanes,
`pet.lane_bounds`) and, for PET, the junction's incomings. `crime_values` hands a list of
scenes to a child Python process that builds, for each, a CommonRoad `Scenario` (a
`LaneletNetwork`, an `Intersection` when incomings are given, the two vehicles as
`DynamicObstacle`s with `TrajectoryPrediction`s, ego id 1, other id 2) and asks CriMe's
measures for their values at time step 0. A child process because commonroad-io 2024.3 ships
protobuf code generated for protobuf 3.20 (it pins protobuf==3.20.2), which the protobuf 7 our
logs need refuses to load unless the pure-Python protobuf implementation is chosen before
protobuf is first imported (PROTOCOL_BUFFERS_PYTHON_IMPLEMENTATION=python, set for the child).

Frame: every scene is moved rigidly so the ego starts at the origin heading along +x. All our
measures are invariant under that; CriMe's lane-based measures are not, which is why: its
headway (`HW`) adds length / 2 to both coordinates of a position (right only for a lane along
+x or +y), and its TTC / required acceleration multiply speeds by the cosine of the lanelet's
absolute orientation. With the ego lane along +x both are what the formulas intend, but its
required acceleration (`ALongReq`) takes a lanelet orientation of exactly 0 for "none" and
returns 0, so lane scenes turn the lane to FRAME_TILT_RAD (1e-4 rad) from +x: cos = 1 - 5e-9,
and the headway offset errs by length / 2 * 1e-4 (< 0.3 mm).

Scene builders: `extrapolated_scene` (both vehicles sampled from our constant-velocity or
constant-acceleration motion model, `criticality_kernels`, in a free-space lanelet that covers
them: for CriMe's `TTCStar`, whose collision checker also counts the road boundary) and
`lane_scene` (logged or extrapolated trajectories on lanelets made from road-map lanes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from sffaudit.errors import SffauditError

EGO_ID, OTHER_ID = 1, 2
LANELET_BASE = 1000  # lanelet id = LANELET_BASE + our lane index
MEASURES = ("TTCStar", "THW", "TTC", "ALongReq", "PET")
FRAME_TILT_RAD = 1e-4  # lane scenes: the lane's angle from +x (module docstring)


@dataclass(frozen=True)
class CrimeScene:
    """One scene. ego / other: (S, 5) lists of [x, y, yaw, v, a] at steps 0..S-1 of dt_s [m,
    rad, m/s, m/s^2]; ego_lw / other_lw: length, width [m]; lanelets: dicts with id, left,
    centre, right ((P, 2) lists [m]), pred, succ (id lists), junction (bool); incomings (PET):
    dicts with id, lanelets, right, straight, left (lanelet id lists); measures: CriMe class
    names of `MEASURES`; other_accel: the other's acceleration CriMe reads at step 0 (None: its
    own a). Coordinates in the scene frame (module docstring)."""

    name: str
    dt_s: float
    ego: list
    other: list
    ego_lw: tuple[float, float]
    other_lw: tuple[float, float]
    lanelets: list
    measures: tuple[str, ...]
    incomings: list = field(default_factory=list)
    other_accel: float | None = None


def scene_frame(x0: float, y0: float, yaw0: float):
    """The rigid map taking (x0, y0) to the origin and heading yaw0 to +x: a function of
    (xy (..., 2), yaw (...) or None) -> (xy, yaw)."""
    c, s = np.cos(-yaw0), np.sin(-yaw0)
    rot = np.array([[c, -s], [s, c]])

    def apply(xy: np.ndarray, yaw: np.ndarray | None = None):
        out = (np.asarray(xy, dtype=float) - [x0, y0]) @ rot.T
        return out, (None if yaw is None else np.asarray(yaw) - yaw0)

    return apply


def motion_samples(row: np.ndarray, t_s: np.ndarray, model: str) -> np.ndarray:
    """(S, 5) [x, y, yaw, v, a] of one box row (`criticality.BOX_COLUMNS`) at times t_s under
    our motion model: "cv" (a = 0) or "ca" (a held until standstill, never reversing)."""
    x, y, yaw, v, a = (float(row[i]) for i in range(5))
    a = 0.0 if model == "cv" else a
    t_stop = 0.0 if (v <= 0 and a <= 0) else (-v / a if a < 0 else np.inf)
    tau = np.minimum(t_s, t_stop)
    s = v * tau + 0.5 * a * tau * tau
    speed = v + a * tau
    acc = np.where(t_s < t_stop, a, 0.0)
    return np.stack([x + s * np.cos(yaw), y + s * np.sin(yaw), np.full_like(s, yaw), speed, acc], 1)


def _to_frame(traj: np.ndarray, frame) -> list:
    xy, yaw = frame(traj[:, :2], traj[:, 2])
    return np.column_stack([xy, yaw, traj[:, 3], traj[:, 4]]).tolist()


def free_lanelet(points: np.ndarray, margin_m: float = 30.0) -> dict:
    """One straight lanelet along +x covering `points` (N, 2) with margin_m on every side."""
    lo, hi = points.min(axis=0) - margin_m, points.max(axis=0) + margin_m
    xs = np.linspace(lo[0], hi[0], max(int((hi[0] - lo[0]) / 5.0), 2) + 1)
    mid = 0.5 * (lo[1] + hi[1])
    line = lambda y: np.column_stack([xs, np.full_like(xs, y)]).tolist()  # noqa: E731
    return {"id": LANELET_BASE, "left": line(hi[1]), "centre": line(mid), "right": line(lo[1]),
            "pred": [], "succ": [], "junction": False}  # fmt: skip


def extrapolated_scene(
    name: str,
    a_row: np.ndarray,
    b_row: np.ndarray,
    model: str,
    horizon_s: float,
    dt_s: float,
    measures: tuple[str, ...] = ("TTCStar",),
) -> CrimeScene:
    """Both boxes (rows of `criticality.BOX_COLUMNS`) sampled over [0, horizon_s] from our
    motion model `model`, in a free-space lanelet."""
    t = np.arange(int(round(horizon_s / dt_s)) + 1) * dt_s
    frame = scene_frame(a_row[0], a_row[1], a_row[2])
    ego = np.array(_to_frame(motion_samples(a_row, t, model), frame))
    other = np.array(_to_frame(motion_samples(b_row, t, model), frame))
    lane = free_lanelet(np.vstack([ego[:, :2], other[:, :2]]))
    return CrimeScene(name, dt_s, ego.tolist(), other.tolist(), (a_row[5], a_row[6]),
                      (b_row[5], b_row[6]), [lane], tuple(measures))  # fmt: skip


def lanelets_from_lanes(road_map, lanes, frame) -> list:
    """Lanelets of our `lanes` (ids LANELET_BASE + lane), bounds from `pet.lane_bounds`, their
    predecessor / successor links restricted to the lanes given, mapped by `frame`."""
    from sffaudit.metrics.pet import lane_bounds

    lanes = [int(x) for x in lanes]
    chosen = set(lanes)
    out = []
    for ln in lanes:
        left, centre, right = (frame(p)[0].tolist() for p in lane_bounds(road_map, ln))
        succ = [int(s) for s in road_map.successors(ln) if int(s) in chosen]
        pred = [p for p in lanes if ln in {int(s) for s in road_map.successors(p)}]
        out.append({"id": LANELET_BASE + ln, "left": left, "centre": centre, "right": right,
                    "pred": [LANELET_BASE + p for p in pred],
                    "succ": [LANELET_BASE + s for s in succ],
                    "junction": bool(road_map.junction[ln] >= 0)})  # fmt: skip
    return out


def lane_scene(
    name: str,
    road_map,
    lanes,
    ego: np.ndarray,
    other: np.ndarray,
    ego_lw: tuple[float, float],
    other_lw: tuple[float, float],
    dt_s: float,
    measures: tuple[str, ...],
    incomings: list | None = None,
    other_accel: float | None = None,
    frame_yaw: float | None = None,
) -> CrimeScene:
    """A scene on lanelets made from road-map `lanes`; ego / other (S, 5) trajectories in the
    map frame (`motion_samples` or logged states); incomings with our lane ids (-> lanelet
    ids). The frame puts the ego's start at the origin and frame_yaw (default: the ego's
    heading) along +x."""
    yaw0 = float(ego[0, 2]) if frame_yaw is None else float(frame_yaw)
    frame = scene_frame(ego[0, 0], ego[0, 1], yaw0)
    inc = []
    for k, g in enumerate(incomings or []):
        inc.append({"id": 6000 + k} | {key: [LANELET_BASE + int(x) for x in g.get(key, [])]
                    for key in ("lanelets", "right", "straight", "left")})  # fmt: skip
    return CrimeScene(name, dt_s, _to_frame(ego, frame), _to_frame(other, frame),
                      tuple(map(float, ego_lw)), tuple(map(float, other_lw)),
                      lanelets_from_lanes(road_map, lanes, frame), tuple(measures), inc,
                      other_accel)  # fmt: skip


def crime_values(scenes: list[CrimeScene], timeout_s: float = 1800.0) -> list[dict]:
    """Each scene's CriMe values, {measure: value} (NaN when CriMe raised; its message under
    "error:<measure>"), computed in a child process (module docstring). Raises SffauditError
    when commonroad-crime is not installed or the child fails."""
    payload = json.dumps([asdict(s) for s in scenes])
    env = dict(os.environ, PROTOCOL_BUFFERS_PYTHON_IMPLEMENTATION="python")
    proc = subprocess.run(
        [sys.executable, "-m", "sffaudit.metrics.crime_bridge"],
        input=payload, capture_output=True, text=True, env=env, timeout=timeout_s, check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        raise SffauditError(
            "CommonRoad-CriMe evaluation failed (install the extra: pip install "
            f"'sffaudit[crime]'): {proc.stderr.strip().splitlines()[-1:]}"
        )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _child() -> None:  # pragma: no cover - runs in the child process
    from sffaudit.metrics.crime_child import evaluate

    scenes = json.loads(sys.stdin.read())
    print(json.dumps([evaluate(s) for s in scenes]))


if __name__ == "__main__":
    _child()
