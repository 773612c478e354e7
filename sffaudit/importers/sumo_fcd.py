"""SUMO floating-car data (FCD): a streamed pass that indexes vehicles and the time grid, and a
streamed pass that yields one step of converted states at a time.

SUMO puts `x, y` at the centre of the FRONT bumper and gives `angle` in navigational degrees
(0 = north, clockwise); `sumo_body` turns them into our box centres and yaws (counter-clockwise
from +x) along the driven path.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sffaudit.importers.xmlstream import SumoInputError, XmlLimits, attr_float, attr_str, iter_xml

_FCD_TAGS = frozenset({"fcd-export", "timestep", "vehicle"})
GRID_TOLERANCE = 1e-3  # a timestep may sit this many steps off the dt grid (two-decimal times)


@dataclass(frozen=True)
class FcdLimits:
    """Caps that keep memory bounded on hostile input: distinct vehicles, vehicles per step."""

    max_vehicles: int = 1_000_000
    max_vehicles_per_step: int = 100_000
    xml: XmlLimits = XmlLimits()


@dataclass(frozen=True)
class FcdIndex:
    """What the first pass learned. `sumo_ids[j]` is our actor id j (order of first
    appearance); `types[j]` its vType id; times in seconds as written in the file."""

    sumo_ids: tuple[str, ...]
    types: tuple[str, ...]
    n_timesteps: int
    t0_s: float
    t_end_s: float
    dt_s: float
    has_acceleration: bool
    max_vehicles_per_step: int


@dataclass(frozen=True)
class FcdStep:
    """One timestep, raw columns (M,) for the M vehicles present: our ids, front-bumper x, y
    [m], navigational angle [deg], speed [m/s], acceleration [m/s^2] (NaN when absent), SUMO
    lane ids."""

    step: int
    t_s: float
    ids: np.ndarray
    x_front_m: np.ndarray
    y_front_m: np.ndarray
    angle_deg: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    lanes: list[str]


def scan_fcd(
    path: str | Path, dt_s: float | None = None, limits: FcdLimits | None = None
) -> FcdIndex:
    """First pass: vehicle ids in order of first appearance, their types, the time grid.

    `dt_s` None infers the step from the first two timesteps. Raises `SumoInputError` for a
    malformed file, non-increasing or off-grid times, or one that is no FCD at all.
    """
    path = Path(path)
    limits = limits or FcdLimits()
    ids: dict[str, int] = {}
    types: list[str] = []
    times: list[float] = []  # only the first two are kept beyond counting
    n_steps = 0
    t_prev = -np.inf
    t0 = t_end = 0.0
    has_accel = True
    in_step = 0
    per_step = 0
    max_per_step = 0
    saw_root = False
    for event, tag, attrs in iter_xml(path, _FCD_TAGS, "FCD", limits.xml):
        if event == "end":
            if tag == "timestep":
                max_per_step = max(max_per_step, per_step)
            continue
        assert attrs is not None
        if tag == "fcd-export":
            saw_root = True
        elif tag == "timestep":
            t = attr_float(attrs, "time", path, "FCD")
            if t <= t_prev:
                raise SumoInputError(
                    f"FCD file {path} has timestep time={t} after time={t_prev}; times must "
                    "increase."
                )
            if n_steps == 0:
                t0 = t
            if n_steps < 2:
                times.append(t)
            t_prev = t_end = t
            n_steps += 1
            in_step = n_steps
            per_step = 0
        elif tag == "vehicle":
            if in_step == 0:
                raise SumoInputError(f"FCD file {path} has a <vehicle> outside any <timestep>.")
            vid = attr_str(attrs, "id", path, "FCD")
            per_step += 1
            if per_step > limits.max_vehicles_per_step:
                raise SumoInputError(
                    f"FCD file {path} has more than {limits.max_vehicles_per_step} vehicles in "
                    "one timestep, more than this importer accepts."
                )
            if vid not in ids:
                if len(ids) >= limits.max_vehicles:
                    raise SumoInputError(
                        f"FCD file {path} has more than {limits.max_vehicles} distinct vehicles, "
                        "more than this importer accepts."
                    )
                ids[vid] = len(ids)
                types.append(attrs.get("type", "DEFAULT_VEHTYPE"))
            has_accel = has_accel and "acceleration" in attrs
    if not saw_root:
        raise SumoInputError(f"FCD file {path} has no <fcd-export> element; is it SUMO FCD output?")
    if n_steps == 0:
        raise SumoInputError(f"FCD file {path} has no <timestep>; there is nothing to import.")
    if dt_s is None:
        if n_steps < 2:
            raise SumoInputError(
                f"FCD file {path} has a single timestep, so the step length cannot be inferred; "
                "pass dt_s."
            )
        dt_s = times[1] - times[0]
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise SumoInputError(f"FCD file {path}: the step length {dt_s} s is not positive.")
    return FcdIndex(
        sumo_ids=tuple(ids),
        types=tuple(types),
        n_timesteps=n_steps,
        t0_s=t0,
        t_end_s=t_end,
        dt_s=float(dt_s),
        has_acceleration=has_accel and bool(ids),
        max_vehicles_per_step=max_per_step,
    )


def step_of(t_s: float, index: FcdIndex, path: Path, what: str = "FCD") -> int:
    """Step number of time `t_s` [s] on the grid t0 + k dt; raise if it falls off the grid."""
    k_float = (t_s - index.t0_s) / index.dt_s
    k = round(k_float)
    if abs(k_float - k) > GRID_TOLERANCE * max(1.0, 1.0 / index.dt_s) or k < 0:
        raise SumoInputError(
            f"{what} file {path} has time={t_s}, which is not on the {index.dt_s} s step grid "
            f"starting at {index.t0_s} s; pass the right dt_s."
        )
    return int(k)


def iter_fcd(
    path: str | Path, index: FcdIndex, limits: FcdLimits | None = None
) -> Iterator[FcdStep]:
    """Second pass: one `FcdStep` per timestep, in file order. Raises `SumoInputError`."""
    path = Path(path)
    limits = limits or FcdLimits()
    id_of = {sid: j for j, sid in enumerate(index.sumo_ids)}
    rows: list[tuple[int, float, float, float, float, float]] = []
    lanes: list[str] = []
    t = 0.0
    nan = float("nan")
    for event, tag, attrs in iter_xml(path, _FCD_TAGS, "FCD", limits.xml):
        if event == "end":
            if tag == "timestep":
                cols = np.array(rows, dtype=np.float64).reshape(-1, 6)
                if np.unique(cols[:, 0]).shape[0] != cols.shape[0]:
                    raise SumoInputError(
                        f"FCD file {path} lists one vehicle twice in the timestep at time={t}."
                    )
                yield FcdStep(
                    step=step_of(t, index, path),
                    t_s=t - index.t0_s,
                    ids=cols[:, 0].astype(np.int64),
                    x_front_m=cols[:, 1],
                    y_front_m=cols[:, 2],
                    angle_deg=cols[:, 3],
                    speed_mps=cols[:, 4],
                    accel_mps2=cols[:, 5],
                    lanes=lanes,
                )
                rows, lanes = [], []
            continue
        assert attrs is not None
        if tag == "timestep":
            t = attr_float(attrs, "time", path, "FCD")
        elif tag == "vehicle":
            vid = attr_str(attrs, "id", path, "FCD")
            j = id_of.get(vid)
            if j is None:  # the file changed between the passes
                raise SumoInputError(f"FCD file {path} changed while it was being read.")
            rows.append(
                (
                    j,
                    attr_float(attrs, "x", path, "FCD"),
                    attr_float(attrs, "y", path, "FCD"),
                    attr_float(attrs, "angle", path, "FCD"),
                    attr_float(attrs, "speed", path, "FCD"),
                    attr_float(attrs, "acceleration", path, "FCD", nan),
                )
            )
            lanes.append(attrs.get("lane", ""))
