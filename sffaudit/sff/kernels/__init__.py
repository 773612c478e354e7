"""numba kernels of the SFF hot paths, by topic.

- `geometry`: the closed-form braking profile (`distance`, `stop_time`), the lane frame
  (`frame_pose`), angle wrapping and the exact oriented-box overlap (`rect_area`).
- `claims`: procedure rows (`rows_core`, `fill_poses`, the row matrix and lane tables).
- `pairs`: the per-step broad phase and the reach bound that skips unreachable slices.
- `potential`: the spacetime potential of row pairs and the smooth pass's slice selection.
- `ego_rho`: the policy's ego-versus-neighbours potentials (candidates x near actors).
- `overlap`: the per-slice overlap sum both of them share.
- `exact`: the spacetime potential of row pairs in continuous time (`exact_pair_rho`: exact
  event method for brake-straight pairs in `exact_parts`, adaptive Gauss-Kronrod along lanes
  in `exact_lane`) and its sound early-out (`cannot_meet`).

Kernels call kernels of the other files freely: the numba cache folder is keyed by a hash of
all our sources (`sffaudit.jit`), so no stale machine code survives an edit.
"""
