"""sffaudit: explainable driving-safety review with Safety Force Field and RSS."""

from sffaudit import jit as _jit

_jit.configure()

__version__ = "0.1.0"
