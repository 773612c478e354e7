"""NVIDIA's Safety Force Field from scratch: claimed sets, safety potential, safety force and
the SFF constraint. Pure functions over numpy arrays (and `dual.Dual`s for derivatives), no I/O.

Entry points: `claimed_sets` -> `Claims`; `candidate_pairs`, `potential` (exact); `force`
(exact rho + smooth-potential gradients); `constraint_margin`; `dynamics`; `audit_pairs`
(batched over the steps of a log); `ego_rho_for_accels` (the policy's fast path) and
`ego_rho_for_rows` (the same for rows of the full states); `box_pair_potential` (the exact
potential of two boxes, continuous time). Build a `LaneTable` once per map
with `build_lane_table` and pass it where a road map is expected.
"""

from sffaudit.sff.audit import AuditPairs, audit_pairs
from sffaudit.sff.claims import Claims, claimed_sets, procedure_rows
from sffaudit.sff.config import SffConfig
from sffaudit.sff.constraint import (
    constraint_margin,
    procedure_control,
    rho_dot,
    rho_dot_control_gradient,
)
from sffaudit.sff.dynamics import control_jacobian, dynamics, steer_for_curvature
from sffaudit.sff.exact import box_pair_potential
from sffaudit.sff.fast import ego_rho_for_accels, ego_rho_for_rows
from sffaudit.sff.force import force, smooth_potential
from sffaudit.sff.lanes import LaneTable, build_lane_table
from sffaudit.sff.potential import candidate_pairs, potential

__all__ = [
    "AuditPairs",
    "Claims",
    "LaneTable",
    "SffConfig",
    "audit_pairs",
    "box_pair_potential",
    "build_lane_table",
    "candidate_pairs",
    "claimed_sets",
    "constraint_margin",
    "control_jacobian",
    "dynamics",
    "ego_rho_for_accels",
    "ego_rho_for_rows",
    "force",
    "potential",
    "procedure_control",
    "procedure_rows",
    "rho_dot",
    "rho_dot_control_gradient",
    "smooth_potential",
    "steer_for_curvature",
]
