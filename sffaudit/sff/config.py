"""SFF configuration: one frozen dataclass, validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from sffaudit.errors import ConfigError

Procedure = Literal["brake-along-lane", "brake-straight"]
Mode = Literal["spacetime", "spatial"]
Integration = Literal["exact", "grid"]


@dataclass(frozen=True)
class SffConfig:
    """Parameters of the safety procedure, the claimed set and the potential.

    procedure: safety procedure S_A. reaction_s [s]: time the current acceleration holds before
    braking. margin_m [m]: footprint expansion on each side. dt_claim_s [s]: spacing of the
    ABSOLUTE slice grid t_k = k * dt_claim_s. tail_s [s]: how long a stopped footprint is still
    claimed. max_horizon_s [s]: numerical cap on the horizon after "now" (the theorem holds while
    it does not bind). mode: `spacetime` (sum of per-slice overlap * dt, m^2 s) or `spatial`
    (area of the intersection of the unions over time, m^2). eps_m [m]: mollifier width of the
    smooth field. prune_radius_m [m]: the sff POLICY's perception radius (actors farther away
    are not considered when it decides); the audit never prunes by a radius, only by the sound
    reach bound (`sff.audit`). integration: how the audit integrates the spacetime potential over
    its window [t0, t_end): "exact" (continuous time, `kernels.exact`: exact for brake-straight,
    adaptive with relative tolerance quad_rel_tol for brake-along-lane) or "grid" (the sum over
    the absolute slices, a fast first-order approximation; see `kernels.exact` for its measured
    error). quad_rel_tol: relative tolerance of the adaptive rule. tol: constraint
    tolerance [m^2]. blend_m [m]: distance scale of the exponential decay of the initial lateral
    offset and heading error in `brake-along-lane`. lane_step_m [m]: resampling step of lane
    centre lines. path_lanes: lanes looked ahead along a path. quad_nodes: Gauss-Legendre nodes
    per axis of the smooth overlap integral.
    """

    procedure: Procedure = "brake-along-lane"
    reaction_s: float = 0.5
    margin_m: float = 0.3
    dt_claim_s: float = 0.1
    tail_s: float = 1.0
    max_horizon_s: float = 10.0
    mode: Mode = "spacetime"
    eps_m: float = 0.25
    prune_radius_m: float = 60.0
    tol: float = 1e-6
    blend_m: float = 4.0
    lane_step_m: float = 0.5
    path_lanes: int = 8
    quad_nodes: int = 8
    integration: Integration = "exact"
    quad_rel_tol: float = 1e-9

    def __post_init__(self) -> None:
        if self.procedure not in ("brake-along-lane", "brake-straight"):
            raise ConfigError(
                f"SffConfig.procedure is {self.procedure!r}; use 'brake-along-lane' or "
                "'brake-straight'."
            )
        if self.integration not in ("exact", "grid"):
            raise ConfigError(
                f"SffConfig.integration is {self.integration!r}; use 'exact' or 'grid'."
            )
        if not (math.isfinite(self.quad_rel_tol) and 0 < self.quad_rel_tol < 1):
            raise ConfigError(f"SffConfig.quad_rel_tol is {self.quad_rel_tol}; give 0 < tol < 1.")
        if self.mode not in ("spacetime", "spatial"):
            raise ConfigError(f"SffConfig.mode is {self.mode!r}; use 'spacetime' or 'spatial'.")
        positive = {
            "dt_claim_s": self.dt_claim_s,
            "max_horizon_s": self.max_horizon_s,
            "eps_m": self.eps_m,
            "prune_radius_m": self.prune_radius_m,
            "blend_m": self.blend_m,
            "lane_step_m": self.lane_step_m,
        }
        non_negative = {
            "reaction_s": self.reaction_s,
            "margin_m": self.margin_m,
            "tail_s": self.tail_s,
            "tol": self.tol,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"SffConfig.{name} is {value}; give a finite number > 0.")
        for name, value in non_negative.items():
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"SffConfig.{name} is {value}; give a finite number >= 0.")
        if self.max_horizon_s / self.dt_claim_s > 2000:
            raise ConfigError(
                "SffConfig.max_horizon_s / dt_claim_s exceeds 2000 slices; raise dt_claim_s."
            )
        if self.path_lanes < 1 or self.quad_nodes < 2:
            raise ConfigError("SffConfig.path_lanes must be >= 1 and quad_nodes >= 2.")
