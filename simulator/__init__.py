"""The bundled kinematic town simulator: town, lights, bicycle dynamics, NPC drivers, World.

Importing `sffaudit` first points numba's on-disk cache at the folder of this version of the
sources (`sffaudit.jit`), before any kernel of this package is defined.
"""

import sffaudit as _sffaudit  # noqa: F401
