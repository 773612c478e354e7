"""An independent reference for the potential of two brake-straight boxes (tests only).

Written apart from the production code and importing none of it: its own closed-form
kinematics, shapely polygons for the boxes, event times found numerically (dense sampling of
every corner / edge-line signed distance, bisection on each sign change, plus the phase
breakpoints), then Gauss-Legendre per event interval with shapely intersection areas.
(scipy is not installed in this venv, hence bisection instead of brentq and numpy's
Gauss-Legendre nodes instead of quad.) Spatial: shapely convex hulls of the start and end
boxes.

A box is a dict with x_m, y_m, yaw_rad, v_mps, length_m, width_m, brake_mps2 and optionally
accel_mps2, as `sffaudit.sff.exact.box_pair_potential` takes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

MAX_HORIZON_S = 10.0  # the audit's default horizon cap after t0
N_SAMPLES = 2001  # dense samples of the signed distances over a window
N_BISECT = 42


@dataclass(frozen=True)
class Motion:
    """Closed-form straight braking of one box (t = elapsed time since t0 = 0)."""

    x: float
    y: float
    c: float
    s: float
    hl: float
    hw: float
    v0: float
    a0: float
    brake: float
    t_react: float  # end of the constant-acceleration phase [s]
    v_react: float
    s_react: float
    t_stop: float
    s_stop: float

    @staticmethod
    def of(box: dict, reaction_s: float, margin_m: float) -> Motion:
        v0 = max(float(box["v_mps"]), 0.0)
        a0 = float(box.get("accel_mps2", 0.0))
        brake = float(box["brake_mps2"])
        t_r = reaction_s
        if a0 < 0 and v0 + a0 * reaction_s < 0:  # standstill inside the reaction time
            t_r = v0 / -a0
        v_r = max(v0 + a0 * t_r, 0.0)
        s_r = v0 * t_r + 0.5 * a0 * t_r**2
        yaw = float(box["yaw_rad"])
        return Motion(
            x=float(box["x_m"]), y=float(box["y_m"]), c=np.cos(yaw), s=np.sin(yaw),
            hl=0.5 * float(box["length_m"]) + margin_m, hw=0.5 * float(box["width_m"]) + margin_m,
            v0=v0, a0=a0, brake=brake, t_react=t_r, v_react=v_r, s_react=s_r,
            t_stop=t_r + v_r / brake, s_stop=s_r + v_r**2 / (2 * brake),
        )

    def arc(self, t: np.ndarray) -> np.ndarray:
        """Arc length [m] at elapsed times t (array)."""
        t = np.asarray(t, dtype=float)
        u = t - self.t_react
        phase1 = self.v0 * t + 0.5 * self.a0 * t**2
        phase2 = self.s_react + self.v_react * u - 0.5 * self.brake * u**2
        return np.where(t < self.t_react, phase1, np.where(t < self.t_stop, phase2, self.s_stop))

    def speed(self, t: np.ndarray) -> np.ndarray:
        """Speed [m/s] at elapsed times t (array)."""
        t = np.asarray(t, dtype=float)
        v2 = np.maximum(self.v_react - self.brake * (t - self.t_react), 0.0)
        return np.where(t < self.t_react, self.v0 + self.a0 * t, v2)

    def after(self, box: dict, t: float) -> dict:
        """The box dict of this motion's state at elapsed time t (heading and size kept)."""
        sig = float(self.arc(np.array([t]))[0])
        return {**box, "x_m": self.x + sig * self.c, "y_m": self.y + sig * self.s,
                "v_mps": float(self.speed(np.array([t]))[0])}

    def centre(self, t: np.ndarray) -> np.ndarray:
        """(T, 2) box centres."""
        sig = self.arc(t)
        return np.stack([self.x + sig * self.c, self.y + sig * self.s], -1)

    def offsets(self) -> np.ndarray:
        """(4, 2) corner offsets from the centre, counter-clockwise."""
        lx = np.array([1, -1, -1, 1]) * self.hl
        ly = np.array([1, 1, -1, -1]) * self.hw
        return np.stack([self.c * lx - self.s * ly, self.s * lx + self.c * ly], -1)

    def corners(self, t: np.ndarray) -> np.ndarray:
        """(T, 4, 2) corners, counter-clockwise."""
        return self.centre(t)[:, None, :] + self.offsets()[None]

    def normals(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward normals (4, 2) and half extents (4,) of the edges' supporting lines:
        n . (p - centre) = h."""
        n = np.array([[self.c, self.s], [-self.s, self.c], [-self.c, -self.s],
                      [self.s, -self.c]])
        return n, np.array([self.hl, self.hw, self.hl, self.hw])


def horizon(ma: Motion, mb: Motion, tail_s: float) -> float:
    return min(max(ma.t_stop, mb.t_stop) + tail_s, MAX_HORIZON_S)


def signed_distances(ma: Motion, mb: Motion, t: np.ndarray) -> np.ndarray:
    """(32, T): corner j of one box against edge line e of the other, both ways."""
    rel = ma.centre(t) - mb.centre(t)  # (T, 2): centre of a minus centre of b
    out = []
    for p, q, sign in ((ma, mb, 1.0), (mb, ma, -1.0)):
        n, h = q.normals()
        # n . (centre_p + offset_j - centre_q) - h
        base = (p.offsets() @ n.T) - h[None, :]  # (4 corners, 4 edges)
        move = sign * (rel @ n.T)  # (T, 4 edges)
        out.append((move[:, None, :] + base[None]).reshape(t.shape[0], 16).T)
    return np.concatenate(out, 0)


def event_times(ma: Motion, mb: Motion, lo: float, hi: float) -> np.ndarray:
    """Sorted event times in [lo, hi]: window ends, phase breakpoints, and every root of a
    corner / edge-line signed distance (sign change on the dense grid, then bisection)."""
    t = np.unique(np.concatenate([
        np.linspace(lo, hi, N_SAMPLES),
        [x for x in (ma.t_react, ma.t_stop, mb.t_react, mb.t_stop) if lo < x < hi],
    ]))
    f = signed_distances(ma, mb, t)
    fi, ki = np.nonzero(np.sign(f[:, :-1]) * np.sign(f[:, 1:]) < 0)
    a, b = t[ki], t[ki + 1]
    fa = f[fi, ki]
    for _ in range(N_BISECT):
        if a.size == 0:
            break
        m = 0.5 * (a + b)
        fm = signed_distances(ma, mb, m)[fi, np.arange(m.size)]
        left = np.sign(fm) == np.sign(fa)
        a, fa = np.where(left, m, a), np.where(left, fm, fa)
        b = np.where(left, b, m)
    z = f == 0  # a sample exactly on a line: an event unless the function stays zero there
    zero_ev = z[:, 1:-1] & ~(z[:, :-2] & z[:, 2:])
    fixed = np.isin(t, [lo, hi, ma.t_react, ma.t_stop, mb.t_react, mb.t_stop])
    ev = np.concatenate([t[fixed], t[1:-1][zero_ev.any(0)], 0.5 * (a + b)])
    return np.unique(np.clip(ev, lo, hi))


def areas(ma: Motion, mb: Motion, t: np.ndarray) -> np.ndarray:
    """Overlap areas [m^2] at elapsed times t (shapely, vectorised)."""
    pa = shapely.polygons(ma.corners(t))
    pb = shapely.polygons(mb.corners(t))
    return shapely.area(shapely.intersection(pa, pb))


def integral(ma: Motion, mb: Motion, lo: float, hi: float, nodes: int = 8,
             split: int = 1) -> tuple[float, int]:
    """(integral of the overlap area over [lo, hi) [m^2 s], number of event intervals with
    overlap). Each event interval is cut into `split` equal parts with `nodes`-point
    Gauss-Legendre on each; only intervals whose midpoint overlaps are integrated (between
    events the overlap is either positive throughout or zero throughout)."""
    if not hi > lo:
        return 0.0, 0
    ev = event_times(ma, mb, lo, hi)
    u, w = ev[:-1], ev[1:]
    keep = w > u
    u, w = u[keep], w[keep]
    live = areas(ma, mb, 0.5 * (u + w)) > 0
    u, w = u[live], w[live]
    if u.size == 0:
        return 0.0, 0
    edges = u[:, None] + (w - u)[:, None] * np.linspace(0, 1, split + 1)[None, :]
    u2, w2 = edges[:, :-1].ravel(), edges[:, 1:].ravel()
    x, wt = np.polynomial.legendre.leggauss(nodes)
    half, mid = 0.5 * (w2 - u2), 0.5 * (w2 + u2)
    tt = (mid[:, None] + half[:, None] * x[None, :]).ravel()
    ar = areas(ma, mb, tt).reshape(-1, nodes)
    return float((ar * wt[None, :]).sum(1).dot(half)), int(u.size)


def potential(a: dict, b: dict, *, reaction_s: float = 0.0, margin_m: float = 0.0,
              tail_s: float = 1.0, nodes: int = 8, split: int = 1) -> float:
    """Spacetime potential [m^2 s] over [0, t_end). Zero without integrating when the swept
    sets meet in no area (every footprint lies in its swept set)."""
    ma, mb = Motion.of(a, reaction_s, margin_m), Motion.of(b, reaction_s, margin_m)
    t_end = horizon(ma, mb, tail_s)
    if shapely.area(shapely.intersection(swept(ma, t_end), swept(mb, t_end))) == 0:
        return 0.0
    return integral(ma, mb, 0.0, t_end, nodes, split)[0]


def swept(m: Motion, t_end: float) -> shapely.Geometry:
    pts = np.concatenate([m.corners(np.array([0.0]))[0], m.corners(np.array([t_end]))[0]])
    return shapely.convex_hull(shapely.multipoints(pts))


def spatial(a: dict, b: dict, *, reaction_s: float = 0.0, margin_m: float = 0.0,
            tail_s: float = 1.0) -> float:
    """area [m^2] of the intersection of the two swept sets over [0, t_end]."""
    ma, mb = Motion.of(a, reaction_s, margin_m), Motion.of(b, reaction_s, margin_m)
    t_end = horizon(ma, mb, tail_s)
    return float(shapely.area(shapely.intersection(swept(ma, t_end), swept(mb, t_end))))


def sampled_union_area(a: dict, b: dict, n: int, *, reaction_s: float = 0.0,
                       margin_m: float = 0.0, tail_s: float = 1.0) -> float:
    """area of the intersection of the unions of n sampled footprints (a check of the hull)."""
    ma, mb = Motion.of(a, reaction_s, margin_m), Motion.of(b, reaction_s, margin_m)
    t = np.linspace(0.0, horizon(ma, mb, tail_s), n)
    ua = shapely.union_all(shapely.polygons(ma.corners(t)))
    ub = shapely.union_all(shapely.polygons(mb.corners(t)))
    return float(shapely.area(shapely.intersection(ua, ub)))
