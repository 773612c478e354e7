"""The NPC driver in layers, the way CARLA's agents are built (each layer one numba module):

- `route`: where the NPC goes: the lanes ahead along the lane graph (next-hop table).
- `planner`: the local planner: desired speed before slower lanes, lights (with the aggression
  draw to run one), lane changes (needed by the route, random, forced; gap acceptance; blind
  changes).
- `leader` and `junction`: the obstacles the planner hands to the controller: the vehicle ahead
  on the path or in a corridor, and the conflicting vehicle with the way at a junction.
- `longitudinal`: the IDM (Treiber) acceleration toward the desired speed against the most
  constraining obstacle.
- `lateral`: pure-pursuit steering toward the (target) lane centre line.

`params` holds the named structures they pass (parameters, the binding obstacle, a row's
control) and the named constants; `nearby` what one call precomputes over the whole scene.
`simulator.drivers` composes the layers into the batched entry points.
"""
