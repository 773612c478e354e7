"""Counterfactual replay of any logged moment (`sffaudit whatif`): re-run a log from a step with
one vehicle doing something else (its safety procedure, full braking, the sff policy) while the
others replay the log or react (an IDM driver fitted to each one's logged behaviour), and
compare the two worlds. `replay` makes the counterfactual, `compare` measures both worlds,
`output.write_whatif` writes the MCAP, the comparison JSON and its picture."""

from sffaudit.whatif.compare import compare
from sffaudit.whatif.replay import OTHERS, RESPONSES, Counterfactual, replay

__all__ = ["OTHERS", "RESPONSES", "Counterfactual", "compare", "replay"]
