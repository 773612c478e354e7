"""Policy `sff`: one integrated controller shaped by the Safety Force Field.

Every step (`policy.SffPolicy.decide`):
1. nominal longitudinal command: the route's target speed and the traffic lights; no car
   following: other vehicles enter only through the potential;
2. candidate accelerations; for each, the exact spacetime potential rho between the ego's
   MARGIN-EXPANDED claimed set (its footprint margin `sff.margin_m`, a reaction time
   `ego_reaction_s` longer than the others' `other_reaction_s`, the candidate held during it) and
   every nearby actor's claimed set (`sffaudit.sff.ego_rho_for_rows`);
3. the admissible candidates keep every zero potential at zero and shrink every positive one;
   the one closest to nominal within the jerk band wins, else the admissible one closest to
   nominal, else the least rise. The expanded claim makes the constraint bind early, so
   slowing is early and gentle;
4. lateral: pure pursuit of the route's centre line; a lane change the route needs starts only
   when the potential of the ego placed in the target lane is zero; where the lateral safety
   force shows a way out (the potential probed at the ego shifted left and right in its lane),
   the ego steers within its lane or into a neighbouring lane where its potential is zero
   (`dodge`);
5. the decision records nominal and final control, the binding actor, the exact rho with it
   (the value the audit recomputes from the log with `self.params`), the terms and a one-line
   rationale; the safety force and constraint margin only with `with_force=True`.

The rules, one module each (numba kernels on the named inputs of `tables`; tuning documented
field by field on `tuning.SffTuning`):

| rule | module | what it decides |
|---|---|---|
| nominal | `nominal` | route path, target speed, stop at red/yellow, the yellow decision |
| junction | `junction` | hold at the entry: blocked box, light runner, entry gate |
| gap | `gap` | wait before a conflict zone traffic with the way reaches first |
| cut-in | `cutin` | ghost claims of actors signalling a lane change onto the path |
| pruning | `near` | which actors the potential is computed for |
| escape | `escape` | overlaps left by accelerating; no escape across a red line |
| select | `select` | candidate grid, pair targets, rise, the choice, the binding pair |
| creep | `creep` | a bounded creep past stopped actors against deadlock |
| lateral | `lateral` | pursuit point on the lane, pure pursuit, lane-change pose |
| dodge | `dodge` | the lateral safety force: steer within the lane or into a free lane |
| rationale | `rationale` | binding actor, gap and closing speed, force, the one-line why |

`policy` composes them; `tables` holds the kernels' named inputs (`RoadTables`, `Actors`,
`Bodies`, `Ego`, `RuleParams`).
"""

from sffaudit.policies.sff.policy import SffPolicy
from sffaudit.policies.sff.tuning import SffTuning

__all__ = ["SffPolicy", "SffTuning"]
