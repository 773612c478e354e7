"""RSS (Responsibility-Sensitive Safety) from scratch, with ad-rss-lib's conventions.

Safe distances (`formulas`: numba kernels and their vectorised face), constellations built from
our lane-based world (`constellation`; `world` with its kernels in `world_kernels` and its
cached frames in `frames`), the check with per-object reasons and the history-dependent proper
response (`check`, the per-object kernels in `kernels`, the returned types in `result`), and the
dynamics parameters (`dynamics`). ad-rss itself is only the test reference.
"""

from sffaudit.rss.check import RssChecker, check, resolve_response
from sffaudit.rss.constellation import Constellations
from sffaudit.rss.dynamics import (
    RssDynamics,
    ego_vehicle_dynamics,
    other_vehicle_dynamics,
    standing_other_dynamics,
)
from sffaudit.rss.formulas import (
    safe_lateral_distance,
    safe_longitudinal_distance_opposite_direction,
    safe_longitudinal_distance_same_direction,
)
from sffaudit.rss.result import ProperResponse, RssResult

__all__ = [
    "Constellations",
    "ProperResponse",
    "RssChecker",
    "RssDynamics",
    "RssResult",
    "check",
    "ego_vehicle_dynamics",
    "other_vehicle_dynamics",
    "resolve_response",
    "safe_lateral_distance",
    "safe_longitudinal_distance_opposite_direction",
    "safe_longitudinal_distance_same_direction",
    "standing_other_dynamics",
]
