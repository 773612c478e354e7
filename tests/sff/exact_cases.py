"""Random box pairs in six families for the exact-potential tests (seeded, deterministic).

Each case is (a, b, reaction_s, margin_m): two box dicts as `box_pair_potential` takes them.
Mixed in: pairs overlapping at t = 0, both stopped, one stopped, short fast actors
(length < v * 0.1 s), negative accelerations that stop an actor inside its reaction time.
"""

from __future__ import annotations

import numpy as np

FAMILIES = ("following", "head-on", "perpendicular", "oblique", "side-by-side", "random")


def _box(x: float, y: float, yaw: float, v: float, rng: np.random.Generator) -> dict:
    length, width = rng.uniform(3.5, 5.2), rng.uniform(1.6, 2.1)
    return {
        "x_m": x, "y_m": y, "yaw_rad": yaw, "v_mps": v, "length_m": length, "width_m": width,
        "brake_mps2": rng.uniform(3.0, 9.0), "accel_mps2": rng.uniform(-4.0, 3.0),
    }


def _place(family: str, rng: np.random.Generator) -> tuple[dict, dict]:
    th = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(th), np.sin(th)])
    n = np.array([-u[1], u[0]])
    x0 = rng.uniform(-50, 50, 2)
    va, vb = rng.uniform(0, 20, 2)
    if family == "following":
        p = x0 + rng.uniform(0, 35) * u + rng.uniform(-0.8, 0.8) * n
        return _box(*x0, th, va, rng), _box(*p, th + rng.uniform(-0.05, 0.05), vb, rng)
    if family == "head-on":
        p = x0 + rng.uniform(0, 70) * u + rng.uniform(-1.5, 1.5) * n
        return _box(*x0, th, va, rng), _box(*p, th + np.pi + rng.uniform(-0.05, 0.05), vb, rng)
    if family in ("perpendicular", "oblique"):
        cross = rng.choice([-1.0, 1.0]) * (
            np.pi / 2 if family == "perpendicular" else rng.uniform(0.3, 1.3)
        )
        if family == "oblique" and rng.random() < 0.5:
            cross = np.sign(cross) * (np.pi - abs(cross))
        meet = x0 + rng.uniform(0, 30) * u
        ub = np.array([np.cos(th + cross), np.sin(th + cross)])
        p = meet - rng.uniform(-3, 30) * ub
        return _box(*x0, th, va, rng), _box(*p, th + cross, vb, rng)
    if family == "side-by-side":
        p = x0 + rng.uniform(-6, 6) * u + rng.choice([-1, 1]) * rng.uniform(1.0, 3.0) * n
        return _box(*x0, th, va, rng), _box(*p, th + rng.uniform(-0.1, 0.1), vb, rng)
    p = x0 + rng.uniform(-12, 12, 2)
    return _box(*x0, th, va, rng), _box(*p, rng.uniform(-np.pi, np.pi), vb, rng)


def cases(family: str, n: int, seed: int) -> list[tuple[dict, dict, float, float]]:
    """n seeded cases of one family."""
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    out = []
    for _ in range(n):
        a, b = _place(family, rng)
        roll = rng.random()
        if roll < 0.08:
            a["v_mps"] = b["v_mps"] = 0.0  # both stopped
        elif roll < 0.2:
            (a if rng.random() < 0.5 else b)["v_mps"] = 0.0  # one stopped
        elif roll < 0.3:  # a short fast actor: length < v * 0.1 s
            a["length_m"], a["width_m"] = rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.9)
            a["v_mps"] = rng.uniform(10.0, 20.0)
        elif roll < 0.38:  # stops inside its reaction time
            a["v_mps"], a["accel_mps2"] = rng.uniform(0.2, 2.0), rng.uniform(-6.0, -2.0)
        if rng.random() < 0.1:  # overlapping at t = 0
            b["x_m"] = a["x_m"] + rng.uniform(-1.5, 1.5)
            b["y_m"] = a["y_m"] + rng.uniform(-1.0, 1.0)
        reaction = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.0, 1.0))
        margin = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.0, 0.5))
        out.append((a, b, reaction, margin))
    return out


def all_cases(per_family: int, seed: int) -> dict[str, list[tuple[dict, dict, float, float]]]:
    return {f: cases(f, per_family, seed) for f in FAMILIES}
